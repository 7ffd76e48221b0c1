"""`admt-ros analyze` on a recorded graph run gives the batch reproduction's figures."""
import json

import pytest

from admt_ros.cli import main
from admt_ros.core import scenario as scn
from admt_ros.harness import run_scenario
from admt_ros.reproduce.continuum import metrics


def test_end_effector_mse_from_the_bag_equals_the_batch_metric(tmp_path):
    s = scn.load('continuum_circle_fl').with_overrides(duration=0.05)
    run_scenario(s, mode='inprocess', record_dir=tmp_path / 'bag')
    assert main(['analyze', str(tmp_path / 'bag'), '--json', str(tmp_path / 'r.json')]) == 0
    rep = json.loads((tmp_path / 'r.json').read_text())
    ee = {e['signal']: e for e in rep['tracking'] if e['topic'] == '/continuum/end_effector'}
    plant, ctrl, ref = scn.build(s)
    from admt_ros.core.sim import simulate
    m = metrics('circle', 'fl', simulate(plant, ctrl, ref, duration=s.duration, dt=s.dt), plant)
    assert ee['|e|']['mse'] == pytest.approx(m['ee_mse_m2'], rel=1e-9)
    joints = {e['signal']: e['mse'] for e in rep['tracking'] if e['topic'] == '/continuum/joint_states'}
    assert [joints[n] for n in plant.joint_names] == pytest.approx(m['joint_mse'], rel=1e-9)
