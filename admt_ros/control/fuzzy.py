"""Mamdani fuzzy tracking controller (prr3 paper, Section 4, Table 2).

Per actuated joint j, with e = q - q_d and e' = q' - q_d' (the sign Table 2 implies:
"e is +2 and de is +2 then u is -4" pushes back)::

    x1 = clip(ke_j e, -1, 1),  x2 = clip(kde_j e', -1, 1)
    five Gaussian input sets [-2 .. +2] centred at -1, -0.5, 0, 0.5, 1 (sigma_in)
    25 rules of Table 2: u-label = -(e-label + de-label), strength = min(mu_e, mu_de)
    nine Gaussian output sets [-4 .. +4] centred at -1, -0.75, .., 1 (sigma_out) on the
    sampled output universe y (``resolution`` points over [-1, 1])
    aggregation max over rules, implication min (clipping), centroid defuzzification
    u_j = ku_j * centroid

Two engines compute the same thing: ``MamdaniEngine`` is numpy, vectorised over joints and
the output universe (the reference); ``CompiledMamdani`` is one numba kernel (fuzzification,
rule firing, aggregation and centroid per joint, in scalar loops), the default of
``MamdaniFuzzy`` (``engine: compiled``). The two agree to 1e-12 over the whole input domain
(test/test_fuzzy_engine.py). The numpy engine reproduces scikit-fuzzy's ``ControlSystemSimulation`` on the same sets:
output sets are the piecewise-linear interpolants of the sampled Gaussians, clipped
exactly (the universe is refined at every cut crossing, as skfuzzy does), and the
centroid is the exact centroid of the piecewise-linear aggregate (skfuzzy's
``centroid``). Input memberships are the exact Gaussians (skfuzzy interpolates them on
its input universe; the two agree on its grid points).

Defaults (the paper gives no numbers, Fig. 4 is missing): sets crossing at 0.5
(sigma_in = 0.25 / sqrt(2 ln 2), sigma_out = 0.125 / sqrt(2 ln 2)); gains for the 3PRR
with the 20 N load in config/fuzzy.yaml (docs/fuzzy.md).
"""
from __future__ import annotations

import math

import numpy as np

from ..core.interfaces import ControlLaw
from ..core.params import Param, ParameterError

SIG_IN = 0.25 / math.sqrt(2.0 * math.log(2.0))
SIG_OUT = 0.125 / math.sqrt(2.0 * math.log(2.0))

#: Table 2: RULES[i, j] = output label (-4..4) for e-label i-2 and de-label j-2
RULES = -(np.arange(-2, 3)[:, None] + np.arange(-2, 3)[None, :])


def _per_joint(name, values, n):
    a = np.asarray(values, float)
    if a.size == 1:
        return np.full(n, float(a[0]))
    if a.size != n:
        raise ParameterError(name, f'must have 1 or {n} elements (one per joint), got {a.size}')
    return a


def _f64(a):
    """a as a contiguous 1-D float64 array (no copy when it already is one): the kernel's one signature."""
    if type(a) is np.ndarray and a.dtype == np.float64 and a.ndim == 1 and a.flags.c_contiguous \
            and a.flags.writeable:          # numba compiles read-only arrays as another type
        return a
    return np.ascontiguousarray(np.asarray(a, float).reshape(-1))


