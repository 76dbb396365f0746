"""Peaks of a sampled signal with a minimum spacing and prominence, in numpy.

:func:`find_peaks` gives the indices ``scipy.signal.find_peaks(x, distance=d, prominence=p)``
gives (SciPy's definitions, below), without importing ``scipy.signal``, which takes about a
second at every start of a command that detects gait events (SciPy 1.17).

Definitions (SciPy's ``_peak_finding``):

* a peak is a sample, or the middle (rounded down) of a run of equal samples, higher than the
  samples on both sides of it; the first and last samples are never peaks, nor is a run that
  reaches either end;
* ``distance``: the peaks are visited from the highest down (in the order of ``numpy.argsort`` of
  their heights, taken from the last) and every smaller peak closer than ``ceil(distance)``
  samples to a kept one is removed;
* ``prominence``: the height of a peak above the higher of the two lowest points between it and
  the nearest strictly higher sample on each side (or the signal's end); peaks with a prominence
  of at least ``prominence`` are kept.
"""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

__all__ = ["find_peaks", "local_maxima", "peak_prominences"]


def local_maxima(x: np.ndarray) -> np.ndarray:
    """(P,) int indices of the local maxima of ``x`` (N,) (plateaus: their middle, rounded down)."""
    x = np.asarray(x, dtype=float)
    n = x.shape[0]
    if n < 3:
        return np.zeros(0, dtype=np.intp)
    change = np.flatnonzero(x[1:] != x[:-1]) + 1  # first index of each run after the first
    starts = np.concatenate(([0], change))
    ends = np.concatenate((change - 1, [n - 1]))
    inner = (starts >= 1) & (ends <= n - 2)
    s, e = starts[inner], ends[inner]
    v = x[s]
    peak = (x[s - 1] < v) & (x[e + 1] < v)
    return ((s[peak] + e[peak]) // 2).astype(np.intp)


def _select_by_distance(peaks: np.ndarray, heights: np.ndarray, distance: float) -> np.ndarray:
    d = math.ceil(distance)
    keep = np.ones(peaks.shape[0], dtype=bool)
    order = np.argsort(heights)  # SciPy's order of visit (numpy's default sort, from the last)
    for j in order[::-1]:
        if not keep[j]:
            continue
        k = j - 1
        while k >= 0 and peaks[j] - peaks[k] < d:
            keep[k] = False
            k -= 1
        k = j + 1
        while k < peaks.shape[0] and peaks[k] - peaks[j] < d:
            keep[k] = False
            k += 1
    return keep


def peak_prominences(x: np.ndarray, peaks: np.ndarray) -> np.ndarray:
    """(P,) prominences of the samples ``peaks`` of ``x`` (N,), in the units of ``x`` (no window)."""
    x = np.asarray(x, dtype=float)
    out = np.empty(len(peaks))
    for m, i in enumerate(np.asarray(peaks, dtype=np.intp)):
        h = x[i]
        higher_left = np.flatnonzero(x[:i] > h)
        lo = higher_left[-1] + 1 if higher_left.size else 0
        higher_right = np.flatnonzero(x[i + 1:] > h)
        hi = i + higher_right[0] if higher_right.size else x.shape[0] - 1
        out[m] = h - max(x[lo:i + 1].min(), x[i:hi + 1].min())
    return out


def find_peaks(x, distance: Optional[float] = None, prominence: Optional[float] = None) -> np.ndarray:
    """Indices of the peaks of ``x``, at least ``distance`` samples apart and at least ``prominence`` high.

    Parameters
    ----------
    x : array (N,)
        The signal, finite (any unit).
    distance : float, optional
        Minimum spacing of the peaks, samples (>= 1).
    prominence : float, optional
        Minimum prominence, units of ``x``.

    Returns
    -------
    ndarray (P,) of int
        Increasing sample indices: what ``scipy.signal.find_peaks(x, distance=distance,
        prominence=prominence)[0]`` returns.
    """
    x = np.asarray(x, dtype=float)
    if x.ndim != 1:
        raise ValueError(f"find_peaks needs a 1-D signal, got shape {x.shape}")
    if distance is not None and not distance >= 1:
        raise ValueError(f"distance must be at least 1 sample, got {distance!r}")
    peaks = local_maxima(x)
    if distance is not None and peaks.size:
        peaks = peaks[_select_by_distance(peaks, x[peaks], distance)]
    if prominence is not None and peaks.size:
        peaks = peaks[peak_prominences(x, peaks) >= prominence]
    return peaks
