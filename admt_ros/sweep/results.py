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
  again; so are records that are not UTF-8 or not CSV, rows of the wrong width or status, and
  a missing header (a 0-byte file) is written back: every damage is said in one line each and
  the kept rows are rewritten atomically (tmp + rename) before the run appends;
* results.csv grows one whole row per write + fsync; a failed write (disk full) cuts it
  back to the last whole row and ends the run with one line (``--out``), study.json is
  replaced atomically and no ``.tmp`` is left.
"""
from __future__ import annotations

import csv
import io
import json
import os
import re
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


FIELD_MAX = 64 << 20                  # csv's own limit (128 KiB) made a long error field a traceback


def _records(raw: bytes, width: int | None = None) -> tuple[list[list[str]], int]:
    """(CSV records, how many could not be read) of results.csv bytes: a record that is not
    UTF-8, does not parse as CSV or (``width``) has another number of fields is counted and
    left out, never an exception; reading goes on at the next line (an unclosed quote does
    not swallow the rows after it)."""
    text = raw.decode('utf-8', 'surrogateescape')
    surrogates = re.compile('[\udc80-\udcff]')
    check = surrogates.search(text) is not None       # bytes that are not UTF-8 somewhere
    src = _Lines(text.splitlines(keepends=True))
    old = csv.field_size_limit()
    csv.field_size_limit(FIELD_MAX)
    out, bad = [], 0
    rd = csv.reader(src)
    try:
        while src.i < len(src.lines):
            start = src.i
            try:
                r = next(rd)
            except StopIteration:
                break
            except csv.Error:
                r = None
            if r is None or (width is not None and r and len(r) != width) or \
                    (check and any(surrogates.search(f) for f in r)):
                bad += 1                  # not CSV / not UTF-8 / a cut or merged row
                src.i = start + 1         # go on at the next line
                continue
            if r:
                out.append(r)
    finally:
        csv.field_size_limit(old)
    return out, bad


class _Lines:
    """The lines csv.reader reads, at a position the caller can move back (resync)."""

    def __init__(self, lines):
        self.lines, self.i = lines, 0

    def __iter__(self):
        return self

    def __next__(self):
        if self.i >= len(self.lines):
            raise StopIteration
        self.i += 1
        return self.lines[self.i - 1]


def read_csv(path) -> tuple[list[str], list[dict]]:
    """(header, rows as decoded dicts) of a results.csv (unreadable records left out)."""
    rd, _ = _records(Path(path).read_bytes())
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
        for p in (self.dir, self.json_path, self.csv_path):
            kind = 'a directory' if p.is_dir() else 'a regular file' if p.is_file() else None
            want = 'a directory' if p is self.dir else 'a regular file'
            if os.path.lexists(p) and kind != want:
                raise StudyError('--out', f'{p} is not {want}; use another --out or remove it')
        if self.json_path.is_file():
            try:
                self.meta = json.loads(self.json_path.read_bytes().decode('utf-8'))
                if not isinstance(self.meta, dict):
                    raise ValueError('not a mapping')
            except (ValueError, OSError):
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
            try:
                self.dir.mkdir(parents=True, exist_ok=True)
                new = not self.csv_path.is_file() or self.csv_path.stat().st_size == 0
                self._fh = open(self.csv_path, 'a', newline='')
                if new:                   # also a 0-byte file: rows were appended without a header
                    self._write_line(self.columns)
            except OSError as exc:
                raise self._write_error(self.csv_path, exc) from None

    def _write_error(self, path, exc) -> StudyError:
        return StudyError('--out', f'cannot write {path} ({exc.strerror or exc}); the results so far are kept '
                          'and a re-run with the same --out resumes')

    def _load_rows(self, write: bool):
        raw = self.csv_path.read_bytes()
        damaged = []
        if raw and not raw.endswith(b'\n'):
            raw = raw[:raw.rfind(b'\n') + 1]
            damaged.append('dropped a row cut short by a crash (its cell runs again)')
        rd, bad = _records(raw, len(self.columns))
        if bad:
            damaged.append(f'dropped {bad} unreadable records (not UTF-8 or not CSV; their cells run again)')
        if rd and rd[0] != self.columns:
            if any(r == self.columns for r in rd[1:]) or not any(len(r) == len(self.columns) for r in rd):
                raise StudyError('--out', f'{self.csv_path}: columns differ from this study\'s; use another --out '
                                 'or delete it')
            damaged.append('its header was missing or damaged (rewritten)')
            rd = [self.columns] + rd
        kept = [self.columns] if rd else []
        for r in rd[1:]:
            if len(r) != len(self.columns):
                damaged.append(f'ignored a row with {len(r)} fields (expected {len(self.columns)})')
                continue
            row = {k: decode(v) for k, v in zip(self.columns, r)}
            if row.get('status') not in (STATUS_OK, STATUS_FAILED):
                damaged.append(f'ignored a row of status {row.get("status")!r}')
                continue
            self.rows[str(row['cell'])] = row
            kept.append(r)
        for d in damaged:
            self.log(f'sweep: {self.csv_path}: {d}')
        if damaged and write:             # rewrite what was kept, atomically (tmp + rename)
            tmp = self.csv_path.with_suffix('.csv.tmp')
            try:
                buf = io.StringIO()
                csv.writer(buf, lineterminator='\n').writerows(kept)
                with open(tmp, 'w', newline='') as fh:
                    fh.write(buf.getvalue())
                    fh.flush()
                    os.fsync(fh.fileno())
                os.replace(tmp, self.csv_path)
            except OSError as exc:
                tmp.unlink(missing_ok=True)
                raise self._write_error(self.csv_path, exc) from None

    def finished(self, cell_id: str, retry_failed: bool = False) -> bool:
        r = self.rows.get(cell_id)
        if r is None:
            return False
        return r['status'] == STATUS_OK or (r['status'] == STATUS_FAILED and not retry_failed)

    # -- writing ---------------------------------------------------------------------------
    def _write_line(self, fields):
        """One whole row per write + fsync: a crash leaves at most one cut row, dropped on
        resume. A failed write (disk full) cuts the file back to its last whole row."""
        buf = io.StringIO()
        csv.writer(buf, lineterminator='\n').writerow(fields)
        at = self._fh.tell()
        try:
            self._fh.write(buf.getvalue())
            self._fh.flush()
            os.fsync(self._fh.fileno())
        except OSError as exc:
            try:
                os.truncate(self.csv_path, at)
            except OSError:
                pass
            raise self._write_error(self.csv_path, exc) from None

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
        try:
            self.dir.mkdir(parents=True, exist_ok=True)
            with open(tmp, 'w') as fh:
                fh.write(json.dumps(meta, indent=1, default=_json_default, allow_nan=False))
                fh.flush()
                os.fsync(fh.fileno())
            os.replace(tmp, self.json_path)
        except OSError as exc:            # disk full: no study.json.tmp left behind
            tmp.unlink(missing_ok=True)
            raise self._write_error(self.json_path, exc) from None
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
