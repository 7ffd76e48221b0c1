"""Wheel-rail contact: contact mechanics, known answers (Klingel, closed-form critical
speeds, flange-limited limit cycle) and the creep variant of the train models."""
import math

import numpy as np
import pytest

from admt_ros.core.params import ParameterError
from admt_ros.core.sim import simulate
from admt_ros.models import hunting as hu
from admt_ros.models import train_mbs
from admt_ros.models import wheelrail as wrl
from admt_ros.models.train import TrainPlant

WS = hu.WheelsetData()                       # passenger wheelset, Shen-Hedrick-Elkins
WS_LIN = hu.with_(WS, law='linear')


# -- contact mechanics ---------------------------------------------------------------------
def test_hertz_circle_and_axis_order():
    N, E, nu, R = 50e3, 210e9, 0.3, 0.4
    a, b = wrl.hertz_semi_axes(N, R, R, E, nu)
    e_star = E / (2 * (1 - nu ** 2))
    assert a == pytest.approx(b, rel=1e-12)
    # crossed cylinders of equal radius R: the sphere of radius R on a plane (Johnson 4.2)
    assert a == pytest.approx((3 * N * R / (4 * e_star)) ** (1 / 3), rel=1e-12)
    # the major axis lies along the smaller curvature: a big wheel on a tight rail crown
    a1, b1 = wrl.hertz_semi_axes(N, 0.46, 0.3, E, nu)
    a2, b2 = wrl.hertz_semi_axes(N, 0.3, 0.46, E, nu)
    assert a1 > b1 and a2 < b2
    assert (a1, b1) == pytest.approx((b2, a2), rel=1e-9)
    # near-circular: continuous with the circle
    a3, b3 = wrl.hertz_semi_axes(N, R, R * (1 + 1e-6), E, nu)
    assert a3 == pytest.approx(a, rel=1e-5) and b3 == pytest.approx(a, rel=1e-5)


def test_kalker_table_nodes_and_thin_strip_asymptote():
    # at a tabulated g and nu the interpolation returns the table (Kalker 1990, Table E.3)
    assert wrl.kalker_coefficients(1.0, 0.25) == pytest.approx((4.12, 3.67, 1.47), abs=1e-9)
    assert wrl.kalker_coefficients(0.5, 0.0) == pytest.approx((2.88, 2.88, .827), abs=1e-9)
    assert wrl.kalker_coefficients(2.0, 0.5) == pytest.approx((6.11, 5.56, 2.96), abs=1e-9)   # b/a = 0.5 row
    # Kalker's thin-strip limits g -> 0: C11 = pi^2 / (4 (1 - nu)), C22 = pi^2 / 4
    c11, c22, _ = wrl.kalker_coefficients(0.1, 0.25)
    assert c11 == pytest.approx(math.pi ** 2 / (4 * 0.75), rel=0.01)
    assert c22 == pytest.approx(math.pi ** 2 / 4, rel=0.025)
    with pytest.raises(ValueError):
        wrl.kalker_coefficients(0.05)


def test_creep_coefficients_of_the_coach_wheel():
    f11, f22, (a, b) = wrl.creep_coefficients(0.5 * 113.9e3, 0.46, 0.3)
    G = 210e9 / 2.6
    c11, c22, _ = wrl.kalker_coefficients(a / b, 0.3)
    assert f11 == pytest.approx(G * a * b * c11) and f22 == pytest.approx(G * a * b * c22)
    assert 5e-3 < a < 7e-3 and 4e-3 < b < 5e-3          # a few mm: a steel wheel on a rail
    assert 5e6 < f22 < f11 < 2e7                          # the usual ~10 MN


def _forces(xi, eta, y=0.0, yd=0.0, dql=0.0, dqr=0.0, law=1, q0=50e3, mu=0.3):
    par = np.array([1e7, 9e6, mu, q0, 0.007, 18e6, 1e5, law], float)
    f, J, wheel = np.empty(4), np.empty((4, 4)), np.empty(6)
    wrl.contact_forces(xi, eta, y, yd, dql, dqr, par, f, J, wheel)
    return f, J, wheel, par


