"""Benchmark: forward simulation, footms vs OpenSim 4.6's Manager, measured in the same run.

Each case is the same 0.5 s simulation of the same model file from the same
initial state at the same accuracy (footms ``accuracy`` = OpenSim
``Manager.setIntegratorAccuracy``), reporting every 5 ms on both sides:

* ``double_pendulum``: opensim-models DoublePendulum (2 pins, gravity only);
* ``bouncing_block``: opensim-models BouncingBlock (FreeJoint block, two
  links, Hunt-Crossley heel contact, spring, bushing, coordinate limit) with
  its two PointOnLineConstraints off (footms does not interpret them),
  dropped from its default pose;
* ``gait2392_legs``: the embedded Gait2392, pelvis locked, muscles off,
  legs and trunk released from a stride pose (no contact: non-stiff);
* ``foot_drop``: the personalized foot-leg model (the real right foot of
  ../shared/data built and attached by footms) with Hunt-Crossley spheres
  under heel, MT1, MT5 and hallux and spring-dampers on the right leg,
  dropped 1 cm onto the floor (tests/test_forward_foot.py), accuracy 1e-6.

Kernel: the integration only (model built, integrator constructed), the
best of ``--repeat`` runs, CPU time (``time.process_time``: fair on a
loaded machine) and wall time. footms: CVODES BDF (the default, for stiff
contact) and, for the runs without contact, CVODES Adams (``adams``), as
footms runs by default (``compile=None``: ``$FOOTMS_NATIVE`` auto, native
code for equations of motion up to ``LARGE_COMPILE`` operations, compiled
once and cached; the VM above), in CasADi's virtual machine and with the
equations of motion compiled to C (``compile=True``; the compile, cached on
disk after the first run, is reported apart; BDF's compiled Jacobian of the large Gait2392 takes many
minutes of gcc, so it is left out unless ``--compile-large``). OpenSim:
``Manager.integrate`` (Runge-Kutta-Merson, OpenSim's default) in the oracle
process (casadi and opensim cannot share one). The agreement of the joint
angles is printed as a check.

Whole command (``--command``): ``footms simulate MODEL --config ...`` as a
subprocess (reads the model, builds, integrates, writes the .sto files and
the figure) against OpenSim's ``ForwardTool`` run from a setup file in a
subprocess (reads the model, integrates, writes its states .sto), both from
the model's default state over 0.5 s, without the figure (OpenSim draws
none); wall and child CPU time. For small models this measures start-up
(imports) more than simulation.

Run::

    .venv/bin/python benchmarks/simulate.py [--repeat 3] [--command] [--cases bouncing_block]

Not collected by pytest (benchmarks/ is outside tests/).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import resource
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

from oracle import opensim_available, run_oracle  # noqa: E402

from footms.data import resolve_model  # noqa: E402
from footms.datasets.real_feet import shared_data_dir  # noqa: E402

MODELS = shared_data_dir() / "opensim-models" / "Models"
T_END, STEP, ACCURACY = 0.5, 0.005, 1e-8


def _read(path):
    from footms.io.osim import read_osim

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return read_osim(path)


def cases(tmp: Path) -> dict:
    """name -> dict(model path, q0, u0, locked, disable (OpenSim), ignore (footms))."""
    out = {}
    dp = MODELS / "DoublePendulum" / "double_pendulum.osim"
    if dp.exists():
        out["double_pendulum"] = dict(path=dp, q0={}, u0={}, locked=[], muscles=False)
    bb = MODELS / "BouncingBlock" / "bouncing_block.osim"
    if bb.exists():
        free = tmp / "bouncing_block_unconstrained.osim"
        free.write_text(bb.read_text().replace("<isEnforced>true</isEnforced>",
                                               "<isEnforced>false</isEnforced>"))
        out["bouncing_block"] = dict(path=free, q0={}, u0={}, locked=[], muscles=False, contact=True)
    g = Path(resolve_model("gait2392"))
    model = _read(g)
    out["gait2392_legs"] = dict(
        path=g, locked=[c for c in model.coordinate_names if c.startswith("pelvis")], muscles=True,
        large=True, command=False,  # muscles and locks are not in the file: no ForwardTool twin
        q0={"hip_flexion_r": math.radians(30), "knee_angle_r": math.radians(-40),
            "hip_flexion_l": math.radians(-10), "ankle_angle_l": math.radians(15)},
        u0={"hip_flexion_r": -2.0})
    try:
        from footms.pipeline.stages.attach import attach_subject
        from test_forward_foot import drop_model
        from foot_support import write_real_subject
        from conftest import GEOMETRY

        if GEOMETRY.is_dir():
            from footms.io.osim import write_osim

            folder = write_real_subject(tmp / "sub-right", GEOMETRY, "right")
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                attached = attach_subject(folder, mesh_folders=[GEOMETRY])
            path = write_osim(drop_model(attached), tmp / "foot_drop.osim")
            out["foot_drop"] = dict(path=path, q0={}, u0={}, locked=[], muscles=False,
                                    contact=True, accuracy=1e-6, large=True)
    except ImportError:  # pragma: no cover - tests/ not importable
        pass
    return out


def bench_kernel(name: str, case: dict, tmp: Path, repeat: int, compile_large: bool = False) -> dict:
    from footms.engine.forward import ForwardDynamics

    model = _read(case["path"])
    ignore = ["muscles"] if case["muscles"] else []
    row = {"case": name}
    results = {}
    acc = case.get("accuracy", ACCURACY)
    row["accuracy"] = acc
    # footms' default (compile=None: $FOOTMS_NATIVE, native code for models up to LARGE_COMPILE
    # operations, compiled once and cached), then the virtual machine and native code explicitly
    variants = [("default", "cvodes", None), ("vm", "cvodes", False)]
    if not case.get("contact"):
        variants.append(("vm_adams", "adams", False))
    if compile_large or not case.get("large"):
        variants.append(("compiled", "cvodes", True))
    if not case.get("contact"):
        variants.append(("compiled_adams", "adams", True))
    for label, method, compile_ in variants:
        t = time.perf_counter()
        fd = ForwardDynamics(model, locked=case["locked"], ignore=ignore, compile=compile_)
        fd.simulate(case["q0"], case["u0"], (0, T_END), STEP, method=method, accuracy=acc)
        row[f"{label}_build_s"] = time.perf_counter() - t
        cpus, walls = [], []
        for _ in range(max(repeat, 1)):
            res = fd.simulate(case["q0"], case["u0"], (0, T_END), STEP, method=method, accuracy=acc)
            cpus.append(res.cpu_seconds)
            walls.append(res.seconds)
        row[f"{label}_cpu_s"], row[f"{label}_wall_s"] = min(cpus), min(walls)
        row[f"{label}_steps"] = res.stats.get("nsteps")
        results[label] = res
    row["variants"] = [v[0] for v in variants]
    if opensim_available():
        spec = dict(model=str(case["path"]), t0=0.0, t1=T_END, step=STEP, accuracy=acc,
                    q0=case["q0"], u0=case["u0"], locked=case["locked"],
                    disable=list(model.muscles) if case["muscles"] else [], record=False)
        sp, out = tmp / f"{name}_spec.json", tmp / f"{name}_opensim.json"
        sp.write_text(json.dumps(spec))
        cpu, wall = [], []
        for _ in range(max(repeat, 1)):
            run_oracle("opensim_forward.py", ["simulate", sp, out], timeout=1800)
            ref = json.loads(out.read_text())
            cpu.append(ref["cpu_seconds"])
            wall.append(ref["seconds"])
        row["opensim_cpu_s"], row["opensim_wall_s"] = min(cpu), min(wall)
        res = results["vm"]
        dq = max(float(np.abs(res.q[:, i] - np.asarray(ref["value"][c])).max())
                 for i, c in enumerate(res.coordinate_names)
                 if model.coordinate(c).motion_type == "rotational")
        row["max_dq_deg"] = math.degrees(dq)
    return row


def _setup_xml(path: Path, model: Path, results: Path, accuracy: float) -> Path:
    path.write_text(f"""<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40600">
  <ForwardTool name="bench">
    <model_file>{model}</model_file>
    <results_directory>{results}</results_directory>
    <initial_time>0</initial_time>
    <final_time>{T_END}</final_time>
    <maximum_number_of_integrator_steps>200000</maximum_number_of_integrator_steps>
    <minimum_integrator_step_size>1e-12</minimum_integrator_step_size>
    <integrator_error_tolerance>{accuracy}</integrator_error_tolerance>
  </ForwardTool>
