"""The ROS graph of a scenario, as data: which nodes, with which parameters (pure, no rclpy).

One description, two users: the launch-free harness (``admt_ros.harness``, ``admt-ros run``)
and ``launch/scenario.launch.py`` both call :func:`build` and start what it lists, so a
scenario runs as the same graph whichever way it is started.

    g = build(scenario.load('continuum_circle_smbsc'), record_dir='out/bag')
    for n in g.nodes:      # NodeSpec(role, executable, name, namespace, parameters, remappings)
        ...

``observers`` counts the harness's own subscriptions (0 for launch): ``'all'`` the harness
subscribes every topic of the graph (it collects the signals), ``'diagnostics'`` only
/diagnostics (it reads the signals back from the bag), ``None`` nothing. The start-up
handshake counts (``wait_for_subscribers`` ...) follow from it, so nothing a recorder or the
harness should see is published before it listens (docs/conventions.md, start-up).

``record_with`` (with ``record_dir``): ``'nodes'`` (default) the plant and the controller write
their own per-step topics to bag parts (their ``record.dir``; admt_ros.bag.tap) and the recorder
records only /diagnostics, the parts sit in :func:`record_parts` and the harness merges them
into ``record_dir``; ``'recorder'`` the recorder subscribes every topic (the way before issue 23).
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field

from . import registry
from . import scenario as scn
from .node_params import PLANT_NODE_PARAMS

#: the plant node's default ``thread_priority`` (ros/scheduling.py), given to a realtime controller
_THREAD_PRIORITY = next(p.default for p in PLANT_NODE_PARAMS if p.name == 'thread_priority')

#: message type of each core ``Output.kind`` (the ROS shell maps the same keys to classes)
OUTPUT_TYPE_NAMES = {'point': 'geometry_msgs/msg/PointStamped', 'pose': 'geometry_msgs/msg/PoseStamped',
                     'imu': 'sensor_msgs/msg/Imu', 'vector': 'sensor_msgs/msg/JointState'}
JOINT_STATE = 'sensor_msgs/msg/JointState'
# ROS 2 topic names: alphanumerics, '_', '/', '~' and '{}' substitutions (rcl's validation)
_TOPIC = re.compile(r'^[~/A-Za-z_{][A-Za-z0-9_/{}~]*$')


def check_topic(option: str, name: str) -> str:
    """``name`` if it is a valid ROS topic name, else a one-line ParameterError naming ``option``
    (``admt-ros replay`` and the bag player check topics, remaps, step and ack names with it)."""
    from .params import ParameterError
    if not isinstance(name, str) or not _TOPIC.match(name) or '//' in name or \
            (len(name) > 1 and name.endswith('/')):
        raise ParameterError(option, f'{name!r} is not a valid ROS topic name (letters, digits, '
                             "'_' and '/'; no spaces or quotes)")
    return name


@dataclass
class NodeSpec:
    """One node of the graph: what ``ros2 run admt_ros <executable>`` starts, and how."""

    role: str                 # 'plant' | 'controller' | 'recorder'
    executable: str           # console script (= ros2 run executable)
    name: str                 # node name
    namespace: str            # '' for the root namespace
    parameters: dict
    remappings: list = field(default_factory=list)   # [(from, to)]

    @property
    def fqn(self) -> str:
        return f'{self.namespace.rstrip("/")}/{self.name}'


@dataclass
class Graph:
    """A scenario's nodes and topics."""

    scenario: scn.Scenario
    ns: str
    nodes: list               # [NodeSpec], start order: recorder, controller, plant
    topics: dict              # topic -> (msg type name, publisher role)
    outputs: dict             # plant output name -> Output.kind
    task_refs: dict           # controller task reference name -> Output.kind
    joint_names: tuple
    input_names: tuple
    command_names: tuple      # the names an effort_command carries (docs/conventions.md)
    model_params: dict        # the plant model's parameters (the batch path's)

    def node(self, role: str) -> NodeSpec | None:
        return next((n for n in self.nodes if n.role == role), None)

    @property
    def plant(self) -> NodeSpec:
        return self.node('plant')

    @property
    def controller(self) -> NodeSpec | None:
        return self.node('controller')

    # the names the harness and the benches used before this module existed
    @property
    def plant_params(self) -> dict:
        return self.model_params

    @property
    def plant_node_params(self) -> dict:
        return {k: v for k, v in self.plant.parameters.items() if k not in self.model_params}

    @property
    def controller_params(self) -> dict | None:
        c = self.controller
        return None if c is None else c.parameters


