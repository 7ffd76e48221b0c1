"""Launch-free harness: run a scenario's ROS graph and collect what it published.

    from admt_ros.harness import run_scenario
    res = run_scenario('continuum_circle_smbsc', mode='subprocess', duration=0.2)
    res.signals.q          # (N, n) joint positions at every stamp t_k, as core.sim.SimResult

The graph (nodes, parameters, start-up counts) comes from ``admt_ros.core.graph.build``, the
same description ``launch/scenario.launch.py`` starts.

``mode='inprocess'``: every node in one EventsExecutor in this process (own rclpy Context).
``mode='subprocess'``: every node is its console script with a generated params file,
exactly as ``ros2 run admt_ros <node> --ros-args --params-file ...`` would start it.
Each run takes a fresh ROS_DOMAIN_ID from a lock-file pool (or the one asked for) and sets
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST; a domain in which an admt_ros node already runs is
refused (:class:`GraphConflict`). Without a recording the harness subscribes every topic;
with ``record_dir`` it subscribes /diagnostics only and reads the signals back from the bag.
``record_with='nodes'`` (default): the plant and the controller write their own per-step topics
to bag parts (``record.dir``), the recorder only /diagnostics; at the end the harness merges
the parts into ONE bag at ``record_dir`` (log-time order, metadata.yaml) and removes them
(``admt_ros.bag.tap.merge``; a killed node's unsealed part is read with the reader's recovery
and what was skipped is in ``record_merge['problems']``). ``'recorder'``: the recorder process
subscribes every topic (the way before issue 23).
At the end it waits until every message the plant and controller reported publishing (their
'finished' statuses) has arrived, bounded, and reports what did not (``lost``).
"""
from __future__ import annotations

import collections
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

from .core import graph as graph_mod
from .core import registry
from .core import scenario as scn
from .core.sim import SimResult, dt_to_ns
from .core.timeline import mark
from .ros.stepping import IMPERSONATED_EXIT

#: the pool's default: ids 1-100 (0 is every ROS user's default domain)
DEFAULT_DOMAIN_BASE, DEFAULT_DOMAIN_POOL = 1, 100
LOCK_DIR = Path(tempfile.gettempdir()) / 'admt_ros_domains'
_HELD = set()               # domains this process holds the lock of
_OUTER = {}                 # the environment before the outermost held domain set ROS_DOMAIN_ID
#: wall time the harness gives discovery before the plant may start (it checks the domain for
#: other admt_ros nodes from then until the plant has started, and once more at the end)
DISCOVERY_SETTLE_S = 1.0
#: wall time the harness watches discovery before it starts any node (_precheck)
PRECHECK_S = 0.5
#: a pooled ROS_DOMAIN_ID released this recently is reused only when no other is free (a killed
#: participant stays discovered until its lease, 20 s in Fast DDS, runs out)
DOMAIN_QUARANTINE_S = 25.0
#: a plant process still alive this long after its final /diagnostics status is stopped (SIGTERM,
#: then SIGKILL) and the run says so (``plant_exit_stuck_s``); the results are complete by then
PLANT_EXIT_GRACE_S = 15.0
#: bounded waits at the end of a run (wall seconds)
END_WAIT_S = 5.0


def domain_pool(env=None) -> range:
    """The ROS_DOMAIN_IDs harness runs and tests draw a free one from (lock files in LOCK_DIR).

    Base: ``$ADMT_ROS_DOMAIN_BASE``, else ``$ROS_DOMAIN_ID``, else 1; size: ``$ADMT_ROS_DOMAIN_POOL``
    (default 100). Two people on one machine keep apart by giving each a base (say 1 and 51, pool 50).
    The pool stays inside the ids that are safe on Linux: up to 101 when it starts there, else up to
    232. A bad value is a one-line ParameterError naming the variable."""
    from .core.params import ParameterError
    env = os.environ if env is None else env

    def read(name, default, lo, hi):
        v = env.get(name, '').strip()
        if not v:
            return default
        if not v.isdigit() or not lo <= int(v) <= hi:
            err = ParameterError(name, f'must be an integer in {lo}..{hi} (got {v!r})')
            err.args = (f'environment variable {name}: {err.detail}',)
            raise err
        return int(v)
    if env is os.environ and _OUTER:    # inside a held domain ROS_DOMAIN_ID is ours: the user's counts
        env = {**os.environ, 'ROS_DOMAIN_ID': _OUTER.get('ROS_DOMAIN_ID') or ''}
    base = read('ADMT_ROS_DOMAIN_BASE', None, 0, 232)
    if base is None:
        base = read('ROS_DOMAIN_ID', DEFAULT_DOMAIN_BASE, 0, 232)
    size = read('ADMT_ROS_DOMAIN_POOL', DEFAULT_DOMAIN_POOL, 1, 233)
    return range(base, min(base + size, 102 if base <= 101 else 233))


class GraphConflict(RuntimeError):
    """Another admt_ros graph runs in the chosen domain (one-line message)."""


class NodeDied(RuntimeError):
    """A node of the graph ended before the run did (one-line message). ``role``: 'plant',
    'controller', 'recorder' or 'node'; ``rc``: its exit status (negative: the signal)."""

    def __init__(self, role: str, name: str, rc: int, last: str, wall_s: float, record_dir=None):
        how = f'was killed by signal {-rc}' if rc < 0 else f'exited with status {rc}'
        msg = f'the {role} {name} {how} after {wall_s:.1f} s of wall time'
        if last:
            msg += f' (its last line: {last[:300]})'
        if role == 'recorder' and record_dir:
            msg += f'; the bag {record_dir} is not sealed: admt-ros bag reindex {record_dir}'
        super().__init__(msg)
        self.role, self.name, self.rc = role, name, rc


