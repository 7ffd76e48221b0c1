"""Bounded, streaming MCAP record reading (pure Python; the engine under bag/reader.py).

Record layout (MCAP specification, foxglove/mcap docs/specification/README.md)::

    <magic 8><Header><data section ... DataEnd>[<summary>][<summary offsets>]<Footer><magic 8>
    record   = opcode u8, content length u64, content
    Chunk    = start u64, end u64, uncompressed_size u64, uncompressed_crc u32,
               compression str, records (u64 length + bytes)
    Footer   = summary_start u64, summary_offset_start u64, summary_crc u32 (29 bytes + magic)

Two ways to find a file's chunks:

* ``read_summary``: the footer and the summary section (CRC checked when the writer stored
  one), then every chunk index entry is checked against the chunk record header it points
  to (one small read per chunk). Counts are the summary's claim: *unverified*.
* ``scan_file``: record by record from byte 8, decompressing and CRC-checking every chunk
  (the *verified* view). A damaged record does not end the scan: the scanner resynchronises
  on the next consistent chunk record (opcode, lengths, compression name, time range) and
  goes on; schema and channel records lost with a damaged chunk are taken from the summary
  when it has intact copies. Each problem names the file and byte offset.

Bounds (hostile input): every length is checked against the bytes that remain in its record
and in the file before anything is allocated; a chunk is decompressed into at most its
declared ``uncompressed_size``, which must not exceed ``memory_cap()`` (default 256 MiB,
``ADMT_BAG_MEMORY_CAP_MB``); files are read with positioned reads, never whole.
"""
from __future__ import annotations

import errno
import os
import re
import struct
import zlib
from dataclasses import dataclass, field

MAGIC = b'\x89MCAP0\r\n'
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 1, 2, 3, 4, 5, 6
OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_ATTACHMENT, OP_ATTACHMENT_INDEX = 7, 8, 9, 10
OP_STATISTICS, OP_METADATA, OP_METADATA_INDEX, OP_SUMMARY_OFFSET, OP_DATA_END = 11, 12, 13, 14, 15
COMPRESSIONS = ('', 'zstd', 'lz4')
FOOTER_LEN = 1 + 8 + 20
_HDR = struct.Struct('<BQ')
_MSGREC = struct.Struct('<BQHIQQ')          # opcode, length, channel, sequence, log, publish
_CHUNK_HEAD = struct.Struct('<QQQII')       # start, end, usize, crc, compression length
_Q = struct.Struct('<Q')
_I = struct.Struct('<I')
_H = struct.Struct('<H')
UNCHUNKED = 'messages outside chunks (no chunk index)'   # valid, read by scanning
LOOSE_RUN_MAX = 4 << 20                     # records outside chunks are read in runs this big
DEFAULT_CAP_MB = 128                        # chunk data + its rows held at once (see memory_cap)
ROW_COST = 256                              # bytes of Python objects per message row held
RESYNC_MAX = 256 << 20                      # bytes of data a resync scans before giving up


class RecordError(ValueError):
    """A record or chunk that cannot be read; ``str()`` says why (one line)."""


def memory_cap() -> int:
    """Most bytes the reader holds for one chunk (its uncompressed data plus ``ROW_COST`` per
    message record in it) or for a summary. Default 128 MiB (``ADMT_BAG_MEMORY_CAP_MB``): with
    the interpreter's ~50 MB a read stays under 200 MB whatever the file declares."""
    try:
        mb = float(os.environ.get('ADMT_BAG_MEMORY_CAP_MB', str(DEFAULT_CAP_MB)))
    except ValueError:
        mb = float(DEFAULT_CAP_MB)
    if not mb == mb:                    # NaN
        mb = float(DEFAULT_CAP_MB)
    return int(max(mb, 1.0) * (1 << 20))


def max_chunk_count(cap: int | None = None) -> int:
    """Most chunks one file may have: each indexed chunk costs about 200 bytes of memory."""
    return (memory_cap() if cap is None else cap) // 256


def _mb(n: int) -> str:
    return f'{n / (1 << 20):.1f} MiB'


@dataclass(slots=True)
class ChunkRef:
    """Where a chunk's records are. ``compression`` None: a run of records outside chunks
    (``data_offset``/``csize`` span raw records in the file)."""
    offset: int
    length: int
    start: int
    end: int
    compression: str | None
    usize: int
    crc: int
    data_offset: int
    csize: int
    mi_len: int = 0                     # message index bytes after the chunk (chunk index)
    mi_offsets: tuple = ()              # message index record offsets (chunk index)


@dataclass
class FileIndex:
    path: str
    size: int = 0
    schemas: dict = field(default_factory=dict)      # id -> (name, encoding, data bytes)
    channels: dict = field(default_factory=dict)     # id -> (topic, encoding, schema id, metadata)
    chunks: list = field(default_factory=list)       # ChunkRef, file order
    counts: dict = field(default_factory=dict)       # channel id -> messages
    verified: bool = False
    log_start: int | None = None
    log_end: int | None = None
    pub_start: int | None = None
    pub_end: int | None = None
    problems: list = field(default_factory=list)
    summary_message_count: int | None = None
    summary: object = None                           # Summary when one was read

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())


@dataclass
class Summary:
    schemas: dict
    channels: dict
    chunks: list
    message_count: int | None
    counts: dict | None
    start: int
    end: int
    crc_ok: bool
    offset: int = 0                     # byte where the summary section starts


