"""Four-bar linkage with ideal, clearance and compliant joints (pure; numba hot path).

NOTE FOR THE SYNTHESIS ENGINEER (four-bar plant configs from a synthesised linkage):
the geometry parameters are ``lengths`` = [l1, l2, l3, l4] in metres with l1 = ground
(O2 at the origin, O4 at (l1, 0)), l2 = crank (input, theta2), l3 = coupler (theta3),
l4 = rocker / follower (theta4); ``masses`` = [m2, m3, m4] kg; ``branch`` = +1 / -1 picks
the assembly (+1: the coupler-rocker joint on the left of the vector B -> O4, i.e. above
the ground line for the default data); the crank motion is theta2 = Theta cos(w t) + theta02
with ``amplitude_deg`` (Theta, degrees), ``theta0`` (theta02, rad) and ``crank_speed_rpm``.
Write them under ``fourbar_plant: ros__parameters:`` (see config/fourbar.yaml).

Model (docs/fourbar.md has the derivation and the paper's oddities):

* ``ideal``: 1 DOF, loop closure (Eq. 15), velocities and accelerations by the linear
  velocity / acceleration loop equations (Eqs. 16-17), crank moment by virtual work.
* ``clearance``: revolute clearance joint between coupler and rocker (Fig. 4); theta3 and
  theta4 are free, coupled only by the contact force (Eqs. 11-12 re-derived by Lagrange,
  crank moment Eq. 13 by Newton-Euler on the crank). Contact: delta = |e| - c (Eq. 1),
  F = K delta^n (1 + 3 (1 - ce^2)/4 * delta_dot / delta_dot(-)) (Eqs. 2-6, Lankarani-
  Nikravesh), the impact velocity captured at each located contact onset.
* ``clearance_compliant``: as ``clearance`` plus a torsional spring K1 (pseudo-rigid-body
  model of a compliant hinge, Eq. 10, Table 3) between crank and coupler (Eqs. 15-17).
* ``two_compliant``: ideal joints, springs K1 (crank-coupler) and K2 (coupler-rocker),
  1 DOF, crank moment by virtual work (Eq. 18). K2 = 0 gives the one-compliant linkage.

The crank is kinematically driven (Eq. 19) or follows a position command
(``drive: command``; ``command_field = 'position'``: the command is the crank angle to
reach at the end of the control period; the crank moves linearly over the period).

Gravity acts along -y of the mechanism plane (the mechanism stands vertically; markers are
drawn in the world x-y plane).
"""
from __future__ import annotations

import math

import numpy as np

from ..core.interfaces import MarkerSpec, ModelError, Output, PlantModel
from ..core.params import Param, ParameterError
from ..core.sim import dt_to_ns, t_of
from ..core.lazy import lazy_module

# the compiled kernels, imported on the first call (importing this module loads no numba)
core = lazy_module('admt_ros.models.fourbar_core')

CONFIGURATIONS = ('ideal', 'clearance', 'clearance_compliant', 'two_compliant')
MODES = ('free', 'impact', 'continuous')


class LoopClosureError(ParameterError, ModelError):
    """The link lengths cannot close the loop at a crank angle (names the angle)."""

    def __init__(self, theta2: float, d: float, l3: float, l4: float):
        self.theta2 = theta2
        super().__init__('lengths', f'cannot close the loop at crank angle theta2 = {math.degrees(theta2):.4f} deg '
                         f'({theta2:.6f} rad): |B - O4| = {d:.6g} m is outside [|l3 - l4|, l3 + l4] = '
                         f'[{abs(l3 - l4):.6g}, {l3 + l4:.6g}] m')


