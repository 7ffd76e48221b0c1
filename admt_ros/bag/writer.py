"""rosbag2-compatible MCAP bag writer (pure Python, no rclpy).

Layout (what rosbag2 Jazzy writes with its MCAP storage plugin)::

    DIR/metadata.yaml          rosbag2_bagfile_information, version 9
    DIR/<name>_0.mcap          profile 'ros2'; schemas 'ros2msg' (full concatenated text);
    DIR/<name>_1.mcap ...      channels 'cdr' with metadata offered_qos_profiles (YAML) and
                               topic_type_hash; log_time = receive time, publish_time =
                               the message's own (sim) time; chunked, message-indexed,
                               chunk compression none | zstd | lz4; a 'rosbag2' metadata
                               record with the serialized metadata at the end of each file

Crash safety: the open chunk is written and the file flushed whenever it reaches
``chunk_size`` bytes or ``flush_period`` seconds of wall time, so after a SIGKILL everything
up to the last completed chunk is on disk; ``reindex()`` (bag/reindex.py) rebuilds the
summary and metadata.yaml.

Disk full (or any write error): the first failing write raises ``BagWriteError`` (one line:
file, byte, reason) and the writer stops writing. The file is cut back to the end of the
last chunk that was written whole, sealed in place (DataEnd, summary, footer: a complete
MCAP file) and metadata.yaml lists exactly what is on disk (``durable_count``). Room for
that is kept by a reserve file (``.admt_reserve``, 256 KiB) created at the start and deleted
before the summary and metadata.yaml are written.
"""
from __future__ import annotations

import errno
import os
import struct
import sys
import time
import zlib
from array import array
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from mcap._chunk_builder import ChunkBuilder
from mcap.opcode import Opcode
from mcap.records import MessageIndex
from mcap.writer import CompressionType, Writer

from . import msgdefs

COMPRESSION = {'none': CompressionType.NONE, 'zstd': CompressionType.ZSTD,
               'lz4': CompressionType.LZ4}
INFINITE = {'sec': 9223372036, 'nsec': 854775807}
ROS_DISTRO = 'jazzy'


RESERVE_NAME = '.admt_reserve'
RESERVE_BYTES = 256 << 10


_MESSAGE_HEAD = struct.Struct('<BQHIQQ')     # opcode, record length, channel, sequence, log, publish time


class _FlatIndex(MessageIndex):
    """A chunk's message index for one channel, its (log time, offset) pairs kept flat in an
    ``array('Q')``: written in one call instead of two ``struct.pack`` per message."""

    def write(self, stream):
        stream.start_record(Opcode.MESSAGE_INDEX)
        stream.write2(self.channel_id)
        stream.write4(len(self.records) * 8)
        stream.write(self.records.tobytes())
        stream.finish_record()


class _ChunkBuilder(ChunkBuilder):
    """mcap's chunk builder with each message record packed in one call and the message index
    kept flat. The same bytes (test_bag_core checks them against mcap's own builder); what it
    changes is how long the writer holds the GIL: a node that records its own topics writes
    from a thread beside its step loop, and mcap's builder spent 2.9-4.7 ms of Python on
    ending a chunk of 3000 messages (1.2-1.9 ms now) and 4.5-5.7 µs per message (2.8-3.3 µs).
    docs/graph.md, "Realtime: why the late ticks were late"."""

    def add_message(self, message):
        t = message.log_time
        if self.num_messages == 0 or t < self.message_start_time:
            self.message_start_time = t
        if t > self.message_end_time:
            self.message_end_time = t
        rw = self.record_writer
        idx = self.message_indices.get(message.channel_id)
        if idx is None:
            idx = self.message_indices[message.channel_id] = _FlatIndex(channel_id=message.channel_id,
                                                                        records=array('Q'))
        idx.records.append(t)
        idx.records.append(rw.count)
        self.num_messages += 1
        data = message.data
        rw.write(_MESSAGE_HEAD.pack(Opcode.MESSAGE, 22 + len(data), message.channel_id, message.sequence, t,
                                    message.publish_time))
        rw.write(data)


def _fast_chunks(w: Writer) -> Writer:
    """Give a new mcap Writer our chunk builder (mcap 1.6's private attribute; left alone where
    it is not there, or on a big-endian machine, where ``array('Q')`` would not be little endian)."""
    if sys.byteorder == 'little' and type(getattr(w, '_Writer__chunk_builder', None)) is ChunkBuilder:
        w._Writer__chunk_builder = _ChunkBuilder()
    return w


