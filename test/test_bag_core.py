"""Pure bag core: rosbag2-style MCAP writer/reader, CDR codec, splitting, damage, reindex."""
import os

import numpy as np
import pytest
import yaml

from admt_ros.bag import msgdefs
from admt_ros.bag.cdr import CdrError, codec_for
from admt_ros.bag.reader import BagReader
from admt_ros.bag.reindex import reindex
from admt_ros.bag.writer import BagError, BagWriter

JS = 'sensor_msgs/msg/JointState'


def _js(k, n=2):
    return {'header': {'stamp': {'sec': k // 1000, 'nanosec': (k % 1000) * 1_000_000},
                       'frame_id': ''},
            'name': [f'j{i}' for i in range(n)], 'position': [0.001 * k + i for i in range(n)],
            'velocity': [float(k)] * n, 'effort': []}


def _write(d, n=500, **kw):
    c = codec_for(JS)
    w = BagWriter(d, **kw)
    w.add_topic('/p/joint_states', JS)
    w.add_topic('/p/effort_command', JS)
    sent = []
    for k in range(n):
        b = c.encode(_js(k))
        t = 1_000_000_000 + k * 1_000_000
        w.write('/p/joint_states', b, t, k * 1_000_000)
        w.write('/p/effort_command', b[:], t + 1, k * 1_000_000)
        sent.append(('/p/joint_states', b))
        sent.append(('/p/effort_command', b))
    w.close()
    return sent


def test_full_text_is_rosbag2_concatenation():
    txt = msgdefs.full_text(JS)
    sep = '=' * 80 + '\n'
    parts = txt.split('\n' + sep)
    assert parts[0] == msgdefs.msg_text(JS)
    assert parts[1].startswith('MSG: std_msgs/Header\n')
    assert parts[2].startswith('MSG: builtin_interfaces/Time\n')
    assert len(parts) == 3
    # each dependency once, even when used twice (Imu has 3 Vector3/Quaternion fields)
    imu = msgdefs.full_text('sensor_msgs/msg/Imu')
    assert imu.count('MSG: geometry_msgs/Vector3\n') == 1
    assert msgdefs.type_hash(JS).startswith('RIHS01_') and len(msgdefs.type_hash(JS)) == 71


def test_codec_roundtrip_and_errors():
    c = codec_for('trajectory_msgs/msg/JointTrajectory')
    msg = {'header': {'stamp': {'sec': 1, 'nanosec': 2}, 'frame_id': 'w'},
           'joint_names': ['a', 'b'],
           'points': [{'positions': [1.0, 2.0], 'velocities': [0.5, 0.25], 'accelerations': [],
                       'effort': [], 'time_from_start': {'sec': 0, 'nanosec': 0}}]}
    b = c.encode(msg)
    m = c.decode(b)
    assert m.header.stamp.nanosec == 2 and m.joint_names == ['a', 'b']
    assert np.array_equal(m.points[0].positions, [1.0, 2.0])
    assert c.encode(m) == b
    with pytest.raises(CdrError, match='truncated'):
        c.decode(b[:20])


def test_roundtrip_bytes_metadata_and_independent_decoder(tmp_path):
    d = tmp_path / 'bag'
    sent = _write(d, 300, compression='zstd', chunk_size=8192)
    meta = yaml.safe_load((d / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == 9 and meta['storage_identifier'] == 'mcap'
    assert meta['message_count'] == 600 and meta['relative_file_paths'] == ['bag_0.mcap']
    assert meta['ros_distro'] == 'jazzy'
    tm = {t['topic_metadata']['name']: t for t in meta['topics_with_message_count']}
    assert tm['/p/joint_states']['message_count'] == 300
    md = tm['/p/joint_states']['topic_metadata']
    assert md['type'] == JS and md['serialization_format'] == 'cdr'
    assert md['offered_qos_profiles'][0]['reliability'] == 'reliable'
    assert md['type_description_hash'] == msgdefs.type_hash(JS)
    assert meta['duration']['nanoseconds'] == 299 * 1_000_000 + 1
    r = BagReader(d)
    got = [(m.topic, m.data) for m in r.messages()]
    assert got == sent and not r.problems
    # an independent reader (mcap + mcap_ros2) decodes the same file
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    with open(d / 'bag_0.mcap', 'rb') as fh:
        rd = make_reader(fh, decoder_factories=[DecoderFactory()])
        assert rd.get_header().profile == 'ros2'
        n = 0
        for sc, ch, m, ros in rd.iter_decoded_messages(topics=['/p/joint_states']):
            assert sc.encoding == 'ros2msg' and ch.message_encoding == 'cdr'
            assert 'offered_qos_profiles' in ch.metadata and 'topic_type_hash' in ch.metadata
            assert list(ros.position) == pytest.approx(_js(n)['position'])
            n += 1
        assert n == 300
        assert len(rd.get_summary().chunk_indexes) > 1


@pytest.mark.parametrize('compression', ['none', 'lz4'])
def test_compression_options(tmp_path, compression):
    d = tmp_path / compression
    sent = _write(d, 100, compression=compression)
    assert [(m.topic, m.data) for m in BagReader(d).messages()] == sent


def test_split_by_size_and_duration(tmp_path):
    d = tmp_path / 'size'
    sent = _write(d, 2000, split_size=40_000, chunk_size=4096)
    meta = yaml.safe_load((d / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert len(meta['relative_file_paths']) >= 3
    assert meta['relative_file_paths'][1] == 'size_1.mcap'
    assert sum(f['message_count'] for f in meta['files']) == 4000
    assert [(m.topic, m.data) for m in BagReader(d).messages()] == sent
    d2 = tmp_path / 'dur'
    _write(d2, 1000, split_duration=0.25)
    meta = yaml.safe_load((d2 / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert len(meta['files']) == 4
    assert all(f['duration']['nanoseconds'] < 250_000_000 for f in meta['files'])


def test_truncated_file_reads_what_it_can_and_reindexes(tmp_path):
    d = tmp_path / 'bag'
    sent = _write(d, 1000, chunk_size=4096)
    f = d / 'bag_0.mcap'
    data = f.read_bytes()
    f.write_bytes(data[:len(data) // 2])
    (d / 'metadata.yaml').unlink()
    r = BagReader(d)
    assert len(r.problems) == 1 and 'bag_0.mcap' in r.problems[0] and 'at byte' in r.problems[0]
    got = [(m.topic, m.data) for m in r.messages()]
    assert 0 < len(got) < len(sent) and got == sent[:len(got)]
    out = reindex(d)
    assert out['repaired'] == ['bag_0.mcap'] and out['message_count'] == len(got)
    r2 = BagReader(d)
    assert not r2.problems and r2.metadata['message_count'] == len(got)
    assert [(m.topic, m.data) for m in r2.messages()] == got
    assert (d / 'bag_0.mcap.damaged').exists()


def test_corrupt_chunk_and_bad_files(tmp_path):
    d = tmp_path / 'bag'
    _write(d, 1000, chunk_size=4096)
    f = d / 'bag_0.mcap'
    data = bytearray(f.read_bytes())
    mid = len(data) // 2
    data[mid:mid + 16] = b'\xff' * 16
    data = data[:-200]               # and no footer: forces the scanning path
    f.write_bytes(bytes(data))
    r = BagReader(d)
    assert r.problems and 'bag_0.mcap' in r.problems[0]
    n = sum(1 for _ in r.messages())         # the damaged chunk's records still parse: kept, said
    assert 0 < n <= 2000 and (n < 2000 or any('not verified' in p for p in r.problems))
    junk = tmp_path / 'junk'
    junk.mkdir()
    (junk / 'x_0.mcap').write_bytes(b'hello world, not mcap')
    with pytest.raises(BagError, match='x_0.mcap'):
        BagReader(junk)
    (tmp_path / 'empty').mkdir()
    with pytest.raises(BagError, match='no .mcap'):
        BagReader(tmp_path / 'empty')


def test_missing_topic_lists_topics_and_unknown_type_skipped(tmp_path):
    d = tmp_path / 'bag'
    w = BagWriter(d)
    w.add_topic('/p/joint_states', JS)
    w.add_topic('/weird', 'nopkg/msg/Nothing')
    w.write('/p/joint_states', codec_for(JS).encode(_js(0)), 1)
    w.write('/weird', b'\x00\x01\x00\x00abcd', 2)
    w.close()
    r = BagReader(d)
    with pytest.raises(BagError, match=r"'/nope'.*/p/joint_states.*/weird"):
        r.require('/nope')
    out = list(r.decoded())
    assert [raw.topic for raw, _ in out] == ['/p/joint_states']
    assert any('unknown message type' in p and '/weird' in p for p in r.problems)


def test_writer_refuses_nonempty_dir_and_bad_compression(tmp_path):
    from admt_ros.core.params import ParameterError
    d = tmp_path / 'bag'
    _write(d, 2)
    with pytest.raises(BagError, match='not empty'):
        BagWriter(d)
    with pytest.raises(ParameterError, match="'compression'"):
        BagWriter(tmp_path / 'b2', compression='gzip')
    assert os.path.exists(d / 'metadata.yaml')


def test_corrupt_chunk_in_indexed_file_is_skipped_not_decoded(tmp_path):
    d = tmp_path / 'bag'
    sent = _write(d, 1000, chunk_size=4096, compression='zstd')
    f = d / 'bag_0.mcap'
    from mcap.reader import make_reader
    with open(f, 'rb') as fh:
        ci = make_reader(fh).get_summary().chunk_indexes
    assert len(ci) > 4
    data = bytearray(f.read_bytes())
    mid = ci[len(ci) // 2].chunk_start_offset + 80
    data[mid:mid + 32] = b'\x13' * 32          # footer and index intact, one chunk damaged
    f.write_bytes(bytes(data))
    r = BagReader(d)
    got = [(m.topic, m.data) for m in r.messages()]
    bad = ci[len(ci) // 2]
    stale = any('bag_0.mcap' in p and f'byte {bad.chunk_start_offset}' in p and 'not verified' in p
                for p in r.problems)
    assert stale or any('bag_0.mcap' in p and 'chunk skipped' in p for p in r.problems)
    assert 0 < len(got) <= len(sent)
    garbled = [g for g in got if g not in set(sent)]
    assert stale or not garbled                 # nothing garbled is returned unless said so
    assert len(garbled) <= 2 * 4096 // 40       # at most the damaged chunk's messages
    assert [g for g in sent if g in set(got)] == [g for g in got if g in set(sent)]    # order kept


def test_independent_rosbag2_reader_opens_split_bag(tmp_path):
    """rosbags' rosbag2 Reader (metadata.yaml v9, MCAP storage, its own msg parser) reads us."""
    from pathlib import Path
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore, get_types_from_msg
    d = tmp_path / 'bag'
    sent = _write(d, 600, split_size=30_000, chunk_size=4096, compression='zstd')
    with Reader(Path(d)) as r:
        assert r.message_count == len(sent) and r.ros_distro == 'jazzy'
        assert len(yaml.safe_load((d / 'metadata.yaml').read_text())['rosbag2_bagfile_information']['files']) >= 2
        conns = {c.topic: c for c in r.connections}
        c = conns['/p/joint_states']
        assert c.msgtype == JS and c.msgcount == 600
        assert c.ext.serialization_format == 'cdr'
        assert c.ext.offered_qos_profiles[0].depth == 1000
        ts = get_typestore(Stores.EMPTY)
        ts.register(get_types_from_msg(c.msgdef.data, c.msgtype))
        got = [(conn.topic, bytes(raw)) for conn, _, raw in r.messages()]
        assert sorted(got) == sorted(sent)
        first = next(raw for conn, _, raw in r.messages(connections=[c]))
        m = ts.deserialize_cdr(first, JS)
        assert list(m.position) == pytest.approx(_js(0)['position']) and list(m.name) == ['j0', 'j1']


def test_bag_cli_info_reindex_convert(tmp_path, capsys):
    import argparse
    import json as _json

    from admt_ros.bag import bag_cli
    d = tmp_path / 'bag'
    _write(d, 50)
    ap = argparse.ArgumentParser()
    bag_cli.add_arguments(ap)
    assert bag_cli.run(ap.parse_args(['info', str(d), '--json'])) == 0
    info = _json.loads(capsys.readouterr().out)
    assert info['topics']['/p/joint_states'] == {'type': JS, 'count': 50}
    assert info['publish_time_start_s'] == 0.0 and info['publish_time_end_s'] == pytest.approx(0.049)
    assert bag_cli.run(ap.parse_args(['convert', str(d), str(tmp_path / 'z'), '--compression', 'lz4',
                                      '--topic', '/p/joint_states'])) == 0
    r = BagReader(tmp_path / 'z')
    assert list(r.topics) == ['/p/joint_states']
    assert [m.data for m in r.messages()] == [m.data for m in BagReader(d).messages(topics=['/p/joint_states'])]
    assert bag_cli.run(ap.parse_args(['reindex', str(d)])) == 0
    assert 'repaired nothing' in capsys.readouterr().out
    assert bag_cli.run(ap.parse_args(['info', str(tmp_path / 'nothing')])) == 1
    assert 'does not exist' in capsys.readouterr().err


def test_generated_decoder_equals_reference_interpreter():
    """The generated little-endian decoder and the reference interpreter agree, and a
    truncated payload still gives the interpreter's one-line CdrError."""
    from admt_ros.bag.cdr import Codec
    msg = {'header': {'stamp': {'sec': 5, 'nanosec': 9}, 'frame_id': 'abc'},
           'status': [{'level': 2, 'name': 'n1', 'message': 'm', 'hardware_id': 'h',
                       'values': [{'key': 'k', 'value': 'v'}, {'key': 'k2', 'value': ''}]},
                      {'level': 0, 'name': '', 'message': '', 'hardware_id': '', 'values': []}]}
    for ty, m in (('diagnostic_msgs/msg/DiagnosticArray', msg),
                  ('sensor_msgs/msg/Imu', {'header': msg['header'], 'orientation_covariance': [1.0] * 9,
                                           'angular_velocity_covariance': [2.0] * 9,
                                           'linear_acceleration_covariance': [3.0] * 9,
                                           'linear_acceleration': {'x': 1.0, 'y': 2.0, 'z': 3.0}}),
                  (JS, _js(7, 3))):
        c = Codec(ty, msgdefs.full_text(ty))
        b = c.encode(m)
        fast = c.decode(b)
        ref = c.interpret(b)
        assert fast == ref and c.encode(fast) == b
        with pytest.raises(CdrError, match='truncated or malformed'):
            c.decode(b[:len(b) - 3] if ty != 'sensor_msgs/msg/Imu' else b[:30])


def _mcap_by_hand(path, chunks, use_chunking=True):
    """An MCAP file from the mcap library's Writer; ``chunks`` = lists of log times, each
    list one chunk (written in that order)."""
    from mcap.writer import Writer
    c = codec_for(JS)
    with open(path, 'wb') as fh:
        w = Writer(fh, chunk_size=1 << 40, use_chunking=use_chunking)
        w.start(profile='ros2')
        sid = w.register_schema(JS, 'ros2msg', msgdefs.full_text(JS).encode())
        cid = w.register_channel('/p/joint_states', 'cdr', sid)
        for times in chunks:
            for t in times:
                w.add_message(cid, log_time=t, publish_time=t, data=c.encode(_js(t)), sequence=t)
            w.flush()
        w.finish()


def test_overlapping_and_unsorted_chunks_come_out_in_log_time_order(tmp_path):
    f = tmp_path / 'x_0.mcap'
    _mcap_by_hand(f, [[0, 10, 20, 30], [5, 15, 25], [3, 1, 2], [40, 50], [45]])
    for verify in (False, True):
        r = BagReader(f, verify=verify)
        got = [m.log_time for m in r.messages()]
        assert got == sorted(got) and len(got) == 13 and not r.problems
        assert [m.log_time for m in r.messages(start_ns=10, end_ns=40)] == [t for t in got if 10 <= t <= 40]
    from mcap.reader import make_reader                          # the same order as mcap's own reader
    with open(f, 'rb') as fh:
        assert [m.log_time for _, _, m in make_reader(fh).iter_messages()] == got


def test_time_window_on_many_chunks(tmp_path):
    d = tmp_path / 'bag'
    _write(d, 600, chunk_size=2048)
    r = BagReader(d)
    allm = [(m.topic, m.log_time) for m in r.messages()]
    lo, hi = allm[0][1], allm[-1][1]
    for a, b in ((lo, hi), (lo + 1, hi - 1), (lo + 123_456_789, lo + 234_567_890), (hi, hi), (hi + 1, None)):
        want = [x for x in allm if x[1] >= a and (b is None or x[1] <= b)]
        assert [(m.topic, m.log_time) for m in r.messages(start_ns=a, end_ns=b)] == want


def test_unchunked_mcap_is_read_by_scanning(tmp_path):
    f = tmp_path / 'u_0.mcap'
    _mcap_by_hand(f, [[1, 2, 3], [4, 5]], use_chunking=False)
    r = BagReader(f)
    assert [m.log_time for m in r.messages()] == [1, 2, 3, 4, 5] and not r.problems
    assert BagReader(f, verify=True).message_count == 5
    assert reindex(tmp_path)['repaired'] == []                   # valid as it is


@pytest.mark.parametrize('compression', ['none', 'zstd'])
def test_our_chunk_builder_writes_mcaps_bytes(tmp_path, monkeypatch, compression):
    """The writer's chunk builder (one pack per message record, a flat message index: less of
    the GIL while a node's tap thread ends a chunk) writes the bytes mcap's own builder does:
    a bag written both ways, several chunks and two topics, byte for byte."""
    from mcap._chunk_builder import ChunkBuilder

    from admt_ros.bag import writer as wmod
    seen = []
    real = wmod._fast_chunks
    monkeypatch.setattr(wmod, '_fast_chunks', lambda w: seen.append(type(real(w)._Writer__chunk_builder)) or w)
    _write(tmp_path / 'ours' / 'bag', n=700, chunk_size=8 << 10, compression=compression)
    assert seen and all(t is wmod._ChunkBuilder for t in seen)
    monkeypatch.setattr(wmod, '_fast_chunks', lambda w: seen.append(type(w._Writer__chunk_builder)) or w)
    _write(tmp_path / 'mcaps' / 'bag', n=700, chunk_size=8 << 10, compression=compression)
    assert seen[-1] is ChunkBuilder
    ours = sorted((tmp_path / 'ours' / 'bag').glob('*.mcap'))
    mcaps = sorted((tmp_path / 'mcaps' / 'bag').glob('*.mcap'))
    assert [p.name for p in ours] == [p.name for p in mcaps] and ours
    for a, b in zip(ours, mcaps):
        assert a.read_bytes() == b.read_bytes()
    assert len(list(BagReader(tmp_path / 'ours' / 'bag').messages())) == 1400
