"""`admt-ros reproduce hunting`: hunting stability and derailment of the train models.

With the wheel-rail contact of :mod:`admt_ros.models.wheelrail` (``wheelset_model:
creep``) this reproduction gives, for the passenger coach and the freight wagon:

* the known answers: the free wheelset's kinematic (Klingel) wavelength from a time
  simulation, the linear critical speeds of a suspended wheelset and of a rigid two-axle
  bogie from the eigenvalues against the Routh-Hurwitz closed form;
* the root locus: damping ratio and frequency of the least-damped mode against speed, and
  the linear critical speed (freight: every stick-slip element stuck at its stick
  stiffness, the linearisation at rest);
* the nonlinear critical speed: from a flange-contact limit cycle at a high speed down,
  each run continuing from the last state, the lowest speed at which the cycle persists;
  and its sensitivity (with the linear one) to the wedges' stick stiffness and friction
  and to the conicity (JSON ``sensitivity``, hunting_sensitivity.png);
* a bifurcation diagram on perfect track: the limit-cycle amplitude of the leading
  wheelset for increasing and then decreasing speed (each run starts from the state the
  previous one ended in);
* on the FRA classes: derailment (flange penetration past flange_height / tan(flange
  angle) or the 2 m Y/Q past Nadal; the cell stops there), the largest derailment
  quotient Y/Q against Nadal's limit and the largest wheelset lateral force against
  Prud'homme's limit (alpha 0.85 for the wagon) at each speed, compared with the paper's
  statement that the freight train derails above 35 m/s.

Every part but the closed forms is a cell of the sweep engine (``--workers``,
``--scheduler``), the longest first.

See docs/train.md section 9.
"""
from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from ..core.jsonout import json_default
from ..core.cliargs import int_range, positive

VEHICLES = ('passenger', 'freight')
PAPER_FREIGHT_DERAILMENT_SPEED = 35.0       # m/s, section 4: "with an increase in speed higher than 35 m/s"
LOCUS_SPEEDS = {'passenger': list(np.arange(5.0, 150.0, 5.0)), 'freight': list(np.arange(2.0, 62.0, 2.0))}
BIFURCATION_SPEEDS = {'passenger': list(np.arange(40.0, 125.0, 5.0)), 'freight': list(np.arange(4.0, 52.0, 4.0))}
CELL_SPEEDS = {'passenger': [20.0, 40.0, 60.0, 80.0, 100.0], 'freight': [5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0, 45.0]}
CELL_CLASSES = {'passenger': [4, 5, 6], 'freight': [1, 4, 5, 6]}
#: the down-sweeps of the sensitivity study: from a flange-contact limit cycle at the first
#: speed down, each run continuing from the last state, until the cycle has died out
DOWN_SWEEP_SPEEDS = {'passenger': [110.0, 100.0, 90.0, 85.0, 80.0, 75.0, 70.0, 65.0, 60.0, 55.0, 50.0, 45.0, 40.0],
                     'freight': [40.0, 36.0, 32.0, 28.0, 25.0, 22.0, 20.0, 18.0, 16.0, 14.0, 12.0, 10.0, 8.0, 6.0, 4.0]}
DOWN_SWEEP_S = 4.0              # simulated per speed [s] (the first speed: 1.5 x)
#: the sensitivity study (JSON key ``sensitivity``): parameter -> values, per vehicle
SENSITIVITY = {'freight': {'freight.wedge_stick_stiffness': [1e6, 1e7, 1e8, 1e9],
                           'freight.wedge_mu': [0.1, 0.2, 0.3, 0.4],
                           'freight.conicity': [0.1, 0.2, 0.3]},
               'passenger': {'passenger.conicity': [0.1, 0.15, 0.3]}}
BASELINE = {'freight.wedge_stick_stiffness': 1e8, 'freight.wedge_mu': 0.3, 'freight.conicity': 0.2,
            'passenger.conicity': 0.15}
#: a Y/Q cell is run in records of this length and stops once the wagon has derailed [s]
CELL_CHUNK_S = 2.0
#: the least-damped mode is sought among the modes below this frequency (hunting and body
#: modes; the stuck friction contacts add lightly damped modes at 100-250 Hz)
MAX_MODE_HZ = 20.0
QUICK = dict(locus={'passenger': [20.0, 60.0, 90.0, 130.0], 'freight': [5.0, 15.0, 25.0, 40.0]},
             bifurcation={'passenger': [70.0, 90.0], 'freight': [10.0, 30.0]},
             cells={'passenger': [40.0], 'freight': [20.0, 40.0]}, classes={'passenger': [5], 'freight': [5]},
             down={'passenger': [100.0, 80.0, 60.0], 'freight': [30.0, 20.0, 10.0]})


def add_arguments(p):
    p.add_argument('--json', metavar='PATH', help='write the results as JSON')
    p.add_argument('--plots', metavar='DIR', help='write PNG figures')
    p.add_argument('--vehicles', nargs='+', default=list(VEHICLES), choices=VEHICLES, help='vehicles to analyse (default both)')
    p.add_argument('--duration', type=positive('s'), default=20.0, help='evaluated record of a Y/Q cell after the lead-in [s]')
    p.add_argument('--bifurcation-duration', type=positive('s'), default=6.0, help='run per speed of the bifurcation diagram [s]')
    p.add_argument('--seed', type=int_range(0), default=0, help='track irregularity seed')
    p.add_argument('--quick', action='store_true', help='a few speeds per part, short records')
    p.add_argument('--workers', type=int_range(0), default=0, help='local processes for the Y/Q cells (default: all cores)')
    p.add_argument('--scheduler', metavar='ADDRESS', help='run the Y/Q cells on a Dask cluster (tcp://host:port)')
    p.add_argument('--convergence', action='store_true',
                   help='also the sub-step convergence table of the nonlinear runs (docs/train.md)')
    p.add_argument('--no-progress', action='store_true', help='no progress bar (a status line only)')


