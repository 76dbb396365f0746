"""Shared by the oracle scripts (OpenSim side only): ExternalForce values as OpenSim evaluates them."""
from __future__ import annotations

import os

import opensim as osim


def vec3(v) -> list[float]:
    return [v.get(0), v.get(1), v.get(2)]


def external_force_values(loads, xml_path: str, applied_to: set, times: list) -> dict:
    """Force, point and torque of every force of ``loads`` (an osim.ExternalLoads read from ``xml_path``)
    at ``times``, from OpenSim's ExternalForce on a model of free bodies named as the forces' bodies."""
    datafile = loads.getDataFileName()
    if not os.path.isabs(datafile):
        datafile = os.path.join(os.path.dirname(os.path.abspath(xml_path)), datafile)
    storage = osim.Storage(datafile)
    model = osim.Model()
    for body_name in sorted(set(applied_to) - {"ground"}):
        body = osim.Body(body_name, 1.0, osim.Vec3(0), osim.Inertia(1, 1, 1))
        model.addBody(body)
        model.addJoint(osim.FreeJoint("free_" + body_name, model.getGround(), body))
    for i in range(loads.getSize()):
        f = loads.get(i).clone()
        f.setDataSource(storage)
        model.addForce(f)
    model.initSystem()
    values = {}
    for i in range(model.getForceSet().getSize()):
        f = osim.ExternalForce.safeDownCast(model.getForceSet().get(i))
        values[f.getName()] = {
            "force": [vec3(f.getForceAtTime(t)) for t in times],
            "point": [vec3(f.getPointAtTime(t)) for t in times],
            "torque": [vec3(f.getTorqueAtTime(t)) for t in times],
        }
    return values
