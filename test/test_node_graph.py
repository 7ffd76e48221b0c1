"""The generic plant and controller nodes as ROS citizens: control services, start handshake,
binding, liveness, duplicate names, parameters (docs/conventions.md, "Graph faults")."""
import os
import signal
import subprocess
import time

import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from admt_ros.core import scenario as scn  # noqa: E402
from admt_ros.harness import _params_list, graph_spec, node_command  # noqa: E402
from admt_ros.ros.stepping import IMPERSONATED_EXIT  # noqa: E402

DT = 1e-3


class Graph:
    """Nodes in one EventsExecutor of a fresh context on the test's domain."""

    def __init__(self, domain):
        from rclpy.context import Context
        from rclpy.experimental import EventsExecutor
        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        self.ex = EventsExecutor(context=self.ctx)
        self.nodes = []

    def add(self, node):
        self.nodes.append(node)
        self.ex.add_node(node)
        return node

    def spin(self, sec):
        end = time.monotonic() + sec
        while time.monotonic() < end:
            self.ex.spin_once(timeout_sec=0.01)

    def until(self, cond, timeout=120.0):           # an event, with a bound only a hang reaches
        end = time.monotonic() + timeout
        while not cond() and time.monotonic() < end:
            self.ex.spin_once(timeout_sec=0.01)
        return cond()

    def call(self, client, req, timeout=60.0):
        assert client.wait_for_service(timeout_sec=timeout)
        fut = client.call_async(req)
        assert self.until(fut.done, timeout)
        return fut.result()

    def close(self):
        self.ex.shutdown()
        for n in self.nodes:
            n.destroy_node()
        rclpy.shutdown(context=self.ctx)


def _fl_graph(g, duration, **plant_extra):
    from admt_ros.ros.controller_node import ControllerNode
    from admt_ros.ros.plant_node import PlantNode
    s = scn.load('continuum_point_to_point_fl').with_overrides(duration=duration, dt=DT)
    spec = graph_spec(s, collect=False)
    ctrl = g.add(ControllerNode('fl', namespace='/continuum', context=g.ctx,
                                parameter_overrides=_params_list(spec.controller_params)))
    pp = {**spec.plant_params, **spec.plant_node_params, **plant_extra}
    plant = g.add(PlantNode('continuum', context=g.ctx, parameter_overrides=_params_list(pp)))
    return s, plant, ctrl


def test_services_pause_step_reset_in_lockstep(ros_domain):
    from std_srvs.srv import SetBool, Trigger
    g = Graph(ros_domain)
    try:
        s, plant, ctrl = _fl_graph(g, 0.02, start_paused=True)
        cli = g.add(rclpy.create_node('operator', context=g.ctx))
        step = cli.create_client(Trigger, '/continuum/continuum_plant/step')
        pause = cli.create_client(SetBool, '/continuum/continuum_plant/pause')
        reset = cli.create_client(Trigger, '/continuum/continuum_plant/reset')
        assert g.until(lambda: plant.state == 'paused')
        assert plant.bound == '/continuum/fl_controller'       # the ~/ready handshake
        g.spin(0.2)
        assert plant.k == 0                                     # paused: the state at t = 0 only
        for i in range(3):
            r = g.call(step, Trigger.Request())
            assert r.success, r.message
            assert g.until(lambda: plant.k == i + 1)
        g.spin(0.1)
        assert plant.k == 3
        r = g.call(reset, Trigger.Request())
        assert r.success and plant.k == 0 and plant.state == 'paused'
        assert g.until(lambda: ctrl.counts['law_resets'] == 1)  # the controller saw time go back
        assert g.call(pause, SetBool.Request(data=True)).success and plant.state == 'paused'
        r = g.call(pause, SetBool.Request(data=False))
        assert r.success
        assert g.until(lambda: plant.finished)
        assert not g.call(step, Trigger.Request()).success        # step needs pause
    finally:
        g.close()
    # the episode after the reset is the batch trajectory
    b = scn.run_batch(s)
    assert plant.counts['steps'] == 3 + 20 and plant.k == 20
    np.testing.assert_array_equal(plant.x[:8], b.q[-1])


