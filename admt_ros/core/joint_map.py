"""Let a law act on chosen joints: law channel i reads joint ``joints[i]`` and drives input i.

A plant whose inputs do not pair one-to-one with its joints (the train's four active
secondary-suspension forces against its 27 coordinates) can then be driven by the model-free
laws: e.g. ``joints: [carbody_z, carbody_y, carbody_z, carbody_y]`` for the inputs
``secondary_front_z, secondary_front_y, secondary_rear_z, secondary_rear_y``.
"""
from __future__ import annotations

import numpy as np

from .interfaces import ControlLaw, RefSample
from .params import ParameterError


class JointSelection:
    """Wraps a law; same ``reset``/``compute`` interface as a ControlLaw."""

    def __init__(self, law: ControlLaw, joint_names, joints, n_inputs: int):
        joints = list(joints)
        unknown = [j for j in joints if j not in joint_names]
        if unknown:
            raise ParameterError('joints', f'unknown joint {unknown[0]!r}; allowed: {", ".join(joint_names)}')
        if len(joints) != n_inputs:
            raise ParameterError('joints', f'must name one joint per input ({n_inputs}), got {len(joints)}')
        if law.needs_model:
            raise ParameterError('joints', f'{law.kind} uses the joint-space model of every joint; '
                                 'only model-free laws (fuzzy) can act on selected joints')
        self.law = law
        self.idx = np.array([list(joint_names).index(j) for j in joints])
        self.kind = law.kind

    def reset(self):
        self.law.reset()

    def compute(self, t, q, qd, ref):
        i = self.idx
        sub = RefSample(ref.q[i], ref.qd[i], ref.qdd[i], ref.task)
        return self.law.compute(t, np.asarray(q)[i], np.asarray(qd)[i], sub)


def select(law, plant, joints):
    """The law itself when ``joints`` is empty, else the law fed the named joints."""
    if not joints:
        return law
    return JointSelection(law, plant.joint_names, joints, len(plant.input_names))
