"""Four-bar through the ROS graph (harness) agrees with the batch path; bag analysis."""
import json

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from admt_ros.core.scenario import load, run_batch  # noqa: E402
from admt_ros.harness import run_scenario  # noqa: E402

DUR = 0.3


@pytest.fixture(scope='module')
def graph_run(tmp_path_factory):
    d = tmp_path_factory.mktemp('fb') / 'bag'
    res = run_scenario('fourbar_clearance', mode='inprocess', duration=DUR, record_dir=d)
    return d, res


def test_graph_equals_batch(graph_run):
    d, res = graph_run
    assert res.plant_error is None
    g = res.signals
    b = run_batch(load('fourbar_clearance').with_overrides(duration=DUR))
    assert len(g.t) == len(b.t) == int(round(DUR / 1e-3)) + 1
    assert np.array_equal(g.t, b.t)
    np.testing.assert_array_equal(g.q, b.q)
    np.testing.assert_array_equal(g.qd, b.qd)
    np.testing.assert_array_equal(g.effort, b.effort)
    for name in ('clearance', 'contact'):
        np.testing.assert_array_equal(g.outputs[name], b.outputs[name])
    assert b.outputs['contact'][-1, 2] >= 20  # impacts happened in the window
    js = res.messages['/fourbar/joint_states']
    assert list(js[0][1].name) == ['crank', 'coupler', 'rocker']
    assert any(len(m.markers) >= 6 for _, m in res.messages['/fourbar/markers'])


def test_analyze_fourbar_bag(graph_run, tmp_path):
    from admt_ros.analysis.nonlinear import fourbar_metrics
    from admt_ros.cli import main
    from admt_ros.models.fourbar import FourBarPlant
    d, res = graph_run
    out = tmp_path / 'rep.json'
    assert main(['analyze', str(d), '--json', str(out), '--quiet']) == 0
    rep = json.loads(out.read_text())
    fb = rep['fourbar']
    ref = fourbar_metrics(FourBarPlant(configuration='clearance').run(DUR))
    assert fb['impacts'] == ref['impacts']
    assert fb['max_contact_force_n'] == pytest.approx(ref['max_contact_force_n'])
    assert fb['follower_max_accel_rad_s2'] == pytest.approx(ref['follower_max_accel_rad_s2'])
