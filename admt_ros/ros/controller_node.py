"""Generic controller node: wraps any registered ControlLaw (docs/conventions.md).

Subscribes <ns>/joint_states; for each state stamped t_k computes the reference at t_k and
u_k = law(t_k, q_k, q'_k, ref_k), publishes <ns>/reference, the task references and
<ns>/effort_command stamped t_k. A state it has already answered (a lockstep resend) gets
the same command again.
"""
from __future__ import annotations

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from ..core import registry
from ..core.joint_map import select
from ..core.params import Param, ParameterError, validate
from ..core.scenario import controller_model_params
from . import msgs
from .node_util import Throttle, declare, kind_main, overrides_with_prefix


class ControllerNode(Node):
    def __init__(self, law_kind: str, node_name: str | None = None, namespace: str | None = None, **node_kw):
        name = node_name or f'{law_kind}_controller'
        law_cls = registry.controller_class(law_kind)
        super().__init__(name, namespace=namespace or '', **node_kw)
        head = (Param('plant', 'continuum', 'plant kind this controller drives', '', 'str', choices=tuple(registry.PLANTS)),)
        plant_kind = validate(head, declare(self, head), where=name)['plant']
        plant_cls = registry.plant_class(plant_kind)
        refs = registry.reference_kinds(plant_kind)
        default_ref = next(iter(plant_cls.REFERENCES), 'constant')
        head2 = (Param('reference', default_ref, 'reference kind', '', 'str', choices=tuple(refs)),
                 Param('joints', [], 'joints the law acts on, one per input (empty: every joint, in order); '
                       'lets a model-free law drive a plant whose inputs do not pair with its joints', '', 'str_array'),
                 Param('wait_for_subscribers', 0, 'subscribers (besides the plant) every output topic must have '
                       'before the first state is answered (recorders, collectors)', '', 'int', min=0),
                 Param('model_mass_scale', 1.0, "scale of the controller model's masses/inertias (mismatch test)", '', 'float',
                       min=0.0, exclusive_min=True))
        cfg = validate(head2, declare(self, head2), where=name)
        self._need_subs = cfg['wait_for_subscribers']
        self._ready = self._need_subs == 0
        # the controller's own plant model: plant defaults + model.* overrides, masses scaled
        model_over = overrides_with_prefix(self, 'model.')
        plant_params = controller_model_params({}, model_over, cfg['model_mass_scale'], plant_cls)
        self.plant = plant_cls(**plant_params)
        for pname, v in plant_params.items():
            if isinstance(v, (list, tuple)) and not v:
                continue
            if not self.has_parameter('model.' + pname):
                self.declare_parameter('model.' + pname, list(v) if isinstance(v, tuple) else v)
        ref_cls = registry.reference_class(plant_kind, cfg['reference'])
        ref_params = declare(self, ref_cls.PARAMS, prefix='reference.')
        self.reference = ref_cls(self.plant, **ref_params)
        model = self.plant.joint_dynamics() if law_cls.needs_model else None
        if law_cls.needs_model and model is None:
            raise ParameterError('plant', f'{law_kind} needs a joint-space model; {plant_kind!r} provides none')
        law = law_cls(len(self.plant.input_names), model, **declare(self, law_cls.PARAMS))
        self.law = select(law, self.plant, cfg['joints'])
        self.law.reset()
        self.joint_names = tuple(self.plant.joint_names)
        self.finished = False
        self.exit_code = 0
        self.counts = {'answered': 0, 'resent': 0, 'rejected_states': 0, 'nonfinite_commands': 0}
        self._warn = Throttle(2.0)
        self._idx_cache = {}
        self._last = None  # (t_ns, [messages])

        qos = msgs.QOS
        # default namespace: the plant's (/continuum, /prr3, ...) unless remapped with __ns
        pre = f'/{plant_kind}/' if self.get_namespace() == '/' else ''
        self.pub_cmd = self.create_publisher(JointState, pre + 'effort_command', qos)
        self.pub_ref = self.create_publisher(JointTrajectory, pre + 'reference', qos)
        self.cmd = msgs.JointStateFiller(self.plant.input_names)
        self.ref_fill = msgs.TrajectoryFiller(self.joint_names)
        r0 = self.reference(0.0)
        self.task_pubs = {tname: (self.create_publisher(msgs.OUTPUT_TYPES[o.kind], pre + tname, qos), msgs.OutputFiller(o))
                          for tname, o in r0.task.items()}
        self.sub = self.create_subscription(JointState, pre + 'joint_states', self._on_state, qos)

    def _reject(self, text):
        self.counts['rejected_states'] += 1
        if self._warn():
            self.get_logger().warning(f"{text}; ignored ({self.counts['rejected_states']} so far)")

    def _outputs_matched(self) -> bool:
        pubs = [self.pub_ref] + [p for p, _ in self.task_pubs.values()]
        return (all(p.get_subscription_count() >= self._need_subs for p in pubs)
                and self.pub_cmd.get_subscription_count() >= self._need_subs + 1)

    def _on_state(self, msg):
        if not self._ready:
            # not every recorder/collector has matched yet: the plant re-sends this state
            if not self._outputs_matched():
                return
            self._ready = True
        t_ns = msgs.stamp_ns(msg.header.stamp)
        if self._last is not None and self._last[0] == t_ns:
            for pub, m in self._last[1]:
                pub.publish(m)
            self.counts['resent'] += 1
            return
        names = tuple(msg.name)
        idx = self._idx_cache.get(names)
        if idx is None:
            if sorted(names) != sorted(self.joint_names):
                return self._reject(f'joint_states names {list(names)} do not match {list(self.joint_names)}')
            idx = np.array([names.index(n) for n in self.joint_names])
            self._idx_cache[names] = idx
        if len(msg.position) != len(names) or len(msg.velocity) != len(names):
            return self._reject('joint_states needs one position and one velocity per name')
        q = msgs.as_array(msg.position)[idx]
        qd = msgs.as_array(msg.velocity)[idx]
        t = t_ns * 1e-9
        ref = self.reference(t)
        u = np.asarray(self.law.compute(t, q, qd, ref), float)
        if not np.all(np.isfinite(u)):
            self.counts['nonfinite_commands'] += 1
            if self._warn():
                self.get_logger().error(f't={t:.6f}s: control law returned non-finite effort; sending zero effort')
            u = np.zeros_like(u)
        out = [(self.pub_ref, self.ref_fill.fill(t_ns, ref.q, ref.qd, ref.qdd))]
        for tname, o in ref.task.items():
            pub, filler = self.task_pubs[tname]
            out.append((pub, filler.fill(t_ns, o)))
        out.append((self.pub_cmd, self.cmd.fill(t_ns, effort=u)))
        for pub, m in out:
            pub.publish(m)
        self._last = (t_ns, out)
        self.counts['answered'] += 1


def main(kind: str, argv=None) -> int:
    return kind_main(kind, 'controller', registry.controller_class, ControllerNode, argv)
