"""Compiled path tracker of the Newton-HCM (numba ``@njit(cache=True)``).

:func:`track_rows` is :func:`admt_ros.synthesis.hcm._track_numpy` one path at a time: the same
fixed-step Euler predictor along the tangent, the same Newton corrector from the same Jacobian,
the same extra corrector iterations where the predicted residual exceeds ``tight``, and the same
tests for a lost or diverged path. The paths of a homotopy are independent, so tracking them one
after the other gives what the batched numpy tracker gives; only the linear solves differ
(:mod:`admt_ros.models.small_lu`'s elimination with partial pivoting here, LAPACK's ``gesv``
there), by rounding.
test_synthesis_hcm checks the two against each other.

Why: the numpy tracker spends its time in numpy's per-call overhead on (12, 5, 5) arrays, about
0.8 ms per step of 10 000 steps (dt = 1e-4, the paper's) for one 5-point solve; compiled, one
path costs a few microseconds per step.

Status codes of the result: 0 tracked to t = 1, 1 lost (|H| above ``path_tol``: a fold or a
singular Jacobian), 2 diverged (|x| above ``big``, or not finite).
"""
from __future__ import annotations

import cmath
import math

import numpy as np

from ..core.jit import njit
from ..models.small_lu import lu_factor_into, lu_solve_into

TRACKED, LOST, DIVERGED = 0, 1, 2


@njit(cache=True)
def _evaluate(x, t, g, psi, phi, sign, var, kind, const, shift, Hv, Hx, Ht):
    """H(x, t) = t F + (1 - t) g G, H_x and H_t = F - g G (hcm.continuation's ``H``, one row)."""
    n = psi.shape[0]
    k1, k2, k3, p0 = x[0], x[1], x[2], x[3]
    for i in range(n):
        a = psi[i] + p0
        b = phi[i] + (x[4] if n == 5 else 0.0)
        ca, sa, cb, sb = cmath.cos(a), cmath.sin(a), cmath.cos(b), cmath.sin(b)
        c = ca * cb + sa * sb
        s = sa * cb - ca * sb
        F = k1 + k2 * cb - k3 * ca - c
        v = x[var[i]]
        if kind[i] == 0:
            G0 = v
            dG = 1.0 + 0.0j
        elif kind[i] == 1:
            G0 = cmath.cos(v)
            dG = -cmath.sin(v)
        else:
            G0 = cmath.sin(v)
            dG = cmath.cos(v)
        G = sign[i] * G0 + const[i] - shift[i]
        w = (1 - t) * g
        Hv[i] = t * F + w * G
        Ht[i] = F - g * G
        Hx[i, 0] = t * 1.0
        Hx[i, 1] = t * cb
        Hx[i, 2] = t * -ca
        Hx[i, 3] = t * (k3 * sa + s)
        if n == 5:
            Hx[i, 4] = t * (-k2 * sb - s)
        Hx[i, var[i]] += w * (sign[i] * dG)


@njit(cache=True)
def _solve_into(A, B, X, LU, piv):
    """X = A^{-1} B for a small square A and B of one or more columns (small_lu's elimination
    with partial pivoting, on the work array LU); a singular or non-finite A gives NaN, as
    hcm._solve does for a singular one."""
    LU[:, :] = A
    if not lu_factor_into(LU, piv):
        X[:, :] = np.nan
        return
    for j in range(B.shape[1]):
        lu_solve_into(LU, piv, B[:, j], X[:, j])


@njit(cache=True)
def _inf_norm(r):
    out = 0.0
    for v in r:
        a = abs(v)
        if not math.isfinite(a):
            return math.inf
        if a > out:
            out = a
    return out


@njit(cache=True)
def _bounded(x, big):
    for v in x:
        if not (abs(v) < big):
            return False
    return True


@njit(cache=True)
def track_rows(X, gam, shifts, t0, dt, psi, phi, sign, var, kind, const, path_tol, tight, max_corrector, big):
    """Track every row of X (solved at t0) from t0 to 1 with the fixed step dt.

    X (M, n) and gam (M,) are complex128 (a real homotopy's too, with zero imaginary parts: one
    compiled version instead of two, 5-6 s less to compile), shifts (M, n) float64.
    Returns (x_end (M, n), status (M,), t_good (M,), x_good (M, n), residual (M,)): x_end for a
    tracked row; for a lost or diverged one, the last good t and x and the residual where it
    failed."""
    M, n = X.shape
    x_end = X.copy()
    x_good = X.copy()
    status = np.zeros(M, np.int64)
    t_good = np.full(M, t0)
    residual = np.zeros(M)
    nsteps = int(math.ceil((1.0 - t0) / dt - 1e-9))
    if nsteps <= 0:
        return x_end, status, t_good, x_good, residual
    Hv = np.empty(n, X.dtype)
    Ht = np.empty(n, X.dtype)
    Hx = np.empty((n, n), X.dtype)
    B = np.empty((n, 2), X.dtype)
    D = np.empty((n, 2), X.dtype)
    B1 = np.empty((n, 1), X.dtype)
    D1 = np.empty((n, 1), X.dtype)
    LU = np.empty((n, n), X.dtype)
    piv = np.empty(n, np.int64)
    for r in range(M):
        g = gam[r]
        sh = shifts[r]
        x = X[r].copy()
        xg = x.copy()
        tg = t0
        _evaluate(x, t0, g, psi, phi, sign, var, kind, const, sh, Hv, Hx, Ht)
        B[:, 0] = Hv
        B[:, 1] = Ht
        _solve_into(Hx, B, D, LU, piv)
        x = x - D[:, 0]
        xp = x - dt * D[:, 1]
        for j in range(1, nsteps + 1):
            t1 = min(t0 + j * dt, 1.0)
            _evaluate(xp, t1, g, psi, phi, sign, var, kind, const, sh, Hv, Hx, Ht)
            res = _inf_norm(Hv)
            it = 0
            need = not (res <= tight)
            while need and it < max_corrector:      # extra Newton iterations, only where needed
                B1[:, 0] = Hv
                _solve_into(Hx, B1, D1, LU, piv)
                xp = xp - D1[:, 0]
                _evaluate(xp, t1, g, psi, phi, sign, var, kind, const, sh, Hv, Hx, Ht)
                res = _inf_norm(Hv)
                need = not (res <= tight * 1e-3)
                it += 1
            small = _bounded(xp, big)
            if not (res <= path_tol and small):
                status[r] = DIVERGED if not small else LOST
                t_good[r] = tg
                x_good[r] = xg
                residual[r] = res
                break
            xg = xp.copy()
            tg = t1
            if j == nsteps:
                x = xp
                break
            B[:, 0] = Hv
            B[:, 1] = Ht
            _solve_into(Hx, B, D, LU, piv)
            x = xp - D[:, 0]                        # Newton correction at t1
            nxt = min(t0 + (j + 1) * dt, 1.0) - t1
            xp = x - nxt * D[:, 1]                  # Euler predictor to t1 + dt
        if status[r] == TRACKED:
            x_end[r] = x
    return x_end, status, t_good, x_good, residual
