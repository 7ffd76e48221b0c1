"""``bag_recorder`` node: record topics into a rosbag2-style MCAP bag (admt_ros.bag.writer).

* Raw subscriptions (``raw=True``): the recorded payload is the CDR the wire carried, never
  a re-serialisation.
* ``topics`` empty: record every topic discovered (re-checked every ``discovery_period``);
  with a list: wait until all listed topics are on the graph (or ``discovery_timeout``
  passed), then subscribe to all of them at once, so a lockstep plant that waits for this
  node's joint_states subscription does not start before every topic is recorded.
* log_time = receive time (wall clock, ns since epoch, as rosbag2); publish_time = the
  message's header stamp (sim time) for types whose first field is a std_msgs/Header or a
  builtin_interfaces/Time (/clock), else the publisher's source timestamp.
* Callbacks only enqueue; a writer thread writes. A queue above ``max_queue`` drops and
  counts (``dropped``), and so do publication sequence gaps seen in the message info.
* Completeness: our plants and controllers report on /diagnostics how many messages they
  published per topic (``published:<topic>``). On SIGINT/SIGTERM the recorder first waits,
  up to ``stop_timeout``, until it has received that many on every recorded topic
  (``drain``); what is still missing then is named in the summary (INCOMPLETE) and the exit
  status is 3.
* ``close()`` finishes the file and writes metadata.yaml; ``main`` does it on
  SIGINT/SIGTERM and prints a summary.
* A failed write (disk full): logged once at the first failure, writing stops, the file is
  cut back to its last whole chunk and sealed, metadata.yaml lists what is on disk, the
  node exits with status 4 and one ``bag_recorder: error:`` line (summary: NOT RECORDED
  counts per topic).
"""
from __future__ import annotations

import collections
import re
import sys
import threading
import time
from pathlib import Path

from rclpy.node import Node
from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden

from ..bag import msgdefs
from ..bag.writer import BagError, BagWriteError, BagWriter, default_qos, qos_profiles  # noqa: F401
from ..core.params import Param, validate
from .caller_log import CallerLogging
from .node_util import declare

#: the callbacks wake the writer thread only once this many messages wait; else it drains the
#: queue every WAKE_S. Waking it for every message cost a thread switch and a GIL hand-over
#: per message (Condition.wait/notify: a third of the recorder's samples under py-spy at 7
#: messages per 1 kHz step)
WAKE_BATCH = 256
WAKE_S = 0.02
IDLE_FLUSH_S = 0.2      # an idle writer closes a chunk that is old enough this often
WRITE_FAILED = 4        # exit status: a write failed (disk full, I/O error); 3: messages lost

PARAMS = (
    Param('output', '', 'bag directory to create (empty: bag_<UTC date-time> in the cwd)', '', 'str'),
    Param('topics', [], 'topics to record (empty: every topic discovered but hidden ones, whose name has a part starting with _)', '', 'str_array'),
    Param('exclude', '', 'regex of topics not to record (with topics empty)', '', 'str'),
    Param('compression', 'none', 'MCAP chunk compression', '', 'str', choices=('none', 'zstd', 'lz4')),
    Param('chunk_size', 262144, 'bytes per MCAP chunk', 'B', 'int', min=1024),
    Param('flush_period', 0.5, 'close the open chunk at least this often (crash safety)', 's', 'float', min=0.0),
    Param('split_size', 0, 'start a new .mcap file beyond this size (0: never)', 'B', 'int', min=0),
    Param('split_duration', 0.0, 'start a new .mcap file after this much recorded time (0: never)', 's', 'float', min=0.0),
    Param('discovery_period', 0.05, 'how often the graph is checked for new topics', 's', 'float', min=0.01),
    Param('discovery_timeout', 5.0, 'with a topic list: subscribe to what exists after this long', 's', 'float', min=0.0),
    Param('max_queue', 100000, 'messages waiting for the writer before new ones are dropped', '', 'int', min=1),
    Param('depth', 1000, 'subscription queue depth (reliable, keep-last; conventions.md)', '', 'int', min=1),
    Param('stop_timeout', 3.0, 'on SIGINT/SIGTERM, wait this long for messages the publishers reported on '
          '/diagnostics but that have not arrived yet', 's', 'float', min=0.0),
)