def _plant(vehicle, speed, **kw):
    from ..models.train import TrainPlant
    base = dict(vehicle=vehicle, speed=float(speed), wheelset_model='creep', track_length=2000.0, irregularities=[])
    base.update(kw)
    return TrainPlant(**base)


# -- known answers ---------------------------------------------------------------------------
def klingel(speed=5.0, duration=8.0):
    """Free passenger wheelset on perfect track from a 2 mm lateral offset."""
    from ..models import hunting as hu
    from ..models import wheelrail as wrl
    ws = hu.WheelsetData()
    t, X = hu.simulate(hu.free_wheelset(speed, ws), duration=duration, q0=[0.002, 0.0])
    meas = hu.zero_crossing_wavelength(t, X[:, 0], speed)
    theory = wrl.klingel_wavelength(ws.r0, ws.b, ws.conicity)
    return {'r0_m': ws.r0, 'b_m': ws.b, 'conicity': ws.conicity, 'speed_m_s': speed,
            'wavelength_m': meas, 'wavelength_theory_m': theory, 'ratio': meas / theory,
            'max_lateral_m': float(np.abs(X[:, 0]).max())}, (t, X[:, 0], X[:, 1])


def known_answers():
    """Linear critical speeds of a suspended wheelset and of a rigid bogie vs the closed form."""
    from ..models import hunting as hu
    from ..models import wheelrail as wrl
    ws = hu.with_(hu.WheelsetData(), law='linear')
    f11, f22 = ws.creep()
    kg = ws.axle_load * ws.conicity / ws.b
    b, lam, r0 = ws.b, ws.conicity, ws.r0
    out = {}
    k_y, k_x, d = 1e6, 1e6, 1.0
    v, f = hu.critical_speed(lambda s: hu.suspended_wheelset(s, ws, k_y, k_x, d), 5.0, 300.0)
    closed = wrl.two_dof_critical_speed(ws.mass, ws.yaw_inertia, k_y + kg, 2 * k_x * d * d, 2 * f22, 2 * f11 * b * b,
                                        2 * f22, 2 * f11 * b * lam / r0)
    out['suspended_wheelset'] = {'k_y_n_m': k_y, 'yaw_stiffness_n_m_rad': 2 * k_x * d * d, 'eigenvalue_m_s': v,
                                 'closed_form_m_s': closed, 'frequency_hz': f}
    l, mf, If, k_sy = 1.28, 2296.3, 3067.0, 7e5
    v, f = hu.critical_speed(lambda s: hu.two_axle_bogie(s, ws, frame_mass=mf, frame_yaw_inertia=If, semi_wheelbase=l,
                                                         k_px=1e12, k_py=1e12, k_sy=k_sy), 5.0, 300.0)
    m, J = mf + 2 * ws.mass, If + 2 * (ws.yaw_inertia + ws.mass * l * l)
    closed = wrl.two_dof_critical_speed(m, J, k_sy + 2 * kg, 2 * kg * l * l, 4 * f22, 4 * (f11 * b * b + f22 * l * l),
                                        4 * f22, 4 * f11 * b * lam / r0)
    out['rigid_bogie'] = {'semi_wheelbase_m': l, 'secondary_k_y_n_m': k_sy, 'eigenvalue_m_s': v,
                          'closed_form_m_s': closed, 'frequency_hz': f}
    v, f = hu.critical_speed(lambda s: hu.two_axle_bogie(s, ws, frame_mass=mf, frame_yaw_inertia=If, semi_wheelbase=l,
                                                         k_sy=k_sy), 5.0, 300.0)
    out['passenger_bogie_flexible_primary'] = {'eigenvalue_m_s': v, 'frequency_hz': f,
                                               'note': 'primary 4.08e7 / 4.56e6 N/m per axle box (Table 3); no closed form'}
    out['creep_coefficients_n'] = {'f11': f11, 'f22': f22}
    return out


# -- linear stability of the vehicles ----------------------------------------------------------
def least_damped(vehicle, speed, friction='stuck', params=None):
    """(damping ratio, frequency [Hz]) of the least-damped mode below MAX_MODE_HZ."""
    for z, f, _ in _plant(vehicle, speed, **(params or {})).linear_modes(friction):
        if f <= MAX_MODE_HZ:
            return z, f
    return math.inf, 0.0


def root_locus(vehicle, speeds, friction='stuck', params=None):
    rows = []
    for v in speeds:
        z, f = least_damped(vehicle, v, friction, params)
        rows.append({'speed_m_s': float(v), 'damping_ratio': z, 'frequency_hz': f})
    return rows


