"""Range of motion relative to heel strike and COV25 (seed 000, "Data analysis"; its Table 4).

The seed's steps, each a pure function here:

1. :func:`stance_curve`: a trial's joint angles over stance (heel strike to toe
   off), each minus its value at heel strike (so every angle starts at 0), resampled by
   linear interpolation every ``step`` % of stance (0.5 %: 201 samples, 0 to 100 %);
2. :func:`subject_mean`: the mean curve of a subject over its trials (three in the seed);
3. :func:`rom_table`: over the subjects' mean curves, per coordinate:

   * ``mean_rom``, ``max_rom``, ``min_rom``: the mean, largest and smallest over
     subjects of a subject's RoM (max - min of its mean curve);
   * ``max_angle``, ``min_angle``: the largest and smallest angle of any subject's mean
     curve (relative to heel strike);
   * ``cov25``: :func:`cov25`, the % of the stance samples at which the standard
     deviation over subjects (sample SD, ``ddof=1``) divided by the joint's full RoM
     is below 0.25. The seed does not define "full RoM" further; footms takes the
     ``mean_rom`` (Table 4's RoM of that joint) by default, or, with
     ``full_rom="range"``, ``max_angle - min_angle`` (the whole range any subject covered).

Angles in any one unit (rad inside footms; the output has the unit of the input).
"""
from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np
import pandas as pd

from footms.io.errors import FootmsInputError

__all__ = ["STEP_PERCENT", "GM26_ROM_FILE", "stance_grid", "stance_curve", "subject_mean", "cov25", "rom_table"]

#: the seed's resampling interval, % of stance
STEP_PERCENT = 0.5
#: the ik stage's per-subject mean stance curves of a gm26 subject (read by the study report)
GM26_ROM_FILE = "gm26_rom_stance.csv"


def stance_grid(step: float = STEP_PERCENT) -> np.ndarray:
    """(n,) float, % of stance: 0, step, ..., 100 (201 samples for 0.5 %)."""
    n = int(round(100.0 / step))
    if not np.isclose(n * step, 100.0):
        raise ValueError(f"step {step} % does not divide 100 %")
    return np.linspace(0.0, 100.0, n + 1)


def stance_curve(time, angles, heel_strike: float, toe_off: float, step: float = STEP_PERCENT) -> np.ndarray:
    """Angles over stance relative to heel strike, resampled every ``step`` % of stance.

    Parameters
    ----------
    time : (N,) float, s
        Increasing sample times of the trial.
    angles : (N,) or (N, n) float
        Joint angles (any one unit).
    heel_strike, toe_off : float, s
        Start and end of stance, inside ``[time[0], time[-1]]``.
    step : float
        Resampling interval, % of stance.

    Returns
    -------
    (m,) or (m, n) float
        ``angle(t) - angle(heel_strike)`` at ``t = heel_strike + p / 100 (toe_off - heel_strike)`` for
        ``p`` in :func:`stance_grid` (linear interpolation).
    """
    t = np.asarray(time, float)
    a = np.asarray(angles, float)
    one = a.ndim == 1
    a = a[:, None] if one else a
    if t.ndim != 1 or a.shape[0] != t.size or t.size < 2:
        raise FootmsInputError(f"stance curve: {t.size} times for {a.shape[0]} angle samples")
    if np.any(np.diff(t) <= 0):
        raise FootmsInputError("stance curve: the times must increase")
    if not (t[0] - 1e-12 <= heel_strike < toe_off <= t[-1] + 1e-12):
        raise FootmsInputError(f"stance curve: heel strike {heel_strike:g} s and toe off {toe_off:g} s must lie in "
                               f"the trial ({t[0]:g}-{t[-1]:g} s), heel strike first")
    ts = heel_strike + stance_grid(step) / 100.0 * (toe_off - heel_strike)
    out = np.column_stack([np.interp(ts, t, a[:, k]) for k in range(a.shape[1])])
    out = out - out[0]
    return out[:, 0] if one else out


def subject_mean(curves: Sequence[np.ndarray]) -> np.ndarray:
    """Mean (m, n) over a subject's trials of their stance curves (each (m, n), same grid)."""
    if not len(curves):
        raise FootmsInputError("subject mean: no trial")
    shapes = {np.shape(c) for c in curves}
    if len(shapes) != 1:
        raise FootmsInputError(f"subject mean: the trials' curves differ in shape ({sorted(shapes)})")
    return np.mean(np.stack([np.asarray(c, float) for c in curves]), axis=0)


def cov25(subject_curves: np.ndarray, full_rom, threshold: float = 0.25) -> np.ndarray:
    """% of stance samples where SD over subjects / full RoM < ``threshold``.

    Parameters
    ----------
    subject_curves : (s, m, n) float
        Each subject's mean curve (s >= 2 subjects, m samples, n coordinates).
    full_rom : (n,) float
        The joint's full RoM (same unit as the curves).
    threshold : float
        0.25 in the seed.

    Returns
    -------
    (n,) float, %
        0 (high variance) to 100 (low variance). A coordinate whose full RoM is 0 gets NaN.
    """
    c = np.asarray(subject_curves, float)
    if c.ndim != 3 or c.shape[0] < 2:
        raise FootmsInputError("COV25 needs the mean curves of at least two subjects")
    sd = c.std(axis=0, ddof=1)  # (m, n)
    rom = np.asarray(full_rom, float).reshape(-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        below = (sd / rom[None, :]) < threshold
    out = 100.0 * below.mean(axis=0)
    out[~(rom > 0)] = np.nan
    return out


def rom_table(subject_curves: Mapping[str, np.ndarray], coordinates: Sequence[str], threshold: float = 0.25,
              full_rom: str = "mean_rom") -> pd.DataFrame:
    """Table 4 of the seed from the subjects' mean stance curves.

    Parameters
    ----------
    subject_curves : mapping subject -> (m, n) float
        :func:`subject_mean` of each subject (same grid, coordinates in ``coordinates`` order).
    coordinates : n str
    threshold : float
        COV25's threshold.
    full_rom : "mean_rom" | "range"
        What COV25 divides by (see the module doc).

    Returns
    -------
    DataFrame indexed by coordinate, columns ``mean_rom, max_rom, min_rom, max_angle, min_angle, cov25``
    (angles in the input unit, COV25 in %) and ``subjects``.
    """
    if full_rom not in ("mean_rom", "range"):
        raise ValueError(f"full_rom must be 'mean_rom' or 'range', got {full_rom!r}")
    names = list(coordinates)
    c = np.stack([np.asarray(v, float).reshape(np.shape(v)[0], -1) for v in subject_curves.values()])
    if c.shape[2] != len(names):
        raise FootmsInputError(f"RoM table: {c.shape[2]} curve columns for {len(names)} coordinates")
    rom = c.max(axis=1) - c.min(axis=1)  # (s, n)
    table = pd.DataFrame({
        "mean_rom": rom.mean(axis=0), "max_rom": rom.max(axis=0), "min_rom": rom.min(axis=0),
        "max_angle": c.max(axis=(0, 1)), "min_angle": c.min(axis=(0, 1)),
    }, index=pd.Index(names, name="coordinate"))
    ref = table["mean_rom"].to_numpy() if full_rom == "mean_rom" else \
        (table["max_angle"] - table["min_angle"]).to_numpy()
    table["cov25"] = cov25(c, ref, threshold) if c.shape[0] >= 2 else np.nan
    table["subjects"] = c.shape[0]
    return table
