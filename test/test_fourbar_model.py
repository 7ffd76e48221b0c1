"""Four-bar plant: kinematics, inverse dynamics, contact model, energy, convergence."""
import math

import numpy as np
import pytest

from admt_ros.core.interfaces import ModelError
from admt_ros.core.params import ParameterError
from admt_ros.core.sim import simulate
from admt_ros.models import fourbar_core as core
from admt_ros.models.fourbar import FourBarPlant, LoopClosureError, hertz_stiffness, prbm_stiffness


def test_defaults_are_the_tables():
    m = FourBarPlant()
    assert m.params['lengths'] == [0.08, 0.01, 0.075, 0.055]
    assert m.params['masses'] == [1.405, 7.866, 6.407]
    assert m.params['clearance'] == 0.0005 and m.params['bearing_radius'] == 0.001
    assert m.params['restitution'] == 0.9 and m.params['poisson'] == [0.5, 0.5]
    assert m.params['compliant_stiffness'] == 4.05
    assert m.params['crank_speed_rpm'] == 70.0
    # six drive cycles take 6 * 60/70 = 5.14 s (the paper's 5.16 s)
    assert 6 * 2 * math.pi / m.omega == pytest.approx(5.143, abs=1e-3)


def test_hertz_and_prbm_stiffness():
    # conformal journal-in-bearing radius R_B R_J / (R_B - R_J) = 1 mm
    assert hertz_stiffness(1e-3, 5e-4, [207e9] * 2, [0.5] * 2) == pytest.approx(5.82e9, rel=2e-3)
    assert hertz_stiffness(1e-3, 5e-4, [207e9] * 2, [0.3] * 2) == pytest.approx(4.80e9, rel=2e-3)
    # Eq. 3 as printed (external spheres) is softer by sqrt(3)
    ext = hertz_stiffness(1e-3, 5e-4, [207e9] * 2, [0.5] * 2, 'external')
    assert 5.82e9 / ext == pytest.approx(math.sqrt(3), rel=2e-3)
    # Eq. 10 with Table 3: K = E w t^3 / (12 * 2 R dtheta)
    k = prbm_stiffness(207e9, 0.01, 0.001, 0.1981, 0.1075)
    assert k == pytest.approx(4.05, rel=1e-3)
    m = FourBarPlant(configuration='clearance_compliant', compliant_from_geometry=True, compliant_arc_angle=0.2)
    assert m.k1 == pytest.approx(4.05 * 0.1075 / 0.2, rel=1e-3)


def test_bad_parameters_one_line():
    with pytest.raises(ParameterError, match="'configuration'"):
        FourBarPlant(configuration='rigid')
    with pytest.raises(ParameterError, match="'clearance'"):
        FourBarPlant(clearance=0.002)
    with pytest.raises(ParameterError, match="'lengths'.*4 elements"):
        FourBarPlant(lengths=[0.1, 0.2])


def test_loop_closure_refused_with_the_angle():
    # |B - O4| = 0.13 m at theta2 = pi exceeds coupler + rocker = 0.11 m
    bad = [0.08, 0.05, 0.05, 0.06]
    with pytest.raises(ParameterError, match=r"'lengths': cannot close the loop at crank angle theta2 = "):
        FourBarPlant(configuration='ideal', lengths=bad)
    m = FourBarPlant(configuration='ideal', lengths=bad, drive='command', amplitude_deg=0.0, theta0=0.5)
    x = m.initial_state()
    with pytest.raises(LoopClosureError, match=r'theta2 = 180.0000 deg') as ei:
        m.step(0.0, x, np.array([math.pi]), 1e-3)
    assert isinstance(ei.value, ModelError)


def test_ideal_kinematics_close_and_differentiate():
    m = FourBarPlant(configuration='ideal')
    l1, l2, l3, l4 = m.lengths
    h = 1e-6
    for t in np.linspace(0.0, 0.85, 9):
        th2, w2, a2 = m.crank_motion(t)
        th3, th4, w3, w4, al3, al4, h3, h4 = m.kinematics(th2, w2, a2)
        J = l2 * np.exp(1j * th2) + l3 * np.exp(1j * th3)
        C = l1 + l4 * np.exp(1j * th4)
        assert abs(J - C) < 1e-12
        p1 = m.kinematics(*m.crank_motion(t + h))
        p0 = m.kinematics(*m.crank_motion(t - h))
        assert (p1[1] - p0[1]) / (2 * h) == pytest.approx(w4, rel=1e-5, abs=1e-6)
        assert (p1[3] - p0[3]) / (2 * h) == pytest.approx(al4, rel=1e-4, abs=1e-3)


