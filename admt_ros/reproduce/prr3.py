"""`admt-ros reproduce prr3`: the rehabilitation motion of the prr3 paper (Section 5).

Roll psi = 0.35 sin t (the paper's "phi about x"), x = z = 0, height 0.35 m, slider
references from the closed-form IK, the 20 N patient load on. Runs, all through
``admt_ros.core.sim.simulate`` on the scenarios config/scenarios/prr3_rehab_*.yaml:

* case ``load``: fuzzy (model-free), SMBSC and FL (reduced model S^T M S, load known);
* case ``load_unknown_to_model``: SMBSC and FL whose model has load_force = 0;
* case ``load+disturbance``: the three controllers with a sudden-movement pulse
  (40 N down and 2 N m about x for 0.1 s at t = 3 s).

The paper's claim (Section 6): tracking error below 3 % with the load on and smooth
control forces. Also reported: the reachability of the paper's Eq. 21 slider paths.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..core import scenario as scn
from ..core.params import ParameterError
from ..core.sim import simulate
from ..core.cliargs import int_range, positive

CONTROLLERS = ('fuzzy', 'smbsc', 'fl')
DISTURBANCE = {'disturbance': 'pulse', 'disturbance_force': [0.0, -40.0, 0.0], 'disturbance_moment': 2.0,
               'disturbance_time': 3.0, 'disturbance_duration': 0.1}
#: (controller, case) of every run
RUNS = [(c, 'load') for c in CONTROLLERS] + [(c, 'load_unknown_to_model') for c in ('smbsc', 'fl')] \
    + [(c, 'load+disturbance') for c in CONTROLLERS]
PAPER_CLAIM = {'tracking_error_percent_below': 3.0, 'forces': 'smooth, gentle slope (Fig. 6)'}
SMOOTH_STEP_RATIO = 0.01     # max |F_k+1 - F_k| <= 1 % of the peak force per control step (after 0.1 s)


def scenario_for(controller, case, duration=None, dt=None):
    s = scn.load(f'prr3_rehab_{controller}').with_overrides(duration=duration, dt=dt)
    if case == 'load_unknown_to_model':
        s.controller.model['load_force'] = 0.0
    if case == 'load+disturbance':
        s.plant.params.update(DISTURBANCE)
    return s


def run_one(item):
    controller, case, duration, dt = item
    s = scenario_for(controller, case, duration, dt)
    plant, ctrl, ref = scn.build(s)
    res = simulate(plant, ctrl, ref, duration=s.duration, dt=s.dt, record_diagnostics=True)
    return controller, case, s.name, res, dict(plant.params), dict(s.controller.model)


def slider_metrics(res, stroke, t_skip=0.1):
    e = res.q - res.q_ref
    F = res.u
    dF = np.abs(np.diff(F, axis=0))
    late = res.t[1:] > t_skip
    out = []
    for j, name in enumerate(res.joint_names):
        rng = float(np.ptp(res.q_ref[:, j]))
        mx = float(np.max(np.abs(e[:, j])))
        peak = float(np.max(np.abs(F[:, j])))
        step = float(np.max(dF[late, j])) if np.any(late) else 0.0
        after = res.t > 1.0
        out.append({
            'name': name,
            'max_abs_error_m': mx,
            'rms_error_m': float(np.sqrt(np.mean(e[:, j] ** 2))),
            'error_percent_of_stroke': 100.0 * mx / stroke,
            'error_percent_of_range': 100.0 * mx / rng if rng > 0 else None,
            'max_abs_error_after_1s_m': float(np.max(np.abs(e[after, j]))) if np.any(after) else None,
            'reference_range_m': rng,
            'peak_force_n': peak,
            'force_total_variation': float(np.sum(dF[:, j])),
            'max_force_step_n': step,
            'max_force_step_ratio': step / peak if peak > 0 else 0.0,
        })
    return out


def run_metrics(controller, case, name, res, plant_params, model_over):
    stroke = plant_params['a']
    sl = slider_metrics(res, stroke)
    d = res.diagnostics
    m = {
        'controller': controller, 'case': case, 'scenario': name,
        'model_load_force_n': None if controller == 'fuzzy' else model_over.get('load_force', plant_params['load_force']),
        'plant_load_force_n': plant_params['load_force'],
        'duration_s': float(res.t[-1]), 'samples': len(res.t), 'error': res.error,
        'sliders': sl,
        'max_error_percent_of_stroke': max(s['error_percent_of_stroke'] for s in sl),
        'max_error_percent_of_range': max(s['error_percent_of_range'] for s in sl),
        'max_constraint_residual': float(np.nanmax(d['constraint_residual'])) if 'constraint_residual' in d else None,
        'max_constraint_drift_per_step': float(np.nanmax(d['constraint_drift_step'])) if 'constraint_drift_step' in d else None,
        'min_reduced_mass_eig': float(np.nanmin(d['reduced_mass_min_eig'])) if 'reduced_mass_min_eig' in d else None,
        'max_jacobian_cond': float(np.nanmax(d['jacobian_cond'])) if 'jacobian_cond' in d else None,
    }
    if case == 'load+disturbance':
        t0 = DISTURBANCE['disturbance_time']
        e = np.abs(res.q - res.q_ref)
        win = (res.t >= t0) & (res.t <= t0 + 1.0)
        m['max_error_after_disturbance_m'] = float(np.max(e[win])) if np.any(win) else None
        pre = np.max(e[(res.t > 1.0) & (res.t < t0)]) if np.any((res.t > 1.0) & (res.t < t0)) else 0.0
        back = np.nonzero((res.t > t0 + DISTURBANCE['disturbance_duration']) & (np.max(e, axis=1) <= 1.1 * pre + 1e-4))[0]
        m['recovery_time_s'] = float(res.t[back[0]] - t0) if len(back) else None
    m['claims'] = {
        'tracking_error_below_3_percent_of_stroke': bool(m['max_error_percent_of_stroke'] < 3.0),
        'tracking_error_below_3_percent_of_range': bool(m['max_error_percent_of_range'] < 3.0),
        'smooth_forces': bool(all(s['max_force_step_ratio'] <= SMOOTH_STEP_RATIO for s in sl)),
    }
    return m


def eq21_reachability():
    """Where the printed Eq. 21 slider paths have an assembly in our geometry."""
    from ..models.prr3 import Eq21Reference, Prr3Robot
    plant = Prr3Robot()
    ref = Eq21Reference(plant)
    ts = np.linspace(0.0, 2 * np.pi, 629)
    ok = []
    reasons = []
    for t in ts:
        try:
            plant.forward_kinematics(ref(float(t)).q)
            ok.append(True)
        except Exception as exc:  # ModelError
            ok.append(False)
            reasons.append(str(exc))
    try:
        ref.check(2 * np.pi)
        refused = None
    except ParameterError as exc:
        refused = str(exc)
    return {'reachable_fraction_of_period': float(np.mean(ok)), 'start_up_check': refused,
            'first_reason': reasons[0] if reasons else None}


def reproduce(duration=None, dt=None, progress=True, workers=2, scheduler=None):
    items = [(c, k, duration, dt) for c, k in RUNS]
    from ..sweep.engine import map_cells
    outs = map_cells(run_one, items, workers=workers, scheduler=scheduler, progress=progress, desc='prr3 runs')
    runs = [run_metrics(c, k, n, r, pp, mo) for c, k, n, r, pp, mo in outs]
    results = {(c, k): r for c, k, n, r, pp, mo in outs}
    return runs, results


def table(runs) -> str:
    rows = ['| controller | case | slider | max err [mm] | rms [mm] | % stroke | % range | peak F [N] | F TV [N] | max dF/step [N] |',
            '|---|---|---|---|---|---|---|---|---|---|']
    for r in runs:
        for s in r['sliders']:
            rows.append(f"| {r['controller']} | {r['case']} | {s['name']} | {1e3 * s['max_abs_error_m']:.3f} | "
                        f"{1e3 * s['rms_error_m']:.3f} | {s['error_percent_of_stroke']:.3f} | "
                        f"{s['error_percent_of_range']:.2f} | {s['peak_force_n']:.2f} | {s['force_total_variation']:.1f} | "
                        f"{s['max_force_step_n']:.3f} |")
    return '\n'.join(rows)


def _roll(res):
    """(actual, desired) platform roll ψ [rad] (the paper's roll about its x = world Y)."""
    from ..analysis.tracking import pose_row
    a = np.array([pose_row(*r)[4] for r in res.outputs['platform']])
    d = np.array([pose_row(*r)[4] for r in res.ref_task['platform_reference']])
    return a, d


STARTUP_CUT_S = 0.2      # prr3_errors.png: the SMBSC/FL panels are scaled to the errors after this time


def plots(results, outdir):
    from ..analysis.plots import fuzzy_sets_figure, pyplot, save_png
    plt = pyplot()
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    written = []
    _, law, _ = scn.build(scn.load('prr3_rehab_fuzzy'))
    save_png(fuzzy_sets_figure(law, 'Fig. 4: membership functions and rules of the shipped fuzzy law '
                                    '(config/fuzzy.yaml, 3PRR gains)'), outdir / 'prr3_fig4_fuzzy_sets.png', written)
    names = {'fuzzy': 'fuzzy', 'smbsc': 'SMBSC', 'fl': 'FL'}
    cases = {'load': 'with the 20 N load', 'load+disturbance': 'with the 20 N load and a sudden-movement pulse at 3 s'}
    for (ctrl, case), res in results.items():
        if case == 'load_unknown_to_model':
            continue
        tag = case.replace('+', '_')

        def pulse(axs):
            if case == 'load+disturbance':
                t0 = DISTURBANCE['disturbance_time']
                for ax in np.ravel(axs):
                    ax.axvspan(t0, t0 + DISTURBANCE['disturbance_duration'], color='0.6', alpha=0.4, lw=0,
                               zorder=-1, label='disturbance pulse')
        fig, axes = plt.subplots(4, 2, figsize=(11, 9.5), sharex=True)
        pulse(axes)
        for j in range(3):
            axes[j, 0].plot(res.t, res.q_ref[:, j], 'k--', lw=1, label='desired (d)')
            axes[j, 0].plot(res.t, res.q[:, j], lw=1.2, label='actual (a)')
            axes[j, 0].set_ylabel(f'slider {j + 1} position s{j + 1} [m]')
            axes[j, 1].plot(res.t, res.qd_ref[:, j], 'k--', lw=1, label='desired (d)')
            axes[j, 1].plot(res.t, res.qd[:, j], lw=1.2, label='actual (a)')
            axes[j, 1].set_ylabel(f'slider {j + 1} velocity [m/s]')
        ra, rd = _roll(res)
        axes[3, 0].plot(res.t, rd, 'k--', lw=1, label='desired (d)')
        axes[3, 0].plot(res.t, ra, lw=1.2, label='actual (a)')
        axes[3, 0].set_ylabel('platform roll ψ [rad]')
        er = 1e3 * (ra - rd)
        axes[3, 1].plot(res.t, er, lw=1, color='C3')
        axes[3, 1].set_ylabel('roll error ψ - ψ_d [mrad]')
        late = res.t >= STARTUP_CUT_S
        if np.any(late) and np.any(np.isfinite(er[late])):
            peak, v = float(np.nanmax(np.abs(er))), float(np.nanmax(np.abs(er[late])))
            if peak > 1.5 * v:           # a start-up transient would flatten the rest: scale to after it
                axes[3, 1].set_ylim(-1.3 * v - 1e-12, 1.3 * v + 1e-12)
                axes[3, 1].set_title(f'scaled to t > {STARTUP_CUT_S:g} s: the start-up peak of {peak:.3g} mrad '
                                     'is cut', fontsize=8)
        axes[0, 0].legend(fontsize=8)
        for ax in axes[-1]:
            ax.set_xlabel('t [s]')
        fig.suptitle(f'Fig. 5: 3PRR under {names.get(ctrl, ctrl)} control {cases.get(case, case)}: '
                     'slider positions and velocities, platform roll')
        save_png(fig, outdir / f'prr3_fig5_{ctrl}_{tag}.png', written)
        fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
        pulse(axes)
        for j in range(3):
            axes[j].plot(res.t, res.u[:, j], lw=1)
            axes[j].set_ylabel(f'slider {j + 1} force F{j + 1} [N]')
        axes[-1].set_xlabel('t [s]')
        fig.suptitle(f'Fig. 6: 3PRR under {names.get(ctrl, ctrl)} control {cases.get(case, case)}: slider forces')
        save_png(fig, outdir / f'prr3_fig6_{ctrl}_{tag}.png', written)
    # left: the three laws; right: SMBSC and FL alone (their errors are ~100x smaller than the fuzzy law's)
    fig, axes = plt.subplots(4, 2, figsize=(12, 8.5), sharex=True)
    styles = {'fuzzy': {'color': 'C0', 'lw': 1.0}, 'smbsc': {'color': 'C1', 'lw': 1.4},
              'fl': {'color': 'C2', 'lw': 1.0, 'ls': '--'}}
    lim: dict = {}
    for (ctrl, case), res in results.items():
        if case != 'load':
            continue
        ra, rd = _roll(res)
        errs = [1e3 * (res.q[:, j] - res.q_ref[:, j]) for j in range(3)] + [1e3 * (ra - rd)]
        cols = (0, 1) if ctrl != 'fuzzy' else (0,)
        late = res.t >= STARTUP_CUT_S
        for j, e in enumerate(errs):
            for c in cols:
                axes[j, c].plot(res.t, e, label=names.get(ctrl, ctrl), **styles.get(ctrl, {}))
            if ctrl != 'fuzzy' and np.any(late):
                lim[j] = max(lim.get(j, 0.0), float(np.max(np.abs(e[late]))))
    for c in (0, 1):
        for j in range(3):
            axes[j, c].set_ylabel(f'slider {j + 1} error s{j + 1} - s{j + 1},d [mm]')
        axes[3, c].set_ylabel('roll error ψ - ψ_d [mrad]')
        axes[-1, c].set_xlabel('t [s]')
        axes[0, c].legend(fontsize=8)
    axes[0, 0].set_title('fuzzy, SMBSC and FL', fontsize=9)
    for j, v in lim.items():
        axes[j, 1].set_ylim(-1.3 * v - 1e-12, 1.3 * v + 1e-12)
    axes[0, 1].set_title(f'SMBSC and FL only, scaled to t > {STARTUP_CUT_S:g} s (the start-up peak is cut)', fontsize=9)
    fig.suptitle('3PRR tracking errors of the three controllers with the 20 N load: sliders and platform roll')
    save_png(fig, outdir / 'prr3_errors.png', written)
    return written


def add_arguments(p):
    p.add_argument('--json', metavar='PATH', help='write the results as JSON ({"runs": [...]})')
    p.add_argument('--plots', metavar='DIR', help='write PNG plots (Figs. 5-6 analogues, error comparison)')
    p.add_argument('--duration', type=positive('s'), help='override the scenario duration [s]')
    p.add_argument('--dt', type=positive('s'), help='override the control period [s]')
    p.add_argument('--workers', type=int_range(1), default=2, help='parallel local processes (default 2)')
    p.add_argument('--scheduler', metavar='ADDRESS', help='run on a Dask cluster (tcp://host:port)')
    p.add_argument('--no-progress', action='store_true', help='no progress bar')


def run(args) -> int:
    runs, results = reproduce(args.duration, args.dt, progress=not args.no_progress, workers=args.workers,
                              scheduler=args.scheduler)
    print(table(runs))
    fz = next(r for r in runs if r['controller'] == 'fuzzy' and r['case'] == 'load')
    print(f"\npaper claim (fuzzy, 20 N load): error < 3 % -> ours {fz['max_error_percent_of_stroke']:.3f} % of the "
          f"stroke, {fz['max_error_percent_of_range']:.2f} % of the slider range; smooth forces: "
          f"{fz['claims']['smooth_forces']}")
    eq21 = eq21_reachability()
    print(f"Eq. 21 slider paths: reachable over {100 * eq21['reachable_fraction_of_period']:.1f} % of a period "
          f"in this geometry; start-up check: {eq21['start_up_check']}")
    errors = [r for r in runs if r['error']]
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps({
            'paper': 'prr3-rehab-fuzzy', 'paper_claim': PAPER_CLAIM, 'smooth_step_ratio': SMOOTH_STEP_RATIO,
            'disturbance': DISTURBANCE, 'runs': runs, 'eq21_reachability': eq21}, indent=2))
    if args.plots:
        for p in plots(results, args.plots):
            print(f'wrote {p}')
    return 1 if errors else 0
