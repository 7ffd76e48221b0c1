"""Numba kernels of the 3PRR robot: constraints, Jacobian, mass matrix, reduced dynamics.

Generalised coordinates (paper Sec. 3), index in ``q``::

    0 x, 1 y, 2 z            platform centre (paper frame: gravity along -y)
    3 psi, 4 theta, 5 phi    Eq. 5: R = Rz(phi) Ry(theta) Rx(psi)  (psi = roll about x)
    6..8 alpha_1..3          link angles (Eq. 3)
    9..11 s_1..3             slider positions (Table 1, d_1 = a - s_1, d_i = -a + s_i)

``prm`` (float64 array): a, b, l, M, m, g, k_link, k_plat, e2, e3, load
(k_link: rod inertia factor about the link's centre of mass, I = k m l^2;
k_plat: platform inertia factor, body inertia k_plat M b^2 diag(0.5, 1, 0.5);
e2, e3: x of rails 2 and 3; load: force on the platform along -y [N]).

Everything is written with scalar loops so the same code runs under numba (``@njit``)
and as plain Python (tests compare both on a few points).
"""
from __future__ import annotations

import math

import numpy as np

try:  # pragma: no cover - numba is a pinned dependency; fall back only for debugging
    from ..core.jit import njit
except ImportError:  # pragma: no cover
    def njit(*a, **k):
        if a and callable(a[0]):
            return a[0]
        return lambda f: f
from .small_lu import lu, lu_solve, lu_solve_columns, lu_solve_into, solve

ND = 9      # dependent coordinates (x .. alpha_3)
NQ = 12


@njit(cache=True)
def _rot_factors(psi, theta, phi):
    """X, Y, Z factors of Eq. 5 and their first and second derivatives (9 matrices)."""
    cp, sp = math.cos(psi), math.sin(psi)
    ct, st = math.cos(theta), math.sin(theta)
    cf, sf = math.cos(phi), math.sin(phi)
    F = np.zeros((9, 3, 3))
    # X, X', X''
    F[0, 0, 0] = 1.0
    F[0, 1, 1] = cp; F[0, 1, 2] = -sp; F[0, 2, 1] = sp; F[0, 2, 2] = cp
    F[1, 1, 1] = -sp; F[1, 1, 2] = -cp; F[1, 2, 1] = cp; F[1, 2, 2] = -sp
    F[2, 1, 1] = -cp; F[2, 1, 2] = sp; F[2, 2, 1] = -sp; F[2, 2, 2] = -cp
    # Y, Y', Y''
    F[3, 0, 0] = ct; F[3, 0, 2] = st; F[3, 1, 1] = 1.0; F[3, 2, 0] = -st; F[3, 2, 2] = ct
    F[4, 0, 0] = -st; F[4, 0, 2] = ct; F[4, 2, 0] = -ct; F[4, 2, 2] = -st
    F[5, 0, 0] = -ct; F[5, 0, 2] = -st; F[5, 2, 0] = st; F[5, 2, 2] = -ct
    # Z, Z', Z''
    F[6, 0, 0] = cf; F[6, 0, 1] = -sf; F[6, 1, 0] = sf; F[6, 1, 1] = cf; F[6, 2, 2] = 1.0
    F[7, 0, 0] = -sf; F[7, 0, 1] = -cf; F[7, 1, 0] = cf; F[7, 1, 1] = -sf
    F[8, 0, 0] = -cf; F[8, 0, 1] = sf; F[8, 1, 0] = -sf; F[8, 1, 1] = -cf
    return F[0], F[1], F[2], F[3], F[4], F[5], F[6], F[7], F[8]


@njit(cache=True)
def _mm(A, B):
    """A @ B of two 3x3 matrices in a loop: numba's @ calls BLAS, whose call and temporaries
    cost 0.3-0.5 us each for a 3x3 product (quad_terms made twelve: 8 us of a 13 us accel)."""
    C = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            C[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]
    return C


@njit(cache=True)
def _mm3(A, B, C):
    """(A @ B) @ C of three 3x3 matrices."""
    return _mm(_mm(A, B), C)


@njit(cache=True)
def rotation(psi, theta, phi):
    X, X1, X2, Y, Y1, Y2, Z, Z1, Z2 = _rot_factors(psi, theta, phi)
    return _mm3(Z, Y, X)


