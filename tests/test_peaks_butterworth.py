"""footms' own peak finder and Butterworth filter against SciPy's (footms.util.peaks, footms.util.butterworth).

Independent reference: SciPy 1.17's ``scipy.signal`` (a test dependency; footms' commands no longer
import it): ``find_peaks(x, distance, prominence)`` for the indices, ``butter(N, wn)`` for the
coefficients, ``filtfilt(b, a, x, padlen)`` for the zero-phase filter where its transfer-function
form is well conditioned, and ``sosfiltfilt`` (second-order sections, SciPy's numerically robust
form) where it is not. Plus the analytic gain of the forward-backward pass at the cut-off (1/2).
"""
from __future__ import annotations

import numpy as np
import pytest
import scipy.signal as ss

from footms.util.butterworth import butter_lowpass_design, filtfilt
from footms.util.peaks import find_peaks, local_maxima, peak_prominences


def _signals(rng, count):
    for k in range(count):
        n = int(rng.integers(1, 500))
        x = rng.normal(size=n).cumsum()
        if k % 3 == 0:
            x = np.round(x)  # plateaus: runs of equal samples
        elif k % 3 == 1:
            x = np.round(x, 1)
        yield x


def test_find_peaks_equals_scipy_on_random_signals_with_plateaus():
    rng = np.random.default_rng(20261217)
    checked = 0
    for x in _signals(rng, 600):
        d = float(rng.uniform(1.0, 40.0))
        p = float(rng.uniform(0.0, 4.0))
        for kw in ({}, {"distance": d}, {"prominence": p}, {"distance": d, "prominence": p}):
            want = ss.find_peaks(x, **kw)[0]
            got = find_peaks(x, **kw)
            np.testing.assert_array_equal(got, want, err_msg=f"n={x.size} {kw}")
            checked += want.size
    assert checked > 1000  # the signals have peaks to compare


def test_peak_prominences_equal_scipy():
    rng = np.random.default_rng(7)
    for x in _signals(rng, 100):
        pk = local_maxima(x)
        np.testing.assert_array_equal(pk, ss.find_peaks(x)[0])
        if pk.size:
            np.testing.assert_allclose(peak_prominences(x, pk), ss.peak_prominences(x, pk)[0], rtol=0, atol=0)


def test_find_peaks_edges_and_errors():
    assert find_peaks(np.array([3.0, 1.0, 3.0])).tolist() == []  # the ends are never peaks
    assert find_peaks(np.array([0.0, 2.0, 2.0, 2.0, 2.0, 0.0])).tolist() == [2]  # plateau: middle, rounded down
    assert find_peaks(np.array([0.0, 2.0, 2.0])).tolist() == []  # a plateau reaching the end
    with pytest.raises(ValueError, match="at least 1 sample"):
        find_peaks(np.arange(5.0), distance=0.5)
    with pytest.raises(ValueError, match="1-D"):
        find_peaks(np.zeros((3, 3)))


@pytest.mark.parametrize("order", [1, 2, 3, 4, 5, 6, 8])
@pytest.mark.parametrize("wn", [0.004, 0.012, 0.05, 0.3, 0.8])
def test_design_equals_scipy_butter(order, wn):
    f = butter_lowpass_design(order, wn)
    b, a = ss.butter(order, wn)
    np.testing.assert_allclose(f.b, b, rtol=1e-13, atol=0)
    np.testing.assert_allclose(f.a, a, rtol=1e-13, atol=1e-15)
    assert np.all(np.abs(f.poles) < 1)


@pytest.mark.parametrize("order,wn,rtol", [(1, 0.012, 1e-13), (2, 0.005, 1e-11), (2, 0.012, 1e-12), (2, 0.1, 1e-13),
                                           (2, 0.7, 1e-13), (3, 0.02, 1e-11), (4, 0.012, 1e-9), (4, 0.2, 1e-12)])
def test_filtfilt_equals_scipy(order, wn, rtol):
    rng = np.random.default_rng(order * 1000 + int(wn * 1000))
    x = rng.normal(size=(2400, 5)).cumsum(axis=0) + 50.0  # a drifting signal, far from zero
    f = butter_lowpass_design(order, wn)
    b, a = ss.butter(order, wn)
    sos = ss.butter(order, wn, output="sos")
    scale = np.abs(x).max()
    for padlen in (0, 3 * (order + 1), 200):
        got = filtfilt(f, x, axis=0, padlen=padlen)
        np.testing.assert_allclose(got, ss.sosfiltfilt(sos, x, axis=0, padlen=padlen), rtol=0, atol=rtol * scale)
        if order <= 2:
            np.testing.assert_allclose(got, ss.filtfilt(b, a, x, axis=0, padlen=padlen), rtol=0, atol=rtol * scale)
    # another axis, and short signals (the padding at most N - 1 samples)
    got = filtfilt(f, x[:40].T, axis=1, padlen=9)
    np.testing.assert_allclose(got, ss.sosfiltfilt(sos, x[:40].T, axis=1, padlen=9), rtol=0, atol=rtol * scale)
    with pytest.raises(ValueError, match="padlen"):
        filtfilt(f, x[:5], padlen=5)


def test_filtfilt_gain_at_the_cutoff_is_a_half():
    fs, fc = 1000.0, 6.0
    t = np.arange(0, 20.0, 1 / fs)
    x = np.sin(2 * np.pi * fc * t)
    y = filtfilt(butter_lowpass_design(2, fc / (fs / 2)), x, padlen=9)
    mid = slice(len(t) // 4, 3 * len(t) // 4)  # away from the ends' transients
    assert abs(np.abs(y[mid]).max() - 0.5) < 2e-3  # |H|^2 = 1/2 at the cut-off, two passes


def test_design_errors():
    with pytest.raises(ValueError, match="order"):
        butter_lowpass_design(0, 0.1)
    with pytest.raises(ValueError, match="Nyquist"):
        butter_lowpass_design(2, 1.0)