def test_shen_hedrick_elkins_law():
    # small creepage: the linear Kalker force; the law departs from it as 1 - beta/3
    f, _, wheel, par = _forces(1e-6, -2e-6)
    beta = math.hypot(1e7 * 1e-6, 9e6 * 2e-6) / (0.3 * 50e3)
    assert wheel[0] == pytest.approx(-1e7 * 1e-6 * (1 - beta / 3 + beta ** 2 / 27), rel=1e-12)
    assert wheel[1] == pytest.approx(9e6 * 2e-6 * (1 - beta / 3 + beta ** 2 / 27), rel=1e-12)
    assert np.abs(f[:3]).max() < 1e-3 * abs(wheel[1])
    # large creepage: saturated at mu Q, in the direction of the linear force
    f, _, wheel, _ = _forces(0.0, 0.05)
    assert math.hypot(wheel[0], wheel[1]) == pytest.approx(0.3 * 50e3, rel=1e-12)
    # the law itself at beta = 1: mu Q (1 - 1/3 + 1/27)
    eta = 0.3 * 50e3 / 9e6
    _, _, wheel, _ = _forces(0.0, eta)
    assert abs(wheel[1]) == pytest.approx(0.3 * 50e3 * (1 - 1 / 3 + 1 / 27), rel=1e-12)
    # continuous at beta = 3
    e3 = 3 * 0.3 * 50e3 / 9e6
    lo, hi = _forces(0.0, e3 * (1 - 1e-9))[2][1], _forces(0.0, e3 * (1 + 1e-9))[2][1]
    assert lo == pytest.approx(hi, rel=1e-7)
    # a lifted wheel carries nothing
    _, _, wheel, _ = _forces(0.0, 0.01, dql=-60e3)
    assert wheel[0] == 0.0 and wheel[1] == 0.0


@pytest.mark.parametrize('law', [0, 1])
@pytest.mark.parametrize('z', [(2e-4, -3e-4, 0.002, 0.01), (1e-3, 2e-3, 0.0085, 0.05), (-4e-3, 1e-3, -0.009, -0.02)])
def test_contact_jacobian_matches_finite_differences(law, z):
    f0, J, _, _ = _forces(*z, dql=5e3, dqr=-8e3, law=law)
    for j in range(4):
        h = 1e-7 * max(abs(z[j]), 1e-4)
        zp = list(z)
        zm = list(z)
        zp[j] += h
        zm[j] -= h
        fd = (_forces(*zp, dql=5e3, dqr=-8e3, law=law)[0] - _forces(*zm, dql=5e3, dqr=-8e3, law=law)[0]) / (2 * h)
        assert np.allclose(J[:, j], fd, rtol=1e-5, atol=1e-6 * max(1.0, np.abs(fd).max())), (j, J[:, j], fd)


def test_flange_spring_beyond_the_clearance():
    f, J, wheel, _ = _forces(0.0, 0.0, y=0.006)
    assert f[3] == 0.0 and wheel[4] == 0.0
    f, J, wheel, _ = _forces(0.0, 0.0, y=0.009, yd=0.0)
    assert f[3] == pytest.approx(-18e6 * 0.002) and wheel[4] == pytest.approx(18e6 * 0.002) and wheel[5] == 0.0
    f, J, wheel, _ = _forces(0.0, 0.0, y=-0.008, yd=-0.01)
    assert f[3] == pytest.approx(18e6 * 0.001 + 1e5 * 0.01) and wheel[5] == pytest.approx(f[3])
    # the damper never pulls the flange back onto the rail
    f, J, wheel, _ = _forces(0.0, 0.0, y=0.0071, yd=-0.1)
    assert f[3] == 0.0 and J[3, 2] == 0.0


