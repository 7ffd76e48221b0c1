"""``bag_player`` node: publish a recorded bag's messages (the recorded CDR bytes, unchanged).

Timing: the bag's log times (receive times), scaled by ``rate``; ``fast: true`` publishes in
log-time order as fast as possible (ordered, deterministic offline use); with
``step_topic`` / ``ack_topic`` each message on ``step_topic`` waits for a message on
``ack_topic`` carrying the same header stamp (e.g. replay ``/continuum/joint_states`` and
wait for the controller's ``/continuum/effort_command``: open-loop re-computation, no
message outruns the controller).

``clock: true`` publishes /clock from the recorded sim time (the message's publish_time =
header stamp) and drops a recorded /clock topic. Topic filter ``topics``, ``remap``
(``['/from:=/to']``), ``loop``, ``start_offset`` (s into the bag), ``start_paused``; services
``~/pause``, ``~/resume``, ``~/step`` (std_srvs/Trigger: publish exactly one message while
paused).
"""
from __future__ import annotations

import sys
import threading
import time

from rclpy.node import Node

from ..bag.reader import BagReader
from ..bag.writer import BagError
from ..core.params import Param, ParameterError, validate
from .caller_log import CallerLogging
from .recorder import declare_params

PARAMS = (
    Param('bag', '', 'bag directory (or .mcap file) to play', '', 'str'),
    Param('rate', 1.0, 'playback speed factor', '', 'float', min=0.0, exclusive_min=True),
    Param('fast', False, 'as fast as possible, in log-time order', '', 'bool'),
    Param('clock', False, 'publish /clock from the recorded sim time', '', 'bool'),
    Param('topics', [], 'topics to play (empty: all)', '', 'str_array'),
    Param('remap', [], "topic remappings 'from:=to'", '', 'str_array'),
    Param('loop', False, 'start again at the end', '', 'bool'),
    Param('start_offset', 0.0, 'skip this much of the bag', 's', 'float', min=0.0),
    Param('start_paused', False, 'start paused (use ~/resume or ~/step)', '', 'bool'),
    Param('wait_for_subscribers', 0, 'wait until every played topic has this many subscribers', '', 'int', min=0),
    Param('subscriber_timeout', 10.0, 'give up waiting for subscribers after this long', 's', 'float', min=0.0),
    Param('step_topic', '', 'topic whose every message waits for an acknowledgement', '', 'str'),
    Param('ack_topic', '', 'topic whose header stamp acknowledges a step_topic message', '', 'str'),
    Param('ack_timeout', 5.0, 'wall time to wait for an acknowledgement', 's', 'float', min=0.0),
    Param('exit_on_end', True, 'exit when the bag has been played', '', 'bool'),
)


def _stamp_of(data: bytes) -> int:
    sec = int.from_bytes(data[4:8], 'little', signed=True)
    return sec * 1_000_000_000 + int.from_bytes(data[8:12], 'little')


