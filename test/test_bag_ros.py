"""Recorder / player / live analysis on the ROS graph (harness runs, isolated domains)."""
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from admt_ros.bag.reader import BagReader  # noqa: E402
from admt_ros.core import scenario as scn  # noqa: E402
from admt_ros.harness import graph_spec, node_command, run_scenario  # noqa: E402

SCEN = 'continuum_circle_smbsc'
DUR = 0.5      # 501 control steps at the scenario's 1 ms


def _decoded(d, topic):
    r = BagReader(d)
    return [(m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec, m)
            for _, m in r.decoded(topics=[topic])]


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    d = tmp_path_factory.mktemp('rec') / 'bag'
    res = run_scenario(SCEN, mode='inprocess', duration=DUR, record_dir=d)
    return d, res


def test_harness_run_recorded_completely(recorded):
    d, res = recorded
    r = BagReader(d)
    assert not r.problems and r.metadata['message_count'] == r.message_count
    assert not res.lost
    n = int(round(DUR / scn.load(SCEN).dt)) + 1
    for topic, (tname, role) in res.spec.topics.items():
        # the bag holds exactly what the plant and the controller reported publishing
        assert r.topics[topic].message_count == res.expected[topic], topic
    # no resends: every recorded topic holds each sim time once
    for topic in ('/continuum/joint_states', '/continuum/effort_command', '/continuum/reference',
                  '/continuum/end_effector', '/continuum/end_effector_reference', '/clock', '/continuum/markers'):
        stamps = [m.publish_time for m in r.messages(topics=[topic])]
        assert len(stamps) == len(set(stamps)), topic
        if topic != '/continuum/markers':
            assert len(stamps) == n, topic
    # the harness read its signals back from the bag
    assert len(res.signals) == n and res.record_dir == str(d)
    js = _decoded(d, '/continuum/joint_states')
    assert [list(m.position) for _, m in js] == [list(q) for q in res.signals.q]
    cmd = _decoded(d, '/continuum/effort_command')
    assert list(cmd[0][1].name) == ['s1', 's2', 's3', 's4', 'theta1', 'theta2', 'theta3', 'theta4']
    assert cmd[0][1].header.frame_id == '/continuum/smbsc_controller'
    js = next(m for m in BagReader(d).messages(topics=['/continuum/joint_states']))
    assert js.publish_time == 0 and js.log_time > 1.6e18        # sim stamp / receive wall time


def test_run_record_prints_the_counts_read_from_the_bag(tmp_path, capfd):
    from admt_ros.cli import main
    bag = tmp_path / 'b'
    assert main(['run', 'fourbar_ideal', '--duration', '0.05', '--mode', 'inprocess', '--record', str(bag),
                 '--json', str(tmp_path / 's.json')]) == 0
    out = capfd.readouterr().out
    assert f'messages per topic (read from the bag {bag}):' in out
    r = BagReader(bag)
    assert f'  /fourbar/joint_states: {r.topics["/fourbar/joint_states"].message_count}' in out
    assert r.topics['/fourbar/joint_states'].message_count == 51
    import json
    s = json.loads((tmp_path / 's.json').read_text())
    assert s['topics_source'] == 'bag' and s['topics']['/fourbar/joint_states'] == 51 and s['lost'] == {}
    for key in ('real_time_factor', 'late_steps', 'held_commands', 'startup_s', 'steps_per_s', 'harness_startup_s',
                'plant_cpu_to_first_step_s'):
        assert key in s and s[key] is not None, key
    # startup_s counts from this process's start, before the harness was called
    assert s['startup_s'] > s['harness_startup_s'] > 0 and s['plant_cpu_to_first_step_s'] > 0


