"""Running a study: the cells not yet finished, on an engine, rows written as cells finish."""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field

from .cells import run_cell
from .engine import EngineError, LocalEngine, versions
from .results import STATUS_OK, ResultStore, now_iso
from .base import StudyError

@dataclass
class Summary:
    total: int = 0
    skipped: int = 0
    computed: int = 0
    ok: int = 0
    failed: int = 0
    lost: int = 0
    failed_total: int = 0      # cells of the study whose row says failed (this run or an earlier one)
    wall_s: float = 0.0
    start_s: float = 0.0
    engine: str = ''
    failures: list = field(default_factory=list)

    @property
    def exit_status(self) -> int:
        """0: every cell ok; 100 + n: n cells of the study failed (in this run or an earlier
        one, see --retry-failed) or were lost (n capped at 155)."""
        bad = max(self.failed, self.failed_total) + self.lost
        return 0 if bad == 0 else 100 + min(bad, 155)

    def line(self) -> str:
        earlier = self.failed_total - self.failed
        return (f'{self.total} cells: {self.computed} computed ({self.ok} ok, {self.failed} failed), '
                f'{self.skipped} already finished' + (f' ({earlier} of them failed)' if earlier > 0 else '') +
                f', {self.lost} lost; {self.wall_s:.1f} s wall '
                f'({self.start_s:.1f} s start-up) on {self.engine}')


def _tasks(study, cells):
    return [{'target': study.target, 'cell': c.id, 'params': c.params, 'metrics': list(study.metrics)} for c in cells]


def run_study(study, out_dir, engine=None, *, progress: bool = True, retry_failed: bool = False,
              status_every: int | None = None, log=None) -> Summary:
    """Run every unfinished cell of ``study``; rows go to ``out_dir``/results.csv as they come."""
    from ..core.progress import progress_reporter
    log = log or (lambda m: print(m, file=sys.stderr))
    engine = engine or LocalEngine(1, warm_up=study.target.warm_up)
    cells = study.cells()
    store = ResultStore(out_dir, study, log)
    store.open()
    todo = [c for c in cells if not store.finished(c.id, retry_failed)]
    s = Summary(total=len(cells), skipped=len(cells) - len(todo), engine=engine.description)
    started = now_iso()
    t0 = time.perf_counter()
    store.write_meta(cells, versions=versions())
    stopped = None
    try:
        if todo:
            s.start_s = engine.start()
            s.engine = engine.description
            for msg in getattr(engine, 'version_mismatch', []):
                log(f'sweep: warning: worker {msg}')
            bar = progress_reporter(len(todo), f'study {study.name}', enabled=progress, every=status_every)
            try:
                for i, row in engine.run(run_cell, _tasks(study, todo)):
                    c = todo[i]
                    store.append(c, row)
                    s.computed += 1
                    if row['status'] == STATUS_OK:
                        s.ok += 1
                    else:
                        s.failed += 1
                        s.failures.append((c, row['error']))
                        if row.get('unknown_metric') and s.ok == 0 and s.failed == 1:
                            stopped = StudyError('metrics', f"unknown metric {row['unknown_metric']!r}: "
                                                 f"{row['error'].split('; ', 1)[-1]}")
                            break
                    bar.update(1, failed=0 if row['status'] == STATUS_OK else 1)
            except EngineError as exc:
                s.lost = len(todo) - s.computed
                log(f'sweep: {exc}; {s.lost} cells did not finish (run the same command again to resume)')
            except KeyboardInterrupt:
                s.lost = len(todo) - s.computed
                log(f'sweep: interrupted; {s.lost} cells did not finish (run the same command again to resume)')
                raise
            finally:
                bar.close()
    finally:
        s.wall_s = time.perf_counter() - t0
        s.failed_total = sum(1 for c in cells if store.rows.get(c.id, {}).get('status') == 'failed')
        run = {'started': started, 'finished': now_iso(), 'engine': s.engine, 'workers': getattr(engine, 'workers', None),
               'start_up_s': s.start_s, 'wall_s': s.wall_s, 'cells': s.total, 'computed': s.computed,
               'ok': s.ok, 'failed': s.failed, 'skipped': s.skipped, 'lost': s.lost,
               'failed_in_study': s.failed_total, 'versions': versions()}
        store.write_meta(cells, run=run)
        store.close()
    if stopped is not None:
        raise stopped
    return s


def dry_run(study, out_dir=None, workers: int = 1, measure: bool = True, log=print) -> dict:
    """Cell count, finished cells, and an estimate from one cell measured in this process."""
    cells = study.cells()
    todo = cells
    if out_dir is not None:
        from pathlib import Path
        if (Path(out_dir) / 'study.json').is_file() or (Path(out_dir) / 'results.csv').is_file():
            st = ResultStore(out_dir, study, log)
            st.open(write=False)          # refuses a folder of another study, as a real run would
            todo = [c for c in cells if not st.finished(c.id)]
    finished = len(cells) - len(todo)
    out = {'study': study.name, 'cells': len(cells), 'finished': finished, 'to_run': len(todo), 'workers': workers}
    if measure and todo:
        from .engine import worker_init
        out['warm_up_s'] = worker_init(study.target.warm_up, env={})['warm_up_s']
        row = run_cell(_tasks(study, todo[:1])[0])
        out['measured_cell'] = todo[0].values
        out['cell_s'] = row['wall_s']
        out['cell_status'] = row['status']
        out['cell_error'] = row['error']
        out['estimate_s'] = row['wall_s'] * len(todo) / max(1, workers)
    return out
