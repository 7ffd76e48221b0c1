"""CPU and wall time of the test suite, per test file (JSON).

A pytest plugin and its report in one file. As a plugin it logs, in every pytest-xdist worker,
the worker's own CPU time and that of its waited-for children (``getrusage``: the nodes,
launches and ros2 verbs a test started and waited for) at each test's start and end::

    ADMT_SUITE_CPU_DIR=out/suite_cpu PYTHONPATH=bench .venv/bin/python -m pytest -q -n 4 \\
        --dist loadfile test -p suite_cpu
    .venv/bin/python bench/suite_cpu.py out/suite_cpu        # the report

The report gives, per file, the CPU charged to it (everything between the previous test's end
on that worker and its own last test's end: its fixtures included), its wall span and worker,
and the total, heaviest first. A process a test starts and does not wait for (a daemon) is not
counted.
"""
from __future__ import annotations

import json
import os
import resource
import sys
import time
from collections import defaultdict
from pathlib import Path

_WORKER = os.environ.get('PYTEST_XDIST_WORKER', 'main')
_out = None
_on = True


def _cpu():
    a = resource.getrusage(resource.RUSAGE_SELF)
    b = resource.getrusage(resource.RUSAGE_CHILDREN)
    return a.ru_utime + a.ru_stime, b.ru_utime + b.ru_stime


def pytest_configure(config):
    global _on
    # the xdist controller relays its workers' hooks: the workers log themselves
    _on = hasattr(config, 'workerinput') or getattr(config.option, 'dist', 'no') == 'no'


def _log(kind, nodeid):
    global _out
    if not _on:
        return
    if _out is None:
        d = Path(os.environ.get('ADMT_SUITE_CPU_DIR', 'out/suite_cpu'))
        d.mkdir(parents=True, exist_ok=True)
        _out = open(d / f'log.{_WORKER}', 'a', buffering=1)
    s, c = _cpu()
    _out.write(f'{time.time():.3f} {kind} {s:.3f} {c:.3f} {nodeid}\n')


def pytest_runtest_logstart(nodeid, location):
    _log('S', nodeid)


def pytest_runtest_logfinish(nodeid, location):
    _log('E', nodeid)


def report(d: Path) -> dict:
    files = defaultdict(lambda: {'self_cpu_s': 0.0, 'child_cpu_s': 0.0, 'start': None, 'end': None, 'worker': ''})
    for log in sorted(d.glob('log.*')):
        prev = None
        for line in log.read_text().splitlines():
            t, kind, s, c, nodeid = line.split(' ', 4)
            t, s, c = float(t), float(s), float(c)
            f = files[nodeid.split('::')[0]]
            if prev is not None:
                f['self_cpu_s'] += s - prev[0]
                f['child_cpu_s'] += c - prev[1]
            prev = (s, c)
            f['start'] = t if f['start'] is None else min(f['start'], t)
            f['end'] = t if f['end'] is None else max(f['end'], t)
            f['worker'] = log.suffix[1:]
    if not files:
        raise SystemExit(f'suite_cpu: no logs in {d} (run pytest with -p suite_cpu first)')
    t0 = min(f['start'] for f in files.values())
    rows = [{'file': k, 'cpu_s': round(v['self_cpu_s'] + v['child_cpu_s'], 1),
             'self_cpu_s': round(v['self_cpu_s'], 1), 'child_cpu_s': round(v['child_cpu_s'], 1),
             'wall_s': round(v['end'] - v['start'], 1), 'starts_at_s': round(v['start'] - t0, 1),
             'worker': v['worker']} for k, v in files.items()]
    rows.sort(key=lambda r: -r['cpu_s'])
    return {'files': len(rows), 'cpu_s': round(sum(r['cpu_s'] for r in rows), 1),
            'span_s': round(max(f['end'] for f in files.values()) - t0, 1), 'per_file': rows}


if __name__ == '__main__':
    print(json.dumps(report(Path(sys.argv[1] if len(sys.argv) > 1 else 'out/suite_cpu')), indent=1))
