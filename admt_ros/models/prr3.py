"""3PRR parallel rehabilitation robot (prr3 paper, Eqs. 1-18, Tables 1 and 3).

Geometry (one consistent reading of the paper, see docs/prr3.md):

* paper frame: rails along z, gravity along -y (Eq. 11), platform plane x-z (Eq. 6);
* rails at x = 0, +b sqrt(3)/2, -b sqrt(3)/2 (Eq. 1 and Eq. 6; Table 1's e = +-b gives no
  assembly); rail 1 runs from z = a towards -z (d_1 = a - s_1), rails 2 and 3 from z = -a
  towards +z (d_i = -a + s_i), Table 1's frame rotations;
* link i: B_i = C_i + R_Ci (0, l sin a_i, l cos a_i) (Eq. 3-4);
* 12 generalised coordinates, 9 constraints: Eq. 7's seven transversal rows
  (1x, 1y, 1z, 2y, 2z, 3y, 3z) and, in place of Eq. 7's rows 2x and 3x, which are tangent
  to the constraint manifold (rank 8 everywhere), the two equations b R_yx = b R_zx = 0
  that define the same manifold (the revolute axes at B_i stay parallel to x).
  On that manifold the platform translates in y-z and rolls about x (psi of Eq. 5, the
  paper's "phi about x"), legs 2 and 3 meet the platform at the same (y, z), so they
  must be in opposite branches (the same branch is a singular configuration).

Published frame: ``world`` (REP 103, z up) = the paper frame cyclically permuted,
world (X, Y, Z) = paper (z, x, y): X along the rails (walking direction), Z up.

The state is x = [q (12), s' (3)]; the sliders are the independent coordinates, the
dependent ones are integrated with q' = S v and projected back onto the constraints
(Newton, sliders fixed) after every RK4 sub-step: drift stays at round-off.
"""
from __future__ import annotations

import math

import numpy as np

from ..core.interfaces import (JointDynamics, MarkerSpec, ModelError, Output, PlantModel,
                               RefSample, Reference)
from ..core.params import Param, ParameterError
from ..core.lazy import lazy_module

# the compiled kernels, imported on the first call (importing this module loads no numba)
K = lazy_module('admt_ros.models.prr3_kernels')

#: paper frame -> world frame (REP 103): world = P @ paper
P_WORLD = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
DISTURBANCES = ('none', 'pulse', 'impulse')
_COORD_LABELS = ('x', 'y', 'z', 'psi', 'theta', 'phi')
_LINK_LABELS = ('alpha_1', 'alpha_2', 'alpha_3')


def _carray(a):
    """a as a C-contiguous, writeable float64 array (the layout the compiled kernels are cached
    for: another layout or a read-only buffer would compile a second specialisation mid-run)."""
    a = np.asarray(a, float)
    return a if a.flags.carray else a.copy()


