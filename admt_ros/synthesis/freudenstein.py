"""Freudenstein's equation for the planar four-bar function generator (pure numpy).

Notation of the synthesis paper (docs/fourbar_synthesis.md, Fig. 1): ground A0B0 = l1
along +x, input (crank) A0A = l2 at angle psi, coupler AB = l3, output (rocker) B0B = l4
at angle phi, all angles measured from +x at the fixed pivots.

* Eq. 9   ``k1 + k2 cos(phi) - k3 cos(psi) = cos(psi - phi)``
* Eq. 10  ``k1 = (l1^2 + l2^2 + l4^2 - l3^2) / (2 l2 l4)``, ``k2 = l1/l2``, ``k3 = l1/l4``
* Eqs. 11-13  tan-half-angle quadratic ``A T^2 + B T + C = 0`` in ``T = tan(phi/2)``
* Eq. 14  lengths from k with ``l1 = 1``
* Eq. 16  three precision points: a 3x3 linear system in (k1, k2, k3)

Lengths from Eq. 14 are *signed*: a negative l2 (or l4) is the same physical link
pointing the other way, i.e. a link of length |l2| at angle psi + pi.  Every function
here accepts signed lengths; :func:`physical` gives the positive-length linkage.

Also: Grashof classification and the branch / circuit defect check, done by tracing the
linkage through the input range (:func:`defect_check`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..core.params import ParameterError

# Table 1 of the paper (degrees).
PAPER_PSI_DEG = (100.0, 123.0, 141.0, 158.0, 188.0)
PAPER_PHI_DEG = (38.5, 61.0, 77.0, 90.5, 108.0)

# Tables 2-3 of the paper, as printed (psi0, phi0 in rad in Table 2, deg in Table 3).
PAPER_SOLUTIONS = {
    4: dict(k=(1.0797, -0.5083, -0.4497), psi0_rad=5.3558, phi0_rad=None,
            psi0_deg=306.86, phi0_deg=None, lengths=(1.0, -1.9673, 0.6072, -2.2236),
            aux=('k1', '-k2', '-k3-1', 'cos(psi0)')),
    5: dict(k=(1.1697, 0.9165, 0.8222), psi0_rad=2.4188, phi0_rad=3.3032,
            psi0_deg=138.58, phi0_deg=189.26, lengths=(1.0, 1.0911, 0.7518, 1.2162),
            aux=('-k1', '-k2', '-k3', '-sin(psi0)', '-cos(psi0)')),
}

TWO_PI = 2.0 * math.pi


class SynthesisError(RuntimeError):
    """The synthesis has no (converged) answer. ``str(err)`` is one line with the residual."""

    def __init__(self, message: str, residual: float | None = None):
        self.residual = residual
        super().__init__(message)


def wrap_pi(a):
    """Angle(s) wrapped to (-pi, pi]."""
    return np.pi - np.mod(np.pi - np.asarray(a, float), TWO_PI)


def wrap_2pi(a):
    """Angle(s) wrapped to [0, 2 pi)."""
    out = np.mod(np.asarray(a, float), TWO_PI)
    return np.where(out >= TWO_PI, 0.0, out)


# -- Eqs. 9, 10, 14 -----------------------------------------------------------------------
def residual(k, psi, phi):
    """Freudenstein residual ``k1 + k2 cos(phi) - k3 cos(psi) - cos(psi - phi)`` (Eq. 9)."""
    k1, k2, k3 = k
    psi = np.asarray(psi, float)
    phi = np.asarray(phi, float)
    return k1 + k2 * np.cos(phi) - k3 * np.cos(psi) - np.cos(psi - phi)


def k_from_lengths(lengths):
    """Eq. 10: (k1, k2, k3) from signed link lengths [l1, l2, l3, l4]."""
    l1, l2, l3, l4 = (float(v) for v in lengths)
    if l2 == 0 or l4 == 0:
        raise ParameterError('lengths', 'l2 and l4 must be non-zero')
    return ((l1 ** 2 + l2 ** 2 + l4 ** 2 - l3 ** 2) / (2 * l2 * l4), l1 / l2, l1 / l4)


def l3_squared(k, l1: float = 1.0) -> float:
    k1, k2, k3 = k
    l2, l4 = l1 / k2, l1 / k3
    return l1 ** 2 + l2 ** 2 + l4 ** 2 - 2.0 * k1 * l2 * l4


def lengths_from_k(k, l1: float = 1.0):
    """Eq. 14 (generalised to any l1): signed [l1, l2, l3, l4]; l3 is NaN if l3^2 < 0."""
    k1, k2, k3 = (float(v) for v in k)
    if k2 == 0 or k3 == 0:
        return [l1, math.inf, math.nan, math.inf]
    l3sq = l3_squared((k1, k2, k3), l1)
    return [l1, l1 / k2, math.sqrt(l3sq) if l3sq >= 0 else math.nan, l1 / k3]


def physical(lengths, psi0: float, phi0: float):
    """Positive-length linkage equal to a signed one: (|l|, psi0', phi0').

    A negative l2 is a crank of length |l2| at psi + pi (likewise l4 / phi)."""
    l1, l2, l3, l4 = lengths
    return ([abs(l1), abs(l2), abs(l3), abs(l4)],
            float(wrap_2pi(psi0 + (math.pi if l2 < 0 else 0.0))),
            float(wrap_2pi(phi0 + (math.pi if l4 < 0 else 0.0))))


# -- Eqs. 11-13: analysis -----------------------------------------------------------------
def quadratic_coefficients(k, psi):
    """Eq. 13: A, B, C of ``A T^2 + B T + C = 0``, T = tan(phi/2)."""
    k1, k2, k3 = k
    psi = np.asarray(psi, float)
    c = np.cos(psi)
    return (k1 - k2) + (1 - k3) * c, -2.0 * np.sin(psi), (k1 + k2) - (1 + k3) * c


def output_angles(k, psi):
    """Eq. 12: both output angles phi(psi) (rad), shape (..., 2); NaN where not assemblable."""
    A, B, C = quadratic_coefficients(k, psi)
    disc = B * B - 4 * A * C
    with np.errstate(invalid='ignore', divide='ignore'):
        sq = np.sqrt(np.where(disc >= 0, disc, np.nan))
        # phi = 2 atan(T) with T = (-B +- sq) / (2A), written as atan2 to survive A -> 0
        p1 = 2 * np.arctan2(-B + sq, 2 * A)
        p2 = 2 * np.arctan2(-B - sq, 2 * A)
    return np.stack([wrap_pi(p1), wrap_pi(p2)], axis=-1)


# -- Eq. 16: three precision points -------------------------------------------------------
def three_point(psi, phi):
    """Eq. 16: solve the 3x3 linear system for (k1, k2, k3); psi, phi in rad."""
    psi = np.asarray(psi, float)
    phi = np.asarray(phi, float)
    M = np.column_stack([np.ones(3), np.cos(phi), -np.cos(psi)])
    rhs = np.cos(psi - phi)
    cond = np.linalg.cond(M)
    if not np.isfinite(cond) or cond > 1e12:
        raise SynthesisError(f'three-point system (Eq. 16) is singular (condition number {cond:.3g}); '
                             'the precision points do not determine a linkage', residual=None)
    k = np.linalg.solve(M, rhs)
    return k, cond


# -- Grashof ------------------------------------------------------------------------------
def grashof(lengths) -> str:
    """Grashof type of the physical linkage (|lengths|), input = l2, output = l4."""
    l = [abs(float(v)) for v in lengths]
    if not all(math.isfinite(v) for v in l):
        return 'none (l3^2 < 0: no real linkage)'
    s, lmax = min(l), max(l)
    pq = sum(l) - s - lmax
    tol = 1e-9 * sum(l)
    if s + lmax > pq + tol:
        return 'non-Grashof (triple-rocker)'
    if abs(s + lmax - pq) <= tol:
        return 'change-point (s + l = p + q)'
    shortest = int(np.argmin(l))
    return {0: 'Grashof double-crank (drag link)', 1: 'Grashof crank-rocker',
            2: 'Grashof double-rocker', 3: 'Grashof rocker-crank'}[shortest]


# -- positions, branches, defect check ----------------------------------------------------
def _b_positions(lengths, psi, sigma):
    """Coupler-rocker joint B for input angles psi on assembly branch sigma (+1/-1).

    Returns (Bx, By, h2): h2 < 0 where the loop cannot close."""
    l1, l2, l3, l4 = lengths
    psi = np.asarray(psi, float)
    ax, ay = l2 * np.cos(psi), l2 * np.sin(psi)
    dx, dy = l1 - ax, -ay                      # A -> B0
    d = np.hypot(dx, dy)
    with np.errstate(invalid='ignore', divide='ignore'):
        a = (l3 * l3 - l4 * l4 + d * d) / (2 * d)
        h2 = l3 * l3 - a * a
        h = np.sqrt(np.maximum(h2, 0.0))
        ux, uy = dx / d, dy / d
    # sigma = +1: B to the left of A->B0 (cross(A->B0, A->B) > 0)
    bx = ax + a * ux - sigma * h * uy
    by = ay + a * uy + sigma * h * ux
    return bx, by, h2


def branch_sign(lengths, psi, phi):
    """Assembly branch of the configuration (psi, phi): sign of cross(A->B0, A->B)."""
    l1, l2, l3, l4 = lengths
    psi = np.asarray(psi, float)
    phi = np.asarray(phi, float)
    ax, ay = l2 * np.cos(psi), l2 * np.sin(psi)
    bx, by = l1 + l4 * np.cos(phi), l4 * np.sin(phi)
    cross = (l1 - ax) * (by - ay) - (-ay) * (bx - ax)
    return np.sign(cross)


def trace(lengths, psi, sigma):
    """Output angle phi(psi) (rad) on branch sigma; NaN where the loop cannot close."""
    l1, l2, l3, l4 = lengths
    bx, by, h2 = _b_positions(lengths, psi, sigma)
    phi = np.arctan2(by / l4, (bx - l1) / l4)
    return np.where(h2 >= -1e-12 * l3 * l3, phi, np.nan), h2


@dataclass
class DefectReport:
    defect_free: bool
    reason: str
    branch_signs: list = field(default_factory=list)
    trace_error_deg: list = field(default_factory=list)
    min_h2: float = math.nan

    @property
    def max_trace_error_deg(self) -> float:
        e = [v for v in self.trace_error_deg if v == v]
        return max(e) if e else math.nan


def defect_check(lengths, psi_abs, phi_abs, step_deg: float = 0.05) -> DefectReport:
    """Trace the linkage, driven by the input, through the precision points in order.

    The input moves from psi_1 to psi_2, ... to psi_n along the prescribed increments
    (no wrapping: Table 1 runs 100 -> 188 deg) in steps of at most ``step_deg``.  The
    linkage starts on the assembly branch of point 1 (the side of the line A -> B0 on
    which B lies) and is followed continuously.  It is defect-free if

    * the loop closes at every input angle on the way (no circuit defect: the input can
      actually turn through the range without disassembling the linkage), and
    * every precision point lies on the branch of point 1 (no branch defect: no point
      needs the other assembly mode, which the driven linkage can reach only through a
      toggle position).

    ``trace_error_deg`` is the distance between the traced output angle and the
    prescribed one at each point (the accuracy of the synthesis, seen as angles).
    """
    l3 = lengths[2]
    if not all(math.isfinite(float(v)) for v in lengths):
        return DefectReport(False, 'no real linkage (l3^2 < 0)')
    psi_abs = np.asarray(psi_abs, float)
    phi_abs = np.asarray(phi_abs, float)
    signs = branch_sign(lengths, psi_abs, phi_abs)
    sigma = signs[0] if signs[0] != 0 else 1.0
    pieces = []
    for i in range(len(psi_abs) - 1):
        a, b = psi_abs[i], psi_abs[i + 1]
        n = max(2, int(math.ceil(abs(math.degrees(b - a)) / step_deg)) + 1)
        pieces.append(np.linspace(a, b, n)[:-1] if i < len(psi_abs) - 2 else np.linspace(a, b, n))
    path = np.concatenate(pieces) if pieces else psi_abs
    phi_path, h2 = trace(lengths, path, sigma)
    min_h2 = float(np.min(h2) / (l3 * l3))
    phi_at, _ = trace(lengths, psi_abs, sigma)
    err = np.degrees(np.abs(wrap_pi(phi_at - phi_abs)))
    errs = [float(e) if np.isfinite(e) else math.nan for e in err]
    sgn = [int(v) for v in signs]
    bad = np.nonzero(~np.isfinite(phi_path))[0]
    if bad.size:
        where = math.degrees(path[bad[0]])
        seg = int(np.searchsorted(np.cumsum([len(p) for p in pieces]), bad[0], side='right')) + 1
        return DefectReport(False, f'circuit defect: the loop cannot close at psi = {where:.2f} deg '
                            f'(between points {seg} and {seg + 1})', sgn, errs, min_h2)
    off = [i + 1 for i, v in enumerate(sgn) if v != sigma]
    if off:
        return DefectReport(False, 'branch defect: point(s) ' + ', '.join(map(str, off))
                            + ' on the other assembly branch than point 1', sgn, errs, min_h2)
    return DefectReport(True, 'all points on one branch, loop closes over the whole input range',
                        sgn, errs, min_h2)


# -- a synthesised linkage ----------------------------------------------------------------
@dataclass
class Solution:
    """One synthesised linkage in the paper's convention (signed lengths, l1 = 1)."""

    points: int
    k: tuple
    psi0: float            # rad, 0 for three points
    phi0: float            # rad, 0 for three and four points
    dpsi: np.ndarray       # prescribed input angles (rad), Table 1
    dphi: np.ndarray       # prescribed output angles (rad)
    method: str = ''
    info: dict = field(default_factory=dict)

    def __post_init__(self):
        self.k = tuple(float(v) for v in self.k)
        self.psi0 = float(self.psi0)
        self.phi0 = float(self.phi0)
        self.dpsi = np.asarray(self.dpsi, float)
        self.dphi = np.asarray(self.dphi, float)
        self.lengths = lengths_from_k(self.k)
        self.psi_abs = self.dpsi + self.psi0
        self.phi_abs = self.dphi + self.phi0
        self.residuals = residual(self.k, self.psi_abs, self.phi_abs)
        self.max_residual = float(np.max(np.abs(self.residuals)))
        self.grashof = grashof(self.lengths)
        self.defect = defect_check(self.lengths, self.psi_abs, self.phi_abs)
        self.physical = physical(self.lengths, self.psi0, self.phi0) \
            if all(math.isfinite(v) for v in self.lengths) else None

    @property
    def defect_free(self) -> bool:
        return self.defect.defect_free

    def canonical_key(self, decimals: int = 6):
        """Key identifying the physical linkage (positive lengths, angle offsets mod 360)."""
        if self.physical is None:
            return ('complex',) + tuple(np.round(self.k, decimals))
        lens, p0, f0 = self.physical
        ang = [round(math.degrees(p0), decimals - 2) % 360.0, round(math.degrees(f0), decimals - 2) % 360.0]
        return tuple(np.round(lens, decimals)) + tuple(ang)

    def to_dict(self) -> dict:
        def num(v):
            v = float(v)
            return v if math.isfinite(v) else None
        d = {
            'points': self.points,
            'method': self.method,
            'k1': self.k[0], 'k2': self.k[1], 'k3': self.k[2],
            'psi0_rad': self.psi0, 'phi0_rad': self.phi0,
            'psi0_deg': float(math.degrees(wrap_2pi(self.psi0))),
            'phi0_deg': float(math.degrees(wrap_2pi(self.phi0))),
            'lengths': [num(v) for v in self.lengths],
            'residuals': [float(r) for r in self.residuals],
            'max_abs_residual': self.max_residual,
            'grashof': self.grashof,
            'defect_free': bool(self.defect_free),
            'defect': self.defect.reason,
            'branch_signs': [int(s) for s in self.defect.branch_signs],
            'trace_error_deg': [num(e) for e in self.defect.trace_error_deg],
            'max_trace_error_deg': num(self.defect.max_trace_error_deg),
            'psi_deg': [float(math.degrees(v)) for v in self.psi_abs],
            'phi_deg': [float(math.degrees(v)) for v in self.phi_abs],
        }
        if self.physical is not None:
            lens, p0, f0 = self.physical
            d['physical'] = {'lengths': lens, 'psi0_deg': math.degrees(p0), 'phi0_deg': math.degrees(f0)}
        else:
            d['physical'] = None
        d.update({k: v for k, v in self.info.items() if k not in d})
        return d


def solve_three(psi, phi) -> Solution:
    """Three precision points (Eq. 16), psi and phi in rad (no offsets: psi0 = phi0 = 0)."""
    k, cond = three_point(psi, phi)
    return Solution(3, k, 0.0, 0.0, psi, phi, method='linear (Eq. 16)', info={'condition_number': float(cond)})


def paper_solution(n: int) -> Solution:
    """The paper's printed solution (Tables 2-3) for n = 4 or 5 points of Table 1."""
    p = PAPER_SOLUTIONS[n]
    psi = np.radians(PAPER_PSI_DEG[:n])
    phi = np.radians(PAPER_PHI_DEG[:n])
    return Solution(n, p['k'], p['psi0_rad'], p['phi0_rad'] or 0.0, psi, phi, method='paper (Tables 2-3)',
                    info={'printed_lengths': list(p['lengths']), 'printed_psi0_deg': p['psi0_deg'],
                          'printed_phi0_deg': p['phi0_deg'], 'aux': list(p['aux'])})
