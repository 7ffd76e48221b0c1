"""Newton homotopy continuation (Newton-HCM) for 4 and 5 precision points.

Unknowns ``x = [k1, k2, k3, psi0]`` (4 points, Eq. 18) or ``[k1, k2, k3, psi0, phi0]``
(5 points, Eq. 20).  The target system is

    F_i(x) = k1 + k2 cos(phi_i + phi0) - k3 cos(psi_i + psi0) - cos(psi_i + psi0 - phi_i - phi0)

and the homotopy (Eqs. 3, 19, 21) is ``H(x, t) = t F(x) + gamma (1 - t) G(x)`` with the
auxiliary functions G of Table 2 and the paper's start: Newton on G(x) = 0 from
x0 = [1, 1, 1, 1, 1] (the t = 0 system, Eq. 4).  t runs 0 -> 1 in fixed steps ``dt``
(1e-4 in the paper).  Every step is an Euler predictor along the path tangent
``dx/dt = -H_x^{-1} (F - gamma G)`` followed by Newton corrector iterations on
``H(., t)``; at t = 1 Newton polishes on F.

``gamma = 1`` is the paper's real homotopy.  On the paper's own Table 1 data its real
paths fail (4 points: the path runs to infinity at t ~ 0.998; 5 points: it turns back
at t ~ 0.85, a fold), see docs/fourbar_synthesis.md.  The standard remedy, the "gamma
trick", tracks the same homotopy in complex space with ``gamma = exp(i theta)``: for
almost every theta the path has no singular point on 0 <= t < 1, so fixed t steps work.
The default runs a fan of thetas in (0, pi) at once (theta and -theta give conjugate
paths) and keeps the end points that are real.

The paths are tracked by a compiled kernel, one after the other (:mod:`.hcm_kernels`). The
reference tracker (``tracker='numpy'``) runs them at once as a batch: the Jacobians are stacked
(M, n, n) arrays solved by ``numpy.linalg.solve``; finished or failed paths leave the active
set. Both give the same paths up to rounding (test_synthesis_hcm).

A path whose corrector cannot keep ``|H| <= path_tol`` (a fold or a singular Jacobian),
that runs to infinity, or whose end point is not real or does not satisfy
``|F| <= tol`` is a failure; if no path ends at a real solution :func:`solve_hcm`
raises :class:`SynthesisError` with the residual -- it never returns an unconverged point.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np

from ..core.params import ParameterError
from .freudenstein import PAPER_SOLUTIONS, Solution, SynthesisError, wrap_2pi

VARS = ('k1', 'k2', 'k3', 'psi0', 'phi0')

# Table 2 as printed.  The 5-point row is singular (G4 and G5 both depend on psi0 only:
# sin(psi0) = cos(psi0) = 0 has no solution, and no G depends on phi0).
PAPER_AUX = {n: tuple(PAPER_SOLUTIONS[n]['aux']) for n in (4, 5)}
# Our reading (docs/fourbar_synthesis.md): G5 = -cos(phi0), the psi/phi slip fixed.
DEFAULT_AUX = {4: PAPER_AUX[4], 5: ('-k1', '-k2', '-k3', '-sin(psi0)', '-cos(phi0)')}
DEFAULT_FAN = 12

_AUX_RE = re.compile(r'^\s*([+-]?)\s*(?:(cos|sin)\s*\(\s*(\w+)\s*\)|(\w+))\s*'
                     r'(?:([+-])\s*([0-9.]+(?:e[+-]?\d+)?))?\s*$')


@dataclass(frozen=True)
class AuxTerm:
    sign: float
    var: int
    kind: int        # 0: identity, 1: cos, 2: sin
    const: float
    text: str


def parse_aux(texts, n: int) -> list[AuxTerm]:
    """Parse auxiliary functions like ``'-k3-1'``, ``'cos(psi0)'``, ``'-sin(phi0)'``."""
    texts = list(texts)
    if len(texts) != n:
        raise ParameterError('aux', f'needs {n} auxiliary functions for {n} points, got {len(texts)}')
    out = []
    for s in texts:
        m = _AUX_RE.match(str(s))
        name = (m.group(3) or m.group(4)) if m else None
        if not m or name not in VARS[:n]:
            raise ParameterError('aux', f'cannot read {s!r}; allowed: [-]VAR[+-C] or [-]cos(VAR) / '
                                 f'[-]sin(VAR)[+-C] with VAR one of {", ".join(VARS[:n])}')
        kind = {None: 0, 'cos': 1, 'sin': 2}[m.group(2)]
        const = float(m.group(6)) * (1 if m.group(5) == '+' else -1) if m.group(6) else 0.0
        out.append(AuxTerm(-1.0 if m.group(1) == '-' else 1.0, VARS.index(name), kind, const, str(s).strip()))
    return out


def fan(count: int = DEFAULT_FAN):
    """gamma_j = exp(i pi (j + 1/2) / count), j = 0..count-1 (upper half plane)."""
    if int(count) < 1:
        raise ParameterError('gamma_fan', f'must be an integer >= 1 (got {count})')
    th = math.pi * (np.arange(int(count)) + 0.5) / int(count)
    return np.exp(1j * th)


class FreudensteinSystem:
    """F(x) and its Jacobian for n = 4 or 5 precision points, batched over rows of x."""

    def __init__(self, psi, phi):
        self.psi = np.asarray(psi, float)
        self.phi = np.asarray(phi, float)
        self.n = len(self.psi)
        if self.n not in (4, 5):
            raise ParameterError('points', f'the continuation solves 4 or 5 points, got {self.n}')

    def evaluate(self, x):
        """x: (M, n) real or complex -> F (M, n), J (M, n, n)."""
        n = self.n
        k1, k2, k3, p0 = x[:, 0:1], x[:, 1:2], x[:, 2:3], x[:, 3:4]
        a = self.psi[None, :] + p0
        b = self.phi[None, :] + (x[:, 4:5] if n == 5 else 0.0)
        ca, sa, cb, sb = np.cos(a), np.sin(a), np.cos(b), np.sin(b)
        c = ca * cb + sa * sb                        # cos(a - b)
        s = sa * cb - ca * sb                        # sin(a - b)
        F = k1 + k2 * cb - k3 * ca - c
        J = np.empty((x.shape[0], n, n), dtype=np.result_type(x.dtype, float))
        J[:, :, 0] = 1.0
        J[:, :, 1] = cb
        J[:, :, 2] = -ca
        J[:, :, 3] = k3 * sa + s
        if n == 5:
            J[:, :, 4] = -k2 * sb - s
        return F, J


class Aux:
    """Auxiliary functions G_i = sign * f(x_var) + const - shift_i (Table 2), batched.

    ``shift`` (M, n) moves the start of each row (multi-start: G(x) = x - x0)."""

    def __init__(self, terms: list[AuxTerm], n: int, shift=None):
        self.terms = terms
        self.n = n
        self.sign = np.array([t.sign for t in terms])
        self.var = np.array([t.var for t in terms])
        self.kind = np.array([t.kind for t in terms])
        self.const = np.array([t.const for t in terms])
        self.rows = np.arange(n)
        self.shift = None if shift is None else np.asarray(shift, float)

    def evaluate(self, x, rows=None):
        v = x[:, self.var]
        dt = np.result_type(x.dtype, float)
        G = np.empty(v.shape, dtype=dt)
        dG = np.empty(v.shape, dtype=dt)
        lin, cs, sn = self.kind == 0, self.kind == 1, self.kind == 2
        if lin.any():
            G[:, lin] = v[:, lin]
            dG[:, lin] = 1.0
        if cs.any():
            G[:, cs] = np.cos(v[:, cs])
            dG[:, cs] = -np.sin(v[:, cs])
        if sn.any():
            G[:, sn] = np.sin(v[:, sn])
            dG[:, sn] = np.cos(v[:, sn])
        G = self.sign * G + self.const
        if self.shift is not None:
            G = G - (self.shift if rows is None else self.shift[rows])
        JG = np.zeros((x.shape[0], self.n, self.n), dtype=dt)
        JG[:, self.rows, self.var] = self.sign * dG
        return G, JG


def _solve(A, b):
    """Batched A^{-1} b; singular matrices give NaN rows instead of an exception."""
    try:
        return np.linalg.solve(A, b[..., None])[..., 0]
    except np.linalg.LinAlgError:
        out = np.full_like(b, np.nan)
        for i in range(A.shape[0]):
            try:
                out[i] = np.linalg.solve(A[i], b[i])
            except np.linalg.LinAlgError:
                pass
        return out


def _inf_norm(r):
    with np.errstate(invalid='ignore'):
        return np.where(np.isfinite(r).all(axis=1), np.max(np.abs(r), axis=1), np.inf)


def newton(fun, x, tol: float = 1e-14, max_iter: int = 30):
    """Batched Newton on fun(x) -> (r, J). Returns x, |r|_inf (M,), iterations."""
    x = np.array(x)
    r, J = fun(x)
    res = _inf_norm(r)
    it = 0
    with np.errstate(invalid='ignore', over='ignore', divide='ignore'):
        for it in range(1, max_iter + 1):
            active = res > tol
            if not active.any():
                break
            x[active] -= _solve(J[active], r[active])
            r, J = fun(x)
            res = _inf_norm(r)
    return x, res, it


STATUSES = ('real', 'complex', 'diverged', 'lost', 'no-start', 'unconverged')


@dataclass
class PathResult:
    x: np.ndarray              # (M, n) end points (real part if real)
    status: list               # per path, one of STATUSES
    residual: np.ndarray       # (M,) |F|_inf at the end (inf if the path failed)
    imag: np.ndarray           # (M,) max |Im x| at the end
    t_reached: np.ndarray      # (M,) last t with |H| <= path_tol
    path_residual: np.ndarray  # (M,) max |H| along the path, or |H| where it was lost
    start: np.ndarray          # (M, n) solutions of G = 0 used as starts
    start_residual: np.ndarray
    gamma: np.ndarray
    steps: int


def _track_numpy(H, x, rows, t0: float, dt: float, path_tol: float, corrector_tol: float, max_corrector: int,
                 big: float, tight: float = 1e-6):
    """Fixed-step predictor-corrector from t0 to 1 for the rows ``rows`` (x solved at t0).

    One evaluation per step: at the predicted point x_p(t1) the Newton correction and the
    tangent dx/dt = -H_x^{-1} H_t come from the same Jacobian (one batched solve with two
    right-hand sides); the next prediction is x + dt * dx/dt.  The residual measured at
    every predicted point includes the previous corrector's error; where it exceeds
    ``tight`` extra Newton iterations run before going on, and a path whose residual
    stays above ``path_tol`` (or whose |x| exceeds ``big``) is stopped there.
    Returns (x_end (active rows), active rows, lost list of (row, t_good, x_good, |H|, kind)).
    """
    lost = []
    nsteps = int(math.ceil((1.0 - t0) / dt - 1e-9))
    if nsteps <= 0 or rows.size == 0:
        return x, rows, lost
    xg = x.copy()                                   # last good points
    tg = t0
    Hv, Hx, Ht = H(x, t0, rows)
    both = _solve2(Hx, Hv, Ht)
    x = x - both[..., 0]
    xp = x - dt * both[..., 1] if nsteps else x
    for j in range(1, nsteps + 1):
        t1 = min(t0 + j * dt, 1.0)
        Hv, Hx, Ht = H(xp, t1, rows)
        res = _inf_norm(Hv)
        idx = np.nonzero(~(res <= tight))[0]
        it = 0
        while idx.size and it < max_corrector:      # extra Newton iterations, only where needed
            xs = xp[idx] - _solve(Hx[idx], Hv[idx])
            hv, hx, ht = H(xs, t1, rows[idx])
            xp[idx], Hv[idx], Hx[idx], Ht[idx] = xs, hv, hx, ht
            res[idx] = _inf_norm(hv)
            idx = idx[~(res[idx] <= tight * 1e-3)]
            it += 1
        size = np.max(np.abs(xp), axis=1)
        good = (res <= path_tol) & (size < big)
        if not good.all():
            for k in np.nonzero(~good)[0]:
                lost.append((int(rows[k]), tg, xg[k].copy(), float(res[k]) if np.isfinite(res[k]) else math.inf,
                             'diverged' if not (size[k] < big) else 'lost'))
            rows, xp, Hv, Hx, Ht, xg = rows[good], xp[good], Hv[good], Hx[good], Ht[good], xg[good]
            if not rows.size:
                return xp, rows, lost
        xg = xp.copy()
        tg = t1
        if j == nsteps:
            x = xp
            break
        both = _solve2(Hx, Hv, Ht)
        x = xp - both[..., 0]                        # Newton correction at t1
        nxt = min(t0 + (j + 1) * dt, 1.0) - t1
        xp = x - nxt * both[..., 1]                  # Euler predictor to t1 + dt
    return x, rows, lost


def _track_compiled(system, aux, g, x, rows, t0: float, dt: float, path_tol: float, max_corrector: int,
                    big: float, tight: float = 1e-6):
    """:func:`_track_numpy`, compiled (:func:`admt_ros.synthesis.hcm_kernels.track_rows`): the same
    return values. ``g`` (M,): the gamma of every row of the homotopy (real or complex, as x)."""
    from . import hcm_kernels as HK
    rows = np.asarray(rows, dtype=int)
    if rows.size == 0:
        return x, rows, []
    real = not np.iscomplexobj(x)
    # one compiled version, complex: a real homotopy's values have zero imaginary parts, and
    # complex products, quotients, cos and sin of them give the real parts a real computation gives
    x = np.ascontiguousarray(x, dtype=complex)
    shifts = (np.zeros((rows.size, system.n)) if aux.shift is None
              else np.ascontiguousarray(aux.shift[rows], dtype=float))
    gam = np.ascontiguousarray(np.asarray(g)[rows], dtype=complex)
    x_end, status, t_good, x_good, residual = HK.track_rows(
        x, gam, shifts, float(t0), float(dt), np.ascontiguousarray(system.psi), np.ascontiguousarray(system.phi),
        aux.sign.astype(float), aux.var.astype(np.int64), aux.kind.astype(np.int64), aux.const.astype(float),
        float(path_tol), float(tight), int(max_corrector), float(big))
    lost = [(int(rows[k]), float(t_good[k]), x_good[k].copy(), float(residual[k]),
             'diverged' if status[k] == HK.DIVERGED else 'lost') for k in np.nonzero(status != HK.TRACKED)[0]]
    ok = status == HK.TRACKED
    if real:
        x_end = x_end.real
        lost = [(r, t, xg.real.copy(), res, kind) for r, t, xg, res, kind in lost]
    return x_end[ok], rows[ok], lost


TRACKERS = ('compiled', 'numpy')


def _solve2(A, b1, b2):
    """A^{-1} [b1, b2] batched, (M, n, 2)."""
    B = np.stack([b1, b2], axis=-1)
    try:
        return np.linalg.solve(A, B)
    except np.linalg.LinAlgError:
        out = np.full(B.shape, np.nan, dtype=np.result_type(A.dtype, B.dtype))
        for i in range(A.shape[0]):
            try:
                out[i] = np.linalg.solve(A[i], B[i])
            except np.linalg.LinAlgError:
                pass
        return out


def continuation(system: FreudensteinSystem, aux: Aux, x_init, gammas=1.0, dt: float = 1e-4,
                 tol: float = 1e-10, path_tol: float = 1e-6, corrector_tol: float = 1e-12,
                 max_corrector: int = 4, imag_tol: float = 1e-7, big: float = 1e8,
                 refine: int = 2, refine_steps: int = 40000, tracker: str = 'compiled') -> PathResult:
    """Track H(x, t) = t F + gamma (1 - t) G from t = 0 to 1 for every row of x_init.

    Row i first solves G(x) = 0 by Newton from x_init[i] (the t = 0 system, Eq. 4).
    A path that loses track is re-tracked from its last good point with dt / 10, up to
    ``refine`` times (if that costs at most ``refine_steps`` steps); a path that still
    fails is reported as lost (or diverged), with its residual.

    ``tracker``: 'compiled' (numba, one path at a time) or 'numpy' (all paths as one batch, the
    reference the compiled one is tested against)."""
    if tracker not in TRACKERS:
        raise ParameterError('tracker', f"must be one of {', '.join(TRACKERS)} (got {tracker!r})")
    x_init = np.atleast_2d(np.asarray(x_init, float))
    M, n = x_init.shape
    gam = np.broadcast_to(np.asarray(gammas, complex), (M,)).copy()
    real = bool(np.all(gam.imag == 0))
    dtype = float if real else complex
    start, start_res, _ = newton(lambda z: aux.evaluate(z), x_init.copy(), tol=1e-14, max_iter=50)
    started = np.isfinite(start_res) & (start_res <= 1e-10)
    status = ['no-start' if not s else '' for s in started]
    nsteps = int(math.ceil(1.0 / dt - 1e-9))
    t_reached = np.where(started, 1.0, 0.0)
    path_res = np.where(started, start_res, np.inf)
    x_all = np.where(started[:, None], start, x_init).astype(dtype)
    g = (gam.real if real else gam)[:, None]

    def H(xa, t, rows):
        F, J = system.evaluate(xa)
        G, JG = aux.evaluate(xa, rows)
        gg = g[rows]
        return t * F + (1 - t) * gg * G, t * J + (1 - t) * gg[..., None] * JG, F - gg * G

    def track(xa, rows, t0, h):
        if tracker == 'numpy':
            return _track_numpy(H, xa, rows, t0, h, path_tol, corrector_tol, max_corrector, big)
        return _track_compiled(system, aux, g[:, 0], xa, rows, t0, h, path_tol, max_corrector, big)

    done_rows, done_x = [], []
    with np.errstate(invalid='ignore', over='ignore', divide='ignore'):
        rows = np.nonzero(started)[0]
        xe, rows_ok, lost = track(x_all[rows].copy(), rows, 0.0, dt)
        done_rows += list(rows_ok)
        done_x += list(xe)
        for row, tg, xg, r, kind in lost:
            level, h = 0, dt
            while kind == 'lost' and level < refine and (1.0 - tg) / (h / 10) <= refine_steps:
                h /= 10
                level += 1
                xe1, rows1, lost1 = track(xg[None, :].copy(), np.array([row]), tg, h)
                if rows1.size:
                    done_rows.append(row)
                    done_x.append(xe1[0])
                    kind = 'ok'
                    break
                _, tg, xg, r, kind = lost1[0]
            if kind != 'ok':
                status[row] = kind
                t_reached[row] = tg
                path_res[row] = r
                x_all[row] = xg
        act = np.array(sorted(done_rows), dtype=int)
        if act.size:
            order = np.argsort(done_rows)
            x = np.array(done_x)[order]
            # t = 1: Newton polish on F (complex), then classify and polish real ones
            xf, fres, _ = newton(system.evaluate, x.copy(), tol=1e-15, max_iter=20)
            im = np.max(np.abs(xf.imag), axis=1) if not real else np.zeros(act.size)
            x_all[act] = xf
    imag = np.zeros(M)
    residual = np.full(M, np.inf)
    out = np.array(x_all.real, float)
    if act.size:
        imag[act] = im
        isreal = im <= imag_tol
        xr = np.array(xf.real, float)
        fres = np.array(fres, float)
        if isreal.any():
            xr[isreal], rr, _ = newton(system.evaluate, xr[isreal], tol=1e-15, max_iter=20)
            fres[isreal] = rr
        for i, ok_r, r, row in zip(act, isreal, fres, xr):
            residual[i] = r
            out[i] = row
            if not np.isfinite(r) or np.max(np.abs(row)) >= big:
                status[i] = 'diverged'
            elif not ok_r:
                status[i] = 'complex'
            elif r <= tol:
                status[i] = 'real'
            else:
                status[i] = 'unconverged'
    return PathResult(out, status, residual, imag, t_reached, path_res, start, start_res, gam, nsteps)


# -- sign copies and the reported representative ------------------------------------------
def sign_copies(x):
    """The raw solutions equal to x as a physical linkage.

    l2 -> -l2 with psi0 + pi: (k1, k2) -> (-k1, -k2); for 5 points also l4 -> -l4 with
    phi0 + pi: (k1, k3) -> (-k1, -k3)."""
    x = np.asarray(x, float)
    out = [x.copy()]
    a = x.copy()
    a[0], a[1], a[3] = -a[0], -a[1], a[3] + math.pi
    out.append(a)
    if x.size == 5:
        for y in list(out):
            b = y.copy()
            b[0], b[2], b[4] = -b[0], -b[2], b[4] + math.pi
            out.append(b)
    for y in out:
        y[3:] = wrap_2pi(y[3:])
    return out


def representative(x):
    """The sign copy with k1 >= 0, then k2 >= 0 (our reporting convention)."""
    return max(sign_copies(x), key=lambda y: (y[0] >= 0, y[1] >= 0))


def _solution(system, x, method, info) -> Solution:
    x = representative(x)
    phi0 = float(x[4]) if system.n == 5 else 0.0
    return Solution(system.n, x[:3], float(x[3]), phi0, system.psi, system.phi, method=method, info=info)


def _rank(s: Solution):
    return (not s.defect_free, s.grashof.startswith(('non', 'none')), -s.info.get('paths', 1))


@dataclass
class HcmResult:
    solutions: list                 # distinct real linkages, best first (Solution)
    paths: PathResult
    aux: list
    x0: list
    dt: float
    summary: dict = field(default_factory=dict)

    @property
    def best(self) -> Solution:
        return self.solutions[0]


def _collect(system, r: PathResult, method, extra=None, tol=1e-10):
    sols, by_key = [], {}
    for i, st in enumerate(r.status):
        if st != 'real':
            continue
        g = complex(r.gamma[i])
        s = _solution(system, r.x[i], method, {})
        if s.max_residual > tol:
            continue
        key = s.canonical_key()
        if key in by_key:
            by_key[key].info['paths'] += 1
            continue
        s.info.update({'paths': 1, 'gamma_deg': round(math.degrees(math.atan2(g.imag, g.real)), 6),
                       'start': r.start[i].tolist()})
        if extra is not None:
            s.info.update(extra(i))
        by_key[key] = s
        sols.append(s)
    sols.sort(key=_rank)
    counts = {st: r.status.count(st) for st in STATUSES if r.status.count(st)}
    return sols, counts


def _failure_message(system, n, r: PathResult, counts, auxtxt, dt):
    parts = [f'{v} {k}' for k, v in counts.items()]
    msg = f'{n}-point HCM found no real solution: of {len(r.status)} path(s), ' + ', '.join(parts)
    lost = [i for i, s in enumerate(r.status) if s == 'lost']
    best = np.inf
    if lost:
        i = lost[0]
        msg += f'; lost track at t = {r.t_reached[i]:.4f} with |H| = {r.path_residual[i]:.3g} (fold or singular Jacobian)'
        best = min(best, float(np.min(r.path_residual[lost])))
    cplx = [i for i, s in enumerate(r.status) if s == 'complex']
    if cplx:
        msg += f'; complex end points with max |Im x| >= {np.min(r.imag[cplx]):.3g}'
    unc = [i for i, s in enumerate(r.status) if s == 'unconverged']
    if unc:
        best = min(best, float(np.min(r.residual[unc])))
        msg += f'; best |F| = {best:.3g} at t = 1'
    if counts.get('no-start'):
        sr = float(np.min(r.start_residual))
        msg += (f'; G = 0 ({auxtxt}) has no regular solution near x0 (Newton on G: '
                + ('singular Jacobian of G' if not np.isfinite(sr) else f'residual {sr:.3g}') + ')')
        if np.isfinite(sr):
            best = min(best, sr)
    ls = best_real_residual(system, r) if not (lost or unc or counts.get('no-start')) else None
    if ls is not None:
        msg += f'; best real least-squares |F|_inf = {ls:.3g}'
        best = min(best, ls) if np.isfinite(best) else ls
    msg += f'; aux = ({auxtxt}), dt = {dt:g}'
    return msg, (best if np.isfinite(best) else None)


def best_real_residual(system, r: PathResult):
    """Smallest real |F|_inf reached by least squares from the real parts of the path ends."""
    from scipy.optimize import least_squares
    best = None
    starts = [row for row in r.x if np.all(np.isfinite(row)) and np.max(np.abs(row)) < 1e6]
    for row in starts[:4] + [np.asarray(r.start[0], float)]:
        if not np.all(np.isfinite(row)):
            continue
        try:
            sol = least_squares(lambda z: system.evaluate(z[None, :])[0][0], row,
                                jac=lambda z: system.evaluate(z[None, :])[1][0], method='lm', max_nfev=400)
        except Exception:  # noqa: BLE001 - diagnostics only
            continue
        v = float(np.max(np.abs(sol.fun)))
        best = v if best is None else min(best, v)
    return best


def solve_hcm(psi, phi, aux=None, x0=None, dt: float = 1e-4, gammas=None, tol: float = 1e-10) -> HcmResult:
    """Newton-HCM for 4 or 5 precision points (psi, phi in rad).

    ``aux``: auxiliary functions (strings; Table 2 with our 5-point reading by default);
    ``x0``: initial guess (paper: all ones); ``gammas``: complex factors of G, one path
    each (default: :func:`fan`; ``[1.0]`` = the paper's real homotopy).  Returns every
    distinct real linkage reached, best first (defect-free, Grashof, most paths).
    Raises SynthesisError (with the residual) if no path ends at a real solution."""
    system = FreudensteinSystem(psi, phi)
    n = system.n
    terms = parse_aux(aux if aux is not None else DEFAULT_AUX[n], n)
    x0 = np.ones(n) if x0 is None else np.asarray(x0, float).ravel()
    if x0.shape != (n,) or not np.isfinite(x0).all():
        raise ParameterError('x0', f'must be {n} finite numbers, got {x0.tolist()}')
    if not (0 < dt <= 0.5):
        raise ParameterError('dt', f'must be a number > 0 and <= 0.5 (got {dt})')
    gammas = fan() if gammas is None else np.atleast_1d(np.asarray(gammas, complex))
    if gammas.size < 1 or not np.all(np.isfinite(gammas)) or np.any(gammas == 0):
        raise ParameterError('gamma', 'must be non-zero finite numbers')
    r = continuation(system, Aux(terms, n), np.repeat(x0[None, :], gammas.size, axis=0), gammas, dt=dt, tol=tol)
    sols, counts = _collect(system, r, 'newton-hcm', tol=tol)
    auxtxt = ', '.join(t.text for t in terms)
    if not sols:
        msg, best = _failure_message(system, n, r, counts, auxtxt, dt)
        raise SynthesisError(msg, residual=best)
    for s in sols:
        s.info.update({'aux': [t.text for t in terms], 'x0': x0.tolist(), 'dt': dt})
    return HcmResult(sols, r, [t.text for t in terms], x0.tolist(), dt,
                     {'paths': int(gammas.size), **counts, 'distinct_real': len(sols)})


def multistart(psi, phi, starts: int = 64, seed: int = 0, dt: float = 1e-3, tol: float = 1e-10,
               k_range: float = 4.0) -> HcmResult:
    """HCM from many random starts; every distinct real linkage found.

    Path i starts at a random x0_i (k in [-k_range, k_range], angles in [0, 2 pi)) with
    the fixed-point auxiliary functions G(x) = x - x0_i and a random gamma_i on the unit
    circle, H = t F + gamma_i (1 - t) (x - x0_i).  Failed paths are counted, never
    reported.  Distinct = distinct physical linkage: the sign copies are one linkage."""
    system = FreudensteinSystem(psi, phi)
    n = system.n
    if int(starts) < 1:
        raise ParameterError('multistart', f'must be an integer >= 1 (got {starts})')
    if not (0 < dt <= 0.5):
        raise ParameterError('dt', f'must be a number > 0 and <= 0.5 (got {dt})')
    rng = np.random.default_rng(seed)
    x0 = np.column_stack([rng.uniform(-k_range, k_range, (starts, 3)),
                          rng.uniform(0, 2 * math.pi, (starts, n - 3))])
    gam = np.exp(1j * rng.uniform(0.05, math.pi - 0.05, starts))
    terms = [AuxTerm(1.0, i, 0, 0.0, VARS[i]) for i in range(n)]
    r = continuation(system, Aux(terms, n, shift=x0), x0, gam, dt=dt, tol=tol)
    sols, counts = _collect(system, r, 'multistart-hcm', tol=tol)
    for s in sols:
        s.info.update({'seed': seed, 'dt': dt})
    sols.sort(key=lambda s: (s.physical is None, s.physical[0] if s.physical else s.k))
    return HcmResult(sols, r, [t.text + ' - x0' for t in terms], [], dt,
                     {'starts': int(starts), **counts, 'distinct_real': len(sols), 'seed': seed})
