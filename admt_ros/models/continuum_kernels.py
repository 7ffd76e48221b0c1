"""Compiled kernels of the planar continuum arm (numba): mass matrix and bias, their
Jacobians, the Rosenbrock (ROS34PW2) and bounded RK4 integrators, energy, tip, and the case-3
circle sample. Pure functions on arrays; :mod:`.continuum` builds the plant and references on
them and :mod:`.continuum_loop` compiles the closed loop from them, so both import this module
and neither imports the other's users (docs/architecture.md). The derivation is in
docs/continuum.md.
"""
from __future__ import annotations

import math

import numpy as np

from ..core.jit import njit
from .small_lu import lu_factor_into as _lu_factor_into, lu_solve_into as _lu_solve_into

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
    """I(q) and h = C(q, q') + G(q) written into M, h; O(n^2), no allocation (W: (n, 8) work)."""
    _mass_bias_core(q, 0, qd, 0, mass, inertia, k1, s0, k2, c1, c2, g, damping_on, M, h, W)


@njit(cache=True)
def _mass_bias_core(x, qo, y, vo, mass, inertia, k1, s0, k2, c1, c2, g, damping_on, M, h, W):
    """_mass_bias_into with q = x[qo:qo + 2n], q' = y[vo:vo + 2n] read in place (views passed to a
    compiled callee cost an atomic reference count each).

    With D_j = J_j - J_{j-1} (columns: e(a_j) for s_j, s_j e'(a_j) for theta_m, m < j) and the
    tail masses mu_l = sum_{i>=l} M_i:  I = sum_jk mu_max(j,k) D_j^T D_k + rods, where
    e_j.e_k = cos(a_j - a_k) and e_j.e'_k = sin(a_j - a_k). W is an (n, 8) work array
    (columns sin a_j, cos a_j, a_j', mu_j, sum_{i>=j} I_i, ...).
    """
    n = mass.shape[0]
    a = 0.0
    w = 0.0
    for j in range(n):
        W[j, 0] = math.sin(a)
        W[j, 1] = math.cos(a)
        W[j, 2] = w
        a += x[qo + n + j]
        w += y[vo + n + j]
    acc = 0.0
    accI = 0.0
    for j in range(n - 1, -1, -1):
        acc += mass[j]
        accI += inertia[j]
        W[j, 3] = acc
        W[j, 4] = accI
    for r in range(2 * n):
        h[r] = 0.0
    # s-s block, s-theta block, theta-theta block (via 2-D suffix sums of A_jk)
    for j in range(n):
        hs = 0.0          # e_j . sum_k W_jk b_k
        hp = 0.0          # e'_j . sum_k W_jk b_k
        for k in range(n):
            wjk = W[j, 3] if j >= k else W[k, 3]
            cjk = W[j, 0] * W[k, 0] + W[j, 1] * W[k, 1]
            sjk = W[j, 0] * W[k, 1] - W[j, 1] * W[k, 0]
            M[j, k] = wjk * cjk
            bk1 = 2.0 * y[vo + k] * W[k, 2]
            bk2 = x[qo + k] * W[k, 2] * W[k, 2]
            hs += wjk * (bk1 * sjk - bk2 * cjk)
            hp += wjk * (bk1 * cjk + bk2 * sjk)
            # A_jk (theta-theta) stored temporarily in the lower-right block
            M[n + j, n + k] = wjk * x[qo + j] * x[qo + k] * cjk
            # s_j . theta_m contributions: W_jk s_k S_jk for m < k, accumulated below
            M[j, n + k] = wjk * x[qo + k] * sjk
        h[j] += hs + g * W[j, 3] * W[j, 1]
        W[j, 5] = x[qo + j] * (hp - g * W[j, 3] * W[j, 0])   # theta_m gets sum_{j>m} of this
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
            M[n + m, n + p] += W[p, 4]
            M[n + p, n + m] = M[n + m, n + p]   # exactly symmetric (suffix sums round differently)
    for m in range(n):
        for j in range(n):
            M[n + m, j] = M[j, n + m]
    run = 0.0
    for m in range(n - 1, -1, -1):
        h[n + m] += run
        run += W[m, 5]
    for i in range(n):
        h[i] += k1[i] * (x[qo + i] - s0[i])
        h[n + i] += k2[i] * x[qo + n + i]
        if damping_on:
            h[i] += c1[i] * y[vo + i]
            h[n + i] += c2[i] * y[vo + n + i]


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
def _chol_solve_into(M, b, L, x, xo=0):
    """x[xo:xo + N] = M^-1 b for SPD M (L: work). False if M is not positive definite."""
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
            s -= L[i, k] * x[xo + k]
        x[xo + i] = s / L[i, i]
    for i in range(N - 1, -1, -1):
        s = x[xo + i]
        for k in range(i + 1, N):
            s -= L[k, i] * x[xo + k]
        x[xo + i] = s / L[i, i]
    return True


