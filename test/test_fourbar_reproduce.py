"""`admt-ros reproduce fourbar`: JSON structure and numbers that come from the model."""
import json

import numpy as np
import pytest

from admt_ros.analysis.nonlinear import fourbar_metrics
from admt_ros.cli import main
from admt_ros.models.fourbar import FourBarPlant


def test_reproduce_fourbar_json(tmp_path, capsys):
    out = tmp_path / 'fb.json'
    plots = tmp_path / 'plots'
    # one process (--workers 1): the sweeps' pool is test_fourbar_analysis's, and its start-up
    # is CPU the suite's other workers need
    assert main(['reproduce', 'fourbar', '--quick', '--ensemble', '0', '--workers', '1', '--json', str(out),
                 '--no-progress', '--plots', str(plots)]) == 0
    text = capsys.readouterr().out
    assert 'Table 4' in text and '9988' in text
    data = json.loads(out.read_text())
    cases = {c['case']: c for c in data['cases']}
    assert set(cases) == {'ideal', 'clearance', 'clearance_compliant', 'two_compliant'}
    for c in cases.values():
        for k in ('impacts', 'follower_max_accel_rad_s2', 'max_contact_force_n'):
            assert np.isfinite(c[k])
    assert cases['ideal']['impacts'] == 0 and cases['ideal']['max_contact_force_n'] == 0.0
    # the reported numbers are the model's, not typed in
    direct = fourbar_metrics(FourBarPlant(configuration='clearance_compliant').run(5.16))
    assert cases['clearance_compliant']['impacts'] == direct['impacts']
    assert cases['clearance_compliant']['max_contact_force_n'] == pytest.approx(direct['max_contact_force_n'])
    red = data['reduction_pct']
    cl, cc = cases['clearance'], cases['clearance_compliant']
    assert red['impacts'] == pytest.approx(100 * (cl['impacts'] - cc['impacts']) / cl['impacts'])
    assert data['paper_direction_reproduced'] == all(cl[k] > cc[k] for k in red)
    # the Hertz check of the paper's 9988 N: indentation bounds bracket (F/K)^(2/3)
    ind = data['indentation_check']
    lo, hi = ind['paper_9988n_indentation_m']
    assert lo < hi == pytest.approx((9988 / ind['hertz_stiffness_n_m1_5']) ** (2 / 3))
    assert len(data['fig17']['impacts']) == len(data['fig17']['stiffness'])
    # every figure docs/figures.md lists for the reproduction, each a real picture
    want = {f'fig{n}.png' for n in ('09_clearance_vs_time_stiffness', '10_journal_trajectory_speed',
                                    '11_clearance_vs_time_speed', '12_journal_trajectory_clearance',
                                    '13_clearance_vs_time_clearance', '14_crank_moment_speed', '15_crank_moment_clearance',
                                    '16_coupler_case_ii', '17_impacts_vs_stiffness', '18_crank_moment_cases',
                                    '19_phase_diagrams', '20_poincare_sections', '21_poincare_vs_clearance',
                                    '21b_bifurcation_vs_speed', '21c_bifurcation_vs_stiffness', '22_power_spectrum',
                                    '23_phase_case_ii_stiffness', '24_crank_moment_compliant')}
    assert {p.name for p in plots.glob('*.png')} == want
    assert all((plots / n).stat().st_size > 20_000 for n in want)
