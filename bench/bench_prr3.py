"""Benchmarks of the 3PRR plant and the Mamdani fuzzy controller (prints one JSON object).

* one fuzzy evaluation for the three sliders (MamdaniFuzzy.compute) beside scikit-fuzzy's
  ControlSystemSimulation on the same inputs (three computes, one per joint), same
  sets/rules/universe, in this process; ratio (goal >= 50x);
* batch real-time factor of the 3PRR closed loop at 1 kHz (fuzzy, SMBSC, FL on the
  rehabilitation scenario), and the plant step alone.

Run: .venv/bin/python bench/bench_prr3.py
"""
from __future__ import annotations

import json
import platform
import time
import warnings

import numpy as np


def best_of(fn, n, repeat=5):
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t) / n)
    return best


def bench_fuzzy():
    from admt_ros.control.fuzzy import RULES, SIG_IN, SIG_OUT, MamdaniFuzzy
    from admt_ros.core.interfaces import RefSample
    c = MamdaniFuzzy(3, e_gain=[100.0], de_gain=[1.0], u_gain=[1.0])
    ref = RefSample(np.zeros(3), np.zeros(3), np.zeros(3))
    e = np.array([0.0031, -0.0047, 0.0012])       # normalised 0.31, -0.47, 0.12
    ed = np.array([0.21, 0.05, -0.33])
    ours = best_of(lambda: c.compute(0.0, e, ed, ref), 2000)
    u_ours = c.compute(0.0, e, ed, ref)
    out = {'ours_us': ours * 1e6}
    try:
        import skfuzzy as fuzz
        from skfuzzy import control as ctrl
    except ImportError as exc:  # pragma: no cover
        out['skfuzzy'] = f'unavailable: {exc}'
        return out
    uni = np.linspace(-1.0, 1.0, 201)
    E = ctrl.Antecedent(uni, 'e')
    DE = ctrl.Antecedent(uni, 'de')
    U = ctrl.Consequent(uni, 'u', defuzzify_method='centroid')
    for k, cc in zip(range(-2, 3), np.linspace(-1, 1, 5)):
        E[str(k)] = fuzz.gaussmf(uni, cc, SIG_IN)
        DE[str(k)] = fuzz.gaussmf(uni, cc, SIG_IN)
    for k, cc in zip(range(-4, 5), np.linspace(-1, 1, 9)):
        U[str(k)] = fuzz.gaussmf(uni, cc, SIG_OUT)
    rules = [ctrl.Rule(E[str(i)] & DE[str(j)], U[str(RULES[i + 2, j + 2])]) for i in range(-2, 3) for j in range(-2, 3)]
    # cache=False: skfuzzy otherwise memoises repeated inputs and the loop would time a dict look-up
    sim = ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules), cache=False)
    x1, x2 = 100.0 * e, 1.0 * ed

    def sk():
        res = np.empty(3)
        for j in range(3):
            sim.input['e'] = x1[j]
            sim.input['de'] = x2[j]
            sim.compute()
            res[j] = sim.output['u']
        return res
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        u_sk = sk()
        t_sk = best_of(sk, 20, repeat=3)
    out.update({'skfuzzy_us': t_sk * 1e6, 'speedup': t_sk / ours, 'goal_speedup': 50.0,
                'max_abs_difference': float(np.max(np.abs(u_ours - u_sk)))})
    return out


def bench_closed_loop(duration=4.0):
    from admt_ros.core import scenario as scn
    from admt_ros.core.sim import simulate
    out = {}
    for c in ('fuzzy', 'smbsc', 'fl'):
        s = scn.load(f'prr3_rehab_{c}').with_overrides(duration=duration)
        plant, ctrl, ref = scn.build(s)
        simulate(plant, ctrl, ref, duration=0.05, dt=s.dt)    # warm-up (numba cache load)
        t = time.perf_counter()
        res = simulate(plant, ctrl, ref, duration=s.duration, dt=s.dt)
        wall = time.perf_counter() - t
        assert res.error is None, res.error
        out[c] = {'sim_time_s': duration, 'wall_s': wall, 'real_time_factor': duration / wall,
                  'us_per_control_step': wall / (len(res.t) - 1) * 1e6}
    from admt_ros.models.prr3 import Prr3Robot
    r = Prr3Robot()
    x = r.initial_state()
    u = np.array([12.0, 16.0, -3.0])
    out['plant_step_us'] = best_of(lambda: r.step(0.0, x, u, 1e-3), 500) * 1e6
    return out


def main():
    t0 = time.perf_counter()
    from admt_ros.models.prr3 import Prr3Robot
    Prr3Robot().step(0.0, Prr3Robot().initial_state(), np.zeros(3), 1e-3)
    warm = time.perf_counter() - t0
    res = {'benchmark': 'prr3', 'python': platform.python_version(), 'machine': platform.machine(),
           'import_and_numba_load_s': warm, 'fuzzy_eval_3_joints': bench_fuzzy(),
           'closed_loop_1khz': bench_closed_loop()}
    print(json.dumps(res, indent=2))


if __name__ == '__main__':
    main()