def declare_params(node, specs):
    """node_util.declare, except that empty-list defaults are declared as typed arrays
    without dynamic typing (rclpy refuses a type plus dynamic_typing=True)."""
    from rcl_interfaces.msg import ParameterDescriptor
    from rclpy.parameter import Parameter
    arr = {'str_array': Parameter.Type.STRING_ARRAY, 'float_array': Parameter.Type.DOUBLE_ARRAY,
           'int_array': Parameter.Type.INTEGER_ARRAY}
    plain = [p for p in specs if not (p.type in arr and not p.default)]
    raw = declare(node, plain)
    for p in specs:
        if p in plain:
            continue
        node.declare_parameter(p.name, arr[p.type], ParameterDescriptor(name=p.name, description=p.description))
        try:
            v = node.get_parameter(p.name).value
        except Exception:                 # noqa: BLE001 - declared without a value
            v = None
        raw[p.name] = list(v) if v is not None else []
    return raw


def _stamp_kind(type_name: str) -> str:
    """Where the message's time is: 'header' / 'time' (first field), 'seq_header' (first field
    a sequence of messages that start with a Header, e.g. MarkerArray), else ''."""
    try:
        for line in msgdefs.msg_text(type_name).splitlines():
            line = line.split('#', 1)[0].strip()
            if not line or '=' in line.split(None, 1)[-1].split()[0]:
                continue                     # blank, or a constant (int32 ARROW=0)
            t = line.split()[0]
            if t in ('std_msgs/Header', 'Header'):
                return 'header'
            if t in ('builtin_interfaces/Time',):
                return 'time'
            if t.endswith('[]'):
                elem = t[:-2]
                if '/' not in elem:
                    elem = f"{type_name.split('/')[0]}/msg/{elem}"
                elif elem.count('/') == 1:
                    elem = elem.replace('/', '/msg/')
                if _stamp_kind(elem) == 'header':
                    return 'seq_header'
            return ''
    except (msgdefs.DefinitionNotFound, OSError):
        return ''
    return ''


def graph_topics(node, graph: dict, exclude=None) -> list:
    """The topics of ``graph`` (name -> types) that a node taking every topic takes (the
    recorder with ``topics`` empty, the Foxglove view): all but the node's own /rosout and
    /parameter_events, hidden ones (a name part starting with '_', such as
    /_admt_ros/node_starts, as rosbag2's record -a) and those the regex ``exclude`` matches."""
    own = {node.resolve_topic_name(n) for n in ('/rosout', '/parameter_events')}
    return [t for t in graph if t not in own and not topic_or_service_is_hidden(t) and
            not (exclude and exclude.search(t))]


_qos_dicts = qos_profiles      # the publishers' offered QoS, as rosbag2 stores it (bag/writer.py)