def vehicle_critical_speed(vehicle, locus, friction='stuck', tol=0.05, params=None):
    """Bisection between the last stable and the first unstable speed of a root locus."""
    prev = None
    for r in locus:
        if r['damping_ratio'] <= 0:
            if prev is None:
                return {'speed_m_s': None, 'below_m_s': r['speed_m_s'], 'frequency_hz': r['frequency_hz']}
            lo, hi = prev['speed_m_s'], r['speed_m_s']
            while hi - lo > tol:
                mid = 0.5 * (lo + hi)
                if least_damped(vehicle, mid, friction, params)[0] > 0:
                    lo = mid
                else:
                    hi = mid
            v = 0.5 * (lo + hi)
            _, f = least_damped(vehicle, v, friction, params)
            return {'speed_m_s': v, 'frequency_hz': f, 'wavelength_m': v / f if f else None}
        prev = r
    return {'speed_m_s': None, 'above_m_s': locus[-1]['speed_m_s'] if locus else None}


def linear_critical_speed(vehicle, params=None, tol=0.1):
    """Linear critical speed (every friction element stuck) by a coarse scan and bisection."""
    loc = root_locus(vehicle, list(np.geomspace(2.0, 150.0, 24)), 'stuck', params)
    return vehicle_critical_speed(vehicle, loc, 'stuck', tol=tol, params=params)


# -- nonlinear: bifurcation on perfect track ---------------------------------------------------
def bifurcation(vehicle, speeds, duration=6.0, kick=0.0005):
    """Limit-cycle amplitude (max |y - y_rail| of wheelset 1 over the last 2 s) for the speeds
    up, then down. Up: each run starts from the last state, with a ``kick`` lateral offset of
    every wheelset if the motion had died out (a perfect track gives nothing to grow from);
    down: from the last state only (the limit-cycle branch followed until it vanishes)."""
    out = {'up': [], 'down': []}
    x = None
    for direction, seq in (('up', list(speeds)), ('down', list(speeds)[::-1])):
        for v in seq:
            p = _plant(vehicle, v)
            x0 = np.zeros(p.nxm + p.nu) if x is None else x.copy()
            if direction == 'up':
                amp_prev = 0.0 if x is None else out['up'][-1]['amplitude_m'] if out['up'] else 0.0
                if amp_prev < kick:
                    for i, nm in enumerate(p.joint_names):
                        if nm.startswith('wheelset') and nm.endswith('_y'):
                            x0[i] += kick
            r = p.simulate_fast(duration, x0=x0)
            k = r['t'] >= r['t'][-1] - 2.0
            y = r['wheel']['y'][k]
            amp = float(np.abs(y[:, 0]).max())
            d = r['derailment']
            out[direction].append({'speed_m_s': float(v), 'amplitude_m': amp,
                                   'max_any_wheelset_m': float(np.abs(y).max()),
                                   'flange_contact': bool(np.abs(y).max() > p.vp['flange_clearance']),
                                   'derailed': d['time_s'] is not None, 'derailment_cause': d['cause'],
                                   'max_flange_penetration_m': d['max_flange_penetration_m'],
                                   'max_y_over_q_2m': d['max_y_over_q_2m']})
            x = r['x'][-1]
    lc = [r['speed_m_s'] for r in out['down'] if r['amplitude_m'] > 0.5 * _plant(vehicle, 10.0).vp['flange_clearance']]
    out['nonlinear_critical_speed_m_s'] = min(lc) if lc else None
    out['duration_s'] = duration
    return out


def down_sweep(vehicle, speeds, duration=DOWN_SWEEP_S, params=None):
    """Nonlinear critical speed: the lowest speed at which a hunting limit cycle persists.

    From a lateral offset of every wheelset of 1.3 flange clearances at the first (highest)
    speed, on perfect track; each lower speed continues from the last state. A limit cycle
    persists at a speed when the amplitude of wheelset 1 over the second half of its run is
    above half the flange clearance. The sweep ends at the first speed where it has died.
    Returns the rows and ``nonlinear_critical_speed_m_s`` (None: no cycle at the first speed),
    ``died_at_m_s`` (the next speed of the grid, where it had died; None: never).
    """
    rows, x, clr = [], None, None
    for i, v in enumerate(speeds):
        p = _plant(vehicle, v, **(params or {}))
        clr = p.vp['flange_clearance']
        if x is None:
            x = np.zeros(p.nxm + p.nu)
            for j, nm in enumerate(p.joint_names):
                if nm.startswith('wheelset') and nm.endswith('_y'):
                    x[j] = 1.3 * clr
        dur = duration * (1.5 if i == 0 else 1.0)
        r = p.simulate_fast(dur, x0=x)
        k = r['t'] >= r['t'][-1] - 0.5 * dur
        amp = float(np.abs(r['wheel']['y'][k, 0]).max())
        rows.append({'speed_m_s': float(v), 'amplitude_m': amp, 'persists': amp > 0.5 * clr,
                     'derailed': r['derailment']['time_s'] is not None})
        x = r['x'][-1]
        if not rows[-1]['persists']:
            break
    alive = [r['speed_m_s'] for r in rows if r['persists']]
    dead = [r['speed_m_s'] for r in rows if not r['persists']]
    return {'rows': rows, 'nonlinear_critical_speed_m_s': min(alive) if alive else None,
            'died_at_m_s': max(dead) if dead else None, 'run_s': duration}


