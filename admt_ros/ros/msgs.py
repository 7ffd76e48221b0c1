"""Message conversions shared by every node (pure data in, ROS messages out).

Messages are built once and refilled: constructing a sensor_msgs/JointState costs ~8 us
in rclpy, refilling one ~0.4 us, and ``publish`` serialises synchronously, so reuse is safe.
"""
from __future__ import annotations

import array
import functools
import importlib
import math
import struct

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, PointStamped, PoseStamped
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import ColorRGBA
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

from ..core.graph import OUTPUT_TYPE_NAMES
from ..core.sim import ns_to_stamp

#: every admt_ros topic: reliable, keep-last 1000, volatile. The depth lets a recorder or
#: collector fall ~1000 messages behind (seconds at lockstep rates) before anything is lost.
QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=1000,
                 durability=DurabilityPolicy.VOLATILE)

OUTPUT_TYPES = {'point': PointStamped, 'pose': PoseStamped, 'imu': Imu, 'vector': JointState}
assert {k: f'{v.__module__.split(".")[0]}/msg/{v.__name__}' for k, v in OUTPUT_TYPES.items()} == OUTPUT_TYPE_NAMES


@functools.lru_cache(maxsize=None)
def message_class(type_name: str) -> type:
    """The rclpy message class of a type name ('pkg/msg/Type' or 'pkg/Type'), as the graph and
    a bag's metadata spell it. One lookup for the harness, recorder, player and analysis node;
    LookupError (one line naming the type) for a malformed name, a service or action type, or
    a package or type this process cannot import."""
    from ..bag.msgdefs import split_type
    pkg, ns, name = split_type(type_name)      # DefinitionNotFound (a LookupError) if malformed
    if ns != 'msg':
        raise LookupError(f'{type_name} is not a message type')
    try:
        cls = getattr(importlib.import_module(f'{pkg}.msg'), name)
    except (ImportError, AttributeError) as exc:
        raise LookupError(f'unknown message type {type_name!r} ({exc})') from None
    if not isinstance(cls, type):
        raise LookupError(f'unknown message type {type_name!r}')
    return cls


def dbl(a) -> array.array:
    return array.array('d', np.asarray(a, dtype=np.float64).tobytes())


def as_array(seq) -> np.ndarray:
    """A message's float64 sequence as a numpy array (zero-copy for array.array)."""
    if isinstance(seq, array.array):
        return np.frombuffer(seq, dtype=np.float64)
    return np.asarray(seq, dtype=np.float64)


def set_stamp(stamp: Time, t_ns: int) -> None:
    stamp.sec, stamp.nanosec = ns_to_stamp(int(t_ns))


def stamp_ns(stamp: Time) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def finite_vector(a: np.ndarray) -> bool:
    """Every element of a 1-D float array is finite: 0.5 µs against 1.6 µs for
    ``np.isfinite(a).all()`` on 8 elements, on the per-step path of every node (and, unlike a
    dot product with zeros, without numpy's RuntimeWarning for an infinite value)."""
    return all(map(math.isfinite, a.tolist()))


