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
* ``friction``: smoothed Coulomb ``f = -F0 tanh(v_rel / v_eps)`` (the friction wedges of
  the track-following freight model);
* ``stick_slip``: a stiffness k in series with a Coulomb slider of limit F (a Jenkins
  element: the friction wedges, centre plate and side bearers of the creep freight model).
  Its slider position s is a state (after q, q' in the state vector): the element force is
  -k (g q - s) while it sticks (|k (g q - s)| < F) and -F sign(g q - s) while it slides.
  The whole element is in the nonlinear part: while it slides the force F is held (the
  exact Coulomb force), while it sticks the force held over a sub-step is the spring at
  the mean of the start and end displacements (-k ((z0 + z_end)/2 - s), the trapezoidal
  rule: a stuck element is a spring without numerical damping or growth at any k h^2/m;
  keeping k in the exact linear part instead lets the held slip correction pump energy,
  (k h^2 / 2m) per sub-step). After every sub-step the slider is return-mapped: if
  |k (g q - s)| > F then s = g q - sign F / k (the element never carries more than F at a
  sample). ``linear_modes``-type analyses add k g g^T to K (all elements stuck);
* ``wheelrail``: the wheel-rail contact of a wheelset with lateral and yaw freedom
  (:mod:`admt_ros.models.wheelrail`): Kalker's linear creep forces at the running speed,
  the gravitational stiffness, the load-change term of the tread contact angle and the
  cant force are linear and go into K, C, B0, B1; the saturation of the creep forces
  (Shen-Hedrick-Elkins) and the flange contact are a nonlinear correction held over a
  sub-step and treated linearly implicitly like the friction (one kernel for both,
  ``_nl_period``).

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
import sys
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import expm

from ..core.interfaces import ModelError
from ..core.jit import njit
from ..core.memo import LRU, array_key
from .wheelrail import contact_forces

DOF6 = ('x', 'y', 'z', 'roll', 'pitch', 'yaw')
AXES = {'x': 0, 'y': 1, 'z': 2}
#: longest sub-step with friction elements [s]
FRICTION_H = 5e-4
#: longest sub-step with wheel-rail contacts [s] (convergence table in docs/train.md)
WHEELRAIL_H = 5e-4
#: exact discretisations per process, keyed on the continuous system and dt (core.memo)
_DISCRETE = LRU('train_discretisation', 16)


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
    f0: float = 0.0          # friction: F0; stick_slip: the slip limit F
    wr: 'WheelRailContact | None' = None


@dataclass
class WheelRailContact:
    """Parameters of the wheel-rail contact of one wheelset (SI units, forces per wheel)."""

    speed: float                 # running speed V [m/s]
    r0: float                    # rolling radius [m]
    b: float                     # half the lateral distance of the contact points [m]
    conicity: float              # equivalent conicity lambda
    axle_load: float             # static vertical load W of the wheelset on the rails [N]
    f11: float                   # Kalker longitudinal creep coefficient of one wheel [N]
    f22: float                   # Kalker lateral creep coefficient of one wheel [N]
    mu: float                    # wheel-rail friction coefficient (saturation)
    clearance: float             # flange clearance (lateral play to flange contact) [m]
    k_flange: float              # flange (rail lateral) stiffness [N/m]
    c_flange: float              # flange (rail lateral) damping [N s/m]
    law: int = 1                 # wheelrail.LAW_LINEAR | LAW_SHE
    tread_angle: float = 0.0     # contact angle of the tread delta0 [rad]
    h_align: np.ndarray | None = None    # w -> alignment y_t at this wheelset
    h_cross: np.ndarray | None = None    # w -> cross-level at this wheelset
    rails: tuple = ()            # the vertical rail Elements (left, right): dynamic wheel loads
    gravity: bool = True         # gravitational stiffness W epsilon / b
    epsilon: float | None = None  # contact-angle parameter (delta_l - delta_r = 2 eps y / b); None: = conicity

    def contact_angle_slope(self) -> float:
        """Wickens' contact-angle parameter epsilon (the conicity when not given: coned
        wheels on knife-edge rails, where the wheelset's roll lambda y / b tilts the normals)."""
        return self.conicity if self.epsilon is None else float(self.epsilon)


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

    def stick_slip(self, a, pa, b, pb, axis, k, f0, label=''):
        """Stiffness k [N/m] in series with a Coulomb slider of limit f0 [N] along ``axis``."""
        if not (k > 0 and f0 >= 0):
            raise ValueError(f'{label or "stick_slip"}: needs k > 0 and a slip limit >= 0 (got k={k!r}, F={f0!r})')
        self.elements.append(Element('stick_slip', label, (a, pa, b, pb, axis), float(k), f0=float(f0)))

    def stick_slip_arrays(self):
        """Rows g (n_ss, n), stiffnesses k and slip limits F of the stick-slip elements."""
        els = [e for e in self.elements if e.kind == 'stick_slip']
        G = np.array([self.row(e) for e in els]) if els else np.zeros((0, self.n))
        return G, np.array([e.k for e in els], float), np.array([e.f0 for e in els], float), [e.label for e in els]

    def wheelrail(self, ws, x, contact: WheelRailContact, label=''):
        """Wheel-rail contact of wheelset ``ws`` (a body with y and yaw) at track position x."""
        if 'y' not in ws.dofs or 'yaw' not in ws.dofs:
            raise ValueError(f'{ws.name}: a wheel-rail contact needs the y and yaw coordinates')
        self.elements.append(Element('wheelrail', label or f'{ws.name}_wheelrail',
                                     (None, (x, 0.0, 0.0), ws, (x, 0.0, 0.0), 'y'), wr=contact))

    def wheelrail_rows(self, e: 'Element'):
        """Rows of a wheel-rail contact: lateral displacement of the wheelset centre at rail
        level gy, longitudinal displacement of the left / right contact gxl, gxr, yaw gpsi."""
        ws, (x, _, _) = e.ends[2], e.ends[3]
        b = e.wr.b
        gy = self.point_jacobian(ws, (x, 0.0, 0.0))[1]
        gxl = self.point_jacobian(ws, (x, b, 0.0))[0]
        gxr = self.point_jacobian(ws, (x, -b, 0.0))[0]
        if not np.allclose(gxl, -gxr):
            raise ValueError(f'{ws.name}: the contact points must move longitudinally by -+ b yaw only')
        return gy, gxl, gxr, (gxr - gxl) / (2.0 * b)

    def _wheelrail_linear(self, e, K, C, B0, B1):
        """Kalker's linear creep forces, gravitational stiffness, cant and tread load terms."""
        c = e.wr
        gy, gxl, gxr, gpsi = self.wheelrail_rows(e)
        nw = self.nw
        ha = np.zeros(nw) if c.h_align is None else np.asarray(c.h_align, float)
        hc = np.zeros(nw) if c.h_cross is None else np.asarray(c.h_cross, float)
        V, lam, r0, b, W = c.speed, c.conicity, c.r0, c.b, c.axle_load
        kx = c.f11 * lam / r0
        # F_x,left = -f11 (gxl q'/V - lam/r0 (gy q - ha w)), F_x,right = -f11 (gxr q'/V + lam/r0 (...))
        C += c.f11 / V * (np.outer(gxl, gxl) + np.outer(gxr, gxr))
        K += -kx * np.outer(gxl, gy) + kx * np.outer(gxr, gy)
        B0 += -kx * np.outer(gxl, ha) + kx * np.outer(gxr, ha)
        # F_y (both wheels) = -2 f22 (gy q'/V - psi)
        C += 2.0 * c.f22 / V * np.outer(gy, gy)
        K += -2.0 * c.f22 * np.outer(gy, gpsi)
        if c.gravity:                       # -W eps / b (gy q - ha w); eps = lam: coned wheels, knife-edge rails
            kg = W * c.contact_angle_slope() / b
            K += kg * np.outer(gy, gy)
            B0 += kg * np.outer(gy, ha)
        B0 += -W / (2.0 * b) * np.outer(gy, hc)      # weight on the canted rails
        if c.rails and c.tread_angle:
            t0 = math.tan(c.tread_angle)    # -(dQ_left - dQ_right) tan(delta0)
            el, er = c.rails
            gl, gr = self.row(el), self.row(er)
            K += -t0 * el.k * np.outer(gy, gl - gr)
            C += -t0 * el.c * np.outer(gy, gl - gr)
            B0 += -t0 * el.k * np.outer(gy, el.h - er.h)
            B1 += -t0 * el.c * np.outer(gy, el.h - er.h)

    def wheelrail_system(self):
        """The nonlinear part of the wheel-rail contacts (None without contacts).

        Per contact 4 implicit channels z = G x + H0 w + H1 w' (x = [q, q']): xi (left-wheel
        longitudinal creepage), eta (lateral creepage), y (lateral displacement relative to
        the rail), y' ; 2 load channels (dynamic wheel loads left, right); 4 forces
        [Fx left, Fx right, Fy, flange] acting along the columns of Bn (n x 4 per contact).
        """
        els = [e for e in self.elements if e.kind == 'wheelrail']
        if not els:
            return None
        n, nw = self.n, self.nw
        Gi, Hi0, Hi1, Gq, Hq0, Hq1, Bn, par = [], [], [], [], [], [], [], []
        zn, zw = np.zeros(n), np.zeros(nw)
        for e in els:
            c = e.wr
            gy, gxl, gxr, gpsi = self.wheelrail_rows(e)
            ha = zw if c.h_align is None else np.asarray(c.h_align, float)
            lr = c.conicity / c.r0
            Gi += [np.r_[-lr * gy, gxl / c.speed], np.r_[-gpsi, gy / c.speed], np.r_[gy, zn], np.r_[zn, gy]]
            Hi0 += [lr * ha, zw, -ha, zw]
            Hi1 += [zw, zw, zw, -ha]
            for el in (c.rails or (None, None)):
                if el is None:
                    Gq.append(np.zeros(2 * n))
                    Hq0.append(zw)
                    Hq1.append(zw)
                else:
                    g = self.row(el)
                    Gq.append(np.r_[-el.k * g, -el.c * g])
                    Hq0.append(el.k * el.h)
                    Hq1.append(el.c * el.h)
            Bn += [gxl, gxr, gy, gy]
            par.append([c.f11, c.f22, c.mu, 0.5 * c.axle_load, c.clearance, c.k_flange, c.c_flange, c.law])
        return dict(contacts=[e.wr for e in els], labels=[e.label for e in els],
                    Gi=np.array(Gi), Hi0=np.array(Hi0), Hi1=np.array(Hi1), Gq=np.array(Gq),
                    Hq0=np.array(Hq0), Hq1=np.array(Hq1), Bn=np.array(Bn).T, par=np.array(par, float))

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
        for e in self.elements:
            if e.kind == 'wheelrail':
                self._wheelrail_linear(e, K, C, B0, B1)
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
    # wheel-rail contacts (None without): forces [friction | 4 per contact] and channels
    Pall: np.ndarray | None = None    # G0 [Bf | Bn]
    Si: np.ndarray | None = None      # Gi Pall: end-of-sub-step channels per unit force
    Gi: np.ndarray | None = None      # implicit channels [friction v | xi, eta, y, y' per contact]
    Hi0: np.ndarray | None = None
    Hi1: np.ndarray | None = None
    Gq: np.ndarray | None = None      # dynamic wheel loads
    Hq0: np.ndarray | None = None
    Hq1: np.ndarray | None = None
    par: np.ndarray | None = None
    Kss: np.ndarray | None = None     # stick-slip stiffnesses and slip limits (their sliders are states)
    Fss: np.ndarray | None = None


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
        self.wr = mbs.wheelrail_system()
        if self.wr is not None:
            self.Bn = lift(self.wr['Bn'])
        Gs, self.Kss, self.Fss, self.ss_labels = mbs.stick_slip_arrays()
        self.nss = len(self.Kss)
        self.Bs = lift(Gs.T)                                       # correction force along g
        self.Gs = np.hstack([Gs, np.zeros((self.nss, n))])        # relative displacement g q
        self.nx = 2 * n + self.nss                                 # state: [q, q', sliders]
        # smallest reduced mass seen by each friction element: 1 / (g M^-1 g)
        self.friction_mred = np.array([1.0 / (g @ Minv @ g) for g in Gf]) if len(Gf) else np.zeros(0)
        self._cache: dict = {}

    def n_sub_for(self, dt: float) -> int:
        """Sub-steps per control period: 1 for a linear model, else h <= FRICTION_H
        (friction) and h <= WHEELRAIL_H (wheel-rail contacts)."""
        hmax = math.inf
        if len(self.F0) or self.nss:
            hmax = FRICTION_H
        if self.wr is not None:
            hmax = min(hmax, WHEELRAIL_H)
        if math.isinf(hmax):
            return 1
        return max(1, int(np.ceil(dt / hmax - 1e-9)))

    def discretise(self, dt: float) -> Discrete:
        key = round(dt * 1e9)
        if key in self._cache:
            return self._cache[key]
        # the same system (e.g. the same vehicle at another speed) in this process: reuse its
        # matrix exponential (core.memo). The key is everything the Discrete is made of: the
        # linear matrices, the friction and wheel-rail contact arrays, v_eps, dt, the sub-steps.
        d = self._cache[key] = _DISCRETE.get(self._content_key(dt), lambda: self._discretise(dt))
        return d

    def _content_key(self, dt: float):
        arrays = [self.A, self.B0, self.B1, self.Bu, self.Bf, self.Gf, self.F0, self.Bs, self.Gs, self.Kss, self.Fss]
        extra = []
        if self.wr is not None:
            arrays.append(self.Bn)
            with np.printoptions(threshold=sys.maxsize, floatmode='unique'):   # repr: every digit of every element
                for k in sorted(self.wr):
                    v = self.wr[k]
                    if isinstance(v, np.ndarray):
                        arrays.append(v)
                    else:
                        extra.append((k, repr(v)))
        return (array_key(*arrays), tuple(extra), self.v_eps, round(dt * 1e9), self.n_sub_for(dt))

    def _discretise(self, dt: float) -> Discrete:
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
        if self.wr is not None or len(self.F0) or self.nss:
            # nonlinear elements (friction, wheel-rail contacts): one kernel, _nl_period.
            # NB: the contacts' parameters (mu, creep law, clearance...) are only here, not in
            # A: a cache of Discrete objects must key on Bn and self.wr's arrays too (test:
            # test_nonlinear_contact_parameters_reach_the_integrator)
            nw, N2 = self.B0.shape[1], 2 * self.n
            wr = self.wr or dict(Gi=np.zeros((0, N2)), Hi0=np.zeros((0, nw)), Hi1=np.zeros((0, nw)),
                                 Gq=np.zeros((0, N2)), Hq0=np.zeros((0, nw)), Hq1=np.zeros((0, nw)),
                                 par=np.zeros((0, 8)))
            Bn = self.Bn if self.wr is not None else np.zeros((N2, 0))
            Pall = np.ascontiguousarray(np.hstack([Pf, G0 @ self.Bs, G0 @ Bn]))
            Gi = np.ascontiguousarray(np.vstack([self.Gf, self.Gs, wr['Gi']]))
            zw = np.zeros((len(self.F0) + self.nss, nw))
            d.Kss, d.Fss = np.ascontiguousarray(self.Kss), np.ascontiguousarray(self.Fss)
            d.Pall, d.Gi, d.Si = Pall, Gi, np.ascontiguousarray(Gi @ Pall)
            d.Hi0 = np.ascontiguousarray(np.vstack([zw, wr['Hi0']]))
            d.Hi1 = np.ascontiguousarray(np.vstack([zw, wr['Hi1']]))
            d.Gq, d.Hq0, d.Hq1 = (np.ascontiguousarray(wr[k]) for k in ('Gq', 'Hq0', 'Hq1'))
            d.par = np.ascontiguousarray(wr['par'])
        elif n_sub == 1:
            d.M_lin = np.ascontiguousarray(np.hstack([d.Phi, d.P0, d.P1, d.Pu]))
        return d

    def channels(self, X, W, Wdot):
        """Wheel-rail channels at states X (..., 2n) and inputs W, W' (..., nw):
        Z (..., n_contacts, 4) = [xi, eta, y, y'] and dQ (..., n_contacts, 2) dynamic loads."""
        wr = self.wr
        X = np.asarray(X, float)[..., :2 * self.n]
        Z = X @ wr['Gi'].T + W @ wr['Hi0'].T + Wdot @ wr['Hi1'].T
        dQ = X @ wr['Gq'].T + W @ wr['Hq0'].T + Wdot @ wr['Hq1'].T
        nc = len(wr['contacts'])
        return Z.reshape(Z.shape[:-1] + (nc, 4)), dQ.reshape(dQ.shape[:-1] + (nc, 2))

    def stick_slip_forces(self, X):
        """Force of every stick-slip element k (g q - s) at states X (..., nx): the force the
        element exerts on its body a along +axis (on b: minus it); |f| <= F at every sample."""
        X = np.asarray(X, float)
        n2 = 2 * self.n
        return (X[..., :n2] @ self.Gs.T - X[..., n2:n2 + self.nss]) * self.Kss

    def state_matrix(self):
        """The continuous linear state matrix A (creep linearised, flange open)."""
        return self.A

    def modes(self):
        """Undamped natural frequencies [Hz] and mode shapes of the coordinates."""
        from scipy.linalg import eigh
        w2, V = eigh(self.K, self.M)
        return np.sqrt(np.clip(w2, 0, None)) / (2 * np.pi), V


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
def _nl_work(nx, nw, nF, nwr):
    return (np.empty(nx), np.empty(nw), np.empty(nw), np.empty(nw), np.empty(nF), np.empty(nF), np.empty(nF),
            np.zeros((nF, 4)), np.empty(2 * nwr), np.empty(4), np.empty((4, 4)), np.empty(6), np.empty((nF, nF)),
            np.empty(nF), np.zeros(nF))


@njit(cache=True)
def _channels_into(G, H0, H1, x, w, wd, out):
    """out = G x + H0 w + H1 wd, row by row (the channel maps of ``_nl_period``)."""
    for m in range(out.shape[0]):
        acc = 0.0
        for j in range(x.shape[0]):
            acc += G[m, j] * x[j]
        for j in range(w.shape[0]):
            acc += H0[m, j] * w[j] + H1[m, j] * wd[j]
        out[m] = acc


@njit(cache=True)
def _nl_period(xc, w0, w1, u, dt, Phi, P0, P1, Pu, Pall, Si, Gi, Hi0, Hi1, Gq, Hq0, Hq1, F0, v_eps, Kss, Fss, par,
               n_sub, xn, wa, wb, wd, z0, zp, f, Jb, dq, fo, Jc, wheel, A, r, mode):
    """One control period with friction and stick-slip elements and wheel-rail contacts (in
    place on xc = [q, q', sliders]).

    Per sub-step: channels z0 (friction relative velocities; stick-slip relative
    displacements; creepages, lateral displacement and rate of every contact) and the
    dynamic wheel loads at the start; the forces f(z0) (friction; stick-slip corrections;
    creep-saturation and flange corrections) held over the sub-step with the exact linear
    propagation; then linearly implicit: f_new = f + J (z_end - z0), z_end = z_pred + Si df,
    i.e. (I - J Si) df = J (z_pred - z0). J is block diagonal (1 x 1 per friction and
    stick-slip element, 4 x 4 per contact; the loads are held): Jb[m] holds row m of its
    block, starting at column blk0(m). A stuck stick-slip element whose force at the end of
    the sub-step would pass its limit slides over that sub-step (the sub-step is redone with
    it at -F sign; up to 3 times). Last, the return mapping of the sliders.
    """
    nx = Phi.shape[0]
    nh = nx // 2
    nw = w0.shape[0]
    nu = u.shape[0]
    nfr = F0.shape[0]
    nss = Kss.shape[0]
    n1 = nfr + nss                       # 1 x 1 blocks
    nwr = par.shape[0]
    nF = n1 + 4 * nwr
    x = xc[:nx]
    for j in range(nw):
        wd[j] = (w1[j] - w0[j]) / dt
    for s in range(n_sub):
        a0 = s / n_sub
        a1 = (s + 1) / n_sub
        for j in range(nw):
            wa[j] = w0[j] + (w1[j] - w0[j]) * a0
            wb[j] = w0[j] + (w1[j] - w0[j]) * a1
        _channels_into(Gi, Hi0, Hi1, x, wa, wd, z0)
        _channels_into(Gq, Hq0, Hq1, x, wa, wd, dq)
        for m in range(nfr):
            th = np.tanh(z0[m] / v_eps)
            f[m] = -F0[m] * th
            Jb[m, 0] = -F0[m] / v_eps * (1.0 - th * th)
        for c in range(nwr):
            o = n1 + 4 * c
            contact_forces(z0[o], z0[o + 1], z0[o + 2], z0[o + 3], dq[2 * c], dq[2 * c + 1], par[c], fo, Jc, wheel)
            for i in range(4):
                f[o + i] = fo[i]
                for l in range(4):
                    Jb[o + i, l] = Jc[i, l]
        for j in range(nss):
            mode[j] = 0.0                 # 0: stuck or sliding from the state; +-1: forced to slide
        for it in range(4):
            for j in range(nss):
                m = nfr + j
                k = Kss[j]
                d = z0[m] - xc[nx + j]
                v = 0.0                   # relative velocity g q'
                for i in range(nh):
                    v += Gi[m, i] * x[nh + i]
                if mode[j] != 0.0:        # the stuck trial of this sub-step passed the limit
                    f[m] = -Fss[j] * mode[j]
                    Jb[m, 0] = 0.0
                elif k * abs(d) >= Fss[j] * (1.0 - 1e-9) and v * d >= 0.0:    # sliding: the Coulomb force
                    f[m] = -Fss[j] if d > 0.0 else Fss[j]
                    Jb[m, 0] = 0.0
                else:                     # stuck: -k (z - s) at the sub-step's mean z (trapezoidal)
                    f[m] = -k * d
                    Jb[m, 0] = -0.5 * k
            for i in range(nx):
                acc = 0.0
                for j in range(nx):
                    acc += Phi[i, j] * x[j]
                for j in range(nw):
                    acc += P0[i, j] * wa[j] + P1[i, j] * (wb[j] - wa[j])
                for j in range(nu):
                    acc += Pu[i, j] * u[j]
                for m in range(nF):
                    acc += Pall[i, m] * f[m]
                xn[i] = acc
            if nF > 0:
                _channels_into(Gi, Hi0, Hi1, xn, wb, wd, zp)
                for m in range(nF):
                    zp[m] -= z0[m]
                for m in range(nF):
                    if m < n1:
                        b0, bn = m, 1
                    else:
                        b0, bn = n1 + 4 * ((m - n1) // 4), 4
                    acc = 0.0
                    for l in range(bn):
                        acc += Jb[m, l] * zp[b0 + l]
                    r[m] = acc
                    for l in range(nF):
                        acc2 = 0.0
                        for k2 in range(bn):
                            acc2 += Jb[m, k2] * Si[b0 + k2, l]
                        A[m, l] = -acc2
                    A[m, m] += 1.0
                df = np.linalg.solve(A, r)
                for i in range(nx):
                    acc = 0.0
                    for m in range(nF):
                        acc += Pall[i, m] * df[m]
                    xn[i] += acc
            again = False                 # a stuck element whose end force passes F slides in this sub-step
            for j in range(nss):
                m = nfr + j
                if Jb[m, 0] != 0.0:
                    z = 0.0
                    for i in range(nh):
                        z += Gi[m, i] * xn[i]
                    fe = Kss[j] * (z - xc[nx + j])
                    if abs(fe) > Fss[j] * (1.0 + 1e-9):
                        mode[j] = 1.0 if fe > 0.0 else -1.0
                        again = True
            if not again:
                break
        for i in range(nx):
            x[i] = xn[i]
        for j in range(nss):              # return mapping of the sliders
            m = nfr + j
            z = 0.0
            for i in range(nh):
                z += Gi[m, i] * x[i]
            d = z - xc[nx + j]
            lim = Fss[j] / Kss[j]
            if d > lim:
                xc[nx + j] = z - lim
            elif d < -lim:
                xc[nx + j] = z + lim


@njit(cache=True)
def _advance_nl(x, w0, w1, u, dt, Phi, P0, P1, Pu, Pall, Si, Gi, Hi0, Hi1, Gq, Hq0, Hq1, F0, v_eps, Kss, Fss, par,
                n_sub):
    """One control period (the step path): see ``_nl_period``."""
    nF = F0.shape[0] + Kss.shape[0] + 4 * par.shape[0]
    xn, wa, wb, wd, z0, zp, f, Jb, dq, fo, Jc, wheel, A, r, mode = _nl_work(Phi.shape[0], w0.shape[0], nF, par.shape[0])
    xc = x.copy()
    _nl_period(xc, w0, w1, u, dt, Phi, P0, P1, Pu, Pall, Si, Gi, Hi0, Hi1, Gq, Hq0, Hq1, F0, v_eps, Kss, Fss, par,
               n_sub, xn, wa, wb, wd, z0, zp, f, Jb, dq, fo, Jc, wheel, A, r, mode)
    return xc


@njit(cache=True)
def _run_block_nl(x0, W, U, dt, Phi, P0, P1, Pu, Pall, Si, Gi, Hi0, Hi1, Gq, Hq0, Hq1, F0, v_eps, Kss, Fss, par,
                  n_sub):
    N = W.shape[0]
    X = np.empty((N, x0.shape[0]))
    X[0] = x0
    nF = F0.shape[0] + Kss.shape[0] + 4 * par.shape[0]
    xn, wa, wb, wd, z0, zp, f, Jb, dq, fo, Jc, wheel, A, r, mode = _nl_work(Phi.shape[0], W.shape[1], nF, par.shape[0])
    xc = x0.copy()
    for k in range(N - 1):
        _nl_period(xc, W[k], W[k + 1], U[k], dt, Phi, P0, P1, Pu, Pall, Si, Gi, Hi0, Hi1, Gq, Hq0, Hq1, F0, v_eps,
                   Kss, Fss, par, n_sub, xn, wa, wb, wd, z0, zp, f, Jb, dq, fo, Jc, wheel, A, r, mode)
        X[k + 1] = xc
        if not np.isfinite(xc[0]):
            return X[:k + 2]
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
    """One control period from state x = [q, q', sliders] (the step path).

    Friction-free models: one BLAS mat-vec with [Phi | P0 | P1 | Pu] (numba's per-call
    dispatch of 14 arrays costs more than the arithmetic here); otherwise the compiled
    sub-stepping kernel.
    """
    if d.M_lin is not None:
        xn = d.M_lin @ np.concatenate((x, w0, w1 - w0, u))
    else:
        xn = _advance_nl(x, w0, w1, u, d.dt, d.Phi, d.P0, d.P1, d.Pu, d.Pall, d.Si, d.Gi, d.Hi0, d.Hi1,
                         d.Gq, d.Hq0, d.Hq1, d.F0, d.v_eps, d.Kss, d.Fss, d.par, d.n_sub)
    if not math.isfinite(float(xn.sum())):
        raise ModelError('train state became non-finite')
    return xn


def run_block(d: Discrete, x0, W, U):
    """States [q, q', sliders] at every sample for inputs W (N, nw) and held inputs U (N, nu)."""
    x0 = np.ascontiguousarray(x0, dtype=float)
    W = np.ascontiguousarray(W, dtype=float)
    U = np.ascontiguousarray(U, dtype=float)
    if d.Pall is not None:
        X = _run_block_nl(x0, W, U, d.dt, d.Phi, d.P0, d.P1, d.Pu, d.Pall, d.Si, d.Gi, d.Hi0, d.Hi1,
                          d.Gq, d.Hq0, d.Hq1, d.F0, d.v_eps, d.Kss, d.Fss, d.par, d.n_sub)
    else:
        X = _run_block_linear(x0, W, U, d.Phi, d.P0, d.P1, d.Pu)
    if not np.all(np.isfinite(X)):
        raise ModelError('train state became non-finite')
    return X