def test_safety_limits_hand_values():
    t = math.tan(math.radians(70))
    assert wrl.nadal_limit(70, 0.3) == pytest.approx((t - 0.3) / (1 + 0.3 * t))
    assert wrl.nadal_limit(70, 0.3) == pytest.approx(1.3417, abs=1e-4)
    assert wrl.prudhomme_limit(113.9e3) == pytest.approx((10 + 113.9 / 3) * 1e3)
    assert wrl.klingel_wavelength(0.46, 0.75, 0.15) == pytest.approx(2 * math.pi * math.sqrt(0.46 * 0.75 / 0.15))


# -- known answers -------------------------------------------------------------------------
def test_klingel_wavelength_of_a_free_wheelset():
    v = 5.0
    t, X = hu.simulate(hu.free_wheelset(v, WS), duration=6.0, q0=[0.002, 0.0])
    measured = hu.zero_crossing_wavelength(t, X[:, 0], v)
    theory = wrl.klingel_wavelength(WS.r0, WS.b, WS.conicity)
    assert measured == pytest.approx(theory, rel=0.02)
    assert np.abs(X[:, 0]).max() < WS.clearance            # tread only: no flange contact
    # and the eigenvalue of the linear model
    _, f, _ = hu.least_damped(hu.eigenvalues(hu.free_wheelset(v, WS_LIN)))
    assert v / f == pytest.approx(theory, rel=0.02)


def _single_closed_form(ws, k_y, k_x, d):
    f11, f22 = ws.creep()
    kg = ws.axle_load * ws.conicity / ws.b
    return wrl.two_dof_critical_speed(ws.mass, ws.yaw_inertia, k_y + kg, 2 * k_x * d * d, 2 * f22, 2 * f11 * ws.b ** 2,
                                      2 * f22, 2 * f11 * ws.b * ws.conicity / ws.r0)


def test_critical_speed_of_a_suspended_wheelset():
    k_y, k_x, d = 1e6, 1e6, 1.0
    vc, f = hu.critical_speed(lambda v: hu.suspended_wheelset(v, WS_LIN, k_y, k_x, d), 5.0, 300.0)
    closed = _single_closed_form(WS_LIN, k_y, k_x, d)
    assert vc == pytest.approx(closed, rel=1e-3)
    assert 20 < vc < 150 and f > 0
    # a stiffer yaw suspension raises it (the closed form agrees there too)
    vc2, _ = hu.critical_speed(lambda v: hu.suspended_wheelset(v, WS_LIN, k_y, 4 * k_x, d), 5.0, 400.0)
    assert vc2 > 1.5 * vc and vc2 == pytest.approx(_single_closed_form(WS_LIN, k_y, 4 * k_x, d), rel=1e-3)


def test_critical_speed_of_a_rigid_two_axle_bogie():
    # primary springs so stiff that the wheelsets are fixed in the frame: the 2-DOF rigid
    # bogie, lateral creep 4 f22, yaw creep 4 (f11 b^2 + f22 l^2), gravitational 2 kg, 2 kg l^2
    l, mf, If, k_sy = 1.28, 2296.3, 3067.0, 7e5
    vc, _ = hu.critical_speed(lambda v: hu.two_axle_bogie(v, WS_LIN, frame_mass=mf, frame_yaw_inertia=If,
                                                          semi_wheelbase=l, k_px=1e12, k_py=1e12, k_sy=k_sy),
                              5.0, 300.0)
    f11, f22 = WS_LIN.creep()
    kg = WS_LIN.axle_load * WS_LIN.conicity / WS_LIN.b
    m, J = mf + 2 * WS_LIN.mass, If + 2 * (WS_LIN.yaw_inertia + WS_LIN.mass * l * l)
    b = WS_LIN.b
    closed = wrl.two_dof_critical_speed(m, J, k_sy + 2 * kg, 2 * kg * l * l, 4 * f22, 4 * (f11 * b * b + f22 * l * l),
                                        4 * f22, 4 * f11 * b * WS_LIN.conicity / WS_LIN.r0)
    assert vc == pytest.approx(closed, rel=5e-3)
    # its kinematic wavelength: Klingel's times sqrt(1 + l^2 / b^2), the classical formula
    # for equal creep coefficients (with f22 != f11 the factor is sqrt(1 + f22 l^2 / (f11 b^2)))
    v = 3.0
    eq = hu.with_(WS_LIN, f11=9e6, f22=9e6)
    _, f, _ = hu.least_damped(hu.eigenvalues(hu.two_axle_bogie(v, eq, semi_wheelbase=l, k_px=1e12, k_py=1e12, k_sy=0.0)))
    assert v / f == pytest.approx(wrl.rigid_bogie_klingel_wavelength(WS.r0, WS.b, WS.conicity, l), rel=0.02)


