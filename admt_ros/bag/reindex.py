"""Rebuild a bag's index after a crash: ``admt-ros bag reindex DIR``.

Every .mcap file without a valid summary is scanned (bag/reader.scan_file); its complete
chunks are rewritten into a fresh, fully indexed file of the same name (the damaged
original is kept as ``<file>.damaged`` unless ``keep_damaged=False``), and metadata.yaml
is regenerated from all files (topics, counts, QoS and type hashes from the channel
records, per-file start/duration/count).
"""
from __future__ import annotations

import os
from pathlib import Path

import yaml
from mcap.writer import CompressionType, Writer

from .reader import _file_index, scan_file
from .writer import BagError, FileInfo, TopicInfo, bag_metadata, write_metadata


def _rewrite(path: Path, schemas, channels, msgs, keep_damaged: bool):
    tmp = path.with_suffix('.mcap.tmp')
    with open(tmp, 'wb') as fh:
        w = Writer(fh, compression=CompressionType.ZSTD)
        w.start(profile='ros2', library='admt_ros reindex')
        sid_map = {}
        for sid, (name, enc, data) in sorted(schemas.items()):
            sid_map[sid] = w.register_schema(name=name, encoding=enc, data=data)
        cid_map = {}
        for cid, (topic, enc, sid, meta) in sorted(channels.items()):
            cid_map[cid] = w.register_channel(topic=topic, message_encoding=enc,
                                              schema_id=sid_map.get(sid, 0), metadata=meta)
        for cid, seq, lt, pt, data in sorted(msgs, key=lambda m: m[2]):
            if cid in cid_map:
                w.add_message(channel_id=cid_map[cid], log_time=lt, publish_time=pt,
                              data=data, sequence=seq)
        w.finish()
    if keep_damaged:
        os.replace(path, path.with_suffix('.mcap.damaged'))
    os.replace(tmp, path)


def reindex(directory, keep_damaged: bool = True) -> dict:
    """Repair damaged files and rewrite metadata.yaml. Returns a summary dict."""
    d = Path(directory)
    if not d.is_dir():
        raise BagError(f'bag directory {d} does not exist')
    files = sorted(d.glob('*.mcap'), key=_file_index)
    if not files:
        raise BagError(f'bag directory {d} has no .mcap files')
    repaired, problems = [], []
    for f in files:
        schemas, channels, msgs, prob = scan_file(f)
        if prob is None:
            continue
        problems.append(prob)
        if not channels and not msgs:
            continue
        _rewrite(f, schemas, channels, msgs, keep_damaged)
        repaired.append(f.name)
    topics, finfos = {}, []
    for f in files:
        schemas, channels, msgs, prob = scan_file(f)
        fi = FileInfo(f.name)
        for cid, seq, lt, pt, data in msgs:
            fi.message_count += 1
            fi.start = lt if fi.start is None else min(fi.start, lt)
            fi.end = lt if fi.end is None else max(fi.end, lt)
        finfos.append(fi)
        counts = {}
        for m in msgs:
            counts[m[0]] = counts.get(m[0], 0) + 1
        for cid, (topic, enc, sid, meta) in channels.items():
            t = topics.get(topic)
            if t is None:
                sc = schemas.get(sid)
                try:
                    qos = yaml.safe_load(meta.get('offered_qos_profiles', '')) or []
                except yaml.YAMLError:
                    qos = []
                t = topics[topic] = TopicInfo(topic, sc[0] if sc else '', enc, qos,
                                              meta.get('topic_type_hash', ''))
            t.message_count += counts.get(cid, 0)
    meta = bag_metadata(topics.values(), finfos)
    write_metadata(d, meta)
    info = meta['rosbag2_bagfile_information']
    return {'directory': str(d), 'repaired': repaired, 'problems': problems,
            'message_count': info['message_count'],
            'topics': {t.name: t.message_count for t in topics.values()}}