def sensitivity_cell(item):
    """One row of the sensitivity table: linear (stuck) and nonlinear (down-sweep) critical
    speed of ``vehicle`` with ``param`` = ``value`` (None: the baseline)."""
    vehicle, param, value, speeds, duration = item
    params = {} if param is None else {param: value}
    t0 = time.perf_counter()
    lin = linear_critical_speed(vehicle, params)
    nl = down_sweep(vehicle, speeds, duration, params)
    return {'vehicle': vehicle, 'parameter': param, 'value': value, 'linear': lin,
            'linear_critical_speed_m_s': lin.get('speed_m_s'),
            'nonlinear_critical_speed_m_s': nl['nonlinear_critical_speed_m_s'], 'died_at_m_s': nl['died_at_m_s'],
            'down_sweep': nl['rows'], 'wall_s': time.perf_counter() - t0}


# -- Y/Q and Prud'homme on the FRA classes ------------------------------------------------------
def safety_cell(item):
    """One cell (vehicle, class, speed): a creep-model run on the FRA track, safety figures.

    Run in records of CELL_CHUNK_S (one run: each continues from the last state) that stop
    once the vehicle has derailed (:meth:`TrainPlant.derailment`); the Y/Q and lateral-force
    maxima are those of the evaluated record up to there."""
    from ..models import wheelrail as wrl
    from ..models.train import TrainPlant
    vehicle, track_class, speed, duration, seed = item
    lead_in = 50.0
    skip = lead_in / speed + 2.0
    length = max(2000.0, speed * (duration + skip) + 200.0, 2 * 304.8)
    t0 = time.perf_counter()
    p = TrainPlant(vehicle=vehicle, speed=float(speed), track_class=int(track_class), track_seed=int(seed),
                   track_length=float(length), lead_in=lead_in, wheelset_model='creep')
    dt = p.default_dt
    n_total, n_chunk = int(round((skip + duration) / dt)), int(round(CELL_CHUNK_S / dt))
    parts, x, k_done = [], None, 0
    while k_done < n_total:                          # whole steps: the records join exactly
        n = min(n_chunk, n_total - k_done)
        r = p.simulate_fast(n * dt, x0=x, t0=k_done * dt)
        parts.append(r if not parts else {'t': r['t'][1:], 'x': r['x'][1:], 'acc': r['acc'][1:],
                                          'wheel': {k: (v[1:] if isinstance(v, np.ndarray) else v)
                                                    for k, v in r['wheel'].items()}})
        x, k_done = r['x'][-1], k_done + n
        t_all = np.concatenate([q['t'] for q in parts])
        wheel = {k: (np.concatenate([q['wheel'][k] for q in parts]) if isinstance(v, np.ndarray) else v)
                 for k, v in parts[0]['wheel'].items()}
        der = p.derailment(t_all, wheel)
        if der['time_s'] is not None:
            break
    acc = np.concatenate([q['acc'] for q in parts])
    k = t_all >= min(skip, t_all[-1])
    if der['time_s'] is not None:                    # the record up to the derailment
        k &= t_all <= der['time_s']
        if not k.any():
            k = t_all <= der['time_s']
    w = {key: (val[k] if isinstance(val, np.ndarray) else val) for key, val in wheel.items()}
    s = wrl.safety_summary(w, speed, p.default_dt)
    out = {'vehicle': vehicle, 'track_class': int(track_class), 'speed_m_s': float(speed),
           'max_y_over_q': s['max_y_over_q_2m'], 'nadal_limit': s['nadal_limit'],
           'max_lateral_force_n': s['max_lateral_force_2m_n'], 'prudhomme_limit_n': s['prudhomme_limit_n'],
           'nadal_exceeded': s['nadal_exceeded'], 'prudhomme_exceeded': s['prudhomme_exceeded'],
           'derailed': der['time_s'] is not None, 'derailment_time_s': der['time_s'],
           'derailment_cause': der['cause'], 'derailed_wheelset': der['wheelset'],
           'max_flange_penetration_m': der['max_flange_penetration_m'],
           'flange_penetration_limit_m': der['flange_penetration_limit_m'],
           'evaluated_s': float(t_all[-1] - skip) if t_all[-1] > skip else 0.0,
           'instantaneous': {'max_y_over_q': s['max_y_over_q'], 'max_lateral_force_n': s['max_lateral_force_n'],
                             'min_wheel_load_n': s['min_wheel_load_n'], 'unloaded_samples': s['unloaded_samples']},
           'max_lateral_displacement_m': float(np.abs(w['y']).max()),
           'lateral_acc_rms_m_s2': float(acc[k, 1, 1].std()),
           'window_m': s['window_m'], 'wall_s': time.perf_counter() - t0}
    return out


def task(item):
    """One unit of `reproduce hunting` for the sweep engine: (kind, *arguments); the result
    carries the CPU time the unit took (``cpu_s``: the cost, whatever the machine's load)."""
    c0 = time.process_time()
    out = _task(item)
    out['cpu_s'] = time.process_time() - c0
    return out


def _task(item):
    kind, args = item[0], item[1:]
    if kind == 'cell':
        return safety_cell(args)
    if kind == 'sensitivity':
        return sensitivity_cell(args)
    if kind == 'locus':
        veh, speeds = args
        rows = root_locus(veh, speeds, 'stuck')
        return {'rows': rows, 'critical': vehicle_critical_speed(veh, rows, 'stuck'),
                'flange_clearance_m': _plant(veh, 10.0).vp['flange_clearance']}
    if kind == 'bifurcation':
        veh, speeds, dur = args
        return bifurcation(veh, speeds, dur)
    raise ValueError(f'unknown hunting task {kind!r}')


def _map(fn, items, workers, progress, desc, scheduler=None):
    from ..sweep.engine import map_cells
    return map_cells(fn, items, workers=workers or None, scheduler=scheduler, progress=progress, desc=desc)


