"""Launch-free harness: run a scenario's ROS graph and collect what it published.

    from admt_ros.harness import run_scenario
    res = run_scenario('continuum_circle_smbsc', mode='subprocess', duration=0.2)
    res.signals.q          # (N, n) joint positions at every stamp t_k, as core.sim.SimResult

``mode='inprocess'``: every node in one EventsExecutor in this process (own rclpy Context).
``mode='subprocess'``: every node is its console script with a generated params file,
exactly as ``ros2 run admt_ros <node> --ros-args --params-file ...`` would start it.
Each run takes a fresh ROS_DOMAIN_ID from a lock-file pool and sets
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, so runs never see each other or the network.
No launch files, no launch_testing.
"""
from __future__ import annotations

import contextlib
import fcntl
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from .core import registry
from .core import scenario as scn
from .core.sim import SimResult, dt_to_ns

DOMAIN_RANGE = range(1, 101)
LOCK_DIR = Path(tempfile.gettempdir()) / 'admt_ros_domains'


@contextlib.contextmanager
def ros_domain(domain_id: int | None = None):
    """Hold a free ROS_DOMAIN_ID (lock file) and set the localhost-only environment.

    With ``domain_id`` given, that id is used (e.g. so RViz or Foxglove on the same domain
    can watch an ``admt-ros run``); it is still locked so concurrent harness runs avoid it.
    """
    LOCK_DIR.mkdir(exist_ok=True)
    ids = list(DOMAIN_RANGE)
    random.shuffle(ids)
    if domain_id is not None:
        ids = [int(domain_id)]
    for i in ids:
        f = open(LOCK_DIR / f'{i}.lock', 'w')
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        old = {k: os.environ.get(k) for k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')}
        os.environ['ROS_DOMAIN_ID'] = str(i)
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        try:
            yield i
        finally:
            for k, v in old.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
            fcntl.flock(f, fcntl.LOCK_UN)
            f.close()
        return
    raise RuntimeError(f'ROS_DOMAIN_ID {domain_id} is in use by another harness run' if domain_id is not None
                       else f'no free ROS_DOMAIN_ID in {DOMAIN_RANGE}')


@dataclass
class GraphSpec:
    """The nodes, their parameters and the topics of one scenario run."""

    scenario: scn.Scenario
    ns: str
    plant_params: dict
    plant_node_params: dict
    controller_params: dict | None
    topics: dict            # topic -> (msg type name, role)
    outputs: dict           # output name -> kind
    task_refs: dict         # task reference name -> kind
    joint_names: tuple
    input_names: tuple


def _num_list(v):
    if isinstance(v, tuple):
        v = list(v)
    if isinstance(v, list) and v and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v) \
            and any(isinstance(x, float) for x in v):
        return [float(x) for x in v]
    return v


def graph_spec(s: scn.Scenario, *, record: bool = False, collect: bool = True) -> GraphSpec:
    plant_cls = registry.plant_class(s.plant.kind)
    plant_params = s.plant.resolved_params(s.plant_node)
    model_params = {k: v for k, v in plant_params.items() if k not in scn.PLANT_NODE_KEYS}
    node_params = {k: v for k, v in plant_params.items() if k in scn.PLANT_NODE_KEYS}
    plant = plant_cls(**model_params)
    has_ctrl = s.controller is not None and len(plant.input_names) > 0
    node_params.update(time_mode=s.mode, duration=float(s.duration), exit_on_end=True,
                       real_time_factor=float(s.real_time_factor))
    if s.dt is not None:
        node_params['dt'] = float(s.dt)
    node_params.setdefault('wait_for_command', has_ctrl)
    if not has_ctrl:
        node_params['wait_for_command'] = False
    node_params['wait_for_subscribers'] = int(has_ctrl) + int(collect) + int(record)
    node_params['wait_for_recorders'] = int(collect) + int(record)
    ns = s.namespace or f'/{s.plant.kind}'
    x0 = plant.initial_state()
    outputs = {k: o.kind for k, o in plant.outputs(0.0, x0).items()}
    topics = {f'{ns}/joint_states': ('sensor_msgs/msg/JointState', 'plant'),
              f'{ns}/markers': ('visualization_msgs/msg/MarkerArray', 'plant'),
              '/clock': ('rosgraph_msgs/msg/Clock', 'plant'),
              '/diagnostics': ('diagnostic_msgs/msg/DiagnosticArray', 'plant')}
    from .ros.msgs import OUTPUT_TYPES
    for k, kind in outputs.items():
        topics[f'{ns}/{k}'] = (_type_name(OUTPUT_TYPES[kind]), 'plant')
    ctrl_params = None
    task_refs = {}
    if has_ctrl:
        law = s.controller.resolved_params(s.controller_node)
        ctrl_params = {'plant': s.plant.kind, 'wait_for_subscribers': int(collect) + int(record)}
        ctrl_params.update({k: v for k, v in law.items() if not k.startswith('model.')})
        # the controller's own model: the plant's parameters, then its model.* overrides
        model = dict(model_params)
        model.update({k[6:]: v for k, v in law.items() if k.startswith('model.')})
        model.update(s.controller.model)
        ctrl_params.update({f'model.{k}': v for k, v in model.items()})
        if s.reference is not None:
            ctrl_params['reference'] = s.reference.kind
            ctrl_params.update({f'reference.{k}': v for k, v in s.reference.resolved_params('reference').items()})
        ref = scn.build_reference(s, plant)
        if ref is not None:
            task_refs = {k: o.kind for k, o in ref(0.0).task.items()}
        topics[f'{ns}/effort_command'] = ('sensor_msgs/msg/JointState', 'controller')
        topics[f'{ns}/reference'] = ('trajectory_msgs/msg/JointTrajectory', 'controller')
        for k, kind in task_refs.items():
            topics[f'{ns}/{k}'] = (_type_name(OUTPUT_TYPES[kind]), 'controller')
    return GraphSpec(s, ns, model_params, node_params, ctrl_params, topics, outputs, task_refs,
                     tuple(plant.joint_names), tuple(plant.input_names))