def test_services_in_realtime_mode(ros_domain):
    from std_srvs.srv import SetBool, Trigger

    from admt_ros.ros.plant_node import PlantNode
    g = Graph(ros_domain)
    try:
        plant = g.add(PlantNode('continuum', context=g.ctx, parameter_overrides=_params_list(
            {'time_mode': 'realtime', 'dt': DT, 'wait_for_command': False, 'duration': 5.0})))
        cli = g.add(rclpy.create_node('operator', context=g.ctx))
        step = cli.create_client(Trigger, '/continuum/continuum_plant/step')
        pause = cli.create_client(SetBool, '/continuum/continuum_plant/pause')
        reset = cli.create_client(Trigger, '/continuum/continuum_plant/reset')
        assert g.until(lambda: plant.state == 'running' and plant.k > 20)
        assert g.call(pause, SetBool.Request(data=True)).success
        k = plant.k
        g.spin(0.2)
        assert plant.k == k                                      # paused
        assert g.call(step, Trigger.Request()).success and plant.k == k + 1
        assert g.call(reset, Trigger.Request()).success and plant.k == 0
        assert g.call(pause, SetBool.Request(data=False)).success
        assert g.until(lambda: plant.k > 20)
        assert plant.counts['resets'] == 1
    finally:
        g.close()


def test_foreign_commands_are_rejected_and_counted(ros_domain):
    """An intruder answering every state with a huge command, stamped right, loses nothing."""
    from sensor_msgs.msg import JointState

    from admt_ros.ros.msgs import QOS
    g = Graph(ros_domain)
    try:
        s, plant, ctrl = _fl_graph(g, 0.03)
        intruder = g.add(rclpy.create_node('intruder', context=g.ctx))
        pub = intruder.create_publisher(JointState, '/continuum/effort_command', QOS)
        sent = []

        def answer(msg):
            cmd = JointState(name=list(plant.command_names), effort=[1e6] * 8)
            cmd.header.stamp = msg.header.stamp
            pub.publish(cmd)
            sent.append(1)
        intruder.create_subscription(JointState, '/continuum/joint_states', answer, QOS)
        assert g.until(lambda: plant.finished, 60)
        assert plant.error is None
        assert plant.counts['foreign_commands'] > 0 and plant.counts['foreign_commands'] <= len(sent)
    finally:
        g.close()
    b = scn.run_batch(s)
    np.testing.assert_array_equal(plant.x[:8], b.q[-1])          # the intruder changed nothing


@pytest.mark.parametrize('mode', ['lockstep', 'realtime'])
def test_resets_beside_a_stray_are_not_taken_for_impersonation(ros_domain, mode):
    """With another publisher on effort_command (a stray in its own name, so the plant watches
    for impersonation), ~/reset restarts the controller's stamps at t = 0, some of its answers
    to the states before the reset still on their way, twice back to back as well: no command
    is taken for an impersonator's, the run ends normally."""
    import hostile_cases as hc
    from std_srvs.srv import SetBool, Trigger
    g = Graph(ros_domain)
    try:
        s, plant, ctrl = _fl_graph(g, 0.6, time_mode=mode, start_paused=True)
        with hc.CommandMimic(ros_domain, '/continuum', plant.command_names, '/stray', node_name='stray'):
            cli = g.add(rclpy.create_node('operator', context=g.ctx))
            reset = cli.create_client(Trigger, '/continuum/continuum_plant/reset')
            pause = cli.create_client(SetBool, '/continuum/continuum_plant/pause')
            step = cli.create_client(Trigger, '/continuum/continuum_plant/step')
            # the stray publishes from the first state it gets: one more once it reads joint_states
            assert g.until(lambda: plant.state == 'paused' and plant.pub_js.get_subscription_count() >= 2)
            assert g.call(step, Trigger.Request()).success
            assert g.until(lambda: bool(plant._others))          # the stray is listed: the watch is armed
            assert g.call(pause, SetBool.Request(data=False)).success
            futs = []

            def status():           # what a hang left behind (the until below gave up after 120 s)
                st = plant.stepper
                return (f'k={plant.k} state={plant.state} finished={plant.finished} error={plant.error!r} '
                        f'rt_active={st.rt_active} rt_waiting={st.rt_waiting} rt_commanded={st.rt_commanded} '
                        f'cmd_t_ns={st.cmd_t_ns} step_timer={plant._step_timer is not None} '
                        f'resets_answered={[f.done() for f in futs]} counts={dict(plant.counts)} '
                        f'ctrl={dict(ctrl.counts)}')
            assert g.until(lambda: plant.k > 100), status()
            for back_to_back in (1, 2, 1):
                futs = [reset.call_async(Trigger.Request()) for _ in range(back_to_back)]
                assert g.until(lambda: all(f.done() for f in futs)), status()
                assert all(f.result().success for f in futs), [f.result().message for f in futs]
                assert g.until(lambda: plant.k > 100 or plant.finished), status()
            assert g.until(lambda: plant.finished), status()
        assert plant.error is None and plant.exit_code == 0
        assert plant.counts['resets'] == 4 and ctrl.counts['law_resets'] >= 3
        assert plant.counts['unattributable_commands'] == 0
        assert plant.counts['foreign_commands'] > 0 and '/stray' in plant._others.values()
    finally:
        g.close()


