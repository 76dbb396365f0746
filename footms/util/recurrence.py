"""First-order linear recurrences ``y[i] = a[i] y[i-1] + b[i]`` solved block-wise in numpy.

The sequential loop a recursive filter or a tridiagonal (Thomas) sweep needs costs a numpy call per
row in Python; :func:`linear_recurrence` does the same with a few array operations per block of rows.
Used by the natural cubic spline (:mod:`footms.util.bspline`), OpenSim's IIR low-pass
(:mod:`footms.analyses.signal`) and the Butterworth filter (:mod:`footms.util.butterworth`).
"""
from __future__ import annotations

import numpy as np

__all__ = ["linear_recurrence"]


def linear_recurrence(a: np.ndarray, b: np.ndarray, block: int = 32) -> np.ndarray:
    """``y[0] = b[0]``, ``y[i] = a[i] y[i-1] + b[i]`` for (n,) ``a`` and (n, C) ``b``, in numpy.

    Parameters
    ----------
    a : array (n,)
        The factors (real or complex); ``a[0]`` is not used.
    b : array (n, C)
        The inputs, C independent columns (real or complex).
    block : int
        Rows per block.

    Returns
    -------
    ndarray (n, C)
        ``y``, of the common type of ``a`` and ``b``.

    Notes
    -----
    Within blocks of ``block`` rows the solution from a zero start is ``P[i] cumsum(b[j] / P[j])``
    (``P`` the running product of ``a`` in the block); the blocks' ends are then chained in a short
    loop and each block adds ``P[i]`` times the value carried in. Products too small to divide by
    (|a| tiny, e.g. nearly repeated abscissae) take the plain row-by-row loop instead.
    """
    n, C = b.shape
    dtype = np.result_type(a, b, float)
    nb = -(-n // block)
    pad = nb * block - n
    aa = np.concatenate([a, np.ones(pad)]).reshape(nb, block).copy()
    aa[:, 0] = 1.0  # the carried-in value enters through P[i] below
    bb = np.concatenate([b, np.zeros((pad, C))]).reshape(nb, block, C)
    P = np.cumprod(aa, axis=1)
    if not np.all(np.isfinite(P)) or np.min(np.abs(P)) < 1e-200:
        y = np.empty(b.shape, dtype=dtype)
        y[0] = b[0]
        for i in range(1, n):
            y[i] = a[i] * y[i - 1] + b[i]
        return y
    local = P[:, :, None] * np.cumsum(bb / P[:, :, None], axis=1)
    first = np.concatenate([a, np.ones(pad)]).reshape(nb, block)[:, 0]  # a at each block's first row
    carry = np.zeros((nb, C), dtype=dtype)  # y just before each block
    y_prev = np.zeros(C, dtype=dtype)
    for k in range(nb):
        carry[k] = y_prev
        y_prev = local[k, -1] + P[k, -1] * first[k] * y_prev
    y = local + (P * first[:, None])[:, :, None] * carry[:, None, :]
    return y.reshape(nb * block, C)[:n]
