"""OpenSim 4.6 kinematics oracle, run as a separate process.

footms never imports OpenSim (OpenSim bundles its own libcasadi, and loading
both in one process crashes). Tests call this script with ``sys.executable``
through :func:`tests.oracle.run_oracle`; it imports only opensim, numpy,
json and sys.

Subcommands (all values SI: rad, m)::

    fk        MODEL.osim POSES.json OUT.json
    muscles   MODEL.osim POSES.json OUT.json [--pairs PAIRS.json]
    roundtrip MODEL.osim [OUT.json]
    bench     MODEL.osim POSES.json OUT.json --pairs PAIRS.json

POSES.json is ``{"coordinates": [names...], "poses": [[...], ...]}``. Each
pose sets the listed coordinates by name with ``setValue(s, v, False)`` (no
assembly, no constraint projection) and realizes Position. Coordinates not
listed keep their default values.

``fk`` writes, per pose, every body's origin in ground and rotation matrix
(``getTransformInGround``) and every marker's location in ground.

``muscles`` writes, per pose, every muscle's path length and moment arms
``computeMomentArm(s, coord)`` for the requested (muscle, coordinate)
pairs. PAIRS.json is ``[[muscle, coordinate], ...]`` or
``{muscle: [coordinates...]}``; default is all muscles x all coordinates.

``roundtrip`` prints (and optionally writes) component counts of the model.

``bench`` times only the loop setValue/realizePosition/computeMomentArm
over the poses and the pairs, and writes ``{"seconds": ..., "moment_arms": ...}``.
"""
from __future__ import annotations

import json
import sys
import time

import numpy as np
import opensim as osim


def _quiet() -> None:
    try:
        osim.Logger.setLevelString("error")
    except Exception:  # older bindings
        pass


def _load(path: str):
    model = osim.Model(path)
    state = model.initSystem()
    return model, state


def _read_poses(path: str, model):
    with open(path) as fh:
        spec = json.load(fh)
    names = list(spec["coordinates"])
    poses = np.asarray(spec["poses"], dtype=float).reshape(-1, len(names))
    cset = model.getCoordinateSet()
    missing = [n for n in names if not cset.contains(n)]
    if missing:
        raise SystemExit(f"model has no coordinate(s): {', '.join(missing)}")
    coords = [cset.get(n) for n in names]
    return names, coords, poses


def _set_pose(model, state, coords, values) -> None:
    for c, v in zip(coords, values):
        c.setValue(state, float(v), False)
    model.realizePosition(state)


def _read_pairs(path, model):
    muscles = model.getMuscles()
    cset = model.getCoordinateSet()
    if path is None:
        return [
            (muscles.get(i).getName(), cset.get(j).getName())
            for i in range(muscles.getSize())
            for j in range(cset.getSize())
        ]
    with open(path) as fh:
        spec = json.load(fh)
    if isinstance(spec, dict):
        pairs = [(m, c) for m, cs in spec.items() for c in cs]
    else:
        pairs = [(str(m), str(c)) for m, c in spec]
    bad = [f"{m}/{c}" for m, c in pairs if not muscles.contains(m) or not cset.contains(c)]
    if bad:
        raise SystemExit("unknown muscle/coordinate pair(s): " + ", ".join(bad[:20]))
    return pairs


def _opt(argv, flag):
    if flag in argv:
        i = argv.index(flag)
        value = argv[i + 1]
        del argv[i : i + 2]
        return value
    return None


