"""OpenSim 4.6 inverse-kinematics oracle, run as a separate process.

footms never imports OpenSim in its own process (OpenSim bundles its own
libcasadi; loading both crashes). Tests and benchmarks start this script
with ``sys.executable`` (see :func:`tests.oracle.run_oracle`); it imports
only opensim, json, sys, time and os.

Usage::

    opensim_ik.py SETUP.xml MODEL.osim TRIAL.trc OUT_DIR [--start T] [--end T]
                  [--repeat K]

Runs ``opensim.InverseKinematicsTool`` with the setup file's tasks,
accuracy and constraint weight, on the given model and trial (absolute
paths override the setup's ``model_file``/``marker_file``), and writes into
OUT_DIR:

* ``<tool name>_ik.mot``: the motion (OpenSim's format, degrees);
* ``<tool name>_ik_marker_errors.sto``: per frame total squared error,
  marker RMS and max error (m), as OpenSim reports them.

The last line of stdout is JSON: ``{"mot": ..., "errors": ..., "seconds":
..., "frames": ..., "opensim_version": ...}`` where ``seconds`` is the
wall time of ``tool.run()`` only (model loading excluded; with ``--repeat K``
the best of K runs).
"""
from __future__ import annotations

import json
import os
import sys
import time

import opensim as osim


def _arg(argv: list[str], flag: str, default=None):
    if flag in argv:
        i = argv.index(flag)
        value = argv[i + 1]
        del argv[i : i + 2]
        return value
    return default


def main(argv: list[str]) -> int:
    argv = list(argv)
    start = _arg(argv, "--start")
    end = _arg(argv, "--end")
    repeat = int(_arg(argv, "--repeat", "1"))
    if len(argv) != 4:
        print(__doc__, file=sys.stderr)
        return 2
    setup, model_path, trc, out_dir = (os.path.abspath(a) for a in argv)
    os.makedirs(out_dir, exist_ok=True)
    try:
        osim.Logger.setLevelString("error")
    except Exception:  # older bindings
        pass

    best = float("inf")
    for _ in range(max(repeat, 1)):
        tool = osim.InverseKinematicsTool(setup)
        model = osim.Model(model_path)
        tool.setModel(model)
        tool.setMarkerDataFileName(trc)
        name = tool.getName()
        mot = os.path.join(out_dir, f"{name}_ik.mot")
        tool.setOutputMotionFileName(mot)
        tool.setResultsDir(out_dir)
        tool.set_report_errors(True)
        if start is not None:
            tool.set_time_range(0, float(start))
        if end is not None:
            tool.set_time_range(1, float(end))
        t0 = time.perf_counter()
        ok = tool.run()
        best = min(best, time.perf_counter() - t0)
        if not ok:
            print("InverseKinematicsTool.run() returned false", file=sys.stderr)
            return 1

    errors = os.path.join(out_dir, f"{name}_ik_marker_errors.sto")
    with open(mot) as fh:
        lines = fh.read().splitlines()
    body = lines[[ln.strip().lower() for ln in lines].index("endheader") + 2 :]
    frames = sum(1 for ln in body if ln.strip())
    print(json.dumps({
        "mot": mot,
        "errors": errors,
        "seconds": best,
        "frames": frames,
        "opensim_version": osim.__version__,
    }))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
