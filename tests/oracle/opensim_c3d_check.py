"""OpenSim 4.6 oracle for `footms convert`: read its .trc, GRF .mot and ExternalLoads .xml.

Run in its own process (never together with casadi)::

    python opensim_c3d_check.py <trial.trc> <grf.mot> <loads.xml> [t1 t2 ...]

Prints one JSON object (last line of stdout):

* ``trc``: TRCFileAdapter table -> rows, labels, DataRate/Units metadata,
  first time and the first row (file units, NaN for gaps);
* ``mot``: Storage -> size, labels, first/last time; TimeSeriesTable rows;
* ``loads``: ExternalLoads(xml, True) -> forces (name, body, identifiers) and,
  with the datafile attached to free bodies of a throw-away model, each
  force's getForceAtTime / getPointAtTime / getTorqueAtTime at the times given.
"""
from __future__ import annotations

import json
import math
import os
import sys

import opensim as osim
from opensim_loads import external_force_values, vec3


def _num(x: float):
    return None if math.isnan(x) else x


def main(argv: list[str]) -> int:
    if len(argv) < 3:
        print(__doc__, file=sys.stderr)
        return 2
    trc, mot, xml = (os.path.abspath(a) for a in argv[:3])
    times = [float(t) for t in argv[3:]]

    table = osim.TimeSeriesTableVec3(trc)
    row0 = table.getRowAtIndex(0)
    out: dict = {
        "trc": {
            "n_rows": table.getNumRows(),
            "labels": list(table.getColumnLabels()),
            "meta": {k: table.getTableMetaDataAsString(k) for k in table.getTableMetaDataKeys()},
            "time0": table.getIndependentColumn()[0],
            "time_last": table.getIndependentColumn()[table.getNumRows() - 1],
            "row0": [[_num(c) for c in vec3(row0[i])] for i in range(row0.size())],
        }
    }

    sto = osim.Storage(mot)
    labels = sto.getColumnLabels()
    tst = osim.TimeSeriesTable(mot)
    out["mot"] = {
        "storage_size": sto.getSize(),
        "labels": [labels.get(i) for i in range(labels.getSize())],
        "first_time": sto.getFirstTime(),
        "last_time": sto.getLastTime(),
        "table_rows": tst.getNumRows(),
    }

    loads = osim.ExternalLoads(xml, True)
    forces = []
    for i in range(loads.getSize()):
        f = loads.get(i)
        forces.append(
            {
                "name": f.getName(),
                "applied_to_body": f.getAppliedToBodyName(),
                "force_expressed_in_body": f.getForceExpressedInBodyName(),
                "point_expressed_in_body": f.getPointExpressedInBodyName(),
                "force_identifier": f.getForceIdentifier(),
                "point_identifier": f.getPointIdentifier(),
                "torque_identifier": f.getTorqueIdentifier(),
            }
        )
    out["loads"] = {"n_forces": loads.getSize(), "datafile": loads.getDataFileName(), "forces": forces}
    if times:
        values = external_force_values(loads, xml, {f["applied_to_body"] for f in forces}, times)
        out["loads"]["times"] = times
        out["loads"]["values"] = values
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
