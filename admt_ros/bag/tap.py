"""A node's own recording (``record.dir``): the messages it produces on its per-step topics,
written to a rosbag2-style MCAP bag part by a writer thread (pure Python, no rclpy).

Why: a recorder process subscribing every per-step topic costs each publisher 18-35 µs of CPU
per message per subscriber and the recorder 45-65 µs per message taken (docs/graph.md); a node
that writes what it makes needs neither (issue 23). ``admt-ros run --record`` merges the parts
of the plant, the controller and the recorder (/diagnostics) into one bag (:func:`merge`).

    tap = BagTap(directory, [(topic, type, qos, type_hash), ...])
    tap.put(topic, data, log_time_ns, publish_time_ns)    # the step path: one append
    tap.close()                                            # drain, seal, metadata.yaml

``data`` is the exact CDR (bytes) a raw subscription receives: the nodes' codecs write it
(``ros.msgs``; rclpy's ``serialize_message`` appends uninitialised bytes), markers included
(``msgs.marker_array_cdr``), so the writer thread encodes nothing.
The same :class:`~admt_ros.bag.writer.BagWriter` as the recorder's, so the same topic
metadata, chunking, crash safety and disk-full behaviour (docs/conventions.md, "Bag faults"):
the first failed write stops the tap, the part is sealed at its last whole chunk with a
metadata.yaml of what is on disk, ``error`` holds the one line and ``not_recorded`` the counts.
"""
from __future__ import annotations

import collections
import heapq
import shutil
import threading
from pathlib import Path

from .writer import BagError, BagWriteError, BagWriter

#: the writer thread drains the queue this often (the step path never wakes it)
DRAIN_S = 0.02


class BagTap:
    def __init__(self, directory, topics, *, chunk_size: int = 256 * 1024,
                 flush_period: float = 0.5, on_error=None):
        self.dir = Path(directory)
        self.writer = BagWriter(self.dir, chunk_size=chunk_size, flush_period=flush_period)
        for name, type_name, qos, type_hash in topics:
            self.writer.add_topic(name, type_name, qos, type_hash=type_hash)
        self.put_count = collections.Counter()     # put() per topic: what the node says it wrote
        self._q = collections.deque()
        self._append = self._q.append
        self._stop = threading.Event()
        self.error: str | None = None
        self.on_error = on_error
        self.closed = False
        self._thread = threading.Thread(target=self._loop, name='bag_tap', daemon=True)
        self._thread.start()

    def put(self, topic: str, data, log_time_ns: int, publish_time_ns: int) -> None:
        """The step path: one append and one count (the writer thread does the rest)."""
        self._append((topic, data, log_time_ns, publish_time_ns))
        self.put_count[topic] += 1

    def _loop(self):
        q, w = self._q, self.writer
        while True:
            stop = self._stop.wait(DRAIN_S)
            while q:
                topic, data, log_ns, pub_ns = q.popleft()
                if self.error is not None:
                    continue                     # stopped writing: counted in not_recorded
                try:
                    w.write(topic, data, log_ns, pub_ns)
                except BagWriteError as exc:
                    self._failed(str(exc))
                except Exception as exc:         # noqa: BLE001 - reported, never silent
                    self._failed(f'{self.dir}: {type(exc).__name__}: {exc}; stopped writing')
            if stop:
                return
            if self.error is None:
                try:
                    w.flush_if_due()
                except BagWriteError as exc:
                    self._failed(str(exc))

    def _failed(self, text):
        if self.error is None:
            self.error = text
            if self.on_error is not None:
                try:
                    self.on_error(text)
                except Exception:                # noqa: BLE001 - the caller's logger
                    pass

    def counts(self) -> dict:
        """topic -> messages put (all topics of the part, zeros included)."""
        return {t: self.put_count.get(t, 0) for t in self.writer.topics}

    @property
    def not_recorded(self) -> dict:
        """After a failed write: topic -> messages put that are not on disk."""
        if not self.error:
            return {}
        md = self.writer.metadata()['rosbag2_bagfile_information']
        on_disk = {t['topic_metadata']['name']: t['message_count'] for t in md['topics_with_message_count']}
        return {t: n - on_disk.get(t, 0) for t, n in self.put_count.items() if n > on_disk.get(t, 0)}

    def close(self) -> dict:
        """Write what is queued, seal the file, write metadata.yaml; returns :meth:`summary`."""
        if not self.closed:
            self.closed = True
            self._stop.set()
            self._thread.join(timeout=60)
            try:
                self.writer.close()
            except (BagError, OSError) as exc:
                self._failed(str(exc))
            if self.writer.failed:             # the last chunk's write failed inside close()
                self._failed(self.writer.failed)
        return self.summary()

    def summary(self) -> dict:
        return {'dir': str(self.dir), 'written': self.counts(), 'error': self.error,
                'not_recorded': self.not_recorded}


def format_summary(s: dict) -> str:
    """One line for a node's end log line: what it wrote, per topic."""
    n = sum(s['written'].values())
    text = f'wrote {n} messages to {s["dir"]} (' + ', '.join(f'{t}: {c}' for t, c in sorted(s['written'].items())) + ')'
    if s.get('error'):
        text += '; NOT RECORDED (write failed): ' + ', '.join(f'{t}: {c}' for t, c in sorted(s['not_recorded'].items()))
    return text


# ----------------------------------------------------------------------------- merge
def merge(parts, out_dir, *, remove: bool = True) -> dict:
    """Merge bag parts (directories, in order) into ONE bag at ``out_dir``, ordered by log time
    (ties: the parts' order). Each part is read with the reader's recovery: a part without
    metadata.yaml or with an unsealed file (its node was killed) is scanned and every whole
    chunk kept. Returns {'messages': n, 'topics': {topic: n}, 'problems': [one line each],
    'parts': [str]}; ``problems`` says what was skipped. The parts are removed when ``remove``."""
    from .reader import BagReader
    readers, problems = [], []
    for p in parts:
        p = Path(p)
        if not p.is_dir() or not any(p.glob('*.mcap')):
            problems.append(f'{p}: no bag part (its node wrote nothing)')
            continue
        try:
            r = BagReader(p, verify=not (p / 'metadata.yaml').exists())
        except BagError as exc:
            problems.append(f'{p}: {exc}; skipped')
            continue
        readers.append(r)
    w = BagWriter(out_dir)
    try:
        for r in readers:
            for name, t in r.topics.items():
                if name not in w.topics:
                    w.add_topic(name, t.type, t.offered_qos_profiles or None, definition=t.schema or None,
                                type_hash=t.type_description_hash)
        streams = [((m.log_time, i, m) for m in r.messages()) for i, r in enumerate(readers)]
        n = 0
        for _, _, m in heapq.merge(*streams, key=lambda e: (e[0], e[1])):
            w.write(m.topic, m.data, m.log_time, m.publish_time)
            n += 1
    finally:
        w.close()
    for r in readers:
        problems.extend(r.problems)
    if remove:
        for p in parts:
            shutil.rmtree(p, ignore_errors=True)
    md = w.metadata()['rosbag2_bagfile_information']
    return {'messages': n, 'topics': {t['topic_metadata']['name']: t['message_count']
                                      for t in md['topics_with_message_count']},
            'problems': problems, 'parts': [str(p) for p in parts]}


def parts_dir(record_dir) -> Path:
    """Where ``admt-ros run --record DIR`` has its nodes write their parts: a sibling of DIR
    (DIR itself must be empty for the merged bag), removed after the merge."""
    d = Path(record_dir)
    return d.parent / f'.{d.name}.parts'

