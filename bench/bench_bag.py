"""Bag / analysis benchmarks. Prints ONE JSON object.

* recording: the ``bag_recorder`` console script records three topics published at 1 kHz
  by this process for ``--seconds``; sent vs recorded counts, drops reported by the recorder.
* reading: messages/s of our reader (admt_ros.bag.reader: raw, raw after the full
  verification scan of ``bag info``, CDR-decoded, into analysis series) beside the plain mcap
  reader, mcap + mcap_ros2, and rosbags (raw and decoded with its typestore) on the same
  bag; all readers interleaved, best of ``--repeats``, ratios from the same run.
* writing: the Python a bag writer runs per message and per chunk end (what a node's tap
  thread holds the GIL for beside the step loop): mcap's own chunk builder against ours
  (admt_ros.bag.writer._ChunkBuilder), ``--chunk-messages`` JointState-sized messages on six
  channels into memory, µs per ``add_message`` and ms per chunk end (``flush``), interleaved,
  best of ``--repeats``; and whether the two files are the same bytes.
* sperling: samples/s of admt_ros.analysis.sperling.sperling on one hour of 500 Hz data
  (ride quality + comfort, whole record + 5 s windows), spectral and psd methods.

    .venv/bin/python bench/bench_bag.py [--seconds 3] [--messages 30000] [--chunk-messages 3000] [--only PART]
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def bench_recording(seconds: float, rate_hz: float = 1000.0) -> dict:
    import rclpy
    from rclpy.context import Context
    from sensor_msgs.msg import Imu, JointState

    from admt_ros.bag.reader import BagReader
    from admt_ros.harness import node_command, ros_domain
    from admt_ros.ros.msgs import QOS
    topics = ['/b/joint_states', '/b/imu', '/b/effort_command']
    with ros_domain() as dom, tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / 'bag'
        env = dict(os.environ)
        proc = subprocess.Popen(node_command('bag_recorder') + [
            '--ros-args', '-p', f'output:={bag}', '-p', 'topics:=[' + ','.join(f"'{t}'" for t in topics) + ']'],
            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        ctx = Context()
        rclpy.init(context=ctx, domain_id=dom)
        try:
            node = rclpy.create_node('bench_pub', context=ctx)
            pubs = [node.create_publisher(JointState, topics[0], QOS), node.create_publisher(Imu, topics[1], QOS),
                    node.create_publisher(JointState, topics[2], QOS)]
            end = time.monotonic() + 30
            while any(p.get_subscription_count() < 1 for p in pubs) and time.monotonic() < end:
                time.sleep(0.05)
            time.sleep(0.5)
            js, imu, eff = JointState(), Imu(), JointState()
            js.name = [f'q{i}' for i in range(8)]
            eff.name = [f'u{i}' for i in range(4)]
            n = int(seconds * rate_hz)
            period = 1.0 / rate_hz
            t0 = time.monotonic()
            late = 0
            for k in range(n):
                due = t0 + k * period
                d = due - time.monotonic()
                if d > 0:
                    time.sleep(d)
                elif d < -0.01:
                    late += 1
                for m in (js, imu, eff):
                    m.header.stamp.sec, m.header.stamp.nanosec = k // 1000, (k % 1000) * 1_000_000
                js.position = [0.001 * k] * 8
                js.velocity = [0.0] * 8
                eff.effort = [float(k)] * 4
                imu.linear_acceleration.z = 9.81 + 0.1 * np.sin(k * 0.05)
                pubs[0].publish(js)
                pubs[1].publish(imu)
                pubs[2].publish(eff)
            pub_wall = time.monotonic() - t0
            time.sleep(1.0)
        finally:
            rclpy.shutdown(context=ctx)
        proc.send_signal(signal.SIGINT)
        out = proc.communicate(timeout=30)[0]
        r = BagReader(bag)
        counts = {t: r.topics[t].message_count if t in r.topics else 0 for t in topics}
        return {'rate_hz_per_topic': rate_hz, 'topics': len(topics), 'sent_per_topic': n,
                'publish_wall_s': round(pub_wall, 3), 'achieved_rate_hz': round(n / pub_wall, 1),
                'late_publishes': late, 'recorded': counts,
                'missing_total': int(sum(n - c for c in counts.values())),
                'recorder_reported_drops': 'DROPPED' in out or 'LOST' in out,
                'recorder_exit_code': proc.returncode}


def _reading_bag(tmp, n_msgs):
    from admt_ros.bag.cdr import codec_for
    from admt_ros.bag.writer import BagWriter
    d = Path(tmp) / 'bag'
    c = codec_for('sensor_msgs/msg/JointState')
    w = BagWriter(d, compression='zstd')
    w.add_topic('/r/joint_states', 'sensor_msgs/msg/JointState')
    for k in range(n_msgs):
        w.write('/r/joint_states', c.encode({'header': {'stamp': {'sec': k // 1000, 'nanosec': k % 1000}},
                                             'name': [f'q{i}' for i in range(8)], 'position': [0.1 * k] * 8,
                                             'velocity': [0.0] * 8, 'effort': [1.0] * 8}), k * 1000)
    w.close()
    return d


def reading_readers(d: Path) -> dict:
    """name -> function(on_first) reading every message of the bag at ``d``; each calls
    ``on_first()`` when it holds its first message (open + index + first chunk = start-up)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    from admt_ros.bag.reader import BagReader
    f = next(d.glob('*.mcap'))

    def count(it, on_first):
        n = 0
        for _ in it:
            if not n:
                on_first()
            n += 1
        return n

    def mcap_raw(on_first):
        with open(f, 'rb') as fh:
            return count(make_reader(fh).iter_messages(), on_first)

    def mcap_ros2_decoded(on_first):
        with open(f, 'rb') as fh:
            return count(make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages(), on_first)

    def rosbags_raw(on_first):
        with Reader(d) as r:
            return count(r.messages(), on_first)

    def rosbags_decoded(on_first):
        with Reader(d) as r:
            ts = get_typestore(Stores.EMPTY)
            for c in r.connections:
                ts.register(get_types_from_msg(c.msgdef.data, c.msgtype))
            des = ts.deserialize_cdr
            return count((des(raw, c.msgtype) for c, _, raw in r.messages()), on_first)

    def ours_raw(on_first):
        return count(BagReader(d).messages(), on_first)

    def ours_decoded(on_first):
        return count(BagReader(d).decoded(), on_first)

    def ours_raw_verified(on_first):
        """bag info's path: scan every chunk (CRC, counts) first, then read."""
        return count(BagReader(d, verify=True).messages(), on_first)

    def ours_series(on_first):
        from admt_ros.analysis.tracking import SeriesStore
        on_first()
        s = SeriesStore.from_reader(BagReader(d))
        return len(s.series['/r/joint_states'])

    return {'mcap_raw': mcap_raw, 'rosbags_raw': rosbags_raw, 'ours_raw': ours_raw,
            'ours_raw_verified': ours_raw_verified,
            'mcap_ros2_decoded': mcap_ros2_decoded, 'rosbags_decoded': rosbags_decoded,
            'ours_decoded': ours_decoded, 'ours_series': ours_series}


