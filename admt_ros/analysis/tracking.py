"""Time series from recorded topics and tracking metrics (pure numpy, no rclpy).

``SeriesStore`` turns messages (decoded ``bag.cdr.Msg`` objects or rclpy messages: only
attributes are used) into per-topic arrays keyed by the header stamp in integer ns:

* sensor_msgs/JointState      -> names, position / velocity / effort (N, k)
* trajectory_msgs/JointTrajectory -> joint_names, points[0].positions / velocities
* geometry_msgs/PointStamped  -> x, y, z;  PoseStamped -> x, y, z (position)
* sensor_msgs/Imu             -> linear_acceleration x, y, z

Tracking pairs (conventions.md): ``<ns>/joint_states`` with ``<ns>/reference`` (joint
space) and each task output ``<ns>/<name>`` with ``<ns>/<name>_reference``.  Alignment:
samples with identical stamps are paired exactly; when the two topics have different
stamps (other rates), the reference is linearly interpolated at the state stamps inside the
common time span ("interpolated").
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

JOINT_STATE = 'sensor_msgs/msg/JointState'
TRAJECTORY = 'trajectory_msgs/msg/JointTrajectory'
POINT = 'geometry_msgs/msg/PointStamped'
POSE = 'geometry_msgs/msg/PoseStamped'
IMU = 'sensor_msgs/msg/Imu'
SUPPORTED = (JOINT_STATE, TRAJECTORY, POINT, POSE, IMU)


def stamp_ns(msg) -> int:
    st = msg.header.stamp
    return int(st.sec) * 1_000_000_000 + int(st.nanosec)


@dataclass
class Series:
    topic: str
    type: str
    t_ns: list = field(default_factory=list)
    labels: tuple = ()
    fields: dict = field(default_factory=dict)      # field -> list of rows
    _cache: dict = field(default_factory=dict, repr=False)

    def __len__(self):
        return len(self.t_ns)

    @property
    def t(self) -> np.ndarray:
        return np.asarray(self.t_ns, dtype=np.int64) * 1e-9

    def array(self, name) -> np.ndarray:
        rows = self.fields.get(name, [])
        key = (name, len(rows))
        a = self._cache.get(key)
        if a is None:
            width = max((len(r) for r in rows), default=0)
            a = np.full((len(rows), width), np.nan)
            for i, r in enumerate(rows):
                a[i, :len(r)] = r
            self._cache = {key: a}
        return a


class SeriesStore:
    """Accumulates messages per topic (offline from a bag, or live from subscriptions)."""

    def __init__(self, t_start: float | None = None, t_end: float | None = None):
        self.series: dict[str, Series] = {}
        self.skipped: dict[str, str] = {}
        # keep only messages whose stamp lies in [t_start, t_end] (s of message time)
        self.lo = None if t_start is None else int(round(t_start * 1e9))
        self.hi = None if t_end is None else int(round(t_end * 1e9))

    def add(self, topic: str, type_name: str, msg, log_time_ns: int | None = None):
        if type_name not in SUPPORTED:
            self.skipped.setdefault(topic, type_name)
            return
        s = self.series.get(topic)
        if s is None:
            s = self.series[topic] = Series(topic, type_name)
        try:
            t = stamp_ns(msg)
        except AttributeError:
            t = int(log_time_ns or 0)
        if (self.lo is not None and t < self.lo) or (self.hi is not None and t > self.hi):
            return

        def put(name, values):
            s.fields.setdefault(name, []).append(np.asarray(values, dtype=float))

        if type_name == JOINT_STATE:
            if not s.labels:
                s.labels = tuple(msg.name)
            put('position', msg.position)
            put('velocity', msg.velocity)
            put('effort', msg.effort)
        elif type_name == TRAJECTORY:
            if not msg.points:
                return
            if not s.labels:
                s.labels = tuple(msg.joint_names)
            p = msg.points[0]
            put('position', p.positions)
            put('velocity', p.velocities)
        elif type_name == POINT:
            s.labels = ('x', 'y', 'z')
            put('position', (msg.point.x, msg.point.y, msg.point.z))
        elif type_name == POSE:
            s.labels = ('x', 'y', 'z')
            q = msg.pose.position
            put('position', (q.x, q.y, q.z))
        elif type_name == IMU:
            s.labels = ('x', 'y', 'z')
            a = msg.linear_acceleration
            put('position', (a.x, a.y, a.z))
        s.t_ns.append(t)

    @classmethod
    def from_simresult(cls, res, ns: str, output_labels: dict | None = None):
        """The topics a ROS run would have carried, from a batch ``core.sim.SimResult``
        (so ``build_report`` gives batch and bag results through the same code)."""
        store = cls()
        t_ns = [int(round(t * 1e9)) for t in res.t]
        labels = output_labels or {}

        def series(topic, type_name, lab, arr, field_name='position'):
            s = store.series[topic] = Series(topic, type_name, list(t_ns), tuple(lab))
            s.fields[field_name] = [np.asarray(r, dtype=float) for r in np.asarray(arr)]
            return s

        series(f'{ns}/joint_states', JOINT_STATE, res.joint_names, res.q)
        if res.q_ref is not None:
            series(f'{ns}/reference', TRAJECTORY, res.joint_names, res.q_ref)
        if res.u is not None and len(res.input_names):
            series(f'{ns}/effort_command', JOINT_STATE, res.input_names, res.u, 'effort')
        for name, arr in (res.outputs or {}).items():
            a = np.asarray(arr)
            lab = labels.get(name) or (('x', 'y', 'z') if a.shape[1] == 3 else tuple(map(str, range(a.shape[1]))))
            series(f'{ns}/{name}', POINT if len(lab) == 3 else JOINT_STATE, lab, a)
        for name, arr in (res.ref_task or {}).items():
            a = np.asarray(arr)
            lab = labels.get(name) or (('x', 'y', 'z') if a.shape[1] == 3 else tuple(map(str, range(a.shape[1]))))
            topic = f'{ns}/{name}' if name.endswith('_reference') else f'{ns}/{name}_reference'
            series(topic, POINT if len(lab) == 3 else JOINT_STATE, lab, a)
        return store

    @classmethod
    def from_reader(cls, reader, topics=None, t_start=None, t_end=None):
        store = cls(t_start, t_end)
        sel = [n for n, t in reader.topics.items() if t.type in SUPPORTED]
        if topics is not None:
            sel = [n for n in sel if n in set(topics)]
        for n, t in reader.topics.items():
            if t.type not in SUPPORTED:
                store.skipped[n] = t.type
        for raw, msg in reader.decoded(topics=sel):
            store.add(raw.topic, raw.type, msg, raw.log_time)
        return store


# --------------------------------------------------------------------------- pairing
def tracking_pairs(topics) -> list[tuple[str, str, str]]:
    """[(state_topic, reference_topic, kind)] with kind 'joint' or 'task'."""
    names = set(topics)
    pairs = []
    for n in sorted(names):
        if n.endswith('/joint_states'):
            ref = n[:-len('joint_states')] + 'reference'
            if ref in names:
                pairs.append((n, ref, 'joint'))
        elif n.endswith('_reference'):
            continue
        elif n + '_reference' in names:
            pairs.append((n, n + '_reference', 'task'))
    return pairs


def align(t_a_ns, y_a, t_b_ns, y_b):
    """Pair samples of b with a. Returns (t_s, ya, yb, how)."""
    ta = np.asarray(t_a_ns, dtype=np.int64)
    tb = np.asarray(t_b_ns, dtype=np.int64)
    # last value wins for repeated stamps (lockstep re-sends)
    ua, ia = np.unique(ta[::-1], return_index=True)
    ia = len(ta) - 1 - ia
    ub, ib = np.unique(tb[::-1], return_index=True)
    ib = len(tb) - 1 - ib
    common, ca, cb = np.intersect1d(ua, ub, return_indices=True)
    if len(common) >= 0.9 * min(len(ua), len(ub)) and len(common) > 0:
        return common * 1e-9, y_a[ia[ca]], y_b[ib[cb]], 'exact'
    lo, hi = max(ua[0], ub[0]), min(ua[-1], ub[-1])
    m = (ua >= lo) & (ua <= hi)
    tq = ua[m]
    yb = np.column_stack([np.interp(tq, ub, y_b[ib, j]) for j in range(y_b.shape[1])]) \
        if y_b.shape[1] else np.empty((len(tq), 0))
    return tq * 1e-9, y_a[ia[m]], yb, 'interpolated'


def settling_time(t, e, ref, frac=0.02):
    """First time after which |e| stays within frac * (reference peak-to-peak, or |ref| max
    when the reference is constant, floor 1e-9). NaN if it never settles."""
    span = float(np.ptp(ref)) if len(ref) else 0.0
    if span <= 1e-12:
        span = float(np.max(np.abs(ref))) if len(ref) else 0.0
    tol = max(frac * span, 1e-9)
    out = np.abs(e) > tol
    if not out.any():
        return float(t[0]) if len(t) else float('nan')
    last = np.nonzero(out)[0][-1]
    if last + 1 >= len(t):
        return float('nan')
    return float(t[last + 1])


def tracking_metrics(state: Series, ref: Series, kind: str) -> list[dict]:
    ya = state.array('position')
    yb = ref.array('position')
    la, lb = list(state.labels), list(ref.labels)
    if kind == 'joint' and lb and la:
        cols = [(la.index(n), lb.index(n), n) for n in lb if n in la]
    else:
        k = min(ya.shape[1] if ya.ndim == 2 else 0, yb.shape[1] if yb.ndim == 2 else 0)
        cols = [(j, j, (la[j] if j < len(la) else str(j))) for j in range(k)]
    if not cols or len(state) == 0 or len(ref) == 0:
        return []
    ia = [c[0] for c in cols]
    ib = [c[1] for c in cols]
    t, a, b, how = align(state.t_ns, ya[:, ia], ref.t_ns, yb[:, ib])
    if len(t) == 0:
        return []
    e = a - b
    out = []
    for j, (_, _, name) in enumerate(cols):
        ej = e[:, j]
        ok = np.isfinite(ej)
        ej_ok = ej[ok]
        out.append({'topic': state.topic, 'reference_topic': ref.topic, 'kind': kind,
                    'signal': name, 'n_samples': int(ok.sum()), 'alignment': how,
                    'mse': float(np.mean(ej_ok ** 2)) if ok.any() else float('nan'),
                    'rms': float(np.sqrt(np.mean(ej_ok ** 2))) if ok.any() else float('nan'),
                    'max_abs': float(np.max(np.abs(ej_ok))) if ok.any() else float('nan'),
                    'settling_time': settling_time(t[ok], ej_ok, b[ok, j])})
    if len(out) > 1:
        mses = np.array([o['mse'] for o in out])
        out.append({'topic': state.topic, 'reference_topic': ref.topic, 'kind': kind,
                    'signal': '*', 'n_samples': int(len(t)), 'alignment': how,
                    'mse': float(np.nanmean(mses)),
                    'rms': float(np.sqrt(np.nanmean(mses))),
                    'max_abs': float(np.nanmax([o['max_abs'] for o in out])),
                    'settling_time': float(np.nanmax([o['settling_time'] for o in out]))
                    if not any(np.isnan(o['settling_time']) for o in out) else float('nan')})
    pos = [j for j, (_, _, name) in enumerate(cols) if name in ('x', 'y', 'z')]
    if kind == 'task' and len(pos) >= 2:
        # task-space position error |p - p_d|: its mean square is the paper's end-effector MSE [m^2]
        d2 = np.sum(e[:, pos] ** 2, axis=1)
        ok = np.isfinite(d2)
        out.append({'topic': state.topic, 'reference_topic': ref.topic, 'kind': kind,
                    'signal': '|e|', 'n_samples': int(ok.sum()), 'alignment': how,
                    'mse': float(np.mean(d2[ok])) if ok.any() else float('nan'),
                    'rms': float(np.sqrt(np.mean(d2[ok]))) if ok.any() else float('nan'),
                    'max_abs': float(np.sqrt(np.max(d2[ok]))) if ok.any() else float('nan'),
                    'settling_time': float('nan')})
    return out


def effort_metrics(series: Series, field_name='effort') -> list[dict]:
    u = series.array(field_name)
    if u.size == 0 or u.shape[1] == 0:
        return []
    t_ns = np.asarray(series.t_ns, dtype=np.int64)
    _, idx = np.unique(t_ns[::-1], return_index=True)      # one row per stamp (last)
    u = u[len(t_ns) - 1 - idx]
    out = []
    for j in range(u.shape[1]):
        col = u[:, j]
        col = col[np.isfinite(col)]
        if not len(col):
            continue
        name = series.labels[j] if j < len(series.labels) else str(j)
        out.append({'topic': series.topic, 'signal': name, 'n_samples': int(len(col)),
                    'rms': float(np.sqrt(np.mean(col ** 2))), 'peak': float(np.max(np.abs(col))),
                    'total_variation': float(np.sum(np.abs(np.diff(col))))})
    return out
