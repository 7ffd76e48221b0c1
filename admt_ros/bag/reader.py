"""Read rosbag2-style MCAP bags (directory with or without metadata.yaml, or one .mcap file).

Pure Python (bag/mcapio.py + the CDR codec of cdr.py), no rclpy, no ROS graph.

* Intact files are read through their summary (chunk index checked against the chunk
  records it points to); chunks are read in file order when their log-time ranges do not
  overlap (else merged), each CRC-checked as it is read; messages come in log-time order.
* ``BagReader(path, verify=True)`` (``admt-ros bag info`` by default) reads every file
  record by record instead, decompressing and CRC-checking every chunk: the counts and
  times are then what was read, never the summary's claim.
* A file without a valid summary (recorder killed, truncated copy, damaged index) is
  scanned record by record; every readable chunk is kept. Problems name the file and byte
  offset (``BagReader.problems``); ``BagError`` (one line) is raised only when nothing at
  all is readable or metadata.yaml is refused (duplicate or foreign file entries).
* Bounded: files are read chunk by chunk with positioned reads; a chunk above
  ``mcapio.memory_cap()`` is skipped with a problem; decoding is bounded by the payload.
"""
from __future__ import annotations

import heapq
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

from . import mcapio
from .cdr import CdrError, codec_for
from .mcapio import RecordError
from .writer import BagError

MAGIC = mcapio.MAGIC
METADATA_MAX = 64 << 20             # bytes of metadata.yaml read at most
METADATA_NODES = 200_000            # values in it (a 10 000-topic, 1 000-file bag needs < 150 000)


@dataclass(slots=True)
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


def _chunk_rows(fd, ref, idx, problems):
    """(rows sorted by log time, ok) of one chunk (mcapio.read_chunk: every record that can be
    trusted); a damaged chunk adds a problem."""
    try:
        rows, ordered, notes = mcapio.read_chunk(fd, ref, idx.schemas, idx.channels)
    except RecordError as exc:
        problems.append(f'{idx.path}: chunk at byte {ref.offset}: {exc}; chunk skipped')
        return [], False
    if notes and not idx.verified:      # a verified (scanned) index said these already
        problems.append(f'{idx.path}: chunk at byte {ref.offset}: {"; ".join(notes)}')
    if not ordered:
        rows.sort(key=lambda r: r[2])
    return rows, not notes


def _kind(p: Path) -> str:
    """'a FIFO', 'a directory', ... for a path that is not a regular file ('' when it is)."""
    import stat
    try:
        st = p.stat()
    except OSError as exc:
        return f'unreadable ({exc.strerror or exc})'
    if stat.S_ISREG(st.st_mode):
        return ''
    return ('a directory' if stat.S_ISDIR(st.st_mode) else 'a FIFO' if stat.S_ISFIFO(st.st_mode)
            else 'a socket' if stat.S_ISSOCK(st.st_mode) else 'a device')


def mcap_files(directory: Path, problems: list) -> list:
    """The regular ``*.mcap`` files of a bag directory in ``_N`` order; anything else named
    so (a directory, FIFO, device, dangling link or symlink loop) is a problem, never opened."""
    out = []
    for f in sorted(directory.glob('*.mcap'), key=_file_index):
        kind = _kind(f)
        if kind:
            problems.append(f'{f}: {kind}, not a regular file: not read')
        else:
            out.append(f)
    return out