def _last_line(text: str) -> str:
    """The last error line of a node's log (else its last line), for a one-line reason."""
    lines = [ln.strip() for ln in text.strip().splitlines() if ln.strip()]
    for ln in reversed(lines):
        if '[ERROR]' in ln or ': error: ' in ln or 'Error' in ln:
            return ln
    return lines[-1] if lines else ''


def process_start_epoch() -> float | None:
    """When this process started (epoch seconds, ~10 ms resolution; None off Linux): the start
    of ``admt-ros run``'s ``startup_s`` (interpreter and CLI imports included)."""
    try:
        with open('/proc/self/stat') as f:
            start_ticks = int(f.read().rsplit(')', 1)[1].split()[19])
        with open('/proc/uptime') as f:
            up = float(f.read().split()[0])
        return time.time() - (up - start_ticks / os.sysconf('SC_CLK_TCK'))
    except (OSError, ValueError, IndexError):
        return None


def dds_env() -> dict:
    """Environment of our runs: localhost discovery, our Fast DDS profile unless the user chose
    one (``scenario.dds_profile_env``: discovery on localhost in 0.1-0.4 s instead of ~2 s)."""
    return {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', **scn.dds_profile_env()}


@contextlib.contextmanager
def _domain_env(i: int):
    """ROS_DOMAIN_ID and dds_env() for this process (the profile takes effect for the first
    participant of the process: Fast DDS reads it once)."""
    extra = dds_env()
    old = {k: os.environ.get(k) for k in ['ROS_DOMAIN_ID'] + list(extra)}
    outermost = not _OUTER
    if outermost:
        _OUTER.update(old)
    os.environ['ROS_DOMAIN_ID'] = str(i)
    os.environ.update(extra)
    try:
        yield i
    finally:
        if outermost:
            _OUTER.clear()
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


@contextlib.contextmanager
def ros_domain(domain_id: int | None = None):
    """Hold a free ROS_DOMAIN_ID (lock file) and set the localhost-only environment.

    With ``domain_id`` given, that id is used (e.g. so RViz or Foxglove on the same domain
    can watch an ``admt-ros run``); it is still locked so concurrent harness runs avoid it.
    A domain this process already holds can be entered again (nested use, e.g. a test that
    starts nodes by hand and then a harness run on the same domain).
    """
    LOCK_DIR.mkdir(exist_ok=True)
    pool = domain_pool() if domain_id is None else None
    ids = list(pool) if pool is not None else []
    random.shuffle(ids)
    if domain_id is not None:
        ids = [int(domain_id)]
        if ids[0] in _HELD:
            with _domain_env(ids[0]):
                yield ids[0]
            return
    # a domain released less than DOMAIN_QUARANTINE_S ago is taken only when no other is free:
    # the participants of a node killed there (kill -9, a test's SIGKILL) stay in its discovery
    # until their lease runs out (Fast DDS: 20 s), and a run started meanwhile sees them as a
    # foreign graph (it did: /analysis_node, /bag_player on a reused domain, with two burners)
    resting = []
    for attempt in (0, 1):
        for i in (ids if attempt == 0 else [i for _, i in sorted(resting)]):
            try:
                f = open(LOCK_DIR / f'{i}.lock', 'a+')
            except OSError:         # another user's lock file (a shared /tmp): theirs
                continue
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                f.close()
                continue
            if attempt == 0 and domain_id is None:
                f.seek(0)
                v = f.read().strip()
                try:        # ns since the epoch (seconds in a file of an earlier version)
                    released = int(v) if v.isdigit() else int(float(v or 0) * 1e9)
                except ValueError:
                    released = 0
                if time.time_ns() - released < DOMAIN_QUARANTINE_S * 1e9:
                    resting.append((released, i))
                    fcntl.flock(f, fcntl.LOCK_UN)
                    f.close()
                    continue
            _HELD.add(i)
            try:
                with _domain_env(i):
                    yield i
            finally:
                _HELD.discard(i)
                with contextlib.suppress(OSError):
                    f.seek(0)
                    f.truncate()
                    f.write(f'{time.time_ns()}\n')   # ns: two releases 1 ms apart stay ordered
                    f.flush()
                fcntl.flock(f, fcntl.LOCK_UN)
                f.close()
            return
    raise RuntimeError(f'ROS_DOMAIN_ID {domain_id} is in use by another harness run' if domain_id is not None
                       else f'no free ROS_DOMAIN_ID in {pool.start}..{pool.stop - 1} (the pool: '
                       '$ADMT_ROS_DOMAIN_BASE or $ROS_DOMAIN_ID, and $ADMT_ROS_DOMAIN_POOL)')


GraphSpec = graph_mod.Graph


def graph_spec(s: scn.Scenario, *, record: bool = False, collect: bool = True) -> graph_mod.Graph:
    """The scenario's graph (compatibility name; see ``admt_ros.core.graph.build``)."""
    return graph_mod.build(s, record_dir='bag' if record else None, observers='all' if collect else None)


def _num_list(v):
    if isinstance(v, tuple):
        v = list(v)
    if isinstance(v, list) and v and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v) \
            and any(isinstance(x, float) for x in v):
        return [float(x) for x in v]
    return v


# ----------------------------------------------------------------------------- observer

