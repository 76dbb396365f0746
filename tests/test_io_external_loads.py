"""footms.io.external_loads: OpenSim ExternalLoads XML and force-data lookup.

Expected values come from the files' text (XML elements, first .mot row as
printed), hand-made files, or OpenSim 4.6 (ExternalLoads, ExternalForce) run
in a separate process (tests/oracle/osim_io_oracle.py).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from conftest import PIPELINE, need_shared
from oracle import need_opensim, run_oracle

from footms.io.errors import FootmsInputError
from footms.io.external_loads import (
    ExternalForce,
    ExternalLoads,
    load_external_forces,
    read_external_loads,
    write_external_loads,
)
from footms.io.storage import Table, read_storage

XML = PIPELINE / "subject01_walk1_grf.xml"
GRF = PIPELINE / "subject01_walk1_grf.mot"

OLD_XML = """<?xml version="1.0" encoding="UTF-8"?>
<OpenSimDocument Version="20302">
  <ExternalLoads name="old">
    <objects>
      <ExternalForce name="right">
        <isDisabled> true </isDisabled>
        <applied_to_body> calcn_r </applied_to_body>
        <force_expressed_in_body> ground </force_expressed_in_body>
        <point_expressed_in_body> calcn_r </point_expressed_in_body>
        <force_identifier> F </force_identifier>
        <point_identifier> P </point_identifier>
        <torque_identifier> </torque_identifier>
        <data_source_name> Unassigned </data_source_name>
      </ExternalForce>
    </objects>
    <groups/>
    <datafile> data/grf.mot </datafile>
    <external_loads_model_kinematics_file> ik.mot </external_loads_model_kinematics_file>
    <lowpass_cutoff_frequency_for_load_kinematics> 6 </lowpass_cutoff_frequency_for_load_kinematics>
  </ExternalLoads>
