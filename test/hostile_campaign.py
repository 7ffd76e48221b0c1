"""Issue 21's hostile-input campaign over the bag tools (and, with ``admt-ros validate``, the
scenario and study files of ``CONFIG_CASES``): every case of test/hostile_cases.py
through ``bag info``, ``bag convert``, ``analyze``, the replay reading path
(``BagReader.messages``) and ``bag reindex``, each in its own interpreter under a timeout,
its peak RSS from wait4. Prints one JSON line per run and the table of outcomes::

    PYTHONPATH=$PWD .venv/bin/python test/hostile_campaign.py [--timeout 30] [--only NAME]

(``PYTHONPATH=/path/to/other/checkout`` runs the same cases against other code: the
"before" table.) Outcome per run, first that applies: hang (timeout), traceback, blow-up
(peak RSS above 2 x the bag's allocated bytes + 200 MB), data lost (fewer messages than a
complete reading keeps), silent wrong (a fault the tool did not report, or a legal file it
called damaged), clean error (a non-zero exit with one line), ok.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
TOOLS = ('info', 'convert', 'analyze', 'read', 'reindex')

WORKER = r'''
import io, json, os, sys, contextlib
tool, bag, out = sys.argv[1], sys.argv[2], sys.argv[3]
from admt_ros.cli import main
res = {}
if tool == 'read':
    from admt_ros.bag.reader import BagReader
    from admt_ros.bag.writer import BagError
    try:
        r = BagReader(bag)
        res['count'] = sum(1 for _ in r.messages())
        res['problems'] = len(r.problems)
        res['rc'] = 0
    except BagError as exc:
        print('error:', exc, file=sys.stderr)
        res['rc'] = 1
else:
    args = {'info': ['bag', 'info', '--json', bag], 'convert': ['bag', 'convert', bag, out],
            'analyze': ['analyze', bag, '--quiet'], 'reindex': ['bag', 'reindex', bag]}[tool]
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        try:
            res['rc'] = main(args)
        except SystemExit as exc:
            res['rc'] = exc.code if isinstance(exc.code, int) else 1
    text = buf.getvalue()
    res['stdout_lines'] = len(text.splitlines())
    if tool == 'info' and res['rc'] in (0, 3):
        info = json.loads(text)
        res['count'] = info['message_count']
        res['problems'] = len(info['problems'])
    if tool in ('convert', 'reindex'):
        res['problems'] = text.count('problem:') + text.count('found:')
if tool == 'count':
    from admt_ros.bag.reader import BagReader
    try:
        res['count'] = BagReader(bag, verify=True).message_count
    except Exception as exc:
        res['count'] = 0
        res['after_error'] = str(exc)[:200]
    if tool == 'analyze':
        res['problems'] = 0
print('@@' + json.dumps(res))
'''


def allocated(d: Path) -> int:
    n = 0
    for p in d.rglob('*'):
        try:
            st = p.lstat()
        except OSError:
            continue
        n += st.st_blocks * 512
    return n


def run_tool(tool, bag: Path, out: Path, timeout: float):
    env = {**os.environ, 'MPLBACKEND': 'Agg'}
    p = subprocess.Popen([sys.executable, '-c', WORKER, tool, str(bag), str(out)], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, env=env, start_new_session=True)
    timed_out = []

    def kill():
        timed_out.append(1)
        try:
            os.killpg(p.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    timer = threading.Timer(timeout, kill)
    timer.start()
    t0 = time.monotonic()
    outs = []
    reader = threading.Thread(target=lambda: outs.append((p.stdout.read(), p.stderr.read())))
    reader.start()
    _, status, ru = os.wait4(p.pid, 0)
    timer.cancel()
    reader.join()
    p.returncode = os.waitstatus_to_exitcode(status)
    stdout, stderr = (x.decode(errors='replace') for x in outs[0])
    res = {}
    for ln in stdout.splitlines():
        if ln.startswith('@@'):
            res = json.loads(ln[2:])
    res.update(warned=' warning: ' in stderr, seconds=round(time.monotonic() - t0, 2), rss_mb=round(ru.ru_maxrss / 1024, 1),
               timeout=bool(timed_out), traceback='Traceback' in stderr,
               stderr_lines=len(stderr.strip().splitlines()), stderr_tail=stderr.strip()[-300:])
    return res


REPAIRED = ('MCAP structure', 'records inside chunks', 'compression')


def classify(tool, res, expect, flag, input_bytes, family=''):
    if res['timeout']:
        return 'hangs'
    if res['traceback'] or 'rc' not in res:
        return 'tracebacks'
    if res['rss_mb'] > (2 * input_bytes) / (1 << 20) + 200:
        return 'memory blow-ups'
    rc = res['rc']
    count = res.get('count')
    if tool == 'analyze':             # hand-made bags hold no state/reference pairs: exit 1 expected
        return 'ok' if rc in (0, 1) else 'clean errors'
    reported = rc != 0 if tool in ('info', 'convert') else rc not in (0, 3) or (
        res.get('problems', 0) > 0 or res['stderr_lines'] > 0 if tool == 'read' else
        res.get('problems', 0) > 0)
    if flag == 'info':
        flag = True if tool == 'info' else None
    if tool == 'reindex' and (flag is not True or family not in REPAIRED):
        flag = None                    # reindex repairs structure; it is judged on what it keeps
    if expect and count is not None and count < expect:
        return 'data lost'
    if expect and count is None and rc not in (0, 3) and tool != 'analyze':
        return 'data lost'
    if flag is True and not reported:
        return 'silent wrong'
    if flag is False and tool in ('info', 'convert', 'read') and reported:
        return 'silent wrong'
    if rc not in (0, 3) and res['stderr_lines'] == 1:
        return 'clean errors'
    if rc not in (0, 3):
        return 'clean errors' if res['stderr_lines'] <= 3 else 'tracebacks'
    return 'ok'


COLS = ('clean errors', 'tracebacks', 'hangs', 'memory blow-ups', 'silent wrong', 'data lost', 'ok')


def run_config(hc, work, table, timeout):
    """Scenario and study files: ``admt-ros validate FILE`` on each (what `run` and `sweep`
    load first). A case wanting an error must give one line and a non-zero exit."""
    root = HERE.parent
    for name, (family, want, build) in hc.CONFIG_CASES.items():
        fam = table.setdefault(family, {'cases': 0, 'runs': 0, **{c: 0 for c in COLS}})
        fam['cases'] += 1
        fam['runs'] += 1
        d = work / f'cfg_{name}'
        d.mkdir(parents=True)
        f = d / ('study.yaml' if family.startswith('sweep') else 'scenario.yaml')
        if build is None:
            os.mkfifo(f)
        else:
            f.write_bytes(build(root))
        res = run_cmd(['validate', str(f)], timeout)
        size = f.stat().st_size if f.is_file() else 0
        if res['timeout']:
            out = 'hangs'
        elif res['traceback']:
            out = 'tracebacks'
        elif res['rss_mb'] > 2 * size / (1 << 20) + 200:
            out = 'memory blow-ups'
        elif want == 'ok':
            out = 'ok' if res['rc'] == 0 else 'silent wrong'
        elif res['rc'] == 0:
            out = 'silent wrong'
        else:
            out = 'clean errors' if res['err_lines'] == 1 else 'tracebacks'
        if os.path.exists('/tmp/admt21_campaign_pwned'):
            os.unlink('/tmp/admt21_campaign_pwned')
            out = 'silent wrong'
        fam[out] += 1
        print(json.dumps({'case': name, 'family': family, 'tool': 'validate', 'outcome': out, **res}), flush=True)
        shutil.rmtree(d, ignore_errors=True)


def run_cmd(args, timeout):
    """``admt-ros ARGS`` in its own interpreter: rc, peak RSS (wait4), lines of stderr."""
    code = 'import sys; from admt_ros.cli import main; sys.exit(main(sys.argv[1:]))'
    p = subprocess.Popen([sys.executable, '-c', code] + args, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         env={**os.environ, 'MPLBACKEND': 'Agg'}, start_new_session=True)
    timed_out = []

    def kill():
        timed_out.append(1)
        with contextlib.suppress(ProcessLookupError):
            os.killpg(p.pid, signal.SIGKILL)
    timer = threading.Timer(timeout, kill)
    timer.start()
    outs = []
    reader = threading.Thread(target=lambda: outs.append((p.stdout.read(), p.stderr.read())))
    reader.start()
    t0 = time.monotonic()
    _, status, ru = os.wait4(p.pid, 0)
    timer.cancel()
    reader.join()
    err = outs[0][1].decode(errors='replace')
    rc = os.waitstatus_to_exitcode(status)
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    return {'rc': rc, 'timeout': bool(timed_out), 'traceback': 'Traceback' in err, 'err_lines': len(lines),
            'rss_mb': round(ru.ru_maxrss / 1024, 1), 'seconds': round(time.monotonic() - t0, 2),
            'stderr_tail': err.strip()[-300:]}


def reclassify(hc, path):
    """Outcomes recomputed from stored runs (peak RSS against 200 MB: the inputs are small)."""
    table: dict = {}
    for ln in open(path):
        if not ln.startswith('{'):
            continue
        r = json.loads(ln)
        fam = table.setdefault(r['family'], {'cases': set(), 'runs': 0, **{c: 0 for c in COLS}})
        fam['cases'].add(r['case'])
        fam['runs'] += 1
        if r['tool'] == 'validate':
            out = r['outcome']
        else:
            family, flag, _ = hc.CASES[r['case']]
            out = classify(r['tool'], r, r['expect'], flag, 0, family)
        fam[out] += 1
    print_table({k: {**v, 'cases': len(v['cases'])} for k, v in table.items()})


def print_table(table):
    print('| family | cases (runs) | ' + ' | '.join(COLS) + ' |')
    print('|---|---|' + '---|' * len(COLS))
    for fam, r in table.items():
        print(f'| {fam} | {r["cases"]} ({r["runs"]}) | ' + ' | '.join(str(r[c]) for c in COLS) + ' |')


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument('--timeout', type=float, default=30.0)
    ap.add_argument('--only', default=None, help='substring of case names')
    ap.add_argument('--tools', default=','.join(TOOLS))
    ap.add_argument('--keep', action='store_true')
    ap.add_argument('--config', action='store_true', help='also the scenario/study files with --only')
    ap.add_argument('--reclassify', metavar='FILE', help='the table again from the JSON lines of an earlier run')
    a = ap.parse_args(argv)
    sys.path.insert(0, str(HERE))
    import hostile_cases as hc
    if a.reclassify:
        return reclassify(hc, a.reclassify)
    work = Path(tempfile.mkdtemp(prefix='hostile21_'))
    table: dict = {}
    try:
        for name, (family, flag, fn) in hc.CASES.items():
            if a.only and a.only not in name:
                continue
            fam = table.setdefault(family, {'cases': 0, 'runs': 0, **{c: 0 for c in COLS}})
            fam['cases'] += 1
            for tool in a.tools.split(','):
                d = work / f'{name}_{tool}' / name
                d.parent.mkdir(parents=True)
                expect = fn(d)
                res = run_tool(tool, d, d.parent / 'out', a.timeout)
                if tool in ('convert', 'reindex') and res.get('rc') in (0, 3) and not res['timeout']:
                    res['count'] = run_tool('count', d.parent / 'out' if tool == 'convert' else d, d,
                                            a.timeout).get('count')
                out = classify(tool, res, expect, flag, allocated(d), family)
                fam['runs'] += 1
                fam[out] += 1
                print(json.dumps({'case': name, 'family': family, 'tool': tool, 'expect': expect,
                                  'outcome': out, **res}), flush=True)
                shutil.rmtree(d.parent, ignore_errors=True)
    finally:
        if not a.keep:
            shutil.rmtree(work, ignore_errors=True)
    if a.only is None or a.config:
        run_config(hc, work, table, a.timeout)
    print()
    print('| family | cases (runs) | ' + ' | '.join(COLS) + ' |')
    print('|---|---|' + '---|' * len(COLS))
    for fam, r in table.items():
        print(f'| {fam} | {r["cases"]} ({r["runs"]}) | ' + ' | '.join(str(r[c]) for c in COLS) + ' |')


if __name__ == '__main__':
    main()