RECORD_WITH = ('nodes', 'recorder')
#: what the recorder records when the nodes write their own topics (record_with='nodes')
RECORDER_ONLY = ('/diagnostics',)


def record_parts(record_dir) -> dict:
    """role -> the bag part a node writes with record_with='nodes' (siblings of ``record_dir``,
    which must stay empty for the merged bag)."""
    from pathlib import Path
    d = Path(record_dir)
    base = d.parent / f'.{d.name}.parts'
    return {'plant': base / 'plant', 'controller': base / 'controller', 'recorder': base / 'recorder'}


def _check_record_with(record_with):
    if record_with not in RECORD_WITH:
        from .params import ParameterError
        raise ParameterError('--record-with', f"must be one of {', '.join(RECORD_WITH)} (got {record_with!r})")


def endpoint_fqn(info) -> str:
    """The fully qualified name of the node behind a graph endpoint (rclpy's TopicEndpointInfo)."""
    return f'{info.node_namespace.rstrip("/")}/{info.node_name}'


#: the node name rmw gives an endpoint listed before its node's discovery info has come
UNKNOWN_NODE_NAME = '_NODE_NAME_UNKNOWN_'


def node_named(fqn: str) -> bool:
    """Whether an :func:`endpoint_fqn` is a node's name, not rmw's placeholder for one not known yet."""
    return UNKNOWN_NODE_NAME not in fqn


#: set by the harness for the node processes it spawns (ros/node_util.start_gate): a node imports
#: its modules and loads its kernels, then waits for ``go`` on stdin before it joins the graph
START_GATE_ENV = 'ADMT_ROS_START_GATE'


def node_specs(s: scn.Scenario, *, record_dir=None, observers: str | None = 'all',
               record_with: str = 'nodes') -> list:
    """The graph's nodes without building the plant model (cheap: no model import), so the
    harness can start them first. The recorder records every topic it discovers (the graph's:
    a domain with other admt_ros nodes is refused)."""
    if observers not in ('all', 'diagnostics', None):
        raise ValueError(f"observers must be 'all', 'diagnostics' or None (got {observers!r})")
    resolved = s.plant.resolved_params(s.plant_node)
    model_params = {k: v for k, v in resolved.items() if k not in scn.PLANT_NODE_KEYS}
    node_params = {k: v for k, v in resolved.items() if k in scn.PLANT_NODE_KEYS}
    has_ctrl = s.controller is not None          # build() checks that the plant has inputs
    _check_record_with(record_with)
    tap = record_dir is not None and record_with == 'nodes'
    parts = record_parts(record_dir) if tap else {}
    rec = int(record_dir is not None)
    rec_data = int(record_dir is not None and not tap)  # a recorder subscribing the per-step topics
    every = int(observers == 'all')
    diag = int(observers is not None)
    node_params.update(time_mode=s.mode, duration=float(s.duration), exit_on_end=True,
                       real_time_factor=float(s.real_time_factor))
    if s.dt is not None:
        node_params['dt'] = float(s.dt)
    node_params.setdefault('wait_for_command', has_ctrl)
    if not has_ctrl:
        node_params['wait_for_command'] = False
    node_params['wait_for_subscribers'] = int(has_ctrl) + every + rec_data
    node_params['wait_for_recorders'] = every + rec_data
    node_params['wait_for_diagnostics'] = diag + rec
    if tap:
        node_params['record.dir'] = str(parts['plant'])
    ns = s.namespace or f'/{s.plant.kind}'
    nodes = []
    if has_ctrl:
        law = s.controller.resolved_params(s.controller_node)
        cp = {'plant': s.plant.kind, 'wait_for_subscribers': every + rec_data, 'wait_for_diagnostics': diag + rec,
              'reference_horizon': float(s.duration)}
        if tap:
            cp['record.dir'] = str(parts['controller'])
        if s.mode == 'realtime':         # the plant's SCHED_FIFO priority for its controller too
            cp['thread_priority'] = int(node_params.get('thread_priority', _THREAD_PRIORITY))
        cp.update({k: v for k, v in law.items() if not k.startswith('model.')})
        # the controller's own model: the plant's parameters, then its model.* overrides
        model = dict(model_params)
        model.update({k[6:]: v for k, v in law.items() if k.startswith('model.')})
        model.update(s.controller.model)
        cp.update({f'model.{k}': v for k, v in model.items()})
        if s.reference is not None:
            cp['reference.kind'] = s.reference.kind
            cp.update({f'reference.{k}': v for k, v in s.reference.resolved_params('reference').items()})
        ck = s.controller.kind
        nodes.append(NodeSpec('controller', f'{ck}_controller', f'{ck}_controller', ns, cp))
    if record_dir is not None:
        rp = {'output': str(record_dir)}
        if tap:
            rp = {'output': str(parts['recorder']), 'topics': list(RECORDER_ONLY)}
        nodes.insert(0, NodeSpec('recorder', 'bag_recorder', 'bag_recorder', '', rp))
    pk = s.plant.kind
    nodes.append(NodeSpec('plant', f'{pk}_plant', f'{pk}_plant', ns, {**model_params, **node_params}))
    return nodes