class JointStateCodec:
    """Pre-serialised sensor_msgs/JointState with fixed ``frame_id``, names and array lengths.

    ``encode`` patches the stamp and the doubles of a CDR template (no message object, no
    conversion: ``publisher.publish(bytes)``); ``decode`` checks that a raw payload has this
    exact layout (same length, frame_id, names and counts; padding ignored) and reads the
    stamp and the arrays at the cached offsets, else returns None (the caller falls back to
    ``deserialize_message``). Layout: CDR little endian (XCDR1), alignment counted from the
    byte after the 4-byte encapsulation header; sequences of doubles align to 8 only when
    they are not empty.
    """

    def __init__(self, names, frame_id: str = '', lengths=(0, 0, 0)):
        b = bytearray(b'\x00\x01\x00\x00')
        fixed = []                                   # (start, end) of the bytes that must match

        def align(n):
            b.extend(b'\x00' * ((-(len(b) - 4)) % n))

        def string(s):
            align(4)
            raw = s.encode() + b'\x00'
            start = len(b)
            b.extend(struct.pack('<I', len(raw)) + raw)
            fixed.append((start, len(b)))

        b.extend(b'\x00' * 8)                        # stamp (sec, nanosec)
        string(frame_id)
        align(4)
        fixed.append((len(b), len(b) + 4))
        b.extend(struct.pack('<I', len(names)))
        for n in names:
            string(n)
        self.offsets = []
        for n in lengths:
            align(4)
            fixed.append((len(b), len(b) + 4))
            b.extend(struct.pack('<I', n))
            if n:
                align(8)
            self.offsets.append(len(b))
            b.extend(b'\x00' * (8 * n))
        self.lengths = tuple(int(n) for n in lengths)
        self.names = tuple(names)
        self.frame_id = frame_id
        self.size = len(b)
        # bytes that must match: everything but the stamp and the doubles (padding included:
        # our own templates write zeros; a payload with other padding takes the slow path)
        cuts = sorted((o, o + 8 * n) for n, o in zip(self.lengths, self.offsets) if n)
        fixed, at = [], 12
        for s, e in cuts:
            if s > at:
                fixed.append((at, s))
            at = e
        if at < self.size:
            fixed.append((at, self.size))
        self._fixed = [(s, e, bytes(b[s:e])) for s, e in fixed]
        # the template in a numpy buffer placed so that its doubles (at 4 mod 8 from the message's
        # start) sit on 8-byte boundaries: ``views`` are then ordinary aligned float64 arrays a
        # compiled step can write into (Plant.step_into)
        raw = np.zeros(len(b) + 8, np.uint8)
        off = (4 - raw.ctypes.data) % 8
        buf = raw[off:off + len(b)]
        buf[:] = np.frombuffer(bytes(b), np.uint8)
        self._buf = buf
        self._views = [buf[o:o + 8 * n].view('<f8') for n, o in zip(self.lengths, self.offsets)]
        self._slices = [slice((o - 4) // 8, (o - 4) // 8 + n) for n, o in zip(self.lengths, self.offsets)]

    @property
    def views(self):
        """(position, velocity, effort): writable float64 views of the template's arrays; what
        is written there goes out with the next :meth:`stamped`."""
        return tuple(self._views)

    def encode(self, t_ns: int, *arrays) -> bytes:
        """CDR bytes of the message stamped t_ns with arrays (position, velocity, effort)."""
        for view, a in zip(self._views, arrays):
            if view.size:
                view[:] = a
        return self.stamped(t_ns)

    def stamped(self, t_ns: int) -> bytes:
        """CDR bytes of the message stamped t_ns with the arrays as they are in :attr:`views`."""
        buf = self._buf
        sec, nsec = ns_to_stamp(int(t_ns))
        struct.pack_into('<iI', buf, 4, sec, nsec)
        return buf.tobytes()

    def finite(self) -> bool:
        """Every double in the template is finite (what the last ``encode`` or ``stamped`` sent)."""
        for v in self._views:
            if v.size and not finite_vector(v):
                return False
        return True

    def decode(self, data):
        """(t_ns, position, velocity, effort) as read-only float64 arrays, or None."""
        if len(data) != self.size:
            return None
        for s, e, want in self._fixed:
            if data[s:e] != want:
                return None
        sec, nsec = struct.unpack_from('<iI', data, 4)
        a = np.frombuffer(data, dtype='<f8', offset=4, count=(self.size - 4) // 8)
        sl = self._slices
        return sec * 1_000_000_000 + nsec, a[sl[0]], a[sl[1]], a[sl[2]]


class TemplateCodec:
    """Pre-serialised message of fixed layout (fixed strings and array lengths; the first field
    a std_msgs/Header): ``encode(t_ns, values)`` patches the stamp and the float64 fields of a
    CDR template (``publisher.publish(bytes)``).

    The template is found, not computed: the message is serialised with distinct sentinel
    values in the float64 fields, each sentinel is located in the bytes (exactly once), and the
    true length is the shortest prefix ``deserialize_message`` accepts (``serialize_message``
    appends a few bytes of uninitialised memory). ``fields``: attribute paths, each a float64
    scalar or a sequence of float64 (``'point.x'``, ``'points.0.positions'``).
    """

    def __init__(self, msg, fields):
        from rclpy.serialization import deserialize_message, serialize_message
        self.fields = list(fields)
        sizes, k = [], 0
        for path in self.fields:
            cur = _get(msg, path)
            n = 1 if isinstance(cur, float) else len(cur)
            vals = [_sentinel(k + i) for i in range(n)]
            k += n
            _set(msg, path, vals[0] if isinstance(cur, float) else vals)
            sizes.append(n)
        msg.header.stamp.sec, msg.header.stamp.nanosec = 0x5A5A5A5A, 0x3C3C3C3C
        raw = _zero_padded_cdr(msg)
        if raw is None:          # rclpy's serialiser: alignment padding is uninitialised memory
            raw = bytes(serialize_message(msg))
            size = next(L for L in range(max(4, len(raw) - 16), len(raw) + 1) if _decodes(raw[:L], type(msg)))
            raw = raw[:size]
        size = len(raw)
        if struct.unpack_from('<iI', raw, 4) != (0x5A5A5A5A, 0x3C3C3C3C):
            raise ValueError(f'{type(msg).__name__}: the stamp is not the first field')
        offsets = []
        for i in range(k):
            pat = struct.pack('<d', _sentinel(i))
            at = raw.find(pat)
            if at < 0 or raw.find(pat, at + 1) >= 0:
                raise ValueError(f'{type(msg).__name__}: float64 field {i} not found once in the template')
            offsets.append(at)
        buf = bytearray(raw)
        for at in offsets:
            buf[at:at + 8] = b'\x00' * 8
        self._buf = buf
        # contiguous runs of doubles over the flat list of every field's values
        self._runs, i = [], 0
        while i < k:
            j = i + 1
            while j < k and offsets[j] - offsets[j - 1] == 8:
                j += 1
            self._runs.append((np.frombuffer(buf, dtype='<f8', count=j - i, offset=offsets[i]), i, j))
            i = j
        self._sizes = sizes
        self.size = size
        self.msg_type = type(msg)

    def encode(self, t_ns: int, *values) -> bytes:
        """CDR bytes stamped t_ns, one value (scalar or sequence) per field, in order."""
        flat = values[0] if len(values) == 1 else np.concatenate([np.atleast_1d(v) for v in values])
        return self.encode_flat(t_ns, flat)

    def encode_flat(self, t_ns: int, flat) -> bytes:
        """CDR bytes stamped t_ns with every field's values concatenated in ``flat``."""
        buf = self._buf
        sec, nsec = ns_to_stamp(int(t_ns))
        struct.pack_into('<iI', buf, 4, sec, nsec)
        for view, i, j in self._runs:
            view[:] = flat[i:j]
        return bytes(buf)


def _zero_padded_cdr(msg):
    """The message's CDR with zero padding (admt_ros.bag.cdr), checked against rmw's decoder, so
    templates are byte-identical run to run; None if that codec cannot do this type."""
    try:
        from ..bag.cdr import codec_for
        mod = type(msg).__module__.split('.')[0]
        raw = codec_for(f'{mod}/msg/{type(msg).__name__}').encode(msg)
    except Exception:               # noqa: BLE001 - fall back to rclpy's serialiser
        return None
    return raw if _decodes(raw, type(msg)) else None


def _sentinel(i: int) -> float:
    return struct.unpack('<d', struct.pack('<Q', 0x7FE5A5A500000000 | (0x1000 + i * 0x11)))[0]


def _decodes(data, cls) -> bool:
    from rclpy.serialization import deserialize_message
    try:
        deserialize_message(data, cls)
        return True
    except Exception:           # noqa: BLE001 - rmw refuses a truncated payload
        return False


def _get(obj, path):
    for part in path.split('.'):
        obj = obj[int(part)] if part.isdigit() else getattr(obj, part)
    return obj


def _set(obj, path, value):
    parts = path.split('.')
    for part in parts[:-1]:
        obj = obj[int(part)] if part.isdigit() else getattr(obj, part)
    setattr(obj, parts[-1], value)


class TrajectoryFiller:
    """trajectory_msgs/JointTrajectory with one point (positions, velocities, accelerations),
    pre-serialised: ``fill`` returns the CDR bytes."""

    def __init__(self, names):
        msg = JointTrajectory()
        msg.joint_names = list(names)
        p = JointTrajectoryPoint()
        n = len(names)
        p.positions, p.velocities, p.accelerations = [0.0] * n, [0.0] * n, [0.0] * n
        msg.points = [p]
        self.codec = TemplateCodec(msg, ['points.0.positions', 'points.0.velocities', 'points.0.accelerations'])
        self.n = n
        self._flat = np.zeros(3 * n)

    def fill(self, t_ns, q, qd, qdd) -> bytes:
        n = self.n
        flat = self._flat
        flat[:n], flat[n:2 * n], flat[2 * n:] = q, qd, qdd
        return self.codec.encode_flat(t_ns, flat)


class OutputFiller:
    """The message of one core ``Output`` (point, pose, imu, vector), pre-serialised:
    ``fill`` returns the CDR bytes."""

    FIELDS = {'point': ['point.x', 'point.y', 'point.z'],
              'pose': ['pose.position.x', 'pose.position.y', 'pose.position.z', 'pose.orientation.x',
                       'pose.orientation.y', 'pose.orientation.z', 'pose.orientation.w'],
              'imu': ['linear_acceleration.x', 'linear_acceleration.y', 'linear_acceleration.z'],
              'vector': ['position']}

    def __init__(self, output):
        self.kind = output.kind
        msg = OUTPUT_TYPES[output.kind]()
        msg.header.frame_id = output.frame
        if self.kind == 'vector':
            msg.name = list(output.labels)
            msg.position = [0.0] * len(output.values)
        if self.kind == 'imu':
            # REP 145: orientation unknown -> covariance[0] = -1; no angular rate given
            msg.orientation_covariance[0] = -1.0
            msg.angular_velocity_covariance[0] = -1.0
        self.codec = TemplateCodec(msg, self.FIELDS[self.kind])

    def fill(self, t_ns, output) -> bytes:
        return self.codec.encode_flat(t_ns, np.asarray(output.values, dtype=float))


def output_values(kind, msg) -> list:
    """Inverse of OutputFiller: the numbers of an output message."""
    if kind == 'point':
        return [msg.point.x, msg.point.y, msg.point.z]
    if kind == 'pose':
        p, o = msg.pose.position, msg.pose.orientation
        return [p.x, p.y, p.z, o.x, o.y, o.z, o.w]
    if kind == 'imu':
        a = msg.linear_acceleration
        return [a.x, a.y, a.z]
    return list(msg.position)


MARKER_TYPES = {'line_strip': Marker.LINE_STRIP, 'line_list': Marker.LINE_LIST, 'sphere_list': Marker.SPHERE_LIST,
                'points': Marker.POINTS, 'sphere': Marker.SPHERE, 'cube': Marker.CUBE,
                'cylinder': Marker.CYLINDER, 'arrow': Marker.ARROW}


#: marker kinds drawn from their points (the pose stays the identity)
_LIST_KINDS = ('line_strip', 'line_list', 'sphere_list', 'points', 'arrow')


def marker_array(specs, t_ns) -> MarkerArray:
    out = MarkerArray()
    for s in specs:
        m = Marker()
        set_stamp(m.header.stamp, t_ns)
        m.header.frame_id = s.frame
        m.ns = s.ns
        m.id = int(s.id)
        m.type = MARKER_TYPES[s.kind]
        m.action = Marker.ADD
        pts = np.asarray(s.points, float).reshape(-1, 3)
        if not np.all(np.isfinite(pts)):
            continue
        if s.kind in _LIST_KINDS:
            m.points = [Point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in pts]
            m.pose.orientation.w = 1.0
        else:
            m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(c) for c in pts[0])
            (m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z,
             m.pose.orientation.w) = (float(c) for c in s.orientation)
        m.scale.x, m.scale.y, m.scale.z = (float(c) for c in s.scale)
        m.color = ColorRGBA(r=float(s.color[0]), g=float(s.color[1]), b=float(s.color[2]), a=float(s.color[3]))
        out.markers.append(m)
    return out


class _Cdr:
    """A little-endian XCDR1 body being written (alignment counted after the 4-byte header)."""

    __slots__ = ('b',)

    def __init__(self):
        self.b = bytearray(b'\x00\x01\x00\x00')

    def align(self, n):
        pad = (-(len(self.b) - 4)) % n
        if pad:
            self.b += bytes(pad)

    def pack(self, align, fmt, *v):
        self.align(align)
        self.b += struct.pack(fmt, *v)

    def string(self, s):
        raw = s.encode()
        self.pack(4, '<I', len(raw) + 1)
        self.b += raw + b'\x00'


def marker_array_cdr(specs, t_ns) -> tuple[bytes, bool]:
    """(the CDR bytes of ``marker_array(specs, t_ns)``, whether it holds a marker), written
    directly: 20-60 us against 0.4-0.6 ms for building the Marker objects on the plant's step
    thread plus their encoding on the bag tap's thread (which held the GIL for as long).
    Byte-equal to rclpy's serialisation of ``marker_array`` (test_msgs_codec, every plant)."""
    w = _Cdr()
    keep = []
    for s in specs:
        pts = np.asarray(s.points, float).reshape(-1, 3)
        if pts.size and not finite_vector(pts.ravel()):
            continue
        keep.append((s, pts))
    w.pack(4, '<I', len(keep))
    sec, nsec = ns_to_stamp(int(t_ns))
    for s, pts in keep:
        w.pack(4, '<iI', sec, nsec)
        w.string(s.frame)
        w.string(s.ns)
        w.pack(4, '<iii', int(s.id), MARKER_TYPES[s.kind], Marker.ADD)
        if s.kind in _LIST_KINDS:
            pose = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
        else:
            pose = (*(float(c) for c in pts[0]), *(float(c) for c in s.orientation))
        w.pack(8, '<7d', *pose)
        w.pack(8, '<3d', *(float(c) for c in s.scale))
        w.pack(4, '<4f', *(float(c) for c in s.color))
        w.pack(4, '<iI?', 0, 0, False)               # lifetime, frame_locked
        if s.kind in _LIST_KINDS:
            w.pack(4, '<I', len(pts))
            if len(pts):
                w.align(8)
                w.b += pts.astype('<f8').tobytes()
        else:
            w.pack(4, '<I', 0)
        w.b += _MARKER_TAIL           # 4-aligned here: after a uint32 or a double
    return bytes(w.b), bool(keep)


def _marker_tail() -> bytes:
    """A Marker's fields after ``points``, all empty (colors, texture_resource, texture, uv
    coordinates, text, mesh_resource, mesh_file, mesh_use_embedded_materials): the same bytes
    wherever they start on a 4-byte boundary (nothing in them aligns to 8)."""
    w = _Cdr()
    w.pack(4, '<I', 0)                            # colors
    w.string('')                                  # texture_resource
    w.pack(4, '<iI', 0, 0)                        # texture: header stamp, frame_id, format, data
    w.string('')
    w.string('')
    w.pack(4, '<I', 0)
    w.pack(4, '<I', 0)                            # uv_coordinates
    w.string('')                                  # text
    w.string('')                                  # mesh_resource
    w.string('')                                  # mesh_file: filename, data
    w.pack(4, '<I', 0)
    w.pack(1, '<?', False)                        # mesh_use_embedded_materials
    return bytes(w.b[4:])


_MARKER_TAIL = _marker_tail()


def clock_cdr(t_ns) -> bytes:
    """rosgraph_msgs/Clock as CDR (what a raw subscription receives): header and the stamp."""
    return b'\x00\x01\x00\x00' + struct.pack('<iI', *ns_to_stamp(int(t_ns)))


def diagnostic_array(t_ns, name, hardware_id, level, message, values: dict) -> DiagnosticArray:
    arr = DiagnosticArray()
    set_stamp(arr.header.stamp, t_ns)
    st = DiagnosticStatus(level=level, name=name, message=message, hardware_id=hardware_id)
    st.values = [KeyValue(key=str(k), value=_fmt(v)) for k, v in values.items()]
    arr.status = [st]
    return arr


def _fmt(v) -> str:
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else str(v)
    return str(v)


class PublishedCounts:
    """What our nodes report publishing, from their /diagnostics statuses (``published:<topic>``
    values, see docs/conventions.md): expected[topic] = sum over publishers of the latest
    count minus the count of the first status seen from that publisher (zero when that first
    status is its 'started' / 'ready' event, i.e. it was seen from the start)."""

    START_EVENTS = ('started', 'ready')

    def __init__(self):
        self.first = {}
        self.latest = {}
        self.final = {}             # hardware_id -> the values of its 'finished' (or ERROR) status

    def add(self, arr) -> None:
        for st in arr.status:
            counts = {kv.key[10:]: int(kv.value) for kv in st.values if kv.key.startswith('published:')}
            # a node writing its own bag (record.dir) reports written:<topic>: the bag must hold
            # the larger of what it sent and what it wrote
            for kv in st.values:
                if kv.key.startswith('written:'):
                    counts[kv.key[8:]] = max(counts.get(kv.key[8:], 0), int(kv.value))
            if not counts:
                continue
            hid = st.hardware_id
            if hid not in self.first:
                self.first[hid] = {} if st.message in self.START_EVENTS else counts
            self.latest[hid] = counts
            if st.message == 'finished' or st.level == DiagnosticStatus.ERROR:     # its last status
                self.final[hid] = {kv.key: kv.value for kv in st.values}

    def expected(self) -> dict:
        out = {}
        for hid, counts in self.latest.items():
            base = self.first.get(hid, {})
            for topic, n in counts.items():
                out[topic] = out.get(topic, 0) + n - base.get(topic, 0)
        return out

    @staticmethod
    def missing(expected: dict, received: dict, topics=None) -> dict:
        """topic -> (reported, received) where fewer arrived than were reported."""
        return {t: (n, received.get(t, 0)) for t, n in sorted(expected.items())
                if (topics is None or t in topics) and received.get(t, 0) < n}
