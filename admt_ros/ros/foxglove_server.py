"""``foxglove_server`` node: a live Foxglove WebSocket view of any ROS graph (foxglove-sdk).

    ros2 run admt_ros foxglove_server --ros-args -p port:=8765     # or: foxglove_server
    admt-ros run SCENARIO --foxglove / admt-ros replay BAG --foxglove

* Channels: one per topic of the graph (discovery as the recorder's: every topic but hidden
  ones, or ``topics``), advertised as the topic appears and removed as it vanishes, with the
  rosbag2 ``ros2msg`` schema text (``bag.msgdefs``) and encoding ``cdr``. The payload is the
  CDR the wire carried (raw subscriptions): nothing is decoded and encoded again.
* Cost: a topic is subscribed only while a Foxglove client subscribes its channel (or, for a
  plant's joint_states, its frame transforms): no client, no subscriber; with clients, one
  subscriber per forwarded topic, however many clients. ``rate`` decimates each topic for
  display (the rest is counted as ``decimated``, not lost).
* Never slows the graph: the callbacks only append to one bounded queue (``max_queue``;
  what does not fit is dropped and counted per topic) that a sender thread hands to the SDK,
  which buffers ``backlog`` messages per client and drops a slow client's oldest data (the
  SDK does not count those; a client whose control queue fills is disconnected). The counts
  go to /diagnostics every ``diagnostics_period`` (WARN while frames are dropped), to the
  final 'finished' status and to the summary printed at exit (exit status 0).
* Frames: for every plant (a publisher of ``<ns>/joint_states`` named ``<kind>_plant``, or a
  namespace ``/<kind>`` when a bag player replays it) ``<ns>/frame_transforms``
  (foxglove.FrameTransforms, stamped with the joint state's sim time) from the model's
  ``body_frames`` (pure core) with the plant node's own parameters when it answers
  get_parameters (defaults otherwise, e.g. for a replay). Markers stay in ``world``, the root.
* Control: the graph's std_srvs services (Trigger, SetBool, Empty: a plant's
  ``~/reset``, ``~/pause``, ``~/step``, a player's ``~/resume`` ...) through the protocol's
  services capability, and get/set of every node's parameters (``<node fqn>.<parameter>``)
  through its parameters capability: a set goes to the node's set_parameters service, as
  ``ros2 param set`` does, so the node's own validation decides; a refused value keeps its
  old value and the node's one-line reason comes back as an error status.
* Start line: ``foxglove_server: serving ws://HOST:PORT ...``. A port in use is one line
  (``foxglove_server: error: parameter 'port': ...``) and exit status 2.
"""
from __future__ import annotations

import collections
import re
import sys
import threading
import time

import numpy as np

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node

from ..bag import msgdefs
from ..core import registry
from ..core.graph import endpoint_fqn
from ..core.params import Param, ParameterError, validate
from . import msgs
from .caller_log import CallerLogging
from .recorder import declare_params, graph_topics

PARAMS = (
    Param('host', '127.0.0.1', 'address the WebSocket server binds (0.0.0.0: every interface)', '', 'str'),
    Param('port', 8765, 'TCP port of the WebSocket server (0: any free port)', '', 'int', min=0, max=65535),
    Param('topics', [], 'topics to forward (empty: every topic discovered but hidden ones)', '', 'str_array'),
    Param('exclude', '', 'regex of topics not to forward (with topics empty)', '', 'str'),
    Param('rate', 0.0, 'most messages forwarded per second and topic, for display (0: every message)', 'Hz',
          'float', min=0.0),
    Param('frames', True, "publish <ns>/frame_transforms for every plant from its joint_states", '', 'bool'),
    Param('frames_rate', 30.0, 'most frame transforms per second and plant (a display needs no more)', 'Hz',
          'float', min=0.0, exclusive_min=True),
    Param('reliable', True, 'subscribe reliable, as every node here (false: best effort, which measured no '
          'cheaper for the graph in bench/bench_foxglove.py)', '', 'bool'),
    Param('discovery_period', 0.1, 'how often the graph is checked for topics, services and nodes', 's',
          'float', min=0.01),
    Param('max_queue', 4096, 'messages waiting for the sender thread before new ones are dropped (counted)', '',
          'int', min=1),
    Param('backlog', 1024, 'messages the SDK buffers per client (a slower client loses the oldest)', '', 'int',
          min=1),
    Param('call_timeout', 5.0, 'wall time a forwarded service call or parameter request may take', 's', 'float',
          min=0.0, exclusive_min=True),
    Param('diagnostics_period', 1.0, 'wall time between /diagnostics statuses', 's', 'float', min=0.0,
          exclusive_min=True),
    Param('wait_for_diagnostics', 0, '/diagnostics subscribers to wait for before the periodic statuses start '
          '(as the plant and controller do: a status sent before a recorder matched never reaches its bag)', '', 'int',
          min=0),
)

