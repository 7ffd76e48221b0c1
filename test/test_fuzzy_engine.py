"""Mamdani fuzzy controller: against scikit-fuzzy, Table 2 structure, any plant."""
import numpy as np
import pytest

from admt_ros.control.fuzzy import RULES, SIG_IN, SIG_OUT, MamdaniEngine, MamdaniFuzzy
from admt_ros.core.interfaces import RefSample
from admt_ros.core.params import ParameterError


def skfuzzy_system(sigma_in, sigma_out, resolution):
    fuzz = pytest.importorskip('skfuzzy')
    ctrl = pytest.importorskip('skfuzzy.control')
    uni_in = np.linspace(-1.0, 1.0, 201)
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


@pytest.mark.filterwarnings('ignore::DeprecationWarning')
@pytest.mark.parametrize('sigma_in,sigma_out,resolution,stride', [(SIG_IN, SIG_OUT, 201, 10), (0.3, 0.15, 101, 20)])
def test_matches_scikit_fuzzy_on_a_grid(sigma_in, sigma_out, resolution, stride):
    sim, uni = skfuzzy_system(sigma_in, sigma_out, resolution)
    eng = MamdaniEngine(sigma_in, sigma_out, resolution)
    g = uni[::stride]   # input grid on skfuzzy's universe points (its memberships are interpolated)
    X1, X2 = (a.ravel() for a in np.meshgrid(g, g))
    ref = np.empty(len(X1))
    for n, (a, b) in enumerate(zip(X1, X2)):
        sim.input['e'] = a
        sim.input['de'] = b
        sim.compute()
        ref[n] = sim.output['u']
    ours = eng(X1, X2)
    assert np.max(np.abs(ours - ref)) < 1e-6
    assert np.ptp(ref) > 1.0                      # the grid spans the output range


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
        MamdaniFuzzy(3, u_gain=[1.0, 2.0])
    with pytest.raises(ParameterError, match="'sigma_in'"):
        MamdaniFuzzy(3, sigma_in=0.0)


def test_fuzzy_drives_the_continuum_arm():
    from admt_ros.core import scenario as scn
    s = scn.load('continuum_point_to_point_fuzzy').with_overrides(duration=0.4)
    res = scn.run_batch(s)
    assert res.error is None
    e0 = np.abs(res.q[0] - res.q_ref[0])
    e1 = np.abs(res.q[-1] - res.q_ref[-1])
    assert np.all(e1[:4] < 0.2 * e0[:4])          # prismatic joints converge
    assert np.max(e1) < 0.05
