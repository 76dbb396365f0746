"""Digital Butterworth low-pass design and zero-phase filtering, in numpy.

:func:`butter_lowpass_design` is ``scipy.signal.butter(order, wn)`` (the analogue prototype's
poles ``-exp(i pi (2k - N + 1) / 2N)``, pre-warped to ``4 tan(pi wn / 2)``, bilinear transform at
``fs = 2``) and :func:`filtfilt` is ``scipy.signal.filtfilt(b, a, x, axis, padtype="odd",
padlen)``, to round-off, without importing ``scipy.signal`` (about a second at every start of a
command, SciPy 1.17).

How :func:`filtfilt` filters (the same steps as SciPy's): the signal is extended at both ends by
``padlen`` samples reflected about its end values (odd extension); each pass starts in the
filter's steady state for the pass's first input (SciPy's ``lfilter_zi`` scaled by it), which for a
linear filter is that input times the DC gain plus the zero-state response to the signal minus
it; the zero-state response is the FIR part ``b`` followed by one first-order recurrence per pole
(:func:`footms.util.recurrence.linear_recurrence`, exact in exact arithmetic); forward, then
backward over the reversed result, then the extension is cut off.
"""
from __future__ import annotations

import math

import numpy as np

from footms.util.recurrence import linear_recurrence

__all__ = ["ButterworthLowpass", "butter_lowpass_design", "filtfilt"]


class ButterworthLowpass:
    """A digital Butterworth low-pass: transfer function coefficients and poles.

    Attributes
    ----------
    b, a : ndarray (order + 1,)
        Numerator and denominator of ``H(z)`` in powers of ``z^-1`` (``a[0] = 1``): what
        ``scipy.signal.butter(order, wn)`` returns.
    poles : ndarray (order,) complex
        The poles ``p_k`` (``A(z) = prod(1 - p_k z^-1)``), inside the unit circle.
    """

    def __init__(self, b: np.ndarray, a: np.ndarray, poles: np.ndarray):
        self.b, self.a, self.poles = b, a, poles

    @property
    def dc_gain(self) -> float:
        """``H(1) = sum(b) / sum(a)``."""
        return float(np.sum(self.b) / np.sum(self.a))


def butter_lowpass_design(order: int, wn: float) -> ButterworthLowpass:
    """Butterworth low-pass of ``order`` with cut-off ``wn``, a fraction of the Nyquist frequency.

    Parameters
    ----------
    order : int
        >= 1.
    wn : float
        Cut-off / (sampling rate / 2), in (0, 1).
    """
    order = int(order)
    if order < 1:
        raise ValueError(f"filter order must be at least 1, got {order}")
    if not 0.0 < wn < 1.0:
        raise ValueError(f"cut-off must be between 0 and the Nyquist frequency (0 < wn < 1), got {wn!r}")
    fs2 = 4.0  # twice the sampling rate of the normalized design (fs = 2)
    warped = 2.0 * 2.0 * math.tan(math.pi * wn / 2.0)
    p_analog = -np.exp(1j * np.pi * np.arange(-order + 1, order, 2) / (2 * order)) * warped
    k = warped ** order
    poles = (fs2 + p_analog) / (fs2 - p_analog)
    k = k * np.real(1.0 / np.prod(fs2 - p_analog))
    b = k * np.poly(-np.ones(order))
    a = np.real(np.poly(poles))  # the poles come in conjugate pairs (and one real pole for odd orders)
    return ButterworthLowpass(b, a, poles)


def _zero_state(f: ButterworthLowpass, u: np.ndarray) -> np.ndarray:
    """(n, C) response of ``f`` to ``u`` (n, C) from rest (zero input before the first row)."""
    n = u.shape[0]
    fir = np.zeros_like(u)
    for j, bj in enumerate(f.b):
        if j < n:
            fir[j:] += bj * u[: n - j]
    y = fir.astype(complex)
    for p in f.poles:
        y = linear_recurrence(np.full(n, p), y)
    return y.real


def _one_pass(f: ButterworthLowpass, x: np.ndarray) -> np.ndarray:
    """One pass started in the steady state of its first row (SciPy's ``lfilter(b, a, x, zi=zi * x[0])``)."""
    x0 = x[:1]
    return f.dc_gain * x0 + _zero_state(f, x - x0)


def filtfilt(f: ButterworthLowpass, x, axis: int = 0, padlen: int = 0) -> np.ndarray:
    """Zero-phase filtering of ``x`` along ``axis``: forward and backward passes of ``f``.

    Parameters
    ----------
    f : ButterworthLowpass
    x : array (..., N, ...)
        Uniformly sampled signal(s), samples along ``axis`` (any unit; returned in it).
    axis : int
    padlen : int
        Samples of odd extension at each end, ``0 <= padlen < N``.

    Returns
    -------
    ndarray, the shape of ``x``
    """
    x = np.asarray(x, dtype=float)
    moved = np.moveaxis(x, axis, 0)
    n = moved.shape[0]
    if not 0 <= padlen < max(n, 1):
        raise ValueError(f"padlen must be in [0, {n - 1}] for {n} samples, got {padlen}")
    flat = moved.reshape(n, -1)
    if padlen:
        left = 2.0 * flat[:1] - flat[padlen:0:-1]
        right = 2.0 * flat[-1:] - flat[-2:-padlen - 2:-1]
        flat = np.vstack([left, flat, right])
    y = _one_pass(f, flat)
    y = _one_pass(f, y[::-1])[::-1]
    if padlen:
        y = y[padlen:-padlen]
    return np.moveaxis(np.ascontiguousarray(y).reshape(moved.shape), 0, axis)