def test_runtime_parameters_set_take_effect_or_are_refused(ros_domain):
    from rcl_interfaces.msg import Parameter as P
    from rcl_interfaces.msg import ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    g = Graph(ros_domain)
    try:
        s, plant, ctrl = _fl_graph(g, 10.0)
        cli = g.add(rclpy.create_node('tuner', context=g.ctx))
        cset = cli.create_client(SetParameters, '/continuum/fl_controller/set_parameters')
        pset = cli.create_client(SetParameters, '/continuum/continuum_plant/set_parameters')

        def dbl(name, v):
            return P(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=v))

        def arr(name, v):
            return P(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=v))

        def st(name, v):
            return P(name=name, value=ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=v))

        def set_(client, *params):
            return g.call(client, SetParameters.Request(parameters=list(params))).results[0]

        assert g.until(lambda: plant.state == 'running')
        law0 = ctrl.law
        r = set_(cset, arr('kp', [9.0]))
        assert r.successful, r.reason
        assert ctrl.law is not law0 and ctrl._law_values['kp'] == [9.0]
        r = set_(cset, arr('kp', [-1.0]))
        assert not r.successful and r.reason.startswith("parameter 'kp': must be a list of numbers >= 0")
        r = set_(cset, st('reference.kind', 'circle'))
        assert not r.successful and 'read-only' in r.reason
        ref0 = ctrl.reference
        r = set_(cset, arr('reference.target', [0.5] * 8))              # a reference parameter
        assert r.successful, r.reason
        assert ctrl.reference is not ref0 and list(ctrl.reference(1.0).q) == [0.5] * 8
        r = set_(cset, arr('reference.target', [0.5] * 3))
        assert not r.successful and r.reason.startswith("parameter 'reference.target': must have 8 elements")
        r = set_(pset, dbl('dt', -1.0))
        assert not r.successful and 'read-only' in r.reason
        r = set_(pset, st('time_mode', 'foo'))
        assert not r.successful and 'read-only' in r.reason
        r = set_(pset, dbl('real_time_factor', -1.0))
        assert not r.successful and r.reason == "parameter 'real_time_factor': must be a number >= 0.001 and <= 1000 (got -1.0)"
        r = set_(pset, dbl('command_timeout', 2.0))
        assert r.successful and plant.cfg['command_timeout'] == 2.0
    finally:
        g.close()


def _wait_for_node(domain, fqn, timeout=180.0, settle=5.0):
    """Until ``fqn`` is on the graph and past its duplicate-name window (name_check_window, 5 s)."""
    g = Graph(domain)
    try:
        n = g.add(rclpy.create_node('looker', context=g.ctx))
        assert g.until(lambda: fqn in n.get_fully_qualified_node_names(), timeout), f'{fqn} never appeared'
        g.spin(settle)
    finally:
        g.close()


def _run(cmd, timeout=120, **kw):
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, **kw)


