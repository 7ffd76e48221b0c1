"""The continuum scenario as a ROS graph: agreement with batch, bad input, no NaN."""
import subprocess
import sys
import time

import numpy as np
import pytest

from admt_ros.core import scenario as scn
from admt_ros.harness import node_command, run_scenario


def _compare(graph, batch):
    assert len(graph.t) == len(batch.t)
    assert np.array_equal(graph.t, batch.t)
    for name in ('q', 'qd', 'u', 'effort', 'q_ref'):
        assert np.max(np.abs(getattr(graph, name) - getattr(batch, name))) <= 1e-9, name
    for k in batch.outputs:
        assert np.max(np.abs(graph.outputs[k] - batch.outputs[k])) <= 1e-9, k


def test_lockstep_graph_in_separate_processes_matches_batch():
    s = scn.load('continuum_circle_smbsc').with_overrides(duration=0.05)
    res = run_scenario(s, mode='subprocess')
    assert res.returncodes == {'smbsc_controller': 0, 'continuum_plant': 0}, res.logs
    _compare(res.signals, scn.run_batch(s))


def test_inprocess_graph_matches_batch_for_fl_point_to_point():
    s = scn.load('continuum_point_to_point_fl').with_overrides(duration=0.05)
    res = run_scenario(s, mode='inprocess')
    assert res.plant_error is None
    _compare(res.signals, scn.run_batch(s))
    # the recording holds everything the analysis needs
    for topic in ('/continuum/joint_states', '/continuum/effort_command', '/continuum/reference',
                  '/continuum/end_effector', '/continuum/end_effector_reference', '/clock', '/continuum/markers'):
        assert res.messages[topic], topic


def test_model_mismatch_changes_commands_but_not_the_protocol():
    s = scn.load('continuum_point_to_point_fl').with_overrides(duration=0.02)
    s.controller.params['model_mass_scale'] = 1.5
    res = run_scenario(s, mode='inprocess')
    b = scn.run_batch(s)          # the batch path applies the same mismatch
    _compare(res.signals, b)
    nominal = scn.run_batch(scn.load('continuum_point_to_point_fl').with_overrides(duration=0.02))
    assert np.max(np.abs(b.u - nominal.u)) > 1e-3


def test_diverging_plant_stops_and_never_publishes_nan():
    # the plant's integrator is stable at any step (docs/continuum.md §4); an absurd disturbance
    # from 0.05 s on overflows the accelerations instead
    s = scn.load('continuum_circle_smbsc').with_overrides(duration=0.1)
    s.plant.params.update(disturbance=[1e308] * 8, disturbance_start=0.05, disturbance_end=1.0)
    batch = scn.run_batch(s)
    assert batch.error is not None and batch.error.startswith('t=0.050000s')
    res = run_scenario(s, mode='inprocess')
    assert res.plant_error is not None and 'non-finite' in res.plant_error
    for topic, msgs in res.messages.items():
        for _, m in msgs:
            for field in ('position', 'velocity', 'effort'):
                vals = getattr(m, field, None)
                if vals is not None and not isinstance(vals, (str, bytes)):
                    assert np.all(np.isfinite(np.asarray(vals, float))), topic
    from diagnostic_msgs.msg import DiagnosticStatus
    levels = [st.level for _, m in res.messages['/diagnostics'] for st in m.status]
    assert DiagnosticStatus.ERROR in levels
    assert len(res.signals) == len(batch)


@pytest.mark.parametrize('node,args,needle', [
    ('continuum_plant', ['-p', 'mass:=[0.2, -0.15, 0.15, 0.1]'], "parameter 'mass': must be a list of numbers > 0"),
    ('continuum_plant', ['-p', 'inertia:=[0.001, 0.001]'], "parameter 'inertia': must have 4 elements"),
    ('continuum_plant', ['-p', 'time_mode:=fast'], "parameter 'time_mode': must be one of 'lockstep', 'realtime'"),
    ('smbsc_controller', ['-p', 'switching:=tanh'], "parameter 'switching': must be one of 'continuous', 'sign', 'unit_vector'"),
    ('fl_controller', ['-p', 'kp:=[1.0, 2.0]'], "parameter 'kp': must have 1 or 8 elements"),
])
def test_bad_parameter_exits_nonzero_with_one_line(ros_domain, node, args, needle):
    p = subprocess.run(node_command(node) + ['--ros-args'] + args, capture_output=True, text=True, timeout=60)
    assert p.returncode == 2
    lines = [ln for ln in (p.stdout + p.stderr).splitlines() if ln.strip()]
    assert len(lines) == 1, lines
    assert needle in lines[0]


