"""Compiled hot path of the four-bar plant (numba ``@njit(cache=True)``).

Everything here works on flat float64 arrays so that one control period of the
clearance models is ONE compiled call (:func:`advance`): an adaptive Dormand-Prince
5(4) integrator with error control, event location of every contact onset / separation
(regula falsi on the step length), the impact velocity captured at each onset, the joint
mode timers and the per-period peaks of the contact force and rocker acceleration.

Layout of the parameter vector ``p`` (built by ``FourBarPlant._pvec``)::

    0 l1  1 l2  2 l3  3 l4  4 m2  5 m3  6 m4  7 a2  8 a3  9 a4
    10 I2 11 I3 12 I4 (about the centres of mass)  13 g
    14 c (radial clearance)  15 K (Hertz stiffness)  16 n (exponent)
    17 D = 3 (1 - ce^2) / 4  18 v_floor (minimum impact velocity)
    19 K1 (torsional spring crank-coupler)  20 phi0 (its rest angle, theta3 - theta2)
    21 K2 (spring coupler-rocker, 1-DOF only)  22 psi0 (rest angle theta4 - theta3)
    23 rtol 24 atol 25 hmax 26 t_cont (contact older than this = continuous contact)

Drive vector ``d``: 0 mode (0: theta2 = A cos(w t) + th0; 1: theta2 = thk + vk (t - tk))
1 A  2 w  3 th0  4 thk  5 vk  6 tk.

State vector ``x`` (see ``FourBarPlant``)::

    0 th2 1 th3 2 th4 3 w2 4 w3 5 w4  6 v_minus (impact velocity of the current/last contact)
    7 in_contact 8 impacts (cumulative) 9 t_onset 10 h (step-size hint)
    11 peak |F| over the last period 12 peak |alpha4| over the last period
    13 time free 14 time impact 15 time continuous
    16 max |F| so far 17 max |alpha4| so far 18 alpha4 at the end of the period
"""
from __future__ import annotations

import math

import numpy as np

from ..core.jit import njit

NX = 19


@njit(cache=True)
def crank(t, d):
    if d[0] < 0.5:
        wt = d[2] * t
        return d[1] * math.cos(wt) + d[3], -d[1] * d[2] * math.sin(wt), -d[1] * d[2] * d[2] * math.cos(wt)
    return d[4] + d[5] * (t - d[6]), d[5], 0.0


@njit(cache=True)
def contact_eval(t, y, p, d, in_c, vm):
    """Right-hand side of the clearance models at (t, y), y = [th3, th4, w3, w4].

    Returns (dth3, dth4, alpha3, alpha4, F, delta, delta_dot, ex, ey, nx, ny).
    """
    l1, l2, l3, l4 = p[0], p[1], p[2], p[3]
    m3, m4 = p[5], p[6]
    a3, a4 = p[8], p[9]
    g = p[13]
    th2, w2, al2 = crank(t, d)
    th3, th4, w3, w4 = y[0], y[1], y[2], y[3]
    c2, s2 = math.cos(th2), math.sin(th2)
    c3, s3 = math.cos(th3), math.sin(th3)
    c4, s4 = math.cos(th4), math.sin(th4)
    # journal centre J (end of the coupler), bearing centre C (end of the rocker)
    jx = l2 * c2 + l3 * c3
    jy = l2 * s2 + l3 * s3
    vjx = -l2 * w2 * s2 - l3 * w3 * s3
    vjy = l2 * w2 * c2 + l3 * w3 * c3
    cx = l1 + l4 * c4
    cy = l4 * s4
    vcx = -l4 * w4 * s4
    vcy = l4 * w4 * c4
    ex = jx - cx
    ey = jy - cy
    r = math.sqrt(ex * ex + ey * ey)
    delta = r - p[14]
    F = 0.0
    ddot = 0.0
    nx = 0.0
    ny = 0.0
    if r > 0.0:
        nx = ex / r
        ny = ey / r
        ddot = (vjx - vcx) * nx + (vjy - vcy) * ny
    if delta > 0.0:
        v = vm if in_c else ddot
        if v < p[18]:
            v = p[18]
        F = p[15] * delta ** p[16] * (1.0 + p[17] * ddot / v)
        if F < 0.0:
            F = 0.0
    # generalised forces of the contact (force -F n on the journal, +F n on the bearing)
    q3 = -F * (nx * (-l3 * s3) + ny * (l3 * c3))
    q4 = F * (nx * (-l4 * s4) + ny * (l4 * c4))
    J3 = p[11] + m3 * a3 * a3 * l3 * l3
    J4 = p[12] + m4 * a4 * a4 * l4 * l4
    s23 = math.sin(th2 - th3)
    c23 = math.cos(th2 - th3)
    al3 = (q3 - m3 * a3 * l3 * l2 * (al2 * c23 - w2 * w2 * s23) - m3 * g * a3 * l3 * c3
           - p[19] * ((th3 - th2) - p[20])) / J3
    al4 = (q4 - m4 * g * a4 * l4 * c4) / J4
    return w3, w4, al3, al4, F, delta, ddot, ex, ey, nx, ny


