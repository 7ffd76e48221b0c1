"""Input-output feedback linearisation (continuum paper, Eqs. 22-26).

u = I(q) v + C(q, q') + G(q)   (Eq. 25, with the unknown d left out)
v = q_d'' + K_d (q_d' - q') + K_p (q_d - q)
"""
from __future__ import annotations

import numpy as np

from ..core.interfaces import ControlLaw
from ..core.params import Param


class FeedbackLinearization(ControlLaw):
    kind = 'fl'
    needs_model = True
    PARAMS = (
        Param('kp', [4.0], 'proportional gain K_p (scalar, or per joint)', '1/s^2', 'float_array', min=0.0),
        Param('kd', [4.0], 'derivative gain K_d (scalar, or per joint)', '1/s', 'float_array', min=0.0),
    )

    def __init__(self, n, model=None, **params):
        super().__init__(n, model, **params)
        self.kp = self._gain('kp')
        self.kd = self._gain('kd')

    def _gain(self, name):
        from ..core.params import ParameterError
        g = np.asarray(self.params[name], float)
        if g.size == 1:
            return np.full(self.n, g[0])
        if g.size != self.n:
            raise ParameterError(name, f'must have 1 or {self.n} elements (one per joint), got {g.size}')
        return g

    def compute(self, t, q, qd, ref):
        M, h = self.model.mass_and_bias(q, qd)
        v = ref.qdd + self.kd * (ref.qd - qd) + self.kp * (ref.q - q)
        return M @ v + h
