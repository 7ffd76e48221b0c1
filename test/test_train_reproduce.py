"""`admt-ros reproduce train` on a small grid: JSON layout, values from the model, trends."""
import json

import pytest

from admt_ros.cli import main
from admt_ros.reproduce import train as rt


@pytest.fixture(scope='module')
def small_grid(tmp_path_factory):
    d = tmp_path_factory.mktemp('rt')
    out = d / 'train.json'
    rc = main(['reproduce', 'train', '--json', str(out), '--classes', '6', '4',
               '--passenger-speeds', '20', '80', '--freight-speeds', '10', '--duration', '6',
               '--workers', '2', '--no-progress', '--plots', str(d / 'plots')])
    assert rc == 0
    return json.loads(out.read_text()), d


def test_json_cells_layout_and_values(small_grid):
    doc, d = small_grid
    cells = doc['cells']
    assert len(cells) == 2 * 2 + 2 * 1
    keys = {'train', 'track_class', 'speed_m_s', 'vertical_ride_quality', 'vertical_ride_comfort',
            'lateral_ride_quality', 'lateral_ride_comfort'}
    for c in cells:
        assert keys <= set(c)
        assert c['train'] in ('passenger', 'freight')
        # headline = worst of the three floor positions
        for axis in ('vertical', 'lateral'):
            per = [c['positions'][p][axis]['ride_comfort'] for p in rt.POSITIONS]
            assert c[f'{axis}_ride_comfort'] == pytest.approx(max(per))
    # a cell recomputed in this process gives the same numbers (deterministic, seeded)
    c0 = next(c for c in cells if c['train'] == 'freight' and c['track_class'] == 4)
    again = rt.run_cell('freight', 4, 10.0, duration=6.0)
    for k in keys - {'train', 'track_class', 'speed_m_s'}:
        assert c0[k] == pytest.approx(again[k], rel=1e-12)
    assert len(list((d / 'plots').glob('*.png'))) >= 4      # no Fig. 7 without a paper cell


def test_trends_speed_and_amplitude(small_grid):
    doc, _ = small_grid
    tab = {(c['train'], c['track_class'], c['speed_m_s']): c for c in doc['cells']}
    for v in (20.0, 80.0):
        assert tab[('passenger', 4, v)]['vertical_ride_comfort'] > tab[('passenger', 6, v)]['vertical_ride_comfort']
    for cl in (4, 6):
        assert tab[('passenger', cl, 80.0)]['vertical_ride_comfort'] > tab[('passenger', cl, 20.0)]['vertical_ride_comfort']
    # linear model: class ratio close to (Av4/Av6)^0.15
    ratio = doc['trends']['passenger']['class_ratio_to_class6_vertical_comfort']['4']
    assert ratio['measured_mean'] == pytest.approx(ratio['linear_theory'], rel=0.1)


def test_bad_grid_is_refused(capsys):
    assert main(['reproduce', 'train', '--classes', '9', '--no-progress']) == 2
    assert 'classes' in capsys.readouterr().err