@njit(cache=True)
def _platform_points(b):
    h = b * math.sqrt(3.0) / 2.0
    r = np.zeros((3, 3))       # column i = r_i in the platform frame (Eq. 6)
    r[2, 0] = b
    r[0, 1] = h
    r[2, 1] = -b / 2.0
    r[0, 2] = -h
    r[2, 2] = -b / 2.0
    return r


@njit(cache=True)
def leg_points(q, prm):
    """(3, 3): row i = B_i from the leg side (Eq. 4), paper frame."""
    a, l, e2, e3 = prm[0], prm[2], prm[8], prm[9]
    out = np.zeros((3, 3))
    al = q[6:9]
    s = q[9:12]
    out[0, 0] = 0.0
    out[0, 1] = l * math.sin(al[0])
    out[0, 2] = a - s[0] - l * math.cos(al[0])
    out[1, 0] = e2
    out[1, 1] = l * math.sin(al[1])
    out[1, 2] = -a + s[1] + l * math.cos(al[1])
    out[2, 0] = e3
    out[2, 1] = l * math.sin(al[2])
    out[2, 2] = -a + s[2] + l * math.cos(al[2])
    return out


@njit(cache=True)
def slider_points(q, prm):
    """(3, 3): row i = C_i (slider joint), paper frame."""
    a, e2, e3 = prm[0], prm[8], prm[9]
    out = np.zeros((3, 3))
    out[0, 2] = a - q[9]
    out[1, 0] = e2
    out[1, 2] = -a + q[10]
    out[2, 0] = e3
    out[2, 2] = -a + q[11]
    return out


@njit(cache=True)
def platform_points(q, prm):
    """(3, 3): row i = B_i from the platform side (Eq. 6)."""
    R = rotation(q[3], q[4], q[5])
    r = _platform_points(prm[1])
    P = _mm(R, r)
    out = np.zeros((3, 3))
    for i in range(3):
        for k in range(3):
            out[i, k] = q[k] + P[k, i]
    return out


@njit(cache=True)
def constraints(q, prm):
    """f (9): B_i^platform - B_i^leg for (1x, 1y, 1z, 2y, 2z, 3y, 3z), then b R_yx, b R_zx.

    The two last rows replace the paper's f_2x, f_3x, which are tangent to the constraint
    manifold (see docs/prr3.md): same zero set, full-rank Jacobian.
    """
    b = prm[1]
    Pp = platform_points(q, prm)
    L = leg_points(q, prm)
    R = rotation(q[3], q[4], q[5])
    f = np.empty(9)
    f[0] = Pp[0, 0] - L[0, 0]
    f[1] = Pp[0, 1] - L[0, 1]
    f[2] = Pp[0, 2] - L[0, 2]
    f[3] = Pp[1, 1] - L[1, 1]
    f[4] = Pp[1, 2] - L[1, 2]
    f[5] = Pp[2, 1] - L[2, 1]
    f[6] = Pp[2, 2] - L[2, 2]
    f[7] = b * R[1, 0]
    f[8] = b * R[2, 0]
    return f


@njit(cache=True)
def paper_constraints(q, prm):
    """The nine rows of Eq. 7 exactly as printed (B^platform - B^leg, x/y/z of each leg)."""
    Pp = platform_points(q, prm)
    L = leg_points(q, prm)
    f = np.empty(9)
    for i in range(3):
        for k in range(3):
            f[3 * i + k] = Pp[i, k] - L[i, k]
    return f