class _Observer:
    """The harness's subscriptions (raw CDR, cheap callbacks): every topic of the graph, or
    /diagnostics only; /diagnostics is also read for the nodes' reported counts.

    ``messages`` deserialises on first access: topic -> list of (stamp_ns, msg).
    """

    def __init__(self, node, spec: graph_mod.Graph, topics):
        from .ros.msgs import QOS, PublishedCounts, message_class
        self.node = node
        self.spec = spec
        self.reported = PublishedCounts()
        self.statuses = []           # every DiagnosticStatus received, in order
        self.raw = {t: [] for t in topics}
        self.subs = []
        for topic in topics:
            cb = self._diag if topic == '/diagnostics' else self.raw[topic].append
            self.subs.append(node.create_subscription(message_class(spec.topics[topic][0]), topic, cb, QOS, raw=True))

    def _diag(self, data):
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.serialization import deserialize_message
        self.raw['/diagnostics'].append(data)
        arr = deserialize_message(data, DiagnosticArray)
        self.reported.add(arr)
        self.statuses.extend(arr.status)

    def final(self, fqn: str) -> dict | None:
        return self.reported.final.get(fqn)

    def started(self, fqn: str) -> bool:
        return any(st.hardware_id == fqn and st.message == 'started' for st in self.statuses)

    def counts(self) -> dict:
        return {t: len(v) for t, v in self.raw.items()}


def decode_raw(spec: graph_mod.Graph, raw: dict) -> dict:
    """topic -> [(stamp_ns, msg)] from raw CDR payloads (stamp -1 for a type without one)."""
    from rclpy.serialization import deserialize_message

    from .ros.msgs import message_class
    out = {}
    for topic, blobs in raw.items():
        cls = message_class(spec.topics[topic][0])
        lst = []
        for b in blobs:
            msg = deserialize_message(b, cls)
            st = getattr(getattr(msg, 'header', None), 'stamp', None)
            if st is None:
                st = getattr(msg, 'clock', None)
            lst.append((st.sec * 1_000_000_000 + st.nanosec if st is not None else -1, msg))
        out[topic] = lst
    return out


def is_own_command(spec: graph_mod.Graph, m, alias=None) -> bool:
    """A command the bound controller could have sent: its frame_id (the controller's fully
    qualified name, docs/conventions.md) and joint names the plant knows (or none, one effort
    per input). Anything else on the topic is a stray publisher's: counted, never decoded
    into the signals (a JointState{name: ['x']} made signals_from_messages a KeyError)."""
    if alias is None:
        alias = {n: i for names in (spec.command_names, spec.input_names) for i, n in enumerate(names)}
    names = list(getattr(m, 'name', []) or [])
    effort = getattr(m, 'effort', [])
    fid = getattr(getattr(m, 'header', None), 'frame_id', '')
    if spec.controller is not None and fid and fid != spec.controller.fqn:
        return False
    if names:
        return len(names) == len(effort) and all(n in alias for n in names)
    return len(effort) == len(spec.input_names)


def foreign_commands(spec: graph_mod.Graph, messages: dict) -> int:
    """Messages on the command topic that are not the bound controller's (is_own_command)."""
    if spec.controller is None:
        return 0
    return sum(1 for _, m in messages.get(f'{spec.ns}/effort_command', []) if not is_own_command(spec, m))


def signals_from_messages(spec: graph_mod.Graph, messages: dict) -> SimResult:
    """Assemble a SimResult (row k = stamp t_k) from collected messages."""
    from .ros.msgs import output_values
    ns = spec.ns

    def by_stamp(topic, keep=None):
        d = {}
        for t_ns, m in messages.get(topic, []):
            if keep is None or keep(m):
                d.setdefault(t_ns, m)   # a stamp seen again (a plant ~/reset) keeps the first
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
    if spec.controller is not None:
        alias = {n: i for names in (spec.command_names, spec.input_names) for i, n in enumerate(names)}
        cmd = by_stamp(f'{ns}/effort_command', lambda m: is_own_command(spec, m, alias))
        for k, s in enumerate(stamps):
            if s in cmd:
                m = cmd[s]
                pos = [alias[n] for n in m.name] if len(m.name) else list(range(nu))
                U[k, pos] = np.asarray(m.effort)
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
            # a decimated reference (reference_period > 0) leaves rows without a message: NaN rows
            # as wide as the messages (a pose is 7 values, a point 3)
            vals = {s: output_values(kind, d[s]) for s in stamps if s in d}
            width = len(next(iter(vals.values()))) if vals else 0
            ref_task[name] = np.array([vals[s] if s in vals else [np.nan] * width for s in stamps], float) \
                .reshape(N, width)
    outputs = {}
    for name, kind in spec.outputs.items():
        d = by_stamp(f'{ns}/{name}')
        rows = [output_values(kind, d[s]) for s in stamps if s in d]
        if len(rows) == N:
            outputs[name] = np.array(rows)
    return SimResult(t=t, q=Q, qd=QD, u=U, effort=E, joint_names=spec.joint_names, input_names=spec.input_names,
                     q_ref=QR, qd_ref=QDR, qdd_ref=QDDR, outputs=outputs, ref_task=ref_task,
                     command_names=spec.command_names)


