"""``analysis_node``: live tracking / Sperling metrics (the same code as ``admt-ros analyze``).

Subscribes to ``topics`` (empty: every JointState / JointTrajectory / PointStamped /
PoseStamped / Imu topic it discovers), accumulates them in an
``admt_ros.analysis.tracking.SeriesStore`` and every ``period`` seconds (wall) publishes the
current report on /diagnostics (diagnostic_msgs/DiagnosticArray, one status per tracking
signal and per Sperling axis, values as key/value strings). On shutdown (``close()``,
SIGINT/SIGTERM) the final report is written to ``report`` (JSON) and ``markdown``.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node

from ..analysis.report import Options, build_report, to_json, to_markdown
from ..analysis.tracking import SUPPORTED, SeriesStore
from ..core.params import Param, validate
from .caller_log import CallerLogging
from .recorder import declare_params

PARAMS = (
    Param('topics', [], 'topics to analyse (empty: every supported topic discovered)', '', 'str_array'),
    Param('period', 1.0, 'wall time between /diagnostics reports (0: only at the end)', 's', 'float', min=0.0),
    Param('report', '', 'write the final JSON report here on shutdown', '', 'str'),
    Param('markdown', '', 'write the final Markdown report here on shutdown', '', 'str'),
    Param('sperling_method', 'spectral', 'Sperling evaluation', '', 'str', choices=('spectral', 'psd')),
    Param('window', 5.0, 'Sperling window length (0: whole record only)', 's', 'float', min=0.0),
    Param('discovery_period', 0.2, 'how often the graph is checked for new topics', 's', 'float', min=0.01),
)


class AnalysisNode(CallerLogging, Node):
    def __init__(self, node_name: str = 'analysis_node', **node_kw):
        overrides = {k: node_kw.pop(k) for k in list(node_kw) if k in {p.name for p in PARAMS}}
        super().__init__(node_name, **node_kw)
        cfg = validate(PARAMS, declare_params(self, PARAMS), where=node_name)
        cfg.update(overrides)
        self.cfg = validate(PARAMS, cfg, where=node_name)
        self.opt = Options(sperling_method=self.cfg['sperling_method'],
                           sperling_window_s=self.cfg['window'])
        self.store = SeriesStore()
        self.subs = {}
        self.received = 0
        self.last_report = None
        self.closed = False
        self.pub = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self._disc = self.create_timer(self.cfg['discovery_period'], self._discover)
        if self.cfg['period'] > 0:
            self._tick = self.create_timer(self.cfg['period'], self.publish_report)
        self._discover()

    def _discover(self):
        want = set(self.cfg['topics'])
        from .msgs import QOS, message_class
        for name, types in self.get_topic_names_and_types():
            if name in self.subs or (want and name not in want):
                continue
            ty = types[0]
            if ty not in SUPPORTED:
                continue
            cls = message_class(ty)
            self.subs[name] = self.create_subscription(cls, name, self._cb(name, ty), QOS)

    def _cb(self, topic, ty):
        store = self.store

        def cb(msg):
            store.add(topic, ty, msg)
            self.received += 1
        return cb

    def report(self) -> dict:
        return build_report(self.store, self.opt, bag='live')

    def publish_report(self):
        if not self.store.series:
            return None
        rep = self.report()
        self.last_report = rep
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        for e in rep['tracking']:
            st = DiagnosticStatus(level=DiagnosticStatus.OK,
                                  name=f'analysis: tracking {e["topic"]} {e["signal"]}'
                                  + (f' [{e["unit"]}]' if e['signal'] == '*' and e.get('unit') else ''),
                                  hardware_id=e['reference_topic'])
            st.values = [KeyValue(key=k, value=f'{e[k]:.9g}') for k in ('mse', 'rms', 'max_abs', 'settling_time')]
            st.values.append(KeyValue(key='n_samples', value=str(e['n_samples'])))
            arr.status.append(st)
        for e in rep['sperling']:
            st = DiagnosticStatus(level=DiagnosticStatus.OK,
                                  name=f'analysis: sperling {e["topic"]} {e["axis"]}',
                                  message=f'{e["quality_label"]} / {e["comfort_label"]}')
            st.values = [KeyValue(key='ride_quality', value=f'{e["ride_quality"]:.6g}'),
                         KeyValue(key='ride_comfort', value=f'{e["ride_comfort"]:.6g}')]
            arr.status.append(st)
        for e in rep['effort']:
            st = DiagnosticStatus(level=DiagnosticStatus.OK, name=f'analysis: effort {e["topic"]} {e["signal"]}')
            st.values = [KeyValue(key=k, value=f'{e[k]:.9g}') for k in ('rms', 'peak', 'total_variation')]
            arr.status.append(st)
        if arr.status:
            self.pub.publish(arr)
        return rep

    def close(self):
        if self.closed:
            return self.last_report
        self.closed = True
        rep = self.report()
        self.last_report = rep
        if self.cfg['report']:
            Path(self.cfg['report']).parent.mkdir(parents=True, exist_ok=True)
            Path(self.cfg['report']).write_text(to_json(rep))
        if self.cfg['markdown']:
            Path(self.cfg['markdown']).parent.mkdir(parents=True, exist_ok=True)
            Path(self.cfg['markdown']).write_text(to_markdown(rep))
        return rep


def main(argv=None) -> int:
    from .node_util import run_node
    t0 = time.monotonic()

    def report(n, rc):
        if n.last_report is not None:
            r = n.last_report
            print(f'analysis_node: {n.received} messages in {time.monotonic() - t0:.1f} s, '
                  f'{len(r["tracking"])} tracking and {len(r["sperling"])} Sperling entries'
                  + (f'; report {n.cfg["report"]}' if n.cfg['report'] else ''), flush=True)
        return rc

    return run_node(AnalysisNode, 'analysis_node', argv, after=report, help_sections=[('parameters', PARAMS, '')])


if __name__ == '__main__':
    sys.exit(main())
