"""The start gate (ros/node_util.start_gate, issue 23 item 4): a node the harness spawns imports
its modules and loads its compiled kernels, then joins the graph only once the harness writes
``go`` on its stdin (after the check for a foreign graph); a node never released exits 0
without joining (it is on DDS only as a hidden node). Events only: no timing is asserted."""
import os
import signal
import subprocess
import time

import pytest

rclpy = pytest.importorskip('rclpy')

from admt_ros.core.graph import START_GATE_ENV  # noqa: E402
from admt_ros.harness import node_command, ros_domain  # noqa: E402

FQN = '/continuum/continuum_plant'
GATE_NODE = '/_admt_ros_gate_'      # node_util._join_dds_early: the participant, before the prewarm


def _watch(domain, proc, until, bound=120.0) -> set:
    """Poll the graph of ``domain`` while ``proc`` lives, until ``until(the node names now)``
    holds or ``bound`` s have passed; returns every node name seen."""
    from rclpy.context import Context
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = rclpy.create_node('gate_watch', context=ctx)
    seen = set()
    try:
        end = time.monotonic() + bound
        while time.monotonic() < end and proc.poll() is None:
            now = set(node.get_fully_qualified_node_names())
            seen |= now
            if until(now):
                break
            time.sleep(0.02)
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)
    return seen


def _spawn(domain):
    # wait_for_command (the default): an ungated plant would sit on the graph waiting for a
    # controller, so a broken gate shows as the node being seen
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), **{START_GATE_ENV: '1'})
    return subprocess.Popen(node_command('continuum_plant') + ['--ros-args', '-p', 'duration:=0.05'], env=env,
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)


def test_a_node_never_released_exits_0_without_joining_the_graph():
    with ros_domain() as d:
        p = _spawn(d)
        try:
            p.stdin.close()                 # the harness gave up (a busy domain) or died: EOF
            names = _watch(d, p, until=lambda now: FQN in now)
            p.wait(timeout=120)
            out = p.stdout.read()
        finally:
            if p.poll() is None:
                p.kill()
                p.wait()
    assert FQN not in names, 'the plant joined the graph before it was released'
    assert p.returncode == 0, out.decode(errors='replace')[-800:]
    assert out.decode(errors='replace').strip() == ''


def test_a_released_node_joins_the_graph_and_runs():
    """Held at the gate, the process is on DDS only as a hidden node (its participant discovers
    the others while the kernels load); released, the node replaces it."""
    with ros_domain() as d:
        p = _spawn(d)
        try:
            gate = f'{GATE_NODE}{p.pid}'
            names = _watch(d, p, until=lambda now: gate in now)     # held: it waits for us
            assert FQN not in names
            p.stdin.write(b'go\n')
            p.stdin.close()
            names |= _watch(d, p, until=lambda now: FQN in now and not any(n.startswith(GATE_NODE) for n in now))
            p.send_signal(signal.SIGINT)
            p.wait(timeout=120)
            out = p.stdout.read()
        finally:
            if p.poll() is None:
                p.kill()
                p.wait()
    text = out.decode(errors='replace')
    assert gate in names, (sorted(names), text[-800:])
    assert FQN in names, text[-800:]
    assert p.returncode == 0, text[-800:]
    assert 'stopped (waiting, by SIGINT' in text, text[-800:]


def test_a_plant_that_outlives_its_final_status_is_stopped_and_named(monkeypatch):
    """Issue 21: once, a plant logged 'finished' and the harness waited out its whole timeout.
    A plant whose process hangs after its final status (here: a wrapper that sleeps after the
    node's main returns) is stopped PLANT_EXIT_GRACE_S later, and the result says so."""
    import sys

    from admt_ros import harness
    real = harness.node_command

    def command(node):
        if node.endswith('_plant'):
            return [sys.executable, '-c', f'import time; from admt_ros.ros.entry import {node}; {node}(); '
                    'time.sleep(3600)']
        return real(node)
    monkeypatch.setattr(harness, 'node_command', command)
    monkeypatch.setattr(harness, 'PLANT_EXIT_GRACE_S', 1.0)
    res = harness.run_scenario('continuum_circle_smbsc', mode='subprocess', duration=0.05, timeout=600)
    assert res.plant_exit_stuck_s is not None and res.plant_exit_stuck_s >= 1.0
    assert res.plant_exit == 0 or res.plant_exit is None or res.plant_exit < 0
    assert res.plant_stats.get('steps') == 50
    assert len(res.signals.t) == 51


def test_the_kernels_are_loaded_before_the_gate_opens(monkeypatch, tmp_path):
    """The start-up timeline ($ADMT_ROS_TIMELINE, core/timeline.py) of a gated two-node run:
    every node warms up (imports, kernel loads) before it waits at the gate, the harness
    releases it only after its domain check, and the plant's first step comes after both nodes
    are made. Order only, no durations."""
    from admt_ros import harness
    from admt_ros.core import timeline
    path = tmp_path / 'timeline.txt'
    monkeypatch.setenv(timeline.ENV, str(path))
    monkeypatch.delenv('ADMT_ROS_NO_START_GATE', raising=False)
    res = harness.run_scenario('continuum_circle_smbsc', mode='subprocess', duration=0.02)
    assert res.plant_stats.get('steps') == 20
    marks = timeline.read(path)
    by_pid = {}
    for t, pid, label in marks:
        by_pid.setdefault(pid, {}).setdefault(label, t)
    cli = [p for p, m in by_pid.items() if 'harness: spawn' in m]
    nodes = [p for p, m in by_pid.items() if 'node: main' in m]
    assert len(cli) == 1 and len(nodes) == 2, marks
    h = by_pid[cli[0]]
    assert h['harness: spawn'] < h['harness: spawned'] <= h['harness: checked'] <= h['harness: released']
    for p in nodes:
        m = by_pid[p]
        assert m['node: main'] < m['node: prewarm'] < m['node: at gate'] <= m['node: released']
        assert m['node: released'] >= h['harness: released']        # not before the domain check
        assert m['node: released'] < m['node: init'] < m['node: made']
    plant = next(p for p in nodes if 'plant: first step' in by_pid[p])
    first = by_pid[plant]['plant: first step']
    assert by_pid[plant]['plant: bound (handshake)'] < first
    assert all(by_pid[p]['node: made'] < first for p in nodes)
