"""footms.util.bspline: the numpy natural splines against scipy's make_interp_spline (an independent
implementation of the same spline) and the banded solver against numpy's dense solve."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.interpolate

from footms.util.bspline import BLOCK_ROWS, InterpolatingSpline, NaturalCubic, interpolating_spline, solve_banded


def _scipy_natural(x, y, m):
    k = 2 * m - 1
    if k == 1:
        return scipy.interpolate.make_interp_spline(x, y, k=1)
    cond = [(j, np.zeros(y.shape[1:])) for j in range(m, 2 * m - 1)]
    return scipy.interpolate.make_interp_spline(x, y, k=k, bc_type=(cond, cond))


@pytest.mark.parametrize("m", [1, 2, 3, 4])
@pytest.mark.parametrize("n", [9, 120, 600])
def test_natural_splines_equal_scipys(m, n):
    rng = np.random.default_rng(10 * m + n)
    x = np.cumsum(rng.uniform(0.005, 0.03, n))
    y = np.column_stack([np.sin(7 * x), np.cos(3 * x) + 0.01 * rng.normal(size=n)])
    ref = _scipy_natural(x, y, m)
    at = np.linspace(x[0] - 0.02, x[-1] + 0.02, 301)
    splines = [InterpolatingSpline(x, y, m)] + ([NaturalCubic(x, y)] if m == 2 else [])
    assert isinstance(interpolating_spline(x, y, m), type(splines[-1]))
    for spl in splines:
        for nu in range(2 * m):
            r = ref(at, nu)
            np.testing.assert_allclose(spl(at, nu), r, atol=1e-8 * max(1.0, np.abs(r).max()), err_msg=f"nu={nu}")
        assert spl(0.5 * (x[3] + x[4])).shape == (2,)


def test_natural_cubic_of_a_line_is_the_line():
    x = np.array([0.0, 0.3, 0.35, 1.0, 2.5])
    spl = NaturalCubic(x, 2.0 * x - 1.0)
    t = np.linspace(-1, 3, 17)
    np.testing.assert_allclose(spl(t), 2.0 * t - 1.0, atol=1e-14)
    np.testing.assert_allclose(spl(t, 1), 2.0, atol=1e-13)
    np.testing.assert_allclose(spl(t, 2), 0.0, atol=1e-12)


@pytest.mark.parametrize("n, singular_block", [(7, False), (40, False), (5 * BLOCK_ROWS + 3, False),
                                               (5 * BLOCK_ROWS + 3, True)])
def test_solve_banded_equals_dense_solve_with_pivoting(n, singular_block):
    """Blocks of BLOCK_ROWS rows; with a singular diagonal block (the matrix is not singular) the
    elimination with pivoting across blocks."""
    rng = np.random.default_rng(3)
    kl, ku = 2, 3
    A = np.zeros((n, n))
    for i in range(n):
        for j in range(max(0, i - kl), min(n, i + ku + 1)):
            A[i, j] = rng.normal()
    A[0, 0] = 0.0  # needs a row swap
    if singular_block:  # a row of the first diagonal block is zero; the row keeps its upper-band entries
        r = BLOCK_ROWS - 1
        A[r, r - kl: r + 1] = 0.0
        assert np.linalg.matrix_rank(A[:BLOCK_ROWS, :BLOCK_ROWS]) < BLOCK_ROWS
    b = rng.normal(size=(n, 2))
    first = np.clip(np.arange(n) - kl, 0, None)
    rows = np.array([np.pad(A[i, first[i]: first[i] + kl + ku + 1], (0, max(0, first[i] + kl + ku + 1 - n)))
                     for i in range(n)])
    np.testing.assert_allclose(solve_banded(rows, first, b, kl, ku), np.linalg.solve(A, b), atol=1e-9)
    with pytest.raises(np.linalg.LinAlgError):
        solve_banded(np.zeros_like(rows), first, b, kl, ku)