</OpenSimDocument>
""")
    return path


def _timed(cmd: list[str], cwd: Path) -> tuple[float, float]:
    """(wall s, child CPU s) of one subprocess."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    wall = time.perf_counter() - t
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(map(str, cmd))} failed:\n{proc.stderr[-3000:]}")
    return wall, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)


def bench_command(name: str, case: dict, tmp: Path, repeat: int) -> dict:
    """Whole command from the model's default state: footms simulate vs OpenSim ForwardTool."""
    footms = Path(sys.executable).with_name("footms")
    cfg = tmp / f"{name}_simulate.yaml"
    acc = case.get("accuracy", ACCURACY)
    cfg.write_text(f"simulate:\n  time_range: [0, {T_END}]\n  report_interval: {STEP}\n"
                   f"  accuracy: {acc}\n  ignore: [muscles]\n  name: {name}\n  figure: false\n")
    row = {"case": name}
    variants = [("footms", [])] + ([] if case.get("large") else [("footms_compiled", ["--compile"])])
    for label, extra in variants:
        # warm the caches once (built functions; native code of a small model is compiled by default:
        # a one-off per model)
        _timed([str(footms), "simulate", str(case["path"]), "--config", str(cfg), "--out",
                str(tmp / "warm"), *extra], tmp)
        runs = [_timed([str(footms), "simulate", str(case["path"]), "--config", str(cfg), "--out",
                        str(tmp / label), *extra], tmp) for _ in range(max(repeat, 1))]
        row[f"{label}_wall_s"] = min(r[0] for r in runs)
        row[f"{label}_cpu_s"] = min(r[1] for r in runs)
    if opensim_available():
        setup = _setup_xml(tmp / f"{name}_forward_setup.xml", case["path"], tmp / "osim_results", acc)
        (tmp / "osim_results").mkdir(exist_ok=True)
        script = REPO / "tests" / "oracle" / "opensim_forward.py"
        runs = [_timed([sys.executable, str(script), "tool", str(setup)], tmp)
                for _ in range(max(repeat, 1))]
        row["opensim_wall_s"] = min(r[0] for r in runs)
        row["opensim_cpu_s"] = min(r[1] for r in runs)
    return row


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--command", action="store_true", help="also time the whole command")
    ap.add_argument("--cases", nargs="*", default=None, help="subset of the cases")
    ap.add_argument("--compile-large", action="store_true",
                    help="also compile the large models (gait2392: minutes of gcc and >1 GB the "
                         "first time)")
    args = ap.parse_args(argv)
    if not opensim_available():
        print("OpenSim (the oracle) is not importable here: footms times only")
    with tempfile.TemporaryDirectory(prefix="footms-bench-sim-") as tmp_:
        tmp = Path(tmp_)
        os.environ.setdefault("FOOTMS_CACHE_DIR", str(Path.home() / ".cache" / "footms"))
        all_cases = cases(tmp)
        names = args.cases or list(all_cases)
        print(f"forward simulation 0-{T_END} s, report every {STEP * 1e3:g} ms, accuracy {ACCURACY:g}")
        for name in names:
            r = bench_kernel(name, all_cases[name], tmp, args.repeat, args.compile_large)
            parts = []
            for v in r["variants"]:
                extra = (f", build+compile {r[v + '_build_s']:.1f} s (cached after the first run)"
                         if v.startswith("compiled") or v == "default" else "")
                parts.append(f"{v} {r[v + '_cpu_s'] * 1e3:.1f} ms ({r[v + '_steps']} steps{extra})")
            print(f"{name} (accuracy {r['accuracy']:g}): footms CPU " + "; ".join(parts))
            if "opensim_cpu_s" in r:
                best = min(r["variants"], key=lambda v: r[v + "_cpu_s"])
                print(f"    OpenSim Manager {r['opensim_cpu_s'] * 1e3:.1f} ms CPU "
                      f"({r['opensim_wall_s'] * 1e3:.0f} ms wall): footms default "
                      f"{r['opensim_cpu_s'] / r['default_cpu_s']:.1f}x faster, VM "
                      f"{r['opensim_cpu_s'] / r['vm_cpu_s']:.1f}x, best ({best}) "
                      f"{r['opensim_cpu_s'] / r[best + '_cpu_s']:.1f}x; max |dq| "
                      f"{r['max_dq_deg']:.2g} deg", flush=True)
        if args.command:
            for name in [n for n in names if all_cases[n].get("command", True)]:
                r = bench_command(name, all_cases[name], tmp, args.repeat)
                line = (f"{name:16s} whole command: footms simulate {r['footms_wall_s']:.2f} s wall "
                        f"({r['footms_cpu_s']:.2f} s CPU)")
                best = r["footms_cpu_s"]
                if "footms_compiled_wall_s" in r:
                    line += (f", with --compile (cached) {r['footms_compiled_wall_s']:.2f} s "
                             f"({r['footms_compiled_cpu_s']:.2f} s CPU)")
                    best = min(best, r["footms_compiled_cpu_s"])
                if "opensim_wall_s" in r:
                    line += (f"; OpenSim ForwardTool {r['opensim_wall_s']:.2f} s wall "
                             f"({r['opensim_cpu_s']:.2f} s CPU) -> {r['opensim_cpu_s'] / best:.1f}x CPU")
                print(line, flush=True)


if __name__ == "__main__":
    main()