def test_payload_bytes_identical_to_wire(ros_domain, tmp_path):
    """An independent raw subscriber sees exactly the bytes the recorder stored."""
    from rclpy.context import Context
    from rclpy.experimental import EventsExecutor
    from sensor_msgs.msg import Imu, JointState

    from admt_ros.ros.msgs import QOS
    from admt_ros.ros.recorder import BagRecorder
    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    try:
        node = rclpy.create_node('pub', context=ctx)
        pj = node.create_publisher(JointState, '/w/joint_states', QOS)
        pi = node.create_publisher(Imu, '/w/imu', QOS)
        wire = {'/w/joint_states': [], '/w/imu': []}
        node.create_subscription(JointState, '/w/joint_states', wire['/w/joint_states'].append, QOS, raw=True)
        node.create_subscription(Imu, '/w/imu', wire['/w/imu'].append, QOS, raw=True)
        rec = BagRecorder(output=tmp_path / 'bag', topics=['/w/joint_states', '/w/imu'], context=ctx)
        ex = EventsExecutor(context=ctx)
        ex.add_node(node)
        ex.add_node(rec)
        end = time.monotonic() + 10
        while (pj.get_subscription_count() < 2 or pi.get_subscription_count() < 2) and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.02)
        js, imu = JointState(), Imu()
        js.name = ['a', 'b']
        for k in range(60):
            js.header.stamp.sec, js.header.stamp.nanosec = k, 7
            js.header.frame_id = 'x' * (k % 7)              # moves the alignment padding
            js.position = [0.1 * k, -1.0]
            imu.header.stamp.sec = k
            imu.linear_acceleration.z = 9.81 + 0.01 * k
            pj.publish(js)
            pi.publish(imu)
            end = time.monotonic() + 5
            while (rec.counts['/w/joint_states'] < k + 1 or rec.counts['/w/imu'] < k + 1 or
                   len(wire['/w/imu']) < k + 1) and time.monotonic() < end:
                ex.spin_once(timeout_sec=0.01)
        summary = rec.close()
        ex.shutdown()
    finally:
        rclpy.shutdown(context=ctx)
    assert summary['topics'] == {'/w/joint_states': 60, '/w/imu': 60} and not summary['dropped']
    r = BagReader(tmp_path / 'bag')
    for topic, sent in wire.items():
        got = [m.data for m in r.messages(topics=[topic])]
        assert got == [bytes(b) for b in sent]
    pub_times = [m.publish_time for m in r.messages(topics=['/w/joint_states'])]
    assert pub_times == [k * 1_000_000_000 + 7 for k in range(60)]


def test_record_all_skips_hidden_topics_unless_named(ros_domain, tmp_path):
    """As ``ros2 bag record -a``: /_admt_ros/node_starts and the like are not recorded by
    default; named in ``topics`` they are."""
    from rclpy.context import Context
    from rclpy.experimental import EventsExecutor
    from std_msgs.msg import String

    from admt_ros.ros.msgs import QOS
    from admt_ros.ros.recorder import BagRecorder
    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    try:
        node = rclpy.create_node('pub', context=ctx)
        pubs = {t: node.create_publisher(String, t, QOS) for t in ('/h/data', '/_h/secret')}
        recs = {'all': BagRecorder(output=tmp_path / 'all', topics=[], context=ctx),
                'named': BagRecorder(output=tmp_path / 'named', topics=['/_h/secret'], context=ctx)}
        ex = EventsExecutor(context=ctx)
        for n in [node, *recs.values()]:
            ex.add_node(n)
        end = time.monotonic() + 10
        while not {'/h/data', '/_h/secret'} <= {t for t, _ in recs['all'].get_topic_names_and_types()} \
                and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.02)
        recs['all']._discover()            # a discovery pass that sees both topics
        # wait for every subscriber it made
        want = {'/h/data': 1, '/_h/secret': 1 + ('/_h/secret' in recs['all'].subs)}
        while any(pubs[t].get_subscription_count() < n for t, n in want.items()) and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.02)
        for p in pubs.values():
            p.publish(String(data='x'))
        end = time.monotonic() + 5
        while (recs['all'].counts.get('/h/data', 0) < 1 or recs['named'].counts.get('/_h/secret', 0) < 1 or
               recs['all'].counts.get('/_h/secret', 1) < 1) and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.02)
        assert '/_h/secret' not in recs['all'].subs
        summaries = {k: r.close() for k, r in recs.items()}
        ex.shutdown()
    finally:
        rclpy.shutdown(context=ctx)
    assert summaries['all']['topics'].get('/h/data') == 1
    assert not any(t.startswith('/_') or '/_' in t for t in summaries['all']['topics']), summaries['all']['topics']
    assert summaries['named']['topics'] == {'/_h/secret': 1}