</OpenSimDocument>
"""

NEW_XML = """<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40600">
\t<ExternalLoads name="new">
\t\t<objects>
\t\t\t<ExternalForce name="left">
\t\t\t\t<appliesForce>false</appliesForce>
\t\t\t\t<applied_to_body>calcn_l</applied_to_body>
\t\t\t\t<force_identifier>L_v</force_identifier>
\t\t\t</ExternalForce>
\t\t</objects>
\t\t<datafile>{datafile}</datafile>
\t</ExternalLoads>
</OpenSimDocument>
"""

MOT = "grf\nversion=1\nnRows=2\nnColumns=7\ninDegrees=no\nendheader\n" \
      "time\tFx\tFy\tFz\tPx\tPy\tPz\n0\t1\t2\t3\t0.1\t0.2\t0.3\n0.01\t4\t5\t6\t0.4\t0.5\t0.6\n"


def _first_row(path: Path) -> dict[str, float]:
    lines = path.read_text().splitlines()
    i = next(k for k, ln in enumerate(lines) if ln.strip() == "endheader")
    labels = lines[i + 1].split("\t")
    return {lab.strip(): float(v) for lab, v in zip(labels, lines[i + 2].split("\t")) if lab.strip()}


# --------------------------------------------------------------------- real files


def test_read_pipeline_xml() -> None:
    need_shared(XML)
    loads = read_external_loads(XML)
    assert loads.name == "Ex2"
    assert [f.name for f in loads.forces] == ["ExternalForce_1", "ExternalForce_2"]
    r, l = loads.forces
    assert (r.applied_to_body, l.applied_to_body) == ("calcn_r", "calcn_l")
    assert r.enabled and l.enabled  # <isDisabled> false
    assert (r.force_identifier, r.point_identifier, r.torque_identifier) == (
        "ground_force_v", "ground_force_p", "ground_torque_")
    assert l.force_identifier == "1_ground_force_v"
    assert r.force_expressed_in_body == r.point_expressed_in_body == "ground"
    assert r.data_source_name == "Unassigned"
    assert loads.datafile == GRF and loads.datafile.exists()


def test_forces_from_grf_mot() -> None:
    need_shared(XML)
    first = _first_row(GRF)
    data = load_external_forces(read_external_loads(XML))
    right, left = data["ExternalForce_1"], data["ExternalForce_2"]
    assert right.force.shape == right.point.shape == right.torque.shape == (1501, 3)
    np.testing.assert_array_equal(right.force[0], [first["ground_force_vx"], first["ground_force_vy"],
                                                   first["ground_force_vz"]])
    np.testing.assert_array_equal(right.force[0], [101.5119767, 745.4661142, -47.44870554])  # as printed
    np.testing.assert_array_equal(right.point[0], [0.37898285, -0.0075, 0.12774652])
    np.testing.assert_array_equal(right.torque[0], [0, 13.53783445, 0])
    np.testing.assert_array_equal(left.torque[0], [first["1_ground_torque_x"], first["1_ground_torque_y"],
                                                   first["1_ground_torque_z"]])
    assert right.time[0] == 0.0 and right.time[-1] == 2.5


@pytest.mark.oracle
def test_opensim_loads_written_xml_and_agrees(tmp_path: Path) -> None:
    """OpenSim 4.6 loads the 4.x XML footms wrote; its ExternalForce gives the same data."""
    need_shared(XML)
    need_opensim()
    loads = read_external_loads(XML)
    out = write_external_loads(tmp_path / "grf_loads.xml", loads)
    table = read_storage(GRF)
    rows = [0, 300, 901, 1500]
    times = [repr(float(table.time[i])) for i in rows]
    res = run_oracle("osim_io_oracle.py", ["extloads", out, *times])
    assert res is not None
    assert res["n_forces"] == len(loads.forces) == 2
    assert res["name"] == "Ex2"
    for ours, theirs in zip(loads.forces, res["forces"]):
        assert theirs["name"] == ours.name
        assert theirs["applies_force"] is ours.enabled
        for key in ("applied_to_body", "force_expressed_in_body", "point_expressed_in_body",
                    "force_identifier", "point_identifier", "torque_identifier", "data_source_name"):
            assert theirs[key] == getattr(ours, key), key
    data = load_external_forces(loads, table)
    for name, arrays in data.items():
        for part in ("force", "point", "torque"):
            np.testing.assert_allclose(res["values"][name][part], getattr(arrays, part)[rows],
                                       rtol=1e-9, atol=1e-9, err_msg=f"{name} {part}")


@pytest.mark.oracle
def test_opensim_counts_forces_of_original_xml() -> None:
    need_shared(XML)
    need_opensim()
    res = run_oracle("osim_io_oracle.py", ["extloads", XML])
    loads = read_external_loads(XML)
    assert res["n_forces"] == len(loads.forces)
    assert (PIPELINE / res["datafile"]).resolve() == loads.datafile.resolve()


# --------------------------------------------------------------------- hand-made


def test_old_format_fields(tmp_path: Path) -> None:
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "grf.mot").write_text(MOT)
    p = tmp_path / "old.xml"
    p.write_text(OLD_XML)
    loads = read_external_loads(p)
    (f,) = loads.forces
    assert f.enabled is False  # <isDisabled> true
    assert f.point_expressed_in_body == "calcn_r" and f.torque_identifier == ""
    assert loads.datafile == tmp_path / "data" / "grf.mot"
    assert loads.model_kinematics_file == tmp_path / "ik.mot"
    assert loads.lowpass_cutoff_frequency == 6.0
    assert load_external_forces(loads) == {}  # disabled forces are skipped
    d = load_external_forces(loads, include_disabled=True)["right"]
    np.testing.assert_array_equal(d.force, [[1, 2, 3], [4, 5, 6]])
    np.testing.assert_array_equal(d.point, [[0.1, 0.2, 0.3], [0.4, 0.5, 0.6]])
    assert d.torque is None


def test_new_format_and_round_trip(tmp_path: Path) -> None:
    (tmp_path / "grf.mot").write_text(MOT)
    p = tmp_path / "new.xml"
    p.write_text(NEW_XML.format(datafile="grf.mot"))
    loads = read_external_loads(p)
    (f,) = loads.forces
    assert f.enabled is False and f.applied_to_body == "calcn_l"
    assert f.force_expressed_in_body == "ground" and f.data_source_name == "Unassigned"
    # written into a sub-folder: the datafile path is rewritten relative to it
    (tmp_path / "sub").mkdir()
    out = write_external_loads(tmp_path / "sub" / "w.xml", loads)
    assert "<datafile>../grf.mot</datafile>" in out.read_text()
    back = read_external_loads(out)
    assert back.forces == loads.forces and back.name == "new"
    assert back.datafile.resolve() == (tmp_path / "grf.mot").resolve()


def test_write_warns_about_3x_only_fields(tmp_path: Path) -> None:
    loads = ExternalLoads(name="x", forces=[ExternalForce("f", "calcn_r", force_identifier="F")],
                          lowpass_cutoff_frequency=6.0)
    with pytest.warns(UserWarning, match="lowpass_cutoff_frequency_for_load_kinematics.*tool setup"):
        write_external_loads(tmp_path / "x.xml", loads)
    with pytest.raises(FootmsInputError, match="unique"):
        write_external_loads(tmp_path / "y.xml", ExternalLoads(forces=[ExternalForce("f", "a")] * 2))


def test_missing_columns_named(tmp_path: Path) -> None:
    need_shared(XML)
    loads = read_external_loads(XML)
    loads.forces[1].point_identifier = "1_ground_force_q"
    with pytest.raises(FootmsInputError) as exc:
        load_external_forces(loads)
    msg = str(exc.value)
    assert "subject01_walk1_grf.mot" in msg and "subject01_walk1_grf.xml" in msg
    assert "'ExternalForce_2'" in msg
    assert "1_ground_force_qx, 1_ground_force_qy, 1_ground_force_qz" in msg
    assert "similar columns present:" in msg and "1_ground_force_px" in msg


def test_missing_columns_hand_made(tmp_path: Path) -> None:
    table = Table(columns=["time", "Fx", "Fy", "Fz"], data=np.zeros((2, 4)), in_degrees=False,
                  source=tmp_path / "t.mot")
    loads = ExternalLoads(forces=[ExternalForce("f", "b", force_identifier="F", torque_identifier="T")],
                          source=tmp_path / "l.xml")
    with pytest.raises(FootmsInputError, match=r"t\.mot.*l\.xml.*'f' needs column\(s\) Tx, Ty, Tz"):
        load_external_forces(loads, table)


def test_datafile_missing_named(tmp_path: Path) -> None:
    p = tmp_path / "loads.xml"
    p.write_text(NEW_XML.format(datafile="nowhere/grf_missing.mot"))
    with pytest.raises(FootmsInputError) as exc:
        read_external_loads(p)
    msg = str(exc.value)
    assert "loads.xml" in msg and "nowhere/grf_missing.mot" in msg and "does not exist" in msg
    loads = read_external_loads(p, require_datafile=False)
    with pytest.raises(FootmsInputError, match="grf_missing.mot does not exist"):
        load_external_forces(loads)


def test_bad_xml(tmp_path: Path) -> None:
    p = tmp_path / "bad.xml"
    p.write_text("<OpenSimDocument><Model/></OpenSimDocument>")
    with pytest.raises(FootmsInputError, match=r"bad\.xml: no <ExternalLoads>"):
        read_external_loads(p)
    p.write_text("<OpenSimDocument><ExternalLoads>")
    with pytest.raises(FootmsInputError, match="not valid XML"):
        read_external_loads(p)
    with pytest.raises(FootmsInputError, match="not found"):
        read_external_loads(tmp_path / "none.xml")
