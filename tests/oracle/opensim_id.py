"""OpenSim 4.6 inverse-dynamics oracle, run as a separate process.

footms never imports OpenSim (casadi and opensim cannot share a process), so
tests and benchmarks run this script with ``sys.executable`` through
:func:`tests.oracle.run_oracle`. It imports only opensim, json, sys, time.

Subcommands::

    id     MODEL.osim COORDS.mot OUT_DIR [--loads LOADS.xml] [--cutoff HZ]
           [--start T0] [--end T1] [--exclude muscles]
    spline TABLE.json OUT.json
    filter IN.sto OUT.sto CUTOFF

``id`` runs ``opensim.InverseDynamicsTool`` with the given settings (as
subject01_Setup_InverseDynamics.xml does, but with the paths given here)
and writes ``OUT_DIR/id.sto``; it prints one JSON line
``{"sto": path, "seconds": wall time of tool.run(), "columns": [...]}``.

``spline`` fits OpenSim's ``GCVSpline`` to columns and evaluates it and its
derivatives, so footms' spline can be compared with OpenSim's.
TABLE.json is ``{"degree": 5, "x": [...], "columns": {name: [...]},
"at": [...], "orders": [0, 1, 2]}``; OUT.json has ``{name: {order: [...]}}``.

``filter`` applies what the InverseDynamicsTool does to its coordinates
(``Storage.pad(size // 2)`` then ``Storage.lowpassIIR(CUTOFF)``) to IN.sto
and prints OUT.sto with 17 significant digits.
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import opensim as osim
from osim_cli import dispatch, option


def run_id(args: list[str]) -> dict:
    model_path, coords, out_dir = args[0], args[1], Path(args[2])
    out_dir.mkdir(parents=True, exist_ok=True)
    tool = osim.InverseDynamicsTool()
    tool.setName("oracle_id")
    model = osim.Model(model_path)
    tool.setModel(model)
    tool.setCoordinatesFileName(coords)
    loads = option(args, "--loads")
    if loads:
        tool.setExternalLoadsFileName(loads)
    tool.setLowpassCutoffFrequency(float(option(args, "--cutoff", "-1")))
    tool.setStartTime(float(option(args, "--start", "-inf")))
    tool.setEndTime(float(option(args, "--end", "inf")))
    excl = osim.ArrayStr()
    for name in (option(args, "--exclude", "muscles") or "").split(","):
        if name:
            excl.append(name)
    tool.setExcludedForces(excl)
    tool.setResultsDir(str(out_dir))
    tool.setOutputGenForceFileName("id.sto")
    t0 = time.perf_counter()
    ok = tool.run()
    seconds = time.perf_counter() - t0
    if not ok:
        raise SystemExit("InverseDynamicsTool.run() returned false")
    sto = out_dir / "id.sto"
    return {"sto": str(sto), "seconds": seconds}


def run_spline(args: list[str]) -> dict:
    with open(args[0]) as fh:
        spec = json.load(fh)
    degree = int(spec.get("degree", 5))
    x = [float(v) for v in spec["x"]]
    at = [float(v) for v in spec["at"]]
    orders = [int(o) for o in spec.get("orders", [0, 1, 2])]
    table = osim.TimeSeriesTable(x)
    names = list(spec["columns"])
    for name in names:
        table.appendColumn(name, osim.Vector([float(v) for v in spec["columns"][name]]))
    splines = osim.GCVSplineSet(table, names, degree, 0.0)
    out: dict = {}
    for i, name in enumerate(names):
        spl = splines.get(i)
        res = {}
        for o in orders:
            vals = []
            for t in at:
                if o == 0:
                    vals.append(spl.calcValue(osim.Vector(1, t)))
                else:
                    deriv = osim.StdVectorInt()
                    for _ in range(o):
                        deriv.append(0)
                    vals.append(spl.calcDerivative(deriv, osim.Vector(1, t)))
            res[str(o)] = vals
        out[name] = res
    with open(args[1], "w") as fh:
        json.dump(out, fh)
    return {"out": args[1]}


def run_filter(args: list[str]) -> dict:
    sto = osim.Storage(args[0])
    sto.pad(sto.getSize() // 2)
    sto.lowpassIIR(float(args[2]))
    labels = [sto.getColumnLabels().get(i) for i in range(sto.getColumnLabels().getSize())]
    ncol = len(labels) - 1
    rows = []
    for i in range(sto.getSize()):
        vec = sto.getStateVector(i)
        data = vec.getData()
        rows.append([vec.getTime()] + [data.get(j) for j in range(ncol)])
    with open(args[1], "w") as fh:
        fh.write("filtered\nversion=1\nnRows=%d\nnColumns=%d\ninDegrees=no\nendheader\n"
                 % (len(rows), ncol + 1))
        fh.write("\t".join(labels) + "\n")
        for r in rows:
            fh.write("\t".join(repr(float(v)) for v in r) + "\n")
    return {"out": args[1], "rows": len(rows)}


def main(argv: list[str]) -> int:
    return dispatch(argv, {"id": run_id, "spline": run_spline, "filter": run_filter}, __doc__)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
