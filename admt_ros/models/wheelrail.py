"""Wheel-rail contact for railway wheelsets (pure numpy/scipy/numba; docs/train.md section 9).

* Normal contact: Hertz's elliptical contact patch (semi-axes from the principal relative
  curvatures of wheel and rail, the wheel load and the elastic constants).
* Tangential contact, small creepage: Kalker's linear theory, creep coefficients
  f11 = G a b C11, f22 = G a b C22 with C11, C22 interpolated in Kalker's table (Kalker,
  *Three-dimensional elastic bodies in rolling contact*, 1990, Table E.3; the values as
  printed in E. Vollebregt's CONTACT code, m_hertz.f90, subroutine linrol).
* Large creepage: the Shen-Hedrick-Elkins saturation law (Shen, Hedrick & Elkins, VSD 12,
  1983): the resultant of the linear forces, F, is replaced by
  mu Q (beta - beta^2/3 + beta^3/27), beta = F / (mu Q), for beta < 3, and mu Q beyond.
* Wheel profile: an equivalent conicity lambda (rolling radii r0 +- lambda y) with the
  gravitational stiffness W lambda / b of a coned wheelset on knife-edge rails; the
  flange as a stiff lateral spring (and damper) beyond the flange clearance.
* Safety quotients: Nadal's limit of Y/Q for flange angle gamma and friction mu, and
  Prud'homme's limit 10 kN + P/3 of the lateral force sum of a wheelset (P: static axle
  load).

The kinematic wavelength of a free wheelset (Klingel) and the Routh-Hurwitz critical
speed of the linear two-degree-of-freedom wheelset / rigid bogie are given in closed form
for the known-answer tests.
"""
from __future__ import annotations

import math

import numpy as np

from ..core.jit import njit

#: Kalker's Table E.3 (1990): rows g = 0.1 ... 1.0; per row (C11, C22, C23) for
#: nu = 0, 0.25, 0.5. Case a < b (g = a/b) and case a > b (g = b/a).
_KALKER_G = np.linspace(0.1, 1.0, 10)
_KALKER = {
    'a<b': np.array([
        [[2.51, 3.31, 4.85], [2.51, 2.52, 2.53], [.334, .473, .731]],
        [[2.59, 3.37, 4.81], [2.59, 2.63, 2.66], [.483, .603, .809]],
        [[2.68, 3.44, 4.80], [2.68, 2.75, 2.81], [.607, .715, .889]],
        [[2.78, 3.53, 4.82], [2.78, 2.88, 2.98], [.720, .823, .977]],
        [[2.88, 3.62, 4.83], [2.88, 3.01, 3.14], [.827, .929, 1.07]],
        [[2.98, 3.72, 4.91], [2.98, 3.14, 3.31], [.930, 1.03, 1.18]],
        [[3.09, 3.81, 4.97], [3.09, 3.28, 3.48], [1.03, 1.14, 1.29]],
        [[3.19, 3.91, 5.05], [3.19, 3.41, 3.65], [1.13, 1.25, 1.40]],
        [[3.29, 4.01, 5.12], [3.29, 3.54, 3.82], [1.23, 1.36, 1.51]],
        [[3.40, 4.12, 5.20], [3.40, 3.67, 3.98], [1.33, 1.47, 1.63]]]),
    'a>b': np.array([
        [[10.7, 11.7, 12.9], [10.7, 12.8, 16.0], [12.2, 14.6, 18.0]],
        [[6.96, 7.78, 8.82], [6.96, 8.14, 9.79], [5.72, 6.63, 7.89]],
        [[5.57, 6.34, 7.34], [5.57, 6.40, 7.51], [3.79, 4.32, 5.01]],
        [[4.84, 5.57, 6.57], [4.84, 5.48, 6.31], [2.88, 3.24, 3.70]],
        [[4.37, 5.10, 6.11], [4.37, 4.90, 5.56], [2.35, 2.62, 2.96]],
        [[4.06, 4.78, 5.80], [4.06, 4.50, 5.04], [2.01, 2.23, 2.50]],
        [[3.82, 4.54, 5.58], [3.82, 4.21, 4.67], [1.76, 1.95, 2.18]],
        [[3.65, 4.36, 5.42], [3.65, 3.99, 4.39], [1.58, 1.75, 1.94]],
        [[3.51, 4.22, 5.30], [3.51, 3.81, 4.16], [1.44, 1.59, 1.77]],
        [[3.40, 4.12, 5.20], [3.40, 3.67, 3.98], [1.33, 1.47, 1.63]]]),
}
_KALKER_NU = (0.0, 0.25, 0.5)

