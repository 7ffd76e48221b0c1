"""The continuum closed loop compiled whole: plant, SMBSC or FL law, and reference in one numba loop.

``core.sim.simulate`` with the Python objects stays the reference: this loop runs the same
compiled kernels in the same order (``mass_bias``'s core, ``smbsc_law`` / ``fl_law``,
``circle_sample``, the integrator behind ``rosenbrock_advance`` / ``rk4_bounded_advance``, ``tip``,
``energy``) and fills the same
``SimResult``; only the Python glue between them is gone (test/test_continuum_loop.py compares
the two). :func:`admt_ros.models.continuum.compile_loop` builds a :class:`CompiledLoop` when
plant, law and reference all have a compiled form here, else None, and ``core.sim.run`` then
takes the Python loop. This module imports the kernels (:mod:`.continuum_kernels`) and the
laws' kernels, never the plant classes: the classes use it, not the other way round.
"""
from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np

from ..control.law_kernels import fl_law, smbsc_law
from ..core.jit import njit
from ..core.sim import SimResult, t_of
from .continuum_kernels import (ROS34PW2_T, RK4_SAFETY, _mass_bias_core, _rk4_bounded_advance_wk, _rk4_work, _ros_work,
                                _rosenbrock_advance_wk, circle_sample, energy, tip)

LAW_NONE, LAW_SMBSC, LAW_FL = 0, 1, 2
REF_NONE, REF_CONST, REF_CIRCLE = 0, 1, 2
INTEG_ROSENBROCK, INTEG_RK4 = 0, 1
STEP_ERROR = 'continuum state became non-finite or the mass matrix lost positive definiteness'


def _dependency_key():
    """A hash of the sources of the kernels _run calls. numba's cache only checks the stamp of
    the file that defines a function, so _run closes over this key (numba hashes closure
    contents into its cache index) and an edit to a kernel's module recompiles the loop."""
    from ..control import fl, smbsc
    from . import continuum_kernels
    h = hashlib.sha256()
    for mod in (continuum_kernels, smbsc, fl):
        h.update(Path(mod.__file__).read_bytes())
    return int.from_bytes(h.digest()[:7], 'little')


def _make_run(dep_key):
    @njit(cache=True)
    def _run(k0, k1, dt_ns, x, u_prev, T, Q, QD, U, E, QR, QDR, QDDR, EE, EER, EN, rec_out, rec_diag,
             plant, integ, hmax, tableau, law, model, gains, kp, kd, ref, rqc, c3, c4, circ, ree, has_ree):
        """Steps k0..k1-1 of the lockstep loop of core.sim.simulate (k1 - 1 = last sample: no step
        after it when it is the run's last). x, u_prev updated in place. Returns the number of
        samples written up to a failed step (then < k1 - k0) or k1 - k0."""
        if dep_key < 0:          # never: makes the key part of the cached function
            return -1
        dist, t_on, t_off, pm, pI, pk1, ps0, pk2, pc1, pc2, pg, pdamp = plant
        mm, mI, mk1, ms0, mk2, mc1, mc2, mg, mdamp = model
        gk1, gk2, dbar, gexp, mode = gains
        w, r, cx, cz, n_last = circ
        ra, rc, rm, ralpha, gamma = tableau
        N2 = x.shape[0]
        N = N2 // 2
        n = N // 2
        wk_ros = _ros_work(N, rm.shape[0])
        wk_rk4 = _rk4_work(N)
        q = np.empty(N)      # whole arrays, not views of x, for the compiled callees
        qd = np.empty(N)
        qr = np.zeros(N)
        qdr = np.zeros(N)
        qddr = np.zeros(N)
        ee = np.zeros(3)
        dt_s = dt_ns * 1e-9
        zero = np.zeros(N)
        M = np.empty((N, N))
        h = np.empty(N)
        W = np.empty((n, 16))
        for k in range(k0, k1):
            t = (k * dt_ns) * 1e-9
            for i in range(N):
                q[i] = x[i]
                qd[i] = x[N + i]
            T[k] = t
            Q[k] = q
            QD[k] = qd
            if ref == REF_CIRCLE:
                circle_sample(t, rqc, c3, c4, w, r, cx, cz, qr, qdr, qddr, ee)
            elif ref == REF_CONST:
                qr[:] = rqc
                ee[:] = ree
            if ref != REF_NONE:
                QR[k] = qr
                QDR[k] = qdr
                QDDR[k] = qddr
                if rec_out and has_ree:
                    EER[k] = ee
            E[k] = u_prev
            if law != LAW_NONE:       # = mass_bias(), without its allocations
                _mass_bias_core(x, 0, x, N, mm, mI, mk1, ms0, mk2, mc1, mc2, mg, mdamp, M, h, W)
            if law == LAW_SMBSC:
                u = smbsc_law(M, h, q, qd, qr, qdr, qddr, t, gk1, gk2, dbar, gexp, mode)
            elif law == LAW_FL:
                u = fl_law(M, h, q, qd, qr, qdr, qddr, kp, kd)
            else:
                u = zero
            U[k] = u
            u_prev[:] = u
            if rec_out:
                ex, ez, _ = tip(q, n)
                EE[k, 0] = ex
                EE[k, 1] = 0.0
                EE[k, 2] = ez
            if rec_diag:
                EN[k] = energy(q, qd, pm, pI, pk1, ps0, pk2, pg)
            if k == n_last:
                break
            if integ == INTEG_RK4:
                xn, ok, _ = _rk4_bounded_advance_wk(t, x, u, dt_s, hmax, dist, t_on, t_off, pm, pI, pk1, ps0, pk2, pc1,
                                                    pc2, pg, pdamp, RK4_SAFETY, wk_rk4)
            else:
                xn, ok, _ = _rosenbrock_advance_wk(t, x, u, dt_s, hmax, dist, t_on, t_off, pm, pI, pk1, ps0, pk2, pc1,
                                                   pc2, pg, pdamp, ra, rc, rm, ralpha, gamma, wk_ros)
            if not ok:
                return k + 1 - k0
            x[:] = xn
        return k1 - k0


    return _run


