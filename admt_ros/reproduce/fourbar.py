"""``admt-ros reproduce fourbar``: Table 4 and Figs. 9-24 of the clearance/compliant paper.

Batch mode (no ROS). Prints Table 4 beside ours, the percentage reductions, the chaos
spread of the clearance case, the alternative reading of Theta, the Hertz indentation check
of the paper's 9988 N, and writes ``--json`` (``cases`` list with ``case``, ``impacts``,
``follower_max_accel_rad_s2``, ``max_contact_force_n``) and ``--plots`` (Agg PNG).
"""
from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from ..core.jsonout import json_default
from ..core.cliargs import int_range

PAPER = {
    'clearance': {'impacts': 207, 'follower_max_accel_rad_s2': 2.053e5, 'max_contact_force_n': 9988.0},
    'clearance_compliant': {'impacts': 33, 'follower_max_accel_rad_s2': 2.57e4, 'max_contact_force_n': 3587.0},
}
PAPER_REDUCTION_PCT = {'impacts': 84.0, 'follower_max_accel_rad_s2': 87.0, 'max_contact_force_n': 64.0}
DURATION = 5.16
CASES = ('ideal', 'clearance', 'clearance_compliant', 'two_compliant')
KEYS = ('impacts', 'follower_max_accel_rad_s2', 'max_contact_force_n')


def add_arguments(p):
    p.add_argument('--json', metavar='PATH', help='write the results as JSON')
    p.add_argument('--plots', metavar='DIR', help='write Figs. 9-24 as PNG into DIR')
    p.add_argument('--quick', action='store_true', help='coarser sweeps (fewer values and cycles), the convergence table at two tolerances')
    p.add_argument('--workers', type=int_range(0), default=0, help='processes for the sweeps (0: all cores)')
    p.add_argument('--scheduler', metavar='ADDRESS',
                   help='run the sweeps (Figs. 17, 22-24, the ensemble) on a Dask cluster (tcp://host:port)')
    p.add_argument('--no-progress', action='store_true', help='no progress bars')
    p.add_argument('--ensemble', type=int_range(0), default=8,
                   help='runs with perturbed integrator tolerances for the chaos spread (0 or 1: off)')


def _pct(a, b):
    return 100.0 * (a - b) / a if a else float('nan')


def _cases(extra=None):
    from ..analysis.nonlinear import fourbar_metrics
    from ..models.fourbar import FourBarPlant
    out, runs = [], {}
    for c in CASES:
        m = FourBarPlant(configuration=c, **(extra or {}))
        r = m.run(DURATION)
        met = fourbar_metrics(r)
        met['case'] = c
        # the same metrics without the first drive cycle (the journal starts centred in the
        # bearing and drops onto it: the start-up impact is an artefact of the initial state)
        k0 = int(np.searchsorted(r['t'], 2 * math.pi / m.omega))
        met['after_first_cycle'] = {
            'impacts': int(round(r['impacts'][-1] - r['impacts'][k0])),
            'follower_max_accel_rad_s2': float(np.max(r['peak_accel'][k0 + 1:])),
            'max_contact_force_n': float(np.max(r['peak_force'][k0 + 1:]))}
        out.append(met)
        runs[c] = (m, r)
    return out, runs


def _ensemble(n, workers, progress, scheduler=None, engine=None):
    """The clearance cases rerun with rtol in [1e-9, 1e-8] (perturbations at the tolerance level)."""
    from ..analysis.nonlinear import _run_case
    from .fourbar_sweeps import parallel_map
    rtols = list(np.geomspace(1e-8, 1e-9, n))
    out = {}
    for c in ('clearance', 'clearance_compliant'):
        jobs = [{'rtol': float(r), 'atol': float(r) * 1e-2} for r in rtols]
        res = parallel_map(_run_case, [(dict(configuration=c, **j), DURATION, 1e-3, 0) for j in jobs],
                           workers, progress, desc=f'ensemble {c}', scheduler=scheduler, engine=engine)
        d = {'rtol': rtols}
        for k in KEYS:
            v = np.array([r[k] for r in res], float)
            d[k] = {'mean': float(v.mean()), 'std': float(v.std()), 'min': float(v.min()), 'max': float(v.max()),
                    'values': v.tolist()}
        out[c] = d
    return out


