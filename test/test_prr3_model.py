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


def test_compiled_joint_dynamics_equals_the_python_path():
    """Prr3JointDynamics.mass_and_bias (one kernel call, FK warm-started) against the Python FK and
    reduced model, bit for bit, along a path, after a jump the warm start cannot follow, and where
    no assembly exists (the same ModelError)."""
    r = Prr3Robot()
    new_jd, old_jd = r.joint_dynamics(), r.joint_dynamics()
    ref = RehabReference(r)
    for t in np.linspace(0.0, 6.3, 200):
        smp = ref(float(t))
        for a, b in zip(new_jd.mass_and_bias(smp.q, smp.qd), old_jd.mass_and_bias_reference(smp.q, smp.qd)):
            np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(new_jd._q, old_jd._q)
    far = r.inverse_kinematics(-0.35, 0.0, 0.1)[9:12]     # the other side of a singularity: FK re-seeds
    v = np.array([0.1, -0.2, 0.05])
    for a, b in zip(new_jd.mass_and_bias(far, v), old_jd.mass_and_bias_reference(far, v)):
        np.testing.assert_array_equal(a, b)
    for bad in ([0.25, 0.0, 1.5], [-0.05, 0.6, -0.3]):
        assert _outcome(new_jd.mass_and_bias, bad, v) == _outcome(old_jd.mass_and_bias_reference, bad, v)
        assert _outcome(new_jd.mass_and_bias, bad, v)[0] == 'ModelError'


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


# ----------------------------------------------------------------------------- compiled per-step path
# Prr3Robot.step (K.advance + K.post_step), outputs (K.world_pose) and the IK / rehabilitation
# reference (K.inverse_kinematics, K.rehab_reference) against the Python paths they replace,
# kept callable as step_reference, outputs_reference, inverse_kinematics_reference, call_reference.

def _outcome(fn, *args):
    try:
        return 'ok', fn(*args)
    except (ModelError, ParameterError) as exc:
        return type(exc).__name__, str(exc)


def _assert_same(new, ref):
    """Both returned the same array bit for bit, or raised the same error with the same text."""
    assert new[0] == ref[0], (new, ref)
    if new[0] == 'ok':
        np.testing.assert_array_equal(new[1], ref[1])
    else:
        assert new[1] == ref[1]


def _both(robot, t, x, u, dt):
    new = _outcome(robot.step, t, x, u, dt)
    _assert_same(new, _outcome(robot.step_reference, t, x, u, dt))
    return new


def test_compiled_step_raises_the_reference_errors_on_crafted_states():
    r = Prr3Robot()
    x = r.initial_state()
    z3 = np.zeros(3)
    xi = x.copy()
    xi[3] = np.inf
    cases = {   # (x, u, dt) -> the start of the ModelError both paths must raise, word for word
        'non-finite or malformed state': [(xi, z3, 1e-3), (x[:14], z3, 1e-3), (xi, np.array([0.0, np.nan]), 1e-3)],
        'non-finite or malformed slider forces': [(x, np.array([0.0, np.nan, 0.0]), 1e-3),
                                                  (x, np.array([0.0, 1.0]), 1e-3)],
        'constraint projection failed': [(x, np.full(3, 1e12), 1e-3)],
        'singular configuration near sliders': [(x, np.full(3, 1e300), 1e-3)],     # a solve in the RK4 fails
    }
    for head, runs in cases.items():
        for (xx, uu, dt) in runs:
            kind, msg = _both(r, 0.0, xx, uu, dt)
            assert kind == 'ModelError' and msg.startswith(head), (head, msg)
    # the projection residual: a 50 ms step at 1 m/s with a loose projection tolerance
    rr = Prr3Robot(projection_tol=1e-2, initial_velocity=[1.0, -1.0, 0.5])
    kind, msg = _both(rr, 0.0, rr.initial_state(), z3, 5e-2)
    assert msg.startswith('constraint projection failed (residual 0.000134)'), msg
    # S^T M S: a platform without inertia on massless links (built without the start-up check)
    rs = Prr3Robot(platform_inertia_factor=0.0, link_mass=1e-12, link_inertia_factor=0.0)
    kind, msg = _both(rs, 0.0, x, z3, 1e-3)
    assert msg.startswith('t=0.001000s: reduced mass matrix S^T M S not positive definite'), msg
    # free fall: the compiled path meets the singular configuration (cond) at the same step with
    # the same text; with the cond check off it meets the assembly-signature flip instead
    for kw, head in (({}, 'singular configuration (cond of the constraint Jacobian'),
                     ({'singular_cond': 1e300}, 'the robot crossed a singular configuration (assembly signature')):
        rf = Prr3Robot(load_force=0.0, **kw)
        xf = rf.initial_state()
        for k in range(2000):
            kind, out = _both(rf, k * 1e-3, xf, z3, 1e-3)
            if kind != 'ok':
                break
            xf = out
        assert kind == 'ModelError' and head in out and 200 < k < 400, (k, out)


