"""Mamdani fuzzy controller: against scikit-fuzzy, Table 2 structure, any plant."""
import functools
import os
import subprocess
import sys

import numpy as np
import pytest

from admt_ros.control.fuzzy import RULES, SIG_IN, SIG_OUT, CompiledMamdani, MamdaniEngine, MamdaniFuzzy
from admt_ros.core.interfaces import RefSample
from admt_ros.core.params import ParameterError


SETTINGS = [(SIG_IN, SIG_OUT, 201), (0.3, 0.15, 101), (0.1, 0.05, 51), (0.05, 0.02, 201), (0.5, 0.3, 401)]


def skfuzzy_system(sigma_in, sigma_out, resolution, n_in=201):
    fuzz = pytest.importorskip('skfuzzy')
    ctrl = pytest.importorskip('skfuzzy.control')
    uni_in = np.linspace(-1.0, 1.0, n_in)
    uni_out = np.linspace(-1.0, 1.0, resolution)
    e = ctrl.Antecedent(uni_in, 'e')
    de = ctrl.Antecedent(uni_in, 'de')
    u = ctrl.Consequent(uni_out, 'u', defuzzify_method='centroid')
    labels = range(-2, 3)
    for k, c in zip(labels, np.linspace(-1, 1, 5)):
        e[str(k)] = fuzz.gaussmf(uni_in, c, sigma_in)
        de[str(k)] = fuzz.gaussmf(uni_in, c, sigma_in)
    for k, c in zip(range(-4, 5), np.linspace(-1, 1, 9)):
        u[str(k)] = fuzz.gaussmf(uni_out, c, sigma_out)
    rules = [ctrl.Rule(e[str(i)] & de[str(j)], u[str(RULES[i + 2, j + 2])]) for i in labels for j in labels]
    return ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules)), uni_in


def _skfuzzy_one_by_one(sim, X1, X2):
    ref = np.empty(len(X1))
    for n, (a, b) in enumerate(zip(X1, X2)):
        sim.input['e'] = a
        sim.input['de'] = b
        sim.compute()
        ref[n] = sim.output['u']
    return ref


def _skfuzzy(sim, X1, X2):
    """skfuzzy's output at every (X1, X2): its array inputs, one compute (13x faster than a
    call per point), checked against a call per point on every ninth input (those first: skfuzzy
    takes no scalar input after an array one)."""
    some = slice(None, None, 9)
    one_by_one = _skfuzzy_one_by_one(sim, X1[some], X2[some])
    sim.input['e'] = np.asarray(X1, float)
    sim.input['de'] = np.asarray(X2, float)
    sim.compute()
    ref = np.array(sim.output['u'], float)
    assert ref.shape == (len(X1),)
    np.testing.assert_array_equal(one_by_one, ref[some])
    return ref


@functools.lru_cache(maxsize=None)
def _grid_reference(sigma_in, sigma_out, resolution, stride):
    """skfuzzy on the grid, once for both engines (it is the slow part)."""
    sim, uni = skfuzzy_system(sigma_in, sigma_out, resolution)
    g = uni[::stride]   # input grid on skfuzzy's universe points (its memberships are interpolated)
    X1, X2 = (a.ravel() for a in np.meshgrid(g, g))
    return X1, X2, _skfuzzy(sim, X1, X2)


@functools.lru_cache(maxsize=None)
def _random_reference():
    sim, uni = skfuzzy_system(SIG_IN, SIG_OUT, 201, n_in=2001)
    rng = np.random.default_rng(7)
    X1, X2 = rng.choice(uni, 150), rng.choice(uni, 150)
    X1, X2 = np.append(X1, [0.722, -0.741]), np.append(X2, [-0.236, 0.723])
    return X1, X2, _skfuzzy(sim, X1, X2)