def derailment_finding(cells):
    """Lowest speed per (vehicle, class) at which Nadal / Prud'homme is exceeded."""
    out = {}
    for veh in sorted({c['vehicle'] for c in cells}):
        for cl in sorted({c['track_class'] for c in cells if c['vehicle'] == veh}):
            rs = sorted((c for c in cells if c['vehicle'] == veh and c['track_class'] == cl), key=lambda c: c['speed_m_s'])
            nad = [c['speed_m_s'] for c in rs if c['nadal_exceeded']]
            pru = [c['speed_m_s'] for c in rs if c['prudhomme_exceeded']]
            der = [c['speed_m_s'] for c in rs if c.get('derailed')]
            out[f'{veh}_class{cl}'] = {'speeds_m_s': [c['speed_m_s'] for c in rs],
                                       'nadal_first_exceeded_m_s': min(nad) if nad else None,
                                       'prudhomme_first_exceeded_m_s': min(pru) if pru else None,
                                       'derailed_first_m_s': min(der) if der else None,
                                       'derailed_at_m_s': der}
    return out


# -- integrator check ---------------------------------------------------------------------------
CONVERGENCE_CASES = (('passenger', 60.0, 5), ('passenger', 90.0, 5), ('freight', 20.0, 5), ('freight', 40.0, 5))
CONVERGENCE_H = (1e-3, 5e-4, 2.5e-4, 1.25e-4, 3.125e-5)


def convergence(cases=CONVERGENCE_CASES, steps=CONVERGENCE_H, duration=6.0):
    """Sub-step h of the creep-saturation / flange / friction treatment against the finest:
    rms car-body lateral acceleration (centre), largest Y/Q and wheelset lateral force
    (instantaneous) over t > 2 s of an FRA class run. Also the stiffness the step meets:
    the spectral radius of the linear state matrix and of the creep Jacobian."""
    from ..models import train_mbs
    from ..models.train import TrainPlant
    saved = train_mbs.WHEELRAIL_H, train_mbs.FRICTION_H
    rows = []
    try:
        for veh, v, cl in cases:
            res = []
            for h in steps:
                train_mbs.WHEELRAIL_H = h
                train_mbs.FRICTION_H = h
                p = TrainPlant(vehicle=veh, speed=v, track_class=cl, track_length=3000.0, wheelset_model='creep')
                r = p.simulate_fast(duration)
                k = r['t'] > 2.0
                res.append({'h_s': h, 'n_sub': p.ss.discretise(p.default_dt).n_sub,
                            'lateral_acc_rms_m_s2': float(r['acc'][k, 1, 1].std()),
                            'max_y_over_q': float(r['wheel']['YQ'][k].max()),
                            'max_lateral_force_n': float(np.abs(r['wheel']['H'][k]).max())})
            ref = res[-1]
            for x in res:
                for key in ('lateral_acc_rms_m_s2', 'max_y_over_q', 'max_lateral_force_n'):
                    x[key + '_rel_err'] = x[key] / ref[key] - 1.0
            A = p.ss.A
            creep_rate = max(2 * c.f22 / (v * p.vp['wheelset_mass']) for c in p.contacts)
            rows.append({'vehicle': veh, 'speed_m_s': v, 'track_class': cl, 'runs': res,
                         'spectral_radius_A_1_s': float(np.abs(np.linalg.eigvals(A)).max()),
                         'creep_damping_rate_1_s': creep_rate})
    finally:
        train_mbs.WHEELRAIL_H, train_mbs.FRICTION_H = saved
    return rows


