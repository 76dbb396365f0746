"""Benchmark: foot-muscle moment arms, footms (CasADi) vs OpenSim 4.6.

Moment arms of the 12 extrinsic foot muscles of Gait2392's right leg about
ankle_angle_r and subtalar_angle_r at N random poses (uniform within each
coordinate's range, fixed seed).

* footms: build the KinematicModel and compile once (timed separately: the
  first time, with an empty function cache, and again as a later process
  does, loading the function from the cache, native code included once the
  background compile is done), then evaluate all poses batched.
* OpenSim: in a separate process (casadi and opensim cannot share one),
  timing only the loop setValue / realizePosition / computeMomentArm.

Run::

    . /tmp/venv/bin/activate
    python benchmarks/moment_arms.py [--poses 1000] [--model PATH] [--repeat 3]

Not collected by pytest (benchmarks/ is outside tests/).
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))

from oracle import opensim_available, run_oracle  # noqa: E402

DEFAULT_MODEL = (REPO.parent / "shared" / "data" / "opensim-models" / "Models" / "Gait2392_Simbody"
                 / "gait2392_thelen2003muscle.osim")
MUSCLES = ["tib_post_r", "flex_dig_r", "flex_hal_r", "tib_ant_r", "per_brev_r", "per_long_r",
           "per_tert_r", "ext_dig_r", "ext_hal_r", "med_gas_r", "lat_gas_r", "soleus_r"]
COORDINATES = ["ankle_angle_r", "subtalar_angle_r"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, default=1000)
    ap.add_argument("--model", type=Path, default=DEFAULT_MODEL)
    ap.add_argument("--seed", type=int, default=12345)
    ap.add_argument("--repeat", type=int, default=3, help="footms evaluations; the best is reported")
    args = ap.parse_args(argv)

    from footms.io.osim import read_osim
    from footms.engine import KinematicModel

    model = read_osim(args.model)
    names = model.coordinate_names
    lo = np.array([c.range[0] for c in model.coordinates])
    hi = np.array([c.range[1] for c in model.coordinates])
    Q = lo + (hi - lo) * np.random.default_rng(args.seed).random((args.poses, len(names)))

    # footms: build the symbolic model and the compiled function once
    t0 = time.perf_counter()
    km = KinematicModel(model)
    f = km.moment_arm_function(COORDINATES, MUSCLES)  # q -> (lengths, moment arms (12 x 2))
    km.evaluate_many(f, Q[:2])  # first evaluation, in case anything is lazy
    t_build = time.perf_counter() - t0
    from footms.engine import compile as fcompile

    built_now = fcompile.STATS["built"] > 0
    deadline = time.monotonic() + 600  # the background compile a first build starts (untimed)
    while list((fcompile.cache_dir() / "native").glob("*.lock")) and time.monotonic() < deadline:
        time.sleep(0.5)
    t0 = time.perf_counter()
    f_cached = KinematicModel(model).moment_arm_function(COORDINATES, MUSCLES)
    km.evaluate_many(f_cached, Q[:2])
    t_load = time.perf_counter() - t0
    native = f_cached.class_name() == "External"

    best = np.inf
    for _ in range(max(1, args.repeat)):
        t0 = time.perf_counter()
        _, R_fm = km.evaluate_many(f, Q)  # (N, 12, 2)
        best = min(best, time.perf_counter() - t0)
    t_fm = best
    best_cached = np.inf
    for _ in range(max(1, args.repeat)):  # the function as a later process loads it (native code when compiled)
        t0 = time.perf_counter()
        km.evaluate_many(f_cached, Q)
        best_cached = min(best_cached, time.perf_counter() - t0)
    R_fm = np.asarray(R_fm).reshape(args.poses, len(MUSCLES), len(COORDINATES))
    print(f"footms : build + compile {t_build:8.3f} s (once; {'built' if built_now else 'from the cache'}), "
          f"from the cache {t_load:8.3f} s ({'native code' if native else 'virtual machine'})")
    print(f"footms : {args.poses} poses x {len(MUSCLES)} muscles x {len(COORDINATES)} coordinates "
          f"{t_fm:8.4f} s (batched, best of {args.repeat}), {best_cached:8.4f} s loaded from the cache")

    if not opensim_available():
        print("OpenSim: not importable in this interpreter; no comparison")
        return 0
    with tempfile.TemporaryDirectory(prefix="footms-bench-") as tmp:
        tmp = Path(tmp)
        (tmp / "poses.json").write_text(json.dumps({"coordinates": names, "poses": Q.tolist()}))
        pairs = [[m, c] for c in COORDINATES for m in MUSCLES]
        (tmp / "pairs.json").write_text(json.dumps(pairs))
        t0 = time.perf_counter()
        run_oracle("opensim_kinematics.py", ["bench", str(args.model), str(tmp / "poses.json"),
                                             str(tmp / "out.json"), "--pairs", str(tmp / "pairs.json")])
        t_proc = time.perf_counter() - t0
        out = json.loads((tmp / "out.json").read_text())
    t_os = out["seconds"]
    R_os = np.asarray(out["moment_arms"]).reshape(args.poses, len(COORDINATES), len(MUSCLES))
    R_os = R_os.transpose(0, 2, 1)
    err = np.abs(R_fm - R_os).max()
    print(f"OpenSim: same loop {t_os:8.4f} s (setValue/realizePosition/computeMomentArm only; "
          f"process incl. model load {t_proc:.2f} s)")
    print(f"ratio  : OpenSim / footms = {t_os / t_fm:.1f}x  "
          f"(incl. footms build+compile: {t_os / (t_fm + t_build):.2f}x); from the cache: "
          f"{t_os / best_cached:.1f}x, {t_os / (best_cached + t_load):.1f}x including loading it")
    print(f"check  : max |footms - OpenSim| moment arm {err:.2e} m")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
