"""Stick-slip (Jenkins) element of the multibody integrator: known answers.

A stiffness k in series with a Coulomb slider of limit F (train_mbs ``stick_slip``): while
it sticks it is a spring (exact propagation), while it slides it is a Coulomb force, and a
prescribed displacement cycle of amplitude A dissipates 4 F (A - F/k).
"""
import math

import numpy as np
import pytest

from admt_ros.models import train_mbs as tm


def _mass_on_element(m, k, F, dt=0.002, driver_k=None):
    mbs = tm.LinearMBS()
    b = mbs.body('mass', m, (1.0, 1.0, 1.0), (0.0, 0.0, 0.0), ('y',))
    mbs.set_inputs(1)
    mbs.stick_slip(None, (0, 0, 0), b, (0, 0, 0), 'y', k, F, 'jenkins')
    if driver_k:
        mbs.rail(b, (0, 0, 0), 'y', [1.0], driver_k)      # the end of the element driven by w(t)
    ss = tm.StateSpace(mbs)
    return ss, ss.discretise(dt)


def _run(ss, d, x0, W):
    return tm.run_block(d, np.asarray(x0, float), np.asarray(W, float).reshape(len(W), -1), np.zeros((len(W), 0)))


def test_a_stuck_element_is_a_spring():
    m, k, y0 = 100.0, 1e6, 1e-3
    ss, d = _mass_on_element(m, k, F=10 * k * y0)          # the force never reaches the limit
    assert ss.nx == 3 and d.n_sub == 4
    N = 2001
    X = _run(ss, d, [y0, 0.0, 0.0], np.zeros(N))
    t = np.arange(N) * d.dt
    w = math.sqrt(k / m)
    # a spring: the period 2 pi / w and the amplitude kept (no numerical damping or growth)
    up = np.where((X[:-1, 0] < 0) & (X[1:, 0] >= 0))[0]
    tc = t[up] - X[up, 0] * d.dt / (X[up + 1, 0] - X[up, 0])
    assert np.diff(tc).mean() == pytest.approx(2 * math.pi / w, rel=1e-3)
    energy = 0.5 * k * X[:, 0] ** 2 + 0.5 * m * X[:, 1] ** 2
    assert np.ptp(energy) < 2e-3 * energy[0]
    assert np.allclose(X[:100, 0], y0 * np.cos(w * t[:100]), atol=1e-2 * y0)
    assert np.all(X[:, 2] == 0.0)                                               # the slider never moved
    f = ss.stick_slip_forces(X)[:, 0]
    assert np.allclose(f, k * X[:, 0])


def test_a_sliding_element_is_a_coulomb_force():
    m, k, F, v0 = 100.0, 1e8, 500.0, 1.0
    ss, d = _mass_on_element(m, k, F)
    N = 201
    X = _run(ss, d, [0.0, v0, 0.0], np.zeros(N))
    t = np.arange(N) * d.dt
    a = F / m                                        # 5 m/s^2: stops after v0 / a = 0.2 s
    slide = t < 0.18
    assert np.allclose(X[slide, 1], v0 - a * t[slide], atol=0.01 * v0)
    f = ss.stick_slip_forces(X)[:, 0]
    assert np.allclose(f[5:80], F, rtol=1e-6)          # at the limit while it slides
    assert np.all(np.abs(f) <= F * (1 + 1e-9))
    # stopped and stuck where the Coulomb deceleration put it (v0^2 / 2a): what is left is
    # the undamped stuck spring's vibration, within the elastic range F/k = 5 um
    assert X[-1, 0] == pytest.approx(v0 ** 2 / (2 * a), rel=0.02)
    X2 = _run(ss, d, X[-1], np.zeros(101))
    assert np.ptp(X2[:, 0]) < 2 * F / k and np.abs(X2[:, 1]).max() < 2 * F / k * math.sqrt(k / m)
    assert np.ptp(X2[:, 2]) < 1e-12


@pytest.mark.parametrize('A', [0.003, 0.008])
def test_energy_dissipated_per_cycle(A):
    k, F, f_hz = 1e6, 1e3, 1.0                      # F / k = 1 mm
    ss, d = _mass_on_element(1.0, k, F, driver_k=1e9)
    N = int(round(2.0 / f_hz / d.dt)) + 1
    t = np.arange(N) * d.dt
    X = _run(ss, d, [0.0, 0.0, 0.0], A * np.sin(2 * np.pi * f_hz * t))
    one = t >= 1.0 / f_hz                            # the second cycle (the first starts from s = 0)
    z, f = X[one, 0], ss.stick_slip_forces(X[one])[:, 0]
    work = np.trapezoid(f, z) if hasattr(np, 'trapezoid') else np.trapz(f, z)
    amp = 0.5 * np.ptp(z)
    assert amp == pytest.approx(A, rel=1e-3)
    assert abs(work) == pytest.approx(4 * F * (amp - F / k), rel=0.01)
    # and the slider travelled 4 (A - F/k) per cycle
    assert np.abs(np.diff(X[one, 2])).sum() == pytest.approx(4 * (amp - F / k), rel=0.01)


def test_bad_stick_slip_parameters_are_refused():
    mbs = tm.LinearMBS()
    b = mbs.body('mass', 1.0, (1.0, 1.0, 1.0), (0.0, 0.0, 0.0), ('y',))
    with pytest.raises(ValueError, match='k > 0'):
        mbs.stick_slip(None, (0, 0, 0), b, (0, 0, 0), 'y', 0.0, 1.0, 'w')