# --------------------------------------------------------------------------- primitives
def _bytes32(b, off, end, what='byte array'):
    """uint32-length-prefixed bytes inside a record ending at ``end``."""
    if off + 4 > end:
        raise RecordError(f'{what} length past the end of its record')
    (n,) = _I.unpack_from(b, off)
    off += 4
    if off + n > end:
        raise RecordError(f'{what} of {n} bytes runs past the end of its record')
    return bytes(b[off:off + n]), off + n


def _str(b, off, end):
    data, off = _bytes32(b, off, end, 'string')
    return data.decode('utf-8'), off


def _strmap(b, off, end):
    if off + 4 > end:
        raise RecordError('map length past the end of its record')
    (n,) = _I.unpack_from(b, off)
    off += 4
    stop = off + n
    if stop > end:
        raise RecordError(f'map of {n} bytes runs past the end of its record')
    out = {}
    while off < stop:
        k, off = _str(b, off, stop)
        v, off = _str(b, off, stop)
        out[k] = v
    return out, off


def _countmap(b, off, end):
    """Map<uint16, uint64> (statistics, chunk index)."""
    if off + 4 > end:
        raise RecordError('map length past the end of its record')
    (n,) = _I.unpack_from(b, off)
    off += 4
    if off + n > end or n % 10:
        raise RecordError(f'map of {n} bytes does not fit its record')
    out = {}
    for k, v in struct.iter_unpack('<HQ', bytes(b[off:off + n])):
        out[k] = v
    return out, off + n


def parse_schema(b, off, end):
    if off + 2 > end:
        raise RecordError('schema record too short')
    (sid,) = _H.unpack_from(b, off)
    name, o = _str(b, off + 2, end)
    enc, o = _str(b, o, end)
    data, o = _bytes32(b, o, end)
    return sid, (name, enc, data)


def parse_channel(b, off, end):
    if off + 4 > end:
        raise RecordError('channel record too short')
    cid, sid = struct.unpack_from('<HH', b, off)
    topic, o = _str(b, off + 4, end)
    enc, o = _str(b, o, end)
    meta, o = _strmap(b, o, end)
    return cid, (topic, enc, sid, meta)


def pread(fd: int, n: int, off: int) -> bytes:
    out = os.pread(fd, n, off)
    if len(out) < n:                  # short read (a pipe, NFS): keep reading to n or EOF
        parts = [out]
        got = len(out)
        while got < n:
            more = os.pread(fd, n - got, off + got)
            if not more:
                break
            parts.append(more)
            got += len(more)
        out = b''.join(parts)
    return out


# --------------------------------------------------------------------------- decompression
def _pieces(compression: str, data: bytes, piece: int):
    """The decompressed data in pieces of at most ``piece`` bytes (nothing more held)."""
    if compression == 'zstd':
        import zstandard
        r = zstandard.ZstdDecompressor().stream_reader(data, read_across_frames=True)
        while True:
            try:
                out = r.read(piece)
            except zstandard.ZstdError as exc:
                raise RecordError(f'zstd: {exc}') from None
            if not out:
                return
            yield out
    elif compression == 'lz4':
        import lz4.frame
        d = lz4.frame.LZ4FrameDecompressor()
        src = data
        while True:
            try:
                out = d.decompress(src, max_length=piece)
            except RuntimeError as exc:
                raise RecordError(f'lz4: {exc}') from None
            src = b''
            if not out:
                return
            yield out
            if d.eof:
                return
    else:
        raise RecordError(f'unsupported chunk compression {compression!r}')


def _inflate(compression: str, data: bytes, usize: int, cap: int, crc: int = 0) -> bytes:
    """The decompressed bytes, at most ``cap`` (RecordError past it, nothing more held).
    The declared ``usize`` is only the first guess of the size: a chunk whose declared size
    lies but whose data inflate to its stored ``crc`` is readable (mcap's StreamReader reads
    it); without a stored CRC more bytes than declared are refused."""
    if usize <= cap:
        out = b''.join(_first(compression, data, usize + 1))
        if len(out) <= usize:
            return out                       # the declared size or shorter: the caller checks
        if not crc:
            raise RecordError(f'chunk decompresses to more bytes, {usize} declared (no CRC stored to '
                              'check them)')
    elif not crc:
        raise RecordError(f'chunk declares {_mb(usize)}, above the memory cap of {_mb(cap)} '
                          '(ADMT_BAG_MEMORY_CAP_MB raises it)')
    total = c = 0                            # the size lies: measure it and its CRC, holding
    for p in _pieces(compression, data, 8 << 20):    # 8 MiB at a time
        total += len(p)
        if total > cap:
            raise RecordError(f'chunk decompresses to more than the memory cap of {_mb(cap)}, '
                              f'{usize} bytes declared (ADMT_BAG_MEMORY_CAP_MB raises it)')
        c = zlib.crc32(p, c)
    if c != crc:
        raise RecordError(f'chunk declares {usize} uncompressed bytes, decompresses to {total} and does '
                          'not match its CRC')
    return b''.join(_first(compression, data, total))


def _first(compression, data, n):
    """The first ``n`` decompressed bytes (one piece when the codec gives them at once)."""
    got = 0
    for p in _pieces(compression, data, n):
        yield p
        got += len(p)
        if got >= n:
            return


