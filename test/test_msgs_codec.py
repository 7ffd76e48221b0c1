"""Pre-serialised messages (admt_ros.ros.msgs codecs) are the messages rclpy would send."""
import numpy as np
import pytest

pytest.importorskip('rclpy')

from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from admt_ros.core import scenario as scn  # noqa: E402
from admt_ros.core.interfaces import Output  # noqa: E402
from admt_ros.ros import msgs  # noqa: E402


@pytest.mark.parametrize('names,frame,lengths', [
    (['a'], '', (0, 0, 1)), (['abc', 'd'], 'x', (2, 2, 2)), (['s1', 's2', 's3'], '/continuum/smbsc_controller', (0, 0, 3)),
    ([], '', (0, 0, 0)), (['q'], '', (1, 0, 0))])
def test_joint_state_codec_round_trip(names, frame, lengths):
    c = msgs.JointStateCodec(names, frame, lengths)
    arrs = [np.arange(n) + 0.5 + i for i, n in enumerate(lengths)]
    b = c.encode(1_500_000_123, *arrs)
    m = deserialize_message(b, JointState)
    assert list(m.name) == names and m.header.frame_id == frame
    assert (m.header.stamp.sec, m.header.stamp.nanosec) == (1, 500_000_123)
    for f, a in zip(('position', 'velocity', 'effort'), arrs):
        assert list(getattr(m, f)) == list(a)
    d = c.decode(b)
    assert d[0] == 1_500_000_123 and all(list(x) == list(a) for x, a in zip(d[1:], arrs))
    # another frame_id (another sender) or other names: not this layout -> None (slow path)
    other = JointState(name=names, position=list(arrs[0]), velocity=list(arrs[1]), effort=list(arrs[2]))
    other.header.frame_id = frame + 'x'
    assert c.decode(bytes(serialize_message(other))) is None
    assert c.decode(b[:-1]) is None


def test_joint_state_codec_refuses_non_finite():
    c = msgs.JointStateCodec(['a', 'b'], '', (2, 2, 0))
    c.encode(0, [0.0, 1.0], [0.0, 0.0], ())
    assert c.finite()
    c.encode(0, [0.0, float('nan')], [0.0, 0.0], ())
    assert not c.finite()


@pytest.mark.parametrize('kind,vals,labels', [('point', [1., 2., 3.], ()), ('pose', [1., 2., 3., 0., 0., 0., 1.], ()),
                                              ('imu', [0.1, 0.2, 9.81], ()), ('vector', [1., 2., 3., 4.], 'abcd')])
def test_output_templates_are_the_messages(kind, vals, labels):
    o = Output(kind, np.array(vals), tuple(labels), 'world')
    f = msgs.OutputFiller(o)
    b = f.fill(2_000_000_007, o)
    m = deserialize_message(b, msgs.OUTPUT_TYPES[kind])
    assert msgs.output_values(kind, m) == vals
    assert (m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id) == (2, 7, 'world')
    if kind == 'imu':     # REP 145 markers kept
        assert m.orientation_covariance[0] == -1.0 and m.angular_velocity_covariance[0] == -1.0
    assert b == msgs.OutputFiller(o).fill(2_000_000_007, o)     # zero padding: identical bytes every time


def test_trajectory_template():
    tf = msgs.TrajectoryFiller(['a', 'b', 'c'])
    m = deserialize_message(tf.fill(3, [1, 2, 3], [4, 5, 6], [7, 8, 9]), msgs.JointTrajectory)
    p = m.points[0]
    assert list(m.joint_names) == ['a', 'b', 'c'] and m.header.stamp.nanosec == 3
    assert (list(p.positions), list(p.velocities), list(p.accelerations)) == ([1, 2, 3], [4, 5, 6], [7, 8, 9])
    assert list(p.effort) == [] and (p.time_from_start.sec, p.time_from_start.nanosec) == (0, 0)


