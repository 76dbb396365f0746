"""The study report's seed-004 part: shock transmission and signatures over gravity levels.

Reads what the ``simulate`` stage wrote per subject (``stance_shock_transmission.csv``,
``stance_angles.csv``, ``stance_torques.csv``, ``stance_reactions.csv``: see
:func:`footms.analyses.gravity_study.write_stance_study`) and makes the study's tables and
figures: the shock-transmission table (each joint's peak reaction as % of the floor peak, mean
and SD per group and gravity level) and the group-mean signatures per gravity level.
"""
from __future__ import annotations

from pathlib import Path
from typing import Mapping

import pandas as pd

from footms.plots.simulate import plot_gravity_signature, plot_shock_transmission

__all__ = ["collect_shock", "shock_summary", "collect_calibration", "collect_signature", "gravity_figures",
           "SHOCK_FILE", "CALIBRATION_FILE"]

SHOCK_FILE = "stance_shock_transmission.csv"
CALIBRATION_FILE = "stance_calibration.csv"
JOINTS = ("ankle", "knee", "hip")


def collect_shock(deriv: Path, groups: Mapping[str, str], folder: str = "simulate") -> pd.DataFrame:
    """Long table of every subject's shock transmission.

    Returns
    -------
    DataFrame
        ``subject, group, gravity_scale, joint, peak_N, floor_peak_N, pct_of_floor`` (empty when no
        subject has the simulate stage's outputs).
    """
    rows = []
    for sid, grp in groups.items():
        p = Path(deriv) / sid / folder / SHOCK_FILE
        if not p.is_file():
            continue
        df = pd.read_csv(p)
        for r in df.itertuples(index=False):
            d = r._asdict()
            for j in JOINTS:
                if f"{j}_peak_N" in d:
                    rows.append({"subject": sid, "group": grp, "gravity_scale": float(d["gravity_scale"]),
                                 "joint": j, "peak_N": float(d[f"{j}_peak_N"]),
                                 "floor_peak_N": float(d["floor_peak_N"]),
                                 "pct_of_floor": float(d[f"{j}_pct_of_floor"])})
    return pd.DataFrame(rows, columns=["subject", "group", "gravity_scale", "joint", "peak_N", "floor_peak_N",
                                       "pct_of_floor"])


def shock_summary(long: pd.DataFrame) -> pd.DataFrame:
    """Seed 004's Table 1 over a cohort: per group and gravity level, the floor peak (N) and each
    joint's peak as % of it, mean and SD over the subjects."""
    if not len(long):
        return pd.DataFrame()
    floor = (long.drop_duplicates(["subject", "gravity_scale"]).groupby(["group", "gravity_scale"])["floor_peak_N"]
             .agg(["count", "mean"]).rename(columns={"count": "n", "mean": "floor_peak_N"}))
    pct = long.pivot_table(index=["group", "gravity_scale"], columns="joint", values="pct_of_floor",
                           aggfunc=["mean", "std"], dropna=False)
    out = floor.copy()
    for j in JOINTS:
        if ("mean", j) in pct.columns:
            out[f"{j}_pct_mean"] = pct[("mean", j)]
            out[f"{j}_pct_sd"] = pct[("std", j)]
    return out.reset_index().sort_values(["group", "gravity_scale"], ascending=[True, False])


def collect_calibration(deriv: Path, groups: Mapping[str, str], folder: str = "simulate") -> pd.DataFrame:
    """Every subject's calibration at gravity 1.0 (``stance_calibration.csv``), one row per fitted joint.

    Returns
    -------
    DataFrame
        ``subject, group, joint`` (coordinate), ``rms_initial_deg`` and ``rms_fitted_deg`` (fit RMS of
        the joint angle before and after the fit, deg), ``stiffness`` (N·m/rad) and ``damping``
        (N·m·s/rad) fitted, ``stiffness_initial`` and ``damping_initial``; empty when no subject was
        calibrated.
    """
    rows = []
    for sid, grp in groups.items():
        p = Path(deriv) / sid / folder / CALIBRATION_FILE
        if not p.is_file():
            continue
        df = pd.read_csv(p).set_index("item")
        for item in df.index:
            if not str(item).startswith("rms_deg."):
                continue
            c = str(item)[len("rms_deg."):]
            row = {"subject": sid, "group": grp, "joint": c,
                   "rms_initial_deg": float(df.loc[item, "initial"]), "rms_fitted_deg": float(df.loc[item, "fitted"])}
            for par in ("stiffness", "damping"):
                key = f"resist_{c}.{par}"
                if key in df.index:
                    row[par] = float(df.loc[key, "fitted"])
                    row[f"{par}_initial"] = float(df.loc[key, "initial"])
            rows.append(row)
    return pd.DataFrame(rows, columns=["subject", "group", "joint", "rms_initial_deg", "rms_fitted_deg", "stiffness",
                                       "damping", "stiffness_initial", "damping_initial"])


def collect_signature(deriv: Path, groups: Mapping[str, str], kind: str, folder: str = "simulate") -> pd.DataFrame:
    """Every subject's ``stance_<kind>.csv`` (angles, torques, reactions) with ``subject`` and ``group``;
    sided coordinate columns (``ankle_angle_r``) are named by their stem (``ankle_angle``), so right and
    left feet pool."""
    frames = []
    for sid, grp in groups.items():
        p = Path(deriv) / sid / folder / f"stance_{kind}.csv"
        if p.is_file():
            df = pd.read_csv(p)
            df = df.rename(columns={c: c[:-2] for c in df.columns if c.endswith(("_r", "_l"))})
            df.insert(0, "group", grp)
            df.insert(0, "subject", sid)
            frames.append(df)
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


def gravity_figures(deriv: Path, groups: Mapping[str, str], out: Path, folder: str = "simulate") -> dict[str, Path]:
    """The study's seed-004 figures into ``out``: shock transmission over gravity, and the group-mean
    kinematic, kinetic and GRF-dissipation signatures per gravity level (all subjects pooled)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    figs = {}
    summ = shock_summary(collect_shock(deriv, groups, folder))
    if len(summ):
        figs["gravity_shock"] = plot_shock_transmission(summ, out / "gravity_shock_transmission.png")
    units = {"angles": "deg", "torques": "N·m", "reactions": "N"}
    titles = {"angles": "kinematic signature (mean over subjects)", "torques": "kinetic signature (mean over "
              "subjects)", "reactions": "GRF dissipation (mean over subjects)"}
    for kind in ("angles", "torques", "reactions"):
        df = collect_signature(deriv, groups, kind, folder)
        if not len(df):
            continue
        cols = [c for c in df.columns if c not in ("subject", "group", "gravity_scale", "time")]
        mean = df.groupby(["gravity_scale", "time"])[cols].mean(numeric_only=True).reset_index()
        curves = {float(g): {c: (d["time"].to_numpy(), d[c].to_numpy()) for c in cols}
                  for g, d in mean.groupby("gravity_scale")}
        figs[f"gravity_{kind}"] = plot_gravity_signature(curves, out / f"gravity_{kind}.png", unit=units[kind],
                                                         title=titles[kind])
    return figs