#: creep law codes of the compiled kernel
LAW_LINEAR, LAW_SHE = 0, 1
CREEP_LAWS = {'linear': LAW_LINEAR, 'shen_hedrick_elkins': LAW_SHE}


# -- normal contact ---------------------------------------------------------------------
def hertz_semi_axes(load, r_wheel, r_rail_head, E=210e9, nu=0.3, r_wheel_transverse=math.inf):
    """Hertz contact ellipse semi-axes (a along the rolling direction, b lateral) [m].

    Principal relative curvatures: A = 1/(2 r_wheel) along x (the rail is straight),
    B = (1/r_rail_head + 1/r_wheel_transverse)/2 across it (a conical tread has no
    transverse curvature). With e^2 = 1 - (minor/major)^2, Hertz's conditions (Johnson,
    *Contact Mechanics*, 1985, eqs. 4.37-4.39) are
    A_major / A_minor = (K(e) - E(e)) / ((major/minor)^2 E(e) - K(e)) and
    major^3 = 3 N (K - E) / (2 pi E* A_major e^2), 1/E* = 2 (1 - nu^2) / E, where A_major
    is the (smaller) curvature along the major axis.
    """
    from scipy.optimize import brentq
    from scipy.special import ellipe, ellipk
    A = 0.5 / r_wheel
    B = 0.5 * (1.0 / r_rail_head + (0.0 if math.isinf(r_wheel_transverse) else 1.0 / r_wheel_transverse))
    if not (load > 0 and A > 0 and B > 0):
        raise ValueError('hertz_semi_axes needs a positive load and curvatures')
    e_star = E / (2.0 * (1.0 - nu ** 2))
    c_small, c_large = min(A, B), max(A, B)     # the major axis lies along the smaller curvature
    ratio = c_small / c_large

    def f(m):                                   # m = e^2
        K, Ee = ellipk(m), ellipe(m)
        return (K - Ee) / (Ee / (1.0 - m) - K) - ratio
    if abs(ratio - 1.0) < 1e-9:
        major = minor = (3.0 * load / (8.0 * e_star * A)) ** (1.0 / 3.0)     # circle, R = 1/(2A)
    else:
        m = brentq(f, 1e-12, 1.0 - 1e-12, xtol=1e-15)
        K, Ee = ellipk(m), ellipe(m)
        major = (3.0 * load * (K - Ee) / (2.0 * math.pi * e_star * c_small * m)) ** (1.0 / 3.0)
        minor = major * math.sqrt(1.0 - m)
    return (major, minor) if A <= B else (minor, major)


def kalker_coefficients(a_over_b, nu=0.3):
    """Kalker's C11, C22, C23 for the semi-axis ratio g = a/b (a: rolling direction).

    Linear interpolation in g inside Table E.3 (0.1 <= g, 1/g), Lagrange interpolation of
    1/C through the three tabulated Poisson ratios 0, 0.25, 0.5 (1/C varies smoothly in nu).
    """
    g = float(a_over_b)
    if not (0.1 <= g <= 10.0):
        raise ValueError(f'Kalker table covers 0.1 <= a/b <= 10 (got {g:g})')
    tab = _KALKER['a<b'] if g <= 1.0 else _KALKER['a>b']
    gg = g if g <= 1.0 else 1.0 / g
    c_nu = np.array([[np.interp(gg, _KALKER_G, tab[:, ic, inu]) for inu in range(3)] for ic in range(3)])
    n0, n1, n2 = _KALKER_NU
    lag = np.array([(nu - n1) * (nu - n2) / ((n0 - n1) * (n0 - n2)),
                    (nu - n0) * (nu - n2) / ((n1 - n0) * (n1 - n2)),
                    (nu - n0) * (nu - n1) / ((n2 - n0) * (n2 - n1))])
    inv = (1.0 / c_nu) @ lag
    return tuple(float(v) for v in 1.0 / inv)


