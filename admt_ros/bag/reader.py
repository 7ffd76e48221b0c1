"""Read rosbag2-style MCAP bags (directory with or without metadata.yaml, or one .mcap file).

Pure Python (mcap + the CDR codec of cdr.py), no rclpy, no ROS graph.

* Intact files are read through the MCAP summary/chunk index, in log-time order.
* A file without a valid summary (recorder killed, truncated copy) is scanned record by
  record: every complete, CRC-valid chunk is returned; where the scan stops, a problem
  ``"<file>: <why> at byte <offset> (N messages recovered)"`` is recorded in
  ``BagReader.problems`` (and the caller decides whether to warn). Nothing raises a
  traceback at the user for a damaged file; ``BagError`` (one line) is raised only when
  nothing at all is readable.
"""
from __future__ import annotations

import re
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from .cdr import CdrError, codec_for
from .writer import BagError

MAGIC = b'\x89MCAP0\r\n'
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
OP_DATA_END = 0x0F


@dataclass
class RawMessage:
    topic: str
    type: str
    log_time: int
    publish_time: int
    data: bytes
    sequence: int = 0


@dataclass
class TopicSummary:
    name: str
    type: str
    message_count: int = 0
    serialization_format: str = 'cdr'
    offered_qos_profiles: list = field(default_factory=list)
    type_description_hash: str = ''
    schema: str = ''


def _file_index(p: Path):
    m = re.search(r'_(\d+)\.mcap$', p.name)
    return (int(m.group(1)) if m else -1, p.name)


# --------------------------------------------------------------------------- scanning
def _decompress(compression, data, size):
    if compression == '':
        return data
    if compression == 'zstd':
        import zstandard
        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == 'lz4':
        import lz4.frame
        return lz4.frame.decompress(data)
    raise ValueError(f'unsupported chunk compression {compression!r}')


def _str(b, off):
    (n,) = struct.unpack_from('<I', b, off)
    off += 4
    return bytes(b[off:off + n]).decode(), off + n


def _map(b, off):
    (n,) = struct.unpack_from('<I', b, off)
    off += 4
    end = off + n
    out = {}
    while off < end:
        k, off = _str(b, off)
        v, off = _str(b, off)
        out[k] = v
    return out, off


def _parse_records(buf, schemas, channels, out, skipped=None):
    """Parse a sequence of records (file body or decompressed chunk) into schemas/channels/
    messages. Returns (offset reached, problem or None). A chunk that fails its CRC or
    does not decompress is skipped (``skipped`` gets (offset, why)) and the scan goes on:
    the enclosing record length is still valid. A truncated record ends the scan."""
    off, n = 0, len(buf)
    while off < n:
        if off + 9 > n:
            return off, 'truncated record header'
        op = buf[off]
        (length,) = struct.unpack_from('<Q', buf, off + 1)
        body_start = off + 9
        if body_start + length > n:
            return off, f'truncated record (opcode 0x{op:02x}, {length} bytes declared)'
        body = buf[body_start:body_start + length]
        try:
            if op == OP_SCHEMA:
                (sid,) = struct.unpack_from('<H', body, 0)
                name, o = _str(body, 2)
                enc, o = _str(body, o)
                (dl,) = struct.unpack_from('<I', body, o)
                schemas[sid] = (name, enc, bytes(body[o + 4:o + 4 + dl]))
            elif op == OP_CHANNEL:
                (cid, sid) = struct.unpack_from('<HH', body, 0)
                topic, o = _str(body, 4)
                enc, o = _str(body, o)
                meta, o = _map(body, o)
                channels[cid] = (topic, enc, sid, meta)
            elif op == OP_MESSAGE:
                cid, seq, lt, pt = struct.unpack_from('<HIQQ', body, 0)
                out.append((cid, seq, lt, pt, bytes(body[22:])))
            elif op == OP_CHUNK:
                start, end, usize, ucrc = struct.unpack_from('<QQQI', body, 0)
                comp, o = _str(body, 28)
                (clen,) = struct.unpack_from('<Q', body, o)
                data = bytes(body[o + 8:o + 8 + clen])
                why = None
                if len(data) != clen:
                    why = 'chunk shorter than declared'
                else:
                    try:
                        raw = _decompress(comp, data, usize)
                    except Exception as exc:          # noqa: BLE001 - zstd/lz4 errors vary
                        why = f'chunk does not decompress ({exc})'
                    else:
                        if ucrc and zlib.crc32(raw) != ucrc:
                            why = 'chunk CRC mismatch'
                if why is None:
                    inner = []
                    s2, c2 = dict(schemas), dict(channels)
                    _, prob = _parse_records(memoryview(raw), s2, c2, inner)
                    if prob:
                        why = f'corrupt chunk ({prob})'
                    else:
                        schemas.update(s2)
                        channels.update(c2)
                        out.extend(inner)
                if why is not None:
                    if skipped is None:
                        return off, why
                    skipped.append((off, why))
            elif op in (OP_FOOTER, OP_DATA_END):
                return off, None
        except (struct.error, ValueError, UnicodeDecodeError) as exc:
            return off, f'corrupt record 0x{op:02x} ({exc})'
        off = body_start + length
    return off, None


