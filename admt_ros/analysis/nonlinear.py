"""Nonlinear analysis of the four-bar with clearance / compliant joints (pure numpy).

Works on the arrays of a batch run (``FourBarPlant.run``) or of recorded topics
(:func:`analyze_fourbar_bag`): impact count, follower (rocker) maximum angular
acceleration, maximum contact force, time share per joint mode, journal-centre trajectory,
phase diagrams, stroboscopic Poincare sections at the drive period, FFT power spectrum of
the coupler velocity, bifurcation diagrams against a parameter and impacts against the
compliant stiffness (Fig. 17): :func:`poincare_cell` is one cell; the sweeps over cells run on
the sweep engine from :mod:`admt_ros.reproduce.fourbar_sweeps` (a floor above analysis).
"""
from __future__ import annotations

import math
import os
from typing import Mapping, Sequence

import numpy as np

MODE_NAMES = ('free', 'impact', 'continuous')


# ----------------------------------------------------------------------------- metrics
def count_impacts(impacts_counter: np.ndarray) -> int:
    """Number of contact onsets from the plant's cumulative counter (first to last sample)."""
    c = np.asarray(impacts_counter, float)
    if c.size == 0:
        return 0
    return int(round(c[-1] - c[0]))


def count_onsets(delta: np.ndarray) -> int:
    """Contact onsets seen in a sampled indentation signal (misses contacts shorter than a sample)."""
    d = np.asarray(delta, float) > 0.0
    return int(np.count_nonzero(d[1:] & ~d[:-1]))


def mode_shares(mode: np.ndarray | None = None, times: Sequence[float] | None = None) -> dict:
    """Time share of each mode: from the plant's exact mode timers [free, impact, continuous]
    if given, else from sampled mode codes (0 free, 1 impact, 2 continuous)."""
    if times is not None:
        tt = np.asarray(times, float)
        tot = tt.sum()
        if not tot > 0:
            return {}   # no clearance joint: no modes
        return {n: float(tt[i] / tot) for i, n in enumerate(MODE_NAMES)}
    m = np.asarray(mode).astype(int)
    return {n: float(np.mean(m == i)) if m.size else 0.0 for i, n in enumerate(MODE_NAMES)}


def fourbar_metrics(run: Mapping) -> dict:
    """Table 4 metrics of a ``FourBarPlant.run`` result (peaks include the sub-steps)."""
    x = run['state']
    return {
        'impacts': count_impacts(run['impacts']),
        'follower_max_accel_rad_s2': float(max(np.max(run['peak_accel']), x[17])),
        'max_contact_force_n': float(np.max(run['peak_force'])),
        'mode_share': mode_shares(times=x[13:16]),
        'max_crank_moment_nm': float(np.max(np.abs(run['moment']))),
    }


# ----------------------------------------------------------------------------- signals
def journal_trajectory(e: np.ndarray, clearance: float | None = None) -> dict:
    """Journal centre relative to the bearing centre (e_x, e_y); with ``clearance``, also
    the normalised radius |e| / c (1 = contact circle)."""
    e = np.asarray(e, float)
    out = {'x': e[:, 0], 'y': e[:, 1], 'r': np.hypot(e[:, 0], e[:, 1])}
    if clearance:
        out['r_over_c'] = out['r'] / clearance
    return out


def phase_diagram(q: np.ndarray, qd: np.ndarray, t: np.ndarray | None = None,
                  window: tuple[float, float] | None = None):
    """(angle, rate) pairs, optionally restricted to a time window [t0, t1]."""
    q, qd = np.asarray(q, float), np.asarray(qd, float)
    if window is not None and t is not None:
        sel = (t >= window[0]) & (t <= window[1])
        return q[sel], qd[sel]
    return q, qd


def poincare_section(t: np.ndarray, signals: Sequence[np.ndarray], period: float, t_start: float = 0.0,
                     phase: float = 0.0) -> np.ndarray:
    """Stroboscopic section: every signal sampled at t = t_start + phase + k * period (linear
    interpolation between samples). Returns an (n_points, n_signals) array."""
    t = np.asarray(t, float)
    if period <= 0:
        raise ValueError('period must be > 0')
    t0 = t_start + phase
    if t.size < 2 or t0 > t[-1]:
        return np.empty((0, len(signals)))
    k = np.arange(0, int(math.floor((t[-1] - t0) / period + 1e-9)) + 1)
    ts = t0 + k * period
    ts = ts[(ts >= t[0]) & (ts <= t[-1])]
    return np.stack([np.interp(ts, t, np.asarray(s, float)) for s in signals], axis=1)