def test_lockstep_runs_are_deterministic(recorded, tmp_path):
    d1, _ = recorded
    run_scenario(SCEN, mode='inprocess', duration=DUR, record_dir=tmp_path / 'b2')
    r1, r2 = BagReader(d1), BagReader(tmp_path / 'b2')
    for topic in ('/continuum/joint_states', '/continuum/effort_command', '/continuum/reference',
                  '/continuum/end_effector', '/continuum/end_effector_reference', '/clock'):
        p1 = [m.data for m in r1.messages(topics=[topic])]
        p2 = [m.data for m in r2.messages(topics=[topic])]
        assert len(p1) > 10 and p1 == p2, topic


def test_sigkill_then_reindex(ros_domain, tmp_path):
    from rclpy.context import Context
    from rclpy.experimental import EventsExecutor
    from sensor_msgs.msg import JointState

    from admt_ros.ros.msgs import QOS
    bag = tmp_path / 'killed'
    env = dict(os.environ)
    proc = subprocess.Popen(node_command('bag_recorder') + [
        '--ros-args', '-p', f'output:={bag}', '-p', "topics:=['/k/joint_states']",
        '-p', 'flush_period:=0.1', '-p', 'chunk_size:=2048'],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    sent = []
    try:
        node = rclpy.create_node('killer', context=ctx)
        pub = node.create_publisher(JointState, '/k/joint_states', QOS)
        ex = EventsExecutor(context=ctx)
        ex.add_node(node)
        end = time.monotonic() + 20
        while pub.get_subscription_count() < 1 and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        assert pub.get_subscription_count() == 1, 'recorder never subscribed'
        time.sleep(0.3)
        m = JointState()
        m.name = ['q']
        for k in range(300):
            m.header.stamp.sec = k
            m.position = [float(k)]
            pub.publish(m)
            sent.append(k)
            ex.spin_once(timeout_sec=0.003)
        time.sleep(0.5)                          # > flush_period: chunks on disk
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        ex.shutdown()
    finally:
        rclpy.shutdown(context=ctx)
        if proc.poll() is None:
            proc.kill()
    assert not (bag / 'metadata.yaml').exists()
    r = BagReader(bag)                           # opens without metadata.yaml, says what broke
    assert any('killed_0.mcap' in p for p in r.problems)
    before = [m.data for m in r.messages()]
    assert len(before) > 200
    out = subprocess.run([sys.executable, '-m', 'admt_ros.cli', 'bag', 'reindex', str(bag)],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert 'metadata.yaml written' in out.stdout
    r2 = BagReader(bag)
    assert not r2.problems and r2.metadata['message_count'] == len(before)
    stamps = [m.header.stamp.sec for _, m in r2.decoded()]
    assert stamps == sent[:len(stamps)]          # a complete prefix, in order


def _controller_node(kind, ctx, ns='/continuum'):
    from admt_ros.core import scenario as scn
    from admt_ros.harness import _params_list
    from admt_ros.ros.controller_node import ControllerNode
    s = scn.load(f'continuum_circle_{kind}')
    spec = graph_spec(s, record=False, collect=False)
    params = dict(spec.controller_params)
    return ControllerNode(kind, namespace=ns, context=ctx, parameter_overrides=_params_list(params))


def _replay_into_controller(bag, kind, out, domain):
    from rclpy.context import Context
    from rclpy.experimental import EventsExecutor

    from admt_ros.ros.player import BagPlayer
    from admt_ros.ros.recorder import BagRecorder
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    nodes = []
    try:
        ctrl = _controller_node(kind, ctx)
        rec = BagRecorder(output=out, topics=['/continuum/effort_command'], context=ctx)
        player = BagPlayer(bag, context=ctx, topics=['/continuum/joint_states'], fast=True,
                           wait_for_subscribers=1, step_topic='/continuum/joint_states',
                           ack_topic='/continuum/effort_command', ack_timeout=5.0)
        nodes = [ctrl, rec, player]
        ex = EventsExecutor(context=ctx)
        for n in nodes:
            ex.add_node(n)
        end = time.monotonic() + 60
        while not player.finished and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.02)
        t = time.monotonic() + 0.3
        while time.monotonic() < t:
            ex.spin_once(timeout_sec=0.02)
        rec.close()
        player.close()
        ex.shutdown()
        return player
    finally:
        for n in nodes:
            n.destroy_node()
        rclpy.shutdown(context=ctx)


def test_replay_states_into_controllers(recorded, ros_domain, tmp_path):
    d, res = recorded
    p = _replay_into_controller(d, 'smbsc', tmp_path / 'smbsc', ros_domain)
    assert p.ack_timeouts == 0
    orig = {t: list(m.effort) for t, m in _decoded(d, '/continuum/effort_command')}
    again = {t: list(m.effort) for t, m in _decoded(tmp_path / 'smbsc', '/continuum/effort_command')}
    assert set(again) == set(orig)
    # the same law on the same states gives the same commands (open-loop recomputation)
    for t in orig:
        assert np.allclose(again[t], orig[t], rtol=1e-12, atol=1e-12), t
    p = _replay_into_controller(d, 'fl', tmp_path / 'fl', ros_domain)
    fl = {t: np.array(m.effort) for t, m in _decoded(tmp_path / 'fl', '/continuum/effort_command')}
    assert set(fl) == set(orig)
    assert any(not np.allclose(fl[t], orig[t]) for t in orig)     # another law: other efforts


def test_replay_into_live_analysis_node_matches_offline(recorded, ros_domain, tmp_path):
    from rclpy.context import Context
    from rclpy.experimental import EventsExecutor

    from admt_ros.analysis.cli import analyze
    from admt_ros.ros.analysis_node import AnalysisNode
    from admt_ros.ros.player import BagPlayer
    d, _ = recorded
    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    diag = []
    try:
        an = AnalysisNode(context=ctx, period=0.2, report=str(tmp_path / 'live.json'))
        from diagnostic_msgs.msg import DiagnosticArray
        lis = rclpy.create_node('diag_listener', context=ctx)
        lis.create_subscription(DiagnosticArray, '/diagnostics', diag.append, 10)
        topics = ['/continuum/joint_states', '/continuum/reference', '/continuum/end_effector',
                  '/continuum/end_effector_reference', '/continuum/effort_command']
        ex = EventsExecutor(context=ctx)
        ex.add_node(an)
        ex.add_node(lis)
        player = BagPlayer(d, context=ctx, topics=topics, rate=5.0, wait_for_subscribers=1)
        ex.add_node(player)
        end = time.monotonic() + 60
        while not player.finished and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.02)
        t = time.monotonic() + 0.5
        while time.monotonic() < t:
            ex.spin_once(timeout_sec=0.02)
        live = an.close()
        player.close()
        ex.shutdown()
    finally:
        rclpy.shutdown(context=ctx)
    offline, _ = analyze(d)
    key = lambda e: (e['topic'], e['signal'], e['unit'])          # noqa: E731  ('*' is one entry per unit)
    lv = {key(e): e for e in live['tracking']}
    assert len(lv) == len(offline['tracking']) > 0
    for e in offline['tracking']:
        assert lv[key(e)]['mse'] == pytest.approx(e['mse'], rel=1e-12, abs=1e-300)
        assert lv[key(e)]['n_samples'] == e['n_samples']
    assert (tmp_path / 'live.json').exists()
    assert any(s.name.startswith('analysis: tracking') for a in diag for s in a.status)