@dataclass
class HarnessResult:
    signals: SimResult
    messages: dict
    spec: graph_mod.Graph
    returncodes: dict = field(default_factory=dict)
    logs: dict = field(default_factory=dict)
    wall_time_s: float = 0.0
    plant_error: str | None = None
    record_dir: str | None = None
    raw: dict = field(default_factory=dict)   # topic -> list of the CDR payloads (collected or from the bag)
    domain_id: int | None = None
    plant_stats: dict = field(default_factory=dict)        # the plant's 'finished' status values
    controller_stats: dict = field(default_factory=dict)   # the controller's
    expected: dict = field(default_factory=dict)           # topic -> messages the nodes reported publishing
    received: dict = field(default_factory=dict)           # topic -> messages in the bag / collected
    lost: dict = field(default_factory=dict)               # topic -> (reported, received) where short
    startup_s: float | None = None                         # harness start -> the plant's first step
    first_step_wall: float | None = None                   # the plant's first step (epoch seconds)
    plant_exit: int | None = None                          # the plant's exit status (subprocess) / exit_code
    viewer_stats: dict = field(default_factory=dict)       # the foxglove_server's 'finished' status values
    foreign_commands_seen: int = 0                         # command-topic messages not from the bound controller
    stray_publishers: list = field(default_factory=list)   # other nodes publishing on the command topic
    record_with: str | None = None                         # 'nodes' | 'recorder' with record_dir
    record_merge: dict = field(default_factory=dict)       # record_with='nodes': merge(): messages, problems
    plant_exit_stuck_s: float | None = None                # the plant's process did not end this long after its
    #                                                        final status (PLANT_EXIT_GRACE_S): it was stopped


def _params_list(d: dict):
    from rclpy.parameter import Parameter
    return [Parameter(k, value=_num_list(v)) for k, v in d.items()
            if not (isinstance(v, (list, tuple)) and len(v) == 0)]


def run_scenario(scenario, mode: str = 'inprocess', duration=None, dt=None, record_dir=None,
                 timeout: float | None = None, time_mode: str | None = None,
                 domain_id: int | None = None, collect: str | None = None, echo=None,
                 plant_params: dict | None = None, controller_params: dict | None = None,
                 foxglove: dict | None = None, record_with: str = 'nodes') -> HarnessResult:
    """Run a scenario as a ROS graph and return everything it published.

    ``domain_id``: None takes a free id from the pool (tests, CI); an int uses that id.
    ``collect``: 'all' (default without a recording) subscribes every topic; 'diagnostics'
    (default with ``record_dir``) only /diagnostics, the signals then come from the bag.
    ``echo(line)``: subprocess mode, called with every WARN/ERROR line a node logs, as it comes.
    ``plant_params`` / ``controller_params``: extra node parameters (benchmarks, tests).
    ``foxglove``: the parameters of a ``foxglove_server`` started beside the graph (subprocess
    mode; ``admt_ros.foxglove_cli``), stopped after the controller, its counts in ``viewer_stats``.
    ``record_with``: 'nodes' (the plant and controller write their topics, merged at the end) or
    'recorder' (the recorder process subscribes every topic); see the module doc.
    """
    s = scenario if isinstance(scenario, scn.Scenario) else scn.load(scenario)
    s = s.with_overrides(duration=duration, dt=dt, mode=time_mode)
    if mode not in ('inprocess', 'subprocess'):
        raise ValueError(f"mode must be 'inprocess' or 'subprocess' (got {mode!r})")
    if collect is None:
        collect = 'all' if record_dir is None else 'diagnostics'
    if record_dir is not None and Path(record_dir).exists() and any(Path(record_dir).iterdir()):
        from .core.params import ParameterError
        raise ParameterError('record', f'bag directory {record_dir} exists and is not empty; choose a new one')
    graph_mod._check_record_with(record_with)
    if record_dir is not None and record_with == 'nodes':
        base = graph_mod.record_parts(record_dir)['plant'].parent
        if base.exists():               # a run killed before its merge: its parts are not ours to mix in
            from .core.params import ParameterError
            raise ParameterError('record', f'{base} exists (the parts of an earlier run that did not finish); '
                                 'remove it or choose another bag directory')
    extra = {'plant': plant_params or {}, 'controller': controller_params or {}, 'viewer': foxglove}
    if foxglove is not None and mode != 'subprocess':
        from .core.params import ParameterError
        raise ParameterError('--foxglove', 'needs --mode subprocess (the view is a node process of its own)')
    with ros_domain(domain_id) as domain:
        run = _InProcess if mode == 'inprocess' else _Subprocess
        return run(s, domain, record_dir, timeout, collect, echo, extra, record_with).run()