class MamdaniEngine:
    """The two-input, one-output Mamdani system of Table 2, vectorised over joints."""

    def __init__(self, sigma_in=SIG_IN, sigma_out=SIG_OUT, resolution=201, rules=RULES):
        self.c_in = np.linspace(-1.0, 1.0, 5)
        self.c_out = np.linspace(-1.0, 1.0, 9)
        self.sigma_in = float(sigma_in)
        self.sigma_out = float(sigma_out)
        self.y = np.linspace(-1.0, 1.0, int(resolution))
        self.mu_out = np.exp(-((self.y[None, :] - self.c_out[:, None]) ** 2) / (2.0 * self.sigma_out ** 2))  # (9, N)
        rules = np.asarray(rules, int)
        self.rules = rules
        # rules grouped by output set: cut_k = max of the strengths of the rules with label k
        flat = rules.reshape(-1) + 4
        if flat.min() < 0 or flat.max() > 8:
            raise ParameterError('rules', 'output labels must be in -4..4')
        self.order = np.argsort(flat, kind='stable')
        counts = np.bincount(flat, minlength=9)
        if np.any(counts == 0):
            raise ParameterError('rules', 'every output set -4..4 needs at least one rule')
        self.starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        self.dmu = np.diff(self.mu_out, axis=1)   # (9, N-1)
        self.h = np.diff(self.y)                   # (N-1,)
        self._k_in = 0.5 / self.sigma_in ** 2
        # the plain trapezoid area and first moment are linear in the aggregate values:
        # [A, Mo] = agg @ W (segment (i, i+1) contributes to columns of points i and i+1)
        y, hh = self.y, self.h
        W = np.zeros((len(y), 2))
        W[:-1, 0] += 0.5 * hh
        W[1:, 0] += 0.5 * hh
        W[:-1, 1] += 0.5 * hh * y[:-1] + hh * hh / 6.0
        W[1:, 1] += 0.5 * hh * y[:-1] + hh * hh / 3.0
        self.W = W
        # each sampled output set rises to its peak and falls after it: the crossings of a cut
        # are counts of the points below it on either half (exact comparisons; an earlier
        # searchsorted on the halves offset 2k apart rounded cuts below ~1e-15 into the wrong
        # segment, an error up to 4e-4 on 1.5% of random inputs)
        N = len(y)
        self.peak = np.argmax(self.mu_out, axis=1)
        idx = np.arange(N)
        self._rise_mask = idx[None, :] <= self.peak[:, None]     # (9, N) the rising half incl. the peak
        self._fall_mask = idx[None, :] >= self.peak[:, None]     # the falling half incl. the peak
        self._nfall = N - self.peak           # points of each falling half (incl. the peak)
        for k in range(9):
            rise, fall = self.mu_out[k, :self.peak[k] + 1], self.mu_out[k, self.peak[k]:]
            if np.any(np.diff(rise) < 0) or np.any(np.diff(fall) > 0):
                raise ParameterError('sigma_out', 'output sets must be unimodal on the universe')

    def cuts(self, x1, x2):
        """Activation of each output set (n, 9) for normalised inputs x1, x2 (n,)."""
        n = len(x1)
        x = np.clip(np.concatenate([x1, x2]), -1.0, 1.0)
        m = np.exp(-self._k_in * (x[:, None] - self.c_in) ** 2)
        w = np.minimum(m[:n, :, None], m[n:, None, :]).reshape(n, 25)
        return np.maximum.reduceat(w[:, self.order], self.starts, axis=1)

    @staticmethod
    def _trap(x1, x2, y1, y2):
        """Area and first moment of the linear piece through (x1, y1), (x2, y2)."""
        dx = x2 - x1
        return 0.5 * dx * (y1 + y2), dx * x1 * 0.5 * (y1 + y2) + dx * dx * (2.0 * y2 + y1) / 6.0

    def defuzzify(self, cut):
        """Centroid of max_k min(cut_k, mu_k(y)) with exact piecewise-linear clipping (n,)."""
        n = cut.shape[0]
        y, mu, N, h = self.y, self.mu_out, len(self.y), self.h
        # aggregate on the universe points and the plain trapezoid sums
        agg = np.max(np.minimum(cut[:, :, None], mu[None]), axis=1)              # (n, N)
        AM = agg @ self.W
        A, Mo = AM[:, 0].copy(), AM[:, 1].copy()
        # crossings of each clipped set: segments where (mu >= cut) changes (skfuzzy's
        # _interp_universe_fast); the universe is refined there
        below = mu[None] < cut[:, :, None]                                       # (n, 9, N)
        ir = np.count_nonzero(below & self._rise_mask, axis=2)                   # first index >= cut
        jf = np.count_nonzero(below & self._fall_mask, axis=2)                   # points < cut on the right
        ok_r = (ir >= 1) & (ir <= self.peak)
        ok_f = (jf >= 1) & (jf < self._nfall)
        seg = np.stack([ir - 1, N - 1 - jf], axis=2)                             # (n, 9, 2) segment index
        jj, kk, side = np.nonzero(np.stack([ok_r, ok_f], axis=2))
        ii = seg[jj, kk, side]
        if len(jj):
            frac = (cut[jj, kk] - mu[kk, ii]) / self.dmu[kk, ii]
            order = np.argsort((jj * N + ii) + frac, kind='stable')
            jj, ii, frac = jj[order], ii[order], frac[order]
            xc = y[ii] + frac * h[ii]
            vals = mu[:, ii] + self.dmu[:, ii] * frac                             # (9, C)
            ac = np.max(np.minimum(cut[jj].T, vals), axis=0)
            grp = jj * N + ii
            first = np.ones(len(grp), bool)
            first[1:] = grp[1:] != grp[:-1]
            last = np.ones(len(grp), bool)
            last[:-1] = grp[1:] != grp[:-1]
            # remove the plain trapezoid of every refined segment
            jf, i_f = jj[first], ii[first]
            ar0, mo0 = self._trap(y[i_f], y[i_f + 1], agg[jf, i_f], agg[jf, i_f + 1])
            A -= np.bincount(jf, ar0, n)
            Mo -= np.bincount(jf, mo0, n)
            # pieces: previous point -> crossing, and last crossing -> segment end
            px = np.where(first, y[ii], np.roll(xc, 1))
            py = np.where(first, agg[jj, ii], np.roll(ac, 1))
            ar, mo = self._trap(px, xc, py, ac)
            ar2, mo2 = self._trap(xc[last], y[ii[last] + 1], ac[last], agg[jj[last], ii[last] + 1])
            A += np.bincount(jj, ar, n) + np.bincount(jj[last], ar2, n)
            Mo += np.bincount(jj, mo, n) + np.bincount(jj[last], mo2, n)
        return Mo / np.fmax(A, np.finfo(float).eps)

    def __call__(self, x1, x2):
        """Normalised output in [-1, 1] for normalised inputs (arrays of the same length)."""
        x1 = np.atleast_1d(np.asarray(x1, float))
        x2 = np.atleast_1d(np.asarray(x2, float))
        return self.defuzzify(self.cuts(x1, x2))


