"""`admt-ros run SCENARIO`: run a scenario as a ROS graph (no launch files needed)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def add_arguments(p):
    p.add_argument('scenario', help='scenario name in config/scenarios/ or a path to a scenario YAML')
    p.add_argument('--duration', type=float, help='override the scenario duration [s]')
    p.add_argument('--dt', type=float, help='override the control period [s]')
    p.add_argument('--mode', choices=('subprocess', 'inprocess'), default='subprocess',
                   help='each node its own process (default), or all nodes in this process')
    p.add_argument('--time-mode', choices=('lockstep', 'realtime'), help='override the time mode')
    p.add_argument('--record', metavar='DIR', help='record every topic of the graph to a rosbag2/MCAP bag in DIR')
    p.add_argument('--compare-batch', action='store_true', help='also run the batch path and report the largest difference')
    p.add_argument('--json', metavar='PATH', help='write a summary as JSON')
    p.add_argument('--domain-id', type=int, default=None,
                   help='ROS_DOMAIN_ID of the graph (default: $ROS_DOMAIN_ID if set, else a free one); '
                        'discovery stays on localhost')


def run(args) -> int:
    from .core import scenario as scn
    from .harness import run_scenario
    import os
    import sys
    s = scn.load(args.scenario)
    dom = args.domain_id if args.domain_id is not None else (
        int(os.environ['ROS_DOMAIN_ID']) if os.environ.get('ROS_DOMAIN_ID', '').isdigit() else None)
    try:
        res = run_scenario(s, mode=args.mode, duration=args.duration, dt=args.dt, record_dir=args.record,
                           time_mode=args.time_mode, domain_id=dom)
    except (RuntimeError, TimeoutError) as exc:
        print(f'admt-ros run: error: {exc}', file=sys.stderr)
        return 1
    sig = res.signals
    n = len(sig)
    summary = {'scenario': s.name, 'mode': args.mode, 'time_mode': args.time_mode or s.mode, 'samples': n,
               'sim_time_s': float(sig.t[-1]) if n else 0.0, 'wall_time_s': res.wall_time_s,
               'steps_per_s': (n - 1) / res.wall_time_s if n > 1 and res.wall_time_s > 0 else None,
               'plant_error': res.plant_error, 'returncodes': res.returncodes,
               'topics': {t: len(v) for t, v in res.messages.items()}}
    if sig.q_ref is not None and n:
        summary['joint_mse'] = [float(v) for v in np.nanmean((sig.q - sig.q_ref) ** 2, axis=0)]
    if args.compare_batch:
        b = scn.run_batch(s.with_overrides(duration=args.duration, dt=args.dt))
        m = min(len(b), n)
        summary['max_abs_diff_vs_batch'] = {'q': float(np.max(np.abs(sig.q[:m] - b.q[:m]))),
                                            'u': float(np.nanmax(np.abs(sig.u[:m] - b.u[:m]))) if sig.u.size else 0.0}
    for k, v in summary.items():
        print(f'{k}: {v}')
    if args.record:
        print(f'recorded to {args.record}')
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(summary, indent=2, default=str))
    return 0 if res.plant_error is None else 3
