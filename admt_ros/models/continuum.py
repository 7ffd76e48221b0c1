"""Planar lumped continuum arm: n modules, q = [s_1..s_n, theta_1..theta_n] (2n DOF).

Reading of the paper (docs/continuum.md has the derivation):

* Module i is a prismatic spring-damper of length s_i followed by a joint theta_i that
  turns the next module. Segment i points along the absolute angle
  a_i = theta_1 + ... + theta_{i-1} (a_1 = 0: the first module extends along +z),
  so the tip of module i is p_i = sum_{j<=i} s_j (sin a_j, cos a_j) in the x-z plane,
  which is Eq. 29 generalised to n modules (x = sum s_j sin a_j, z = sum s_j cos a_j).
* Mass M_i sits at p_i; rod i (inertia I_i) turns with phi_i = theta_1 + ... + theta_i.
* Springs k_1i (rest length S_0i) and dampers c_1i act on s_i; rotational springs k_2i and
  dampers c_2i act on theta_i; gravity g along -z.
* Lagrange (Eq. 1) gives I(q) q'' + C(q, q') + G(q) = u + d (Eq. 2) with
  I = sum M_i J_i^T J_i + sum I_i a_i a_i^T,
  C = sum M_i J_i^T (J_i' q') + damping, G = gravity + spring forces.

The kernels are compiled with numba (the 1 kHz loop needs microseconds per call) and live in
:mod:`.continuum_kernels`; the whole closed loop compiled is :mod:`.continuum_loop`.
"""
from __future__ import annotations

import math

import numpy as np

from ..core.interfaces import (JointDynamics, MarkerSpec, ModelError, Output, PlantModel,
                               RefSample, Reference)
from ..core.params import Param, ParameterError
from ..core.lazy import forward, lazy_module

# the compiled kernels, imported on the first call (importing this module loads no numba)
K = lazy_module('admt_ros.models.continuum_kernels')
#: the plant's integrators (= continuum_kernels.INTEGRATORS; test_graph_description checks it)
INTEGRATORS = ('rosenbrock', 'rk4')
# the kernels were part of this module's namespace: ``from admt_ros.models.continuum import tip``
__getattr__ = forward(__name__, (
    '_axpy', '_chol_solve_into', 'circle_sample', '_deriv_into', 'energy', '_force', '_G2',
    '_id_partials_into', '_jacobians', '_lu_factor_into', '_lu_solve_into', 'mass_bias',
    '_mass_bias_core', '_mass_bias_into', 'mass_bias_jacobian', '_pieces', 'rk4_advance',
    'rk4_bounded_advance', '_rk4_bounded_advance_wk', 'RK4_HALF_DISK', 'RK4_SAFETY', '_rk4_work',
    'ROS2', 'ROS34PW2', 'ROS34PW2_T', '_ros_work', 'rosenbrock_advance', '_rosenbrock_advance_wk',
    '_rosenbrock_step', 'rosenbrock_tableau', '_sandwich_fro', 'spectral_radius_bound', 'tip'), K)

# ----------------------------------------------------------------------------- model


def _n(p):
    return p['n_modules']


TABLE1 = dict(  # the paper's Table 1 (4 modules, 8 DOF)
    mass=[0.2, 0.15, 0.15, 0.1], inertia=[0.001] * 4,
    k_linear=[30.0, 25.0, 15.0, 15.0], k_angular=[30.0, 25.0, 15.0, 15.0],
    c_linear=[10.0] * 4, c_angular=[10.0] * 4,
    rest_length=[0.2, 0.2, 0.15, 0.15],
)


def _vector(a, n) -> bool:
    """A writable C-contiguous float64 vector of length n (what a compiled kernel may write into)."""
    return (isinstance(a, np.ndarray) and a.dtype == np.float64 and a.shape == (n,) and a.flags.c_contiguous
            and a.flags.writeable)


