"""Generic plant node: wraps any registered PlantModel (docs/conventions.md, "The plant node").

Start-up handshake: wait for the subscribers the harness asked for and, when it waits for
commands, for a publisher of effort_command. One whose ``~/ready`` (std_srvs/Trigger) answers
success with its own name is bound (the fast path: its commands decode at fixed offsets and, in
lockstep, answer the state they are stamped with); so is, once discovery has settled, one without
``~/ready`` that subscribes joint_states (a controller of another package). A publisher that is
neither (``ros2 topic pub``, a joystick node) starts the plant unbound: then every publisher's
command is accepted and counted per publisher (its header.frame_id), in realtime as the latest
command, in lockstep stepping the plant once each (docs/conventions.md, "Commands"). Then publish
the state at t = 0 once.

While bound, every other publisher of effort_command (by GID: the bound controller's is taken
from the graph at binding) is named once (WARN, /diagnostics). A command under the name of a
controller bound by the handshake that it never sends (a second answer to a state, or an older stamp:
:class:`~admt_ros.ros.stepping.AnswerWatch`) while another publisher is matched is an
impersonator's: the plant stops with one ERROR line and exit status ``IMPERSONATED_EXIT`` (7).

lockstep: each state t_k is published once; the bound controller's command stamped t_k steps
the plant to t_{k+1}. realtime: step k runs at wall start + k dt / real_time_factor with the
latest command. With a bound controller the step waits, up to ``command_wait`` periods from
the publication of the state t_{k-1}, for the command answering it: a controller that falls
behind slows the plant (late steps, counted and reported) instead of steering it with ever
older commands; a step that gives up waiting applies the older command and counts it
(``held_commands``). Late steps are counted and reported. Services ``~/reset``, ``~/pause``,
``~/step`` drive the simulation from outside in both modes.

The time modes themselves (when to step, with which command, what counts as late or held)
are the pure :class:`~admt_ros.ros.stepping.Stepper`; this node is its adapter: it feeds it
commands, timers and service calls, and steps the model, publishes and logs when it says so.
"""
from __future__ import annotations

import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool, Trigger
from visualization_msgs.msg import MarkerArray

from ..core import registry
from ..core.graph import endpoint_fqn, node_named
from ..core.interfaces import ModelError
from ..core.node_params import PLANT_NODE_PARAMS, PLANT_RUNTIME
from ..core.params import ParameterError, coerce, validate
from ..core.sim import dt_to_ns
from ..core.timeline import mark
from . import msgs
from .caller_log import CallerLogging
from .node_util import (JitNotice, NameGuard, Throttle, close_tap, declare, emit, kind_main, params_result,
                        prewarm_plant, refuse_undeclared)
from .stepping import (COUNTS, IMPERSONATED_EXIT, REALTIME_GRACE_S, AnswerWatch, Stepper,  # noqa: F401
                       gid_hex)  # (REALTIME_GRACE_S: re-exported)
#: the start-up checks' period [s]: for the first START_FAST_S of the wait, then after
START_POLL_S = (0.01, 0.05)
START_FAST_S = 3.0
#: wall time a publisher of effort_command without ~/ready is given to match before it is bound
BIND_SETTLE_S = 0.5
#: wall time a publisher that is no controller (no ~/ready, no joint_states subscription, not an
#: announced admt_ros node) is given before the plant starts unbound, driven by any publisher
UNBOUND_SETTLE_S = 1.0
SIM_TIME_REFUSAL = ('a plant is the clock: it publishes /clock from its own simulation time, so it cannot wait for '
                    'one; leave use_sim_time false on plants (set it on the nodes that follow the plant)')