_run = _make_run(_dependency_key())


class CompiledLoop:
    """The closed loop of one (plant, law, reference) triple; ``run`` mirrors ``simulate``."""

    def __init__(self, plant, law_id, model, gains, kp, kd, ref_id, rq, c3, c4, circ, ree):
        self.plant = plant
        self.law_id, self.model, self.gains, self.kp, self.kd = law_id, model, gains, kp, kd
        self.ref_id, self.rq, self.c3, self.c4, self.circ, self.ree = ref_id, rq, c3, c4, circ, ree

    def run(self, *, dt_ns, n_steps, x0, record_outputs=True, record_diagnostics=False, progress=None) -> SimResult:
        p = self.plant
        N = n_steps + 1
        x = np.array(x0, dtype=float)
        nq = len(p.joint_names)
        T = np.empty(N)
        Q = np.empty((N, nq))
        QD = np.empty((N, nq))
        U = np.zeros((N, nq))
        E = np.zeros((N, nq))
        has_ref = self.ref_id != REF_NONE
        QR, QDR, QDDR = (np.empty((N, nq)) for _ in range(3)) if has_ref else (np.empty((0, nq)),) * 3
        has_ree = self.ree is not None
        EE = np.empty((N, 3)) if record_outputs else np.empty((0, 3))
        EER = np.empty((N, 3)) if (record_outputs and has_ree) else np.empty((0, 3))
        EN = np.full(N, np.nan) if record_diagnostics else np.empty(0)
        m, I, k1, s0, k2, c1, c2 = p._arr
        plant_args = (p._dist, float(p._ton), float(p._toff), m, I, k1, s0, k2, c1, c2, float(p._g), bool(p._damp))
        integ = INTEG_RK4 if p._integrator == 'rk4' else INTEG_ROSENBROCK
        circ = (*self.circ, N - 1)
        u_prev = np.zeros(nq)
        chunk = N if progress is None else max(1, N // 100)
        k = 0
        k_done = N
        error = None
        while k < N:
            k1 = min(N, k + chunk)
            done = _run(k, k1, dt_ns, x, u_prev, T, Q, QD, U, E, QR, QDR, QDDR, EE, EER, EN, record_outputs,
                        record_diagnostics, plant_args, integ, float(p._hmax), ROS34PW2_T, self.law_id, self.model, self.gains,
                        self.kp, self.kd, self.ref_id, self.rq, self.c3, self.c4, circ,
                        self.ree if has_ree else np.zeros(3), has_ree)
            if progress is not None:
                progress(k + done - 1, N)
            if done < k1 - k:
                k_done = k + done
                error = f't={t_of(k_done - 1, dt_ns):.6f}s: {STEP_ERROR}'
                break
            k = k1
        cut = slice(0, k_done)
        outputs = {'end_effector': EE[cut]} if record_outputs else {}
        ref_task = {'end_effector_reference': EER[cut]} if (record_outputs and has_ree) else {}
        return SimResult(t=T[cut], q=Q[cut], qd=QD[cut], u=U[cut], effort=E[cut],
                         joint_names=tuple(p.joint_names), input_names=tuple(p.input_names),
                         q_ref=QR[cut] if has_ref else None, qd_ref=QDR[cut] if has_ref else None,
                         qdd_ref=QDDR[cut] if has_ref else None, outputs=outputs, ref_task=ref_task,
                         diagnostics={'energy_j': EN[cut]} if record_diagnostics else {}, error=error,
                         command_names=tuple(p.command_names()))