@pytest.mark.parametrize('node,args,needle', [
    ('continuum_plant', ['-p', 'gravty:=1.0'], "parameter 'gravty': unknown parameter for continuum_plant; "
                                                "did you mean 'gravity'?"),
    ('fl_controller', ['-p', 'reference:=point_to_point', '-p', 'reference.radius:=2.0'],
     "parameter 'reference.radius': unknown parameter for fl_controller"),
    ('fuzzy_controller', ['-p', 'plant:=prr3', '-p', 'reference:=eq21'], "parameter 'reference.offset': reference unreachable"),
    ('fuzzy_controller', ['-p', 'plant:=prr3', '-p', 'reference.amplitude:=5.0'],
     "parameter 'reference.amplitude': reference unreachable at t="),
])
def test_startup_refusals_in_one_line(ros_domain, node, args, needle):
    p = _run(node_command(node) + ['--ros-args'] + args)
    assert p.returncode == 2
    lines = [ln for ln in (p.stdout + p.stderr).splitlines() if ln.strip()]
    assert len(lines) == 1 and needle in lines[0], lines


def test_controller_defaults_to_its_plant_namespace(ros_domain, tmp_path):
    from admt_ros.ros.controller_node import ControllerNode, plant_from_args
    (tmp_path / 'p.yaml').write_text('/**/fuzzy_controller:\n  ros__parameters:\n    plant: train\n')
    assert plant_from_args(['x', '--ros-args', '--params-file', str(tmp_path / 'p.yaml')], 'fuzzy_controller') == 'train'
    assert plant_from_args(['x', '--ros-args', '-p', 'plant:=prr3'], 'fuzzy_controller') == 'prr3'
    assert plant_from_args(['x'], 'fuzzy_controller') == 'continuum'
    from rclpy.context import Context
    from rclpy.parameter import Parameter
    ctx = Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    try:
        n = ControllerNode('fuzzy', context=ctx, parameter_overrides=[Parameter('plant', value='prr3'),
                                                                       Parameter('reference', value='rehab')])
        assert n.get_fully_qualified_name() == '/prr3/fuzzy_controller'
        assert n.sub.topic_name == '/prr3/joint_states' and n.pub_cmd.topic_name == '/prr3/effort_command'
        n.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)