@pytest.mark.filterwarnings('ignore::DeprecationWarning')
@pytest.mark.parametrize('engine', [MamdaniEngine, CompiledMamdani])
@pytest.mark.parametrize('sigma_in,sigma_out,resolution,stride', [(SIG_IN, SIG_OUT, 201, 10), (0.3, 0.15, 101, 20)])
def test_matches_scikit_fuzzy_on_a_grid(engine, sigma_in, sigma_out, resolution, stride):
    eng = engine(sigma_in, sigma_out, resolution)
    X1, X2, ref = _grid_reference(sigma_in, sigma_out, resolution, stride)
    ours = eng(X1, X2)
    assert np.max(np.abs(ours - ref)) < 1e-6
    assert np.ptp(ref) > 1.0                      # the grid spans the output range


@pytest.mark.filterwarnings('ignore::DeprecationWarning')
@pytest.mark.parametrize('engine', [MamdaniEngine, CompiledMamdani])
def test_matches_scikit_fuzzy_at_random_points_with_tiny_cuts(engine):
    """Random points of skfuzzy's input universe, among them inputs whose weakest output sets are
    cut at 1e-15..1e-8 (the numpy engine once put those crossings in the wrong segment: 4e-4)."""
    X1, X2, ref = _random_reference()
    cuts = MamdaniEngine().cuts(X1, X2)
    assert np.any((cuts > 0) & (cuts < 1e-12))
    assert np.max(np.abs(engine()(X1, X2) - ref)) < 1e-9


@pytest.mark.parametrize('sigma_in,sigma_out,resolution', SETTINGS)
def test_compiled_engine_matches_the_numpy_reference(sigma_in, sigma_out, resolution):
    """Random inputs over the whole universe and beyond it (clipped), a grid, the corners."""
    ref, comp = MamdaniEngine(sigma_in, sigma_out, resolution), CompiledMamdani(sigma_in, sigma_out, resolution)
    rng = np.random.default_rng(resolution)
    g = np.linspace(-1.0, 1.0, 41)
    G1, G2 = (a.ravel() for a in np.meshgrid(g, g))
    x1 = np.concatenate([rng.uniform(-1.3, 1.3, 20000), G1, rng.uniform(-1e-3, 1e-3, 100)])
    x2 = np.concatenate([rng.uniform(-1.3, 1.3, 20000), G2, rng.uniform(-1e-3, 1e-3, 100)])
    a, b = ref(x1, x2), comp(x1, x2)
    assert np.ptp(a) > 0.8                        # the inputs span the output range
    assert np.max(np.abs(a - b)) < 1e-12
    bad = ([np.nan, 0.0, np.inf, -np.inf], [0.0, np.nan, 0.0, 0.5])        # NaN gives NaN, inf is clipped
    np.testing.assert_allclose(comp(*bad), ref(*bad), rtol=0, atol=1e-12)
    assert np.isnan(comp(*bad)[:2]).all() and np.isfinite(comp(*bad)[2:]).all()


def test_compiled_law_matches_the_numpy_law():
    kw = dict(e_gain=[100.0, 50.0, 20.0], de_gain=[1.0, 2.0, 3.0], u_gain=[400.0, 200.0, 100.0], u_offset=[1.0, 0, -2])
    c, r = MamdaniFuzzy(3, **kw), MamdaniFuzzy(3, engine='numpy', **kw)
    assert isinstance(c.engine, CompiledMamdani) and type(r.engine) is MamdaniEngine
    rng = np.random.default_rng(3)
    for _ in range(200):
        ref = RefSample(rng.normal(0, 0.01, 3), rng.normal(0, 0.3, 3), np.zeros(3))
        q, qd = ref.q + rng.normal(0, 0.01, 3), ref.qd + rng.normal(0, 0.3, 3)
        np.testing.assert_allclose(c.compute(0.0, q, qd, ref), r.compute(0.0, q, qd, ref), rtol=0, atol=1e-9)
    with pytest.raises(ValueError, match='expected 3 joints'):
        c.compute(0.0, np.zeros(2), np.zeros(2), ref)
    with pytest.raises(ValueError, match='expected 3 joints'):
        c.compute(0.0, np.zeros(3), np.zeros(3), RefSample(np.zeros(2), np.zeros(3), np.zeros(3)))
    with pytest.raises(ParameterError, match="'engine'"):
        MamdaniFuzzy(3, engine='fast')