@njit(cache=True)
def _point_rows(q, prm, with_quad, qd):
    """d(B_i^platform - B_i^leg)/dq for all 9 components (row 3i+k) and the
    velocity-product term d^2/dt^2 at fixed acceleration (if with_quad)."""
    l = prm[2]
    X, X1, X2, Y, Y1, Y2, Z, Z1, Z2 = _rot_factors(q[3], q[4], q[5])
    r = _platform_points(prm[1])
    dR = (_mm3(Z, Y, X1), _mm3(Z, Y1, X), _mm3(Z1, Y, X))       # d/dpsi, d/dtheta, d/dphi
    J = np.zeros((9, 12))
    quad = np.zeros(9)
    RQr = np.zeros((3, 3))
    if with_quad:
        wp, wt, wf = qd[3], qd[4], qd[5]
        RQ = _mm3(Z2, Y, X) * wf * wf + _mm3(Z, Y2, X) * wt * wt + _mm3(Z, Y, X2) * wp * wp \
            + 2.0 * (_mm3(Z1, Y1, X) * wf * wt + _mm3(Z1, Y, X1) * wf * wp + _mm3(Z, Y1, X1) * wt * wp)
        RQr = _mm(RQ, r)
    for i in range(3):
        for k in range(3):
            row = 3 * i + k
            J[row, k] = 1.0
            for j in range(3):
                J[row, 3 + j] = dR[j][k, 0] * r[0, i] + dR[j][k, 1] * r[1, i] + dR[j][k, 2] * r[2, i]
            if with_quad:
                quad[row] = RQr[k, i]
    # leg side (subtract)
    for i in range(3):
        al = q[6 + i]
        ca, sa = math.cos(al), math.sin(al)
        ad = qd[6 + i] if with_quad else 0.0
        if i == 0:
            # B1 = (0, l sa, a - s1 - l ca)
            J[1, 6] -= l * ca
            J[2, 6] -= l * sa
            J[2, 9] -= -1.0
            if with_quad:
                quad[1] -= -l * sa * ad * ad
                quad[2] -= l * ca * ad * ad
        else:
            # B_i = (e_i, l sa, -a + s_i + l ca)
            J[3 * i + 1, 6 + i] -= l * ca
            J[3 * i + 2, 6 + i] -= -l * sa
            J[3 * i + 2, 9 + i] -= 1.0
            if with_quad:
                quad[3 * i + 1] -= -l * sa * ad * ad
                quad[3 * i + 2] -= -l * ca * ad * ad
    return J, quad


@njit(cache=True)
def paper_jacobian(q, prm):
    J, quad = _point_rows(q, prm, False, q)
    return J


_ROWS = np.array([0, 1, 2, 4, 5, 7, 8])   # kept rows of Eq. 7 (1x,1y,1z,2y,2z,3y,3z)


@njit(cache=True)
def jacobian(q, qd, prm, with_quad):
    """A = df/dq (9, 12) of :func:`constraints` and (if with_quad) Adot qdot (9)."""
    b = prm[1]
    Jp, qp = _point_rows(q, prm, with_quad, qd)
    A = np.zeros((9, 12))
    quad = np.zeros(9)
    rows = _ROWS
    for n in range(7):
        A[n, :] = Jp[rows[n], :]
        quad[n] = qp[rows[n]]
    th, ph = q[4], q[5]
    ct, st = math.cos(th), math.sin(th)
    cf, sf = math.cos(ph), math.sin(ph)
    # f8 = b R_yx = b sin(phi) cos(theta);  f9 = b R_zx = -b sin(theta)
    A[7, 4] = -b * sf * st
    A[7, 5] = b * cf * ct
    A[8, 4] = -b * ct
    if with_quad:
        wt, wf = qd[4], qd[5]
        quad[7] = b * (-sf * ct * wf * wf - 2.0 * cf * st * wf * wt - sf * ct * wt * wt)
        quad[8] = b * st * wt * wt
    return A, quad


@njit(cache=True)
def _euler_body(psi, theta):
    """E_b (omega_body = E_b [psi', theta', phi']) and its partials d/dpsi, d/dtheta."""
    cp, sp = math.cos(psi), math.sin(psi)
    ct, st = math.cos(theta), math.sin(theta)
    # filled in place: numba builds np.array([[...], ...]) through lists (0.58 us for these three)
    E = np.zeros((3, 3))
    Ep = np.zeros((3, 3))
    Et = np.zeros((3, 3))
    E[0, 0] = 1.0; E[0, 2] = -st; E[1, 1] = cp; E[1, 2] = ct * sp; E[2, 1] = -sp; E[2, 2] = ct * cp
    Ep[1, 1] = -sp; Ep[1, 2] = ct * cp; Ep[2, 1] = -cp; Ep[2, 2] = -ct * sp
    Et[0, 2] = -ct; Et[1, 2] = -st * sp; Et[2, 2] = -st * cp
    return E, Ep, Et


