"""Shared node plumbing: parameters from Param specs, one-line errors, the spin loop."""
from __future__ import annotations

import gc
import itertools
import json
import os
import signal
import socket
import sys
import time
import weakref
from functools import cache

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.parameter import Parameter

from ..core import scenario as scn
from ..core.graph import START_GATE_ENV, endpoint_fqn
from ..core.params import Param, ParameterError, unknown_parameter
from ..core.timeline import mark

_ARRAY_TYPES = {'float_array': Parameter.Type.DOUBLE_ARRAY, 'int_array': Parameter.Type.INTEGER_ARRAY,
                'str_array': Parameter.Type.STRING_ARRAY}


def descriptor(p: Param, dynamic: bool = True, read_only: bool | None = None) -> ParameterDescriptor:
    units = f' [{p.units}]' if p.units else ''
    # dynamic typing: a wrongly typed value reaches our validator, which names the
    # parameter and the allowed values in one line (rclpy's own type error does not)
    return ParameterDescriptor(name=p.name, description=f'{p.description}{units}',
                               additional_constraints=p.allowed(),
                               read_only=p.read_only if read_only is None else read_only,
                               dynamic_typing=dynamic)


_SCALAR_TYPES = {'float': Parameter.Type.DOUBLE, 'float_array': Parameter.Type.DOUBLE_ARRAY}


def as_declared_type(p: Param | None, prm: Parameter) -> Parameter:
    """``prm`` with the type of its spec: an integer given to a float parameter (``-p k1:=3``,
    ``ros2 param set ... k1 3``, a params file's ``k1: 3``) becomes a double, so the parameter keeps
    its type (a later ``ros2 param set k1 2.5`` is not refused, a dump restarts the same node)."""
    if p is None:
        return prm
    v = prm.value
    if p.type == 'float' and prm.type_ == Parameter.Type.INTEGER:
        return Parameter(prm.name, Parameter.Type.DOUBLE, float(v))
    if p.type == 'float_array' and prm.type_ == Parameter.Type.INTEGER_ARRAY:
        return Parameter(prm.name, Parameter.Type.DOUBLE_ARRAY, [float(x) for x in v])
    return prm


def _specs_of(node) -> dict:
    """Full parameter name -> Param of every declare() on this node; the first call installs the
    pre-set callback that keeps float parameters doubles (``as_declared_type``)."""
    specs = getattr(node, '_admt_param_specs', None)
    if specs is None:
        specs = node._admt_param_specs = {}
        node.add_pre_set_parameters_callback(lambda params: [as_declared_type(specs.get(q.name), q) for q in params])
    return specs


def declare(node, specs, prefix: str = '', read_only: bool | None = None) -> dict:
    """Declare every Param (with descriptor) and return the raw values by Param name.

    ``read_only``: True for start-up-only parameters (``ros2 param set`` is refused by rclpy),
    False for the ones a set-parameters callback validates and applies, None: ``Param.read_only``.
    Every declared parameter has a value (an empty array parameter holds ``[]``): one without
    would make every ``get_parameters`` request naming it (``ros2 param dump``) come back empty.
    """
    raw = {}
    known = _specs_of(node)
    overrides = node._parameter_overrides          # noqa: SLF001 (rclpy keeps them here)
    for p in specs:
        name = prefix + p.name
        known[name] = p
        if name in overrides:
            overrides[name] = as_declared_type(p, overrides[name])
        default = p.default
        dynamic = True
        empty = isinstance(default, (list, tuple)) and len(default) == 0
        if empty:
            # an empty list has no type: declare the array type (rclpy refuses a type
            # together with dynamic typing)
            default = _ARRAY_TYPES.get(p.type, Parameter.Type.STRING_ARRAY)
            dynamic = False
        elif isinstance(default, tuple):
            default = list(default)
        node.declare_parameter(name, default, descriptor(p, dynamic, read_only))
        got = node._parameters[name]               # noqa: SLF001
        if empty and got.type_ == Parameter.Type.NOT_SET:
            # typed but unset (rcl also reads a dump's `joints: []` as unset): hold the empty list
            node._parameters[name] = Parameter(name, default, [])   # noqa: SLF001
        v = got.value
        raw[p.name] = p.default if v is None else (v.tolist() if hasattr(v, 'tolist') else v)
    return raw


