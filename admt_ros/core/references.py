"""Plant-independent references: a constant set-point and per-joint sines."""
from __future__ import annotations

import numpy as np

from .interfaces import RefSample, Reference
from .params import Param


class ConstantReference(Reference):
    """Hold q = ``position`` (velocity and acceleration zero): point-to-point set-point."""

    kind = 'constant'
    PARAMS = (Param('position', [0.0], 'set-point per joint (one value: every joint)', 'm or rad', 'float_array'),)

    def __init__(self, plant=None, **params):
        super().__init__(**params)
        self.joint_names = tuple(plant.joint_names) if plant is not None else ()
        self._q = np.asarray(self.params['position'], float)
        if self.joint_names and self._q.size == 1:
            self._q = np.full(len(self.joint_names), self._q[0])
        if self.joint_names and len(self._q) != len(self.joint_names):
            raise_len('position', len(self.joint_names), len(self._q))
        self._z = np.zeros_like(self._q)

    def __call__(self, t):
        return RefSample(self._q, self._z, self._z)


class SineReference(Reference):
    """q_j = offset_j + amplitude_j sin(2 pi f_j t + phase_j)."""

    kind = 'sine'
    PARAMS = (
        Param('offset', [0.0], 'offset per joint', 'm or rad', 'float_array'),
        Param('amplitude', [0.0], 'amplitude per joint', 'm or rad', 'float_array'),
        Param('frequency', [0.5], 'frequency per joint', 'Hz', 'float_array', min=0.0),
        Param('phase', [0.0], 'phase per joint', 'rad', 'float_array'),
    )

    def __init__(self, plant=None, **params):
        super().__init__(**params)
        self.joint_names = tuple(plant.joint_names) if plant is not None else ()
        n = len(self.joint_names) or len(self.params['offset'])
        arrs = []
        for name in ('offset', 'amplitude', 'frequency', 'phase'):
            a = np.asarray(self.params[name], float)
            if a.size == 1:
                a = np.full(n, a[0])
            if a.size != n:
                raise_len(name, n, a.size)
            arrs.append(a)
        self._o, self._a, f, self._p = arrs
        self._w = 2 * np.pi * f

    def __call__(self, t):
        ph = self._w * t + self._p
        s, c = np.sin(ph), np.cos(ph)
        return RefSample(self._o + self._a * s, self._a * self._w * c, -self._a * self._w ** 2 * s)


def raise_len(name, want, got):
    from .params import ParameterError
    raise ParameterError(name, f'must have {want} elements (one per joint), got {got}')