def _type_name(cls) -> str:
    mod = cls.__module__.split('.')
    return f'{mod[0]}/msg/{cls.__name__}'


def _msg_class(type_name: str):
    import importlib
    pkg, _, name = type_name.split('/')
    return getattr(importlib.import_module(f'{pkg}.msg'), name)


# ----------------------------------------------------------------------------- collector

class _Collector:
    """Subscribes (raw CDR, cheap callbacks) to the scenario's topics and keeps every message.

    ``messages`` deserialises on first access: topic -> list of (stamp_ns, msg).
    """

    def __init__(self, node, spec: GraphSpec):
        from .ros.msgs import QOS
        self.node = node
        self.spec = spec
        self.raw = {t: [] for t in spec.topics}
        self.subs = []
        for topic, (tname, _) in spec.topics.items():
            self.subs.append(node.create_subscription(_msg_class(tname), topic, self.raw[topic].append, QOS, raw=True))
        self._messages = None

    @property
    def messages(self) -> dict:
        if self._messages is None:
            from rclpy.serialization import deserialize_message
            out = {}
            for topic, blobs in self.raw.items():
                cls = _msg_class(self.spec.topics[topic][0])
                lst = []
                for b in blobs:
                    msg = deserialize_message(b, cls)
                    st = getattr(getattr(msg, 'header', None), 'stamp', None)
                    if st is None:
                        st = getattr(msg, 'clock', None)
                    lst.append((st.sec * 1_000_000_000 + st.nanosec if st is not None else -1, msg))
                out[topic] = lst
            self._messages = out
        return self._messages


def signals_from_messages(spec: GraphSpec, messages: dict) -> SimResult:
    """Assemble a SimResult (row k = stamp t_k) from collected messages."""
    from .ros.msgs import output_values
    ns = spec.ns

    def by_stamp(topic):
        d = {}
        for t_ns, m in messages.get(topic, []):
            d.setdefault(t_ns, m)   # a lockstep resend repeats the stamp: keep the first
        return d

    js = by_stamp(f'{ns}/joint_states')
    stamps = sorted(js)
    N = len(stamps)
    nq, nu = len(spec.joint_names), len(spec.input_names)
    t = np.array(stamps, dtype=np.int64) * 1e-9
    order = lambda names, want: [list(names).index(n) for n in want]  # noqa: E731
    Q = np.empty((N, nq))
    QD = np.empty((N, nq))
    ne = len(js[stamps[0]].effort) if N else 0
    E = np.zeros((N, ne))
    for k, s in enumerate(stamps):
        m = js[s]
        idx = order(m.name, spec.joint_names)
        Q[k] = np.asarray(m.position)[idx]
        QD[k] = np.asarray(m.velocity)[idx]
        if ne:
            E[k] = np.asarray(m.effort)[idx]
    U = np.zeros((N, nu))
    QR = QDR = QDDR = None
    ref_task = {}
    if spec.controller_params is not None:
        cmd = by_stamp(f'{ns}/effort_command')
        for k, s in enumerate(stamps):
            if s in cmd:
                m = cmd[s]
                U[k] = np.asarray(m.effort)[order(m.name, spec.input_names)]
            else:
                U[k] = np.nan
        ref = by_stamp(f'{ns}/reference')
        if ref:
            QR, QDR, QDDR = (np.full((N, nq), np.nan) for _ in range(3))
            for k, s in enumerate(stamps):
                if s in ref:
                    p = ref[s].points[0]
                    QR[k], QDR[k], QDDR[k] = p.positions, p.velocities, p.accelerations
        for name, kind in spec.task_refs.items():
            d = by_stamp(f'{ns}/{name}')
            ref_task[name] = np.array([output_values(kind, d[s]) if s in d else [np.nan] * 3 for s in stamps])
    outputs = {}
    for name, kind in spec.outputs.items():
        d = by_stamp(f'{ns}/{name}')
        rows = [output_values(kind, d[s]) for s in stamps if s in d]
        if len(rows) == N:
            outputs[name] = np.array(rows)
    return SimResult(t=t, q=Q, qd=QD, u=U, effort=E, joint_names=spec.joint_names, input_names=spec.input_names,
                     q_ref=QR, qd_ref=QDR, qdd_ref=QDDR, outputs=outputs, ref_task=ref_task)


