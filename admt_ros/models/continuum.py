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

The kernels are compiled with numba (the 1 kHz loop needs microseconds per call).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..core.interfaces import (JointDynamics, MarkerSpec, ModelError, Output, PlantModel,
                               RefSample, Reference)
from ..core.params import Param, ParameterError

# ----------------------------------------------------------------------------- kernels


@njit(cache=True)
def _jacobians(q, n):
    """Tip positions P (n, 2) and Jacobians J (n, 2, 2n) of every mass, and the angles."""
    ang = np.zeros(n + 1)
    for i in range(n):
        ang[i + 1] = ang[i] + q[n + i]
    P = np.zeros((n, 2))
    J = np.zeros((n, 2, 2 * n))
    x = 0.0
    z = 0.0
    for i in range(n):
        si, ci = math.sin(ang[i]), math.cos(ang[i])
        x += q[i] * si
        z += q[i] * ci
        P[i, 0] = x
        P[i, 1] = z
    for i in range(n):            # mass i
        for j in range(i + 1):    # segment j <= i
            sj, cj = math.sin(ang[j]), math.cos(ang[j])
            J[i, 0, j] = sj
            J[i, 1, j] = cj
            # theta_m (m < j) turns segment j: d/da (sin a, cos a) = (cos a, -sin a)
            for m in range(j):
                J[i, 0, n + m] += q[j] * cj
                J[i, 1, n + m] -= q[j] * sj
    return P, J, ang


@njit(cache=True)
def mass_bias_jacobian(q, qd, mass, inertia, k1, s0, k2, c1, c2, g, damping_on):
    """I(q) and h = C + G from the mass Jacobians directly (the definition; slow, for tests)."""
    n = mass.shape[0]
    N = 2 * n
    P, J, ang = _jacobians(q, n)
    M = np.zeros((N, N))
    h = np.zeros(N)
    ax = 0.0
    az = 0.0
    om = 0.0
    for i in range(n):
        if i > 0:
            om += qd[n + i - 1]
        si, ci = math.sin(ang[i]), math.cos(ang[i])
        ax += 2.0 * qd[i] * om * ci - q[i] * om * om * si
        az += -2.0 * qd[i] * om * si - q[i] * om * om * ci
        for r in range(N):
            h[r] += mass[i] * (J[i, 0, r] * ax + J[i, 1, r] * (az + g))
            for c in range(N):
                M[r, c] += mass[i] * (J[i, 0, r] * J[i, 0, c] + J[i, 1, r] * J[i, 1, c])
    for i in range(n):
        for r in range(i + 1):
            for c in range(i + 1):
                M[n + r, n + c] += inertia[i]
    for i in range(n):
        h[i] += k1[i] * (q[i] - s0[i])
        h[n + i] += k2[i] * q[n + i]
        if damping_on:
            h[i] += c1[i] * qd[i]
            h[n + i] += c2[i] * qd[n + i]
    return M, h


