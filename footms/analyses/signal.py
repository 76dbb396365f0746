"""Signal processing shared by the pipeline stages (pure functions on numpy arrays).

* :func:`butter_lowpass`: zero-lag Butterworth low-pass (``scipy.signal.filtfilt``'s steps,
  :mod:`footms.util.butterworth`), order and cut-off from the config; 6 Hz is the thesis' GRF
  setting.
* OpenSim's own coordinate filtering, replicated so footms' ID matches OpenSim's
  numbers: :func:`opensim_pad` (``Signal::Pad``), :func:`opensim_lowpass_iir`
  (``Signal::LowpassIIR``: a 3rd-order Butterworth run forward and backward),
  and :func:`opensim_filter_coordinates` (``Storage::pad(size/2)`` then
  ``Storage::lowpassIIR``, which first resamples a non-uniform time grid with
  a degree-5 spline at the smallest time step).
* :class:`NaturalSpline` / :func:`spline_derivatives`: OpenSim's ``GCVSpline``
  with error variance 0 (what ``GCVSplineSet(5, storage)`` in the
  InverseDynamicsTool and ``ExternalForce``'s degree-3 splines use) is the
  natural interpolating spline of odd degree ``2m-1``: derivatives of orders
  ``m .. 2m-2`` vanish at both ends and it continues as a polynomial of degree
  ``m-1`` outside the data.
* :func:`time_normalise` (0-100 %), :func:`mean_sd` (average over trials with SD).
  Gait events and strides: :mod:`footms.util.gait_events`.

Units: time in s, frequencies in Hz, positions in the unit of the input
(m for footms), forces in N. Arrays are time along axis 0.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from footms.io.errors import FootmsSettingError
from footms.util.bspline import interpolating_spline
from footms.util.butterworth import butter_lowpass_design, filtfilt
from footms.util.recurrence import linear_recurrence
from footms.util.gates import check_cutoff

__all__ = [
    "butter_lowpass",
    "opensim_pad",
    "opensim_lowpass_iir",
    "opensim_filter_coordinates",
    "opensim_find_index",
    "NaturalSpline",
    "spline_derivatives",
    "time_normalise",
    "mean_sd",
]

#: SimTK::Eps, the tolerance OpenSim uses to decide a time grid is non-uniform.
SIMTK_EPS = float(np.finfo(float).eps)
#: Storage::MAX_RESAMPLE_SIZE.
MAX_RESAMPLE_SIZE = 100000


# ------------------------------------------------------------------ filters
def butter_lowpass(x, fs: float, cutoff: float, order: int = 2, axis: int = 0, *,
                   setting: str = "cut-off", source: str = "") -> np.ndarray:
    """Zero-lag Butterworth low-pass: ``filtfilt`` of an ``order``-th order filter.

    Parameters
    ----------
    x : (..., N, ...) float
        Signal, any unit, time (N samples) along ``axis``, uniform sampling.
    fs : float
        Sampling rate, Hz.
    cutoff : float
        Cut-off frequency of the single-pass filter, Hz (0 < cutoff < fs/2).
        The forward-backward pass squares the gain: at ``cutoff`` it is
        ``1/sqrt(2)`` per pass, so 0.5 overall, and the effective order doubles.
    order : int
        Order of the single-pass filter (2 for the thesis' "second order").
    axis : int
        Time axis.
    setting, source : str
        The setting (config key / flag) and the file, named in the messages.

    Returns
    -------
    ndarray
        Filtered signal, same shape; no phase lag.

    Raises
    ------
    FootmsSettingError
        A cut-off of 0 Hz or below, an order below 1.
    FootmsGateError
        Gate ``cutoff_nyquist``: a cut-off at or above half the sampling rate.
    """
    x = np.asarray(x, dtype=float)
    where = f"{source}: " if source else ""
    if not (np.isfinite(cutoff) and cutoff > 0):
        raise FootmsSettingError(f"{where}{setting}: a low-pass cut-off of {cutoff!r} Hz has no meaning; "
                                 "give a positive cut-off (or no filter)", setting, cutoff)
    check_cutoff(cutoff, fs, setting, source)
    if not (order >= 1 and float(order).is_integer()):
        raise FootmsSettingError(f"{where}{setting}: filter order must be an integer >= 1, got {order!r}",
                                 setting, order)
    f = butter_lowpass_design(int(order), cutoff / (fs / 2.0))
    n = x.shape[axis]
    padlen = min(3 * (int(order) + 1), n - 1)  # SciPy's default, 3 max(len(a), len(b)), within the signal
    return filtfilt(f, x, axis=axis, padlen=padlen)


def opensim_pad(x, pad: int) -> np.ndarray:
    """``Signal::Pad``: prepend and append ``pad`` points, reflected and negated.

    ``x[0] - (x[k] - x[0])`` before and ``x[-1] - (x[-1-k] - x[-1])`` after,
    which keeps value and slope at the ends (applied to time too, so the
    padded times extend the grid). Along axis 0; pads larger than the signal
    are done in steps, as OpenSim does. ``x`` (N, ...) float, any unit;
    returns (N + 2 pad, ...) float in that unit.
    """
    x = np.asarray(x, dtype=float)
    if pad <= 0:
        return x.copy()
    size = x.shape[0]
    if size < 2:
        raise ValueError("cannot pad a signal of fewer than 2 points")
    new_size = size + 2 * pad
    if pad >= size:
        p = size - 1
        while x.shape[0] < new_size:
            x = opensim_pad(x, p)
            p = (new_size - x.shape[0]) // 2
            if p >= x.shape[0]:
                p = x.shape[0] - 1
        return x
    before = 2.0 * x[0] - x[pad:0:-1]
    after = 2.0 * x[-1] - x[size - 2: size - 2 - pad: -1] if size - 2 - pad >= 0 else \
        2.0 * x[-1] - x[size - 2::-1][:pad]
    return np.concatenate([before, x, after], axis=0)


def opensim_lowpass_iir(x, dt: float, cutoff: float) -> np.ndarray:
    """``Signal::LowpassIIR``: 3rd-order Butterworth, forward then backward.

    Bilinear design with pre-warping ``tan(pi fc dt)``; each pass starts with
    its first three outputs equal to its inputs (as OpenSim does). A cut-off
    at or above half the sampling rate is lowered to 0.49 fs, as OpenSim does.

    Parameters
    ----------
    x : array (N, ...)
        Uniformly sampled signal, time along axis 0.
    dt : float
        Sample interval, s.
    cutoff : float
        Cut-off frequency, Hz.
    """
    x = np.asarray(x, dtype=float)
    n = x.shape[0]
    if dt <= 0 or n == 0:
        raise ValueError(f"need dt > 0 and data, got dt={dt}, N={n}")
    fs = 1.0 / dt
    fc = cutoff if cutoff < 0.5 * fs else 0.49 * fs
    wa = math.tan(2.0 * math.pi * fc * dt / 2.0)
    wa2, wa3 = wa * wa, wa * wa * wa
    denom = (wa + 1.0) * (wa * wa + wa + 1.0)
    a = [wa3 / denom, 3 * wa3 / denom, 3 * wa3 / denom, wa3 / denom]
    b1 = (3 * wa3 + 2 * wa2 - 2 * wa - 3) / denom
    b2 = (3 * wa3 - 2 * wa2 - 2 * wa + 3) / denom
    b3 = (wa - 1) * (wa2 - wa + 1) / denom

    # the recursion's poles: 1 + b1 q + b2 q^2 + b3 q^3 = (1 - p1 q)(1 - p2 q)(1 - p3 q), q the delay
    p1, p2, p3 = np.roots([1.0, b1, b2, b3])

    def one_pass(sig: np.ndarray) -> np.ndarray:
        """out[:3] = sig[:3]; out[i] = a . sig[i-3..i] - b . out[i-3..i-1] for i >= 3 (OpenSim's loop),
        as three first-order recurrences: s1 = (1 - p2 q)(1 - p3 q) out, s2 = (1 - p3 q) out."""
        flat = sig.reshape(n, -1)
        u = a[0] * flat[3:] + a[1] * flat[2:-1] + a[2] * flat[1:-2] + a[3] * flat[:-3]
        s1 = linear_recurrence(np.full(n - 2, p1), np.vstack(
            [flat[2:3] - (p2 + p3) * flat[1:2] + p2 * p3 * flat[0:1], u]))           # rows 2..n-1
        s2 = linear_recurrence(np.full(n - 1, p2), np.vstack([flat[1:2] - p3 * flat[0:1], s1]))  # 1..n-1
        out = linear_recurrence(np.full(n, p3), np.vstack([flat[0:1], s2]))         # rows 0..n-1
        out = out.real.reshape(sig.shape)
        out[:3] = sig[:3]
        return out

    if n < 4:
        return x.copy()
    fwd = one_pass(x)
    return one_pass(fwd[::-1].copy())[::-1].copy()


def opensim_find_index(time, t: float) -> int:
    """``Storage::findIndex``: last row with ``time <= t`` (0 if ``t`` precedes all).

    ``time`` (N,) float, s, increasing; ``t`` s.
    """
    time = np.asarray(time, dtype=float)
    i = int(np.searchsorted(time, t, side="right")) - 1
    return max(i, 0)


def _resample(time: np.ndarray, data: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, float]:
    """``Storage::resample(dt, 5)``: degree-5 splines evaluated from the first time by dt."""
    t0, t1 = float(time[0]), float(time[-1])
    if (t1 - t0) / dt > MAX_RESAMPLE_SIZE:
        dt = (t1 - t0) / MAX_RESAMPLE_SIZE
    grid = []
    x = t0
    while x <= t1:  # OpenSim accumulates x += dt
        grid.append(x)
        x += dt
    grid = np.asarray(grid)
    return grid, NaturalSpline(time, data, degree=5)(grid), dt


def opensim_filter_coordinates(time, data, cutoff: float, *,
                               setting: str = "lowpass_cutoff_frequency_for_coordinates",
                               source: str = "") -> tuple[np.ndarray, np.ndarray]:
    """Filter a coordinates table as OpenSim's InverseDynamicsTool does.

    ``Storage::pad(N // 2)`` (reflect-and-negate both the data and the time
    column), then ``Storage::lowpassIIR(cutoff)``: when the padded time grid
    is not uniform (mean step - smallest step > machine epsilon, e.g. times
    printed with 3 decimals) every column is first resampled at the smallest
    step with degree-5 natural splines, starting at the first padded time.

    Parameters
    ----------
    time : array (N,)
        Times, s, increasing.
    data : array (N, C)
        Columns to filter (any unit; the filter is linear).
    cutoff : float
        Hz. A negative value means no filtering (input returned).
    setting, source : str
        The setting (config key / flag) and the file, named in the messages.

    Returns
    -------
    time, data : ndarray
        The padded (and possibly resampled) grid and the filtered data on it.

    Raises
    ------
    FootmsSettingError
        A cut-off of 0 Hz (OpenSim would flatten every coordinate) or NaN.
    FootmsGateError
        Gate ``cutoff_nyquist``: a cut-off at or above half the data's
        sampling rate (OpenSim silently lowers it to 0.49 of the rate; footms
        refuses it: the filter asked for does not exist).
    """
    time = np.asarray(time, dtype=float)
    data = np.asarray(data, dtype=float)
    if data.ndim == 1:
        data = data[:, None]
    where = f"{source}: " if source else ""
    if not np.isfinite(cutoff) or cutoff == 0:
        raise FootmsSettingError(
            f"{where}{setting}: a cut-off of {cutoff!r} Hz is refused (0 Hz would flatten every coordinate "
            "to a constant); give a cut-off in Hz, or a negative value for no filter", setting, cutoff)
    if cutoff < 0:
        return time.copy(), data.copy()
    n = time.shape[0]
    if n < 4:
        raise ValueError(f"need at least 4 rows to filter, got {n}")
    steps0 = np.diff(time)
    if steps0.size and np.all(steps0 > 0):
        check_cutoff(float(cutoff), 1.0 / float(np.median(steps0)), setting, source)
    pad = n // 2
    pt = opensim_pad(time, pad)
    pd_ = opensim_pad(data, pad)
    steps = np.diff(pt)
    dtmin = float(steps.min())
    if dtmin < SIMTK_EPS:
        raise ValueError("time column has repeated or decreasing times; it cannot be resampled")
    avg = (pt[-1] - pt[0]) / (pt.shape[0] - 1)
    if avg - dtmin > SIMTK_EPS:
        pt, pd_, dtmin = _resample(pt, pd_, dtmin)
    return pt, opensim_lowpass_iir(pd_, dtmin, cutoff)


# ------------------------------------------------------------------ splines
class NaturalSpline:
    """Natural interpolating spline of odd degree, OpenSim ``GCVSpline`` (error variance 0).

    For degree ``2m - 1`` (``m`` = half order, 1..4 as OpenSim clips it) the
    derivatives of orders ``m .. 2m-2`` are zero at both ends; outside the
    data the spline continues as its degree ``m-1`` Taylor polynomial at the
    nearer end (linear for cubic, quadratic for quintic), as Simbody's
    spline does.

    Parameters
    ----------
    x : array (N,)
        Strictly increasing abscissae (time, s).
    y : array (N, ...)
        Values, any trailing shape.
    degree : int
        Odd degree: 1, 3, 5 or 7 (an even degree is rounded up, as OpenSim).
    """

    def __init__(self, x, y, degree: int = 5):
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        m = min(max((int(degree) + 1) // 2, 1), 4)
        self.m = m
        self.degree = 2 * m - 1
        if x.ndim != 1 or x.shape[0] != y.shape[0]:
            raise ValueError(f"x {x.shape} and y {y.shape} must have the same length")
        if np.any(np.diff(x) <= 0):
            raise ValueError("spline abscissae must be strictly increasing")
        self.x0, self.x1 = float(x[0]), float(x[-1])
        if x.shape[0] < 2:
            raise ValueError("a spline needs at least 2 points")
        self._spl = interpolating_spline(x, y, m)  # = scipy's make_interp_spline with these end conditions
        # Taylor coefficients at both ends for extrapolation
        self._lo = [self._spl(self.x0, k) for k in range(m)]
        self._hi = [self._spl(self.x1, k) for k in range(m)]

    def __call__(self, t, nu: int = 0) -> np.ndarray:
        """Value (nu=0) or ``nu``-th derivative at ``t`` (array)."""
        t = np.asarray(t, dtype=float)
        out = np.asarray(self._spl(t, nu))
        below, above = t < self.x0, t > self.x1
        if below.any() or above.any():
            out = np.array(out, copy=True)
            for mask, x0, coefs in ((below, self.x0, self._lo), (above, self.x1, self._hi)):
                if not mask.any():
                    continue
                dx = t[mask] - x0
                val = 0.0
                for k in range(nu, self.m):
                    c = coefs[k]
                    fact = math.factorial(k - nu)
                    val = val + np.multiply.outer(dx ** (k - nu), c) / fact
                out[mask] = val if np.ndim(val) else np.zeros_like(out[mask])
        return out


def spline_derivatives(time, data, at, degree: int = 5, orders: Sequence[int] = (0, 1, 2)) -> list[np.ndarray]:
    """Values and derivatives of OpenSim-style natural splines through ``data``.

    Parameters
    ----------
    time : array (N,)
        s.
    data : array (N, C)
    at : array (M,)
        Evaluation times, s.
    degree : int
        5 as OpenSim's InverseDynamicsTool (``GCVSplineSet(5, ...)``).
    orders : sequence of int
        Derivative orders wanted.

    Returns
    -------
    list of ndarray (M, C)
        One per order, in units of data / s^order.
    """
    spl = NaturalSpline(time, data, degree)
    return [spl(at, k) for k in orders]


# ------------------------------------------------------------------ normalisation
def time_normalise(time, data, t0: float, t1: float, n: int = 101) -> np.ndarray:
    """Data between ``t0`` and ``t1`` resampled to ``n`` points at 0..100 % (linear).

    Parameters
    ----------
    time : array (N,)
        s.
    data : array (N,) or (N, C)
    t0, t1 : float
        Start and end of the cycle, s, within ``time``.
    n : int
        Number of points (101 gives 0, 1, ..., 100 %).

    Returns
    -------
    ndarray (n,) or (n, C)
    """
    time = np.asarray(time, dtype=float)
    data = np.asarray(data, dtype=float)
    if not (time[0] - 1e-12 <= t0 < t1 <= time[-1] + 1e-12):
        raise ValueError(f"cycle [{t0}, {t1}] s is not inside the data [{time[0]}, {time[-1]}] s")
    grid = np.linspace(t0, t1, n)
    if data.ndim == 1:
        return np.interp(grid, time, data)
    return np.column_stack([np.interp(grid, time, data[:, j]) for j in range(data.shape[1])])


def mean_sd(cycles: Sequence[np.ndarray], ddof: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard deviation over time-normalised trials (ignoring NaN).

    ``cycles`` are arrays of equal shape (e.g. (101, C)); SD uses ``ddof``
    (1: sample SD; a single trial gives SD 0).
    """
    arr = np.stack([np.asarray(c, dtype=float) for c in cycles])
    mean = np.nanmean(arr, axis=0)
    if arr.shape[0] <= ddof:
        return mean, np.zeros_like(mean)
    return mean, np.nanstd(arr, axis=0, ddof=ddof)
