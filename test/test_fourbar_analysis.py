"""Nonlinear analysis of the four-bar: metrics, Poincare, spectrum, sweeps, bag analyzer."""
import math

import numpy as np
import pytest

from admt_ros.analysis import nonlinear as nl
from admt_ros.reproduce import fourbar_sweeps as fs
from admt_ros.core.sim import simulate
from admt_ros.models.fourbar import FourBarPlant


def test_poincare_of_a_periodic_signal_is_one_point():
    t = np.arange(0, 20.0, 1e-3)
    T = 0.857
    v = np.sin(2 * math.pi * t / T) + 0.3 * np.cos(4 * math.pi * t / T)
    pc = nl.poincare_section(t, [v], T, t_start=1.0)
    assert pc.shape[0] == int((20.0 - 1e-3 - 1.0) // T) + 1
    assert np.ptp(pc[:, 0]) < 1e-4
    assert nl.distinct_points(pc[:, 0]) == 1
    # a quasi-periodic signal (incommensurate frequency) spreads the section
    w = np.sin(2 * math.pi * t / T) + np.sin(2 * math.pi * t * math.sqrt(2))
    assert nl.distinct_points(nl.poincare_section(t, [w], T, 1.0)[:, 0]) > 5


def test_power_spectrum_peak_and_parseval():
    dt = 1e-3
    t = np.arange(0, 8.0, dt)
    v = 2.0 * np.sin(2 * math.pi * 12.5 * t)
    f, P = nl.power_spectrum(t, v)
    assert f[np.argmax(P)] == pytest.approx(12.5, abs=0.2)
    # integral of the one-sided PSD = variance (Hann window, Parseval)
    assert np.sum(P) * (f[1] - f[0]) == pytest.approx(np.var(v), rel=0.05)
    assert nl.spectral_peaks(f, P, 0.01) >= 1


def test_mode_shares_and_counts():
    assert nl.count_impacts(np.array([3, 3, 5, 9])) == 6
    assert nl.count_onsets(np.array([-1, 1, 1, -1, 2, -3, 1])) == 3
    s = nl.mode_shares(np.array([0, 0, 1, 2]))
    assert s == {'free': 0.5, 'impact': 0.25, 'continuous': 0.25}
    s = nl.mode_shares(times=[1.0, 1.0, 2.0])
    assert s['continuous'] == 0.5


def test_bag_analyzer_matches_batch_metrics():
    """analyze_fourbar_bag on the sampled topics gives the batch metrics of the same run."""
    m = FourBarPlant(configuration='clearance')
    res = simulate(m, duration=0.6, dt=1e-3)
    labels_c = m.outputs(0.0, m.initial_state())['contact'].labels
    labels_e = m.outputs(0.0, m.initial_state())['clearance'].labels
    bag = nl.analyze_fourbar_bag(
        joint_states={'t': res.t, 'position': res.q, 'velocity': res.qd, 'effort': res.effort},
        contact={'t': res.t, 'values': res.outputs['contact'], 'labels': labels_c},
        clearance={'t': res.t, 'values': res.outputs['clearance'], 'labels': labels_e},
        drive_period=2 * math.pi / m.omega, clearance_size=m.params['clearance'])
    batch = nl.fourbar_metrics(m.run(0.6))
    assert bag['impacts'] == batch['impacts'] > 10
    assert bag['max_contact_force_n'] == pytest.approx(batch['max_contact_force_n'])
    assert bag['follower_max_accel_rad_s2'] == pytest.approx(batch['follower_max_accel_rad_s2'])
    for k in ('free', 'impact', 'continuous'):
        assert bag['mode_share'][k] == pytest.approx(batch['mode_share'][k], abs=1e-9)
    assert bag['max_eccentricity_m'] > m.params['clearance']
    # sampled onsets alone undercount: the per-period peaks matter
    assert nl.count_onsets(res.outputs['clearance'][:, 3]) <= bag['impacts']


def test_parallel_sweeps_on_one_engine_equal_serial():
    """Two maps on one engine (as `reproduce fourbar` runs its sweeps): the same workers serve
    both, and the rows equal the serial ones."""
    from admt_ros.sweep.engine import make_engine
    vals = [0.5, 4.05]
    base = {'configuration': 'clearance_compliant'}
    bif = dict(values=[20.0, 70.0], base={'configuration': 'ideal'}, cycles=4, transient_cycles=1, progress=False)
    with make_engine(2, warm_up=nl.WARM_UP) as eng:
        par = fs.sweep('compliant_stiffness', vals, base, duration=0.3, progress=False, engine=eng)
        pool = eng._pool
        bif_par = fs.bifurcation('crank_speed_rpm', engine=eng, **bif)
        assert pool is not None and eng._pool is pool and len(eng.worker_info) == 2
    assert eng._pool is None                        # closed by the with, not by a map
    ser = fs.sweep('compliant_stiffness', vals, base, duration=0.3, workers=1, progress=False)
    for a, b in zip(par, ser):
        assert a['impacts'] == b['impacts']
        assert a['max_contact_force_n'] == b['max_contact_force_n']
    direct = nl.fourbar_metrics(FourBarPlant(configuration='clearance_compliant', compliant_stiffness=0.5).run(0.3))
    assert par[0]['impacts'] == direct['impacts']
    bif_ser = fs.bifurcation('crank_speed_rpm', workers=1, **bif)
    assert all(np.array_equal(a, b) for a, b in zip(bif_par['points'], bif_ser['points']))


def test_bifurcation_of_the_ideal_linkage_is_a_single_point():
    b = fs.bifurcation('crank_speed_rpm', [20.0, 70.0], {'configuration': 'ideal'}, cycles=4,
                       transient_cycles=1, workers=1, progress=False)
    assert b['distinct'] == [1, 1]
    assert all(len(p) >= 3 for p in b['points'])