class _Run:
    """What both modes share: the domain check, the end-of-run completeness wait, the result."""

    def __init__(self, scenario, domain, record_dir, timeout, collect, echo, extra, record_with='nodes'):
        self.scenario, self.domain, self.record_dir, self._timeout = scenario, domain, record_dir, timeout
        self.record_with = record_with if record_dir is not None else None
        self.record_merge = {}
        self.nodes = []
        self.extra = extra
        self.spec = None
        self.collect, self.echo = collect, echo
        self.t0 = time.monotonic()
        self.t0_epoch = time.time()
        self.observer = None
        self.node = None
        self.conflict = None
        self._last_check = 0.0
        self.stray_publishers: set = set()
        self.plant_exit_stuck_s = None      # the plant's process outlived its final status (stopped)

    @property
    def timeout(self) -> float:
        """The run's time limit: the one given, else 60 s + 10 ms per step (+ the duration in real
        time). The plant's default dt is looked up on first use, once the nodes have started
        (it imports the plant model)."""
        if self._timeout is None:
            s = self.scenario
            n_steps = int(round(s.duration * 1e9 / dt_to_ns(s.dt or registry.plant_class(s.plant.kind).default_dt)))
            self._timeout = 60.0 + n_steps * 0.01 + (s.duration / s.real_time_factor if s.mode == 'realtime' else 0.0)
        return self._timeout

    def _build(self):
        """The full graph (imports the plant model: its topics, names)."""
        spec = graph_mod.build(self.scenario, record_dir=self.record_dir, observers=self.collect,
                               record_with=self.record_with or 'nodes')
        for n in spec.nodes:
            n.parameters.update(self.extra.get(n.role) or {})
        self.spec = spec
        return spec

    # -- the harness node, the domain check, the observer
    def _open(self):
        import rclpy
        from rclpy.context import Context
        from rclpy.experimental import EventsExecutor
        self.ctx = Context()
        rclpy.init(context=self.ctx, domain_id=self.domain)
        self.node = rclpy.create_node('admt_harness', context=self.ctx)
        self.ex = EventsExecutor(context=self.ctx)
        self.ex.add_node(self.node)

    def _merge_parts(self) -> str:
        """record_with='nodes': merge the nodes' bag parts into record_dir (once); returns a note
        for an error line ('' when there is nothing to say)."""
        if self.record_with != 'nodes' or self.record_merge:
            return ''
        from .bag.tap import merge
        parts = graph_mod.record_parts(self.record_dir)
        base = parts['plant'].parent
        if not base.exists():
            self.record_merge = {'messages': 0, 'problems': [f'{base}: no bag parts were written'], 'topics': {}}
            return '; no bag parts were written'
        try:
            roles = {n.role for n in self.nodes or ()}
            self.record_merge = merge([parts[r] for r in ('plant', 'controller', 'recorder') if r in roles],
                                      self.record_dir)
        except Exception as exc:        # noqa: BLE001 - one line; the parts stay for a look
            self.record_merge = {'messages': 0, 'topics': {}, 'error': str(exc),
                                 'problems': [f'merging {base} into {self.record_dir} failed: {exc}']}
            return f'; merging the bag parts {base} into {self.record_dir} failed ({exc}); the parts are kept'
        shutil.rmtree(base, ignore_errors=True)
        m = self.record_merge
        note = f'; the bag {self.record_dir} holds the {m["messages"]} messages merged from the nodes\' parts'
        if m['problems']:      # a killed node's part: unsealed, its last open chunk is gone
            note += f', read with recovery: {"; ".join(m["problems"])[:600]}'
        return note

    def _close(self):
        import rclpy
        with contextlib.suppress(Exception):
            self.ex.shutdown()
        with contextlib.suppress(Exception):
            self.node.destroy_node()
        with contextlib.suppress(Exception):
            rclpy.shutdown(context=self.ctx)

    def _check_domain(self, final=False):
        """During the run (every 0.25 s) and once more at the end (``final``): refuse admt_ros
        nodes that are not ours. Discovery of a node already on the domain takes up to ~2 s
        (docs/conventions.md), so a graph found late aborts the run with the same error.

        The first check comes as soon as discovery shows all our own nodes (the participants
        that were there before them have been discovered too), or ``DISCOVERY_SETTLE_S`` after
        the nodes were started, whichever is first; until then the graph is polled at every
        spin. The observer subscribes then (the plant waits for this /diagnostics subscription),
        so the start-up waits on that event, not on a fixed floor."""
        now = time.monotonic()
        waiting = self.observer is None and self.spec is not None
        if not final and now - self._last_check < (0.0 if waiting else 0.25):
            return
        names = collections.Counter(self.node.get_fully_qualified_node_names())
        mine = all(n.fqn in names for n in self.nodes)
        if not (final or mine or now - self.t0_node >= DISCOVERY_SETTLE_S):
            return
        self._last_check = now
        ours = collections.Counter([n.fqn for n in self.nodes] + [self.node.get_fully_qualified_name()])
        # another harness's own node only observes (a second `admt-ros run` refused by its
        # pre-check leaves one for a moment): it must not abort this run
        admt = graph_mod.admt_node_names() - {'admt_harness'}
        foreign = sorted(f for f, n in names.items() if f.rsplit('/', 1)[-1] in admt and n > ours.get(f, 0))
        if foreign:
            self.conflict = (f'ROS_DOMAIN_ID {self.domain} already has admt_ros nodes running: {", ".join(foreign)}; '
                             'stop them or choose another --domain-id')
            if final:
                self.conflict += ' (they were discovered during the run: its results are not trustworthy)'
            raise GraphConflict(self.conflict)
        self._watch_command_publishers()
        if self.observer is None and self.spec is not None and mine:
            self._subscribe()

    def _subscribe(self):
        """The harness's observer: every topic of the graph, or /diagnostics only."""
        self.observer = _Observer(self.node, self.spec, list(self.spec.topics) if self.collect == 'all'
                                  else ['/diagnostics'])

    def _watch_command_publishers(self):
        """Every publisher on <ns>/effort_command that is not the bound controller (a stray,
        or a node impersonating it by copying its frame_id): named in the result and warned
        about by `admt-ros run` (its commands are also left out of the signals). The plant
        itself stops on an impersonator's commands (exit IMPERSONATED_EXIT)."""
        spec = self.spec
        if spec is None or spec.controller is None:
            return
        with contextlib.suppress(Exception):
            for i in self.node.get_publishers_info_by_topic(f'{spec.ns}/effort_command'):
                fqn = graph_mod.endpoint_fqn(i)
                if fqn != spec.controller.fqn and graph_mod.node_named(fqn):
                    self.stray_publishers.add(fqn)

    def _precheck(self, since=None):
        """Before any node joins the graph: the domain, as DDS discovery shows it, must hold no
        admt_ros node (the /tmp domain locks only see runs that share this /tmp: a second graph
        run from another container or TMPDIR used to start, and abort the first). Waits
        PRECHECK_S for discovery from ``since`` (default: now; the subprocess run counts from the
        harness node's creation, discovery runs meanwhile); a graph found later still aborts
        with the same error."""
        end = (time.monotonic() if since is None else since) + PRECHECK_S
        admt = graph_mod.admt_node_names() - {'admt_harness'}
        while True:
            found = sorted(f for f in self.node.get_fully_qualified_node_names() if f.rsplit('/', 1)[-1] in admt)
            if found:
                self.conflict = (f'ROS_DOMAIN_ID {self.domain} already has admt_ros nodes running: '
                                 f'{", ".join(found)}; stop them or choose another --domain-id (nothing was started)')
                raise GraphConflict(self.conflict)
            if time.monotonic() >= end:
                return
            self.spin(0.05)

    def spin(self, sec=0.02):
        self.ex.spin_once(timeout_sec=sec)

    def spin_until(self, cond, timeout):
        end = time.monotonic() + timeout
        while not cond() and time.monotonic() < end:
            self.spin(0.02)
        return cond()

    def _result(self, returncodes=None, logs=None, plant_error=None, plant_exit=None):
        spec = self.spec
        obs = self.observer
        expected = obs.reported.expected() if obs is not None else {}
        if self.record_dir is not None and Path(self.record_dir).exists():
            from .bag.reader import BagReader
            r = BagReader(self.record_dir)
            raw = {t: [] for t in spec.topics}
            for m in r.messages():
                if m.topic in raw:
                    raw[m.topic].append(m.data)
            received = {t: r.topics[t].message_count if t in r.topics else 0 for t in spec.topics}
            if self.collect == 'all':
                raw = obs.raw
        else:
            raw = obs.raw if obs is not None else {}
            received = {t: len(v) for t, v in raw.items()}
        from .ros.msgs import PublishedCounts
        checked = spec.topics if self.record_dir is not None else list(received)
        lost = PublishedCounts.missing(expected, received, checked)
        messages = decode_raw(spec, {t: v for t, v in raw.items() if t in spec.topics})
        pfinal = (obs.final(spec.plant.fqn) if obs is not None else None) or {}
        cfinal = (obs.final(spec.controller.fqn) if obs is not None and spec.controller else None) or {}
        first = pfinal.get('first_step_wall')
        return HarnessResult(signals_from_messages(spec, messages), messages, spec,
                             returncodes=returncodes or {}, logs=logs or {},
                             wall_time_s=time.monotonic() - self.t0, plant_error=plant_error,
                             record_dir=None if self.record_dir is None else str(self.record_dir), raw=raw,
                             domain_id=self.domain, plant_stats=_typed(pfinal), controller_stats=_typed(cfinal),
                             expected=expected, received=received, lost=lost,
                             startup_s=float(first) - self.t0_epoch if first else None,
                             first_step_wall=float(first) if first else None, plant_exit=plant_exit,
                             viewer_stats=_typed((obs.final('/foxglove_server') if obs is not None else None) or {}),
                             foreign_commands_seen=foreign_commands(spec, messages),
                             stray_publishers=sorted(self.stray_publishers), record_with=self.record_with,
                             record_merge=dict(self.record_merge), plant_exit_stuck_s=self.plant_exit_stuck_s)

    def _wait_collected(self):
        """Without a recorder: wait (bounded) until the observer holds what was reported."""
        from .ros.msgs import PublishedCounts
        obs = self.observer
        if obs is None or self.collect != 'all':
            return
        self.spin_until(lambda: not PublishedCounts.missing(obs.reported.expected(), obs.counts(), self.spec.topics),
                        END_WAIT_S)


