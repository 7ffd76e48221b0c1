"""The creep train (wheelset_model: creep) through the ROS graph equals the batch run: joint
states, IMUs and the wheel-rail outputs (Y, Q, Y/Q with the Nadal limit, wheelset lateral
forces with the Prud'homme limit) on their documented topics."""
import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy')

from admt_ros.core.scenario import build_plant, load, run_batch  # noqa: E402
from admt_ros.harness import run_scenario  # noqa: E402

DUR = 1.0
SCENARIO = 'train_passenger_creep'


def test_creep_graph_equals_batch(tmp_path):
    res = run_scenario(SCENARIO, mode='inprocess', duration=DUR, record_dir=tmp_path / 'bag')
    assert res.plant_error is None
    g = res.signals
    s = load(SCENARIO).with_overrides(duration=DUR)
    b = run_batch(s)
    assert len(g.t) == len(b.t) == int(round(DUR / 0.002)) + 1
    np.testing.assert_array_equal(g.q, b.q)
    plant = build_plant(s)
    for name in ('imu_centre', 'wheel_forces', 'derailment_quotient', 'lateral_force_sum'):
        np.testing.assert_array_equal(g.outputs[name], b.outputs[name])
    msgs = res.messages['/train/derailment_quotient']
    assert list(msgs[0][1].name) == list(plant.quotient_labels)
    assert msgs[-1][1].position[-1] == pytest.approx(plant.nadal_limit)
    lat = res.messages['/train/lateral_force_sum'][-1][1]
    assert list(lat.name)[-1] == 'prudhomme_limit' and lat.position[-1] == pytest.approx(plant.prudhomme_limit)
    # the batch fast path (what reproduce hunting runs) gives the same wheel forces
    fast = plant.simulate_fast(DUR, dt=0.002)
    Y = b.outputs['wheel_forces'].reshape(len(b.t), 4, 2, 2)[..., 0]
    np.testing.assert_allclose(Y, fast['wheel']['Y'], rtol=1e-8, atol=1e-6)
    assert 'wheelset1_yaw' in list(res.messages['/train/joint_states'][0][1].name)


def test_derailment_reaches_diagnostics_and_the_run_summary():
    # class 1 track and a 0.5 mm flange (bound 0.18 mm of flange penetration): the first flange
    # contact is a derailment. The plant's /diagnostics say so (WARN, 'fault: derailed'), its
    # 'finished' figures carry the flag and the time, the run summary counts it, and the batch
    # path's flag is the same
    from types import SimpleNamespace

    from admt_ros.harness_cli import human_summary, summarize
    extra = {'track_class': 1, 'flange_height': 0.0005}
    res = run_scenario(SCENARIO, mode='inprocess', duration=DUR, plant_params=extra)
    assert res.plant_error is None
    ps = res.plant_stats
    s = load(SCENARIO).with_overrides(duration=DUR)
    params = {**s.plant.resolved_params(s.plant_node), **extra}
    plant = type(build_plant(s))(**{k: v for k, v in params.items() if k in {p.name for p in build_plant(s).PARAMS}})
    d = plant.simulate_fast(DUR)['derailment']
    assert d['time_s'] is not None and d['cause'] == 'flange penetration'
    assert ps['fault:derailed'] == 1 and ps['derailment_time'] == pytest.approx(d['time_s'])
    assert ps['derailed_wheelset'] == d['wheelset']
    plant_st = [st for _, arr in res.messages['/diagnostics'] for st in arr.status
                if st.hardware_id.endswith('train_plant')]
    fin = [st for st in plant_st if st.message == 'finished']
    assert len(fin) == 1 and fin[0].level == b'\x01'                       # WARN
    assert {kv.key: kv.value for kv in fin[0].values}['faults'] == 'derailed'
    summary = summarize(s, SimpleNamespace(mode='inprocess', time_mode=None), res)
    assert summary['plant_faults'] == {'derailed': 1}
    assert any('plant derailed 1' in line for line in human_summary(s, summary, res.signals))
