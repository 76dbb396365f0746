"""OpenSim 4.6 oracle for models with CoordinateCouplerConstraints (the gm26 foot), separate process.

Imports only opensim, numpy, json and sys (never casadi).

Subcommands (SI: rad, m)::

    assembled MODEL.osim POSES.json OUT.json [--pairs PAIRS.json]

POSES.json is ``{"coordinates": [names...], "poses": [[...], ...]}`` with the
*independent* coordinates. Per pose every coordinate is first set to 0, the
listed ones to their values (``setValue(s, v, False)``), then
``Model.assemble(s)``: OpenSim's assembler tracks every coordinate that is not
dependent on a coupler (``Model::createAssemblySolver``) and satisfies the
constraints, so the dependent coordinates follow from the couplers (assembly
accuracy 1e-12 instead of the default 1e-9). Writes
per pose every coordinate's value, every body's origin and rotation in ground,
every marker in ground and the largest position-constraint error
(``State.getQErr``), plus which coordinates OpenSim reports as dependent.
With ``--pairs PAIRS.json`` (``[[muscle, coordinate], ...]``) also, per pose,
each listed muscle's path length (``getLength``) and
``computeMomentArm(s, coordinate)`` in the assembled state (OpenSim's
MomentArmSolver, which follows the couplers).
"""
from __future__ import annotations

import json
import sys

import numpy as np
import opensim as osim
from osim_cli import append_ground_poses


def cmd_assembled(argv) -> None:
    pairs = []
    if "--pairs" in argv:
        k = argv.index("--pairs")
        with open(argv[k + 1]) as fh:
            pairs = [tuple(p) for p in json.load(fh)]
        argv = argv[:k] + argv[k + 2:]
    model_path, poses_path, out_path = argv
    try:
        osim.Logger.setLevelString("error")
    except Exception:
        pass
    model = osim.Model(model_path)
    model.set_assembly_accuracy(1e-12)  # default 1e-9: the couplers to round-off, not to the default
    state = model.initSystem()
    with open(poses_path) as fh:
        spec = json.load(fh)
    names = list(spec["coordinates"])
    poses = np.asarray(spec["poses"], float).reshape(-1, len(names))
    cset = model.getCoordinateSet()
    all_coords = [cset.get(i) for i in range(cset.getSize())]
    missing = [n for n in names if not cset.contains(n)]
    if missing:
        raise SystemExit(f"model has no coordinate(s): {', '.join(missing)}")
    bodies = [model.getBodySet().get(i) for i in range(model.getBodySet().getSize())]
    markers = [model.getMarkerSet().get(i) for i in range(model.getMarkerSet().getSize())]
    out = {
        "coordinate_names": [c.getName() for c in all_coords],
        "dependent": [c.getName() for c in all_coords if c.isDependent(state)],
        "n_constraints": model.getConstraintSet().getSize(),
        "body_names": [b.getName() for b in bodies],
        "marker_names": [m.getName() for m in markers],
        "q": [], "body_origin": [], "body_rotation": [], "marker_position": [], "qerr": [],
        "pairs": [list(p) for p in pairs], "lengths": [], "moment_arms": [],
    }
    muscles = model.getMuscles()
    mus_names = sorted({m for m, _ in pairs})
    out["muscle_names"] = mus_names
    for pose in poses:
        for c in all_coords:
            c.setValue(state, 0.0, False)
        for n, v in zip(names, pose):
            cset.get(n).setValue(state, float(v), False)
        model.assemble(state)
        model.realizePosition(state)
        out["q"].append([c.getValue(state) for c in all_coords])
        append_ground_poses(out, state, bodies, markers)
        if pairs:
            model.realizeVelocity(state)
            out["lengths"].append([muscles.get(m).getLength(state) for m in mus_names])
            out["moment_arms"].append([muscles.get(m).computeMomentArm(state, cset.get(c)) for m, c in pairs])
        qerr = state.getQErr()
        out["qerr"].append(max([abs(qerr.get(i)) for i in range(qerr.size())], default=0.0))
    with open(out_path, "w") as fh:
        json.dump(out, fh)
    print(json.dumps({"poses": len(poses), "dependent": len(out["dependent"])}))


def main(argv) -> None:
    if not argv:
        raise SystemExit(__doc__)
    cmd, rest = argv[0], argv[1:]
    if cmd == "assembled":
        cmd_assembled(rest)
    else:
        raise SystemExit(f"unknown subcommand {cmd!r}\n{__doc__}")


if __name__ == "__main__":
    main(sys.argv[1:])