def test_limit_cycle_above_and_decay_below_the_critical_speed():
    k_y, k_x, d = 1e6, 1e6, 1.0
    vc = _single_closed_form(WS, k_y, k_x, d)
    runs = {}
    for ratio in (0.8, 1.2):
        t, X = hu.simulate(hu.suspended_wheelset(ratio * vc, WS, k_y, k_x, d), duration=8.0, q0=[0.002, 0.0])
        runs[ratio] = X[:, 0]
    below, above = runs[0.8], runs[1.2]
    assert np.abs(below[-1000:]).max() < 0.01 * 0.002                # decayed
    amp = np.abs(above[-1000:]).max()
    assert WS.clearance < amp < WS.clearance + 0.003                 # grew onto the flange, held there
    assert np.ptp(above[-1000:]) > 1.9 * WS.clearance                # both flanges: a cycle, not a drift
    # the cycle is sustained: the last two seconds have the amplitude of the two before
    assert np.abs(above[-2000:-1000]).max() == pytest.approx(amp, rel=0.02)


# -- the train models with creep -------------------------------------------------------------
@pytest.fixture(scope='module')
def creep_coach():
    return TrainPlant(vehicle='passenger', speed=60.0, track_class=5, track_length=3000.0, wheelset_model='creep')


@pytest.fixture(scope='module')
def creep_wagon():
    return TrainPlant(vehicle='freight', speed=20.0, track_class=5, track_length=3000.0, wheelset_model='creep')


@pytest.mark.parametrize('which', ['creep_coach', 'creep_wagon'])
def test_creep_fast_path_equals_step_path(which, request):
    plant = request.getfixturevalue(which)
    dur = 1.0
    res = simulate(plant, duration=dur, dt=0.002)
    fast = plant.simulate_fast(dur, dt=0.002)
    assert np.allclose(res.q, fast['x'][:, :plant.n], rtol=1e-9, atol=1e-12)
    assert np.abs(fast['x'][:, plant.joint_names.index('wheelset1_yaw')]).max() > 1e-6     # yaw is free
    for name in ('imu_centre', 'wheel_forces', 'derailment_quotient', 'lateral_force_sum'):
        assert name in res.outputs and np.all(np.isfinite(res.outputs[name]))
    Y, Q = fast['wheel']['Y'], fast['wheel']['Q']
    got = res.outputs['wheel_forces'].reshape(len(res.t), 4, 2, 2)
    assert np.allclose(got[..., 0], Y, rtol=1e-8, atol=1e-6) and np.allclose(got[..., 1], Q, rtol=1e-8, atol=1e-6)
    dq = res.outputs['derailment_quotient']
    assert np.allclose(dq[:, -2], dq[:, :8].max(axis=1)) and np.all(dq[:, -1] == pytest.approx(plant.nadal_limit))
    # the step path's derailment monitor (what /diagnostics reports) is the batch evaluation
    diag = plant.diagnostics(res.t[-1], np.r_[res.q[-1], res.qd[-1]])
    d = fast['derailment']
    assert diag['max_y_over_q_2m'] == pytest.approx(d['max_y_over_q_2m'], rel=1e-9)
    assert diag['max_flange_penetration'] == pytest.approx(d['max_flange_penetration_m'], abs=1e-12)
    assert diag['fault:derailed'] == float(d['derailed'][-1])


