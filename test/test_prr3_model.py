"""3PRR plant: kinematics, constraint Jacobian, Lagrange/null-space dynamics, checks."""
import math

import numpy as np
import pytest

from admt_ros.core.interfaces import ModelError
from admt_ros.core.params import ParameterError
from admt_ros.core.sim import simulate
from admt_ros.models import prr3_kernels as K
from admt_ros.models.prr3 import Eq21Reference, Prr3Robot, RehabReference


@pytest.fixture(scope='module')
def robot():
    return Prr3Robot()


def _random_q(rng, robot):
    q = robot.inverse_kinematics(0.33, 0.02, 0.2)
    return q + rng.normal(0.0, 0.05, 12)


def test_ik_satisfies_constraints_and_fk_inverts(robot):
    for (y, z, psi) in [(0.35, 0.0, 0.0), (0.3, 0.05, 0.3), (0.4, -0.03, -0.34)]:
        q = robot.inverse_kinematics(y, z, psi)
        assert np.max(np.abs(K.constraints(q, robot.prm))) < 1e-14
        # Eq. 7 as printed has the same zero set
        assert np.max(np.abs(K.paper_constraints(q, robot.prm))) < 1e-14
        for guess in (None, q + 0.01):
            qf = robot.forward_kinematics(q[9:12], guess=guess)
            np.testing.assert_allclose(qf, q, atol=1e-11)


def test_fk_reports_missing_assembly(robot):
    with pytest.raises(ModelError, match='legs 2 and 3 cannot meet'):
        robot.forward_kinematics([0.25, 0.0, 1.5])
    with pytest.raises(ModelError, match='leg 1 cannot reach'):
        robot.forward_kinematics([-0.05, 0.6, -0.3])     # Eq. 21 at t = 0


def test_paper_eq7_jacobian_is_rank_deficient_ours_is_not(robot):
    q = robot.inverse_kinematics(0.35, 0.0, 0.2)
    sp = np.linalg.svd(K.paper_jacobian(q, robot.prm), compute_uv=False)
    A, _ = K.jacobian(q, q, robot.prm, False)
    so = np.linalg.svd(A, compute_uv=False)
    assert sp[-1] < 1e-12 * sp[0]           # rows 2x and 3x are tangent: rank 8
    assert so[-1] > 1e-2 * so[0]            # full rank 9
    # rails at x = +-b (Table 1) admit no pose at all: x-rows need R_xx = 2/sqrt(3) > 1
    prm = robot.prm.copy()
    prm[8], prm[9] = robot.params['b'], -robot.params['b']
    f = K.paper_constraints(q, prm)
    assert abs(f[3] - f[6]) > 0.05


def test_jacobian_quadratic_term_and_coriolis_match_finite_differences(robot):
    rng = np.random.default_rng(1)
    q = _random_q(rng, robot)
    qd = rng.normal(0.0, 1.0, 12)
    A, quad = K.jacobian(q, qd, robot.prm, True)
    eps = 1e-6
    E = np.eye(12)
    Afd = np.array([(K.constraints(q + eps * e, robot.prm) - K.constraints(q - eps * e, robot.prm)) / (2 * eps)
                    for e in E]).T
    np.testing.assert_allclose(A, Afd, atol=1e-8)
    h = 1e-4
    f2 = (K.constraints(q + h * qd, robot.prm) - 2 * K.constraints(q, robot.prm)
          + K.constraints(q - h * qd, robot.prm)) / h ** 2
    np.testing.assert_allclose(quad, f2, atol=1e-6)
    np.testing.assert_allclose(K.quad_terms(q, qd, robot.prm), quad, atol=1e-13)
    # Lagrange: c = Mdot qd - dT/dq, G = -dU/dq
    M, c, G = K.mass_coriolis_gravity(q, qd, robot.prm)
    assert np.allclose(M, M.T) and np.linalg.eigvalsh(M)[0] > 0
    Mdot = np.zeros((12, 12))
    dT = np.zeros(12)
    for j in range(12):
        Mp = K.mass_coriolis_gravity(q + eps * E[j], qd, robot.prm)[0]
        Mn = K.mass_coriolis_gravity(q - eps * E[j], qd, robot.prm)[0]
        dM = (Mp - Mn) / (2 * eps)
        Mdot += dM * qd[j]
        dT[j] = 0.5 * qd @ dM @ qd
    np.testing.assert_allclose(c, Mdot @ qd - dT, atol=1e-8)
    z = np.zeros(12)
    prm0 = robot.prm.copy()
    prm0[10] = 0.0
    dU = np.array([(K.energy(q + eps * e, z, prm0)[1] - K.energy(q - eps * e, z, prm0)[1]) / (2 * eps) for e in E])
    np.testing.assert_allclose(G, -dU, atol=1e-8)


