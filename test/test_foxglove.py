"""The Foxglove live view (foxglove_server, `admt-ros run/replay --foxglove`) through Foxglove's
own protocol client (@foxglove/ws-protocol under node, test/js/client.js, installed by
`make node-deps`): what it forwards is the recorded bag's CDR, decoded here by an
independent decoder (mcap-ros2-support) against the schema the server advertised; the
frame transforms equal the plant's kinematics; pause, step and a parameter set act on the
graph with the nodes' own answers."""
import base64
import json
import os
import re
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
JS = ROOT / 'test' / 'js'
CLIENT = JS / 'client.js'
ADMT = [sys.executable, '-m', 'admt_ros.cli']
NS = '/continuum'
PLANT = f'{NS}/continuum_plant'
K1 = f'{NS}/smbsc_controller.k1'


def _skip_reason():
    if shutil.which('node') is None:
        return 'node is not installed (the Foxglove protocol client runs under node)'
    if not (JS / 'node_modules' / '@foxglove' / 'ws-protocol').is_dir():
        return 'test/js/node_modules has no @foxglove/ws-protocol (`make node-deps`; npm unreachable?)'
    return None


pytestmark = pytest.mark.skipif(_skip_reason() is not None, reason=str(_skip_reason()))


def free_port():
    s = socket.socket()
    s.bind(('127.0.0.1', 0))
    port = s.getsockname()[1]
    s.close()
    return port


def env():
    return dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get('PYTHONPATH', ''),
                ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')


def b64(data: bytes) -> str:
    return base64.b64encode(data).decode()


