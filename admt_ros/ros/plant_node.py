"""Generic plant node: wraps any registered PlantModel (docs/conventions.md).

lockstep: publish the state at t_k, wait for the effort command stamped t_k, step, repeat.
realtime: step on a wall timer at real_time_factor, holding the last valid command.
"""
from __future__ import annotations

import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from visualization_msgs.msg import MarkerArray

from ..core import registry
from ..core.interfaces import ModelError
from ..core.node_params import PLANT_NODE_PARAMS
from ..core.params import validate
from ..core.sim import dt_to_ns
from . import msgs
from .node_util import Throttle, declare, kind_main



class PlantNode(Node):
    def __init__(self, kind: str, node_name: str | None = None, namespace: str | None = None, **node_kw):
        name = node_name or f'{kind}_plant'
        super().__init__(name, namespace=namespace if namespace is not None else f'/{kind}', **node_kw)
        cls = registry.plant_class(kind)
        self.cfg = validate(PLANT_NODE_PARAMS, declare(self, PLANT_NODE_PARAMS), where=name)
        self.model = cls(**declare(self, cls.PARAMS))
        self.kind = kind
        m = self.model
        self.dt_ns = dt_to_ns(self.cfg['dt'] or m.default_dt)
        self.dt = self.dt_ns * 1e-9
        if hasattr(m, 'check_dt'):  # optional model hook: refuse a dt it cannot use at start-up (train)
            m.check_dt(self.dt)
        dur = self.cfg['duration']
        self.n_steps = int(round(dur * 1e9 / self.dt_ns)) if dur > 0 else None
        self.lockstep = self.cfg['time_mode'] == 'lockstep'
        self.wait_cmd = self.cfg['wait_for_command'] and len(m.input_names) > 0
        self.field = getattr(m, 'command_field', 'effort')

        self.x = np.array(m.initial_state(), float)
        self.k = 0
        self.u = np.zeros(len(m.input_names))        # held command (applied over the next step)
        self.u_applied = np.zeros(len(m.input_names))  # command applied over the last step
        self.finished = False
        self.exit_code = 0
        self.error = None
        self.started = False
        self.counts = {'rejected_commands': 0, 'stale_commands': 0, 'resends': 0, 'steps': 0}
        self._warn = Throttle(2.0)
        self._last_cmd_wall = None
        self._timed_out = False
        self._progress_wall = time.monotonic()
        self._name_map = {}

        qos = msgs.QOS
        self.pub_js = self.create_publisher(JointState, 'joint_states', qos)
        self.js = msgs.JointStateFiller(m.joint_names)
        x0_outputs = m.outputs(0.0, self.x)
        self.out_pubs = {}
        for oname, o in x0_outputs.items():
            self.out_pubs[oname] = (self.create_publisher(msgs.OUTPUT_TYPES[o.kind], oname, qos), msgs.OutputFiller(o))
        self.pub_markers = self.create_publisher(MarkerArray, 'markers', qos)
        self.pub_clock = self.create_publisher(Clock, '/clock', qos) if self.cfg['publish_clock'] else None
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', qos)
        self.sub_cmd = self.create_subscription(JointState, 'effort_command', self._on_command, qos) if m.input_names else None
        mp = self.cfg['marker_period']
        self._marker_every = max(1, int(round(mp * 1e9 / self.dt_ns))) if mp > 0 else 0
        dp = self.cfg['diagnostics_period']
        self._diag_every = max(1, int(round(dp * 1e9 / self.dt_ns))) if dp > 0 else 0
        self._start_timer = self.create_timer(0.02, self._try_start)
        self._resend_timer = None
        self._step_timer = None
        self._waits_logged = time.monotonic()

    # ------------------------------------------------------------------ start-up
    def _ready(self) -> bool:
        need = self.cfg['wait_for_subscribers']
        if self.pub_js.get_subscription_count() < need:
            return False
        rec = self.cfg['wait_for_recorders']
        others = [p for p, _ in self.out_pubs.values()] + [self.pub_markers, self.pub_diag]
        if self.pub_clock is not None:
            others.append(self.pub_clock)
        if rec and any(p.get_subscription_count() < rec for p in others):
            return False
        if self.lockstep and self.wait_cmd and self.sub_cmd.get_publisher_count() < 1:
            return False
        return True

    def _try_start(self):
        if not self._ready():
            if time.monotonic() - self._waits_logged > 5.0:
                self._waits_logged = time.monotonic()
                self.get_logger().info(
                    f'waiting: joint_states subscribers {self.pub_js.get_subscription_count()}/'
                    f"{self.cfg['wait_for_subscribers']}, effort_command publishers "
                    f'{self.sub_cmd.get_publisher_count() if self.sub_cmd else 0}')
            return
        self._start_timer.cancel()
        self.started = True
        self._t_start_wall = time.monotonic()
        self._publish_state()
        if self.finished:
            return
        if self.lockstep and self.wait_cmd:
            self._resend_timer = self.create_timer(self.cfg['lockstep_resend'], self._maybe_resend)
        elif self.lockstep:
            self._step_timer = self.create_timer(0.0005, self._free_run)
        else:
            self._last_cmd_wall = time.monotonic()
            self._step_timer = self.create_timer(self.dt / self.cfg['real_time_factor'], self._realtime_tick)

    # ------------------------------------------------------------------ time
    @property
    def t_ns(self) -> int:
        return self.k * self.dt_ns

    # ------------------------------------------------------------------ publishing
    def _publish_state(self):
        m = self.model
        t_ns = self.t_ns
        t = t_ns * 1e-9
        q, qd = m.measure(self.x)
        eff = m.joint_efforts(t, self.x, self.u_applied)
        if not msgs.all_finite(q, qd, eff):
            return self._fail(f't={t:.6f}s: non-finite state; stopped (nothing published)')
        outs = m.outputs(t, self.x)
        for oname, o in outs.items():
            if not msgs.all_finite(o.values):
                return self._fail(f't={t:.6f}s: non-finite output {oname!r}; stopped (nothing published)')
        self.pub_js.publish(self.js.fill(t_ns, q, qd, eff))
        for oname, o in outs.items():
            pub, filler = self.out_pubs[oname]
            pub.publish(filler.fill(t_ns, o))
        if self._marker_every and self.k % self._marker_every == 0:
            self.pub_markers.publish(msgs.marker_array(m.markers(t, self.x), t_ns))
        if self.pub_clock is not None:
            self.pub_clock.publish(msgs.clock_msg(t_ns))
        if self._diag_every and self.k % self._diag_every == 0:
            self._diagnostics(DiagnosticStatus.OK, 'running')
        if self.n_steps is not None and self.k >= self.n_steps:
            self._finish()

    def _diagnostics(self, level, message):
        vals = dict(self.counts)
        vals['t'] = self.t_ns * 1e-9
        if self.started:
            wall = time.monotonic() - self._t_start_wall
            vals['wall_s'] = wall
            vals['steps_per_wall_s'] = self.counts['steps'] / wall if wall > 0 else 0.0
        try:
            vals.update(self.model.diagnostics(self.t_ns * 1e-9, self.x))
        except Exception:  # noqa: BLE001  diagnostics must never stop the plant
            pass
        self.pub_diag.publish(msgs.diagnostic_array(self.t_ns, f'{self.get_name()}: {self.kind} plant',
                                                    self.get_fully_qualified_name(), level, message, vals))

    def _finish(self):
        self.finished = True
        self._diagnostics(DiagnosticStatus.OK, 'finished')
        for tmr in (self._resend_timer, self._step_timer):
            if tmr is not None:
                tmr.cancel()
        if not self.cfg['exit_on_end']:
            self.finished = False  # keep spinning; no more steps
            self._halted = True

    def _fail(self, text):
        self.error = text
        self.get_logger().error(text)
        self._diagnostics(DiagnosticStatus.ERROR, text)
        self.exit_code = 3
        self.finished = True
        for tmr in (self._resend_timer, self._step_timer):
            if tmr is not None:
                tmr.cancel()

    # ------------------------------------------------------------------ stepping
    def _advance(self, u):
        t = self.t_ns * 1e-9
        try:
            self.x = self.model.step(t, self.x, u, self.dt)
        except ModelError as exc:
            return self._fail(f't={t:.6f}s: {exc}')
        self.u_applied = u
        self.k += 1
        self.counts['steps'] += 1
        self._progress_wall = time.monotonic()
        self._publish_state()

    def _parse_command(self, msg):
        """The command vector in input_names order, or None (rejected, counted, warned)."""
        names = tuple(msg.name)
        idx = self._name_map.get(names)
        if idx is None:
            want = self.model.input_names
            if sorted(names) != sorted(want):
                return self._reject(f'effort_command names {list(names)} do not match {list(want)}')
            idx = np.array([names.index(n) for n in want])
            self._name_map[names] = idx
        vals = getattr(msg, self.field)
        if len(vals) != len(names):
            return self._reject(f'effort_command has {len(vals)} {self.field} values for {len(names)} names')
        u = msgs.as_array(vals)[idx]
        if not np.all(np.isfinite(u)):
            return self._reject('effort_command has non-finite values')
        return u.copy()

    def _reject(self, text):
        self.counts['rejected_commands'] += 1
        if self._warn():
            self.get_logger().warning(f"{text}; rejected ({self.counts['rejected_commands']} so far)")
        return None

    def _on_command(self, msg):
        if self.finished or getattr(self, '_halted', False):
            return
        u = self._parse_command(msg)
        if u is None:
            return
        if self.lockstep and self.wait_cmd:
            if not self.started or msgs.stamp_ns(msg.header.stamp) != self.t_ns:
                self.counts['stale_commands'] += 1
                return
            self.u = u
            self._advance(u)
        else:
            self.u = u
            self._last_cmd_wall = time.monotonic()
            self._timed_out = False

    def _maybe_resend(self):
        if self.finished:
            return
        if time.monotonic() - self._progress_wall >= self.cfg['lockstep_resend']:
            self.counts['resends'] += 1
            self._publish_state()

    def _free_run(self):
        end = time.monotonic() + 0.005
        while not self.finished and not getattr(self, '_halted', False) and time.monotonic() < end:
            self._advance(self.u)

    def _realtime_tick(self):
        if self.finished or getattr(self, '_halted', False):
            return
        u = self.u
        if self.wait_cmd and self.cfg['command_timeout'] > 0 and \
                time.monotonic() - self._last_cmd_wall > self.cfg['command_timeout']:
            if not self._timed_out:
                self._timed_out = True
                self.get_logger().warning(f"no valid effort_command for {self.cfg['command_timeout']} s: applying zero effort")
            u = np.zeros_like(self.u)
        self._advance(u)


def main(kind: str, argv=None) -> int:
    return kind_main(kind, 'plant', registry.plant_class, PlantNode, argv)