@njit(cache=True)
def mass_coriolis_gravity(q, qd, prm):
    """M (12, 12), Coriolis/centrifugal c = Mdot qd - dT/dq (12), G = -dU/dq (12)."""
    l, Mp, m, g, kl, kp = prm[2], prm[3], prm[4], prm[5], prm[6], prm[7]
    b = prm[1]
    Mm = np.zeros((12, 12))
    c = np.zeros(12)
    G = np.zeros(12)
    for k in range(3):
        Mm[k, k] = Mp
    D = np.empty(3)
    D[0] = 0.5 * (kp * Mp * b * b)
    D[1] = 1.0 * (kp * Mp * b * b)
    D[2] = 0.5 * (kp * Mp * b * b)
    E, Ep, Et = _euler_body(q[3], q[4])
    # J = E^T D E
    for i in range(3):
        for j in range(3):
            s = 0.0
            for k in range(3):
                s += E[k, i] * D[k] * E[k, j]
            Mm[3 + i, 3 + j] = s
    # dJ/dpsi, dJ/dtheta
    eta = qd[3:6]
    dJ = np.zeros((2, 3, 3))
    for n in range(2):
        Ek = Ep if n == 0 else Et
        for i in range(3):
            for j in range(3):
                s = 0.0
                for k in range(3):
                    s += Ek[k, i] * D[k] * E[k, j] + E[k, i] * D[k] * Ek[k, j]
                dJ[n, i, j] = s
    # c_rot = Jdot eta - 1/2 d(eta^T J eta)/d eta_i
    for i in range(3):
        s = 0.0
        for j in range(3):
            s += (dJ[0, i, j] * eta[0] + dJ[1, i, j] * eta[1]) * eta[j]
        c[3 + i] = s
    for n in range(2):
        quadf = 0.0
        for i in range(3):
            for j in range(3):
                quadf += eta[i] * dJ[n, i, j] * eta[j]
        c[3 + n] -= 0.5 * quadf
    # links: T_i = 1/2 m (l^2/4 + kl l^2) a'^2 + 1/2 m s'^2 - 1/2 m l sin(a) a' s'
    ia = m * l * l * (0.25 + kl)
    for i in range(3):
        al = q[6 + i]
        ca, sa = math.cos(al), math.sin(al)
        Mm[6 + i, 6 + i] = ia
        Mm[9 + i, 9 + i] = m
        Mm[6 + i, 9 + i] = -0.5 * m * l * sa
        Mm[9 + i, 6 + i] = -0.5 * m * l * sa
        ad = qd[6 + i]
        c[9 + i] = -0.5 * m * l * ca * ad * ad
        G[6 + i] = -m * g * 0.5 * l * ca
    G[1] = -Mp * g
    return Mm, c, G


@njit(cache=True)
def energy(q, qd, prm):
    """(kinetic, potential): U = M g y + m g l/2 sum sin(alpha_i) (Eq. 11) + load y."""
    Mm, c, G = mass_coriolis_gravity(q, qd, prm)
    T = 0.5 * (qd @ (Mm @ qd))
    l, Mp, m, g = prm[2], prm[3], prm[4], prm[5]
    U = Mp * g * q[1] + prm[10] * q[1]
    for i in range(3):
        U += m * g * 0.5 * l * math.sin(q[6 + i])
    return T, U


@njit(cache=True)
def quad_terms(q, qd, prm):
    """Adot qdot (9) of :func:`constraints` (velocity-product part of f'')."""
    b, l = prm[1], prm[2]
    X, X1, X2, Y, Y1, Y2, Z, Z1, Z2 = _rot_factors(q[3], q[4], q[5])
    r = _platform_points(b)
    wp, wt, wf = qd[3], qd[4], qd[5]
    RQ = _mm3(Z2, Y, X) * (wf * wf) + _mm3(Z, Y2, X) * (wt * wt) + _mm3(Z, Y, X2) * (wp * wp) \
        + 2.0 * (_mm3(Z1, Y1, X) * (wf * wt) + _mm3(Z1, Y, X1) * (wf * wp) + _mm3(Z, Y1, X1) * (wt * wp))
    RQr = _mm(RQ, r)
    out = np.zeros(9)
    out[0] = RQr[0, 0]
    out[1] = RQr[1, 0]
    out[2] = RQr[2, 0]
    out[3] = RQr[1, 1]
    out[4] = RQr[2, 1]
    out[5] = RQr[1, 2]
    out[6] = RQr[2, 2]
    for i in range(3):
        al = q[6 + i]
        ad2 = qd[6 + i] * qd[6 + i]
        ca, sa = math.cos(al), math.sin(al)
        if i == 0:
            out[1] += l * sa * ad2
            out[2] -= l * ca * ad2
        else:
            out[2 * i + 1] += l * sa * ad2
            out[2 * i + 2] += l * ca * ad2
    th, ph = q[4], q[5]
    ct, st = math.cos(th), math.sin(th)
    cf, sf = math.cos(ph), math.sin(ph)
    out[7] = b * (-sf * ct * wf * wf - 2.0 * cf * st * wf * wt - sf * ct * wt * wt)
    out[8] = b * st * wt * wt
    return out