@njit(cache=True)
def _mass_bias_into(q, qd, mass, inertia, k1, s0, k2, c1, c2, g, damping_on, M, h, W):
    """I(q) and h = C(q, q') + G(q) written into M, h; O(n^2), no allocation.

    With D_j = J_j - J_{j-1} (columns: e(a_j) for s_j, s_j e'(a_j) for theta_m, m < j) and the
    tail masses mu_l = sum_{i>=l} M_i:  I = sum_jk mu_max(j,k) D_j^T D_k + rods, where
    e_j.e_k = cos(a_j - a_k) and e_j.e'_k = sin(a_j - a_k). W is an (n, 8) work array.
    """
    n = mass.shape[0]
    sa = W[:, 0]
    ca = W[:, 1]
    om = W[:, 2]
    mu = W[:, 3]
    rod = W[:, 4]
    a = 0.0
    w = 0.0
    for j in range(n):
        sa[j] = math.sin(a)
        ca[j] = math.cos(a)
        om[j] = w
        a += q[n + j]
        w += qd[n + j]
    acc = 0.0
    accI = 0.0
    for j in range(n - 1, -1, -1):
        acc += mass[j]
        accI += inertia[j]
        mu[j] = acc
        rod[j] = accI
    for r in range(2 * n):
        h[r] = 0.0
    # s-s block, s-theta block, theta-theta block (via 2-D suffix sums of A_jk)
    for j in range(n):
        hs = 0.0          # e_j . sum_k W_jk b_k
        hp = 0.0          # e'_j . sum_k W_jk b_k
        for k in range(n):
            wjk = mu[j] if j >= k else mu[k]
            cjk = sa[j] * sa[k] + ca[j] * ca[k]
            sjk = sa[j] * ca[k] - ca[j] * sa[k]
            M[j, k] = wjk * cjk
            bk1 = 2.0 * qd[k] * om[k]
            bk2 = q[k] * om[k] * om[k]
            hs += wjk * (bk1 * sjk - bk2 * cjk)
            hp += wjk * (bk1 * cjk + bk2 * sjk)
            # A_jk (theta-theta) stored temporarily in the lower-right block
            M[n + j, n + k] = wjk * q[j] * q[k] * cjk
            # s_j . theta_m contributions: W_jk s_k S_jk for m < k, accumulated below
            M[j, n + k] = wjk * q[k] * sjk
        h[j] += hs + g * mu[j] * ca[j]
        W[j, 5] = q[j] * (hp - g * mu[j] * sa[j])   # theta_m gets sum_{j>m} of this
    # s_j, theta_m = sum_{k>m} (W_jk s_k S_jk): suffix sum over k, shifted by one
    for j in range(n):
        run = 0.0
        for m in range(n - 1, -1, -1):
            v = M[j, n + m]
            M[j, n + m] = run
            run += v
    # theta_m, theta_p = sum_{j>m} sum_{k>p} A_jk: 2-D suffix sums, shifted by one
    for j in range(n):
        run = 0.0
        for p in range(n - 1, -1, -1):
            v = M[n + j, n + p]
            M[n + j, n + p] = run
            run += v
    for p in range(n):
        run = 0.0
        for m in range(n - 1, -1, -1):
            v = M[n + m, n + p]
            M[n + m, n + p] = run
            run += v
    for m in range(n):
        for p in range(m, n):
            M[n + m, n + p] += rod[p]
            M[n + p, n + m] = M[n + m, n + p]   # exactly symmetric (suffix sums round differently)
    for m in range(n):
        for j in range(n):
            M[n + m, j] = M[j, n + m]
    run = 0.0
    for m in range(n - 1, -1, -1):
        h[n + m] += run
        run += W[m, 5]
    for i in range(n):
        h[i] += k1[i] * (q[i] - s0[i])
        h[n + i] += k2[i] * q[n + i]
        if damping_on:
            h[i] += c1[i] * qd[i]
            h[n + i] += c2[i] * qd[n + i]


@njit(cache=True)
def mass_bias(q, qd, mass, inertia, k1, s0, k2, c1, c2, g, damping_on):
    """I(q) and h = C(q, q') + G(q) (Coriolis/centrifugal + damping + gravity + springs)."""
    n = mass.shape[0]
    M = np.empty((2 * n, 2 * n))
    h = np.empty(2 * n)
    W = np.empty((n, 8))
    _mass_bias_into(q, qd, mass, inertia, k1, s0, k2, c1, c2, g, damping_on, M, h, W)
    return M, h


