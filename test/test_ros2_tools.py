"""The real ROS 2 tools on a colcon build of the package: `ros2 launch`, `ros2 run`, `ros2 param`,
`ros2 service`, `ros2 topic` (ros2cli, launch and launch_ros of Jazzy; test/ros2_ws.py).

Every test takes the session fixture ``ros2_ws`` (one ``colcon build --symlink-install`` into a
temporary folder) and skips with one line where the tools are not installed. Each graph runs in a
ROS domain of its own (the harness's lock-file pool), so graphs started at once do not see each
other, and every ros2 verb that can runs with --no-daemon.
"""
from __future__ import annotations

import contextlib
import os
import re
import signal
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from admt_ros.core import graph, scenario as scn
from admt_ros.harness import ros_domain

from ros2_ws import guide, guide_commands, launched_pids, pid_alive

SCENARIOS = sorted(p.stem for p in (Path(__file__).resolve().parents[1] / 'config' / 'scenarios').glob('*.yaml'))
#: one scenario per plant kind, each with a controller where the kind has one
PER_KIND = ('continuum_circle_smbsc', 'prr3_rehab_fuzzy', 'fourbar_clearance_compliant', 'train_passenger_active_fuzzy')
LAUNCH = 'ros2 launch admt_ros scenario.launch.py'


def bag_messages(bag: Path) -> dict:
    """topic -> [CDR payload] of a bag, in log order."""
    from admt_ros.bag.reader import BagReader
    out = {}
    for m in BagReader(bag).messages():
        out.setdefault(m.topic, []).append(bytes(m.data))
    return out


#: ADMT_ROS_LAUNCH_ALL=1 runs the comparison below for all 18 scenarios, four graphs at a time
#: (about 3 minutes of CPU: outside the suite's budget, for a release check)
GROUPS = ([tuple(SCENARIOS[i:i + 4]) for i in range(0, len(SCENARIOS), 4)]
          if os.environ.get('ADMT_ROS_LAUNCH_ALL') == '1' else [PER_KIND])


@pytest.mark.parametrize('names', GROUPS, ids=lambda g: '+'.join(g))
def test_launch_every_plant_kind_equals_admt_ros_run(ros2_ws, tmp_path, names):
    """`ros2 launch admt_ros scenario.launch.py scenario:=S duration:=0.02 record:=BAG` against
    `admt-ros run S --duration 0.02 --mode inprocess --record BAG`: every message of every data
    topic (joint states, commands, references, outputs, markers, /clock) is the same message, field
    for field (floats exactly), for one scenario of each plant kind, the four with a controller where
    the kind has one.

    Why one per kind and not all 18: the scenarios of one kind differ only in their parameters,
    and those are what test_launch_params_of_every_scenario checks for all 18 (through the real
    launch_ros and rcl); the launch machinery, the node start-up and the lockstep loop are the
    same code for every scenario of a kind. A launched graph costs about 5 s of CPU to start (four
    Python processes), so 18 launches and 18 runs would cost 2-3 minutes on 2 cores; these 4
    launches start at once, each on its own domain, and the 4 runs (in process: the same nodes, in
    this test's own process, as `admt_ros.cli.main` runs them) go on meanwhile. 20 steps (0.02 s)
    are enough: a difference in the parameters or the wiring shows from the first command on. The
    continuum's launch is the guide's first one (0.5 s), with a recording added: it runs to its
    end and exits 0.
    """
    from admt_ros.cli import main
    doc_prr3 = guide(f'{LAUNCH} scenario:=prr3_rehab_fuzzy')        # ... duration:=0.2 record:=out/bag_prr3
    m = re.fullmatch(rf'{LAUNCH} scenario:=prr3_rehab_fuzzy duration:=([\d.]+) record:=(\S+)', doc_prr3)
    assert m, doc_prr3
    doc_first = guide(f'{LAUNCH} scenario:=continuum_circle_smbsc duration:=')     # ... duration:=0.5
    m_first = re.fullmatch(rf'{LAUNCH} scenario:=continuum_circle_smbsc duration:=([\d.]+)', doc_first)
    assert m_first, doc_first
    runs = []
    with contextlib.ExitStack() as stack:
        for name in names:
            da = stack.enter_context(ros_domain())
            dur, a = '0.02', tmp_path / f'{name}_launch'
            cmd = f'{LAUNCH} scenario:={name} duration:={dur} record:={a}'
            if name == 'prr3_rehab_fuzzy':
                cmd, dur, a = doc_prr3, m.group(1), ros2_ws.root / m.group(2)
            elif name == 'continuum_circle_smbsc':
                cmd, dur = f'{doc_first} record:={a}', m_first.group(1)
            pa = ros2_ws.start(cmd, da, tmp_path / f'{name}_l.log')
            # the run's own domain, held here and passed: without --domain-id `admt-ros run` takes
            # $ROS_DOMAIN_ID, which ros_domain() has just set to this launch's domain
            runs.append((name, dur, a, tmp_path / f'{name}_run', pa, stack.enter_context(ros_domain())))
        try:
            for name, dur, a, b, pa, db in runs:        # meanwhile, in this process
                assert main(['run', name, '--duration', dur, '--mode', 'inprocess', '--record', str(b),
                             '--domain-id', str(db)]) == 0, name
            for name, dur, a, b, pa, db in runs:
                assert pa.wait(120) == 0, pa.text()[-3000:]
        finally:
            for r in runs:
                r[4].stop()
    if 'continuum_circle_smbsc' in names:
        text = runs[names.index('continuum_circle_smbsc')][4].text()
        assert re.search(r'\[continuum_plant-\d+\] .*finished: 500 steps to t = 0\.5 s', text), text[-2000:]
    from admt_ros.harness import decode_raw
    for name, dur, a, b, pa, db in runs:
        g = graph.build(scn.load(name), observers=None)
        data = [t for t in g.topics if t != '/diagnostics']
        ma, mb = (decode_raw(g, {t: v for t, v in bag_messages(x).items() if t in data}) for x in (a, b))
        assert f'{g.ns}/joint_states' in data
        for t in data:
            assert len(ma.get(t, [])) > 0, (name, t, sorted(ma))
            assert ma[t] == mb.get(t), (name, t, len(ma[t]), len(mb.get(t, [])))
        n = len(ma[f'{g.ns}/joint_states'])
        assert n == round(float(dur) / g.scenario.dt) + 1, (name, n)
        assert 'process has finished cleanly' in pa.text() and 'finished: ' in pa.text()