@njit(cache=True)
def crank_moment_clearance(t, y, p, d, in_c, vm):
    """Crank moment (inverse dynamics of the crank) for the clearance models."""
    l2, l3 = p[1], p[2]
    m2, m3 = p[4], p[5]
    a2, a3 = p[7], p[8]
    g = p[13]
    w3, w4, al3, al4, F, delta, ddot, ex, ey, nx, ny = contact_eval(t, y, p, d, in_c, vm)
    th2, w2, al2 = crank(t, d)
    th3 = y[0]
    om3 = y[2]
    c2, s2 = math.cos(th2), math.sin(th2)
    c3, s3 = math.cos(th3), math.sin(th3)
    abx = -l2 * al2 * s2 - l2 * w2 * w2 * c2
    aby = l2 * al2 * c2 - l2 * w2 * w2 * s2
    agx = abx - a3 * l3 * al3 * s3 - a3 * l3 * om3 * om3 * c3
    agy = aby + a3 * l3 * al3 * c3 - a3 * l3 * om3 * om3 * s3
    # force of the crank on the coupler at B: m3 aG3 = F_B - F n + m3 (0, -g)
    fbx = m3 * agx + F * nx
    fby = m3 * agy + F * ny + m3 * g
    bx = l2 * c2
    by = l2 * s2
    IO2 = p[10] + m2 * a2 * a2 * l2 * l2
    spring = p[19] * ((th3 - th2) - p[20])
    return IO2 * al2 + m2 * g * a2 * l2 * c2 + (bx * fby - by * fbx) - spring


# Dormand-Prince 5(4) tableau
A21 = 1 / 5
A31, A32 = 3 / 40, 9 / 40
A41, A42, A43 = 44 / 45, -56 / 15, 32 / 9
A51, A52, A53, A54 = 19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729
A61, A62, A63, A64, A65 = 9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656
B1, B3, B4, B5, B6 = 35 / 384, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84
E1 = 71 / 57600
E3 = -71 / 16695
E4 = 71 / 1920
E5 = -17253 / 339200
E6 = 22 / 525
E7 = -1 / 40


@njit(cache=True)
def _f(t, y, p, d, in_c, vm, out):
    w3, w4, al3, al4, F, delta, ddot, ex, ey, nx, ny = contact_eval(t, y, p, d, in_c, vm)
    out[0] = w3
    out[1] = w4
    out[2] = al3
    out[3] = al4
    return F, al4, delta