class BagRecorder(CallerLogging, Node):
    def __init__(self, output=None, topics=None, node_name: str = 'bag_recorder', **node_kw):
        super().__init__(node_name, **node_kw)
        cfg = validate(PARAMS, declare_params(self, PARAMS), where=node_name)
        if output is not None:
            cfg['output'] = str(output)
        if topics is not None:
            cfg['topics'] = list(topics)
        if not cfg['output']:
            cfg['output'] = time.strftime('bag_%Y_%m_%d-%H_%M_%S', time.gmtime())
        self.cfg = cfg
        self.output = Path(cfg['output'])
        try:
            self._exclude = re.compile(cfg['exclude']) if cfg['exclude'] else None
        except re.error as exc:
            from ..core.params import ParameterError
            raise ParameterError('exclude', f'is not a valid regular expression ({exc}): '
                                 f'{cfg["exclude"]!r}') from None
        try:
            self.writer = BagWriter(self.output, compression=cfg['compression'], chunk_size=cfg['chunk_size'],
                                    flush_period=cfg['flush_period'], split_size=cfg['split_size'],
                                    split_duration=cfg['split_duration'])
        except (BagError, OSError) as exc:
            from ..core.params import ParameterError
            raise ParameterError('output', str(exc)) from None
        self.wanted = [t if t.startswith('/') else '/' + t for t in cfg['topics']]
        from .msgs import PublishedCounts
        self.reported = PublishedCounts()
        self.subs = {}
        self.counts = collections.Counter()
        self.dropped = collections.Counter()      # queue overflow / write failures
        self.lost = collections.Counter()         # DDS 'message lost' events (total per topic)
        self._seq = {}
        self._stamp = {}
        self._q = collections.deque()
        self._cv = threading.Condition()
        self._stop = False
        self.closed = False
        self.write_error = None                   # one line: the first failed write
        self.finished = False                     # set after a failed write: the node exits
        self._t0 = time.monotonic()
        self._last_rx = self._t0
        self._thread = threading.Thread(target=self._writer_loop, name='bag_writer', daemon=True)
        self._thread.start()
        self._timer = self.create_timer(cfg['discovery_period'], self._discover)
        self._discover()

    # ----------------------------------------------------------- discovery
    def _discover(self):
        if self.closed:
            return
        graph = dict(self.get_topic_names_and_types())
        if self.wanted:
            missing = [t for t in self.wanted if t not in graph and t not in self.subs]
            if missing and not self.subs and time.monotonic() - self._t0 < self.cfg['discovery_timeout']:
                return                                        # all at once, see module doc
            cand = [t for t in self.wanted if t in graph and t not in self.subs]
        else:
            cand = [t for t in graph_topics(self, graph, self._exclude) if t not in self.subs]
        # joint_states last, and only once every other subscription has matched its
        # publishers: a lockstep plant starts when it sees our joint_states subscription.
        gated = [t for t in cand if t.endswith('/joint_states')]
        for t in cand:
            if t not in gated:
                self._subscribe(t, graph[t][0])
        if gated:
            others = [s for t, s in self.subs.items() if s is not None and not t.endswith('/joint_states')]
            matched = all(s.get_publisher_count() >= 1 for s in others)
            if matched or time.monotonic() - self._t0 >= self.cfg['discovery_timeout']:
                for t in gated:
                    self._subscribe(t, graph[t][0])
        if self.wanted and len(self.subs) == len(self.wanted):
            self._timer.cancel()

    def _subscribe(self, topic, type_name):
        from .msgs import message_class
        try:
            cls = message_class(type_name)
        except LookupError:
            self.get_logger().warning(f'{topic}: unknown message type {type_name}, not recorded')
            self.subs[topic] = None
            return
        infos = self.get_publishers_info_by_topic(topic)
        h = ''
        for i in infos:
            th = getattr(i, 'topic_type_hash', None)
            if th is not None and str(th).startswith('RIHS01_'):
                h = str(th)
                break
        add = (topic, type_name, _qos_dicts(infos, self.cfg['depth']), h or None)
        with self._cv:
            self._q.append(('topic', add))
            self._cv.notify()
        self._stamp[topic] = _stamp_kind(type_name)
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
        qos = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST,
                         depth=self.cfg['depth'], durability=DurabilityPolicy.VOLATILE)
        kw = {}
        try:
            from rclpy.event_handler import SubscriptionEventCallbacks

            def lost(info, topic=topic):
                self.lost[topic] = int(getattr(info, 'total_count', 0))
            kw['event_callbacks'] = SubscriptionEventCallbacks(message_lost=lost)
        except ImportError:
            pass
        self.subs[topic] = self.create_subscription(cls, topic, self._callback(topic), qos, raw=True, **kw)

    def _callback(self, topic):
        q, cv, maxq = self._q, self._cv, self.cfg['max_queue']
        kind = self._stamp.get(topic, '')
        reported = self.reported if topic == '/diagnostics' else None

        def cb(data, info=None):
            recv = time.time_ns()
            seq = info.get('publication_sequence_number') if isinstance(info, dict) else None
            if seq:
                last = self._seq.get(topic)
                if last is not None and seq > last + 1:
                    self.dropped[topic] += seq - last - 1
                self._seq[topic] = seq if last is None else max(seq, last)
            if kind in ('header', 'time') and len(data) >= 12:
                sec = int.from_bytes(data[4:8], 'little', signed=True)
                nsec = int.from_bytes(data[8:12], 'little')
                pub = sec * 1_000_000_000 + nsec
            elif kind == 'seq_header' and len(data) >= 16 and int.from_bytes(data[4:8], 'little') > 0:
                sec = int.from_bytes(data[8:12], 'little', signed=True)     # the first element's stamp
                nsec = int.from_bytes(data[12:16], 'little')
                pub = sec * 1_000_000_000 + nsec
            else:
                pub = info.get('source_timestamp', recv) if isinstance(info, dict) else recv
            if len(q) >= maxq:
                self.dropped[topic] += 1
                return
            q.append(('msg', (topic, data, recv, pub)))
            self.counts[topic] += 1
            self._last_rx = time.monotonic()
            if len(q) >= WAKE_BATCH:        # else the writer drains on its own every WAKE_S
                with cv:
                    cv.notify()
            if reported is not None:
                self._note_diagnostics(data)
        return cb

    def _note_diagnostics(self, data):
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.serialization import deserialize_message
        try:
            self.reported.add(deserialize_message(data, DiagnosticArray))
        except Exception:                      # noqa: BLE001 - a foreign status we cannot read
            pass

    # ----------------------------------------------------------- completeness
    def missing(self, expected=None) -> dict:
        """topic -> (reported published, received) for every recorded topic still short.
        ``expected`` (topic -> count, e.g. the harness's observer) adds to what the recorder
        itself learnt from the publishers' statuses (the larger count wins)."""
        exp = self.reported.expected()
        for t, n in (expected or {}).items():
            exp[t] = max(n, exp.get(t, 0))
        return self.reported.missing(exp, self.counts, self.topics)

    #: at stop, the recorder also waits until nothing arrived for this long: a final status
    #: still in its queue (its own count of what is due comes from the statuses it received)
    QUIET_S = 0.25

    def drain(self, spin, timeout=None, expected=None):
        """Spin until every reported message has arrived and nothing arrived for ``QUIET_S``,
        or ``timeout`` (``stop_timeout``)."""
        end = time.monotonic() + (self.cfg['stop_timeout'] if timeout is None else timeout)
        while time.monotonic() < end and not self.write_error:   # nothing more is written
            if not self.missing(expected) and time.monotonic() - self._last_rx >= self.QUIET_S:
                break
            spin()
        return self.missing(expected)

    # ----------------------------------------------------------- writer thread
    def _writer_loop(self):
        q, cv, w = self._q, self._cv, self.writer
        idle_since = time.monotonic()
        while True:
            with cv:
                if len(q) < WAKE_BATCH and not self._stop:
                    cv.wait(timeout=WAKE_S)
                if not q:
                    if self._stop:
                        return
                    if not w.failed and time.monotonic() - idle_since >= IDLE_FLUSH_S:
                        idle_since = time.monotonic()
                        try:
                            w.flush()                  # time-based chunk close while idle
                        except BagWriteError as exc:
                            self._write_failed(exc)
                    continue
            idle_since = time.monotonic()
            while q:
                kind, item = q.popleft()
                try:
                    if kind == 'topic':
                        topic, type_name, qos, h = item
                        w.add_topic(topic, type_name, qos, type_hash=h)
                    else:
                        topic, data, recv, pub = item
                        w.write(topic, data, recv, pub)
                except BagWriteError as exc:           # disk full / I/O error: stop writing
                    self._write_failed(exc)            # counted in summary()['not_recorded']
                except Exception as exc:               # noqa: BLE001 - reported in summary
                    if self.write_error is None:
                        self.write_error = f'{type(exc).__name__}: {exc}'
                    if kind == 'msg':
                        self.dropped[item[0]] += 1

    def _write_failed(self, exc):
        """The first failed write: log it once, stop writing, let the node exit."""
        if self.write_error is None:
            self.write_error = str(exc)
            self.get_logger().error(f'{exc}; the recorder stops (metadata.yaml will list what is on disk)')
            self.finished = True

    # ----------------------------------------------------------- API
    @property
    def topics(self):
        return sorted(t for t, s in self.subs.items() if s is not None)

    def summary(self) -> dict:
        md = self.writer.metadata()['rosbag2_bagfile_information']
        out = {'output': str(self.output), 'files': md['relative_file_paths'],
                'duration_s': md['duration']['nanoseconds'] * 1e-9,
                'message_count': md['message_count'],
                'topics': {t['topic_metadata']['name']: t['message_count'] for t in md['topics_with_message_count']},
                'dropped': dict(self.dropped), 'lost': dict(self.lost),
                'missing': {t: {'reported': a, 'received': b} for t, (a, b) in self.missing().items()},
                'write_error': self.write_error}
        if self.write_error:
            on_disk = out['topics']
            out['not_recorded'] = {t: n - on_disk.get(t, 0) for t, n in self.counts.items()
                                   if n - on_disk.get(t, 0) > 0}
        return out

    def close(self):
        if self.closed:
            return self.summary()
        self.closed = True
        self._timer.cancel()
        for s in self.subs.values():
            if s is not None:
                self.destroy_subscription(s)
        with self._cv:
            self._stop = True
            self._cv.notify()
        self._thread.join(timeout=30)
        try:
            self.writer.close()
        except (BagError, OSError) as exc:
            if self.write_error is None:
                self.write_error = str(exc)
        if self.writer.failed and self.write_error is None:
            # the last chunk's write failed inside writer.close() (it does not raise): was silent
            self.write_error = self.writer.failed
            self.get_logger().error(f'{self.write_error}; the recorder stops (metadata.yaml lists what is on disk)')
        return self.summary()