# -- plots ------------------------------------------------------------------------------------
def plots(doc, outdir, klingel_series):
    from ..analysis.plots import plain_log_ticks, pyplot, save_png
    plt = pyplot()
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    files = []
    # Klingel
    t, y, psi = klingel_series
    k = doc['klingel']
    fig, ax = plt.subplots(figsize=(8, 3.5))
    s = k['speed_m_s'] * t
    ax.plot(s, y * 1e3, label='lateral displacement y (simulation)')
    ax.plot(s, 2.0 * np.cos(2 * np.pi * s / k['wavelength_theory_m']), '--', lw=1,
            label=f"2 mm cos(2 pi s / L), Klingel L = {k['wavelength_theory_m']:.2f} m")
    ax.set_xlabel('distance travelled s [m]')
    ax.set_ylabel('wheelset lateral displacement [mm]')
    ax.set_title(f"Free wheelset at {k['speed_m_s']:g} m/s: measured wavelength {k['wavelength_m']:.3f} m "
                 f"vs Klingel {k['wavelength_theory_m']:.3f} m")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    save_png(fig, out / 'hunting_klingel.png', files, dpi=110)
    # root locus
    vehs = [v for v in VEHICLES if v in doc['root_locus']]
    fig, axs = plt.subplots(2, 1, figsize=(9, 7), sharex=False)
    for veh in vehs:
        for fr, rows in doc['root_locus'][veh].items():
            lab = veh if veh == 'passenger' else f'{veh}, friction elements stuck'
            v = [r['speed_m_s'] for r in rows]
            line, = axs[0].plot(v, [r['damping_ratio'] for r in rows], 'o-', ms=3, label=lab)
            axs[1].plot(v, [r['frequency_hz'] for r in rows], 'o-', ms=3, label=lab)
            vc = (doc.get('linear_stability', {}).get(veh, {}).get(fr) or {}).get('speed_m_s')
            if vc:
                for ax in axs:
                    ax.axvline(vc, color=line.get_color(), ls=':', lw=1.0)
                axs[0].annotate(f'{vc:.1f} m/s', (vc, 0.0), xytext=(3, 4), textcoords='offset points',
                                fontsize=7, color=line.get_color())
    axs[0].axhline(0.0, color='k', lw=0.8)
    axs[0].set_ylabel('damping ratio of the least-damped mode [-]')
    axs[0].set_title(f'Root locus of the linearised creep models: least-damped mode below {MAX_MODE_HZ:g} Hz against '
                     'speed\n(dotted: linear critical speed, where the damping ratio crosses 0; wagon: wedges, '
                     'centre plate stuck)')
    axs[1].set_ylabel('frequency of that mode [Hz]')
    for ax in axs:
        ax.set_xlabel('speed [m/s]')
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    save_png(fig, out / 'hunting_root_locus.png', files, dpi=110)
    # bifurcation
    fig, axs = plt.subplots(1, len(vehs), figsize=(5.5 * len(vehs), 4.2), squeeze=False)
    for ax, veh in zip(axs[0], vehs):
        b = doc['bifurcation'][veh]
        for direction, mk in (('up', 'o-'), ('down', 's--')):
            rows = b[direction]
            ax.plot([r['speed_m_s'] for r in rows], [r['amplitude_m'] * 1e3 for r in rows], mk, ms=4,
                    label=f'speed {"increasing" if direction == "up" else "decreasing"}')
        ax.axhline(doc['flange_clearance_m'][veh] * 1e3, color='k', lw=0.8, ls=':', label='flange clearance')
        vc = doc['critical_speed_m_s'].get(veh)
        if vc:
            what = '' if veh == 'passenger' else ' (friction stuck)'
            ax.axvline(vc, color='r', lw=0.8, ls='-', label=f'linear critical speed{what} {vc:.1f} m/s')
        vn = (doc.get('nonlinear_critical_speed_m_s', {}).get(veh) or {}).get('down_sweep_m_s')
        if vn:
            ax.axvline(vn, color='m', lw=0.8, ls='--', label=f'nonlinear: cycle persists down to {vn:g} m/s')
        der = [r['speed_m_s'] for r in b['up'] + b['down'] if r.get('derailed')]
        if der:
            ax.plot(der, [doc['flange_clearance_m'][veh] * 1e3] * len(der), 'kx', ms=7, label='derailed in that run')
        if veh == 'freight':
            ax.axvline(PAPER_FREIGHT_DERAILMENT_SPEED, color='0.5', ls=':', lw=1.2, label='paper: stable to 35 m/s')
        ax.set_xlabel('speed [m/s]')
        ax.set_ylabel('limit-cycle amplitude of wheelset 1 [mm]')
        ax.set_title(f'{veh}: hunting on perfect track (bifurcation diagram)')
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc='lower right')
    save_png(fig, out / 'hunting_bifurcation.png', files, dpi=110)
    # Y/Q and Prud'homme against speed per class
    for key, lim, fname, ylab, scale in (
            ('max_y_over_q', 'nadal_limit', 'hunting_derailment_quotient.png', 'largest Y/Q (2 m mean) [-]', 1.0),
            ('max_lateral_force_n', 'prudhomme_limit_n', 'hunting_lateral_force.png',
             'largest wheelset lateral force (2 m mean) [kN]', 1e-3)):
        fig, axs = plt.subplots(1, len(vehs), figsize=(5.5 * len(vehs), 4.2), squeeze=False)
        for ax, veh in zip(axs[0], vehs):
            cs = [c for c in doc['cells'] if c['vehicle'] == veh]
            for cl in sorted({c['track_class'] for c in cs}):
                rows = sorted((c for c in cs if c['track_class'] == cl), key=lambda c: c['speed_m_s'])
                line, = ax.plot([c['speed_m_s'] for c in rows], [c[key] * scale for c in rows], 'o-', ms=4,
                                label=f'FRA class {cl}')
                der = [c for c in rows if c.get('derailed')]
                ax.plot([c['speed_m_s'] for c in der], [c[key] * scale for c in der], 'x', ms=9, mew=2,
                        color=line.get_color())
            if cs:
                ax.axhline(cs[0][lim] * scale, color='k', ls='--', lw=1.2,
                           label=f'Nadal limit Y/Q = {cs[0][lim]:.3g}' if key == 'max_y_over_q'
                           else f"Prud'homme limit {cs[0][lim] * scale:.3g} kN")
            if veh == 'freight':
                ax.axvline(PAPER_FREIGHT_DERAILMENT_SPEED, color='0.5', ls=':', lw=1.2,
                           label='paper: freight derails above 35 m/s')
            ax.set_yscale('log')
            plain_log_ticks(ax)
            ax.set_xlabel('speed [m/s]')
            ax.set_ylabel(ylab + ', log scale')
            ax.set_title(f'{veh}: {"derailment quotient" if key == "max_y_over_q" else "track shift force"} on FRA classes')
            ax.text(0.98, 0.02, ('x: derailed (flange penetration past flange height / tan(flange angle), or the '
                                 '2 m Y/Q past Nadal);\nthe cell stops there: its maxima are those up to the derailment')
                    + ('' if key == 'max_y_over_q' else '\nabove the limit: the track panel would shift'),
                    transform=ax.transAxes, ha='right', va='bottom', fontsize=6, color='0.3')
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
        save_png(fig, out / fname, files, dpi=110)
    # sensitivity of the critical speeds
    sens = doc.get('sensitivity') or []
    groups = [(veh, prm) for veh in vehs for prm in SENSITIVITY.get(veh, {}) if any(
        r['vehicle'] == veh and (r['parameter'] == prm or r['parameter'] is None) for r in sens)]
    if groups:
        fig, axs = plt.subplots(1, len(groups), figsize=(4.2 * len(groups), 4.2), squeeze=False, layout='constrained')
        for ax, (veh, prm) in zip(axs[0], groups):
            rows = sorted(sensitivity_rows(sens, veh, prm), key=lambda r: r['value'])
            xv = [r['value'] for r in rows]
            for key, mk, lab in (('linear_critical_speed_m_s', 'o-', 'linear (friction stuck)'),
                                 ('nonlinear_critical_speed_m_s', 's--', 'nonlinear (down-sweep: cycle persists)')):
                ax.plot(xv, [r[key] if r[key] is not None else np.nan for r in rows], mk, ms=5, label=lab)
            ax.plot(xv, [r['died_at_m_s'] if r['died_at_m_s'] is not None else np.nan for r in rows], 'v:', ms=4,
                    color='0.4', label='down-sweep: cycle gone at')
            ax.axvline(BASELINE[prm], color='0.7', lw=0.8)
            if veh == 'freight':
                ax.axhline(PAPER_FREIGHT_DERAILMENT_SPEED, color='0.5', ls=':', lw=1.2, label='paper: stable to 35 m/s')
            if 'stiffness' in prm and len(xv) > 1:
                ax.set_xscale('log')
            name, unit = prm.split('.', 1)[1], {'wedge_stick_stiffness': ' [N/m]'}.get(prm.split('.', 1)[1], ' [-]')
            ax.set_xlabel(name.replace('_', ' ') + unit)
            ax.set_ylabel('critical speed [m/s]')
            ax.set_title(f'{veh}: critical speed vs {name.replace("_", " ")}', fontsize=9)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=6)
        fig.suptitle('Critical speeds against the parameters: linear (every friction element stuck) and nonlinear '
                     '(down-sweep from a flange-contact cycle: lowest speed where it persists); grey: the default', fontsize=9)
        save_png(fig, out / 'hunting_sensitivity.png', files, dpi=110)
    return files


