"""Recording where the messages are made (issue 23 item 3): the plant and the controller write
their own per-step topics (``record.dir``, admt_ros.bag.tap), the recorder takes /diagnostics,
the harness merges the parts into one bag. That bag must be the recorder's, message for message."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

rclpy = pytest.importorskip('rclpy')

from admt_ros.bag.reader import BagReader  # noqa: E402
from admt_ros.harness import run_scenario  # noqa: E402

DUR = 0.1          # 101 lockstep steps
#: two plant kinds, each with a controller (lockstep: deterministic)
SCENARIOS = ('continuum_circle_smbsc', 'prr3_rehab_fl')


def _bag(d):
    r = BagReader(d)
    seq = {}
    for m in r.messages():
        seq.setdefault(m.topic, []).append((m.publish_time, m.data))
    md = yaml.safe_load((d / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    meta = {t['topic_metadata']['name']: (t['topic_metadata']['type'], t['message_count'])
            for t in md['topics_with_message_count']}
    return r, seq, meta, md


@pytest.fixture(scope='module', params=SCENARIOS)
def both(request, tmp_path_factory):
    base = tmp_path_factory.mktemp('tap')
    out = {}
    for w in ('nodes', 'recorder'):
        res = run_scenario(request.param, mode='inprocess', duration=DUR, record_dir=base / w, record_with=w)
        out[w] = (base / w, res)
    return request.param, out


def test_tapped_bag_equals_the_recorders_message_for_message(both):
    """Per topic the same sequence of (publish_time, CDR bytes); the same topics, types and
    counts in metadata.yaml; nothing lost; the parts are gone."""
    name, out = both
    (dn, rn), (dr, rr) = out['nodes'], out['recorder']
    assert rn.record_with == 'nodes' and rr.record_with == 'recorder'
    assert not rn.lost and not rr.lost and not rn.record_merge['problems']
    r_n, seq_n, meta_n, md_n = _bag(dn)
    r_r, seq_r, meta_r, _ = _bag(dr)
    assert not r_n.problems and not r_r.problems
    assert set(meta_n) == set(meta_r) == set(rn.spec.topics)
    for topic in rn.spec.topics:
        if topic == '/diagnostics':             # wall-time figures: present in both, not equal
            assert meta_n[topic][1] > 0 and meta_r[topic][1] > 0
            continue
        assert meta_n[topic] == meta_r[topic], topic
        assert seq_n[topic] == seq_r[topic], topic
    steps = int(round(DUR / 0.001)) + 1
    js = next(t for t in meta_n if t.endswith('/joint_states'))
    assert meta_n[js][1] == steps
    # one bag: ordered by log time, the layout our reader and ros2 bag info take
    logs = [m.log_time for m in r_n.messages()]
    assert logs == sorted(logs) and md_n['message_count'] == len(logs) == r_n.message_count
    assert md_n['relative_file_paths'] == ['nodes_0.mcap']
    assert not (dn.parent / '.nodes.parts').exists()
    # the plant and controller said what they wrote, and the completeness check read it
    assert rn.expected[js] == steps
    out_topics = [t for t, (_, role) in rn.spec.topics.items() if role == 'plant' and t not in (js, '/diagnostics')]
    assert all(rn.expected[t] == meta_n[t][1] for t in out_topics)


def test_tapped_bag_analyses_to_the_same_figures(both):
    from admt_ros.analysis.cli import analyze
    _, out = both
    a, _ = analyze(out['nodes'][0])
    b, _ = analyze(out['recorder'][0])
    assert a['tracking'] and a['tracking'] == b['tracking']
    assert a['effort'] == b['effort']
    assert a.get('sperling') == b.get('sperling')


def test_tapped_bag_passes_bag_info(both):
    from admt_ros.cli import main
    _, out = both
    assert main(['bag', 'info', str(out['nodes'][0])]) == 0


def test_tapped_bytes_equal_a_raw_subscriptions(tmp_path):
    """With the harness subscribing every topic raw, each message the nodes wrote (markers,
    built as message objects and encoded by the tap, included) is byte for byte the one the
    raw subscription received."""
    res = run_scenario('continuum_circle_smbsc', mode='inprocess', duration=0.06, record_dir=tmp_path / 'b',
                       collect='all')
    r = BagReader(tmp_path / 'b')
    seen = {}
    for m in r.messages():
        seen.setdefault(m.topic, []).append(bytes(m.data))
    for topic, blobs in res.raw.items():
        if topic == '/diagnostics':
            continue
        assert seen.get(topic) == [bytes(b) for b in blobs], topic
    assert len(seen['/continuum/markers']) == 2


@pytest.mark.parametrize('what', ['a file', 'a full directory'])
def test_record_dir_that_cannot_be_used_is_one_line_naming_it(ros_domain, tmp_path, what):
    """(run_node prints a ParameterError as its one line and exits 2, as for every parameter)"""
    from rclpy.parameter import Parameter

    from admt_ros.core.params import ParameterError
    from admt_ros.ros.plant_node import PlantNode
    f = tmp_path / 'x'
    if what == 'a file':
        f.write_text('x')
    else:
        f.mkdir()
        (f / 'other').write_text('x')
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    try:
        with pytest.raises(ParameterError) as exc:
            PlantNode('fourbar', context=ctx, parameter_overrides=[Parameter('record.dir', value=str(f))])
    finally:
        rclpy.shutdown(context=ctx)
    assert str(exc.value).startswith("parameter 'record.dir': ") and '\n' not in str(exc.value), str(exc.value)


def test_tap_write_failure_is_reported_and_the_part_sealed(tmp_path, monkeypatch):
    """Disk full under a node's tap: the recorder's behaviour (docs/conventions.md, Bag faults):
    one line at the first failure, writing stops, the part is sealed with what is on disk, and
    the counts not recorded are in the summary."""
    from admt_ros.bag import writer as W
    from admt_ros.bag.tap import BagTap, format_summary
    from admt_ros.ros.msgs import JointStateCodec
    orig = W._File.write

    def write(self, data):
        if self.pos + len(data) > 40_000:
            raise OSError(28, 'No space left on device')
        return orig(self, data)
    monkeypatch.setattr(W._File, 'write', write)
    errors = []
    tap = BagTap(tmp_path / 'p', [('/a/joint_states', 'sensor_msgs/msg/JointState', None, None)],
                 chunk_size=4096, on_error=errors.append)
    codec = JointStateCodec(['a', 'b'], '', (2, 2, 0))
    for k in range(5000):
        tap.put('/a/joint_states', codec.encode(k, [k, 1.0], [0.0, 0.0]), 1000 + k, k)
    s = tap.close()
    assert len(errors) == 1 and 'No space left on device' in errors[0] and '\n' not in errors[0]
    r = BagReader(tmp_path / 'p')
    on_disk = r.topics['/a/joint_states'].message_count
    assert not r.problems and 0 < on_disk < 5000
    assert s['written'] == {'/a/joint_states': 5000} and s['not_recorded'] == {'/a/joint_states': 5000 - on_disk}
    assert 'NOT RECORDED (write failed): /a/joint_states' in format_summary(s)


def _children(pid):
    """(pid, command line) of the processes whose parent is ``pid`` (from /proc)."""
    out = []
    for d in Path('/proc').iterdir():
        if not d.name.isdigit():
            continue
        try:
            if int((d / 'stat').read_text().rsplit(')', 1)[1].split()[1]) == pid:
                out.append((int(d.name), (d / 'cmdline').read_bytes().replace(b'\0', b' ').decode()))
        except (OSError, ValueError, IndexError):
            pass
    return out


def _recovered_commands(part) -> int:
    """effort_command messages the reader's recovery finds in a part being written (0 before
    its first whole chunk)."""
    if not part.exists():
        return 0
    try:
        r = BagReader(part.parent, verify=True)
        return sum(1 for m in r.messages() if m.topic == '/continuum/effort_command')
    except Exception:                   # noqa: BLE001 - not readable yet
        return 0


def test_a_killed_nodes_part_is_merged_with_recovery(tmp_path):
    """`admt-ros run --record` (subprocess mode, the default) with the controller SIGKILLed
    once a whole chunk of its part is on disk: its unsealed part is merged with the reader's
    recovery, the one error line says so and stays true (exit 4), the merged bag is sealed
    (`bag info` exit 0) and the parts are gone."""
    bag = tmp_path / 'bag'
    part = tmp_path / '.bag.parts' / 'controller' / 'controller_0.mcap'
    p = subprocess.Popen([sys.executable, '-m', 'admt_ros.cli', 'run', 'continuum_circle_smbsc', '--duration', '60',
                          '--record', str(bag)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        # until the part holds a whole chunk with a command, as the reader's recovery reads it
        # (its size alone does not say: the header and a chunk reach the disk in several writes,
        # and a kill between them left a part with no command, beside two CPU burners)
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and _recovered_commands(part) == 0:
            time.sleep(0.05)
        ctrl = [pid for pid, cmd in _children(p.pid) if 'smbsc_controller' in cmd]
        assert len(ctrl) == 1, _children(p.pid)
        os.kill(ctrl[0], signal.SIGKILL)
        out, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    lines = [ln for ln in err.splitlines() if ln.startswith('admt-ros run: error')]
    assert p.returncode == 4 and len(lines) == 1, err
    assert 'smbsc_controller was killed by signal 9' in lines[0] and "merged from the nodes' parts" in lines[0]
    assert 'controller_0.mcap' in lines[0] and 'messages recovered' in lines[0] and 'bag reindex' not in lines[0]
    assert sorted(x.name for x in bag.iterdir()) == ['bag_0.mcap', 'metadata.yaml']
    assert not part.parent.parent.exists()
    r = BagReader(bag)
    assert not r.problems
    n_cmd = r.topics['/continuum/effort_command'].message_count
    assert 0 < n_cmd <= r.topics['/continuum/joint_states'].message_count
    from admt_ros.cli import main
    assert main(['bag', 'info', str(bag)]) == 0


def test_a_full_disk_under_the_plants_tap_is_never_silent(tmp_path, monkeypatch, capfd):
    """The plant's part stops at the first failed write (ENOSPC past 60 kB; here the last chunk,
    written at close: the write failure the writer's close() used to swallow) and is sealed;
    the plant's end line is an ERROR with the NOT RECORDED counts, and the merged bag's
    completeness check names what is missing (admt-ros run exits 5 on it)."""
    from admt_ros.bag import writer as W
    orig = W._File.write

    def write(self, data):
        if '/plant/' in str(self.path) and self.pos + len(data) > 60_000:
            raise OSError(28, 'No space left on device')
        return orig(self, data)
    monkeypatch.setattr(W._File, 'write', write)
    res = run_scenario('continuum_circle_smbsc', mode='inprocess', duration=0.3, record_dir=tmp_path / 'b')
    js = '/continuum/joint_states'
    assert res.plant_error is None and res.plant_stats['steps'] == 300      # the plant ran on
    err = [ln for ln in capfd.readouterr().err.splitlines() if '[ERROR]' in ln and 'continuum_plant' in ln]
    assert any('No space left on device' in ln for ln in err), err
    assert any('record.dir: wrote' in ln and f'NOT RECORDED (write failed): ' in ln and js in ln for ln in err), err
    reported, received = res.lost[js]
    assert reported == 301 and received < 301
    assert '/continuum/effort_command' not in res.lost          # the controller's part is whole
    r = BagReader(tmp_path / 'b')
    assert not r.problems and (r.topics[js].message_count if js in r.topics else 0) == received


def test_the_recorder_reports_a_write_that_fails_at_close(ros_domain, tmp_path, monkeypatch):
    """Found with the tap: BagWriter.close() swallows a failure of the last chunk's write, so a
    recorder whose disk filled at its final flush reported nothing. Now: write_error, the
    NOT RECORDED counts, an ERROR line."""
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import JointState

    from admt_ros.bag import writer as W
    from admt_ros.ros import recorder as R
    from admt_ros.ros.msgs import QOS
    orig = W._File.write
    full = {'on': False}

    def write(self, data):
        if full['on']:
            raise OSError(28, 'No space left on device')
        return orig(self, data)
    monkeypatch.setattr(W._File, 'write', write)
    monkeypatch.setattr(R, 'IDLE_FLUSH_S', 1e9)        # no chunk before close
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    try:
        rec = R.BagRecorder(output=tmp_path / 'rec', topics=['/t/js'], context=ctx,
                            parameter_overrides=[Parameter('flush_period', value=1e6)])
        node = rclpy.create_node('pub', context=ctx)
        pub = node.create_publisher(JointState, '/t/js', QOS)
        ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
        ex.add_node(rec)
        ex.add_node(node)
        end = time.monotonic() + 30
        while pub.get_subscription_count() < 1 and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        for k in range(5):
            pub.publish(JointState(name=['a'], position=[float(k)]))
        while rec.counts['/t/js'] < 5 and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.05)
        full['on'] = True
        s = rec.close()
        ex.shutdown()
    finally:
        rclpy.shutdown(context=ctx)
    assert s['write_error'] and 'No space left on device' in s['write_error']
    assert s['not_recorded'] == {'/t/js': 5}
    assert 'NOT RECORDED (write failed): 5' in R.format_summary(s)
