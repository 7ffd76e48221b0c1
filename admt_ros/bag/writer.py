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
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from mcap.writer import CompressionType, Writer

from . import msgdefs

COMPRESSION = {'none': CompressionType.NONE, 'zstd': CompressionType.ZSTD,
               'lz4': CompressionType.LZ4}
INFINITE = {'sec': 9223372036, 'nsec': 854775807}
ROS_DISTRO = 'jazzy'


class BagError(RuntimeError):
    """Bag problem; ``str()`` is one line naming the file."""


def default_qos(depth: int = 1000, reliability: str = 'reliable', durability: str = 'volatile'):
    """One offered QoS profile in the rosbag2 v9 layout (conventions.md: reliable, keep-last 1000)."""
    return {'history': 'keep_last', 'depth': int(depth), 'reliability': reliability,
            'durability': durability, 'deadline': dict(INFINITE), 'lifespan': dict(INFINITE),
            'liveliness': 'automatic', 'liveliness_lease_duration': dict(INFINITE),
            'avoid_ros_namespace_conventions': False}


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
        self._open_file()

    # -------------------------------------------------------------- files
    def _open_file(self):
        idx = len(self.files)
        rel = f'{self.name}_{idx}.mcap'
        self._fh = open(self.dir / rel, 'wb')
        # chunk_size of the mcap Writer is set huge: this class decides when chunks end.
        self._w = Writer(self._fh, chunk_size=1 << 62, compression=COMPRESSION[self.compression])
        self._w.start(profile='ros2', library='admt_ros')
        self._schema_ids = {}
        self._channel_ids = {}
        self.files.append(FileInfo(rel))
        for t in self.topics.values():
            self._register(t)
        self._w.flush()

    def _finish_file(self):
        f = self.files[-1]
        meta = bag_metadata(self.topics.values(), [f], self.compression)
        self._w.add_metadata('rosbag2', {'serialized_metadata': yaml.safe_dump(meta, sort_keys=False)})
        self._w.finish()
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self._fh.close()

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
            self._finish_file()
            self._open_file()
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

    def flush(self):
        """End the open chunk and push it to the OS (readable after a crash)."""
        if self._w is not None and not self.closed:
            self._w.flush()
            self._pending = 0
            self._last_flush = time.monotonic()

    @property
    def message_count(self):
        return sum(f.message_count for f in self.files)

    def metadata(self) -> dict:
        return bag_metadata(self.topics.values(), self.files, self.compression, self.custom_data)

    def close(self):
        if self.closed:
            return
        self._finish_file()
        self.closed = True
        write_metadata(self.dir, self.metadata())

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