@njit(cache=True)
def _deriv_into(x, fe, mass, inertia, k1, s0, k2, c1, c2, g, damping_on, out, M, h, W, L, rhs, xo=0, oo=0):
    """x' = (q', I^-1 (fe - h)) of the state x[xo:xo + 4n] into out[oo:oo + 4n], fe = u + d the
    generalised force; rhs = fe - h. False if I is not positive definite."""
    N = 2 * mass.shape[0]
    _mass_bias_core(x, xo, x, xo + N, mass, inertia, k1, s0, k2, c1, c2, g, damping_on, M, h, W)
    for i in range(N):
        rhs[i] = fe[i] - h[i]
        out[oo + i] = x[xo + N + i]
    return _chol_solve_into(M, rhs, L, out, oo + N)


@njit(cache=True)
def _pieces(t, dt, t_on, t_off, bounds):
    """Split [t, t + dt] at the disturbance switches strictly inside it (the force is constant
    on each piece, so no step straddles a switch). bounds (4,): the piece ends; returns their count."""
    eps = 1e-9 * dt
    n = 0
    bounds[0] = t
    if t + eps < t_on < t + dt - eps:
        n += 1
        bounds[n] = t_on
    if t + eps < t_off < t + dt - eps and t_off > bounds[n]:
        n += 1
        bounds[n] = t_off
    n += 1
    bounds[n] = t + dt
    return n


@njit(cache=True)
def _force(u, dist, t_on, t_off, ta, tb, fe):
    """fe = u + d on the piece [ta, tb] (d on from t_on to t_off, judged at the piece's middle)."""
    tm = 0.5 * (ta + tb)
    on = tm >= t_on and tm < t_off
    for i in range(u.shape[0]):
        fe[i] = u[i] + (dist[i] if on else 0.0)


@njit(cache=True)
def rk4_advance(t, x, u, dt, nsub, dist, t_on, t_off, mass, inertia, k1, s0, k2, c1, c2, g,
                damping_on):
    """Advance x over dt with u held, nsub classical RK4 sub-steps of fixed length dt / nsub,
    whatever the stiffness (kept for the stability study; the model uses rk4_bounded_advance).
    The disturbance is judged at each sub-step's middle. Returns (x, ok)."""
    N2 = x.shape[0]
    n = N2 // 4
    N = 2 * n
    M = np.empty((N, N))
    L = np.zeros((N, N))
    hb = np.empty(N)
    rhs = np.empty(N)
    fe = np.empty(N)
    W = np.empty((n, 8))
    K = np.empty((4, N2))
    xt = np.empty(N2)
    xc = x.copy()
    h = dt / nsub
    for k in range(nsub):
        tk = t + k * h
        _force(u, dist, t_on, t_off, tk, tk + h, fe)
        ok = _deriv_into(xc, fe, mass, inertia, k1, s0, k2, c1, c2, g, damping_on, K[0], M, hb, W, L, rhs)
        ok &= _deriv_into(_axpy(xt, xc, 0.5 * h, K[0]), fe, mass, inertia, k1, s0, k2, c1, c2, g, damping_on,
                          K[1], M, hb, W, L, rhs)
        ok &= _deriv_into(_axpy(xt, xc, 0.5 * h, K[1]), fe, mass, inertia, k1, s0, k2, c1, c2, g, damping_on,
                          K[2], M, hb, W, L, rhs)
        ok &= _deriv_into(_axpy(xt, xc, h, K[2]), fe, mass, inertia, k1, s0, k2, c1, c2, g, damping_on,
                          K[3], M, hb, W, L, rhs)
        fin = True
        for i in range(N2):
            xc[i] = xc[i] + (h / 6.0) * (K[0, i] + 2.0 * K[1, i] + 2.0 * K[2, i] + K[3, i])
            fin &= math.isfinite(xc[i])
        if not (ok and fin):
            return xc, False
    return xc, True


