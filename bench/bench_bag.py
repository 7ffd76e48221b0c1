"""Bag / analysis benchmarks. Prints ONE JSON object.

* recording: the ``bag_recorder`` console script records three topics published at 1 kHz
  by this process for ``--seconds``; sent vs recorded counts, drops reported by the recorder.
* reading: messages/s of the analysis reader (admt_ros.bag.reader, raw and CDR-decoded) beside
  the plain mcap reader (raw) and mcap + mcap_ros2 (decoded) on the same bag, with ratios.
* sperling: samples/s of admt_ros.analysis.sperling.sperling on one hour of 500 Hz data
  (ride quality + comfort, whole record + 5 s windows), spectral and psd methods.

    .venv/bin/python bench/bench_bag.py [--seconds 3] [--messages 30000]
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


def bench_reading(n_msgs: int) -> dict:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from admt_ros.bag.cdr import codec_for
    from admt_ros.bag.reader import BagReader
    from admt_ros.bag.writer import BagWriter
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp) / 'bag'
        c = codec_for('sensor_msgs/msg/JointState')
        w = BagWriter(d, compression='zstd')
        w.add_topic('/r/joint_states', 'sensor_msgs/msg/JointState')
        for k in range(n_msgs):
            w.write('/r/joint_states', c.encode({'header': {'stamp': {'sec': k // 1000, 'nanosec': k % 1000}},
                                                 'name': [f'q{i}' for i in range(8)], 'position': [0.1 * k] * 8,
                                                 'velocity': [0.0] * 8, 'effort': [1.0] * 8}), k * 1000)
        w.close()
        f = d / 'bag_0.mcap'

        def timed(fn):
            t0 = time.perf_counter()
            n = fn()
            return n / (time.perf_counter() - t0)

        def mcap_raw():
            with open(f, 'rb') as fh:
                return sum(1 for _ in make_reader(fh).iter_messages())

        def mcap_decoded():
            with open(f, 'rb') as fh:
                return sum(1 for _ in make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages())

        def ours_raw():
            return sum(1 for _ in BagReader(d).messages())

        def ours_decoded():
            return sum(1 for _ in BagReader(d).decoded())

        def ours_series():
            from admt_ros.analysis.tracking import SeriesStore
            s = SeriesStore.from_reader(BagReader(d))
            return len(s.series['/r/joint_states'])

        res = {k: round(timed(fn)) for k, fn in (('mcap_raw_msgs_per_s', mcap_raw),
                                                 ('mcap_ros2_decoded_msgs_per_s', mcap_decoded),
                                                 ('analysis_reader_raw_msgs_per_s', ours_raw),
                                                 ('analysis_reader_decoded_msgs_per_s', ours_decoded),
                                                 ('analysis_series_msgs_per_s', ours_series))}
        res['messages'] = n_msgs
        res['ratio_raw_vs_mcap'] = round(res['analysis_reader_raw_msgs_per_s'] / res['mcap_raw_msgs_per_s'], 3)
        res['ratio_decoded_vs_mcap_ros2'] = round(
            res['analysis_reader_decoded_msgs_per_s'] / res['mcap_ros2_decoded_msgs_per_s'], 3)
        return res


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
    a = ap.parse_args()
    out = {'sperling': bench_sperling(), 'reading': bench_reading(a.messages),
           'recording': bench_recording(a.seconds)}
    print(json.dumps(out))


if __name__ == '__main__':
    main()