def overrides_with_prefix(node, prefix: str) -> dict:
    """Parameter overrides given to the node (params file / -p) under a prefix."""
    out = {}
    for name, param in node._parameter_overrides.items():  # noqa: SLF001 (rclpy keeps them here)
        if name.startswith(prefix):
            v = param.value
            out[name[len(prefix):]] = v.tolist() if hasattr(v, 'tolist') else v
    return out


def check_params_files(args) -> None:
    """Refuse a --params-file that rcl would refuse, with one line naming the file and the reason.

    rcl's own message ("Couldn't parse params file ... at /project/src/parse.c:806") arrives as a
    traceback from rclpy.init; ours names the file, the section and what is wrong.
    """
    from ..core.params import load_params_yaml
    ros = False
    for i, a in enumerate(args):
        if a == '--ros-args':
            ros = True
        elif a == '--' and ros:
            ros = False
        elif ros and a == '--params-file':
            if i + 1 >= len(args):
                raise ParameterError('params_file', '--params-file needs a file name')
            load_params_yaml(args[i + 1])


def _rcl_reason(exc) -> str:
    text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    text = text.replace('failed to initialize rcl: ', '')
    return text.split(', at /')[0]


#: parameters rclpy declares on every node by itself
RCLPY_PARAMETERS = ('use_sim_time', 'start_type_description_service')


def refuse_undeclared(node, where: str) -> None:
    """Overrides (params file, -p) that no declaration took: ParameterError naming the closest
    valid name. Call once every parameter is declared."""
    declared = set(node._parameters)          # noqa: SLF001 (rclpy keeps them here)
    extra = sorted(n for n in node._parameter_overrides if n not in declared and  # noqa: SLF001
                   not n.startswith('qos_overrides.'))
    if extra:
        raise unknown_parameter(extra[0], [n for n in declared if n not in RCLPY_PARAMETERS], where)


def params_result(error: str | None = None):
    from rcl_interfaces.msg import SetParametersResult
    return SetParametersResult(successful=error is None, reason=error or '')


#: hidden (not recorded by default, as rosbag2's record -a) latched topic on which every admt_ros
#: plant and controller announces its name and start time
STARTS_TOPIC = '/_admt_ros/node_starts'


@cache
def _process_start_ns() -> int:
    """When this process started (epoch ns; Linux: /proc, 10 ms resolution; else now). Node
    age is the process's age: a node that spends its first seconds compiling kernels is still
    the older one."""
    try:
        with open('/proc/self/stat') as f:
            ticks = int(f.read().rsplit(')', 1)[1].split()[19])        # field 22, starttime
        with open('/proc/stat') as f:
            btime = next(int(ln.split()[1]) for ln in f if ln.startswith('btime'))
        return int((btime + ticks / os.sysconf('SC_CLK_TCK')) * 1e9)
    except (OSError, ValueError, IndexError, StopIteration):
        return time.time_ns()


_SERIAL = itertools.count(1)       # nodes of one process: in creation order


def _graph_refusal(fqn: str) -> str:
    return (f'a node named {fqn} already runs on ROS_DOMAIN_ID {os.environ.get("ROS_DOMAIN_ID", "0")}; '
            'stop it, or rename this one (-r __node:=NAME) or move it (-r __ns:=/NAMESPACE)')