def test_null_space_elimination_equals_lagrange_multiplier_solution(robot):
    """Eq. 18 against the full DAE (Eq. 14 with the multipliers) solved as a KKT system."""
    q = robot.inverse_kinematics(0.32, 0.03, 0.25)
    v = np.array([0.2, -0.1, 0.15])
    F = np.array([5.0, -3.0, 12.0])
    qd, Mr, rhs = robot.reduced_model(q, v, F)
    vd = np.linalg.solve(Mr, rhs)
    A, _ = K.jacobian(q, q, robot.prm, False)
    S = K.null_space(q, robot.prm)
    assert np.max(np.abs(A @ S)) < 1e-15
    np.testing.assert_allclose(qd, S @ v)
    M, c, G = K.mass_coriolis_gravity(q, qd, robot.prm)
    Q = K.generalized_force(q, F, np.zeros(3), 0.0, robot.prm)
    quad = K.quad_terms(q, qd, robot.prm)
    KKT = np.block([[M, A.T], [A, np.zeros((9, 9))]])
    sol = np.linalg.solve(KKT, np.concatenate([Q + G - c, -quad]))
    np.testing.assert_allclose(sol[9:12], vd, rtol=1e-9, atol=1e-10)
    assert np.allclose(Mr, Mr.T) and np.linalg.eigvalsh(Mr)[0] > 0


def test_energy_conserved_with_forces_off():
    r = Prr3Robot(g=0.0, load_force=0.0, initial_velocity=[0.3, -0.2, 0.1])
    x = r.initial_state()
    E0 = r.energy(x)
    dE = 0.0
    for k in range(1000):
        x = r.step(k * 1e-3, x, np.zeros(3), 1e-3)
        dE = max(dE, abs(r.energy(x) - E0))
    assert dE < 1e-10 * E0 + 1e-13
    assert np.max(np.abs(x[12:] - [0.3, -0.2, 0.1])) > 1e-3     # it really moved
    # with gravity and the constant load (both conservative), until it nears a singularity;
    # the 20 N fall is fast (1 m/s): RK4 sub-steps of 0.25 ms keep the O(h^4) error below 1e-9
    for load, n, sub in ((0.0, 200, 1), (20.0, 120, 4)):
        r = Prr3Robot(load_force=load, substeps=sub)
        x = r.initial_state()
        E0 = r.energy(x)
        for k in range(n):
            x = r.step(k * 1e-3, x, np.zeros(3), 1e-3)
            assert abs(r.energy(x) - E0) < 1e-9 * abs(E0)
            assert r.last_residual < 1e-11
        assert x[1] < 0.3       # the platform fell (kinetic energy comparable to E0)


def test_free_fall_into_singularity_stops_with_model_error_not_nan():
    r = Prr3Robot(load_force=0.0)
    x = r.initial_state()
    with pytest.raises(ModelError, match='singular'):
        for k in range(2000):
            x = r.step(k * 1e-3, x, np.zeros(3), 1e-3)
            assert np.all(np.isfinite(x))
    res = simulate(Prr3Robot(load_force=0.0), None, None, duration=2.0)
    assert res.error and 'singular' in res.error
    assert np.all(np.isfinite(res.q)) and res.t[-1] < 2.0