class PlantNode(CallerLogging, Node):
    def __init__(self, kind: str, node_name: str | None = None, namespace: str | None = None, **node_kw):
        name = node_name or f'{kind}_plant'
        super().__init__(name, namespace=namespace if namespace is not None else f'/{kind}', **node_kw)
        self._guard = NameGuard(self, self._refuse)   # first: see NameGuard.configure
        if self.get_parameter('use_sim_time').value:
            raise ParameterError('use_sim_time', SIM_TIME_REFUSAL)
        cls = registry.plant_class(kind)
        jit = JitNotice(self.get_logger()).begin()      # before the model: its constructor may compile
        raw = declare(self, [p for p in PLANT_NODE_PARAMS if p.name not in PLANT_RUNTIME], read_only=True)
        raw.update(declare(self, [p for p in PLANT_NODE_PARAMS if p.name in PLANT_RUNTIME], read_only=False))
        self.cfg = validate(PLANT_NODE_PARAMS, raw, where=name)
        self.model = cls(**declare(self, cls.PARAMS, read_only=True))
        refuse_undeclared(self, name)
        self.kind = kind
        m = self.model
        self.dt_ns = dt_to_ns(self.cfg['dt'] or m.default_dt)
        self.dt = self.dt_ns * 1e-9
        if hasattr(m, 'check_dt'):  # optional model hook: refuse a dt it cannot use at start-up (train)
            m.check_dt(self.dt)
        dur = self.cfg['duration']
        self.n_steps = int(round(dur * 1e9 / self.dt_ns)) if dur > 0 else None
        self.lockstep = self.cfg['time_mode'] == 'lockstep'
        # run_node asks for it (ros/scheduling.py); lockstep steps as fast as it can: never FIFO
        self.thread_priority = 0 if self.lockstep else self.cfg['thread_priority']
        self.scheduling = None
        nu = len(m.input_names)
        self.wait_cmd = self.cfg['wait_for_command'] and nu > 0 and m.needs_command
        self.field = getattr(m, 'command_field', 'effort')
        self.command_names = tuple(m.command_names())
        self._alias = {}
        for i, (c, n) in enumerate(zip(self.command_names, m.input_names)):
            self._alias[c] = i
            self._alias[n] = i          # the input names stay accepted (docs/conventions.md)

        self.x0 = np.array(m.initial_state(), float)
        self.x = self.x0.copy()
        q0, qd0 = m.measure(self.x)
        e0 = m.joint_efforts(0.0, self.x, np.zeros(nu))
        self.js_codec = msgs.JointStateCodec(m.joint_names, '', (len(q0), len(qd0), len(e0)))
        self._js_views = self.js_codec.views
        self._js_of = None                  # the state whose arrays step_into wrote into the template
        try:    # warm up (compiled kernels load on first call); the results are discarded
            m.step_into(0.0, self.x0.copy(), np.zeros(nu), self.dt, self.dt, *self._js_views)
            m.outputs(0.0, self.x0)
            m.markers(0.0, self.x0)
            m.diagnostics(0.0, self.x0)
        except ModelError:
            pass
        jit.end()
        self.stepper = Stepper(self.cfg, dt_ns=self.dt_ns, n_inputs=nu, lockstep=self.lockstep,
                               wait_cmd=self.wait_cmd, advance=self._advance, publish=self._publish_state,
                               schedule=self._schedule, event=self._stepper_event)
        self.u_applied = np.zeros(nu)       # command applied over the last step
        self.zero_u = np.zeros(nu)
        self.finished = False               # run_node: leave the spin loop
        self.exit_code = 0
        self.error = None
        self.refusal = None
        self.bound = None                   # fully qualified name of the bound controller
        self._bound_gids = frozenset()      # its effort_command publisher GID(s), from the graph at bind
        self._others = {}                   # GID -> node of every other effort_command publisher seen bound
        self._others_seen = {}              # GID -> wall time first listed (a name the graph lacks waits 1 s)
        self._others_logged = set()
        self.answers = AnswerWatch()        # commands under the bound name that it never sends
        self._check_answers = False         # bound by the handshake: ours, which answer each state once
        self.last_state_t_ns = None         # stamp of the last joint_states published
        self.episode = 0
        self.counts = self.stepper.counts
        self._foreign_senders = {}
        self.unbound = False                # started without a controller: any publisher's command counts
        self._senders = {}                  # unbound: commands accepted per publisher (header.frame_id)
        self.counts['unbound_commands'] = 0
        self.counts['unattributable_commands'] = 0
        self._paused_at = None              # wall time of the last pause (None: not paused)
        self._paused_s = 0.0                # wall time paused since the first step
        self._window = None                 # (wall, steps, paused_s) at the last periodic /diagnostics
        self._closed = False
        self._warn = {k: Throttle(2.0) for k in ('reject', 'foreign', 'late', 'nocmd', 'wait', 'held', 'unattributable')}
        self._faults_logged = set()         # model faults ('fault:' diagnostics) already logged
        self._w_first = self._w_last = None
        self._start_paused = self.cfg['start_paused']
        self._name_map = {}
        self._cands = {}
        self._started_waiting = time.monotonic()
        self._all_matched_since = None

        qos = msgs.QOS
        self.pub_js = self.create_publisher(JointState, 'joint_states', qos)
        self.out_pubs = {}
        for oname, o in m.outputs(0.0, self.x).items():
            self.out_pubs[oname] = (self.create_publisher(msgs.OUTPUT_TYPES[o.kind], oname, qos), msgs.OutputFiller(o))
        self.pub_markers = self.create_publisher(MarkerArray, 'markers', qos)
        self.pub_clock = self.create_publisher(Clock, '/clock', qos) if self.cfg['publish_clock'] else None
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', qos)
        self.sub_cmd = (self.create_subscription(JointState, 'effort_command', self._on_command, qos, raw=True)
                        if nu else None)
        self.published = {p.topic_name: 0 for p in self._out_publishers()}
        self._t_js, self._t_markers, self._t_diag = self.pub_js.topic_name, self.pub_markers.topic_name, \
            self.pub_diag.topic_name
        self._t_clock = self.pub_clock.topic_name if self.pub_clock is not None else None
        self._cmd_codec = None
        mp = self.cfg['marker_period']
        self._marker_every = max(1, int(round(mp * 1e9 / self.dt_ns))) if mp > 0 else 0
        cp = self.cfg['clock_period']
        self._clock_every = max(1, int(round(cp * 1e9 / self.dt_ns))) if cp > 0 else 1
        self._clock_on = False
        self._markers_due = None            # (t, t_ns, x, log time) of a marker step not drawn yet
        self._live = set()
        self._outputs_live = False
        # record.dir: this node writes what it produces on its per-step topics to its own bag
        # (admt_ros.bag.tap), published or not; /diagnostics stays the recorder's
        self._tap = None
        if self.cfg['record.dir']:
            from .node_util import open_tap
            taps = [p for p in self._out_publishers() if p is not self.pub_diag]
            self._tap = open_tap(self, self.cfg['record.dir'], taps)
        self._tap_summary = None

        self.create_service(Trigger, '~/reset', self._srv_reset)
        self.create_service(SetBool, '~/pause', self._srv_pause)
        self.create_service(Trigger, '~/step', self._srv_step)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._guard.configure(self.cfg['name_check_window'])
        self._hello = False
        self._guard_timer = self.create_timer(0.1, self._guard_tick)
        # the start-up checks: every 10 ms for the first START_FAST_S (each stage of the handshake
        # and each subscriber's match is seen one tick later: at 50 ms the ticks were 0.1-0.2 s
        # of a two-node start-up), then every 50 ms for a plant that waits long
        self._start_timer = self.create_timer(START_POLL_S[0], self._try_start)
        self._start_fast_until = time.monotonic() + START_FAST_S
        self._watch_timer = None
        self._diag_timer = None
        self._step_timer = None
        self._polled = False                # run_node's loop keeps the schedule (poll), no step timer

    # ------------------------------------------------------------------ helpers
    def _out_publishers(self):
        pubs = [self.pub_js] + [p for p, _ in self.out_pubs.values()] + [self.pub_markers, self.pub_diag]
        return pubs + ([self.pub_clock] if self.pub_clock is not None else [])

    @property
    def t_ns(self) -> int:
        return self.stepper.t_ns

    @property
    def k(self) -> int:
        return self.stepper.k

    @property
    def state(self) -> str:
        return self.stepper.state

    @property
    def u(self) -> np.ndarray:
        """The held command (applied over the next step)."""
        return self.stepper.u

    def _log_wait(self, text):
        if self._warn['wait']():
            self.get_logger().info(f'waiting for {text}')

    # ------------------------------------------------------------------ start-up
    def _subscribers_ready(self):
        """None when the required subscribers have matched, else what is missing."""
        need = self.cfg['wait_for_subscribers']
        if self.wait_cmd and not self.unbound:
            need = max(need, 1)             # the controller reads joint_states
        n = self.pub_js.get_subscription_count()
        if n < need:
            return f'joint_states subscribers ({n}/{need})'
        rec = self.cfg['wait_for_recorders']
        for p in [p for p, _ in self.out_pubs.values()] + [self.pub_markers] + \
                ([self.pub_clock] if self.pub_clock is not None else []):
            if p.get_subscription_count() < rec:
                return f'{p.topic_name} subscribers ({p.get_subscription_count()}/{rec})'
        nd = self.cfg['wait_for_diagnostics']
        if self.pub_diag.get_subscription_count() < nd:
            return f'/diagnostics subscribers ({self.pub_diag.get_subscription_count()}/{nd})'
        # every joint_states subscription the graph shows should have matched this publisher
        known = len(self.get_subscriptions_info_by_topic(self.pub_js.topic_name))
        now = time.monotonic()
        if n < known:
            self._all_matched_since = None
            if now - self._started_waiting < 2.0 + BIND_SETTLE_S:
                return f'joint_states subscribers to match ({n} of {known} discovered)'
            if self._warn['wait']():
                self.get_logger().warning(f'{known} joint_states subscriptions discovered, {n} matched '
                                          '(incompatible QoS?); starting without them')
        return None

    def _find_controller(self):
        """Bind the controller (see module doc); returns what is missing, or None when bound."""
        topic = self.sub_cmd.topic_name
        infos = self.get_publishers_info_by_topic(topic)
        fqns = sorted({endpoint_fqn(i) for i in infos})
        if not fqns:
            return f'a controller publishing {topic}'
        if self.sub_cmd.get_publisher_count() < 1:
            return f'the {topic} publisher ({", ".join(fqns)}) to match'
        now = time.monotonic()
        settle = BIND_SETTLE_S
        for fqn in fqns:
            c = self._cands.setdefault(fqn, {'seen': now, 'client': None, 'future': None})
            ns, _, nm = fqn.rpartition('/')
            try:
                services = dict(self.get_service_names_and_types_by_node(nm, ns or '/'))
            except Exception:           # noqa: BLE001 - the node left the graph meanwhile
                continue
            if f'{fqn}/ready' in services:
                if c['client'] is None:
                    c['client'] = self.create_client(Trigger, f'{fqn}/ready')
                fut = c['future']
                if fut is not None and fut.done():
                    res = fut.result()
                    c['future'] = None
                    if res is not None and res.success and res.message == fqn:
                        return self._bind(fqn, 'handshake', infos)
                    c['why'] = res.message if res is not None else 'no answer'
                    # asked again at the next start-up tick, not from this answer's callback (that
                    # was a call-and-answer loop with the controller, ~2000 a second, while it waited)
                    c['again'] = now + START_POLL_S[0]
                if c['future'] is None and now >= c.get('again', 0.0) and c['client'].service_is_ready():
                    c['future'] = c['client'].call_async(Trigger.Request())
                    c['future'].add_done_callback(lambda _f: self._try_start())     # the answer: look at once
            elif now - c['seen'] >= settle:
                subs = {endpoint_fqn(i) for i in self.get_subscriptions_info_by_topic(self.pub_js.topic_name)}
                if fqn in subs:
                    return self._bind(fqn, 'none', infos)
                if fqn not in self._guard.announced and now - c['seen'] >= UNBOUND_SETTLE_S:
                    return self._start_unbound(fqns)
        why = '; '.join(f'{f}: {c["why"]}' for f, c in self._cands.items() if c.get('why'))
        return f'a ready controller among {", ".join(fqns)}' + (f' ({why})' if why else '')

    def _bind(self, fqn, how, infos):
        mark(f'plant: bound ({how})')
        self._say_hello()
        self.bound = fqn
        # its publisher's GID, as the graph shows it now: every other GID on the topic is somebody else
        self._bound_gids = frozenset(gid_hex(i.endpoint_gid) for i in infos if endpoint_fqn(i) == fqn)
        # our controllers answer each state once (what AnswerWatch relies on); one of another
        # package, bound without the handshake, may send at its own pace: its stamps are not judged
        self._check_answers = how == 'handshake'
        self.stepper.controller_bound = True
        for c in self._cands.values():
            if c['client'] is not None:
                self.destroy_client(c['client'])
        self._cands = {}
        if how == 'handshake':
            self.get_logger().info(f'bound to controller {fqn} (~/ready handshake; effort_command GID '
                                   f'{", ".join(sorted(self._bound_gids))})')
        else:
            self.get_logger().info(f'bound to {fqn}: it offers no ~/ready, so no handshake was possible; '
                                   f'bound after {BIND_SETTLE_S:g} s of discovery')
        # our controllers name themselves in header.frame_id: decode their commands at fixed offsets
        names = self.command_names
        lengths = {'position': (len(names), 0, 0), 'velocity': (0, len(names), 0)}.get(self.field, (0, 0, len(names)))
        self._cmd_codec = msgs.JointStateCodec(names, fqn, lengths)
        self._cmd_slot = {'position': 1, 'velocity': 2}.get(self.field, 3)
        return None

    def _start_unbound(self, fqns):
        """No controller among the publishers: any publisher's command drives the plant."""
        self._say_hello()
        self.unbound = True
        for c in self._cands.values():
            if c['client'] is not None:
                self.destroy_client(c['client'])
        self._cands = {}
        how = ('each command steps the plant once' if self.lockstep else
               f"the latest command is applied, zero effort after {self.cfg['command_timeout']:g} s without one")
        self.get_logger().info(f'no controller among the publishers of {self.sub_cmd.topic_name} ({", ".join(fqns)}; '
                               f'none offers ~/ready or reads joint_states): starting unbound, commands from any '
                               f'publisher are accepted ({how})')
        return None

    def _startup_line(self):
        pubs = ', '.join(sorted(self.published))
        mode = self.cfg['time_mode'] + (f' (real-time factor {self.cfg["real_time_factor"]:g})' if not self.lockstep else '')
        dur = f'{self.cfg["duration"]:g} s ({self.n_steps} steps)' if self.n_steps else 'unbounded'
        waits = []
        if self.wait_cmd:
            waits.append('a controller on effort_command (~/ready handshake)')
        if self.cfg['wait_for_subscribers']:
            waits.append(f'{self.cfg["wait_for_subscribers"]} joint_states subscribers')
        if self.cfg['wait_for_recorders']:
            waits.append(f'{self.cfg["wait_for_recorders"]} subscribers on every other topic')
        if self.cfg['wait_for_diagnostics']:
            waits.append(f'{self.cfg["wait_for_diagnostics"]} /diagnostics subscribers')
        subs = self.sub_cmd.topic_name + f' (names {", ".join(self.command_names)})' if self.sub_cmd else 'nothing'
        self.get_logger().info(
            f'{self.kind} plant {self.get_fully_qualified_name()}: {mode}, dt {self.dt:g} s, duration {dur}; '
            f'publishes {pubs}; subscribes {subs}; waits for {", ".join(waits) or "nothing"}')

    def _guard_tick(self):
        self._guard.check()
        if self.refusal is not None:
            return
        if self._guard.done:
            self._guard_timer.cancel()
            self._say_hello()

    def _say_hello(self):
        """The start-up line: once the name check passed, or at the start if that comes first."""
        if not self._hello:
            self._hello = True
            self._startup_line()

    def _try_start(self):
        if self.state != 'waiting':
            return
        if self._start_fast_until is not None and time.monotonic() > self._start_fast_until:
            self._start_fast_until = None
            self._start_timer.cancel()
            self._start_timer = self.create_timer(START_POLL_S[1], self._try_start)
        missing = None
        if self.wait_cmd and self.bound is None and not self.unbound:
            missing = self._find_controller()       # first: an unbound start needs no joint_states reader
        if missing is None:
            missing = self._subscribers_ready()
        if missing is not None:
            return self._log_wait(missing) if self._hello else None
        self._start_timer.cancel()
        self._start()

    def _refuse(self, text):
        self.refusal = text
        self.exit_code = 2
        self.stepper.stop()
        self.finished = True
        self._start_timer.cancel()
        self._guard_timer.cancel()
        self._stop_stepping()

    def _start(self):
        self._say_hello()
        self.stepper.start(paused=self._start_paused)
        self._window = (time.monotonic(), self.counts['steps'], 0.0)
        if self._start_paused:
            self._paused_at = time.monotonic()
        self._refresh_live()
        self._watch_timer = self.create_timer(0.1, self._watch)
        if self.cfg['diagnostics_period'] > 0:
            self._diag_timer = self.create_timer(self.cfg['diagnostics_period'], self._periodic_diagnostics)
        self.get_logger().info(f'started at t = 0' + (f' with controller {self.bound}' if self.bound else '')
                               + (' (paused)' if self._start_paused else ''))
        self._diagnostics(DiagnosticStatus.OK, 'started')
        self._publish_state()
        if self.state == 'running':
            self.stepper.run()

    def _drop_step_timer(self):
        if self._step_timer is not None:
            self.destroy_timer(self._step_timer)
            self._step_timer = None

    def _schedule(self, kind):
        """What the stepper needs driven next: a free-run timer (lockstep without a controller),
        the realtime schedule (poll, or a one-period timer for executor loops that do not poll),
        or nothing."""
        self._drop_step_timer()
        if kind == 'free_run':
            self._step_timer = self.create_timer(0.0005, self.stepper.free_run)
        elif kind == 'realtime' and not self._polled:   # an executor loop that does not call poll (tests)
            self._step_timer = self.create_timer(self.stepper.period, self.stepper.tick)

    def _stepper_event(self, name, **info):
        """The stepper's events as log lines and /diagnostics statuses."""
        log = self.get_logger()
        if name == 'held':
            if self._warn['held']():
                log.warning(f't={info["t"]:.3f} s: no answer to this state within {self.cfg["command_wait"]:g} '
                            f'periods: stepping with the older command ({info["held"]} held so far)')
        elif name == 'behind':
            if self._warn['late']():
                log.warning(f't={info["t"]:.3f} s: behind real time ({info["late"]} late steps so far; '
                            'catching up by stepping at once)')
                self._diagnostics(DiagnosticStatus.WARN, 'behind real time')
        elif name == 'zero_effort':
            log.warning(f"no valid effort_command for {info['timeout']:g} s: applying zero effort")
            self._diagnostics(DiagnosticStatus.WARN, 'no command: applying zero effort')
        elif name == 'command_resumed':
            log.info('effort_command resumed')
        elif name == 'start_without_command':
            log.warning(f"no effort_command within {info['timeout']:g} s of the start: "
                        'the real-time schedule starts with zero effort')
            self._diagnostics(DiagnosticStatus.WARN, 'no command: applying zero effort')

    # ------------------------------------------------------------------ publishing
    def _draw_markers(self):
        """The MarkerArray of a marker step (``marker_period``), built after that step's
        joint_states went out: 0.04-0.1 ms of Python (msgs.marker_array_cdr) that does not delay
        the controller's state."""
        due, self._markers_due = self._markers_due, None
        t, t_ns, x, now = due
        # its CDR written directly (msgs.marker_array_cdr: no Marker objects, nothing left for the
        # tap's thread to encode under the GIL); an empty array has no stamp
        data, drawn = msgs.marker_array_cdr(self.model.markers(t, x), t_ns)
        emit(self, self.pub_markers, data, now, t_ns if drawn else now)

    def _publish_state(self):
        if self._markers_due is not None:
            self._draw_markers()
        m = self.model
        k = self.stepper.k
        t_ns = k * self.dt_ns
        t = t_ns * 1e-9
        if self._js_of is self.x:          # the step wrote this state's arrays (_advance: step_into)
            data = self.js_codec.stamped(t_ns)
        else:                              # t = 0, after a reset
            q, qd = m.measure(self.x)
            eff = m.joint_efforts(t, self.x, self.u_applied)
            data = self.js_codec.encode(t_ns, q, qd, eff)
        if not self.js_codec.finite():
            return self._fail(f't={t:.6f}s: non-finite state; stopped (nothing published)')
        tap = self._tap                    # record.dir: every message below also goes to our bag
        now = time.time_ns() if tap is not None else None   # log time = publication time (the recorder's: receipt)
        self.pub_js.publish(data)          # first: the controller computes while we publish the rest
        self.published[self._t_js] += 1
        if k:
            self._c_last = time.process_time()
        if tap is not None:
            tap.put(self._t_js, data, now, t_ns)
        self.last_state_t_ns = t_ns
        live = self._live
        if self._outputs_live or tap is not None:
            outs = m.outputs(t, self.x)
            for oname, o in outs.items():
                if not msgs.finite_vector(o.values.ravel()):
                    return self._fail(f't={t:.6f}s: non-finite output {oname!r}; stopped (nothing more published)')
            for oname, o in outs.items():
                p, filler = self.out_pubs[oname]
                if tap is not None or p in live:
                    emit(self, p, filler.fill(t_ns, o), now, t_ns)
        if self._marker_every and k % self._marker_every == 0 and (tap is not None or self.pub_markers in live):
            # drawn off the step path: when the node next waits (poll), while the controller
            # computes its answer, or at the next step at the latest
            self._markers_due = (t, t_ns, self.x.copy(), now)
        if (self._clock_on or (tap is not None and self.pub_clock is not None)) and k % self._clock_every == 0:
            emit(self, self.pub_clock, msgs.clock_cdr(t_ns), now, t_ns)     # the CDR a raw subscription gets
        if self.n_steps is not None and k >= self.n_steps:
            if self._markers_due is not None:
                self._draw_markers()
            self._finish()

    def stats(self) -> dict:
        """What the final 'finished' status and the end log line report (docs/conventions.md)."""
        c = self.counts
        v = {'steps': c['steps'], 't': self.t_ns * 1e-9, 'episode': self.episode}
        if self._w_first is not None and self._w_last > self._w_first and c['steps'] > 1:
            span = self._w_last - self._w_first
            running = max(span - self._paused_total(self._w_last), 1e-9)    # paused time left out
            v['wall_s'] = span
            v['steps_per_s'] = (c['steps'] - 1) / running
            v['real_time_factor'] = _sig((c['steps'] - 1) * self.dt / running)
            v['first_step_wall'] = self._w_first_epoch
            # the plant process's CPU time per step (all its threads: DDS included), first to last step
            v['cpu_per_step_s'] = (self._c_last - self._c_first) / (c['steps'] - 1)
        if self._w_first is not None:
            # the plant process's CPU time from its start to its first step (imports, kernels,
            # handshake): the start-up's work, less dependent on the machine's load than its wall time
            # (a node in a shared process, the in-process harness: that whole process's CPU)
            v['cpu_to_first_step_s'] = self._c_first
        if not self.lockstep:
            v['max_lateness_s'] = self.stepper.max_late
        v.update((key, c[key]) for key in COUNTS if key != 'steps')     # the stepper's counts
        v['controller'] = self.bound or ('(unbound: any publisher)' if self.unbound else '')
        if self.scheduling is not None:
            v['scheduling'] = self.scheduling.state
        if self.bound is not None:
            v['unattributable_commands'] = c['unattributable_commands']
            if self._others:
                v['other_command_publishers'] = ', '.join(f'{f} (GID {g})' for g, f in sorted(self._others.items()))
        if self.unbound:
            v['unbound_commands'] = c['unbound_commands']
            for who, n in self._senders.items():
                v[f'commands_from:{who}'] = n
        for topic, n in self.published.items():
            v[f'published:{topic}'] = n
        if self._tap is not None:          # what this node wrote to its own bag (record.dir)
            for topic, n in self._tap.counts().items():
                v[f'written:{topic}'] = n
            if self._tap.error:            # a failed write (disk full): in every status from then on
                v['record_error'] = self._tap.error
        return v

    def _diagnostics(self, level, message, extra=None):
        vals = self.stats()
        if extra:
            vals.update(extra)
            for k in [k for k, v in extra.items() if v is None]:
                del vals[k]
        try:
            vals.update(self.model.diagnostics(self.t_ns * 1e-9, self.x))
        except Exception:  # noqa: BLE001  diagnostics must never stop the plant
            pass
        # a model's 'fault:<name>' figures (the train's derailment): WARN (the message, an event
        # name other tools match, stays), the names under 'faults', one log line each
        faults = [k[6:] for k, v in vals.items() if k.startswith('fault:') and v]
        if faults:
            if level == DiagnosticStatus.OK:
                level = DiagnosticStatus.WARN
            vals['faults'] = ', '.join(faults)
            for f in faults:
                if f not in self._faults_logged:
                    self._faults_logged.add(f)
                    self.get_logger().warning(f'plant fault: {f} at t = {self.t_ns * 1e-9:.6g} s '
                                              '(the model\'s diagnostics say so)')
        self.published[self._t_diag] += 1
        vals[f'published:{self._t_diag}'] = self.published[self._t_diag]
        self.pub_diag.publish(msgs.diagnostic_array(self.t_ns, f'{self.get_name()}: {self.kind} plant',
                                                    self.get_fully_qualified_name(), level, message, vals))

    def _paused_total(self, now) -> float:
        """Wall time paused since the first step, up to ``now``."""
        return self._paused_s + (max(0.0, now - self._paused_at) if self._paused_at is not None else 0.0)

    def _windowed_rate(self) -> dict:
        """The real-time factor over the wall time since the last periodic status, paused time left
        out (the final status has the one over the whole run)."""
        now, steps = time.monotonic(), self.counts['steps']
        paused = self._paused_total(now)
        prev, self._window = self._window, (now, steps, paused)
        if prev is None or steps < prev[1]:
            return {}
        running = (now - prev[0]) - (paused - prev[2])
        if running <= 1e-3:
            return {}
        return {'real_time_factor': _sig((steps - prev[1]) * self.dt / running),
                'real_time_factor_window_s': round(now - prev[0], 3)}

    def _periodic_diagnostics(self):
        if self.state == 'done':
            return
        level, text = DiagnosticStatus.OK, self.state
        st = self.stepper
        if st.behind:
            level, text = DiagnosticStatus.WARN, 'behind real time'
        elif st.no_cmd:
            level, text = DiagnosticStatus.WARN, f'no command for {time.monotonic() - st.progress_wall:.1f} s'
        elif self.state == 'running' and st.timed_out():
            level, text = DiagnosticStatus.WARN, 'no command: applying zero effort'
        extra = self._windowed_rate()
        if 'real_time_factor' not in extra:
            extra = {'real_time_factor': None}      # paused all the window: no figure (not the lifetime one)
        self._diagnostics(level, text, extra)

    def _summary(self) -> str:
        s = self.stats()
        c = self.counts
        rate = (f'{s["steps_per_s"]:.0f} steps/s, real-time factor {s["real_time_factor"]:.3g}'
                if 'steps_per_s' in s else 'rate n/a')
        text = (f'{c["steps"]} steps to t = {s["t"]:.6g} s ({s.get("wall_s", 0.0):.3f} s wall, {rate}), '
                f'late steps {c["late_steps"]}' + (f' (worst {1e3 * self.stepper.max_late:.3g} ms late), held commands '
                                                    f'{c["held_commands"]}' if not self.lockstep else '') +
                f', commands rejected {c["rejected_commands"]}, foreign '
                f'{c["foreign_commands"]}, stale {c["stale_commands"]}')
        if not self.lockstep and s.get('scheduling'):
            text += f', scheduling {s["scheduling"]}'
        if self.unbound:
            text += (f', unbound {c["unbound_commands"]} from ' +
                     (', '.join(f'{w} ({n})' for w, n in self._senders.items()) or 'nobody'))
        return text

    def _finish(self):
        self._stop_stepping()
        self._diagnostics(DiagnosticStatus.OK, 'finished')
        self.get_logger().info(f'finished: {self._summary()}')
        if self.cfg['exit_on_end']:
            self.finished = True

    def close(self):
        """run_node, after the loop: a plant stopped before its end (SIGINT/SIGTERM, Ctrl-C in
        ros2 launch) still reports what it did, in a last status and log line. Its own bag
        (record.dir) is closed in every case, with a log line of what it wrote per topic."""
        if self._markers_due is not None and self.error is None:
            self._draw_markers()            # the last marker step's drawing, not drawn yet
        self._close_tap()
        if self._closed or self.refusal is not None or self.error is not None or self.state == 'done':
            return
        self._closed = True
        was = self.state
        self._stop_stepping()
        self._diagnostics(DiagnosticStatus.OK, 'stopped')
        self.get_logger().info(f'stopped ({was}, by SIGINT/SIGTERM) at t = {self.t_ns * 1e-9:.6g} s: {self._summary()}')

    def _close_tap(self):
        return close_tap(self)

    def _fail(self, text, code=3):
        self.error = text
        self._stop_stepping()
        self._diagnostics(DiagnosticStatus.ERROR, text)
        self.exit_code = code
        self.get_logger().error(text)       # the last line the plant prints
        self.finished = True

    def _stop_stepping(self):
        self.stepper.stop()
        for tmr in (self._step_timer, self._watch_timer, self._diag_timer):
            if tmr is not None:
                tmr.cancel()

    # ------------------------------------------------------------------ stepping
    def _advance(self, u) -> bool:
        """The stepper's step: the model from t_k over one period with u (False: failed, stopped)."""
        t_ns = self.t_ns
        t = t_ns * 1e-9
        try:        # the step, and the new state's joint_states arrays written into the message template
            self.x = self._js_of = self.model.step_into(t, self.x, u, self.dt, (t_ns + self.dt_ns) * 1e-9,
                                                        *self._js_views)
        except ModelError as exc:
            self._fail(f't={t:.6f}s: {exc}')
            return False
        now = time.monotonic()
        if self._w_first is None:
            mark('plant: first step')
            self._w_first = now
            self._w_first_epoch = time.time()
            self._c_first = self._c_last = time.process_time()
            # paused time counts from the first step on (a paused start is no part of the run)
            self._paused_s = 0.0
            self._paused_at = now if self._paused_at is not None else None
            self._window = (now, self.counts['steps'], 0.0)
        self._w_last = now             # the CPU clock (a system call) is read after the state is out
        self.u_applied = u
        return True

    def _parse_command(self, msg):
        """The command vector in input order, or None (rejected, counted, warned)."""
        names = tuple(msg.name)
        vals = getattr(msg, self.field)
        nu = len(self.command_names)
        idx = self._name_map.get(names)
        if idx is None:
            if not names:
                if len(vals) != nu:
                    return self._reject(f'effort_command without names has {len(vals)} {self.field} values; '
                                        f'{nu} needed (in the order {", ".join(self.command_names)})')
                idx = np.arange(nu)
            else:
                pos = [self._alias.get(n) for n in names]
                if None in pos or sorted(pos) != list(range(nu)):
                    return self._reject(f'effort_command names {list(names)} do not name each of '
                                        f'{list(self.command_names)} once')
                idx = np.argsort(pos)
            self._name_map[names] = idx
        if len(vals) != len(idx):
            return self._reject(f'effort_command has {len(vals)} {self.field} values for {len(names)} names')
        u = msgs.as_array(vals)[idx]
        if not np.all(np.isfinite(u)):
            return self._reject('effort_command has non-finite values')
        return u.copy()

    def _reject(self, text):
        self.counts['rejected_commands'] += 1
        if self._warn['reject']():
            self.get_logger().warning(f"{text}; rejected ({self.counts['rejected_commands']} so far)")
        return None

    def _foreign(self, sender):
        self.counts['foreign_commands'] += 1
        first = sender not in self._foreign_senders
        self._foreign_senders[sender] = self._foreign_senders.get(sender, 0) + 1
        if self._warn['foreign']() or first:
            who = sender or '(empty frame_id while several publishers are on the topic)'
            self.get_logger().warning(f'effort_command from {who} rejected: this plant is bound to {self.bound} '
                                      f"({self.counts['foreign_commands']} foreign commands so far)")
            if first:
                self._diagnostics(DiagnosticStatus.WARN, f'foreign command from {who}')

    def _refresh_live(self):
        """Topics nobody subscribes are not published (outputs, markers, /clock); checked at the
        start and every 0.1 s of wall time, so a late subscriber gets them from then on."""
        self._live = {p for p in [p for p, _ in self.out_pubs.values()] + [self.pub_markers, self.pub_clock]
                      if p is not None and p.get_subscription_count() > 0}
        self._outputs_live = any(p in self._live for p, _ in self.out_pubs.values())
        self._clock_on = self.pub_clock in self._live


    def _on_command(self, data):
        st = self.state
        if st == 'waiting' or st == 'done':
            self.counts['stale_commands'] += 1
            return
        codec = self._cmd_codec
        r = codec.decode(data) if codec is not None else None
        if r is not None:
            t_ns = r[0]
            u = r[self._cmd_slot]
            if not msgs.finite_vector(u):
                return self._reject('effort_command has non-finite values')
            u = u.copy()
        else:
            msg = deserialize_message(data, JointState)
            frame = msg.header.frame_id
            # an empty frame_id passes only while the bound controller is the topic's only matched
            # publisher (counted now: the sender of this message is matched already)
            if self.bound is not None and frame != self.bound and \
                    not (frame == '' and self.sub_cmd.get_publisher_count() == 1):
                return self._foreign(frame)
            u = self._parse_command(msg)
            if u is None:
                return
            t_ns = msgs.stamp_ns(msg.header.stamp)
            if self.bound is None:
                self._count_sender(frame)
                return self.stepper.on_command(t_ns, u)
        if self._check_answers and self.answers.check(t_ns) and self._unattributable(t_ns):
            return
        self.stepper.on_command(t_ns, u)

    def _unattributable(self, t_ns) -> bool:
        """A command under the bound controller's name that it never sends (AnswerWatch). With
        another publisher matched on the topic the commands under that name can no longer be
        attributed: the plant stops, one ERROR line, exit IMPERSONATED_EXIT (True). Alone on the
        topic the controller itself sent it (it does not, but a controller of another package
        might): counted, warned, passed on to the stepper as before (False)."""
        c = self.counts
        c['unattributable_commands'] += 1
        matched = self.sub_cmd.get_publisher_count()
        others = self._list_others() if self._others or matched > len(self._bound_gids) else {}
        unnamed = matched - len(self._bound_gids) - len(others)
        if not others and unnamed <= 0:
            if self._warn['unattributable']():
                self.get_logger().warning(f'effort_command from {self.bound} stamped t={t_ns * 1e-9:.6f} s answers '
                                          'a state it answered before, or an older one, and no other publisher is '
                                          f"on the topic ({c['unattributable_commands']} so far)")
            return False
        who = ', '.join(f'{f} (GID {g})' if node_named(f) else f'a node the graph does not name yet (GID {g})'
                        for g, f in sorted(others.items(), key=lambda gf: (gf[1], gf[0])))
        if unnamed > 0:
            who = ', '.join(filter(None, [who, f'{unnamed} publisher(s) the graph does not list yet']))
        mine = ', '.join(sorted(self._bound_gids)) or 'unknown'
        self._others.update(others)
        self._fail(f'impersonated controller: {c["unattributable_commands"]} effort_command(s) under the name of the '
                   f'bound controller {self.bound} (GID {mine}) that it never sends (stamped t={t_ns * 1e-9:.6f} s: '
                   f'a second answer to a state, or an older one) while {who} also publish(es) on '
                   f'{self.sub_cmd.topic_name}: its commands can no longer be attributed; stopped at '
                   f't={self.t_ns * 1e-9:.6f} s', code=IMPERSONATED_EXIT)
        return True

    def _list_others(self) -> dict:
        """The command topic's publishers now on the graph whose GID is not the bound controller's,
        GID -> node. The graph lists an endpoint before its node's name (rmw's placeholder until
        the node's discovery info comes): such a one keeps the name seen for it before, if any."""
        out = {}
        for i in self.get_publishers_info_by_topic(self.sub_cmd.topic_name):
            g = gid_hex(i.endpoint_gid)
            if g not in self._bound_gids:
                f = endpoint_fqn(i)
                out[g] = f if node_named(f) else self._others.get(g, f)
        return out

    def _watch_publishers(self):
        """Every 0.1 s while bound: each other publisher of effort_command (GID not the bound
        controller's) once in a WARN line and a /diagnostics WARN, by node name and GID."""
        now = time.monotonic()
        for g, f in self._list_others().items():
            known = node_named(f)
            if known or g not in self._others:
                self._others[g] = f
            first = self._others_seen.setdefault(g, now)
            if g in self._others_logged or not (known or now - first >= 1.0):
                continue
            self._others_logged.add(g)
            self.get_logger().warning(
                f'another publisher on {self.sub_cmd.topic_name}: {f} (GID {g}); this plant is bound to {self.bound} '
                f'(GID {", ".join(sorted(self._bound_gids)) or "unknown"}): commands in other names are foreign, '
                'and ones in its name that it never sends stop the plant')
            self._diagnostics(DiagnosticStatus.WARN, f'another effort_command publisher: {f} (GID {g})')

    def _count_sender(self, frame):
        """A command accepted with no controller bound, counted per publisher (header.frame_id)."""
        who = frame or '(empty frame_id)'
        n = self._senders.get(who, 0)
        self._senders[who] = n + 1
        self.counts['unbound_commands'] += 1
        if n == 0:
            self.get_logger().info(f'accepting effort_command from {who} (no controller bound: commands from any '
                                   f'publisher drive this plant; {len(self._senders)} publisher(s) so far)')

    def poll(self) -> float:
        """run_node's spin loop calls this before every wait: realtime, it runs the steps that are
        due and returns the seconds until the next one, the executor's wait timeout. The schedule is
        then kept to that timeout's resolution rather than by a one-period rclpy timer, whose
        period drifts (the EventsExecutor's 1 ms timer fell 2-42 ms behind in 4000 ticks; waiting
        in spin_once until the due time: median 0.12-0.15 ms late, 7-27 ticks of 3800 over 1 ms).
        The in-process harness calls it too; executor loops that do not (tests) get the timer."""
        if not self._polled:
            self._polled = True
            if self.stepper.rt_active:      # not lockstep's free-run timer
                self._drop_step_timer()
        if self._markers_due is not None:
            self._draw_markers()
        return self.stepper.poll()

    def _watch(self):
        """Wall-paced checks: liveness of the lockstep loop, the publisher count, /clock consumers,
        the other publishers of effort_command."""
        self._refresh_live()
        if self.bound is not None and self.sub_cmd is not None:
            self._watch_publishers()
        waited = self.stepper.watch()
        if waited is None:
            return
        gone = self.bound is not None and self.bound not in self.get_fully_qualified_node_names()
        who = (f'controller {self.bound}' + (' has left the graph' if gone else ' is still on the graph')
               if self.bound is not None else 'no controller bound: each command from any publisher steps it once')
        if not self.stepper.no_cmd:
            self.stepper.no_cmd = True
            self._diagnostics(DiagnosticStatus.WARN, f'no command for {waited:.1f} s ({who})')
        if self._warn['nocmd']():
            self.get_logger().warning(f'no effort_command for {waited:.1f} s (waiting for the command stamped '
                                      f't={self.t_ns * 1e-9:.6f} s; {who})' if self.bound is not None else
                                      f'no effort_command for {waited:.1f} s at t={self.t_ns * 1e-9:.6f} s ({who})')
        lt = self.cfg['lockstep_timeout']
        if lt > 0 and waited > lt:
            self._fail(f'no effort_command for {waited:.1f} s (lockstep_timeout {lt:g} s; {who}); stopped at '
                       f't={self.t_ns * 1e-9:.6f} s', code=4)

    # ------------------------------------------------------------------ services
    def _srv_reset(self, req, res):
        if self.state == 'waiting':
            res.success, res.message = False, 'not started yet (start handshake pending)'
            return res
        if self.error is not None:
            res.success, res.message = False, f'stopped on an error: {self.error}'
            return res
        was = self.state
        self.answers.reset(self.t_ns)       # its newest state: answers to it may still be on their way
        self.x = self.x0.copy()
        self.u_applied = self.zero_u
        self.stepper.reset()
        self.episode += 1
        self.get_logger().info(f'reset to the initial state at t = 0 (episode {self.episode})')
        self._diagnostics(DiagnosticStatus.OK, 'reset')
        self._publish_state()
        if was == 'done':
            for tmr in (self._watch_timer, self._diag_timer):
                if tmr is not None:
                    tmr.reset()
        if self.state == 'running':
            self.stepper.run()
        res.success, res.message = True, f'reset to t = 0 (episode {self.episode})'
        return res

    def _srv_pause(self, req, res):
        if self.state == 'waiting':
            self._start_paused = bool(req.data)
            res.success, res.message = True, f'will start {"paused" if req.data else "running"}'
            return res
        if self.state == 'done':
            res.success, res.message = False, 'finished (use ~/reset to start again)'
            return res
        t = self.t_ns * 1e-9
        if req.data and self.state == 'running':
            self.stepper.pause()
            self._paused_at = time.monotonic()
            self.get_logger().info(f'paused at t = {t:.6g} s')
            self._diagnostics(DiagnosticStatus.OK, 'paused')
        elif not req.data and self.state == 'paused':
            if self._paused_at is not None:
                self._paused_s += time.monotonic() - self._paused_at
                self._paused_at = None
            self.get_logger().info(f'resumed at t = {t:.6g} s')
            self._diagnostics(DiagnosticStatus.OK, 'resumed')
            self.stepper.resume()
        res.success, res.message = True, f'{self.state} at t = {t:.6g} s'
        return res

    def _srv_step(self, req, res):
        if self.state != 'paused':
            res.success, res.message = False, f'step needs a paused plant (~/pause true); it is {self.state}'
            return res
        t0 = self.t_ns * 1e-9
        if self.stepper.step_once() == 'armed':
            res.message = f'stepping from t = {t0:.6g} s when the command stamped t = {t0:.6g} s arrives'
        else:
            res.message = f'stepped from t = {t0:.6g} s to t = {self.t_ns * 1e-9:.6g} s'
        res.success = self.error is None
        return res

    # ------------------------------------------------------------------ parameters
    def _on_set_parameters(self, params):
        new = {}
        spec = {p.name: p for p in PLANT_NODE_PARAMS}
        for prm in params:
            if prm.name == 'use_sim_time' and prm.value:
                return params_result(f"parameter 'use_sim_time': {SIM_TIME_REFUSAL}")
            if prm.name not in PLANT_RUNTIME:
                continue            # read-only ones are refused by rclpy before this callback
            try:
                new[prm.name] = coerce(spec[prm.name], prm.value, self.cfg)
            except ParameterError as exc:
                return params_result(str(exc))
        if not new:
            return params_result()
        old_rtf = self.cfg['real_time_factor']
        self.cfg.update(new)
        for k, v in new.items():
            self.get_logger().info(f'parameter {k} set to {v}')
        if 'real_time_factor' in new and new['real_time_factor'] != old_rtf:
            self.stepper.rate_changed()     # re-base the wall schedule at the new factor
        return params_result()


def main(kind: str, argv=None) -> int:
    return kind_main(kind, 'plant', registry.plant_class, PlantNode, argv, help_sections=lambda: [
        ('node parameters', PLANT_NODE_PARAMS, ''),
        (f'{kind} model parameters (read-only)', registry.plant_class(kind).PARAMS, '')],
        prewarm=lambda: prewarm_plant(kind))


def _sig(v: float) -> float:
    """A rate for /diagnostics and the summary: 4 significant digits (4.084, not 4.0840000000000005)."""
    return float(f'{v:.4g}')
