"""Measure the wall time of every command the README shows, cold and warm; write docs/timings.json.

    .venv/bin/python docs/scripts/timings.py [--only TEXT ...] [--warm-only] [--timeout S]

The commands are read from the README's sources (docs/readme/*.md: every line of a code block
that starts with `admt-ros` or `make demo`, and every inline `admt-ros ...` span), so a command
added there is timed on the next run and `test/test_docs.py` fails until it is. Each pass runs
them in README order in a scratch folder (with `bags/` linked, so the sample bags resolve and
`out/` stays out of the repository); `replay` publishes into a domain held from the harness's
lock pool, `run` picks its own:

* cold: an empty numba cache ($NUMBA_CACHE_DIR in the scratch folder): every kernel compiles,
  as on a first run after installing;
* warm: the same commands again with that cache filled: what every later run costs.

Wall time (what a user waits), not CPU time. The machine's load average and core count are
recorded beside the numbers; on a shared machine the figures are upper bounds, and the README
says under what load they were taken. `docs/scripts/build_readme.py` turns the JSON into the
README's timing table. Commands that cannot be timed here (a Dask cluster, the test suite, a
server on a fixed port) are listed in NOT_TIMED with the reason the table prints.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / 'docs' / 'timings.json'
BIN = Path(sys.executable).parent

# command (as the README writes it, comment stripped) -> why it is not timed here
NOT_TIMED = {
    'make test': 'the whole test suite (from nothing: the figures above the table)',
    'admt-ros sweep continuum_smbsc_gains --out out/gains --scheduler tcp://HOST:8786': 'needs a Dask cluster',
}
NOT_TIMED_PATTERNS = {
    r'--foxglove': 'serves a Foxglove WebSocket on port 8765, which other work on the timing machine uses',
}
# a README command standing for another one
ALIAS = {'make demo': 'admt-ros reproduce continuum --json out/continuum.json --plots out/plots'}


def readme_commands() -> list[str]:
    """Every command the README shows, in README order (docs/readme/*.md, as build_readme orders them)."""
    sys.path.insert(0, str(Path(__file__).parent))
    import build_readme
    names = [n for n in build_readme.ORDER if (ROOT / 'docs' / 'readme' / f'{n}.md').exists()]
    names += sorted(p.stem for p in (ROOT / 'docs' / 'readme').glob('*.md') if p.stem not in names)
    out: list[str] = []
    for n in names:
        text = (ROOT / 'docs' / 'readme' / f'{n}.md').read_text()
        for block in re.findall(r'```(?:bash|sh)?\n(.*?)```', text, re.S):
            joined = re.sub(r'\\\n\s*', ' ', block)          # continuation lines
            for line in joined.splitlines():
                cmd = line.split('  #')[0].split(' # ')[0].strip()
                if cmd.startswith(('admt-ros ', 'make demo', 'make test')):
                    out.append(cmd)
        prose = re.sub(r'```.*?```', '', text, flags=re.S)
        out += [c.strip() for c in re.findall(r'`(admt-ros [^`]+)`', prose) if len(c.split()) >= 3 and not
                re.search(r'\.\.\.|NAME|DIR|FILE|BAG|PATH|\[', c)]
    return list(dict.fromkeys(out))


def not_timed(cmd: str) -> str | None:
    if cmd in NOT_TIMED:
        return NOT_TIMED[cmd]
    for pat, why in NOT_TIMED_PATTERNS.items():
        if re.search(pat, cmd):
            return why
    return None


def _scratch(d: Path) -> Path:
    d.mkdir()
    (d / 'bags').symlink_to(ROOT / 'bags')
    return d


def run_pass(cmds, scratch: Path, cache: Path, env: dict, timeout: float, done=None) -> dict:
    """Run the commands in order; ``done(cmd, result)`` after each (the JSON is saved as it goes,
    so an interrupted measurement keeps what it measured)."""
    res = {}
    for cmd in cmds:
        real = ALIAS.get(cmd, cmd)
        shell = ' && '.join(f'{BIN}/' + part.strip() for part in real.split('&&'))
        e = dict(env, NUMBA_CACHE_DIR=str(cache))
        if ' replay ' not in f' {real} ':
            # `run` picks a free domain from the harness pool itself (the one we hold is refused)
            e.pop('ROS_DOMAIN_ID', None)
        print(f'  {cmd}', flush=True)
        load = round(os.getloadavg()[0], 1)
        t0 = time.perf_counter()
        try:
            p = subprocess.run(shell, shell=True, cwd=scratch, env=e, stdout=subprocess.DEVNULL,
                               stderr=subprocess.PIPE, text=True, timeout=timeout)
            rc, tail = p.returncode, (p.stderr.strip().splitlines() or [''])[-1][:200]
        except subprocess.TimeoutExpired:
            rc, tail = None, f'timed out after {timeout:g} s'
        dt = time.perf_counter() - t0
        res[cmd] = {'wall_s': round(dt, 1), 'exit': rc, 'load': load, **({'stderr_tail': tail} if rc not in (0,) else {})}
        print(f'    {dt:.1f} s, exit {rc}', flush=True)
        if done is not None:
            done(cmd, res[cmd])
    return res


def main(argv=None) -> int:
    global OUT
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--only', nargs='+', metavar='TEXT', help='only commands containing one of these texts '
                    '(the others keep their previous figures)')
    ap.add_argument('--warm-only', action='store_true', help='skip the cold pass (keep the previous cold figures)')
    ap.add_argument('--cold-only', action='store_true', help='skip the warm pass (keep the previous warm figures; '
                    'for the long reproductions, where the compile time is a small part)')
    ap.add_argument('--timeout', type=float, default=1800.0, help='per command [s] (default 1800)')
    ap.add_argument('--out', type=Path, default=None, help='JSON to update (default docs/timings.json); '
                    '--merge FILE adds another run\'s figures to it')
    ap.add_argument('--merge', type=Path, nargs='+', metavar='FILE', help='merge these JSON files into --out and stop')
    args = ap.parse_args(argv)
    OUT = args.out or OUT
    if args.merge:
        doc = json.loads(OUT.read_text()) if OUT.exists() else {'commands': {}}
        for f in args.merge:
            other = json.loads(Path(f).read_text())
            for c, e in other.get('commands', {}).items():
                doc['commands'].setdefault(c, {}).update(e)
        cmds = readme_commands()
        doc['commands'] = {c: doc['commands'][c] for c in cmds if c in doc['commands']}
        doc['not_timed'] = {c: not_timed(c) for c in cmds if not_timed(c)}
        OUT.write_text(json.dumps(doc, indent=2, ensure_ascii=False) + '\n')
        print(f'merged {len(args.merge)} file(s) into {OUT}')
        return 0
    cmds = readme_commands()
    timed = [c for c in cmds if not not_timed(c)]
    if args.only:
        timed = [c for c in timed if any(t in c for t in args.only)]
    old = json.loads(OUT.read_text()) if OUT.exists() else {}
    doc = {'commands': dict(old.get('commands', {}))}
    if 'fresh_clone' in old:       # measured by hand from a fresh clone (see build_readme._fresh_clone)
        doc['fresh_clone'] = old['fresh_clone']
    t_start = time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())
    load0 = os.getloadavg()

    def save(name=None, cmd=None, r=None):
        if cmd is not None:
            e = dict(doc['commands'].get(cmd, {}))
            e.update({f'{name}_s': r['wall_s'], f'{name}_exit': r['exit'],
                      f'{name}_load': r['load'],          # 1-min load average when it started
                      'date': t_start})
            if r.get('stderr_tail'):
                e[f'{name}_stderr_tail'] = r['stderr_tail']
            else:
                e.pop(f'{name}_stderr_tail', None)
            doc['commands'][cmd] = e
        out = dict(doc)
        out['commands'] = {c: doc['commands'][c] for c in cmds if c in doc['commands']}   # README order, no stale
        out['not_timed'] = {c: not_timed(c) for c in cmds if not_timed(c)}
        out.pop('note', None)        # a note on an earlier measurement (e.g. its load) does not carry over
        out['aliases'] = {k: v for k, v in ALIAS.items() if k in cmds}
        out['measured'] = {'date': t_start, 'cores': os.cpu_count(),
                           'load_average_before': [round(x, 1) for x in load0],
                           'load_average_now': [round(x, 1) for x in os.getloadavg()], 'only': args.only or []}
        OUT.write_text(json.dumps(out, indent=2, ensure_ascii=False) + '\n')

    from admt_ros.harness import ros_domain
    with ros_domain() as dom, tempfile.TemporaryDirectory(prefix='admt_timings_') as tmp:
        env = dict(os.environ, ROS_DOMAIN_ID=str(dom), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', MPLBACKEND='Agg',
                   PATH=f'{BIN}{os.pathsep}{os.environ.get("PATH", "")}')
        cache = Path(tmp) / 'numba_cache'
        for name in (['warm'] if args.warm_only else ['cold'] if args.cold_only else ['cold', 'warm']):
            if name == 'warm' and args.warm_only:        # fill the cache first, untimed
                print('warming the numba cache (untimed pass)', flush=True)
                run_pass(timed, _scratch(Path(tmp) / 'prewarm'), cache, env, args.timeout)
            scratch = _scratch(Path(tmp) / name)
            print(f'{name} pass ({len(timed)} commands)', flush=True)
            run_pass(timed, scratch, cache, env, args.timeout, done=lambda c, r, n=name: save(n, c, r))
    save()
    print(f'wrote {OUT}; now run docs/scripts/build_readme.py')
    return 0


if __name__ == '__main__':
    sys.exit(main())