def build(s: scn.Scenario, *, record_dir=None, observers: str | None = 'all', record_with: str = 'nodes') -> Graph:
    """The graph of scenario ``s``; a recorder when ``record_dir`` is given (see module doc)."""
    nodes = node_specs(s, record_dir=record_dir, observers=observers, record_with=record_with)
    plant_cls = registry.plant_class(s.plant.kind)
    pspec = next(n for n in nodes if n.role == 'plant')
    model_params = {k: v for k, v in pspec.parameters.items() if k not in scn.PLANT_NODE_KEYS}
    plant = plant_cls(**model_params)
    if s.controller is not None and not (len(plant.input_names) and plant.needs_command):
        from .params import ParameterError
        raise ParameterError('controller', f'plant {s.plant.kind!r} takes no command in this configuration '
                             '(no inputs, or they are prescribed): drop the controller')
    ns = pspec.namespace
    outputs = plant.output_kinds()          # stated, not evaluated: no compiled kernel runs here
    topics = {f'{ns}/joint_states': (JOINT_STATE, 'plant'),
              f'{ns}/markers': ('visualization_msgs/msg/MarkerArray', 'plant'),
              '/clock': ('rosgraph_msgs/msg/Clock', 'plant'),
              '/diagnostics': ('diagnostic_msgs/msg/DiagnosticArray', 'plant')}
    for k, kind in outputs.items():
        topics[f'{ns}/{k}'] = (OUTPUT_TYPE_NAMES[kind], 'plant')
    task_refs = {}
    if s.controller is not None:
        ref = scn.build_reference(s, plant)
        if ref is not None:
            task_refs = ref.task_kinds()
        topics[f'{ns}/effort_command'] = (JOINT_STATE, 'controller')
        topics[f'{ns}/reference'] = ('trajectory_msgs/msg/JointTrajectory', 'controller')
        for k, kind in task_refs.items():
            topics[f'{ns}/{k}'] = (OUTPUT_TYPE_NAMES[kind], 'controller')
    for n in nodes:
        if n.role == 'recorder' and 'topics' not in n.parameters:
            n.parameters['topics'] = list(topics)
    return Graph(s, ns, nodes, topics, outputs, task_refs, tuple(plant.joint_names), tuple(plant.input_names),
                 tuple(plant.command_names()), model_params)


def admt_node_names() -> set:
    """Node names our executables use by default (`admt-ros run` refuses a domain holding one)."""
    names = {f'{k}_plant' for k in registry.PLANTS} | {f'{k}_controller' for k in registry.CONTROLLERS}
    return names | {'bag_recorder', 'bag_player', 'analysis_node', 'admt_harness'}