def creep_coefficients(load, r_wheel, r_rail_head, E=210e9, nu=0.3, factor=1.0):
    """Kalker's linear creep coefficients (f11, f22) [N] of one wheel and the ellipse (a, b)."""
    a, b = hertz_semi_axes(load, r_wheel, r_rail_head, E, nu)
    c11, c22, _ = kalker_coefficients(a / b, nu)
    G = E / (2.0 * (1.0 + nu))
    return factor * G * a * b * c11, factor * G * a * b * c22, (a, b)


# -- safety limits ----------------------------------------------------------------------
def nadal_limit(flange_angle_deg, mu):
    """Nadal's limit of the derailment quotient Y/Q: (tan g - mu) / (1 + mu tan g)."""
    t = math.tan(math.radians(flange_angle_deg))
    return (t - mu) / (1.0 + mu * t)


def prudhomme_limit(axle_load_n, alpha=1.0):
    """Prud'homme's limit of the wheelset lateral force sum [N]: alpha (10 kN + P/3), P the
    static axle load (in kN inside the bracket)."""
    return alpha * (10.0 + axle_load_n / 1e3 / 3.0) * 1e3


# -- closed forms for the known-answer tests --------------------------------------------
def klingel_wavelength(r0, b, conicity):
    """Kinematic (Klingel) wavelength 2 pi sqrt(r0 b / lambda) of a free coned wheelset [m]."""
    return 2.0 * math.pi * math.sqrt(r0 * b / conicity)


def rigid_bogie_klingel_wavelength(r0, b, conicity, semi_wheelbase):
    """Kinematic wavelength of a rigid two-axle bogie: Klingel's times sqrt(1 + l^2/b^2)."""
    return klingel_wavelength(r0, b, conicity) * math.sqrt(1.0 + (semi_wheelbase / b) ** 2)


def two_dof_critical_speed(m, I, k_y, k_psi, Cy, Cpsi, a_y, a_psi):
    """Routh-Hurwitz critical speed of  m y'' + (Cy/V) y' + k_y y - a_y psi = 0,
    I psi'' + (Cpsi/V) psi' + k_psi psi + a_psi y = 0  (the linear wheelset / rigid bogie).

    Characteristic polynomial a4 s^4 + a3 s^3 + a2 s^2 + a1 s + a0 with a4 = m I,
    a3 = P/V, a2 = m k_psi + I k_y + Cy Cpsi / V^2, a1 = Q/V, a0 = k_y k_psi + a_y a_psi,
    P = m Cpsi + I Cy, Q = Cy k_psi + Cpsi k_y. The Hurwitz determinant
    a3 a2 a1 - a4 a1^2 - a3^2 a0 changes sign at
    V^2 = P Q Cy Cpsi / (P^2 a0 + m I Q^2 - P Q (m k_psi + I k_y)); stable below.
    Returns inf if the denominator is <= 0 (stable at every speed).
    """
    P = m * Cpsi + I * Cy
    Q = Cy * k_psi + Cpsi * k_y
    a0 = k_y * k_psi + a_y * a_psi
    den = P * P * a0 + m * I * Q * Q - P * Q * (m * k_psi + I * k_y)
    if den <= 0:
        return math.inf
    return math.sqrt(P * Q * Cy * Cpsi / den)


# -- tangential forces (compiled: shared by the integrator and the outputs) -------------
@njit(cache=True)
def _she(fx, fy, muq, law, jac):
    """Saturated creep force of one wheel from its linear (Kalker) force (fx, fy).

    Returns (Fx, Fy) and fills jac (2x2) = d(Fx, Fy) / d(fx, fy).
    """
    r = math.sqrt(fx * fx + fy * fy)
    if law == 0 or muq <= 0.0 or r < 1e-9 * max(muq, 1.0):
        k = 1.0 if (law == 0 or muq > 0.0) else 0.0
        jac[0, 0] = k
        jac[0, 1] = 0.0
        jac[1, 0] = 0.0
        jac[1, 1] = k
        return k * fx, k * fy
    beta = r / muq
    if beta < 3.0:
        k = 1.0 - beta / 3.0 + beta * beta / 27.0         # s(beta) / beta
        dk = (-1.0 / 3.0 + 2.0 * beta / 27.0) / muq        # dk / dr
    else:
        k = 1.0 / beta
        dk = -1.0 / (beta * beta) / muq
    ux, uy = fx / r, fy / r
    jac[0, 0] = k + dk * r * ux * ux
    jac[0, 1] = dk * r * ux * uy
    jac[1, 0] = dk * r * uy * ux
    jac[1, 1] = k + dk * r * uy * uy
    return k * fx, k * fy