# --------------------------------------------------------------------------- metadata.yaml
def _metadata_files(directory: Path, meta_path: Path, problems: list):
    """(metadata dict or None, [files]) from metadata.yaml; a file of the wrong shape is a
    problem (the .mcap files are then found by name); duplicate or foreign entries in
    ``relative_file_paths`` raise BagError."""
    from ..core.yamlsafe import YamlLimitError, load
    try:
        if meta_path.stat().st_size > METADATA_MAX:
            raise YamlLimitError(f'{meta_path.stat().st_size} bytes, more than a metadata.yaml '
                                 f'of {METADATA_MAX >> 20} MiB')
        doc = load(meta_path.read_bytes(), 'metadata.yaml', max_depth=32, max_nodes=METADATA_NODES)
    except (OSError, YamlLimitError) as exc:
        why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        problems.append(f'{meta_path}: unreadable ({why}); scanning the .mcap files')
        return None, []
    info = doc.get('rosbag2_bagfile_information') if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        problems.append(f'{meta_path}: no rosbag2_bagfile_information mapping; scanning the .mcap files')
        return None, []
    rels = info.get('relative_file_paths', [])
    if not isinstance(rels, list) or not all(isinstance(r, str) and r for r in rels):
        problems.append(f'{meta_path}: relative_file_paths is not a list of file names; '
                        'scanning the .mcap files')
        return info, []
    files, seen = [], {}
    root = Path(os.path.realpath(directory))
    for rel in rels:
        f = directory / rel
        real = Path(os.path.realpath(f))            # never raises on a symlink loop
        if Path(rel).is_absolute() or not real.is_relative_to(root) or real == root:
            raise BagError(f'{meta_path}: relative_file_paths entry {rel!r} is outside the bag '
                           f'directory {directory}')
        if real in seen:
            raise BagError(f'{meta_path}: relative_file_paths lists {rel!r} twice'
                           + ('' if seen[real] == rel else f' (also as {seen[real]!r})'))
        seen[real] = rel
        kind = _kind(f) if os.path.lexists(f) else 'missing'
        if not kind:
            files.append(f)
        else:
            problems.append(f'{f}: listed in metadata.yaml but {kind}' + ('' if kind == 'missing' else
                                                                           ', not a regular file: not read'))
    listed = set(seen)
    for extra in mcap_files(directory, []):
        if Path(os.path.realpath(extra)) not in listed and files:
            problems.append(f'{extra}: in the bag directory but not in metadata.yaml: not read '
                            '(admt-ros bag reindex rewrites metadata.yaml from the files)')
    return info, files