@pytest.mark.parametrize('cfg', ['ideal', 'two_compliant'])
def test_crank_moment_power_balance(cfg):
    """M w2 = dE/dt for the 1-DOF linkages (kinetic + gravity + spring energy)."""
    m = FourBarPlant(configuration=cfg, compliant_stiffness=4.05, compliant_stiffness_2=2.0)
    l1, l2, l3, l4 = m.lengths
    m2, m3, m4 = m.params['masses']
    a2, a3, a4 = m.params['com_ratios']
    I2, I3, I4 = m.inertias
    g = m.params['gravity']

    def energy(t):
        th2, w2, al2 = m.crank_motion(t)
        th3, th4, w3, w4, *_ = m.kinematics(th2, w2, al2)
        vB = l2 * w2 * 1j * np.exp(1j * th2)
        vG3 = vB + a3 * l3 * w3 * 1j * np.exp(1j * th3)
        T = 0.5 * (I2 + m2 * (a2 * l2) ** 2) * w2 ** 2 + 0.5 * m3 * abs(vG3) ** 2 + 0.5 * I3 * w3 ** 2 \
            + 0.5 * (I4 + m4 * (a4 * l4) ** 2) * w4 ** 2
        V = g * (m2 * a2 * l2 * math.sin(th2) + m3 * (l2 * math.sin(th2) + a3 * l3 * math.sin(th3))
                 + m4 * a4 * l4 * math.sin(th4))
        V += 0.5 * m.k1 * ((th3 - th2) - m.phi0) ** 2 + 0.5 * m.k2 * ((th4 - th3) - m.psi0) ** 2
        return T + V

    h = 1e-6
    for t in np.linspace(0.01, 0.84, 7):
        th2, w2, al2 = m.crank_motion(t)
        M, _ = m.crank_moment_ideal(th2, w2, al2)
        dE = (energy(t + h) - energy(t - h)) / (2 * h)
        assert M * w2 == pytest.approx(dE, rel=1e-5, abs=1e-6)


@pytest.mark.parametrize('cfg', ['clearance', 'clearance_compliant'])
def test_energy_conserved_without_damping(cfg):
    """Crank held still (Theta = 0), c_e = 1: kinetic + gravity + spring + contact energy constant."""
    m = FourBarPlant(configuration=cfg, amplitude_deg=0.0, restitution=1.0, rtol=1e-10, atol=1e-12,
                     compliant_stiffness=4.05)
    l1, l2, l3, l4 = m.lengths
    m2, m3, m4 = m.params['masses']
    a2, a3, a4 = m.params['com_ratios']
    I2, I3, I4 = m.inertias
    g = m.params['gravity']
    K, c = m.hertz_K, m.params['clearance']
    th2 = m.crank_angle(0.0)

    def energy(x):
        th3, th4, w3, w4 = x[1], x[2], x[4], x[5]
        T = 0.5 * (I3 + m3 * (a3 * l3) ** 2) * w3 ** 2 + 0.5 * (I4 + m4 * (a4 * l4) ** 2) * w4 ** 2
        V = g * (m3 * a3 * l3 * math.sin(th3) + m4 * a4 * l4 * math.sin(th4))
        V += 0.5 * m.k1 * ((th3 - th2) - m.phi0) ** 2
        e = l2 * np.exp(1j * th2) + l3 * np.exp(1j * th3) - l1 - l4 * np.exp(1j * th4)
        dl = abs(e) - c
        V += K * max(dl, 0.0) ** 2.5 / 2.5
        return T + V

    x = m.initial_state()
    E0 = energy(x)
    drift = 0.0
    for k in range(300):
        x = m.step(k * 1e-3, x, np.zeros(1), 1e-3)
        drift = max(drift, abs(energy(x) - E0))
    assert x[8] >= 2  # it did bounce
    # energy scale: the gravity work over the clearance, m g c ~ 0.07 J
    assert drift < 1e-6


