"""Benchmark: whole commands as a user runs them, footms vs OpenSim 4.6's tools, in the same run.

Each command is a separate process started from the shell's point of view
(``footms ...`` vs ``python benchmarks/opensim_tool.py ...`` or
``tests/oracle/opensim_so.py``), in its own copy of the subject01 inputs of
opensim-models/Pipelines/Gait2392_Simbody:

* ik: ``footms ik --setup subject01_Setup_IK.xml`` vs
  ``InverseKinematicsTool(subject01_Setup_IK.xml).run()`` (121 frames);
* id: ``footms id -s subject01_Setup_InverseDynamics.xml`` vs
  ``InverseDynamicsTool(subject01_Setup_InverseDynamics.xml).run()`` (76 frames);
* so: ``footms so`` on subject01_simbody.osim, OutputReference's walk1 IK
  motion, subject01_walk1_grf.xml, gait2392_SO_Residual_Actuators.xml,
  6 Hz, 0.5-2.0 s (95 frames), MTP locked, vs OpenSim's AnalyzeTool with a
  StaticOptimization analysis on the same inputs (tests/oracle/opensim_so.py).

footms runs twice per round: **cold** (an empty cache folder: everything
built; native code compiled in the background for later runs, which is
waited for, untimed, before the next process starts) and **warm** (the
cache filled by an earlier run, native code included). The three processes
alternate, ``--repeat`` rounds (default 5); the medians of the wall times
and of the CPU times (user + system of the process and its children) are
printed with the ratios OpenSim / footms (above 1: footms is faster).
Also the start-up of ``footms --version`` and ``footms --help``.

Both sides run as on a user's installation: ``PYTHONDONTWRITEBYTECODE`` (set in some CI and
sandbox shells) is removed from the processes' environment, so Python's bytecode caches are
written once (by untimed warm-up runs) and used; with it set, every footms process compiled its
~400 source modules again (about 0.9 s of each command).

Run::

    .venv/bin/python benchmarks/commands.py [--repeat 5] [--only ik,id,so]

Not collected by pytest (benchmarks/ is outside tests/).
"""
from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
FOOTMS = str(BIN / "footms") if (BIN / "footms").exists() else "footms"
PIPELINE = REPO.parent / "shared" / "data" / "opensim-models" / "Pipelines" / "Gait2392_Simbody"
OPENSIM_TOOL = REPO / "benchmarks" / "opensim_tool.py"
OPENSIM_SO = REPO / "tests" / "oracle" / "opensim_so.py"

SO_ARGS = ["-e", "subject01_walk1_grf.xml", "-a", "gait2392_SO_Residual_Actuators.xml", "--cutoff", "6",
           "--start", "0.5", "--end", "2.0"]
CASES = {
    "ik": ([FOOTMS, "ik", "--setup", "subject01_Setup_IK.xml", "-q"],
           [sys.executable, str(OPENSIM_TOOL), "ik", "subject01_Setup_IK.xml"]),
    "id": ([FOOTMS, "id", "-s", "subject01_Setup_InverseDynamics.xml"],
           [sys.executable, str(OPENSIM_TOOL), "id", "subject01_Setup_InverseDynamics.xml"]),
    "so": ([FOOTMS, "so", "subject01_simbody.osim", "subject01_walk1_ik.mot", *SO_ARGS,
            "--lock", "mtp_angle_*", "-o", "so_out"],
           [sys.executable, str(OPENSIM_SO), "so", "subject01_simbody.osim", "subject01_walk1_ik.mot", "so_os",
            "--actuators", "gait2392_SO_Residual_Actuators.xml", "--loads", "subject01_walk1_grf.xml",
            "--cutoff", "6", "--start", "0.5", "--end", "2.0", "--lock", "mtp_angle_r,mtp_angle_l"]),
}


