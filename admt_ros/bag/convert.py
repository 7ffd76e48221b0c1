"""Copy a bag into a new one (other compression, topic subset), bytes and times unchanged."""
from __future__ import annotations

import re

from .reader import BagReader
from .writer import BagError, BagWriter


def convert(src, dst, compression: str = 'zstd', topics=None, exclude: str | None = None,
            chunk_size: int = 1 << 20) -> dict:
    try:
        rx = re.compile(exclude) if exclude else None
    except re.error as exc:
        from ..core.params import ParameterError
        raise ParameterError('exclude', f'is not a valid regular expression ({exc}): {exclude!r}') from None
    from ..core.outpaths import check_output
    d = check_output('output', dst, 'dir')
    if d.exists() and any(d.iterdir()):
        raise BagError(f'bag directory {d} exists and is not empty (choose a new output directory)')
    r = BagReader(src)
    names = [t for t in r.topics if (topics is None or t in topics) and not (rx and rx.search(t))]
    for t in topics or ():
        r.require(t)
    problems = r.problems
    untyped = [n for n in names if not r.topics[n].type]
    for n in untyped:
        problems.append(f'topic {n}: no schema (type unknown), its {r.topics[n].message_count} messages '
                        'not copied')
    names = [n for n in names if n not in untyped]
    w = BagWriter(dst, compression=compression, chunk_size=chunk_size, flush_period=1e9)
    for n in names:
        t = r.topics[n]
        w.add_topic(n, t.type, t.offered_qos_profiles or None, definition=t.schema or None,
                    type_hash=t.type_description_hash)
    for m in r.messages(topics=names):
        w.write(m.topic, m.data, m.log_time, m.publish_time)
    w.close()
    return {'messages': w.message_count, 'topics': names, 'problems': problems}
