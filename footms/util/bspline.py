"""Interpolating natural B-splines of odd degree in numpy (no scipy.interpolate import: 0.3-0.7 s).

:class:`InterpolatingSpline` is the spline ``scipy.interpolate.make_interp_spline(x, y, k=2m-1,
bc_type=(cond, cond))`` builds with ``cond`` the zero derivatives of orders ``m .. 2m-2`` at both
ends (a natural spline: OpenSim's GCVSpline with zero error variance, the natural cubic for
``m = 2``): the same knots (the data points, the end ones repeated ``k + 1`` times), the same
collocation equations, solved as a block-tridiagonal system checked by its residual, else by a
banded LU with partial pivoting (:func:`solve_banded`), and
evaluated by de Boor's algorithm, derivatives through the derivative's B-spline coefficients.
:class:`NaturalCubic` is the same spline for ``m = 2`` from the classic tridiagonal system of the
second derivatives (cheaper for the long force-plate records); :func:`interpolating_spline` picks.
"""
from __future__ import annotations

import numpy as np

from footms.util.recurrence import linear_recurrence

__all__ = ["BLOCK_ROWS", "InterpolatingSpline", "NaturalCubic", "interpolating_spline", "solve_banded"]

#: rows per block of the block-tridiagonal solve (a multiple of the bandwidth): a few LAPACK calls
#: on small dense blocks instead of a Python step per row
BLOCK_ROWS = 48


def solve_banded(rows: np.ndarray, first: np.ndarray, b: np.ndarray, kl: int, ku: int) -> np.ndarray:
    """Solve ``A x = b`` for a banded ``A``.

    First as a block-tridiagonal system (dense LAPACK solves on blocks of :data:`BLOCK_ROWS` rows),
    kept when its residual is at round-off level; otherwise by Gaussian elimination with partial
    pivoting along the band (a Python step per row).

    Parameters
    ----------
    rows : array (n, w)
        Row ``i`` of ``A`` holds ``rows[i, j]`` at column ``first[i] + j`` (zeros elsewhere); every
        non-zero of row ``i`` lies in columns ``i - kl .. i + ku``.
    first : array (n,) int
        The column of ``rows[i, 0]``.
    b : array (n, ...)
        Right-hand sides.
    kl, ku : int
        Lower and upper bandwidths.

    Returns
    -------
    ndarray (n, ...)
        ``x``. Raises ``numpy.linalg.LinAlgError`` when ``A`` is singular.
    """
    n = rows.shape[0]
    b = np.array(b, dtype=float, copy=True)
    shape = b.shape
    rhs = b.reshape(n, -1)
    cols = first[:, None] + np.arange(rows.shape[1])[None, :]
    ok = rows != 0.0
    if np.any(ok & ((cols < np.arange(n)[:, None] - kl) | (cols > np.arange(n)[:, None] + ku))):
        raise ValueError("a non-zero lies outside the bandwidths")
    x = _block_tridiagonal(rows, cols, ok, rhs, max(kl, ku, 1))
    if x is not None:
        return x.reshape(shape)
    span = kl + ku + 1  # a row in the window: columns j .. j + kl + ku
    dense = np.zeros((n + kl + 1, span))  # row i over columns i - kl .. i + ku (rows past n: zero)
    pos = first[:, None] + np.arange(rows.shape[1])[None, :] - np.arange(n)[:, None] + kl
    ok = rows != 0.0
    if np.any(ok & ((pos < 0) | (pos >= span))):
        raise ValueError("a non-zero lies outside the bandwidths")
    dense[np.broadcast_to(np.arange(n)[:, None], rows.shape)[ok], pos[ok]] = rows[ok]
    rhs = np.vstack([rhs, np.zeros((kl + 1, rhs.shape[1]))])
    # window: rows j .. j + kl over columns j .. j + kl + ku (row j + i holds its columns from j + i - kl)
    win = np.zeros((kl + 1, span))
    for i in range(kl + 1):
        win[i, : span - (kl - i)] = dense[i, kl - i:]
    wr = rhs[: kl + 1].copy()
    upper = np.zeros((n, span))
    y = np.zeros((n, rhs.shape[1]))
    for j in range(n):
        p = int(np.argmax(np.abs(win[:, 0])))
        if win[p, 0] == 0.0:
            raise np.linalg.LinAlgError("singular matrix")
        if p:
            win[[0, p]] = win[[p, 0]]
            wr[[0, p]] = wr[[p, 0]]
        piv = win[0]
        f = win[1:, 0] / piv[0]
        win[1:] -= f[:, None] * piv[None, :]
        wr[1:] -= f[:, None] * wr[0][None, :]
        upper[j] = piv
        y[j] = wr[0]
        win[:-1, :-1] = win[1:, 1:]
        win[:-1, -1] = 0.0
        wr[:-1] = wr[1:]
        nxt = j + kl + 1  # the row entering the window, over columns j + 1 .. j + span
        win[-1] = dense[nxt] if nxt < n else 0.0
        wr[-1] = rhs[nxt]
    x = np.zeros((n + span, rhs.shape[1]))
    for j in range(n - 1, -1, -1):
        u = upper[j]
        x[j] = (y[j] - u[1:] @ x[j + 1: j + span]) / u[0]
    return x[:n].reshape(shape)