def scan_file(path: Path):
    """Recover schemas, channels and messages from a possibly truncated MCAP file.

    Returns (schemas, channels, messages, problem) with problem None for a clean file.
    """
    data = Path(path).read_bytes()
    schemas, channels, msgs = {}, {}, []
    if not data.startswith(MAGIC):
        return schemas, channels, msgs, f'{path}: not an MCAP file (bad magic at byte 0)'
    skipped = []
    off, prob = _parse_records(memoryview(data)[8:], schemas, channels, msgs, skipped)
    probs = [f'{why} at byte {o + 8}, chunk skipped' for o, why in skipped]
    if prob:
        probs.append(f'{prob} at byte {off + 8} of {len(data)}')
    elif not data.endswith(MAGIC) or len(data) < 16:
        probs.append(f'file ends without footer at byte {len(data)}')
    if probs:
        return schemas, channels, msgs, f'{path}: {"; ".join(probs)} ({len(msgs)} messages recovered)'
    return schemas, channels, msgs, None


# --------------------------------------------------------------------------- reader
class BagReader:
    def __init__(self, path):
        p = Path(path)
        if not p.exists():
            raise BagError(f'bag {p} does not exist')
        self.problems: list[str] = []
        self.metadata = None
        if p.is_file():
            self.directory = p.parent
            self.files = [p]
        else:
            self.directory = p
            meta = p / 'metadata.yaml'
            if meta.is_file():
                try:
                    self.metadata = yaml.safe_load(meta.read_text())['rosbag2_bagfile_information']
                except Exception as exc:       # noqa: BLE001 - reported, bag still opens
                    self.problems.append(f'{meta}: unreadable ({exc}); scanning the .mcap files')
            files = []
            if self.metadata:
                for rel in self.metadata.get('relative_file_paths', []):
                    f = p / rel
                    if f.is_file():
                        files.append(f)
                    else:
                        self.problems.append(f'{f}: listed in metadata.yaml but missing')
            if not files:
                files = sorted(p.glob('*.mcap'), key=_file_index)
            self.files = files
        if not self.files:
            raise BagError(f'bag {p} has no .mcap files')
        self._scanned = {}            # file -> (schemas, channels, msgs) for damaged files
        self._summaries = {}
        self.topics: dict[str, TopicSummary] = {}
        self._index()

    # ------------------------------------------------------------------ index
    def _open_summary(self, f: Path):
        from mcap.reader import make_reader
        fh = open(f, 'rb')
        try:
            r = make_reader(fh)
            s = r.get_summary()
            if s is None or s.statistics is None:
                raise ValueError('no summary')
            return fh, r, s
        except Exception:              # noqa: BLE001 - fall back to scanning
            fh.close()
            return None

    def _index(self):
        for f in self.files:
            opened = self._open_summary(f)
            if opened is not None:
                fh, r, s = opened
                fh.close()
                self._summaries[f] = s
                for cid, ch in s.channels.items():
                    sc = s.schemas.get(ch.schema_id)
                    self._add_topic(ch.topic, sc.name if sc else '', ch.message_encoding,
                                    ch.metadata, sc.data.decode(errors='replace') if sc else '',
                                    s.statistics.channel_message_counts.get(cid, 0))
                continue
            schemas, channels, msgs, prob = scan_file(f)
            if prob:
                self.problems.append(prob)
            self._scanned[f] = (schemas, channels, msgs)
            counts = {}
            for m in msgs:
                counts[m[0]] = counts.get(m[0], 0) + 1
            for cid, (topic, enc, sid, meta) in channels.items():
                sc = schemas.get(sid)
                self._add_topic(topic, sc[0] if sc else '', enc, meta,
                                sc[2].decode(errors='replace') if sc else '', counts.get(cid, 0))
        if not self.topics and self.problems:
            raise BagError('; '.join(self.problems))

    def _add_topic(self, topic, type_, enc, meta, schema, count):
        t = self.topics.get(topic)
        if t is None:
            qos = []
            if meta.get('offered_qos_profiles'):
                try:
                    qos = yaml.safe_load(meta['offered_qos_profiles']) or []
                except yaml.YAMLError:
                    qos = []
            t = self.topics[topic] = TopicSummary(topic, type_, 0, enc, qos,
                                                  meta.get('topic_type_hash', ''), schema)
        t.message_count += count

    # ------------------------------------------------------------------ API
    @property
    def message_count(self):
        return sum(t.message_count for t in self.topics.values())

    def require(self, topic):
        if topic not in self.topics:
            have = ', '.join(sorted(self.topics)) or '(none)'
            raise BagError(f'topic {topic!r} is not in bag {self.directory}; it has: {have}')
        return self.topics[topic]

    def time_range(self):
        lo, hi = None, None
        for s in self._summaries.values():
            st = s.statistics
            if st.message_count:
                lo = st.message_start_time if lo is None else min(lo, st.message_start_time)
                hi = st.message_end_time if hi is None else max(hi, st.message_end_time)
        for _, _, msgs in self._scanned.values():
            for m in msgs:
                lo = m[2] if lo is None else min(lo, m[2])
                hi = m[2] if hi is None else max(hi, m[2])
        return lo, hi

    def messages(self, topics=None, start_ns=None, end_ns=None):
        """Yield RawMessage in log-time order per file, files in order."""
        sel = None if topics is None else set([topics] if isinstance(topics, str) else topics)
        for f in self.files:
            if f in self._scanned:
                schemas, channels, msgs = self._scanned[f]
                rows = sorted(msgs, key=lambda m: m[2])
                for cid, seq, lt, pt, data in rows:
                    ch = channels.get(cid)
                    if ch is None or (sel is not None and ch[0] not in sel):
                        continue
                    if (start_ns is not None and lt < start_ns) or (end_ns is not None and lt > end_ns):
                        continue
                    sc = schemas.get(ch[2])
                    yield RawMessage(ch[0], sc[0] if sc else '', lt, pt, data, seq)
                continue
            from mcap.reader import make_reader
            seen = set()
            with open(f, 'rb') as fh:
                r = make_reader(fh, validate_crcs=True)
                try:
                    it = r.iter_messages(topics=None if sel is None else list(sel),
                                         starting_at=start_ns,
                                         ending_before=None if end_ns is None else end_ns + 1)
                    for sc, ch, m in it:
                        seen.add((ch.topic, m.log_time, m.sequence))
                        yield RawMessage(ch.topic, sc.name if sc else '', m.log_time,
                                         m.publish_time, m.data, m.sequence)
                    continue
                except Exception:              # noqa: BLE001 - damaged chunk in an indexed file
                    pass
            # a damaged chunk in an indexed file: scan it, skipping the bad chunks
            schemas, channels, msgs, prob = scan_file(f)
            if prob:
                self.problems.append(prob)
            self._scanned[f] = (schemas, channels, msgs)
            for cid, seq, lt, pt, data in sorted(msgs, key=lambda m: m[2]):
                ch = channels.get(cid)
                if ch is None or (sel is not None and ch[0] not in sel) or (ch[0], lt, seq) in seen:
                    continue
                if (start_ns is not None and lt < start_ns) or (end_ns is not None and lt > end_ns):
                    continue
                sc = schemas.get(ch[2])
                yield RawMessage(ch[0], sc[0] if sc else '', lt, pt, data, seq)

    def codec(self, topic):
        t = self.require(topic)
        return codec_for(t.type, t.schema or None)

    def decoded(self, topics=None, start_ns=None, end_ns=None, on_error=None):
        """Yield (RawMessage, Msg). Topics whose type cannot be decoded are skipped with a
        problem entry ("unknown message type"), each once."""
        bad = set()
        codecs = {}
        for raw in self.messages(topics, start_ns, end_ns):
            if raw.topic in bad:
                continue
            c = codecs.get(raw.topic)
            if c is None:
                try:
                    c = codecs[raw.topic] = self.codec(raw.topic)
                except (CdrError, LookupError, ValueError) as exc:
                    bad.add(raw.topic)
                    self.problems.append(f'topic {raw.topic} ({raw.type}): unknown message type, '
                                         f'skipped ({exc})')
                    continue
            try:
                yield raw, c.decode(raw.data)
            except CdrError as exc:
                self.problems.append(f'topic {raw.topic}: message at log time {raw.log_time} '
                                     f'undecodable ({exc})')
                if on_error == 'raise':
                    raise

    def publish_time_range(self):
        """(first, last) publish_time in ns: the messages' own (sim) time; one pass."""
        lo = hi = None
        for m in self.messages():
            lo = m.publish_time if lo is None else min(lo, m.publish_time)
            hi = m.publish_time if hi is None else max(hi, m.publish_time)
        return lo, hi

    def info(self, sim_time: bool = False) -> dict:
        lo, hi = self.time_range()
        out = {'path': str(self.directory), 'files': [str(f.name) for f in self.files],
                'has_metadata_yaml': self.metadata is not None,
                'message_count': self.message_count,
                'start_ns': lo, 'end_ns': hi,
                'duration_s': (hi - lo) * 1e-9 if lo is not None else 0.0,
                'topics': {n: {'type': t.type, 'count': t.message_count}
                           for n, t in sorted(self.topics.items())},
                'problems': list(self.problems)}
        if sim_time:
            plo, phi = self.publish_time_range()
            out['publish_time_start_s'] = None if plo is None else plo * 1e-9
            out['publish_time_end_s'] = None if phi is None else phi * 1e-9
        return out


def open_bag(path) -> BagReader:
    return BagReader(path)

