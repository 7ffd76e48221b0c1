"""Small-motion (linear) multibody assembler and the exact-discretisation stepper.

Pure numpy/scipy/numba; used by :mod:`admt_ros.models.train`.

Bodies are rigid, with a subset of the six coordinates (x, y, z, roll, pitch, yaw)
about their static-equilibrium pose (gravity is balanced by the static spring
preloads and drops out of the linear equations; gravitational roll stiffness is
neglected). The displacement of a material point r (world coordinates at equilibrium)
of a body with CoG c is ``t + w x (r - c)`` (small rotations w = (roll, pitch, yaw),
REP 103 axes: x forward, y left, z up, so a positive pitch lowers the front).

Force elements act along one world axis between two points:

* ``spring``: spring-damper between two bodies (or a body and ground);
* ``rail``: spring-damper between a body point and a prescribed rail displacement
  ``h . w(t)`` (w = the track-irregularity inputs), giving M q'' + C q' + K q =
  B0 w + B1 w' + Bu u + Bf f;
* ``actuator``: a force pair (input u, e.g. an active secondary suspension);
* ``friction``: smoothed Coulomb ``f = -F0 tanh(v_rel / v_eps)`` (friction wedges).

Time stepping over a control period dt with n_sub sub-steps of h = dt/n_sub: the
linear part is propagated *exactly* for inputs that are piecewise linear in time
(first-order hold on w, zero-order hold on u and on the friction force over each
sub-step), via the block matrix exponential

    expm([[A, I, 0], [0, 0, I], [0, 0, 0]] h) = [[Phi, G0, G1], ...]

with G0 = int_0^h e^{As} ds and G1 = int_0^h e^{As} (h - s) ds, so that

    x+ = Phi x + G0 (B0 wa + Bu u + Bf f) + (G0 B1 + G1 B0) (wb - wa) / h.

The friction force is held over a sub-step and treated *linearly implicitly*: with
f(v) = -F0 tanh(v/v_eps) and v the relative velocity at the start of the sub-step,
f_used = f(v) + f'(v) (v_end - v), v_end the relative velocity at the end of the
sub-step (a small n_f x n_f solve). This is stable for the very stiff stick branch
(F0/v_eps ~ 2e6 N s/m on a 0.3 t reduced mass) where an explicit force would need
~100 sub-steps per 2 ms; sub-steps of h <= 0.5 ms keep the slip/stick transitions
resolved.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit
from scipy.linalg import expm

from ..core.interfaces import ModelError

DOF6 = ('x', 'y', 'z', 'roll', 'pitch', 'yaw')
AXES = {'x': 0, 'y': 1, 'z': 2}
#: longest sub-step with friction elements [s]
FRICTION_H = 5e-4


@dataclass
class Body:
    name: str
    mass: float
    inertia: tuple           # (Ixx, Iyy, Izz) about the CoG, world-aligned principal axes
    cog: tuple               # (x, y, z) at equilibrium, z above the rail head
    dofs: tuple              # subset of DOF6
    size: tuple = (1.0, 1.0, 1.0)   # box drawn in the markers
    offset: int = 0          # index of the first coordinate in q


@dataclass
class Element:
    kind: str
    label: str
    ends: tuple              # (a, pa, b, pb, axis); g = row: relative displacement g . q (- h . w)
    k: float = 0.0
    c: float = 0.0
    h: np.ndarray | None = None
    f0: float = 0.0


class LinearMBS:
    def __init__(self):
        self.bodies: list[Body] = []
        self.elements: list[Element] = []
        self.n = 0
        self.nw = 0

    # -- building ---------------------------------------------------------------------
    def body(self, name, mass, inertia, cog, dofs, size=(1.0, 1.0, 1.0)) -> Body:
        b = Body(name, float(mass), tuple(map(float, inertia)), tuple(map(float, cog)),
                 tuple(dofs), tuple(size), self.n)
        bad = [d for d in b.dofs if d not in DOF6]
        if bad:
            raise ValueError(f'unknown dof {bad[0]!r}')
        self.bodies.append(b)
        self.n += len(b.dofs)
        return b

    def set_inputs(self, nw: int):
        self.nw = int(nw)

    def point_jacobian(self, body: Body | None, point) -> np.ndarray:
        """3 x n matrix: displacement of a material point of ``body`` (None = ground)."""
        J = np.zeros((3, self.n))
        if body is None:
            return J
        r = np.asarray(point, float) - np.asarray(body.cog, float)
        rx, ry, rz = r
        skew = np.array([[0.0, -rz, ry], [rz, 0.0, -rx], [-ry, rx, 0.0]])
        full = np.hstack([np.eye(3), -skew])          # t + w x r = t - [r]x w
        for j, d in enumerate(body.dofs):
            J[:, body.offset + j] = full[:, DOF6.index(d)]
        return J

    def _row(self, a, pa, b, pb, axis):
        e = AXES[axis]
        return self.point_jacobian(b, pb)[e] - self.point_jacobian(a, pa)[e]

    def row(self, e: 'Element') -> np.ndarray:
        return self._row(*e.ends)

    def spring(self, a, pa, b, pb, axis, k, c=0.0, label=''):
        """Spring-damper along ``axis`` from point pa of a to point pb of b."""
        self.elements.append(Element('spring', label, (a, pa, b, pb, axis), float(k), float(c)))

    def rail(self, b, pb, axis, h, k, c=0.0, label=''):
        """Spring-damper from a body point to the rail, whose displacement is h . w."""
        h = np.asarray(h, float)
        self.elements.append(Element('rail', label, (None, pb, b, pb, axis), float(k), float(c), h=h))

    def actuator(self, a, pa, b, pb, axis, label=''):
        """Force u along +axis on b at pb and -u on a at pa."""
        self.elements.append(Element('actuator', label, (a, pa, b, pb, axis)))

    def friction(self, a, pa, b, pb, axis, f0, label=''):
        self.elements.append(Element('friction', label, (a, pa, b, pb, axis), f0=float(f0)))

    # -- matrices -----------------------------------------------------------------------
    def mass_matrix(self) -> np.ndarray:
        m = np.zeros(self.n)
        for b in self.bodies:
            for j, d in enumerate(b.dofs):
                i = DOF6.index(d)
                m[b.offset + j] = b.mass if i < 3 else b.inertia[i - 3]
        return np.diag(m)

    def matrices(self):
        n, nw = self.n, self.nw
        K = np.zeros((n, n))
        C = np.zeros((n, n))
        B0 = np.zeros((n, nw))
        B1 = np.zeros((n, nw))
        Bu, Bf, Gf, F0 = [], [], [], []
        for e in self.elements:
            g = self.row(e)
            if e.kind in ('spring', 'rail'):
                K += e.k * np.outer(g, g)
                C += e.c * np.outer(g, g)
                if e.kind == 'rail':
                    B0 += e.k * np.outer(g, e.h)
                    B1 += e.c * np.outer(g, e.h)
            elif e.kind == 'actuator':
                Bu.append(g)
            elif e.kind == 'friction':
                Bf.append(g)
                Gf.append(g)
                F0.append(e.f0)
        Bu = np.array(Bu).T if Bu else np.zeros((n, 0))
        Bf = np.array(Bf).T if Bf else np.zeros((n, 0))
        Gf = np.array(Gf) if Gf else np.zeros((0, n))
        return K, C, B0, B1, Bu, Bf, Gf, np.array(F0, float)

    def coordinate_names(self) -> list[str]:
        return [f'{b.name}_{d}' for b in self.bodies for d in b.dofs]


@dataclass
class Discrete:
    """Exact discretisation of the assembled system for one control period."""

    dt: float
    n_sub: int
    Phi: np.ndarray
    P0: np.ndarray
    P1: np.ndarray
    Pu: np.ndarray
    Pf: np.ndarray
    S: np.ndarray             # Gf Pf: end-of-sub-step relative velocity per unit friction force
    Gf: np.ndarray            # friction rows acting on the velocity part of x
    F0: np.ndarray
    v_eps: float
    info: dict = field(default_factory=dict)
    M_lin: np.ndarray | None = None   # [Phi | P0 | P1 | Pu] for friction-free models


class StateSpace:
    """Continuous first-order form of an assembled LinearMBS: x = [q, q']."""

    def __init__(self, mbs: LinearMBS, v_eps: float = 0.01):
        self.mbs = mbs
        self.n = mbs.n
        M = mbs.mass_matrix()
        K, C, B0, B1, Bu, Bf, Gf, F0 = mbs.matrices()
        Minv = np.diag(1.0 / np.diag(M))
        n = self.n
        self.M, self.K, self.C = M, K, C
        self.Minv = Minv
        A = np.zeros((2 * n, 2 * n))
        A[:n, n:] = np.eye(n)
        A[n:, :n] = -Minv @ K
        A[n:, n:] = -Minv @ C
        self.A = A

        def lift(B):
            out = np.zeros((2 * n, B.shape[1]))
            out[n:] = Minv @ B
            return out
        self.B0, self.B1, self.Bu, self.Bf = lift(B0), lift(B1), lift(Bu), lift(Bf)
        self.Gf = np.hstack([np.zeros((Gf.shape[0], n)), Gf])     # acts on q'
        self.F0 = F0
        self.v_eps = float(v_eps)
        # smallest reduced mass seen by each friction element: 1 / (g M^-1 g)
        self.friction_mred = np.array([1.0 / (g @ Minv @ g) for g in Gf]) if len(Gf) else np.zeros(0)
        self._cache: dict = {}

    def n_sub_for(self, dt: float) -> int:
        """Sub-steps per control period: 1 without friction, else h <= FRICTION_H."""
        if len(self.F0) == 0:
            return 1
        return max(1, int(np.ceil(dt / FRICTION_H - 1e-9)))

    def discretise(self, dt: float) -> Discrete:
        key = round(dt * 1e9)
        if key in self._cache:
            return self._cache[key]
        n_sub = self.n_sub_for(dt)
        h = dt / n_sub
        N = 2 * self.n
        Mbig = np.zeros((3 * N, 3 * N))
        Mbig[:N, :N] = self.A
        Mbig[:N, N:2 * N] = np.eye(N)
        Mbig[N:2 * N, 2 * N:] = np.eye(N)
        E = expm(Mbig * h)
        Phi = E[:N, :N]
        G0 = E[:N, N:2 * N]
        G1 = E[:N, 2 * N:]
        P0 = G0 @ self.B0
        P1 = (G0 @ self.B1 + G1 @ self.B0) / h
        Pf = np.ascontiguousarray(G0 @ self.Bf)
        d = Discrete(dt=float(dt), n_sub=n_sub, Phi=np.ascontiguousarray(Phi), P0=np.ascontiguousarray(P0),
                     P1=np.ascontiguousarray(P1), Pu=np.ascontiguousarray(G0 @ self.Bu),
                     Pf=Pf, S=np.ascontiguousarray(self.Gf @ Pf), Gf=np.ascontiguousarray(self.Gf),
                     F0=np.ascontiguousarray(self.F0), v_eps=self.v_eps,
                     info={'h': h, 'spectral_radius': float(np.max(np.abs(np.linalg.eigvals(Phi))))})
        if len(self.F0) == 0 and n_sub == 1:
            d.M_lin = np.ascontiguousarray(np.hstack([d.Phi, d.P0, d.P1, d.Pu]))
        self._cache[key] = d
        return d

    def modes(self):
        """Undamped natural frequencies [Hz] and mode shapes of the coordinates."""
        from scipy.linalg import eigh
        w2, V = eigh(self.K, self.M)
        return np.sqrt(np.clip(w2, 0, None)) / (2 * np.pi), V


@njit(cache=True)
def _advance(x, w0, w1, u, Phi, P0, P1, Pu, Pf, S, Gf, F0, v_eps, n_sub):
    """One control period: n_sub exact linear sub-steps, friction linearly implicit."""
    nx = x.shape[0]
    nw = w0.shape[0]
    nu = u.shape[0]
    nf = F0.shape[0]
    xc = x.copy()
    xn = np.empty(nx)
    wa = np.empty(nw)
    dw = np.empty(nw)
    f = np.empty(nf)
    fp = np.empty(nf)
    v = np.empty(nf)
    for s in range(n_sub):
        a0 = s / n_sub
        a1 = (s + 1) / n_sub
        for j in range(nw):
            wa[j] = w0[j] + (w1[j] - w0[j]) * a0
            dw[j] = (w1[j] - w0[j]) * (a1 - a0)
        for m in range(nf):
            vm = 0.0
            for j in range(nx):
                vm += Gf[m, j] * xc[j]
            v[m] = vm
            th = np.tanh(vm / v_eps)
            f[m] = -F0[m] * th
            fp[m] = -F0[m] / v_eps * (1.0 - th * th)
        for i in range(nx):
            acc = 0.0
            for j in range(nx):
                acc += Phi[i, j] * xc[j]
            for j in range(nw):
                acc += P0[i, j] * wa[j] + P1[i, j] * dw[j]
            for j in range(nu):
                acc += Pu[i, j] * u[j]
            for m in range(nf):
                acc += Pf[i, m] * f[m]
            xn[i] = acc
        if nf > 0:
            # linearly implicit friction: f_new = f + f'(v) (v_end - v), v_end = v_pred + S df
            A = np.empty((nf, nf))
            r = np.empty(nf)
            for m in range(nf):
                vp = 0.0
                for j in range(nx):
                    vp += Gf[m, j] * xn[j]
                r[m] = fp[m] * (vp - v[m])
                for l in range(nf):
                    A[m, l] = -fp[m] * S[m, l]
                A[m, m] += 1.0
            df = np.linalg.solve(A, r)
            for i in range(nx):
                acc = 0.0
                for m in range(nf):
                    acc += Pf[i, m] * df[m]
                xn[i] += acc
        for i in range(nx):
            xc[i] = xn[i]
    return xc


@njit(cache=True)
def _run_block_linear(x0, W, U, Phi, P0, P1, Pu):
    """The block loop without friction (one exact step per sample, no allocations)."""
    N = W.shape[0]
    nx = x0.shape[0]
    nw = W.shape[1]
    nu = U.shape[1]
    X = np.empty((N, nx))
    X[0] = x0
    dw = np.empty(nw)
    for k in range(N - 1):
        for j in range(nw):
            dw[j] = W[k + 1, j] - W[k, j]
        for i in range(nx):
            acc = 0.0
            for j in range(nx):
                acc += Phi[i, j] * X[k, j]
            for j in range(nw):
                acc += P0[i, j] * W[k, j] + P1[i, j] * dw[j]
            for j in range(nu):
                acc += Pu[i, j] * U[k, j]
            X[k + 1, i] = acc
    return X


@njit(cache=True)
def _run_block(x0, W, U, Phi, P0, P1, Pu, Pf, S, Gf, F0, v_eps, n_sub):
    N = W.shape[0]
    X = np.empty((N, x0.shape[0]))
    X[0] = x0
    for k in range(N - 1):
        X[k + 1] = _advance(X[k], W[k], W[k + 1], U[k], Phi, P0, P1, Pu, Pf, S, Gf, F0, v_eps, n_sub)
    return X


@njit(cache=True)
def excite_one(data, ds, lead_in, speed, t, delays):
    """Track inputs (12,) at one instant: the compiled twin of TrackProfile.sample for the
    step path (same linear interpolation, periodic wrap and raised-cosine lead-in)."""
    n = data.shape[1]
    nwh = delays.shape[0]
    out = np.empty(3 * nwh)
    for i in range(nwh):
        s = speed * t - delays[i]
        u = s / ds
        j0f = np.floor(u)
        fr = u - j0f
        j0 = int(j0f) % n
        j1 = (j0 + 1) % n
        if lead_in <= 0.0:
            ramp = 1.0 if s > 0.0 else 0.0
        else:
            xr = min(max(s / lead_in, 0.0), 1.0)
            ramp = 0.5 - 0.5 * np.cos(np.pi * xr)
        for c in range(3):
            out[3 * i + c] = (data[c, j0] * (1.0 - fr) + data[c, j1] * fr) * ramp
    return out


def advance(d: Discrete, x, w0, w1, u):
    """One control period from state x (the step path).

    Friction-free models: one BLAS mat-vec with [Phi | P0 | P1 | Pu] (numba's per-call
    dispatch of 14 arrays costs more than the arithmetic here); otherwise the compiled
    sub-stepping kernel.
    """
    if d.M_lin is not None:
        xn = d.M_lin @ np.concatenate((x, w0, w1 - w0, u))
    else:
        xn = _advance(x, w0, w1, u, d.Phi, d.P0, d.P1, d.Pu, d.Pf, d.S, d.Gf, d.F0, d.v_eps, d.n_sub)
    if not math.isfinite(float(xn.sum())):
        raise ModelError('train state became non-finite')
    return xn


def run_block(d: Discrete, x0, W, U):
    """States at every sample for inputs W (N, nw) and held inputs U (N, nu)."""
    x0 = np.ascontiguousarray(x0, dtype=float)
    W = np.ascontiguousarray(W, dtype=float)
    U = np.ascontiguousarray(U, dtype=float)
    if len(d.F0) == 0 and d.n_sub == 1:
        X = _run_block_linear(x0, W, U, d.Phi, d.P0, d.P1, d.Pu)
    else:
        X = _run_block(x0, W, U, d.Phi, d.P0, d.P1, d.Pu, d.Pf, d.S, d.Gf, d.F0, d.v_eps, d.n_sub)
    if not np.all(np.isfinite(X)):
        raise ModelError('train state became non-finite')
    return X
