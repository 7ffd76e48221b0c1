"""Newton-HCM for four and five precision points (Table 1 of the synthesis paper)."""
import math

import numpy as np
import pytest

from admt_ros.core.params import ParameterError
from admt_ros.synthesis import freudenstein as fr
from admt_ros.synthesis import hcm

PSI = np.radians(fr.PAPER_PSI_DEG)
PHI = np.radians(fr.PAPER_PHI_DEG)


@pytest.fixture(scope='module')
def r4():
    return hcm.solve_hcm(PSI[:4], PHI[:4])          # Table 2 aux, dt = 1e-4, x0 = ones


@pytest.fixture(scope='module')
def r5():
    return hcm.solve_hcm(PSI, PHI)


def test_jacobian_matches_finite_differences():
    rng = np.random.default_rng(0)
    for n in (4, 5):
        system = hcm.FreudensteinSystem(PSI[:n], PHI[:n])
        for x in (rng.normal(size=(3, n)), rng.normal(size=(3, n)) + 1j * rng.normal(size=(3, n))):
            F, J = system.evaluate(x)
            h = 1e-7
            for j in range(n):
                e = np.zeros(n)
                e[j] = h
                Fp, _ = system.evaluate(x + e)
                Fm, _ = system.evaluate(x - e)
                assert np.allclose((Fp - Fm) / (2 * h), J[:, :, j], atol=1e-7)
        aux = hcm.Aux(hcm.parse_aux(hcm.DEFAULT_AUX[n], n), n)
        x = rng.normal(size=(2, n))
        G, JG = aux.evaluate(x)
        for j in range(n):
            e = np.zeros(n)
            e[j] = 1e-7
            assert np.allclose((aux.evaluate(x + e)[0] - aux.evaluate(x - e)[0]) / 2e-7, JG[:, :, j], atol=1e-7)


def test_parse_aux_reads_table2():
    t = hcm.parse_aux(['k1', '-k2', '-k3-1', 'cos(psi0)'], 4)
    x = np.array([[0.5, 0.25, 2.0, 0.3]])
    G, _ = hcm.Aux(t, 4).evaluate(x)
    assert np.allclose(G, [[0.5, -0.25, -3.0, math.cos(0.3)]])
    with pytest.raises(ParameterError, match="'aux'"):
        hcm.parse_aux(['k1', 'k2', 'k3', 'tan(psi0)'], 4)
    with pytest.raises(ParameterError, match="'aux'"):
        hcm.parse_aux(['k1', 'k2', 'k3', 'cos(phi0)'], 4)     # phi0 is no unknown for 4 points


def test_four_points_hcm_residuals_and_paper_table(r4):
    s = r4.best
    assert s.max_residual < 1e-8
    assert s.defect_free and s.defect.max_trace_error_deg < 1e-6
    P = fr.PAPER_SOLUTIONS[4]
    # same physical linkage as the paper's, same sign copy (k1 > 0); agreement to the
    # paper's precision (its printed point satisfies Eq. 18 only to 4e-5, an
    # ill-conditioned direction: docs/fourbar_synthesis.md)
    assert np.allclose(s.k, P['k'], atol=5e-3)
    assert abs(math.degrees(s.psi0) - P['psi0_deg']) < 0.05
    assert np.allclose(s.lengths, P['lengths'], rtol=1e-2)
    assert s.grashof == fr.paper_solution(4).grashof == 'Grashof double-rocker'
    # Table 4: psi_i + psi0
    assert np.allclose(np.degrees(s.psi_abs) % 360, [46.86, 69.86, 87.86, 104.86], atol=0.05)
    # both real linkages of the 4-point problem are found by the gamma fan
    assert len(r4.solutions) == 2
    assert all(x.max_residual < 1e-8 for x in r4.solutions)


def test_four_points_sign_copies_and_completeness(r4):
    """The 4-point problem has at most 4 real roots psi0 per period (a degree-2
    trigonometric polynomial after eliminating k), i.e. 2 linkages: the multi-start
    finds exactly the fan's two."""
    system = hcm.FreudensteinSystem(PSI[:4], PHI[:4])
    for s in r4.solutions:
        x = np.r_[s.k, s.psi0]
        for y in hcm.sign_copies(x):
            assert np.max(np.abs(system.evaluate(y[None, :])[0])) < 1e-12
    m = hcm.multistart(PSI[:4], PHI[:4], starts=48, seed=1)
    assert {s.canonical_key() for s in m.solutions} == {s.canonical_key() for s in r4.solutions}
    # the determinant condition (consistency of the 4x3 linear system in k) has 4 roots
    g = np.linspace(0, 2 * math.pi, 4001)
    det = [np.linalg.det(np.column_stack([np.ones(4), np.cos(PHI[:4]), -np.cos(PSI[:4] + p),
                                          np.cos(PSI[:4] + p - PHI[:4])])) for p in g]
    assert np.sum(np.diff(np.sign(det)) != 0) == 4