def format_summary(s: dict) -> str:
    lines = [f'bag_recorder: wrote {s["output"]} ({", ".join(s["files"])}): '
             f'{s["message_count"]} messages over {s["duration_s"]:.3f} s']
    for t, n in sorted(s['topics'].items()):
        d = s['dropped'].get(t, 0)
        lines.append(f'  {t}: {n}' + (f' (DROPPED {d})' if d else ''))
    for t, d in s['dropped'].items():
        if t not in s['topics'] and d:
            lines.append(f'  {t}: DROPPED {d}')
    for t, d in s.get('lost', {}).items():
        if d:
            lines.append(f'  {t}: LOST before reaching the recorder (DDS): {d}')
    for t, d in s.get('missing', {}).items():
        lines.append(f'  {t}: INCOMPLETE: its publishers reported {d["reported"]}, {d["received"]} arrived')
    for t, d in sorted(s.get('not_recorded', {}).items()):
        lines.append(f'  {t}: NOT RECORDED (write failed): {d}')
    return '\n'.join(lines)


def main(argv=None) -> int:
    from .node_util import run_node

    def report(node, rc):
        print(format_summary(node.summary()), flush=True)
        if node.write_error:
            print(f'bag_recorder: error: {node.write_error}', file=sys.stderr, flush=True)
            return WRITE_FAILED
        if rc == 0 and (sum(node.dropped.values()) or sum(node.lost.values()) or node.missing()):
            return 3
        return rc

    return run_node(BagRecorder, 'bag_recorder', argv, after=report, help_sections=[('parameters', PARAMS, '')])


if __name__ == '__main__':
    sys.exit(main())