KERNELS_BEFORE_FIRST_STEP = '''
import numpy as np, rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter
from admt_ros.control import fuzzy_kernels as fk
from admt_ros.ros.controller_node import ControllerNode
from admt_ros.ros import msgs
assert not fk.fuzzy_law.signatures
ctx = Context()
rclpy.init(context=ctx)
n = ControllerNode('fuzzy', context=ctx, parameter_overrides=[Parameter('plant', value='prr3'),
                                                               Parameter('reference', value='rehab')])
before = len(fk.fuzzy_law.signatures)
nj = len(n.joint_names)
codec = msgs.JointStateCodec(n.joint_names, '', (nj, nj, nj))
q0 = np.array(n.reference(0.0).q, float)
for k in range(3):
    n._on_state(codec.encode(k * 1000000, q0, np.zeros(nj), np.zeros(nj)))
print(before, len(fk.fuzzy_law.signatures), n.counts['answered'])
n.destroy_node()
rclpy.shutdown(context=ctx)
'''


def test_kernels_loaded_before_the_first_step(ros_domain):
    """In a fresh process: the fuzzy controller node has its kernel loaded once it is built (before
    the handshake), and its first states, decoded as the subscription decodes them, compile nothing."""
    pytest.importorskip('rclpy')
    env = dict(os.environ, ROS_DOMAIN_ID=str(ros_domain))
    p = subprocess.run([sys.executable, '-c', KERNELS_BEFORE_FIRST_STEP], env=env, capture_output=True, text=True,
                       timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    before, after, answered = map(int, p.stdout.split()[-3:])
    assert before >= 1 and after == before and answered == 3


def test_table2_structure():
    # 25 rules, u-label = -(e-label + de-label)
    assert RULES.shape == (5, 5)
    assert RULES[0, 0] == 4 and RULES[4, 4] == -4 and RULES[2, 2] == 0 and RULES[1, 4] == -1
    eng = MamdaniEngine()
    x = np.linspace(-1, 1, 41)
    assert abs(eng([0.0], [0.0])[0]) < 1e-14
    np.testing.assert_allclose(eng(x, 0.3 * x), -eng(-x, -0.3 * x), atol=1e-12)   # odd
    u = eng(x, np.zeros_like(x))
    assert np.all(np.diff(u) < 0)                 # pushes back against the error
    # saturation: inputs beyond the universe are clipped
    np.testing.assert_allclose(eng([5.0, -7.0], [0.0, 0.0]), eng([1.0, -1.0], [0.0, 0.0]))


def test_controller_gains_per_joint_and_errors():
    c = MamdaniFuzzy(3, e_gain=[100.0], de_gain=[1.0, 2.0, 3.0], u_gain=[400.0, 200.0, 100.0])
    ref = RefSample(np.array([0.1, 0.2, 0.3]), np.zeros(3), np.zeros(3))
    q = ref.q + np.array([0.001, 0.001, 0.001])
    u = c.compute(0.0, q, np.zeros(3), ref)
    eng = MamdaniEngine()
    np.testing.assert_allclose(u, np.array([400.0, 200.0, 100.0]) * eng([0.1] * 3, [0.0] * 3))
    assert np.all(u < 0)
    with pytest.raises(ParameterError, match="'u_gain'"):
        MamdaniFuzzy(3, e_gain=[1.0], de_gain=[1.0], u_gain=[1.0, 2.0])
    with pytest.raises(ParameterError, match="'sigma_in'"):
        MamdaniFuzzy(3, e_gain=[1.0], de_gain=[1.0], u_gain=[1.0], sigma_in=0.0)
    with pytest.raises(ParameterError, match="'e_gain': the fuzzy law has no default gains for this plant"):
        MamdaniFuzzy(3)         # no plant's tuning is borrowed


def test_fuzzy_drives_the_continuum_arm():
    from admt_ros.core import scenario as scn
    s = scn.load('continuum_point_to_point_fuzzy').with_overrides(duration=0.4)
    res = scn.run_batch(s)
    assert res.error is None
    e0 = np.abs(res.q[0] - res.q_ref[0])
    e1 = np.abs(res.q[-1] - res.q_ref[-1])
    assert np.all(e1[:4] < 0.2 * e0[:4])          # prismatic joints converge
    assert np.max(e1) < 0.05