def test_small_clearance_tends_to_ideal():
    ideal = FourBarPlant(configuration='ideal').run(0.4)
    cl = FourBarPlant(configuration='clearance', clearance=2e-6, bearing_radius=1e-3).run(0.4)
    err = np.abs(cl['q'][:, 2] - ideal['q'][:, 2]).max()
    assert err < 2e-3
    err_big = np.abs(FourBarPlant(configuration='clearance').run(0.4)['q'][:, 2] - ideal['q'][:, 2]).max()
    assert err < err_big


def test_step_path_equals_compiled_run():
    m = FourBarPlant(configuration='clearance')
    res = simulate(m, duration=0.2, dt=1e-3)
    r = m.run(0.2)
    assert np.array_equal(res.q, r['q'])
    assert np.array_equal(res.outputs['contact'][:, 2], r['impacts'])
    assert res.outputs['contact'][:, 3].max() == pytest.approx(r['peak_force'].max())
    assert np.allclose(res.effort[:, 0], r['moment'])


def test_command_drive_follows_the_profile():
    """Position commands sampled from Eq. 19 reproduce the built-in drive closely."""
    prof = FourBarPlant(configuration='clearance_compliant')
    cmd = FourBarPlant(configuration='clearance_compliant', drive='command')
    assert cmd.command_field == 'position' and prof.command_field == 'effort'
    dt = 1e-3
    x = cmd.initial_state()
    for k in range(150):
        x = cmd.step(k * dt, x, np.array([prof.crank_angle((k + 1) * dt)]), dt)
    r = prof.run(0.15)
    assert abs(x[0] - r['q'][-1, 0]) < 1e-12
    assert np.abs(x[1:3] - r['q'][-1, 1:3]).max() < 5e-3


def test_non_finite_state_raises():
    m = FourBarPlant(configuration='clearance')
    x = m.initial_state()
    x[4] = np.nan
    with pytest.raises(ModelError):
        m.step(0.0, x, np.zeros(1), 1e-3)
    with pytest.raises(ModelError):
        FourBarPlant(drive='command').step(0.0, m.initial_state(), np.array([np.inf]), 1e-3)


def test_outputs_and_markers():
    m = FourBarPlant(configuration='clearance')
    x = m.initial_state()
    for k in range(50):
        x = m.step(k * 1e-3, x, np.zeros(1), 1e-3)
    o = m.outputs(0.05, x)
    assert o['clearance'].labels == ('e_x', 'e_y', 'r', 'delta')
    ex, ey, r, dl = o['clearance'].values
    assert r == pytest.approx(math.hypot(ex, ey)) and dl == pytest.approx(r - 0.0005)
    assert o['contact'].labels[:3] == ('force', 'mode', 'impacts')
    assert o['contact'].values[1] in (0.0, 1.0, 2.0)
    kinds = {mk.ns for mk in m.markers(0.05, x)}
    assert kinds == {'links', 'joints', 'clearance'}
    assert all(np.all(np.isfinite(mk.points)) for mk in m.markers(0.05, x))


def test_convergence_against_tolerance_and_scipy():
    """Impact count and peak force change < 2% when the tolerance is halved and agree with
    scipy's solve_ivp on the same equations (horizon before the chaotic divergence)."""
    from admt_ros.models.fourbar_scipy import run_solve_ivp
    T = 0.3
    a = FourBarPlant(configuration='clearance').run(T)['state']
    b = FourBarPlant(configuration='clearance', rtol=5e-9, atol=5e-11).run(T)['state']
    assert a[8] >= 20
    assert abs(a[8] - b[8]) <= 0.02 * a[8]
    assert abs(a[16] - b[16]) <= 0.02 * a[16]
    s = run_solve_ivp(FourBarPlant(configuration='clearance', max_substep=1e-3), T)
    assert abs(s['impacts'] - a[8]) <= 0.02 * a[8]
    assert s['max_force'] == pytest.approx(a[16], rel=0.02)
    # the compliant case is regular: converged over the full six cycles
    c1 = FourBarPlant(configuration='clearance_compliant').run(5.16)['state']
    c2 = FourBarPlant(configuration='clearance_compliant', rtol=5e-9, atol=5e-11).run(5.16)['state']
    assert abs(c1[8] - c2[8]) <= 0.02 * c1[8]
    assert c1[16] == pytest.approx(c2[16], rel=0.02)
    assert c1[17] == pytest.approx(c2[17], rel=0.02)


