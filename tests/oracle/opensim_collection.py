"""OpenSim 4.6 oracle for the opensim-models collection (run as a separate process).

Usage::

    opensim_collection.py evaluate MODEL.osim POSES.json OUT.json

POSES.json: ``{"coordinates": [names], "poses": [[...], ...]}`` with every
coordinate of the model (SI). For each pose the script sets every
coordinate with ``setValue(s, v, False)`` (no assembly), realizes Position
and writes:

* ``qerr``: the largest position-constraint error (``State.getQErr``),
  which is 0 when the pose satisfies the model's couplers and locks;
* ``q_read``: the coordinate values read back (a locked coordinate keeps
  its locked value);
* every body's origin and rotation in ground, every marker's position;
* every muscle's length (``getLength``) and ``computeMomentArm`` about every
  coordinate (muscles x coordinates, in OpenSim's order).

If OpenSim cannot load the model, OUT.json holds ``{"load_error": message}``.
"""
from __future__ import annotations

import json
import sys

import numpy as np
import opensim as osim
from osim_cli import append_ground_poses


def cmd_evaluate(model_path: str, poses_path: str, out_path: str) -> None:
    try:
        osim.Logger.setLevelString("error")
    except Exception:  # older bindings
        pass
    try:
        model = osim.Model(model_path)
        state = model.initSystem()
    except Exception as exc:  # the model itself is the question here
        with open(out_path, "w") as fh:
            json.dump({"load_error": str(exc)}, fh)
        return
    with open(poses_path) as fh:
        spec = json.load(fh)
    names = list(spec["coordinates"])
    poses = np.asarray(spec["poses"], dtype=float).reshape(-1, len(names))
    cset = model.getCoordinateSet()
    coords = [cset.get(n) for n in names]
    bodies = [model.getBodySet().get(i) for i in range(model.getBodySet().getSize())]
    markers = [model.getMarkerSet().get(i) for i in range(model.getMarkerSet().getSize())]
    muscles = model.getMuscles()
    mus = [muscles.get(i) for i in range(muscles.getSize())]
    all_coords = [cset.get(i) for i in range(cset.getSize())]
    out = {
        "coordinates": names,
        "opensim_coordinates": [c.getName() for c in all_coords],
        "locked": [c.getName() for c in all_coords if c.getLocked(state)],
        "body_names": [b.getName() for b in bodies],
        "marker_names": [m.getName() for m in markers],
        "muscle_names": [m.getName() for m in mus],
        "qerr": [], "q_read": [], "body_origin": [], "body_rotation": [], "marker_position": [],
        "lengths": [], "moment_arms": [],
    }
    for q in poses:
        for c, v in zip(coords, q):
            c.setValue(state, float(v), False)
        model.realizePosition(state)
        qerr = state.getQErr()
        out["qerr"].append(max([abs(qerr.get(i)) for i in range(qerr.size())], default=0.0))
        out["q_read"].append([c.getValue(state) for c in coords])
        append_ground_poses(out, state, bodies, markers)
        out["lengths"].append([m.getLength(state) for m in mus])
        out["moment_arms"].append([[m.computeMomentArm(state, c) for c in all_coords] for m in mus])
    with open(out_path, "w") as fh:
        json.dump(out, fh)


def main(argv=None) -> None:
    argv = list(sys.argv[1:] if argv is None else argv)
    if len(argv) != 4 or argv[0] != "evaluate":
        raise SystemExit(f"usage: {sys.argv[0]} evaluate MODEL.osim POSES.json OUT.json")
    cmd_evaluate(*argv[1:])


if __name__ == "__main__":
    main()
