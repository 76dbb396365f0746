"""Benchmark: IK with the gm26 rhythms on real lab recordings, per trial (runtime, marker RMS, contact).

Two multi-segment foot marker protocols on the gm26 foot of the real right foot of opensim-models
(:mod:`footms.datasets.lab_gm26`: gm26 on Gait2392 with the protocol's markers on the bones, shank +
foot, scaled to the person, markers placed on the static trial):

* the Rice et al. runner (../shared/data/rice-multisegment-foot, S46: 7 right-foot stance trials,
  185 Hz, the Rice set; :mod:`footms.datasets.rice_gm26`), each trial's stance (the lab's
  CONTACT_KINEMATIC frames, +-3 frames), markers filtered at the lab's 25 Hz;
* the Oxford Foot Model recording of ../shared/data/openofm (static.c3d, dynamic.c3d: one walking
  trial at 100 Hz, the whole trial; the right stance from Zeni et al.'s events), markers filtered at
  6 Hz.

Every trial is solved by IK with every rhythm (couplers, arch heights) and the inter-tarsal
non-penetration penalty. Reported per trial: frames, seconds (the IK call, the model
compiled once before; the first trial includes compiling), s/frame, mean marker RMS (mm), frames with
the contact penalty active and its deepest penetration. Then seed 000's RoM over stance for this one
runner (relative to heel strike, 0.5 % of stance, mean over the trials; Table 4 columns without COV25,
which needs >= 2 subjects) and a Fig. 2-style figure with the trials as the thin lines.

Run::

    .venv/bin/python benchmarks/gm26_lab.py [--trials 7] [--out out/gm26_lab]

Not collected by pytest (benchmarks/ is outside tests/).
"""
from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))

from conftest import SHARED_DATA  # noqa: E402
from gm26_support import real_gm26  # noqa: E402

from footms.analyses.rom import rom_table, stance_curve, stance_grid  # noqa: E402
from footms.datasets.lab_gm26 import OFM, load_ofm, prepare_lab_gm26, run_lab_gm26_trial  # noqa: E402
from footms.datasets.rice_gm26 import prepare_rice_gm26, run_rice_gm26_trial  # noqa: E402
from footms.datasets.rice_runner import load_rice  # noqa: E402
from footms.engine import KinematicModel  # noqa: E402
from footms.plots.rom import plot_rom_curves  # noqa: E402
from footms.study.gm26_report import gm26_groups  # noqa: E402