def _quat(R):
    """Unit quaternion (x, y, z, w) of a rotation matrix."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        w, x, y, z = 0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2]) * 2
        w, x, y, z = (R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s
    elif R[1, 1] > R[2, 2]:
        s = math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2]) * 2
        w, x, y, z = (R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s
    else:
        s = math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1]) * 2
        w, x, y, z = (R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s
    return np.array([x, y, z, w])


def _circle_intersections(c1, r1, c2, r2):
    """Intersections of two circles in the (y, z) plane; [] if none."""
    d = math.hypot(c2[0] - c1[0], c2[1] - c1[1])
    if d > r1 + r2 or d < abs(r1 - r2) or d == 0.0:
        return []
    a = (r1 * r1 - r2 * r2 + d * d) / (2 * d)
    h = math.sqrt(max(r1 * r1 - a * a, 0.0))
    ey, ez = (c2[0] - c1[0]) / d, (c2[1] - c1[1]) / d
    my, mz = c1[0] + a * ey, c1[1] + a * ez
    return [(my - h * ez, mz + h * ey), (my + h * ez, mz - h * ey)]


class Prr3Robot(PlantModel):
    """The 3PRR rehabilitation robot driven by three slider forces."""

    kind = 'prr3'
    default_dt = 1e-3
    MASS_PARAMS = ('platform_mass', 'link_mass')
    REFERENCES = {'rehab': 'admt_ros.models.prr3:RehabReference',
                  'eq21': 'admt_ros.models.prr3:Eq21Reference'}
    PARAMS = (
        Param('a', 0.8, "jacks' course: rail length / stroke (Table 3)", 'm', 'float', min=0.0, exclusive_min=True),
        Param('b', 0.2, 'radius of the moving platform (Table 3)', 'm', 'float', min=0.0, exclusive_min=True),
        Param('l', 0.5, 'length of the links (Table 3)', 'm', 'float', min=0.0, exclusive_min=True),
        Param('platform_mass', 1.0, 'mass of the moving platform M (Table 3)', 'kg', 'float', min=0.0, exclusive_min=True),
        Param('link_mass', 0.1, 'mass of each link m (Table 3)', 'kg', 'float', min=0.0, exclusive_min=True),
        Param('g', 9.8, 'gravitational acceleration (Table 3), along -y of the paper frame', 'm/s^2', 'float', min=0.0),
        Param('link_inertia_factor', 1.0 / 12.0, 'link inertia k m l^2 about its centre of mass '
              '(1/12 slender rod; Eq. 9 prints 1/3, the value about the end, which double counts with m v_G^2)',
              '', 'float', min=0.0),
        Param('platform_inertia_factor', 0.5, 'platform body inertia k M b^2 diag(0.5, 1, 0.5) (Eq. 9: disk, k = 1/2)',
              '', 'float', min=0.0),
        Param('load_force', 20.0, 'patient load on the platform along -y (Section 5)', 'N', 'float'),
        Param('disturbance', 'none', 'sudden-movement disturbance on the platform', '', 'str', choices=DISTURBANCES),
        Param('disturbance_force', [0.0, -20.0, 0.0], 'platform force (pulse, N) or impulse (N s), paper frame x, y, z',
              'N or N s', 'float_array', length=3),
        Param('disturbance_moment', 0.0, 'moment about x (pulse, N m) or angular impulse (N m s)', 'N m or N m s', 'float'),
        Param('disturbance_time', 2.0, 'start of the pulse / instant of the impulse', 's', 'float', min=0.0),
        Param('disturbance_duration', 0.1, 'pulse length', 's', 'float', min=0.0),
        Param('initial_pose', [0.35, 0.0, 0.0], 'initial platform y, z and roll psi (x = theta = phi = 0)', 'm, m, rad',
              'float_array', length=3),
        Param('initial_velocity', [0.0, 0.0, 0.0], 'initial slider velocities', 'm/s', 'float_array', length=3),
        Param('branches', [1, 1, -1], 'assembly branch of each leg: sign of cos(alpha_i); legs 2 and 3 must differ',
              '', 'int_array', length=3, min=-1, max=1),
        Param('substeps', 1, 'RK4 sub-steps per control period', '', 'int', min=1),
        Param('projection_tol', 1e-12, 'constraint projection tolerance', 'm', 'float', min=0.0, exclusive_min=True),
        Param('singular_cond', 1e4, 'condition number of the constraint Jacobian (dependent part) '
              'above which the plant stops (singular configuration)', '', 'float', min=1.0),
    )

    joint_names = ('slider_1', 'slider_2', 'slider_3')
    input_names = ('slider_1', 'slider_2', 'slider_3')

    def __init__(self, **params):
        super().__init__(**params)
        p = self.params
        br = p['branches']
        if any(v == 0 for v in br):
            raise ParameterError('branches', f'each entry must be +1 or -1 (got {br})')
        if br[1] == br[2]:
            raise ParameterError('branches', f'legs 2 and 3 must be in opposite branches, e.g. [1, 1, -1] (got {br}): '
                                 'in the same branch their constraints coincide (singular)')
        self.branches = np.array(br, float)
        h = p['b'] * math.sqrt(3.0) / 2.0
        self.prm = np.array([p['a'], p['b'], p['l'], p['platform_mass'], p['link_mass'], p['g'],
                             p['link_inertia_factor'], p['platform_inertia_factor'], h, -h, p['load_force']])
        self._zero3 = np.zeros(3)
        # the last configuration whose assembly signature K.post_step computed, and that signature
        self._memo_q = np.full(12, np.nan)
        self._memo_sig = np.zeros(5, np.int64)
        self.last_residual = 0.0
        self.last_drift = 0.0
        # refused here if unreachable, by the Python IK: the compiled one runs on first use (_q0), so
        # building a graph description (core.graph.build) loads no kernel
        self.inverse_kinematics_reference(*p['initial_pose'], where='initial_pose')
        self._q0_cache = None

    @property
    def _q0(self):
        """The initial configuration (the compiled IK of ``initial_pose``, once)."""
        if self._q0_cache is None:
            self._q0_cache = self.inverse_kinematics(*self.params['initial_pose'], where='initial_pose')
        return self._q0_cache

    # ------------------------------------------------------------------ kinematics
    def platform_B(self, y, z, psi):
        """B_i (3, 3) in the paper frame for the admissible pose (x = theta = phi = 0)."""
        b = self.params['b']
        h = b * math.sqrt(3.0) / 2.0
        sp, cp = math.sin(psi), math.cos(psi)
        return np.array([[0.0, y - b * sp, z + b * cp],
                         [h, y + 0.5 * b * sp, z - 0.5 * b * cp],
                         [-h, y + 0.5 * b * sp, z - 0.5 * b * cp]])

    def inverse_kinematics(self, y, z, psi, where='pose'):
        """Closed-form IK: platform (y, z, roll psi) -> full q (12). ParameterError if unreachable."""
        bad, _, q = K.inverse_kinematics(float(y), float(z), float(psi), self.prm, self.branches)
        if bad:
            return self.inverse_kinematics_reference(y, z, psi, where)   # raises naming the leg
        return q

    def inverse_kinematics_reference(self, y, z, psi, where='pose'):
        """:meth:`inverse_kinematics` in Python (the reference of K.inverse_kinematics)."""
        a, l = self.params['a'], self.params['l']
        B = self.platform_B(y, z, psi)
        q = np.zeros(12)
        q[1], q[2], q[3] = y, z, psi
        for i in range(3):
            sa = B[i, 1] / l
            if abs(sa) > 1.0:
                raise ParameterError(where, f'pose (y={y:.4g} m, z={z:.4g} m, psi={psi:.4g} rad) is unreachable: '
                                     f'leg {i + 1} needs sin(alpha_{i + 1}) = {sa:.4g} (|.| <= 1)')
            ca = self.branches[i] * math.sqrt(max(1.0 - sa * sa, 0.0))
            q[6 + i] = math.atan2(sa, ca)
            q[9 + i] = a - B[i, 2] - l * ca if i == 0 else B[i, 2] + a - l * ca
        return q

    def check_configuration(self, q, where='configuration'):
        """ModelError if q is near a singularity (constraint Jacobian or S^T M S)."""
        cond, lo, hi = K.conditioning(q, self.prm)
        err = self._configuration_error(cond, lo, hi, q, where)
        if err is not None:
            raise err
        return cond, lo, hi

    def _configuration_error(self, cond, lo, hi, q, where):
        """The ModelError of :meth:`check_configuration` for (cond, lo, hi) at q, or None."""
        if not np.isfinite(cond) or cond > self.params['singular_cond']:
            return ModelError(f'{where}: singular configuration (cond of the constraint Jacobian '
                              f'{cond:.3g} > singular_cond {self.params["singular_cond"]:.3g}) at sliders {q[9:12]}')
        if not lo > 1e-9 * max(hi, 1e-300):
            return ModelError(f'{where}: reduced mass matrix S^T M S not positive definite (eigenvalues {lo:.3g}, {hi:.3g})')
        return None

    def signature(self, q):
        """Signs that change only through a singular configuration: cos(alpha_i) (leg
        serial singularities, legs 2/3 both vertical), sin(alpha_2) (legs 2 and 3 collinear)
        and the side of B23 with respect to the line of leg 1 (platform singularity)."""
        ca = np.cos(q[6:9])
        C = K.slider_points(q, self.prm)
        B = K.platform_points(q, self.prm)
        d1 = B[0, 1:] - C[0, 1:]
        w = B[1, 1:] - B[0, 1:]
        cross = d1[0] * w[1] - d1[1] * w[0]
        return (int(np.sign(ca[0])), int(np.sign(ca[1])), int(np.sign(ca[2])),
                int(np.sign(math.sin(q[7]))), int(np.sign(cross)))

    def _signature_error(self, t1, q, sig0, sig1):
        return ModelError(f't={t1:.6f}s: the robot crossed a singular configuration (assembly signature '
                          f'{sig0} -> {sig1}: cos(alpha_1..3), sin(alpha_2), leg-1 line vs B23) near sliders {q[9:12]}')

    def forward_kinematics(self, s, guess=None, tol=1e-13):
        """Numerical FK: sliders (3) -> full q (12) by Newton on the nine constraints.

        Starts from ``guess`` (a full q) or from the closed-form circle construction in
        the plant's branches. ModelError (with the reason) where no assembly exists.
        """
        s = np.asarray(s, float)
        if guess is None:
            guess = self._fk_seed(s)
        q = np.array(guess, float)
        q[9:12] = s
        q, res, it = K.project(q, self.prm, tol, 30)
        if not (res <= tol * 10):
            self._fk_seed(s)   # raises with the geometric reason if no assembly exists
            raise ModelError(f'forward kinematics did not converge at sliders {s} (residual {res:.3g})')
        return q

    def _fk_seed(self, s):
        """Closed-form assembly in the plant's branches (legs 2 and 3 meet at B23)."""
        a, b, l = self.params['a'], self.params['b'], self.params['l']
        s1, s2, s3 = s
        c1 = (0.0, a - s1)
        c2, c3 = (0.0, -a + s2), (0.0, -a + s3)
        half = abs(c3[1] - c2[1]) / 2.0
        if half > l:
            raise ModelError(f'no assembly at sliders {s}: legs 2 and 3 cannot meet (|s2 - s3|/2 = {half:.4g} m > l = {l:g} m)')
        if half == 0.0:
            raise ModelError(f'singular sliders {s}: s2 = s3 puts legs 2 and 3 on top of each other')
        yb = math.sqrt(l * l - half * half)
        b23 = (yb, 0.5 * (c2[1] + c3[1]))
        pts = _circle_intersections(c1, l, b23, 1.5 * b)
        if not pts:
            d = math.hypot(b23[0] - c1[0], b23[1] - c1[1])
            raise ModelError(f'no assembly at sliders {s}: leg 1 cannot reach the platform '
                             f'(|C1 - B23| = {d:.4g} m outside [{abs(l - 1.5 * b):.4g}, {l + 1.5 * b:.4g}] m)')
        best = None
        for (y1, z1) in pts:
            ca1 = (c1[1] - z1) / l    # B1z = a - s1 - l cos a1
            score = (np.sign(ca1) == self.branches[0]) * 1.0 + (y1 > 0) * 0.5
            if best is None or score > best[0]:
                best = (score, y1, z1)
        _, y1, z1 = best
        psi = math.atan2(-(y1 - b23[0]), z1 - b23[1])
        y = y1 + b * math.sin(psi)
        z = z1 - b * math.cos(psi)
        q = np.zeros(12)
        q[1], q[2], q[3] = y, z, psi
        q[6] = math.atan2(y1 / l, (c1[1] - z1) / l)
        q[7] = math.atan2(b23[0] / l, (b23[1] - c2[1]) / l)
        q[8] = math.atan2(b23[0] / l, (b23[1] - c3[1]) / l)
        q[9:12] = s
        return q

    # ------------------------------------------------------------------ dynamics
    def initial_state(self):
        q = self._q0.copy()
        self.check_configuration(q, 'initial_pose')
        return np.concatenate([q, np.asarray(self.params['initial_velocity'], float)])

    def _pulse(self, t0, t1):
        """Pulse loads active on [t0, t1) (constant inside one sub-interval)."""
        p = self.params
        if p['disturbance'] != 'pulse':
            return self._zero3, 0.0
        ts, te = p['disturbance_time'], p['disturbance_time'] + p['disturbance_duration']
        mid = 0.5 * (t0 + t1)
        if ts <= mid < te:
            return np.asarray(p['disturbance_force'], float), float(p['disturbance_moment'])
        return self._zero3, 0.0

    def _apply_impulse(self, q, v):
        """Velocity jump of the reduced model for the impulse (J_f, J_m) on the platform."""
        p = self.params
        Jf = np.asarray(p['disturbance_force'], float)
        Qi = K.generalized_force(q, self._zero3, Jf, float(p['disturbance_moment']), self.prm)
        Qi[1] += self.prm[10]   # the load is not part of the impulse
        S = K.null_space(q, self.prm)
        Mm, _, _ = K.mass_coriolis_gravity(q, q * 0.0, self.prm)
        return v + np.linalg.solve(S.T @ Mm @ S, S.T @ Qi)

    def step(self, t, x, u, dt):
        """One control period: :meth:`step_reference`'s arithmetic and errors, with the input
        checks, the RK4 segment and every post-step check in two compiled calls
        (``K.advance``, ``K.post_step``); Python formats a message only when a check fails."""
        x = _carray(x)
        u = _carray(u)
        if x.shape != (15,) or u.shape != (3,):
            return self.step_reference(t, x, u, dt)       # raises the malformed-input error
        p = self.params
        t1 = t + dt
        if p['disturbance'] == 'none':
            fext, mx = self._zero3, 0.0
        else:
            cuts, kick = self._cuts(t, dt)
            if kick is not None or len(cuts) > 2:
                return self._step_segments(t, x, u, dt, cuts, kick)
            fext, mx = self._pulse(t, t1)
        span = t1 - t
        n = max(1, int(math.ceil(p['substeps'] * span / dt - 1e-9)))
        try:
            code, xn, drift, res = K.advance(x, u, fext, mx, self.prm, span / n, n, p['projection_tol'])
        except Exception as exc:  # numba LinAlgError on a singular solve
            raise ModelError(f'singular configuration near sliders {x[9:12]}: {exc}') from None
        if code:
            raise self._input_error(code, u)
        return self._checked(t1, x, xn, drift, res)

    def _checked(self, t1, x, xn, drift, res):
        """xn after K.post_step's checks (the ModelError of the first that fails)."""
        code, cond, lo, hi, sig0, sig1 = K.post_step(x, xn, res, self.prm, float(self.params['singular_cond']),
                                                      self._memo_q, self._memo_sig)
        if code:
            q = xn[:12]
            if code == K.BAD_PROJECTION:
                raise ModelError(f'constraint projection failed (residual {res:.3g}) near sliders {q[9:12]}')
            if code == K.SIGNATURE:
                raise self._signature_error(t1, q, tuple(int(k) for k in sig0), tuple(int(k) for k in sig1))
            raise self._configuration_error(cond, lo, hi, q, f't={t1:.6f}s')
        self.last_drift, self.last_residual = drift, res
        return xn

    def _input_error(self, code, u):
        if code == K.BAD_STATE:
            return ModelError('non-finite or malformed state')
        return ModelError(f'non-finite or malformed slider forces {u}')

    def _cuts(self, t, dt):
        """Break points of (t, t + dt) (pulse edges, the impulse instant) and the kick time or None."""
        p = self.params
        eps = 1e-12
        cuts = [t, t + dt]
        kick = None
        if p['disturbance'] == 'impulse':
            td = p['disturbance_time']
            if t - eps <= td < t + dt - eps:
                kick = max(td, t)
                if kick > t + eps:
                    cuts.insert(1, kick)
                else:
                    kick = t
        elif p['disturbance'] == 'pulse':
            ts = p['disturbance_time']
            cuts[1:1] = [e for e in (ts, ts + p['disturbance_duration']) if t + eps < e < t + dt - eps]
        return cuts, kick

    def _step_segments(self, t, x, u, dt, cuts, kick):
        """A step with break points: one RK4 segment per sub-interval, the impulse at ``kick``."""
        # numpy checks on these rare steps: a kernel of their own would first load mid-run
        if not np.all(np.isfinite(x)):
            raise self._input_error(K.BAD_STATE, u)
        if not np.all(np.isfinite(u)):
            raise self._input_error(K.BAD_INPUT, u)
        p = self.params
        q, v = x[:12].copy(), x[12:].copy()
        n_total = p['substeps']
        drift = 0.0
        res = 0.0
        for t0, t1 in zip(cuts[:-1], cuts[1:]):
            if kick is not None and t0 == kick:
                v = self._apply_impulse(q, v)
            span = t1 - t0
            n = max(1, int(math.ceil(n_total * span / dt - 1e-9)))
            fext, mx = self._pulse(t0, t1)
            try:
                q, v, pre, post = K.rk4_steps(q, v, u, fext, mx, self.prm, span / n, n, p['projection_tol'])
            except Exception as exc:  # numba LinAlgError on a singular solve
                raise ModelError(f'singular configuration near sliders {q[9:12]}: {exc}') from None
            drift = max(drift, pre)
            res = max(res, post)
        return self._checked(t + dt, x, np.concatenate([q, v]), drift, res)

    def step_reference(self, t, x, u, dt):
        """The step in Python around ``K.rk4_steps`` (numpy checks, :meth:`check_configuration`,
        :meth:`signature`): the reference :meth:`step` is tested against, bit for bit."""
        x = np.asarray(x, float)
        u = np.asarray(u, float)
        if x.shape != (15,) or not np.all(np.isfinite(x)):
            raise ModelError('non-finite or malformed state')
        if u.shape != (3,) or not np.all(np.isfinite(u)):
            raise ModelError(f'non-finite or malformed slider forces {u}')
        p = self.params
        q, v = x[:12].copy(), x[12:].copy()
        # break points inside (t, t + dt): pulse edges and the impulse instant
        eps = 1e-12
        cuts = [t, t + dt]
        kick = None
        if p['disturbance'] == 'impulse':
            td = p['disturbance_time']
            if t - eps <= td < t + dt - eps:
                kick = max(td, t)
                if kick > t + eps:
                    cuts.insert(1, kick)
                else:
                    kick = t
        elif p['disturbance'] == 'pulse':
            ts = p['disturbance_time']
            cuts[1:1] = [e for e in (ts, ts + p['disturbance_duration']) if t + eps < e < t + dt - eps]
        n_total = p['substeps']
        drift = 0.0
        res = 0.0
        for t0, t1 in zip(cuts[:-1], cuts[1:]):
            if kick is not None and t0 == kick:
                v = self._apply_impulse(q, v)
            span = t1 - t0
            n = max(1, int(math.ceil(n_total * span / dt - 1e-9)))
            fext, mx = self._pulse(t0, t1)
            try:
                q, v, pre, post = K.rk4_steps(q, v, u, fext, mx, self.prm, span / n, n, p['projection_tol'])
            except Exception as exc:  # numba LinAlgError on a singular solve
                raise ModelError(f'singular configuration near sliders {q[9:12]}: {exc}') from None
            drift = max(drift, pre)
            res = max(res, post)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))) or not res <= 1e-8:
            raise ModelError(f'constraint projection failed (residual {res:.3g}) near sliders {q[9:12]}')
        self.check_configuration(q, f't={t + dt:.6f}s')
        sig0, sig1 = self.signature(x[:12]), self.signature(q)
        if sig0 != sig1:
            raise self._signature_error(t + dt, q, sig0, sig1)
        self.last_drift, self.last_residual = drift, res
        return np.concatenate([q, v])

    def measure(self, x):
        return x[9:12].copy(), x[12:15].copy()

    # ------------------------------------------------------------------ outputs
    def qdot(self, x):
        return K.null_space(x[:12], self.prm) @ x[12:15]

    def output_kinds(self):
        return {'platform': 'pose', 'platform_coordinates': 'vector', 'link_angles': 'vector'}

    def outputs(self, t, x):
        q = _carray(x)[:12]
        return {
            'platform': Output('pose', K.world_pose(q)),
            'platform_coordinates': Output('vector', q[0:6].copy(), _COORD_LABELS, 'prr3_paper'),
            'link_angles': Output('vector', q[6:9].copy(), _LINK_LABELS),
        }

    def outputs_reference(self, t, x):
        """:meth:`outputs` in numpy (P_WORLD products, :func:`_quat`): the reference it is tested against."""
        q = x[:12]
        R = K.rotation(q[3], q[4], q[5])
        pos = P_WORLD @ q[0:3]
        quat = _quat(P_WORLD @ R @ P_WORLD.T)
        return {
            'platform': Output('pose', np.concatenate([pos, quat])),
            'platform_coordinates': Output('vector', q[0:6].copy(), ('x', 'y', 'z', 'psi', 'theta', 'phi'), 'prr3_paper'),
            'link_angles': Output('vector', q[6:9].copy(), ('alpha_1', 'alpha_2', 'alpha_3')),
        }

    def marker_note(self) -> str:
        """What the drawing of the markers shows (admt-ros draw puts it under the title)."""
        return ('sliders orange on the grey rails, links blue, platform green (translucent), '
                'red arrow: platform normal (its tilt is the rehabilitation roll)')

    def marker_key(self) -> list:
        """(label, colour) of every colour the markers use (admt-ros draw's colour key)."""
        return [('rails', (0.4, 0.4, 0.4)), ('sliders', (0.9, 0.4, 0.1)), ('links', (0.2, 0.5, 0.9)),
                ('platform', (0.1, 0.7, 0.3)), ('platform normal', (0.8, 0.1, 0.1))]

    def markers(self, t, x):
        q = x[:12]
        a = self.params['a']
        h = self.prm[8]
        w = lambda pts: (P_WORLD @ np.asarray(pts, float).T).T  # noqa: E731
        rails = w([[0, 0, a], [0, 0, 0], [h, 0, -a], [h, 0, 1.6 * a], [-h, 0, -a], [-h, 0, 1.6 * a]])
        C = w(K.slider_points(q, self.prm))
        B = w(K.platform_points(q, self.prm))
        links = np.empty((6, 3))
        links[0::2], links[1::2] = C, B
        R = P_WORLD @ K.rotation(q[3], q[4], q[5]) @ P_WORLD.T
        b = self.params['b']
        return [
            MarkerSpec('prr3', 0, 'line_list', rails, scale=(0.008, 0, 0), color=(0.4, 0.4, 0.4, 1.0)),
            MarkerSpec('prr3', 1, 'sphere_list', C, scale=(0.04, 0.04, 0.04), color=(0.9, 0.4, 0.1, 1.0)),
            MarkerSpec('prr3', 2, 'line_list', links, scale=(0.012, 0, 0), color=(0.2, 0.5, 0.9, 1.0)),
            MarkerSpec('prr3', 3, 'line_strip', np.vstack([B, B[:1]]), scale=(0.008, 0, 0), color=(0.1, 0.7, 0.3, 1.0)),
            MarkerSpec('prr3', 4, 'cylinder', w([q[0:3]]), scale=(2 * b, 2 * b, 0.01), color=(0.1, 0.7, 0.3, 0.3),
                       orientation=tuple(_quat(R))),
            # platform normal (length b): the roll, the rehabilitation motion, is visible in any view
            MarkerSpec('prr3', 5, 'arrow', np.vstack([w([q[0:3]])[0], w([q[0:3]])[0] + b * R[:, 2]]),
                       scale=(0.01, 0.02, 0.03), color=(0.8, 0.1, 0.1, 1.0)),
        ]

    def body_frames(self, t, position):
        """world -> base_link (the paper frame's origin, REP 103 axes), base_link ->
        slider_i_link (at the slider joint C_i) -> leg_i_link (z axis along the link to B_i,
        x the joint axis), base_link -> platform_link (the platform pose the ``platform``
        output carries). The sliders alone fix the rest by forward kinematics (Newton from the
        last configuration met, so a moving robot stays on its assembly branch)."""
        from ..core.frames import tree
        s = np.asarray(position, float)[:3]
        guess = getattr(self, '_frames_q', None)
        q = self.forward_kinematics(s, guess=self._q0 if guess is None else guess)
        self._frames_q = q
        w = lambda pts: (P_WORLD @ np.asarray(pts, float).T).T  # noqa: E731
        C = w(K.slider_points(q, self.prm))
        B = w(K.leg_points(q, self.prm))
        axis = P_WORLD[:, 0]                   # the paper x axis: every revolute joint's axis
        poses = {'base_link': (np.zeros(3), np.eye(3)),
                 'platform_link': (P_WORLD @ q[0:3], P_WORLD @ K.rotation(q[3], q[4], q[5]) @ P_WORLD.T)}
        parents = {'base_link': 'world', 'platform_link': 'base_link'}
        for i in range(3):
            z = (B[i] - C[i]) / np.linalg.norm(B[i] - C[i])
            poses[f'slider_{i + 1}_link'] = (C[i], np.eye(3))
            poses[f'leg_{i + 1}_link'] = (C[i], np.column_stack([axis, np.cross(z, axis), z]))
            parents[f'slider_{i + 1}_link'] = 'base_link'
            parents[f'leg_{i + 1}_link'] = f'slider_{i + 1}_link'
        return tree(poses, parents)

    def diagnostics(self, t, x):
        q = x[:12]
        qd = self.qdot(x)
        T, U = K.energy(q, qd, self.prm)
        cond, lo, hi = K.conditioning(q, self.prm)
        return {'constraint_residual': float(np.max(np.abs(K.constraints(q, self.prm)))),
                'constraint_drift_step': float(self.last_drift),
                'energy': float(T + U), 'kinetic_energy': float(T), 'potential_energy': float(U),
                'jacobian_cond': float(cond), 'reduced_mass_min_eig': float(lo)}

    def energy(self, x):
        T, U = K.energy(x[:12], self.qdot(x), self.prm)
        return T + U

    # ------------------------------------------------------------------ reduced model
    def reduced_model(self, q, v, F=None):
        """(q', S^T M S, rhs) at the full configuration q: S^T M S v' = rhs (Eq. 18)."""
        F = self._zero3 if F is None else np.asarray(F, float)
        Q = K.generalized_force(q, F, self._zero3, 0.0, self.prm)
        return K.reduced(np.asarray(q, float), np.asarray(v, float), self.prm, Q)

    def joint_dynamics(self):
        return Prr3JointDynamics(self)


