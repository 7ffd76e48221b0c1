"""Sliding-mode back-stepping control (continuum paper, Eqs. 5-21).

sigma_1 = q - q_d,  alpha_1 = -k1 sigma_1 + q_d',  sigma_2 = q' - alpha_1       (Eqs. 5, 8)
f = I^-1 (-C - G) + k1 (sigma_2 + alpha_1 - q_d') - q_d''                       (Eq. 12)
u = g^-1 { -f - k2 sigma_2 - sigma_1 - ||g|| w(sigma_2) },  g = I^-1            (Eq. 14)

with the switching term w = dbar sign(sigma_2) (Eq. 14) or, by default, the continuous
w = dbar^2 sigma_2 / (dbar ||sigma_2|| + Gamma(t)),  Gamma(t) = 1 / (1 + t^n)   (Eqs. 20-21).
||g|| is the spectral norm of I^-1 (= 1 / lambda_min(I), computed by min_eigenvalue), the norm
the Lyapunov argument of Eq. 19 needs (sigma^T g d <= ||sigma|| ||g|| ||d||).
Since sigma_2 + alpha_1 - q_d' = q' - q_d', the law expands to
u = h - I (k1 e' - q_d'' + k2 sigma_2 + sigma_1 + ||g|| w),  h = C + G,  e = q - q_d.
"""
from __future__ import annotations

import numpy as np

from ..core.interfaces import ControlLaw
from ..core.lazy import forward, lazy_module
from ..core.params import Param

# the compiled laws (control/law_kernels.py), imported where a law is built, not where it is named
_K = lazy_module('admt_ros.control.law_kernels')
# their old names here: ``from admt_ros.control.smbsc import min_eigenvalue``
__getattr__ = forward(__name__, ('min_eigenvalue', 'smbsc_law'), _K)

SWITCHING = ('continuous', 'sign', 'unit_vector')


class SMBSC(ControlLaw):
    kind = 'smbsc'
    needs_model = True
    PARAMS = (
        Param('k1', 20.0, 'first sliding-surface gain k1 (Eq. 8)', '1/s', 'float', min=0.0, exclusive_min=True),
        Param('k2', 20.0, 'second sliding-surface gain k2 (Eq. 14)', '1/s', 'float', min=0.0, exclusive_min=True),
        Param('d_bar', 1.5, 'disturbance bound d_bar >= ‖d‖ (Eqs. 14, 20)', 'N, N m', 'float', min=0.0),
        Param('gamma_exponent', 2.0, 'n in Gamma(t) = 1/(1 + t^n) (Eq. 21, n >= 2)', '', 'float', min=2.0),
        Param('switching', 'continuous', "switching term: Eq. 20 'continuous', Eq. 14 elementwise 'sign', "
              "or the paper's sigma/‖sigma‖ 'unit_vector'", '', 'str', choices=SWITCHING),
    )

    def __init__(self, n, model=None, **params):
        super().__init__(n, model, **params)
        p = self.params
        self.k1, self.k2, self.dbar = p['k1'], p['k2'], p['d_bar']
        self.gexp = p['gamma_exponent']
        self.mode = p['switching']
        self._mode_id = SWITCHING.index(self.mode)
        self._law = _K.smbsc_law

    def compute(self, t, q, qd, ref):
        M, h = self.model.mass_and_bias(q, qd)
        return self._law(M, h, np.ascontiguousarray(q, dtype=np.float64), np.ascontiguousarray(qd, dtype=np.float64),
                         np.asarray(ref.q, float), np.asarray(ref.qd, float), np.asarray(ref.qdd, float), float(t),
                         self.k1, self.k2, self.dbar, self.gexp, self._mode_id)

