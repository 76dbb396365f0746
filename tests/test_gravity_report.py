"""The study report's seed-004 tables and figures (footms.study.gravity_report) from per-subject files.

The files are written here with known numbers in the simulate stage's format; the cohort table is
their mean and SD per group and gravity level (computed by hand below).
"""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from footms.study.gravity_report import collect_shock, gravity_figures, shock_summary


def _write(deriv, sid, side, floor, pct):
    d = deriv / sid / "simulate"
    d.mkdir(parents=True)
    rows = []
    for g, f in zip((1.0, 0.5), floor):
        row = {"gravity_scale": g, "floor_peak_N": f}
        for j, p in pct.items():
            row[f"{j}_peak_N"] = f * p / 100
            row[f"{j}_pct_of_floor"] = p
        rows.append(row)
    pd.DataFrame(rows).to_csv(d / "stance_shock_transmission.csv", index=False)
    t = np.linspace(0, 0.1, 11)
    for kind, col in (("angles", f"ankle_angle_{side}"), ("torques", f"ankle_angle_{side}"),
                      ("reactions", "ankle")):
        frames = [pd.DataFrame({"gravity_scale": g, "time": t, col: g * t}) for g in (1.0, 0.5)]
        pd.concat(frames).to_csv(d / f"stance_{kind}.csv", index=False)


def test_cohort_shock_table_and_figures(tmp_path):
    deriv = tmp_path / "derivatives"
    _write(deriv, "sub-01", "r", (1000.0, 600.0), {"ankle": 90.0, "knee": 80.0, "hip": 70.0})
    _write(deriv, "sub-02", "l", (1200.0, 700.0), {"ankle": 96.0, "knee": 84.0, "hip": 60.0})
    _write(deriv, "sub-03", "r", (900.0, 500.0), {"ankle": 99.0, "knee": 85.0, "hip": 75.0})
    groups = {"sub-01": "control", "sub-02": "control", "sub-03": "varus", "sub-04": "varus"}
    long = collect_shock(deriv, groups)
    assert len(long) == 3 * 2 * 3  # sub-04 has no simulate outputs
    summ = shock_summary(long)
    c1 = summ[(summ.group == "control") & (summ.gravity_scale == 1.0)].iloc[0]
    assert c1["n"] == 2 and c1["floor_peak_N"] == pytest.approx(1100.0)
    assert c1["ankle_pct_mean"] == pytest.approx(93.0)
    assert c1["ankle_pct_sd"] == pytest.approx(np.std([90.0, 96.0], ddof=1))
    assert c1["hip_pct_mean"] == pytest.approx(65.0)
    v = summ[(summ.group == "varus") & (summ.gravity_scale == 0.5)].iloc[0]
    assert v["n"] == 1 and v["knee_pct_mean"] == pytest.approx(85.0)
    figs = gravity_figures(deriv, groups, tmp_path / "figures")
    assert set(figs) == {"gravity_shock", "gravity_angles", "gravity_torques", "gravity_reactions"}
    assert all(p.stat().st_size > 1000 for p in figs.values())


def test_calibration_table_of_the_cohort(tmp_path):
    """stance_calibration.csv in the simulate stage's format (write_stance_study) -> one row per subject
    and fitted joint with its RMS before/after (deg) and the fitted stiffness and damping."""
    from footms.study.gravity_report import collect_calibration

    deriv = tmp_path / "derivatives"
    d = deriv / "sub-01" / "simulate"
    d.mkdir(parents=True)
    pd.DataFrame({"item": ["resist_knee_angle_r.stiffness", "resist_knee_angle_r.damping",
                           "resist_ankle_angle_r.stiffness", "resist_ankle_angle_r.damping",
                           "rms_deg.knee_angle_r", "rms_deg.ankle_angle_r"],
                  "initial": [600, 12, 300, 6, 1.5, 9.0], "fitted": [120, 8.8, 1500, 30, 0.7, 2.5]}
                 ).to_csv(d / "stance_calibration.csv", index=False)
    cal = collect_calibration(deriv, {"sub-01": "control", "sub-02": "control"})
    assert list(cal["joint"]) == ["knee_angle_r", "ankle_angle_r"]
    knee = cal.iloc[0]
    assert (knee["subject"], knee["group"]) == ("sub-01", "control")
    assert (knee["rms_initial_deg"], knee["rms_fitted_deg"], knee["stiffness"], knee["damping"]) == (1.5, 0.7, 120, 8.8)
    assert cal.iloc[1]["stiffness_initial"] == 300
