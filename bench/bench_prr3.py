"""Benchmarks of the 3PRR plant and the Mamdani fuzzy controller (prints one JSON object).

* one fuzzy evaluation for the three sliders (MamdaniFuzzy.compute) with the compiled engine
  (the default) and the numpy reference, beside scikit-fuzzy's ControlSystemSimulation and
  simpful's Mamdani inference on the same inputs (three evaluations, one per joint), same
  sets/rules/universe, in this process, interleaved, best of N: µs per call (wall and CPU) and
  the ratios (goal: scikit-fuzzy >= 2000x the compiled engine);
* batch real-time factor of the 3PRR closed loop at 1 kHz (fuzzy, SMBSC, FL on the
  rehabilitation scenario), and the plant step alone;
* the per-call cost of the compiled per-step path against the Python path it replaced (kept as
  the reference the tests compare with): Prr3Robot.step vs step_reference, outputs vs
  outputs_reference, RehabReference.__call__ vs call_reference, Prr3JointDynamics.mass_and_bias
  vs mass_and_bias_reference; wall and CPU µs per call,
  interleaved, best of N rounds; the first calls (numba cache load, or compile when cold)
  reported apart.

Run: .venv/bin/python bench/bench_prr3.py [--sections per_call fuzzy closed_loop]
"""
from __future__ import annotations

import json
import os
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


def _skfuzzy_sim():
    import skfuzzy as fuzz
    from skfuzzy import control as ctrl

    from admt_ros.control.fuzzy import RULES, SIG_IN, SIG_OUT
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

    def run(x1, x2):
        res = np.empty(len(x1))
        for j in range(len(x1)):
            sim.input['e'] = x1[j]
            sim.input['de'] = x2[j]
            sim.compute()
            res[j] = sim.output['u']
        return res
    return run


def _simpful_system():
    import contextlib
    import io

    import simpful as sf

    from admt_ros.control.fuzzy import RULES, SIG_IN, SIG_OUT
    with contextlib.redirect_stdout(io.StringIO()):         # simpful prints a banner
        FS = sf.FuzzySystem(show_banner=False, verbose=False)
    name = {k: ('m' if k < 0 else 'p') + str(abs(k)) for k in range(-4, 5)}
    for v in ('e', 'de'):
        FS.add_linguistic_variable(v, sf.LinguisticVariable(
            [sf.GaussianFuzzySet(c, SIG_IN, name[k]) for k, c in zip(range(-2, 3), np.linspace(-1, 1, 5))],
            universe_of_discourse=[-1.0, 1.0]))
    FS.add_linguistic_variable('u', sf.LinguisticVariable(
        [sf.GaussianFuzzySet(c, SIG_OUT, name[k]) for k, c in zip(range(-4, 5), np.linspace(-1, 1, 9))],
        universe_of_discourse=[-1.0, 1.0]))
    FS.add_rules([f'IF (e IS {name[i]}) AND (de IS {name[j]}) THEN (u IS {name[int(RULES[i + 2, j + 2])]})'
                  for i in range(-2, 3) for j in range(-2, 3)])

    def run(x1, x2):
        res = np.empty(len(x1))
        for j in range(len(x1)):
            FS.set_variable('e', float(x1[j]), verbose=False)
            FS.set_variable('de', float(x2[j]), verbose=False)
            res[j] = FS.Mamdani_inference(['u'], subdivisions=200, ignore_warnings=True)['u']
        return res
    return run


def bench_fuzzy(rounds=5):
    """One evaluation of the law for the three sliders, each engine timed in turn in every round
    (interleaved), best of ``rounds``: wall and CPU µs per call, and the ratios to the compiled engine."""
    from admt_ros.control.fuzzy import MamdaniFuzzy
    from admt_ros.core.interfaces import RefSample
    c = MamdaniFuzzy(3, e_gain=[100.0], de_gain=[1.0], u_gain=[1.0])
    cn = MamdaniFuzzy(3, e_gain=[100.0], de_gain=[1.0], u_gain=[1.0], engine='numpy')
    ref = RefSample(np.zeros(3), np.zeros(3), np.zeros(3))
    e = np.array([0.0031, -0.0047, 0.0012])       # normalised 0.31, -0.47, 0.12
    ed = np.array([0.21, 0.05, -0.33])
    x1, x2 = 100.0 * e, 1.0 * ed
    engines = {'compiled': (lambda: c.compute(0.0, e, ed, ref), 5000),
               'numpy': (lambda: cn.compute(0.0, e, ed, ref), 500)}
    out = {}
    for name, make, n in (('skfuzzy', _skfuzzy_sim, 5), ('simpful', _simpful_system, 5)):
        try:
            run = make()
        except ImportError as exc:  # pragma: no cover
            out[name] = f'unavailable: {exc}'
            continue
        engines[name] = ((lambda run=run: run(x1, x2)), n)
    u = {name: np.asarray(fn(), float) for name, (fn, _) in engines.items()}
    wall = {k: np.inf for k in engines}
    cpu = {k: np.inf for k in engines}
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        for _ in range(rounds):
            for name, (fn, n) in engines.items():
                t, p = time.perf_counter(), time.process_time()
                for _ in range(n):
                    fn()
                wall[name] = min(wall[name], (time.perf_counter() - t) / n)
                cpu[name] = min(cpu[name], (time.process_time() - p) / n)
    for name in engines:
        out[name] = {'us_per_call': wall[name] * 1e6, 'cpu_us_per_call': cpu[name] * 1e6,
                     'max_abs_difference_to_compiled': float(np.max(np.abs(u[name] - u['compiled'])))}
    for name in engines:
        if name != 'compiled':
            out[f'{name}_over_compiled'] = wall[name] / wall['compiled']
    out.update({'rounds': rounds, 'goal_skfuzzy_over_compiled': 2000.0,
                'note': 'simpful samples the output universe at 200 subdivisions and does not refine it at the '
                        'cuts, hence its small difference'})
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


