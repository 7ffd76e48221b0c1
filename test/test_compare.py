"""`admt-ros compare BAG_A BAG_B ...`: a side-by-side metrics table with ratios to the first run,
overlay and difference plots of the shared signals, for any plant."""
import json
from pathlib import Path

import numpy as np

from admt_ros.cli import main

BAGS = Path(__file__).resolve().parents[1] / 'bags'


def test_two_controllers_on_one_scenario(tmp_path, capsys):
    from admt_ros.analysis.cli import analyze
    js = tmp_path / 'c.json'
    rc = main(['compare', str(BAGS / 'continuum_circle_smbsc'), str(BAGS / 'continuum_circle_fl'), '--end', '0.5',
               '--label', 'smbsc', '--label', 'fl', '--plots', str(tmp_path / 'p'), '--json', str(js),
               '--markdown', str(tmp_path / 'c.md')])
    out, err = capsys.readouterr()
    assert rc == 0, err
    assert out.startswith('compare smbsc vs fl:') and 'fl / smbsc' in out
    doc = json.loads(js.read_text())
    row = next(r for r in doc['rows'] if r['metric'] == 'tracking /continuum/end_effector |e| MSE [m²]')
    rep, _ = analyze(str(BAGS / 'continuum_circle_smbsc'), t_end=0.5)
    mine = next(e['mse'] for e in rep['tracking'] if e['topic'] == '/continuum/end_effector' and e['signal'] == '|e|')
    assert row['values'][0] == mine                                        # the analysis report's figure
    assert np.isclose(row['ratio_to_first'][0], row['values'][1] / row['values'][0]) and row['values'][1] > mine
    names = sorted(Path(f).name for f in doc['plots'])
    assert names == ['compare_continuum_effort_command.png', 'compare_continuum_end_effector.png',
                     'compare_continuum_joint_states.png'], names       # the identical references are left out
    assert 'identical in every run, not plotted: /continuum/end_effector_reference' in err
    import matplotlib.image as mpimg
    assert mpimg.imread(doc['plots'][0]).shape[0] > 300
    assert '| metric | smbsc | fl | fl / smbsc |' in (tmp_path / 'c.md').read_text()


def test_any_plant_and_more_than_two_runs(tmp_path, capsys):
    fb = str(BAGS / 'fourbar_clearance')
    assert main(['compare', fb, fb, fb, '--plots', str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert 'fourbar: impacts' in out and out.count(' 1  ') >= 1
    assert 'fourbar_clearance (2) / fourbar_clearance (1)' in out
    # different plants share no metric: said, exit 1
    assert main(['compare', fb, str(BAGS / 'train_passenger')]) == 1
    assert 'share no metric' in capsys.readouterr().err
