"""Start a scenario's ROS graph: ``ros2 launch admt_ros scenario.launch.py scenario:=NAME``.

Arguments: ``scenario`` (a name in config/scenarios/ or a path), ``duration`` (simulated
seconds; default: the scenario's), ``record`` (a bag directory: adds bag_recorder),
``time_mode`` (lockstep | realtime; default: the scenario's). The nodes, their parameters and
start-up counts come from ``admt_ros.core.graph.build``, the description the launch-free
harness (``admt-ros run``) starts, so both build the same graph; each node's parameters go to
it in a params file written the way the harness writes them (``harness.write_params_file``),
not as a ``parameters`` dict: launch_ros would write list values as ``!!python/tuple``.

The launch ends when the plant exits (``duration`` reached). Its exit status is 0 when the plant
finished cleanly and 1 when the plant exited with an error status, or when any other node
exited before the plant was done (a controller that dies leaves the plant without commands);
the log says which node and with what status. Discovery stays on localhost with our Fast DDS
profile (config/fastdds_localhost.xml) unless the environment sets its own.
"""
from launch import LaunchDescription
import atexit
import os
import shutil
import tempfile
from pathlib import Path

from launch.actions import (DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler,
                            SetEnvironmentVariable)
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

TIME_MODES = ('lockstep', 'realtime')


class NodeExited(RuntimeError):
    """A node of the graph ended the launch with a failure (the launch exits 1)."""


def _duration(text: str):
    from admt_ros.core.params import ParameterError
    if not text:
        return None
    try:
        v = float(text)
    except ValueError:
        v = float('nan')
    if not v > 0 or v == float('inf'):
        raise ParameterError('duration', f'must be a number of seconds > 0 (got {text!r})')
    return v


def graph_nodes(scenario: str, record: str = '', time_mode: str = '', duration: str = ''):
    """The scenario's NodeSpecs (no harness observer), launch arguments applied."""
    from admt_ros.core import graph, scenario as scn
    from admt_ros.core.params import ParameterError
    if time_mode and time_mode not in TIME_MODES:
        raise ParameterError('time_mode', f"must be one of {', '.join(TIME_MODES)} or empty (got {time_mode!r})")
    s = scn.load(scenario).with_overrides(duration=_duration(duration), mode=time_mode or None)
    # ros2 launch has no harness to merge the nodes' bag parts: the recorder records every topic
    return graph.build(s, record_dir=record or None, observers=None, record_with='recorder').nodes


def nodes_for(scenario: str, record: str = '', time_mode: str = '', duration: str = '', params_dir=None):
    """[(NodeSpec, launch_ros Node)] of the scenario's graph, each node's params file written to
    ``params_dir`` (a new temporary folder, removed when the launch process exits, if None)."""
    from admt_ros.harness import write_params_file
    if params_dir is None:
        params_dir = tempfile.mkdtemp(prefix='admt_launch_')
        atexit.register(shutil.rmtree, params_dir, True)
    out = []
    for spec in graph_nodes(scenario, record, time_mode, duration):
        pf = write_params_file(Path(params_dir) / f'{spec.name}.yaml', spec.name, spec.parameters)
        out.append((spec, Node(package='admt_ros', executable=spec.executable, name=spec.name,
                               namespace=spec.namespace or None, parameters=[str(pf)],
                               remappings=list(spec.remappings), output='screen')))
    return out


def on_node_exit(spec):
    """OnProcessExit body for one node: the plant finishing cleanly ends the launch (exit 0);
    the plant failing, or another node ending before the launch is shutting down, raises
    NodeExited, which launch logs as one line and turns into exit status 1."""
    def handler(event, context):
        rc = event.returncode
        if context.is_shutdown:
            return None                 # stopped by the launch itself (Ctrl-C, the plant's end)
        if spec.role == 'plant' and rc == 0:
            return [EmitEvent(event=Shutdown(reason='plant finished'))]
        what = 'exited with status' if rc >= 0 else 'was killed by signal'
        if spec.role == 'plant':
            raise NodeExited(f'{spec.fqn} (plant) {what} {abs(rc)}')
        raise NodeExited(f'{spec.fqn} ({spec.role}) {what} {abs(rc)} before the plant finished')
    return handler


def _setup(context):
    from admt_ros.harness import dds_env
    env = [SetEnvironmentVariable(k, v) for k, v in dds_env().items() if k not in os.environ]
    pairs = nodes_for(*(LaunchConfiguration(a).perform(context) for a in ('scenario', 'record', 'time_mode',
                                                                          'duration')))
    actions = env + [node for _, node in pairs]
    for spec, node in pairs:
        actions.append(RegisterEventHandler(OnProcessExit(target_action=node, on_exit=on_node_exit(spec))))
    return actions


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument('scenario', description='scenario name in config/scenarios/ or a path to a scenario YAML'),
        DeclareLaunchArgument('duration', default_value='', description="simulated time to run [s] (empty: the scenario's)"),
        DeclareLaunchArgument('record', default_value='', description='bag directory to record every topic to (empty: none)'),
        DeclareLaunchArgument('time_mode', default_value='', description="lockstep or realtime (empty: the scenario's)"),
        OpaqueFunction(function=_setup),
    ])