@njit(cache=True)
def contact_forces(xi, eta, y, yd, dql, dqr, par, f_out, J, wheel):
    """Wheel-rail forces of one wheelset.

    Inputs: longitudinal creepage of the left wheel xi (the right wheel has -xi), lateral
    creepage eta, lateral displacement relative to the rail y and its rate yd, dynamic
    wheel loads dql, dqr [N]; par = [f11, f22, mu, Q0, clearance, k_flange, c_flange, law].
    Outputs: f_out (4) = the *nonlinear correction* to the linear Kalker forces that the
    state-space matrices already hold, in the order [Fx left, Fx right, Fy (both wheels),
    flange force] (on the wheelset; lateral +y), J (4x4) its Jacobian with respect to
    (xi, eta, y, yd) (the loads are held), wheel (6) = the total forces per wheel for the
    outputs: [Fx left, Fy left, Fx right, Fy right, flange on left rail, flange on right
    rail] (flange forces as magnitudes >= 0 pushing the rail outward).
    """
    f11, f22, mu, q0 = par[0], par[1], par[2], par[3]
    clr, kf, cf, law = par[4], par[5], par[6], int(par[7])
    for i in range(4):
        f_out[i] = 0.0
        for j in range(4):
            J[i, j] = 0.0
    jac = np.empty((2, 2))
    fx_sum = 0.0
    for side in range(2):
        q = q0 + (dql if side == 0 else dqr)
        sgn = 1.0 if side == 0 else -1.0
        if q > 0.0:
            scale = (q / q0) ** (2.0 / 3.0)           # Hertz: a b ~ Q^(2/3)
        else:
            q = 0.0
            scale = 0.0
        fxl = -f11 * scale * sgn * xi                  # Kalker linear force at the actual load
        fyl = -f22 * scale * eta
        if law == 0:
            Fx, Fy = fxl, fyl
            jac[0, 0] = 1.0
            jac[0, 1] = 0.0
            jac[1, 0] = 0.0
            jac[1, 1] = 1.0
        else:
            Fx, Fy = _she(fxl, fyl, mu * q, law, jac)
        # chain rule: d(F)/d(xi, eta) = jac . diag(-f11 scale sgn, -f22 scale)
        jac[0, 0] *= -f11 * scale * sgn
        jac[1, 0] *= -f11 * scale * sgn
        jac[0, 1] *= -f22 * scale
        jac[1, 1] *= -f22 * scale
        wheel[2 * side] = Fx
        wheel[2 * side + 1] = Fy
        # correction = actual - static linear (-f11 sgn xi, -f22 eta per wheel)
        f_out[side] = Fx - (-f11 * sgn * xi)
        J[side, 0] = jac[0, 0] - (-f11 * sgn)
        J[side, 1] = jac[0, 1]
        f_out[2] += Fy - (-f22 * eta)
        J[2, 0] += jac[1, 0]
        J[2, 1] += jac[1, 1] - (-f22)
        fx_sum += Fx
    # flange: stiff spring-damper beyond the clearance, pushing only
    fl_l = 0.0
    fl_r = 0.0
    pen = y - clr
    if pen > 0.0:
        fl_l = kf * pen + cf * yd
        if fl_l > 0.0:
            f_out[3] = -fl_l
            J[3, 2] = -kf
            J[3, 3] = -cf
        else:
            fl_l = 0.0
    pen = -y - clr
    if pen > 0.0:
        fl_r = kf * pen - cf * yd
        if fl_r > 0.0:
            f_out[3] = fl_r
            J[3, 2] = -kf
            J[3, 3] = -cf
        else:
            fl_r = 0.0
    wheel[4] = fl_l
    wheel[5] = fl_r
    return fx_sum


