"""Train plant: exact discretisation, batch fast path vs step path, physics checks, bad input."""
import numpy as np
import pytest

from admt_ros.core.params import ParameterError
from admt_ros.core.sim import simulate
from admt_ros.models import train_mbs
from admt_ros.models.train import TrainPlant


@pytest.fixture(scope='module')
def coach():
    return TrainPlant(vehicle='passenger', speed=60.0, track_class=5, track_length=3000.0)


@pytest.fixture(scope='module')
def wagon():
    return TrainPlant(vehicle='freight', speed=20.0, track_class=4, track_length=3000.0)


@pytest.mark.parametrize('which', ['coach', 'wagon'])
def test_fast_path_equals_step_path(which, request):
    plant = request.getfixturevalue(which)
    dur = 1.5
    res = simulate(plant, duration=dur, dt=0.002)
    fast = plant.simulate_fast(dur, dt=0.002)
    assert np.allclose(res.t, fast['t'], rtol=0, atol=0)
    assert np.allclose(res.q, fast['x'][:, :plant.n], rtol=1e-9, atol=1e-12)
    acc = res.outputs['imu_centre']
    assert np.abs(acc).max() > 1e-3                      # it moved
    assert np.allclose(acc, fast['acc'][:, 1, :], rtol=1e-8, atol=1e-10)
    assert set(res.outputs) == {'imu_front', 'imu_centre', 'imu_rear'}


def test_wheelset_delays(coach):
    t = np.array([3.0])
    w = coach.excitation(t)[0].reshape(4, 3)
    x = coach.wheelset_x
    for i in range(4):
        tau = (x[0] - x[i]) / coach.speed
        w_front_earlier = coach.excitation(t - tau)[0].reshape(4, 3)[0]
        assert np.allclose(w[i], w_front_earlier, atol=1e-12)
    assert x[0] - x[3] == pytest.approx(2 * (9.5 + 1.28))


def test_uniform_rail_lift_lifts_everything_statically(coach, wagon):
    # exact discretisation + track input signs: a uniform 10 mm lift of both rails under
    # every wheel ends with every body 10 mm up, no roll/pitch, zero acceleration
    for plant in (coach, wagon):
        d = plant.ss.discretise(0.002)
        N = 4000
        W = np.zeros((N, 12))
        ramp = np.clip(np.arange(N) / 500.0, 0, 1) * 0.01
        W[:, 0::3] = ramp[:, None]
        X = train_mbs.run_block(d, np.zeros(2 * plant.n), W, np.zeros((N, plant.nu)))
        q = X[-1, :plant.n]
        for name, val in zip(plant.joint_names, q):
            want = 0.01 if name.endswith('_z') else 0.0
            assert val == pytest.approx(want, abs=2e-5), name
        a = plant.accelerations(np.hstack([X[-1], np.zeros(plant.nu)]))
        assert np.abs(a).max() < 1e-3


def test_natural_frequencies_are_plausible(coach, wagon):
    f = coach.natural_frequencies()
    assert 0.4 < f[0] < 1.0                    # lower sway
    assert np.any((f > 0.9) & (f < 1.5))       # bounce / pitch around 1 Hz (air springs)
    fw = wagon.natural_frequencies()
    assert np.any((fw > 1.5) & (fw < 3.0))     # loaded freight bounce 2-3 Hz


def test_linear_class_scaling_of_vertical_response():
    # vertical channel only, same seed: the response scales exactly with sqrt(Av)
    kw = dict(vehicle='passenger', speed=40.0, track_length=2000.0, irregularities=['vertical'])
    a6 = TrainPlant(track_class=6, **kw).simulate_fast(4.0)['acc'][:, :, 2]
    a4 = TrainPlant(track_class=4, **kw).simulate_fast(4.0)['acc'][:, :, 2]
    assert np.allclose(a4, a6 * np.sqrt(0.5376 / 0.0339), rtol=1e-6, atol=1e-12)