class Prr3JointDynamics(JointDynamics):
    """S^T M S s'' + h(s, s') = F in the slider coordinates (model for SMBSC / FL).

    h = -S^T (Q_load + G - c - M S' s') (gravity, the plant's ``load_force`` and the
    velocity terms); the full configuration comes from the numerical FK warm-started at
    the previous call.
    """

    n = 3

    def __init__(self, robot: Prr3Robot):
        self.robot = robot
        self._q = robot._q0.copy()

    def _full(self, s):
        s = np.asarray(s, float)
        try:
            self._q = self.robot.forward_kinematics(s, guess=self._q)
        except ModelError:
            self._q = self.robot.forward_kinematics(s)
        return self._q

    def mass_and_bias(self, q, qd):
        """One compiled call (K.joint_mass_and_bias) warm-started at the last configuration; the
        Python path (:meth:`mass_and_bias_reference`) where that Newton fails or the shapes are wrong."""
        s, v = _carray(q), _carray(qd)
        if s.shape == (3,) and v.shape == (3,):
            ok, qf, M, h = K.joint_mass_and_bias(s, v, self._q, self.robot.prm, 1e-13)
            if ok:
                self._q = qf
                return M, h
        return self.mass_and_bias_reference(q, qd)

    def mass_and_bias_reference(self, q, qd):
        """FK (:meth:`Prr3Robot.forward_kinematics`, falling back to the closed-form seed) and
        :meth:`Prr3Robot.reduced_model` in Python: the reference :meth:`mass_and_bias` is tested against."""
        qf = self._full(q)
        _, Mr, rhs = self.robot.reduced_model(qf, np.asarray(qd, float))
        return 0.5 * (Mr + Mr.T), -rhs

    def mass_matrix(self, q):
        return self.mass_and_bias(q, np.zeros(3))[0]

    def bias(self, q, qd):
        return self.mass_and_bias(q, qd)[1]