def test_closed_loop_run_constraints_null_space_and_spd(robot):
    from admt_ros.control.fuzzy import MamdaniFuzzy
    r = Prr3Robot()
    ref = RehabReference(r)
    c = MamdaniFuzzy(3, e_gain=[100.0], de_gain=[1.0], u_gain=[400.0])
    res = simulate(r, c, ref, duration=1.0, record_diagnostics=True)
    assert res.error is None
    d = res.diagnostics
    assert np.max(d['constraint_residual']) < 1e-11
    assert np.nanmax(d['constraint_drift_step']) < 1e-8      # before projection, per step
    assert np.min(d['reduced_mass_min_eig']) > 0.1
    # A S = 0 and S^T M S SPD along the run (every 50th sample, from the recorded sliders)
    q = r._q0.copy()
    for k in range(0, len(res.t), 50):
        q = r.forward_kinematics(res.q[k], guess=q)
        A, _ = K.jacobian(q, q, r.prm, False)
        S = K.null_space(q, r.prm)
        assert np.max(np.abs(A @ S)) < 1e-14
        M = K.mass_coriolis_gravity(q, q * 0, r.prm)[0]
        Mr = S.T @ M @ S
        assert np.max(np.abs(Mr - Mr.T)) < 1e-14 and np.linalg.eigvalsh(Mr)[0] > 0


def test_rehab_reference_derivatives_and_task_output(robot):
    ref = RehabReference(robot, amplitude=0.35, omega=1.3)
    h = 1e-5
    for t in (0.0, 0.7, 2.1, 4.0):
        a, b, c = ref(t - h), ref(t), ref(t + h)
        np.testing.assert_allclose(b.qd, (c.q - a.q) / (2 * h), atol=1e-7)
        np.testing.assert_allclose(b.qdd, (c.qd - a.qd) / (2 * h), atol=1e-6)
        pose = b.task['platform_reference'].values
        assert abs(np.linalg.norm(pose[3:]) - 1.0) < 1e-12
        psi = 0.35 * math.sin(1.3 * t)
        # roll about paper x = rotation about world Y (REP 103 mapping)
        assert pose[4] == pytest.approx(math.sin(psi / 2), abs=1e-12)


def test_unreachable_references_are_refused_with_first_time(robot):
    with pytest.raises(ParameterError, match=r"'amplitude'.*t=0\.0000 s"):
        RehabReference(robot, height=0.7).check(1.0)
    # large roll: legs reach their limit part-way through the motion
    ref = RehabReference(robot, amplitude=1.2)
    with pytest.raises(ParameterError) as ei:
        ref.check(6.3)
    msg = str(ei.value)
    t_bad = float(msg.split('t=')[1].split(' s')[0])
    assert 0.0 < t_bad < 1.6
    RehabReference(robot).check(12.6)         # the paper's motion is fine
    with pytest.raises(ParameterError, match='no assembly'):
        Eq21Reference(robot).check(6.3)


def test_bad_parameters_are_one_line_errors():
    with pytest.raises(ParameterError, match="'branches'"):
        Prr3Robot(branches=[1, 1, 1])
    with pytest.raises(ParameterError, match="'l'"):
        Prr3Robot(l=-1.0)
    with pytest.raises(ParameterError, match="'initial_pose'"):
        Prr3Robot(initial_pose=[0.9, 0.0, 0.0])
    with pytest.raises(ParameterError, match="'disturbance'"):
        Prr3Robot(disturbance='kick')
    r = Prr3Robot()
    with pytest.raises(ModelError):
        r.step(0.0, r.initial_state(), np.array([np.nan, 0.0, 0.0]), 1e-3)


