"""footms.analyses.signal: filters, OpenSim's coordinate filtering and splines, gait events.

The OpenSim replicas (Storage.pad + lowpassIIR, GCVSpline) are compared with
OpenSim 4.6 itself in a separate process (tests/oracle/opensim_id.py).
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from footms.analyses.signal import (
    NaturalSpline,
    butter_lowpass,
    mean_sd,
    opensim_filter_coordinates,
    opensim_find_index,
    opensim_lowpass_iir,
    opensim_pad,
    spline_derivatives,
    time_normalise,
)
from footms.util.gait_events import cut_strides, force_plate_events, zeni_events
from footms.io.storage import Table, read_storage, write_sto
from oracle import need_opensim, run_oracle


# ------------------------------------------------------------------ filters
def _steady_gain(filtered: np.ndarray, signal: np.ndarray) -> float:
    mid = slice(len(signal) // 4, 3 * len(signal) // 4)
    return float(np.sqrt(np.mean(filtered[mid] ** 2) / np.mean(signal[mid] ** 2)))


def test_butterworth_gain_at_cutoff_is_half():
    fs, fc = 1000.0, 6.0
    t = np.arange(0, 10, 1 / fs)
    x = np.sin(2 * np.pi * fc * t)
    y = butter_lowpass(x, fs, fc, order=2)
    assert _steady_gain(y, x) == pytest.approx(0.5, abs=2e-3)  # 1/sqrt(2) per pass
    # pass band and stop band, no lag
    slow = np.sin(2 * np.pi * 0.5 * t)
    ys = butter_lowpass(slow, fs, fc)
    assert np.abs(ys - slow)[1000:-1000].max() < 1e-3
    fast = np.sin(2 * np.pi * 60 * t)
    assert _steady_gain(butter_lowpass(fast, fs, fc), fast) < 1e-3


def test_butterworth_columns_and_errors():
    fs = 100.0
    x = np.random.default_rng(0).normal(size=(300, 3))
    y = butter_lowpass(x, fs, 6.0)
    np.testing.assert_allclose(y[:, 1], butter_lowpass(x[:, 1], fs, 6.0))
    with pytest.raises(ValueError, match="half"):
        butter_lowpass(x, fs, 60.0)


def test_opensim_lowpass_iir_gain():
    """OpenSim's 3rd-order Butterworth, forward and backward: gain 0.5 at the cut-off."""
    dt, fc = 0.001, 6.0
    t = np.arange(0, 10, dt)
    x = np.sin(2 * np.pi * fc * t)
    assert _steady_gain(opensim_lowpass_iir(x, dt, fc), x) == pytest.approx(0.5, abs=2e-3)



def _signal_lowpass_iir_loop(x, dt, cutoff):
    """OpenSim's Signal::LowpassIIR written out as its sample-by-sample loop (the reference)."""
    n = x.shape[0]
    fc = cutoff if cutoff < 0.5 / dt else 0.49 / dt
    wa = np.tan(np.pi * fc * dt)
    wa2, wa3 = wa * wa, wa ** 3
    den = (wa + 1.0) * (wa2 + wa + 1.0)
    a = np.array([wa3, 3 * wa3, 3 * wa3, wa3]) / den
    b = np.array([3 * wa3 + 2 * wa2 - 2 * wa - 3, 3 * wa3 - 2 * wa2 - 2 * wa + 3,
                  (wa - 1) * (wa2 - wa + 1)]) / den

    def one(sig):
        out = sig.copy()
        for i in range(3, n):
            out[i] = a @ sig[i - np.arange(4)] - b @ out[i - 1 - np.arange(3)]
        return out
    return one(one(x)[::-1].copy())[::-1]


@pytest.mark.parametrize("dt, fc, n", [(0.01, 6.0, 400), (0.0005, 6.0, 3000), (0.01, 60.0, 50), (0.01, 6.0, 5)])
def test_opensim_lowpass_iir_equals_the_sample_loop(dt, fc, n):
    """The block-wise recurrences give OpenSim's loop: 100 Hz, 2 kHz (poles near 1), above Nyquist."""
    x = np.cumsum(np.random.default_rng(n).normal(size=(n, 3)), axis=0) + 50.0
    ref = np.column_stack([_signal_lowpass_iir_loop(x[:, j], dt, fc) for j in range(3)])
    np.testing.assert_allclose(opensim_lowpass_iir(x, dt, fc), ref, rtol=0, atol=1e-9 * np.abs(ref).max())

