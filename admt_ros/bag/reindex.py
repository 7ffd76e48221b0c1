"""Repair a bag: ``admt-ros bag reindex DIR``.

Every .mcap file is read record by record (bag/mcapio.scan_file: every chunk decompressed
and CRC-checked, damaged records skipped, schema/channel records lost with a damaged chunk
taken from the summary). A file with any problem, including a summary that is missing,
fails its CRC or disagrees with the data, is rewritten as a fresh, fully indexed file of
the same name holding every message the scan could read, plus any chunk only the summary's
chunk index could locate; so a reindexed file never holds fewer messages than BagReader
(and ``admt-ros analyze``) reads from the damaged one. The original is kept as
``<file>.damaged`` unless ``keep_damaged=False``. metadata.yaml is regenerated from all
files (topics, counts, QoS and type hashes from the channel records).

A write that fails (disk full) removes the temporary file and raises BagError (one line);
the original file is left as it was.
"""
from __future__ import annotations

import os
from pathlib import Path

from mcap.writer import CompressionType, Writer

from . import mcapio
from .reader import BagReader, _chunk_rows, mcap_files, parse_qos
from .writer import RESERVE_NAME, BagError, FileInfo, TopicInfo, _File, bag_metadata, write_metadata


def _summary_only_chunks(path: Path, idx: mcapio.FileIndex, summary) -> list:
    """Chunks the summary's chunk index locates that the scan did not keep and that load."""
    if summary is None or not summary.chunks:
        return []
    have = {c.offset for c in idx.chunks}
    out = []
    fd = mcapio.open_regular(path)
    try:
        for ref in summary.chunks:
            if ref.offset in have:
                continue
            try:
                mcapio.check_chunk_refs(fd, idx.size, [ref], idx.size)
                rows = mcapio.read_chunk(fd, ref, idx.schemas, idx.channels)[0]
            except mcapio.RecordError:
                continue
            out.append(ref)
            for r in rows:
                idx.counts[r[0]] = idx.counts.get(r[0], 0) + 1
    finally:
        os.close(fd)
    return out


def _metadata_problems(d: Path) -> list:
    """What is wrong with the metadata.yaml that reindex replaces (said, then rewritten)."""
    if not os.path.lexists(d / 'metadata.yaml'):
        return [f'{d}/metadata.yaml: missing; written from the files']
    try:
        r = BagReader(d)
    except BagError as exc:
        return [f'{exc}; metadata.yaml rewritten from the files']
    return [f'{p}; rewritten from the files' for p in r.problems if 'metadata.yaml' in p]


def _backup_name(path: Path) -> Path:
    b = path.with_suffix('.mcap.damaged')
    k = 1
    while b.exists():
        b = path.with_suffix(f'.mcap.damaged.{k}')
        k += 1
    return b


def _rewrite(path: Path, idx: mcapio.FileIndex, keep_damaged: bool) -> int:
    """Write every readable message of ``path`` into a fresh file; returns the count."""
    tmp = path.with_suffix('.mcap.tmp')
    reader = BagReader.__new__(BagReader)          # only its chunk ordering is used
    reader.problems = []
    n = 0
    fh = None
    try:
        fh = _File(tmp)
        if True:
            w = Writer(fh, compression=CompressionType.ZSTD)
            w.start(profile='ros2', library='admt_ros reindex')
            sid_map = {sid: w.register_schema(name=name, encoding=enc, data=data)
                       for sid, (name, enc, data) in sorted(idx.schemas.items())}
            cid_map = {cid: w.register_channel(topic=topic, message_encoding=enc,
                                               schema_id=sid_map.get(sid, 0), metadata=meta)
                       for cid, (topic, enc, sid, meta) in sorted(idx.channels.items())}
            chunks = sorted(idx.chunks, key=lambda c: c.offset)
            fd = mcapio.open_regular(path)
            try:
                if all(a.end <= b.start for a, b in zip(chunks, chunks[1:])):
                    groups = [(c,) for c in chunks]
                else:
                    groups = list(reader._overlapping(chunks))
                for group in groups:
                    rows = (_chunk_rows(fd, group[0], idx, reader.problems)[0] if len(group) == 1
                            else reader._merge(fd, group, idx))
                    for cid, seq, lt, pt, data in rows:
                        c = cid_map.get(cid)
                        if c is not None:
                            w.add_message(channel_id=c, log_time=lt, publish_time=pt, data=data, sequence=seq)
                            n += 1
            finally:
                os.close(fd)
            w.finish()
            os.fsync(fh.fileno())
            fh.close()
    except OSError as exc:
        if fh is not None:
            fh.close()
        try:
            tmp.unlink()
            gone = 'removed it'
        except OSError:
            gone = 'could not remove it'
        raise BagError(f'{path}: cannot write the repaired copy {tmp.name} ({exc.strerror or exc}); '
                       f'{gone}; {path.name} is unchanged') from None
    except BaseException:
        if fh is not None:
            fh.close()
        tmp.unlink(missing_ok=True)
        raise
    try:
        if keep_damaged:
            os.replace(path, _backup_name(path))
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise BagError(f'{path}: cannot replace it by the repaired copy ({exc.strerror or exc})') from None
    return n


