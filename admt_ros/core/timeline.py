"""Start-up timeline marks (``$ADMT_ROS_TIMELINE``: a file each process of a run appends to).

``mark(label)`` appends ``<CLOCK_MONOTONIC seconds> <pid> <label>``; the clock is system-wide
on Linux, so the CLI's, the harness's and the nodes' marks line up. Unset (the default), a
mark costs one dict lookup. bench/bench_graph.py's ``startup`` reads the file to attribute
a run's start-up to its parts (docs/graph.md)."""
from __future__ import annotations

import os
import time

ENV = 'ADMT_ROS_TIMELINE'


def mark(label: str) -> None:
    path = os.environ.get(ENV)
    if not path:
        return
    with open(path, 'a') as f:
        f.write(f'{time.monotonic():.6f} {os.getpid()} {label}\n')


def read(path) -> list[tuple[float, int, str]]:
    """The marks of a file, in time order: (seconds, pid, label)."""
    out = []
    with open(path) as f:
        for line in f:
            t, pid, label = line.rstrip('\n').split(' ', 2)
            out.append((float(t), int(pid), label))
    return sorted(out)
