"""Evidence for docs/fourbar_synthesis.md: ``python -m admt_ros.synthesis.evidence``.

Prints (Markdown) every number the document quotes: the paper's printed solutions in
our equations, the conditioning of the 4-point problem, what the paper's real homotopy
does on its own data (fixed t steps and pseudo-arclength), the 5-point auxiliary-function
readings, and the complex-gamma fan and multi-start statistics.
"""
from __future__ import annotations

import math

import numpy as np

from . import freudenstein as fr
from . import hcm

PSI = np.radians(fr.PAPER_PSI_DEG)
PHI = np.radians(fr.PAPER_PHI_DEG)


def arclength(n, aux, ds=2e-3, s_max=60.0, x0=None):
    """Pseudo-arclength continuation of the REAL homotopy (gamma = 1) in (x, t).

    Returns dict: t_max (largest t reached), s_at_tmax, |x| there, end ('t=1' with x,
    'back to t=0', 'diverging' or 'stopped'), and a coarse log of (s, t, |x|)."""
    system = hcm.FreudensteinSystem(PSI[:n], PHI[:n])
    A = hcm.Aux(hcm.parse_aux(aux, n), n)
    x, res, _ = hcm.newton(A.evaluate, np.ones((1, n)) if x0 is None else np.asarray(x0, float)[None])
    y = np.r_[x[0], 0.0]

    def HJ(y):
        xx = y[None, :n]
        t = y[n]
        F, J = system.evaluate(xx)
        G, JG = A.evaluate(xx)
        return (t * F + (1 - t) * G)[0], np.column_stack([(t * J + (1 - t) * JG)[0], (F - G)[0]])

    prev = None
    s = 0.0
    t_max, s_tmax, x_tmax = 0.0, 0.0, float(np.linalg.norm(y[:n]))
    log = []
    end = 'stopped'
    while s < s_max:
        _, Aj = HJ(y)
        q, _ = np.linalg.qr(Aj.T, mode='complete')
        tau = q[:, -1]
        tau = tau * (np.sign(tau[n]) if prev is None else np.sign(tau @ prev))
        yp = y + ds * tau
        for _ in range(10):
            Hv, Aj = HJ(yp)
            M = np.vstack([Aj, tau])
            r = np.r_[Hv, tau @ (yp - y) - ds]
            dy = np.linalg.solve(M, r)
            yp -= dy
            if np.max(np.abs(dy)) < 1e-13:
                break
        if yp[n] >= 1.0 > y[n]:
            end = 't=1'
            break
        if yp[n] < 0:
            end = 'back to t=0'
            break
        y, prev, s = yp, tau, s + ds
        if y[n] > t_max:
            t_max, s_tmax, x_tmax = y[n], s, float(np.linalg.norm(y[:n]))
        if len(log) == 0 or s - log[-1][0] >= s_max / 12:
            log.append((round(s, 3), float(y[n]), float(np.linalg.norm(y[:n]))))
    if end == 'stopped' and np.linalg.norm(y[:n]) > 10 * max(1.0, x_tmax / 10):
        end = 'diverging'
    return {'t_max': t_max, 's_at_tmax': s_tmax, 'norm_x_at_tmax': x_tmax, 'end': end,
            'final_t': float(y[n]), 'final_norm_x': float(np.linalg.norm(y[:n])), 'log': log}


def conditioning():
    r = hcm.solve_hcm(PSI[:4], PHI[:4], dt=1e-3)
    s = r.best
    x = np.r_[s.k, s.psi0]
    _, J = hcm.FreudensteinSystem(PSI[:4], PHI[:4]).evaluate(x[None])
    U, sv, Vt = np.linalg.svd(J[0])
    p = fr.PAPER_SOLUTIONS[4]
    xp = np.r_[p['k'], p['psi0_rad']]
    d = xp - x
    along = float(Vt[-1] @ d)
    return {'singular_values': sv.tolist(), 'cond': float(sv[0] / sv[-1]), 'paper_minus_ours': d.tolist(),
            'along_weakest': along, 'rest': float(np.linalg.norm(d - along * Vt[-1])), 'v_weakest': Vt[-1].tolist()}


def grid_search(step_deg=0.5):
    """Exhaustive check of the 5-point problem: for (psi0, phi0) on a grid the five equations are
    linear in k; local minima of the smallest singular value of [1, cos b, -cos a, cos(a - b)]
    are polished by least squares on all five unknowns. Returns distinct polished minima
    (physical linkage key -> (k, psi0, phi0, |F|, count))."""
    from scipy.ndimage import minimum_filter
    from scipy.optimize import least_squares
    system = hcm.FreudensteinSystem(PSI, PHI)
    g = np.radians(np.arange(0.0, 360.0, step_deg))
    P0, F0 = np.meshgrid(g, g, indexing='ij')
    a = PSI[None, None, :] + P0[..., None]
    b = PHI[None, None, :] + F0[..., None]
    M = np.stack([np.ones_like(a), np.cos(b), -np.cos(a), np.cos(a - b)], axis=-1)
    sv = np.linalg.svd(M, compute_uv=False)[..., -1]
    loc = (sv == minimum_filter(sv, size=5, mode='wrap')) & (sv < 0.05)
    found = {}
    for i, j in np.argwhere(loc):
        k = np.linalg.lstsq(M[i, j, :, :3], M[i, j, :, 3], rcond=None)[0]
        r = least_squares(lambda z: system.evaluate(z[None])[0][0], np.r_[k, g[i], g[j]],
                          jac=lambda z: system.evaluate(z[None])[1][0],        # the system's own Jacobian
                          xtol=1e-15, ftol=1e-15, gtol=1e-15)
        y = hcm.representative(r.x)
        res = float(np.max(np.abs(r.fun)))
        key = (tuple(np.round(np.abs(1 / y[1:3]), 2)), f'{res:.1e}' if res > 1e-10 else 'root')
        if key not in found:
            found[key] = [y, res, 0]
        found[key][2] += 1
    return sorted(found.values(), key=lambda v: v[1]), int(loc.sum())