@pytest.mark.parametrize('first_window,window', [('5.0', '5.0'), ('5.0', '0.01'), ('60.0', '5.0')])
def test_duplicate_node_name_refuses_to_start(ros_domain, first_window, window):
    """The newcomer refuses, the first node goes on and says so. With a 0.01 s graph window the
    refusal can only come from the first node's latched start announcement, which does not
    depend on discovery finishing in time. With a 60 s window the first node is still watching
    the graph when the newcomer appears and must not refuse (on a loaded CI machine the first
    node's window outlasted the test's 5 s wait: it refused and the newcomer waited for ever)."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain))
    first = subprocess.Popen(node_command('prr3_plant') + ['--ros-args', '-p', f'name_check_window:={first_window}'],
                             env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                             text=True)       # waits for a controller for ever
    out = ''
    try:
        _wait_for_node(ros_domain, '/prr3/prr3_plant')
        try:
            p = _run(node_command('prr3_plant') + ['--ros-args', '-p', f'name_check_window:={window}'], env=env,
                     timeout=300)           # the refusal, however long a loaded machine takes to start a node
        except subprocess.TimeoutExpired as exc:
            first.send_signal(signal.SIGINT)
            raise AssertionError(f'the newcomer did not refuse: {exc.stderr}; the first node: '
                                 f'{first.communicate(timeout=60)[0]}') from None
        assert p.returncode == 2
        lines = [ln for ln in (p.stdout + p.stderr).splitlines() if ln.strip()]
        assert len(lines) == 1 and 'a node named /prr3/prr3_plant already runs' in lines[0], lines
        if window == '0.01':
            assert f'(pid {first.pid} on ' in lines[0] and 's earlier)' in lines[0], lines
        assert first.poll() is None, first.communicate()[0]      # the first one keeps running
    finally:
        first.send_signal(signal.SIGINT)
        out = first.communicate(timeout=60)[0]
    if window == '0.01' or first_window == '60.0':
        assert 'a second node named /prr3/prr3_plant started' in out and 'this one goes on' in out, out


def test_dead_controller_warns_then_lockstep_timeout_stops_the_plant(ros_domain):
    """SIGKILL of the controller: WARN in the log and on /diagnostics, then exit 4 with one line."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from sensor_msgs.msg import JointState

    from admt_ros.ros.msgs import QOS
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain))
    ctrl = subprocess.Popen(node_command('fl_controller'), env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    plant = subprocess.Popen(node_command('continuum_plant') + [
        '--ros-args', '-p', 'dt:=0.001', '-p', 'duration:=100.0', '-p', 'command_timeout:=0.3',
        '-p', 'lockstep_timeout:=1.5', '-p', 'diagnostics_period:=0.2', '-p', 'wait_for_diagnostics:=1'],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    g = Graph(ros_domain)
    diag, states = [], []
    try:
        n = g.add(rclpy.create_node('watcher', context=g.ctx))
        n.create_subscription(DiagnosticArray, '/diagnostics', diag.append, QOS)
        n.create_subscription(JointState, '/continuum/joint_states', states.append, QOS)
        assert g.until(lambda: len(states) > 50, 90), 'the loop never ran'
        ctrl.send_signal(signal.SIGKILL)
        ctrl.wait(10)
        assert g.until(lambda: plant.poll() is not None, 30)
        g.spin(0.2)
    finally:
        g.close()
        for p in (ctrl, plant):
            if p.poll() is None:
                p.kill()
    out, err = plant.communicate(timeout=10)
    assert plant.returncode == 4
    assert 'no effort_command for' in err and '[WARN]' in err
    last = [ln for ln in err.splitlines() if ln.strip()][-1]
    assert 'lockstep_timeout 1.5 s' in last and '[ERROR]' in last
    warn = [st for a in diag for st in a.status if st.level == DiagnosticStatus.WARN]
    assert any(st.message.startswith('no command for') for st in warn)
    assert any(st.level == DiagnosticStatus.ERROR and 'lockstep_timeout' in st.message for a in diag for st in a.status)


def test_run_refuses_a_domain_with_admt_nodes(ros_domain, capfd):
    from admt_ros.cli import main
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain))
    other = subprocess.Popen(node_command('prr3_plant'), env=env, stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL)
    try:
        _wait_for_node(ros_domain, '/prr3/prr3_plant', settle=0.0)
        # discovery of a node already on the domain takes up to ~3 s here: a run that lasts
        # longer than that always sees it (the harness checks during the whole run)
        rc = main(['run', 'fourbar_ideal', '--duration', '3.0', '--mode', 'inprocess', '--time-mode', 'realtime',
                   '--domain-id', str(ros_domain)])
        assert rc == 2
        err = [ln for ln in capfd.readouterr().err.splitlines() if 'admt-ros run' in ln]
        assert len(err) == 1 and f'ROS_DOMAIN_ID {ros_domain} already has admt_ros nodes running: /prr3/prr3_plant' \
            in err[0], err
    finally:
        other.send_signal(signal.SIGINT)
        other.wait(20)


def test_realtime_plant_made_slow_reports_late_steps_and_warns(monkeypatch):
    """A plant whose step takes two periods cannot keep real time: it says so."""
    from diagnostic_msgs.msg import DiagnosticStatus

    from admt_ros.harness import run_scenario
    from admt_ros.models.fourbar import FourBarPlant
    step = FourBarPlant.step

    def slow(self, t, x, u, dt):
        time.sleep(2 * dt)
        return step(self, t, x, u, dt)
    monkeypatch.setattr(FourBarPlant, 'step', slow)
    res = run_scenario('fourbar_ideal', mode='inprocess', duration=0.3, time_mode='realtime')
    ps = res.plant_stats
    assert res.plant_error is None and len(res.signals) == 301
    assert ps['late_steps'] > 100 and ps['late_steps_after_grace'] > 0
    assert ps['real_time_factor'] > 0                   # reported (its value is bench_graph's: no rate asserted here)
    warn = [st for _, a in res.messages['/diagnostics'] for st in a.status if st.level == DiagnosticStatus.WARN]
    assert any(st.message == 'behind real time' for st in warn)


def test_realtime_plant_on_time_reports_its_factor():
    """The figures are reported; their values are bench/bench_graph.py's (a loaded machine makes
    any rate here fail). That no step runs before its due time is test_stepping's (a fake clock)."""
    from admt_ros.harness import run_scenario
    res = run_scenario('fourbar_ideal', mode='inprocess', duration=0.3, time_mode='realtime')
    ps = res.plant_stats
    assert res.plant_error is None and len(res.signals) == 301
    assert ps['steps'] == 300 and ps['real_time_factor'] > 0 and ps['max_lateness_s'] >= 0.0
    assert ps['late_steps'] >= ps['late_steps_after_grace'] >= 0
    assert res.startup_s is not None and res.startup_s > 0