def _inputs(folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for p in list(PIPELINE.glob("*.*")) + list((PIPELINE / "OutputReference").glob("*.*")):
        if p.is_file():
            shutil.copy2(p, folder / p.name)
    return folder


def _timed(argv: list[str], cwd: Path, env: dict) -> tuple[float, float]:
    """(wall s, CPU s) of one process (CPU: user + system of it and its children)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    r = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} failed in {cwd}:\n{r.stderr[-3000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def _wait_for_background(cache: Path, limit_s: float = 1800.0) -> None:
    """Let the background compiles a cold run started finish (untimed)."""
    deadline = time.monotonic() + limit_s
    while list((cache / "native").glob("*.lock")) and time.monotonic() < deadline:
        time.sleep(0.5)


def _median(xs: list[float]) -> float:
    return statistics.median(xs) if xs else float("nan")


def bench(cases: list[str], repeat: int = 5) -> dict:
    """Medians (s) per case of footms cold, footms warm and OpenSim; prints them and the ratios."""
    results = {}
    with tempfile.TemporaryDirectory(prefix="footms-bench-") as tmp:
        tmp = Path(tmp)
        base = dict(os.environ)
        base.pop("FOOTMS_NATIVE", None)  # the user's default: auto
        base.pop("PYTHONDONTWRITEBYTECODE", None)  # a user's installation keeps bytecode caches
        startup = {}
        for what in ("--version", "--help"):
            env = dict(base, FOOTMS_CACHE_DIR=str(tmp / "startup"))
            _timed([FOOTMS, what], tmp, env)  # bytecode caches written
            startup[what] = [_timed([FOOTMS, what], tmp, env) for _ in range(repeat)]
        for name in cases:
            footms_argv, opensim_argv = CASES[name]
            warm_cache = tmp / f"{name}-warm-cache"
            work = _inputs(tmp / f"{name}-work")
            env_warm = dict(base, FOOTMS_CACHE_DIR=str(warm_cache))
            # fill the warm cache: functions and native code (compiled now); both sides' bytecode caches
            _timed(footms_argv, work, dict(env_warm, FOOTMS_NATIVE="sync"))
            _timed(opensim_argv, work, base)
            rows = {"cold": [], "warm": [], "opensim": []}
            for i in range(repeat):
                cold_cache = tmp / f"{name}-cold-cache-{i}"
                env_cold = dict(base, FOOTMS_CACHE_DIR=str(cold_cache))
                rows["cold"].append(_timed(footms_argv, work, env_cold))
                _wait_for_background(cold_cache)
                shutil.rmtree(cold_cache, ignore_errors=True)
                rows["warm"].append(_timed(footms_argv, work, env_warm))
                rows["opensim"].append(_timed(opensim_argv, work, base))
            med = {k: (_median([w for w, _ in v]), _median([c for _, c in v])) for k, v in rows.items()}
            results[name] = med
            os_w, os_c = med["opensim"]
            print(f"{name}: OpenSim {os_w:.2f} s wall ({os_c:.2f} s CPU); "
                  f"footms cold {med['cold'][0]:.2f} s ({med['cold'][1]:.2f}), "
                  f"warm {med['warm'][0]:.2f} s ({med['warm'][1]:.2f}); "
                  f"OpenSim/footms wall: {os_w / med['cold'][0]:.2f}x cold, {os_w / med['warm'][0]:.2f}x warm; "
                  f"CPU: {os_c / med['cold'][1]:.2f}x cold, {os_c / med['warm'][1]:.2f}x warm", flush=True)
        for what, v in startup.items():
            w, c = _median([x for x, _ in v]), _median([y for _, y in v])
            results[f"footms {what}"] = (w, c)
            print(f"footms {what}: {w:.2f} s wall ({c:.2f} s CPU)")
    print(f"(medians of {repeat}; machine load average now {os.getloadavg()[0]:.1f} "
          f"on {os.cpu_count()} cores)")
    return results


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--only", default="ik,id,so", help="comma-separated cases (ik, id, so)")
    args = ap.parse_args(argv)
    cases = [c for c in args.only.split(",") if c]
    unknown = [c for c in cases if c not in CASES]
    if unknown:
        ap.error(f"unknown case(s) {', '.join(unknown)}; choose from {', '.join(CASES)}")
    if not PIPELINE.exists():
        print(f"needs {PIPELINE} (the project's ../shared/data)")
        return 1
    bench(cases, max(args.repeat, 1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