# --------------------------------------------------------------------------- reader
class BagReader:
    """A bag directory (metadata.yaml optional) or one .mcap file.

    ``verify=False`` (reading): intact files through their summaries, counts as the
    summaries state them (``verified`` False for those files); ``verify=True``: every file
    scanned and every chunk CRC-checked, counts from what was read."""

    def __init__(self, path, verify: bool = False):
        p = Path(path)
        if not os.path.lexists(p):
            raise BagError(f'bag {p} does not exist')
        kind = _kind(p)
        if kind and kind != 'a directory':
            raise BagError(f'bag {p} is {kind}, not a bag directory or .mcap file')
        self.problems: list[str] = []
        self.metadata = None
        if not kind:
            self.directory = p.parent
            self.files = [p]
        else:
            self.directory = p
            files = []
            meta = p / 'metadata.yaml'
            if os.path.lexists(meta):
                mk = _kind(meta)
                if mk:
                    self.problems.append(f'{meta}: {mk}, not a regular file: not read; scanning the .mcap files')
                else:
                    self.metadata, files = _metadata_files(p, meta, self.problems)
            if not files:
                files = mcap_files(p, self.problems)
            self.files = files
        if not self.files:
            raise BagError(f'bag {p} has no .mcap files'
                           + (f' ({"; ".join(self.problems)})' if self.problems else ''))
        self.verify = verify
        self._idx: dict[Path, mcapio.FileIndex] = {}
        self.topics: dict[str, TopicSummary] = {}
        self._index()

    # ------------------------------------------------------------------ index
    def _index_file(self, f: Path) -> mcapio.FileIndex:
        if self.verify:
            return mcapio.scan_file(f)
        try:
            size, summary, why = mcapio.open_summary(f)
        except OSError as exc:
            return mcapio.FileIndex(str(f), problems=[f'{f}: cannot open ({exc.strerror or exc})'])
        if why is None:
            return mcapio.FileIndex(str(f), size, summary.schemas, summary.channels, summary.chunks,
                                    dict(summary.counts), False, summary.start, summary.end,
                                    summary_message_count=summary.message_count, summary=summary)
        if why.startswith('not an MCAP file'):
            return mcapio.FileIndex(str(f), size, problems=[f'{f}: {why}'])
        idx = mcapio.scan_file(f, fallback=summary)
        if not idx.problems and why != mcapio.UNCHUNKED:   # the data is fine, the summary is not
            idx.problems.append(f'{f}: {why}; read record by record ({idx.message_count} messages)')
        return idx

    def _index(self):
        for f in self.files:
            idx = self._idx[f] = self._index_file(f)
            self.problems.extend(idx.problems)
            for cid, (topic, enc, sid, meta) in sorted(idx.channels.items()):
                sc = idx.schemas.get(sid)
                n = idx.counts.get(cid, 0)
                if sc is None and (n or sid):
                    self.problems.append(f'{f}: channel {cid} ({topic}) ' + (
                        f'refers to schema {sid}, which the file does not define' if sid else
                        'has no schema (schema id 0)') + f': its {n} messages cannot be decoded')
                self._add_topic(f, topic, sc[0] if sc else '', enc, meta,
                                sc[2].decode(errors='replace') if sc else '', n)
        if not self.topics and self.problems:
            raise BagError('; '.join(self.problems))
        self._check_metadata()

    def _add_topic(self, f, topic, type_, enc, meta, schema, count):
        t = self.topics.get(topic)
        if t is None:
            qos = []
            if meta.get('offered_qos_profiles'):
                qos, why = parse_qos(meta['offered_qos_profiles'])
                if why:
                    self.problems.append(f'{f}: topic {topic}: offered_qos_profiles {why}; ignored')
            t = self.topics[topic] = TopicSummary(topic, type_, 0, enc, qos,
                                                  meta.get('topic_type_hash', ''), schema)
        elif type_ != t.type and count:
            if t.message_count:
                self.problems.append(f'{f}: topic {topic} has two types: {t.type or "(none)"} '
                                     f'({t.message_count} messages so far) and {type_ or "(none)"} '
                                     f'({count}); read as {t.type or "(none)"}')
            else:                       # the first channel had no messages: take this one
                t.type, t.schema = type_, schema
        t.message_count += count

    def _check_metadata(self):
        """metadata.yaml against the data: version, counts per topic and in all (issue 19:
        "incomplete" where the files hold fewer messages than it lists)."""
        info = self.metadata
        if not isinstance(info, dict):
            return
        where = self.directory / 'metadata.yaml'
        v = info.get('version')
        if type(v) is not int or not 1 <= v <= 9:
            self.problems.append(f'{where}: version {v!r} is not a rosbag2 metadata version (1..9)')
        total = info.get('message_count')
        if total is not None and (type(total) is not int or total < 0):
            self.problems.append(f'{where}: message_count {total!r} is not a count')
        elif total is not None and total != self.message_count:
            what = 'incomplete' if self.message_count < total else 'more messages than listed'
            self.problems.append(f'{where}: lists {total} messages, the files hold {self.message_count} '
                                 f'({what})')
        if 'topics_with_message_count' not in info:
            return
        listed = info.get('topics_with_message_count') or []
        if not isinstance(listed, list):
            self.problems.append(f'{where}: topics_with_message_count is not a list')
            return
        named = set()
        for e in listed[:10000]:
            md = e.get('topic_metadata') if isinstance(e, dict) else None
            name = md.get('name') if isinstance(md, dict) else None
            n = e.get('message_count') if isinstance(e, dict) else None
            if not isinstance(name, str) or type(n) is not int or n < 0:
                self.problems.append(f'{where}: a topics_with_message_count entry lacks a name or a count')
                continue
            named.add(name)
            t = self.topics.get(name)
            have = t.message_count if t else 0
            if have != n:
                self.problems.append(f'{where}: topic {name}: lists {n} messages, the files hold {have}'
                                     + (' (incomplete)' if have < n else ''))
            typ = md.get('type')
            if t is not None and isinstance(typ, str) and t.type and typ != t.type:
                self.problems.append(f'{where}: topic {name}: type {typ}, the files say {t.type}')
        unlisted = sorted(n for n, t in self.topics.items() if t.message_count and n not in named)
        if unlisted:
            self.problems.append(f'{where}: does not list the topics {", ".join(unlisted[:10])} '
                                 f'({sum(self.topics[n].message_count for n in unlisted)} messages in the files)')

    # ------------------------------------------------------------------ API
    @property
    def message_count(self):
        return sum(t.message_count for t in self.topics.values())

    @property
    def verified(self) -> bool:
        """True when every file's counts come from reading it (not from its summary)."""
        return all(i.verified for i in self._idx.values())

    def require(self, topic):
        if topic not in self.topics:
            have = ', '.join(sorted(self.topics)) or '(none)'
            raise BagError(f'topic {topic!r} is not in bag {self.directory}; it has: {have}')
        return self.topics[topic]

    def time_range(self):
        lo = hi = None
        for i in self._idx.values():
            if i.message_count and i.log_start is not None:
                lo = i.log_start if lo is None else min(lo, i.log_start)
                hi = i.log_end if hi is None else max(hi, i.log_end)
        return lo, hi

    def messages(self, topics=None, start_ns=None, end_ns=None):
        """Yield RawMessage in log-time order per file, files in order."""
        sel = None if topics is None else set([topics] if isinstance(topics, str) else topics)
        for f in self.files:
            idx = self._idx[f]
            cmap = {}
            for cid, (topic, _, sid, _) in idx.channels.items():
                if sel is None or topic in sel:
                    sc = idx.schemas.get(sid)
                    cmap[cid] = (topic, sc[0] if sc else '')
            if not cmap:
                continue
            chunks = [c for c in idx.chunks
                      if (start_ns is None or c.end >= start_ns) and (end_ns is None or c.start <= end_ns)]
            if chunks:
                yield from self._file_messages(f, idx, chunks, cmap, start_ns, end_ns)

    def _file_messages(self, f, idx, chunks, cmap, start_ns, end_ns):
        try:
            fd = mcapio.open_regular(f)
        except OSError as exc:
            self.problems.append(f'{f}: cannot open ({exc.strerror or exc}); not read')
            return
        try:
            if all(a.end <= b.start for a, b in zip(chunks, chunks[1:])):
                groups = ((c,) for c in chunks)           # file order is log-time order
            else:
                groups = self._overlapping(chunks)
            get = cmap.get
            orphans = {}
            for group in groups:
                if len(group) == 1:
                    c = group[0]
                    rows = _chunk_rows(fd, c, idx, self.problems)[0]
                    clip = (start_ns is not None and c.start < start_ns) or (end_ns is not None and c.end > end_ns)
                else:
                    rows = self._merge(fd, group, idx)
                    clip = start_ns is not None or end_ns is not None
                for cid, seq, lt, pt, data in rows:
                    ch = get(cid)
                    if ch is None:
                        if cid not in idx.channels:
                            orphans[cid] = orphans.get(cid, 0) + 1
                        continue
                    if clip and ((start_ns is not None and lt < start_ns) or (end_ns is not None and lt > end_ns)):
                        continue
                    yield RawMessage(ch[0], ch[1], lt, pt, data, seq)
            if orphans:
                self.problems.append(f'{f}: {sum(orphans.values())} messages on channels without a channel '
                                     f'record ({", ".join(map(str, sorted(orphans)))}): not readable')
        finally:
            os.close(fd)

    @staticmethod
    def _overlapping(chunks):
        """Groups of chunks whose log-time ranges overlap (each group merged by log time)."""
        group, hi = [], None
        for c in sorted(chunks, key=lambda c: (c.start, c.offset)):
            if group and c.start >= hi:
                yield tuple(group)
                group = []
            group.append(c)
            hi = c.end if len(group) == 1 else max(hi, c.end)
        if group:
            yield tuple(group)

    def _merge(self, fd, group, idx):
        """Rows of overlapping chunks in log-time order (stable: file order on ties), holding
        at most the memory cap of uncompressed data at once."""
        cap = mcapio.memory_cap()
        if sum(c.usize for c in group) > cap:
            raise BagError(f'{idx.path}: {len(group)} chunks overlap in log time and need '
                           f'{sum(c.usize for c in group) >> 20} MiB at once, above the memory cap of '
                           f'{cap >> 20} MiB (ADMT_BAG_MEMORY_CAP_MB raises it)')
        lists = []
        for k, c in enumerate(sorted(group, key=lambda c: c.offset)):
            rows = _chunk_rows(fd, c, idx, self.problems)[0]
            lists.append([(r[2], k, j, r) for j, r in enumerate(rows)])
        return [t[3] for t in heapq.merge(*lists)]

    def codec(self, topic):
        t = self.require(topic)
        return codec_for(t.type, t.schema or None)

    def decoded(self, topics=None, start_ns=None, end_ns=None, on_error=None):
        """Yield (RawMessage, Msg). Topics whose type cannot be decoded are skipped with a
        problem entry ("unknown message type"), each once."""
        bad = set()
        decoders = {}
        failed: dict[str, int] = {}
        try:
            yield from self._decoded(topics, start_ns, end_ns, on_error, bad, decoders, failed)
        finally:
            for t, n in failed.items():
                if n > self.UNDECODABLE_SHOWN:
                    self.problems.append(f'topic {t}: {n - self.UNDECODABLE_SHOWN} more undecodable '
                                         f'messages ({n} in all), skipped')

    UNDECODABLE_SHOWN = 3

    def _decoded(self, topics, start_ns, end_ns, on_error, bad, decoders, failed):
        for raw in self.messages(topics, start_ns, end_ns):
            dec = decoders.get(raw.topic)
            if dec is None:
                if raw.topic in bad:
                    continue
                try:
                    dec = decoders[raw.topic] = self.codec(raw.topic).decoder()
                except (CdrError, LookupError, ValueError) as exc:
                    bad.add(raw.topic)
                    self.problems.append(f'topic {raw.topic} ({raw.type}): unknown message type, '
                                         f'skipped ({exc})')
                    continue
            try:
                yield raw, dec(raw.data)
            except CdrError as exc:
                n = failed[raw.topic] = failed.get(raw.topic, 0) + 1
                if n <= self.UNDECODABLE_SHOWN:
                    self.problems.append(f'topic {raw.topic}: message at log time {raw.log_time} '
                                         f'undecodable ({exc}), skipped')
                if on_error == 'raise':
                    raise

    def publish_time_range(self):
        """(first, last) publish_time in ns: the messages' own (sim) time."""
        if self.verified:
            lo = [i.pub_start for i in self._idx.values() if i.pub_start is not None]
            hi = [i.pub_end for i in self._idx.values() if i.pub_end is not None]
            return (min(lo) if lo else None), (max(hi) if hi else None)
        lo = hi = None
        for m in self.messages():
            lo = m.publish_time if lo is None else min(lo, m.publish_time)
            hi = m.publish_time if hi is None else max(hi, m.publish_time)
        return lo, hi

    def check_types(self):
        """A problem for each topic with messages whose type the bag's schema cannot decode
        (missing, garbage, recursive or fan-out schemas): ``bag info`` reports it."""
        for name, t in sorted(self.topics.items()):
            if not t.message_count or not t.type:
                continue
            try:
                self.codec(name).decoder()
            except (CdrError, LookupError, ValueError) as exc:
                self.problems.append(f'topic {name} ({t.type}): its schema cannot be decoded ({exc})')

    def info(self, sim_time: bool = False) -> dict:
        self.check_types()
        lo, hi = self.time_range()
        out = {'path': str(self.directory), 'files': [str(f.name) for f in self.files],
               'has_metadata_yaml': self.metadata is not None,
               'verified': self.verified,
               'unverified_files': [f.name for f, i in self._idx.items() if not i.verified],
               'message_count': self.message_count,
               'start_ns': lo, 'end_ns': hi,
               'duration_s': (hi - lo) * 1e-9 if lo is not None else 0.0,
               'topics': {n: {'type': t.type, 'count': t.message_count}
                          for n, t in sorted(self.topics.items())},
               'problems': list(self.problems)}
        listed = self.metadata.get('message_count') if isinstance(self.metadata, dict) else None
        out['metadata_message_count'] = listed if type(listed) is int else None
        out['incomplete'] = type(listed) is int and listed > self.message_count
        if sim_time:
            plo, phi = self.publish_time_range()
            out['publish_time_start_s'] = None if plo is None else plo * 1e-9
            out['publish_time_end_s'] = None if phi is None else phi * 1e-9
        return out


def parse_qos(text):
    """(list of QoS dicts, None) or ([], why) for a channel's ``offered_qos_profiles``
    (bounded YAML: no RecursionError on 5000 nested brackets)."""
    from ..core.yamlsafe import YamlLimitError, load
    try:
        qos = load(text, 'YAML', max_depth=8, max_nodes=10_000)
    except YamlLimitError as exc:
        return [], str(exc).removeprefix('YAML: ')
    if qos is None:
        return [], None
    if not isinstance(qos, list) or not all(isinstance(q, dict) for q in qos):
        return [], 'is not a list of QoS profiles'
    return qos, None


def open_bag(path, verify: bool = False) -> BagReader:
    return BagReader(path, verify=verify)
