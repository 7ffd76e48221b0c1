"""What the Foxglove live view costs the graph (issue 22): prints one JSON object.

The continuum SMBSC scenario as its node processes (the harness observing /diagnostics only),
with and without ``--foxglove`` and one connected client (Foxglove's own protocol client,
test/js/client.js under node) subscribed to every topic of the graph and the frame transforms:

* ``realtime``: the plant's real-time factor (its own, first to last step) and its late and
  held steps, ``--duration`` s of ``--time-mode realtime``;
* ``lockstep``: the plant's steps/s (as fast as the controller answers), the same duration;

each interleaved (without, with, without, ...), ``--reps`` times, best of N (start-up apart:
the plant counts from its first step), with the view's own counts (forwarded, dropped), what
the client received, and the CPU time of every process of the run (nodes, view, client;
start-up included), whose difference with and without is what the view costs the machine. The machine load (1-minute load average) is reported before and
after; on 2 shared cores the figures move with it.

    .venv/bin/python bench/bench_foxglove.py [--reps 3] [--duration 3] [--rate HZ] [--modes realtime,lockstep]

The client only counts what it receives (no printing per message), as the Foxglove app would
render it elsewhere; it runs on the same two cores as the graph.
"""
from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))
SCENARIO = 'continuum_circle_smbsc'
NS = '/continuum'
TOPICS = [f'{NS}/{t}' for t in ('joint_states', 'effort_command', 'reference', 'end_effector',
                                 'end_effector_reference', 'markers', 'frame_transforms')] + ['/diagnostics', '/clock']


def _load():
    with open('/proc/loadavg') as f:
        return float(f.read().split()[0])


def _free_port():
    s = socket.socket()
    s.bind(('127.0.0.1', 0))
    p = s.getsockname()[1]
    s.close()
    return p


def _client(port, out):
    plan = Path(tempfile.mkdtemp(prefix='fox_bench_')) / 'plan.json'
    plan.write_text(json.dumps([{'op': 'subscribe', 'topics': TOPICS}, {'op': 'wait_close', 'timeout': 600}]))
    p = subprocess.run(['node', str(ROOT / 'test' / 'js' / 'client.js'), f'ws://127.0.0.1:{port}', str(plan), '120',
                        'quiet'],
                       capture_output=True, text=True, timeout=900)
    done = [json.loads(x) for x in p.stdout.splitlines() if x.startswith('{"ev":"done"')]
    out['client_messages'] = sum(done[0]['counts'].values()) if done else None
    out['client_error'] = None if done else (p.stdout + p.stderr)[-300:]


def one(mode, duration, view, rate, reliable=True):
    from admt_ros.harness import run_scenario
    fox = None
    got = {}
    th = None
    if view:
        port = _free_port()
        fox = {'port': port, 'rate': float(rate), 'reliable': bool(reliable)}
        th = threading.Thread(target=_client, args=(port, got))
        th.start()
    import resource
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    try:
        res = run_scenario(SCENARIO, mode='subprocess', duration=duration, time_mode=mode, collect='diagnostics',
                           foxglove=fox)
    finally:
        if th is not None:
            th.join(timeout=120)
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    ps = res.plant_stats
    row = {'cpu_s_all_processes': (r1.ru_utime + r1.ru_stime) - (r0.ru_utime + r0.ru_stime),'steps': ps.get('steps'), 'steps_per_s': ps.get('steps_per_s'), 'real_time_factor': ps.get('real_time_factor'),
           'late_steps': ps.get('late_steps'), 'held_commands': ps.get('held_commands')}
    if view:
        v = res.viewer_stats
        row.update(forwarded=v.get('forwarded'), dropped=v.get('dropped'), decimated=v.get('decimated'),
                   clients=v.get('clients_total'), **got)
    return row


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--reps', type=int, default=3)
    ap.add_argument('--duration', type=float, default=3.0)
    ap.add_argument('--rate', type=float, default=0.0, help='--foxglove-rate of the view (0: every message)')
    ap.add_argument('--modes', default='realtime,lockstep', help='time modes, comma-separated')
    ap.add_argument('--best-effort', action='store_true', help='the view subscribes best effort (default reliable)')
    a = ap.parse_args()
    if not (ROOT / 'test' / 'js' / 'node_modules' / '@foxglove' / 'ws-protocol').is_dir():
        print(json.dumps({'skipped': 'test/js/node_modules has no @foxglove/ws-protocol (make node-deps)'}))
        return 0
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    out = {'scenario': SCENARIO, 'duration_s': a.duration, 'reps': a.reps, 'view_rate_hz': a.rate,
           'view_reliable': not a.best_effort,
           'load_before': _load()}
    for mode, key in (('realtime', 'real_time_factor'), ('lockstep', 'steps_per_s')):
        if mode not in a.modes.split(','):
            continue
        rows = {'without_view': [], 'with_view_and_client': []}
        for _ in range(a.reps):                              # interleaved
            rows['without_view'].append(one(mode, a.duration, False, a.rate))
            rows['with_view_and_client'].append(one(mode, a.duration, True, a.rate, not a.best_effort))
        best = {k: max((r[key] for r in v if r[key] is not None), default=None) for k, v in rows.items()}
        out[mode] = {'figure': key, 'best': best,
                     'ratio_with_to_without': (best['with_view_and_client'] / best['without_view']
                                               if best['without_view'] and best['with_view_and_client'] else None),
                     'runs': rows}
    out['load_after'] = _load()
    print(json.dumps(out, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