def test_compiled_step_signature_is_right_for_any_state_passed_in():
    """The signature of x is reused from the previous step only when x is that step's result:
    states on the two sides of a singularity, interleaved, step exactly as the reference."""
    r = Prr3Robot()
    up = r.initial_state()
    down = np.concatenate([r.inverse_kinematics(-0.35, 0.0, 0.1), np.zeros(3)])
    assert r.signature(up[:12]) != r.signature(down[:12])
    u = np.array([3.0, -2.0, 1.0])
    xs = [up, down]
    for k in range(12):
        i = k % 2 if k < 6 else (k // 3) % 2
        kind, out = _both(r, k * 1e-3, xs[i], u, 1e-3)
        assert kind == 'ok', out
        xs[i] = out
    # the state array the caller passes in is not modified
    x = up.copy()
    r.step(0.0, x, u, 1e-3)
    np.testing.assert_array_equal(x, up)


@pytest.mark.parametrize('name', ['prr3_rehab_fuzzy', 'prr3_rehab_smbsc', 'prr3_rehab_fl'])
def test_compiled_paths_follow_the_python_reference_bit_for_bit(name):
    """300 closed-loop steps of each shipped 3PRR scenario's models, and with a pulse, an impulse
    between two steps' instants and sub-steps: states, forces, plant and reference outputs equal."""
    from admt_ros.core import scenario as scn
    variants = [{}, {'disturbance': 'pulse', 'disturbance_time': 0.1003, 'disturbance_duration': 0.05,
                     'disturbance_force': [0.0, -40.0, 0.0], 'disturbance_moment': 2.0},
                {'disturbance': 'impulse', 'disturbance_time': 0.1505, 'disturbance_force': [0.0, -0.5, 0.0],
                 'disturbance_moment': 0.01, 'substeps': 3}]
    if name != 'prr3_rehab_fuzzy':
        variants = variants[:1]
    for extra in variants:
        runs = []
        for python in (False, True):
            s = scn.load(name)
            s.plant.params.update(extra)
            plant, ctrl, ref = scn.build(s)
            if python:
                plant.step, plant.outputs, ref = plant.step_reference, plant.outputs_reference, ref.call_reference
                model = getattr(ctrl, 'model', None)
                if model is not None:       # SMBSC, FL: the reduced model S^T M S from the sliders
                    model.mass_and_bias = model.mass_and_bias_reference
            runs.append(simulate(plant, ctrl, ref, duration=0.3, dt=s.dt))
        new, old = runs
        assert new.error is None and old.error is None
        for key in ('q', 'qd', 'u', 'q_ref', 'qd_ref', 'qdd_ref'):
            np.testing.assert_array_equal(getattr(new, key), getattr(old, key), err_msg=f'{name} {extra} {key}')
        assert new.outputs.keys() == old.outputs.keys() and new.ref_task.keys() == old.ref_task.keys()
        for k in new.outputs:
            np.testing.assert_allclose(new.outputs[k], old.outputs[k], rtol=0, atol=1e-15, err_msg=k)
        for k in new.ref_task:
            np.testing.assert_allclose(new.ref_task[k], old.ref_task[k], rtol=0, atol=1e-12, err_msg=k)
        if not extra:
            calm = new.q
        else:                   # the disturbance really acted (the segment path was exercised)
            assert np.max(np.abs(new.q - calm)) > 1e-6, extra


def test_compiled_outputs_equal_the_reference_in_every_quaternion_branch():
    from admt_ros.models.prr3 import P_WORLD
    r = Prr3Robot()
    rng = np.random.default_rng(7)
    seen = set()
    for _ in range(4000):
        x = np.concatenate([rng.normal(0.0, 0.3, 3), rng.uniform(-math.pi, math.pi, 3), rng.normal(0.0, 1.0, 9)])
        new, old = r.outputs(0.0, x), r.outputs_reference(0.0, x)
        assert new.keys() == old.keys()
        for k in new:
            assert (new[k].kind, tuple(new[k].labels), new[k].frame) == (old[k].kind, tuple(old[k].labels), old[k].frame)
            np.testing.assert_allclose(new[k].values, old[k].values, rtol=0, atol=1e-15, err_msg=k)
        Rw = P_WORLD @ K.rotation(*x[3:6]) @ P_WORLD.T
        tr = np.trace(Rw)
        seen.add(0 if tr > 0 else 1 if Rw[0, 0] > Rw[1, 1] and Rw[0, 0] > Rw[2, 2] else 2 if Rw[1, 1] > Rw[2, 2] else 3)
    assert seen == {0, 1, 2, 3}
    # the output arrays are the model's own (writing to them does not write to the state)
    x = r.initial_state()
    x0 = x.copy()
    for o in r.outputs(0.0, x).values():
        o.values[:] = 7.0
    np.testing.assert_array_equal(x, x0)


def test_compiled_ik_and_rehab_reference_agree_with_python_to_1e_12():
    rng = np.random.default_rng(3)
    for br in ([1, 1, -1], [-1, 1, -1], [1, -1, 1]):
        r = Prr3Robot(branches=br)
        n_ok = 0
        for _ in range(1500):
            y, z, psi = rng.uniform(-0.6, 0.6), rng.uniform(-0.3, 0.3), rng.uniform(-1.5, 1.5)
            new = _outcome(r.inverse_kinematics, y, z, psi, 'somewhere')
            old = _outcome(r.inverse_kinematics_reference, y, z, psi, 'somewhere')
            assert new[0] == old[0], (y, z, psi, new, old)
            if new[0] == 'ok':
                n_ok += 1
                assert np.max(np.abs(new[1] - old[1])) <= 1e-12
            else:
                assert new[1] == old[1] and "parameter 'somewhere'" in new[1] and 'unreachable' in new[1]
        assert 300 < n_ok < 1400          # both reachable and unreachable poses were drawn
    robot = Prr3Robot()
    for params in ({}, {'amplitude': 0.5, 'omega': 2.3, 'phase': 0.4, 'height': 0.3, 'z': 0.05},
                   {'amplitude': -0.2, 'omega': 0.0, 'height': 0.42, 'z': -0.08}):
        ref = RehabReference(robot, **params)
        for t in np.concatenate([np.linspace(0.0, 12.6, 1261), rng.uniform(0.0, 100.0, 300)]):
            a, b = ref(float(t)), ref.call_reference(float(t))
            for key in ('q', 'qd', 'qdd'):
                assert np.max(np.abs(getattr(a, key) - getattr(b, key))) <= 1e-12, (params, t, key)
            assert a.task.keys() == b.task.keys()
            pa, pb = a.task['platform_reference'], b.task['platform_reference']
            assert pa.kind == pb.kind and np.max(np.abs(pa.values - pb.values)) <= 1e-12
    # unreachable (leg 1 too short once psi < -0.85 rad): the same ParameterError, word for word
    ref = RehabReference(robot, amplitude=1.2)
    kinds = set()
    for t in (0.0, 3.0, 3.9, 4.0, 4.5, 5.0):
        new, old = _outcome(ref, t), _outcome(ref.call_reference, t)
        _assert_same((new[0], new[1].q if new[0] == 'ok' else new[1]), (old[0], old[1].q if old[0] == 'ok' else old[1]))
        kinds.add(new[0])
    assert kinds == {'ok', 'ParameterError'}
    # the start-up check screened by one compiled loop stops where the sample-by-sample check does
    from admt_ros.models.prr3 import _SliderReference
    for params, t_end in (({'amplitude': 1.2}, 6.3), ({'height': 0.7}, 1.0), ({'amplitude': 0.8, 'omega': 3.0}, 3.0),
                          ({'singular_cond': 60.0}, 12.6)):
        plant = Prr3Robot(singular_cond=params.pop('singular_cond')) if 'singular_cond' in params else robot
        r2 = RehabReference(plant, **params)
        new, old = _outcome(r2.check, t_end), _outcome(_SliderReference.check, r2, t_end)
        assert new == old and new[0] == 'ParameterError', (params, new, old)
    RehabReference(robot).check(12.6)
    kind, msg = _outcome(ref, 4.0)
    assert kind == 'ParameterError' and msg.startswith("parameter 'amplitude': reference unreachable at t=4.0000 s")
    assert 'leg ' in msg and 'needs sin(alpha_' in msg
