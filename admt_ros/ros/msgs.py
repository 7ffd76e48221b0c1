"""Message conversions shared by every node (pure data in, ROS messages out).

Messages are built once and refilled: constructing a sensor_msgs/JointState costs ~8 us
in rclpy, refilling one ~0.4 us, and ``publish`` serialises synchronously, so reuse is safe.
"""
from __future__ import annotations

import array
import math

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, PointStamped, PoseStamped
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import ColorRGBA
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
from visualization_msgs.msg import Marker, MarkerArray

from ..core.sim import ns_to_stamp

#: every admt_ros topic: reliable, keep-last 1000, volatile. The depth lets a recorder or
#: collector fall ~1000 messages behind (seconds at lockstep rates) before anything is lost.
QOS = QoSProfile(reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST, depth=1000,
                 durability=DurabilityPolicy.VOLATILE)

OUTPUT_TYPES = {'point': PointStamped, 'pose': PoseStamped, 'imu': Imu, 'vector': JointState}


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


def all_finite(*arrays) -> bool:
    return all(bool(np.all(np.isfinite(a))) for a in arrays)


class JointStateFiller:
    """Refills one JointState message."""

    def __init__(self, names, frame_id=''):
        self.msg = JointState()
        self.msg.name = list(names)
        self.msg.header.frame_id = frame_id

    def fill(self, t_ns, position=None, velocity=None, effort=None):
        m = self.msg
        set_stamp(m.header.stamp, t_ns)
        if position is not None:
            m.position = dbl(position)
        if velocity is not None:
            m.velocity = dbl(velocity)
        if effort is not None:
            m.effort = dbl(effort)
        return m


class TrajectoryFiller:
    def __init__(self, names):
        self.msg = JointTrajectory()
        self.msg.joint_names = list(names)
        self.point = JointTrajectoryPoint()
        self.msg.points = [self.point]

    def fill(self, t_ns, q, qd, qdd):
        set_stamp(self.msg.header.stamp, t_ns)
        p = self.point
        p.positions = dbl(q)
        p.velocities = dbl(qd)
        p.accelerations = dbl(qdd)
        self.msg.points = [p]
        return self.msg


class OutputFiller:
    """Fills the message of one core ``Output`` (point, pose, imu, vector)."""

    def __init__(self, output):
        self.kind = output.kind
        self.msg = OUTPUT_TYPES[output.kind]()
        self.msg.header.frame_id = output.frame
        if self.kind == 'vector':
            self.msg.name = list(output.labels)
        if self.kind == 'imu':
            # REP 145: orientation unknown -> covariance[0] = -1; no angular rate given
            self.msg.orientation_covariance[0] = -1.0
            self.msg.angular_velocity_covariance[0] = -1.0

    def fill(self, t_ns, output):
        m = self.msg
        set_stamp(m.header.stamp, t_ns)
        v = output.values
        if self.kind == 'point':
            m.point.x, m.point.y, m.point.z = float(v[0]), float(v[1]), float(v[2])
        elif self.kind == 'pose':
            p, o = m.pose.position, m.pose.orientation
            p.x, p.y, p.z = float(v[0]), float(v[1]), float(v[2])
            o.x, o.y, o.z, o.w = float(v[3]), float(v[4]), float(v[5]), float(v[6])
        elif self.kind == 'imu':
            a = m.linear_acceleration
            a.x, a.y, a.z = float(v[0]), float(v[1]), float(v[2])
        else:
            m.position = dbl(v)
        return m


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
        if s.kind in ('line_strip', 'line_list', 'sphere_list', 'points', 'arrow'):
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


def clock_msg(t_ns) -> Clock:
    c = Clock()
    set_stamp(c.clock, t_ns)
    return c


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