@njit(cache=True)
def _basis(A):
    """(S (12, 3), LU of A_d, its pivots): S = [-A_d^-1 A_s; I], A_d = A[:, :9], A_s = A[:, 9:]
    (the coordinate partitioning of Eq. 15), A_d factored once for the caller's other solves."""
    F, piv = lu(A[:, :9])
    S = np.zeros((12, 3))
    b = np.empty(9)
    x = np.empty(9)
    for j in range(3):
        for i in range(9):
            b[i] = A[i, 9 + j]
        lu_solve_into(F, piv, b, x)
        for i in range(9):
            S[i, j] = -x[i]
        S[9 + j, j] = 1.0
    return S, F, piv


@njit(cache=True)
def _sts(S, Mm):
    """S^T M S (3, 3) of S (12, 3) and M (12, 12) in loops: numba's @ calls BLAS, whose two
    dgemm calls cost more than these 540 multiplications."""
    MS = np.empty((12, 3))
    for i in range(12):
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        for k in range(12):
            mik = Mm[i, k]
            s0 += mik * S[k, 0]
            s1 += mik * S[k, 1]
            s2 += mik * S[k, 2]
        MS[i, 0] = s0
        MS[i, 1] = s1
        MS[i, 2] = s2
    Mr = np.empty((3, 3))
    for a in range(3):
        for b in range(3):
            s = 0.0
            for k in range(12):
                s += S[k, a] * MS[k, b]
            Mr[a, b] = s
    return Mr


@njit(cache=True)
def null_space(q, prm):
    """S (12, 3) with A S = 0 and S[9:] = I (coordinate partitioning of Eq. 15)."""
    A, quad = jacobian(q, q, prm, False)
    S, F, piv = _basis(A)
    return S


@njit(cache=True)
def reduced(q, v, prm, Qgen):
    """Reduced model in the slider coordinates (Eqs. 15-18).

    Returns (qdot (12), Mr = S^T M S (3, 3), rhs (3)) with
    Mr v' = rhs = S^T (Q + G - c - M gamma), gamma = Sdot v = [-A_d^-1 Adot qdot; 0].
    The products are loops (see :func:`_sts`).
    """
    A, _ = jacobian(q, q, prm, False)
    S, F, piv = _basis(A)             # one factorisation for both solves
    qd = np.empty(12)
    for i in range(12):
        qd[i] = S[i, 0] * v[0] + S[i, 1] * v[1] + S[i, 2] * v[2]
    quad = quad_terms(q, qd, prm)
    g9 = lu_solve(F, piv, quad)
    Mm, c, G = mass_coriolis_gravity(q, qd, prm)
    Mr = _sts(S, Mm)
    w = np.empty(12)
    for i in range(12):
        s = 0.0
        for k in range(9):            # M gamma, gamma = [-g9; 0]
            s -= Mm[i, k] * g9[k]
        w[i] = Qgen[i] + G[i] - c[i] - s
    rhs = np.empty(3)
    for a in range(3):
        s = 0.0
        for k in range(12):
            s += S[k, a] * w[k]
        rhs[a] = s
    return qd, Mr, rhs


@njit(cache=True)
def generalized_force(q, F, fext, mx, prm):
    """Q (12): slider forces F, platform force fext (paper frame) at the centre,
    the 20 N load along -y and a moment mx about the world x axis."""
    Q = np.zeros(12)
    for i in range(3):
        Q[9 + i] = F[i]
        Q[i] += fext[i]
    Q[1] -= prm[10]
    # moment about x: Q_eta = E_s^T tau, E_s columns (psi: Z Y e_x, theta: Z e_y, phi: e_z)
    th, ph = q[4], q[5]
    Q[3] += math.cos(ph) * math.cos(th) * mx
    Q[4] += -math.sin(ph) * mx
    return Q


