"""Evidence for docs/continuum.md: the control period the Table 1 plant needs, and the
sampled-data chattering of the SMBSC switching terms. Prints Markdown tables.

    .venv/bin/python docs/scripts/continuum_rate_study.py
"""
import numpy as np

from admt_ros.core import scenario as scn
from admt_ros.core.sim import simulate
from admt_ros.reproduce.continuum import metrics


def run(ctrl, dt, duration=10.0, **law):
    s = scn.load(f'continuum_circle_{ctrl}')
    s.controller.params.update(law)
    plant, c, ref = scn.build(s)
    res = simulate(plant, c, ref, duration=duration, dt=dt)
    return res, metrics('circle', ctrl, res, plant)


def main():
    plant = scn.build_plant(scn.load('continuum_circle_smbsc'))
    M, _ = plant.mass_bias(np.array([-1, 0.8, 1.2, 0.3, 0.5, 0.1, 0.2, 0.7]), np.zeros(8))
    lam = np.linalg.eigvalsh(M)
    print(f'lambda(I) at Eq. 32: min {lam[0]:.3g}, max {lam[-1]:.3g} kg(m^2); c / lambda_min = {10 / lam[0]:.3g} 1/s\n')
    print('| controller | control period [s] | diverged at | settling [s] | EE MSE [m^2] | final max error |')
    print('|---|---|---|---|---|---|')
    for ctrl in ('smbsc', 'fl'):
        for dt in (1e-3, 5e-4, 2e-4, 1e-4):
            res, m = run(ctrl, dt)
            err = np.max(np.abs(res.q[-1] - res.q_ref[-1]))
            div = res.error.split(':')[0] if res.error else '-'
            print(f"| {ctrl} | {dt:g} | {div} | {m['settling_time_s']:.3f} | {m['ee_mse_m2']:.4g} | {err:.3g} |")
    print('\nInput total variation per second of the 10 s circle run (SMBSC, 10 kHz):\n')
    print('| switching | d_bar | ' + ' | '.join(f'{i}-{i + 1} s' for i in range(10)) + ' | total |')
    print('|---|---|' + '---|' * 11)
    for sw in ('continuous', 'sign', 'unit_vector'):
        for db in (1.5,):
            res, m = run('smbsc', 1e-4, switching=sw, d_bar=db)
            du = np.abs(np.diff(res.u, axis=0)).sum(axis=1)
            per = [du[i * 10000:(i + 1) * 10000].sum() for i in range(10)]
            print(f'| {sw} | {db} | ' + ' | '.join(f'{v:.2g}' for v in per) + f" | {m['input_total_variation']:.3g} |")


if __name__ == '__main__':
    main()