def decompress(compression: str, data: bytes, usize: int) -> bytes:
    """Exactly ``usize`` bytes or RecordError; never produces more than ``usize`` bytes."""
    if compression == '':
        if len(data) != usize:
            raise RecordError(f'uncompressed chunk holds {len(data)} bytes, {usize} declared')
        return data
    out = _inflate(compression, data, usize, usize, 0)
    if len(out) != usize:
        raise RecordError(f'chunk decompresses to {len(out)} bytes, {usize} declared')
    return out


def load_chunk(fd: int, ref: ChunkRef, cap: int | None = None, notes: list | None = None) -> bytes:
    """The uncompressed records of ``ref``, bounded by ``cap``. Strict (RecordError) when
    ``notes`` is None: sizes as declared and the CRC matching. With a list, a declared size
    that lies is accepted when the stored CRC matches (said in ``notes``), and a CRC
    mismatch is returned with ``'crc'`` appended to ``notes`` for the caller to decide."""
    cap = memory_cap() if cap is None else cap
    if ref.csize > cap or (notes is None and ref.usize > cap):
        raise RecordError(f'chunk declares {_mb(max(ref.usize, ref.csize))}, above the memory cap of '
                          f'{_mb(cap)} (ADMT_BAG_MEMORY_CAP_MB raises it)')
    data = pread(fd, ref.csize, ref.data_offset)
    if len(data) != ref.csize:
        raise RecordError(f'chunk data cut short ({len(data)} of {ref.csize} bytes)')
    if ref.compression is None:
        return data
    raw = data if ref.compression == '' else _inflate(ref.compression, data, ref.usize, cap,
                                                                 ref.crc if notes is not None else 0)
    crc_ok = not ref.crc or zlib.crc32(raw) == ref.crc
    if len(raw) != ref.usize:
        if notes is None or not ref.crc or not crc_ok:
            raise RecordError(f'chunk declares {ref.usize} uncompressed bytes, holds {len(raw)}'
                              + ('' if ref.crc else ' (no CRC stored to check them)'))
        notes.append(f'declares {ref.usize} uncompressed bytes, holds {len(raw)} (the CRC matches: read)')
    if not crc_ok:
        if notes is None:
            raise RecordError('chunk CRC mismatch')
        notes.append('crc')
    return raw