@njit(cache=True)
def _axpy(out, x, a, y):
    for i in range(x.shape[0]):
        out[i] = x[i] + a * y[i]
    return out


@njit(cache=True)
def _id_partials_into(x, acc, ao, mass, inertia, k1, s0, k2, c1, c2, g, damping_on, tau, Tq, Tv, W):
    """Inverse dynamics tau = I(q) acc + h(q, q') and its exact partials Tq = dtau/dq, Tv = dtau/dq'.

    Recursive form (docs/continuum.md §4): segment j contributes the acceleration
    alpha_j = A_j e_j + B_j e'_j, A_j = s_j'' - s_j w_j^2, B_j = 2 s_j' w_j + s_j w_j'
    (w_j = a_j' the absolute angular rate), mass i feels F_i = M_i (sum_{j<=i} alpha_j + g z),
    Phi_j = sum_{i>=j} F_i, and tau_sj = e_j . Phi_j, tau_thm = sum_{j>m} s_j e'_j . Phi_j + rods.
    The partials are the tangent of that recursion along every unit direction (acc held);
    with acc = q'' they give the plant Jacobian d(q'')/dq = -I^-1 Tq, d(q'')/dq' = -I^-1 Tv.
    q = x[:2n], q' = x[2n:4n], acc = acc[ao:ao + 2n] read in place; W is an (n, 16) work array.
    """
    n = mass.shape[0]
    N = 2 * n
    a = 0.0
    w = 0.0
    wd = 0.0
    for j in range(n):
        W[j, 0] = math.sin(a)
        W[j, 1] = math.cos(a)
        W[j, 2] = w
        W[j, 3] = wd
        a += x[n + j]
        w += x[N + n + j]
        wd += acc[ao + n + j]
        W[j, 4] = acc[ao + j] - x[j] * W[j, 2] * W[j, 2]
        W[j, 5] = 2.0 * x[N + j] * W[j, 2] + x[j] * W[j, 3]
    # forces: prefix of alpha, then suffix of F
    px = 0.0
    pz = 0.0
    for i in range(n):
        px += W[i, 4] * W[i, 0] + W[i, 5] * W[i, 1]
        pz += W[i, 4] * W[i, 1] - W[i, 5] * W[i, 0]
        W[i, 12] = mass[i] * px
        W[i, 13] = mass[i] * (pz + g)
    fx = 0.0
    fz = 0.0
    for j in range(n - 1, -1, -1):
        fx += W[j, 12]
        fz += W[j, 13]
        W[j, 6] = W[j, 0] * fx + W[j, 1] * fz
        W[j, 7] = W[j, 1] * fx - W[j, 0] * fz
    # tau
    run = 0.0
    for m in range(n):
        tau[m] = W[m, 6] + k1[m] * (x[m] - s0[m])
    for m in range(n - 1, -1, -1):
        tau[n + m] = run + k2[m] * x[n + m]
        run += x[m] * W[m, 7]
    rod = 0.0          # rods: sum_{i>=m} I_i phi_i'', phi_i'' = sum_{l<=i} theta_l''
    phidd = 0.0
    for i in range(n):
        phidd += acc[ao + n + i]
        W[i, 14] = inertia[i] * phidd
    for m in range(n - 1, -1, -1):
        rod += W[m, 14]
        tau[n + m] += rod
    if damping_on:
        for m in range(n):
            tau[m] += c1[m] * x[N + m]
            tau[n + m] += c2[m] * x[N + n + m]
    # tangents along the 4n unit directions: r < N -> q_r, r >= N -> q'_(r - N)
    for r in range(2 * N):
        vel = r >= N
        c = r - N if vel else r
        is_s = c < n
        k = c if is_s else c - n
        for j in range(n):
            W[j, 8] = 1.0 if (not vel and not is_s and j > k) else 0.0
            W[j, 9] = 1.0 if (vel and not is_s and j > k) else 0.0
        px = 0.0
        pz = 0.0
        for i in range(n):
            ds = 1.0 if (not vel and is_s and i == k) else 0.0
            dsd = 1.0 if (vel and is_s and i == k) else 0.0
            dA = -ds * W[i, 2] * W[i, 2] - 2.0 * x[i] * W[i, 2] * W[i, 9]
            dB = 2.0 * (dsd * W[i, 2] + x[N + i] * W[i, 9]) + ds * W[i, 3]
            cx = dA - W[i, 5] * W[i, 8]
            cz = dB + W[i, 4] * W[i, 8]
            px += cx * W[i, 0] + cz * W[i, 1]
            pz += cx * W[i, 1] - cz * W[i, 0]
            W[i, 10] = mass[i] * px
            W[i, 11] = mass[i] * pz
        fx = 0.0
        fz = 0.0
        run = 0.0
        out = Tv if vel else Tq
        for j in range(n - 1, -1, -1):
            fx += W[j, 10]
            fz += W[j, 11]
            # d(e_j . Phi_j) and d(e'_j . Phi_j)
            dePhi = W[j, 8] * W[j, 7] + W[j, 0] * fx + W[j, 1] * fz
            depPhi = -W[j, 8] * W[j, 6] + W[j, 1] * fx - W[j, 0] * fz
            out[j, c] = dePhi
            out[n + j, c] = run
            ds = 1.0 if (not vel and is_s and j == k) else 0.0
            run += ds * W[j, 7] + x[j] * depPhi
        if vel:
            if damping_on:
                out[c, c] += c1[k] if is_s else c2[k]
        else:
            out[c, c] += k1[k] if is_s else k2[k]


