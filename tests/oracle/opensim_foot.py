"""OpenSim 4.6 oracle for footms.foot: how a foot model's PinJoints move in OpenSim.

Run in its own process (never together with casadi)::

    python opensim_foot.py <foot.osim>

For every coordinate: the body it moves, the rotation (axis in ground, angle)
of that body when the coordinate goes from 0 to 0.3 rad, and every body's
origin in ground, mass, mass centre and inertia at the default pose. The JSON
object is the last line of stdout.
"""
from __future__ import annotations

import json
import sys

import numpy as np
import opensim as osim


def _rot(body, state) -> np.ndarray:
    r = body.getTransformInGround(state).R()
    return np.array([[r.get(i, j) for j in range(3)] for i in range(3)])


def main(path: str) -> None:
    model = osim.Model(path)
    state = model.initSystem()
    model.realizePosition(state)
    bodies = {}
    for b in model.getBodySet():
        inertia = b.getInertia()
        bodies[b.getName()] = {
            "origin": list(b.getPositionInGround(state).to_numpy()),
            "mass": b.getMass(),
            "mass_center": list(b.getMassCenter().to_numpy()),
            "moments": list(inertia.getMoments().to_numpy()),
            "products": list(inertia.getProducts().to_numpy()),
        }
    coords = {}
    for j in model.getJointSet():
        child = osim.PhysicalFrame.safeDownCast(j.getChildFrame()).findBaseFrame()
        body = model.getBodySet().get(child.getName())
        for k in range(j.numCoordinates()):
            c = j.get_coordinates(k)
            model.realizePosition(state)
            r0 = _rot(body, state)
            c.setValue(state, 0.3)
            model.realizePosition(state)
            d = _rot(body, state) @ r0.T
            c.setValue(state, 0.0)
            skew = 0.5 * (d - d.T)
            w = np.array([skew[2, 1], skew[0, 2], skew[1, 0]])
            angle = float(np.arccos(np.clip((np.trace(d) - 1) / 2, -1, 1)))
            coords[c.getName()] = {"body": body.getName(), "axis": list(w / np.linalg.norm(w)), "angle": angle}
    print(json.dumps({"bodies": bodies, "coordinates": coords}))


if __name__ == "__main__":
    main(sys.argv[1])
