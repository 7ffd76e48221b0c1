"""Generic controller node: wraps any registered ControlLaw (docs/conventions.md, "The controller node").

Lives in its plant's namespace (``/<plant kind>``) unless remapped (``-r __ns:=/other``);
every topic is relative. For each state on ``joint_states`` stamped t_k it computes the
reference at t_k and u_k = law(t_k, q_k, q'_k, ref_k) and publishes ``effort_command``
(names = the actuated joints, ``header.frame_id`` = this node's fully qualified name, stamp
t_k), then ``reference`` and the task references. ``~/ready`` (std_srvs/Trigger) answers the
plant's start handshake: success, with this node's name, once its outputs are matched by the
subscribers it must wait for and its joint_states subscription has matched a publisher. A state
time that goes backwards (plant ``~/reset``) resets the law.
"""
from __future__ import annotations

import sys
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory

from ..core import registry
from ..core.joint_map import select
from ..core.node_params import CONTROLLER_NODE_PARAMS
from ..core.params import Param, ParameterError, validate
from ..core.scenario import controller_model_params
from . import msgs
from .caller_log import CallerLogging
from .node_util import (JitNotice, NameGuard, Throttle, close_tap, declare, emit, kind_main, params_result,
                        prewarm_plant, refuse_undeclared)


def plant_from_args(args, node_name: str, default: str = 'continuum') -> str:
    """The ``plant`` parameter as the command line sets it (``-p plant:=...`` or a params file),
    read before the node exists: it decides the node's default namespace."""
    from ..core.params import load_params_yaml
    args = list(args or [])
    if '--ros-args' not in args:
        return default
    toks = args[args.index('--ros-args') + 1:]
    if '--' in toks:
        toks = toks[:toks.index('--')]
    name, plant = node_name, None
    for i, tok in enumerate(toks[:-1]):
        if tok in ('-r', '--remap') and toks[i + 1].startswith('__node:='):
            name = toks[i + 1].split(':=', 1)[1]
    for i, tok in enumerate(toks[:-1]):
        val = toks[i + 1]
        if tok in ('-p', '--param') and val.startswith('plant:='):
            plant = val.split(':=', 1)[1].strip().strip('\'"')
        elif tok == '--params-file':
            try:
                plant = str(load_params_yaml(val, name).get('plant', plant) or plant)
            except ParameterError:
                pass                # the node reports the bad file itself
    return plant if plant in registry.PLANTS else default


def head_params(plant_kind: str = 'continuum') -> tuple:
    """plant, reference and joints: they decide which other parameters the node has."""
    plant_cls = registry.plant_class(plant_kind)
    refs = registry.reference_kinds(plant_kind)
    default_ref = next(iter(plant_cls.REFERENCES), 'constant')
    return (Param('plant', 'continuum', 'plant kind this controller drives', '', 'str', choices=tuple(registry.PLANTS)),
            Param('reference.kind', default_ref, 'reference kind (`reference` is accepted as its old name); its '
                  'parameters are reference.<name>', '', 'str', choices=tuple(refs)),
            Param('joints', [], 'joints the law acts on, one per input (empty: every joint, in order); '
                  'lets a model-free law drive a plant whose inputs do not pair with its joints', '', 'str_array'))


def _rename_override(node, old: str, new: str) -> None:
    """An override under a parameter's old name (``-p reference:=circle``, a params file written
    before the rename) sets the new one, unless that is given too. ``reference`` became
    ``reference.kind``: a parameter cannot be both a value and the parent of ``reference.radius``
    in the nested files ``ros2 param dump`` writes."""
    from rclpy.parameter import Parameter
    over = node._parameter_overrides          # noqa: SLF001 (rclpy keeps them here)
    if old in over:
        prm = over.pop(old)
        if new not in over:
            over[new] = Parameter(new, prm.type_, prm.value)


def help_sections(law_kind: str, plant_kind: str):
    """--help of a controller node: its parameters for this plant kind."""
    law = registry.controller_class(law_kind)
    out = [('node parameters (plant, reference and joints decide the others)',
            head_params(plant_kind) + CONTROLLER_NODE_PARAMS, ''), (f'{law_kind} law parameters (ros2 param set applies them)', law.PARAMS, '')]
    for ref, _ in registry.reference_kinds(plant_kind).items():
        out.append((f'reference.* with reference:={ref} (ros2 param set applies them)',
                    registry.reference_class(plant_kind, ref).PARAMS, 'reference.'))
    out.append((f"model.*: the controller's own {plant_kind} model, every parameter of `ros2 run admt_ros "
                f"{plant_kind}_plant --help` (read-only)", (), ''))
    return out