def _typed(vals: dict) -> dict:
    out = {}
    for k, v in vals.items():
        try:
            out[k] = int(v)
        except ValueError:
            try:
                out[k] = float(v)
            except ValueError:
                out[k] = v
    return out


class _InProcess(_Run):
    def run(self) -> HarnessResult:
        from .ros.controller_node import ControllerNode
        from .ros.plant_node import PlantNode
        spec = self._build()
        self.nodes = spec.nodes
        self._open()
        self._precheck()
        self.t0_node = time.monotonic()
        nodes = []
        try:
            recorder = ctrl = None
            for ns in spec.nodes:
                if ns.role == 'recorder':
                    from .ros.recorder import BagRecorder
                    recorder = BagRecorder(output=ns.parameters['output'], topics=ns.parameters['topics'],
                                           context=self.ctx)
                    nodes.append(recorder)
                elif ns.role == 'controller':
                    ctrl = ControllerNode(spec.scenario.controller.kind, namespace=ns.namespace, context=self.ctx,
                                          parameter_overrides=_params_list(ns.parameters))
                    nodes.append(ctrl)
                else:
                    plant = PlantNode(spec.scenario.plant.kind, namespace=ns.namespace, context=self.ctx,
                                      parameter_overrides=_params_list(ns.parameters))
                    nodes.append(plant)
            for n in nodes:
                self.ex.add_node(n)
            deadline = time.monotonic() + self.timeout
            while not plant.finished:
                self.spin(min(0.05, plant.poll()))     # the realtime plant keeps its schedule here
                self._check_domain()
                for n in nodes:
                    if getattr(n, 'refusal', None):
                        raise GraphConflict(f'{n.get_name()}: {n.refusal}')
                if time.monotonic() > deadline:
                    raise TimeoutError(f'scenario {spec.scenario.name} did not finish within {self.timeout:.0f} s '
                                       f'(plant at t={plant.t_ns * 1e-9:.4f} s)')
            self.spin_until(lambda: self.observer.final(spec.plant.fqn) is not None, END_WAIT_S)
            plant.close()                               # its own bag (record.dir), as run_node does
            if ctrl is not None:
                ctrl.drain(lambda: self.spin(0.02), until_t_ns=plant.last_state_t_ns, timeout=END_WAIT_S)
                ctrl.close()
                self.spin_until(lambda: self.observer.final(ctrl.get_fully_qualified_name()) is not None, END_WAIT_S)
            if recorder is not None:
                obs = self.observer
                recorder.drain(lambda: self.spin(0.02), expected=obs.reported.expected() if obs else None)
                recorder.close()
            self._wait_collected()
            self._check_domain(final=True)
            err = plant.error
            code = plant.exit_code
        finally:
            for n in nodes:
                with contextlib.suppress(Exception):
                    n.close()                   # idempotent: seals its bag part after an error too
            for n in nodes:
                with contextlib.suppress(Exception):
                    n.destroy_node()
            self._close()
            self._merge_parts()
        return self._result(plant_error=err, plant_exit=code)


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


