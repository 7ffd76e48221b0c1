"""Bag tools under faults and hostile input (issue 14): reindex keeps what is readable,
``bag info`` verifies, reading is bounded, metadata.yaml is checked, disk full is handled."""
import json
import os
import shutil
import struct
import subprocess
import zlib
from pathlib import Path

import pytest
import yaml

import mcap_craft as mc
from admt_ros.bag import mcapio
from admt_ros.bag.cdr import CdrError, Codec, codec_for
from admt_ros.bag.msgdefs import DELIM
from admt_ros.bag.reader import BagReader
from admt_ros.bag.reindex import reindex
from admt_ros.bag.writer import BagError, BagWriteError, BagWriter
from admt_ros.cli import main as cli
from bounded import bounded

BAGS = Path(__file__).resolve().parents[1] / 'bags'
JS = 'sensor_msgs/msg/JointState'
ROOT = Path(__file__).resolve().parents[1]


def _copy(name, tmp_path):
    d = tmp_path / name
    shutil.copytree(BAGS / name, d)
    return d, next(d.glob('*.mcap'))


def _summary(f):
    size, s, why = mcapio.open_summary(f)
    assert why is None, why
    return s


def _cli(args, capsys):
    rc = cli(args)
    out = capsys.readouterr()
    assert 'Traceback' not in out.out + out.err
    return rc, out.out, out.err


# --------------------------------------------------------------------------- reindex (item 1)
def test_reindex_keeps_every_chunk_after_a_damaged_message_index(tmp_path, capsys):
    """Reproducer 1: a MessageIndex length set to 2**31-1 used to end the scan (7317 of
    8011 kept); reading does not need the index, so nothing may be lost."""
    d, f = _copy('prr3_rehab_fuzzy', tmp_path)
    before = [(m.topic, m.log_time, m.data) for m in BagReader(BAGS / 'prr3_rehab_fuzzy').messages()]
    first = _summary(f).chunks[0]
    b = bytearray(f.read_bytes())
    at = first.offset + first.length                  # the first MessageIndex record after chunk 1
    assert b[at] == 0x07
    struct.pack_into('<Q', b, at + 1, 2**31 - 1)
    f.write_bytes(bytes(b))
    rc, out, _ = _cli(['bag', 'info', str(d)], capsys)
    assert rc == 3 and f'at byte {at}' in out and f'messages:     {len(before)}' in out
    rc, out, _ = _cli(['bag', 'reindex', str(d)], capsys)
    assert rc == 0 and f'reindexed {d}: {len(before)} messages' in out
    r = BagReader(d, verify=True)
    assert not r.problems and r.metadata['message_count'] == len(before)
    assert [(m.topic, m.log_time, m.data) for m in r.messages()] == before


def test_first_chunk_damage_keeps_the_later_chunks_with_the_summary_channels(tmp_path, capsys):
    """Reproducer 2: damage in the first chunk (which holds every schema and channel
    record) used to give 694 messages "recovered", then nothing to analyse and a bag of 0
    messages. The summary's channel copies keep the later chunks readable."""
    d, f = _copy('prr3_rehab_fuzzy', tmp_path)
    s = _summary(f)
    first = s.chunks[0]
    fd = os.open(f, os.O_RDONLY)
    try:
        in_first = len(mcapio.chunk_records(mcapio.load_chunk(fd, first))[0])
    finally:
        os.close(fd)
    expect = s.message_count - in_first
    assert expect > 0
    b = bytearray(f.read_bytes())
    b[first.data_offset] ^= 0xFF                      # the zstd frame magic: does not decompress
    f.write_bytes(bytes(b))
    rc, _, err = _cli(['analyze', str(d), '--quiet'], capsys)
    assert rc == 0 and f'chunk at byte {first.offset}' in err
    n_read = sum(1 for _ in BagReader(d).messages())
    assert n_read == expect
    rc, out, _ = _cli(['bag', 'reindex', '--no-backup', str(d)], capsys)
    assert rc == 0 and f'{expect} messages' in out
    assert not (d / f'{f.name}.damaged').exists()
    r = BagReader(d, verify=True)
    assert not r.problems and r.message_count == expect >= n_read
    rc, _, _ = _cli(['analyze', str(d), '--quiet'], capsys)
    assert rc == 0


