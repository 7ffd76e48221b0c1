"""Dense LU with partial pivoting for the models' small systems (numba kernels).

numba's ``np.linalg.solve`` copies both operands into Fortran order and calls LAPACK's
``dgesv`` through a C wrapper: 1.5-2.5 µs for a 9 x 9 system, most of it the call, where the
arithmetic is about 0.3 µs. The 3PRR's step solved 17 small systems that way (docs/graph.md,
"The 3PRR's solves"); the continuum's Rosenbrock step factors its 8 x 8 once a step and solves
it once a stage. These loops are the
textbook right-looking elimination (Golub & Van Loan, Algorithm 3.4.1): the results agree with
LAPACK's to rounding (~1e-16 relative for the well-conditioned matrices the plants keep to; the
3PRR stops at cond > ``singular_cond``), not bit for bit.
"""
from __future__ import annotations

import math

import numpy as np

from ..core.jit import njit


@njit(cache=True)
def lu_factor_into(A, piv):
    """In-place LU with partial pivoting (small dense A). False if A is singular or not finite."""
    N = A.shape[0]
    for k in range(N):
        p = k
        big = abs(A[k, k])
        for i in range(k + 1, N):
            if abs(A[i, k]) > big:
                big = abs(A[i, k])
                p = i
        if not (big > 0.0 and big < math.inf):
            return False
        piv[k] = p
        if p != k:
            for j in range(N):
                tmp = A[k, j]
                A[k, j] = A[p, j]
                A[p, j] = tmp
        inv = 1.0 / A[k, k]
        for i in range(k + 1, N):
            A[i, k] *= inv
            lik = A[i, k]
            for j in range(k + 1, N):
                A[i, j] -= lik * A[k, j]
    return True


@njit(cache=True)
def lu_solve_into(A, piv, b, x):
    """x = A^-1 b from lu_factor_into's A and piv (b and x may be the same array)."""
    N = A.shape[0]
    for i in range(N):
        x[i] = b[i]
    for k in range(N):
        p = piv[k]
        if p != k:
            tmp = x[k]
            x[k] = x[p]
            x[p] = tmp
    for i in range(N):
        s = x[i]
        for j in range(i):
            s -= A[i, j] * x[j]
        x[i] = s
    for i in range(N - 1, -1, -1):
        s = x[i]
        for j in range(i + 1, N):
            s -= A[i, j] * x[j]
        x[i] = s / A[i, i]


@njit(cache=True)
def lu(A):
    """(LU, piv) of a copy of A; raises LinAlgError, as numba's ``np.linalg.solve`` does, where A
    is singular or not finite (the 3PRR's step turns that into its ModelError)."""
    N = A.shape[0]
    F = np.empty((N, N))
    for i in range(N):
        for j in range(N):
            F[i, j] = A[i, j]
    piv = np.empty(N, np.int64)
    if not lu_factor_into(F, piv):
        raise np.linalg.LinAlgError('Matrix is singular or not finite.')
    return F, piv


@njit(cache=True)
def lu_solve(F, piv, b):
    """A^-1 b (b of shape (n,)) from :func:`lu`."""
    x = np.empty(b.shape[0])
    lu_solve_into(F, piv, b, x)
    return x


@njit(cache=True)
def lu_solve_columns(F, piv, B):
    """A^-1 B (B of shape (n, m)) from :func:`lu`."""
    N, M = B.shape
    X = np.empty((N, M))
    b = np.empty(N)
    x = np.empty(N)
    for j in range(M):
        for i in range(N):
            b[i] = B[i, j]
        lu_solve_into(F, piv, b, x)
        for i in range(N):
            X[i, j] = x[i]
    return X


@njit(cache=True)
def solve(A, b):
    """np.linalg.solve(A, b) for a small square A and b of shape (n,)."""
    F, piv = lu(A)
    return lu_solve(F, piv, b)