class CompiledMamdani(MamdaniEngine):
    """The same system as one numba kernel per call (admt_ros/control/fuzzy_kernels.py).

    The tables are the numpy engine's; the kernels are loaded (numba cache) or compiled when
    the engine is built, so the first control step does not pay for it."""

    def __init__(self, sigma_in=SIG_IN, sigma_out=SIG_OUT, resolution=201, rules=RULES):
        super().__init__(sigma_in, sigma_out, resolution, rules)
        from . import fuzzy_kernels as fk        # numba only where a compiled law is built
        self._k = fk
        self.tab = np.ascontiguousarray(np.vstack([self.mu_out, self.y[None, :]]))
        self.ints = np.concatenate([self.peak, self.rules.reshape(-1) + 4]).astype(np.int64)
        self.par = np.concatenate([[self._k_in], self.c_in]).astype(float)
        z = np.zeros(1)
        fk.mamdani(z, z, self.tab, self.ints, self.par)
        fk.fuzzy_law(z, z, z, z, np.zeros((4, 1)), self.tab, self.ints, self.par)

    def __call__(self, x1, x2):
        x1 = np.ascontiguousarray(np.atleast_1d(np.asarray(x1, float)))
        x2 = np.ascontiguousarray(np.atleast_1d(np.asarray(x2, float)))
        x1, x2 = np.broadcast_arrays(x1, x2)
        return self._k.mamdani(np.ascontiguousarray(x1), np.ascontiguousarray(x2), self.tab, self.ints, self.par)

    def law(self, q, qd, qr, qdr, gains):
        """u = u0 + ku * engine(ke (q - qr), kde (qd - qdr)) in one call; gains (4, n)."""
        return self._k.fuzzy_law(q, qd, qr, qdr, gains, self.tab, self.ints, self.par)