class NameGuard:
    """Duplicate-name refusal. Two checks:

    * every admt_ros plant and controller publishes ``{fqn, process start time, host, pid,
      serial}`` once on the
      transient-local topic ``STARTS_TOPIC`` and subscribes to it; a node that receives the
      announcement of an *earlier* node with its own name refuses to run, whenever that arrives
      (no window: discovery may take longer than any fixed wait on a loaded machine). The
      earlier node gets the newcomer's announcement too and only logs a WARN;
    * for nodes that do not announce (not ours), during its first ``window`` seconds (from the
      first ``check``, i.e. once spinning) a node watches the graph for another node with its
      fully qualified name and refuses if it sees one that has neither announced nor shows a
      publisher of ``STARTS_TOPIC`` within ``GRACE`` s. A duplicate that publishes the topic is
      one of ours: its announcement is on its way, however slow discovery is, and the start
      times decide (on a loaded machine the announcement took longer than GRACE, the *older*
      node refused on the graph check and exited, and the newcomer, left alone, ran).

    ``on_refuse(text)`` is called once, from the executor, with the one-line refusal.
    Create it first thing in the node's constructor; ``configure(window)`` once the parameter
    is known (``window <= 0`` turns both checks off; the announcement still goes out).
    """

    GRACE = 3.0

    def __init__(self, node, on_refuse):
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        from std_msgs.msg import String
        self.node = node
        self.window = None           # off until configure()
        self.end = None
        self.done = True             # the graph check starts with configure()
        self.refused = False
        self._on_refuse = on_refuse
        self.fqn = node.get_fully_qualified_name()
        self.me = (_process_start_ns(), socket.gethostname(), os.getpid(), next(_SERIAL))
        self._seen = set()
        self.announced = set()       # every fqn an admt_ros node announced (ours, not a hand publisher)
        self._dup_since = None
        latched = dict(reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                       history=HistoryPolicy.KEEP_LAST)
        self._pub = node.create_publisher(String, STARTS_TOPIC, QoSProfile(depth=1, **latched))
        self._sub = node.create_subscription(String, STARTS_TOPIC, self._on_start, QoSProfile(depth=100, **latched))
        self._pub.publish(String(data=json.dumps({'fqn': self.fqn, 'start_ns': self.me[0], 'host': self.me[1],
                                                  'pid': self.me[2], 'serial': self.me[3]})))

    def configure(self, window: float) -> None:
        """The node's ``name_check_window`` once declared (the guard exists from the node's
        first line on, so its announcement goes out before any slow construction: the node is
        on the graph from then, and an announcement that came only after seconds of kernel
        compilation let an older node take the newcomer for a foreign one and refuse)."""
        self.window = window
        self.done = window <= 0

    def _refuse(self, text):
        if self.window and not self.refused:          # None (not configured) or 0: off
            self.refused = self.done = True
            self._on_refuse(text)

    def _on_start(self, msg):
        try:
            d = json.loads(msg.data)
            other = (int(d['start_ns']), str(d['host']), int(d['pid']), int(d.get('serial', 0)))
            fqn = d['fqn']
        except (ValueError, KeyError, TypeError):
            return self.node.get_logger().warn(f'ignored a malformed announcement on {STARTS_TOPIC}: '
                                               f'{msg.data[:80]!r}')
        self.announced.add(fqn)
        if fqn != self.fqn or other == self.me or other in self._seen or self.refused:
            return
        self._seen.add(other)
        ago = abs(self.me[0] - other[0]) / 1e9
        if other < self.me:
            self._refuse(_graph_refusal(self.fqn) + f' (pid {other[2]} on {other[1]}, started {ago:.1f} s earlier)')
        else:
            self.node.get_logger().warn(f'a second node named {self.fqn} started {ago:.1f} s after this one '
                                        f'(pid {other[2]} on {other[1]}); it refuses to run, this one goes on')

    def _duplicate_announces(self) -> bool:
        """Another node with our name publishes STARTS_TOPIC (an admt_ros node: wait for its
        announcement instead of refusing)."""
        try:
            infos = self.node.get_publishers_info_by_topic(self._pub.topic_name)
        except Exception:            # noqa: BLE001 - the graph changed meanwhile
            return False
        mine = [i for i in infos if endpoint_fqn(i) == self.fqn]
        return len(mine) > 1

    def check(self) -> None:
        """The graph check for nodes that do not announce; call on a timer until ``done``.

        A duplicate seen on the graph without an announcement for our name is given
        ``GRACE`` s for one to arrive (the graph and the announcement come over separate
        discovery paths) before it counts as a node that is not ours; with an announcement
        the start times decide (``_on_start``), so the older node never refuses."""
        if self.done:
            return
        now = time.monotonic()
        if self.end is None:
            self.end = now + self.window
        if self.node.get_fully_qualified_node_names().count(self.fqn) > 1 and not self._seen:
            if self._dup_since is None:
                self._dup_since = now
            if now - self._dup_since >= self.GRACE and not self._duplicate_announces():
                self._refuse(_graph_refusal(self.fqn))
            return
        self._dup_since = None
        if now >= self.end:
            self.done = True


