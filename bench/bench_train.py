"""Train plant benchmark (prints one JSON object).

* real-time factor of the passenger model at 100 m/s (class 5, dt = 2 ms = 500 Hz IMUs):
  the compiled block path used by `reproduce train`, the generic per-step path
  (core.sim.simulate -> TrainPlant.step, what the plant node runs), and a baseline in the
  same process: the same exact discretisation stepped by a numpy matrix-vector loop;
* the freight model (friction wedges, 4 sub-steps per 2 ms) on the block path;
* wall time of the whole parametric grid (64 cells, 40 s records) on all cores.

Usage: .venv/bin/python bench/bench_train.py [--no-grid]
"""
import json
import os
import sys
import time

import numpy as np


def rtf_block(plant, sim_s):
    plant.simulate_fast(0.2)                       # numba compile / cache load
    t0 = time.perf_counter()
    plant.simulate_fast(sim_s)
    return sim_s / (time.perf_counter() - t0)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    from admt_ros.core.sim import simulate
    from admt_ros.models.train import TrainPlant
    out = {'bench': 'train', 'cores': os.cpu_count()}
    p = TrainPlant(vehicle='passenger', speed=100.0, track_class=5)
    out['passenger_100ms_block_rtf'] = rtf_block(p, 120.0)
    t0 = time.perf_counter()
    simulate(p, duration=10.0, dt=0.002)
    out['passenger_100ms_step_path_rtf'] = 10.0 / (time.perf_counter() - t0)
    # baseline: the same discrete matrices, numpy matvec per step (no compiled loop)
    d = p.ss.discretise(0.002)
    n_steps = 5000
    t = np.arange(n_steps + 1) * 0.002
    W = p.excitation(t)
    x = np.zeros(2 * p.n)
    t0 = time.perf_counter()
    for k in range(n_steps):
        x = d.Phi @ x + d.P0 @ W[k] + d.P1 @ (W[k + 1] - W[k])
    out['passenger_100ms_numpy_loop_rtf'] = n_steps * 0.002 / (time.perf_counter() - t0)
    out['block_vs_numpy_loop_speedup'] = out['passenger_100ms_block_rtf'] / out['passenger_100ms_numpy_loop_rtf']
    out['goal_rtf'] = 50.0
    out['block_meets_goal'] = out['passenger_100ms_block_rtf'] >= 50.0
    out['step_path_meets_goal'] = out['passenger_100ms_step_path_rtf'] >= 50.0
    f = TrainPlant(vehicle='freight', speed=30.0, track_class=5)
    out['freight_30ms_block_rtf'] = rtf_block(f, 40.0)
    out['freight_substeps_per_dt'] = f.ss.discretise(0.002).n_sub
    if '--no-grid' not in argv:
        from admt_ros.reproduce import train as rt
        cells = [(tr, c, v) for tr in ('passenger', 'freight') for c in rt.CLASSES for v in rt.SPEEDS[tr]]
        t0 = time.perf_counter()
        rt.run_grid(cells, duration=40.0, workers=os.cpu_count() or 1, progress=False)
        out['grid_cells'] = len(cells)
        out['grid_record_s'] = 40.0
        out['grid_wall_s'] = time.perf_counter() - t0
        out['grid_workers'] = os.cpu_count()
    print(json.dumps(out))


if __name__ == '__main__':
    main()