@dataclass
class HarnessResult:
    signals: SimResult
    messages: dict
    spec: GraphSpec
    returncodes: dict = field(default_factory=dict)
    logs: dict = field(default_factory=dict)
    wall_time_s: float = 0.0
    plant_error: str | None = None
    record_dir: str | None = None
    raw: dict = field(default_factory=dict)   # topic -> list of the CDR payloads received
    domain_id: int | None = None


def _params_list(d: dict):
    from rclpy.parameter import Parameter
    return [Parameter(k, value=_num_list(v)) for k, v in d.items()
            if not (isinstance(v, (list, tuple)) and len(v) == 0)]


def run_scenario(scenario, mode: str = 'inprocess', duration=None, dt=None, record_dir=None,
                 timeout: float | None = None, time_mode: str | None = None,
                 domain_id: int | None = None) -> HarnessResult:
    """Run a scenario as a ROS graph and return everything it published.

    ``domain_id``: None takes a free id from the pool (tests, CI); an int uses that id.
    """
    s = scenario if isinstance(scenario, scn.Scenario) else scn.load(scenario)
    s = s.with_overrides(duration=duration, dt=dt, mode=time_mode)
    if mode not in ('inprocess', 'subprocess'):
        raise ValueError(f"mode must be 'inprocess' or 'subprocess' (got {mode!r})")
    spec = graph_spec(s, record=record_dir is not None)
    n_steps = int(round(s.duration * 1e9 / dt_to_ns(s.dt or registry.plant_class(s.plant.kind).default_dt)))
    if timeout is None:
        timeout = 60.0 + n_steps * 0.01 + (s.duration / s.real_time_factor if s.mode == 'realtime' else 0.0)
    if record_dir is not None and Path(record_dir).exists() and any(Path(record_dir).iterdir()):
        from .core.params import ParameterError
        raise ParameterError('record', f'bag directory {record_dir} exists and is not empty; choose a new one')
    with ros_domain(domain_id) as domain:
        if mode == 'inprocess':
            return _run_inprocess(spec, domain, record_dir, timeout)
        return _run_subprocess(spec, domain, record_dir, timeout)


def _run_inprocess(spec: GraphSpec, domain: int, record_dir, timeout) -> HarnessResult:
    import rclpy
    from rclpy.context import Context
    from rclpy.experimental import EventsExecutor

    from .ros.controller_node import ControllerNode
    from .ros.plant_node import PlantNode

    s = spec.scenario
    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    nodes = []
    t0 = time.monotonic()
    try:
        ex = EventsExecutor(context=ctx)
        coll_node = rclpy.create_node('admt_harness_collector', context=ctx)
        nodes.append(coll_node)
        coll = _Collector(coll_node, spec)
        recorder = None
        if record_dir is not None:
            from .ros.recorder import BagRecorder
            recorder = BagRecorder(output=str(record_dir), topics=list(spec.topics), context=ctx)
            nodes.append(recorder)
        if spec.controller_params is not None:
            nodes.append(ControllerNode(s.controller.kind, namespace=spec.ns, context=ctx,
                                        parameter_overrides=_params_list(spec.controller_params)))
        plant = PlantNode(s.plant.kind, namespace=spec.ns, context=ctx,
                          parameter_overrides=_params_list({**spec.plant_params, **spec.plant_node_params}))
        nodes.append(plant)
        for n in nodes:
            ex.add_node(n)
        deadline = time.monotonic() + timeout
        while not plant.finished:
            ex.spin_once(timeout_sec=0.05)
            if time.monotonic() > deadline:
                raise TimeoutError(f'scenario {s.name} did not finish within {timeout:.0f} s '
                                   f'(plant at t={plant.t_ns * 1e-9:.4f} s)')
        # let the last messages arrive
        end = time.monotonic() + 0.2
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.02)
        if recorder is not None:
            recorder.close()
        wall = time.monotonic() - t0
        err = plant.error
        ex.shutdown()
    finally:
        for n in nodes:
            with contextlib.suppress(Exception):
                n.destroy_node()
        with contextlib.suppress(Exception):
            rclpy.shutdown(context=ctx)
    return HarnessResult(signals_from_messages(spec, coll.messages), coll.messages, spec,
                         wall_time_s=wall, plant_error=err, record_dir=None if record_dir is None else str(record_dir),
                         raw=coll.raw, domain_id=domain)