@njit(cache=True)
def accel(q, v, F, fext, mx, prm):
    Q = generalized_force(q, F, fext, mx, prm)
    qd, Mr, rhs = reduced(q, v, prm, Q)
    vd = solve(Mr, rhs)
    return qd, vd


@njit(cache=True)
def project(q, prm, tol, max_iter):
    """Newton on the dependent coordinates with the sliders fixed. Returns (q, residual, iters)."""
    q = q.copy()
    res = 0.0
    for it in range(max_iter + 1):
        f = constraints(q, prm)
        res = np.max(np.abs(f))
        if not np.isfinite(res):
            return q, res, it
        if res <= tol:
            return q, res, it
        if it == max_iter:
            break
        A, _ = jacobian(q, q, prm, False)
        dq = solve(A[:, :9], f)
        for k in range(9):
            q[k] -= dq[k]
    return q, res, max_iter


@njit(cache=True)
def rk4_steps(q, v, F, fext, mx, prm, h, n, tol):
    """n RK4 steps of (q' = S v, v' = Mr^-1 rhs) with projection after each step.
    Returns (q, v, max pre-projection residual, max post-projection residual)."""
    pre = 0.0
    post = 0.0
    for _ in range(n):
        k1q, k1v = accel(q, v, F, fext, mx, prm)
        k2q, k2v = accel(q + 0.5 * h * k1q, v + 0.5 * h * k1v, F, fext, mx, prm)
        k3q, k3v = accel(q + 0.5 * h * k2q, v + 0.5 * h * k2v, F, fext, mx, prm)
        k4q, k4v = accel(q + h * k3q, v + h * k3v, F, fext, mx, prm)
        q = q + (h / 6.0) * (k1q + 2.0 * k2q + 2.0 * k3q + k4q)
        v = v + (h / 6.0) * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
        r0 = np.max(np.abs(constraints(q, prm)))
        if r0 > pre:
            pre = r0
        q, r1, it = project(q, prm, tol, 8)
        if r1 > post or not np.isfinite(r1):
            post = r1
    return q, v, pre, post


@njit(cache=True)
def conditioning(q, prm):
    """(1-norm cond(A_d), min eigenvalue of S^T M S, max eigenvalue)."""
    A, _ = jacobian(q, q, prm, False)
    S, F, piv = _basis(A)
    Ai = lu_solve_columns(F, piv, np.eye(9))
    na = 0.0
    ni = 0.0
    for j in range(9):                # 1-norms: the largest column sums of |A_d| and |A_d^-1|
        sa = 0.0
        si = 0.0
        for i in range(9):
            sa += abs(A[i, j])
            si += abs(Ai[i, j])
        na = max(na, sa)
        ni = max(ni, si)
    cond = na * ni
    Mm, c, G = mass_coriolis_gravity(q, np.zeros(12), prm)
    Mr = _sts(S, Mm)
    Mr = 0.5 * (Mr + Mr.T)
    ev = np.linalg.eigvalsh(Mr)
    return cond, ev[0], ev[-1]


# ----------------------------------------------------------------------------- per-step checks
# One call after the RK4 step returns everything Prr3Robot.step decides on, so the 1 kHz
# path is two kernel calls (advance, post_step) and Python only formats a message when a
# check fails (the reference Python path is Prr3Robot.step_reference; the tests compare).

#: post_step / advance codes
OK, BAD_STATE, BAD_INPUT, BAD_PROJECTION, SINGULAR, NOT_SPD, SIGNATURE = 0, 1, 2, 3, 4, 5, 6


@njit(cache=True)
def _sgn(v):
    """int(np.sign(v)) for a finite v."""
    if v > 0.0:
        return 1
    if v < 0.0:
        return -1
    return 0


@njit(cache=True)
def assembly_signature(q, prm):
    """(5,) int: signs of cos(alpha_1..3), sin(alpha_2) and of the side of B23 with respect to
    the line of leg 1 (the same arithmetic as Prr3Robot.signature_reference)."""
    out = np.empty(5, np.int64)
    for i in range(3):
        out[i] = _sgn(math.cos(q[6 + i]))
    out[3] = _sgn(math.sin(q[7]))
    C = slider_points(q, prm)
    B = platform_points(q, prm)
    d1y, d1z = B[0, 1] - C[0, 1], B[0, 2] - C[0, 2]
    wy, wz = B[1, 1] - B[0, 1], B[1, 2] - B[0, 2]
    out[4] = _sgn(d1y * wz - d1z * wy)
    return out