class ControllerNode(CallerLogging, Node):
    def __init__(self, law_kind: str, node_name: str | None = None, namespace: str | None = None, **node_kw):
        name = node_name or f'{law_kind}_controller'
        law_cls = registry.controller_class(law_kind)
        if namespace is None:       # default: the plant's namespace (-r __ns:= still remaps it)
            over = {p.name: p.value for p in node_kw.get('parameter_overrides') or []}
            kind = over.get('plant') or plant_from_args(node_kw.get('cli_args'), name)
            namespace = f'/{kind}'
        super().__init__(name, namespace=namespace, **node_kw)
        self._guard = NameGuard(self, self._refuse)   # first: see NameGuard.configure
        head = head_params()[:1]
        plant_kind = validate(head, declare(self, head, read_only=True), where=name)['plant']
        plant_cls = registry.plant_class(plant_kind)
        jit = JitNotice(self.get_logger()).begin()      # before the models: constructors may compile
        _rename_override(self, 'reference', 'reference.kind')
        head2 = head_params(plant_kind)[1:]
        cfg = validate(head2, declare(self, head2, read_only=True), where=name)
        cfg.update(validate(CONTROLLER_NODE_PARAMS, declare(self, CONTROLLER_NODE_PARAMS, read_only=True), where=name))
        self.cfg = cfg
        self.plant_kind = plant_kind
        self.thread_priority = cfg['thread_priority']      # run_node asks for it (ros/scheduling.py)
        self.scheduling = None
        # the controller's own plant model: plant defaults + model.* overrides, masses scaled
        from .node_util import overrides_with_prefix
        model_over = overrides_with_prefix(self, 'model.')
        try:
            plant_params = controller_model_params({}, model_over, cfg['model_mass_scale'], plant_cls)
            self.plant = plant_cls(**plant_params)
        except ParameterError as exc:       # name the node's parameter: model.mass, not mass
            raise exc.prefixed('model.', {p.name for p in plant_cls.PARAMS}) from None
        for pname, v in plant_params.items():
            if isinstance(v, (list, tuple)) and not v:
                continue
            if not self.has_parameter('model.' + pname):
                self.declare_parameter('model.' + pname, list(v) if isinstance(v, tuple) else v,
                                       _read_only(f'model.{pname}'))
        self._ref_cls = registry.reference_class(plant_kind, cfg['reference.kind'])
        self._ref_values = declare(self, self._ref_cls.PARAMS, prefix='reference.', read_only=False)
        self.reference = self._build_reference(self._ref_values)
        self._law_cls = law_cls
        self._model = self.plant.joint_dynamics() if law_cls.needs_model else None
        if law_cls.needs_model and self._model is None:
            raise ParameterError('plant', f'{law_kind} needs a joint-space model; {plant_kind!r} provides none')
        self._law_values = declare(self, law_cls.params_for(plant_kind), read_only=False)  # this plant's tuned gains
        self.law = self._build_law(self._law_values)
        refuse_undeclared(self, name)
        # warm up (compiled kernels load on first call) before the handshake can succeed
        r0 = self.reference(0.0)
        self.law.compute(0.0, np.array(r0.q, float), np.array(r0.qd, float), r0)
        jit.end()
        self.law.reset()
        self.law_kind = law_kind
        self.joint_names = tuple(self.plant.joint_names)
        self.finished = False
        self.exit_code = 0
        self.refusal = None
        self.counts = {'answered': 0, 'law_resets': 0, 'rejected_states': 0, 'nonfinite_commands': 0}
        self._warn = {k: Throttle(2.0) for k in ('reject', 'nonfinite', 'wait')}
        self._idx = None
        self._js_codec = None
        self._last_t = None
        self._ref_ahead = None              # (t_ns, reference, its sample): the next state's, sampled ahead
        self._active = False            # answered ~/ready or a state: reporting on /diagnostics
        self._hello = False
        rp = cfg['reference_period']
        self._ref_every_ns = int(round(rp * 1e9)) if rp > 0 else 0
        self._next_ref_ns = 0
        self._live = set()

        qos = msgs.QOS
        self.pub_cmd = self.create_publisher(JointState, 'effort_command', qos)
        self.pub_ref = self.create_publisher(JointTrajectory, 'reference', qos)
        self.pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', qos)
        self.command_names = tuple(self.plant.command_names())
        self.cmd_codec = msgs.JointStateCodec(self.command_names, self.get_fully_qualified_name(),
                                              (0, 0, len(self.command_names)))
        self.ref_fill = msgs.TrajectoryFiller(self.joint_names)
        r0 = self.reference(0.0)
        self.task_pubs = {tname: (self.create_publisher(msgs.OUTPUT_TYPES[o.kind], tname, qos), msgs.OutputFiller(o))
                          for tname, o in r0.task.items()}
        self.sub = self.create_subscription(JointState, 'joint_states', self._on_state, qos, raw=True)
        self.published = {p.topic_name: 0 for p in self._out_publishers()}
        self._t_cmd, self._t_ref, self._t_diag = self.pub_cmd.topic_name, self.pub_ref.topic_name, \
            self.pub_diag.topic_name
        # record.dir: this node writes what it produces on its per-step topics to its own bag
        # (admt_ros.bag.tap), published or not; /diagnostics stays the recorder's
        self._tap = None
        self._tap_summary = None
        if cfg['record.dir']:
            from .node_util import open_tap
            self._tap = open_tap(self, cfg['record.dir'], [p for p in self._out_publishers() if p is not self.pub_diag])
        self.create_service(Trigger, '~/ready', self._srv_ready)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._guard.configure(cfg['name_check_window'])
        self._start_timer = self.create_timer(0.1, self._check_start)
        self._diag_timer = None

    # ------------------------------------------------------------------ building
    def _build_reference(self, values):
        try:
            ref = self._ref_cls(self.plant, **values)
            ref.check(self.cfg['reference_horizon'])     # the batch path's reachability check
        except ParameterError as exc:       # name the node's parameter: reference.radius, not radius
            raise exc.prefixed('reference.', {p.name for p in self._ref_cls.PARAMS}) from None
        return ref

    def _build_law(self, values):
        law = self._law_cls(len(self.plant.input_names), self._model, **values)
        law = select(law, self.plant, self.cfg['joints'])
        law.reset()
        return law

    def _out_publishers(self):
        return [self.pub_cmd, self.pub_ref, self.pub_diag] + [p for p, _ in self.task_pubs.values()]

    # ------------------------------------------------------------------ start-up
    def _refuse(self, why):
        self.refusal = why
        self.exit_code = 2
        self.finished = True
        self._start_timer.cancel()

    def _check_start(self):
        self._guard.check()
        if self.refusal is not None:
            return
        if self._guard.done:
            self._say_hello()
        if self._active and self._guard.done:
            self._start_timer.cancel()
            return
        self._refresh_live()
        why = self._not_ready()
        if why and self._hello and not self._active and self._warn['wait']():
            self.get_logger().info(f'waiting for {why}')

    def _say_hello(self):
        if self._hello:
            return
        self._hello = True
        outs = ', '.join(sorted(p.topic_name for p in self._out_publishers()))
        self.get_logger().info(
            f'{self.law_kind} controller {self.get_fully_qualified_name()} for the {self.plant_kind} plant: '
            f'reference {self.cfg["reference.kind"]}, subscribes {self.sub.topic_name}, publishes {outs} '
            f'(command names {", ".join(self.command_names)}); waits for {self.cfg["wait_for_subscribers"]} '
            'subscribers on every output besides the plant, then answers ~/ready')

    def _not_ready(self):
        if self.sub.get_publisher_count() < 1:
            return f'a publisher on {self.sub.topic_name}'
        need = self.cfg['wait_for_subscribers']
        n = self.pub_cmd.get_subscription_count()
        if n < need + 1:
            return f'{self._t_cmd} subscribers ({n}/{need + 1})'
        for p in [self.pub_ref] + [p for p, _ in self.task_pubs.values()]:
            if p.get_subscription_count() < need:
                return f'{p.topic_name} subscribers ({p.get_subscription_count()}/{need})'
        nd = self.cfg['wait_for_diagnostics']
        if self.pub_diag.get_subscription_count() < nd:
            return f'/diagnostics subscribers ({self.pub_diag.get_subscription_count()}/{nd})'
        return None

    def _srv_ready(self, req, res):
        why = self._not_ready() if self.refusal is None else self.refusal
        res.success = why is None
        res.message = self.get_fully_qualified_name() if why is None else f'not ready: waiting for {why}'
        if why is None:
            self._activate('answered the ~/ready handshake')
        return res

    def _activate(self, how):
        if self._active:
            return
        self._active = True
        self._refresh_live()
        self.create_timer(0.1, self._refresh_live)
        self._say_hello()
        self.get_logger().info(f'ready: {how}')
        if self.cfg['diagnostics_period'] > 0:
            self._diag_timer = self.create_timer(self.cfg['diagnostics_period'], self._periodic_diagnostics)
        self._diagnostics(DiagnosticStatus.OK, 'ready')

    def _refresh_live(self):
        """References nobody subscribes are not published; checked every 0.1 s of wall time."""
        self._live = {p for p in [self.pub_ref] + [p for p, _ in self.task_pubs.values()]
                      if p.get_subscription_count() > 0}

    # ------------------------------------------------------------------ diagnostics
    def stats(self) -> dict:
        v = dict(self.counts)
        v['t'] = (self._last_t or 0) * 1e-9
        for topic, n in self.published.items():
            v[f'published:{topic}'] = n
        if self._tap is not None:          # what this node wrote to its own bag (record.dir)
            for topic, n in self._tap.counts().items():
                v[f'written:{topic}'] = n
            if self._tap.error:            # a failed write (disk full): in every status from then on
                v['record_error'] = self._tap.error
        if self.scheduling is not None:
            v['scheduling'] = self.scheduling.state
        return v

    def _diagnostics(self, level, message):
        vals = self.stats()
        self.published[self._t_diag] += 1
        vals[f'published:{self._t_diag}'] = self.published[self._t_diag]
        self.pub_diag.publish(msgs.diagnostic_array(self._last_t or 0, f'{self.get_name()}: {self.law_kind} controller',
                                                    self.get_fully_qualified_name(), level, message, vals))

    def _periodic_diagnostics(self):
        bad = self.counts['nonfinite_commands'] or self.counts['rejected_states']
        self._diagnostics(DiagnosticStatus.WARN if bad else DiagnosticStatus.OK, 'running')

    def drain(self, spin, until_t_ns=None, quiet=0.1, timeout=1.0):
        """Before closing: answer the states already delivered (the plant's last one among them).
        Spins until the state stamped ``until_t_ns`` is answered or, without it, until no state
        came for ``quiet`` s; at most ``timeout`` s."""
        end = time.monotonic() + timeout
        n, calm = self.counts['answered'], time.monotonic() + quiet
        while time.monotonic() < end:
            if until_t_ns is not None and self._last_t is not None and self._last_t >= until_t_ns:
                return
            spin()
            if self.counts['answered'] != n:
                n, calm = self.counts['answered'], time.monotonic() + quiet
            elif until_t_ns is None and time.monotonic() > calm:
                return

    def close(self):
        """Final 'finished' status and the end log line (SIGINT/SIGTERM, or the harness); its own
        bag (record.dir) is closed in every case, with a log line of what it wrote per topic."""
        if self._closed or self.refusal:
            self._close_tap()
            return
        self._closed = True
        if self._diag_timer is not None:
            self._diag_timer.cancel()
        c = self.counts
        if self._active:
            self._diagnostics(DiagnosticStatus.OK, 'finished')
        self.get_logger().info(
            f'finished: answered {c["answered"]} states (last t = {(self._last_t or 0) * 1e-9:.6g} s), law resets '
            f'{c["law_resets"]}, rejected states {c["rejected_states"]}, non-finite commands {c["nonfinite_commands"]}')
        self._close_tap()

    def _close_tap(self):
        return close_tap(self)

    _closed = False

    # ------------------------------------------------------------------ control
    def _reject(self, text):
        self.counts['rejected_states'] += 1
        if self._warn['reject']():
            self.get_logger().warning(f"{text}; ignored ({self.counts['rejected_states']} so far)")

    def _decode_slow(self, data):
        msg = deserialize_message(data, JointState)
        names = tuple(msg.name)
        if sorted(names) != sorted(self.joint_names):
            return self._reject(f'joint_states names {list(names)} do not match {list(self.joint_names)}')
        if len(msg.position) != len(names) or len(msg.velocity) != len(names):
            return self._reject('joint_states needs one position and one velocity per name')
        self._idx = None if names == self.joint_names else np.array([names.index(n) for n in self.joint_names])
        # cache the layout: the next states of this publisher decode at fixed offsets
        self._js_codec = msgs.JointStateCodec(names, msg.header.frame_id,
                                              (len(msg.position), len(msg.velocity), len(msg.effort)))
        return msgs.stamp_ns(msg.header.stamp), msgs.as_array(msg.position), msgs.as_array(msg.velocity)

    def _on_state(self, data):
        codec = self._js_codec
        r = codec.decode(data) if codec is not None else None
        if r is None:
            r = self._decode_slow(data)
            if r is None:
                return
        t_ns, pos, vel = r[0], r[1], r[2]
        idx = self._idx
        q, qd = (pos.copy(), vel.copy()) if idx is None else (pos[idx], vel[idx])
        if not self._active:
            self._activate('first state received without a ~/ready handshake')
        if self._last_t is not None and t_ns <= self._last_t:
            self.law.reset()
            self.counts['law_resets'] += 1
            self._next_ref_ns = 0
            self.get_logger().info(f'state time went back from t = {self._last_t * 1e-9:.6g} s to t = '
                                   f'{t_ns * 1e-9:.6g} s (plant reset?): control law reset')
        step_ns = t_ns - self._last_t if self._last_t is not None else 0
        self._last_t = t_ns
        t = t_ns * 1e-9
        ahead = self._ref_ahead
        if ahead is not None and ahead[0] == t_ns and ahead[1] is self.reference:
            ref = ahead[2]
        else:
            ref = self.reference(t)
        u = np.asarray(self.law.compute(t, q, qd, ref), float)
        if not msgs.finite_vector(u):
            self.counts['nonfinite_commands'] += 1
            if self._warn['nonfinite']():
                self.get_logger().error(f't={t:.6f}s: control law returned non-finite effort; sending zero effort '
                                        f"({self.counts['nonfinite_commands']} so far)")
            u = np.zeros_like(u)
        pub = self.published
        tap = self._tap                    # record.dir: every message below also goes to our bag
        now = time.time_ns() if tap is not None else None   # log time = publication time (the recorder's: receipt)
        b = self.cmd_codec.encode(t_ns, (), (), u)
        self.pub_cmd.publish(b)
        pub[self._t_cmd] += 1
        if tap is not None:
            tap.put(self._t_cmd, b, now, t_ns)
        live = self._live
        if (live or tap is not None) and t_ns >= self._next_ref_ns:
            if self._ref_every_ns:
                self._next_ref_ns = (t_ns // self._ref_every_ns + 1) * self._ref_every_ns
            if tap is not None or self.pub_ref in live:
                emit(self, self.pub_ref, self.ref_fill.fill(t_ns, ref.q, ref.qd, ref.qdd), now, t_ns)
            for tname, o in ref.task.items():
                p, filler = self.task_pubs[tname]
                if tap is not None or p in live:
                    emit(self, p, filler.fill(t_ns, o), now, t_ns)
        self.counts['answered'] += 1
        # the next state's reference, sampled now that the command is out: the plant steps while
        # we do this, so in lockstep it is off the round trip. A reference is a function of t
        # alone (core.interfaces.Reference); a state at another time samples its own.
        self._ref_ahead = None
        if step_ns > 0:
            try:
                self._ref_ahead = (t_ns + step_ns, self.reference, self.reference((t_ns + step_ns) * 1e-9))
            except Exception:          # noqa: BLE001 - that time's own call raises it, if it comes
                pass

    # ------------------------------------------------------------------ parameters
    def _on_set_parameters(self, params):
        law_new, ref_new = dict(self._law_values), dict(self._ref_values)
        changed = []
        for prm in params:
            v = prm.value.tolist() if hasattr(prm.value, 'tolist') else prm.value
            if isinstance(v, tuple):
                v = list(v)
            if prm.name in law_new:
                law_new[prm.name] = v
            elif prm.name.startswith('reference.') and prm.name[10:] in ref_new:
                ref_new[prm.name[10:]] = v
            else:
                continue            # read-only ones are refused by rclpy before this callback
            changed.append(f'{prm.name} = {v}')
        if not changed:
            return params_result()
        try:
            law = self._build_law(law_new) if law_new != self._law_values else None
            ref = self._build_reference(ref_new) if ref_new != self._ref_values else None
        except (ParameterError, ValueError) as exc:
            return params_result(str(exc))
        if law is not None:
            self.law, self._law_values = law, law_new
        if ref is not None:
            self.reference, self._ref_values = ref, ref_new
        self.get_logger().info(f'parameters set: {", ".join(changed)} (in effect from the next state)')
        return params_result()


def _read_only(name):
    from rcl_interfaces.msg import ParameterDescriptor
    return ParameterDescriptor(name=name, description="the controller model's plant parameter", read_only=True)


def main(kind: str, argv=None) -> int:
    args = sys.argv if argv is None else [sys.argv[0]] + list(argv)
    plant = plant_from_args(args, f'{kind}_controller')
    return kind_main(kind, 'controller', registry.controller_class,
                     lambda k: ControllerNode(k, namespace='/' + plant), argv,
                     help_sections=lambda: help_sections(kind, plant), prewarm=lambda: prewarm_controller(kind, plant))


def prewarm_controller(kind: str, plant_kind: str):
    """Before the start gate opens (node_util.start_gate): the plant model's kernels (a
    model-based law uses the same ones) and the law's module; a compiled law kernel (fuzzy)
    loads on the node's own warm-up call."""
    registry.controller_class(kind)
    prewarm_plant(plant_kind)