# ----------------------------------------------------------------------------- references

class _SliderReference(Reference):
    """Common start-up reachability check: sample [0, t_end] and refuse the first bad time."""

    check_dt = 1e-3

    def task_kinds(self):
        return {'platform_reference': 'pose'}

    def check(self, t_end):
        n = max(int(math.ceil(t_end / self.check_dt)), 1)
        for t in np.linspace(0.0, t_end, n + 1):
            self._sample_checked(float(t))

    def _sample_checked(self, t):
        raise NotImplementedError


class RehabReference(_SliderReference):
    """Section 5: roll psi = amplitude sin(omega t) (the paper's "phi about x"), x = z = 0,
    the other angles 0, height y constant; slider references by the closed-form IK."""

    kind = 'rehab'
    PARAMS = (
        Param('amplitude', 0.35, 'roll amplitude (Section 5: 20 deg)', 'rad', 'float'),
        Param('omega', 1.0, 'angular frequency of the sine (Eq. 21 uses sin t)', 'rad/s', 'float', min=0.0),
        Param('phase', 0.0, 'phase of the sine', 'rad', 'float'),
        Param('height', 0.35, 'platform height y above the rails (not given in the paper)', 'm', 'float'),
        Param('z', 0.0, 'platform z (Section 5: 0)', 'm', 'float'),
    )

    def __init__(self, plant=None, **params):
        super().__init__(plant, **params)
        if plant is None:
            plant = Prr3Robot()
        self.plant = plant
        self.joint_names = tuple(plant.joint_names)

    def pose(self, t):
        p = self.params
        A, w, ph = p['amplitude'], p['omega'], p['phase']
        s, c = math.sin(w * t + ph), math.cos(w * t + ph)
        return (p['height'], p['z'], A * s), (0.0, 0.0, A * w * c), (0.0, 0.0, -A * w * w * s)

    def _compiled(self, t):
        """K.rehab_reference at t: (q, s, s', s'', world pose) or None where a leg cannot reach."""
        p = self.params
        pl = self.plant
        bad, q, s, sd, sdd, pose = K.rehab_reference(float(t), float(p['amplitude']), float(p['omega']),
                                                     float(p['phase']), float(p['height']), float(p['z']),
                                                     pl.prm, pl.branches)
        return None if bad else (q, s, sd, sdd, pose)

    def _solve(self, t):
        """(q_full, s, s', s'') at t (compiled); ParameterError if unreachable."""
        r = self._compiled(t)
        if r is None:
            return self._solve_reference(t)    # raises the ParameterError naming the leg
        return r[:4]

    def _solve_reference(self, t):
        """(q_full, s, s', s'') at t in Python (the reference of K.rehab_reference); ParameterError if unreachable."""
        pl = self.plant
        (y, z, psi), (_, _, dpsi), (_, _, ddpsi) = self.pose(t)
        b, l = pl.params['b'], pl.params['l']
        try:
            q = pl.inverse_kinematics_reference(y, z, psi, where='amplitude')
        except ParameterError as exc:
            raise ParameterError('amplitude', f'reference unreachable at t={t:.4f} s (psi={psi:.4f} rad): '
                                 f'{str(exc).split(": ", 1)[1]}') from None
        sp, cp = math.sin(psi), math.cos(psi)
        # platform point (y, z) and their time derivatives for each leg
        r = [(-b, b), (0.5 * b, -0.5 * b), (0.5 * b, -0.5 * b)]  # yB = y + ry sin psi, zB = z + rz cos psi
        s = q[9:12].copy()
        sd = np.zeros(3)
        sdd = np.zeros(3)
        for i in range(3):
            ry, rz = r[i]
            yd = ry * cp * dpsi
            ydd = -ry * sp * dpsi ** 2 + ry * cp * ddpsi
            zd = -rz * sp * dpsi
            zdd = -rz * cp * dpsi ** 2 - rz * sp * ddpsi
            al = q[6 + i]
            ca = math.cos(al)
            ta = math.tan(al)
            sgn = -1.0 if i == 0 else 1.0
            sd[i] = sgn * zd + ta * yd
            sdd[i] = sgn * zdd + ta * ydd + yd * yd / (l * ca ** 3)
        return q, s, sd, sdd

    def check(self, t_end):
        """:meth:`_SliderReference.check` with the samples screened in one compiled loop
        (K.rehab_first_bad); the Python check runs from the first sample it flags, and raises there."""
        n = max(int(math.ceil(t_end / self.check_dt)), 1)
        ts = np.linspace(0.0, t_end, n + 1)
        p, pl = self.params, self.plant
        k = K.rehab_first_bad(ts, float(p['amplitude']), float(p['omega']), float(p['phase']), float(p['height']),
                              float(p['z']), pl.prm, pl.branches, float(pl.params['singular_cond']))
        for t in ts[k:]:
            self._sample_checked(float(t))

    def _sample_checked(self, t):
        q, s, sd, sdd = self._solve(t)
        try:
            self.plant.check_configuration(q, f't={t:.4f} s')
        except ModelError as exc:
            raise ParameterError('amplitude', f'reference unreachable at t={t:.4f} s '
                                 f'(psi={self.pose(t)[0][2]:.4f} rad): {exc}') from None

    def __call__(self, t):
        r = self._compiled(t)
        if r is None:
            return self.call_reference(t)      # raises the ParameterError naming the leg
        q, s, sd, sdd, pose = r
        return RefSample(s, sd, sdd, {'platform_reference': Output('pose', pose)})

    def call_reference(self, t):
        """:meth:`__call__` in Python (IK loop, numpy pose): the reference the compiled one is tested against."""
        q, s, sd, sdd = self._solve_reference(t)
        R = K.rotation(q[3], 0.0, 0.0)
        pose = np.concatenate([P_WORLD @ q[0:3], _quat(P_WORLD @ R @ P_WORLD.T)])
        return RefSample(s, sd, sdd, {'platform_reference': Output('pose', pose)})


