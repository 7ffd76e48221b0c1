"""Four-bar benchmark: six cycles with the clearance joint vs real time, beside solve_ivp;
bifurcation sweep throughput on 2 cores. Prints ONE JSON object.

    .venv/bin/python bench/bench_fourbar.py [--quick]
"""
import json
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..'))

from admt_ros.analysis import nonlinear as nl  # noqa: E402
from admt_ros.reproduce import fourbar_sweeps as fs  # noqa: E402
from admt_ros.core.sim import simulate  # noqa: E402
from admt_ros.models.fourbar import FourBarPlant  # noqa: E402
from admt_ros.models.fourbar_scipy import run_solve_ivp  # noqa: E402

SIM = 5.16


def best_of(fn, n):
    best, out = float('inf'), None
    for _ in range(n):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main():
    quick = '--quick' in sys.argv
    t0 = time.perf_counter()
    FourBarPlant(configuration='clearance').run(0.01)      # load / compile the numba cache
    warm = time.perf_counter() - t0
    res = {'simulated_s': SIM, 'numba_load_or_compile_s': warm}
    for case in ('clearance', 'clearance_compliant'):
        m = FourBarPlant(configuration=case)
        w_run, r = best_of(lambda: m.run(SIM), 3)
        w_step, s = best_of(lambda: simulate(m, duration=SIM, dt=1e-3), 1 if quick else 2)
        w_ivp, ivp = best_of(lambda: run_solve_ivp(FourBarPlant(configuration=case), SIM), 1)
        res[case] = {
            'compiled_run_wall_s': w_run,
            'compiled_run_real_time_factor': SIM / w_run,
            'lockstep_step_wall_s': w_step,          # core.sim.simulate: one model.step per 1 ms (as the node)
            'lockstep_real_time_factor': SIM / w_step,
            'solve_ivp_wall_s': w_ivp,
            'solve_ivp_real_time_factor': SIM / w_ivp,
            'speedup_vs_solve_ivp': w_ivp / w_run,
            'impacts_ours': int(r['state'][8]), 'impacts_solve_ivp': ivp['impacts'],
            'max_force_ours_n': float(r['state'][16]), 'max_force_solve_ivp_n': ivp['max_force'],
            'solve_ivp_nfev': ivp['nfev'],
        }
    vals = list(np.linspace(1e-4, 8e-4, 8 if quick else 16))
    cycles = 12 if quick else 30
    sweep = {}
    load0 = os.getloadavg()[0]
    for w in (1, 2):
        t0 = time.perf_counter()
        c0 = time.process_time()
        b = fs.bifurcation('clearance', vals, {'configuration': 'clearance'}, cycles, 5, workers=w, progress=False)
        sweep[f'workers_{w}'] = time.perf_counter() - t0
        sweep[f'cpu_{w}'] = time.process_time() - c0
    sim_total = len(vals) * cycles * 60.0 / 70.0
    res['bifurcation_sweep'] = {
        'parameter': 'clearance', 'values': len(vals), 'cycles_per_run': cycles,
        'simulated_s_total': sim_total, 'wall_s_1_core': sweep['workers_1'], 'wall_s_2_cores': sweep['workers_2'],
        'runs_per_s_2_cores': len(vals) / sweep['workers_2'],
        'simulated_s_per_wall_s_2_cores': sim_total / sweep['workers_2'],
        'parallel_speedup': sweep['workers_1'] / sweep['workers_2'], 'cpu_count': os.cpu_count(),
        # serial CPU time vs wall time shows how much of a core this process got: when other jobs
        # load the machine beyond its cores, the 2-process speed-up cannot show
        'cpu_s_1_core': sweep['cpu_1'], 'cpu_share_of_serial_run': sweep['cpu_1'] / sweep['workers_1'],
        'load_average_1min_before': load0, 'load_average_1min_at_end': os.getloadavg()[0],
        'distinct_poincare_points': b['distinct']}
    res['goal_at_least_real_time'] = bool(res['clearance']['lockstep_real_time_factor'] >= 1.0)
    print(json.dumps(res, indent=2))


if __name__ == '__main__':
    main()