@njit(cache=True)
def dp_step(t, y, h, p, d, in_c, vm, k1, ynew):
    """One Dormand-Prince step from (t, y) with derivative k1; returns the error norm."""
    k2 = np.empty(4)
    k3 = np.empty(4)
    k4 = np.empty(4)
    k5 = np.empty(4)
    k6 = np.empty(4)
    k7 = np.empty(4)
    yt = np.empty(4)
    for i in range(4):
        yt[i] = y[i] + h * A21 * k1[i]
    _f(t + h / 5, yt, p, d, in_c, vm, k2)
    for i in range(4):
        yt[i] = y[i] + h * (A31 * k1[i] + A32 * k2[i])
    _f(t + 3 * h / 10, yt, p, d, in_c, vm, k3)
    for i in range(4):
        yt[i] = y[i] + h * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i])
    _f(t + 4 * h / 5, yt, p, d, in_c, vm, k4)
    for i in range(4):
        yt[i] = y[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i])
    _f(t + 8 * h / 9, yt, p, d, in_c, vm, k5)
    for i in range(4):
        yt[i] = y[i] + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] + A65 * k5[i])
    _f(t + h, yt, p, d, in_c, vm, k6)
    for i in range(4):
        ynew[i] = y[i] + h * (B1 * k1[i] + B3 * k3[i] + B4 * k4[i] + B5 * k5[i] + B6 * k6[i])
    _f(t + h, ynew, p, d, in_c, vm, k7)
    rtol, atol = p[23], p[24]
    s = 0.0
    for i in range(4):
        e = h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i])
        sc = atol + rtol * max(abs(y[i]), abs(ynew[i]))
        s += (e / sc) ** 2
    return math.sqrt(s / 4)


@njit(cache=True)
def _delta(t, y, p, d):
    th2, w2, al2 = crank(t, d)
    ex = p[1] * math.cos(th2) + p[2] * math.cos(y[0]) - p[0] - p[3] * math.cos(y[1])
    ey = p[1] * math.sin(th2) + p[2] * math.sin(y[0]) - p[3] * math.sin(y[1])
    return math.sqrt(ex * ex + ey * ey) - p[14]


@njit(cache=True)
def advance(x, t0, t1, p, d):
    """Advance the clearance model state x from t0 to t1 (one compiled call)."""
    x = x.copy()
    y = np.empty(4)
    y[0] = x[1]
    y[1] = x[2]
    y[2] = x[4]
    y[3] = x[5]
    in_c = x[7] > 0.5
    vm = x[6]
    h = x[10]
    if not h > 0.0:
        h = 1e-5
    hmax = p[25]
    tcont = p[26]
    pkF = 0.0
    pkA = 0.0
    k1 = np.empty(4)
    ynew = np.empty(4)
    ytry = np.empty(4)
    t = t0
    F, al4, dl = _f(t, y, p, d, in_c, vm, k1)
    nsteps = 0
    while t < t1:
        rem = t1 - t
        if rem <= 1e-13 * max(1.0, abs(t1)):
            break
        hs = min(h, hmax, rem)
        last = hs >= rem
        err = dp_step(t, y, hs, p, d, in_c, vm, k1, ynew)
        nsteps += 1
        if nsteps > 50_000_000:
            x[0] = np.nan
            return x
        if not math.isfinite(err):
            h = hs * 0.1
            if h < 1e-14:
                x[0] = np.nan
                return x
            continue
        if err > 1.0:
            h = hs * max(0.2, 0.9 * err ** -0.2)
            continue
        g1 = _delta(t + hs, ynew, p, d)
        crossed = (g1 > 0.0) if not in_c else (g1 <= 0.0)
        if crossed:
            # regula falsi (Illinois) on the step length: lo on the old side, hi on the new
            g0 = _delta(t, y, p, d)
            lo, hi = 0.0, hs
            glo, ghi = g0, g1
            side = 0
            for _it in range(60):
                if hi - lo <= 1e-13 or abs(ghi) < 1e-13:
                    break
                if ghi != glo:
                    hm = hi - ghi * (hi - lo) / (ghi - glo)
                else:
                    hm = 0.5 * (lo + hi)
                if not (lo < hm < hi):
                    hm = 0.5 * (lo + hi)
                dp_step(t, y, hm, p, d, in_c, vm, k1, ytry)
                gm = _delta(t + hm, ytry, p, d)
                new_side = (gm > 0.0) if not in_c else (gm <= 0.0)
                if new_side:
                    hi, ghi = hm, gm
                    if side == 1:
                        glo *= 0.5
                    side = 1
                else:
                    lo, glo = hm, gm
                    if side == -1:
                        ghi *= 0.5
                    side = -1
            hs = hi
            dp_step(t, y, hs, p, d, in_c, vm, k1, ynew)
            last = hs >= rem
        # accumulate the mode times over [t, t + hs]
        if not in_c:
            x[13] += hs
        elif (t - x[9]) < tcont:
            x[14] += hs
        else:
            x[15] += hs
        t = t1 if last else t + hs
        for i in range(4):
            y[i] = ynew[i]
        if crossed:
            if not in_c:
                in_c = True
                w3, w4, a3_, a4_, F_, dl_, ddot, ex, ey, nx, ny = contact_eval(t, y, p, d, False, 0.0)
                vm = ddot if ddot > p[18] else p[18]
                x[8] += 1.0
                x[9] = t
            else:
                in_c = False
        F, al4, dl = _f(t, y, p, d, in_c, vm, k1)
        if F > pkF:
            pkF = F
        if abs(al4) > pkA:
            pkA = abs(al4)
        if err < 1e-10:
            fac = 5.0
        else:
            fac = min(5.0, max(0.2, 0.9 * err ** -0.2))
        if not last:
            h = hs * fac
        else:
            h = max(h, hs * fac) if hs < h else hs * fac
    th2, w2, al2 = crank(t1, d)
    x[0] = th2
    x[3] = w2
    x[1] = y[0]
    x[2] = y[1]
    x[4] = y[2]
    x[5] = y[3]
    x[6] = vm
    x[7] = 1.0 if in_c else 0.0
    x[10] = h
    x[11] = pkF
    x[12] = pkA
    if pkF > x[16]:
        x[16] = pkF
    if pkA > x[17]:
        x[17] = pkA
    x[18] = al4
    return x