class Eq21Reference(_SliderReference):
    """The slider paths printed in Eq. 21 (s1 = -0.05 - 0.42 sin t, s2 = 0.6 - 0.42 sin t,
    s3 = -0.3 + 0.42 sin t). Checked against the forward kinematics at start-up: in the
    geometry of this model it has no assembly (docs/prr3.md), so it is refused."""

    kind = 'eq21'
    PARAMS = (
        Param('offset', [-0.05, 0.6, -0.3], 'constant terms of Eq. 21', 'm', 'float_array', length=3),
        Param('amplitude', [-0.42, -0.42, 0.42], 'sine coefficients of Eq. 21', 'm', 'float_array', length=3),
        Param('omega', 1.0, 'angular frequency', 'rad/s', 'float', min=0.0),
    )

    def __init__(self, plant=None, **params):
        super().__init__(plant, **params)
        self.plant = plant if plant is not None else Prr3Robot()
        self.joint_names = tuple(self.plant.joint_names)
        self._o = np.asarray(self.params['offset'], float)
        self._a = np.asarray(self.params['amplitude'], float)

    def __call__(self, t):
        w = self.params['omega']
        s, c = math.sin(w * t), math.cos(w * t)
        return RefSample(self._o + self._a * s, self._a * w * c, -self._a * w * w * s)

    def _sample_checked(self, t):
        s = self(t).q
        try:
            q = self.plant.forward_kinematics(s)
            self.plant.check_configuration(q, f't={t:.4f} s')
        except ModelError as exc:
            raise ParameterError('offset', f'reference unreachable at t={t:.4f} s (sliders {np.round(s, 4).tolist()} m): '
                                 f'{exc}') from None