@pytest.mark.parametrize('record_with', ['recorder', 'nodes'])
def test_subprocess_recorder_sigint_summary(tmp_path, record_with):
    """The harness stops the recorder only once it holds what the plant and controller reported
    publishing (their 'finished' statuses): the bag is complete, not a race against a sleep.
    record_with='nodes': the plant and controller write their topics themselves and say so."""
    res = run_scenario(SCEN, mode='subprocess', duration=0.2, record_dir=tmp_path / 'sp', record_with=record_with)
    log = res.logs['bag_recorder']
    assert res.returncodes['bag_recorder'] == 0, log
    if record_with == 'recorder':
        assert 'bag_recorder: wrote' in log and '/continuum/joint_states: ' in log
    else:
        assert 'bag_recorder: wrote' in log and '/diagnostics: ' in log and 'joint_states' not in log
        plog = res.logs['continuum_plant']
        assert 'record.dir: wrote' in plog and '/continuum/joint_states: 201' in plog, plog
        clog = res.logs['smbsc_controller']
        assert 'record.dir: wrote' in clog and '/continuum/effort_command: 201' in clog, clog
        assert not res.record_merge['problems']
    assert 'DROPPED' not in log and 'INCOMPLETE' not in log
    r = BagReader(tmp_path / 'sp')
    assert r.metadata is not None and not r.problems
    assert not res.lost
    for topic in res.spec.topics:
        assert r.topics[topic].message_count == res.expected[topic], (topic, log)
    assert res.expected['/continuum/joint_states'] == 201