class ContinuumArm(PlantModel):
    """Lumped planar continuum arm (paper: 4 modules, 8 DOF, Table 1)."""

    kind = 'continuum'
    default_dt = 1e-3
    MASS_PARAMS = ('mass', 'inertia')
    REFERENCES = {
        'point_to_point': 'admt_ros.models.continuum:PointToPoint',
        'circle': 'admt_ros.models.continuum:CircleReference',
    }
    PARAMS = (
        Param('n_modules', 4, 'number of modules n (2n DOF)', '', 'int', min=1, max=32),
        Param('mass', TABLE1['mass'], 'module masses M_i', 'kg', 'float_array', min=0.0, exclusive_min=True, length='n_modules'),
        Param('inertia', TABLE1['inertia'], 'rod inertias I_i', 'kg m^2', 'float_array', min=0.0, exclusive_min=True, length='n_modules'),
        Param('k_linear', TABLE1['k_linear'], 'prismatic spring stiffness k_1i', 'N/m', 'float_array', min=0.0, length='n_modules'),
        Param('k_angular', TABLE1['k_angular'], 'rotational spring stiffness k_2i (Table 1 prints N/m)', 'N m/rad', 'float_array', min=0.0, length='n_modules'),
        Param('c_linear', TABLE1['c_linear'], 'prismatic damping c_1i', 'N s/m', 'float_array', min=0.0, length='n_modules'),
        Param('c_angular', TABLE1['c_angular'], 'rotational damping c_2i', 'N m s/rad', 'float_array', min=0.0, length='n_modules'),
        Param('rest_length', TABLE1['rest_length'], 'spring rest lengths S_0i', 'm', 'float_array', length='n_modules'),
        Param('rod_length', 0.2, 'rod length l (drawing only; Eq. 29 does not use it)', 'm', 'float', min=0.0),
        Param('gravity', 9.81, 'gravitational acceleration g (along -z)', 'm/s^2', 'float', min=0.0),
        Param('damping', True, 'include the dampers c_1i, c_2i', '', 'bool'),
        Param('initial_position', [0.3, 0.25, 0.2, 0.15, 0.15, 0.1, 0.05, 0.05], 'q(0) = [s_1..s_n, theta_1..theta_n] (case 1 p_i and angles)', 'm, rad', 'float_array', length=lambda p: 2 * p['n_modules']),
        Param('initial_velocity', [0.0] * 8, "q'(0)", 'm/s, rad/s', 'float_array', length=lambda p: 2 * p['n_modules']),
        Param('integrator', 'rosenbrock', "plant integrator: 'rosenbrock' (ROS34PW2, L-stable, exact Jacobian: stable at any "
              "step, docs/continuum.md §4) or 'rk4' (classical RK4, each sub-step cut so that h rho(J) <= 0.9 x 2.6155, "
              'rho bounded from the Jacobian at every sub-step)', '', 'str', choices=INTEGRATORS),
        Param('max_substep', 1e-3, 'longest integrator sub-step, an accuracy choice only: stability never needs it '
              "('rosenbrock' is L-stable, 'rk4' cuts its own sub-steps from the Jacobian); the convergence table "
              'is in docs/continuum.md §4', 's', 'float', min=0.0, exclusive_min=True),
        Param('disturbance', [0.0] * 8, 'disturbance d added to every generalised force while active', 'N, N m', 'float_array', length=lambda p: 2 * p['n_modules']),
        Param('disturbance_start', 1.5, 'disturbance on from', 's', 'float', min=0.0),
        Param('disturbance_end', 2.5, 'disturbance off at', 's', 'float', min=0.0),
    )

    def __init__(self, **params):
        super().__init__(**params)
        p = self.params
        n = self.n = p['n_modules']
        if p['disturbance_end'] < p['disturbance_start']:
            raise ParameterError('disturbance_end', f">= disturbance_start ({p['disturbance_start']}) required (got {p['disturbance_end']})")
        self._arr = tuple(np.asarray(p[k], float) for k in
                          ('mass', 'inertia', 'k_linear', 'rest_length', 'k_angular', 'c_linear', 'c_angular'))
        self._g = float(p['gravity'])
        self._damp = bool(p['damping'])
        self._dist = np.asarray(p['disturbance'], float)
        self._ton, self._toff = float(p['disturbance_start']), float(p['disturbance_end'])
        self._hmax = float(p['max_substep'])
        self._integrator = p['integrator']
        # the kernels' model arguments after (t, x, u, dt, hmax), built once: advance and step_into
        self._kargs = (self._dist, self._ton, self._toff, *self._arr, self._g, self._damp)
        self._into_ok = None                # step_into: the arrays its kernel was last allowed to write
        self.joint_names = tuple(f's{i + 1}' for i in range(n)) + tuple(f'theta{i + 1}' for i in range(n))
        self.input_names = tuple(f'F_s{i + 1}' for i in range(n)) + tuple(f'F_theta{i + 1}' for i in range(n))

    # -- PlantModel ---------------------------------------------------------------------
    def initial_state(self):
        return np.concatenate([self.params['initial_position'], self.params['initial_velocity']]).astype(float)

    def step(self, t, x, u, dt):
        x_new, ok = self.advance(t, x, u, dt)[:2]
        if not ok:
            raise ModelError('continuum state became non-finite or the mass matrix lost positive definiteness')
        return x_new

    def step_into(self, t, x, u, dt, t_next, pos, vel, eff):
        """:meth:`step` and the joint_states arrays in one compiled call
        (``K.rosenbrock_advance_into``; the efforts are the inputs, one per joint): the plant
        node's step path. The interface's composition where the integrator is rk4 or the arrays
        are not the float64 vectors of length 2n it writes."""
        ok = self._into_ok                  # the arrays last checked (the node passes the same three)
        if not (ok is not None and pos is ok[0] and vel is ok[1] and eff is ok[2]):
            N = 2 * self.n
            if self._integrator != 'rosenbrock' or not (_vector(pos, N) and _vector(vel, N) and _vector(eff, N)):
                return super().step_into(t, x, u, dt, t_next, pos, vel, eff)
            self._into_ok = (pos, vel, eff)
        x_new, ok = K.rosenbrock_advance_into(float(t), np.asarray(x, float), np.asarray(u, float), float(dt),
                                              self._hmax, *self._kargs, *K.ROS34PW2_T, pos, vel, eff)
        if not ok:
            raise ModelError('continuum state became non-finite or the mass matrix lost positive definiteness')
        return x_new

    def advance(self, t, x, u, dt):
        """(x(t + dt), ok, sub-steps taken) with u held; no exception."""
        args = self._kargs
        x = np.asarray(x, float)
        u = np.asarray(u, float)
        if self._integrator == 'rk4':
            return K.rk4_bounded_advance(float(t), x, u, float(dt), self._hmax, *args, K.RK4_SAFETY)
        return K.rosenbrock_advance(float(t), x, u, float(dt), self._hmax, *args, *K.ROS34PW2_T)

    def measure(self, x):
        N = 2 * self.n
        return x[:N], x[N:]

    def end_effector(self, q):
        x, z, th = K.tip(np.asarray(q, float), self.n)
        return x, z, th

    def output_kinds(self):
        return {'end_effector': 'point'}

    def outputs(self, t, x):
        ex, ez, th = K.tip(x[:2 * self.n], self.n)
        return {'end_effector': Output('point', np.array([ex, 0.0, ez]))}

    def positions(self, q):
        """Base plus the n module tips, (n + 1, 3) in world (x, 0, z)."""
        P, _, _ = K._jacobians(np.asarray(q, float), self.n)
        pts = np.zeros((self.n + 1, 3))
        pts[1:, 0] = P[:, 0]
        pts[1:, 2] = P[:, 1]
        return pts

    def marker_note(self) -> str:
        """What the drawing of the markers shows (admt-ros draw puts it under the title)."""
        return 'modules s_i blue, lumped masses orange, rigid rods (angles θ_i) grey'

    def marker_key(self) -> list:
        """(label, colour) of every colour the markers use (admt-ros draw's colour key)."""
        return [('modules s_i', (0.2, 0.5, 0.9)), ('lumped masses', (0.9, 0.4, 0.1)), ('rigid rods θ_i', (0.3, 0.3, 0.3))]

    def markers(self, t, x):
        q = x[:2 * self.n]
        pts = self.positions(q)
        out = [MarkerSpec('continuum', 0, 'line_strip', pts, scale=(0.01, 0, 0), color=(0.2, 0.5, 0.9, 1.0)),
               MarkerSpec('continuum', 1, 'sphere_list', pts[1:], scale=(0.04, 0.04, 0.04), color=(0.9, 0.4, 0.1, 1.0))]
        # rods: length l along phi_i at each mass
        l = self.params['rod_length']
        phi = np.cumsum(q[self.n:])
        rods = []
        for i in range(self.n):
            c = pts[i + 1]
            d = 0.5 * l * np.array([math.sin(phi[i]), 0.0, math.cos(phi[i])])
            rods += [c - d, c + d]
        out.append(MarkerSpec('continuum', 2, 'line_list', np.array(rods), scale=(0.006, 0, 0), color=(0.3, 0.3, 0.3, 1.0)))
        return out

    def body_frames(self, t, position):
        """world -> base_link -> link_1 -> ... -> link_n: link i sits at mass i (the tip of
        module i, where ``markers`` draws it) with its z axis along rod i (angle
        theta_1 + ... + theta_i about y); link_n is the end effector (Eq. 29)."""
        from ..core.frames import rot_y, tree
        q = np.asarray(position, float)[:2 * self.n]
        pts = self.positions(q)
        phi = np.cumsum(q[self.n:])
        poses = {'base_link': (pts[0], np.eye(3))}
        parents = {'base_link': 'world'}
        for i in range(self.n):
            poses[f'link_{i + 1}'] = (pts[i + 1], rot_y(phi[i]))
            parents[f'link_{i + 1}'] = 'base_link' if i == 0 else f'link_{i}'
        return tree(poses, parents)

    def diagnostics(self, t, x):
        N = 2 * self.n
        m, I, k1, s0, k2, c1, c2 = self._arr
        return {'energy_j': float(K.energy(x[:N], x[N:], m, I, k1, s0, k2, self._g))}

    def joint_dynamics(self):
        return ContinuumDynamics(self)

    def compiled_loop(self, controller, reference):
        return compile_loop(self, controller, reference)

    # -- helpers ------------------------------------------------------------------------
    def mass_bias(self, q, qd):
        m, I, k1, s0, k2, c1, c2 = self._arr
        return K.mass_bias(np.asarray(q, float), np.asarray(qd, float), m, I, k1, s0, k2, c1, c2, self._g, self._damp)

    def energy(self, x):
        N = 2 * self.n
        m, I, k1, s0, k2, c1, c2 = self._arr
        return float(K.energy(x[:N], x[N:], m, I, k1, s0, k2, self._g))