def test_topics_nobody_subscribes_wait_for_a_subscriber(ros_domain):
    """Outputs, markers and /clock are published only while subscribed (joint_states always)."""
    from geometry_msgs.msg import PointStamped

    from admt_ros.ros.msgs import QOS
    from admt_ros.ros.plant_node import PlantNode
    g = Graph(ros_domain)
    try:
        plant = g.add(PlantNode('continuum', context=g.ctx, parameter_overrides=_params_list(
            {'time_mode': 'realtime', 'dt': DT, 'wait_for_command': False, 'duration': 20.0})))
        assert g.until(lambda: plant.k > 100)
        pub = plant.published
        assert pub['/continuum/joint_states'] > 100
        assert pub['/continuum/end_effector'] == pub['/clock'] == pub['/continuum/markers'] == 0
        got = []
        lis = g.add(rclpy.create_node('late_listener', context=g.ctx))
        lis.create_subscription(PointStamped, '/continuum/end_effector', got.append, QOS)
        assert g.until(lambda: len(got) > 10)
        assert pub['/continuum/end_effector'] >= len(got) and pub['/clock'] == 0
    finally:
        g.close()


# 5000 periods (5 s of wall time): held commands are 0 unless an answer takes longer than only a
# hang does. With 50 periods (50 ms) one answer in a fresh-clone CI run came 50 ms late (the
# controller shares the GIL with the plant in this process, and 4 xdist workers share 2 cores).
@pytest.mark.parametrize('wait', [5000.0, 0.0])
def test_realtime_waits_for_a_slow_controller_or_counts_held_commands(ros_domain, monkeypatch, wait):
    """A controller that answers 1.5 periods after each state, in its own executor: with
    command_wait the plant steps on every answer and falls behind real time (said, counted);
    with 0 it keeps the schedule and counts the steps that applied an older command. The
    collector is off during the run: a full collection of the test process's heap stalls both
    threads for longer than any wait (the nodes freeze their start-up heap, run_node)."""
    import gc
    import threading

    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    from admt_ros.control.fl import FeedbackLinearization
    from admt_ros.ros.controller_node import ControllerNode
    from admt_ros.ros.msgs import QOS
    from admt_ros.ros.plant_node import PlantNode
    compute = FeedbackLinearization.compute

    def slow(self, t, q, qd, ref):
        time.sleep(1.5 * DT)
        return compute(self, t, q, qd, ref)
    monkeypatch.setattr(FeedbackLinearization, 'compute', slow)
    s = scn.load('continuum_point_to_point_fl').with_overrides(duration=0.3, dt=DT)
    spec = graph_spec(s, collect=False)
    gcon, gp = Graph(ros_domain), Graph(ros_domain)
    stop = threading.Event()
    gc.disable()
    try:
        gcon.add(ControllerNode('fl', namespace='/continuum', context=gcon.ctx,
                                parameter_overrides=_params_list(spec.controller_params)))
        th = threading.Thread(target=lambda: [gcon.ex.spin_once(timeout_sec=0.01) for _ in iter(stop.is_set, True)])
        th.start()
        pp = {**spec.plant_params, **spec.plant_node_params, 'time_mode': 'realtime', 'command_wait': wait,
              'wait_for_diagnostics': 1}
        diag = []
        lis = gp.add(rclpy.create_node('diag_listener', context=gp.ctx))
        lis.create_subscription(DiagnosticArray, '/diagnostics', diag.append, QOS)
        plant = gp.add(PlantNode('continuum', context=gp.ctx, parameter_overrides=_params_list(pp)))
        assert gp.until(lambda: plant.finished, 60.0)
    finally:
        gc.enable()
        stop.set()
        th.join(10)
        gp.close()
        gcon.close()
    st = plant.stats()
    assert plant.error is None and st['steps'] == 300 and plant.bound == '/continuum/fl_controller'
    warns = {x.message for a in diag for x in a.status if x.level == DiagnosticStatus.WARN}
    if wait:
        assert st['held_commands'] == 0                         # every step applied the answer to its state
        assert st['late_steps_after_grace'] > 0                 # 1.5 periods per answer: behind, said
        assert 'behind real time' in warns
    else:
        assert st['held_commands'] > 100                        # the schedule kept, the commands older
        assert st['max_lateness_s'] >= 0.0


