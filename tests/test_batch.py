"""footms.engine.batch.evaluate_frames against the analytic values of small functions."""
from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from footms.engine.batch import evaluate_frames


def _function():
    x = ca.SX.sym("x", 2)
    y = ca.SX.sym("y", 3)
    # a sparse 3 x 2 output (structural zeros at (1, 0) and (0, 1)) and a dense vector
    m = ca.SX(3, 2)
    m[0, 0] = ca.sin(x[0])
    m[2, 0] = x[1] * y[0]
    m[1, 1] = y[1] ** 2
    m[2, 1] = x[0] + y[2]
    return ca.Function("f", [x, y], [m, ca.vertcat(x[0] * x[1], y[2] - x[1])])


@pytest.mark.parametrize("n", [1, 7])
def test_values_and_layout(n):
    rng = np.random.default_rng(3)
    X, Y = rng.normal(size=(n, 2)), rng.normal(size=(n, 3))
    M, v = evaluate_frames(_function(), [X, Y])
    assert M.shape == (n, 6) and v.shape == (n, 2)
    full = M.reshape(n, 2, 3).transpose(0, 2, 1)  # column-major per frame
    want = np.zeros((n, 3, 2))
    want[:, 0, 0] = np.sin(X[:, 0])
    want[:, 2, 0] = X[:, 1] * Y[:, 0]
    want[:, 1, 1] = Y[:, 1] ** 2
    want[:, 2, 1] = X[:, 0] + Y[:, 2]
    np.testing.assert_allclose(full, want, rtol=1e-15, atol=0)
    np.testing.assert_allclose(v, np.column_stack([X[:, 0] * X[:, 1], Y[:, 2] - X[:, 1]]), rtol=1e-15, atol=0)


def test_repeated_calls_and_bad_shapes():
    f = _function()
    X, Y = np.ones((4, 2)), np.ones((4, 3))
    a = evaluate_frames(f, [X, Y])
    b = evaluate_frames(f, [2 * X, Y])  # the cached map, fresh memory
    assert not np.array_equal(a[1], b[1])
    np.testing.assert_array_equal(evaluate_frames(f, [X, Y])[1], a[1])
    with pytest.raises(ValueError, match="input 1"):
        evaluate_frames(f, [X, np.ones((4, 2))])
    with pytest.raises(ValueError, match="2 inputs"):
        evaluate_frames(f, [X])
    assert [o.shape for o in evaluate_frames(f, [np.zeros((0, 2)), np.zeros((0, 3))])] == [(0, 6), (0, 2)]