def test_player_pause_step_resume_and_cli_remap(recorded, ros_domain, tmp_path):
    from rclpy.context import Context
    from rclpy.experimental import EventsExecutor
    from sensor_msgs.msg import JointState
    from std_srvs.srv import Trigger

    from admt_ros.ros.msgs import QOS
    from admt_ros.ros.player import BagPlayer
    d, res = recorded
    n_js = len(res.messages['/continuum/joint_states'])
    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    got, remapped = [], []
    try:
        lis = rclpy.create_node('listener', context=ctx)
        lis.create_subscription(JointState, '/continuum/joint_states', got.append, QOS)
        lis.create_subscription(JointState, '/replayed/js', remapped.append, QOS)
        player = BagPlayer(d, context=ctx, topics=['/continuum/joint_states'], start_paused=True,
                           wait_for_subscribers=1, rate=20.0)
        ex = EventsExecutor(context=ctx)
        ex.add_node(lis)
        ex.add_node(player)
        cli = {n: lis.create_client(Trigger, f'/bag_player/{n}') for n in ('step', 'resume', 'pause')}

        def call(name):
            fut = cli[name].call_async(Trigger.Request())
            end = time.monotonic() + 10
            while not fut.done() and time.monotonic() < end:
                ex.spin_once(timeout_sec=0.02)
            return fut.result()

        for c in cli.values():
            assert c.wait_for_service(timeout_sec=10)
        for _ in range(3):
            assert call('step').success
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.02)
        assert len(got) == 3                     # paused: exactly the stepped messages
        assert call('resume').success
        assert not call('step').success          # stepping needs pause
        end = time.monotonic() + 30
        while not player.finished and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.02)
        end = time.monotonic() + 0.3
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.02)
        player.close()
        assert len(got) == n_js
        assert [m.header.stamp.nanosec for m in got] == \
            [m.header.stamp.nanosec for _, m in res.messages['/continuum/joint_states']]
        # the CLI as a separate process: filter + remap + fast
        env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain))
        proc = subprocess.Popen([sys.executable, '-m', 'admt_ros.cli', 'replay', str(d), '--fast',
                                 '--topic', '/continuum/joint_states',
                                 '--remap', '/continuum/joint_states:=/replayed/js',
                                 '--wait-for-subscribers', '1'], env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        end = time.monotonic() + 60
        while proc.poll() is None and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.02)
        end = time.monotonic() + 0.5
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.02)
        out = proc.communicate(timeout=10)[0]
        ex.shutdown()
    finally:
        rclpy.shutdown(context=ctx)
    assert proc.returncode == 0, out
    assert f'published {n_js} messages' in out
    assert len(remapped) == n_js and len(got) == n_js


def test_bag_analysis_equals_batch_analysis(recorded):
    """The same scenario in batch (core.sim) and through the ROS graph + bag: same report."""
    from admt_ros.analysis.cli import analyze
    from admt_ros.analysis.report import build_report
    from admt_ros.analysis.tracking import SeriesStore
    from admt_ros.core import scenario as scn
    d, _ = recorded
    s = scn.load(SCEN).with_overrides(duration=DUR)
    batch = build_report(SeriesStore.from_simresult(scn.run_batch(s), '/continuum'))
    bag, _ = analyze(d)
    b = {(e['topic'], e['signal'], e['unit']): e for e in batch['tracking']}     # '*' is one entry per unit
    assert len(b) == len(bag['tracking']) > 0
    for e in bag['tracking']:
        assert e['mse'] == pytest.approx(b[(e['topic'], e['signal'], e['unit'])]['mse'], rel=1e-9, abs=1e-15)
    be = {(e['topic'], e['signal']): e for e in batch['effort']}
    for e in bag['effort']:
        assert e['rms'] == pytest.approx(be[(e['topic'], e['signal'])]['rms'], rel=1e-9)