def _rcl_overrides(ctx, name: str, ns: str, files: list) -> dict:
    """What rcl reads from these params files for node ``ns/name`` (a node in ``ctx``)."""
    from rclpy.node import Node
    args = ['--ros-args', '-r', f'__node:={name}'] + (['-r', f'__ns:={ns}'] if ns else [])
    for f in files:
        args += ['--params-file', f]
    node = Node(name, context=ctx, cli_args=args, use_global_arguments=False, start_parameter_services=False)
    try:
        return {k: v.value.tolist() if hasattr(v.value, 'tolist') else v.value
                for k, v in node._parameter_overrides.items()}   # noqa: SLF001
    finally:
        node.destroy_node()


def test_launch_params_of_every_scenario(ros2_ws, monkeypatch):
    """For each of the 18 shipped scenarios, the launch file run by launch itself (a LaunchContext
    with the arguments ros2 launch would give, the OpaqueFunction executed): every launch_ros Node
    it returns is the graph description's node, and the params file it passes is read, by rcl and
    by our own pre-check (the one that refused launch_ros's !!python/tuple files), as exactly the
    parameters the harness gives that node, doubles as doubles."""
    import rclpy
    from launch import LaunchContext
    from launch.actions import DeclareLaunchArgument, OpaqueFunction
    from launch.launch_description_sources import PythonLaunchDescriptionSource
    from launch_ros.actions import Node as LaunchNode
    from admt_ros.core.params import load_params_yaml
    from admt_ros.ros.node_util import check_params_files
    src = PythonLaunchDescriptionSource(str(ros2_ws.install / 'admt_ros' / 'share' / 'admt_ros' / 'launch' /
                                            'scenario.launch.py'))
    ld = src.get_launch_description(LaunchContext())
    declared = [e.name for e in ld.entities if isinstance(e, DeclareLaunchArgument)]
    assert declared == ['scenario', 'duration', 'record', 'time_mode']
    body = next(e for e in ld.entities if isinstance(e, OpaqueFunction))
    monkeypatch.setenv('AMENT_PREFIX_PATH', ros2_ws.env['AMENT_PREFIX_PATH'])
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=0)
    try:
        for name in SCENARIOS:
            lc = LaunchContext()
            lc.launch_configurations.update({'scenario': name, 'duration': '0.5', 'record': '', 'time_mode': ''})
            nodes = [a for a in body.execute(lc) if isinstance(a, LaunchNode)]
            want = graph.build(scn.load(name).with_overrides(duration=0.5), observers=None).nodes
            assert [n.node_executable for n in nodes] == [w.executable for w in want], name
            for node, spec in zip(nodes, want):
                node._perform_substitutions(lc)            # noqa: SLF001 - what Node.execute does first
                args = node._Node__expanded_parameter_arguments          # noqa: SLF001 - what it passes rcl
                assert all(is_file for _, is_file in args), (name, args)
                files = [f for f, _ in args]
                assert len(files) == 1 and Path(files[0]).is_file(), (name, files)
                check_params_files(['x', '--ros-args', '--params-file', files[0]])
                ours = load_params_yaml(files[0], spec.name)
                rcl = _rcl_overrides(ctx, spec.name, spec.namespace, files)
                expect = {k: (list(v) if isinstance(v, tuple) else v) for k, v in spec.parameters.items()
                          if not (isinstance(v, (list, tuple)) and not v)}
                assert ours == expect, (name, spec.name)
                assert rcl == expect, (name, spec.name, {k: (rcl.get(k), v) for k, v in expect.items()
                                                         if rcl.get(k) != v})
                for k, v in expect.items():      # 3.0 stays a double, 3 an integer
                    assert type(rcl[k]) is type(v) or (isinstance(v, list) and all(
                        type(x) is type(y) for x, y in zip(rcl[k], v))), (name, k, rcl[k], v)
    finally:
        rclpy.shutdown(context=ctx)


