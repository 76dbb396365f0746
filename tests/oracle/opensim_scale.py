"""OpenSim 4.6 Scale Tool oracle, run as a separate process.

footms never imports OpenSim (OpenSim bundles its own libcasadi, and loading
both in one process crashes). Tests call this script with ``sys.executable``
through :func:`tests.oracle.run_oracle`; it imports only opensim, json, os
and sys.

Usage::

    opensim_scale.py SETUP.xml MODEL.osim OUTDIR [--mass KG] [--markers-only]

Builds ``ScaleTool(SETUP.xml)``, points the generic model at MODEL.osim and
every input file named in the setup (marker set, static trial, coordinate
file) at the setup's own folder, sends every output to OUTDIR, runs the
tool and writes ``OUTDIR/result.json``:

* ``scale_factors``: ``{frame: [sx, sy, sz]}`` of the ScaleSet the tool
  applied (``OUTDIR/scale_set.xml``);
* ``scaled`` / ``placed``: for the model after scaling only
  (``scaled_only.osim``) and after marker placement (``placed.osim``):
  body mass, mass centre and inertia (Ixx Iyy Izz Ixy Ixz Iyz), marker
  body and location, muscle optimal fibre length and tendon slack length;
* ``log``: per measurement, each marker pair's model and experimental
  distance and the overall factor, and the placer's IK marker errors, as
  OpenSim logs them (full precision; the ScaleSet file has 6 digits);
* ``static_pose``: the coordinates of the static pose the MarkerPlacer
  solved (``static_pose.mot``, radians/metres) and the placed model's
  marker positions in ground at that pose.

All values SI (m, kg, rad). Prints the JSON's path as the last stdout line.
"""
from __future__ import annotations

import json
import os
import re
import sys

import opensim as osim


def _log_to(path: str) -> None:
    """Send OpenSim's info log to ``path`` only (it carries the exact factors)."""
    try:
        osim.Logger.removeFileSink()
        osim.Logger.setLevelString("info")
        osim.Logger.addFileSink(path)
    except Exception:  # older bindings
        pass


_PAIR = re.compile(r"pair (\d+) \((.+?), (.+?)\): model = (\S+), experimental = (\S+)")
_OVERALL = re.compile(r"overall scale factor = (\S+)")
_MEAS = re.compile(r"Measurement '(.+?)'")
_ERR = re.compile(r"total squared error = (\S+), marker error: RMS = (\S+), max = (\S+) \((.*?)\)")


def _parse_log(path: str) -> dict:
    """Measurements (pairs' model/experimental distances, factor) and the IK error."""
    out: dict = {"measurements": {}, "placer": None}
    current = None
    if not os.path.exists(path):
        return out
    with open(path) as fh:
        for line in fh:
            m = _MEAS.search(line)
            if m:
                current = {"pairs": [], "factor": None}
                out["measurements"][m.group(1)] = current
                continue
            m = _PAIR.search(line)
            if m and current is not None:
                current["pairs"].append({"markers": [m.group(2), m.group(3)],
                                         "model": float(m.group(4)),
                                         "experimental": float(m.group(5))})
                continue
            m = _OVERALL.search(line)
            if m and current is not None:
                current["factor"] = float(m.group(1))
                continue
            m = _ERR.search(line)
            if m:
                out["placer"] = {"total_squared_error": float(m.group(1)),
                                 "rms": float(m.group(2)), "max": float(m.group(3)),
                                 "worst": m.group(4)}
    return out


def _opt(argv, flag, has_value=True):
    if flag in argv:
        i = argv.index(flag)
        if not has_value:
            del argv[i]
            return True
        value = argv[i + 1]
        del argv[i : i + 2]
        return value
    return None


def _vec(v, n=3):
    return [float(v.get(i)) for i in range(n)]


def _model_summary(path: str) -> dict:
    model = osim.Model(path)
    model.initSystem()
    bodies = {}
    for i in range(model.getBodySet().getSize()):
        b = model.getBodySet().get(i)
        inertia = b.get_inertia()
        bodies[b.getName()] = {
            "mass": float(b.getMass()),
            "mass_center": _vec(b.getMassCenter()),
            "inertia": [float(inertia.get(k)) for k in range(6)],
        }
    markers = {}
    for i in range(model.getMarkerSet().getSize()):
        m = model.getMarkerSet().get(i)
        markers[m.getName()] = {
            "body": m.getParentFrame().findBaseFrame().getName(),
            "location": _vec(m.get_location()),
            "fixed": bool(m.get_fixed()),
        }
    muscles = {}
    ms = model.getMuscles()
    for i in range(ms.getSize()):
        m = ms.get(i)
        muscles[m.getName()] = {
            "optimal_fiber_length": float(m.getOptimalFiberLength()),
            "tendon_slack_length": float(m.getTendonSlackLength()),
        }
    return {"name": model.getName(), "bodies": bodies, "markers": markers, "muscles": muscles,
            "total_mass": sum(b["mass"] for b in bodies.values())}