class BagError(RuntimeError):
    """Bag problem; ``str()`` is one line naming the file."""


class BagWriteError(BagError):
    """A write to the bag failed (disk full, I/O error); the writer has stopped writing."""


class _File:
    """Unbuffered output file with an exact position: every ``write`` reaches the OS or
    raises OSError, so the bytes on disk are always known (``pos``)."""

    def __init__(self, path):
        self.path = path
        self.fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self.pos = 0

    def write(self, data):
        mv = memoryview(data)
        while mv:
            n = os.write(self.fd, mv)
            if n <= 0:
                raise OSError(errno.EIO, 'write returned 0')
            self.pos += n
            mv = mv[n:]
        return len(data)

    def tell(self):
        return self.pos

    def flush(self):
        pass

    def fileno(self):
        return self.fd

    def truncate(self, size):
        os.ftruncate(self.fd, size)
        os.lseek(self.fd, size, os.SEEK_SET)
        self.pos = size

    def close(self):
        if self.fd >= 0:
            fd, self.fd = self.fd, -1
            os.close(fd)


def _reserve(directory: Path):
    """Set aside RESERVE_BYTES in the bag directory (freed when the bag is finished)."""
    p = directory / RESERVE_NAME
    try:
        fd = os.open(p, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    except OSError:
        return
    try:
        try:
            os.posix_fallocate(fd, 0, RESERVE_BYTES)
        except (OSError, AttributeError):
            os.write(fd, b'\0' * RESERVE_BYTES)
    except OSError:
        pass                                   # no room even for the reserve: best effort
    finally:
        os.close(fd)


def seal_in_place(path, size: int | None = None) -> int:
    """Make the MCAP file at ``path`` complete in place: cut it at ``size`` (the end of
    its last whole chunk) and append DataEnd, a summary (schemas, channels, statistics,
    chunk index built from a scan) and the footer. Returns the messages it holds."""
    from mcap.data_stream import RecordBuilder
    from mcap.records import Channel, ChunkIndex, DataEnd, Footer, Schema, Statistics

    from . import mcapio
    if size is not None:
        os.truncate(path, size)
    else:
        size = os.path.getsize(path)
    idx = mcapio.scan_file(path)
    b = RecordBuilder()
    DataEnd(0).write(b)
    data_end = b.end()
    s = RecordBuilder()
    for sid, (name, enc, data) in sorted(idx.schemas.items()):
        Schema(id=sid, name=name, encoding=enc, data=data).write(s)
    for cid, (topic, enc, sid, meta) in sorted(idx.channels.items()):
        Channel(id=cid, topic=topic, message_encoding=enc, metadata=meta, schema_id=sid).write(s)
    chunks = [c for c in idx.chunks if c.compression is not None]
    Statistics(attachment_count=0, channel_count=len(idx.channels),
               channel_message_counts=dict(idx.counts), chunk_count=len(chunks),
               message_count=idx.message_count, message_end_time=idx.log_end or 0,
               message_start_time=idx.log_start or 0, metadata_count=0,
               schema_count=len(idx.schemas)).write(s)
    for c in chunks:
        ChunkIndex(chunk_length=c.length, chunk_start_offset=c.offset, compression=c.compression,
                   compressed_size=c.csize, message_end_time=c.end, message_index_length=0,
                   message_index_offsets={}, message_start_time=c.start,
                   uncompressed_size=c.usize).write(s)
    summary = s.end()
    summary_start = size + len(data_end)
    crc = zlib.crc32(summary)
    crc = zlib.crc32(struct.pack('<BQQQ', 0x02, 20, summary_start, 0), crc)
    f = RecordBuilder()
    Footer(summary_start=summary_start, summary_offset_start=0, summary_crc=crc).write(f)
    try:
        with open(path, 'ab') as fh:
            fh.write(data_end + summary + f.end() + MAGIC_BYTES)
            fh.flush()
            os.fsync(fh.fileno())
    except OSError:
        os.truncate(path, size)             # no half summary: a clean prefix, readable by a scan
        raise
    return idx.message_count


MAGIC_BYTES = b'\x89MCAP0\r\n'


def default_qos(depth: int = 1000, reliability: str = 'reliable', durability: str = 'volatile'):
    """One offered QoS profile in the rosbag2 v9 layout (conventions.md: reliable, keep-last 1000)."""
    return {'history': 'keep_last', 'depth': int(depth), 'reliability': reliability,
            'durability': durability, 'deadline': dict(INFINITE), 'lifespan': dict(INFINITE),
            'liveliness': 'automatic', 'liveliness_lease_duration': dict(INFINITE),
            'avoid_ros_namespace_conventions': False}


def qos_profiles(infos, depth: int = 1000) -> list:
    """The offered QoS of a topic's publishers (rclpy TopicEndpointInfo, read by attribute: no
    rclpy import here) in the rosbag2 v9 layout; the default profile when there are none. What
    the recorder stores and what a node writing its own topics (record.dir) stores."""
    out = []
    for i in infos:
        q = i.qos_profile
        d = default_qos(q.depth or depth,
                        'reliable' if int(q.reliability) == 1 else 'best_effort' if int(q.reliability) == 2 else 'system_default',
                        'transient_local' if int(q.durability) == 1 else 'volatile' if int(q.durability) == 2 else 'system_default')
        d['history'] = 'keep_last' if int(q.history) == 1 else 'keep_all' if int(q.history) == 2 else 'system_default'
        out.append(d)
    return out or [default_qos(depth)]


def qos_yaml(profiles) -> str:
    """Channel-metadata form (a YAML string), as rosbag2 stores it in the MCAP channel."""
    if not profiles:
        return ''
    return yaml.safe_dump(list(profiles), default_flow_style=False, sort_keys=False).strip()


@dataclass
class TopicInfo:
    name: str
    type: str
    serialization_format: str = 'cdr'
    offered_qos_profiles: list = field(default_factory=list)
    type_description_hash: str = ''
    message_count: int = 0

    def metadata(self):
        return {'topic_metadata': {
            'name': self.name, 'type': self.type,
            'serialization_format': self.serialization_format,
            'offered_qos_profiles': list(self.offered_qos_profiles),
            'type_description_hash': self.type_description_hash},
            'message_count': self.message_count}


@dataclass
class FileInfo:
    path: str
    start: int | None = None
    end: int | None = None
    message_count: int = 0

    def metadata(self):
        return {'path': self.path,
                'starting_time': {'nanoseconds_since_epoch': int(self.start or 0)},
                'duration': {'nanoseconds': int((self.end or 0) - (self.start or 0))},
                'message_count': self.message_count}


def bag_metadata(topics, files, compression='none', custom_data=None) -> dict:
    starts = [f.start for f in files if f.start is not None]
    ends = [f.end for f in files if f.end is not None]
    start = min(starts) if starts else 0
    end = max(ends) if ends else start
    return {'rosbag2_bagfile_information': {
        'version': 9,
        'storage_identifier': 'mcap',
        'duration': {'nanoseconds': int(end - start)},
        'starting_time': {'nanoseconds_since_epoch': int(start)},
        'message_count': int(sum(f.message_count for f in files)),
        'topics_with_message_count': [t.metadata() for t in topics],
        # MCAP compresses chunks inside the file; rosbag2's file/message compression is
        # not used, so both fields stay empty exactly as rosbag2 writes them for mcap.
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [f.path for f in files],
        'files': [f.metadata() for f in files],
        'custom_data': dict(custom_data) if custom_data else None,
        'ros_distro': ROS_DISTRO,
    }}


def write_metadata(directory, meta: dict):
    d = Path(directory)
    tmp = d / '.metadata.yaml.tmp'
    with open(tmp, 'w') as fh:
        yaml.safe_dump(meta, fh, default_flow_style=False, sort_keys=False)
    os.replace(tmp, d / 'metadata.yaml')


class BagWriter:
    """Write a rosbag2-style MCAP bag directory.

    ``add_topic(name, type, qos=None)``, then ``write(topic, data, log_time_ns,
    publish_time_ns=None)`` with the exact CDR bytes, finally ``close()``.
    ``split_size`` (bytes) / ``split_duration`` (s of log time): start ``<name>_<i+1>.mcap``.
    """

    def __init__(self, directory, *, compression: str = 'none', chunk_size: int = 256 * 1024,
                 flush_period: float = 0.5, split_size: int = 0, split_duration: float = 0.0,
                 name: str | None = None, overwrite: bool = False, custom_data=None):
        if compression not in COMPRESSION:
            from ..core.params import ParameterError
            raise ParameterError('compression', f'must be one of none, zstd, lz4 (got {compression!r})')
        self.dir = Path(directory)
        if self.dir.exists() and any(self.dir.iterdir()):
            if not overwrite:
                raise BagError(f'bag directory {self.dir} exists and is not empty '
                               '(choose a new output directory)')
            for p in self.dir.iterdir():
                if p.suffix == '.mcap' or p.name == 'metadata.yaml':
                    p.unlink()
        self.dir.mkdir(parents=True, exist_ok=True)
        self.name = name or self.dir.name
        self.compression = compression
        self.chunk_size = int(chunk_size)
        self.flush_period = float(flush_period)
        self.split_size = int(split_size)
        self.split_duration_ns = int(split_duration * 1e9)
        self.custom_data = custom_data
        self.topics: dict[str, TopicInfo] = {}
        self.files: list[FileInfo] = []
        self._schemas: dict[str, bytes] = {}
        self._w = None
        self._fh = None
        self._schema_ids: dict = {}
        self._channel_ids: dict = {}
        self._pending = 0
        self._last_flush = time.monotonic()
        self._seq: dict[str, int] = {}
        self.closed = False
        self.failed: str | None = None          # one line once a write has failed
        self._durable = None                    # (offset, [FileInfo], {topic: n}) last whole chunk
        _reserve(self.dir)
        try:
            self._open_file()
        except OSError as exc:
            self._remove_reserve()
            raise BagError(f'cannot create {self.dir / self.files[-1].path if self.files else self.dir}: '
                           f'{exc.strerror or exc}') from None

    # -------------------------------------------------------------- files
    def _open_file(self):
        idx = len(self.files)
        rel = f'{self.name}_{idx}.mcap'
        self.files.append(FileInfo(rel))
        self._fh = _File(self.dir / rel)
        # chunk_size of the mcap Writer is set huge: this class decides when chunks end.
        self._w = _fast_chunks(Writer(self._fh, chunk_size=1 << 62, compression=COMPRESSION[self.compression]))
        self._w.start(profile='ros2', library='admt_ros')
        self._schema_ids = {}
        self._channel_ids = {}
        for t in self.topics.values():
            self._register(t)
        self._w.flush()
        self._mark_durable()

    def _finish_file(self):
        f = self.files[-1]
        meta = bag_metadata(self.topics.values(), [f], self.compression)
        self._w.add_metadata('rosbag2', {'serialized_metadata': yaml.safe_dump(meta, sort_keys=False)})
        self._w.finish()
        os.fsync(self._fh.fileno())
        self._fh.close()

    def _mark_durable(self):
        self._durable = (self._fh.pos, [FileInfo(x.path, x.start, x.end, x.message_count) for x in self.files],
                         {n: t.message_count for n, t in self.topics.items()})

    def _remove_reserve(self):
        try:
            (self.dir / RESERVE_NAME).unlink()
        except OSError:
            pass

    def _fail(self, exc: OSError, doing: str):
        """First failed write: stop, cut the file back to its last whole chunk, seal it."""
        off, files, _ = self._durable
        path = self.dir / self.files[-1].path
        reason = exc.strerror or str(exc)
        self.failed = (f'{path}: {doing} failed at byte {self._fh.pos} ({reason}); '
                       f'stopped writing, the file keeps the {files[-1].message_count} messages '
                       f'written before byte {off}')
        self._remove_reserve()
        try:
            self._fh.truncate(off)
        except OSError:
            pass
        self._fh.close()
        try:
            seal_in_place(path, off)
        except Exception as exc:                # noqa: BLE001 - the prefix stays readable by a scan
            self.failed += (f'; no room to seal it ({getattr(exc, "strerror", None) or exc}): '
                            f'admt-ros bag reindex {self.dir} once there is')
        raise BagWriteError(self.failed)

    def _register(self, t: TopicInfo):
        if t.type not in self._schema_ids:
            self._schema_ids[t.type] = self._w.register_schema(
                name=t.type, encoding='ros2msg', data=self._schemas[t.type])
        self._channel_ids[t.name] = self._w.register_channel(
            topic=t.name, message_encoding=t.serialization_format,
            schema_id=self._schema_ids[t.type],
            metadata={'offered_qos_profiles': qos_yaml(t.offered_qos_profiles),
                      'topic_type_hash': t.type_description_hash})

    # -------------------------------------------------------------- API
    def add_topic(self, name: str, type_name: str, qos=None, definition: str | None = None,
                  type_hash: str | None = None):
        """Declare a topic; ``definition`` defaults to the installed .msg text."""
        if name in self.topics:
            return self.topics[name]
        type_name = msgdefs.normalize(type_name)
        if type_name not in self._schemas:
            if definition is None:
                try:
                    definition = msgdefs.full_text(type_name)
                except msgdefs.DefinitionNotFound:
                    definition = ''
            self._schemas[type_name] = definition.encode()
        t = TopicInfo(name, type_name,
                      offered_qos_profiles=list(qos) if qos is not None else [default_qos()],
                      type_description_hash=(type_hash if type_hash is not None
                                             else msgdefs.type_hash(type_name)))
        self.topics[name] = t
        self._seq[name] = 0
        self._register(t)
        return t

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None):
        if self.failed:
            raise BagWriteError(self.failed)
        if self.closed:
            raise BagError(f'bag {self.dir} is closed')
        t = self.topics.get(topic)
        if t is None:
            raise BagError(f'topic {topic!r} was not added to bag {self.dir}')
        log_time_ns = int(log_time_ns)
        f = self.files[-1]
        if f.message_count and (
                (self.split_size and self._fh.tell() + self._pending >= self.split_size) or
                (self.split_duration_ns and log_time_ns - f.start >= self.split_duration_ns)):
            try:
                self._finish_file()
            except OSError as exc:
                self._fail(exc, 'finishing the file')
            try:
                self._open_file()
            except OSError as exc:
                self.files.pop()
                self.failed = (f'{self.dir}: starting {self.name}_{len(self.files)}.mcap failed '
                               f'({exc.strerror or exc}); stopped writing')
                self._fh.close()
                (self.dir / f'{self.name}_{len(self.files)}.mcap').unlink(missing_ok=True)
                raise BagWriteError(self.failed) from None
            f = self.files[-1]
        self._seq[topic] += 1
        self._w.add_message(channel_id=self._channel_ids[topic], log_time=log_time_ns,
                            publish_time=int(log_time_ns if publish_time_ns is None else publish_time_ns),
                            data=bytes(data), sequence=self._seq[topic])
        t.message_count += 1
        f.message_count += 1
        f.start = log_time_ns if f.start is None else min(f.start, log_time_ns)
        f.end = log_time_ns if f.end is None else max(f.end, log_time_ns)
        self._pending += len(data) + 31 + len(topic) // 8
        if self._pending >= self.chunk_size or \
                time.monotonic() - self._last_flush >= self.flush_period:
            self.flush()

    def flush_if_due(self):
        """End the open chunk if it is older than ``flush_period`` (an idle writer's crash safety)."""
        if self._pending and time.monotonic() - self._last_flush >= self.flush_period:
            self.flush()

    def flush(self):
        """End the open chunk and push it to the OS (readable after a crash)."""
        if self._w is not None and not self.closed and not self.failed:
            try:
                self._w.flush()
            except OSError as exc:
                self._fail(exc, 'writing a chunk')
            self._mark_durable()
            self._pending = 0
            self._last_flush = time.monotonic()

    @property
    def durable_count(self) -> int:
        """Messages in whole chunks on disk (all of them once the bag is closed)."""
        if self._durable is None:
            return 0
        return sum(f.message_count for f in self._durable[1])

    @property
    def message_count(self):
        return sum(f.message_count for f in self.files)

    def metadata(self) -> dict:
        """metadata.yaml content: what is on disk once a write has failed."""
        if self.failed and self._durable is not None:
            _, files, counts = self._durable
            topics = [TopicInfo(t.name, t.type, t.serialization_format, t.offered_qos_profiles,
                                t.type_description_hash, counts.get(n, 0)) for n, t in self.topics.items()]
            return bag_metadata(topics, files, self.compression, self.custom_data)
        return bag_metadata(self.topics.values(), self.files, self.compression, self.custom_data)

    def close(self):
        """Finish the file and write metadata.yaml. After a failed write the file is
        already sealed; metadata.yaml then lists what is on disk. Raises BagError (one
        line) only when metadata.yaml itself cannot be written."""
        if self.closed:
            return
        if not self.failed:
            try:
                self.flush()                    # the last chunk, durable before the summary
            except BagWriteError:
                pass
        self.closed = True
        self._remove_reserve()
        if not self.failed:
            try:
                self._finish_file()
                self._mark_durable()
            except OSError as exc:
                try:
                    self._fail(exc, 'writing the summary')
                except BagWriteError:
                    pass
        try:
            write_metadata(self.dir, self.metadata())
        except OSError as exc:
            (self.dir / '.metadata.yaml.tmp').unlink(missing_ok=True)
            raise BagWriteError(f'{self.dir}/metadata.yaml: cannot write it ({exc.strerror or exc})'
                                + (f'; {self.failed}' if self.failed else '')) from None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