@njit(cache=True)
def _chol_solve_into(M, b, L, x):
    """x = M^-1 b for SPD M (L: work). False if M is not positive definite."""
    N = M.shape[0]
    for j in range(N):
        s = M[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not (s > 0.0):
            return False
        d = math.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, N):
            s = M[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / d
    for i in range(N):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * x[k]
        x[i] = s / L[i, i]
    for i in range(N - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, N):
            s -= L[k, i] * x[k]
        x[i] = s / L[i, i]
    return True


@njit(cache=True)
def _deriv_into(t, x, u, dist, t_on, t_off, mass, inertia, k1, s0, k2, c1, c2, g, damping_on,
                out, M, h, W, L, rhs):
    N = x.shape[0] // 2
    q = x[:N]
    qd = x[N:]
    _mass_bias_into(q, qd, mass, inertia, k1, s0, k2, c1, c2, g, damping_on, M, h, W)
    on = t >= t_on and t < t_off
    for i in range(N):
        rhs[i] = u[i] - h[i] + (dist[i] if on else 0.0)
        out[i] = qd[i]
    return _chol_solve_into(M, rhs, L, out[N:])


@njit(cache=True)
def rk4_advance(t, x, u, dt, nsub, dist, t_on, t_off, mass, inertia, k1, s0, k2, c1, c2, g,
                damping_on):
    """Advance x over dt with u held, nsub classical RK4 sub-steps. Returns (x, ok)."""
    N2 = x.shape[0]
    n = N2 // 4
    N = 2 * n
    M = np.empty((N, N))
    L = np.zeros((N, N))
    hb = np.empty(N)
    rhs = np.empty(N)
    W = np.empty((n, 8))
    K = np.empty((4, N2))
    xt = np.empty(N2)
    xc = x.copy()
    h = dt / nsub
    for k in range(nsub):
        tk = t + k * h
        ok = _deriv_into(tk, xc, u, dist, t_on, t_off, mass, inertia, k1, s0, k2, c1, c2, g, damping_on,
                         K[0], M, hb, W, L, rhs)
        for i in range(N2):
            xt[i] = xc[i] + 0.5 * h * K[0, i]
        ok &= _deriv_into(tk + 0.5 * h, xt, u, dist, t_on, t_off, mass, inertia, k1, s0, k2, c1, c2, g,
                          damping_on, K[1], M, hb, W, L, rhs)
        for i in range(N2):
            xt[i] = xc[i] + 0.5 * h * K[1, i]
        ok &= _deriv_into(tk + 0.5 * h, xt, u, dist, t_on, t_off, mass, inertia, k1, s0, k2, c1, c2, g,
                          damping_on, K[2], M, hb, W, L, rhs)
        for i in range(N2):
            xt[i] = xc[i] + h * K[2, i]
        ok &= _deriv_into(tk + h, xt, u, dist, t_on, t_off, mass, inertia, k1, s0, k2, c1, c2, g,
                          damping_on, K[3], M, hb, W, L, rhs)
        fin = True
        for i in range(N2):
            xc[i] = xc[i] + (h / 6.0) * (K[0, i] + 2.0 * K[1, i] + 2.0 * K[2, i] + K[3, i])
            fin &= math.isfinite(xc[i])
        if not (ok and fin):
            return xc, False
    return xc, True


@njit(cache=True)
def energy(q, qd, mass, inertia, k1, s0, k2, g):
    """Kinetic + potential (gravity + springs) energy [J]."""
    n = mass.shape[0]
    M, _ = mass_bias(q, qd, mass, inertia, k1, s0, k2, k1 * 0.0, k2 * 0.0, g, False)
    T = 0.5 * qd @ (M @ qd)
    P, J, ang = _jacobians(q, n)
    V = 0.0
    for i in range(n):
        V += mass[i] * g * P[i, 1] + 0.5 * k1[i] * (q[i] - s0[i]) ** 2 + 0.5 * k2[i] * q[n + i] ** 2
    return T + V


@njit(cache=True)
def tip(q, n):
    """End-effector (x, z) and orientation theta = sum theta_i (Eq. 29)."""
    x = 0.0
    z = 0.0
    a = 0.0
    for i in range(n):
        x += q[i] * math.sin(a)
        z += q[i] * math.cos(a)
        a += q[n + i]
    return x, z, a

# ----------------------------------------------------------------------------- model


def _n(p):
    return p['n_modules']


TABLE1 = dict(  # the paper's Table 1 (4 modules, 8 DOF)
    mass=[0.2, 0.15, 0.15, 0.1], inertia=[0.001] * 4,
    k_linear=[30.0, 25.0, 15.0, 15.0], k_angular=[30.0, 25.0, 15.0, 15.0],
    c_linear=[10.0] * 4, c_angular=[10.0] * 4,
    rest_length=[0.2, 0.2, 0.15, 0.15],
)


class ContinuumArm(PlantModel):
    """Lumped planar continuum arm (paper: 4 modules, 8 DOF, Table 1)."""

    kind = 'continuum'
    default_dt = 1e-4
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
        Param('max_substep', 1.25e-4, 'longest RK4 sub-step; each control period is split into ceil(dt / max_substep) '
              'steps (RK4 needs h < 2.78 / lambda_max, lambda_max = c / lambda_min(I) = 1.8e4 1/s for Table 1)',
              's', 'float', min=0.0, exclusive_min=True),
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
        self.joint_names = tuple(f's{i + 1}' for i in range(n)) + tuple(f'theta{i + 1}' for i in range(n))
        self.input_names = tuple(f'F_s{i + 1}' for i in range(n)) + tuple(f'F_theta{i + 1}' for i in range(n))

    # -- PlantModel ---------------------------------------------------------------------
    def initial_state(self):
        return np.concatenate([self.params['initial_position'], self.params['initial_velocity']]).astype(float)

    def step(self, t, x, u, dt):
        m, I, k1, s0, k2, c1, c2 = self._arr
        nsub = max(1, math.ceil(dt / self._hmax - 1e-9))
        x_new, ok = rk4_advance(float(t), np.asarray(x, float), np.asarray(u, float), float(dt), nsub,
                                self._dist, self._ton, self._toff, m, I, k1, s0, k2, c1, c2, self._g, self._damp)
        if not ok:
            raise ModelError('continuum state became non-finite or the mass matrix lost positive definiteness')
        return x_new

    def measure(self, x):
        N = 2 * self.n
        return x[:N], x[N:]

    def end_effector(self, q):
        x, z, th = tip(np.asarray(q, float), self.n)
        return x, z, th

    def outputs(self, t, x):
        ex, ez, th = tip(x[:2 * self.n], self.n)
        return {'end_effector': Output('point', np.array([ex, 0.0, ez]))}

    def positions(self, q):
        """Base plus the n module tips, (n + 1, 3) in world (x, 0, z)."""
        P, _, _ = _jacobians(np.asarray(q, float), self.n)
        pts = np.zeros((self.n + 1, 3))
        pts[1:, 0] = P[:, 0]
        pts[1:, 2] = P[:, 1]
        return pts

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

    def diagnostics(self, t, x):
        N = 2 * self.n
        m, I, k1, s0, k2, c1, c2 = self._arr
        return {'energy_j': float(energy(x[:N], x[N:], m, I, k1, s0, k2, self._g))}

    def joint_dynamics(self):
        return ContinuumDynamics(self)

    # -- helpers ------------------------------------------------------------------------
    def mass_bias(self, q, qd):
        m, I, k1, s0, k2, c1, c2 = self._arr
        return mass_bias(np.asarray(q, float), np.asarray(qd, float), m, I, k1, s0, k2, c1, c2, self._g, self._damp)

    def energy(self, x):
        N = 2 * self.n
        m, I, k1, s0, k2, c1, c2 = self._arr
        return float(energy(x[:N], x[N:], m, I, k1, s0, k2, self._g))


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
        self._ee = None
        if plant is not None:
            ex, ez, _ = tip(self._q, len(self._q) // 2)
            self._ee = {'end_effector_reference': Output('point', np.array([ex, 0.0, ez]))}

    def __call__(self, t):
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
        self._c3 = (c['s3']['const'], c['s3']['cos'], c['s3']['sin'])
        self._c4 = (c['s4']['const'], c['s4']['cos'], c['s4']['sin'])
        self._q = np.array([p['s1'], p['s2'], 0.0, 0.0, *self._th])
        self._w = float(p['omega'])
        self._r = float(p['radius'])
        self._cx, self._cz = (float(v) for v in p['center'])

    def __call__(self, t):
        w = self._w
        c, s = math.cos(w * t), math.sin(w * t)
        a0, a1, a2 = self._c3
        b0, b1, b2 = self._c4
        q = self._q.copy()
        q[2] = a0 + a1 * c + a2 * s
        q[3] = b0 + b1 * c + b2 * s
        qd = np.zeros(8)
        qd[2] = w * (a2 * c - a1 * s)
        qd[3] = w * (b2 * c - b1 * s)
        qdd = np.zeros(8)
        qdd[2] = -w * w * (q[2] - a0)
        qdd[3] = -w * w * (q[3] - b0)
        ee = Output('point', np.array([self._cx + self._r * c, 0.0, self._cz + self._r * s]))
        return RefSample(q, qd, qdd, {'end_effector_reference': ee})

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