def bench_reading(n_msgs: int, repeats: int = 5) -> dict:
    """Every reader reads the same bag ``repeats`` times, interleaved (round k runs all of
    them, in an order rotated by k), best of N. Per reader: ``msgs_per_s`` (whole read,
    open included), ``startup_ms`` (until the first message) and ``steady_msgs_per_s``
    (first to last message). Ratios come from the same run."""
    with tempfile.TemporaryDirectory() as tmp:
        d = _reading_bag(tmp, n_msgs)
        readers = reading_readers(d)
        names = list(readers)
        best = {k: (1e9, 1e9) for k in names}          # (total s, startup s)
        for k in range(repeats):
            for name in names[k % len(names):] + names[:k % len(names)]:
                first = []
                t0 = time.perf_counter()
                n = readers[name](lambda: first.append(time.perf_counter()))
                t1 = time.perf_counter()
                if n != n_msgs:
                    raise RuntimeError(f'{name} read {n} of {n_msgs} messages')
                tot, st = best[name]
                best[name] = (min(tot, t1 - t0), min(st, first[0] - t0))
        res = {'messages': n_msgs, 'repeats': repeats, 'compression': 'zstd'}
        for name in names:
            tot, st = best[name]
            res[name] = {'msgs_per_s': round(n_msgs / tot), 'startup_ms': round(st * 1e3, 2),
                         'steady_msgs_per_s': round((n_msgs - 1) / max(tot - st, 1e-9))}

        def ratio(a, b):
            return round(res[a]['msgs_per_s'] / res[b]['msgs_per_s'], 3)
        res['ratio_raw_vs_mcap'] = ratio('ours_raw', 'mcap_raw')
        res['ratio_raw_vs_rosbags'] = ratio('ours_raw', 'rosbags_raw')
        res['ratio_decoded_vs_rosbags'] = ratio('ours_decoded', 'rosbags_decoded')
        res['ratio_decoded_vs_mcap_ros2'] = ratio('ours_decoded', 'mcap_ros2_decoded')
        return res