def rosenbrock_tableau(alpha, gamma, b):
    """(a, c, m, alpha_i, gamma) of the transformed form (Hairer & Wanner IV.7, Eq. 7.25),
    U_i = sum_j gamma_ij k_j:  (1/(h gamma) - J) U_i = f(y + sum_j a_ij U_j) + sum_j c_ij U_j / h,
    y1 = y + sum_i m_i U_i,  from the method's (alpha_ij, gamma_ij, b_i)."""
    alpha, gamma, b = (np.asarray(v, float) for v in (alpha, gamma, b))
    gi = np.linalg.inv(gamma)
    return (np.ascontiguousarray(alpha @ gi), np.ascontiguousarray(np.diag(1.0 / np.diag(gamma)) - gi),
            np.ascontiguousarray(b @ gi), alpha.sum(axis=1), float(gamma[0, 0]))


_G2 = 1.0 + 1.0 / math.sqrt(2.0)
#: ROS2 (Verwer, Spee, Blom & Hundsdorfer 1999): 2 stages, order 2 for any Jacobian (a W-method),
#: L-stable with the exact one; gamma = 1 + 1/sqrt(2). In their form y1 = y + 3/2 K1 + 1/2 K2,
#: (1 - gamma h J) K1 = h f(y), (1 - gamma h J) K2 = h f(y + K1) - 2 K1.
ROS2 = (np.array([[0.0, 0.0], [1.0, 0.0]]), np.array([[_G2, 0.0], [-2.0 * _G2, _G2]]), np.array([0.5, 0.5]))
#: ROS34PW2 (Rang & Angermann 2005): 4 stages, order 3 (also as a W-method), L-stable, stiffly accurate.
ROS34PW2 = (np.array([[0.0, 0.0, 0.0, 0.0], [8.7173304301691801e-01, 0.0, 0.0, 0.0],
                      [8.4457060015369423e-01, -1.1299064236484185e-01, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]]),
            np.array([[4.3586652150845900e-01, 0.0, 0.0, 0.0], [-8.7173304301691801e-01, 4.3586652150845900e-01, 0.0, 0.0],
                      [-9.0338057013044082e-01, 5.4180672388095326e-02, 4.3586652150845900e-01, 0.0],
                      [2.4212380706095346e-01, -1.2232505839045147e+00, 5.4526025533510214e-01, 4.3586652150845900e-01]]),
            np.array([2.4212380706095346e-01, -1.2232505839045147e+00, 1.5452602553351020e+00, 4.3586652150845900e-01]))


