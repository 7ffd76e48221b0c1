"""The 3PRR scenario through the ROS graph (harness) agrees with the batch path."""
import numpy as np
import pytest

pytest.importorskip('rclpy')

from admt_ros.core import scenario as scn  # noqa: E402
from admt_ros.harness import run_scenario  # noqa: E402

DUR = 0.15


def _compare(graph, batch):
    assert len(graph.t) == len(batch.t) == int(round(DUR / 1e-3)) + 1
    assert np.array_equal(graph.t, batch.t)
    for name in ('q', 'qd', 'u', 'effort', 'q_ref', 'qd_ref'):
        assert np.max(np.abs(getattr(graph, name) - getattr(batch, name))) <= 1e-9, name
    for k in ('platform', 'link_angles', 'platform_coordinates'):
        assert np.max(np.abs(graph.outputs[k] - batch.outputs[k])) <= 1e-9, k


def test_fuzzy_rehab_graph_matches_batch_inprocess():
    s = scn.load('prr3_rehab_fuzzy').with_overrides(duration=DUR)
    res = run_scenario(s, mode='inprocess')
    assert res.plant_error is None
    b = scn.run_batch(s)
    _compare(res.signals, b)
    assert np.max(np.abs(b.u)) > 1.0          # the controller is really acting
    js = res.messages['/prr3/joint_states']
    assert list(js[0][1].name) == ['slider_1', 'slider_2', 'slider_3']
    for topic in ('/prr3/effort_command', '/prr3/platform', '/prr3/link_angles', '/prr3/markers', '/clock'):
        assert res.messages[topic], topic


def test_smbsc_on_reduced_model_graph_matches_batch_subprocess():
    s = scn.load('prr3_rehab_smbsc').with_overrides(duration=DUR)
    res = run_scenario(s, mode='subprocess')
    assert res.returncodes == {'smbsc_controller': 0, 'prr3_plant': 0}, getattr(res, 'logs', '')
    _compare(res.signals, scn.run_batch(s))


@pytest.mark.parametrize('node,args,needle', [
    ('prr3_plant', ['-p', 'branches:=[1, 1, 1]'], "parameter 'branches': legs 2 and 3 must be in opposite branches"),
    ('fuzzy_controller', ['-p', 'plant:=prr3', '-p', 'reference:=rehab', '-p', 'reference.height:=0.7'],
     "parameter 'reference.amplitude': reference unreachable at t=0.0000 s"),
])
def test_bad_input_exits_with_one_line(ros_domain, node, args, needle):
    import subprocess

    from admt_ros.harness import node_command
    p = subprocess.run(node_command(node) + ['--ros-args'] + args, capture_output=True, text=True, timeout=90)
    assert p.returncode == 2
    lines = [ln for ln in (p.stdout + p.stderr).splitlines() if ln.strip()]
    assert len(lines) == 1, lines
    assert needle in lines[0]


def test_recorded_prr3_bag_analysis_equals_batch_errors(tmp_path):
    import json

    from admt_ros.cli import main
    s = scn.load('prr3_rehab_fuzzy').with_overrides(duration=0.1)
    bag = tmp_path / 'bag'
    res = run_scenario(s, mode='inprocess', record_dir=bag)
    assert res.plant_error is None
    out = tmp_path / 'an.json'
    assert main(['analyze', str(bag), '--json', str(out), '--quiet']) == 0
    rows = {r['signal']: r for r in json.loads(out.read_text())['tracking'] if r['topic'] == '/prr3/joint_states'}
    b = scn.run_batch(s)
    e = b.q - b.q_ref
    for j, name in enumerate(b.joint_names):
        assert rows[name]['n_samples'] == len(b.t)
        assert abs(rows[name]['max_abs'] - np.max(np.abs(e[:, j]))) < 1e-9
        assert abs(rows[name]['mse'] - np.mean(e[:, j] ** 2)) < 1e-12


def test_decimated_references_with_recording(tmp_path):
    """reference_period > 0 with --record: the platform reference (a 7-value pose) is published every
    5th step; the signals have NaN rows as wide as the pose where it was not (this raised a
    ValueError: rows padded with 3 NaN)."""
    s = scn.load('prr3_rehab_fuzzy').with_overrides(duration=0.02)
    res = run_scenario(s, mode='inprocess', record_dir=tmp_path / 'bag', controller_params={'reference_period': 0.005})
    assert res.plant_error is None
    g = res.signals
    pr = g.ref_task['platform_reference']
    assert pr.shape == (len(g.t), 7)
    have = np.isfinite(pr).all(axis=1)
    assert np.array_equal(have, np.isfinite(g.q_ref).all(axis=1))
    assert np.array_equal(np.flatnonzero(have), np.arange(0, len(g.t), 5))
    assert np.isnan(pr[~have]).all()
    b = scn.run_batch(s)
    assert np.max(np.abs(pr[have] - b.ref_task['platform_reference'][have])) <= 1e-9
