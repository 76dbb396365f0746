"""Spline coefficients, computed exactly as OpenSim computes them (numpy).

A spline segment ``k`` is evaluated as
``y[k] + dx*(b[k] + dx*(c[k] + dx*d[k]))`` with ``dx = x - x[k]``.
"""
from __future__ import annotations

import math

import numpy as np

from footms.util.bspline import interpolating_spline

__all__ = ["simm_spline_coefficients", "natural_spline_coefficients", "gcv_spline_pieces"]

_TINY = 1.0e-20  # OpenSim's TINY_NUMBER guard against zero-width intervals


def simm_spline_coefficients(x, y) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Coefficients (b, c, d) of SIMM's cubic spline through (x, y).

    ``x``, ``y`` are (n,) float knots (``x`` increasing, in the units of the
    function's argument and value); ``b``, ``c``, ``d`` are (n,) float, the
    first-, second- and third-order coefficients of ``y[i] + b[i] dx + c[i]
    dx^2 + d[i] dx^3`` on ``[x[i], x[i+1]]``. This is the Forsythe, Malcolm & Moler (1977) spline with end conditions
    from divided differences (third derivatives matched at the ends), as in
    OpenSim's ``SimmSpline::calcCoefficients``. Two points give a line.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    n = x.size
    b = np.zeros(n)
    c = np.zeros(n)
    d = np.zeros(n)
    if n < 2:
        return b, c, d
    if n == 2:
        t = max(_TINY, x[1] - x[0])
        b[:] = (y[1] - y[0]) / t
        return b, c, d
    nm1, nm2 = n - 1, n - 2
    # tridiagonal system: b = diagonal, d = off-diagonal, c = right-hand side
    d[0] = max(_TINY, x[1] - x[0])
    c[1] = (y[1] - y[0]) / d[0]
    for i in range(1, nm1):
        d[i] = max(_TINY, x[i + 1] - x[i])
        b[i] = 2.0 * (d[i - 1] + d[i])
        c[i + 1] = (y[i + 1] - y[i]) / d[i]
        c[i] = c[i + 1] - c[i]
    b[0] = -d[0]
    b[nm1] = -d[nm2]
    c[0] = 0.0
    c[nm1] = 0.0
    if n > 3:
        d31 = max(_TINY, x[3] - x[1])
        d20 = max(_TINY, x[2] - x[0])
        d1 = max(_TINY, x[nm1] - x[n - 3])
        d2 = max(_TINY, x[nm2] - x[n - 4])
        d30 = max(_TINY, x[3] - x[0])
        d3 = max(_TINY, x[nm1] - x[n - 4])
        c[0] = c[2] / d31 - c[1] / d20
        c[nm1] = c[nm2] / d1 - c[n - 3] / d2
        c[0] = c[0] * d[0] * d[0] / d30
        c[nm1] = -c[nm1] * d[nm2] * d[nm2] / d3
    for i in range(1, n):  # forward elimination
        t = d[i - 1] / b[i - 1]
        b[i] -= t * d[i - 1]
        c[i] -= t * c[i - 1]
    c[nm1] /= b[nm1]  # back substitution
    for i in range(nm2, -1, -1):
        c[i] = (c[i] - d[i] * c[i + 1]) / b[i]
    b[nm1] = (y[nm1] - y[nm2]) / d[nm2] + d[nm2] * (c[nm2] + 2.0 * c[nm1])
    for i in range(nm1):
        b[i] = (y[i + 1] - y[i]) / d[i] - d[i] * (c[i + 1] + 2.0 * c[i])
        d[i] = (c[i + 1] - c[i]) / d[i]
        c[i] *= 3.0
    c[nm1] *= 3.0
    d[nm1] = d[nm2]
    return b, c, d


def natural_spline_coefficients(x, y) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Coefficients (b, c, d) of the natural cubic spline (zero curvature at ends).

    ``x``, ``y`` (n,) float knots (``x`` increasing); returns three (n,) float
    arrays in the same piecewise form as :func:`simm_spline_coefficients`.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    n = x.size
    if n < 3:
        b = np.full(n, (y[-1] - y[0]) / max(_TINY, x[-1] - x[0]) if n == 2 else 0.0)
        return b, np.zeros(n), np.zeros(n)
    cs = interpolating_spline(x, y, 2)  # the natural cubic
    b = cs(x, 1)
    c = np.append(cs(x[:-1], 2) / 2.0, 0.0)
    d = np.append(cs(x[:-1], 3) / 6.0, 0.0)
    return b, c, d


def gcv_spline_pieces(x, y, half_order: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Piecewise polynomials of OpenSim's interpolating GCVSpline (error variance 0).

    Woltring's GCVSPL with zero error variance interpolates the data with
    the natural spline of degree ``2m - 1`` (``m = half_order``): the
    derivatives of orders ``m .. 2m - 2`` are zero at both ends. Simbody's
    ``splder`` continues it outside the data as the degree ``m - 1``
    polynomial that it is there (the Taylor polynomial at the end knot).

    Parameters
    ----------
    x, y : array (n,)
        Strictly increasing knots and values; ``n >= 2m``.
    half_order : int
        ``m`` in 1..4 (degree 1, 3, 5 or 7).

    Returns
    -------
    breaks : ndarray (n,)
        The knots.
    pieces : ndarray (n - 1, 2m)
        Coefficients of ``sum_j c_j (x - x_k)^j`` on ``[x_k, x_{k+1}]``,
        lowest power first.
    below, above : ndarray (m,)
        Taylor coefficients (lowest power first) about ``x[0]`` and
        ``x[-1]`` used outside the data.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    m = int(half_order)
    deg = 2 * m - 1
    spl = interpolating_spline(x, y, m)  # = scipy's make_interp_spline with these end conditions
    # the piece on [x_k, x_k+1] from its derivatives at x_k (evaluated on that piece)
    fact_all = np.array([math.factorial(j) for j in range(deg + 1)], dtype=float)
    pieces_arr = np.column_stack([spl(x[:-1], j) / fact_all[j] for j in range(deg + 1)]).reshape(x.size - 1, deg + 1)
    fact = fact_all[:m]
    below = np.array([float(spl(x[:1], j)[0]) for j in range(m)]) / fact
    above = np.array([float(spl(x[-1:], j)[0]) for j in range(m)]) / fact
    return x, pieces_arr, below, above