@njit(cache=True)
def _all_finite(a):
    for k in range(a.shape[0]):
        if not np.isfinite(a[k]):
            return False
    return True


@njit(cache=True)
def inputs_code(x, u):
    """BAD_STATE if x has a non-finite entry, else BAD_INPUT if u has one, else OK."""
    if not _all_finite(x):
        return BAD_STATE
    if not _all_finite(u):
        return BAD_INPUT
    return OK


@njit(cache=True)
def advance(x, u, fext, mx, prm, h, n, tol):
    """Input checks and n RK4 steps from x (15) with the forces held (one segment).

    Returns (code, x_new (15), drift, residual): code BAD_STATE / BAD_INPUT before any step;
    drift and residual are max(0, pre), max(0, post) of :func:`rk4_steps`.
    """
    xn = np.empty(15)
    code = inputs_code(x, u)
    if code != OK:
        return code, xn, 0.0, 0.0
    q, v, pre, post = rk4_steps(x[:12].copy(), x[12:].copy(), u, fext, mx, prm, h, n, tol)
    xn[:12] = q
    xn[12:] = v
    return OK, xn, (pre if pre > 0.0 else 0.0), (post if post > 0.0 else 0.0)


@njit(cache=True)
def post_step(x0, xn, res, prm, singular_cond, memo_q, memo_sig):
    """The checks after a step from x0 to xn, in Prr3Robot.step_reference's order.

    Returns (code, cond, lo, hi, sig0, sig1): BAD_PROJECTION (non-finite xn or residual
    not <= 1e-8), SINGULAR (cond not finite or > singular_cond), NOT_SPD (S^T M S),
    SIGNATURE (assembly signature of xn differs from x0's), or OK.

    ``memo_q`` (12) / ``memo_sig`` (5) hold the last configuration whose signature was
    computed and that signature: x0's is taken from them when x0[:12] equals memo_q entry
    for entry (the signature is a function of those 12 values, so this is exact for any
    x0), and xn's is stored there. Start memo_q as NaN (equal to nothing).
    """
    sig0 = np.zeros(5, np.int64)
    sig1 = np.zeros(5, np.int64)
    nan = np.nan
    if not _all_finite(xn) or not res <= 1e-8:
        return BAD_PROJECTION, nan, nan, nan, sig0, sig1
    q = xn[:12].copy()
    cond, lo, hi = conditioning(q, prm)
    if not np.isfinite(cond) or cond > singular_cond:
        return SINGULAR, cond, lo, hi, sig0, sig1
    if not lo > 1e-9 * max(hi, 1e-300):
        return NOT_SPD, cond, lo, hi, sig0, sig1
    same = True
    for k in range(12):
        if not x0[k] == memo_q[k]:
            same = False
            break
    if same:
        sig0[:] = memo_sig
    else:
        sig0 = assembly_signature(x0[:12].copy(), prm)
    sig1 = assembly_signature(q, prm)
    memo_q[:] = q
    memo_sig[:] = sig1
    for k in range(5):
        if sig0[k] != sig1[k]:
            return SIGNATURE, cond, lo, hi, sig0, sig1
    return OK, cond, lo, hi, sig0, sig1


# ----------------------------------------------------------------------------- outputs and IK
_PERM = np.array([2, 0, 1])     # world_i = paper_PERM[i] (prr3.P_WORLD)


@njit(cache=True)
def quat(R):
    """Unit quaternion (x, y, z, w) of a rotation matrix (prr3._quat's branches)."""
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    out = np.empty(4)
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
    out[0], out[1], out[2], out[3] = x, y, z, w
    return out


@njit(cache=True)
def world_pose(q):
    """(7,): platform position and quaternion in the world frame (REP 103), from the paper-frame
    centre q[0:3] and R = rotation(q[3], q[4], q[5]); the permutation P_WORLD applied by index."""
    R = rotation(q[3], q[4], q[5])
    Rw = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            Rw[i, j] = R[_PERM[i], _PERM[j]]
    out = np.empty(7)
    for i in range(3):
        out[i] = q[_PERM[i]]
    out[3:] = quat(Rw)
    return out