def test_player_clock_offset_loop(recorded, ros_domain):
    from rclpy.context import Context
    from rclpy.experimental import EventsExecutor
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    from admt_ros.ros.msgs import QOS
    from admt_ros.ros.player import BagPlayer
    d, res = recorded
    r = BagReader(d)
    lo, hi = r.time_range()
    # start at the middle state's log time, not the middle of the bag: the bag's range ends with
    # the final /diagnostics statuses, whose lag after the last state is wall time (once, in a
    # loaded run, more than the states' whole span: an offset of half the range skipped them all)
    log_times = [m.log_time for m in r.messages(topics=['/continuum/joint_states'])]
    offset = (log_times[len(log_times) // 2] - lo) * 1e-9
    expect = [m.publish_time for m in r.messages(topics=['/continuum/joint_states'],
                                                 start_ns=lo + int(offset * 1e9))]
    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    js, clk = [], []
    try:
        lis = rclpy.create_node('listener2', context=ctx)
        lis.create_subscription(JointState, '/continuum/joint_states', js.append, QOS)
        lis.create_subscription(Clock, '/clock', clk.append, QOS)
        player = BagPlayer(d, context=ctx, topics=['/continuum/joint_states', '/clock'], clock=True,
                           start_offset=offset, loop=True, rate=5.0, wait_for_subscribers=1)
        ex = EventsExecutor(context=ctx)
        ex.add_node(lis)
        ex.add_node(player)
        end = time.monotonic() + 30
        while len(js) < 2 * len(expect) + 3 and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.02)
        player.close()
        published = player.published
        ex.shutdown()
    finally:
        rclpy.shutdown(context=ctx)
    stamps = [m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for m in js]
    n = len(expect)
    assert 0 < n < len(res.messages['/continuum/joint_states'])           # the offset skipped some
    # (it failed once in a full suite run: one state missing from the first pass, at index 33)
    why = (f'{n} expected a pass, {len(stamps)} received, the player published {published}; first pass: '
           f'missing {sorted(set(expect) - set(stamps[:n]))[:5]}, not expected {sorted(set(stamps[:n]) - set(expect))[:5]}')
    assert stamps[:n] == expect and stamps[n:2 * n] == expect, why          # looped
    # /clock comes from the player (recorded /clock dropped): the state's sim time
    clock_ns = [c.clock.sec * 1_000_000_000 + c.clock.nanosec for c in clk]
    assert clock_ns[:n] == expect


def test_recorder_discovers_all_and_stops_on_sigterm(ros_domain, tmp_path):
    from rclpy.context import Context
    from rclpy.experimental import EventsExecutor
    from geometry_msgs.msg import PointStamped
    from sensor_msgs.msg import JointState

    from admt_ros.ros.msgs import QOS
    bag = tmp_path / 'all'
    proc = subprocess.Popen(node_command('bag_recorder') + ['--ros-args', '-p', f'output:={bag}',
                                                            '-p', 'exclude:=^/ignored'],
                            env=dict(os.environ), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    try:
        node = rclpy.create_node('many', context=ctx)
        pa = node.create_publisher(JointState, '/d/joint_states', QOS)
        pb = node.create_publisher(PointStamped, '/d/tip', QOS)
        pc = node.create_publisher(PointStamped, '/ignored/tip', QOS)
        ex = EventsExecutor(context=ctx)
        ex.add_node(node)
        end = time.monotonic() + 20
        while (pa.get_subscription_count() < 1 or pb.get_subscription_count() < 1) and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        time.sleep(0.3)
        for k in range(20):
            a, b = JointState(), PointStamped()
            a.header.stamp.sec = b.header.stamp.sec = k
            pa.publish(a)
            pb.publish(b)
            pc.publish(b)
            ex.spin_once(timeout_sec=0.01)
        time.sleep(0.5)
        ex.shutdown()
    finally:
        rclpy.shutdown(context=ctx)
    proc.send_signal(signal.SIGTERM)
    out = proc.communicate(timeout=20)[0]
    assert proc.returncode == 0, out
    assert 'bag_recorder: wrote' in out and '/d/tip: 20' in out and '/d/joint_states: 20' in out
    r = BagReader(bag)
    assert r.metadata is not None and '/ignored/tip' not in r.topics
    assert r.topics['/d/tip'].message_count == 20


def test_recorder_that_cannot_keep_up_counts_drops(ros_domain, tmp_path):
    from rclpy.context import Context
    from rclpy.experimental import EventsExecutor
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState

    from admt_ros.ros.msgs import QOS
    from admt_ros.ros.recorder import BagRecorder, format_summary
    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    try:
        node = rclpy.create_node('burst', context=ctx)
        pub = node.create_publisher(JointState, '/s/joint_states', QOS)
        rec = BagRecorder(output=tmp_path / 'slow', topics=['/s/joint_states'], context=ctx,
                          parameter_overrides=[Parameter('max_queue', value=3)])
        slow_write = rec.writer.write

        def write(*a, **k):                     # a writer far slower than the publisher
            time.sleep(0.02)
            return slow_write(*a, **k)
        rec.writer.write = write
        ex = EventsExecutor(context=ctx)
        ex.add_node(node)
        ex.add_node(rec)
        end = time.monotonic() + 10
        while pub.get_subscription_count() < 1 and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.02)
        m = JointState()
        for k in range(100):
            m.header.stamp.sec = k
            pub.publish(m)
            ex.spin_once(timeout_sec=0.001)
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.02)
        s = rec.close()
        ex.shutdown()
    finally:
        rclpy.shutdown(context=ctx)
    d = s['dropped'].get('/s/joint_states', 0)
    n = s['topics']['/s/joint_states']
    assert d > 0 and n > 0
    assert n == BagReader(tmp_path / 'slow').topics['/s/joint_states'].message_count
    assert n == rec.counts['/s/joint_states'] and n + d <= 100   # every received message is stored or counted
    assert f'(DROPPED {d})' in format_summary(s)


