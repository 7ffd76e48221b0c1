"""Reference integration of the four-bar clearance equations with scipy's solve_ivp.

The same right-hand side as the compiled integrator (``fourbar_core.contact_eval``), but
integrated by ``scipy.integrate.solve_ivp`` with terminal events at every contact onset and
separation. Used as an independent check of the compiled Dormand-Prince integrator (tests)
and as the baseline of the benchmark (bench/bench_fourbar.py).
"""
from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from . import fourbar_core as core


def run_solve_ivp(model, duration: float, rtol: float = 1e-8, atol: float = 1e-10, method: str = 'RK45',
                  max_step: float | None = None):
    """Integrate a clearance FourBarPlant (built-in crank) from its initial state.

    Returns dict: impacts, max_force, max_rocker_accel, t_end, nfev, y_end.
    """
    if not model.has_clearance:
        raise ValueError('run_solve_ivp needs a clearance configuration')
    p = model.p
    d = model._d_profile
    x0 = model.initial_state()
    y = np.array([x0[1], x0[2], x0[4], x0[5]])
    state = {'in_c': False, 'vm': 0.0}
    max_step = p[25] if max_step is None else max_step

    def f(t, yy):
        w3, w4, a3, a4, F, dl, dd, ex, ey, nx, ny = core.contact_eval(t, yy, p, d, state['in_c'], state['vm'])
        return [w3, w4, a3, a4]

    def g_on(t, yy):
        return core._delta(t, yy, p, d)

    g_on.terminal = True
    g_on.direction = 1.0

    def g_off(t, yy):
        return core._delta(t, yy, p, d)

    g_off.terminal = True
    g_off.direction = -1.0

    t = 0.0
    impacts = 0
    maxF = 0.0
    maxA = 0.0
    nfev = 0
    while t < duration - 1e-12:
        ev = g_off if state['in_c'] else g_on
        sol = solve_ivp(f, (t, duration), y, method=method, rtol=rtol, atol=atol, events=ev, max_step=max_step)
        nfev += sol.nfev
        for k in range(sol.t.size):
            w3, w4, a3, a4, F, *_ = core.contact_eval(sol.t[k], sol.y[:, k], p, d, state['in_c'], state['vm'])
            maxF = max(maxF, F)
            maxA = max(maxA, abs(a4))
        if sol.status == 1 and sol.t_events[0].size:
            t = float(sol.t_events[0][0])
            y = np.array(sol.y_events[0][0], dtype=float)
            if not state['in_c']:
                out = core.contact_eval(t, y, p, d, False, 0.0)
                state['vm'] = max(out[6], p[18])
                state['in_c'] = True
                impacts += 1
            else:
                state['in_c'] = False
            # step just past the event so that it is not found again at the start
            sol2 = solve_ivp(f, (t, min(t + 1e-9, duration)), y, method=method, rtol=rtol, atol=atol)
            y = sol2.y[:, -1]
            t = float(sol2.t[-1])
        else:
            t = float(sol.t[-1])
            y = sol.y[:, -1]
            if sol.status != 0:
                raise RuntimeError(f'solve_ivp failed at t = {t}: {sol.message}')
    return {'impacts': impacts, 'max_force': maxF, 'max_rocker_accel': maxA, 't_end': t, 'nfev': nfev,
            'y_end': y}