@njit(cache=True)
def inverse_kinematics(y, z, psi, prm, branches):
    """Closed-form IK (Prr3Robot.inverse_kinematics): (bad leg (0 = reachable, else 1..3), sin
    alpha of that leg, q (12))."""
    a, b, l = prm[0], prm[1], prm[2]
    h = b * math.sqrt(3.0) / 2.0
    sp, cp = math.sin(psi), math.cos(psi)
    By = (y - b * sp, y + 0.5 * b * sp, y + 0.5 * b * sp)
    Bz = (z + b * cp, z - 0.5 * b * cp, z - 0.5 * b * cp)
    q = np.zeros(12)
    q[1], q[2], q[3] = y, z, psi
    for i in range(3):
        sa = By[i] / l
        if abs(sa) > 1.0:
            return i + 1, sa, q
        ca = branches[i] * math.sqrt(max(1.0 - sa * sa, 0.0))
        q[6 + i] = math.atan2(sa, ca)
        q[9 + i] = a - Bz[i] - l * ca if i == 0 else Bz[i] + a - l * ca
    return 0, 0.0, q


@njit(cache=True)
def rehab_reference(t, amp, omega, phase, height, zc, prm, branches):
    """RehabReference at t: (bad leg (0 = reachable), q (12), s, s', s'', world pose (7))."""
    l, b = prm[2], prm[1]
    sn, cs = math.sin(omega * t + phase), math.cos(omega * t + phase)
    psi, dpsi, ddpsi = amp * sn, amp * omega * cs, -amp * omega * omega * sn
    bad, sa, q = inverse_kinematics(height, zc, psi, prm, branches)
    s = q[9:12].copy()
    sd = np.zeros(3)
    sdd = np.zeros(3)
    pose = np.zeros(7)
    if bad:
        return bad, q, s, sd, sdd, pose
    sp, cp = math.sin(psi), math.cos(psi)
    ry_ = (-b, 0.5 * b, 0.5 * b)
    rz_ = (b, -0.5 * b, -0.5 * b)
    for i in range(3):
        ry, rz = ry_[i], rz_[i]
        yd = ry * cp * dpsi
        # math.pow: the libm call Python's float ** int makes (numba's ** multiplies out)
        ydd = -ry * sp * math.pow(dpsi, 2.0) + ry * cp * ddpsi
        zd = -rz * sp * dpsi
        zdd = -rz * cp * math.pow(dpsi, 2.0) - rz * sp * ddpsi
        al = q[6 + i]
        ca = math.cos(al)
        ta = math.tan(al)
        sgn = -1.0 if i == 0 else 1.0
        sd[i] = sgn * zd + ta * yd
        sdd[i] = sgn * zdd + ta * ydd + yd * yd / (l * math.pow(ca, 3.0))
    pose = world_pose(q)
    return 0, q, s, sd, sdd, pose


@njit(cache=True)
def rehab_first_bad(ts, amp, omega, phase, height, zc, prm, branches, singular_cond):
    """Index of the first t in ts where RehabReference's start-up check fails (a leg cannot
    reach, or Prr3Robot.check_configuration's tests on the IK configuration), len(ts) if none."""
    for k in range(ts.shape[0]):
        bad, q, s, sd, sdd, pose = rehab_reference(ts[k], amp, omega, phase, height, zc, prm, branches)
        if bad:
            return k
        cond, lo, hi = conditioning(q, prm)
        if not np.isfinite(cond) or cond > singular_cond or not lo > 1e-9 * max(hi, 1e-300):
            return k
    return ts.shape[0]


@njit(cache=True)
def joint_mass_and_bias(s, v, guess, prm, tol):
    """Prr3JointDynamics.mass_and_bias in one call: the FK Newton from ``guess`` (30 iterations,
    accepted at residual <= 10 tol), then (S^T M S symmetrised, -rhs) with no slider force.
    Returns (ok, q, M, h); not ok where the Newton from the guess did not converge."""
    q = guess.copy()
    q[9:12] = s
    q, res, it = project(q, prm, tol, 30)
    if not (res <= tol * 10):
        return False, q, np.zeros((3, 3)), np.zeros(3)
    z3 = np.zeros(3)
    Q = generalized_force(q, z3, z3, 0.0, prm)
    qd, Mr, rhs = reduced(q, v, prm, Q)
    return True, q, 0.5 * (Mr + Mr.T), -rhs