ENGINES = {'compiled': CompiledMamdani, 'numpy': MamdaniEngine}


class MamdaniFuzzy(ControlLaw):
    """Model-free Mamdani fuzzy PD-type tracking law (any plant: n = number of inputs)."""

    kind = 'fuzzy'
    needs_model = False
    # the scalings depend on the plant's units and loads: no plant-independent default
    PLANT_GAINS = ('e_gain', 'de_gain', 'u_gain')
    GAINS_FOR = {'prr3': {'e_gain': [100.0], 'de_gain': [1.0], 'u_gain': [400.0]}}   # config/fuzzy.yaml
    PARAMS = (
        Param('e_gain', [], 'input scaling of e = q - q_d (1 or one per joint); |ke e| >= 1 saturates '
              '(no default except on the 3PRR: 100)', '1/m or 1/rad', 'float_array', min=0.0, exclusive_min=True),
        Param('de_gain', [], "input scaling of e' (1 or one per joint; no default except on the 3PRR: 1)",
              's/m or s/rad', 'float_array', min=0.0, exclusive_min=True),
        Param('u_gain', [], 'output gain: effort at normalised output 1 (1 or one per joint; no default except '
              'on the 3PRR: 400)', 'N or N m', 'float_array', min=0.0),
        Param('sigma_in', SIG_IN, 'width of the five Gaussian input sets (default: neighbours cross at 0.5)', '',
              'float', min=0.0, exclusive_min=True),
        Param('sigma_out', SIG_OUT, 'width of the nine Gaussian output sets (default: neighbours cross at 0.5)', '',
              'float', min=0.0, exclusive_min=True),
        Param('resolution', 201, 'points of the sampled output universe [-1, 1]', '', 'int', min=3),
        Param('u_offset', [0.0], 'constant effort added to the fuzzy output (1 or one per joint; 0 = pure Table 2)',
              'N or N m', 'float_array'),
        Param('engine', 'compiled', 'Mamdani engine: compiled (numba kernel) or numpy (the reference it is '
              'tested against; same results to 1e-12)', '', 'str', choices=tuple(ENGINES)),
    )

    def __init__(self, n, model=None, **params):
        super().__init__(n, model, **params)
        p = self.params
        self.ke = _per_joint('e_gain', p['e_gain'], self.n)
        self.kde = _per_joint('de_gain', p['de_gain'], self.n)
        self.ku = _per_joint('u_gain', p['u_gain'], self.n)
        self.u0 = _per_joint('u_offset', p['u_offset'], self.n)
        self.engine = ENGINES[p['engine']](p['sigma_in'], p['sigma_out'], p['resolution'])
        self._gains = np.ascontiguousarray(np.vstack([self.ke, self.kde, self.ku, self.u0]))
        self._compiled = isinstance(self.engine, CompiledMamdani)

    def compute(self, t, q, qd, ref):
        if self._compiled:
            q, qd, qr, qdr = _f64(q), _f64(qd), _f64(ref.q), _f64(ref.qd)
            n = self.n
            if q.shape[0] != n or qd.shape[0] != n or qr.shape[0] != n or qdr.shape[0] != n:
                raise ValueError(f'fuzzy: expected {n} joints, got q {q.shape[0]}, qd {qd.shape[0]}, '
                                 f'reference {qr.shape[0]} and {qdr.shape[0]}')
            return self.engine.law(q, qd, qr, qdr, self._gains)
        e = np.asarray(q, float) - ref.q
        ed = np.asarray(qd, float) - ref.qd
        if e.shape != (self.n,):
            raise ValueError(f'fuzzy: expected {self.n} joints, got {e.shape}')
        return self.u0 + self.ku * self.engine(self.ke * e, self.kde * ed)