def reindex(directory, keep_damaged: bool = True) -> dict:
    """Repair damaged files and rewrite metadata.yaml. Returns a summary dict."""
    d = Path(directory)
    if not d.is_dir():
        raise BagError(f'bag directory {d} does not exist')
    for stale in list(d.glob('*.mcap.tmp')) + [d / RESERVE_NAME]:
        stale.unlink(missing_ok=True)                 # left by a killed reindex / recorder
    repaired, problems, kept = [], [], []
    problems.extend(_metadata_problems(d))
    files = mcap_files(d, problems)
    if not files:
        raise BagError(f'bag directory {d} has no .mcap files'
                       + (f' ({"; ".join(problems)})' if problems else ''))
    topics, finfos = {}, []
    for f in files:
        try:
            _, summary, why = mcapio.open_summary(f)
        except OSError as exc:
            raise BagError(f'{f}: cannot open ({exc.strerror})') from None
        idx = mcapio.scan_file(f, fallback=summary)
        extra = _summary_only_chunks(f, idx, summary)
        if extra:
            idx.chunks = sorted(idx.chunks + extra, key=lambda c: c.offset)
            idx.problems.append(f'{f}: {len(extra)} chunks found only through the chunk index')
        if why is not None and not idx.problems and not why.startswith('not an MCAP') \
                and why != mcapio.UNCHUNKED:
            idx.problems.append(f'{f}: {why}')
        for cid, (topic, _, sid, _) in sorted(idx.channels.items()):
            if sid not in idx.schemas and idx.counts.get(cid):
                problems.append(f'{f}: channel {cid} ({topic}) ' + (
                    f'refers to schema {sid}, which the file does not define' if sid else 'has no schema (id 0)')
                    + f': its {idx.counts[cid]} messages are kept but cannot be decoded')
        problems.extend(idx.problems)
        if idx.problems and idx.message_count:
            n = _rewrite(f, idx, keep_damaged)
            repaired.append(f.name)
            kept.append((f.name, n))
        fi = FileInfo(f.name)
        fi.message_count = idx.message_count
        fi.start, fi.end = idx.log_start, idx.log_end
        finfos.append(fi)
        for cid, (topic, enc, sid, meta) in idx.channels.items():
            t = topics.get(topic)
            if t is None:
                sc = idx.schemas.get(sid)
                qos = parse_qos(meta.get('offered_qos_profiles', ''))[0]
                t = topics[topic] = TopicInfo(topic, sc[0] if sc else '', enc, qos,
                                              meta.get('topic_type_hash', ''))
            t.message_count += idx.counts.get(cid, 0)
    meta = bag_metadata(topics.values(), finfos)
    try:
        write_metadata(d, meta)
    except OSError as exc:
        (d / '.metadata.yaml.tmp').unlink(missing_ok=True)
        raise BagError(f'{d}/metadata.yaml: cannot write it ({exc.strerror or exc}); '
                       'the .mcap files are repaired') from None
    info = meta['rosbag2_bagfile_information']
    return {'directory': str(d), 'repaired': repaired, 'problems': problems,
            'message_count': info['message_count'], 'written': dict(kept),
            'topics': {t.name: t.message_count for t in topics.values()}}