@njit(cache=True)
def wheel_loads(Z, dQ, par, extra, Y, Q):
    """Per-wheel lateral force on the rail Y (outward positive) and vertical load Q.

    Z (N, nc, 4) channels [xi, eta, y, y'], dQ (N, nc, 2) dynamic loads, par (nc, 8) as
    :func:`contact_forces`, extra (nc, 2) = [lambda / b, tan(delta0)]; fills Y, Q
    (N, nc, 2). With the wheel forces F on the wheelset (from :func:`contact_forces`), the
    normal force of each wheel inclined by its contact angle delta0 +- (lambda/b) y:
    Y_left = -Fy_left + Q_left (tan(delta0) + (lambda/b) y) + flange_left,
    Y_right = Fy_right + Q_right (tan(delta0) - (lambda/b) y) + flange_right.
    -Y_left + Y_right is the lateral contact force of the wheelset in the equations of
    motion up to the products of the load changes with (lambda/b) y (second order) and the
    cant term (a track-frame to level-frame projection).
    """
    N = Z.shape[0]
    nc = Z.shape[1]
    fo = np.empty(4)
    Jc = np.empty((4, 4))
    wheel = np.empty(6)
    for k in range(N):
        for c in range(nc):
            contact_forces(Z[k, c, 0], Z[k, c, 1], Z[k, c, 2], Z[k, c, 3], dQ[k, c, 0], dQ[k, c, 1],
                           par[c], fo, Jc, wheel)
            q0 = par[c, 3]
            ql = max(q0 + dQ[k, c, 0], 0.0)
            qr = max(q0 + dQ[k, c, 1], 0.0)
            g = extra[c, 0] * Z[k, c, 2]
            Q[k, c, 0] = ql
            Q[k, c, 1] = qr
            Y[k, c, 0] = -wheel[1] + ql * (extra[c, 1] + g) + wheel[4]
            Y[k, c, 1] = wheel[3] + qr * (extra[c, 1] - g) + wheel[5]


def running_mean(x, n):
    """Centred running mean over n samples along axis 0 (edges: the shorter window)."""
    x = np.asarray(x, float)
    n = max(1, int(n))
    if n == 1:
        return x.copy()
    c = np.cumsum(np.concatenate([np.zeros((1,) + x.shape[1:]), x]), axis=0)
    N = x.shape[0]
    lo = np.clip(np.arange(N) - n // 2, 0, N)
    hi = np.clip(lo + n, 0, N)
    lo = np.clip(hi - n, 0, N)
    shape = (-1,) + (1,) * (x.ndim - 1)
    return (c[hi] - c[lo]) / (hi - lo).reshape(shape)


def safety_summary(wheel, speed, dt, window_m=2.0):
    """Derailment and track-shift figures of a run (``wheel``: TrainPlant.wheel_rail).

    Instantaneous maxima and the maxima of 2 m running means (the evaluation distance of
    EN 14363 / UIC 518): Y/Q as the quotient of the running means of Y and Q, and the
    running mean of the wheelset lateral force sum H, against Nadal's and Prud'homme's
    limits.
    """
    n = max(1, int(round(window_m / (speed * dt))))
    Y, Q, H = wheel['Y'], wheel['Q'], wheel['H']
    q_floor = 0.01 * float(np.max(Q)) if Q.size else 1.0
    Ym, Qm, Hm = running_mean(Y, n), running_mean(Q, n), running_mean(H, n)
    yq2 = Ym / np.maximum(Qm, q_floor)
    out = {'max_y_over_q': float(np.max(wheel['YQ'])), 'max_y_over_q_2m': float(np.max(yq2)),
           'nadal_limit': float(wheel['nadal']),
           'max_lateral_force_n': float(np.max(np.abs(H))), 'max_lateral_force_2m_n': float(np.max(np.abs(Hm))),
           'prudhomme_limit_n': float(wheel['prudhomme']),
           'min_wheel_load_n': float(np.min(Q)), 'max_wheel_load_n': float(np.max(Q)),
           'unloaded_samples': int(wheel['unloaded']), 'window_m': float(window_m), 'window_samples': n}
    out['nadal_exceeded'] = out['max_y_over_q_2m'] > out['nadal_limit']
    out['prudhomme_exceeded'] = out['max_lateral_force_2m_n'] > out['prudhomme_limit_n']
    return out
