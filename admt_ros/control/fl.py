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
        from .law_kernels import fl_law        # numba: where a law is built, not where it is named
        self._law = fl_law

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


def __getattr__(name):
    """The compiled functions under their old names (``from admt_ros.control.fl import fl_law``),
    from :mod:`.law_kernels`, imported on that first use."""
    if name in ('fl_law',):
        from . import law_kernels
        return getattr(law_kernels, name)
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
