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

from ros2_ws import launched_pids, pid_alive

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


def test_launch_every_plant_kind_equals_admt_ros_run(ros2_ws, tmp_path):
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
    launches and 4 runs (in process: one Python process each, the same nodes) start at once, each
    on its own domain, and cost about 26 s of CPU. 20 steps (0.02 s) are enough: a difference in
    the parameters or the wiring shows from the first command on.
    """
    runs = []
    with contextlib.ExitStack() as stack:
        for name in PER_KIND:
            da = stack.enter_context(ros_domain())
            a, b = tmp_path / f'{name}_launch', tmp_path / f'{name}_run'
            pa = ros2_ws.start(f'{LAUNCH} scenario:={name} duration:=0.02 record:={a}', da, tmp_path / f'{name}_l.log')
            pb = ros2_ws.start(f'admt-ros run {name} --duration 0.02 --mode inprocess --record {b}', None, tmp_path / f'{name}_r.log')
            runs.append((name, a, b, pa, pb))
        try:
            for name, a, b, pa, pb in runs:
                assert pa.wait(120) == 0, pa.text()[-3000:]
                assert pb.wait(120) == 0, pb.text()[-3000:]
        finally:
            for r in runs:
                r[3].stop()
                r[4].stop()
    from admt_ros.harness import decode_raw
    for name, a, b, pa, pb in runs:
        g = graph.build(scn.load(name), observers=None)
        data = [t for t in g.topics if t != '/diagnostics']
        ma, mb = (decode_raw(g, {t: v for t, v in bag_messages(x).items() if t in data}) for x in (a, b))
        assert f'{g.ns}/joint_states' in data
        for t in data:
            assert len(ma.get(t, [])) > 0, (name, t, sorted(ma))
            assert ma[t] == mb.get(t), (name, t, len(ma[t]), len(mb.get(t, [])))
        n = len(ma[f'{g.ns}/joint_states'])
        assert n == 21 if g.scenario.dt in (None, 0.001) else n == 11, (name, n)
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