def power_spectrum(t: np.ndarray, v: np.ndarray, detrend: bool = True, window: str = 'hann'):
    """One-sided power spectrum of a uniformly sampled signal: (f [Hz], P [units^2/Hz])."""
    t = np.asarray(t, float)
    v = np.asarray(v, float)
    n = v.size
    if n < 4:
        raise ValueError('need at least 4 samples')
    dt = float(np.median(np.diff(t)))
    x = v - v.mean() if detrend else v.copy()
    w = np.hanning(n) if window == 'hann' else np.ones(n)
    X = np.fft.rfft(x * w)
    P = (np.abs(X) ** 2) * dt / np.sum(w ** 2)
    P[1:-1] *= 2.0
    f = np.fft.rfftfreq(n, dt)
    return f, P


def spectral_peaks(f: np.ndarray, P: np.ndarray, rel_threshold: float = 0.01) -> int:
    """Number of local spectral maxima above rel_threshold * max (the paper's 'number of frequencies')."""
    P = np.asarray(P)
    if P.size < 3:
        return 0
    thr = rel_threshold * P[1:].max()
    loc = (P[1:-1] > P[:-2]) & (P[1:-1] >= P[2:]) & (P[1:-1] > thr)
    return int(np.count_nonzero(loc))


# ----------------------------------------------------------------------------- sweeps
def _run_case(args):
    """Worker: one four-bar run -> metrics + stroboscopic coupler velocity."""
    params, duration, dt, transient_cycles = args
    from ..models.fourbar import FourBarPlant
    m = FourBarPlant(**params)
    T = 2.0 * math.pi / m.omega
    if transient_cycles > 0:
        # sample period an integer fraction of the drive period: the section hits samples
        dt = T / max(1, round(T / dt))
    r = m.run(duration, dt)
    met = fourbar_metrics(r)
    pc = poincare_section(r['t'], [r['q'][:, 1], r['qd'][:, 1]], T, t_start=transient_cycles * T)
    met['poincare_theta3'] = pc[:, 0].tolist()
    met['poincare_omega3'] = pc[:, 1].tolist()
    return met


def warm_up():
    """Worker warm-up: load the four-bar's compiled kernels (numba cache) before the first cell."""
    from ..models.fourbar import FourBarPlant
    FourBarPlant(configuration='clearance').run(0.002)
    FourBarPlant(configuration='clearance_compliant').run(0.002)


WARM_UP = 'admt_ros.analysis.nonlinear:warm_up'


def poincare_cell(cycles: int = 30, transient_cycles: int = 10, dt: float = 1e-3, **params) -> dict:
    """One cell of a bifurcation study (``admt-ros sweep``; config/studies/fourbar_*.yaml and
    :func:`bifurcation`): ``cycles`` drive periods of the four-bar with ``params``, the metrics
    of the run and the stroboscopic coupler angle / velocity after ``transient_cycles``."""
    T = 60.0 / params.get('crank_speed_rpm', 70.0)
    met = _run_case((dict(params), cycles * T, dt, transient_cycles))
    met['distinct_omega3'] = distinct_points(np.asarray(met['poincare_omega3']))
    met['poincare_points'] = len(met['poincare_omega3'])
    return met


def _poincare_specs():
    from ..core.params import Param
    from ..models.fourbar import FourBarPlant
    return tuple(FourBarPlant.PARAMS) + (
        Param('cycles', 30, 'drive periods simulated', '', 'int', min=1),
        Param('transient_cycles', 10, 'drive periods left out of the Poincare section', '', 'int', min=0),
        Param('dt', 1e-3, 'sample period (rounded to a divisor of the drive period)', 's', min=0.0, exclusive_min=True))


poincare_cell.PARAMS = _poincare_specs
poincare_cell.WARM_UP = WARM_UP
poincare_cell.METRICS = {
    'impacts': '', 'follower_max_accel_rad_s2': 'rad/s^2', 'max_contact_force_n': 'N', 'max_crank_moment_nm': 'N m',
    **{f'mode_share.{m}': '' for m in MODE_NAMES},
    'poincare_theta3': 'rad', 'poincare_omega3': 'rad/s', 'distinct_omega3': '', 'poincare_points': ''}