def cmd_fk(argv) -> None:
    model_path, poses_path, out_path = argv
    model, state = _load(model_path)
    names, coords, poses = _read_poses(poses_path, model)
    bodies = [model.getBodySet().get(i) for i in range(model.getBodySet().getSize())]
    markers = [model.getMarkerSet().get(i) for i in range(model.getMarkerSet().getSize())]
    out = {
        "coordinates": names,
        "body_names": [b.getName() for b in bodies],
        "marker_names": [m.getName() for m in markers],
        "body_origin": [],  # (N, nb, 3)
        "body_rotation": [],  # (N, nb, 3, 3)
        "marker_position": [],  # (N, nm, 3)
    }
    for q in poses:
        _set_pose(model, state, coords, q)
        origins, rots, mks = [], [], []
        for b in bodies:
            T = b.getTransformInGround(state)
            p = T.p()
            R = T.R()
            origins.append([p.get(i) for i in range(3)])
            rots.append([[R.get(i, j) for j in range(3)] for i in range(3)])
        for m in markers:
            p = m.getLocationInGround(state)
            mks.append([p.get(i) for i in range(3)])
        out["body_origin"].append(origins)
        out["body_rotation"].append(rots)
        out["marker_position"].append(mks)
    with open(out_path, "w") as fh:
        json.dump(out, fh)


def cmd_muscles(argv) -> None:
    pairs_path = _opt(argv, "--pairs")
    model_path, poses_path, out_path = argv
    model, state = _load(model_path)
    names, coords, poses = _read_poses(poses_path, model)
    muscles = model.getMuscles()
    mus = [muscles.get(i) for i in range(muscles.getSize())]
    pairs = _read_pairs(pairs_path, model)
    cset = model.getCoordinateSet()
    pair_objs = [(muscles.get(m), cset.get(c)) for m, c in pairs]
    lengths, arms = [], []
    for q in poses:
        _set_pose(model, state, coords, q)
        lengths.append([m.getLength(state) for m in mus])
        arms.append([m.computeMomentArm(state, c) for m, c in pair_objs])
    out = {
        "coordinates": names,
        "muscle_names": [m.getName() for m in mus],
        "lengths": lengths,  # (N, nmus)
        "pairs": [list(p) for p in pairs],
        "moment_arms": arms,  # (N, npairs)
    }
    with open(out_path, "w") as fh:
        json.dump(out, fh)


def cmd_bench(argv) -> None:
    pairs_path = _opt(argv, "--pairs")
    model_path, poses_path, out_path = argv
    model, state = _load(model_path)
    names, coords, poses = _read_poses(poses_path, model)
    pairs = _read_pairs(pairs_path, model)
    muscles = model.getMuscles()
    cset = model.getCoordinateSet()
    pair_objs = [(muscles.get(m), cset.get(c)) for m, c in pairs]
    arms = np.empty((len(poses), len(pairs)))
    t0 = time.perf_counter()
    for k, q in enumerate(poses):
        for c, v in zip(coords, q):
            c.setValue(state, float(v), False)
        model.realizePosition(state)
        for i, (m, c) in enumerate(pair_objs):
            arms[k, i] = m.computeMomentArm(state, c)
    seconds = time.perf_counter() - t0
    with open(out_path, "w") as fh:
        json.dump({"seconds": seconds, "pairs": [list(p) for p in pairs],
                   "moment_arms": arms.tolist()}, fh)


def cmd_roundtrip(argv) -> None:
    model_path = argv[0]
    model, _ = _load(model_path)
    counts = {
        "name": model.getName(),
        "bodies": model.getBodySet().getSize(),
        "joints": model.getJointSet().getSize(),
        "coordinates": model.getCoordinateSet().getSize(),
        "markers": model.getMarkerSet().getSize(),
        "muscles": model.getMuscles().getSize(),
    }
    text = json.dumps(counts)
    print(text)
    if len(argv) > 1:
        with open(argv[1], "w") as fh:
            fh.write(text)


COMMANDS = {"fk": cmd_fk, "muscles": cmd_muscles, "roundtrip": cmd_roundtrip, "bench": cmd_bench}


def main(argv=None) -> None:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] not in COMMANDS:
        raise SystemExit(f"usage: {sys.argv[0]} {{{','.join(COMMANDS)}}} ...")
    _quiet()
    COMMANDS[argv[0]](argv[1:])


if __name__ == "__main__":
    main()