#: the convergence table's tolerances: halved three times, once with --quick
CONVERGENCE_RTOLS = (2e-8, 1e-8, 5e-9, 2.5e-9)
QUICK_CONVERGENCE_RTOLS = (1e-8, 5e-9)


def convergence_table(with_scipy=True, rtols=CONVERGENCE_RTOLS):
    """Impacts / peaks when the tolerance is halved, and against scipy's solve_ivp (docs/fourbar.md)."""
    from ..models.fourbar import FourBarPlant
    from ..models.fourbar_scipy import run_solve_ivp
    rows = []
    for case, T in (('clearance', 0.3), ('clearance_compliant', DURATION), ('clearance', DURATION)):
        for rt in rtols:
            x = FourBarPlant(configuration=case, rtol=rt, atol=rt / 100).run(T)['state']
            rows.append({'case': case, 'horizon_s': T, 'integrator': 'DP5(4) compiled', 'rtol': rt,
                         'impacts': int(x[8]), 'max_contact_force_n': float(x[16]),
                         'follower_max_accel_rad_s2': float(x[17])})
        if with_scipy and not (case == 'clearance' and T == DURATION):
            s = run_solve_ivp(FourBarPlant(configuration=case), T)
            rows.append({'case': case, 'horizon_s': T, 'integrator': 'scipy solve_ivp RK45 + events', 'rtol': 1e-8,
                         'impacts': s['impacts'], 'max_contact_force_n': s['max_force'],
                         'follower_max_accel_rad_s2': s['max_rocker_accel']})
    return rows


def _indentation(F, K, D):
    """Indentation bounds implied by a contact force: F = K d^1.5 (1 + D ddot/ddot-), factor in [1, 1+D]."""
    return (F / (K * (1.0 + D))) ** (2 / 3), (F / K) ** (2 / 3)