class ContinuumDynamics(JointDynamics):
    def __init__(self, arm: ContinuumArm):
        self.arm = arm
        self.n = 2 * arm.n

    def mass_matrix(self, q):
        return self.arm.mass_bias(q, np.zeros_like(q))[0]

    def bias(self, q, qd):
        return self.arm.mass_bias(q, qd)[1]

    def mass_and_bias(self, q, qd):
        return self.arm.mass_bias(q, qd)

# ----------------------------------------------------------------------------- references


class PointToPoint(Reference):
    """Case studies 1 and 2: hold q_f (the paper's p_f and desired angles)."""

    kind = 'point_to_point'
    PARAMS = (Param('target', [0.4, 0.35, 0.3, 0.25, 0.25, 0.2, 0.1, 0.1],
                    'q_f = [s_1..s_n, theta_1..theta_n]', 'm, rad', 'float_array'),)

    def __init__(self, plant=None, **params):
        super().__init__(plant, **params)
        self._q = np.asarray(self.params['target'], float)
        if plant is not None and len(self._q) != len(plant.joint_names):
            raise ParameterError('target', f'must have {len(plant.joint_names)} elements, got {len(self._q)}')
        self._z = np.zeros_like(self._q)
        self._has_ee = plant is not None
        self._ee = None             # the target's end effector: computed on the first sample

    def task_kinds(self):
        return {'end_effector_reference': 'point'} if self._has_ee else {}

    def __call__(self, t):
        if self._has_ee and self._ee is None:
            ex, ez, _ = K.tip(self._q, len(self._q) // 2)
            self._ee = {'end_effector_reference': Output('point', np.array([ex, 0.0, ez]))}
        return RefSample(self._q, self._z, self._z, self._ee or {})


def circle_ik(t, fixed_theta, s1, s2, radius=1.0, omega=2.0, center=(0.0, 0.0)):
    """Exact inverse kinematics of case 3 (Eq. 30 fixed, s_3, s_4 solved; n = 4).

    Returns (q, q', q'') at time(s) t for (x, z) = center + radius (cos wt, sin wt).
    """
    t = np.asarray(t, float)
    th1, th2, th3, _ = fixed_theta
    a2, a3 = th1 + th2, th1 + th2 + th3
    # [sin a2 sin a3; cos a2 cos a3] [s3; s4] = [x - s2 sin th1; z - s1 - s2 cos th1]
    A = np.array([[math.sin(a2), math.sin(a3)], [math.cos(a2), math.cos(a3)]])
    Ainv = np.linalg.inv(A)
    cx, cz = center
    c, s = np.cos(omega * t), np.sin(omega * t)
    rhs = np.stack([cx + radius * c - s2 * math.sin(th1), cz + radius * s - s1 - s2 * math.cos(th1)])
    drhs = np.stack([-radius * omega * s, radius * omega * c])
    ddrhs = np.stack([-radius * omega ** 2 * c, -radius * omega ** 2 * s])
    return Ainv @ rhs, Ainv @ drhs, Ainv @ ddrhs


class CircleReference(Reference):
    """Case study 3: end effector on (x, z) = (cos 2t, sin 2t) (Eq. 28) via exact IK."""

    kind = 'circle'
    PARAMS = (
        Param('theta', [math.pi / 10, math.pi / 8, math.pi / 5, math.pi / 6], 'fixed angles theta_1..4 (Eq. 30)', 'rad', 'float_array', length=4),
        Param('s1', 0.3, 'fixed s_1 (Eq. 30)', 'm', 'float'),
        Param('s2', 0.4, 'fixed s_2 (Eq. 30)', 'm', 'float'),
        Param('radius', 1.0, 'circle radius', 'm', 'float', min=0.0, exclusive_min=True),
        Param('omega', 2.0, 'angular rate of the circle', 'rad/s', 'float'),
        Param('center', [0.0, 0.0], 'circle centre (x, z)', 'm', 'float_array', length=2),
    )

    def __init__(self, plant=None, **params):
        super().__init__(plant, **params)
        if plant is not None and len(plant.joint_names) != 8:
            raise ParameterError('reference', 'circle needs the 4-module (8 DOF) arm of the paper')
        p = self.params
        self._th = np.asarray(p['theta'], float)
        self._args = (self._th, p['s1'], p['s2'], p['radius'], p['omega'], tuple(p['center']))
        # s34(t) = const + cos_c cos(wt) + sin_c sin(wt): the exact solution of Eq. 29 at Eq. 30
        c = self.rounded_paper_coefficients()
        self._c3 = np.array([c['s3']['const'], c['s3']['cos'], c['s3']['sin']])
        self._c4 = np.array([c['s4']['const'], c['s4']['cos'], c['s4']['sin']])
        self._q = np.array([p['s1'], p['s2'], 0.0, 0.0, *self._th])
        self._w = float(p['omega'])
        self._r = float(p['radius'])
        self._cx, self._cz = (float(v) for v in p['center'])

    def task_kinds(self):
        return {'end_effector_reference': 'point'}

    def __call__(self, t):
        q, qd, qdd, ee = np.empty(8), np.empty(8), np.empty(8), np.empty(3)
        K.circle_sample(float(t), self._q, self._c3, self._c4, self._w, self._r, self._cx, self._cz, q, qd, qdd, ee)
        return RefSample(q, qd, qdd, {'end_effector_reference': Output('point', ee)})

    def rounded_paper_coefficients(self):
        """Coefficients of Eq. 31 (s3 = a sin 2t + b cos 2t + c, s4 = ...) from the exact IK."""
        th, s1, s2, r, w, _ = self._args
        a2, a3 = th[0] + th[1], th[0] + th[1] + th[2]
        Ainv = np.linalg.inv(np.array([[math.sin(a2), math.sin(a3)], [math.cos(a2), math.cos(a3)]]))
        cx, cz = self._args[5]
        const = Ainv @ np.array([cx - s2 * math.sin(th[0]), cz - s1 - s2 * math.cos(th[0])])
        cos_c = Ainv @ np.array([r, 0.0])
        sin_c = Ainv @ np.array([0.0, r])
        return {'s3': {'sin': sin_c[0], 'cos': cos_c[0], 'const': const[0]},
                's4': {'sin': sin_c[1], 'cos': cos_c[1], 'const': const[1]}}


# ----------------------------------------------------------------------------- compiled loop
# instance attributes that would make an object differ from its class's compiled form
_OVERRIDES = {'step', 'advance', 'measure', 'outputs', 'joint_efforts', 'applied_effort', 'diagnostics',
              'input_joints', 'command_names', 'compute', 'reset', 'mass_and_bias', 'mass_bias', '__call__'}


def _plain(obj, cls):
    return type(obj) is cls and not (_OVERRIDES & set(vars(obj)))


def _model_args(arm):
    m, I, k1, s0, k2, c1, c2 = arm._arr
    return m, I, k1, s0, k2, c1, c2, arm._g, arm._damp


def compile_loop(plant, controller, reference):
    """A :class:`~.continuum_loop.CompiledLoop` for (plant, controller, reference), or None if one of
    them has no compiled form (``ContinuumArm.compiled_loop``)."""
    from ..control.fl import FeedbackLinearization
    from ..control.smbsc import SMBSC
    from ..core.references import ConstantReference
    from .continuum_loop import LAW_FL, LAW_NONE, LAW_SMBSC, REF_CIRCLE, REF_CONST, REF_NONE, CompiledLoop
    if not _plain(plant, ContinuumArm):
        return None
    N = len(plant.joint_names)
    no_gain = np.zeros(N)
    gains = (0.0, 0.0, 0.0, 2.0, 0)
    model = _model_args(plant)
    kp = kd = no_gain
    if controller is None:
        law = LAW_NONE
    elif _plain(controller, SMBSC) or _plain(controller, FeedbackLinearization):
        dyn = controller.model
        if not (_plain(dyn, ContinuumDynamics) and _plain(dyn.arm, ContinuumArm) and dyn.arm.n == plant.n):
            return None
        model = _model_args(dyn.arm)
        if isinstance(controller, SMBSC):
            law = LAW_SMBSC
            gains = (float(controller.k1), float(controller.k2), float(controller.dbar), float(controller.gexp),
                     int(controller._mode_id))
        else:
            law = LAW_FL
            kp, kd = np.asarray(controller.kp, float), np.asarray(controller.kd, float)
    else:
        return None
    c3 = c4 = np.zeros(3)
    circ = (0.0, 0.0, 0.0, 0.0)
    ree = None
    rq = np.zeros(N)
    if reference is None:
        ref = REF_NONE
    elif _plain(reference, CircleReference):
        ref = REF_CIRCLE
        rq, c3, c4 = reference._q, reference._c3, reference._c4
        circ = (float(reference._w), float(reference._r), float(reference._cx), float(reference._cz))
        ree = np.zeros(3)
    elif _plain(reference, PointToPoint) or _plain(reference, ConstantReference):
        s = reference(0.0)
        if len(s.q) != N or np.any(s.qd) or np.any(s.qdd):
            return None
        ref = REF_CONST
        rq = np.array(s.q, float)
        if 'end_effector_reference' in s.task:
            ree = np.array(s.task['end_effector_reference'].values, float)
        if set(s.task) - {'end_effector_reference'}:
            return None
    else:
        return None
    return CompiledLoop(plant, law, model, gains, kp, kd, ref, rq, c3, c4, circ, ree)