def test_five_points_hcm(r5):
    s = r5.best
    assert s.points == 5 and s.max_residual < 1e-8
    assert s.defect_free
    paper = fr.paper_solution(5)
    # the paper's printed 5-point solution is not a solution of Eq. 20 (point 5 misses
    # by 3e-2); ours is, and it is a different linkage
    assert abs(paper.residuals[4]) > 1e-2 > 1e-8 > s.max_residual
    assert s.canonical_key() != paper.canonical_key()
    # same linkage found from random starts (multi-start)
    m = hcm.multistart(PSI, PHI, starts=48, seed=2)
    assert s.canonical_key() in {x.canonical_key() for x in m.solutions}
    assert all(x.max_residual < 1e-8 for x in m.solutions)


def test_step_size_does_not_change_the_answer(r4):
    coarse = hcm.solve_hcm(PSI[:4], PHI[:4], dt=1e-3)
    assert coarse.best.canonical_key() == r4.best.canonical_key()


@pytest.mark.parametrize('n', [4, 5])
def test_real_homotopy_of_the_paper_does_not_converge_and_says_so(n):
    """gamma = 1 is the paper's literal H = t F + (1 - t) G: on Table 1 its path leaves
    (4 points: to infinity at t ~ 0.998; 5 points: a fold at t ~ 0.853); reported with
    the residual, never returned."""
    with pytest.raises(fr.SynthesisError) as ei:
        hcm.solve_hcm(PSI[:n], PHI[:n], gammas=[1.0])
    msg = str(ei.value)
    assert 'lost track' in msg and '\n' not in msg
    assert ei.value.residual is not None and ei.value.residual > 1e-6


def test_paper_literal_five_point_aux_cannot_start():
    with pytest.raises(fr.SynthesisError, match='no regular solution'):
        hcm.solve_hcm(PSI, PHI, aux=hcm.PAPER_AUX[5])


def test_no_real_solution_is_reported_with_residual():
    # four points whose consistency determinant never vanishes: no real linkage exists
    psi, phi = np.radians([50, 97, 130, 173]), np.radians([29, 175, 93, 21])
    with pytest.raises(fr.SynthesisError) as ei:
        hcm.solve_hcm(psi, phi, dt=1e-3)
    assert 'no real solution' in str(ei.value)
    assert ei.value.residual is not None and ei.value.residual > 1e-3
    assert hcm.multistart(psi, phi, starts=24).solutions == []


def test_five_point_roots_by_independent_grid_search(r5):
    """Independent of the continuation: minima of the consistency singular value on a
    (psi0, phi0) grid, polished by least squares, give the HCM's linkage as the only root."""
    from admt_ros.synthesis.evidence import grid_search
    mins, _ = grid_search(step_deg=2.0)
    roots = [y for y, res, _ in mins if res < 1e-10]
    assert len(roots) == 1
    y = roots[0]
    s = r5.best
    assert np.allclose(y[:3], s.k, atol=1e-8)
    assert abs(fr.wrap_pi(y[3] - s.psi0)) < 1e-8 and abs(fr.wrap_pi(y[4] - s.phi0)) < 1e-8
    # the other minima are not roots: the HCM must not (and does not) report them
    assert all(res > 1e-5 for _, res, _ in mins[1:])


@pytest.mark.parametrize('n', [4, 5])
def test_compiled_tracker_follows_the_numpy_reference(n):
    """The compiled path tracker (hcm_kernels.track_rows, the default) against the batched numpy
    one, path for path: the paper's real homotopy (lost, at the same t), the gamma fan (complex,
    real and diverged ends) and multi-start paths with shifted auxiliary functions, dt = 1e-3."""
    system = hcm.FreudensteinSystem(PSI[:n], PHI[:n])
    aux = hcm.Aux(hcm.parse_aux(hcm.DEFAULT_AUX[n], n), n)
    rng = np.random.default_rng(n)
    x0 = np.column_stack([rng.uniform(-3, 3, (6, 3)), rng.uniform(0, 2 * math.pi, (6, n - 3))])
    shifted = hcm.Aux([hcm.AuxTerm(1.0, i, 0, 0.0, hcm.VARS[i]) for i in range(n)], n, shift=x0)
    cases = [(aux, np.ones((1, n)), [1.0]), (aux, np.ones((12, n)), hcm.fan()),
             (shifted, x0, np.exp(1j * rng.uniform(0.05, math.pi - 0.05, 6)))]
    seen = set()
    for a, xi, gam in cases:
        r = {tr: hcm.continuation(system, a, xi, gam, dt=1e-3, tracker=tr) for tr in hcm.TRACKERS}
        c, ref = r['compiled'], r['numpy']
        assert c.status == ref.status
        seen.update(c.status)
        assert np.array_equal(c.t_reached, ref.t_reached)
        fin = np.isfinite(ref.x).all(axis=1)
        assert np.array_equal(fin, np.isfinite(c.x).all(axis=1))
        assert np.allclose(c.x[fin], ref.x[fin], rtol=1e-9, atol=1e-9), np.max(np.abs(c.x[fin] - ref.x[fin]))
        lost = [i for i, s in enumerate(ref.status) if s == 'lost']
        assert np.allclose(c.path_residual[lost], ref.path_residual[lost], rtol=1e-6)
    assert {'lost', 'real'} <= seen, seen
    with pytest.raises(ParameterError, match="'tracker'"):
        hcm.continuation(system, aux, np.ones((1, n)), [1.0], tracker='fortran')
