"""Plant.step_into, the plant node's step path: the step and the state's joint_states arrays
in one call, the same numbers as step, measure and joint_efforts (every shipped plant; the
continuum arm's one compiled kernel and the interface's composition for the others)."""
import numpy as np
import pytest

from admt_ros.core import scenario as scn
from admt_ros.core.interfaces import ModelError, PlantModel
from admt_ros.models.continuum import ContinuumArm



def _one_per_plant():
    """A scenario for each distinct plant (kind and parameters) the shipped scenarios use."""
    seen = {}
    for n in scn.list_scenarios():
        p = scn.load(n).plant
        seen.setdefault(repr(p), n)
    return sorted(seen.values())


def _arrays(plant, x, u):
    q, qd = plant.measure(x)
    return np.zeros(len(q)), np.zeros(len(qd)), np.zeros(len(plant.joint_efforts(0.0, x, u)))


@pytest.mark.parametrize('name', _one_per_plant())
def test_step_into_is_step_measure_and_joint_efforts(name):
    s = scn.load(name)
    plant, law, ref = scn.build(s)
    dt = s.dt or plant.default_dt
    x = np.array(plant.initial_state(), float)
    rng = np.random.default_rng(3)
    nu = len(plant.input_names)
    for k in range(5):
        t, t_next = k * dt, (k + 1) * dt
        u = rng.normal(0.0, 0.5, nu)
        want = plant.step(t, x.copy(), u, dt)
        pos, vel, eff = _arrays(plant, x, u)
        got = plant.step_into(t, x.copy(), u, dt, t_next, pos, vel, eff)
        assert np.array_equal(got, want)                      # bit for bit
        q, qd = plant.measure(want)
        assert np.array_equal(pos, q) and np.array_equal(vel, qd)
        e = plant.joint_efforts(t_next, want, u)
        assert eff.size == e.size and np.array_equal(eff, e)
        x = want


def test_the_continuum_writes_in_one_compiled_call_and_falls_back_where_it_cannot():
    arm = ContinuumArm()
    x = arm.initial_state()
    u = np.linspace(-1.0, 1.0, 8)
    calls = []
    orig = PlantModel.step_into

    def spy(self, *a):
        calls.append(1)
        return orig(self, *a)
    PlantModel.step_into = spy
    try:
        pos, vel, eff = np.zeros(8), np.zeros(8), np.zeros(8)
        arm.step_into(0.0, x, u, 1e-3, 1e-3, pos, vel, eff)
        assert not calls                                      # its own kernel
        # arrays the kernel must not write into (too short, another dtype): the composition,
        # which refuses them as numpy does, rather than writing out of bounds
        with pytest.raises(ValueError):
            arm.step_into(0.0, x, u, 1e-3, 1e-3, np.zeros(7), vel, eff)
        assert calls
        calls.clear()
        arm_rk4 = ContinuumArm(integrator='rk4')
        p2 = np.zeros(8)
        arm_rk4.step_into(0.0, x, u, 1e-3, 1e-3, p2, np.zeros(8), np.zeros(8))
        assert calls and np.array_equal(p2, arm_rk4.step(0.0, x, u, 1e-3)[:8])
    finally:
        PlantModel.step_into = orig


def test_a_failed_step_raises_as_step_does_and_writes_nothing():
    arm = ContinuumArm()
    x = arm.initial_state()
    bad = np.full(8, np.inf)
    with pytest.raises(ModelError) as want:
        arm.step(0.0, x, bad, 1e-3)
    pos = np.full(8, 7.0)
    with pytest.raises(ModelError) as got:
        arm.step_into(0.0, x, bad, 1e-3, 1e-3, pos, np.zeros(8), np.zeros(8))
    assert str(got.value) == str(want.value)
    assert np.all(pos == 7.0)