class Watcher:
    """A node of the test's own, in ``domain``, holding every joint state it gets:
    [(stamp ns, effort tuple)] (it spins in a thread until ``close``)."""

    def __init__(self, domain: int, topic: str = '/continuum/joint_states'):
        import threading

        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import JointState

        from admt_ros.ros import msgs
        self.ctx = rclpy.context.Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        self.node = rclpy.create_node('test_watcher', context=self.ctx)
        self.states = []
        self._lock = threading.Lock()
        self.node.create_subscription(JointState, topic, self._on, msgs.QOS)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self._t = threading.Thread(target=self._spin, daemon=True)
        self._t.start()

    def _spin(self):
        with contextlib.suppress(Exception):
            while self.ctx.ok():
                self.ex.spin_once(timeout_sec=0.05)

    def _on(self, msg):
        with self._lock:
            self.states.append((msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec, tuple(msg.effort),
                                tuple(msg.position)))

    def take(self) -> list:
        with self._lock:
            out, self.states = self.states, []
        return out

    def until(self, cond, timeout=60.0, what='') -> list:
        """Spin until ``cond(states so far)``; returns (and clears) them."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            with self._lock:
                if cond(self.states):
                    out, self.states = self.states, []
                    return out
            time.sleep(0.02)
        raise AssertionError(f'timed out waiting for {what}: {len(self.states)} states, last '
                             f'{self.states[-1][0] if self.states else None}')

    def close(self):
        import rclpy
        self.ex.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.ctx)
        self._t.join(5)


SRV = 'ros2 service call /continuum/continuum_plant'


def _run_to_end(w, n=51):
    """The states of one run of the 0.05 s plant: t = 0 .. 0.05 s (51 states)."""
    st = w.until(lambda s: any(t == 50_000_000 for t, *_ in s), 60, 'the run to t = 0.05 s')
    assert [t for t, *_ in st] == [k * 1_000_000 for k in range(n)], [t for t, *_ in st][:5]
    return st


def test_param_set_dump_restart_and_services_on_a_hand_started_graph(ros2_ws, ros_domain, tmp_path):
    """A lockstep plant and its controller started with `ros2 run`, driven with the real tools:
    `ros2 service call` ~/step (one state), ~/pause false (the run to its 0.05 s end), `ros2 param
    set` of the gain k1 to `3` (a double 3.0 for `ros2 param get`) and ~/reset (a second run, with
    other commands: the gain acts), then `ros2 param dump` of both nodes, both restarted from the
    dumps (dumped again: the same files), and a third run equal to the second state for state."""
    d = ros_domain
    w = Watcher(d)
    procs = []
    try:
        plant_cmd = guide('ros2 run admt_ros continuum_plant --ros-args -p duration:=0.05')
        assert '-p exit_on_end:=false -p start_paused:=true' in plant_cmd
        plant = ros2_ws.start(plant_cmd, d, tmp_path / 'plant.log')
        ctrl = ros2_ws.start(guide('ros2 run admt_ros smbsc_controller --ros-args --params-file install/'), d,
                             tmp_path / 'ctrl.log')
        procs += [plant, ctrl]
        first = w.until(lambda s: len(s) >= 1, 120, 'the paused state at t = 0')
        assert [t for t, *_ in first] == [0]
        r = ros2_ws.run(guide(f'{SRV}/step '), d)
        assert 'success=True' in r.stdout and 'stepped from t = 0 s to t = 0.001 s' in r.stdout, r.stdout
        stepped = w.until(lambda s: len(s) >= 1, 30, 'the stepped state')
        assert [t for t, *_ in stepped] == [1_000_000]
        time.sleep(0.3)
        assert w.take() == []                   # paused: one step, no more
        r = ros2_ws.run(guide(f'{SRV}/pause '), d)
        assert 'success=True' in r.stdout, r.stdout
        st = w.until(lambda s: any(t == 50_000_000 for t, *_ in s), 60, 'the end of the run')
        run_a = [(t, e) for t, e, _ in first + stepped + st]
        assert [t for t, _ in run_a] == [k * 1_000_000 for k in range(51)]
        r = ros2_ws.run(guide('ros2 param set /continuum/smbsc_controller k1 3'), d)
        assert 'Set parameter successful' in r.stdout, r.stdout
        r = ros2_ws.run(guide('ros2 param get /continuum/smbsc_controller k1'), d)
        assert r.stdout.strip() == 'Double value is: 3.0', r.stdout
        r = ros2_ws.run(guide(f'{SRV}/reset '), d)
        assert 'success=True' in r.stdout and 'episode 1' in r.stdout, r.stdout
        run_b = [(t, e) for t, e, _ in _run_to_end(w)]
        assert run_b[0] == run_a[0]             # the same initial state; from then on, the gain acts
        assert any(np.abs(np.subtract(eb, ea)).max() > 1e-6 for (_, ea), (_, eb) in zip(run_a[1:], run_b[1:]))
        dumps = {}
        dump = guide('ros2 param dump /continuum/smbsc_controller > ')       # ... > smbsc_dump.yaml
        ctrl_file = dump.split(' > ')[1]
        ros2_ws.run(dump, d, cwd=tmp_path)
        ros2_ws.run('ros2 param dump /continuum/continuum_plant > plant_dump.yaml', d, cwd=tmp_path)
        for fqn, f in (('/continuum/smbsc_controller', ctrl_file), ('/continuum/continuum_plant', 'plant_dump.yaml')):
            dumps[fqn] = yaml.safe_load((tmp_path / f).read_text())[fqn]['ros__parameters']
        c = dumps['/continuum/smbsc_controller']
        assert c['k1'] == 3.0 and isinstance(c['k1'], float) and c['joints'] == [] and c['reference']['kind'] == 'circle'
        assert c['reference']['radius'] == 1.0 and c['reference']['theta'][0] > 0
        p = dumps['/continuum/continuum_plant']
        assert p['duration'] == 0.05 and p['start_paused'] is True and p['exit_on_end'] is False
        # restart both from their dumps
        for proc in (ctrl, plant):
            proc.sigint(group=True)
            assert proc.wait(30) == 0, proc.text()[-2000:]
        w.take()
        plant = ros2_ws.start('ros2 run admt_ros continuum_plant --ros-args --params-file plant_dump.yaml', d,
                              tmp_path / 'plant2.log', cwd=tmp_path)
        restart = guide('ros2 run admt_ros smbsc_controller --ros-args --params-file smbsc_dump')
        assert restart.endswith(ctrl_file), (restart, ctrl_file)
        ctrl = ros2_ws.start(restart, d, tmp_path / 'ctrl2.log', cwd=tmp_path)
        procs += [plant, ctrl]
        w.until(lambda s: len(s) >= 1, 120, 'the paused state at t = 0 after the restart')
        for fqn, want in dumps.items():
            r = ros2_ws.run(f'ros2 param dump {fqn}', d)
            assert yaml.safe_load(r.stdout)[fqn]['ros__parameters'] == want, fqn
        ros2_ws.run(guide(f'{SRV}/pause '), d)
        st = w.until(lambda s: any(t == 50_000_000 for t, *_ in s), 60, 'the run after the restart')
        run_c = [(run_b[0][0], run_b[0][1])] + [(t, e) for t, e, _ in st]
        assert run_c == run_b                   # the dumps restart the same graph, bit for bit
    finally:
        for proc in procs:
            proc.stop()
        w.close()


def test_topic_tools_ctrl_c_and_a_dying_node_on_two_launches(ros2_ws, tmp_path):
    """Two launches at once, each on its own domain (their start-up overlaps).

    A realtime launch (600 s, stopped long before): `ros2 topic echo --once` prints a joint state
    and a /diagnostics status, `ros2 topic hz` reports a rate (its value is not checked: timing
    goes to bench/), then SIGINT to `ros2 launch` alone (as Ctrl-C, which reaches only the launch
    when it runs under a supervisor) ends every node it started, and the plant prints its summary.

    A lockstep launch whose controller gets SIGKILL: ros2 launch names the node and how it died,
    stops the plant and exits 1 (it exited 0 before, whatever its nodes did)."""
    with ros_domain() as d, ros_domain() as d2:
        # the guide's command, run for 600 s instead of its 60: the steps below (four ros2 CLI
        # processes) took over 60 s in a loaded CI run, and the plant finished before the SIGINT
        realtime = guide(f'{LAUNCH} scenario:=continuum_circle_smbsc time_mode:=realtime')
        assert 'duration:=60' in realtime, realtime
        la = ros2_ws.start(realtime.replace('duration:=60', 'duration:=600'), d, tmp_path / 'launch.log')
        lk = ros2_ws.start(f'{LAUNCH} scenario:=continuum_circle_smbsc duration:=600', d2, tmp_path / 'killed.log')
        try:
            lk.wait_for(r'started at t = 0 with controller', 120)
            killed = launched_pids(lk.text())
            os.kill(killed['smbsc_controller-1'], signal.SIGKILL)
            la.wait_for(r'started at t = 0 with controller', 120)
            pids = launched_pids(la.text())
            assert set(pids) == {'smbsc_controller-1', 'continuum_plant-2'}, pids
            # the three tools at once (the realtime graph burns a core while they start)
            echo_js = ros2_ws.start(guide('ros2 topic echo --once /continuum/joint_states'), d, tmp_path / 'js.log')
            echo_diag = ros2_ws.start(guide('ros2 topic echo --once /diagnostics'), d, tmp_path / 'diag.log')
            hz = ros2_ws.start(guide('ros2 topic hz /continuum/joint_states'), d, tmp_path / 'hz.log')
            try:
                assert echo_js.wait(60) == 0, echo_js.text()
                out = echo_js.text()
                assert 'name:' in out and '- theta4' in out and 'position:' in out, out
                assert echo_diag.wait(60) == 0, echo_diag.text()
                out = echo_diag.text()
                assert 'level:' in out and re.search(r"name: '(smbsc_controller|continuum_plant): ", out), out
                hz.wait_for(r'average rate: \d+\.\d+', 60)
            finally:
                hz.sigint()
                hz.wait(20)
                echo_js.stop()
                echo_diag.stop()
            la.sigint()
            assert la.wait(60) in (0, 1), la.text()[-2000:]
            for name, pid in pids.items():
                assert not pid_alive(pid), f'{name} (pid {pid}) still runs after the launch ended'
            assert re.search(r'\[continuum_plant-2\] .*stopped \(running, by SIGINT/SIGTERM\) at t = [\d.]+ s: \d+ '
                             r'steps', la.text()), la.text()[-3000:]
            # the other launch, meanwhile
            assert lk.wait(60) == 1, lk.text()[-3000:]
            assert '/continuum/smbsc_controller (controller) was killed by signal 9 before the plant finished' in \
                lk.text(), lk.text()[-3000:]
            assert not pid_alive(killed['continuum_plant-2'])
        finally:
            la.stop()
            lk.stop()


def test_every_command_of_the_ros_guide_is_run():
    """Each command line of docs/guide/ros.md's "With ROS 2 Jazzy" section is the argument of
    a ``guide(prefix)`` call of these tests (test/ros2_ws.py builds the workspace with the
    guide's own colcon and source lines): found by reading the tests, so it holds whichever
    tests a run selects."""
    import ast
    prefixes = set()
    for f in (Path(__file__), Path(__file__).with_name('ros2_ws.py')):
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.Call) and getattr(node.func, 'id', None) == 'guide' and node.args:
                a = node.args[0]
                if isinstance(a, ast.Constant):
                    prefixes.add(a.value)
                elif isinstance(a, ast.JoinedStr):     # f'{LAUNCH} ...', f'{SRV}/step '
                    prefixes.add(''.join(v.value if isinstance(v, ast.Constant) else
                                         {'LAUNCH': LAUNCH, 'SRV': SRV}.get(getattr(v.value, 'id', ''), '\0')
                                         for v in a.values))
    cmds = guide_commands()
    assert len(cmds) >= 15, cmds
    missing = [c for c in cmds if not any(c.startswith(p) for p in prefixes)]
    assert not missing, f'commands of docs/guide/ros.md no test runs: {missing}'


def _diagnostics_watcher(domain, fqn):
    """A Watcher-like holder of the /diagnostics statuses of node ``fqn``: [(message, {key: value})]."""
    import threading

    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor

    from admt_ros.ros import msgs
    out = []
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = rclpy.create_node('test_diag_watcher', context=ctx)

    def on(m):
        for st in m.status:
            if st.hardware_id == fqn:
                out.append((st.message, {kv.key: kv.value for kv in st.values}))
    node.create_subscription(DiagnosticArray, '/diagnostics', on, msgs.QOS)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)

    def spin():
        with contextlib.suppress(Exception):
            while ctx.ok():
                ex.spin_once(timeout_sec=0.05)
    t = threading.Thread(target=spin, daemon=True)
    t.start()

    def close():
        ex.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        t.join(5)
    return out, close


def test_a_plant_driven_by_hand_with_ros2_topic_pub(ros2_ws, tmp_path):
    """The guide's hand-driven plant: a realtime plant and `ros2 topic pub -r 10` (no ~/ready, no
    joint_states subscription): the plant starts unbound and applies the published efforts
    (joint_states.effort), counts them per publisher in /diagnostics, and, stopped with Ctrl-C,
    prints its summary with those counts. At the same time, on another domain, a lockstep plant
    under the same publisher steps once per command (stamps 0, 1, 2, ... ms). /diagnostics
    carries a windowed real-time factor in 4 significant digits (its value is not checked)."""
    plant_rt = guide('ros2 run admt_ros continuum_plant --ros-args -p time_mode:=realtime')
    pub = guide('ros2 topic pub -r 10 /continuum/effort_command')
    want = (1.0, 1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0)
    assert pub.endswith(f'effort: [{", ".join(f"{x:.1f}" for x in want)}]}}"'), pub
    with ros_domain() as d1, ros_domain() as d2:
        w1, w2 = Watcher(d1), Watcher(d2)
        diag, close_diag = _diagnostics_watcher(d1, '/continuum/continuum_plant')
        procs = []
        try:
            # unbounded here (the last -p wins), so it is still running when Ctrl-C comes
            rt = ros2_ws.start(plant_rt + ' -p diagnostics_period:=0.5 -p duration:=0.0', d1, tmp_path / 'rt.log')
            ls = ros2_ws.start('ros2 run admt_ros continuum_plant --ros-args -p duration:=0', d2, tmp_path / 'ls.log')
            procs += [rt, ls]
            rt.wait_for(r'waiting for a controller publishing /continuum/effort_command', 120)
            ls.wait_for(r'waiting for a controller publishing /continuum/effort_command', 120)
            procs += [ros2_ws.start(pub, d1, tmp_path / 'pub1.log'), ros2_ws.start(pub, d2, tmp_path / 'pub2.log')]
            st = w1.until(lambda s: sum(e == want for _, e, _ in s) >= 5, 60, 'the published efforts applied')
            assert [t for t, *_ in st] == sorted(t for t, *_ in st)
            rt.wait_for(r'starting unbound, commands from any publisher are accepted', 5)
            rt.wait_for(r'accepting effort_command from \(empty frame_id\)', 5)
            got = w2.until(lambda s: len(s) >= 4, 60, 'four lockstep states paced by the publisher')
            assert [t for t, *_ in got] == [k * 1_000_000 for k in range(len(got))]
            assert all(e == want for _, e, _ in got[1:]), got[:3]
            end = time.monotonic() + 30
            while time.monotonic() < end and not any('commands_from:(empty frame_id)' in v and
                                                     'real_time_factor_window_s' in v for _, v in diag):
                time.sleep(0.05)
            periodic = [v for m, v in diag if 'real_time_factor_window_s' in v]     # the periodic statuses
            assert periodic, diag[-3:]
            v = periodic[-1]
            assert int(v['commands_from:(empty frame_id)']) >= 1 and v['controller'] == '(unbound: any publisher)'
            assert re.fullmatch(r'\d+(\.\d{1,4})?(e[-+]\d+)?', v['real_time_factor']), v['real_time_factor']
            assert len(v['real_time_factor'].replace('.', '').lstrip('0')) <= 4 and 'real_time_factor_window_s' in v
            for p in procs[2:]:
                p.sigint(group=True)
                p.wait(30)
            rt.sigint(group=True)
            assert rt.wait(30) == 0, rt.text()[-2000:]
            m = re.search(r'stopped \(running, by SIGINT/SIGTERM\) at t = [\d.]+ s: (\d+) steps .* unbound (\d+) from '
                          r'\(empty frame_id\) \((\d+)\)', rt.text())
            assert m and int(m.group(1)) > 0 and m.group(2) == m.group(3) and int(m.group(2)) >= 5, rt.text()[-2000:]
        finally:
            for p in procs:
                p.stop()
            close_diag()
            w1.close()
            w2.close()


def test_use_sim_time_on_a_plant_is_refused_and_help_is_printed(ros2_ws, ros_domain):
    """`-p use_sim_time:=true` on a plant: one line naming the parameter, exit 2 (it hung
    silently); `--ros-args --help`: the node's parameters, exit 0 (it printed an error); `ros2 run
    admt_ros admt-ros warmup NAME` compiles (or loads) the kernels of a scenario and says so."""
    r = ros2_ws.run(guide('ros2 run admt_ros continuum_plant --ros-args -p use_sim_time:=true'), ros_domain,
                    check=False, timeout=120)
    lines = [ln for ln in r.stdout.splitlines() if ln.strip() and not ln.startswith('[ros2run]')]
    assert r.returncode == 2 and lines[-1].startswith("continuum_plant: error: parameter 'use_sim_time': a plant is "
                                                      'the clock'), r.stdout
    r = ros2_ws.run(guide('ros2 run admt_ros continuum_plant --ros-args --help'), ros_domain, timeout=120)
    assert r.stdout.startswith('usage: ros2 run admt_ros continuum_plant') and \
        "time_mode (default 'lockstep'; one of 'lockstep', 'realtime')" in r.stdout and \
        'mass (default [' in r.stdout, r.stdout[:2000]
    r = ros2_ws.run('ros2 run admt_ros admt-ros warmup continuum_circle_smbsc', ros_domain, timeout=300)
    assert 'compiling the numba kernels of 1 scenarios' in r.stdout and 'continuum_circle_smbsc: ' in r.stdout


def test_the_params_file_check_reads_launch_ros_tuples_as_rcl_does(tmp_path):
    """A launch file of the user's own that hands launch_ros a parameters dict gets its lists
    written as !!python/tuple; rcl reads those, and so does our pre-check now (it refused them:
    'not valid YAML (line 3)'). Other Python tags stay refused."""
    from admt_ros.core.params import ParameterError, load_params_yaml
    f = tmp_path / 'launch_params.yaml'
    f.write_text("/**:\n  ros__parameters:\n    mass: !!python/tuple\n    - 0.2\n    - 0.15\n    k1: 3.0\n")
    assert load_params_yaml(f, 'continuum_plant') == {'mass': [0.2, 0.15], 'k1': 3.0}
    f.write_text("/**:\n  ros__parameters:\n    x: !!python/object/apply:os.system ['true']\n")
    with pytest.raises(ParameterError, match='not valid YAML'):
        load_params_yaml(f)