def test_mode_times_add_up():
    r = FourBarPlant(configuration='clearance').run(0.5)
    x = r['state']
    assert x[13] + x[14] + x[15] == pytest.approx(0.5, abs=1e-9)
    assert x[13] > 0 and x[15] > 0
    assert set(np.unique(r['mode'])) <= {0.0, 1.0, 2.0}
    assert core.NX == len(x)


def test_synthesised_linkage_config_drives_the_plant(tmp_path):
    """A plant config written by `admt-ros synth fourbar` loads into the plant, and the
    rocker angle at each precision input angle equals the synthesised output angle."""
    import json

    from admt_ros.cli import main
    from admt_ros.core.params import load_params_yaml
    cfg, js = tmp_path / 'fb.yaml', tmp_path / 's.json'
    if main(['synth', 'fourbar', '--points', '3', '--plant-config', str(cfg), '--json', str(js), '--quiet']) != 0:
        pytest.fail('synth fourbar failed')
    m = FourBarPlant(**load_params_yaml(cfg, 'fourbar_plant'))
    assert not m.needs_command                               # crank prescribed: the plant runs alone
    sol = next(s for s in json.loads(js.read_text())['solutions'] if s.get('selected', True))
    for psi, phi in zip(sol['psi_deg'], sol['phi_deg']):
        th3, th4 = m.loop_closure(math.radians(psi + sol['psi0_deg']))
        assert math.degrees(th4) % 360 == pytest.approx((phi + sol['phi0_deg']) % 360, abs=1e-6)


@pytest.mark.parametrize('cfg,cfg_ideal', [('clearance', 'ideal'), ('clearance_compliant', 'two_compliant')])
def test_crank_moment_small_clearance_limit(cfg, cfg_ideal):
    """Newton-Euler crank moment of the clearance models (Eqs. 13/17) -> virtual-work moment of
    the 1-DOF linkage (Eq. 18) as the clearance closes."""
    a = FourBarPlant(configuration=cfg, clearance=2e-6, restitution=0.3, compliant_stiffness_2=0.0).run(1.0)
    b = FourBarPlant(configuration=cfg_ideal, compliant_stiffness_2=0.0).run(1.0)
    d = a['moment'] - b['moment']
    scale = np.sqrt(np.mean(b['moment'] ** 2))
    assert np.sqrt(np.mean(d ** 2)) < 0.03 * scale + 0.02
    assert np.median(np.abs(d)) < 0.005


@pytest.mark.parametrize('cfg', ['ideal', 'clearance'])
def test_evaluate_keeps_the_last_sample_only(cfg):
    """evaluate() answers a repeated (t, x) from its last result (the node asks twice a step)
    and anything else afresh: a changed state, in place or not, or another time."""
    m, fresh = FourBarPlant(configuration=cfg), FourBarPlant(configuration=cfg)
    x = m.initial_state()
    x1 = m.step(0.0, x, np.zeros(1), 1e-3)
    e0 = m.evaluate(0.0, x)
    assert m.evaluate(0.0, x) is e0 and not e0.flags.writeable
    e1 = m.evaluate(1e-3, x1)
    assert not np.array_equal(e1, e0)
    np.testing.assert_array_equal(e1, fresh.evaluate(1e-3, x1))
    y = x1.copy()
    y[:2] += 0.01                             # the same array changed in place (crank / coupler angle)
    np.testing.assert_array_equal(m.evaluate(1e-3, y), fresh.evaluate(1e-3, y))
    assert not np.array_equal(m.evaluate(1e-3, y), e1)
    np.testing.assert_array_equal(m.evaluate(2e-3, x1), fresh.evaluate(2e-3, x1))