def run(args) -> int:
    from ..analysis import nonlinear as nl
    from . import fourbar_sweeps as fs

    t_start = time.time()
    workers = args.workers or None
    progress = not args.no_progress
    cases, runs = _cases()
    by = {c['case']: c for c in cases}
    m_cl = runs['clearance'][0]
    red = {k: _pct(by['clearance'][k], by['clearance_compliant'][k]) for k in KEYS}
    same_direction = all(by['clearance'][k] > by['clearance_compliant'][k] for k in KEYS)

    # alternative reading of the printed Theta = 441 pi/180 (44.1 deg)
    alt_cases, _ = _cases({'amplitude_deg': 44.1})
    alt = {c['case']: c for c in alt_cases}

    K, D, c = m_cl.hertz_K, m_cl.p[17], m_cl.params['clearance']
    paper_lo, paper_hi = _indentation(PAPER['clearance']['max_contact_force_n'], K, D)
    ours_lo, ours_hi = _indentation(by['clearance']['max_contact_force_n'], K, D)
    indentation = {
        'hertz_stiffness_n_m1_5': K, 'hertz_stiffness_nu_0_3': None, 'clearance_m': c,
        'paper_9988n_indentation_m': [paper_lo, paper_hi],
        'paper_9988n_indentation_over_clearance': [paper_lo / c, paper_hi / c],
        'ours_max_force_indentation_m': [ours_lo, ours_hi],
        'ours_max_sampled_indentation_m': float(np.max(runs['clearance'][1]['delta'])),
    }
    from ..models.fourbar import hertz_stiffness
    indentation['hertz_stiffness_nu_0_3'] = hertz_stiffness(m_cl.params['bearing_radius'], m_cl.journal_radius,
                                                            [207e9, 207e9], [0.3, 0.3])

    # one engine for every sweep below (ensemble, Fig. 17, the bifurcations): its workers start and
    # warm once (a pool per sweep cost 15 s of CPU more than the sweeps' own work on two cores)
    from ..sweep.engine import make_engine
    with make_engine(workers, args.scheduler, warm_up=nl.WARM_UP) as eng:
        ens = _ensemble(args.ensemble, workers, progress, engine=eng) if args.ensemble > 1 else {}

        # Fig. 17: impacts vs compliant stiffness
        ks = [0.0, 0.25, 0.5, 1, 2, 3, 4, 4.05, 5, 6, 8, 10, 15, 20] if not args.quick else [0.0, 1, 4.05, 10, 20]
        fig17 = fs.impacts_vs_stiffness(ks, workers=workers, progress=progress, engine=eng)

        # bifurcation diagrams (coupler velocity at the drive period after a transient)
        cyc, tr = (30, 10) if not args.quick else (12, 4)
        nval = 16 if not args.quick else 5
        bif = {}
        for case in ('clearance', 'clearance_compliant'):
            base = {'configuration': case}
            bif[case] = {
                'clearance': fs.bifurcation('clearance', list(np.linspace(1e-4, 8e-4, nval)), base, cyc, tr,
                                            workers=workers, progress=progress, engine=eng),
                'crank_speed_rpm': fs.bifurcation('crank_speed_rpm', list(np.linspace(20, 150, nval)), base, cyc, tr,
                                                  workers=workers, progress=progress, engine=eng),
            }
        bif['clearance_compliant']['compliant_stiffness'] = fs.bifurcation(
            'compliant_stiffness', list(np.linspace(0.0, 20.0, nval)), {'configuration': 'clearance_compliant'}, cyc,
            tr, workers=workers, progress=progress, engine=eng)

    conv = convergence_table(with_scipy=not args.quick,         # --quick: no solve_ivp either
                             rtols=QUICK_CONVERGENCE_RTOLS if args.quick else CONVERGENCE_RTOLS)

    # --- print
    print('Table 4 (six cycles, 0-5.16 s, 70 rpm, Theta = 441 deg as printed, c = 0.5 mm)')
    print(f'{"":34s}{"paper":>12s}{"ours":>12s}   |  {"paper":>12s}{"ours":>12s}')
    print(f'{"":34s}{"clearance":>24s}   |  {"clearance + compliant":>24s}')
    for k, lab in zip(KEYS, ('number of impacts', 'follower max accel [rad/s^2]', 'max contact force [N]')):
        a, b = PAPER['clearance'][k], by['clearance'][k]
        a2, b2 = PAPER['clearance_compliant'][k], by['clearance_compliant'][k]
        print(f'{lab:34s}{a:12.4g}{b:12.4g}   |  {a2:12.4g}{b2:12.4g}')
    print('without the first drive cycle (start-up drop of the centred journal excluded):')
    for k, lab in zip(KEYS, ('number of impacts', 'follower max accel [rad/s^2]', 'max contact force [N]')):
        b, b2 = by['clearance']['after_first_cycle'][k], by['clearance_compliant']['after_first_cycle'][k]
        print(f'{lab:34s}{"":12s}{b:12.4g}   |  {"":12s}{b2:12.4g}')
    red_ss = {k: _pct(by['clearance']['after_first_cycle'][k], by['clearance_compliant']['after_first_cycle'][k])
              for k in KEYS}
    print('reduction by the compliant joint: ' + ', '.join(
        f'{k.split("_")[0]} paper {PAPER_REDUCTION_PCT[k]:.0f}% / ours {red[k]:.0f}%' for k in KEYS))
    print('  without the first cycle: ' + ', '.join(f'{k.split("_")[0]} {red_ss[k]:.0f}%' for k in KEYS))
    print('direction of the paper (compliant joint lowers all three): '
          + ('REPRODUCED' if same_direction else 'NOT reproduced'))
    for c_ in ('ideal', 'two_compliant'):
        print(f'{c_:20s} follower max accel {by[c_]["follower_max_accel_rad_s2"]:.4g} rad/s^2, '
              f'max crank moment {by[c_]["max_crank_moment_nm"]:.3g} N m')
    if ens:
        e = ens['clearance']
        print(f'chaos spread, clearance case over {args.ensemble} tolerance-perturbed runs: impacts '
              f'{e["impacts"]["mean"]:.0f} +- {e["impacts"]["std"]:.0f} ({e["impacts"]["min"]:.0f}-'
              f'{e["impacts"]["max"]:.0f}), max force {e["max_contact_force_n"]["min"]:.0f}-'
              f'{e["max_contact_force_n"]["max"]:.0f} N; compliant case impacts '
              f'{ens["clearance_compliant"]["impacts"]["min"]:.0f}-{ens["clearance_compliant"]["impacts"]["max"]:.0f}')
    print(f'alternative reading Theta = 44.1 deg: clearance {alt["clearance"]["impacts"]} impacts, '
          f'{alt["clearance"]["follower_max_accel_rad_s2"]:.3g} rad/s^2, {alt["clearance"]["max_contact_force_n"]:.0f} N;'
          f' compliant {alt["clearance_compliant"]["impacts"]} impacts, '
          f'{alt["clearance_compliant"]["follower_max_accel_rad_s2"]:.3g} rad/s^2, '
          f'{alt["clearance_compliant"]["max_contact_force_n"]:.0f} N')
    print(f'Hertz K = {K:.3g} N/m^1.5 (nu = 0.5; {indentation["hertz_stiffness_nu_0_3"]:.3g} with nu = 0.3): the '
          f'paper\'s 9988 N needs an indentation of {paper_lo * 1e3:.3f}-{paper_hi * 1e3:.3f} mm = '
          f'{100 * paper_lo / c:.0f}-{100 * paper_hi / c:.0f}% of the 0.5 mm clearance; our peak '
          f'{by["clearance"]["max_contact_force_n"]:.0f} N means {ours_lo * 1e3:.3f}-{ours_hi * 1e3:.3f} mm')
    print('convergence (tolerance halved; solve_ivp on the same equations):')
    for r in conv:
        print(f"  {r['case']:20s} 0-{r['horizon_s']:g} s {r['integrator']:30s} rtol {r['rtol']:<7g} impacts "
              f"{r['impacts']:4d}  max force {r['max_contact_force_n']:8.1f} N  follower "
              f"{r['follower_max_accel_rad_s2']:9.1f} rad/s^2")
    i_min = int(np.argmin(fig17['impacts']))
    print('Fig. 17 impacts vs K1: ' + ', '.join(f'{k:g}:{n}' for k, n in zip(fig17['stiffness'], fig17['impacts'])))
    print(f'  fewest impacts at K1 = {fig17["stiffness"][i_min]:g} N m/rad; lowest peak force at K1 = '
          f'{fig17["stiffness"][int(np.argmin(fig17["max_contact_force_n"]))]:g} N m/rad')

    result = {
        'paper': {'table4': PAPER, 'reduction_pct': PAPER_REDUCTION_PCT},
        'cases': [{k: v for k, v in c_.items()} for c_ in cases],
        'reduction_pct': red,
        'reduction_pct_after_first_cycle': red_ss,
        'paper_direction_reproduced': same_direction,
        'theta_amplitude_deg': m_cl.params['amplitude_deg'],
        'alternative_theta_44_1_deg': alt_cases,
        'ensemble': ens,
        'indentation_check': indentation,
        'convergence': conv,
        'fig17': fig17,
        'bifurcation': {case: {p: {'values': [float(v) for v in b['values']], 'distinct': b['distinct'],
                                   'impacts': b['impacts']} for p, b in d.items()} for case, d in bif.items()},
        'wall_time_s': None,
    }
    if args.plots:
        files = make_plots(Path(args.plots), runs, fig17, bif, workers, progress)
        print(f'{len(files)} plots in {args.plots}')
    result['wall_time_s'] = time.time() - t_start
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(result, indent=2, default=json_default))
        print(f'wrote {args.json}')
    return 0