def hertz_stiffness(bearing_radius, journal_radius, youngs, poisson, geometry='conformal'):
    """Generalised Hertz stiffness K of Eq. 3 with the material parameters of Eq. 4.

    ``geometry='conformal'`` (journal inside the bearing, the physically right form for a
    revolute clearance joint): R = R_B R_J / (R_B - R_J); ``'external'`` is Eq. 3 as printed
    (two convex spheres): R = R_B R_J / (R_B + R_J).
    """
    sig = [(1.0 - nu ** 2) / E for E, nu in zip(youngs, poisson)]
    rb, rj = bearing_radius, journal_radius
    R = rb * rj / (rb - rj) if geometry == 'conformal' else rb * rj / (rb + rj)
    return 4.0 / (3.0 * (sig[0] + sig[1])) * math.sqrt(R)


def prbm_stiffness(E, width, thickness, curvature_radius, arc_angle):
    """Eq. 10: K = E I / L, L = 2 R dtheta, I = w t^3 / 12 (N m / rad)."""
    I = width * thickness ** 3 / 12.0
    return E * I / (2.0 * curvature_radius * arc_angle)


PARAMS = (
    Param('configuration', 'clearance', 'joint configuration', '', 'str', choices=CONFIGURATIONS),
    Param('lengths', [0.08, 0.01, 0.075, 0.055], '[l1 ground, l2 crank, l3 coupler, l4 rocker] (Table 1)',
          'm', 'float_array', min=0.0, exclusive_min=True, length=4),
    Param('masses', [1.405, 7.866, 6.407], '[m2, m3, m4] (Table 1)', 'kg', 'float_array', min=0.0,
          exclusive_min=True, length=3),
    Param('com_ratios', [0.5, 0.5, 0.5], 'centre of mass at a_i l_i along link i (Table 1 a)', '',
          'float_array', min=0.0, max=1.0, length=3),
    Param('inertia_model', 'slender_rod', "'slender_rod': I_G = m l^2 / 12 (Table 1 gives none); "
          "'given': use inertias", '', 'str', choices=('slender_rod', 'given')),
    Param('inertias', [1.170833e-05, 3.687188e-03, 1.615097e-03], 'centroidal inertias [I2, I3, I4] (inertia_model: given)',
          'kg m^2', 'float_array', min=0.0, length=3),
    Param('gravity', 9.81, 'gravity along -y of the mechanism plane', 'm/s^2', min=0.0),
    Param('branch', 1, 'assembly: +1 coupler-rocker joint left of B->O4, -1 right', '', 'int', choices=(1, -1)),
    Param('bearing_radius', 0.001, 'bearing radius R_B (Table 2)', 'm', min=0.0, exclusive_min=True),
    Param('clearance', 0.0005, 'radial clearance c = R_B - R_J (Table 2)', 'm', min=0.0, exclusive_min=True),
    Param('restitution', 0.9, 'restitution coefficient c_e (Table 2)', '', min=0.0, max=1.0),
    Param('youngs_modulus', [207e9, 207e9], '[journal, bearing] Young modulus (Table 2)', 'Pa', 'float_array',
          min=0.0, exclusive_min=True, length=2),
    Param('poisson', [0.5, 0.5], '[journal, bearing] Poisson ratio (Table 2 prints 0.5)', '', 'float_array',
          min=0.0, max=0.5, length=2),
    Param('contact_geometry', 'conformal', "Eq. 3 radius: 'conformal' R_B R_J/(R_B-R_J) or 'external' "
          'R_B R_J/(R_B+R_J) as printed', '', 'str', choices=('conformal', 'external')),
    Param('contact_stiffness', 0.0, 'Hertz stiffness K; 0 = from the materials (Eqs. 3-4)', 'N/m^1.5', min=0.0),
    Param('contact_exponent', 1.5, 'Hertz exponent n', '', min=1.0, max=3.0),
    Param('min_impact_velocity', 1e-4, 'floor on delta_dot(-) in the damping term (grazing contacts)', 'm/s',
          min=0.0, exclusive_min=True),
    Param('continuous_contact_time', 5e-3, 'a contact lasting longer than this is continuous contact', 's',
          min=0.0, exclusive_min=True),
    Param('compliant_stiffness', 4.05, 'K1 torsional stiffness of the compliant joint crank-coupler (Table 3)',
          'N m/rad', min=0.0),
    Param('compliant_stiffness_2', 4.05, 'K2 coupler-rocker (two_compliant only; 0 = one compliant joint)',
          'N m/rad', min=0.0),
    Param('compliant_from_geometry', False, 'compute K1 (and K2) from Eq. 10 with the compliant_* geometry',
          '', 'bool'),
    Param('compliant_youngs', 207e9, 'compliant hinge Young modulus (Table 3)', 'Pa', min=0.0, exclusive_min=True),
    Param('compliant_width', 0.01, 'hinge width w (Table 3)', 'm', min=0.0, exclusive_min=True),
    Param('compliant_thickness', 0.001, 'hinge thickness t (Table 3)', 'm', min=0.0, exclusive_min=True),
    Param('compliant_radius', 0.1981, 'hinge curvature radius R (Table 3)', 'm', min=0.0, exclusive_min=True),
    Param('compliant_arc_angle', 0.10750, 'hinge arc angle dtheta (not in Table 3; 0.1075 rad gives K = 4.05)',
          'rad', min=0.0, exclusive_min=True),
    Param('drive', 'profile', "'profile': theta2 = Theta cos(w t) + theta02 (Eq. 19); 'command': crank angle "
          'from the position command', '', 'str', choices=('profile', 'command')),
    Param('amplitude_deg', 441.0, 'Theta (Eq. 19; the printed 441 pi/180 rad, see docs/fourbar.md)', 'deg', min=0.0),
    Param('theta0', 2.1, 'theta02, crank angle offset (Eq. 19)', 'rad'),
    Param('crank_speed_rpm', 70.0, 'crank oscillation frequency w', 'rpm', min=0.0, exclusive_min=True),
    Param('rtol', 1e-8, 'relative tolerance of the adaptive integrator', '', min=1e-14, max=1e-2),
    Param('atol', 1e-10, 'absolute tolerance (rad, rad/s)', '', min=1e-16, max=1e-2),
    Param('max_substep', 1e-3, 'largest internal step', 's', min=0.0, exclusive_min=True),
    Param('marker_exaggeration', 10.0, 'scale of the clearance drawing in the markers (10: the 0.5 mm clearance '
          'drawn as 5 mm beside the 80 mm ground link)', '', min=1.0),
)