def test_bad_commands_are_rejected_counted_and_timeout_gives_zero_effort(ros_domain):
    import rclpy
    from rclpy.context import Context
    from rclpy.experimental import EventsExecutor
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState

    from admt_ros.ros.msgs import QOS
    from admt_ros.ros.plant_node import PlantNode

    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    try:
        plant = PlantNode('continuum', context=ctx, parameter_overrides=[
            Parameter('time_mode', value='realtime'), Parameter('dt', value=1e-3),
            Parameter('command_timeout', value=2.0), Parameter('damping', value=True)])
        talker = rclpy.create_node('talker', context=ctx)
        pub = talker.create_publisher(JointState, '/continuum/effort_command', QOS)
        seen = []
        talker.create_subscription(JointState, '/continuum/joint_states', lambda m: seen.append(m), QOS)
        ex = EventsExecutor(context=ctx)
        ex.add_node(plant)
        ex.add_node(talker)

        def spin(sec):
            end = time.monotonic() + sec
            while time.monotonic() < end:
                ex.spin_once(timeout_sec=0.01)

        def spin_until(cond, timeout=120.0):
            end = time.monotonic() + timeout
            while not cond() and time.monotonic() < end:
                ex.spin_once(timeout_sec=0.01)
            return cond()
        assert spin_until(lambda: plant.state == 'running')      # bound to the talker (no ~/ready)
        assert plant.bound == '/talker'
        joints = list(plant.model.joint_names)
        assert list(plant.command_names) == joints                # commands name the actuated joints
        good = JointState(name=joints, effort=[0.5] * 8)
        pub.publish(good)
        assert spin_until(lambda: np.allclose(plant.u, 0.5))
        # any order; the input names (F_s1 ...) are aliases; name-less in input order
        pub.publish(JointState(name=joints[::-1], effort=[float(i) for i in range(8)]))
        assert spin_until(lambda: np.allclose(plant.u, np.arange(8.0)[::-1]))
        pub.publish(JointState(name=list(plant.model.input_names), effort=[0.25] * 8))
        assert spin_until(lambda: np.allclose(plant.u, 0.25))
        pub.publish(JointState(effort=[0.5] * 8))
        assert spin_until(lambda: np.allclose(plant.u, 0.5))
        pub.publish(JointState(name=['a'] * 8, effort=[1.0] * 8))                        # wrong names
        pub.publish(JointState(name=joints, effort=[1.0] * 7))                           # wrong count
        pub.publish(JointState(name=joints, effort=[float('nan')] * 8))
        assert spin_until(lambda: plant.counts['rejected_commands'] == 3)
        spin(0.05)
        assert plant.counts['rejected_commands'] == 3
        assert np.allclose(plant.u, 0.5)             # the last valid command is kept
        assert spin_until(lambda: np.allclose(seen[-1].effort, 0.5))
        # > command_timeout (2 s) without a valid command
        assert spin_until(lambda: plant.stepper.no_cmd and len(seen) and np.allclose(seen[-1].effort, 0.0))
        assert np.allclose(seen[-1].effort, 0.0)     # zero effort applied, and published as applied
        ex.shutdown()
        plant.destroy_node()
        talker.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)


def test_core_never_imports_rclpy():
    code = ('import sys, admt_ros.core.sim, admt_ros.core.scenario, admt_ros.models.continuum, '
            'admt_ros.control.smbsc, admt_ros.control.fl, admt_ros.reproduce.continuum, admt_ros.cli; '
            'import pkgutil, importlib, admt_ros; '
            '[importlib.import_module(m.name) for m in pkgutil.walk_packages(admt_ros.__path__, "admt_ros.") '
            ' if not (m.name.startswith("admt_ros.ros") or m.name.startswith("admt_ros.harness"))]; '
            'print("rclpy" in sys.modules)')
    p = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == 'False'


def test_realtime_mode_holds_the_latest_command():
    s = scn.load('continuum_point_to_point_fl').with_overrides(duration=0.3, dt=1e-3, mode='realtime')
    res = run_scenario(s, mode='inprocess')
    assert res.plant_error is None
    sig = res.signals
    assert np.all(np.diff(sig.t) > 0) and sig.t[-1] == pytest.approx(0.3)
    # every effort the plant applied is zero (before the first command) or a command the controller sent
    sent = {tuple(np.round(m.effort, 12)) for _, m in res.messages['/continuum/effort_command']}
    applied = {tuple(np.round(e, 12)) for e in sig.effort}
    assert applied - sent <= {tuple([0.0] * 8)}
    assert len(applied & sent) > 10


def test_markers_draw_the_arm_in_the_world_frame():
    from visualization_msgs.msg import Marker
    s = scn.load('continuum_circle_smbsc').with_overrides(duration=0.02)
    res = run_scenario(s, mode='inprocess')
    arrays = [m for _, m in res.messages['/continuum/markers']]
    assert arrays
    strip = [mk for mk in arrays[0].markers if mk.type == Marker.LINE_STRIP][0]
    assert strip.header.frame_id == 'world' and len(strip.points) == 5       # base + 4 module tips
    tip = strip.points[-1]
    ee = res.messages['/continuum/end_effector'][0][1].point
    assert (tip.x, tip.y, tip.z) == pytest.approx((ee.x, ee.y, ee.z), abs=1e-12)
    assert all(np.isfinite([p.x, p.y, p.z]).all() for mk in arrays[0].markers for p in mk.points)


def test_run_cli_refuses_a_non_empty_record_dir_in_one_line(tmp_path, capsys):
    from admt_ros.cli import main
    (tmp_path / 'bag').mkdir()
    (tmp_path / 'bag' / 'x').write_text('taken')
    assert main(['run', 'continuum_circle_fl', '--duration', '0.01', '--record', str(tmp_path / 'bag')]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "argument --record: bag directory" in err[0]


def test_a_chosen_domain_id_is_used():
    from admt_ros.harness import domain_pool
    pool = domain_pool()
    dom = 150 if 150 not in pool else min(pool) - 1      # outside the pool the other tests draw from
    s = scn.load('continuum_circle_fl').with_overrides(duration=0.005)
    res = run_scenario(s, mode='inprocess', domain_id=dom)
    assert res.domain_id == dom and len(res.signals) == round(s.duration / s.dt) + 1