def run_client(port, plan, tmp, on_mark=None):
    """Run the plan; ``on_mark(name)`` is called when the client reaches a mark (it waits for a
    file the caller writes after, with a wait_file step)."""
    pf = tmp / f'plan_{port}.json'
    pf.write_text(json.dumps(plan))
    p = subprocess.Popen(['node', str(CLIENT), f'ws://127.0.0.1:{port}', str(pf), '120'], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    events = []
    try:
        for line in p.stdout:
            if line.startswith('{'):
                events.append(json.loads(line))
                if events[-1]['ev'] == 'mark' and on_mark is not None:
                    on_mark(events[-1]['name'])
        err = p.stderr.read()
        p.wait(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert p.returncode == 0, (events[-5:], err[-2000:])
    return events


def ros2_param_set(domain, node, name, value):
    """The real `ros2 param set` (ros2cli, installed by `make ros2-tools`): (exit status, its line),
    or None where ros2cli is not installed."""
    ros2 = Path(sys.executable).with_name('ros2')
    if not ros2.exists() and shutil.which('ros2') is None:
        return None
    p = subprocess.run([str(ros2) if ros2.exists() else 'ros2', 'param', 'set', '--no-daemon', node, name, value],
                       env=dict(env(), ROS_DOMAIN_ID=str(domain)), capture_output=True, text=True, timeout=60)
    return p.returncode, (p.stderr.strip() or p.stdout.strip()).splitlines()[-1]


def decoder(events, topic):
    from mcap_ros2._dynamic import generate_dynamic
    ch = next(c for e in events if e['ev'] == 'advertise' for c in e['channels'] if c['topic'] == topic)
    assert ch['encoding'] == 'cdr' and ch['schemaEncoding'] == 'ros2msg'
    return generate_dynamic(ch['schemaName'], ch['schema'])[ch['schemaName']]


def trigger_answer(events, service, data):
    """A service answer decoded with the response schema the server advertised."""
    from mcap_ros2._dynamic import generate_dynamic
    srv = next(s for e in events if e['ev'] == 'services' for s in e['services'] if s['name'] == service)
    res = srv['response']
    return generate_dynamic(res['schemaName'], res['schema'])[res['schemaName']](base64.b64decode(data))


PLAN = [
    {'op': 'subscribe', 'topics': [f'{NS}/joint_states', f'{NS}/frame_transforms', f'{NS}/markers']},
    # the run starts paused (start_paused); at this mark the test resumes it once the view's own
    # subscriptions for this client are on the graph, so what the client sees does not depend on
    # how fast it and the view came up beside the graph
    {'op': 'mark', 'name': 'subscribed'},
    {'op': 'wait_file', 'path': '{view_ready}'},
    {'op': 'wait_messages', 'topic': f'{NS}/joint_states', 'count': 50},
    {'op': 'wait_messages', 'topic': f'{NS}/frame_transforms', 'count': 3},
    {'op': 'call', 'service': f'{PLANT}/pause', 'request': b64(b'\x00\x01\x00\x00\x01')},
    {'op': 'mark', 'name': 'paused'},
    {'op': 'sleep', 's': 0.3},
    {'op': 'call', 'service': f'{PLANT}/step', 'request': b64(b'\x00\x01\x00\x00')},
    {'op': 'sleep', 's': 0.5},
    {'op': 'mark', 'name': 'stepped'},
    {'op': 'get_params', 'names': [K1, f'{PLANT}.real_time_factor']},
    {'op': 'get_params', 'names': []},                  # every node's (Foxglove's Parameters panel)
    {'op': 'set_params', 'params': [{'name': K1, 'value': -1.0, 'type': 'float64'}]},
    {'op': 'mark', 'name': 'ros2'},
    {'op': 'wait_file', 'path': '{ros2_done}'},
    {'op': 'set_params', 'params': [{'name': K1, 'value': 25.0, 'type': 'float64'}]},
    # before the resume request: states of the resumed run can reach the client before its answer
    {'op': 'mark', 'name': 'resuming'},
    {'op': 'call', 'service': f'{PLANT}/pause', 'request': b64(b'\x00\x01\x00\x00\x00')},
    {'op': 'mark', 'name': 'resumed'},
    {'op': 'wait_messages', 'topic': f'{NS}/joint_states', 'more': 300},
    {'op': 'wait_unadvertise', 'topic': f'{NS}/joint_states', 'timeout': 60},   # the plant exits at the end
]


@pytest.fixture(scope='module')
def live(tmp_path_factory):
    """One realtime run, recorded, with the view and one client driving it."""
    from admt_ros.harness import ros_domain
    tmp = tmp_path_factory.mktemp('fox')
    port = free_port()
    bag = tmp / 'bag'
    with ros_domain() as domain:      # a free id, given to the run (which locks it again)
        pass
    done = tmp / 'ros2_done'
    ready = tmp / 'view_ready'
    plan = json.loads(json.dumps(PLAN).replace('{ros2_done}', str(done)).replace('{view_ready}', str(ready)))
    ros2 = {}

    def on_mark(name):                # the graph is paused here: the real ros2 param set, then on
        if name == 'subscribed':
            resume_when_watched(domain, [f'{NS}/joint_states', f'{NS}/markers'])
            ready.write_text('')
        if name == 'ros2':
            ros2['set'] = ros2_param_set(domain, K1.rpartition('.')[0], 'k1', '-1.0')
            done.write_text('')
    # continuum_circle_smbsc starting paused (resume_when_watched resumes it), and at normal
    # scheduling: this checks what the view forwards, not the graph's real time, and beside a
    # graph at SCHED_FIFO the view (normal scheduling, as any user's tool) gets only what is left
    # of the two cores (in full suite runs beside two burners it forwarded no state at all
    # within the run's 3 s)
    scen = tmp / 'continuum_circle_smbsc_paused.yaml'
    text = (ROOT / 'config' / 'scenarios' / 'continuum_circle_smbsc.yaml').read_text()
    scen.write_text(text.replace('  params:\n', '  params:\n    start_paused: true\n    thread_priority: 0\n', 1))
    run = subprocess.Popen(ADMT + ['run', str(scen), '--time-mode', 'realtime', '--duration', '3',
                                   '--record', str(bag), '--json', str(tmp / 'run.json'), '--foxglove',
                                   '--foxglove-port', str(port), '--domain-id', str(domain)],
                           env=env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        events = run_client(port, plan, tmp, on_mark)
        out, _ = run.communicate(timeout=240)
    finally:
        if run.poll() is None:
            run.kill()
            run.communicate()
    assert run.returncode == 0, out[-3000:]
    return {'events': events, 'out': out, 'bag': bag, 'ros2': ros2.get('set'), 'summary': json.loads((tmp / 'run.json').read_text()),
            'port': port, 'tmp': tmp}


def resume_when_watched(domain, topics, timeout=90.0):
    """Wait until /foxglove_server's subscriptions on ``topics`` are on the graph (what a client's
    subscribe makes it create, in its next discovery pass), then resume the paused plant
    (``~/pause`` false) until its states run. The request is sent again every 2 s while no state
    after t = 0 has come: a service answer (or request) sent before both sides of a just-made
    client have matched can be lost, and pause(false) twice is the same as once."""
    import time

    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from std_srvs.srv import SetBool

    from admt_ros.ros.msgs import QOS
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    try:
        node = rclpy.create_node('view_watch', context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        end = time.monotonic() + timeout
        while not all(any(i.node_name == 'foxglove_server' for i in node.get_subscriptions_info_by_topic(t))
                      for t in topics):
            assert time.monotonic() < end, f'the view never subscribed {topics} within {timeout:g} s'
            time.sleep(0.02)
        running = []
        node.create_subscription(JointState, f'{NS}/joint_states',
                                 lambda m: running.append(1) if stamp(m) > 0 else None, QOS)
        cli = node.create_client(SetBool, f'{PLANT}/pause')
        sent = None
        while not running:
            assert time.monotonic() < end, f'{PLANT} did not run within {timeout:g} s of ~/pause false'
            if cli.service_is_ready() and (sent is None or time.monotonic() - sent > 2.0):
                cli.call_async(SetBool.Request(data=False))
                sent = time.monotonic()
            ex.spin_once(timeout_sec=0.05)
    finally:
        rclpy.shutdown(context=ctx)


def bag_messages(bag, topic, by_stamp=True):
    """stamp -> (decoded message, raw CDR) of a topic of the bag (mcap + mcap-ros2-support), or
    the list of them in log order."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    out, seq = {}, []
    for f in sorted(Path(bag).glob('*.mcap')):
        with open(f, 'rb') as fh:
            for _, _, msg, m in make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                    topics=[topic]):
                seq.append((m, msg.data))
                if by_stamp:
                    out.setdefault(stamp(m), (m, msg.data))
    return out if by_stamp else seq


def stamp(m):
    return m.header.stamp.sec * 10**9 + m.header.stamp.nanosec


def test_joint_states_are_the_recorded_ones(live):
    ev = live['events']
    info = next(e for e in ev if e['ev'] == 'server_info')
    assert {'services', 'parameters'} <= set(info['capabilities']) and info['encodings'] == ['cdr']
    assert f'ws://127.0.0.1:{live["port"]}' in live['out']          # the start line, echoed by the run
    topics = {c['topic']: c for e in ev if e['ev'] == 'advertise' for c in e['channels']}
    for t in (f'{NS}/joint_states', f'{NS}/effort_command', f'{NS}/markers', f'{NS}/reference', '/diagnostics'):
        assert topics[t]['encoding'] == 'cdr' and topics[t]['schemaEncoding'] == 'ros2msg', t
    assert topics[f'{NS}/frame_transforms']['schemaName'] == 'foxglove.FrameTransforms'
    dec = decoder(ev, f'{NS}/joint_states')
    got = [dec(base64.b64decode(e['data'])) for e in ev if e['ev'] == 'message' and e['topic'] == f'{NS}/joint_states']
    assert len(got) >= 400
    rec = bag_messages(live['bag'], f'{NS}/joint_states')
    for m in got:
        r = rec[stamp(m)][0]
        assert list(m.name) == list(r.name)
        np.testing.assert_array_equal(m.position, r.position)
        np.testing.assert_array_equal(m.velocity, r.velocity)
        np.testing.assert_array_equal(m.effort, r.effort)
    sent = [base64.b64decode(e['data']) for e in ev if e['ev'] == 'message' and e['topic'] == f'{NS}/joint_states']
    assert all(rec[stamp(m)][1] == b for m, b in zip(got, sent))       # the very bytes, no re-encoding
    s = live['summary']['foxglove']
    assert s['clients_total'] == 1 and s['dropped'] == 0 and s['forwarded'] >= len(got)
    gone = [t for e in ev if e['ev'] == 'unadvertise' for t in e['topics']]
    assert f'{NS}/joint_states' in gone                      # channels follow the graph: the plant exited
    # its counts on /diagnostics (in the bag), the last one its 'finished' status
    diag = [st for m, _ in bag_messages(live['bag'], '/diagnostics', by_stamp=False) for st in m.status
            if st.hardware_id == '/foxglove_server']
    assert diag and diag[-1].message == 'finished'
    assert {kv.key: kv.value for kv in diag[-1].values}['dropped'] == '0'


def test_frames_are_the_plants_kinematics(live):
    from admt_ros.core import graph, scenario
    from admt_ros.core.frames import world_poses
    g = graph.build(scenario.load('continuum_circle_smbsc'))
    from admt_ros.core import registry
    model = registry.plant_class('continuum')(**g.model_params)
    rec = {s: m for s, (m, _) in bag_messages(live['bag'], f'{NS}/joint_states').items()}
    frames = [e['decoded'] for e in live['events'] if e['ev'] == 'message' and e['topic'] == f'{NS}/frame_transforms']
    assert len(frames) >= 3
    for fr in frames:
        ts = fr['transforms']
        t_ns = ts[0]['timestamp']['seconds'] * 10**9 + ts[0]['timestamp']['nanos']
        js = rec[t_ns]
        want = model.body_frames(t_ns * 1e-9, np.array(js.position))
        assert [(t['parentFrameId'], t['childFrameId']) for t in ts] == [(f.parent, f.child) for f in want]
        for t, f in zip(ts, want):
            np.testing.assert_allclose([t['translation'][k] for k in 'xyz'], f.translation, atol=1e-12)
            np.testing.assert_allclose([t['rotation'][k] for k in 'xyzw'], f.rotation, atol=1e-12)
        tip = world_poses(want)['link_4'][0]
        ex, ez, _ = model.end_effector(np.array(js.position))
        np.testing.assert_allclose(tip, [ex, 0.0, ez], atol=1e-12)
    marks = [e for e in live['events'] if e['ev'] == 'message' and e['topic'] == f'{NS}/markers']
    assert marks and decoder(live['events'], f'{NS}/markers')(base64.b64decode(marks[0]['data'])).markers[0] \
        .header.frame_id == 'world'                         # the drawings hang from the frames' root


def test_pause_then_step_through_the_view(live):
    ev = live['events']
    dec = decoder(ev, f'{NS}/joint_states')
    answers = [e for e in ev if e['ev'] in ('service_response', 'service_failure')]
    assert [a['ev'] for a in answers] == ['service_response'] * 3, answers
    pause, step, resume = (trigger_answer(ev, a['service'], a['data']) for a in answers)
    assert pause.success and step.success and resume.success, (pause, step, resume)
    t_pause = float(re.match(r'paused at t = (\S+) s', pause.message).group(1))
    t0, t1 = map(float, re.match(r'stepped from t = (\S+) s to t = (\S+) s', step.message).groups())
    assert t0 == pytest.approx(t_pause) and t1 == pytest.approx(t_pause + 0.001)
    marks = {e['name']: i for i, e in enumerate(ev) if e['ev'] == 'mark'}
    paused, resuming, resumed = marks['paused'], marks['resuming'], marks['resumed']
    # up to the resume request (not its answer: the resumed plant's first states can come first)
    between = [stamp(dec(base64.b64decode(e['data']))) * 1e-9 for e in ev[paused:resuming]
               if e['ev'] == 'message' and e['topic'] == f'{NS}/joint_states']
    assert between and max(between) == pytest.approx(t1)       # the one step, and nothing else, while paused
    late = [stamp(dec(base64.b64decode(e['data']))) * 1e-9 for e in ev[resumed:]
            if e['ev'] == 'message' and e['topic'] == f'{NS}/joint_states']
    assert late and max(late) > t1 + 0.1                       # running again after pause(false)


def test_parameters_through_the_view(live):
    from admt_ros.control.smbsc import SMBSC
    from admt_ros.core.params import ParameterError, coerce
    ev = live['events']
    vals = [e for e in ev if e['ev'] == 'parameters']
    got = {p['name']: p['value'] for p in vals[0]['parameters']}
    assert got[K1] == pytest.approx(20.0) and got[f'{PLANT}.real_time_factor'] == pytest.approx(1.0)
    every = {p['name']: p['value'] for p in vals[1]['parameters']}
    assert every[K1] == got[K1] and every[f'{PLANT}.dt'] == pytest.approx(0.001), sorted(every)
    assert every[f'{NS}/smbsc_controller.model.mass'] == pytest.approx([0.2, 0.15, 0.15, 0.1])   # dotted names
    assert not any(n.startswith('/foxglove_server.') or n.startswith('/admt_harness.') for n in every)
    vals = vals[1:]
    with pytest.raises(ParameterError) as exc:
        coerce(next(p for p in SMBSC.PARAMS if p.name == 'k1'), -1.0, {})
    errors = [e['message'] for e in ev if e['ev'] == 'status' and e['level'] == 2]
    assert errors == [f'{K1}: Setting parameter failed: {exc.value}']   # the node's own one-line reason
    if live['ros2'] is None:
        pytest.skip('ros2cli is not installed (make ros2-tools): the same set through `ros2 param set` not run')
    assert live['ros2'] == (0, f'Setting parameter failed: {exc.value}')   # what the real tool prints
    assert vals[1]['parameters'][0]['value'] == pytest.approx(20.0)     # refused: unchanged
    assert vals[2]['parameters'][0]['value'] == pytest.approx(25.0)


def test_replay_through_the_view(live):
    """A replay, started paused and resumed through the view (the player's ~/resume)."""
    from mcap.reader import make_reader
    from admt_ros.harness import ros_domain
    first = {}
    for f in sorted(Path(live['bag']).glob('*.mcap')):
        with open(f, 'rb') as fh:
            for _, ch, msg in make_reader(fh).iter_messages():
                first.setdefault(ch.topic, msg.log_time)
    offset = max(0.0, (first[f'{NS}/joint_states'] - min(first.values())) * 1e-9 - 0.05)  # skip the start-up
    port = free_port()
    plan = [{'op': 'subscribe', 'topics': [f'{NS}/joint_states', f'{NS}/frame_transforms']},
            {'op': 'call', 'service': '/bag_player/resume', 'request': b64(b'\x00\x01\x00\x00')},
            {'op': 'wait_messages', 'topic': f'{NS}/frame_transforms', 'count': 5}]
    with ros_domain() as d:
        rp = subprocess.Popen(ADMT + ['replay', str(live['bag']), '--start-paused', '--start-offset', f'{offset:.3f}',
                                      '--foxglove', '--foxglove-port', str(port), '--foxglove-rate', '50',
                                      '--foxglove-topics', f'{NS}/joint_states'],
                              env=dict(env(), ROS_DOMAIN_ID=str(d)), stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True)
        try:
            events = run_client(port, plan, live['tmp'])
        finally:
            rp.send_signal(2)
            out, _ = rp.communicate(timeout=60)
    answers = [e for e in events if e['ev'] in ('service_response', 'service_failure')]
    assert [a['ev'] for a in answers] == ['service_response'], answers
    assert trigger_answer(events, '/bag_player/resume', answers[0]['data']).success
    dec = decoder(events, f'{NS}/joint_states')
    js = [dec(base64.b64decode(e['data'])) for e in events if e['ev'] == 'message' and e['topic'] == f'{NS}/joint_states']
    rec = bag_messages(live['bag'], f'{NS}/joint_states')
    assert js and all(rec[stamp(m)][0].position == m.position for m in js)
    frames = [e for e in events if e['ev'] == 'message' and e['topic'] == f'{NS}/frame_transforms']
    assert len(frames) >= 5
    advertised = {c['topic'] for e in events if e['ev'] == 'advertise' for c in e['channels']}
    assert advertised == {f'{NS}/joint_states', f'{NS}/frame_transforms'}     # --foxglove-topics (and frames)
    assert f'ws://127.0.0.1:{port}' in out and 'decimated (--rate)' in out, out[-2000:]


def test_port_in_use_is_one_line():
    s = socket.socket()
    s.bind(('127.0.0.1', 0))
    s.listen()
    port = s.getsockname()[1]
    try:
        p = subprocess.run(ADMT + ['run', 'continuum_circle_smbsc', '--foxglove', '--foxglove-port', str(port)],
                           env=env(), capture_output=True, text=True, timeout=120)
        assert p.returncode == 2 and p.stderr.strip() == (
            f'admt-ros run: error: argument --foxglove-port: 127.0.0.1:{port} is in use (another '
            'foxglove_server or bridge?); choose another with --foxglove-port'), p.stderr
        from admt_ros.harness import node_command, ros_domain
        with ros_domain():
            p = subprocess.run(node_command('foxglove_server') + ['--ros-args', '-p', f'port:={port}'], env=env(),
                               capture_output=True, text=True, timeout=120)
        assert p.returncode == 2 and p.stderr.strip().splitlines() == [
            f"foxglove_server: error: parameter 'port': 127.0.0.1:{port} is in use (another foxglove_server or "
            'bridge?); choose another with -p port:=N'], p.stderr
    finally:
        s.close()


def test_drops_are_counted_and_said(ros_domain):
    """The callbacks' bounded queue: what does not fit is counted per topic and said (WARN status,
    log line, summary). The sender thread is stopped so nothing drains the queue."""
    import rclpy
    from rclpy.context import Context
    from admt_ros.ros.foxglove_server import FoxgloveServer, format_summary
    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    try:
        node = FoxgloveServer(context=ctx, config={'port': 0, 'max_queue': 2})
        node._stop = True
        node._thread.join()
        cb = node._callback('/x/joint_states')
        for _ in range(5):
            cb(b'\x00\x01\x00\x00')
        assert node.dropped['/x/joint_states'] == 3 and len(node._q) == 2
        st = node.stats()
        assert st['dropped'] == 3 and st['dropped:/x/joint_states'] == 3
        assert '/x/joint_states: DROPPED 3' in format_summary(st)
        sent = []
        node.pub_diag.publish = sent.append
        node._diagnostics('periodic')
        assert sent[0].status[0].level == b'\x01' and '3 frames dropped' in sent[0].status[0].message   # WARN
        node._stop = False
        node.close()
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)


def test_periodic_statuses_wait_for_the_diagnostics_subscribers(ros_domain):
    """wait_for_diagnostics (the harness gives the plant's count: itself and the recorder): a
    periodic status is neither sent nor counted before that many /diagnostics subscribers
    matched; under two CPU burners two statuses sent before the recorder matched made
    `admt-ros run --record --foxglove` report them lost (exit 5)."""
    import time

    import rclpy
    from rclpy.context import Context
    from rclpy.experimental import EventsExecutor

    from admt_ros.ros.foxglove_server import FoxgloveServer
    from admt_ros.ros.msgs import QOS, DiagnosticArray
    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    try:
        node = FoxgloveServer(context=ctx, config={'port': 0, 'wait_for_diagnostics': 1})
        sent = []
        publish = node.pub_diag.publish
        node.pub_diag.publish = lambda m: (sent.append(m), publish(m))
        node._periodic_diagnostics()
        assert sent == [] and node._diag_count == 0
        lis = rclpy.create_node('diag_listener', context=ctx)
        lis.create_subscription(DiagnosticArray, '/diagnostics', lambda m: None, QOS)
        ex = EventsExecutor(context=ctx)
        ex.add_node(lis)
        end = time.monotonic() + 120                  # an event: the subscription matched
        while node.pub_diag.get_subscription_count() < 1 and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        node._periodic_diagnostics()
        assert len(sent) == 1 and node._diag_count == 1
        node.close()
        ex.shutdown()
        lis.destroy_node()
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