def bench_writing(n: int, repeats: int) -> dict:
    import io

    from mcap.writer import Writer

    from admt_ros.bag import writer as wmod

    def one(ours: bool):
        buf = io.BytesIO()
        w = Writer(buf, chunk_size=1 << 62)
        if ours:
            wmod._fast_chunks(w)
        w.start(profile='ros2', library='bench')
        sid = w.register_schema('sensor_msgs/msg/JointState', 'ros2msg', b'')
        ch = [w.register_channel(f'/t{i}', 'cdr', sid) for i in range(6)]
        data = bytes(316)                     # an 8-joint JointState
        t0 = time.perf_counter()
        for k in range(n):
            w.add_message(ch[k % 6], log_time=1000 + k, data=data, publish_time=1000 + k, sequence=k)
        t1 = time.perf_counter()
        w.flush()
        t2 = time.perf_counter()
        w.finish()
        return buf.getvalue(), (t1 - t0) / n * 1e6, (t2 - t1) * 1e3
    best = {'mcap': [1e9, 1e9], 'ours': [1e9, 1e9]}
    files = {}
    for _ in range(repeats):
        for side in ('mcap', 'ours'):
            b, per, end = one(side == 'ours')
            files[side] = b
            best[side] = [min(best[side][0], per), min(best[side][1], end)]
    return {'messages_per_chunk': n, **{f'{k}_us_per_message': round(v[0], 3) for k, v in best.items()},
            **{f'{k}_ms_per_chunk_end': round(v[1], 3) for k, v in best.items()},
            'same_bytes': files['mcap'] == files['ours']}


def bench_sperling() -> dict:
    from admt_ros.analysis.sperling import sperling
    fs = 500.0
    x = np.random.default_rng(0).standard_normal(int(3600 * fs)) * 0.2
    out = {'samples': x.size}
    for method in ('spectral', 'psd'):
        best = 1e9
        for _ in range(3):
            t0 = time.perf_counter()
            sperling(x, fs, 'vertical', method=method, window_s=5.0)
            best = min(best, time.perf_counter() - t0)
        out[f'{method}_seconds_one_hour_500hz'] = round(best, 4)
        out[f'{method}_samples_per_s'] = round(x.size / best)
    out['goal_one_hour_under_1s'] = bool(out['spectral_seconds_one_hour_500hz'] < 1.0)
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument('--seconds', type=float, default=3.0)
    ap.add_argument('--messages', type=int, default=30000)
    ap.add_argument('--repeats', type=int, default=5, help='best of N for the readers')
    ap.add_argument('--chunk-messages', type=int, default=3000, help='writing: messages per chunk')
    ap.add_argument('--only', choices=['sperling', 'reading', 'recording', 'writing'], action='append',
                    help='run only these parts (repeatable; default all)')
    a = ap.parse_args()
    parts = {'sperling': bench_sperling, 'reading': lambda: bench_reading(a.messages, a.repeats),
             'writing': lambda: bench_writing(a.chunk_messages, a.repeats),
             'recording': lambda: bench_recording(a.seconds)}
    out = {'load_avg_1min_at_start': round(os.getloadavg()[0], 2)}
    for k, fn in parts.items():
        if not a.only or k in a.only:
            out[k] = fn()
    out['load_avg_1min_at_end'] = round(os.getloadavg()[0], 2)
    print(json.dumps(out))


if __name__ == '__main__':
    main()
