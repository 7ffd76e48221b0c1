"""What a node's own recording (``record.dir``, admt_ros.bag.tap) costs per message. Prints ONE JSON object.

* ``put_us``: wall µs per ``BagTap.put`` on the calling (step) thread, the writer thread running
  beside it: what the step path pays per message written.
* ``cpu_per_message_us``: process CPU µs per message from the first put to the sealed file
  (step thread + writer thread: the put, BagWriter.write, chunking, the file writes).
* ``writer_write_us``: wall µs per ``BagWriter.write`` alone (what the writer thread does).
* ``marker_cdr_us``: µs from the 3PRR's marker specs to the MarkerArray's CDR bytes, written
  directly (``msgs.marker_array_cdr``, on the plant's thread: what the plant does now).
* ``marker_encode_us``: the path before it, side by side: the Marker objects built
  (``msgs.marker_array``) and encoded (admt_ros.bag.cdr, which the tap's writer thread did;
  rclpy's serialize_message leaves uninitialised bytes, see docs/bags.md).

For comparison (issue 23): Fast DDS costs 18-35 µs of publisher CPU per message per subscriber on
this machine and the recorder 45-65 µs per message taken. Interleaved, best of ``--repeats``.

    .venv/bin/python bench/bench_tap.py [--messages 20000] [--repeats 5]
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

JS = 'sensor_msgs/msg/JointState'


def _payload():
    from admt_ros.ros.msgs import JointStateCodec
    c = JointStateCodec(['slider_1', 'slider_2', 'slider_3'], '', (3, 3, 3))
    return c, c.encode(0, [0.1, 0.2, 0.3], [0.0] * 3, [1.0] * 3)


def run_tap(n: int, tmp: Path) -> dict:
    from admt_ros.bag.tap import BagTap
    codec, _ = _payload()
    blobs = [codec.encode(k * 1_000_000, [k, 0.2, 0.3], [0.0] * 3, [1.0] * 3) for k in range(n)]
    d = tmp / f'tap_{time.monotonic_ns()}'
    tap = BagTap(d, [('/p/joint_states', JS, None, None)])
    put = tap.put
    c0 = time.process_time()
    t0 = time.perf_counter()
    for k, b in enumerate(blobs):
        put('/p/joint_states', b, 1_700_000_000_000_000_000 + k, k * 1_000_000)
    t1 = time.perf_counter()
    tap.close()
    c1 = time.process_time()
    assert tap.counts()['/p/joint_states'] == n and not tap.error
    shutil.rmtree(d)
    return {'put_us': (t1 - t0) / n * 1e6, 'cpu_per_message_us': (c1 - c0) / n * 1e6}


def run_writer(n: int, tmp: Path) -> float:
    from admt_ros.bag.writer import BagWriter
    _, b = _payload()
    d = tmp / f'w_{time.monotonic_ns()}'
    w = BagWriter(d)
    w.add_topic('/p/joint_states', JS)
    t0 = time.perf_counter()
    for k in range(n):
        w.write('/p/joint_states', b, 1_700_000_000_000_000_000 + k, k)
    t1 = time.perf_counter()
    w.close()
    shutil.rmtree(d)
    return (t1 - t0) / n * 1e6


def run_marker(n: int) -> dict:
    """µs per 3PRR MarkerArray: specs -> CDR directly, and specs -> objects -> CDR (the same bytes)."""
    from admt_ros.core import registry
    from admt_ros.ros import msgs
    from admt_ros.ros.node_util import cdr_encoder
    m = registry.plant_class('prr3')()
    specs = m.markers(0.0, m.initial_state())
    enc = cdr_encoder('visualization_msgs/msg/MarkerArray')
    assert msgs.marker_array_cdr(specs, 0)[0] == enc(msgs.marker_array(specs, 0))     # warm-up, and the same bytes
    t0 = time.perf_counter()
    for _ in range(n):
        msgs.marker_array_cdr(specs, 0)
    t1 = time.perf_counter()
    for _ in range(n):
        enc(msgs.marker_array(specs, 0))
    t2 = time.perf_counter()
    return {'marker_cdr_us': (t1 - t0) / n * 1e6, 'marker_encode_us': (t2 - t1) / n * 1e6}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--messages', type=int, default=20000)
    ap.add_argument('--repeats', type=int, default=5)
    a = ap.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix='bench_tap_'))
    best = {'put_us': [], 'cpu_per_message_us': [], 'writer_write_us': [], 'marker_cdr_us': [], 'marker_encode_us': []}
    try:
        run_tap(1000, tmp)                 # warm-up apart
        run_writer(1000, tmp)
        for _ in range(a.repeats):         # interleaved
            r = run_tap(a.messages, tmp)
            best['put_us'].append(r['put_us'])
            best['cpu_per_message_us'].append(r['cpu_per_message_us'])
            best['writer_write_us'].append(run_writer(a.messages, tmp))
            for k, v in run_marker(200).items():
                best[k].append(v)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    out = {'messages': a.messages, 'repeats': a.repeats, 'payload_bytes': len(_payload()[1])}
    out.update({k: round(min(v), 3) for k, v in best.items()})
    out['all'] = {k: [round(x, 3) for x in v] for k, v in best.items()}
    print(json.dumps(out, indent=1))
    return 0


if __name__ == '__main__':
    sys.exit(main())