def distinct_points(points: np.ndarray, tol: float = 1e-3, atol: float = 1e-4) -> int:
    """Number of distinct values in a Poincare set: gaps larger than tol * max|p| + atol."""
    p = np.sort(np.asarray(points, float).ravel())
    if p.size == 0:
        return 0
    return int(1 + np.count_nonzero(np.diff(p) > tol * np.abs(p).max() + atol))


# ----------------------------------------------------------------------------- bags
def _arr(v):
    return None if v is None else np.asarray(v, float)


def analyze_fourbar_bag(joint_states: Mapping | None = None, contact: Mapping | None = None,
                        clearance: Mapping | None = None, drive_period: float | None = None,
                        clearance_size: float | None = None) -> dict:
    """Four-bar metrics from recorded signals.

    Each argument is a mapping with ``t`` (stamps in s, shape (N,)) and ``values`` (N, k);
    ``contact`` and ``clearance`` also carry ``labels`` (the JointState names of the plant's
    /fourbar/contact and /fourbar/clearance vectors). ``joint_states`` has ``position``,
    ``velocity`` (N, 3) and optionally ``effort``. Peaks use the plant's per-period peak
    fields, so contacts shorter than the sample period are not missed.
    """
    out: dict = {}
    if contact is not None:
        lab = list(contact['labels'])
        v = np.asarray(contact['values'], float)

        def col(name):
            return v[:, lab.index(name)] if name in lab else None
        imp = col('impacts')
        if imp is not None:
            out['impacts'] = count_impacts(imp)
        pk = col('peak_force')
        f = col('force')
        out['max_contact_force_n'] = float(np.max(pk if pk is not None else f)) if v.size else 0.0
        pa = col('peak_rocker_accel')
        ra = col('rocker_accel')
        if pa is not None or ra is not None:
            out['follower_max_accel_rad_s2'] = float(np.max(np.abs(pa if pa is not None else ra)))
        if all(n in lab for n in ('time_free', 'time_impact', 'time_continuous')) and v.size:
            tt = v[-1, [lab.index('time_free'), lab.index('time_impact'), lab.index('time_continuous')]] \
                - v[0, [lab.index('time_free'), lab.index('time_impact'), lab.index('time_continuous')]]
            out['mode_share'] = mode_shares(times=tt)
        elif col('mode') is not None:
            out['mode_share'] = mode_shares(col('mode'))
    if clearance is not None:
        lab = list(clearance['labels'])
        v = np.asarray(clearance['values'], float)
        if v.size:
            e = v[:, [lab.index('e_x'), lab.index('e_y')]]
            jt = journal_trajectory(e, clearance_size)
            out['max_eccentricity_m'] = float(jt['r'].max())
            dl = v[:, lab.index('delta')]
            out['max_indentation_m'] = float(dl.max())
            if 'impacts' not in out:
                out['impacts'] = count_onsets(dl)
    if joint_states is not None:
        t = np.asarray(joint_states['t'], float)
        pos = np.asarray(joint_states['position'], float)
        vel = np.asarray(joint_states['velocity'], float)
        if t.size >= 4:
            f, P = power_spectrum(t, vel[:, 1])
            out['coupler_velocity_spectrum_peaks'] = spectral_peaks(f, P)
            out['coupler_velocity_dominant_hz'] = float(f[1:][np.argmax(P[1:])])
            if 'follower_max_accel_rad_s2' not in out:
                out['follower_max_accel_rad_s2'] = float(np.max(np.abs(np.gradient(vel[:, 2], t))))
            if drive_period:
                pc = poincare_section(t, [pos[:, 1], vel[:, 1]], drive_period)
                out['poincare_points'] = int(pc.shape[0])
                out['poincare_distinct'] = distinct_points(pc[:, 1])
        eff = joint_states.get('effort')
        if eff is not None and np.size(eff):
            out['max_crank_moment_nm'] = float(np.max(np.abs(np.asarray(eff, float))))
        out['duration_s'] = float(t[-1] - t[0]) if t.size else 0.0
    return out