@njit(cache=True)
def _ros_work(N, s):
    """Scratch arrays of _rosenbrock_advance_wk for N = 2n coordinates and s stages (whole arrays:
    a view handed to a compiled callee costs an atomic reference count, an np.empty less)."""
    return (np.empty((N, N)), np.empty((N, N)), np.empty((N, N)), np.empty((N, N)), np.empty((N, N)),
            np.empty((N, N)), np.empty(N, np.int64), np.empty(N), np.empty(N), np.empty(N), np.empty(N), np.empty(N),
            np.empty(N), np.empty(N), np.empty(N), np.empty(N), np.empty(N), np.empty((s, 2 * N)), np.empty(2 * N),
            np.empty(2 * N), np.empty(2 * N), np.empty((N // 2, 16)), np.empty(4))


@njit(cache=True)
def _rosenbrock_step(h, xc, fe, mass, inertia, k1, s0, k2, c1, c2, g, damping_on, ra, rc, rm, gamma,
                     M, Ms, L, Tq, Tv, E, piv, hb, rhs, rhs0, tau, rq, mrv, rv, b, sol, U, f0, f, ys, W):
    """One linearly implicit step of length h from xc (in place), force fe held. False on failure.

    With J = [[0, 1], [-I^-1 Tq, -I^-1 Tv]] (Tq, Tv: _id_partials_into at q'' = f) the stage
    system (1 - h gamma J) U = r reduces to
    (I + h gamma Tv + (h gamma)^2 Tq) U_v = I r_v - h gamma Tq r_q,  U_q = r_q + h gamma U_v:
    one 2n x 2n LU per step.
    """
    N2 = xc.shape[0]
    N = N2 // 2
    s = rm.shape[0]
    hg = h * gamma
    if not _deriv_into(xc, fe, mass, inertia, k1, s0, k2, c1, c2, g, damping_on, f0, M, hb, W, L, rhs0):
        return False
    _id_partials_into(xc, f0, N, mass, inertia, k1, s0, k2, c1, c2, g, damping_on, tau, Tq, Tv, W)
    for i in range(N):
        for j in range(N):
            E[i, j] = M[i, j] + hg * Tv[i, j] + hg * hg * Tq[i, j]
    if not _lu_factor_into(E, piv):
        return False
    for st in range(s):
        if st == 0:
            for i in range(N):
                rq[i] = hg * f0[i]
                mrv[i] = hg * rhs0[i]            # rhs0 = fe - h = I f_v
        else:
            for i in range(N2):
                v = xc[i]
                for j in range(st):
                    v += ra[st, j] * U[j, i]
                ys[i] = v
            if not _deriv_into(ys, fe, mass, inertia, k1, s0, k2, c1, c2, g, damping_on, f, Ms, hb, W, L, rhs):
                return False
            for i in range(N2):
                v = f[i]
                for j in range(st):
                    v += rc[st, j] / h * U[j, i]
                if i < N:
                    rq[i] = hg * v
                else:
                    rv[i - N] = hg * v
            for i in range(N):
                v = 0.0
                for j in range(N):
                    v += M[i, j] * rv[j]
                mrv[i] = v
        for i in range(N):
            v = mrv[i]
            for j in range(N):
                v -= hg * Tq[i, j] * rq[j]
            b[i] = v
        _lu_solve_into(E, piv, b, sol)
        for i in range(N):
            U[st, N + i] = sol[i]
            U[st, i] = rq[i] + hg * sol[i]
    fin = True
    for i in range(N2):
        v = xc[i]
        for st in range(s):
            v += rm[st] * U[st, i]
        xc[i] = v
        fin &= math.isfinite(v)
    return fin


@njit(cache=True)
def _rosenbrock_advance_wk(t, x, u, dt, hmax, dist, t_on, t_off, mass, inertia, k1, s0, k2, c1, c2, g, damping_on,
                           ra, rc, rm, ralpha, gamma, wk):
    M, Ms, L, Tq, Tv, E, piv, hb, rhs, rhs0, tau, rq, mrv, rv, b, fe, sol, U, f0, f, ys, W, bounds = wk
    xc = x.copy()
    steps = 0
    npieces = _pieces(t, dt, t_on, t_off, bounds)
    for p in range(npieces):
        ta, tb = bounds[p], bounds[p + 1]
        _force(u, dist, t_on, t_off, ta, tb, fe)
        nsub = max(1, math.ceil((tb - ta) / hmax - 1e-9))
        h = (tb - ta) / nsub
        for k in range(nsub):
            steps += 1
            if not _rosenbrock_step(h, xc, fe, mass, inertia, k1, s0, k2, c1, c2, g, damping_on, ra, rc, rm, gamma,
                                    M, Ms, L, Tq, Tv, E, piv, hb, rhs, rhs0, tau, rq, mrv, rv, b, sol, U, f0, f, ys,
                                    W):
                return xc, False, steps
    return xc, True, steps


@njit(cache=True)
def rosenbrock_advance(t, x, u, dt, hmax, dist, t_on, t_off, mass, inertia, k1, s0, k2, c1, c2, g, damping_on,
                       ra, rc, rm, ralpha, gamma):
    """Advance x over dt with u held by linearly implicit (Rosenbrock) steps with the exact
    Jacobian, tableau (ra, rc, rm, ralpha, gamma) from rosenbrock_tableau. The period is cut at
    the disturbance switches inside it, each piece into ceil(length / hmax) equal steps.
    Returns (x, ok, steps)."""
    return _rosenbrock_advance_wk(t, x, u, dt, hmax, dist, t_on, t_off, mass, inertia, k1, s0, k2, c1, c2, g,
                                  damping_on, ra, rc, rm, ralpha, gamma, _ros_work(x.shape[0] // 2, rm.shape[0]))


@njit(cache=True)
def rosenbrock_advance_into(t, x, u, dt, hmax, dist, t_on, t_off, mass, inertia, k1, s0, k2, c1, c2, g,
                            damping_on, ra, rc, rm, ralpha, gamma, pos, vel, eff):
    """:func:`rosenbrock_advance`, then the new state's joint_states arrays written into pos
    (q), vel (q') and eff (u: every input acts on its joint), each of length 2n. Returns (x, ok);
    nothing is written where not ok."""
    xn, ok, steps = rosenbrock_advance(t, x, u, dt, hmax, dist, t_on, t_off, mass, inertia, k1, s0, k2, c1, c2,
                                       g, damping_on, ra, rc, rm, ralpha, gamma)
    if ok:
        N = pos.shape[0]
        for i in range(N):
            pos[i] = xn[i]
            vel[i] = xn[N + i]
            eff[i] = u[i]
    return xn, ok


RK4_HALF_DISK = 2.6155   # RK4 is stable on {|z| <= 2.6155, Re z <= 0} (2.7853 on the real axis)
RK4_SAFETY = 0.9


@njit(cache=True)
def _sandwich_fro(L, T, X):
    """Frobenius norm of L^-1 T L^-T (L lower triangular), X: work."""
    N = L.shape[0]
    for c in range(N):              # X = L^-1 T
        for i in range(N):
            v = T[i, c]
            for k in range(i):
                v -= L[i, k] * X[k, c]
            X[i, c] = v / L[i, i]
    acc = 0.0
    for r in range(N):              # row r of X L^-T = (L^-1 X[r])^T
        for i in range(N):
            v = X[r, i]
            for k in range(i):
                v -= L[i, k] * T[r, k]   # T reused as output row storage
            T[r, i] = v / L[i, i]
            acc += T[r, i] * T[r, i]
    return math.sqrt(acc)


@njit(cache=True)
def spectral_radius_bound(M, L, Tq, Tv, X):
    """Upper bound on |lambda| of J = [[0, 1], [-I^-1 Tq, -I^-1 Tv]] (I = M = L L^T).

    An eigenvalue mu solves (mu^2 I + mu Tv + Tq) x = 0; with y = L^T x / |L^T x|,
    mu^2 + mu y.(L^-1 Tv L^-T) y + y.(L^-1 Tq L^-T) y = 0, so |mu| <= (a + sqrt(a^2 + 4b)) / 2
    with a, b the Frobenius norms of L^-1 Tv L^-T and L^-1 Tq L^-T. Tq and Tv are overwritten.
    """
    a = _sandwich_fro(L, Tv, X)
    b = _sandwich_fro(L, Tq, X)
    return 0.5 * (a + math.sqrt(a * a + 4.0 * b))


@njit(cache=True)
def _rk4_work(N):
    return (np.empty((N, N)), np.empty((N, N)), np.empty((N, N)), np.empty((N, N)), np.empty((N, N)), np.empty(N),
            np.empty(N), np.empty(N), np.empty(N), np.empty(4 * 2 * N), np.empty(2 * N), np.empty((N // 2, 16)),
            np.empty(4))


@njit(cache=True)
def _rk4_bounded_advance_wk(t, x, u, dt, hmax, dist, t_on, t_off, mass, inertia, k1, s0, k2, c1, c2, g, damping_on,
                            safety, wk):
    M, L, Tq, Tv, X, hb, rhs, tau, fe, K, xt, W, bounds = wk
    N2 = x.shape[0]
    N = N2 // 2
    xc = x.copy()
    steps = 0
    npieces = _pieces(t, dt, t_on, t_off, bounds)
    for p in range(npieces):
        tk, t_end = bounds[p], bounds[p + 1]
        _force(u, dist, t_on, t_off, tk, t_end, fe)
        span = t_end - tk
        while True:
            rem = t_end - tk
            if rem <= 1e-12 * span:
                break
            if not _deriv_into(xc, fe, mass, inertia, k1, s0, k2, c1, c2, g, damping_on, K, M, hb, W, L, rhs):
                return xc, False, steps
            _id_partials_into(xc, K, N, mass, inertia, k1, s0, k2, c1, c2, g, damping_on, tau, Tq, Tv, W)
            rho = spectral_radius_bound(M, L, Tq, Tv, X)
            hs = min(hmax, safety * RK4_HALF_DISK / rho) if rho > 0.0 else hmax
            h = rem / math.ceil(rem / hs - 1e-9)
            ok = True
            for st in range(1, 4):
                a = 0.5 * h if st < 3 else h
                for i in range(N2):
                    xt[i] = xc[i] + a * K[(st - 1) * N2 + i]
                ok &= _deriv_into(xt, fe, mass, inertia, k1, s0, k2, c1, c2, g, damping_on, K, M, hb, W, L, rhs,
                                  0, st * N2)
            fin = True
            for i in range(N2):
                xc[i] = xc[i] + (h / 6.0) * (K[i] + 2.0 * K[N2 + i] + 2.0 * K[2 * N2 + i] + K[3 * N2 + i])
                fin &= math.isfinite(xc[i])
            steps += 1
            if not (ok and fin):
                return xc, False, steps
            tk += h
    return xc, True, steps


@njit(cache=True)
def rk4_bounded_advance(t, x, u, dt, hmax, dist, t_on, t_off, mass, inertia, k1, s0, k2, c1, c2, g, damping_on,
                        safety):
    """Advance x over dt with u held by classical RK4, each sub-step h chosen so that
    h rho <= safety * RK4_HALF_DISK, rho the bound on the Jacobian's spectral radius at the
    sub-step's start (spectral_radius_bound), and h <= hmax; the sub-steps left in a piece
    (the period cut at the disturbance switches) are equal. Returns (x, ok, sub-steps)."""
    return _rk4_bounded_advance_wk(t, x, u, dt, hmax, dist, t_on, t_off, mass, inertia, k1, s0, k2, c1, c2, g,
                                   damping_on, safety, _rk4_work(x.shape[0] // 2))


ROS34PW2_T = rosenbrock_tableau(*ROS34PW2)
INTEGRATORS = ('rosenbrock', 'rk4')


@njit(cache=True)
def energy(q, qd, mass, inertia, k1, s0, k2, g):
    """Kinetic + potential (gravity + springs) energy [J]."""
    n = mass.shape[0]
    N = 2 * n
    M = np.empty((N, N))
    h = np.empty(N)
    W = np.empty((n, 8))
    _mass_bias_into(q, qd, mass, inertia, k1, s0, k2, k1, k2, g, False, M, h, W)
    T = 0.0
    for i in range(N):
        acc = 0.0
        for j in range(N):
            acc += M[i, j] * qd[j]
        T += qd[i] * acc
    V = 0.0
    z = 0.0
    a = 0.0
    for i in range(n):          # mass i at the tip of module i (Eq. 29's z)
        z += q[i] * math.cos(a)
        a += q[n + i]
        V += mass[i] * g * z + 0.5 * k1[i] * (q[i] - s0[i]) ** 2 + 0.5 * k2[i] * q[n + i] ** 2
    return 0.5 * T + V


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


@njit(cache=True)
def circle_sample(t, qbase, c3, c4, w, r, cx, cz, q, qd, qdd, ee):
    """Case 3 at time t into q, q', q'' and the end-effector reference ee = (x, 0, z):
    s_3, s_4 = const + cos_c cos(wt) + sin_c sin(wt), every other joint fixed at qbase."""
    c, s = math.cos(w * t), math.sin(w * t)
    for i in range(8):
        q[i] = qbase[i]
        qd[i] = 0.0
        qdd[i] = 0.0
    q[2] = c3[0] + c3[1] * c + c3[2] * s
    q[3] = c4[0] + c4[1] * c + c4[2] * s
    qd[2] = w * (c3[2] * c - c3[1] * s)
    qd[3] = w * (c4[2] * c - c4[1] * s)
    qdd[2] = -w * w * (q[2] - c3[0])
    qdd[3] = -w * w * (q[3] - c4[0])
    ee[0] = cx + r * c
    ee[1] = 0.0
    ee[2] = cz + r * s