def cold_jit_modules(prefix: str = 'admt_ros') -> list:
    """Loaded modules (under ``prefix``) holding numba functions with ``cache=True`` of which not one
    is cached yet: no index file of the module in its cache folder (``__pycache__`` beside it),
    as after a copying install. Their first calls compile (20-60 s for a plant)."""
    numba = sys.modules.get('numba')
    if numba is None:
        return []
    from numba.core.registry import CPUDispatcher
    cold = []
    for name, mod in sorted(sys.modules.items()):
        if mod is None or not (name == prefix or name.startswith(prefix + '.')):
            continue
        caches = [obj._cache for obj in list(vars(mod).values()) if isinstance(obj, CPUDispatcher)]
        index = [getattr(getattr(c, '_cache_file', None), '_index_path', None) for c in caches]
        index = [p for p in index if p]
        if index and not any(os.path.exists(p) for p in index):
            cold.append((name, os.path.dirname(index[0])))
    return cold


class JitNotice:
    """``with JitNotice(logger):`` around a node's warm-up: when its kernels are not cached yet,
    one line before (what is compiled, where it is cached, that it happens once) and one after
    (how long it took), so a first start after an install is not a silent minute."""

    def __init__(self, logger, prefix: str = 'admt_ros'):
        self.logger = logger
        self.cold = cold_jit_modules(prefix)

    def __enter__(self):
        return self.begin()

    def __exit__(self, *exc):
        if exc[0] is None:
            self.end()
        return False

    def begin(self):
        """Before the first call of any kernel (the model's constructor may call them)."""
        self.t0 = time.monotonic()
        if self.cold:
            names = ', '.join(n.rsplit('.', 1)[-1] for n, _ in self.cold)
            self.logger.info(f'compiling the numba kernels of {names} once (none cached yet in '
                             f'{self.cold[0][1]}: a first start after an install; 20-60 s, later starts load them; '
                             '`admt-ros warmup` compiles every scenario\'s kernels ahead)')
        return self

    def end(self):
        if self.cold:
            self.logger.info(f'numba kernels compiled and cached in {time.monotonic() - self.t0:.1f} s')
            self.cold = []


def fail(node_name: str, exc: Exception) -> int:
    print(f'{node_name}: error: {exc}', file=sys.stderr, flush=True)
    return 2


class Throttle:
    """Log at most once per ``period`` seconds of wall time."""

    def __init__(self, period=2.0):
        self.period = period
        self.last = -1e18
        self.suppressed = 0          # calls refused since the last accepted one

    def __call__(self) -> bool:
        now = time.monotonic()
        if now - self.last >= self.period:
            self.last = now
            return True
        self.suppressed += 1
        return False


#: wall time a node waits at exit for its subscribers to acknowledge its last messages
EXIT_ACK_TIMEOUT = 2.0


def flush_publishers(node, timeout: float = EXIT_ACK_TIMEOUT, warn: bool = True) -> list:
    """Wait (bounded) until every subscriber acknowledged what the node's reliable publishers
    sent, so the last messages (the final /diagnostics status, the last state) are not lost
    with the process when their first transmission was dropped. Returns the topics not
    acknowledged in time; logs a WARN naming them if ``warn`` (a node that stops on an error,
    often a dead peer that will never acknowledge, keeps its error as the last line)."""
    from rclpy.duration import Duration
    from rclpy.qos import ReliabilityPolicy
    end = time.monotonic() + timeout
    late = []
    for pub in list(node.publishers):
        try:
            if pub.qos_profile.reliability != ReliabilityPolicy.RELIABLE or pub.get_subscription_count() == 0:
                continue
            left = max(0.0, end - time.monotonic())
            if not pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
                late.append(pub.topic_name)
        except Exception:   # noqa: BLE001 - a publisher destroyed meanwhile has nothing to flush
            continue
    if late and warn:
        node.get_logger().warning(f'at exit, not every subscriber acknowledged the last messages on '
                                  f'{", ".join(late)} within {timeout:g} s; they may not have arrived')
    return late


#: the --ros-args a user meets most (rcl's full list: the ROS 2 docs, "Node arguments")
ROS_ARGS_USAGE = """\
  --ros-args -p NAME:=VALUE        set a parameter (YAML value: 3.0, true, [1.0, 2.0], 'text')
  --ros-args --params-file FILE    parameters from a ROS 2 params file (`ros2 param dump` writes one)
  --ros-args -r __node:=NAME       rename the node; -r __ns:=/NAMESPACE moves it; -r FROM:=TO remaps a topic
  --ros-args --log-level LEVEL     debug, info, warn, error or fatal"""