def test_finite_vector_agrees_with_isfinite():
    import numpy as np

    from admt_ros.ros.msgs import finite_vector
    big = np.finfo(float).max
    for v in ([], [0.0], [1.0, -2.0, big, -big, 1e-320], [float('nan')], [1.0, float('inf')], [-float('inf'), 0.0],
              [big, float('nan'), 3.0]):
        a = np.array(v, float)
        assert finite_vector(a) == bool(np.isfinite(a).all()), v


_SCENARIOS = sorted(p.stem for p in scn.config_dir().joinpath('scenarios').glob('*.yaml'))


@pytest.mark.parametrize('name', _SCENARIOS)
def test_marker_array_cdr_is_the_serialised_marker_array(name):
    """The plant's MarkerArray bytes, written directly (msgs.marker_array_cdr), equal rclpy's
    serialisation of the message object msgs.marker_array builds, for every shipped plant, at
    its initial state and after a few steps; and they deserialise (to the same bytes again)."""
    import numpy as np
    from rclpy.serialization import deserialize_message
    from visualization_msgs.msg import MarkerArray

    from admt_ros.ros.node_util import cdr_encoder
    enc = cdr_encoder('visualization_msgs/msg/MarkerArray')
    s = scn.load(name)
    p = scn.build_plant(s)
    x = np.asarray(p.initial_state(), float)
    t_ns = 1_234_567_890_123
    for k in range(3):
        specs = p.markers(k * p.default_dt, x)
        data, drawn = msgs.marker_array_cdr(specs, t_ns + k)
        ref = msgs.marker_array(specs, t_ns + k)
        assert data == enc(ref)
        assert drawn == bool(ref.markers) and drawn
        back = deserialize_message(data, MarkerArray)      # colours as float32: compare re-encoded
        assert enc(back) == data and [(m.ns, m.id) for m in back.markers] == [(m.ns, m.id) for m in ref.markers]
        x = p.step(k * p.default_dt, x.copy(), np.zeros(len(p.input_names)), p.default_dt)


def test_marker_array_cdr_skips_non_finite_markers_and_encodes_empty():
    import numpy as np

    from admt_ros.core.interfaces import MarkerSpec
    from admt_ros.ros.node_util import cdr_encoder
    enc = cdr_encoder('visualization_msgs/msg/MarkerArray')
    specs = [MarkerSpec('a', 0, 'line_strip', np.array([[0.0, 0.0, 0.0], [1.0, np.nan, 0.0]])),
             MarkerSpec('b', 1, 'sphere', np.array([[0.1, 0.2, 0.3]]), orientation=(0.0, 0.0, 0.6, 0.8)),
             MarkerSpec('c', 2, 'points', np.zeros((0, 3)), frame='carbody')]
    data, drawn = msgs.marker_array_cdr(specs, 5)
    ref = msgs.marker_array(specs, 5)
    assert [m.ns for m in ref.markers] == ['b', 'c'] and drawn
    assert data == enc(ref)
    empty, drawn = msgs.marker_array_cdr([], 5)
    assert empty == enc(msgs.marker_array([], 5)) and not drawn


def test_views_are_aligned_float64_and_stamped_sends_what_they_hold():
    """A compiled step writes the state's arrays into the template (Plant.step_into): the
    views are aligned, writable float64 vectors, and ``stamped`` gives the bytes ``encode``
    gives for the same arrays."""
    names = [f'j{i}' for i in range(5)]
    a = msgs.JointStateCodec(names, '', (5, 5, 5))
    b = msgs.JointStateCodec(names, '', (5, 5, 5))
    arrs = [np.arange(5) * 0.25 + i for i in range(3)]
    for v, arr in zip(a.views, arrs):
        assert v.dtype == np.float64 and v.flags.aligned and v.flags.writeable and v.flags.c_contiguous
        v[:] = arr
    assert a.stamped(2_000_000_007) == b.encode(2_000_000_007, *arrs)
    m = deserialize_message(a.stamped(3), JointState)
    assert [list(m.position), list(m.velocity), list(m.effort)] == [list(x) for x in arrs]
