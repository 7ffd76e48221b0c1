"""`admt-ros reproduce hunting --quick` for the passenger coach: JSON layout, the known
answers inside it, the critical speed from the eigenvalues, Y/Q cells, plots."""
import json

import pytest

from admt_ros.cli import main


@pytest.fixture(scope='module')
def quick(tmp_path_factory):
    d = tmp_path_factory.mktemp('hunting')
    out = d / 'h.json'
    rc = main(['reproduce', 'hunting', '--quick', '--vehicles', 'passenger', '--json', str(out),
               '--plots', str(d / 'plots'), '--no-progress', '--workers', '1'])
    assert rc == 0
    return json.loads(out.read_text()), d


def test_json_keys_and_known_answers(quick):
    doc, d = quick
    k = doc['klingel']
    assert {'r0_m', 'b_m', 'conicity', 'wavelength_m', 'wavelength_theory_m'} <= set(k)
    assert k['wavelength_m'] == pytest.approx(k['wavelength_theory_m'], rel=0.02)
    for name in ('suspended_wheelset', 'rigid_bogie'):
        ka = doc['known_answers'][name]
        assert ka['eigenvalue_m_s'] == pytest.approx(ka['closed_form_m_s'], rel=5e-3)
    vc = doc['critical_speed_m_s']['passenger']
    assert 60.0 < vc < 100.0
    # the coarse root locus brackets it: stable below, unstable above
    rows = doc['root_locus']['passenger']['stuck']
    assert all((r['damping_ratio'] > 0) == (r['speed_m_s'] < vc) for r in rows)
    b = doc['bifurcation']['passenger']
    assert [r['speed_m_s'] for r in b['up']] == [70.0, 90.0]
    assert b['up'][-1]['flange_contact'] and b['up'][-1]['amplitude_m'] > doc['flange_clearance_m']['passenger']
    assert not b['up'][0]['flange_contact']


def test_cells_and_plots(quick):
    doc, d = quick
    cells = doc['cells']
    assert len(cells) == 1
    c = cells[0]
    for key in ('speed_m_s', 'track_class', 'max_y_over_q', 'nadal_limit', 'max_lateral_force_n', 'prudhomme_limit_n'):
        assert key in c
    assert c['nadal_limit'] == pytest.approx(1.3417, abs=1e-3)
    assert c['prudhomme_limit_n'] == pytest.approx((10 + 113.9 / 3) * 1e3, rel=1e-3)
    assert 0 < c['max_y_over_q'] < c['instantaneous']['max_y_over_q'] + 1e-12
    assert 'passenger_class5' in doc['derailment_finding']
    names = {p.name for p in (d / 'plots').glob('*.png')}
    assert {'hunting_klingel.png', 'hunting_root_locus.png', 'hunting_bifurcation.png',
            'hunting_derailment_quotient.png', 'hunting_lateral_force.png'} <= names


def test_bad_duration_is_refused(capsys):
    assert main(['reproduce', 'hunting', '--duration', '1', '--no-progress']) == 2
    assert 'duration' in capsys.readouterr().err


def test_a_chunked_cell_is_the_single_run():
    # a Y/Q cell runs in 2 s records that stop at derailment; on a run that does not derail
    # the figures are those of one run (35 m/s: a last record of a fraction of a step)
    import numpy as np

    from admt_ros.models import wheelrail as wrl
    from admt_ros.models.train import TrainPlant
    from admt_ros.reproduce import hunting as h
    item = ('passenger', 5, 35.0, 2.5, 0)
    c = h.safety_cell(item)
    assert not c['derailed'] and c['derailment_time_s'] is None
    skip = 50.0 / 35.0 + 2.0
    p = TrainPlant(vehicle='passenger', speed=35.0, track_class=5, track_length=2000.0, lead_in=50.0,
                   wheelset_model='creep')
    r = p.simulate_fast(skip + 2.5)
    k = r['t'] >= skip
    s = wrl.safety_summary({key: (v[k] if isinstance(v, np.ndarray) else v) for key, v in r['wheel'].items()},
                           35.0, p.default_dt)
    assert c['max_y_over_q'] == s['max_y_over_q_2m'] and c['max_lateral_force_n'] == s['max_lateral_force_2m_n']
