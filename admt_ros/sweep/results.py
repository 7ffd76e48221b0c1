"""A study's results folder: results.csv (one row per cell, appended as cells finish) and
study.json (the study, its cells and seeds, the package versions of every run).

Resume rules (docs/sweeps.md):

* a cell is identified by its id (a hash of its full parameter set and seed); a row with
  status ``ok`` or ``failed`` finishes it, and a re-run skips it (``retry_failed`` re-runs
  the failed ones); cells that never got a row (a crash, a lost worker, Ctrl-C) run again;
* the study may change its grid between runs (cells are matched by their parameters, so a
  grown grid computes only the new cells); anything else that decides a cell's result or the
  file's columns (the target and its resolved scenario, the fixed params, the metrics, the
  seed rule, the swept names) must be unchanged: otherwise the folder is refused with one
  line (use another --out, or delete the folder);
* a row cut short by a crash (no final newline) is dropped with a warning and its cell runs
  again.
"""
from __future__ import annotations

import csv
import io
import json
import os
import sys
import time
from pathlib import Path

from ..core.jsonout import json_default
from .base import BOOK_COLUMNS, StudyError

STATUS_OK, STATUS_FAILED = 'ok', 'failed'


def encode(v) -> str:
    """A CSV field: numbers as repr (round-trip exact), lists/mappings as JSON, None empty."""
    if v is None:
        return ''
    if isinstance(v, bool):
        return 'true' if v else 'false'
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (list, tuple, dict)):
        return json.dumps(v, separators=(',', ':'))
    return str(v)


def decode(s: str):
    if s == '':
        return None
    if s in ('true', 'false'):
        return s == 'true'
    if s in ('nan', 'inf', '-inf'):
        return float(s)
    try:
        return json.loads(s)
    except ValueError:
        return s


def read_csv(path) -> tuple[list[str], list[dict]]:
    """(header, rows as decoded dicts) of a results.csv."""
    text = Path(path).read_text()
    rd = list(csv.reader(io.StringIO(text)))
    if not rd:
        return [], []
    head = rd[0]
    rows = [{k: decode(v) for k, v in zip(head, r)} for r in rd[1:] if len(r) == len(head)]
    return head, rows


class ResultStore:
    def __init__(self, out_dir, study, log=None):
        self.dir = Path(out_dir)
        self.study = study
        self.csv_path = self.dir / 'results.csv'
        self.json_path = self.dir / 'study.json'
        self.columns = ['cell'] + list(study.columns) + ['seed'] + list(study.metrics) + \
            [c for c in BOOK_COLUMNS if c not in ('cell', 'seed')]
        self.rows: dict[str, dict] = {}     # cell id -> last row
        self.meta: dict = {}
        self.log = log or (lambda m: print(m, file=sys.stderr))
        self._fh = None

    # -- opening / resuming -------------------------------------------------------------
    def open(self, write: bool = True):
        fp = self.study.fingerprint()
        if self.json_path.is_file():
            try:
                self.meta = json.loads(self.json_path.read_text())
            except ValueError:
                raise StudyError('--out', f'{self.json_path} is damaged (not JSON); use another --out or delete it') from None
            old = self.meta.get('fingerprint')
            if old != fp:
                changed = [k for k, v in self.study.fingerprint_parts().items()
                           if self.meta.get('fingerprint_parts', {}).get(k) != json.loads(json.dumps(v))]
                raise StudyError('--out', f'{self.dir} holds results of a different study (changed: '
                                 f'{", ".join(changed) or "unknown"}); use another --out or delete the folder')
        elif self.csv_path.is_file():
            raise StudyError('--out', f'{self.csv_path} exists without study.json; use another --out or delete it')
        if self.csv_path.is_file():
            self._load_rows(write)
        if write:
            self.dir.mkdir(parents=True, exist_ok=True)
            new = not self.csv_path.is_file()
            self._fh = open(self.csv_path, 'a', newline='')
            if new:
                self._write_line(self.columns)

    def _load_rows(self, write: bool):
        raw = self.csv_path.read_text()
        if raw and not raw.endswith('\n'):
            cut = raw.rfind('\n') + 1
            self.log(f'sweep: {self.csv_path}: dropped a row cut short by a crash (its cell runs again)')
            raw = raw[:cut]
            if write:
                tmp = self.csv_path.with_suffix('.csv.tmp')
                tmp.write_text(raw)
                os.replace(tmp, self.csv_path)
        rd = list(csv.reader(io.StringIO(raw)))
        if not rd:
            return
        if rd[0] != self.columns:
            raise StudyError('--out', f'{self.csv_path}: columns differ from this study\'s; use another --out or delete it')
        for r in rd[1:]:
            if len(r) != len(self.columns):
                self.log(f'sweep: {self.csv_path}: ignored a row with {len(r)} fields (expected {len(self.columns)})')
                continue
            row = {k: decode(v) for k, v in zip(self.columns, r)}
            self.rows[str(row['cell'])] = row

    def finished(self, cell_id: str, retry_failed: bool = False) -> bool:
        r = self.rows.get(cell_id)
        if r is None:
            return False
        return r['status'] == STATUS_OK or (r['status'] == STATUS_FAILED and not retry_failed)

    # -- writing ---------------------------------------------------------------------------
    def _write_line(self, fields):
        buf = io.StringIO()
        csv.writer(buf, lineterminator='\n').writerow(fields)
        self._fh.write(buf.getvalue())
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def append(self, cell, result: dict) -> dict:
        row = {'cell': cell.id, 'seed': cell.seed, **{k: cell.values.get(k, self.study.params.get(k))
                                                      for k in self.study.columns}}
        row.update(result.get('metrics', {}))
        for k in ('status', 'error', 'wall_s', 'cpu_s', 'worker'):
            row[k] = result.get(k)
        self._write_line([encode(row.get(c)) for c in self.columns])
        self.rows[cell.id] = row
        return row

    def write_meta(self, cells, run: dict | None = None, versions: dict | None = None):
        st = self.study
        meta = dict(self.meta)
        meta.update({
            'study': st.name, 'description': st.description, 'source': st.source,
            'definition': st.raw, 'fingerprint': st.fingerprint(),
            'fingerprint_parts': json.loads(json.dumps(st.fingerprint_parts(), default=str)),
            'seed_rule': 'first 4 bytes (big-endian) of sha256(canonical JSON {"base": base, "params": '
                         '{name: value for name in seed.from}}); docs/sweeps.md',
            'cells': [{'cell': c.id, 'index': c.index, 'values': c.values, 'seed': c.seed} for c in cells],
            'columns': self.columns,
        })
        if run is not None:
            runs = list(meta.get('runs', []))
            runs.append(run)
            meta['runs'] = runs
            meta['last_run'] = run
        if versions is not None:
            meta['versions'] = versions
        tmp = self.json_path.with_suffix('.json.tmp')
        self.dir.mkdir(parents=True, exist_ok=True)
        tmp.write_text(json.dumps(meta, indent=1, default=_json_default, allow_nan=False))
        os.replace(tmp, self.json_path)
        self.meta = meta

    def close(self):
        if self._fh is not None:
            self._fh.close()
            self._fh = None


def _json_default(o):
    try:
        return json_default(o)
    except TypeError:
        return str(o)


def now_iso() -> str:
    return time.strftime('%Y-%m-%dT%H:%M:%S%z')
