"""models.small_lu, the LU the 3PRR's and the continuum's kernels solve their small systems with:
agreement with LAPACK to rounding, and LAPACK's refusals (singular, not finite)."""
import numpy as np
import pytest

from admt_ros.models import small_lu as L


@pytest.mark.parametrize('n', [3, 8, 9])
def test_agrees_with_lapack(n):
    rng = np.random.default_rng(n)
    for _ in range(50):
        A = rng.standard_normal((n, n)) + n * np.eye(n) * rng.choice([0.0, 1.0])
        b = rng.standard_normal(n)
        B = rng.standard_normal((n, 3))
        scale = np.linalg.cond(A)
        x = L.solve(A, b)
        assert np.allclose(x, np.linalg.solve(A, b), rtol=0, atol=1e-13 * scale * np.abs(x).max())
        F, piv = L.lu(A)
        X = L.lu_solve_columns(F, piv, B)
        assert np.allclose(X, np.linalg.solve(A, B), rtol=0, atol=1e-13 * scale * np.abs(X).max())
        assert np.array_equal(L.lu_solve(F, piv, b), x)       # one factorisation, every right-hand side


def test_refuses_what_lapack_refuses():
    A = np.arange(9.0).reshape(3, 3)          # rank 2
    with pytest.raises(np.linalg.LinAlgError):
        L.solve(np.zeros((3, 3)), np.ones(3))
    with pytest.raises(np.linalg.LinAlgError):
        L.solve(np.array([[1.0, 2.0], [2.0, 4.0]]), np.ones(2))
    B = np.eye(3)
    B[1, 1] = np.nan
    with pytest.raises(np.linalg.LinAlgError):
        L.solve(B, np.ones(3))
    assert np.all(np.isfinite(L.solve(A + np.eye(3), np.ones(3))))