def sensitivity_rows(sens, vehicle, param):
    """The rows of one parameter (the baseline row counted at the baseline value)."""
    rows = []
    for r in sens:
        if r['vehicle'] != vehicle:
            continue
        if r['parameter'] == param:
            rows.append(r)
        elif r['parameter'] is None and not any(q['vehicle'] == vehicle and q['parameter'] == param
                                                 and q['value'] == BASELINE[param] for q in sens):
            rows.append({**r, 'parameter': param, 'value': BASELINE[param]})
    return rows


def run(args) -> int:
    from ..core.params import ParameterError
    for name in ('duration', 'bifurcation_duration'):
        if not getattr(args, name) > 2.0:
            raise ParameterError(name.replace('_', '-'), f'must be > 2 s (got {getattr(args, name):g})')
    t0 = time.perf_counter()
    q = args.quick
    locus_speeds = QUICK['locus'] if q else LOCUS_SPEEDS
    bif_speeds = QUICK['bifurcation'] if q else BIFURCATION_SPEEDS
    cell_speeds = QUICK['cells'] if q else CELL_SPEEDS
    classes = QUICK['classes'] if q else CELL_CLASSES
    down_speeds = QUICK['down'] if q else DOWN_SWEEP_SPEEDS
    duration = min(args.duration, 4.0) if q else args.duration
    bif_dur = min(args.bifurcation_duration, 4.0) if q else args.bifurcation_duration
    down_dur = min(DOWN_SWEEP_S, 3.0) if q else DOWN_SWEEP_S
    doc = {'description': 'hunting stability and derailment of the train models with wheel-rail creep '
                          '(wheelset_model: creep)', 'settings': {}}
    kl, series = klingel()
    doc['klingel'] = kl
    print(f"Klingel: free wheelset at {kl['speed_m_s']:g} m/s: wavelength {kl['wavelength_m']:.3f} m, "
          f"theory {kl['wavelength_theory_m']:.3f} m (ratio {kl['ratio']:.4f})")
    doc['known_answers'] = ka = known_answers()
    for name in ('suspended_wheelset', 'rigid_bogie'):
        print(f"{name}: critical speed {ka[name]['eigenvalue_m_s']:.2f} m/s (eigenvalues), "
              f"{ka[name]['closed_form_m_s']:.2f} m/s (Routh-Hurwitz closed form)")
    # every heavier part is a cell of the sweep engine (local processes or a Dask cluster),
    # the longest first so that the workers finish together
    tasks = []
    for veh in args.vehicles:
        tasks.append(('bifurcation', veh, bif_speeds[veh], bif_dur))
        tasks.append(('sensitivity', veh, None, None, down_speeds[veh], down_dur))
        if not q:
            for prm, values in SENSITIVITY[veh].items():
                tasks += [('sensitivity', veh, prm, float(v), down_speeds[veh], down_dur)
                          for v in values if v != BASELINE[prm]]
    cells = [('cell', veh, cl, v, duration, args.seed) for veh in args.vehicles for cl in classes[veh]
             for v in cell_speeds[veh]]
    tasks += sorted(cells, key=lambda c: (c[1] != 'freight', -c[3]))
    tasks += [('locus', veh, locus_speeds[veh]) for veh in args.vehicles]
    res = _map(task, tasks, args.workers, not args.no_progress, 'hunting cells', args.scheduler)
    by = list(zip(tasks, res))
    doc['root_locus'], doc['critical_speed_m_s'], doc['linear_stability'] = {}, {}, {}
    doc['flange_clearance_m'], doc['bifurcation'], doc['nonlinear_critical_speed_m_s'] = {}, {}, {}
    for (kind, *a), r in by:
        if kind == 'locus':
            veh = a[0]
            doc['root_locus'][veh] = {'stuck': r['rows']}
            doc['linear_stability'][veh] = {'stuck': r['critical']}
            doc['critical_speed_m_s'][veh] = r['critical']['speed_m_s']
            doc['flange_clearance_m'][veh] = r['flange_clearance_m']
        elif kind == 'bifurcation':
            doc['bifurcation'][a[0]] = r
    doc['sensitivity'] = [r for (kind, *_), r in by if kind == 'sensitivity']
    doc['cells'] = [r for (kind, *_), r in by if kind == 'cell']
    for veh in args.vehicles:
        d = doc['linear_stability'][veh]['stuck']
        base = next(r for r in doc['sensitivity'] if r['vehicle'] == veh and r['parameter'] is None)
        doc['nonlinear_critical_speed_m_s'][veh] = {
            'down_sweep_m_s': base['nonlinear_critical_speed_m_s'], 'died_at_m_s': base['died_at_m_s'],
            'bifurcation_m_s': doc['bifurcation'][veh]['nonlinear_critical_speed_m_s']}
        print(f"{veh}: linear critical speed (friction elements stuck) " +
              (f"{d['speed_m_s']:.2f} m/s" if d.get('speed_m_s') else f'outside the scanned range ({d})') +
              f"; nonlinear (down-sweep from a flange-contact cycle): the cycle persists down to "
              f"{base['nonlinear_critical_speed_m_s']} m/s, gone at {base['died_at_m_s']} m/s")
        b = doc['bifurcation'][veh]
        print(f'{veh}: bifurcation up ' + ', '.join(f"{r['speed_m_s']:g}:{r['amplitude_m'] * 1e3:.1f}" for r in b['up'])
              + ' | down ' + ', '.join(f"{r['speed_m_s']:g}:{r['amplitude_m'] * 1e3:.1f}" for r in b['down'])
              + f" mm; limit cycle down to {b['nonlinear_critical_speed_m_s']} m/s")
    for veh in args.vehicles:
        for prm in (SENSITIVITY[veh] if not q else ()):
            rows = sorted(sensitivity_rows(doc['sensitivity'], veh, prm), key=lambda r: r['value'])
            print(f'{veh}: critical speed vs {prm}: ' + '; '.join(
                f"{r['value']:g}: linear {_fmt(r['linear_critical_speed_m_s'])}, nonlinear {_fmt(r['nonlinear_critical_speed_m_s'])}"
                f" (gone at {_fmt(r['died_at_m_s'])})" for r in rows) + ' m/s')
    doc['derailment_finding'] = df = derailment_finding(doc['cells'])
    for key, d in df.items():
        print(f"{key}: derailed (flange penetration or 2 m Y/Q over Nadal) first at {d['derailed_first_m_s']} m/s; "
              f"Nadal first exceeded at {d['nadal_first_exceeded_m_s']} m/s, Prud'homme at "
              f"{d['prudhomme_first_exceeded_m_s']} m/s (speeds {d['speeds_m_s']})")
    if args.convergence:
        doc['convergence'] = convergence()
        for row in doc['convergence']:
            print(f"convergence {row['vehicle']} {row['speed_m_s']:g} m/s: " + ', '.join(
                f"h={x['h_s'] * 1e6:.0f}us acc {x['lateral_acc_rms_m_s2_rel_err']:+.2%} Y/Q {x['max_y_over_q_rel_err']:+.2%}"
                f" H {x['max_lateral_force_n_rel_err']:+.2%}" for x in row['runs']))
    doc['paper'] = {'freight_derailment_above_m_s': PAPER_FREIGHT_DERAILMENT_SPEED}
    doc['settings'] = {'cell_duration_s': duration, 'bifurcation_duration_s': bif_dur, 'seed': args.seed,
                       'down_sweep_s': down_dur, 'quick': bool(q),
                       'y_over_q': 'quotient of the 2 m running means of Y and Q',
                       'lateral_force': '2 m running mean of Y_left - Y_right',
                       'derailment': 'flange penetration > flange_height / tan(flange_angle), or the trailing 2 m '
                                     'Y/Q > Nadal; a cell stops there and is evaluated up to it'}
    doc['wall_time_s'] = time.perf_counter() - t0
    doc['cells_cpu_s'] = float(sum(r.get('cpu_s', 0.0) for r in res))
    print(f"hunting: the {len(res)} cells took {doc['cells_cpu_s']:.1f} s of CPU in the workers")
    files = plots(doc, args.plots, series) if args.plots else []
    doc['plots'] = files
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(doc, indent=1, default=json_default))
    print(f'hunting: {time.perf_counter() - t0:.1f} s wall')
    return 0


def _fmt(v):
    return 'none' if v is None else f'{v:.1f}'