# the clearance journal's colour by contact mode (free flight, impact, continuous contact): cyan
# free flight, so that it does not read as the green rocker
JOURNAL_COLOURS = ((0.1, 0.7, 0.85, 1.0), (0.9, 0.1, 0.1, 1.0), (0.9, 0.6, 0.1, 1.0))

class FourBarPlant(PlantModel):
    """The four-bar linkage of the clearance/compliant paper (see module docstring)."""

    kind = 'fourbar'
    PARAMS = PARAMS
    joint_names = ('crank', 'coupler', 'rocker')
    input_names = ('crank',)
    MASS_PARAMS = ('masses',)
    default_dt = 1e-3
    command_field = 'effort'

    def __init__(self, **params):
        super().__init__(**params)
        P = self.params
        self._last_eval = None          # evaluate's last (t, x) and result
        self.configuration = P['configuration']
        self.has_clearance = self.configuration in ('clearance', 'clearance_compliant')
        self.command_mode = P['drive'] == 'command'
        if self.command_mode:
            self.command_field = 'position'
        l1, l2, l3, l4 = P['lengths']
        m = P['masses']
        if P['inertia_model'] == 'slender_rod':
            I = [m[i] * (l2, l3, l4)[i] ** 2 / 12.0 for i in range(3)]
        else:
            I = list(P['inertias'])
        c = P['clearance']
        if c >= P['bearing_radius']:
            raise ParameterError('clearance', f"must be < bearing_radius = {P['bearing_radius']:g} m (got {c:g})")
        self.journal_radius = P['bearing_radius'] - c
        if P['contact_stiffness'] > 0:
            K = P['contact_stiffness']
        else:
            K = hertz_stiffness(P['bearing_radius'], self.journal_radius, P['youngs_modulus'], P['poisson'],
                                P['contact_geometry'])
        self.hertz_K = K
        if P['compliant_from_geometry']:
            k1 = k2 = prbm_stiffness(P['compliant_youngs'], P['compliant_width'], P['compliant_thickness'],
                                     P['compliant_radius'], P['compliant_arc_angle'])
        else:
            k1, k2 = P['compliant_stiffness'], P['compliant_stiffness_2']
        if self.configuration in ('ideal', 'clearance'):
            k1 = k2 = 0.0
        elif self.configuration == 'clearance_compliant':
            k2 = 0.0
        self.k1, self.k2 = k1, k2
        self.omega = P['crank_speed_rpm'] * 2.0 * math.pi / 60.0
        self.Theta = math.radians(P['amplitude_deg'])
        self.lengths = (l1, l2, l3, l4)
        self.inertias = I
        # drive vector for the profile
        self._d_profile = np.array([0.0, self.Theta, self.omega, P['theta0'], 0.0, 0.0, 0.0])
        # refuse lengths that cannot close the loop anywhere on the crank's path
        th_init = self.crank_angle(0.0)
        if not self.command_mode:
            if self.Theta >= math.pi:
                angles = np.linspace(0.0, 2 * math.pi, 721)
            else:
                angles = P['theta0'] + self.Theta * np.cos(np.linspace(0.0, math.pi, 361))
            for a in angles:
                self.loop_closure(float(a))
        th3, th4 = self.loop_closure(th_init)
        self.phi0 = th3 - th_init
        self.psi0 = th4 - th3
        self.p = np.array([l1, l2, l3, l4, m[0], m[1], m[2], *P['com_ratios'], *I, P['gravity'], c, K,
                           P['contact_exponent'], 0.75 * (1.0 - P['restitution'] ** 2), P['min_impact_velocity'],
                           k1, self.phi0, k2, self.psi0, P['rtol'], P['atol'], P['max_substep'],
                           P['continuous_contact_time']], dtype=float)

    # ------------------------------------------------------------------ kinematics
    @property
    def needs_command(self) -> bool:
        """Only ``drive: command`` uses the command; with ``drive: profile`` the crank follows Eq. 19."""
        return self.command_mode

    def crank_angle(self, t: float) -> float:
        return self.Theta * math.cos(self.omega * t) + self.params['theta0']

    def crank_motion(self, t: float):
        th, w, a = core.crank(t, self._d_profile)
        return th, w, a

    def loop_closure(self, theta2: float):
        """(theta3, theta4) of the ideal linkage at crank angle theta2 (Eq. 15)."""
        l1, l2, l3, l4 = self.lengths
        bx, by = l2 * math.cos(theta2), l2 * math.sin(theta2)
        dx, dy = l1 - bx, -by
        dist = math.hypot(dx, dy)
        if dist > l3 + l4 or dist < abs(l3 - l4) or dist == 0.0:
            raise LoopClosureError(theta2, dist, l3, l4)
        a = (l3 * l3 - l4 * l4 + dist * dist) / (2.0 * dist)
        h = math.sqrt(max(l3 * l3 - a * a, 0.0))
        ux, uy = dx / dist, dy / dist
        s = self.params['branch']
        cx = bx + a * ux - s * h * uy
        cy = by + a * uy + s * h * ux
        return math.atan2(cy - by, cx - bx), math.atan2(cy, cx - l1)

    def kinematics(self, th2, w2, a2):
        """Ideal-joint positions, velocities and accelerations of coupler and rocker."""
        l1, l2, l3, l4 = self.lengths
        th3, th4 = self.loop_closure(th2)
        s2, c2 = math.sin(th2), math.cos(th2)
        s3, c3 = math.sin(th3), math.cos(th3)
        s4, c4 = math.sin(th4), math.cos(th4)
        det = l3 * l4 * math.sin(th3 - th4)
        if abs(det) < 1e-12 * l3 * l4:
            raise ModelError(f'singular (toggle) configuration at theta2 = {math.degrees(th2):.4f} deg')
        # A [x, y] = r with A = [[-l3 s3, l4 s4], [l3 c3, -l4 c4]] (the velocity loop's Jacobian),
        # by Cramer's rule in floats: three 2x2 solves per call, on every step of the ideal and
        # compliant linkages (numpy's solve and small arrays cost ten times as much)
        a11, a12, a21, a22 = -l3 * s3, l4 * s4, l3 * c3, -l4 * c4
        D = a11 * a22 - a12 * a21

        def solve(r0, r1):
            return (a22 * r0 - a12 * r1) / D, (a11 * r1 - a21 * r0) / D
        w3, w4 = solve(l2 * w2 * s2, -l2 * w2 * c2)
        ab0 = -l2 * a2 * s2 - l2 * w2 * w2 * c2
        ab1 = l2 * a2 * c2 - l2 * w2 * w2 * s2
        a3, a4 = solve(-ab0 + l3 * w3 * w3 * c3 - l4 * w4 * w4 * c4, -ab1 + l3 * w3 * w3 * s3 - l4 * w4 * w4 * s4)
        h3, h4 = solve(l2 * s2, -l2 * c2)
        return th3, th4, w3, w4, a3, a4, h3, h4

    def crank_moment_ideal(self, th2, w2, a2):
        """Crank moment of the 1-DOF linkages by virtual work (Eq. 18, springs K1, K2)."""
        l1, l2, l3, l4 = self.lengths
        m2, m3, m4 = self.params['masses']
        ar2, ar3, ar4 = self.params['com_ratios']
        I2, I3, I4 = self.inertias
        g = self.params['gravity']
        th3, th4, w3, w4, al3, al4, h3, h4 = self.kinematics(th2, w2, a2)
        # in floats: u(th) = (-sin th, cos th), r(th) = (cos th, sin th); G_i the centres of mass
        s2, c2, s3, c3, s4, c4 = math.sin(th2), math.cos(th2), math.sin(th3), math.cos(th3), math.sin(th4), math.cos(th4)
        aBx = l2 * a2 * -s2 - l2 * w2 * w2 * c2
        aBy = l2 * a2 * c2 - l2 * w2 * w2 * s2
        aG2x = ar2 * l2 * a2 * -s2 - ar2 * l2 * w2 * w2 * c2
        aG2y = ar2 * l2 * a2 * c2 - ar2 * l2 * w2 * w2 * s2
        aG3x = aBx + ar3 * l3 * al3 * -s3 - ar3 * l3 * w3 * w3 * c3
        aG3y = aBy + ar3 * l3 * al3 * c3 - ar3 * l3 * w3 * w3 * s3
        aG4x = ar4 * l4 * al4 * -s4 - ar4 * l4 * w4 * w4 * c4
        aG4y = ar4 * l4 * al4 * c4 - ar4 * l4 * w4 * w4 * s4
        J2x, J2y = ar2 * l2 * -s2, ar2 * l2 * c2
        J3x, J3y = l2 * -s2 + ar3 * l3 * h3 * -s3, l2 * c2 + ar3 * l3 * h3 * c3
        J4x, J4y = ar4 * l4 * h4 * -s4, ar4 * l4 * h4 * c4
        M = (m2 * (aG2x * J2x + (aG2y + g) * J2y) + I2 * a2 + m3 * (aG3x * J3x + (aG3y + g) * J3y) + I3 * al3 * h3
             + m4 * (aG4x * J4x + (aG4y + g) * J4y) + I4 * al4 * h4)
        M += self.k1 * ((th3 - th2) - self.phi0) * (h3 - 1.0) + self.k2 * ((th4 - th3) - self.psi0) * (h4 - h3)
        return float(M), (th3, th4, w3, w4, al3, al4)

    # ------------------------------------------------------------------ state
    def initial_state(self) -> np.ndarray:
        x = np.zeros(core.NX)
        th2, w2, a2 = self.crank_motion(0.0)
        th3, th4, w3, w4, al3, al4, _, _ = self.kinematics(th2, w2, a2)
        x[:6] = th2, th3, th4, w2, w3, w4
        x[10] = 1e-5
        x[18] = al4
        if not self.has_clearance:
            x[12] = abs(al4)
            x[17] = abs(al4)
        return x

    def _drive(self, t, x, u, dt):
        if not self.command_mode:
            return self._d_profile
        u = np.asarray(u, dtype=float)
        if u.shape != (1,) or not math.isfinite(u[0]):
            raise ModelError(f'crank position command must be one finite angle (got {u!r})')
        v = (u[0] - x[0]) / dt
        return np.array([1.0, 0.0, 0.0, 0.0, x[0], v, t])

    def step(self, t: float, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        d = self._drive(t, x, u, dt)
        if self.has_clearance:
            xn = core.advance(x, float(t), float(t + dt), self.p, d)
            if not np.all(np.isfinite(xn)):
                raise ModelError(f'non-finite state after t = {t:.6f} s (integration failed)')
            return xn
        xn = x.copy()
        th2, w2, a2 = core.crank(t + dt, d)
        if self.command_mode:
            w2 = d[5]
        th3, th4, w3, w4, al3, al4, _, _ = self.kinematics(th2, w2, a2)
        xn[:6] = th2, th3, th4, w2, w3, w4
        xn[12] = abs(al4)
        xn[17] = max(x[17], abs(al4))
        xn[18] = al4
        if not np.all(np.isfinite(xn)):
            raise ModelError(f'non-finite state after t = {t:.6f} s')
        return xn

    def measure(self, x):
        return x[0:3].copy(), x[3:6].copy()

    def _crank_acc(self, t, x):
        if self.command_mode:
            return 0.0
        return self.crank_motion(t)[2]

    def evaluate(self, t, x):
        """[F, delta, delta_dot, alpha3, alpha4, e_x, e_y, |e|, crank moment] at a sample
        (read-only). The last sample's is kept: a plant node asks for the same sample twice
        per step (the crank's effort in joint_states, then the outputs), and the clearance
        joint's evaluation is the step's costliest call after the step itself."""
        x = np.asarray(x, float)
        key = (float(t), x.tobytes())
        last = self._last_eval
        if last is not None and last[0] == key:
            return last[1]
        if self.has_clearance:
            d = self._d_profile if not self.command_mode else np.array([1.0, 0, 0, 0, x[0], x[3], t])
            ev = core.evaluate(float(t), x, self.p, d)
        else:
            M, (th3, th4, w3, w4, al3, al4) = self.crank_moment_ideal(x[0], x[3], self._crank_acc(t, x))
            ev = np.array([0.0, -self.params['clearance'], 0.0, al3, al4, 0.0, 0.0, 0.0, M])
        ev.flags.writeable = False
        self._last_eval = (key, ev)
        return ev

    def mode(self, t, x) -> int:
        if x[7] < 0.5:
            return 0
        return 1 if (t - x[9]) < self.params['continuous_contact_time'] else 2

    def applied_effort(self, t, x, u):
        return np.array([self.evaluate(t, x)[8]])

    def output_kinds(self):
        return {'clearance': 'vector', 'contact': 'vector'}

    def outputs(self, t, x):
        ev = self.evaluate(t, x)
        return {
            'clearance': Output('vector', np.array([ev[5], ev[6], ev[7], ev[1]]), ('e_x', 'e_y', 'r', 'delta')),
            'contact': Output('vector', np.array([ev[0], float(self.mode(t, x)), x[8], x[11], x[12], ev[4], ev[3],
                                                  x[6], x[13], x[14], x[15]]),
                              ('force', 'mode', 'impacts', 'peak_force', 'peak_rocker_accel', 'rocker_accel',
                               'coupler_accel', 'impact_velocity', 'time_free', 'time_impact',
                               'time_continuous')),
        }

    def diagnostics(self, t, x):
        ev = self.evaluate(t, x)
        return {'contact_force': float(ev[0]), 'mode': float(self.mode(t, x)), 'impacts': float(x[8]),
                'max_contact_force': float(x[16]), 'max_rocker_accel': float(x[17]), 'indentation': float(ev[1])}

    def marker_note(self) -> str:
        """What the drawing of the markers shows (admt-ros draw puts it under the title)."""
        if not self.has_clearance:
            return 'ideal joints: crank red, coupler blue, rocker green, ground grey'
        return (f'clearance circle and journal offset magnified {self.params["marker_exaggeration"]:g}x '
                '(marker_exaggeration); journal: cyan free flight, red impact, orange continuous contact')

    def marker_key(self) -> list:
        """(label, colour) of every colour the markers use (admt-ros draw's colour key)."""
        key = [('ground', (0.4, 0.4, 0.4)), ('crank', (0.9, 0.3, 0.2)), ('coupler', (0.2, 0.5, 0.9)),
               ('rocker (follower)', (0.2, 0.8, 0.3)), ('joints', (0.1, 0.1, 0.1))]
        if self.has_clearance:
            key = key[:-1] + [('joints, clearance circle', (0.1, 0.1, 0.1))] + [
                (f'journal: {m}', c[:3]) for m, c in zip(('free flight', 'impact', 'continuous contact'), JOURNAL_COLOURS)]
        return key

    def markers(self, t, x):
        l1, l2, l3, l4 = self.lengths
        th2, th3, th4 = x[0], x[1], x[2]
        O2 = np.array([0.0, 0.0, 0.0])
        O4 = np.array([l1, 0.0, 0.0])
        B = np.array([l2 * math.cos(th2), l2 * math.sin(th2), 0.0])
        J = B + np.array([l3 * math.cos(th3), l3 * math.sin(th3), 0.0])
        C = O4 + np.array([l4 * math.cos(th4), l4 * math.sin(th4), 0.0])
        w = 0.002
        out = [
            MarkerSpec('links', 0, 'line_strip', np.array([O2, O4]), (w, 0, 0), (0.4, 0.4, 0.4, 1.0)),
            MarkerSpec('links', 1, 'line_strip', np.array([O2, B]), (w, 0, 0), (0.9, 0.3, 0.2, 1.0)),
            MarkerSpec('links', 2, 'line_strip', np.array([B, J]), (w, 0, 0), (0.2, 0.5, 0.9, 1.0)),
            MarkerSpec('links', 3, 'line_strip', np.array([O4, C]), (w, 0, 0), (0.2, 0.8, 0.3, 1.0)),
            MarkerSpec('joints', 4, 'sphere_list', np.array([O2, O4, B]), (0.004, 0.004, 0.004),
                       (0.1, 0.1, 0.1, 1.0)),
        ]
        if self.has_clearance:
            X = self.params['marker_exaggeration']
            c = self.params['clearance']
            ang = np.linspace(0.0, 2 * math.pi, 37)
            circ = np.stack([C[0] + X * c * np.cos(ang), C[1] + X * c * np.sin(ang), np.zeros_like(ang)], 1)
            jc = C + X * (J - C)
            mode = self.mode(t, x)
            col = JOURNAL_COLOURS[mode]
            out += [MarkerSpec('clearance', 5, 'line_strip', circ, (0.0005, 0, 0), (0.1, 0.1, 0.1, 1.0)),
                    MarkerSpec('clearance', 6, 'sphere', np.array([jc]), (0.003, 0.003, 0.003), col)]
        else:
            out.append(MarkerSpec('joints', 5, 'sphere', np.array([C]), (0.004, 0.004, 0.004), (0.1, 0.1, 0.1, 1.0)))
        return out

    def body_frames(self, t, position):
        """world -> base_link (the ground pivot O2) -> crank_link -> coupler_link, and
        base_link -> rocker_link (at O4): each link's x axis along the link at its joint angle
        (theta2, theta3, theta4 about z), its origin where ``markers`` draws the joint."""
        from ..core.frames import rot_z, tree
        l1, l2, l3, l4 = self.lengths
        th2, th3, th4 = (float(v) for v in np.asarray(position, float)[:3])
        B = np.array([l2 * math.cos(th2), l2 * math.sin(th2), 0.0])
        poses = {'base_link': (np.zeros(3), np.eye(3)), 'crank_link': (np.zeros(3), rot_z(th2)),
                 'coupler_link': (B, rot_z(th3)), 'rocker_link': (np.array([l1, 0.0, 0.0]), rot_z(th4))}
        return tree(poses, {'base_link': 'world', 'crank_link': 'base_link', 'coupler_link': 'crank_link',
                            'rocker_link': 'base_link'})

    # ------------------------------------------------------------------ batch helper
    def run(self, duration: float, dt: float = 1e-3, x0=None):
        """Fast batch run with the built-in crank (one compiled call for clearance models).

        Returns a dict of arrays sampled every dt: t, q (N,3), qd (N,3), force, delta, mode,
        impacts, peak_force, peak_accel, e (N,2), moment, accel (N,2: coupler, rocker) and the
        final state.
        """
        if self.command_mode:
            raise ParameterError('drive', "run() needs drive 'profile'; use core.sim.simulate with a controller")
        x0 = self.initial_state() if x0 is None else np.asarray(x0, float)
        if self.has_clearance:
            dt_ns = dt_to_ns(dt)
            n = int(round(duration * 1e9 / dt_ns))
            rows, xf = core.run_profile(x0, n, dt_ns, self.p, self._d_profile)
            if not np.all(np.isfinite(xf)):
                raise ModelError(f'non-finite state near t = {rows[-1, 0]:.6f} s')
            return {'t': rows[:, 0], 'q': rows[:, 1:4], 'qd': rows[:, 4:7], 'force': rows[:, 7],
                    'delta': rows[:, 8], 'mode': rows[:, 9], 'impacts': rows[:, 10], 'peak_force': rows[:, 11],
                    'peak_accel': rows[:, 12], 'e': rows[:, 13:15], 'moment': rows[:, 15],
                    'accel': rows[:, 16:18], 'state': xf}
        dt_ns = dt_to_ns(dt)
        n = int(round(duration * 1e9 / dt_ns))
        t = np.array([t_of(k, dt_ns) for k in range(n + 1)])
        q = np.empty((n + 1, 3))
        qd = np.empty((n + 1, 3))
        acc = np.empty(n + 1)
        acc34 = np.empty((n + 1, 2))
        mom = np.empty(n + 1)
        for k, tk in enumerate(t):
            th2, w2, a2 = self.crank_motion(tk)
            M, (th3, th4, w3, w4, al3, al4) = self.crank_moment_ideal(th2, w2, a2)
            q[k] = th2, th3, th4
            qd[k] = w2, w3, w4
            acc[k] = abs(al4)
            acc34[k] = al3, al4
            mom[k] = M
        z = np.zeros(n + 1)
        xf = self.initial_state()
        xf[:6] = *q[-1], *qd[-1]
        xf[17] = acc.max()
        return {'t': t, 'q': q, 'qd': qd, 'force': z, 'delta': z - self.params['clearance'], 'mode': z,
                'impacts': z, 'peak_force': z, 'peak_accel': acc, 'e': np.zeros((n + 1, 2)), 'moment': mom,
                'accel': acc34, 'state': xf}