def test_marker_arrays_carry_sim_time_as_publish_time(recorded):
    """MarkerArray has no header of its own: its publish_time is the first marker's stamp."""
    d, res = recorded
    r = BagReader(d)
    sim = {t for t, _ in res.messages['/continuum/joint_states']}
    marks = list(r.messages(topics=['/continuum/markers']))
    assert marks
    assert all(m.publish_time in sim for m in marks)
    # so `admt-ros bag info` reports the message time range in simulation time
    end = max(m.publish_time for t in r.topics for m in r.messages(topics=[t]))
    assert end == max(sim)


def _plain(x):
    """rclpy message / our Msg -> nested dicts, lists and floats (comparable)."""
    if hasattr(x, 'get_fields_and_field_types'):
        return {k: _plain(getattr(x, k)) for k in x.get_fields_and_field_types()}
    if hasattr(x, '__dict__') and hasattr(x, '_type'):
        return {k: _plain(v) for k, v in x.__dict__.items()}
    if isinstance(x, (list, tuple, np.ndarray)) or type(x).__name__ == 'array':
        return [_plain(v) for v in x]
    if isinstance(x, (np.generic,)):
        return x.item()
    if isinstance(x, bytes) and len(x) == 1:         # rclpy's `byte` is bytes, ours an int
        return x[0]
    return x


def test_generated_decoder_matches_rclpy_on_every_recorded_topic(recorded):
    """BagReader.decoded on every topic of a recorded run (MarkerArray with its bool
    fields, DiagnosticArray, Clock, JointTrajectory ...) equals rclpy's deserialisation of
    the same bytes, message by message."""
    import importlib

    from rclpy.serialization import deserialize_message
    d, _ = recorded
    r = BagReader(d)
    assert '/continuum/markers' in r.topics
    seen = set()
    for raw, m in r.decoded():
        pkg, _, name = raw.type.partition('/msg/')
        cls = getattr(importlib.import_module(f'{pkg}.msg'), name)
        assert _plain(m) == _plain(deserialize_message(raw.data, cls)), raw.topic
        seen.add(raw.topic)
    assert seen == set(r.topics) and not r.problems
