"""OpenSim 4.6 muscle-model oracle (Millard2012EquilibriumMuscle's curves and rigid-tendon strength).

Run as a separate process through :func:`tests.oracle.run_oracle`; imports only opensim, json, sys.

Usage::

    curves MODEL.osim MUSCLE X.json
        {"fal": [...], "fv": [...], "fpe": [...]}: the muscle's ActiveForceLengthCurve,
        ForceVelocityCurve and FiberForceLengthCurve at each value of X.json's list (normalized
        fibre length or velocity).
    strength MODEL.osim STATES.json
        STATES.json: {"coordinates": [names], "q": [[...]], "u": [[...]]} (rad, m; /s). At each
        state: every muscle's length (m), lengthening speed (m/s) and
        calcInextensibleTendonActiveFiberForce(s, 1.0) (N), what StaticOptimization uses as its
        strength; {"muscles": [...], "length": [[...]], "speed": [[...]], "strength": [[...]],
        "min_control": [...], "max_control": [...]}.
"""
from __future__ import annotations

import json
import sys

import opensim as osim
from osim_cli import dispatch


def _curves(args: list[str]) -> dict:
    model = osim.Model(args[0])
    model.initSystem()
    mus = osim.Millard2012EquilibriumMuscle.safeDownCast(model.getMuscles().get(args[1]))
    xs = json.loads(open(args[2]).read())
    fal, fv, fpe = mus.getActiveForceLengthCurve(), mus.getForceVelocityCurve(), mus.getFiberForceLengthCurve()
    return {"fal": [fal.calcValue(x) for x in xs], "fv": [fv.calcValue(x) for x in xs],
            "fpe": [fpe.calcValue(x) for x in xs]}


def _strength(args: list[str]) -> dict:
    model = osim.Model(args[0])
    state = model.initSystem()
    spec = json.loads(open(args[1]).read())
    coords = [model.getCoordinateSet().get(n) for n in spec["coordinates"]]
    muscles = model.getMuscles()
    names = [muscles.get(i).getName() for i in range(muscles.getSize())]
    out = {"muscles": names, "length": [], "speed": [], "strength": [],
           "min_control": [muscles.get(i).getMinControl() for i in range(muscles.getSize())],
           "max_control": [muscles.get(i).getMaxControl() for i in range(muscles.getSize())]}
    for q, u in zip(spec["q"], spec["u"]):
        for c, qi, ui in zip(coords, q, u):
            c.setValue(state, qi, False)
            c.setSpeedValue(state, ui)
        model.assemble(state)
        model.realizeVelocity(state)
        row_l, row_v, row_f = [], [], []
        for i in range(muscles.getSize()):
            m = muscles.get(i)
            row_l.append(m.getLength(state))
            row_v.append(m.getLengtheningSpeed(state))
            row_f.append(m.calcInextensibleTendonActiveFiberForce(state, 1.0))
        out["length"].append(row_l)
        out["speed"].append(row_v)
        out["strength"].append(row_f)
    return out


if __name__ == "__main__":
    sys.exit(dispatch(sys.argv[1:], {"curves": _curves, "strength": _strength}, __doc__))