class BagPlayer(CallerLogging, Node):
    def __init__(self, bag=None, node_name: str = 'bag_player', **overrides):
        node_kw = {k: overrides.pop(k) for k in list(overrides) if k in
                   ('context', 'namespace', 'parameter_overrides', 'cli_args')}
        super().__init__(node_name, **node_kw)
        cfg = validate(PARAMS, declare_params(self, PARAMS), where=node_name)
        if bag is not None:
            cfg['bag'] = str(bag)
        for k, v in overrides.items():
            if k not in cfg:
                raise ParameterError(k, f'unknown parameter for {node_name}; known: {", ".join(cfg)}')
            cfg[k] = v
        cfg = validate(PARAMS, cfg, where=node_name)
        if not cfg['bag']:
            raise ParameterError('bag', 'must name a bag directory or .mcap file (got empty)')
        try:
            self.reader = BagReader(cfg['bag'])
        except BagError as exc:
            raise ParameterError('bag', str(exc)) from None
        for p in self.reader.problems:
            self.get_logger().warning(p)
        self.cfg = cfg
        from ..core.graph import check_topic
        names = list(self.reader.topics)
        have = ', '.join(sorted(names))
        remap = {}
        for r in cfg['remap']:
            if ':=' not in r:
                raise ParameterError('remap', f"entries must be 'from:=to' (got {r!r})")
            a, b = r.split(':=', 1)
            if a not in names:
                raise ParameterError('remap', f'{a!r} is not in the bag; it has: {have}')
            remap[a] = check_topic('remap', b)
        if cfg['topics']:
            for t in cfg['topics']:
                if t not in names:
                    raise ParameterError('topics', f'{t!r} is not in the bag; it has: {have}')
            names = [t for t in names if t in cfg['topics']]
        if cfg['clock']:
            names = [t for t in names if t != '/clock']
        if bool(cfg['step_topic']) != bool(cfg['ack_topic']):
            raise ParameterError('step_topic', 'step_topic and ack_topic go together (one is empty)')
        if cfg['step_topic'] and cfg['step_topic'] not in names:
            raise ParameterError('step_topic', f'{cfg["step_topic"]!r} is not among the played topics: '
                                 f'{", ".join(sorted(names))}')
        if cfg['ack_topic']:
            check_topic('ack_topic', cfg['ack_topic'])
        from .msgs import QOS, message_class
        self.pubs = {}
        for t in names:
            ty = self.reader.topics[t].type
            try:
                cls = message_class(ty)
            except LookupError:               # any bad type name in a bag: skip it
                self.get_logger().warning(f'{t}: unknown message type {ty!r}, skipped')
                continue
            try:
                self.pubs[t] = self.create_publisher(cls, remap.get(t, t), QOS)
            except Exception as exc:          # noqa: BLE001 - a topic name rcl refuses
                self.get_logger().warning(f'{t!r}: cannot publish it ({str(exc).splitlines()[0]}), skipped')
        self.clock_pub = None
        if cfg['clock']:
            from rosgraph_msgs.msg import Clock
            self.clock_pub = self.create_publisher(Clock, '/clock', QOS)
            self._clock = Clock()
        from std_srvs.srv import Trigger
        self.paused = threading.Event()
        if cfg['start_paused']:
            self.paused.set()
        self._step = threading.Semaphore(0)
        self.create_service(Trigger, '~/pause', self._srv_pause)
        self.create_service(Trigger, '~/resume', self._srv_resume)
        self.create_service(Trigger, '~/step', self._srv_step)
        self._ack_stamp = -1
        self._ack_cv = threading.Condition()
        if cfg['ack_topic']:
            self._ack_sub = None
            self._ack_timer = self.create_timer(0.05, self._try_ack_sub)
        self.published = 0
        self.ack_timeouts = 0
        self.skipped_chunks = 0
        self.finished = False
        self.exit_code = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._play, name='bag_player', daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ services
    def _srv_pause(self, req, resp):
        self.paused.set()
        resp.success, resp.message = True, 'paused'
        return resp

    def _srv_resume(self, req, resp):
        self.paused.clear()
        resp.success, resp.message = True, 'playing'
        return resp

    def _srv_step(self, req, resp):
        if not self.paused.is_set():
            resp.success, resp.message = False, 'not paused (call ~/pause first)'
            return resp
        self._step.release()
        resp.success, resp.message = True, 'stepped one message'
        return resp

    # ------------------------------------------------------------------ ack
    def _try_ack_sub(self):
        t = self.cfg['ack_topic']
        for name, types in self.get_topic_names_and_types():
            if name == t:
                from .msgs import QOS, message_class
                try:
                    cls = message_class(types[0])
                except LookupError:           # a type this process cannot import
                    cls = None
                self._ack_timer.cancel()
                if cls is None or 'header' not in cls.get_fields_and_field_types():
                    self.get_logger().warning(f'ack topic {t} has type {types[0]} without a header: '
                                              'playing without acknowledgements')
                    return
                self._ack_sub = self.create_subscription(cls, t, self._on_ack, QOS)
                return

    def _on_ack(self, msg):
        st = msg.header.stamp
        with self._ack_cv:
            self._ack_stamp = max(self._ack_stamp, st.sec * 1_000_000_000 + st.nanosec)
            self._ack_cv.notify_all()

    # ------------------------------------------------------------------ play loop
    def _wait_subscribers(self):
        end = time.monotonic() + self.cfg['subscriber_timeout']
        if self.cfg['ack_topic']:
            while self._ack_sub is None and time.monotonic() < end and not self._stop.is_set():
                time.sleep(0.01)
            if self._ack_sub is None:
                self.get_logger().warning(f'ack topic {self.cfg["ack_topic"]} not on the graph; '
                                          'playing without acknowledgements')
        n = self.cfg['wait_for_subscribers']
        if not n:
            return
        pubs = list(self.pubs.values()) + ([self.clock_pub] if self.clock_pub is not None else [])
        while time.monotonic() < end and not self._stop.is_set():
            if all(p.get_subscription_count() >= n for p in pubs):
                return
            time.sleep(0.01)
        self.get_logger().warning(f'not every topic has {n} subscribers after '
                                  f'{self.cfg["subscriber_timeout"]:g} s; playing anyway')

    span = None                       # [first, last log time (ns), first, last wall time (s)]

    def _play(self):
        try:
            self._wait_subscribers()
            lo, _ = self.reader.time_range()
            start = (lo or 0) + int(self.cfg['start_offset'] * 1e9)
            logged = len(self.reader.problems)
            while not self._stop.is_set():
                self._play_once(start)
                for p in self.reader.problems[logged:]:   # damage met while reading: say so
                    self.get_logger().warning(p)
                    self.skipped_chunks += 1
                logged = len(self.reader.problems)
                if not self.cfg['loop'] or self._stop.is_set():
                    break
        except Exception as exc:              # noqa: BLE001 - reported, node exits non-zero
            self.get_logger().error(f'playback failed: {type(exc).__name__}: {exc}')
            self.exit_code = 1
        if self.cfg['exit_on_end']:
            time.sleep(0.2)                   # let the last messages leave
            self.finished = True

    def _play_once(self, start_ns):
        cfg = self.cfg
        rate, fast = cfg['rate'], cfg['fast']
        step_topic, ack = cfg['step_topic'], getattr(self, '_ack_sub', None) is not None
        t_bag0 = None
        t_wall0 = None
        for m in self.reader.messages(topics=list(self.pubs) or None, start_ns=start_ns):
            if self._stop.is_set():
                return
            pub = self.pubs.get(m.topic)
            if pub is None:
                continue
            if self.paused.is_set():
                while self.paused.is_set() and not self._stop.is_set():
                    if self._step.acquire(timeout=0.05):
                        break
                t_bag0 = None                 # re-anchor the timing after a pause
            elif not fast:
                if t_bag0 is None:
                    t_bag0, t_wall0 = m.log_time, time.monotonic()
                due = t_wall0 + (m.log_time - t_bag0) * 1e-9 / rate
                delay = due - time.monotonic()
                if delay > 0:
                    self._stop.wait(delay)
            if self.clock_pub is not None:
                from .msgs import set_stamp
                set_stamp(self._clock.clock, m.publish_time)
                self.clock_pub.publish(self._clock)
            pub.publish(bytes(m.data))
            self.published += 1
            now = time.monotonic()
            if self.span is None:
                self.span = [m.log_time, m.log_time, now, now]
            sp = self.span
            sp[0], sp[1], sp[3] = min(sp[0], m.log_time), max(sp[1], m.log_time), now
            if ack and m.topic == step_topic:
                stamp = _stamp_of(m.data)
                end = time.monotonic() + cfg['ack_timeout']
                with self._ack_cv:
                    while self._ack_stamp < stamp and not self._stop.is_set():
                        left = end - time.monotonic()
                        if left <= 0:
                            self.ack_timeouts += 1
                            break
                        self._ack_cv.wait(min(left, 0.05))

    def close(self):
        self._stop.set()
        self._thread.join(timeout=5)


def main(argv=None) -> int:
    from .node_util import run_node

    def report(n, rc):
        how = ''
        if n.span is not None:
            bag_s, wall_s = (n.span[1] - n.span[0]) * 1e-9, n.span[3] - n.span[2]
            asked = 'as fast as possible' if n.cfg['fast'] else f'rate {n.cfg["rate"]:g} asked'
            got = f', {bag_s / wall_s:.3g}x achieved' if wall_s > 0 and bag_s > 0 else ''
            how = (f' spanning {bag_s:.3f} s of bag (receive) time in {wall_s:.3f} s of wall time '
                   f'({asked}{got})')
        print(f'bag_player: published {n.published} messages{how}'
              + (f', {n.ack_timeouts} acknowledgement timeouts' if n.ack_timeouts else '')
              + (f', {n.skipped_chunks} damaged parts of the bag skipped (see the warnings)'
                 if n.skipped_chunks else '')
              + (f'; {len(n.reader.problems)} problems in the bag' if n.reader.problems and not n.skipped_chunks else ''),
              flush=True)
        return rc

    return run_node(BagPlayer, 'bag_player', argv, after=report, help_sections=[('parameters', PARAMS, '')])


if __name__ == '__main__':
    sys.exit(main())
