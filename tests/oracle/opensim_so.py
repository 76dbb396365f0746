"""OpenSim 4.6 static-optimization oracle, run as a separate process.

footms never imports OpenSim (casadi and opensim cannot share a process), so
tests and benchmarks run this script with ``sys.executable`` through
:func:`tests.oracle.run_oracle`. It imports only opensim, json, sys, time.

Usage::

    so MODEL.osim COORDS.mot OUT_DIR [--actuators FORCESET.xml] [--loads LOADS.xml]
       [--cutoff HZ] [--start T0] [--end T1] [--lock c1,c2,...] [--name NAME]
       [--exponent P] [--tol TOL] [--max-iter N]

An ``AnalyzeTool`` with one ``StaticOptimization`` analysis
(``use_model_force_set``, ``use_muscle_physiology``, activation exponent P,
``optimizer_convergence_criterion`` TOL (default 1e-4) and
``optimizer_max_iterations`` N (default 100)) is built in code: the model with the actuators of FORCESET.xml appended
(``replace_force_set`` false), the coordinates in ``--lock`` locked at their
default values, the external loads, the coordinates file low-passed at HZ
(OpenSim pads and resamples), and the time range. Results go to OUT_DIR
(``NAME_StaticOptimization_activation.sto`` and ``..._force.sto``). Prints one
JSON line ``{"activation": path, "force": path, "seconds": wall time of
tool.run()}``. Set ``OSIM_LOG=warn`` to see OpenSim's log (e.g. "OPTIMIZATION
FAILED" for frames it cannot solve).

The pipeline's own setup_static_optimization.xml does not run unchanged in
4.6 (foot_floor_loads.xml fails to load; the RRA kinematics header says
inDegrees=no but holds degrees), hence this script.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import opensim as osim
from osim_cli import dispatch, option


def run_so(args: list[str]) -> dict:
    model_path, coords, out_dir = args[0], args[1], Path(args[2])
    out_dir.mkdir(parents=True, exist_ok=True)
    name = option(args, "--name", "oracle")
    model = osim.Model(model_path)
    acts = option(args, "--actuators")
    if acts:
        fs = osim.ForceSet(acts)
        for i in range(fs.getSize()):
            model.updForceSet().cloneAndAppend(fs.get(i))
    for cname in (option(args, "--lock", "") or "").split(","):
        if cname:
            model.updCoordinateSet().get(cname).set_locked(True)
    model.finalizeFromProperties()

    t0 = float(option(args, "--start", "-inf"))
    t1 = float(option(args, "--end", "inf"))
    so = osim.StaticOptimization()
    so.setName("StaticOptimization")
    so.setStartTime(t0)
    so.setEndTime(t1)
    so.setUseModelForceSet(True)
    so.setActivationExponent(float(option(args, "--exponent", "2")))
    so.setUseMusclePhysiology(True)
    so.setInDegrees(True)
    tol = option(args, "--tol")
    if tol is not None:  # optimizer_convergence_criterion (OpenSim's default 1e-4)
        so.setConvergenceCriterion(float(tol))
    iters = option(args, "--max-iter")
    if iters is not None:  # optimizer_max_iterations (default 100)
        so.setMaxIterations(int(iters))
    model.addAnalysis(so)

    tool = osim.AnalyzeTool(model)
    tool.setName(name)
    tool.setModel(model)
    tool.setCoordinatesFileName(coords)
    loads = option(args, "--loads")
    if loads:
        tool.setExternalLoadsFileName(loads)
    tool.setLowpassCutoffFrequency(float(option(args, "--cutoff", "-1")))
    tool.setInitialTime(t0)
    tool.setFinalTime(t1)
    tool.setResultsDir(str(out_dir))
    tool.setLoadModelAndInput(True)
    tic = time.perf_counter()
    ok = tool.run()
    seconds = time.perf_counter() - tic
    if not ok:
        raise SystemExit("AnalyzeTool.run() returned false")
    act = out_dir / f"{name}_StaticOptimization_activation.sto"
    force = out_dir / f"{name}_StaticOptimization_force.sto"
    for p in (act, force):
        if not p.exists():
            raise SystemExit(f"AnalyzeTool did not write {p}")
    return {"activation": str(act), "force": str(force), "seconds": seconds}


def main(argv: list[str]) -> int:
    return dispatch(argv, {"so": run_so}, __doc__)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
