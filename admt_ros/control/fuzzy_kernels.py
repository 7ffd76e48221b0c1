"""The compiled Mamdani engine: one numba kernel per call (fuzzification, rule firing,
aggregation, centroid), scalar loops per joint. The same arithmetic as the numpy
``MamdaniEngine`` (admt_ros/control/fuzzy.py), which is the reference it is tested against.

Tables (built by ``CompiledMamdani``):

* ``tab`` (K + 1, N): rows 0..K-1 the sampled output sets mu_k(y), row K the universe y;
* ``ints`` (K + R,): the index of each set's peak, then the output set (0..K-1) of each of
  the R = I * I rules, rule r = (e-set r // I, de-set r % I);
* ``par`` (1 + I,): 1 / (2 sigma_in^2), then the I input set centres.

Per joint: x1, x2 clipped to [-1, 1]; memberships exp(-k (x - c)^2); cut_k = max over the rules
of set k of min(mu_e, mu_de); the universe refined where a clipped set crosses its cut (first
point >= cut on the rising half, last point >= cut on the falling half: scikit-fuzzy's
``_interp_universe_fast``); the aggregate max_k min(cut_k, mu_k) at every point and crossing;
the centroid of its piecewise-linear interpolant (area and first moment of each linear piece).
A NaN input gives NaN, an infinite one is clipped (as in the numpy engine).
"""
from __future__ import annotations

import math

import numpy as np

from ..core.jit import njit

EPS = float(np.finfo(float).eps)


@njit(cache=True, inline='always')
def _piece(xa, xb, ya, yb):
    dx = xb - xa
    return 0.5 * dx * (ya + yb), dx * xa * 0.5 * (ya + yb) + dx * dx * (2.0 * yb + ya) / 6.0


@njit(cache=True)
def _agg_at(tab, cut, i, frac):
    """max_k min(cut_k, mu_k) at the point frac of segment (i, i + 1)."""
    K = cut.shape[0]
    a = 0.0
    for k in range(K):
        m0 = tab[k, i]
        v = m0 + (tab[k, i + 1] - m0) * frac
        if v > cut[k]:
            v = cut[k]
        if v > a:
            a = v
    return a


@njit(cache=True)
def mamdani_one(a, b, tab, ints, par, cut, me, md, agg, cs, cf):
    """Normalised output for one joint (inputs a, b); cut, me, md, agg, cs, cf: work arrays."""
    if math.isnan(a) or math.isnan(b):
        return math.nan
    K = tab.shape[0] - 1
    N = tab.shape[1]
    I = par.shape[0] - 1
    kin = par[0]
    a = min(max(a, -1.0), 1.0)
    b = min(max(b, -1.0), 1.0)
    for i in range(I):
        me[i] = math.exp(-kin * (a - par[1 + i]) ** 2)
        md[i] = math.exp(-kin * (b - par[1 + i]) ** 2)
    for k in range(K):
        cut[k] = 0.0
    for i in range(I):
        for j in range(I):
            w = min(me[i], md[j])
            k = ints[K + i * I + j]
            if w > cut[k]:
                cut[k] = w
    # crossings (segment, fraction) of each clipped set with its cut
    nc = 0
    for k in range(K):
        c = cut[k]
        p = ints[k]
        lo, hi = 0, p + 1                      # rising half 0..p: first index with mu >= c
        while lo < hi:
            m = (lo + hi) >> 1
            if tab[k, m] < c:
                lo = m + 1
            else:
                hi = m
        if 1 <= lo <= p:
            s = lo - 1
            cs[nc] = s
            cf[nc] = (c - tab[k, s]) / (tab[k, s + 1] - tab[k, s])
            nc += 1
        lo, hi = p, N                          # falling half p..N-1: first index with mu < c
        while lo < hi:
            m = (lo + hi) >> 1
            if tab[k, m] >= c:
                lo = m + 1
            else:
                hi = m
        if p < lo <= N - 1:
            s = lo - 1
            cs[nc] = s
            cf[nc] = (c - tab[k, s]) / (tab[k, s + 1] - tab[k, s])
            nc += 1
    for u in range(1, nc):                     # insertion sort by (segment, fraction)
        s, f = cs[u], cf[u]
        v = u - 1
        while v >= 0 and (cs[v] > s or (cs[v] == s and cf[v] > f)):
            cs[v + 1] = cs[v]
            cf[v + 1] = cf[v]
            v -= 1
        cs[v + 1] = s
        cf[v + 1] = f
    # the aggregate on the universe points
    for i in range(N):
        x = 0.0
        for k in range(K):
            v = tab[k, i]
            if v > cut[k]:
                v = cut[k]
            if v > x:
                x = v
        agg[i] = x
    # area and first moment of the piecewise-linear aggregate
    yy = K
    A = 0.0
    Mo = 0.0
    u = 0
    for i in range(N - 1):
        x0 = tab[yy, i]
        x1 = tab[yy, i + 1]
        if u < nc and cs[u] == i:
            px, py = x0, agg[i]
            while u < nc and cs[u] == i:
                f = cf[u]
                xc = x0 + f * (x1 - x0)
                ac = _agg_at(tab, cut, i, f)
                da, dm = _piece(px, xc, py, ac)
                A += da
                Mo += dm
                px, py = xc, ac
                u += 1
            da, dm = _piece(px, x1, py, agg[i + 1])
        else:
            da, dm = _piece(x0, x1, agg[i], agg[i + 1])
        A += da
        Mo += dm
    return Mo / max(A, EPS)


@njit(cache=True)
def mamdani(x1, x2, tab, ints, par):
    """Normalised outputs for normalised inputs x1, x2 (n,)."""
    n = x1.shape[0]
    K = tab.shape[0] - 1
    out = np.empty(n)
    cut = np.empty(K)
    me = np.empty(par.shape[0] - 1)
    md = np.empty(par.shape[0] - 1)
    agg = np.empty(tab.shape[1])
    cs = np.empty(2 * K, np.int64)
    cf = np.empty(2 * K)
    for j in range(n):
        out[j] = mamdani_one(x1[j], x2[j], tab, ints, par, cut, me, md, agg, cs, cf)
    return out


@njit(cache=True)
def fuzzy_law(q, qd, qr, qdr, gains, tab, ints, par):
    """u_j = u0_j + ku_j * mamdani(ke_j (q - q_r)_j, kde_j (q' - q_r')_j); gains (4, n) = ke, kde, ku, u0."""
    n = q.shape[0]
    x1 = np.empty(n)
    x2 = np.empty(n)
    for j in range(n):
        x1[j] = gains[0, j] * (q[j] - qr[j])
        x2[j] = gains[1, j] * (qd[j] - qdr[j])
    y = mamdani(x1, x2, tab, ints, par)
    for j in range(n):
        y[j] = gains[3, j] + gains[2, j] * y[j]
    return y
