"""Input-output feedback linearisation (continuum paper, Eqs. 22-26).

u = I(q) v + C(q, q') + G(q)   (Eq. 25, with the unknown d left out)
v = q_d'' + K_d (q_d' - q') + K_p (q_d - q)
"""
from __future__ import annotations

import numpy as np

from ..core.interfaces import ControlLaw
from ..core.lazy import forward, lazy_module
from ..core.params import Param

# the compiled law (control/law_kernels.py), imported where a law is built, not where it is named
_K = lazy_module('admt_ros.control.law_kernels')
# its old name here: ``from admt_ros.control.fl import fl_law``
__getattr__ = forward(__name__, ('fl_law',), _K)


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
        self._law = _K.fl_law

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
        return self._law(M, h, np.asarray(q, float), np.asarray(qd, float), np.asarray(ref.q, float),
                         np.asarray(ref.qd, float), np.asarray(ref.qdd, float), self.kp, self.kd)

