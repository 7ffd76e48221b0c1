"""`admt-ros sweep STUDY.yaml --out DIR`: run a parameter study (docs/sweeps.md).

Local processes by default (``--workers N``, nothing to start); a Dask distributed cluster
with ``--scheduler tcp://host:port``. Results go to DIR/results.csv (one row per cell, as
cells finish) and DIR/study.json; the same command again skips finished cells.
Exit status: 0 every cell ok; 100 + n when n cells failed or were lost (n capped at 155);
2 a refused study file or option (nothing ran).
"""
from __future__ import annotations

import json
import sys
from .core.cliargs import int_range, positive


def add_arguments(p):
    p.add_argument('study', help='study file (a path, or a name in config/studies/)')
    p.add_argument('--out', metavar='DIR', help='results folder (results.csv, study.json, plots/); '
                   'required except with --dry-run')
    p.add_argument('--workers', type=int_range(1), default=None, metavar='N',
                   help='local worker processes (default: all cores; 1: in this process)')
    p.add_argument('--scheduler', metavar='ADDRESS', help='run on a Dask cluster: tcp://host:port of `dask scheduler`')
    p.add_argument('--connect-timeout', type=positive('s'), default=None, metavar='S',
                   help='give up on an unreachable --scheduler after S seconds (default: '
                        '$ADMT_DASK_CONNECT_TIMEOUT, else 5)')
    p.add_argument('--dry-run', action='store_true',
                   help='print the cell count and an estimate from one cell measured here; run nothing else')
    p.add_argument('--plots', action='store_true', help='draw every metric against the swept parameters (DIR/plots/)')
    p.add_argument('--allow-code', action='store_true',
                   help="run a study whose function: is not a registered sweep target (it runs that code; "
                        'only for study files you trust)')
    p.add_argument('--retry-failed', action='store_true', help='run failed cells again (default: they count as finished)')
    p.add_argument('--no-progress', action='store_true', help='no progress bar / status lines')
    p.add_argument('--status-every', type=int_range(1), metavar='N', help='without a terminal: a status line every N cells')


def run(args) -> int:
    from .sweep import study as st
    from .sweep.engine import make_engine
    from .sweep.run import dry_run, run_study
    if args.workers is not None and args.workers < 1:
        raise st.StudyError('--workers', f'must be >= 1 (got {args.workers})')
    if args.status_every is not None and args.status_every < 1:
        raise st.StudyError('--status-every', f'must be >= 1 (got {args.status_every})')
    if args.workers is not None and args.scheduler:
        raise st.StudyError('--workers', 'give --workers (local processes) or --scheduler (a Dask cluster), not both')
    import time
    t0 = time.perf_counter()
    study = st.load(args.study, allow_code=args.allow_code)
    load_s = time.perf_counter() - t0
    if load_s > 2.0:      # checking the cells builds the models: a cold kernel cache compiles here
        print(f'checked the study in {load_s:.1f} s (building its models; on a cold cache this includes '
              'compiling their kernels, cached for the next run)', flush=True)
    if args.dry_run:
        workers = args.workers
        if args.scheduler:
            eng = make_engine(scheduler=args.scheduler, connect_timeout=args.connect_timeout)
            try:
                eng.start()
                workers = eng.workers
            finally:
                eng.close()
        import os
        workers = workers or os.cpu_count() or 1
        d = dry_run(study, args.out, workers)
        line = f"study {d['study']}: {d['cells']} cells, {d['finished']} finished, {d['to_run']} to run"
        if 'cell_s' in d:
            vals = ', '.join(f'{k}={v}' for k, v in d['measured_cell'].items())
            line += (f"; one cell ({vals}) took {d['cell_s']:.3g} s here ({d['cell_status']}"
                     + (f": {d['cell_error']}" if d['cell_error'] else '') + ')'
                     f" -> about {d['estimate_s']:.3g} s on {workers} worker{'s' if workers > 1 else ''}"
                     f" (plus {d['warm_up_s']:.1f} s worker start-up)")
        print(line)
        return 0
    if not args.out:
        raise st.StudyError('--out', 'give the results folder: --out DIR')
    engine = make_engine(args.workers, args.scheduler, study.target.warm_up, args.connect_timeout)
    try:
        s = run_study(study, args.out, engine, progress=not args.no_progress, retry_failed=args.retry_failed,
                      status_every=args.status_every)
    finally:
        engine.close()
    for c, err in s.failures[:10]:
        print(f"failed cell {c.index} ({', '.join(f'{k}={v}' for k, v in c.values.items())}): {err}", file=sys.stderr)
    if len(s.failures) > 10:
        print(f'... and {len(s.failures) - 10} more failed cells (see results.csv)', file=sys.stderr)
    if args.plots:
        from .sweep.plots import plot_study
        files, notes = plot_study(study, args.out)
        for n in notes:
            print(f'plots: {n}', file=sys.stderr)
        print(f'{len(files)} plots in {args.out}/plots')
    print(f'study {study.name}: {s.line()}')
    print(json.dumps({'results': f'{args.out}/results.csv', 'computed': s.computed, 'skipped': s.skipped,
                      'failed': s.failed, 'failed_in_study': s.failed_total, 'lost': s.lost}))
    return s.exit_status