# ----------------------------------------------------------------------------- plots
def make_plots(out: Path, runs, fig17, bif, workers=None, progress=True) -> list:
    from ..analysis.plots import pyplot, save_png
    plt = pyplot()

    from ..analysis import nonlinear as nl
    from ..models.fourbar import FourBarPlant

    out.mkdir(parents=True, exist_ok=True)
    files = []

    def save(fig, name):
        save_png(fig, out / name, files)

    def run(**kw):
        return FourBarPlant(**kw).run(DURATION)

    rc = runs['clearance'][1]
    rcc = runs['clearance_compliant'][1]
    ri = runs['ideal'][1]
    c0 = 0.0005
    # Fig. 9: |r| vs t, clearance and compliant K = 4, 1, 10
    ks = {4.0: run(configuration='clearance_compliant', compliant_stiffness=4.0),
          1.0: run(configuration='clearance_compliant', compliant_stiffness=1.0),
          10.0: run(configuration='clearance_compliant', compliant_stiffness=10.0)}
    fig, ax = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    for a, (lab, r) in zip(ax, [('(a) clearance only', rc)] + [(f'({"bcd"[i]}) clearance + compliant, K1 = {k:g} N m/rad', r)
                                                                 for i, (k, r) in enumerate(ks.items())]):
        a.plot(r['t'], np.hypot(r['e'][:, 0], r['e'][:, 1]) * 1e3, lw=0.6, label='|e|')
        a.axhline(c0 * 1e3, color='r', lw=0.8, ls='--', label='clearance c (contact above)')
        a.set_ylabel('clearance vector |e| [mm]')
        a.set_title(lab, fontsize=9)
    ax[0].legend(loc='lower right')
    ax[-1].set_xlabel('t [s]')
    fig.suptitle('Fig. 9: magnitude of the clearance vector, 70 rpm, c = 0.5 mm')
    save(fig, 'fig09_clearance_vs_time_stiffness.png')

    # Figs. 10-11 (speeds), 12-13 (clearances), 14-15 (crank moment)
    speeds = {rpm: run(configuration='clearance', crank_speed_rpm=rpm) for rpm in (20.0, 70.0, 150.0)}
    clears = {cl: run(configuration='clearance', clearance=cl) for cl in (1e-4, 4e-4, 8e-4)}
    speeds_c = {rpm: run(configuration='clearance_compliant', crank_speed_rpm=rpm) for rpm in (20.0, 70.0, 150.0)}
    clears_c = {cl: run(configuration='clearance_compliant', clearance=cl) for cl in (1e-4, 4e-4, 8e-4)}
    def c_mm(k):
        return f'c = {k * 1e3:g} mm'
    for fname, group, cl_of, lab in (('fig10_journal_trajectory_speed.png', speeds, lambda k: c0, '{:g} rpm'.format),
                                     ('fig12_journal_trajectory_clearance.png', clears, lambda k: k, c_mm)):
        fig, ax = plt.subplots(1, 3, figsize=(12, 5.0))
        for a, (k, r) in zip(ax, group.items()):
            c = cl_of(k)
            a.plot(r['e'][:, 0] * 1e3, r['e'][:, 1] * 1e3, lw=0.5)
            th = np.linspace(0, 2 * np.pi, 200)
            a.plot(c * 1e3 * np.cos(th), c * 1e3 * np.sin(th), 'r', lw=1)
            a.set_aspect('equal', adjustable='box')
            a.set_title(lab(k) + ' (red: clearance circle)', fontsize=9)
            a.set_xlabel('journal centre e_x [mm]')
        ax[0].set_ylabel('journal centre e_y [mm]')
        fig.suptitle(('Fig. 10' if 'speed' in fname else 'Fig. 12') + ': journal centre relative to the bearing, clearance only, '
                     + ('several crank speeds' if 'speed' in fname else 'several clearances'))
        save(fig, fname)
    for fname, group, lab in (('fig11_clearance_vs_time_speed.png', speeds, '{:g} rpm'.format),
                              ('fig13_clearance_vs_time_clearance.png', clears, c_mm)):
        fig, ax = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
        for a, (k, r) in zip(ax, group.items()):
            a.plot(r['t'], np.hypot(r['e'][:, 0], r['e'][:, 1]) * 1e3, lw=0.6, label='|e|')
            a.axhline((c0 if 'speed' in fname else k) * 1e3, color='r', lw=0.8, ls='--',
                      label='clearance c (contact above)')
            a.set_ylabel('clearance vector |e| [mm]')
            a.set_title(lab(k), fontsize=9)
        ax[0].legend(loc='lower right', fontsize=8)
        ax[-1].set_xlabel('t [s]')
        fig.suptitle(('Fig. 11' if 'speed' in fname else 'Fig. 13') + ': magnitude of the clearance vector, clearance only, '
                     + ('several crank speeds' if 'speed' in fname else 'several clearances'))
        save(fig, fname)
    for fname, g1, g2, lab in (('fig14_crank_moment_speed.png', speeds, speeds_c, '{:g} rpm'.format),
                               ('fig15_crank_moment_clearance.png', clears, clears_c, c_mm)):
        fig, ax = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
        for a, (k, r) in zip(ax, g1.items()):
            a.plot(r['t'], r['moment'], lw=0.6, label='clearance only')
            a.plot(g2[k]['t'], g2[k]['moment'], lw=0.6, label='clearance + compliant (K1 = 4.05 N m/rad)')
            a.set_ylabel('crank moment [N m]')
            a.set_title(lab(k), fontsize=9)
        fig.legend(*ax[0].get_legend_handles_labels(), loc='upper center', ncol=2, fontsize=8,
                   bbox_to_anchor=(0.5, 0.955))
        ax[-1].set_xlabel('t [s]')
        fig.suptitle(('Fig. 14' if 'speed' in fname else 'Fig. 15') + ': crank driving moment, '
                     + ('several crank speeds' if 'speed' in fname else 'several clearances') + '\n')
        save(fig, fname)

    # Fig. 16: coupler angle / velocity / acceleration / input torque, case (ii) several K
    fig, ax = plt.subplots(4, 1, figsize=(8, 10), sharex=True)
    series = [('clearance only', rc)] + [(f'clearance + compliant, K1 = {k:g} N m/rad', r) for k, r in ks.items()]
    for lab, r in series:
        acc = r['accel'][:, 0]
        ax[0].plot(r['t'], r['q'][:, 1], lw=0.6, label=lab)
        ax[1].plot(r['t'], r['qd'][:, 1], lw=0.6)
        ax[2].plot(r['t'], acc, lw=0.6)
        ax[3].plot(r['t'], r['moment'], lw=0.6)
    for a, yl in zip(ax, ('coupler angle θ3 [rad]', 'coupler rate ω3 [rad/s]', 'coupler accel. α3 [rad/s²]',
                          'crank moment [N m]')):
        a.set_ylabel(yl)
    fig.legend(*ax[0].get_legend_handles_labels(), loc='upper center', ncol=2, fontsize=8, bbox_to_anchor=(0.5, 0.97))
    ax[-1].set_xlabel('t [s]')
    fig.suptitle('Fig. 16: coupler motion and crank moment, clearance only and clearance + compliant\n\n')
    save(fig, 'fig16_coupler_case_ii.png')

    # Fig. 17
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    k_paper = 4.05
    ax[0].plot(fig17['stiffness'], fig17['impacts'], 'o-', label='ours')
    ax[0].plot([0.0, k_paper], [PAPER['clearance']['impacts'], PAPER['clearance_compliant']['impacts']], 'rs',
               mfc='none', ms=8, label='paper, Table 4 (K1 = 0 and 4.05)')
    ax[0].set_xlabel('compliant stiffness K1 [N m/rad]')
    ax[0].set_ylabel('number of impacts in six cycles [-]')
    ax[1].plot(fig17['stiffness'], fig17['max_contact_force_n'], 's-', label='ours')
    ax[1].plot([0.0, k_paper], [PAPER['clearance']['max_contact_force_n'],
                                PAPER['clearance_compliant']['max_contact_force_n']], 'rs', mfc='none', ms=8,
               label='paper, Table 4 (K1 = 0 and 4.05)')
    ax[1].set_xlabel('compliant stiffness K1 [N m/rad]')
    ax[1].set_ylabel('max contact force [N]')
    for a in ax:
        a.legend(fontsize=8)
    fig.suptitle('Fig. 17: clearance + compliant, impacts and peak contact force against K1 (six cycles)')
    save(fig, 'fig17_impacts_vs_stiffness.png')

    # Fig. 18: crank moment (i) vs (ii)
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(rc['t'], rc['moment'], lw=0.6, label='clearance only')
    ax.plot(rcc['t'], rcc['moment'], lw=0.6, label='clearance + compliant (K1 = 4.05 N m/rad)')
    ax.plot(ri['t'], ri['moment'], lw=0.8, label='ideal joints')
    ax.set_xlabel('t [s]')
    ax.set_ylabel('crank moment [N m]')
    ax.set_title('Fig. 18: crank driving moment, ideal, clearance only, clearance + compliant')
    ax.legend(fontsize=8, loc='upper center', bbox_to_anchor=(0.5, -0.16), ncol=3)
    save(fig, 'fig18_crank_moment_cases.png')

    # Fig. 19: phase diagrams, six cycles and one cycle (1.93-2.79 s)
    fig, ax = plt.subplots(2, 2, figsize=(10, 8))
    for j, jn in ((1, 'theta3'), (2, 'theta4')):
        for lab, r, col in (('clearance only', rc, 'C1'), ('clearance + compliant (K1 = 4.05 N m/rad)', rcc, 'C2'),
                            ('ideal joints', ri, 'k')):
            row = j - 1
            ax[row, 0].plot(r['q'][:, j], r['qd'][:, j], lw=0.5 if col != 'k' else 0.8, color=col, label=lab)
            q, qd = nl.phase_diagram(r['q'][:, j], r['qd'][:, j], r['t'], (1.93, 2.79))
            ax[row, 1].plot(q, qd, lw=0.7 if col != 'k' else 0.9, color=col, label=lab)
        body = {1: 'coupler', 2: 'rocker'}[j]
        ax[j - 1, 0].set_title(f'{body}: six cycles', fontsize=9)
        ax[j - 1, 1].set_title(f'{body}: one cycle, 1.93-2.79 s', fontsize=9)
        for a in ax[j - 1]:
            a.set_xlabel(f'{body} angle θ{j + 2} [rad]')
            a.set_ylabel(f'{body} rate ω{j + 2} [rad/s]')
    ax[0, 0].legend(fontsize=8)
    fig.suptitle('Fig. 19: phase diagrams of coupler and rocker, ideal joints (black), clearance only, '
                 'clearance + compliant')
    save(fig, 'fig19_phase_diagrams.png')

    # Fig. 20: Poincare sections (theta3, omega3) for (i) and (ii), 60 drive cycles
    T = 60.0 / 70.0
    dt = T / round(T / 1e-3)
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.6))
    pcs = {}
    for case in ('clearance', 'clearance_compliant'):
        r = FourBarPlant(configuration=case).run(60 * T, dt)
        pcs[case] = nl.poincare_section(r['t'], [r['q'][:, 1], r['qd'][:, 1]], T, t_start=5 * T)
    names20 = {'clearance': 'clearance only', 'clearance_compliant': 'clearance + compliant (K1 = 4.05 N m/rad)'}
    for case, col in (('clearance', 'C0'), ('clearance_compliant', 'C3')):
        pc = pcs[case]
        ax[0].plot(pc[:, 0], pc[:, 1], '.', ms=5, color=col,
                   label=f'{names20[case]}: {pc.shape[0]} points, {nl.distinct_points(pc[:, 1])} distinct')
    ax[0].set_title('both cases on one scale', fontsize=9)
    ax[0].legend(fontsize=7, loc='upper center', bbox_to_anchor=(0.5, -0.14), ncol=1)
    pc = pcs['clearance_compliant']
    ax[1].plot(pc[:, 0], pc[:, 1], '.', ms=5, color='C3')
    ax[1].set_title(f'{names20["clearance_compliant"]} alone (zoomed)', fontsize=9)
    for a in ax:
        a.set_xlabel('coupler angle θ3 [rad]')
        a.set_ylabel('coupler rate ω3 [rad/s]')
    fig.suptitle('Fig. 20: coupler Poincaré sections at the drive period, clearance only vs clearance + compliant '
                 '(55 cycles after 5 transient cycles)')
    save(fig, 'fig20_poincare_sections.png')

    # Fig. 21: Poincare map of the coupler velocity vs clearance size (bifurcation diagram)
    for fname, key in (('fig21_poincare_vs_clearance.png', 'clearance'),
                       ('fig21b_bifurcation_vs_speed.png', 'crank_speed_rpm')):
        fig, ax = plt.subplots(1, 2, figsize=(10, 4.2))
        for a, case in zip(ax, ('clearance', 'clearance_compliant')):
            b = bif[case][key]
            for v, p in zip(b['values'], b['points']):
                a.plot(np.full(len(p), v * (1e3 if key == 'clearance' else 1.0)), p, 'k.', ms=2)
            a.set_xlabel('clearance c [mm]' if key == 'clearance' else 'crank speed [rpm]')
            a.set_title({'clearance': 'clearance only',
                         'clearance_compliant': 'clearance + compliant (K1 = 4.05 N m/rad; own scale)'}[case], fontsize=9)
            a.set_ylabel('coupler rate ω3 at t = k T [rad/s]')
        fig.suptitle('Fig. 21: coupler Poincaré points against the ' + ('clearance' if key == 'clearance' else 'crank speed')
                     + ' (bifurcation diagram)')
        save(fig, fname)
    b = bif['clearance_compliant']['compliant_stiffness']
    fig, ax = plt.subplots(figsize=(6, 4.2))
    for v, p in zip(b['values'], b['points']):
        ax.plot(np.full(len(p), v), p, 'k.', ms=2)
    ax.set_xlabel('compliant stiffness K1 [N m/rad]')
    ax.set_ylabel('coupler rate ω3 at t = k T [rad/s]')
    ax.set_title('Fig. 21c: clearance + compliant, Poincaré points against K1')
    save(fig, 'fig21c_bifurcation_vs_stiffness.png')

    # Fig. 22: power spectrum of omega3
    fig, ax = plt.subplots(figsize=(8, 4.5))
    pmax = 0.0
    for lab, r in series:
        f, P = nl.power_spectrum(r['t'], r['qd'][:, 1])
        ax.semilogy(f, P + 1e-12, lw=0.6, label=f'{lab} ({nl.spectral_peaks(f, P)} peaks above 1 % of the largest)')
        pmax = max(pmax, float(np.max(P)))
    ax.set_xlim(0, 100)
    ax.set_ylim(pmax * 1e-10, pmax * 3)
    ax.set_xlabel('f [Hz]')
    ax.set_ylabel('PSD of ω3 [(rad/s)²/Hz]')
    ax.set_title('Fig. 22: power spectrum of the coupler angular velocity (six cycles)')
    ax.legend(fontsize=8)
    save(fig, 'fig22_power_spectrum.png')

    # Fig. 23: phase diagram theta3 - omega3 of case (ii) for several K
    fig, ax = plt.subplots(1, 3, figsize=(12, 4), sharey=True)
    for a, (k, r) in zip(ax, ks.items()):
        a.plot(r['q'][:, 1], r['qd'][:, 1], lw=0.5)
        a.set_title(f'K1 = {k:g} N m/rad', fontsize=9)
        a.set_xlabel('coupler angle θ3 [rad]')
    ax[0].set_ylabel('coupler rate ω3 [rad/s]')
    fig.suptitle('Fig. 23: coupler phase diagram, clearance + compliant, three stiffnesses')
    save(fig, 'fig23_phase_case_ii_stiffness.png')

    # Fig. 24: crank moment, one compliant (K2 = 0) vs two compliant joints, ideal
    r1 = FourBarPlant(configuration='two_compliant', compliant_stiffness_2=0.0).run(DURATION)
    r2 = runs['two_compliant'][1]
    fig, (ax, ax_d) = plt.subplots(2, 1, figsize=(8, 6), sharex=True, gridspec_kw={'height_ratios': [2, 1]})
    ax.plot(ri['t'], ri['moment'], lw=0.8, label='ideal joints')
    ax.plot(r1['t'], r1['moment'], lw=1.8, label='one compliant joint (K1 = 4.05 N m/rad)')
    ax.plot(r2['t'], r2['moment'], lw=0.8, ls='--', color='k', label='two compliant joints (K1 = K2 = 4.05 N m/rad)')
    ax.set_ylabel('crank moment [N m]')
    ax.set_title('Fig. 24: crank driving moment with compliant joints (no clearance)')
    lo, hi = ax.get_ylim()
    ax.set_ylim(lo, hi + 0.45 * (hi - lo))          # room for the legend above the curves
    ax.legend(fontsize=8, loc='upper right', ncol=2)
    n = min(len(r1['moment']), len(r2['moment']))
    ax_d.plot(r2['t'][:n], r2['moment'][:n] - r1['moment'][:n], lw=0.8, color='C2')
    ax_d.set_ylabel('two minus one joint [N m]')
    ax_d.set_title('the second compliant joint adds little: the difference of the two curves', fontsize=9)
    ax_d.set_xlabel('t [s]')
    save(fig, 'fig24_crank_moment_compliant.png')
    return files