def chunk_records(buf, schemas=None, channels=None, notes: list | None = None, cap: int | None = None):
    """Messages of one chunk's records: list of (channel, sequence, log, publish, data) and
    whether they are in log-time order. Schema / channel records go into the dicts given.
    A record whose framing breaks raises RecordError carrying the messages read before it
    (``.rows``); with ``notes`` a list, a schema/channel record that does not parse inside a
    sound frame is skipped and said there. More records than the memory cap allows
    (``ROW_COST`` each beside the chunk's data) raise RecordError with no rows."""
    n = len(buf)
    max_rows = max(((memory_cap() if cap is None else cap) - n) // ROW_COST, 4096)
    off = 0
    rows = []
    append = rows.append
    unpack = _MSGREC.unpack_from
    hdr = _HDR.unpack_from
    ordered = True
    last = -1
    try:
        while off < n:
            if buf[off] == OP_MESSAGE and off + 31 <= n:
                _, ln, cid, seq, lt, pt = unpack(buf, off)
                e = off + 9 + ln
                if ln < 22 or e > n:
                    raise RecordError(f'message record of {ln} bytes does not fit its chunk')
                append((cid, seq, lt, pt, buf[off + 31:e]))
                if lt < last:
                    ordered = False
                last = lt
                off = e
                if len(rows) > max_rows:
                    rows.clear()
                    raise _rows_error(f'chunk holds more than {max_rows} message records ({ROW_COST} bytes '
                                      f'each beside its {_mb(n)} of data pass the memory cap; '
                                      'ADMT_BAG_MEMORY_CAP_MB raises it)', [])
                continue
            if off + 9 > n:
                raise RecordError('truncated record header')
            op, ln = hdr(buf, off)
            s = off + 9
            e = s + ln
            if e > n:
                raise RecordError(f'record 0x{op:02x} of {ln} bytes does not fit its chunk')
            if op == OP_MESSAGE:
                raise RecordError(f'message record of {ln} bytes is too short')
            try:
                if op == OP_SCHEMA:
                    sid, sc = parse_schema(buf, s, e)
                    if schemas is not None and sid:
                        schemas.setdefault(sid, sc)
                elif op == OP_CHANNEL:
                    cid, ch = parse_channel(buf, s, e)
                    if channels is not None:
                        channels.setdefault(cid, ch)
            except (RecordError, struct.error, UnicodeDecodeError) as exc:
                if notes is None:
                    raise
                what = 'schema' if op == OP_SCHEMA else 'channel'
                notes.append(f'{what} record at byte {off} of the chunk records does not parse '
                             f'({_one_line(exc)}); skipped')
            off = e
    except RecordError as exc:
        if getattr(exc, 'rows', None) is not None:
            raise
        raise _rows_error(f'{exc} at byte {off} of the chunk records', rows) from None
    except (struct.error, UnicodeDecodeError) as exc:
        raise _rows_error(f'{_one_line(exc)} at byte {off} of the chunk records', rows) from None
    return rows, ordered


def _rows_error(msg, rows):
    """A RecordError carrying ``rows``, made outside the raising frame: a local holding it
    would tie the frame (and the chunk's data, up to the memory cap) into a reference cycle
    that only the cyclic GC frees (measured: 82 MB held after a refused chunk)."""
    e = RecordError(msg)
    e.rows = rows
    return e


def _one_line(exc) -> str:
    t = str(exc)
    return t.splitlines()[0] if t else type(exc).__name__


def read_chunk(fd: int, ref: ChunkRef, schemas: dict, channels: dict, cap: int | None = None):
    """(rows, ordered, notes) of one chunk, keeping every record that can be trusted: a chunk
    whose CRC matches (a declared size that lies is said, not fatal; a schema/channel record
    that does not parse is skipped); a chunk whose CRC is stale only when every record in
    it parses (said as "not verified"). A record whose frame breaks keeps the messages
    before it. ``notes``: phrases for a problem line (empty for a clean chunk). Raises
    RecordError (one line) when nothing of the chunk is kept."""
    notes: list = []
    raw = load_chunk(fd, ref, cap, notes)
    stale = 'crc' in notes
    if stale:
        notes.remove('crc')
    sc, ch = {}, {}
    try:
        rows, ordered = chunk_records(raw, sc, ch, None if stale else notes, cap)
    except RecordError as exc:
        rows = getattr(exc, 'rows', None) or []
        if stale:
            raise RecordError(f'chunk CRC mismatch and {exc}') from None
        if not rows:
            raise
        notes.append(f'{exc}; the {len(rows)} messages before it kept')
        ordered = False
    if stale:
        notes.append(f'chunk CRC mismatch; its {len(rows)} messages parse: kept, not verified')
    for k, v in sc.items():
        schemas.setdefault(k, v)
    for k, v in ch.items():
        channels.setdefault(k, v)
    if rows and ref.compression is not None:
        lo = min(r[2] for r in rows) if not ordered else rows[0][2]
        hi = max(r[2] for r in rows) if not ordered else rows[-1][2]
        if lo < ref.start or hi > ref.end:
            notes.append(f'chunk claims log times [{ref.start}, {ref.end}] ns, its messages span [{lo}, {hi}]')
            ref.start, ref.end = min(lo, ref.start), max(hi, ref.end)
    return rows, ordered, notes


# --------------------------------------------------------------------------- summary
def read_footer(fd: int, size: int):
    """(summary_start, summary_offset_start, summary_crc) or raise RecordError."""
    if size < 8 + 9 + FOOTER_LEN + 8:
        raise RecordError('file too short for a footer')
    tail = pread(fd, FOOTER_LEN + 8, size - FOOTER_LEN - 8)
    if tail[-8:] != MAGIC:
        raise RecordError('file does not end with the MCAP magic')
    op, ln = _HDR.unpack_from(tail, 0)
    if op != OP_FOOTER or ln != 20:
        raise RecordError('no footer record before the trailing magic')
    return struct.unpack_from('<QQI', tail, 9)


def read_summary(fd: int, size: int, cap: int | None = None) -> Summary | None:
    """The summary section, or None when the file has none; RecordError when damaged."""
    cap = memory_cap() if cap is None else cap
    s_start, so_start, s_crc = read_footer(fd, size)
    footer_at = size - FOOTER_LEN - 8
    if s_start == 0:
        return None
    if not 8 < s_start <= footer_at:
        raise RecordError(f'footer points the summary at byte {s_start} of {size}')
    if footer_at - s_start > cap:
        raise RecordError(f'summary of {_mb(footer_at - s_start)} is above the memory cap of {_mb(cap)}')
    buf = pread(fd, footer_at - s_start, s_start)
    crc_ok = True                       # no CRC stored (0) counts as ok: consistency checks remain
    if s_crc:
        c = zlib.crc32(buf)
        c = zlib.crc32(struct.pack('<BQQQ', OP_FOOTER, 20, s_start, so_start), c)
        crc_ok = c == s_crc
    schemas, channels, chunks = {}, {}, []
    mcount = counts = None
    start = end = 0
    off, n = 0, len(buf)
    while off < n:
        if off + 9 > n:
            raise RecordError(f'truncated summary record at byte {s_start + off}')
        op, ln = _HDR.unpack_from(buf, off)
        s, e = off + 9, off + 9 + ln
        if e > n:
            raise RecordError(f'summary record 0x{op:02x} at byte {s_start + off} runs past the footer')
        try:
            if op == OP_SCHEMA:
                sid, sc = parse_schema(buf, s, e)
                schemas[sid] = sc
            elif op == OP_CHANNEL:
                cid, ch = parse_channel(buf, s, e)
                channels[cid] = ch
            elif op == OP_CHUNK_INDEX:
                if ln < 32:
                    raise RecordError('chunk index record too short')
                cst, cen, coff, clen = struct.unpack_from('<QQQQ', buf, s)
                mio, o = _countmap(buf, s + 32, e)
                if o + 8 > e:
                    raise RecordError('chunk index record too short')
                (mil,) = _Q.unpack_from(buf, o)
                comp, o = _str(buf, o + 8, e)
                if o + 16 > e:
                    raise RecordError('chunk index record too short')
                csz, usz = struct.unpack_from('<QQ', buf, o)
                data_off = coff + 9 + 40 + len(comp.encode())
                chunks.append(ChunkRef(coff, clen, cst, cen, comp, usz, 0, data_off, csz, mil,
                                       tuple(sorted(mio.values()))))
                if len(chunks) > max_chunk_count(cap):
                    raise RecordError(f'the chunk index lists more than {max_chunk_count(cap)} chunks '
                                      '(above the memory cap)')
            elif op == OP_STATISTICS:
                if ln < 42:
                    raise RecordError('statistics record too short')
                (mcount,) = _Q.unpack_from(buf, s)
                start, end = struct.unpack_from('<QQ', buf, s + 26)
                counts, _ = _countmap(buf, s + 42, e)
        except (RecordError, struct.error, UnicodeDecodeError) as exc:
            if crc_ok and s_crc:
                raise RecordError(f'summary record 0x{op:02x} at byte {s_start + off}: {exc}') from None
            crc_ok = False                 # keep what parses; the caller knows it is unchecked
        off = e
    return Summary(schemas, channels, chunks, mcount, counts, start, end, crc_ok, s_start)


def check_chunk_refs(fd: int, size: int, chunks, limit: int):
    """Each chunk index entry against the chunk record it points to. Fills in the CRCs.
    Raises RecordError naming the first mismatch."""
    prev_end = 8
    for ref in sorted(chunks, key=lambda c: c.offset):
        if ref.offset < prev_end or ref.offset + ref.length > limit or ref.length < 9 + 40:
            raise RecordError(f'chunk index entry for byte {ref.offset} (length {ref.length}) '
                              'does not fit the data section')
        comp = ref.compression.encode()
        head = pread(fd, 9 + 32 + len(comp) + 8, ref.offset)
        if len(head) < 9 + 32 + len(comp) + 8:
            raise RecordError(f'chunk at byte {ref.offset} is cut short')
        op, ln = _HDR.unpack_from(head, 0)
        st, en, usz, crc, clen = _CHUNK_HEAD.unpack_from(head, 9)
        (rlen,) = _Q.unpack_from(head, 9 + 32 + len(comp))
        if (op != OP_CHUNK or ln != ref.length - 9 or (st, en, usz) != (ref.start, ref.end, ref.usize)
                or clen != len(comp) or head[41:41 + clen] != comp or rlen != ref.csize
                or ref.data_offset + rlen > ref.offset + ref.length):
            raise RecordError(f'the chunk index does not match the chunk record at byte {ref.offset}')
        ref.crc = crc
        prev_end = ref.offset + ref.length


def check_gaps(fd: int, chunks, limit: int):
    """Walk the records between the indexed chunks (and after the last one up to ``limit``,
    the summary). Raises RecordError when a message or chunk record lies outside the chunk
    index (the summary would hide it) or the records do not hold together."""
    pos = 8
    for ref in sorted(chunks, key=lambda c: c.offset) + [None]:
        stop = limit if ref is None else ref.offset
        while pos < stop:
            span = min(stop - pos, 1 << 16)
            b = pread(fd, span, pos)
            i = 0
            while i + 9 <= len(b) and pos + i < stop:
                op, ln = _HDR.unpack_from(b, i)
                if op == OP_MESSAGE:
                    raise RecordError(f'a message record at byte {pos + i} is outside the chunks the summary '
                                      'indexes')
                if op == OP_CHUNK:
                    raise RecordError(f'a chunk at byte {pos + i} is missing from the chunk index')
                i += 9 + ln
            if pos + i > stop or (i == 0 and pos < stop):
                raise RecordError(f'the records between byte {pos} and {stop} do not hold together')
            pos += i
        if ref is not None:
            pos = ref.offset + ref.length


# --------------------------------------------------------------------------- scanning
def _chunk_ref_at(b, i, pos, size, strict=True):
    """A ChunkRef if the bytes ``b[i:]`` (file offset ``pos``) hold a consistent chunk record
    header, else None. Needs 9 + 36 bytes plus the compression name and records length.
    ``strict`` (resynchronising on garbage): an uncompressed chunk's declared size must also
    equal its records length (at a record boundary the CRC decides)."""
    if len(b) - i < 9 + 32:
        return None
    op, ln = _HDR.unpack_from(b, i)
    if op != OP_CHUNK or ln < 40 or pos + 9 + ln > size:
        return None
    st, en, usz, crc, clen = _CHUNK_HEAD.unpack_from(b, i + 9)
    if clen > 4 or (strict and st > en) or len(b) - i < 41 + clen + 8:
        return None
    comp = bytes(b[i + 41:i + 41 + clen])
    if comp not in (b'', b'zstd', b'lz4'):
        return None
    (rlen,) = _Q.unpack_from(b, i + 41 + clen)
    if 40 + clen + rlen != ln:
        return None
    if strict and comp == b'' and rlen != usz:
        return None
    return ChunkRef(pos, 9 + ln, st, en, comp.decode(), usz, crc, pos + 9 + 40 + clen, rlen)


_RESYNC = re.compile(rb'[\x06\x0f]')


def resync_max() -> int:
    """Bytes of data one resynchronisation scans before giving up (``ADMT_BAG_RESYNC_MAX_MB``,
    default 256); holes of a sparse file are skipped without reading them."""
    try:
        mb = float(os.environ.get('ADMT_BAG_RESYNC_MAX_MB', str(RESYNC_MAX >> 20)))
    except ValueError:
        mb = RESYNC_MAX >> 20
    return int(max(mb, 1.0) * (1 << 20)) if mb == mb else RESYNC_MAX


def _resync(fd: int, pos: int, size: int, window: int = 1 << 20):
    """(offset, why): the next offset >= pos holding a consistent chunk record or a DataEnd
    record, or (size, reason) when none was found within ``resync_max()`` bytes of data."""
    budget = resync_max()
    while pos < size:
        try:
            data = os.lseek(fd, pos, os.SEEK_DATA)      # skip the holes of a sparse file
        except OSError as exc:
            if exc.errno == errno.ENXIO:                # only a hole from here to the end
                break
            data = pos                                  # no SEEK_DATA here: read it all
        if data >= size:
            break
        pos = max(pos, data)
        b = pread(fd, min(window + 64, size - pos), pos)
        for m in _RESYNC.finditer(b, 0, min(window, len(b))):
            i = m.start()
            if b[i] == OP_CHUNK:
                if _chunk_ref_at(b, i, pos + i, size) is not None:
                    return pos + i, None
            elif b[i:i + 9] == b'\x0f\x04\x00\x00\x00\x00\x00\x00\x00' and pos + i + 13 <= size:
                return pos + i, None
        pos += window
        budget -= window
        if budget <= 0 and pos < size:
            return size, (f'gave up looking for the next chunk after {_mb(resync_max())} of data at byte {pos} '
                          '(ADMT_BAG_RESYNC_MAX_MB raises it)')
    return size, None


def _check_record(fd, pos, op, ln, size, cap):
    """Validate a non-chunk record of the data section by its inner lengths; returns the
    body for schema/channel/message records (read), None for records skipped unread.
    Raises RecordError when the record does not hold together."""
    if op in (OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_HEADER, OP_METADATA):
        if ln > cap:
            raise RecordError(f'record of {_mb(ln)} above the memory cap')
        body = pread(fd, ln, pos + 9)
        if op == OP_SCHEMA:
            parse_schema(body, 0, ln)
        elif op == OP_CHANNEL:
            parse_channel(body, 0, ln)
        elif op == OP_MESSAGE:
            if ln < 22:
                raise RecordError('message record too short')
        elif op == OP_HEADER:
            _, o = _str(body, 0, ln)
            _str(body, o, ln)
        elif op == OP_METADATA:
            _, o = _str(body, 0, ln)
            _strmap(body, o, ln)
        return body
    if op == OP_MESSAGE_INDEX:
        head = pread(fd, 6, pos + 9)
        if len(head) < 6:
            raise RecordError('message index record too short')
        (alen,) = _I.unpack_from(head, 2)
        if 6 + alen != ln or alen % 16:
            raise RecordError(f'message index record of {ln} bytes holds {alen} bytes of entries')
        return None
    if op == OP_ATTACHMENT:
        if ln < 8 + 8 + 4 + 4 + 8 + 4:
            raise RecordError('attachment record too short')
        head = pread(fd, min(ln, 4096), pos + 9)
        _, o = _str(head, 16, len(head))
        _, o = _str(head, o, len(head))
        (dlen,) = _Q.unpack_from(head, o)
        if o + 8 + dlen + 4 != ln:
            raise RecordError('attachment record lengths do not add up')
        return None
    if op >= 0x80 or op in (OP_CHUNK_INDEX, OP_ATTACHMENT_INDEX, OP_STATISTICS,
                            OP_METADATA_INDEX, OP_SUMMARY_OFFSET):
        return None                       # extension / summary-type record: length trusted
    raise RecordError(f'unexpected record opcode 0x{op:02x} in the data section')


def open_regular(path) -> int:
    """A read-only descriptor of a regular file (symlinks to one followed). A FIFO, device,
    socket or directory raises OSError without blocking (O_NONBLOCK: a FIFO's open would
    wait for a writer); a symlink loop raises OSError (ELOOP)."""
    import stat
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            kind = ('a directory' if stat.S_ISDIR(st.st_mode) else 'a FIFO' if stat.S_ISFIFO(st.st_mode)
                    else 'a socket' if stat.S_ISSOCK(st.st_mode) else 'a device')
            raise OSError(21, f'{kind}, not a regular file')
        os.set_blocking(fd, True)
    except BaseException:
        os.close(fd)
        raise
    return fd


def scan_file(path, fallback: Summary | None = None, cap: int | None = None,
              want_pub: bool = True) -> FileIndex:
    """Record-by-record scan of one MCAP file (see the module doc). Never raises for a
    damaged file: everything readable is in the returned FileIndex, problems in
    ``.problems`` (file and byte offset each)."""
    cap = memory_cap() if cap is None else cap
    idx = FileIndex(str(path), verified=True)
    try:
        fd = open_regular(path)
    except OSError as exc:
        idx.problems.append(f'{path}: cannot open ({exc.strerror or exc})')
        idx.verified = False
        return idx
    try:
        size = idx.size = os.fstat(fd).st_size
        _scan(fd, size, idx, fallback, cap, want_pub)
    finally:
        os.close(fd)
    return idx


def _note_rows(idx, rows, want_pub):
    counts = idx.counts
    for cid, _, lt, pt, _ in rows:
        counts[cid] = counts.get(cid, 0) + 1
    if rows:
        lts = [r[2] for r in rows]
        lo, hi = min(lts), max(lts)
        idx.log_start = lo if idx.log_start is None else min(idx.log_start, lo)
        idx.log_end = hi if idx.log_end is None else max(idx.log_end, hi)
        if want_pub:
            pts = [r[3] for r in rows]
            lo, hi = min(pts), max(pts)
            idx.pub_start = lo if idx.pub_start is None else min(idx.pub_start, lo)
            idx.pub_end = hi if idx.pub_end is None else max(idx.pub_end, hi)


def _scan(fd, size, idx: FileIndex, fallback, cap, want_pub):
    path = idx.path
    if pread(fd, 8, 0) != MAGIC:
        idx.problems.append(f'{path}: not an MCAP file (bad magic at byte 0)')
        return
    summary_why = None
    if fallback is None:
        try:
            fallback = read_summary(fd, size, cap)
        except RecordError as exc:
            fallback, summary_why = None, str(exc)
    if fallback is not None:
        idx.summary = fallback
        idx.summary_message_count = fallback.message_count
    pos = 8
    loose = []                          # [start, end, rows] of a run of records outside chunks
    ended = cut = False
    mi_at = set()                       # offsets of the message index records met
    claimed = {}                        # chunk offset -> (start, end) its header claims

    def close_loose():
        if loose:
            a, e, rows = loose
            lts = [r[2] for r in rows]
            idx.chunks.append(ChunkRef(a, e - a, min(lts), max(lts), None, e - a, 0, a, e - a))
            _note_rows(idx, rows, want_pub)
            loose.clear()

    max_chunks = max_chunk_count(cap)
    while pos < size:
        if pos + 9 > size:
            idx.problems.append(f'{path}: truncated record header at byte {pos} of {size}')
            cut = True
            break
        if len(idx.chunks) >= max_chunks:
            idx.problems.append(f'{path}: more than {max_chunks} chunks (the index would pass the memory '
                                f'cap; ADMT_BAG_MEMORY_CAP_MB raises it): not read after byte {pos} of {size}')
            cut = True
            break
        b = pread(fd, 9 + 32 + 4 + 8, pos)
        op, ln = _HDR.unpack_from(b, 0)
        if (op == OP_DATA_END and ln == 4) or (op == OP_FOOTER and ln == 20):
            ended = True
            break
        why = None
        if pos + 9 + ln > size:
            why = f'record (opcode 0x{op:02x}) declares {ln} bytes, {size - pos - 9} remain'
        elif op == OP_CHUNK:
            ref = _chunk_ref_at(b, 0, pos, size, strict=False)
            if ref is None:
                why = 'chunk record header does not hold together'
            else:
                close_loose()
                claimed[pos] = (ref.start, ref.end)
                try:
                    rows, _, notes = read_chunk(fd, ref, idx.schemas, idx.channels, cap)
                except RecordError as exc:
                    idx.problems.append(f'{path}: chunk at byte {pos}: {exc}; chunk skipped')
                else:
                    if notes:
                        idx.problems.append(f'{path}: chunk at byte {pos}: {"; ".join(notes)}')
                    if rows:
                        idx.chunks.append(ref)
                        _note_rows(idx, rows, want_pub)
                pos += ref.length
                continue
        else:
            try:
                body = _check_record(fd, pos, op, ln, size, cap)
                if op == OP_SCHEMA:
                    sid, sc = parse_schema(body, 0, ln)
                    if sid:
                        idx.schemas.setdefault(sid, sc)
                elif op == OP_CHANNEL:
                    cid, ch = parse_channel(body, 0, ln)
                    idx.channels.setdefault(cid, ch)
            except (RecordError, struct.error, UnicodeDecodeError) as exc:
                if op in (OP_SCHEMA, OP_CHANNEL) and pos + 9 + ln <= size:
                    # a sound frame around a record that does not parse: skip just it
                    what = 'schema' if op == OP_SCHEMA else 'channel'
                    idx.problems.append(f'{path}: {what} record at byte {pos} does not parse '
                                        f'({_one_line(exc)}); skipped')
                    close_loose()
                    pos += 9 + ln
                    continue
                why = str(exc) if 'opcode' in str(exc) else f'{_one_line(exc)} (opcode 0x{op:02x})'
            else:
                end = pos + 9 + ln
                if op == OP_MESSAGE:
                    row = struct.unpack_from('<HIQQ', body, 0) + (b'',)
                    if loose and loose[1] == pos and end - loose[0] <= LOOSE_RUN_MAX:
                        loose[1] = end
                        loose[2].append(row)
                    else:
                        close_loose()
                        loose.extend([pos, end, [row]])
                else:
                    if op == OP_MESSAGE_INDEX:
                        mi_at.add(pos)
                    close_loose()
                pos = end
                continue
        # damage: resynchronise on the next consistent chunk record (or the DataEnd)
        close_loose()
        nxt, gave_up = _resync(fd, pos + 1, size)
        if nxt < size:
            idx.problems.append(f'{path}: {why} at byte {pos} of {size}; skipped {nxt - pos} bytes '
                                f'to the next chunk at byte {nxt}')
        else:
            idx.problems.append(f'{path}: {why} at byte {pos} of {size}; '
                                + (gave_up if gave_up else 'nothing readable after it'))
            cut = True
        pos = nxt
    close_loose()
    if not ended and not cut:
        idx.problems.append(f'{path}: file ends at byte {size} without a DataEnd or footer record')
    elif ended and summary_why is not None:
        idx.problems.append(f'{path}: after the data section (byte {pos}): {summary_why}')
    # schema / channel records lost with a damaged chunk: the summary's intact copies (only
    # from a summary that passes its CRC: a damaged copy would decode messages wrongly)
    if fallback is not None and fallback.crc_ok:
        used = []
        for cid, ch in fallback.channels.items():
            if cid not in idx.channels and cid in idx.counts:
                idx.channels[cid] = ch
                used.append(ch[0])
        for sid, sc in fallback.schemas.items():
            if sid and sid not in idx.schemas and any(c[2] == sid for c in idx.channels.values()):
                idx.schemas[sid] = sc
        if used:
            idx.problems.append(f'{path}: channel records of {", ".join(sorted(used))} taken from the '
                                'summary (the data section lost them)')
    orphans = {cid: n for cid, n in idx.counts.items() if cid not in idx.channels}
    if orphans:
        idx.problems.append(f'{path}: {sum(orphans.values())} messages on channels without a channel '
                            f'record ({", ".join(map(str, sorted(orphans)))}): not readable'
                            + (' (the summary has copies but fails its CRC)'
                               if fallback is not None and not fallback.crc_ok else ''))
        for cid in orphans:
            del idx.counts[cid]
    if fallback is not None:
        _cross_check(idx, fallback, claimed, mi_at, size)
    if idx.summary_message_count is not None and idx.summary_message_count != idx.message_count:
        idx.problems.append(f'{path}: the summary claims {idx.summary_message_count} messages; '
                            f'{idx.message_count} verified')
    if idx.problems:
        idx.problems[-1] += f' ({idx.message_count} messages recovered)'


def _cross_check(idx: FileIndex, s: Summary, claimed: dict, mi_at: set, size: int):
    """What the summary states against what the scan read (``bag info`` checks every
    structure it reports on): chunk index entries against the chunk records, their message
    index offsets, the per-channel statistics and time range, the summary's channels."""
    path, probs = idx.path, idx.problems
    if not s.crc_ok:
        probs.append(f'{path}: the summary section (byte {s.offset}) fails its CRC; not used')
        return
    offs = [c.offset for c in s.chunks]
    if offs != sorted(offs):
        probs.append(f'{path}: the chunk index entries are not in file order')
    bad = []
    read = {c.offset: c for c in idx.chunks if c.compression is not None}
    for c in s.chunks:
        got = claimed.get(c.offset)
        r = read.get(c.offset)
        if got is None or (r is not None and (c.length, c.usize, c.csize, c.compression)
                           != (r.length, r.usize, r.csize, r.compression)) or (c.start, c.end) != got:
            bad.append(c.offset)
        elif c.mi_offsets and any(o not in mi_at for o in c.mi_offsets):
            probs.append(f'{path}: the chunk index entry of the chunk at byte {c.offset} points at message '
                         f'index records that are not there ({[o for o in c.mi_offsets if o not in mi_at][:3]}, '
                         f'file of {size} bytes)')
    if bad:
        probs.append(f'{path}: the chunk index does not match the chunk records at bytes {bad[:5]}')
    missing = sorted(set(claimed) - set(offs))
    if s.chunks and missing:
        probs.append(f'{path}: {len(missing)} chunks are not in the chunk index (bytes {missing[:5]})')
    if s.counts is not None:
        have = {c: n for c, n in idx.counts.items() if n}
        said = {c: n for c, n in s.counts.items() if n}
        if have != said and sum(have.values()) == sum(said.values()):
            probs.append(f'{path}: the summary statistics count {said} messages per channel; the data holds '
                         f'{have}')
        if idx.message_count and s.message_count and (s.start, s.end) != (idx.log_start, idx.log_end):
            probs.append(f'{path}: the summary statistics give log times [{s.start}, {s.end}] ns; the '
                         f'messages span [{idx.log_start}, {idx.log_end}]')
    for cid, ch in s.channels.items():
        if cid in idx.channels and idx.channels[cid] != ch:
            probs.append(f'{path}: the summary\'s channel record {cid} differs from the data\'s')
            break


def open_summary(path, cap: int | None = None):
    """(size, Summary or None, why): ``why`` None when the summary can be trusted for
    reading (CRC, statistics and chunk index consistent with the chunk records, no message
    or chunk outside the chunk index), else one phrase saying what is wrong. Raises OSError
    when the file cannot be opened (or is not a regular file)."""
    fd = open_regular(path)
    summary = None
    try:
        size = os.fstat(fd).st_size
        if pread(fd, 8, 0) != MAGIC:
            return size, None, 'not an MCAP file (bad magic at byte 0)'
        summary = read_summary(fd, size, cap)
        if summary is None:
            return size, None, 'the file has no summary section'
        if not summary.crc_ok:
            return size, summary, f'the summary section (byte {summary.offset}) fails its CRC'
        if summary.counts is None:
            return size, summary, 'the summary has no statistics'
        if summary.message_count and not summary.chunks:
            return size, summary, UNCHUNKED
        if summary.message_count != sum(summary.counts.values()):
            return size, summary, (f'the summary statistics disagree ({summary.message_count} messages, '
                                   f'{sum(summary.counts.values())} per channel)')
        lacking = sorted(c for c, n in summary.counts.items() if n and c not in summary.channels)
        if lacking:
            return size, summary, f'the summary counts messages on channels it does not define ({lacking[:5]})'
        check_chunk_refs(fd, size, summary.chunks, summary.offset)
        summary.chunks.sort(key=lambda c: c.offset)
        try:
            check_gaps(fd, summary.chunks, summary.offset)
        except RecordError as exc:
            if 'message record' in str(exc):
                return size, summary, UNCHUNKED
            raise
        return size, summary, None
    except RecordError as exc:
        return size, summary, str(exc)
    finally:
        os.close(fd)