def test_reindex_on_a_full_disk_removes_its_temporary_file(tmp_path, monkeypatch, capsys):
    d, f = _copy('train_passenger', tmp_path)
    b = bytearray(f.read_bytes())
    f.write_bytes(bytes(b[:len(b) // 2]))             # a cut file: reindex must rewrite it
    from admt_ros.bag import writer as W

    def full(self, data):
        raise OSError(28, 'No space left on device')
    monkeypatch.setattr(W._File, 'write', full)
    rc, out, err = _cli(['bag', 'reindex', str(d)], capsys)
    monkeypatch.undo()
    assert rc == 1 and len(err.strip().splitlines()) == 1
    assert 'No space left on device' in err and 'removed it' in err and 'unchanged' in err
    assert not list(d.glob('*.tmp')) and f.read_bytes() == bytes(b[:len(b) // 2])


# --------------------------------------------------------------------------- info (item 2)
def test_info_verifies_chunks_and_says_unverified_only_with_fast(tmp_path, capsys):
    """Reproducer: one flipped bit in the four-bar bag's only chunk. ``bag info`` used to
    exit 0 with the summary's full counts. (Issue 21: a flipped bit whose chunk still parses
    is kept and said "not verified"; a chunk that does not decompress is skipped.)"""
    d, f = _copy('fourbar_clearance', tmp_path)
    ch = _summary(f).chunks[0]
    b = bytearray(f.read_bytes())
    b[ch.data_offset + 1000] ^= 1
    f.write_bytes(bytes(b))
    rc, out, err = _cli(['bag', 'info', str(d)], capsys)
    assert rc == 3 and f'chunk at byte {ch.offset}' in out and 'CRC mismatch' in out and 'not verified' in out
    b[ch.data_offset + 1000] ^= 1
    b[ch.data_offset] ^= 0xFF                        # the zstd frame magic
    f.write_bytes(bytes(b))
    rc, out, err = _cli(['bag', 'info', str(d)], capsys)
    assert rc == 1 and f'chunk at byte {ch.offset}' in err and 'zstd' in err
    rc, out, _ = _cli(['bag', 'info', '--fast', str(d)], capsys)
    assert rc == 0 and 'unverified' in out
    # a damaged chunk among intact ones: verified counts are what is readable
    d2, f2 = _copy('train_passenger', tmp_path)
    s = _summary(f2)
    bad = s.chunks[2]
    b = bytearray(f2.read_bytes())
    b[bad.data_offset] ^= 0xFF
    f2.write_bytes(bytes(b))
    rc, out, _ = _cli(['bag', 'info', '--json', str(d2)], capsys)
    info = json.loads(out)
    assert rc == 3 and info['verified'] and 0 < info['message_count'] < s.message_count
    assert any(f'chunk at byte {bad.offset}' in p and str(f2) in p for p in info['problems'])
    assert any(f'summary claims {s.message_count}' in p for p in info['problems'])
    rc, out, _ = _cli(['bag', 'info', str(BAGS / 'train_passenger')], capsys)
    assert rc == 0 and 'verified: every chunk' in out and 'problem' not in out


def test_summary_claims_are_never_reported_as_counts(tmp_path):
    """A summary whose statistics lie (CRC recomputed, so the summary looks intact):
    verified counts come from the data."""
    d, f = _copy('fourbar_clearance', tmp_path)
    s = _summary(f)
    b = bytearray(f.read_bytes())
    at = s.offset                                    # walk the summary to its Statistics record
    while b[at] != 0x0B:
        at += 9 + struct.unpack_from('<Q', b, at + 1)[0]
    assert struct.unpack_from('<Q', b, at + 9)[0] == s.message_count
    struct.pack_into('<Q', b, at + 9, 16_779_222)
    footer = len(b) - 8 - 29                         # recompute the summary CRC: looks intact
    crc = zlib.crc32(bytes(b[s.offset:footer + 1 + 8 + 16]))
    struct.pack_into('<I', b, footer + 9 + 16, crc)
    f.write_bytes(bytes(b))
    assert mcapio.read_summary(os.open(f, os.O_RDONLY), len(b)).crc_ok
    for verify in (True, False):
        r = BagReader(d, verify=verify)
        assert r.message_count == s.message_count
        assert any('16779222' in p for p in r.problems)  # the summary's claim is named, not used


# --------------------------------------------------------------------------- bounds (item 3)
def _bomb_bag(path, compression, declared, real):
    payload = mc.cdr(bytes(8))
    inner = mc.schema(1, 'std_msgs/msg/Empty', 'uint8 structure_needs_at_least_one_member\n') + \
        mc.channel(1, 1, '/x') + mc.message(1, 1, 10, payload)
    ok = mc.chunk([inner], 'zstd', 10, 10)
    data = mc.zeros_zstd(real) if compression == 'zstd' else mc.zeros_lz4(real)
    bomb = mc.chunk([], compression, 20, 20, usize=declared, crc=0, data=data)
    path.write_bytes(mc.mcap_file(ok, bomb, mc.chunk([mc.message(1, 2, 30, payload)], '', 30, 30)))


@pytest.mark.parametrize('compression', ['zstd', 'lz4'])
def test_decompression_is_bounded_by_declared_size_and_memory_cap(tmp_path, compression):
    """A small chunk that inflates to 300 MiB: refused above the cap when declared, cut at
    the declared size when it lies; RSS stays small, the other chunks are read."""
    big = 300 << 20
    _bomb_bag(tmp_path / 'honest.mcap', compression, big, big)
    _bomb_bag(tmp_path / 'liar.mcap', compression, 1000, big)
    code = f'''
        from admt_ros.bag.reader import BagReader
        for name in ('honest', 'liar'):
            for verify in (False, True):
                r = BagReader({str(tmp_path)!r} + '/' + name + '.mcap', verify=verify)
                out[name + str(verify)] = [sum(1 for _ in r.messages()), r.problems]
    '''
    out, rss = bounded(code, tmp_path)
    assert rss < 250, rss
    for verify in ('False', 'True'):
        n, probs = out['honest' + verify]
        assert n == 2 and any('memory cap' in p and 'at byte' in p for p in probs), probs
        n, probs = out['liar' + verify]
        assert n == 2 and any('more bytes, 1000 declared' in p for p in probs), probs


def test_memory_cap_is_configurable(tmp_path):
    mb = 24 << 20
    _bomb_bag(tmp_path / 'b.mcap', 'zstd', mb, mb)
    code = f'''
        from admt_ros.bag.reader import BagReader
        r = BagReader({str(tmp_path / 'b.mcap')!r}, verify=True)
        out['n'], out['p'] = r.message_count, r.problems
    '''
    out, _ = bounded(code, tmp_path, env={'ADMT_BAG_MEMORY_CAP_MB': '16'})
    assert out['n'] == 2 and any('memory cap of 16.0 MiB' in p for p in out['p'])
    out, _ = bounded(code, tmp_path, env={'ADMT_BAG_MEMORY_CAP_MB': '32'})
    assert out['n'] == 2 and not any('memory cap' in p for p in out['p'])   # 24 MiB of zeros: a valid, odd chunk


def test_damaged_files_are_streamed_not_read_whole(tmp_path):
    """A 128 MiB file without a footer, a chunk at the start and zeros after it: scanned in
    windows, RSS stays far below the file size."""
    f = tmp_path / 'big.mcap'
    inner = mc.schema(1, 'std_msgs/msg/Empty', 'uint8 structure_needs_at_least_one_member\n') + \
        mc.channel(1, 1, '/x') + mc.message(1, 1, 10, mc.cdr(bytes(4)))
    f.write_bytes(mc.MAGIC + mc.header() + mc.chunk([inner], 'zstd', 10, 10))
    os.truncate(f, 128 << 20)
    code = f'''
        from admt_ros.bag.reader import BagReader
        r = BagReader({str(f)!r})
        out['n'], out['p'] = sum(1 for _ in r.messages()), r.problems
    '''
    out, rss = bounded(code, tmp_path)
    assert out['n'] == 1 and any('nothing readable after it' in p for p in out['p'])
    assert rss < 200, rss


def _hostile(text, payload, name='x/msg/Bomb'):
    return Codec(name, text).decode(mc.cdr(payload))


def test_hostile_schemas_and_payloads_give_one_line_errors():
    empty = '\n' + DELIM + 'MSG: x/Empty\n'
    with pytest.raises(CdrError, match='cannot fit'):
        _hostile('x/Empty[] items' + empty, struct.pack('<I', 0xFFFFFFFF))   # 4e9 empty messages
    with pytest.raises(CdrError, match='cannot fit'):
        _hostile('x/Empty[4000000000] items' + empty, b'')
    with pytest.raises(CdrError, match='cannot fit'):
        _hostile('string[] s', struct.pack('<I', 0x7FFFFFFF))
    with pytest.raises(CdrError, match='recursive'):
        Codec('x/msg/Node', 'int32 v\nNode[] children')
    with pytest.raises(CdrError, match='recursive'):
        Codec('x/msg/A', 'x/B b\n' + DELIM + 'MSG: x/B\nx/A a')
    with pytest.raises(CdrError, match='not an identifier'):
        Codec('x/msg/T', "int32 __import__('os')")
    with pytest.raises(CdrError, match='not of the form'):
        Codec('x/msg/T', 'x/Bad-Type f\n' + DELIM + 'MSG: x/Bad-Type\nint32 a')
    with pytest.raises(CdrError, match='lacks the definition'):
        Codec('x/msg/T', 'x/Missing m')
    # bool fields (the generated decoder used to emit the name `_S_?`)
    c = Codec('x/msg/Flags', 'bool a\nbool[] b\nbool[2] c\nint32 d')
    m = c.decode(c.encode({'a': True, 'b': [True, False, True], 'c': [False, True], 'd': 7}))
    assert m.a is True and list(m.b) == [True, False, True] and list(m.c) == [False, True] and m.d == 7


def test_element_budget_bounds_objects_per_message(monkeypatch):
    monkeypatch.setenv('ADMT_BAG_MEMORY_CAP_MB', '1')           # 4096 elements
    c = Codec('x/msg/Many', 'x/P[] p\n' + DELIM + 'MSG: x/P\nuint8 v')
    with pytest.raises(CdrError, match='budget'):
        c.decode(c.encode({'p': [{'v': 1}] * 5000}))
    assert len(c.decode(c.encode({'p': [{'v': 1}] * 4000})).p) == 4000


def test_hostile_schema_in_a_bag_is_skipped_with_one_problem(tmp_path, capsys):
    d = tmp_path / 'bag'
    w = BagWriter(d)
    w.add_topic('/p/joint_states', JS)
    w.add_topic('/bomb', 'x/msg/Bomb', definition='x/Empty[] items\n' + DELIM + 'MSG: x/Empty\n')
    w.add_topic('/loop', 'x/msg/Node', definition='int32 v\nNode[] children')
    w.write('/p/joint_states', codec_for(JS).encode({'name': ['a'], 'position': [1.0]}), 1)
    w.write('/bomb', mc.cdr(struct.pack('<I', 0xFFFFFFFF)), 2)
    w.write('/loop', mc.cdr(bytes(8)), 3)
    w.close()
    r = BagReader(d)
    got = [raw.topic for raw, _ in r.decoded()]
    assert got == ['/p/joint_states']
    assert any('/bomb' in p and 'cannot fit' in p for p in r.problems)
    assert any('/loop' in p and 'recursive' in p for p in r.problems)


# --------------------------------------------------------------------------- metadata.yaml (items 8, 10)
@pytest.mark.parametrize('content', ['[1, 2]', 'just a string', 'rosbag2_bagfile_information: 5',
                                     'rosbag2_bagfile_information: {relative_file_paths: 5}',
                                     'rosbag2_bagfile_information: {relative_file_paths: [1, null]}',
                                     '{{{ not yaml', '\xff\xfe'])
def test_metadata_of_the_wrong_shape_is_a_problem_not_a_traceback(tmp_path, content, capsys):
    d, _ = _copy('fourbar_clearance', tmp_path)
    (d / 'metadata.yaml').write_bytes(content.encode('latin-1'))
    r = BagReader(d)
    # a mapping that has relative_file_paths but no version is also named for the missing version
    want = 2 if 'relative_file_paths' in content else 1
    assert r.message_count == 2006 and len(r.problems) == want, r.problems
    assert all('metadata.yaml' in p for p in r.problems), r.problems
    assert want == 1 or any('version None' in p for p in r.problems), r.problems
    rc, out, err = _cli(['bag', 'info', str(d)], capsys)
    assert rc == 3 and 'metadata.yaml' in out


@pytest.mark.parametrize('entries,why', [(['fourbar_clearance_0.mcap', 'fourbar_clearance_0.mcap'], 'twice'),
                                         (['fourbar_clearance_0.mcap', './fourbar_clearance_0.mcap'], 'twice'),
                                         (['../other/x_0.mcap'], 'outside'),
                                         (['/etc/passwd'], 'outside')])
def test_duplicate_or_foreign_file_entries_are_refused(tmp_path, entries, why, capsys):
    d, _ = _copy('fourbar_clearance', tmp_path)
    other = tmp_path / 'other'
    other.mkdir()
    shutil.copy(next(d.glob('*.mcap')), other / 'x_0.mcap')
    meta = yaml.safe_load((d / 'metadata.yaml').read_text())
    meta['rosbag2_bagfile_information']['relative_file_paths'] = entries
    (d / 'metadata.yaml').write_text(yaml.safe_dump(meta))
    with pytest.raises(BagError, match=why):
        BagReader(d)
    rc, _, err = _cli(['analyze', str(d)], capsys)
    assert rc == 1 and why in err and len(err.strip().splitlines()) == 1


def test_unlisted_mcap_file_is_reported(tmp_path):
    d, f = _copy('fourbar_clearance', tmp_path)
    shutil.copy(f, d / 'fourbar_clearance_1.mcap')
    r = BagReader(d)
    assert r.message_count == 2006
    assert any('fourbar_clearance_1.mcap' in p and 'not in metadata.yaml' in p for p in r.problems)


# --------------------------------------------------------------------------- disk full (item 4)
def _js(k):
    return codec_for(JS).encode({'header': {'stamp': {'sec': k, 'nanosec': 0}},
                                 'name': ['a', 'b'], 'position': [float(k), 1.0]})


def test_writer_stops_at_the_first_failed_write_and_seals_what_is_on_disk(tmp_path, monkeypatch):
    from admt_ros.bag import writer as W
    orig = W._File.write
    limit = 60_000

    def write(self, data):
        if self.pos + len(data) > limit:
            raise OSError(28, 'No space left on device')
        return orig(self, data)
    monkeypatch.setattr(W._File, 'write', write)
    d = tmp_path / 'bag'
    w = BagWriter(d, chunk_size=4096)
    w.add_topic('/a/joint_states', JS)
    attempted = 0
    with pytest.raises(BagWriteError, match=r'No space left on device') as exc:
        for k in range(100_000):
            attempted += 1
            w.write('/a/joint_states', _js(k), 1000 + k, k)
    assert '\n' not in str(exc.value) and 'bag_0.mcap' in str(exc.value)
    with pytest.raises(BagWriteError):                # stopped: nothing more is attempted
        w.write('/a/joint_states', _js(0), 1, 0)
    on_disk = w.durable_count
    assert 0 < on_disk < attempted
    w.close()
    meta = yaml.safe_load((d / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    r = BagReader(d, verify=True)
    assert not r.problems and r.message_count == meta['message_count'] == on_disk
    stamps = [m.header.stamp.sec for _, m in r.decoded()]
    assert stamps == list(range(on_disk))              # a complete, ordered prefix
    assert not (d / '.admt_reserve').exists()


def test_writer_under_a_file_size_limit_in_a_subprocess(tmp_path):
    """A real OS error (EFBIG from RLIMIT_FSIZE) through the same path, in a subprocess."""
    code = f'''
        import resource, signal
        from admt_ros.bag.cdr import codec_for
        from admt_ros.bag.writer import BagWriteError, BagWriter
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (300_000, 300_000))
        c = codec_for('sensor_msgs/msg/JointState')
        w = BagWriter({str(tmp_path / 'bag')!r}, chunk_size=8192)
        w.add_topic('/a/joint_states', 'sensor_msgs/msg/JointState')
        out['error'] = None
        for k in range(200_000):
            try:
                w.write('/a/joint_states', c.encode({{'name': ['a'], 'position': [float(k)] * 20}}), 1 + k, k)
            except BagWriteError as exc:
                out['error'] = str(exc)
                break
        out['durable'] = w.durable_count
        w.close()
    '''
    out, _ = bounded(code, tmp_path)
    assert out['error'] and 'File too large' in out['error']
    r = BagReader(tmp_path / 'bag', verify=True)
    assert r.message_count == r.metadata['message_count'] == out['durable'] > 0
    if 'no room to seal it' in out['error']:      # the limit left no room for the summary:
        assert len(r.problems) == 1 and 'without a DataEnd' in r.problems[0]    # a clean prefix
    else:
        assert not r.problems


def _can_mount_tmpfs(where: Path) -> str | None:
    where.mkdir(parents=True, exist_ok=True)
    p = subprocess.run(['mount', '-t', 'tmpfs', '-o', 'size=2m', 'tmpfs', str(where)],
                       capture_output=True, text=True)
    if p.returncode:
        return (p.stderr or p.stdout).strip() or f'mount exited {p.returncode}'
    return None


def test_recorder_on_a_full_tmpfs(ros_domain, tmp_path):
    """bag_recorder into a 2 MiB tmpfs: one error line, exit 4, no traceback, metadata.yaml
    lists exactly what is on disk, the bag reads clean."""
    import rclpy
    from rclpy.context import Context
    from sensor_msgs.msg import JointState

    from admt_ros.harness import node_command
    from admt_ros.ros.msgs import QOS
    mnt = tmp_path / 'full'
    why = _can_mount_tmpfs(mnt) if shutil.which('mount') else 'no mount command'
    if why:
        pytest.skip(f'cannot mount a tmpfs here (needs CAP_SYS_ADMIN): {why}')
    try:
        bag = mnt / 'bag'
        env = {**os.environ, 'ROS_DOMAIN_ID': str(ros_domain)}
        proc = subprocess.Popen(node_command('bag_recorder') + [
            '--ros-args', '-p', f'output:={bag}', '-p', "topics:=['/f/joint_states']",
            '-p', 'chunk_size:=16384'], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        ctx = Context()
        rclpy.init(context=ctx, domain_id=ros_domain)
        sent = 0
        try:
            node = rclpy.create_node('filler', context=ctx)
            pub = node.create_publisher(JointState, '/f/joint_states', QOS)
            m = JointState()
            m.name = ['q']
            m.position = [0.5] * 500                  # ~4 KB a message, incompressible enough
            import time
            end = time.monotonic() + 60
            while pub.get_subscription_count() < 1 and time.monotonic() < end:
                time.sleep(0.05)
            while proc.poll() is None and time.monotonic() < end:
                m.header.stamp.sec = sent
                m.position = [float(sent + i) for i in range(500)]
                pub.publish(m)
                sent += 1
                time.sleep(0.0005)
        finally:
            rclpy.shutdown(context=ctx)
        out, err = proc.communicate(timeout=30)
        assert proc.returncode == 4, (out, err)
        assert 'Traceback' not in err + out
        errors = [ln for ln in err.splitlines() if ln.startswith('bag_recorder: error:')]
        assert len(errors) == 1 and ('No space left on device' in errors[0]), err
        assert 'NOT RECORDED' in out
        r = BagReader(bag, verify=True)
        meta = r.metadata
        assert meta is not None and not r.problems
        assert 0 < r.message_count == meta['message_count'] < sent
    finally:
        subprocess.run(['umount', '-l', str(mnt)], capture_output=True)


def test_bad_exclude_regex_is_a_one_line_error(tmp_path, capsys):
    from admt_ros.bag.convert import convert
    from admt_ros.core.params import ParameterError
    with pytest.raises(ParameterError, match="'exclude'.*regular expression"):
        convert(BAGS / 'fourbar_clearance', tmp_path / 'c', exclude='(')
    rc, _, err = _cli(['bag', 'convert', str(BAGS / 'fourbar_clearance'), str(tmp_path / 'c'),
                       '--exclude', '[a-'], capsys)
    assert rc == 2 and 'exclude' in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / 'c').exists()


def test_undecodable_messages_are_counted_not_listed_one_by_one(tmp_path):
    d = tmp_path / 'bag'
    w = BagWriter(d)
    w.add_topic('/p/joint_states', JS)
    for k in range(10):
        w.write('/p/joint_states', mc.cdr(struct.pack('<iI', k, 0) + struct.pack('<I', 0xFFFFFF)), k + 1)
    w.write('/p/joint_states', _js(99), 100)
    w.close()
    r = BagReader(d)
    got = [m.header.stamp.sec for _, m in r.decoded()]
    assert got == [99]
    assert len([p for p in r.problems if 'undecodable' in p]) == 4
    assert any('7 more undecodable messages (10 in all)' in p for p in r.problems)


def test_a_file_of_countless_tiny_chunks_isbounded(tmp_path, monkeypatch):
    monkeypatch.setenv('ADMT_BAG_MEMORY_CAP_MB', '1')             # 4096 chunks at the most
    inner = [mc.schema(1, 'std_msgs/msg/Empty', 'uint8 structure_needs_at_least_one_member\n'),
             mc.channel(1, 1, '/x')]
    chunks = [mc.chunk(inner + [mc.message(1, 1, 1, mc.cdr(bytes(1)))], '', 1, 1)]
    chunks += [mc.chunk([mc.message(1, k, k, mc.cdr(bytes(1)))], '', k, k) for k in range(2, 6000)]
    f = tmp_path / 't_0.mcap'
    f.write_bytes(mc.mcap_file(*chunks))
    r = BagReader(f)
    assert r.message_count == 4096
    assert any('more than 4096 chunks' in p and 'not read after byte' in p for p in r.problems)


def test_a_bag_whose_definition_of_a_standard_type_differs_is_not_analysed(tmp_path, capsys):
    """A PoseStamped whose schema text lacks `orientation` (a damaged or foreign definition):
    the topic is left out of the analysis with one problem, no traceback."""
    from admt_ros.bag import msgdefs
    pose = 'geometry_msgs/msg/PoseStamped'
    text = msgdefs.full_text(pose).replace('Quaternion orientation', 'Quaternion orientatiom')
    d = tmp_path / 'bag'
    w = BagWriter(d)
    w.add_topic('/p/joint_states', JS)
    w.add_topic('/p/platform', pose, definition=text)
    c = Codec(pose, text)
    for k in range(5):
        w.write('/p/joint_states', _js(k), k + 1)
        w.write('/p/platform', c.encode({'header': {'stamp': {'sec': k}}}), k + 1)
    w.close()
    rc, _, err = _cli(['analyze', str(d), '--quiet'], capsys)
    assert rc in (0, 1) and '/p/platform' in err and 'lacks the fields' in err


def test_channel_copies_from_a_summary_failing_its_crc_are_not_used(tmp_path):
    d, f = _copy('prr3_rehab_fuzzy', tmp_path)
    s = _summary(f)
    fd = os.open(f, os.O_RDONLY)
    try:
        later = sum(len(mcapio.chunk_records(mcapio.load_chunk(fd, c))[0]) for c in s.chunks[1:])
    finally:
        os.close(fd)
    b = bytearray(f.read_bytes())
    b[s.chunks[0].data_offset] ^= 0xFF                          # the first chunk (all channels)
    b[s.offset + 40] ^= 1                                       # and the summary
    f.write_bytes(bytes(b))
    with pytest.raises(BagError, match=rf'{later} messages on channels without a channel record.*fails its CRC'):
        BagReader(d)