#: std_srvs types forwarded through the services capability
SERVICE_TYPES = ('std_srvs/srv/Trigger', 'std_srvs/srv/SetBool', 'std_srvs/srv/Empty')
FRAMES_SUFFIX = '/frame_transforms'


def _import(type_name: str, kind: str = 'msg'):
    import importlib
    pkg, _, name = type_name.partition(f'/{kind}/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


def plant_kind(topic: str, publisher_names) -> str | None:
    """The plant kind behind ``<ns>/joint_states``: a publisher named ``<kind>_plant``, else the
    namespace ``/<kind>`` (a bag player replaying a plant's topics)."""
    for n in publisher_names:
        if n.endswith('_plant') and n[:-6] in registry.PLANTS:
            return n[:-6]
    ns = topic.rsplit('/', 1)[0].strip('/').split('/')[-1] if '/' in topic.strip('/') else ''
    return ns if ns in registry.PLANTS else None


# ----------------------------------------------------------------------------- parameters

def split_name(name: str):
    """'<node fqn>.<parameter>' -> (node fqn, parameter): the parameter may hold dots
    (``model.mass``), a node name cannot."""
    i = name.find('.', name.rfind('/') + 1)
    return (name[:i], name[i + 1:]) if i > 0 else (name, '')


def ros_to_native(pv):
    """rcl_interfaces/ParameterValue -> (python value, foxglove ParameterType hint or None)."""
    from foxglove import ParameterType
    t = pv.type
    if t == 1:
        return pv.bool_value, None
    if t == 2:
        return int(pv.integer_value), None
    if t == 3:
        return float(pv.double_value), ParameterType.Float64
    if t == 4:
        return pv.string_value, None
    if t == 5:
        return bytes(pv.byte_array_value), ParameterType.ByteArray
    if t == 6:
        return [bool(v) for v in pv.bool_array_value], None
    if t == 7:
        return [int(v) for v in pv.integer_array_value], None
    if t == 8:
        return [float(v) for v in pv.double_array_value], ParameterType.Float64Array
    if t == 9:
        return list(pv.string_array_value), None
    return None, None


def native_to_ros(value, hint=None):
    """python value from a client (with its type hint) -> rclpy Parameter.Type and value."""
    from foxglove import ParameterType
    from rclpy.parameter import Parameter
    T = Parameter.Type
    if hint == ParameterType.Float64 or (isinstance(value, float)):
        return T.DOUBLE, float(value)
    if isinstance(value, bool):
        return T.BOOL, value
    if isinstance(value, int):
        return T.INTEGER, value
    if isinstance(value, str):
        return T.STRING, value
    if isinstance(value, (bytes, bytearray)):
        return T.BYTE_ARRAY, list(value)
    if isinstance(value, (list, tuple)):
        v = list(value)
        if hint == ParameterType.Float64Array or any(isinstance(x, float) for x in v):
            return T.DOUBLE_ARRAY, [float(x) for x in v]
        if v and all(isinstance(x, bool) for x in v):
            return T.BOOL_ARRAY, v
        if v and all(isinstance(x, int) for x in v):
            return T.INTEGER_ARRAY, v
        if all(isinstance(x, str) for x in v):
            return T.STRING_ARRAY, v
    raise ValueError(f'unsupported parameter value {value!r}')


class FoxgloveServer(CallerLogging, Node):
    def __init__(self, node_name: str = 'foxglove_server', **overrides_kw):
        cfg_over = overrides_kw.pop('config', None) or {}
        super().__init__(node_name, **overrides_kw)
        raw = declare_params(self, PARAMS)
        raw.update(cfg_over)
        cfg = self.cfg = validate(PARAMS, raw, where=node_name)
        try:
            self._exclude = re.compile(cfg['exclude']) if cfg['exclude'] else None
        except re.error as exc:
            raise ParameterError('exclude', f'is not a valid regular expression ({exc}): {cfg["exclude"]!r}') from None
        self.wanted = [t if t.startswith('/') else '/' + t for t in cfg['topics']]
        self.finished = False
        self.exit_code = 0
        self._period = 1.0 / cfg['rate'] if cfg['rate'] > 0 else 0.0
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        self._qos = msgs.QOS if cfg['reliable'] else QoSProfile(
            reliability=ReliabilityPolicy.BEST_EFFORT, history=msgs.QOS.history, depth=100,
            durability=msgs.QOS.durability)
        self.channels = {}            # topic -> foxglove channel (ROS topics and frame topics)
        self.types = {}               # topic -> ROS type name
        self.subs = {}                # topic -> raw subscription (only while wanted)
        self.watching = collections.Counter()     # channel id -> subscribed clients
        self._chan_topic = {}         # channel id -> topic
        self.plants = {}              # joint_states topic -> {'kind', 'node', 'model', 'frames', 'names'}
        self.forwarded = collections.Counter()
        self.dropped = collections.Counter()
        self.decimated = collections.Counter()
        self.frame_errors = collections.Counter()
        self._last = {}
        self._q = collections.deque()
        self._cv = threading.Condition()
        self._stop = False
        self.client_ids = set()       # clients that subscribed something
        self.watchers = collections.defaultdict(set)    # client id -> channel ids it watches
        self._frames_period = 1.0 / cfg['frames_rate']
        self._frames_last = {}
        self.proxied = {}            # ROS service name -> (type, client, class, codecs)
        self._service_names = set()
        self.param_clients = {}       # node fqn -> AsyncParameterClient
        self.calls = collections.Counter()
        self._diag_count = 0
        self._warned_drop = 0
        self._start_server()
        self.pub_diag = self.create_publisher(msgs.DiagnosticArray, '/diagnostics', msgs.QOS)
        self._thread = threading.Thread(target=self._sender, name='foxglove_sender', daemon=True)
        self._thread.start()
        self._timer = self.create_timer(cfg['discovery_period'], self._discover)
        self._diag_timer = self.create_timer(cfg['diagnostics_period'], self._periodic_diagnostics)
        self._t0 = time.monotonic()
        what = ', '.join(self.wanted) if self.wanted else 'every topic'
        rate = f' at most {cfg["rate"]:g} Hz each' if self._period else ''
        print(f'{node_name}: serving ws://{self.address} (in Foxglove: Open connection > Foxglove WebSocket > '
              f'ws://{self.address}); forwarding {what}{rate}', flush=True)
        self._discover()

    # ------------------------------------------------------------------ server
    def _start_server(self):
        import foxglove
        from foxglove.websocket import Capability
        self.ctx = foxglove.Context()
        host, port = self.cfg['host'], self.cfg['port']
        try:
            self.server = foxglove.start_server(
                name=f'admt_ros {self.get_fully_qualified_name()}', host=host, port=port, context=self.ctx,
                capabilities=[Capability.Services, Capability.Parameters], supported_encodings=['cdr'],
                server_listener=_Listener(self), message_backlog_size=self.cfg['backlog'])
        except RuntimeError as exc:
            why = str(exc).replace('FoxgloveError: ', '')
            if 'in use' in why:
                why = 'is in use (another foxglove_server or bridge?); choose another with -p port:=N'
            else:
                why = f'cannot be served: {why}'
            raise ParameterError('port', f'{host}:{port} {why}') from None
        self.address = f'{host}:{self.server.port}'

    # ------------------------------------------------------------------ discovery
    def _live_topics(self, graph) -> dict:
        """topic -> type of the forwarded topics that have a publisher (our /diagnostics only
        with another publisher on it)."""
        if self.wanted:
            topics = [t for t in self.wanted if t in graph]
        else:
            topics = graph_topics(self, graph, self._exclude)
        live = {}
        for t in topics:
            if self.count_publishers(t) > 0 and t != self.pub_diag.topic_name or \
                    (t == self.pub_diag.topic_name and self._foreign_diagnostics()):
                live[t] = graph[t][0]
        return live

    def _drop_dead_channels(self, live) -> None:
        for t in [t for t in list(self.channels) if t in self.types and t not in live]:
            self._unadvertise(t)

    def _discover(self):
        if self._stop:
            return
        graph = dict(self.get_topic_names_and_types())
        live = self._live_topics(graph)
        for t, typ in live.items():
            if t not in self.channels and not t.endswith(FRAMES_SUFFIX):
                self._advertise(t, typ)
        self._drop_dead_channels(live)
        # plants: frames from their joint_states (the subscription only while a client watches)
        if self.cfg['frames']:
            for t, typ in graph.items():
                if t.endswith('/joint_states') and typ[0] == 'sensor_msgs/msg/JointState' and t not in self.plants \
                        and self.count_publishers(t) > 0:
                    self._add_plant(t)
            for t in [t for t in self.plants if t not in live and self.count_publishers(t) == 0]:
                self._remove_plant(t)
        self._sync_subscriptions(graph)
        self._discover_services()
        for fqn in self._param_nodes():          # parameter clients, made here in the executor's thread
            if fqn not in self.param_clients and f'{fqn}/get_parameters' in self._service_names:
                self._param_client(fqn)

    def _foreign_diagnostics(self):
        me = self.get_fully_qualified_name()
        return any(endpoint_fqn(i) != me
                   for i in self.get_publishers_info_by_topic(self.pub_diag.topic_name))

    def _advertise(self, topic, type_name):
        from foxglove import Channel, Schema
        try:
            text = msgdefs.full_text(type_name)
        except (msgdefs.DefinitionNotFound, OSError) as exc:
            self.get_logger().warning(f'{topic}: no definition of {type_name} ({exc}); not forwarded')
            self.channels[topic] = None
            self.types[topic] = type_name
            return
        pkg, _, name = type_name.partition('/msg/')
        ch = Channel(topic, message_encoding='cdr', context=self.ctx,
                     schema=Schema(name=type_name, encoding='ros2msg', data=text.encode()))
        self.channels[topic] = ch
        self.types[topic] = type_name
        self._chan_topic[ch.id()] = topic
        self.get_logger().info(f'advertised {topic} ({type_name})')

    def _unadvertise(self, topic):
        ch = self.channels.pop(topic, None)
        self.types.pop(topic, None)
        if ch is not None:
            self._chan_topic.pop(ch.id(), None)
            ch.close()
            self.get_logger().info(f'removed {topic} (no publisher left)')

    def _add_plant(self, topic):
        names = [i.node_name for i in self.get_publishers_info_by_topic(topic)]
        kind = plant_kind(topic, names)
        if kind is None:
            self.plants[topic] = None
            return
        ns = topic.rsplit('/', 1)[0]
        info = next((i for i in self.get_publishers_info_by_topic(topic) if i.node_name == f'{kind}_plant'), None)
        fqn = endpoint_fqn(info) if info is not None else None
        from foxglove.channels import FrameTransformsChannel
        ft = ns + FRAMES_SUFFIX
        ch = FrameTransformsChannel(ft, context=self.ctx)
        self.channels[ft] = ch
        self._chan_topic[ch.id()] = ft
        p = {'kind': kind, 'node': fqn, 'model': None, 'channel': ch, 'topic': ft, 'pending': True}
        self.plants[topic] = p
        self.get_logger().info(f'advertised {ft} (foxglove.FrameTransforms of the {kind} plant'
                               f'{" " + fqn if fqn else ""})')
        if fqn is None:
            self._build_model(p, {}, 'defaults: no plant node answers for it')
            return
        cls = registry.plant_class(kind)
        client = self._param_client(fqn)
        fut = client.get_parameters([q.name for q in cls.PARAMS])

        def done(f, p=p, cls=cls):
            try:
                vals = {q.name: ros_to_native(v)[0] for q, v in zip(cls.PARAMS, f.result().values) if v.type}
            except Exception as exc:     # noqa: BLE001 - the plant went away: defaults
                return self._build_model(p, {}, f'defaults: {exc}')
            self._build_model(p, vals, f'the parameters of {p["node"]}')
        fut.add_done_callback(done)

        def fallback(p=p):           # a plant that never answers (busy or gone): defaults
            if p['pending']:
                self._build_model(p, {}, f'defaults: {fqn} did not answer get_parameters')
        tmr = threading.Timer(self.cfg['call_timeout'], fallback)
        tmr.daemon = True                # never holds the process at exit
        tmr.start()

    def _build_model(self, p, vals, source):
        if not p['pending']:
            return
        p['pending'] = False
        try:
            p['model'] = registry.plant_class(p['kind'])(**vals)
        except Exception as exc:          # noqa: BLE001 - a parameter set we cannot rebuild
            p['model'] = registry.plant_class(p['kind'])()
            source = f'defaults ({exc})'
        p['names'] = tuple(p['model'].joint_names)
        # its compiled kernels load now, not on the first frame: the model modules import numba on
        # their first kernel call (core.lazy), and that first call (numba's registries, 0.6-0.8 s,
        # seconds under load) outlasted a paused replay's 3 s bag in CI once: no frame at all
        try:
            m = p['model']
            q, _ = m.measure(np.asarray(m.initial_state(), float))
            m.body_frames(0.0, [float(v) for v in q])
        except Exception:                 # noqa: BLE001 - only a warm-up: the frames report real faults
            pass
        self.get_logger().info(f'{p["topic"]}: {p["kind"]} kinematics with {source}')

    def _remove_plant(self, topic):
        p = self.plants.pop(topic)
        if p is not None:
            ch = self.channels.pop(p['topic'], None)
            if ch is not None:
                self._chan_topic.pop(ch.id(), None)
                ch.close()

    def _param_client(self, fqn):
        if fqn not in self.param_clients:
            from rclpy.parameter_client import AsyncParameterClient
            self.param_clients[fqn] = AsyncParameterClient(self, fqn)
        return self.param_clients[fqn]

    def _watched(self, topic) -> bool:
        ch = self.channels.get(topic)
        return ch is not None and self.watching[ch.id()] > 0

    def _sync_subscriptions(self, graph):
        """Subscribe what a client watches (a channel, or a plant's frames), drop the rest."""
        want = {t for t in self.types if self._watched(t)}
        for js, p in self.plants.items():
            if p is not None and self._watched(p['topic']) and js in graph:
                want.add(js)
        for t in list(self.subs):
            if t not in want:
                self.destroy_subscription(self.subs.pop(t))
        for t in want:
            if t not in self.subs:
                typ = self.types.get(t) or graph[t][0]
                try:
                    cls = _import(typ)
                except (ImportError, AttributeError):
                    self.get_logger().warning(f'{t}: message type {typ} not importable; not forwarded')
                    continue
                self.subs[t] = self.create_subscription(cls, t, self._callback(t), self._qos, raw=True)

    # ------------------------------------------------------------------ forwarding
    def _callback(self, topic):
        q, period, maxq, last = self._q, self._period, self.cfg['max_queue'], self._last
        frames = topic in self.plants and self.plants[topic] is not None

        def cb(data):
            if period:
                now = time.monotonic()
                if now - last.get(topic, -1e18) < period:
                    self.decimated[topic] += 1
                    return
                last[topic] = now
            if len(q) >= maxq:
                self.dropped[topic] += 1
                return
            q.append((topic, data, time.time_ns(), frames))
        return cb

    def _sender(self):
        q = self._q
        while not self._stop:
            if not q:
                time.sleep(0.005)        # polled, as the recorder's writer: a wake-up per message costs more
                continue
            topic, data, t_rx, frames = q.popleft()
            ch = self.channels.get(topic)
            if ch is not None and self._watched(topic):
                ch.log(data, log_time=t_rx)
                self.forwarded[topic] += 1
            if frames:
                self._frames(topic, data, t_rx)

    def _frames(self, topic, data, t_rx):
        from foxglove.messages import FrameTransform, FrameTransforms, Quaternion, Timestamp, Vector3
        from rclpy.serialization import deserialize_message
        p = self.plants.get(topic)
        if p is None or p['model'] is None or not self._watched(p['topic']):
            return
        now = time.monotonic()
        if now - self._frames_last.get(topic, -1e18) < self._frames_period:
            return
        self._frames_last[topic] = now
        try:
            js = deserialize_message(data, msgs.JointState)
            pos = dict(zip(js.name, js.position))
            q = [pos[n] for n in p['names']]
            t_ns = msgs.stamp_ns(js.header.stamp)
            specs = p['model'].body_frames(t_ns * 1e-9, q)
        except Exception as exc:     # noqa: BLE001 - counted and said once per plant
            self.frame_errors[p['topic']] += 1
            if self.frame_errors[p['topic']] == 1:
                self.get_logger().warning(f'{p["topic"]}: no frames from {topic}: {exc}')
            return
        ts = Timestamp(js.header.stamp.sec, js.header.stamp.nanosec)
        msg = FrameTransforms(transforms=[
            FrameTransform(timestamp=ts, parent_frame_id=f.parent, child_frame_id=f.child,
                           translation=Vector3(x=f.translation[0], y=f.translation[1], z=f.translation[2]),
                           rotation=Quaternion(x=f.rotation[0], y=f.rotation[1], z=f.rotation[2], w=f.rotation[3]))
            for f in specs])
        p['channel'].log(msg, log_time=t_rx)
        self.forwarded[p['topic']] += 1

    # ------------------------------------------------------------------ services
    def _discover_services(self):
        from foxglove import MessageSchema, Schema, Service, ServiceSchema
        me = self.get_fully_qualified_name()
        found = {}
        srv = self.get_service_names_and_types()
        self._service_names = {n for n, _ in srv}
        for name, types in srv:
            if types and types[0] in SERVICE_TYPES and not name.startswith(me + '/'):
                found[name] = types[0]
        new = []
        for name, typ in found.items():
            if name in self.proxied:
                continue
            cls = _import(typ, 'srv')
            req_text, res_text = msgdefs.srv_texts(typ)
            from ..bag.cdr import Codec
            short = typ.replace('/srv/', '/')
            codecs = (Codec(short + '_Request', req_text), Codec(short + '_Response', res_text))
            self.proxied[name] = (typ, self.create_client(cls, name), cls, codecs)
            schema = ServiceSchema(
                name=typ,
                request=MessageSchema(encoding='cdr', schema=Schema(name=typ + '_Request', encoding='ros2msg',
                                                                    data=req_text.encode())),
                response=MessageSchema(encoding='cdr', schema=Schema(name=typ + '_Response', encoding='ros2msg',
                                                                     data=res_text.encode())))
            new.append(Service(name, schema=schema, handler=self._service_handler(name)))
        if new:
            self.server.add_services(new)
            self.get_logger().info(f'services: {", ".join(s.name for s in new)}')
        gone = [n for n in self.proxied if n not in found]
        if gone:
            for n in gone:
                self.destroy_client(self.proxied.pop(n)[1])
            self.server.remove_services(gone)

    def _service_handler(self, name):
        def handler(request):
            typ, client, cls, (req_codec, res_codec) = self.proxied[name]
            req = cls.Request()
            if typ.endswith('SetBool'):
                req.data = bool(req_codec.decode(request.payload).data)
            end = time.monotonic() + self.cfg['call_timeout']
            while not client.service_is_ready() and time.monotonic() < end:    # a just discovered server
                time.sleep(0.02)
            res = self._wait(client.call_async(req), f'{name} did not answer')
            self.calls[name] += 1
            from ..bag.cdr import Msg
            if typ.endswith('Empty'):
                return res_codec.encode(Msg())
            return res_codec.encode(Msg(success=bool(res.success), message=str(res.message)))
        return handler

    def _wait(self, fut, what):
        ev = threading.Event()
        fut.add_done_callback(lambda f: ev.set())
        if not ev.wait(self.cfg['call_timeout']):
            raise TimeoutError(f'{what} within {self.cfg["call_timeout"]:g} s')
        return fut.result()

    # ------------------------------------------------------------------ parameters
    def _param_nodes(self):
        me = self.get_fully_qualified_name()
        out = []
        for name, ns in self.get_node_names_and_namespaces():
            fqn = f'{ns.rstrip("/")}/{name}'
            if fqn != me and not name.startswith('_') and name != 'admt_harness':
                out.append(fqn)
        return out

    def get_parameters(self, names):
        from foxglove import Parameter
        by_node = collections.defaultdict(list)
        if names:
            for n in names:
                node, pname = split_name(n)
                if node.startswith('/') and pname:
                    by_node[node].append(pname)
        else:
            for fqn, c in list(self.param_clients.items()):
                try:
                    res = self._wait(c.list_parameters(), f'{fqn}/list_parameters did not answer')
                except TimeoutError:
                    continue
                by_node[fqn] = list(res.result.names)
        out = []
        for fqn, pnames in by_node.items():
            if fqn not in self.param_clients:
                continue                       # clients are made by discovery in the executor's thread
            res = self._wait(self.param_clients[fqn].get_parameters(pnames), f'{fqn}/get_parameters did not answer')
            for pn, pv in zip(pnames, res.values):
                if pv.type == 0:
                    continue
                v, hint = ros_to_native(pv)
                out.append(Parameter(f'{fqn}.{pn}', value=v, type=hint) if hint else Parameter(f'{fqn}.{pn}', value=v))
        return out

    def set_parameters(self, params):
        from rclpy.parameter import Parameter as RosParameter
        from foxglove import StatusLevel
        by_node = collections.defaultdict(list)
        for p in params:
            node, pname = split_name(p.name)
            by_node[node].append((pname, p))
        names = []
        for fqn, items in by_node.items():
            if fqn not in self.param_clients:
                self.server.publish_status(f'{fqn}: no such node with parameters', StatusLevel.Error)
                continue
            ros = []
            for pname, p in items:
                try:
                    typ, val = native_to_ros(p.get_value(), p.type)
                except ValueError as exc:
                    self.server.publish_status(f'{fqn}.{pname}: {exc}', StatusLevel.Error)
                    continue
                ros.append(RosParameter(pname, typ, val))
            if not ros:
                continue
            res = self._wait(self.param_clients[fqn].set_parameters(ros), f'{fqn}/set_parameters did not answer')
            for rp, r in zip(ros, res.results):
                full = f'{fqn}.{rp.name}'
                if r.successful:
                    self.get_logger().info(f'set {full} = {rp.value}')
                else:
                    # the node's own one-line reason, as `ros2 param set` prints it
                    self.server.publish_status(f'{full}: Setting parameter failed: {r.reason}', StatusLevel.Error)
                    self.get_logger().warning(f'set {full} = {rp.value} refused: {r.reason}')
                names.append(full)
        return self.get_parameters(names) if names else []

    # ------------------------------------------------------------------ reporting
    def stats(self) -> dict:
        v = {'address': f'ws://{self.address}', 'clients': sum(1 for w in self.watchers.values() if w),
             'clients_total': len(self.client_ids),
             'channels': sum(1 for c in self.channels.values() if c is not None), 'subscriptions': len(self.subs),
             'queued': len(self._q), 'dropped': sum(self.dropped.values()),
             'decimated': sum(self.decimated.values()), 'forwarded': sum(self.forwarded.values()),
             'service_calls': sum(self.calls.values()), 'frame_errors': sum(self.frame_errors.values())}
        for t, n in sorted(self.forwarded.items()):
            v[f'forwarded:{t}'] = n
        for t, n in sorted(self.dropped.items()):
            v[f'dropped:{t}'] = n
        return v

    def _diagnostics(self, message, final=False):
        vals = self.stats()
        drops = vals['dropped']
        level = DiagnosticStatus.WARN if drops > self._warned_drop and not final else DiagnosticStatus.OK
        if level == DiagnosticStatus.WARN:
            message = f'{drops - self._warned_drop} frames dropped (sender queue full, max_queue ' \
                      f'{self.cfg["max_queue"]})'
            self.get_logger().warning(message)
            self._warned_drop = drops
        self._diag_count += 1
        vals[f'published:{self.pub_diag.topic_name}'] = self._diag_count
        self.pub_diag.publish(msgs.diagnostic_array(time.time_ns(), f'{self.get_name()}: Foxglove view',
                                                    self.get_fully_qualified_name(), level, message, vals))

    def _periodic_diagnostics(self):
        if self.pub_diag.get_subscription_count() < self.cfg['wait_for_diagnostics']:
            return              # not sent, not counted: the recorder is not matched yet
        self._diagnostics(f'{sum(1 for w in self.watchers.values() if w)} client(s), {len(self.subs)} topic(s) '
                          'forwarded')

    def close(self):
        if self._stop:
            return
        # one last look at the graph: a plant that has exited loses its channels before the view
        # stops (the periodic pass may not have come round since, on a busy machine); only that:
        # nothing new is advertised, subscribed or proxied on the way out
        try:
            self._drop_dead_channels(self._live_topics(dict(self.get_topic_names_and_types())))
        except Exception:       # noqa: BLE001 - the graph may be going down with us
            pass
        self._diagnostics('finished', final=True)
        self._stop = True
        self._thread.join(timeout=5)
        self._timer.cancel()
        self._diag_timer.cancel()
        try:
            self.server.stop()
        except Exception:       # noqa: BLE001 - already stopped
            pass


class _Listener:
    """foxglove-sdk callbacks (SDK threads): they only count and flag; ROS work happens in the
    executor's thread (discovery) or waits on futures it completes."""

    def __init__(self, node):
        self.node = node

    def on_subscribe(self, client, channel):
        n = self.node
        n.watching[channel.id] += 1
        n.client_ids.add(client.id)
        n.watchers[client.id].add(channel.id)

    def on_unsubscribe(self, client, channel):
        n = self.node
        n.watching[channel.id] = max(0, n.watching[channel.id] - 1)
        n.watchers[client.id].discard(channel.id)

    def on_get_parameters(self, client, param_names, request_id=None):
        try:
            return self.node.get_parameters(list(param_names))
        except Exception as exc:        # noqa: BLE001 - said to the client, not fatal
            self._error(f'get parameters: {exc}')
            return []

    def on_set_parameters(self, client, parameters, request_id=None):
        try:
            return self.node.set_parameters(list(parameters))
        except Exception as exc:        # noqa: BLE001
            self._error(f'set parameters: {exc}')
            return []

    def _error(self, text):
        from foxglove import StatusLevel
        self.node.get_logger().warning(text)
        self.node.server.publish_status(text, StatusLevel.Error)


def format_summary(v: dict, node=None) -> str:
    lines = [f'foxglove_server: {v["address"]}: {v["clients_total"]} client(s) connected, '
             f'{v["forwarded"]} messages forwarded, {v["dropped"]} dropped, {v["decimated"]} decimated (--rate), '
             f'{v["service_calls"]} service calls']
    for k, n in v.items():
        if k.startswith('dropped:') and n:
            lines.append(f'  {k[8:]}: DROPPED {n}')
    return '\n'.join(lines)


def main(argv=None) -> int:
    from .node_util import run_node

    def report(node, rc):
        print(format_summary(node.stats()), flush=True)
        return rc

    return run_node(FoxgloveServer, 'foxglove_server', argv, after=report)


if __name__ == '__main__':
    sys.exit(main())
