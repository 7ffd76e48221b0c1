"""Train plant through the ROS graph: recorded to a bag, `admt-ros analyze` on the bag gives
the same Sperling values as the batch path (fast block path and generic lockstep path)."""
import json

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from admt_ros.analysis.sperling import sperling  # noqa: E402
from admt_ros.core.scenario import build_plant, load, run_batch  # noqa: E402
from admt_ros.harness import run_scenario  # noqa: E402

DUR = 4.0


@pytest.fixture(scope='module')
def graph_run(tmp_path_factory):
    d = tmp_path_factory.mktemp('train') / 'bag'
    res = run_scenario('train_passenger', mode='inprocess', duration=DUR, record_dir=d)
    return d, res


def test_graph_equals_batch(graph_run):
    d, res = graph_run
    assert res.plant_error is None
    g = res.signals
    s = load('train_passenger').with_overrides(duration=DUR)
    b = run_batch(s)
    assert len(g.t) == len(b.t) == int(round(DUR / 0.002)) + 1
    np.testing.assert_array_equal(g.q, b.q)
    for name in ('imu_front', 'imu_centre', 'imu_rear'):
        np.testing.assert_array_equal(g.outputs[name], b.outputs[name])
    js = res.messages['/train/joint_states']
    assert list(js[0][1].name)[:5] == ['carbody_y', 'carbody_z', 'carbody_roll', 'carbody_pitch', 'carbody_yaw']
    assert any(len(m.markers) == 7 for _, m in res.messages['/train/markers'])
    # the fast block path used by `reproduce train` gives the same accelerations
    fast = build_plant(s).simulate_fast(DUR, dt=0.002)
    np.testing.assert_allclose(fast['acc'][:, 1, :], b.outputs['imu_centre'], rtol=1e-8, atol=1e-10)


def test_analyze_bag_gives_batch_sperling(graph_run, tmp_path):
    from admt_ros.cli import main
    d, _ = graph_run
    out = tmp_path / 'rep.json'
    assert main(['analyze', str(d), '--json', str(out), '--quiet']) == 0
    rep = json.loads(out.read_text())
    got = {(e['topic'], e['axis']): e for e in rep['sperling']}
    assert len(got) == 6
    s = load('train_passenger').with_overrides(duration=DUR)
    fast = build_plant(s).simulate_fast(DUR, dt=0.002)
    for i, pos in enumerate(('front', 'centre', 'rear')):
        for axis, ax in (('vertical', 2), ('lateral', 1)):
            e = got[(f'/train/imu_{pos}', axis)]
            ref = sperling(fast['acc'][:, i, ax], 500.0, axis=axis)
            assert e['n_samples'] == len(fast['t'])
            assert e['ride_quality'] == pytest.approx(ref.ride_quality, rel=1e-9)
            assert e['ride_comfort'] == pytest.approx(ref.ride_comfort, rel=1e-9)
            assert 0.5 < ref.ride_comfort < 6.0


@pytest.mark.parametrize('arg, name', [('speed:=0.0', "'speed'"), ('track_class:=7', "'track_class'"),
                                       ('dt:=0.01', "'dt'"), ('wavelength_band:=[0.3, 304.8]', "'wavelength_band'")])
def test_node_refuses_bad_parameters_at_startup(ros_domain, arg, name):
    import subprocess
    import sys
    from pathlib import Path
    exe = Path(sys.executable).with_name('train_plant')
    extra = ['-p', 'speed:=100.0'] if 'wavelength' in arg else []
    r = subprocess.run([str(exe), '--ros-args', '-p', arg] + extra, capture_output=True, text=True, timeout=600)
    assert r.returncode == 2
    lines = [ln for ln in (r.stdout + r.stderr).splitlines() if ln.strip()]
    assert len(lines) == 1 and name in lines[0], lines


def test_params_file_reaches_the_namespaced_node(ros_domain):
    # config/train.yaml's '/**' section (wait_for_command: false) must reach /train/train_plant:
    # otherwise the node would wait for an effort_command forever
    import subprocess
    import sys
    from pathlib import Path

    from admt_ros.core.scenario import config_dir
    exe = Path(sys.executable).with_name('train_plant')
    r = subprocess.run([str(exe), '--ros-args', '--params-file', str(config_dir() / 'train.yaml'),
                        '-p', 'duration:=0.2'], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