RICE = SHARED_DATA / "rice-multisegment-foot" / "S46OpenSim.mat"
OFM_DIR = SHARED_DATA / "openofm"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--trials", type=int, default=7)
    ap.add_argument("--out", default=str(REPO / "out" / "gm26_lab"))
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        foot = real_gm26("right")
    t_build = time.perf_counter() - t
    data = load_rice(RICE)
    t = time.perf_counter()
    prep = prepare_rice_gm26(foot, data)
    t_prep = time.perf_counter() - t
    print(f"gm26 foot built in {t_build:.1f} s; Rice model prepared in {t_prep:.1f} s (scale: tibia "
          f"{prep.factors['tibia']:.3f}, foot {prep.factors['foot']:.3f}; static foot-marker RMS before placement "
          f"{1e3 * prep.static_rms:.1f} mm); {len(prep.model.markers)} markers; not observed at the static pose: "
          f"{', '.join(prep.unobserved)}")
    km = KinematicModel(prep.model)
    print(f"{'trial':32s} {'frames':>6s} {'s':>7s} {'s/frame':>8s} {'RMS mm':>7s} {'contact':>8s} {'depth mm':>8s}")
    curves, names = [], None
    total_s, total_f = 0.0, 0
    for trial in data.trials[: args.trials]:
        tm = trial.markers.time
        k0 = max(0, int(np.searchsorted(tm, trial.stance[0])) - 3)
        k1 = min(len(tm), int(np.searchsorted(tm, trial.stance[1])) + 4)
        r = run_rice_gm26_trial(prep, trial, data, kinematic_model=km, frames=slice(k0, k1))
        n = r.ik.n_frames
        total_s += r.seconds
        total_f += n
        print(f"{trial.name:32s} {n:6d} {r.seconds:7.2f} {r.seconds / n:8.3f} {1e3 * r.marker_rms:7.2f} "
              f"{r.contact_frames:8d} {1e3 * r.max_penetration:8.3f}"
              + (f"  ({', '.join(r.contact_pairs)})" if r.contact_pairs else ""))
        names = [c for c in prep.foot_coordinates if c in r.ik.coordinate_names]
        idx = [r.ik.coordinate_names.index(c) for c in names]
        curves.append(stance_curve(r.ik.time, r.ik.q[:, idx], trial.stance[0], trial.stance[1]))
    print(f"all: {total_f} frames in {total_s:.1f} s ({total_s / total_f:.3f} s/frame, "
          f"{total_s / len(curves):.1f} s/trial)")
    mean = np.mean(curves, axis=0)
    table = rom_table({"S46": np.degrees(mean)}, names)
    table = table.drop(columns=["cov25"])
    table.to_csv(out / "gm26_rice_rom.csv", float_format="%.3f")
    stems = [c[:-2] for c in names]
    print("RoM over stance relative to heel strike (deg, mean of the trials), largest 12:")
    print(table.sort_values("mean_rom", ascending=False).head(12)[["mean_rom", "max_angle", "min_angle"]]
          .round(2).to_string())
    fig = plot_rom_curves(stance_grid(), {f"trial {k + 1}": c for k, c in enumerate(curves)}, stems,
                          gm26_groups(), out / "gm26_rice_rom.png",
                          title="Rice runner S46 on the gm26 foot: stance relative to heel strike (mean +- SD over "
                                "7 trials; seed 000 Fig. 2 style)")
    print(f"wrote {out / 'gm26_rice_rom.csv'} and {fig}")

    # ---------------------------------------------------------------- the Oxford Foot Model C3D
    static, trials = load_ofm(OFM_DIR)
    t = time.perf_counter()
    prep = prepare_lab_gm26(foot, static, OFM)
    print(f"\nOFM (openofm): model prepared in {time.perf_counter() - t:.1f} s (foot and tibia scale "
          f"{prep.factors['foot']:.3f}; static foot-marker RMS before placement {1e3 * prep.static_rms:.1f} mm); "
          f"{len(prep.model.markers)} markers; not observed at the static pose: {', '.join(prep.unobserved)}")
    km = KinematicModel(prep.model)
    for tr in trials:
        r = run_lab_gm26_trial(prep, tr.markers, tr.name, tr.stance, cutoff=6.0, kinematic_model=km)
        n = r.ik.n_frames
        print(f"{tr.name:32s} {n:6d} {r.seconds:7.2f} {r.seconds / n:8.3f} {1e3 * r.marker_rms:7.2f} "
              f"{r.contact_frames:8d} {1e3 * r.max_penetration:8.3f}"
              + (f"  ({', '.join(r.contact_pairs)})" if r.contact_pairs else ""))
        if tr.stance is not None:
            names = [c for c in prep.foot_coordinates if c in r.ik.coordinate_names]
            idx = [r.ik.coordinate_names.index(c) for c in names]
            sc = stance_curve(r.ik.time, r.ik.q[:, idx], *tr.stance)
            rom = np.degrees(np.ptp(sc, axis=0))
            big = np.argsort(rom)[::-1][:8]
            print(f"  right stance {tr.stance[0]:.2f}-{tr.stance[1]:.2f} s; RoM relative to heel strike (deg): "
                  + ", ".join(f"{names[k]} {rom[k]:.1f}" for k in big))


if __name__ == "__main__":
    main()
