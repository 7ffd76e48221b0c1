"""`admt-ros reproduce continuum`: case studies 1-3 of the continuum paper, SMBSC vs FL.

Every case is a scenario in config/scenarios/ (continuum_<case>_<controller>.yaml), run
here in batch mode through the same objects the ROS graph uses.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..core import scenario as scn
from ..core.progress import progress_bar
from ..core.sim import run as run_loop
from ..core.cliargs import positive

CASES = ('point_to_point', 'disturbance', 'circle')
CONTROLLERS = ('smbsc', 'fl')
PAPER = {  # Table 2 and the text of section 5
    ('circle', 'smbsc'): {'ee_mse_m2': 0.004, 'settling_time_s': '< 0.5'},
    ('circle', 'fl'): {'ee_mse_m2': 0.245},
}
PAPER_INITIAL_EE = (1.276, 0.915)
SETTLE_TOL = 1e-3


def settling_time(t, err, tol=SETTLE_TOL):
    """Time after which every state error stays within tol (inf if it never does): the shared
    definition of ``admt-ros analyze`` (analysis.definitions.settling_time)."""
    from ..analysis.definitions import Settling, settling_time as shared
    return shared(t, err, spec=Settling(tol))


def metrics(case, controller, res, plant):
    """The JSON entry of one run (keys documented in the README)."""
    err = res.q - res.q_ref
    ee = res.outputs['end_effector'][:, [0, 2]]
    ee_ref = res.ref_task['end_effector_reference'][:, [0, 2]]
    out = {
        'case': case, 'controller': controller,
        'ee_mse_m2': float(np.mean(np.sum((ee - ee_ref) ** 2, axis=1))),
        'joint_mse': [float(v) for v in np.mean(err ** 2, axis=0)],
        'settling_time_s': settling_time(res.t, err),
        'peak_abs_input': float(np.max(np.abs(res.u))),
        'input_total_variation': float(np.sum(np.abs(np.diff(res.u, axis=0)))),
        'duration_s': float(res.t[-1]), 'dt_s': float(res.t[1] - res.t[0]),
        'error': res.error,
    }
    if case == 'disturbance':
        after = res.t >= plant.params['disturbance_start']
        out['max_state_error_after_disturbance'] = float(np.max(np.abs(err[after]))) if after.any() else None
    if case == 'circle':
        x, z, _ = plant.end_effector(res.q[0])
        out['initial_ee'] = [float(x), float(z)]
    return out


def run_case(case, controller, duration=None, dt=None, switching=None, plant_params=None, engine='auto'):
    """One case in batch mode (the compiled closed loop unless engine='python'); plant_params
    override the scenario's (e.g. the integrator's max_substep for a convergence check)."""
    s = scn.load(f'continuum_{case}_{controller}')
    if switching is not None:
        s.controller.params['switching'] = switching
    s.plant.params.update(plant_params or {})
    plant, ctrl, ref = scn.build(s)
    res = run_loop(plant, ctrl, ref, duration=duration or s.duration, dt=dt or s.dt, engine=engine)
    return res, plant


def reproduce(duration=None, dt=None, progress=True, engine='auto'):
    runs = []
    results = {}
    items = [(c, k, None) for c in CASES for k in CONTROLLERS] + [('circle', 'smbsc', 'sign')]
    bar = progress_bar(len(items), 'continuum cases', progress)
    for case, ctrl, sw in items:
        res, plant = run_case(case, ctrl, duration, dt, sw, engine=engine)
        m = metrics(case, ctrl if sw is None else f'{ctrl}_{sw}', res, plant)
        if sw is None:
            runs.append(m)
        else:
            m['variant'] = 'sign() switching (Eq. 14) instead of Eq. 20'
            runs.append(m)
        results[(case, m['controller'])] = (res, plant)
        bar.update(1)
    bar.close()
    return runs, results


def table(runs) -> str:
    rows = ['| case | controller | EE MSE [m²] (paper) | settling [s] | peak abs(u) | input TV | max err after dist. |',
            '|---|---|---|---|---|---|---|']
    for r in runs:
        paper = PAPER.get((r['case'], r['controller']), {})
        pm = f" ({paper['ee_mse_m2']})" if 'ee_mse_m2' in paper else ''
        dist = r.get('max_state_error_after_disturbance')
        dist = '' if dist is None else f'{dist:.3g}'
        rows.append(f"| {r['case']} | {r['controller']} | {r['ee_mse_m2']:.4g}{pm} | {r['settling_time_s']:.3f} | "
                    f"{r['peak_abs_input']:.4g} | {r['input_total_variation']:.4g} | {dist} |")
    return '\n'.join(rows)


def plots(results, outdir):
    from ..analysis.definitions import effort_unit, joint_unit
    from ..analysis.plots import chattering, envelope, pyplot, save_png, unit_label
    plt = pyplot()
    titles = {'point_to_point': 'case 1, point to point', 'disturbance': 'case 2, disturbance 1.5-2.5 s',
              'circle': 'case 3, circle'}
    long = {'smbsc': 'SMBSC (sliding-mode back-stepping)', 'fl': 'FL (feedback linearisation)'}

    def disturbance_window(ax, plant):
        p = getattr(plant, 'params', {})
        if np.any(np.asarray(p.get('disturbance', [0.0]), float) != 0.0):
            ax.axvspan(p['disturbance_start'], p['disturbance_end'], color='0.9', zorder=-1,
                       label='disturbance on')

    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    written = []
    for case in CASES:
        pair = [(k, results[(case, k)]) for k in CONTROLLERS if (case, k) in results]
        if not pair:
            continue
        res0, plant = pair[0][1]
        names = res0.joint_names
        fig, axes = plt.subplots(4, 2, figsize=(11, 10), sharex=True)
        for j, ax in enumerate(axes.T.ravel()):
            disturbance_window(ax, plant)
            ax.plot(res0.t, res0.q_ref[:, j], 'k--', lw=1, label='reference')
            for k, (res, _) in pair:
                ax.plot(res.t, res.q[:, j], lw=1.2, label=long.get(k, k.upper()))
            u = joint_unit(names[j])
            what = {'m': 'module coordinate', 'rad': 'rod angle'}.get(u, '')
            ax.set_ylabel(unit_label(f'{what} {names[j]}'.strip(), u))
            ax.grid(alpha=.3)
        axes[0, 0].legend(fontsize=8)
        for ax in axes[-1]:
            ax.set_xlabel('t [s]')
        neg = [n for j, n in enumerate(names) if joint_unit(n) == 'm' and
               min(np.nanmin(res0.q_ref[:, j]), *(np.nanmin(r.q[:, j]) for _, (r, _) in pair)) < 0]
        sub = (f'\n{", ".join(neg)} < 0: s_i is the signed coordinate of Eq. 29 (a module pointing backwards); '
               'the paper\'s own ' + ('circle IK (Eq. 31) and ' if case == 'circle' else '') +
               'initial state (Eq. 32) ask for it (docs/continuum.md §6)') if neg else ''
        import textwrap
        fig.suptitle(f'Continuum arm, {titles[case]}: module coordinates s and rod angles θ against the '
                     'references' + ('\n' + textwrap.fill(sub.strip(), 120) if sub else ''))
        save_png(fig, outdir / f'continuum_{case}_states.png', written)
        fig, ax = plt.subplots(figsize=(6, 6))
        ref = res0.ref_task['end_effector_reference']
        fixed = float(np.ptp(ref[:, [0, 2]], axis=0).max()) < 1e-9
        if fixed:           # a set point: the target, and the arm in the desired configuration (paper Fig. 7)
            ax.plot(ref[-1, 0], ref[-1, 2], 'kx', ms=9, mew=2, label='target (reference)', zorder=5)
        else:
            ax.plot(ref[:, 0], ref[:, 2], 'k--', lw=1, label='reference path', zorder=4)
        for k, (res, pl) in pair:
            ee = res.outputs['end_effector']
            ax.plot(ee[:, 0], ee[:, 2], lw=2.4 if k == 'smbsc' else 1.2, label=long.get(k, k.upper()))
        pts = plant.positions(res0.q[0])
        ax.plot(pts[:, 0], pts[:, 2], 'o-', color='gray', alpha=.6, label='arm at t = 0')
        if fixed:
            pts = plant.positions(res0.q_ref[-1])
            ax.plot(pts[:, 0], pts[:, 2], 's--', color='k', alpha=.45, ms=4, label='arm in the desired configuration')
        ax.set_xlabel('x [m]')
        ax.set_ylabel('z [m]')
        ax.axis('equal')
        ax.grid(alpha=.3)
        ax.legend(fontsize=8)
        ax.set_title(f'Continuum arm, {titles[case]}: end-effector path')
        save_png(fig, outdir / f'continuum_{case}_ee_path.png', written)
        units = {}
        for j, n in enumerate(res0.input_names):
            units.setdefault(effort_unit(n), []).append(j)
        # a chattering law (SMBSC) gets one input per panel, drawn as its min-max envelope and bin
        # mean (a line plot is a solid band where later inputs hide earlier ones); a smooth one (FL)
        # all of a unit in one panel. Every axis covers the whole signal, start-up peaks included.
        rows = []            # (controller, res, [(unit, [index...])] per column)
        for k, (res, _) in pair:
            if any(chattering(res.u[:, j]) for j in range(res.u.shape[1])):
                depth = max(len(idx) for idx in units.values())
                rows += [(k, res, [(u, [idx[r]] if r < len(idx) else []) for u, idx in units.items()], True)
                         for r in range(depth)]
            else:
                rows.append((k, res, list(units.items()), False))
        fig, axes = plt.subplots(len(rows), len(units), figsize=(6 * len(units), 1.75 * len(rows) + 1.6), sharex=True,
                                 squeeze=False, layout='constrained')
        for row, (k, res, cols, env) in enumerate(rows):
            for col, (unit, idx) in enumerate(cols):
                ax = axes[row, col]
                if not idx:
                    ax.set_visible(False)
                    continue
                disturbance_window(ax, plant)
                what = {'N': 'force', 'N m': 'torque'}.get(unit, 'input')
                for j in idx:
                    if env:
                        tc, lo, hi, mean = envelope(res.t, res.u[:, j], 400)
                        ax.fill_between(tc, lo, hi, color='C0', alpha=0.35, lw=0, label='min-max envelope')
                        ax.plot(tc, mean, color='C0', lw=1.0, label='mean')
                    else:
                        ax.plot(res.t, res.u[:, j], lw=1.0, color=f'C{j % len(idx) if len(idx) else 0}',
                                label=res0.input_names[j])
                name = res0.input_names[idx[0]] if env else {'N': 'module forces', 'N m': 'rod torques'}.get(unit, 'inputs')
                ax.set_ylabel(unit_label(f'{k.upper()}: {name}', unit), fontsize=8)
                ax.grid(alpha=.3)
                lo_, hi_ = float(np.nanmin(res.u[:, idx])), float(np.nanmax(res.u[:, idx]))
                pad = 0.06 * max(max(hi_, 0.0) - min(lo_, 0.0), 1e-9)
                ax.set_ylim(min(lo_, 0.0) - pad, max(hi_, 0.0) + pad)
                if not env:
                    ax.legend(fontsize=7, ncol=len(idx), loc='lower left', bbox_to_anchor=(0.0, 1.0),
                              borderaxespad=0.2, frameon=False)
        for ax in axes[-1]:
            ax.set_xlabel('t [s]')
        hs, ls = [], []
        for ax in axes.flat:            # one key for the envelopes and the disturbance window, off the data
            for h, l in zip(*ax.get_legend_handles_labels()):
                if l in ('min-max envelope', 'mean', 'disturbance on') and l not in ls:
                    hs.append(h)
                    ls.append(l)
        if hs:
            fig.legend(hs, [f'{x} (per {res0.t[-1] / 400 * 1e3:.0f} ms bin)' if x != 'disturbance on' else x
                            for x in ls], loc='outside lower center', ncol=len(hs), fontsize=8)
        fig.suptitle(f'Continuum arm, {titles[case]}: control inputs\nSMBSC (sliding-mode back-stepping; it chatters: '
                     'one input per panel) and FL (feedback linearisation); each axis spans its whole signal')
        save_png(fig, outdir / f'continuum_{case}_inputs.png', written)
    return written


def add_arguments(p):
    p.add_argument('--json', metavar='PATH', help='write the results as JSON ({"cases": [...]})')
    p.add_argument('--plots', metavar='DIR', help='write PNG plots (states, end-effector path, inputs)')
    p.add_argument('--duration', type=positive('s'), help='override the scenario duration [s]')
    p.add_argument('--dt', type=positive('s'), help='override the control period [s]')
    p.add_argument('--no-progress', action='store_true', help='no progress bar')
    p.add_argument('--engine', choices=('auto', 'python', 'compiled'), default='auto',
                   help='batch loop: the compiled closed loop (auto, compiled) or core.sim.simulate (python)')


def run(args) -> int:
    runs, results = reproduce(args.duration, args.dt, progress=not args.no_progress, engine=args.engine)
    print(table(runs))
    circle = next(r for r in runs if r['case'] == 'circle' and r['controller'] == 'smbsc')
    print(f"\ninitial end effector at Eq. 32: ({circle['initial_ee'][0]:.4f}, {circle['initial_ee'][1]:.4f}) m; "
          f"paper: {PAPER_INITIAL_EE}")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps({'cases': runs, 'paper': {f'{k[0]}/{k[1]}': v for k, v in PAPER.items()},
                                               'paper_initial_ee': PAPER_INITIAL_EE}, indent=2))
        print(f'wrote {args.json}')
    if args.plots:
        for p in plots(results, args.plots):
            print(f'wrote {p}')
    return 0
