"""The compiled control laws (numba): SMBSC (control/smbsc.py), FL (control/fl.py) and the
smallest eigenvalue SMBSC's ||g|| needs. The law classes import this module on their first
construction, so naming a law (the CLI's gain check, ``registry.controller_class``) loads no
numba; the batch closed loop (models/continuum_loop.py) calls the same functions."""
from __future__ import annotations

import math

import numpy as np

from ..core.jit import njit


@njit(cache=True)
def min_eigenvalue(M, A, d, e):
    """Smallest eigenvalue of the symmetric matrix M (A (N, N), d, e (N,): work).

    Householder tridiagonalisation, then Laguerre's method on the characteristic polynomial
    (three-term recurrences for p, p', p'') from Gershgorin's lower bound: monotone and cubically
    convergent for a polynomial with real roots. Within 10 eps ||M|| of LAPACK's eigvalsh on
    random, clustered and indefinite matrices, at a third of its cost for 8 x 8
    (test/test_continuum_loop.py::test_min_eigenvalue_matches_lapack)."""
    N = M.shape[0]
    for i in range(N):
        for j in range(N):
            A[i, j] = M[i, j]
    for k in range(N - 2):
        sc = 0.0
        for i in range(k + 1, N):
            sc += A[i, k] * A[i, k]
        nx = math.sqrt(sc)
        if nx == 0.0:
            e[k] = 0.0
            continue
        alpha = -nx if A[k + 1, k] > 0.0 else nx
        for i in range(k + 1, N):
            d[i] = A[i, k]
        d[k + 1] -= alpha
        vn = 0.0
        for i in range(k + 1, N):
            vn += d[i] * d[i]
        e[k] = alpha
        beta = 2.0 / vn
        K = 0.0
        for i in range(k + 1, N):
            s = 0.0
            for j in range(k + 1, N):
                s += A[i, j] * d[j]
            A[i, k] = beta * s
            K += A[i, k] * d[i]
        K *= 0.5 * beta
        for i in range(k + 1, N):
            A[i, k] -= K * d[i]
        for i in range(k + 1, N):
            for j in range(k + 1, N):
                A[i, j] -= d[i] * A[j, k] + A[i, k] * d[j]
    for i in range(N):
        d[i] = A[i, i]
    if N >= 2:
        e[N - 2] = A[N - 1, N - 2]
    e[N - 1] = 0.0
    lam = math.inf
    for i in range(N):
        r = abs(e[i - 1]) if i > 0 else 0.0
        lam = min(lam, d[i] - r - abs(e[i]))
    if N == 1:
        return d[0]
    for it in range(100):
        p0, p1 = 1.0, d[0] - lam
        dp0, dp1 = 0.0, -1.0
        ddp0, ddp1 = 0.0, 0.0
        for k in range(1, N):
            a = d[k] - lam
            b = e[k - 1] * e[k - 1]
            p2 = a * p1 - b * p0
            dp2 = -p1 + a * dp1 - b * dp0
            ddp2 = -2.0 * dp1 + a * ddp1 - b * ddp0
            p0, p1, dp0, dp1, ddp0, ddp1 = p1, p2, dp1, dp2, ddp1, ddp2
            sc = abs(p1)
            if sc > 1e100 or (0.0 < sc < 1e-100):
                p0 /= sc
                p1 /= sc
                dp0 /= sc
                dp1 /= sc
                ddp0 /= sc
                ddp1 /= sc
        if p1 == 0.0:
            return lam
        G = dp1 / p1
        H = G * G - ddp1 / p1
        disc = (N - 1) * (N * H - G * G)
        den = G - math.sqrt(max(disc, 0.0)) if G < 0.0 else G + math.sqrt(max(disc, 0.0))
        step = N / den
        new = lam - step
        if not (new > lam) or abs(step) <= 4e-16 * abs(new):
            return max(lam, new)
        lam = new
    return lam


@njit(cache=True)
def smbsc_law(M, h, q, qd, qr, qdr, qddr, t, k1, k2, dbar, gexp, mode):
    """Eq. 14 (mode 1: sign, 2: unit vector) or Eq. 14 with Eq. 20 (mode 0), compiled (the
    batch closed loop calls the same function)."""
    n = q.shape[0]
    s2 = np.empty(n)
    nrm2 = 0.0
    for i in range(n):
        s2[i] = qd[i] + k1 * (q[i] - qr[i]) - qdr[i]
        nrm2 += s2[i] * s2[i]
    nrm = math.sqrt(nrm2)
    gnorm = 1.0 / min_eigenvalue(M, np.empty((n, n)), np.empty(n), np.empty(n))
    gamma = 1.0 / (1.0 + t ** gexp)
    v = np.empty(n)
    for i in range(n):
        w = 0.0
        if dbar > 0.0:
            if mode == 0:
                w = dbar * dbar * s2[i] / (dbar * nrm + gamma)
            elif mode == 1:
                w = dbar * (1.0 if s2[i] > 0.0 else (-1.0 if s2[i] < 0.0 else 0.0))
            elif nrm > 0.0:
                w = dbar * s2[i] / nrm
        v[i] = k1 * (qd[i] - qdr[i]) - qddr[i] + k2 * s2[i] + (q[i] - qr[i]) + gnorm * w
    u = np.empty(n)
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += M[i, j] * v[j]
        u[i] = h[i] - acc
    return u


@njit(cache=True)
def fl_law(M, h, q, qd, qr, qdr, qddr, kp, kd):
    """Eq. 25: u = M v + h, v = q_d'' + K_d (q_d' - q') + K_p (q_d - q) (compiled; the batch
    closed loop calls the same function)."""
    n = q.shape[0]
    v = np.empty(n)
    for i in range(n):
        v[i] = qddr[i] + kd[i] * (qdr[i] - qd[i]) + kp[i] * (qr[i] - q[i])
    u = np.empty(n)
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += M[i, j] * v[j]
        u[i] = acc + h[i]
    return u