def test_actuator_feedthrough_and_static_lift(coach):
    F = 5000.0
    u = np.zeros(coach.nu)
    u[coach.input_names.index('secondary_front_z')] = F
    plant = TrainPlant(vehicle='passenger', speed=60.0, track_class=6, irregularities=['vertical'],
                       track_length=2000.0, lead_in=1e6)       # lead_in: no irregularity for 1000 km
    x = plant.step(0.0, plant.initial_state(), u, 0.002)
    a = plant.accelerations(x)
    M = plant.params['passenger.carbody_mass']
    Iy = plant.params['passenger.carbody_inertia'][1]
    a_z = plant.params['passenger.bogie_semi_spacing']
    # centre: F/M (plus the small response after one step); front end adds the pitch term
    assert a[1, 2] == pytest.approx(F / M, rel=0.05)
    assert a[0, 2] == pytest.approx(F / M + F * a_z ** 2 / Iy, rel=0.05)
    e = dict(zip(plant.joint_names, plant.joint_efforts(0.0, x, u)))
    assert e['carbody_z'] == pytest.approx(F) and e['bogie1_z'] == pytest.approx(-F)
    assert e['carbody_pitch'] == pytest.approx(-F * a_z)      # joint_states effort: generalized forces
    fast = plant.simulate_fast(20.0, u=u)
    iz = plant.joint_names.index('carbody_z')
    ip = plant.joint_names.index('carbody_pitch')
    assert fast['x'][-1, iz] > 0 and fast['x'][-1, ip] < 0   # front lifted: nose up = negative pitch


def test_friction_scheme_converges():
    kw = dict(vehicle='freight', speed=15.0, track_class=5, track_length=2000.0)
    ref_h = train_mbs.FRICTION_H
    a = TrainPlant(**kw).simulate_fast(5.0)['acc']
    try:
        train_mbs.FRICTION_H = 2.5e-5
        fine = TrainPlant(**kw)
        assert fine.ss.discretise(0.002).n_sub == 80
        b = fine.simulate_fast(5.0)['acc']
    finally:
        train_mbs.FRICTION_H = ref_h
    for ax in (1, 2):
        ra, rb = a[:, :, ax].std(0), b[:, :, ax].std(0)
        assert np.allclose(ra, rb, rtol=0.03), (ax, ra, rb)


def test_wedges_damp_the_freight_wagon():
    kw = dict(vehicle='freight', speed=15.0, track_class=5, track_length=2000.0)
    a = TrainPlant(**kw).simulate_fast(8.0)['acc'][:, 1, 2].std()
    b = TrainPlant(**kw, **{'freight.wedge_mu': 0.0, 'freight.axlebox_damping': 3e4}).simulate_fast(8.0)['acc'][:, 1, 2].std()
    assert b > 1.3 * a       # without friction the spring-set bounce is nearly undamped


@pytest.mark.parametrize('kw, name', [
    ({'speed': 0.0}, 'speed'),
    ({'speed': -5.0}, 'speed'),
    ({'track_class': 7}, 'track_class'),
    ({'vehicle': 'tram'}, 'vehicle'),
    ({'speed': 100.0, 'wavelength_band': [0.3, 304.8]}, 'wavelength_band'),
    ({'wavelength_band': [300.0, 2.0]}, 'wavelength_band'),
    ({'irregularities': ['gauge']}, 'irregularities'),
])
def test_bad_parameters_are_refused_with_one_line(kw, name):
    with pytest.raises(ParameterError) as exc:
        TrainPlant(**kw)
    msg = str(exc.value)
    assert f"'{name}'" in msg and '\n' not in msg


def test_bad_dt_is_refused(coach):
    with pytest.raises(ParameterError, match="'dt'"):
        coach.step(0.0, coach.initial_state(), np.zeros(coach.nu), 0.01)
    # 100 m/s over a 0.5 m shortest wavelength is 200 Hz: resolved at dt = 2 ms (250 Hz Nyquist)
    fast = TrainPlant(vehicle='passenger', speed=100.0, track_class=6, track_length=2000.0,
                      wavelength_band=[0.5, 304.8])
    fast.check_dt(0.002)
    with pytest.raises(ParameterError, match='Nyquist'):
        fast.check_dt(0.004)        # 125 Hz Nyquist
    with pytest.raises(ParameterError, match='Nyquist'):
        fast.step(0.0, fast.initial_state(), np.zeros(fast.nu), 0.004)