def _block_tridiagonal(rows: np.ndarray, cols: np.ndarray, ok: np.ndarray, rhs: np.ndarray,
                       band: int) -> np.ndarray | None:
    """Block-tridiagonal (block Thomas) solve of the banded system, or None where it is not safe.

    The rows are cut into blocks of ``s`` (a multiple of ``band``, at most :data:`BLOCK_ROWS`), so
    the matrix is block tridiagonal; each step is one dense LAPACK solve with partial pivoting inside
    its diagonal block. Pivoting does not cross blocks, so the result is kept only when the residual
    is at round-off level (per right-hand side, ``max |A x - b|`` at most 1e-12 of ``max (|A| |x| +
    |b|)``, a normwise backward error); None otherwise (a
    singular diagonal block included), and the caller eliminates with full partial pivoting.

    Parameters
    ----------
    rows, cols, ok : arrays (n, w)
        The non-zeros of row ``i`` (``rows[i, j]`` at column ``cols[i, j]``; ``ok`` where non-zero).
    rhs : array (n, r)
    band : int
        ``max(kl, ku)``.

    Returns
    -------
    ndarray (n, r) or None
    """
    n, r = rhs.shape
    s = max(band, (BLOCK_ROWS // band) * band)
    nb = -(-n // s)
    N = nb * s
    # strip[i] = block row i over the block columns i-1, i, i+1 (3s columns); padding rows are the identity
    strip = np.zeros((nb, s, 3 * s))
    ri = np.broadcast_to(np.arange(n)[:, None], rows.shape)[ok]
    ci = cols[ok]
    blk = ri // s
    strip[blk, ri % s, ci - (blk - 1) * s] = rows[ok]
    pad = np.arange(n, N)
    strip[pad // s, pad % s, s + pad % s] = 1.0
    b = np.zeros((N, r))
    b[:n] = rhs
    b = b.reshape(nb, s, r)
    C = np.zeros((nb, s, s))
    d = np.zeros((nb, s, r))
    try:
        for i in range(nb):
            D, U = strip[i, :, s:2 * s], strip[i, :, 2 * s:]
            bi = b[i]
            if i:
                L = strip[i, :, :s]
                D = D - L @ C[i - 1]
                bi = bi - L @ d[i - 1]
            sol = np.linalg.solve(D, np.hstack([U, bi]))
            C[i], d[i] = sol[:, :s], sol[:, s:]
    except np.linalg.LinAlgError:
        return None
    x = np.zeros((nb, s, r))
    x[-1] = d[-1]
    for i in range(nb - 2, -1, -1):
        x[i] = d[i] - C[i] @ x[i + 1]
    x = x.reshape(N, r)[:n]
    if not np.all(np.isfinite(x)):
        return None
    xa = x[np.where(ok, cols, 0)]  # (n, w, r)
    w = np.where(ok, rows, 0.0)[:, :, None]
    res = np.abs((w * xa).sum(axis=1) - rhs)
    scale = (np.abs(w) * np.abs(xa)).sum(axis=1) + np.abs(rhs)
    if np.any(res.max(axis=0) > 1e-12 * scale.max(axis=0)):  # normwise, per right-hand side
        return None
    return x


def _interval(t: np.ndarray, k: int, n: int, x: np.ndarray) -> np.ndarray:
    """Index ``l`` of the knot interval ``t[l] <= x < t[l+1]`` (clipped to ``k .. n-1``) of each ``x``."""
    return np.clip(np.searchsorted(t, x, side="right") - 1, k, n - 1)


def _de_boor(t: np.ndarray, k: int, c: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Values (M, ...) at ``x`` (M,) of the degree-``k`` spline with knots ``t`` and coefficients ``c`` (n, ...)."""
    n = c.shape[0]
    if k == 0:
        return c[_interval(t, 0, n, x)]
    lo = _interval(t, k, n, x)
    d = np.stack([c[lo - k + j] for j in range(k + 1)], axis=1)  # (M, k+1, ...)
    extra = (slice(None),) + (None,) * (c.ndim - 1)
    for r in range(1, k + 1):
        for j in range(k, r - 1, -1):
            i = lo - k + j
            den = t[i + k + 1 - r] - t[i]
            alpha = np.where(den > 0, (x - t[i]) / np.where(den > 0, den, 1.0), 0.0)[extra]
            d[:, j] = (1.0 - alpha) * d[:, j - 1] + alpha * d[:, j]
    return d[:, k]


def _derivative(t: np.ndarray, k: int, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Knots and coefficients of the derivative (degree ``k - 1``) of a degree-``k`` spline."""
    n = c.shape[0]
    den = t[k + 1: n + k] - t[1:n]
    fac = np.where(den > 0, k / np.where(den > 0, den, 1.0), 0.0)
    fac = fac.reshape((-1,) + (1,) * (c.ndim - 1))
    return t[1:-1], fac * (c[1:] - c[:-1])


class InterpolatingSpline:
    """The natural interpolating spline of degree ``k = 2m - 1`` through ``(x, y)``.

    Parameters
    ----------
    x : array (N,)
        Strictly increasing abscissae, N >= 2.
    y : array (N, ...)
        Values, any trailing shape.
    m : int
        Half order, 1..4 (degree 1, 3, 5, 7): derivatives of orders ``m .. 2m-2`` are zero at both ends.

    Attributes
    ----------
    t : ndarray (N + 2k,)
        Knots. ``c`` : ndarray (N + k - 1, ...), the B-spline coefficients. ``k`` : int, the degree.
    """

    def __init__(self, x, y, m: int):
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        k = 2 * int(m) - 1
        N = x.shape[0]
        if x.ndim != 1 or N < 2 or y.shape[0] != N:
            raise ValueError(f"x {x.shape} and y {y.shape}: need the same length, at least 2")
        t = np.concatenate([np.full(k + 1, x[0]), x[1:-1], np.full(k + 1, x[-1])])
        n = N + k - 1
        nb = m - 1  # derivative conditions per end
        rows = np.zeros((n, k + 1))
        first = np.zeros(n, dtype=int)
        # left end: derivatives of orders m .. 2m-2 at x[0] (only B_0 .. B_k are non-zero there)
        for q, order in enumerate(range(m, 2 * m - 1)):
            rows[q] = self._basis_derivative(t, k, n, x[0], order, 0)
            first[q] = 0
        # interpolation at every data point
        lo = _interval(t, k, n, x)
        eye = np.broadcast_to(np.eye(k + 1), (N, k + 1, k + 1))
        d = eye.copy()
        for r in range(1, k + 1):
            for j in range(k, r - 1, -1):
                i = lo - k + j
                den = t[i + k + 1 - r] - t[i]
                alpha = np.where(den > 0, (x - t[i]) / np.where(den > 0, den, 1.0), 0.0)[:, None]
                d[:, j] = (1.0 - alpha) * d[:, j - 1] + alpha * d[:, j]
        rows[nb: nb + N] = d[:, k]
        first[nb: nb + N] = lo - k
        # right end
        for q, order in enumerate(range(m, 2 * m - 1)):
            rows[nb + N + q] = self._basis_derivative(t, k, n, x[-1], order, n - k - 1)
            first[nb + N + q] = n - k - 1
        rhs = np.zeros((n,) + y.shape[1:])
        rhs[nb: nb + N] = y
        self.t, self.k, self.m = t, k, int(m)
        self.c = solve_banded(rows, first, rhs, k, k)
        self._deriv = {0: (t, self.c)}

    @staticmethod
    def _basis_derivative(t, k, n, x0: float, order: int, start: int) -> np.ndarray:
        """Derivative of order ``order`` at ``x0`` of the basis functions ``start .. start + k`` (k+1,)."""
        e = np.zeros((n, k + 1))
        e[start: start + k + 1] = np.eye(k + 1)
        tt, cc = t, e
        for kk in range(k, k - order, -1):
            tt, cc = _derivative(tt, kk, cc)
        return _de_boor(tt, k - order, cc, np.array([x0]))[0]

    def __call__(self, x, nu: int = 0) -> np.ndarray:
        """Value (``nu`` = 0) or ``nu``-th derivative at ``x`` (array (M,) or scalar; outside the data: the
        end polynomial piece continued)."""
        x = np.asarray(x, dtype=float)
        if nu > self.k:
            return np.zeros(x.shape + self.c.shape[1:])
        for d in range(1, nu + 1):  # derivative coefficients, each from the one before (kept)
            if d not in self._deriv:
                self._deriv[d] = _derivative(*self._deriv[d - 1][:1], self.k - d + 1, self._deriv[d - 1][1])
        tt, cc = self._deriv[nu]
        out = _de_boor(tt, self.k - nu, cc, np.atleast_1d(x).ravel())
        return out.reshape(x.shape + self.c.shape[1:])


class NaturalCubic:
    """The natural cubic spline through ``(x, y)`` (zero second derivative at both ends).

    The knots' second derivatives solve the symmetric, diagonally dominant tridiagonal system
    ``h[i-1] M[i-1] + 2 (h[i-1] + h[i]) M[i] + h[i] M[i+1] = 6 (slope[i] - slope[i-1])`` (Thomas'
    algorithm; no pivoting needed); each piece is then a cubic in ``x - x[i]``.

    Parameters
    ----------
    x : array (N,)
        Strictly increasing abscissae, N >= 2.
    y : array (N, ...)
        Values, any trailing shape.
    """

    k = 3
    m = 2

    def __init__(self, x, y):
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        N = x.shape[0]
        if x.ndim != 1 or N < 2 or y.shape[0] != N:
            raise ValueError(f"x {x.shape} and y {y.shape}: need the same length, at least 2")
        trail = y.shape[1:]
        yy = y.reshape(N, -1)
        h = np.diff(x)
        slope = np.diff(yy, axis=0) / h[:, None]
        M = np.zeros_like(yy)
        if N > 2:
            rhs = 6.0 * (slope[1:] - slope[:-1])  # (N-2, C)
            diag = 2.0 * (h[:-1] + h[1:])
            n = N - 2
            # Thomas' algorithm as two first-order linear recurrences (forward elimination, back
            # substitution), each solved block-wise in numpy (:func:`footms.util.recurrence.linear_recurrence`)
            lower = np.concatenate([[0.0], h[1:-1]])  # sub-diagonal of rows 1 .. n-1
            upper = h[1:-1]
            cp = np.zeros(n)
            inv = np.zeros(n)
            dl, ll, ul = diag.tolist(), lower.tolist(), upper.tolist()
            c_prev = 0.0
            for i in range(n):  # the factorization depends on x only: plain floats
                v = 1.0 / (dl[i] - ll[i] * c_prev)
                inv[i] = v
                c_prev = ul[i] * v if i < n - 1 else 0.0
                cp[i] = c_prev
            dp = linear_recurrence(-lower * inv, rhs * inv[:, None])
            Mi = linear_recurrence(-cp[::-1], dp[::-1])[::-1]
            M[1:-1] = Mi
        self.x = x
        self._trail = trail
        # piece i: y[i] + b dx + c dx^2 + d dx^3 on [x[i], x[i+1]]
        self._coef = np.stack([yy[:-1], slope - h[:, None] * (2.0 * M[:-1] + M[1:]) / 6.0, M[:-1] / 2.0,
                               (M[1:] - M[:-1]) / (6.0 * h[:, None])], axis=1)  # (N-1, 4, C)

    def __call__(self, x, nu: int = 0) -> np.ndarray:
        """Value (``nu`` = 0) or ``nu``-th derivative at ``x`` (array (M,) or scalar; outside the data: the
        end piece continued)."""
        x = np.asarray(x, dtype=float)
        flat = np.atleast_1d(x).ravel()
        idx = np.clip(np.searchsorted(self.x, flat, side="right") - 1, 0, self.x.shape[0] - 2)
        dx = (flat - self.x[idx])[:, None]
        c = self._coef[idx]  # (M, 4, C)
        out = np.zeros((flat.shape[0], c.shape[2]))
        for p in range(3, nu - 1, -1):  # Horner on the nu-th derivative
            fac = float(np.prod(np.arange(p - nu + 1, p + 1))) if nu else 1.0
            out = out * dx + fac * c[:, p]
        return out.reshape(x.shape + self._trail)


def interpolating_spline(x, y, m: int):
    """The natural interpolating spline of degree ``2m - 1`` (:class:`NaturalCubic` for ``m = 2``, else
    :class:`InterpolatingSpline`); call it as ``spl(x, nu)``."""
    return NaturalCubic(x, y) if int(m) == 2 else InterpolatingSpline(x, y, m)
