"""Hand-built hostile bags for issue 21's campaign (test/hostile_campaign.py) and its seeded
tests (test/test_hostile_inputs.py). ``indexed_bag`` writes a complete, rosbag2-like MCAP
file (schemas and channels in the first chunk and in the summary, message indexes, chunk
index, statistics, footer CRC) from a plan, and returns the byte positions of every part so
that a case can break exactly one structure.

Each case builder ``case_<name>(directory, rng)`` writes a bag directory and returns a dict:
the messages a complete reading keeps (None: no count expected). ``CASES[name]`` =
(family, flag, builder); flag True: every tool must report a problem (exit 3 / a problem
line); 'info': ``bag info`` must (a structure readers do not need, e.g. statistics);
False: a legal file nobody may call damaged; None: either. The docstring is the fault.
"""
from __future__ import annotations

import os
import struct
import zlib

import mcap_craft as mc

DELIM = '\n' + '=' * 80 + '\n'
CLOCK = 'rosgraph_msgs/msg/Clock'
CLOCK_DEF = 'builtin_interfaces/Time clock\n' + DELIM + 'MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n'
F64 = 'std_msgs/msg/Float64'
F64_DEF = 'float64 data\n'
QOS = ('- history: keep_last\n  depth: 1000\n  reliability: reliable\n  durability: volatile\n'
       '  deadline: {sec: 0, nsec: 0}\n  lifespan: {sec: 0, nsec: 0}\n  liveliness: automatic\n'
       '  liveliness_lease_duration: {sec: 0, nsec: 0}\n  avoid_ros_namespace_conventions: false\n')


def meta_map(d: dict) -> bytes:
    body = b''.join(mc.s(k) + mc.s(v) for k, v in d.items())
    return struct.pack('<I', len(body)) + body