def _read_scale_set(path: str) -> dict:
    sset = osim.ScaleSet(path)
    out = {}
    for i in range(sset.getSize()):
        s = sset.get(i)
        out[s.getSegmentName()] = _vec(s.getScaleFactors())
    return out


def _static_pose(model_path: str, mot_path: str) -> dict:
    model = osim.Model(model_path)
    state = model.initSystem()
    sto = osim.Storage(mot_path)
    if sto.isInDegrees():
        model.getSimbodyEngine().convertDegreesToRadians(sto)
    labels = sto.getColumnLabels()
    names = [labels.get(i) for i in range(labels.getSize())]
    row = sto.getStateVector(0).getData()
    values = {names[i + 1]: float(row.get(i)) for i in range(row.getSize())}
    cset = model.getCoordinateSet()
    coords = {}
    for i in range(cset.getSize()):
        c = cset.get(i)
        # the .mot is a states file in 4.x (/jointset/.../value columns) or coordinate names
        v = None
        for key in (c.getName(), f"{c.getAbsolutePathString()}/value"):
            if key in values:
                v = values[key]
                break
        if v is None:
            continue
        c.setValue(state, v, False)
        coords[c.getName()] = v
    model.realizePosition(state)
    ground = {}
    for i in range(model.getMarkerSet().getSize()):
        m = model.getMarkerSet().get(i)
        ground[m.getName()] = _vec(m.getLocationInGround(state))
    return {"coordinates": coords, "marker_ground": ground}


def main(argv: list[str]) -> None:
    mass = _opt(argv, "--mass")
    markers_only = _opt(argv, "--markers-only", has_value=False)
    if len(argv) != 3:
        raise SystemExit(__doc__)
    setup, model_path, outdir = (os.path.abspath(a) for a in argv)
    os.makedirs(outdir, exist_ok=True)
    setup_dir = os.path.dirname(setup)
    log_path = os.path.join(outdir, "opensim_scale.log")
    if os.path.exists(log_path):
        os.remove(log_path)
    _log_to(log_path)

    tool = osim.ScaleTool(setup)
    if mass is not None:
        tool.setSubjectMass(float(mass))
    # OpenSim concatenates pathToSubject and file names: point it at OUTDIR
    # and give inputs relative to it.
    tool.setPathToSubject(outdir + os.sep)

    def rel(name: str) -> str:
        name = name.strip()
        if not name or name == "Unassigned":
            return name
        path = name if os.path.isabs(name) else os.path.join(setup_dir, name)
        return os.path.relpath(path, outdir)

    gmm = tool.getGenericModelMaker()
    gmm.setModelFileName(model_path)
    ms_file = gmm.getMarkerSetFileName()
    if ms_file and ms_file.strip() not in ("", "Unassigned"):
        gmm.setMarkerSetFileName(os.path.join(setup_dir, ms_file.strip()))

    scaler = tool.getModelScaler()
    scaler.setMarkerFileName(rel(scaler.getMarkerFileName()))
    scaler.setOutputModelFileName("scaled_only.osim")
    scaler.setOutputScaleFileName("scale_set.xml")
    scaler.setPrintResultFiles(True)
    if markers_only:
        scaler.setApply(False)

    placer = tool.getMarkerPlacer()
    placer.setStaticPoseFileName(rel(placer.getStaticPoseFileName()))
    coord_file = placer.getCoordinateFileName()
    if coord_file and coord_file.strip() not in ("", "Unassigned"):
        placer.setCoordinateFileName(rel(coord_file))
    placer.setOutputModelFileName("placed.osim")
    placer.setOutputMotionFileName("static_pose.mot")
    placer.setOutputMarkerFileName("placed_markers.xml")
    placer.setPrintResultFiles(True)

    if not tool.run():
        raise SystemExit("ScaleTool.run() returned false")

    try:
        osim.Logger.removeFileSink()
    except Exception:
        pass
    result: dict = {"subject_mass": float(tool.getSubjectMass())}
    result["log"] = _parse_log(log_path)
    join = lambda n: os.path.join(outdir, n)  # noqa: E731
    if os.path.exists(join("scale_set.xml")):
        result["scale_factors"] = _read_scale_set(join("scale_set.xml"))
    if os.path.exists(join("scaled_only.osim")):
        result["scaled"] = _model_summary(join("scaled_only.osim"))
    if os.path.exists(join("placed.osim")):
        result["placed"] = _model_summary(join("placed.osim"))
        if os.path.exists(join("static_pose.mot")):
            result["static_pose"] = _static_pose(join("placed.osim"), join("static_pose.mot"))
    out = join("result.json")
    with open(out, "w") as fh:
        json.dump(result, fh)
    print(json.dumps({"result": out}))


if __name__ == "__main__":
    main(sys.argv[1:])
