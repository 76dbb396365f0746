"""Benchmark: the demo study as a user runs it, the time per subject (all stages, 3 walking trials).

Writes a demo cohort (``footms demo``: ``--controls`` + ``--varus`` subjects, each with a static
trial and 3 walking trials with force plates and plantar pressure) in a temporary folder and runs
``footms study study.yaml --jobs J`` on it as a process, twice:

* **cold**: an empty function cache (every CasADi function built; native code compiled in the
  background for later runs, waited for untimed before the next run);
* **warm**: ``--force`` (every stage computed again) with the filled cache;
* **warm, no figures**: the same with every stage's ``png: false`` (build_foot, axes, moment_arms,
  pgrf, so) in the study's overrides: what the figures cost.

Printed: the study's wall and CPU time (user + system of it and its workers), the time per subject
(wall / subjects: what a cohort costs on this machine with J workers), the sum of each subject's
stage times and the median per stage over the subjects, and the machine load. There is no OpenSim
equivalent of the whole pipeline (foot build, attach, torsion, axes, moment arms, scale, IK, pGRF,
ID, SO); benchmarks/commands.py compares the commands OpenSim has.

Run::

    .venv/bin/python benchmarks/demo_study.py [--controls 1 --varus 1 --jobs 2]

Not collected by pytest (benchmarks/ is outside tests/).
"""
from __future__ import annotations

import argparse
import os
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import yaml

BIN = Path(sys.executable).parent
FOOTMS = str(BIN / "footms") if (BIN / "footms").exists() else "footms"
#: the config sections with a ``png`` switch (their figures)
FIGURE_SECTIONS = ("build_foot", "axes", "moment_arms", "pgrf", "so")
STAGE_LINE = re.compile(r"^\s+(\S+)\s+ran\s+([0-9.]+) s\b")
SUBJECT_LINE = re.compile(r"^(sub-\S+): ")


def _run(argv: list[str], env: dict) -> tuple[float, float, str]:
    """(wall s, CPU s of the process and its children, stdout) of one process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    r = subprocess.run(argv, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} failed:\n{r.stdout[-2000:]}\n{r.stderr[-3000:]}")
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime), r.stdout


def stage_times(stdout: str) -> dict[str, dict[str, float]]:
    """Subject -> stage -> seconds, from the run tables ``footms study`` prints."""
    out: dict[str, dict[str, float]] = {}
    subject = None
    for line in stdout.splitlines():
        m = SUBJECT_LINE.match(line)
        if m:
            subject = m.group(1)
            out.setdefault(subject, {})
            continue
        m = STAGE_LINE.match(line)
        if m and subject:
            out[subject][m.group(1)] = float(m.group(2))
    return out


def _wait_for_background(cache: Path, limit_s: float = 1800.0) -> None:
    deadline = time.monotonic() + limit_s
    while list((cache / "native").glob("*.lock")) and time.monotonic() < deadline:
        time.sleep(0.5)


def _report(label: str, wall: float, cpu: float, n: int, jobs: int, times: dict) -> None:
    sums = [sum(v.values()) for v in times.values()]
    per_stage = defaultdict(list)
    for v in times.values():
        for k, t in v.items():
            per_stage[k].append(t)
    print(f"{label}: study {wall:.1f} s wall ({cpu:.1f} s CPU) for {n} subjects with --jobs {jobs}: "
          f"{wall / n:.1f} s per subject; stage times per subject {min(sums):.1f}-{max(sums):.1f} s "
          f"(median {statistics.median(sums):.1f} s)", flush=True)
    print("    " + ", ".join(f"{k} {statistics.median(v):.2f}" for k, v in per_stage.items()), flush=True)


def bench(controls: int, varus: int, jobs: int) -> None:
    """Make the cohort, run the study cold and warm, print the times."""
    with tempfile.TemporaryDirectory(prefix="footms-demo-bench-") as tmp:
        tmp = Path(tmp)
        env = dict(os.environ, FOOTMS_CACHE_DIR=str(tmp / "cache"))
        env.pop("FOOTMS_NATIVE", None)
        env.pop("PYTHONDONTWRITEBYTECODE", None)  # a user's installation keeps bytecode caches
        cohort = tmp / "demo"
        w, c, _ = _run([FOOTMS, "demo", str(cohort), "--controls", str(controls), "--varus", str(varus)], env)
        n = controls + varus
        print(f"demo cohort of {n} subjects written in {w:.1f} s (untimed below)", flush=True)
        study = [FOOTMS, "study", str(cohort / "study.yaml"), "--jobs", str(jobs), "--no-figures"]
        w, c, out = _run(study, env)
        _report("cold cache", w, c, n, jobs, stage_times(out))
        _wait_for_background(tmp / "cache")
        w, c, out = _run(study + ["--force"], env)
        _report("warm cache", w, c, n, jobs, stage_times(out))
        path = cohort / "study.yaml"
        data = yaml.safe_load(path.read_text())
        over = data.setdefault("overrides", {}) or {}
        for sec in FIGURE_SECTIONS:
            over.setdefault(sec, {})["png"] = False
        data["overrides"] = over
        path.write_text(yaml.safe_dump(data, sort_keys=False))
        w, c, out = _run(study + ["--force"], env)
        _report("warm cache, no figures", w, c, n, jobs, stage_times(out))
    print(f"(machine load average now {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controls", type=int, default=1)
    ap.add_argument("--varus", type=int, default=1)
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args(argv)
    bench(max(args.controls, 1), max(args.varus, 1), max(args.jobs, 1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