def wants_help(args) -> bool:
    """``-h``/``--help`` anywhere on the command line (before, or inside, --ros-args): rcl has no
    help of its own and refuses ``--ros-args --help`` as an unknown argument."""
    return any(a in ('-h', '--help') for a in args[1:])


def help_text(name: str, sections=()) -> str:
    """Usage of a node: how to run it, the ROS arguments, and its parameters from the Param specs
    (``sections``: [(title, [Param], name prefix)])."""
    lines = [f'usage: ros2 run admt_ros {name} [--ros-args ...]   (or: {name} [--ros-args ...])', '',
             'ROS arguments:', ROS_ARGS_USAGE]
    for title, specs, prefix in sections:
        lines += ['', f'{title}:']
        for p in specs:
            units = f' [{p.units}]' if p.units else ''
            lines.append(f'  {prefix}{p.name} (default {p.default!r}; {p.allowed()}){units}: {p.description}')
    return '\n'.join(lines)


def start_gate(prewarm=None, on_open=None) -> bool:
    """With ``$ADMT_ROS_START_GATE`` set (the harness spawning this node): run ``prewarm``
    (imports and kernel loads: the CPU-bound part of a start), then block until the harness
    writes ``go`` on stdin. The harness spawns its nodes first and checks the domain for a
    foreign graph meanwhile (``harness.PRECHECK_S`` of discovery), so that check no longer
    delays the start by its length; a node that is never released (the domain was busy, the
    harness died: stdin closes) has not joined the graph and exits 0 without a word. With
    kernels not compiled yet there is no prewarm: the node's warm-up compiles and says so.
    ``on_open()`` runs first (run_node: the process joins DDS, see :func:`_join_dds_early`).
    Returns False when the node must not start. Without the variable: True at once."""
    if not os.environ.get(START_GATE_ENV):
        return True
    os.environ.pop(START_GATE_ENV)      # not for this node's own children
    try:
        if on_open is not None:
            on_open()
        mark('node: prewarm')
        if prewarm is not None:
            try:
                prewarm()
            except Exception:           # noqa: BLE001 - only a warm-up: the node reports real faults
                pass
        mark('node: at gate')
        line = sys.stdin.buffer.readline()
        mark('node: released')
    except KeyboardInterrupt:
        return False
    return line.strip() == b'go'


def _join_dds_early():
    """A gated node's DDS participant, made before its prewarm by a hidden node (no topics, no
    services, no /rosout; rmw_fastrtps makes a context's participant with its first node).
    Discovery between two new participants on this VM takes 5-15 ms two times in three and
    0.25-0.6 s otherwise; between known participants a new endpoint matches in 5-6 ms (14 of 14;
    docs/graph.md "Start-up"). Made now, the participants discover each other (and the harness)
    while the kernels load, and the node made at the release only announces its endpoints.
    The hidden node is no admt_ros node to the harness's domain check (it looks for our node
    names) and is destroyed once the node is made. Returns it."""
    from rclpy.parameter import Parameter as _P
    return rclpy.create_node(f'_admt_ros_gate_{os.getpid()}', enable_rosout=False, start_parameter_services=False,
                             parameter_overrides=[_P('start_type_description_service', value=False)])