@njit(cache=True)
def evaluate(t, x, p, d):
    """Sample-time quantities of a clearance state (one compiled call).

    Returns [F, delta, delta_dot, alpha3, alpha4, e_x, e_y, |e|, crank moment].
    """
    y = np.empty(4)
    y[0] = x[1]
    y[1] = x[2]
    y[2] = x[4]
    y[3] = x[5]
    in_c = x[7] > 0.5
    w3, w4, al3, al4, F, delta, ddot, ex, ey, nx, ny = contact_eval(t, y, p, d, in_c, x[6])
    M = crank_moment_clearance(t, y, p, d, in_c, x[6])
    out = np.empty(9)
    out[0] = F
    out[1] = delta
    out[2] = ddot
    out[3] = al3
    out[4] = al4
    out[5] = ex
    out[6] = ey
    out[7] = math.sqrt(ex * ex + ey * ey)
    out[8] = M
    return out


@njit(cache=True)
def run_profile(x0, n, dt_ns, p, d):
    """Batch helper: advance with the built-in crank profile, return per-period rows.

    Rows: [t, th2, th3, th4, w2, w3, w4, F, delta, mode, impacts, peakF, peakA, ex, ey, M, alpha3, alpha4].
    Used by the sweeps (one compiled call per run, no Python per period). Sample times
    t_k = (k dt_ns) 1e-9 and steps [t_k, t_k + dt] exactly as ``core.sim.simulate``.
    """
    out = np.empty((n + 1, 18))
    x = x0.copy()
    dt = dt_ns * 1e-9
    for k in range(n + 1):
        t = (k * dt_ns) * 1e-9
        ev = evaluate(t, x, p, d)
        out[k, 0] = t
        out[k, 1:7] = x[:6]
        out[k, 7:9] = ev[:2]
        if x[7] < 0.5:
            out[k, 9] = 0.0
        elif t - x[9] < p[26]:
            out[k, 9] = 1.0
        else:
            out[k, 9] = 2.0
        out[k, 10] = x[8]
        out[k, 11:13] = x[11:13]
        out[k, 13:15] = ev[5:7]
        out[k, 15] = ev[8]
        out[k, 16:18] = ev[3:5]
        if k == n:
            break
        x = advance(x, t, t + dt, p, d)
        if not math.isfinite(x[0]):
            return out[:k + 1], x
    return out, x