def node_args(ns: graph_mod.NodeSpec, params_file: Path) -> list:
    """`--ros-args` of a node spec: its params file, namespace and remappings."""
    args = ['--ros-args', '--params-file', str(params_file)]
    if ns.namespace:
        args += ['-r', f'__ns:={ns.namespace}']
    for a, b in ns.remappings:
        args += ['-r', f'{a}:={b}']
    return args


class _Subprocess(_Run):
    def run(self) -> HarnessResult:
        # the nodes first (they need no plant model here), then this process's own work
        self.nodes = graph_mod.node_specs(self.scenario, record_dir=self.record_dir, observers=self.collect,
                                          record_with=self.record_with or 'nodes')
        for n in self.nodes:
            n.parameters.update(self.extra.get(n.role) or {})
        if self.extra.get('viewer') is not None:       # first: its address is printed before the run
            # its periodic statuses wait for the /diagnostics subscribers the plant waits for (the
            # harness, the recorder): one sent before the recorder matched was counted 'lost'
            waits = next(n for n in self.nodes if n.role == 'plant').parameters.get('wait_for_diagnostics', 0)
            self.nodes.insert(0, graph_mod.NodeSpec('viewer', 'foxglove_server', 'foxglove_server', '',
                                                    {'wait_for_diagnostics': waits, **self.extra['viewer']}))
        tmp = Path(tempfile.mkdtemp(prefix='admt_harness_'))
        env = dict(os.environ, ROS_DOMAIN_ID=str(self.domain), PYTHONUNBUFFERED='1', **dds_env())
        procs, logs, seen = {}, {}, {}
        plant = next(n for n in self.nodes if n.role == 'plant').executable
        failure = None
        # ADMT_ROS_NO_START_GATE=1: no start gate (for bench_graph's side-by-side start-up figures)
        gated = not os.environ.get('ADMT_ROS_NO_START_GATE')

        def start(ns):
            pf = write_params_file(tmp / f'{ns.executable}.yaml', ns.name, ns.parameters)
            log = open(tmp / f'{ns.executable}.log', 'w+')
            logs[ns.executable] = log
            seen[ns.executable] = 0
            procs[ns.executable] = subprocess.Popen(node_command(ns.executable) + node_args(ns, pf),
                                                    env=dict(env, **{graph_mod.START_GATE_ENV: '1'}) if gated else env,
                                                    stdout=log, stderr=subprocess.STDOUT,
                                                    stdin=subprocess.PIPE if gated else subprocess.DEVNULL)

        def release():
            """Open the start gates (ros/node_util.start_gate): the nodes join the graph now."""
            for p in procs.values() if gated else ():
                with contextlib.suppress(OSError):      # a node that died meanwhile: poll() names it
                    p.stdin.write(b'go\n')
                    p.stdin.close()

        def echo_logs():
            if self.echo is None:
                return
            for name, f in logs.items():
                f.flush()
                with open(f.name) as rd:
                    rd.seek(seen[name])
                    text = rd.read()
                    keep = text[:text.rfind('\n') + 1]
                    seen[name] += len(keep.encode())
                for line in keep.splitlines():
                    if '[WARN]' in line or '[ERROR]' in line or ': error: ' in line or 'serving ws://' in line:
                        self.echo(line)

        def poll():
            nonlocal failure
            echo_logs()
            for name, p in procs.items():
                if name != plant and p.poll() is not None and failure is None:
                    failure = (name, p.returncode)

        err = None
        timer = None
        done = False
        died = None
        try:
            # the nodes first, held at their start gates: they import and load their kernels (the
            # CPU-bound part of a start) while this process builds the graph and checks the domain
            # for a foreign graph; they join the graph once that check has passed
            if gated:
                mark('harness: spawn')
                for ns in self.nodes:
                    start(ns)
                mark('harness: spawned')
                self._open()
                mark('harness: opened')
                opened = time.monotonic()
                spec = self._build()
                mark('harness: built')
                self._precheck(since=opened)
                mark('harness: checked')
                release()
                mark('harness: released')
                # the domain was checked before any node joined: subscribe now (the plant and the
                # controller wait for this /diagnostics subscription), not once discovery has shown
                # every node of the graph (0.3-0.5 s later; the ungated order still does that)
                self._subscribe()
            else:                       # the order before the gate (bench_graph's comparison)
                self._open()
                self._precheck()
                for ns in self.nodes:
                    start(ns)
                spec = self._build()
            self.t0_node = time.monotonic()
            timer = self.node.create_timer(0.1, poll)
            deadline = time.monotonic() + self.timeout
            finished_at = None
            while procs[plant].poll() is None:
                self.spin(0.1 if self.observer is not None else 0.01)
                self._check_domain()
                if failure is not None:
                    name, rc = failure
                    tail = _tail(logs[name])
                    if rc == 2 and 'already runs' in tail:
                        raise GraphConflict(tail.splitlines()[-1])
                    if rc == 2 and ': error: ' in tail:   # a refused parameter: its one line
                        raise RuntimeError(f'{name} exited early with {rc}: {_last_line(tail)}')
                    role = ('controller' if spec.controller is not None and name == spec.controller.executable
                            else 'recorder' if name == 'bag_recorder' else 'node')
                    last = _last_line(tail)
                    if rc < 0 and not ('[ERROR]' in last or 'rror' in last):
                        last = ''             # killed: its last INFO line is not the reason
                    # with record_with='nodes' the recorder's part is merged with recovery below
                    raise NodeDied(role, name, rc, last, time.monotonic() - self.t0,
                                   self.record_dir if self.record_with == 'recorder' else None)
                if finished_at is None and self.observer is not None and \
                        self.observer.final(spec.plant.fqn) is not None:
                    finished_at = time.monotonic()
                if finished_at is not None and time.monotonic() - finished_at > PLANT_EXIT_GRACE_S:
                    # its final status came, its process did not end: stop it and say so, instead
                    # of waiting out the whole timeout (issue 21: once, 'finished' at 0.77 s and a
                    # timeout at 65 s); the results are complete
                    self.plant_exit_stuck_s = time.monotonic() - finished_at
                    procs[plant].terminate()
                    try:
                        procs[plant].wait(timeout=5.0)
                    except subprocess.TimeoutExpired:
                        procs[plant].kill()
                        procs[plant].wait()
                    break
                if time.monotonic() > deadline:
                    raise TimeoutError(f'scenario {spec.scenario.name} did not finish within {self.timeout:.0f} s: '
                                       f'{_tail(logs[plant])}')
            prc = procs[plant].returncode
            if self.plant_exit_stuck_s is not None:
                prc = 0 if prc in (-signal.SIGTERM, -signal.SIGKILL) else prc
            if prc == 2 and 'already runs' in _tail(logs[plant]):
                raise GraphConflict(_tail(logs[plant]).splitlines()[-1])
            if prc < 0:                       # killed (kill -9): not a model error
                raise NodeDied('plant', spec.plant.fqn, prc, '', time.monotonic() - self.t0)
            self.spin_until(lambda: self.observer is not None and self.observer.final(spec.plant.fqn) is not None,
                            END_WAIT_S)
            # the controller next: its final status carries what it published
            ctrl = spec.controller
            if ctrl is not None and procs[ctrl.executable].poll() is None:
                procs[ctrl.executable].send_signal(signal.SIGINT)
                self.spin_until(lambda: procs[ctrl.executable].poll() is not None, 10.0)
                self.spin_until(lambda: self.observer is None or self.observer.final(ctrl.fqn) is not None, 1.0)
            if 'foxglove_server' in procs and procs['foxglove_server'].poll() is None:
                procs['foxglove_server'].send_signal(signal.SIGINT)
                self.spin_until(lambda: procs['foxglove_server'].poll() is not None, 10.0)
                self.spin_until(lambda: self.observer is None or self.observer.final('/foxglove_server'), 1.0)
            # the recorder last: it waits itself for what the plant and controller reported
            if 'bag_recorder' in procs and procs['bag_recorder'].poll() is None:
                procs['bag_recorder'].send_signal(signal.SIGINT)
                self.spin_until(lambda: procs['bag_recorder'].poll() is not None, 30.0)
            self._wait_collected()
            self._check_domain(final=True)
            if prc == IMPERSONATED_EXIT:       # its one ERROR line, however long, not an 800-character tail
                logs[plant].flush()
                logs[plant].seek(0)
                err = _last_line(logs[plant].read())
                err = err[err.find('impersonated controller:'):] if 'impersonated controller:' in err else err
            elif prc != 0:
                err = _tail(logs[plant])
            done = True
        except NodeDied as exc:
            died = exc
            raise
        finally:
            if timer is not None:
                timer.cancel()
            for name, p in procs.items():
                if p.stdin is not None and not p.stdin.closed:      # never released: EOF, it exits 0
                    with contextlib.suppress(OSError):
                        p.stdin.close()
                if p.poll() is None:
                    p.send_signal(signal.SIGINT)
            for name, p in procs.items():
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
            echo_logs()
            if self.node is not None:
                self._close()
            note = self._merge_parts()          # every node has ended: their parts are final
            if died is not None and note:
                died.args = (died.args[0] + note,)
            if not done:                  # an error or a timeout: its /tmp directory goes too
                for f in logs.values():
                    f.close()
                shutil.rmtree(tmp, ignore_errors=True)
        texts = {}
        for name, f in logs.items():
            f.seek(0)
            texts[name] = f.read()
            f.close()
        shutil.rmtree(tmp, ignore_errors=True)
        return self._result(returncodes={k: p.returncode for k, p in procs.items()}, logs=texts, plant_error=err,
                            plant_exit=procs[plant].returncode)


def _tail(f, n=800) -> str:
    f.flush()
    f.seek(0)
    return f.read()[-n:].strip()