def clock_payload(k):
    return mc.cdr(struct.pack('<iI', k // 1000, (k % 1000) * 1_000_000))


def f64_payload(k):
    return mc.cdr(struct.pack('<d', k * 0.5))


def _compress(raw, compression):
    if compression == 'zstd':
        import zstandard
        return zstandard.ZstdCompressor().compress(raw)
    if compression == 'lz4':
        import lz4.frame
        return lz4.frame.compress(raw)
    return raw


def indexed_bag(plan, *, schemas=None, channels=None, compression='zstd', omit_chunk=None,
                stats_counts=None, summary=True):
    """(file bytes, positions). ``plan``: list of ('chunk', [(cid, k)]) or ('loose', [(cid, k)]);
    message k on channel 1 is a Clock at t = 1e9 + k ms, on channel 2 a Float64."""
    schemas = schemas if schemas is not None else [(1, CLOCK, CLOCK_DEF), (2, F64, F64_DEF)]
    channels = channels if channels is not None else [(1, 1, '/clock'), (2, 2, '/x')]
    sch_recs = [mc.schema(sid, name, text) for sid, name, text in schemas]
    ch_recs = [mc.record(0x04, struct.pack('<HH', c[0], c[1]) + mc.s(c[2]) + mc.s('cdr')
                         + meta_map({'offered_qos_profiles': c[3] if len(c) > 3 else QOS})) for c in channels]
    out = bytearray(mc.MAGIC + mc.header())
    pos = {'chunks': [], 'loose': [], 'mi': []}
    counts, seqs = {}, {}
    t_lo = t_hi = None
    chunk_idx = []
    first = True
    for kind, msgs in plan:
        recs = []
        times = {}
        for cid, k in msgs:
            seqs[cid] = seqs.get(cid, 0) + 1
            t = 1_000_000_000 + k * 1_000_000 + cid
            payload = clock_payload(k) if cid == 1 else f64_payload(k)
            recs.append((cid, t, mc.message(cid, seqs[cid], t, payload)))
            counts[cid] = counts.get(cid, 0) + 1
            t_lo = t if t_lo is None else min(t_lo, t)
            t_hi = t if t_hi is None else max(t_hi, t)
        if kind == 'loose':
            for cid, t, r in recs:
                pos['loose'].append(len(out))
                out += r
            continue
        head = (sch_recs + ch_recs) if first else []
        first = False
        raw = bytearray()
        for r in head:
            raw += r
        offs = {}
        for cid, t, r in recs:
            offs.setdefault(cid, []).append((t, len(raw)))
            raw += r
        ts = [t for _, t, _ in recs] or [0]
        data = _compress(bytes(raw), compression)
        at = len(out)
        rec = mc.record(0x06, struct.pack('<QQQI', min(ts), max(ts), len(raw), zlib.crc32(raw))
                        + mc.s(compression) + struct.pack('<Q', len(data)) + data)
        out += rec
        c = {'offset': at, 'length': len(rec), 'start': min(ts), 'end': max(ts), 'usize': len(raw),
             'csize': len(data), 'data_offset': at + 9 + 40 + len(compression), 'mi': {},
             'n': len(recs), 'compression': compression}
        mi_start = len(out)
        for cid in sorted(offs):
            body = struct.pack('<H', cid) + struct.pack('<I', 16 * len(offs[cid])) + b''.join(
                struct.pack('<QQ', t, o) for t, o in offs[cid])
            c['mi'][cid] = len(out)
            pos['mi'].append(len(out))
            out += mc.record(0x07, body)
        c['mi_len'] = len(out) - mi_start
        pos['chunks'].append(c)
        chunk_idx.append(c)
    if not summary:
        out += mc.data_end() + mc.footer() + mc.MAGIC
        return bytes(out), pos
    out += mc.data_end()
    s_start = len(out)
    pos['summary'] = s_start
    summ = bytearray()
    for r in sch_recs + ch_recs:
        summ += r
    for j, c in enumerate(chunk_idx):
        if omit_chunk is not None and j == omit_chunk:
            continue
        mio = b''.join(struct.pack('<HQ', cid, o) for cid, o in sorted(c['mi'].items()))
        body = (struct.pack('<QQQQ', c['start'], c['end'], c['offset'], c['length'])
                + struct.pack('<I', len(mio)) + mio + struct.pack('<Q', c['mi_len'])
                + mc.s(c['compression']) + struct.pack('<QQ', c['csize'], c['usize']))
        c['index_at'] = s_start + len(summ)
        summ += mc.record(0x08, body)
    sc = stats_counts if stats_counts is not None else counts
    cm = b''.join(struct.pack('<HQ', cid, n) for cid, n in sorted(sc.items()))
    pos['stats'] = s_start + len(summ)
    summ += mc.record(0x0B, struct.pack('<QHIIIIQQ', sum(counts.values()), len(schemas), len(channels), 0, 0,
                                        len(chunk_idx), t_lo or 0, t_hi or 0) + struct.pack('<I', len(cm)) + cm)
    out += summ
    foot = struct.pack('<BQQQ', 0x02, 20, s_start, 0)
    crc = zlib.crc32(foot, zlib.crc32(bytes(summ)))
    out += foot + struct.pack('<I', crc) + mc.MAGIC
    pos['counts'] = counts
    return bytes(out), pos


def fix_summary_crc(b: bytearray, pos):
    """Recompute the footer's summary CRC after editing the summary (it then looks intact)."""
    s = pos['summary']
    foot = len(b) - 8 - 29
    crc = zlib.crc32(bytes(b[foot:foot + 1 + 8 + 16]), zlib.crc32(bytes(b[s:foot])))
    struct.pack_into('<I', b, foot + 25, crc)


def rechunk(b: bytearray, c, raw: bytes, keep_declared=False):
    """Replace chunk ``c``'s records by ``raw`` (compressed again, CRC recomputed) in place
    when the sizes allow; returns new bytes (offsets after the chunk shift)."""
    data = _compress(raw, c['compression'])
    usize = c['usize'] if keep_declared else len(raw)
    rec = mc.record(0x06, struct.pack('<QQQI', c['start'], c['end'], usize, zlib.crc32(raw))
                    + mc.s(c['compression']) + struct.pack('<Q', len(data)) + data)
    return bytes(b[:c['offset']]) + rec + bytes(b[c['offset'] + c['length']:])


def write_bag(directory, data: bytes, name=None, metadata: str | None = None):
    os.makedirs(directory, exist_ok=True)
    name = name or os.path.basename(os.fspath(directory)) + '_0.mcap'
    with open(os.path.join(directory, name), 'wb') as fh:
        fh.write(data)
    if metadata is not None:
        with open(os.path.join(directory, 'metadata.yaml'), 'w') as fh:
            fh.write(metadata)
    return os.path.join(directory, name)


def standard_plan(n_chunks=3, per=200):
    k = 0
    plan = []
    for _ in range(n_chunks):
        msgs = []
        for _ in range(per):
            msgs.append((1, k))
            msgs.append((2, k))
            k += 1
        plan.append(('chunk', msgs))
    return plan


def total(plan):
    return sum(len(m) for _, m in plan)


def metadata_yaml(topics: dict, files, total_count, version=9):
    """A rosbag2 v9 metadata.yaml for ``topics`` {name: (type, count)}."""
    lines = ['rosbag2_bagfile_information:', f'  version: {version}', '  storage_identifier: mcap',
             '  duration: {nanoseconds: 1}', '  starting_time: {nanoseconds_since_epoch: 1}',
             f'  message_count: {total_count}', '  topics_with_message_count:']
    for name, (typ, n) in topics.items():
        lines += ['  - topic_metadata:', f'      name: {name}', f'      type: {typ}',
                  '      serialization_format: cdr', '      offered_qos_profiles: []',
                  '      type_description_hash: ""', f'    message_count: {n}']
    lines += ["  compression_format: ''", "  compression_mode: ''", '  relative_file_paths:']
    lines += [f'  - {f}' for f in files]
    lines += ['  files: []', '  custom_data: {}', '  ros_distro: jazzy']
    return '\n'.join(lines) + '\n'


def std_metadata(d, plan, channels=None, **kw):
    """metadata.yaml for ``plan``; ``channels`` {cid: (topic, type)} (default /clock, /x)."""
    channels = channels or {1: ('/clock', CLOCK), 2: ('/x', F64)}
    per = {}
    for _, m in plan:
        for cid, _ in m:
            if cid in channels:
                t, typ = channels[cid]
                per[t] = (typ, per.get(t, (typ, 0))[1] + 1)
    name = os.path.basename(os.fspath(d)) + '_0.mcap'
    return metadata_yaml(per, [name], sum(n for _, n in per.values()), **kw)


# --------------------------------------------------------------------------- the cases
CASES: dict = {}


def case(family, flag=True):
    def deco(fn):
        CASES[fn.__name__.removeprefix('case_')] = (family, flag, fn)
        return fn
    return deco


def _std(d, plan=None, meta=True, **kw):
    plan = plan or standard_plan()
    data, pos = indexed_bag(plan, **kw)
    types = {sid: name for sid, name, _ in kw.get('schemas') or [(1, CLOCK, ''), (2, F64, '')]}
    tt = {}
    for c in kw.get('channels') or [(1, 1, '/clock'), (2, 2, '/x')]:
        if isinstance(c[2], str):
            tt[c[0]] = (c[2], types.get(c[1], ''))
    f = write_bag(d, data, metadata=std_metadata(d, plan, tt) if meta else None)
    return f, bytearray(data), pos, total(plan)


# MCAP structure -----------------------------------------------------------------------
@case('MCAP structure', flag=False)
def case_loose_after_chunks(d):
    """one chunk followed by 1024 legal loose messages (a legal file)"""
    plan = [standard_plan(1, 500)[0], ('loose', [(1, 1000 + k) for k in range(1024)])]
    _, _, _, n = _std(d, plan)
    return n


@case('MCAP structure')
def case_summary_omits_a_chunk(d):
    """the chunk index omits one CRC-right chunk"""
    _, _, _, n = _std(d, omit_chunk=1)
    return n


@case('MCAP structure', flag='info')
def case_chunk_index_swapped(d):
    """two chunk index entries' offsets swapped (CRC recomputed)"""
    f, b, pos, n = _std(d)
    a, c = pos['chunks'][0]['index_at'], pos['chunks'][1]['index_at']
    oa, ob = b[a + 9 + 16:a + 9 + 32], b[c + 9 + 16:c + 9 + 32]
    b[a + 9 + 16:a + 9 + 32], b[c + 9 + 16:c + 9 + 32] = ob, oa
    fix_summary_crc(b, pos)
    write_bag(d, bytes(b))
    return n


@case('MCAP structure', flag='info')
def case_rotated_statistics(d):
    """per-channel statistics rotated (total right, CRC recomputed)"""
    plan = standard_plan()
    plan[0] = ('chunk', plan[0][1] + [(1, 900 + k) for k in range(50)])
    cnt = indexed_bag(plan)[1]['counts']
    data2, _ = indexed_bag(plan, stats_counts={1: cnt[2], 2: cnt[1]})
    write_bag(d, data2, metadata=std_metadata(d, plan))
    return total(plan)


@case('MCAP structure', flag='info')
def case_message_index_past_end(d):
    """the chunk index's message index offsets point past the end of the file"""
    f, b, pos, n = _std(d)
    a = pos['chunks'][0]['index_at'] + 9 + 32 + 4
    struct.pack_into('<Q', b, a + 2, len(b) * 1000)
    fix_summary_crc(b, pos)
    write_bag(d, bytes(b))
    return n


@case('MCAP structure')
def case_chunk_claims_1ns(d):
    """a chunk (record and index) claiming log times [0, 1] ns"""
    f, b, pos, n = _std(d)
    c = pos['chunks'][1]
    struct.pack_into('<QQ', b, c['offset'] + 9, 0, 1)
    struct.pack_into('<QQ', b, c['index_at'] + 9, 0, 1)
    fix_summary_crc(b, pos)
    write_bag(d, bytes(b))
    return n


@case('MCAP structure', flag='info')
def case_garbage_after_footer(d):
    """1 MB of garbage after the footer, then sparse to 1 TB"""
    f, b, pos, n = _std(d)
    import random
    r = random.Random(2121)
    with open(f, 'ab') as fh:
        fh.write(bytes(r.getrandbits(8) for _ in range(1 << 20)))
    os.truncate(f, 1 << 40)
    return n


@case('MCAP structure')
def case_killed_writer_sparse(d):
    """a killed writer's file (no DataEnd) extended sparse to 1 TB"""
    f, b, pos, n = _std(d, meta=False)
    end = pos['chunks'][-1]['offset']
    write_bag(d, bytes(b[:end]))
    os.truncate(f, 1 << 40)
    return n - pos['chunks'][-1]['n']


@case('MCAP structure')
def case_schema_missing(d):
    """a channel whose schema id (77) the file does not define"""
    _, _, _, n = _std(d, channels=[(1, 1, '/clock'), (2, 77, '/x')])
    return n


@case('MCAP structure')
def case_schema_id_zero(d):
    """a cdr channel with schema id 0"""
    _, _, _, n = _std(d, channels=[(1, 1, '/clock'), (2, 0, '/x')])
    return n


@case('MCAP structure')
def case_topic_two_types(d):
    """one topic on two channels of two types"""
    _, _, _, n = _std(d, channels=[(1, 1, '/clock'), (2, 2, '/clock')])
    return n


# records inside chunks ------------------------------------------------------------------
def _first_chunk_raw(pos, b):
    c = pos['chunks'][0]
    data = bytes(b[c['data_offset']:c['data_offset'] + c['csize']])
    if c['compression'] == 'zstd':
        import zstandard
        return zstandard.ZstdDecompressor().decompress(data, max_output_size=c['usize'])
    if c['compression'] == 'lz4':
        import lz4.frame
        return lz4.frame.decompress(data)
    return data


@case('records inside chunks')
def case_short_channel_record(d):
    """a channel record 7 bytes long inside a CRC-right chunk"""
    plan = standard_plan()
    data, pos = indexed_bag(plan, summary=False)
    b = bytearray(data)
    raw = _first_chunk_raw(pos, b)
    # the /x channel record is the last of the head records (schemas then channels)
    sch = [mc.schema(1, CLOCK, CLOCK_DEF), mc.schema(2, F64, F64_DEF)]
    ch1 = mc.record(0x04, struct.pack('<HH', 1, 1) + mc.s('/clock') + mc.s('cdr') + meta_map({'offered_qos_profiles': QOS}))
    ch2 = mc.record(0x04, struct.pack('<HH', 2, 2) + mc.s('/x') + mc.s('cdr') + meta_map({'offered_qos_profiles': QOS}))
    head = b''.join(sch) + ch1 + ch2
    assert raw.startswith(head)
    raw2 = b''.join(sch) + mc.record(0x04, b'\x02\x00\x02\x00abc') + ch1 + ch2 + raw[len(head):]
    write_bag(d, rechunk(b, pos['chunks'][0], raw2))
    return total(plan)


@case('records inside chunks')
def case_non_utf8_topic(d):
    """a channel whose topic is not UTF-8 (its messages unreadable, the others kept)"""
    plan = standard_plan()
    _std(d, plan, channels=[(1, 1, '/clock'), (2, 2, b'/x\xff')])
    return sum(1 for _, m in plan for cid, _ in m if cid == 1)


@case('records inside chunks')
def case_stale_crc_bit_flip(d):
    """one flipped payload bit in an uncompressed chunk, CRC stale"""
    f, b, pos, n = _std(d, compression='')
    c = pos['chunks'][1]
    b[c['data_offset'] + c['usize'] - 3] ^= 4         # inside the last Float64 payload
    write_bag(d, bytes(b))
    return n


def _empty_records_bomb(d, compression, count):
    """one chunk of ``count`` empty /clock message records, compressed (a few KB)"""
    rec = mc.message(1, 1, 5, b'')
    head = mc.schema(1, CLOCK, CLOCK_DEF) + mc.record(0x04, struct.pack('<HH', 1, 1) + mc.s('/clock')
                                                       + mc.s('cdr') + meta_map({}))
    raw_len = len(head) + count * len(rec)
    if compression == 'zstd':
        import zstandard
        c = zstandard.ZstdCompressor().compressobj()
        parts = [c.compress(head)]
        block = rec * 65536
        for _ in range(count // 65536):
            parts.append(c.compress(block))
        parts.append(c.compress(rec * (count % 65536)))
        parts.append(c.flush())
    else:
        import lz4.frame
        c = lz4.frame.LZ4FrameCompressor()
        parts = [c.begin(), c.compress(head)]
        block = rec * 65536
        for _ in range(count // 65536):
            parts.append(c.compress(block))
        parts.append(c.compress(rec * (count % 65536)))
        parts.append(c.flush())
    data = b''.join(parts)
    crc = 0
    import zlib as _z
    crc = _z.crc32(head)
    block = rec * 65536
    for _ in range(count // 65536):
        crc = _z.crc32(block, crc)
    crc = _z.crc32(rec * (count % 65536), crc)
    chunk = mc.record(0x06, struct.pack('<QQQI', 5, 5, raw_len, crc) + mc.s(compression)
                      + struct.pack('<Q', len(data)) + data)
    write_bag(d, mc.MAGIC + mc.header() + chunk + mc.data_end() + mc.footer() + mc.MAGIC)


@case('records inside chunks', flag=None)
def case_record_count_bomb_zstd(d):
    """8 M empty /clock records in one 248 MiB zstd chunk (34 KB file)"""
    _empty_records_bomb(d, 'zstd', 8_000_000)
    return None                                        # bounded: kept or refused, said


@case('records inside chunks', flag=None)
def case_record_count_bomb_lz4(d):
    """8 M empty /clock records in one lz4 chunk (1 MB file)"""
    _empty_records_bomb(d, 'lz4', 8_000_000)
    return None


@case('records inside chunks', flag=None)
def case_record_count_bomb_small(d):
    """3 M empty /clock records in one 93 MiB zstd chunk (under the memory cap)"""
    _empty_records_bomb(d, 'zstd', 3_000_000)
    return None


# compression ------------------------------------------------------------------------
def _size_lie(d, compression, declared):
    f, b, pos, n = _std(d, compression=compression)
    c = pos['chunks'][1]
    v = c['usize'] + declared if isinstance(declared, int) and abs(declared) < 1000 else declared
    v = 10 << 30 if declared == 'huge' else (0 if declared == 0 else v)
    struct.pack_into('<Q', b, c['offset'] + 9 + 16, v)
    struct.pack_into('<Q', b, c['index_at'] + 9 + 32 + 4 + 10 * len(c['mi']) + 8 + 4 + len(compression) + 8, v)
    fix_summary_crc(b, pos)
    write_bag(d, bytes(b))
    return n


for _comp in ('zstd', 'lz4'):
    for _lie in (100, -100, 0, 'huge'):
        def _mk(d, comp=_comp, lie=_lie):
            return _size_lie(d, comp, lie)
        _mk.__doc__ = f'{_comp} chunk whose declared uncompressed size lies ({_lie}), CRC right'
        CASES[f'size_lie_{_comp}_{_lie}'] = ('compression', True, _mk)


# schemas ---------------------------------------------------------------------------
def _schema_case(d, name, text, expect_decodable=False):
    _, _, _, n = _std(d, schemas=[(1, CLOCK, CLOCK_DEF), (2, name, text)])
    return n


@case('schemas', flag='info')
def case_schema_fan_out(d):
    """types Fi holding F(i+1) a; F(i+1) b, 40 levels (2^40 inlined fields)"""
    txt = 'x/F1 a\nx/F1 b\n' + ''.join(DELIM + f'MSG: x/F{i}\nx/F{i + 1} a\nx/F{i + 1} b\n' for i in range(1, 40)) \
        + DELIM + 'MSG: x/F40\nfloat64 z\n'
    return _schema_case(d, 'x/msg/F0', txt)


@case('schemas', flag=False)
def case_field_named_self(d):
    """a legal field named `self`"""
    return _schema_case(d, 'x/msg/Self', 'float64 self\n')


@case('schemas', flag='info')
def case_schema_recursive(d):
    """a schema that contains itself"""
    return _schema_case(d, 'x/msg/Node', 'float64 v\nNode[] children\n')


@case('schemas', flag='info')
def case_schema_garbage(d):
    """schema text that is not a message definition"""
    return _schema_case(d, 'x/msg/G', '\x00\x01 garbage {{{ \n;;; ---\n')


# topics and channel QoS ------------------------------------------------------------
def _qos_case(d, qos_text):
    _, _, _, n = _std(d, channels=[(1, 1, '/clock', qos_text), (2, 2, '/x')])
    return n


@case('topics and channel QoS')
def case_qos_nested_brackets(d):
    """offered_qos_profiles of 5000 nested brackets"""
    return _qos_case(d, '[' * 5000 + ']' * 5000)


@case('topics and channel QoS')
def case_qos_deep_block(d):
    """offered_qos_profiles nested 3000 levels as block YAML"""
    return _qos_case(d, ''.join(' ' * i + '- \n' for i in range(0, 3000, 1)).replace('- \n', '-\n'))


@case('topics and channel QoS')
def case_qos_garbage(d):
    """offered_qos_profiles that is not a list of QoS profiles"""
    return _qos_case(d, '{{{ not yaml')


@case('topics and channel QoS')
def case_qos_scalar(d):
    """offered_qos_profiles a scalar"""
    return _qos_case(d, '42')


# metadata.yaml ---------------------------------------------------------------------
def _meta_case(d, text):
    f, b, pos, n = _std(d, meta=False)
    with open(os.path.join(d, 'metadata.yaml'), 'w') as fh:
        fh.write(text)
    return n


@case('metadata.yaml')
def case_meta_deep(d):
    """metadata.yaml nested 3000 deep"""
    return _meta_case(d, 'rosbag2_bagfile_information:\n' + ''.join('  ' * (i + 1) + f'k{i}:\n' for i in range(3000)))


@case('metadata.yaml')
def case_meta_deep_flow(d):
    """metadata.yaml of 3000 nested brackets"""
    return _meta_case(d, 'rosbag2_bagfile_information: ' + '[' * 3000 + ']' * 3000 + '\n')


@case('metadata.yaml')
def case_meta_huge(d):
    """a 3 MB metadata.yaml of 1.5 M items"""
    return _meta_case(d, 'rosbag2_bagfile_information:\n  custom_data:\n' + '  - 0\n' * 1_500_000)


@case('metadata.yaml')
def case_meta_alias_bomb(d):
    """a metadata.yaml anchor bomb"""
    lines = ['a0: &a0 [x, x, x, x, x, x, x, x, x]']
    for i in range(1, 10):
        lines.append(f'a{i}: &a{i} [' + ', '.join([f'*a{i - 1}'] * 9) + ']')
    lines.append('rosbag2_bagfile_information: {version: 9, relative_file_paths: [], custom_data: *a9}')
    return _meta_case(d, '\n'.join(lines) + '\n')


@case('metadata.yaml')
def case_meta_wrong_counts(d):
    """metadata.yaml listing more messages than the files hold"""
    plan = standard_plan()
    f, b, pos, n = _std(d, meta=False)
    name = os.path.basename(os.fspath(d)) + '_0.mcap'
    with open(os.path.join(d, 'metadata.yaml'), 'w') as fh:
        fh.write(metadata_yaml({'/clock': (CLOCK, 900), '/x': (F64, 600)}, [name], 1500))
    return n


@case('metadata.yaml')
def case_meta_empty_topics(d):
    """metadata.yaml with an empty topics list but a message count"""
    f, b, pos, n = _std(d, meta=False)
    name = os.path.basename(os.fspath(d)) + '_0.mcap'
    with open(os.path.join(d, 'metadata.yaml'), 'w') as fh:
        fh.write(metadata_yaml({}, [name], n))
    return n


for _v in ('abc', 99, -1, None):
    def _mkv(d, v=_v):
        f, b, pos, n = _std(d, meta=False)
        plan = standard_plan()
        text = std_metadata(d, plan)
        text = text.replace('  version: 9\n', '' if v is None else f'  version: {v}\n')
        with open(os.path.join(d, 'metadata.yaml'), 'w') as fh:
            fh.write(text)
        return n
    _mkv.__doc__ = f'metadata.yaml version {_v if _v is not None else "missing"}'
    CASES[f'meta_version_{_v}'] = ('metadata.yaml', True, _mkv)


# filesystem ------------------------------------------------------------------------
@case('filesystem')
def case_fifo(d):
    """a FIFO named <bag>_0.mcap"""
    os.makedirs(d)
    os.mkfifo(os.path.join(d, os.path.basename(os.fspath(d)) + '_0.mcap'))
    return 0


@case('filesystem')
def case_symlink_loop(d):
    """a symlink loop loop.mcap beside metadata.yaml and a good file"""
    f, b, pos, n = _std(d)
    os.symlink('loop.mcap', os.path.join(d, 'loop.mcap'))
    with open(os.path.join(d, 'metadata.yaml')) as fh:
        text = fh.read()
    with open(os.path.join(d, 'metadata.yaml'), 'w') as fh:
        fh.write(text.replace('  relative_file_paths:\n', '  relative_file_paths:\n  - loop.mcap\n'))
    return n


@case('filesystem')
def case_directory_named_mcap(d):
    """a directory named <bag>_1.mcap"""
    f, b, pos, n = _std(d, meta=False)
    os.makedirs(os.path.join(d, os.path.basename(os.fspath(d)) + '_1.mcap'))
    return n


@case('filesystem')
def case_metadata_fifo(d):
    """metadata.yaml is a FIFO"""
    f, b, pos, n = _std(d, meta=False)
    os.mkfifo(os.path.join(d, 'metadata.yaml'))
    return n


# --------------------------------------------------------------------------- config files
CONFIG_CASES: dict = {}        # name -> (family, 'error' | 'ok', file bytes builder(root))


def _scn(root):
    return (root / 'config' / 'scenarios' / 'continuum_circle_smbsc.yaml').read_text().replace(
        'params_file: continuum.yaml', f'params_file: {root}/config/continuum.yaml').replace(
        'params_file: smbsc.yaml', f'params_file: {root}/config/smbsc.yaml')


def _anchor_bomb(levels=9):
    return '\n'.join(['x0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1]'] + [
        f'x{i}: &a{i} [' + ', '.join([f'*a{i - 1}'] * 9) + ']' for i in range(1, levels)]) + '\n'


def _config(name, family, want):
    def deco(fn):
        CONFIG_CASES[name] = (family, want, fn)
        return fn
    return deco


S, T = 'scenario YAML and params files', 'sweep study files'
_config('anchor_bomb_plant_params', S, 'error')(
    lambda r: (_anchor_bomb() + _scn(r).replace('  params:\n', '  params:\n    bomb: *a8\n')).encode())
_config('extra_3000_deep_flow', S, 'error')(lambda r: (_scn(r) + 'extra: ' + '[' * 3000 + ']' * 3000 + '\n').encode())
_config('extra_20000_deep_flow', S, 'error')(lambda r: (_scn(r) + 'extra: ' + '[' * 20000 + ']' * 20000 + '\n').encode())
_config('extra_3000_deep_block', S, 'error')(
    lambda r: (_scn(r) + 'extra:\n' + ''.join(' ' * (i + 1) + f'k{i}:\n' for i in range(3000))).encode())
_config('array_2M', S, 'error')(lambda r: (_scn(r) + 'extra:\n  a: [' + ','.join(['1'] * 2_000_000) + ']\n').encode())
_config('rtf_1e-300', S, 'error')(lambda r: _scn(r).replace(
    'time: {mode: lockstep', 'time: {real_time_factor: 1.0e-300, mode: realtime').encode())
_config('nan_gain', S, 'error')(lambda r: _scn(r).replace(
    f'  params_file: {r}/config/smbsc.yaml', f'  params_file: {r}/config/smbsc.yaml\n  params: {{k1: .nan}}').encode())
_config('gravity_1e1', S, 'ok')(lambda r: _scn(r).replace('    initial_position', '    gravity: 1e1\n    initial_position').encode())
_config('non_utf8_scenario', S, 'error')(lambda r: _scn(r).encode() + b'extra: {a: "\xff"}\n')
_config('scenario_is_a_fifo', S, 'error')(None)

_ST = ('function: admt_ros.reproduce.train:sperling_cell\nmetrics: [samples]\nparams: {duration: 1.0}\n')
_config('function_os_system', T, 'error')(
    lambda r: b'function: os:system\nmetrics: [x]\ngrid: {cells: [{command: "touch /tmp/admt21_campaign_pwned"}]}\n')
_config('study_non_utf8', T, 'error')(lambda r: (_ST + 'grid: {product: {speed: [10.0]}}\n').encode() + b'# \xff\n')
_config('study_20000_deep', T, 'error')(lambda r: (_ST + 'grid: ' + '[' * 20000 + ']' * 20000 + '\n').encode())
_config('study_linspace_1e9', T, 'error')(lambda r: (_ST + 'grid: {product: {speed: {linspace: [10, 100, 1e9]}}}\n').encode())
_config('study_arange_1e12', T, 'error')(lambda r: (_ST + 'grid: {product: {speed: {arange: [0, 1e12, 1]}}}\n').encode())
_config('study_grid_1e4x1e4', T, 'error')(lambda r: (_ST + 'grid: {product: {speed: {linspace: [10, 100, 10000]}, '
                                                     'track_seed: {arange: [0, 9999, 1]}}}\n').encode())
_config('study_anchor_bomb', T, 'error')(lambda r: (_anchor_bomb() + _ST + 'grid: {product: {speed: *a8}}\n').encode())
_config('study_ok', T, 'ok')(lambda r: (_ST + 'grid: {product: {speed: [10.0, 20.0]}}\n').encode())


# --------------------------------------------------------------------------- live graph
class CommandMimic:
    """A foreign node beside a live graph: from the first state it sees on ``<ns>/joint_states``
    (the plant has started, bound to its controller) it publishes ``<ns>/effort_command`` and
    answers every state with ``effort`` on the plant's command names, stamped like the state,
    under ``frame_id`` (the bound controller's name: an impersonator; another name: a stray).
    Runs in a thread with a context of its own on ``domain``; ``gid`` is its publisher's GID as
    its own view of the graph lists it."""

    def __init__(self, domain, ns, names, frame_id, node_name='imposter', effort=50.0, every=1):
        import threading
        self.domain, self.ns, self.names, self.frame_id = domain, ns, list(names), frame_id
        self.node_name, self.effort, self.every = node_name, effort, every
        self.sent = self.states = 0
        self.gid = None
        self.pub = None
        self._stop = threading.Event()
        self._ready = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self):
        self._thread.start()
        assert self._ready.wait(60), 'the mimic node did not start'
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join(30)

    def _run(self):
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from sensor_msgs.msg import JointState

        from admt_ros.ros.msgs import QOS as Q
        from admt_ros.ros.stepping import gid_hex
        ctx = Context()
        rclpy.init(context=ctx, domain_id=self.domain)
        node = rclpy.create_node(self.node_name, context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        topic = f'{self.ns}/effort_command'

        def on_state(msg):
            self.states += 1
            if self.pub is None:
                self.pub = node.create_publisher(JointState, topic, Q)
            if self.states % self.every:
                return
            cmd = JointState(name=self.names, effort=[self.effort] * len(self.names))
            cmd.header.stamp = msg.header.stamp
            cmd.header.frame_id = self.frame_id
            self.pub.publish(cmd)
            self.sent += 1
        node.create_subscription(JointState, f'{self.ns}/joint_states', on_state, Q)
        self._ready.set()
        try:
            while not self._stop.is_set():
                ex.spin_once(timeout_sec=0.01)
                if self.pub is not None and self.gid is None:
                    mine = [i for i in node.get_publishers_info_by_topic(topic) if i.node_name == self.node_name]
                    self.gid = gid_hex(mine[0].endpoint_gid) if mine else None
        finally:
            ex.shutdown()
            node.destroy_node()
            rclpy.shutdown(context=ctx)