def run_node(make_node, name: str, argv=None, after=None, help_sections=None, prewarm=None) -> int:
    """Console-script main: init, build (ParameterError -> one line, exit 2), spin to the end.

    ``after(node, rc) -> rc`` runs once the node is closed and before it is destroyed (final
    summaries, an exit status from what the node counted). A node that refuses to run after
    construction (duplicate name, ...) sets ``refusal`` (one line, printed) and ``exit_code``.
    A node with ``drain(spin)`` gets it called on SIGINT/SIGTERM before ``close`` (the recorder
    waits there for the messages its publishers reported).
    """
    from rclpy.executors import ExternalShutdownException
    from rclpy.experimental import EventsExecutor

    from rclpy.signals import SignalHandlerOptions

    args = sys.argv if argv is None else [sys.argv[0]] + list(argv)
    if wants_help(args):
        try:
            print(help_text(name, help_sections() if callable(help_sections) else (help_sections or ())), flush=True)
        except BrokenPipeError:         # `... --help | head`
            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    try:
        check_params_files(args)
    except ParameterError as exc:
        return fail(name, exc)
    # a thread of ours that holds the GIL (the bag tap encoding a MarkerArray, the recorder's
    # writer) keeps the executor's thread waiting up to the switch interval: 5 ms by default,
    # five periods of a 1 kHz plant
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    os.environ.update(scn.dds_profile_env())      # our Fast DDS profile unless the user chose one
    lobby = {}

    def init(early: bool):
        # our own SIGINT/SIGTERM handling: finish the loop, close the node, exit 0 (no traceback)
        try:
            rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        except Exception as exc:   # noqa: BLE001 - rcl's RCLError (bad --ros-args): one line, exit 2
            raise ParameterError('ros-args', _rcl_reason(exc)) from None
        if early:
            lobby['node'] = _join_dds_early()
    try:
        released = start_gate(prewarm, on_open=lambda: init(True))
        if released and not rclpy.ok():
            init(False)
    except ParameterError as exc:
        return fail(name, exc)
    if not released:
        if rclpy.ok():
            rclpy.shutdown()
        return 0
    stop = {'flag': False}

    def _term(signum, frame):
        stop['flag'] = True
    signal.signal(signal.SIGTERM, _term)
    signal.signal(signal.SIGINT, _term)
    try:
        mark('node: init')
        try:
            node = make_node()
        except ParameterError as exc:
            return fail(name, exc)
        finally:
            if lobby:
                lobby.pop('node').destroy_node()
        mark('node: made')
        sched = start_scheduling(node)
        ex = EventsExecutor()
        ex.add_node(node)
        # what start-up built (modules, compiled kernels, the node) leaves the collector's reach: a
        # full collection of it stalls the loop (32 ms measured in the 3PRR plant, 32 periods)
        gc.collect()
        gc.freeze()
        poll = getattr(node, 'poll', None)     # a node keeping a wall schedule (the realtime plant)
        try:
            while rclpy.ok() and not stop['flag'] and not getattr(node, 'finished', False):
                ex.spin_once(timeout_sec=poll() if poll is not None else 0.1)
                if sched.fifo:
                    why = sched.check()
                    if why is not None:
                        _scheduling_warning(node, f'SCHED_FIFO {sched.priority} given back (normal scheduling '
                                                  f'from now on): {why}')
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        refusal = getattr(node, 'refusal', None)
        if refusal:
            print(f'{name}: error: {refusal}', file=sys.stderr, flush=True)
        drain = getattr(node, 'drain', None)
        if drain is not None and not refusal:
            drain(lambda: ex.spin_once(timeout_sec=0.02))
        close = getattr(node, 'close', None)
        if close is not None:
            close()
        rc = getattr(node, 'exit_code', 0)
        if not refusal:
            flush_publishers(node, EXIT_ACK_TIMEOUT if rc == 0 else 0.5, warn=rc == 0)
        if after is not None:
            rc = after(node, rc)
        ex.shutdown()
        node.destroy_node()
        return rc
    finally:
        if rclpy.ok():
            rclpy.shutdown()


def start_scheduling(node):
    """SCHED_FIFO ``node.thread_priority`` for every thread of this process when the node asks
    (ros/scheduling.py); the outcome is logged, a refusal also on /diagnostics, and
    ``node.scheduling.state`` is in the node's statistics."""
    from .scheduling import Scheduling
    sched = Scheduling()
    node.scheduling = sched
    prio = int(getattr(node, 'thread_priority', 0) or 0)
    if prio > 0:
        why = sched.request(prio)
        if why is None:
            node.get_logger().info(f'scheduling: SCHED_FIFO {prio} for every thread of this process')
        else:
            _scheduling_warning(node, f'SCHED_FIFO {prio} refused ({why}): normal scheduling; late steps are '
                                      'likelier on a busy machine')
    return sched


def _scheduling_warning(node, text):
    from diagnostic_msgs.msg import DiagnosticStatus
    node.get_logger().warning(text)
    diag = getattr(node, '_diagnostics', None)
    if diag is not None:
        try:
            diag(DiagnosticStatus.WARN, text)
        except Exception:  # noqa: BLE001 - a report must not stop the node
            pass