def main():
    np.set_printoptions(precision=6, suppress=False)
    print('## Paper solutions in our equations\n')
    for n in (4, 5):
        s = fr.paper_solution(n)
        print(f'* {n} points: residuals {np.array2string(s.residuals, precision=3)}; traced output error (deg) '
              f'{np.array2string(np.array(s.defect.trace_error_deg), precision=4)}; lengths (Eq. 14 from printed k) '
              f'{np.round(s.lengths, 5).tolist()}; {s.grashof}; {s.defect.reason}')
    s5 = fr.paper_solution(5)
    r21 = fr.residual(s5.k, s5.psi_abs, s5.dphi)          # Eq. 21 literally: no phi0 in F
    print(f'* 5 points, Eq. 21 taken literally (phi0 missing from F): residuals {np.array2string(r21, precision=3)}')
    print('\n## Conditioning of the 4-point problem at our solution\n')
    c = conditioning()
    print(f"* singular values of dF/dx: {np.array2string(np.array(c['singular_values']), precision=4)}, "
          f"condition number {c['cond']:.3g}")
    print(f"* paper - ours = {np.array2string(np.array(c['paper_minus_ours']), precision=4)}; component along the "
          f"weakest singular vector {c['along_weakest']:.4g}, remainder {c['rest']:.3g}")
    print('\n## The real homotopy (gamma = 1, the paper\'s H = t F + (1 - t) G)\n')
    readings = {4: [hcm.DEFAULT_AUX[4]],
                5: [hcm.DEFAULT_AUX[5], ('-k1', '-k2', '-k3', '-sin(psi0)', '-sin(phi0)'),
                    ('-k1', '-k2', '-k3', '-cos(psi0)', '-cos(phi0)'), ('-k1', '-k2', '-k3', '-cos(psi0)', '-sin(phi0)')]}
    for n, auxes in readings.items():
        for aux in auxes:
            try:
                hcm.solve_hcm(PSI[:n], PHI[:n], aux=aux, gammas=[1.0])
                fixed = 'converged'
            except fr.SynthesisError as exc:
                fixed = str(exc).split(';')[1].strip()
            a = arclength(n, aux)
            print(f"* {n} points, G = ({', '.join(aux)}): fixed dt = 1e-4: {fixed}. Pseudo-arclength: t_max = "
                  f"{a['t_max']:.5f} at s = {a['s_at_tmax']:.2f} (|x| = {a['norm_x_at_tmax']:.3g}), then "
                  f"{a['end']} (final t = {a['final_t']:.4f}, |x| = {a['final_norm_x']:.3g})")
    print('\n## Complex gamma fan (12 paths, dt = 1e-4, x0 = ones)\n')
    for n, auxes in readings.items():
        for aux in auxes:
            r = hcm.solve_hcm(PSI[:n], PHI[:n], aux=aux)
            sols = '; '.join(f"k = {np.round(s.k, 6).tolist()}, psi0 = {math.degrees(s.psi0):.4f}, "
                             f"phi0 = {math.degrees(s.phi0):.4f} deg ({s.info['paths']} paths)" for s in r.solutions)
            print(f"* {n} points, G = ({', '.join(aux)}): {r.summary}; {sols}")
    try:
        hcm.solve_hcm(PSI, PHI, aux=hcm.PAPER_AUX[5])
    except fr.SynthesisError as exc:
        print(f'* 5 points, Table 2 as printed: {exc}')
    print('\n## Multi-start (256 random starts, fixed-point homotopy, random gamma, dt = 1e-3)\n')
    for n in (4, 5):
        m = hcm.multistart(PSI[:n], PHI[:n], starts=256, seed=0)
        print(f'* {n} points: {m.summary}')
        for s in m.solutions:
            print(f"  * k = {np.round(s.k, 6).tolist()}, psi0 = {math.degrees(s.psi0):.4f} deg, phi0 = "
                  f"{math.degrees(s.phi0):.4f} deg, lengths {np.round(s.lengths, 5).tolist()}, "
                  f"|res| {s.max_residual:.1e}, {s.grashof}, defect-free {s.defect_free} ({s.info['paths']} paths)")
        cplx = [i for i, st in enumerate(m.paths.status) if st == 'complex']
        if cplx:
            ims = sorted({round(float(m.paths.imag[i]), 3) for i in cplx})
            print(f'  * complex end points: max |Im x| values {ims[:6]}')
    mins, ncand = grid_search()
    print(f'\n## Exhaustive 5-point check (grid 0.5 deg in psi0, phi0; {ncand} local minima polished)\n')
    for y, res, cnt in mins:
        print(f"* k = {np.round(y[:3], 6).tolist()}, psi0 = {math.degrees(y[3]):.4f}, phi0 = {math.degrees(y[4]):.4f} deg:"
              f" |F| = {res:.2e} ({'root' if res < 1e-10 else 'least-squares minimum, not a root'}; {cnt} minima)")
    s3 = fr.solve_three(PSI[:3], PHI[:3])
    print(f'\n## Three points (Table 1, i = 1..3)\n\n* k = {np.round(s3.k, 6).tolist()}, lengths '
          f'{np.round(s3.lengths, 5).tolist()}, residuals {np.array2string(s3.residuals, precision=2)}, '
          f'{s3.grashof}, {s3.defect.reason}')


if __name__ == '__main__':
    main()