def node_command(node: str) -> list:
    """The console script of a node in this environment (what `ros2 run admt_ros <node>` runs)."""
    exe = Path(sys.executable).with_name(node)
    if exe.exists():
        return [str(exe)]
    found = shutil.which(node)
    if found:
        return [found]
    return [sys.executable, '-c', f'import sys; from admt_ros.ros.entry import {node}; sys.exit({node}())']


def write_params_file(path: Path, node_name: str, params: dict) -> Path:
    clean = {k: _num_list(v) for k, v in params.items() if not (isinstance(v, (list, tuple)) and len(v) == 0)}
    path.write_text(yaml.safe_dump({f'/**/{node_name}': {'ros__parameters': clean}}, sort_keys=False))
    return path


def _run_subprocess(spec: GraphSpec, domain: int, record_dir, timeout) -> HarnessResult:
    import rclpy
    from rclpy.context import Context
    from rclpy.experimental import EventsExecutor

    s = spec.scenario
    tmp = Path(tempfile.mkdtemp(prefix='admt_harness_'))
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONUNBUFFERED='1')
    procs = {}
    logs = {}

    def start(name, node_name, params, extra=()):
        pf = write_params_file(tmp / f'{name}.yaml', node_name, params)
        cmd = node_command(name) + ['--ros-args', '--params-file', str(pf), '-r', f'__ns:={spec.ns}', *extra]
        log = open(tmp / f'{name}.log', 'w+')
        logs[name] = log
        procs[name] = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)

    ctx = Context()
    rclpy.init(context=ctx, domain_id=domain)
    t0 = time.monotonic()
    coll_node = rclpy.create_node('admt_harness_collector', context=ctx)
    ex = EventsExecutor(context=ctx)
    ex.add_node(coll_node)
    coll = _Collector(coll_node, spec)
    err = None
    try:
        if record_dir is not None:
            start('bag_recorder', 'bag_recorder', {'output': str(record_dir), 'topics': list(spec.topics)})
        if spec.controller_params is not None:
            start(f'{s.controller.kind}_controller', f'{s.controller.kind}_controller', spec.controller_params)
        plant_name = f'{s.plant.kind}_plant'
        start(plant_name, plant_name, {**spec.plant_params, **spec.plant_node_params})
        deadline = time.monotonic() + timeout
        while procs[plant_name].poll() is None:
            ex.spin_once(timeout_sec=0.05)
            for name, p in procs.items():
                if name != plant_name and p.poll() is not None:
                    raise RuntimeError(f'{name} exited early with {p.returncode}: {_tail(logs[name])}')
            if time.monotonic() > deadline:
                raise TimeoutError(f'scenario {s.name} did not finish within {timeout:.0f} s: {_tail(logs[plant_name])}')
        end = time.monotonic() + 0.3
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.02)
        if procs[plant_name].returncode not in (0,):
            err = _tail(logs[plant_name])
    finally:
        for name, p in procs.items():
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for name, p in procs.items():
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        ex.shutdown()
        coll_node.destroy_node()
        rclpy.shutdown(context=ctx)
    wall = time.monotonic() - t0
    texts = {}
    for name, f in logs.items():
        f.seek(0)
        texts[name] = f.read()
        f.close()
    shutil.rmtree(tmp, ignore_errors=True)
    return HarnessResult(signals_from_messages(spec, coll.messages), coll.messages, spec,
                         returncodes={k: p.returncode for k, p in procs.items()}, logs=texts,
                         wall_time_s=wall, plant_error=err,
                         record_dir=None if record_dir is None else str(record_dir), raw=coll.raw, domain_id=domain)


def _tail(f, n=800) -> str:
    f.flush()
    f.seek(0)
    return f.read()[-n:].strip()