def kind_main(kind: str, suffix: str, lookup, factory, argv=None, help_sections=None, prewarm=None) -> int:
    """main() of a generic node: unknown kind -> one line, exit 2; else run factory(kind)."""
    name = f'{kind}_{suffix}'
    try:
        lookup(kind)
    except ParameterError as exc:
        return fail(name, exc)
    return run_node(lambda: factory(kind), name, argv, help_sections=help_sections, prewarm=prewarm)


def open_tap(node, directory: str, publishers):
    """The node's own recording (``record.dir``, admt_ros.bag.tap): a bag part holding every
    message the node produces on ``publishers``' topics, with the topic metadata the recorder
    would store (QoS and type hash from the graph's publisher info, the .msg text). A directory
    that cannot be used: a one-line ParameterError naming ``record.dir``."""
    from ..bag.tap import BagTap
    from ..bag.writer import BagError, qos_profiles
    from ..core.outpaths import check_output
    from ..core.params import ParameterError
    check_output('record.dir', directory, 'dir')
    topics = []
    for p in publishers:
        topic = p.topic_name
        try:
            infos = node.get_publishers_info_by_topic(topic)
        except Exception:                   # noqa: BLE001 - fall back to the defaults
            infos = []
        h = next((str(i.topic_type_hash) for i in infos
                  if str(getattr(i, 'topic_type_hash', '')).startswith('RIHS01_')), None)
        mt = p.msg_type
        type_name = f'{mt.__module__.split(".")[0]}/msg/{mt.__name__}'
        topics.append((topic, type_name, qos_profiles(infos, 1000), h))
    log = node.get_logger()

    def failed(text):
        log.error(f'{text}; this node stops writing its bag (it keeps running; the summary counts what is '
                  'NOT RECORDED)')
    try:
        return BagTap(directory, topics, on_error=failed)
    except (BagError, OSError) as exc:
        raise ParameterError('record.dir', str(exc)) from None


#: the nodes' GIL switch interval [s] (run_node; Python's default is 0.005)
SWITCH_INTERVAL_S = 0.0005

_TOPICS = weakref.WeakKeyDictionary()      # publisher -> its topic name (emit)


def emit(node, pub, data, log_ns, stamp_ns):
    """One per-step message of a node that may record its own topics (``record.dir``): published
    when someone subscribes (``node._live``; counted in ``node.published``), and written to the
    node's bag part when it has one (``node._tap``; ``log_ns`` the publication wall time,
    ``stamp_ns`` its header stamp)."""
    topic = _TOPICS.get(pub)
    if topic is None:                   # rclpy's topic_name is a call into rcl (1.3 us), per message
        topic = _TOPICS[pub] = pub.topic_name
    if pub in node._live:
        pub.publish(data)
        node.published[topic] += 1
    if node._tap is not None:
        node._tap.put(topic, data, log_ns, stamp_ns)


def close_tap(node):
    """Drain and seal a node's own bag (``record.dir``: ``node._tap``) once; log what it wrote
    per topic (an ERROR line with the NOT RECORDED counts after a failed write). The summary,
    also kept in ``node._tap_summary``; None without a tap."""
    if node._tap is None or node._tap_summary is not None:
        return node._tap_summary
    from ..bag.tap import format_summary
    s = node._tap_summary = node._tap.close()
    (node.get_logger().error if s['error'] else node.get_logger().info)(f'record.dir: {format_summary(s)}')
    return s


def cdr_encoder(type_name: str):
    """Message object -> the exact CDR bytes a raw subscription receives (zero padding;
    rclpy's serialize_message leaves uninitialised bytes at the end on these wheels)."""
    from ..bag.cdr import codec_for
    return codec_for(type_name).encode


def prewarm_plant(kind: str):
    """Before the start gate opens: a default ``kind`` model and one step, output, marker and
    diagnostics call: the model's modules are imported and its compiled kernels loaded (the
    numba registries load on the first kernel call, 0.3-1.5 s, whatever the parameters), so
    the node's own warm-up with its parameters costs little once it is released."""
    import numpy as np
    from ..core import registry
    cls = registry.plant_class(kind)
    if cold_jit_modules():
        return          # not compiled yet: the node's own warm-up compiles them and says so (JitNotice)
    m = cls()
    x0 = np.array(m.initial_state(), float)
    m.step(0.0, x0.copy(), np.zeros(len(m.input_names)), m.default_dt)
    m.outputs(0.0, x0)
    m.markers(0.0, x0)
    m.diagnostics(0.0, x0)