def test_outputs_and_markers_are_finite(coach):
    x = coach.simulate_fast(0.5)['x'][-1]
    outs = coach.outputs(0.5, x)
    assert all(o.kind == 'imu' and np.all(np.isfinite(o.values)) and len(o.values) == 3 for o in outs.values())
    ms = coach.markers(0.5, x)
    assert len(ms) == 1 + 2 + 4
    q, qd = coach.measure(x)
    assert len(q) == len(coach.joint_names) == 27
    g = TrainPlant(vehicle='passenger', speed=60.0, track_class=5, track_length=3000.0, imu_gravity=True)
    assert g.outputs(0.0, g.initial_state())['imu_centre'].values[2] == pytest.approx(9.81)


def test_uniform_alignment_and_crosslevel_are_rigid_motions(coach, wagon):
    # a uniform lateral shift of the track moves every body by the shift; a uniform
    # cross-level c rolls the whole vehicle rigidly about the rail-level axis:
    # roll = c / (2 b0), y = -h roll for a body whose CoG is h above the rail
    for plant in (coach, wagon):
        d = plant.ss.discretise(0.002)
        b0 = plant.vp['contact_semi_spacing']
        N = 20000                                   # 40 s: the 0.6 Hz sway (zeta 0.07) settles
        ramp = 0.5 - 0.5 * np.cos(np.pi * np.clip(np.arange(N) / 1500.0, 0, 1))
        for ch, amp in ((1, 0.01), (2, 0.004)):
            W = np.zeros((N, 12))
            W[:, ch::3] = amp * ramp[:, None]
            X = train_mbs.run_block(d, np.zeros(2 * plant.n), W, np.zeros((N, plant.nu)))
            q = dict(zip(plant.joint_names, X[-1, :plant.n]))
            roll = amp / (2 * b0) if ch == 2 else 0.0
            for b in plant.mbs.bodies:
                for dof, val in ((d_, q[f'{b.name}_{d_}']) for d_ in b.dofs):
                    if dof == 'y':
                        want = amp if ch == 1 else -b.cog[2] * roll
                    elif dof == 'roll':
                        want = roll
                    elif dof == 'z':
                        want = b.cog[1] * roll          # side frames sit off the centre line
                    else:
                        want = 0.0
                    # the freight side frames have no roll coordinate, so a rigid roll is not
                    # exactly in its configuration space: the side frames follow their stiff
                    # axle-box contacts (at axle height, not at the spring-set height), which
                    # shifts the bolsters and body by (0.5 - 0.475) m * roll
                    tol = 2e-3 * amp if (plant is coach or ch == 1) else 0.03 * amp
                    assert val == pytest.approx(want, abs=tol), (b.name, dof, ch, val, want)


@pytest.mark.parametrize('which', ['bounce', 'pitch'])
def test_csv_profile_and_bogie_spacing_filter(tmp_path, which):
    # a sinusoidal profile whose wavelength equals the bogie spacing 2a puts both bogies in
    # phase (pure bounce, no pitch); twice the spacing puts them in anti-phase (pure pitch)
    a = 9.5
    lam = 2 * a if which == 'bounce' else 4 * a
    ds = 0.05
    s = np.arange(0, 40 * lam, ds)
    z = 0.005 * np.sin(2 * np.pi * s / lam)
    f = tmp_path / 'p.csv'
    np.savetxt(f, np.column_stack([s, z]), delimiter=',', header='s,vertical', comments='')
    v = 20.0
    plant = TrainPlant(vehicle='passenger', speed=v, profile_csv=str(f), lead_in=lam, wavelength_band=[1.524, 304.8])
    r = plant.simulate_fast(14.0)
    q = r['x'][r['t'] > 8.0, :plant.n]          # after the lead-in transient
    zc = q[:, plant.joint_names.index('carbody_z')]
    th = q[:, plant.joint_names.index('carbody_pitch')]
    if which == 'bounce':
        assert np.ptp(zc) > 2e-3 and np.ptp(th) * a < 1e-2 * np.ptp(zc)
    else:
        assert np.ptp(th) * a > 2e-3 and np.ptp(zc) < 1e-2 * np.ptp(th) * a
    # the response is at the passing frequency v / lambda
    acc = r['acc'][r['t'] > 8.0, 0, 2]
    spec = np.abs(np.fft.rfft(acc - acc.mean()))
    fr = np.fft.rfftfreq(len(acc), 0.002)
    assert fr[np.argmax(spec)] == pytest.approx(v / lam, rel=0.1)
