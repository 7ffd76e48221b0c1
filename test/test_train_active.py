"""The package's model-free controller acting on the train's active secondary suspension."""
import numpy as np
import pytest

from admt_ros.analysis.sperling import sperling
from admt_ros.core import scenario as scn
from admt_ros.core.params import ParameterError
from admt_ros.core.sim import simulate

DUR = 10.0


def _centre_vertical_comfort(res):
    a = res.outputs['imu_centre'][:, 2]
    return sperling(a, 1.0 / (res.t[1] - res.t[0]), 'vertical').ride_comfort


def test_fuzzy_active_suspension_lowers_the_centre_vertical_index():
    active = scn.load('train_passenger_active_fuzzy').with_overrides(duration=DUR)
    passive = scn.load('train_passenger').with_overrides(duration=DUR)
    ra = scn.run_batch(active)
    rp = scn.run_batch(passive)
    assert ra.error is None and rp.error is None
    assert np.all(np.isfinite(ra.u)) and np.max(np.abs(ra.u)) > 100.0     # the actuators do work
    # same track (same seed) in both runs: the input is the only difference
    assert _centre_vertical_comfort(ra) < _centre_vertical_comfort(rp) - 0.02
    # the forces reach the plant: joint_states effort carries them on the car-body coordinates
    assert np.max(np.abs(ra.effort)) > 100.0


def test_active_suspension_graph_matches_batch():
    from admt_ros.harness import run_scenario
    s = scn.load('train_passenger_active_fuzzy').with_overrides(duration=0.2)
    res = run_scenario(s, mode='inprocess')
    b = scn.run_batch(s)
    assert res.plant_error is None
    assert len(res.signals) == len(b)
    assert np.max(np.abs(res.signals.q - b.q)) <= 1e-9
    assert np.max(np.abs(res.signals.u - b.u)) <= 1e-9


def test_joint_selection_is_checked():
    s = scn.load('train_passenger_active_fuzzy')
    s.controller.params['joints'] = ['carbody_z', 'carbody_y']
    with pytest.raises(ParameterError, match="parameter 'joints': must name one joint per input \\(4\\)"):
        scn.build(s)
    s.controller.params['joints'] = ['carbody_z', 'carbody_y', 'carbody_z', 'wheel']
    with pytest.raises(ParameterError, match="parameter 'joints': unknown joint 'wheel'"):
        scn.build(s)
    c = scn.load('continuum_circle_smbsc')
    c.controller.params['joints'] = ['s1'] * 8
    with pytest.raises(ParameterError, match='only model-free laws'):
        scn.build(c)