def test_impulse_and_equivalent_short_pulse_agree():
    base = dict(load_force=20.0, disturbance_force=[0.0, -0.5, 0.0], disturbance_moment=0.01,
                disturbance_time=0.0105)
    ri = Prr3Robot(disturbance='impulse', **base)
    rp = Prr3Robot(disturbance='pulse', disturbance_duration=1e-4,
                   **{**base, 'disturbance_force': [0.0, -5000.0, 0.0], 'disturbance_moment': 100.0})
    r0 = Prr3Robot(load_force=20.0)
    hold = np.array([10.0, 8.0, 5.0])
    xs = [r.initial_state() for r in (ri, rp, r0)]
    for k in range(40):
        xs = [r.step(k * 1e-3, x, hold, 1e-3) for r, x in zip((ri, rp, r0), xs)]
    vi, vp, v0 = (x[12:] for x in xs)
    assert np.max(np.abs(vi - v0)) > 1e-2               # the kick changed the motion
    np.testing.assert_allclose(vi, vp, atol=2e-3 * np.max(np.abs(vi - v0)) + 1e-6)


def test_joint_dynamics_reproduces_plant_acceleration(robot):
    jd = Prr3Robot().joint_dynamics()
    r = Prr3Robot()
    q = r.inverse_kinematics(0.34, -0.02, 0.15)
    v = np.array([0.05, -0.02, 0.03])
    F = np.array([20.0, 15.0, -4.0])
    _, Mr, rhs = r.reduced_model(q, v, F)
    M, h = jd.mass_and_bias(q[9:12], v)
    np.testing.assert_allclose(np.linalg.solve(M, F - h), np.linalg.solve(Mr, rhs), rtol=1e-9)
    assert jd.mass_matrix(q[9:12]).shape == (3, 3)


def test_outputs_markers_diagnostics(robot):
    x = robot.initial_state()
    out = robot.outputs(0.0, x)
    assert out['platform'].kind == 'pose'
    np.testing.assert_allclose(out['platform'].values[:3], [0.0, 0.0, 0.35])   # world: z up
    assert list(out['link_angles'].labels) == ['alpha_1', 'alpha_2', 'alpha_3']
    mk = robot.markers(0.0, x)
    assert {m.kind for m in mk} >= {'line_list', 'sphere_list', 'cylinder'}
    assert all(np.all(np.isfinite(m.points)) for m in mk)
    d = robot.diagnostics(0.0, x)
    assert d['constraint_residual'] < 1e-14 and np.isfinite(d['energy'])


def test_prr3_and_fuzzy_core_never_import_rclpy():
    import subprocess
    import sys
    code = ('import sys, admt_ros.models.prr3, admt_ros.control.fuzzy, admt_ros.reproduce.prr3; '
            'sys.exit(1 if "rclpy" in sys.modules else 0)')
    assert subprocess.run([sys.executable, '-c', code]).returncode == 0


def test_fuzzy_rejects_a_sudden_movement_pulse():
    """Section 5/6: the fuzzy law repels the patient's sudden movement and returns to the path."""
    from admt_ros.control.fuzzy import MamdaniFuzzy
    kw = dict(disturbance='pulse', disturbance_force=[0.0, -40.0, 0.0], disturbance_moment=2.0,
              disturbance_time=0.5, disturbance_duration=0.1)
    runs = {}
    for name, extra in (('calm', {}), ('pulse', kw)):
        r = Prr3Robot(**extra)
        c = MamdaniFuzzy(3, e_gain=[100.0], de_gain=[1.0], u_gain=[400.0])
        runs[name] = simulate(r, c, RehabReference(r), duration=1.2)
        assert runs[name].error is None
    calm, hit = runs['calm'], runs['pulse']
    e_calm = np.abs(calm.q - calm.q_ref).max(axis=1)
    e_hit = np.abs(hit.q - hit.q_ref).max(axis=1)
    during = (hit.t >= 0.5) & (hit.t <= 0.6)
    late = hit.t >= 1.0
    assert np.max(e_hit[during] - e_calm[during]) > 1e-4          # the pulse is felt
    assert np.max(e_hit) < 0.03 * 0.8                              # still < 3 % of the stroke
    assert np.max(np.abs(e_hit[late] - e_calm[late])) < 5e-5       # and it is gone 0.4 s later
    # the force answers the pulse: larger than in the calm run while it acts
    assert np.max(np.abs(hit.u[during])) > np.max(np.abs(calm.u[during])) + 5.0