def test_realtime_console_script_keeps_the_schedule_in_its_spin_loop():
    """Through run_node (console scripts, the schedule kept by PlantNode.poll, no step timer):
    a closed loop runs its steps at the wall schedule, not faster, and reports its figures."""
    from admt_ros.harness import run_scenario
    res = run_scenario('continuum_point_to_point_fl', mode='subprocess', duration=0.3, dt=DT, time_mode='realtime')
    ps = res.plant_stats
    assert res.plant_error is None and res.plant_exit == 0 and len(res.signals) == 301
    assert ps['steps'] == 300 and ps['real_time_factor'] > 0    # its value: bench_graph (no rate asserted here)
    assert ps['max_lateness_s'] >= 0.0 and ps['held_commands'] >= 0 and ps['controller'] == '/continuum/fl_controller'
    # SCHED_FIFO 50 for both node processes where this machine allows it (checked here on a
    # child of our own), else the refusal, named (ros/scheduling.py)
    allowed = fifo_allowed()
    for stats in (ps, res.controller_stats):
        if allowed:
            assert stats['scheduling'] == 'SCHED_FIFO 50'
        else:
            assert stats['scheduling'].startswith('normal (SCHED_FIFO 50 refused: not permitted')


def test_a_fifo_plant_that_cannot_keep_up_gives_the_core_back(ros_domain):
    """A realtime plant asked for 1000x real time cannot keep up and steps flat out: at
    SCHED_FIFO it would keep a core from everything else, so after 1 s over 90% of a core it
    goes back to normal scheduling, with a WARN line, a WARN /diagnostics status and the state in
    its summary (ros/scheduling.py). Where FIFO is refused here, the refusal is what it says."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    from admt_ros.ros.msgs import QOS
    allowed = fifo_allowed()
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain))
    plant = subprocess.Popen(node_command('fourbar_plant') + [
        '--ros-args', '-p', 'time_mode:=realtime', '-p', 'real_time_factor:=1000.0', '-p', 'wait_for_command:=false',
        '-p', 'marker_period:=0.0', '-p', 'diagnostics_period:=0.0', '-p', 'wait_for_diagnostics:=1'],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    g = Graph(ros_domain)
    diag = []
    said = 'given back' if allowed else 'refused'
    try:
        n = g.add(rclpy.create_node('watcher', context=g.ctx))
        n.create_subscription(DiagnosticArray, '/diagnostics', diag.append, QOS)
        # every status carries the state (the refusal's own status may come before we match)
        assert g.until(lambda: any(kv.key == 'scheduling' and said in kv.value
                                   for a in diag for st in a.status for kv in st.values), 90), \
            f'no /diagnostics status with a scheduling {said!r}'
    finally:
        g.close()
        plant.send_signal(signal.SIGINT)
        try:
            out, err = plant.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            plant.kill()
            raise
    assert plant.returncode == 0
    if allowed:
        st = next(st for a in diag for st in a.status if said in st.message)
        assert st.level == DiagnosticStatus.WARN
    warn = [ln for ln in err.splitlines() if '[WARN]' in ln and 'SCHED_FIFO 50' in ln]
    assert len(warn) == 1 and said in warn[0], err[-2000:]
    last = [ln for ln in err.splitlines() if 'stopped (running, by SIGINT/SIGTERM)' in ln]
    assert len(last) == 1 and f'scheduling normal (SCHED_FIFO 50 {said}' in last[0]


def fifo_allowed() -> bool:
    """Whether this machine lets a process of ours ask for SCHED_FIFO 50 (checked on a child, so
    no thread of the test process changes its scheduling)."""
    import sys
    return subprocess.run([sys.executable, '-c', 'import os; os.sched_setscheduler(0, os.SCHED_FIFO, '
                           'os.sched_param(50))'], capture_output=True).returncode == 0


def test_controller_samples_the_next_reference_ahead(ros_domain):
    """Once a command is out the controller samples the reference at the next state's expected
    time (the last two states' spacing) and uses that sample when the state comes: each time is
    sampled once, a state at another time samples its own, and the commands are bit-equal to a
    controller that samples every reference when its state arrives."""
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState

    from admt_ros.ros.controller_node import ControllerNode
    s = scn.load('continuum_circle_smbsc').with_overrides(dt=DT)
    spec = graph_spec(s, collect=False)
    plant = scn.build(s)[0]
    g = Graph(ros_domain)
    try:
        nodes = [g.add(ControllerNode('smbsc', node_name=f'smbsc_{i}', namespace='/continuum', context=g.ctx,
                                      parameter_overrides=_params_list(spec.controller_params))) for i in (0, 1)]
        asked, sent = [[], []], [[], []]
        for i, n in enumerate(nodes):
            inner = n.reference
            n.reference = (lambda a: lambda t: (a.append(round(t * 1e9)), inner(t))[1])(asked[i])
            n.pub_cmd.publish = sent[i].append
        x = np.array(plant.initial_state(), float)
        times = [0, 1, 2, 3, 5, 6]                            # ms; 5 is not the 4 expected after 3
        for k in times:
            msg = JointState()
            msg.header.stamp.sec, msg.header.stamp.nanosec = 0, k * 1_000_000
            msg.name = list(plant.joint_names)
            q, qd = plant.measure(x)
            msg.position, msg.velocity = [float(v) for v in q], [float(v) for v in qd]
            data = serialize_message(msg)
            for i, n in enumerate(nodes):
                if i == 1:
                    n._ref_ahead = None                     # the reference sampled on arrival
                n._on_state(data)
            x = plant.step(k * 1e-3, x, np.zeros(8), DT)
        ms = [[v // 1_000_000 for v in a] for a in asked]
        # 4 asked ahead, unused; 5 on arrival, then 7 ahead (5 + 2), unused; 6 on arrival, 7 ahead
        assert ms[0] == [0, 1, 2, 3, 4, 5, 7, 6, 7]
        assert len(sent[0]) == len(sent[1]) == len(times)
        eff = [[(m.header.stamp.nanosec, list(m.effort)) for m in (deserialize_message(b, JointState) for b in out)]
               for out in sent]
        assert eff[0] == eff[1]                              # exactly: the same sample, not a close one
    finally:
        g.close()


@pytest.mark.parametrize('seen_before', [None, '/continuum/imposter'])
def test_an_impersonator_the_graph_does_not_name_yet_is_named_by_gid(ros_domain, seen_before):
    """The graph lists an endpoint before its node's name (rmw: _NODE_NAME_UNKNOWN_ until the
    node's discovery info arrives); an impersonator caught at the first state may be only that.
    The plant's ERROR line then names it by GID and says the graph has no name for it yet, or
    uses the name its publisher watch saw before; never the placeholder."""
    g = Graph(ros_domain)
    try:
        s, plant, ctrl = _fl_graph(g, 5.0)
        assert g.until(lambda: plant.bound is not None and plant.k > 3)
        gid = '01.0f.00.00.00.00.00.00.00.00.00.00.00.00.14.03'
        if seen_before:
            plant._others[gid] = seen_before
        # the graph as rmw gives it before the node's discovery info: its endpoint, no name
        from types import SimpleNamespace
        unnamed = SimpleNamespace(node_name='_NODE_NAME_UNKNOWN_', node_namespace='_NODE_NAMESPACE_UNKNOWN_',
                                  endpoint_gid=bytes.fromhex(gid.replace('.', '')))
        plant.get_publishers_info_by_topic = lambda topic: [unnamed]
        plant._others.setdefault(gid, '/_NODE_NAMESPACE_UNKNOWN_/_NODE_NAME_UNKNOWN_')
        assert plant._unattributable(plant.t_ns) is True
        assert plant.exit_code == IMPERSONATED_EXIT and plant.error.startswith('impersonated controller: ')
        want = f'{seen_before} (GID {gid})' if seen_before else f'a node the graph does not name yet (GID {gid})'
        assert want in plant.error and '_NODE_NAME_UNKNOWN_' not in plant.error, plant.error
    finally:
        g.close()