def test_derailment_is_flagged_and_latched(creep_wagon):
    p = creep_wagon
    N, n = 300, p._window(p.default_dt)
    assert n == 50                                   # 2 m at 20 m/s, 2 ms
    t = np.arange(N) * p.default_dt
    Q = np.full((N, 4, 2), 0.5 * p.axle_load)
    Y = np.zeros((N, 4, 2))
    y = np.zeros((N, 4))
    wheel = {'Y': Y, 'Q': Q, 'y': y}
    r = p.derailment(t, wheel)
    assert not r['derailed'].any() and r['time_s'] is None
    # Y/Q = 1.5 on one wheel from sample 50: the trailing 2 m mean passes Nadal (1.342) once
    # k/n > 1.342/1.5 of the window holds it
    Y[50:, 0, 0] = 1.5 * Q[50:, 0, 0]
    k = 50 + math.ceil(n * p.nadal_limit / 1.5) - 1
    r = p.derailment(t, wheel)
    assert r['time_s'] == pytest.approx(t[k]) and r['cause'] == 'Y/Q (2 m) over Nadal' and r['wheelset'] == 1
    assert not r['derailed'][:k].any() and r['derailed'][k:].all()          # every later sample marked
    # a flange penetration past h / tan(gamma) flags at once; the flag stays when it recedes
    Y[:] = 0.0
    y[120:130, 2] = -(p.vp['flange_clearance'] + p.flange_penetration_limit + 1e-4)
    r = p.derailment(t, wheel)
    assert r['time_s'] == pytest.approx(t[120]) and r['cause'] == 'flange penetration' and r['wheelset'] == 3
    assert r['derailed'][120:].all() and not r['derailed'][:120].any()
    assert p.flange_penetration_limit == pytest.approx(0.028 / math.tan(math.radians(70.0)))
    assert p.prudhomme_limit == pytest.approx(0.85 * (10 + p.axle_load / 3e3) * 1e3)   # EN 14363: wagons


def test_static_wheel_forces_on_perfect_track(creep_coach):
    p = TrainPlant(vehicle='passenger', speed=40.0, wheelset_model='creep', irregularities=[], track_length=2000.0)
    r = p.wheel_rail(np.array([0.0]), p.initial_state()[None])
    q0 = 0.5 * p.axle_load
    assert np.allclose(r['Q'], q0) and p.axle_load == pytest.approx(113.9e3, rel=1e-3)
    assert np.allclose(r['Y'], q0 * math.tan(p.params['tread_contact_angle']))   # the tread's normal force only
    assert np.allclose(r['H'], 0.0)


def test_lateral_forces_balance_the_weight_on_a_cant(tmp_path):
    # a uniform cross-level c (left rail high): at rest in the level frame the four wheelsets'
    # lateral forces on the track must carry the weight component, sum H = -4 W c / (2 b)
    # (toward the low rail), up to the second-order load x contact-angle terms
    c = 0.006
    s = np.arange(0.0, 3000.0, 0.25)
    f = tmp_path / 'cant.csv'
    np.savetxt(f, np.column_stack([s, np.full_like(s, c)]), delimiter=',', header='s,crosslevel', comments='')
    p = TrainPlant(vehicle='passenger', speed=20.0, profile_csv=str(f), lead_in=50.0, wheelset_model='creep')
    r = p.simulate_fast(30.0)
    H = r['wheel']['H'][-500:].sum(axis=1)
    want = -4 * p.axle_load * c / (2 * p.vp['contact_semi_spacing'])
    assert H.mean() == pytest.approx(want, rel=0.02)
    assert np.ptp(H) < 0.01 * abs(want)                                # settled
    y = r['x'][-1, [p.joint_names.index(f'wheelset{i}_y') for i in range(1, 5)]]
    assert np.all(y < 0) and np.all(np.abs(y) < p.vp['flange_clearance'])   # shifted to the low rail, on the tread