def test_opensim_pad_reflects_and_negates():
    x = np.array([1.0, 2.0, 4.0, 7.0, 11.0])
    p = opensim_pad(x, 2)
    np.testing.assert_allclose(p, [-2, 0, 1, 2, 4, 7, 11, 15, 18])
    # pad larger than the signal, done in steps as Signal::Pad
    assert opensim_pad(x, 7).shape == (19,)
    assert opensim_find_index([0.0, 0.1, 0.2], 0.15) == 1
    assert opensim_find_index([0.0, 0.1, 0.2], -1.0) == 0
    assert opensim_find_index([0.0, 0.1, 0.2], 0.2) == 2


def _write(path, t, y):
    write_sto(path, Table(["time", *[f"c{j}" for j in range(y.shape[1])]], np.column_stack([t, y]),
                          in_degrees=False))


@pytest.mark.oracle
@pytest.mark.parametrize("kind", ["uniform", "rounded"])
def test_coordinate_filter_matches_opensim(tmp_path, kind):
    """Storage.pad(n/2) + lowpassIIR(6 Hz), incl. the resampling of a non-uniform grid."""
    need_opensim()
    rng = np.random.default_rng(3)
    t = np.arange(0, 1.5, 1 / 60)
    if kind == "rounded":
        t = np.round(t + 0.5, 3)  # times printed with 3 decimals: not uniform
    y = np.column_stack([np.sin(7 * t) + 0.05 * rng.normal(size=t.size), 3 * np.cos(3 * t)])
    src = tmp_path / "in.sto"
    _write(src, t, y)
    out = tmp_path / "out.sto"
    run_oracle("opensim_id.py", ["filter", src, out, "6"])
    ref = read_storage(out)
    tf, yf = opensim_filter_coordinates(t, y, 6.0)
    assert tf.shape[0] == ref.n_rows
    np.testing.assert_allclose(tf, ref.time, atol=1e-12)
    np.testing.assert_allclose(yf, ref.data[:, 1:], atol=1e-10)


# ------------------------------------------------------------------ splines
def test_natural_spline_properties():
    x = np.linspace(0, 1, 12) ** 1.3
    y = np.column_stack([np.sin(4 * x), x ** 2])
    s5 = NaturalSpline(x, y, 5)
    np.testing.assert_allclose(s5(x), y, atol=1e-12)
    for k in (3, 4):  # natural end conditions of the quintic
        np.testing.assert_allclose(s5(x[[0, -1]], k), 0, atol=1e-8)
    # quadratic continuation outside
    dx = 0.1
    lo = s5(x[0]) + s5(x[0], 1) * (-dx) + 0.5 * s5(x[0], 2) * dx ** 2
    np.testing.assert_allclose(s5(x[0] - dx), lo, atol=1e-12)
    np.testing.assert_allclose(s5(np.array([x[0] - dx]), 3), 0, atol=1e-12)
    s3 = NaturalSpline(x, y[:, 0], 3)
    np.testing.assert_allclose(s3(x[[0, -1]], 2), 0, atol=1e-9)
    v, d1 = spline_derivatives(x, y, [0.5], orders=(0, 1))
    assert v.shape == (1, 2) and d1.shape == (1, 2)


@pytest.mark.oracle
@pytest.mark.parametrize("degree", [3, 5])
def test_natural_spline_matches_gcvspline(tmp_path, degree):
    need_opensim()
    rng = np.random.default_rng(degree)
    x = np.cumsum(rng.uniform(0.01, 0.02, 40))
    y = np.sin(3 * x) + 0.01 * rng.normal(size=40)
    at = np.concatenate([[x[0] - 0.03], np.linspace(x[0], x[-1], 57), [x[-1] + 0.03]])
    spec = {"degree": degree, "x": x.tolist(), "columns": {"a": y.tolist()}, "at": at.tolist(),
            "orders": [0, 1, 2]}
    (tmp_path / "in.json").write_text(json.dumps(spec))
    run_oracle("opensim_id.py", ["spline", tmp_path / "in.json", tmp_path / "out.json"])
    ref = json.loads((tmp_path / "out.json").read_text())["a"]
    spl = NaturalSpline(x, y, degree)
    for k in range(3):
        r = np.asarray(ref[str(k)])
        scale = max(np.abs(r).max(), 1.0)
        np.testing.assert_allclose(spl(at, k), r, atol=1e-9 * scale)


