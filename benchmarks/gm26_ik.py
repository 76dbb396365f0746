"""Benchmark: IK of the 26-bone gm26 foot per trial, footms vs OpenSim 4.6 in the same run.

The real right foot of ../shared/data (opensim-models Geometry) is built as a gm26
foot (`footms build-foot --model gm26 --markers dense`, timed as a subprocess);
a synthetic walking-like trial (``--frames`` at 100 Hz, default 101: one second)
is made from a known motion that obeys the rhythms, with 1 mm marker noise and 78
dense markers. Timed:

* footms, linear rhythms (couplers only): ``run_ik`` kernel (per-frame loop, model
  read) and the whole ``footms ik`` command as a subprocess;
* footms, all seven rhythms + inter-tarsal contact (``--constraints``): the same two;
* OpenSim: ``InverseKinematicsTool.run()`` on the same gm26.osim and .trc (couplers
  only: OpenSim has no point-height constraint), in a separate process, timed
  around ``run()`` (best of ``--repeat``), and the whole oracle script as a subprocess.

Run::

    .venv/bin/python benchmarks/gm26_ik.py [--frames 101] [--repeat 1]

Not collected by pytest (benchmarks/ is outside tests/).
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))

from conftest import GEOMETRY  # noqa: E402
from foot_support import write_real_subject  # noqa: E402
from oracle import opensim_available, run_oracle  # noqa: E402

from footms.analyses.ik import run_ik  # noqa: E402
from footms.engine.constrained_ik import ConstrainedIK  # noqa: E402
from footms.io.osim import read_osim  # noqa: E402
from footms.io.rhythm_constraints import read_constraints  # noqa: E402
from footms.io.trc import MarkerTrial, read_trc, write_trc  # noqa: E402

FOOTMS = [sys.executable, "-m", "cli.main"]


def _timed(cmd, **kw) -> float:
    t = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, text=True, cwd=REPO, **kw)
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=101)
    ap.add_argument("--repeat", type=int, default=1)
    args = ap.parse_args()
    if not GEOMETRY.exists():
        raise SystemExit(f"needs {GEOMETRY}")
    tmp = Path(tempfile.mkdtemp(prefix="footms-bench-gm26-"))
    folder = write_real_subject(tmp / "sub-01", GEOMETRY, "right", extra={"foot": {"model": "gm26"}})
    t_build = _timed([*FOOTMS, "build-foot", str(folder), "--markers", "dense"])
    out = tmp / "derivatives" / "footms" / "sub-01" / "foot"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = read_osim(out / "gm26.osim")
    cons = read_constraints(out / "gm26_constraints.yaml")
    cik = ConstrainedIK(model, list(model.markers), np.ones(len(model.markers)), height_constraints=cons.heights)
    n, fs = args.frames, 100.0
    t = np.arange(n) / fs
    rng = np.random.default_rng(0)
    Q = np.zeros((n, len(model.coordinates)))
    for i in cik.free:
        c = model.coordinates[i]
        amp = 0.02 if c.motion_type == "translational" else 0.1 * min(-c.range[0], c.range[1])
        Q[:, i] = amp * np.sin(2 * np.pi * t + rng.uniform(0, 6))
    Qt = np.array([cik.complete(q) for q in Q])
    X = cik.km.marker_positions(Qt) + rng.normal(0.0, 1e-3, (n, len(model.markers), 3))
    trc = write_trc(tmp / "walk.trc", MarkerTrial(time=t, frames=np.arange(1, n + 1), marker_names=list(model.markers),
                                                  positions=X, rate=fs))
    trial = read_trc(trc)
    rows = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        lin = run_ik(model, trial)
        full = run_ik(model, trial, constraints=cons)
    t_cmd_lin = _timed([*FOOTMS, "ik", str(out / "gm26.osim"), str(trc), "--out", str(tmp / "lin"), "-q"])
    t_cmd_full = _timed([*FOOTMS, "ik", str(out / "gm26.osim"), str(trc), "--out", str(tmp / "full"), "-q",
                         "--constraints", str(out / "gm26_constraints.yaml")])
    rows.append(("footms linear rhythms", lin.seconds, t_cmd_lin))
    rows.append(("footms all rhythms + contact", full.seconds, t_cmd_full))
    os_run = os_cmd = None
    if opensim_available():
        tasks = "".join(f'<IKMarkerTask name="{m}"><apply>true</apply><weight>1</weight></IKMarkerTask>'
                        for m in model.markers)
        setup = tmp / "setup_ik.xml"
        setup.write_text(
            '<?xml version="1.0" encoding="UTF-8" ?>\n<OpenSimDocument Version="40000">'
            '<InverseKinematicsTool name="gm26"><accuracy>1e-05</accuracy>'
            "<constraint_weight>Inf</constraint_weight>"
            f"<IKTaskSet><objects>{tasks}</objects></IKTaskSet><time_range>-inf inf</time_range>"
            "</InverseKinematicsTool></OpenSimDocument>\n")
        t0 = time.perf_counter()
        o = run_oracle("opensim_ik.py", [setup, out / "gm26.osim", trc, tmp / "opensim", "--repeat",
                                         str(args.repeat)], timeout=3600)
        os_cmd = time.perf_counter() - t0
        os_run = float(o["seconds"])
        rows.append(("OpenSim 4.6 IK (couplers only)", os_run, os_cmd))
    print(f"gm26 real right foot: build-foot --model gm26 {t_build:.1f} s (command); trial {n} frames, "
          f"{len(model.markers)} markers, {len(model.coordinates)} coordinates "
          f"({len(model.independent_coordinate_names)} independent with the couplers, "
          f"{len(model.independent_coordinate_names) - len(cons.heights)} with the arch rhythms)")
    print(f"{'':34s} {'kernel s':>9s} {'frames/s':>9s} {'command s':>10s}")
    for name, k, c in rows:
        print(f"{name:34s} {k:9.2f} {n / k:9.1f} {c:10.2f}")
    if os_run is not None:
        print(f"ratio OpenSim / footms (linear rhythms): kernel {os_run / lin.seconds:.2f}x, "
              f"command {os_cmd / t_cmd_lin:.2f}x")
    err = np.degrees(np.abs(full.q - Qt)[:, [i for i in cik.free if model.coordinates[i].motion_type != 'translational']])
    print(f"footms all rhythms vs the known motion (1 mm noise, unfiltered): RMS {np.sqrt((err ** 2).mean()):.2f} deg")


if __name__ == "__main__":
    main()