def test_substep_convergence_of_the_nonlinear_runs():
    kw = dict(vehicle='passenger', speed=90.0, track_class=5, track_length=2000.0, wheelset_model='creep')
    a = TrainPlant(**kw).simulate_fast(3.0)
    try:
        train_mbs.WHEELRAIL_H = 6.25e-5
        fine_plant = TrainPlant(**kw)
        assert fine_plant.ss.discretise(0.002).n_sub == 32
        b = fine_plant.simulate_fast(3.0)
    finally:
        train_mbs.WHEELRAIL_H = 5e-4
    k = a['t'] > 1.0
    assert a['acc'][k, 1, 1].std() == pytest.approx(b['acc'][k, 1, 1].std(), rel=0.03)
    assert a['wheel']['H'][k].std() == pytest.approx(b['wheel']['H'][k].std(), rel=0.03)


def test_the_coach_has_a_hunting_speed_and_is_stable_below(creep_coach):
    def zeta(v):
        p = TrainPlant(vehicle='passenger', speed=v, wheelset_model='creep', irregularities=[], track_length=2000.0)
        return p.linear_modes()[0][0]
    assert zeta(40.0) > 0.02
    assert zeta(120.0) < 0.0


def test_track_following_model_is_unchanged_by_the_creep_option():
    a = TrainPlant(vehicle='passenger', speed=60.0, track_class=5, track_length=2000.0)
    assert a.n == 27 and 'wheelset1_yaw' not in a.joint_names and not hasattr(a, 'nadal_limit')
    c = TrainPlant(vehicle='passenger', speed=60.0, track_class=5, track_length=2000.0, wheelset_model='creep')
    assert c.n == 31 and 'wheelset1_yaw' in c.joint_names
    f = TrainPlant(vehicle='freight', speed=20.0, track_class=5, track_length=2000.0, wheelset_model='creep')
    assert f.n == 35 + 4 + 2 + 8 and 'sideframe1L_x' in f.joint_names and 'bolster1_yaw' in f.joint_names


@pytest.mark.parametrize('kw, name', [({'wheelset_model': 'rigid'}, 'wheelset_model'),
                                      ({'wheelset_model': 'creep', 'creep_law': 'polach'}, 'creep_law'),
                                      ({'wheelset_model': 'creep', 'passenger.conicity': 0.0}, 'passenger.conicity'),
                                      ({'wheelset_model': 'creep', 'wheel_rail_friction': -0.1}, 'wheel_rail_friction')])
def test_bad_creep_parameters_are_refused_with_one_line(kw, name):
    with pytest.raises(ParameterError) as exc:
        TrainPlant(**kw)
    assert f"'{name}'" in str(exc.value) and '\n' not in str(exc.value)


def test_nonlinear_contact_parameters_reach_the_integrator():
    # friction coefficient and creep law live only in the nonlinear part (the linear state
    # matrices are identical): two plants in one process must still run differently, i.e. no
    # cache of the discretisation may hand one plant the other's contact parameters
    kw = dict(vehicle='passenger', speed=60.0, track_class=4, track_length=2000.0, wheelset_model='creep')
    runs = {}
    for name, extra in (('mu0.3', {}), ('mu0.1', {'wheel_rail_friction': 0.1}), ('linear', {'creep_law': 'linear'})):
        p = TrainPlant(**kw, **extra)
        runs[name] = (p, p.simulate_fast(1.0)['wheel']['H'])
    a, b, c = (runs[k][0] for k in ('mu0.3', 'mu0.1', 'linear'))
    assert np.array_equal(a.ss.A, b.ss.A) and np.array_equal(a.ss.A, c.ss.A)
    for other in ('mu0.1', 'linear'):
        assert not np.allclose(runs['mu0.3'][1], runs[other][1], rtol=1e-3), other
