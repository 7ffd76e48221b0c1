"""Freudenstein equation, three-point synthesis, Grashof and the defect trace (pure numpy)."""
import math

import numpy as np
import pytest

from admt_ros.synthesis import freudenstein as fr

TABLE1_PSI = np.radians(fr.PAPER_PSI_DEG)
TABLE1_PHI = np.radians(fr.PAPER_PHI_DEG)


def _geometric_phi(lengths, psi, sigma):
    """Output angle by intersecting circles (independent of Eqs. 9-13)."""
    l1, l2, l3, l4 = lengths
    A = np.array([l2 * math.cos(psi), l2 * math.sin(psi)])
    B0 = np.array([l1, 0.0])
    d = np.linalg.norm(B0 - A)
    a = (l3 ** 2 - l4 ** 2 + d ** 2) / (2 * d)
    h = math.sqrt(l3 ** 2 - a ** 2)
    u = (B0 - A) / d
    B = A + a * u + sigma * h * np.array([-u[1], u[0]])
    return math.atan2((B - B0)[1] / l4, (B - B0)[0] / l4)


def test_freudenstein_equation_holds_on_the_geometric_linkage():
    """Eq. 9 with the k of Eq. 10 vanishes on loop-closure configurations (both branches)."""
    rng = np.random.default_rng(3)
    lengths = [1.0, 0.35, 1.2, 0.9]                   # Grashof crank-rocker: closes for every psi
    k = fr.k_from_lengths(lengths)
    for psi in rng.uniform(0, 2 * math.pi, 25):
        for sigma in (1, -1):
            phi = _geometric_phi(lengths, psi, sigma)
            assert abs(fr.residual(k, psi, phi)) < 1e-12
    # Eq. 14 inverts Eq. 10
    assert np.allclose(fr.lengths_from_k(k), lengths, atol=1e-12)
    # signed lengths give the same k up to the documented sign flips
    k_neg = fr.k_from_lengths([1.0, -0.35, 1.2, 0.9])
    assert np.allclose(k_neg, [-k[0], -k[1], k[2]])


def test_quadratic_roots_eqs_12_13_match_the_trace():
    lengths = [1.0, 0.35, 1.2, 0.9]
    k = fr.k_from_lengths(lengths)
    psi = np.linspace(0.1, 6.0, 40)
    roots = fr.output_angles(k, psi)
    for sigma in (1, -1):
        traced, _ = fr.trace(lengths, psi, sigma)
        d = np.min(np.abs(fr.wrap_pi(roots - traced[:, None])), axis=1)
        assert np.max(d) < 1e-10


def test_three_point_linear_solution_satisfies_freudenstein():
    s = fr.solve_three(TABLE1_PSI[:3], TABLE1_PHI[:3])
    assert s.points == 3 and s.max_residual < 1e-12
    # the traced linkage passes through the points
    assert s.defect.max_trace_error_deg < 1e-9
    # random well-spread points too
    rng = np.random.default_rng(7)
    for _ in range(20):
        psi = np.sort(rng.uniform(0, 2.5, 3)) + np.array([0, 0.3, 0.6])
        phi = rng.uniform(0, 3, 3)
        try:
            s = fr.solve_three(psi, phi)
        except fr.SynthesisError:
            continue
        assert s.max_residual < 1e-12 * max(1.0, s.info['condition_number'])


def test_three_point_singular_system_is_reported():
    with pytest.raises(fr.SynthesisError, match='singular'):
        fr.solve_three(np.radians([10, 20, 30]), np.radians([40, 40, 40]))


@pytest.mark.parametrize('lengths, kind', [
    ([1.0, 0.3, 1.1, 0.9], 'crank-rocker'),
    ([0.3, 1.0, 1.1, 0.9], 'double-crank'),
    ([1.0, 0.9, 0.3, 1.1], 'double-rocker'),
    ([1.0, 0.9, 1.1, 0.3], 'rocker-crank'),
    ([1.0, 0.6, 2.0, 1.5], 'non-Grashof'),
    ([1.0, -0.3, 1.1, -0.9], 'crank-rocker'),        # signed lengths: same physical linkage
])
def test_grashof(lengths, kind):
    assert kind in fr.grashof(lengths)


def test_defect_check_finds_branch_and_circuit_defects():
    lengths = [1.0, 0.35, 1.2, 0.9]                   # crank-rocker, crank turns fully
    psi = np.radians([20, 60, 100, 140])
    good = np.array([_geometric_phi(lengths, p, 1) for p in psi])
    rep = fr.defect_check(lengths, psi, good)
    assert rep.defect_free and rep.max_trace_error_deg < 1e-9
    mixed = good.copy()
    mixed[2] = _geometric_phi(lengths, psi[2], -1)    # point 3 on the other assembly branch
    rep = fr.defect_check(lengths, psi, mixed)
    assert not rep.defect_free and 'branch defect' in rep.reason and '3' in rep.reason
    # triple-rocker: the loop closes only for 22.3 <= psi <= 337.7 deg; going from 330 deg
    # up to 390 deg (= 30 deg) crosses psi = 0 -> circuit defect, the other way round is fine
    tri = [1.0, 0.6, 2.0, 1.5]
    assert fr.defect_check(tri, np.radians([30.0, 330.0]),
                           [_geometric_phi(tri, p, 1) for p in np.radians([30.0, 330.0])]).defect_free
    psi2 = np.radians([330.0, 390.0])
    phi2 = np.array([_geometric_phi(tri, p, 1) for p in psi2])
    rep = fr.defect_check(tri, psi2, phi2)
    assert not rep.defect_free and 'circuit defect' in rep.reason


def test_paper_solutions_in_our_equations():
    """The printed 4-point solution satisfies Eq. 18 to its 4-digit rounding; the printed
    5-point solution misses precision point 5 (a finding, docs/fourbar_synthesis.md)."""
    p4 = fr.paper_solution(4)
    assert 1e-6 < p4.max_residual < 1e-4
    p5 = fr.paper_solution(5)
    assert np.max(np.abs(p5.residuals[:4])) < 2e-4
    assert abs(p5.residuals[4]) > 1e-2
    assert p5.defect.trace_error_deg[4] > 5.0          # the output misses phi_5 by ~6 deg
    # Eq. 14 from the printed k reproduces the printed Table 3 lengths to rounding
    for n in (4, 5):
        s = fr.paper_solution(n)
        assert np.allclose(s.lengths, fr.PAPER_SOLUTIONS[n]['lengths'], atol=1e-3)