# ------------------------------------------------------------------ gait events
def synthetic_gait(fs=100.0, cadence_hz=1.0, speed=1.3, duration=4.0, toe_off_phase=0.62):
    """Heel and toe oscillating about the sacrum along +x; events known by construction.

    Relative heel position ~ cos(2 pi f (t - t_hs)): maximal at heel strike.
    Relative toe position ~ -cos(2 pi f (t - t_to)): minimal at toe-off.
    """
    t = np.arange(0, duration, 1 / fs)
    t_hs0, t_to0 = 0.35, 0.35 + toe_off_phase / cadence_hz
    sacrum = np.column_stack([speed * t, np.full_like(t, 1.0), np.zeros_like(t)])
    heel = sacrum + np.column_stack([0.35 * np.cos(2 * np.pi * cadence_hz * (t - t_hs0)),
                                     -0.9 + 0 * t, 0.1 + 0 * t])
    toe = sacrum + np.column_stack([-0.3 * np.cos(2 * np.pi * cadence_hz * (t - t_to0)),
                                    -0.95 + 0 * t, 0.1 + 0 * t])
    hs = t_hs0 + np.arange(0, duration) / cadence_hz
    to = t_to0 + np.arange(-1, duration) / cadence_hz
    return t, heel, toe, sacrum, hs[(hs > 0.05) & (hs < duration - 0.05)], to[(to > 0.05) & (to < duration - 0.05)]


def test_zeni_events_on_synthetic_gait():
    t, heel, toe, sacrum, hs, to = synthetic_gait()
    ev = zeni_events(t, heel, toe, sacrum)
    np.testing.assert_allclose(ev.heel_strike, hs, atol=0.011)
    np.testing.assert_allclose(ev.toe_off, to, atol=0.011)
    # walking in -z works the same (direction from the sacrum)
    R = np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0]], dtype=float)
    ev2 = zeni_events(t, heel @ R.T, toe @ R.T, sacrum @ R.T)
    np.testing.assert_allclose(ev2.heel_strike, hs, atol=0.011)


def test_force_plate_events():
    t = np.arange(0, 2, 0.001)
    f = np.where((t > 0.3) & (t < 0.95), 700 * np.sin(np.pi * (t - 0.3) / 0.65), 0.0)
    f[1500] = 50  # a spike shorter than min_duration
    ev = force_plate_events(t, f, threshold=20)
    assert len(ev.heel_strike) == 1
    assert ev.heel_strike[0] == pytest.approx(0.3 + 0.65 * np.arcsin(20 / 700) / np.pi, abs=2e-3)
    assert ev.toe_off[0] == pytest.approx(0.95 - 0.65 * np.arcsin(20 / 700) / np.pi, abs=2e-3)


def test_strides_normalise_average():
    strides = cut_strides([0.2, 1.2, 2.3, 3.1], t_start=0.0, t_end=3.0)
    assert strides == [(0.2, 1.2), (1.2, 2.3)]
    t = np.linspace(0, 4, 401)
    cycles = [time_normalise(t, np.column_stack([t - a, 2 * (t - a)]), a, b) for a, b in strides]
    assert cycles[0].shape == (101, 2)
    np.testing.assert_allclose(cycles[0][[0, 50, 100], 0], [0, 0.5, 1.0], atol=1e-12)
    mean, sd = mean_sd(cycles)
    np.testing.assert_allclose(mean[100], [1.05, 2.1], atol=1e-12)
    np.testing.assert_allclose(sd[100], [np.std([1.0, 1.1], ddof=1), np.std([2.0, 2.2], ddof=1)], atol=1e-12)
    with pytest.raises(ValueError, match="not inside"):
        time_normalise(t, t, 3.0, 5.0)