def bench_per_call(rounds=7, n=400):
    """Compiled per-step path against the Python reference path, one after the other in every
    round (interleaved), best of ``rounds``. The steps follow a chain from the initial state held
    by the static slider forces (each step starts from the previous result, as in the plant node;
    the chain restarts every ``n`` steps), so the signature memo is used as in a run."""
    first = {}
    t = time.perf_counter()
    from admt_ros.models.prr3 import Prr3Robot, RehabReference
    first['import_s'] = time.perf_counter() - t
    t = time.perf_counter()
    r = Prr3Robot()
    first['construct_s (loads K.inverse_kinematics)'] = time.perf_counter() - t
    x0 = r.initial_state()
    _, _, rhs = r.reduced_model(x0[:12], np.zeros(3))
    u = -rhs                      # the static slider forces that hold the initial pose
    ref = RehabReference(r)
    jd, jd_py = r.joint_dynamics(), r.joint_dynamics()
    calls = {'step': lambda x, k: r.step(k * 1e-3, x, u, 1e-3),
             'step_reference': lambda x, k: r.step_reference(k * 1e-3, x, u, 1e-3),
             'outputs': lambda x, k: (r.outputs(k * 1e-3, x), x)[1],
             'outputs_reference': lambda x, k: (r.outputs_reference(k * 1e-3, x), x)[1],
             'reference': lambda x, k: (ref(k * 1e-3), x)[1],
             'reference_python': lambda x, k: (ref.call_reference(k * 1e-3), x)[1],
             # the SMBSC / FL model: FK warm-started at the last call, then S^T M S and the bias
             'mass_and_bias': lambda x, k: (jd.mass_and_bias(x[9:12], x[12:]), x)[1],
             'mass_and_bias_reference': lambda x, k: (jd_py.mass_and_bias_reference(x[9:12], x[12:]), x)[1]}
    for name, fn in calls.items():            # first call of each, apart (cache load or compile)
        t = time.perf_counter()
        fn(x0.copy(), 0)
        first[name + '_s'] = time.perf_counter() - t
    wall = {k: np.inf for k in calls}
    cpu = {k: np.inf for k in calls}
    for _ in range(rounds):
        for name, fn in calls.items():
            x = x0.copy()
            t, p = time.perf_counter(), time.process_time()
            for k in range(n):
                x = fn(x, k)
            wall[name] = min(wall[name], (time.perf_counter() - t) / n)
            cpu[name] = min(cpu[name], (time.process_time() - p) / n)
    # the RK4 alone, the floor of a step
    q, v = x0[:12].copy(), x0[12:].copy()
    from admt_ros.models import prr3_kernels as K
    rk = np.inf
    for _ in range(rounds):
        p = time.process_time()
        for _ in range(n):
            K.rk4_steps(q, v, u, r._zero3, 0.0, r.prm, 1e-3, 1, r.params['projection_tol'])
        rk = min(rk, (time.process_time() - p) / n)
    out = {name: {'us_per_call': wall[name] * 1e6, 'cpu_us_per_call': cpu[name] * 1e6} for name in calls}
    for new, old in (('step', 'step_reference'), ('outputs', 'outputs_reference'), ('reference', 'reference_python'),
                     ('mass_and_bias', 'mass_and_bias_reference')):
        out[f'{old}_over_{new}'] = cpu[old] / cpu[new]
    out.update({'rk4_steps_alone_cpu_us': rk * 1e6, 'first_call_s': first, 'rounds': rounds, 'calls_per_round': n,
                'load_average_1_5_15': list(os.getloadavg())})
    return out


def main(argv=None):
    import argparse
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--sections', nargs='+', choices=('per_call', 'fuzzy', 'closed_loop'),
                    default=['per_call', 'fuzzy', 'closed_loop'])
    args = ap.parse_args(argv)
    res = {'benchmark': 'prr3', 'python': platform.python_version(), 'machine': platform.machine()}
    if 'per_call' in args.sections:          # first: its first calls are this process's first
        res['per_call_compiled_vs_python'] = bench_per_call()
    t0 = time.perf_counter()
    from admt_ros.models.prr3 import Prr3Robot
    Prr3Robot().step(0.0, Prr3Robot().initial_state(), np.zeros(3), 1e-3)
    res['import_and_numba_load_s'] = time.perf_counter() - t0
    if 'fuzzy' in args.sections:
        res['fuzzy_eval_3_joints'] = bench_fuzzy()
    if 'closed_loop' in args.sections:
        res['closed_loop_1khz'] = bench_closed_loop()
    print(json.dumps(res, indent=2))


if __name__ == '__main__':
    main()
