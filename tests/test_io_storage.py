"""footms.io.storage: reading/writing OpenSim .mot/.sto files.

Expected numbers come from the files' own text (header lines, first row as
printed), hand-made files, or OpenSim 4.6 (TimeSeriesTable and Storage) run in
a separate process (tests/oracle/osim_io_oracle.py).
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from conftest import PIPELINE, need_shared
from oracle import need_opensim, run_oracle

from footms.io.errors import FootmsInputError
from footms.io.storage import Table, read_storage, write_mot, write_sto

GRF = PIPELINE / "subject01_walk1_grf.mot"
IK = PIPELINE / "OutputReference" / "subject01_walk1_ik.mot"
ID = PIPELINE / "OutputReference" / "ResultsInverseDynamics" / "InverseDynamicsOutput.sto"


def _header_value(path: Path, key: str) -> str:
    for line in path.read_text().splitlines():
        if line.strip().startswith(key + "="):
            return line.strip().split("=", 1)[1]
    raise AssertionError(f"{key} not in {path}")


def _first_row(path: Path) -> tuple[list[str], list[float]]:
    lines = path.read_text().splitlines()
    i = next(k for k, ln in enumerate(lines) if ln.strip() == "endheader")
    labels = [c.strip() for c in lines[i + 1].split("\t") if c.strip()]
    return labels, [float(c) for c in lines[i + 2].split("\t") if c.strip()]


# --------------------------------------------------------------------- real files


def test_grf_mot() -> None:
    need_shared(GRF)
    labels, first = _first_row(GRF)
    t = read_storage(GRF)
    assert t.data.shape == (int(_header_value(GRF, "nRows")), int(_header_value(GRF, "nColumns")))
    assert t.columns == labels
    assert t.name == "subject01_walk1_grf.mot"  # trailing tabs of the name line dropped
    assert t.in_degrees is True
    assert t.header["version"] == "1"
    np.testing.assert_array_equal(t.data[0], first)
    assert t.column("ground_force_vy")[0] == 745.4661142  # as printed
    assert t.time[0] == 0.0 and t.time[1] == 0.0017
    df = t.to_dataframe()
    assert list(df.columns) == labels and df.shape == t.data.shape


def test_ik_mot_old_simm_header() -> None:
    need_shared(IK)
    labels, first = _first_row(IK)
    with pytest.warns(UserWarning, match="column labels repeat"):
        t = read_storage(IK)
    assert t.name == "first trial"
    assert t.in_degrees is None  # the file has no inDegrees line
    assert "# SIMM Motion File Header:" in t.header_lines
    assert t.data.shape == (211, 165) and t.columns == labels
    np.testing.assert_array_equal(t.data[0], first)
    with pytest.raises(FootmsInputError, match="no inDegrees line.*assume_degrees=True"):
        t.radians(["pelvis_tilt"])
    # first row as printed: 0.5  0.58979038325851030000 ... 4.83227998552137540000 (pelvis_tilt)
    tilt, tx = first[labels.index("pelvis_tilt")], first[labels.index("pelvis_tx")]
    assert tilt == 4.83227998552137540000 and tx == 0.58979038325851030000
    r = t.radians(["pelvis_tilt", "not_a_column"], assume_degrees=True)
    assert r.in_degrees is False
    assert r.column("pelvis_tilt")[0] == pytest.approx(math.radians(tilt), rel=1e-15)
    assert r.column("pelvis_tx")[0] == tx                   # translations untouched
    assert t.column("pelvis_tilt")[0] == tilt               # original unchanged
    d = r.degrees(["pelvis_tilt"])
    assert d.column("pelvis_tilt")[0] == pytest.approx(tilt, rel=1e-14)


def test_inverse_dynamics_sto() -> None:
    need_shared(ID)
    labels, first = _first_row(ID)
    t = read_storage(ID)
    assert t.name == "Inverse Dynamics" and t.in_degrees is False
    assert t.n_rows == int(_header_value(ID, "nRows")) == 73
    np.testing.assert_array_equal(t.data[0], first)
    assert t.data[0, 1] == 19.87038755
    # already radians: radians() is a copy
    np.testing.assert_array_equal(t.radians(labels).data, t.data)


@pytest.mark.parametrize("writer", [write_sto, write_mot])
def test_round_trip_exact(tmp_path: Path, writer) -> None:
    need_shared(GRF)
    t = read_storage(GRF)
    out = writer(tmp_path / "grf.out", t)
    back = read_storage(out)
    assert back.columns == t.columns and back.name == t.name and back.in_degrees is True
    np.testing.assert_array_equal(back.data, t.data)
    assert [p.name for p in tmp_path.iterdir()] == ["grf.out"]  # atomic: no temp file left


@pytest.mark.oracle
def test_opensim_reads_written_storage(tmp_path: Path) -> None:
    need_shared(IK)
    need_opensim()
    with pytest.warns(UserWarning):
        ik = read_storage(IK)
    rot = [c for c in ik.columns if not c.startswith(("pelvis_t", "time")) and "force" not in c
           and "torque" not in c]
    rad = ik.radians(rot, assume_degrees=True)
    out = write_mot(tmp_path / "ik_rad.mot", rad)
    res = run_oracle("osim_io_oracle.py", ["sto", out])
    assert res is not None
    assert res["storage_in_degrees"] is False
    assert res["meta"]["inDegrees"] == "no"
    assert res["n_rows"] == res["storage_size"] == rad.n_rows
    assert res["storage_labels"] == rad.columns
    assert res["labels"] == rad.columns[1:]
    np.testing.assert_array_equal(res["time"], rad.time)
    values = np.array(res["values"], dtype=float)
    np.testing.assert_array_equal(values, rad.data[:, 1:])  # exact: repr round trip
    assert res["storage_first_time"] == rad.time[0]
    np.testing.assert_array_equal(res["storage_first_row"], rad.data[0, 1:])


@pytest.mark.oracle
def test_nan_written_and_warned(tmp_path: Path) -> None:
    """TimeSeriesTable reads NaN; OpenSim's legacy Storage cannot, so footms warns."""
    need_opensim()
    t = Table(columns=["time", "a", "b"], data=[[0.0, 1.0, 2.0], [0.1, np.nan, 3.0], [0.2, 4.0, 5.0]],
              in_degrees=False)
    with pytest.warns(UserWarning, match=r"1 NaN value\(s\).*column a.*Storage"):
        out = write_sto(tmp_path / "nan.sto", t)
    res = run_oracle("osim_io_oracle.py", ["sto", out])
    values = np.array(res["values"], dtype=float)
    np.testing.assert_array_equal(values, t.data[:, 1:])  # NaN position included


@pytest.mark.oracle
def test_opensim_reads_written_grf(tmp_path: Path) -> None:
    need_shared(GRF)
    need_opensim()
    t = read_storage(GRF)
    t.header["footms_note"] = "kept"
    out = write_sto(tmp_path / "grf.sto", t)
    res = run_oracle("osim_io_oracle.py", ["sto", out])
    assert res["storage_in_degrees"] is True and res["n_columns"] == t.data.shape[1] - 1
    assert res["meta"]["footms_note"] == "kept"
    np.testing.assert_array_equal(np.array(res["values"]), t.data[:, 1:])


# --------------------------------------------------------------------- hand-made


def test_opensim4_header_style(tmp_path: Path) -> None:
    p = tmp_path / "v3.sto"
    p.write_text(
        "results\t\t\n"
        "inDegrees=no\nnColumns=3\nnRows=2\nDataType=double\nversion=3\n"
        "OpenSimVersion=4.6-2026\nendheader\n"
        "time\ta\tb\t\n"
        "0\t1.5\t-2\t\n"
        "0.01\tnan\t1e-3\t\n"
    )
    t = read_storage(p)
    assert t.name == "results" and t.in_degrees is False
    assert t.header["DataType"] == "double" and t.header["version"] == "3"
    assert t.columns == ["time", "a", "b"]
    assert t.data[0].tolist() == [0.0, 1.5, -2.0]
    assert math.isnan(t.data[1, 1]) and t.data[1, 2] == 1e-3
    # writing drops version/DataType/OpenSimVersion (footms writes version=1) and keeps NaN
    with pytest.warns(UserWarning, match=r"writing .*w\.sto: 1 NaN"):
        back = read_storage(write_sto(tmp_path / "w.sto", t))
    assert back.header == {"version": "1", "nRows": "2", "nColumns": "3", "inDegrees": "no"}
    np.testing.assert_array_equal(back.data, t.data)


def test_version0_without_name_line(tmp_path: Path) -> None:
    p = tmp_path / "v0.mot"
    p.write_text("nRows=2\nnColumns=2\nendheader\n\ntime q\n0.0 10\n0.5 20\n")
    t = read_storage(p)
    assert t.name == "" and t.in_degrees is None
    assert t.columns == ["time", "q"] and t.data.tolist() == [[0.0, 10.0], [0.5, 20.0]]


def test_header_counts_disagree_warns(tmp_path: Path) -> None:
    p = tmp_path / "n.sto"
    p.write_text("x\nnRows=5\nnColumns=2\ninDegrees=no\nendheader\ntime\tq\n0\t1\n")
    with pytest.warns(UserWarning, match="nRows=5 but the file has 1"):
        read_storage(p)


def test_no_endheader(tmp_path: Path) -> None:
    p = tmp_path / "noend.mot"
    p.write_text("x\nnRows=1\ntime\tq\n0\t1\n")
    with pytest.raises(FootmsInputError, match=r"noend\.mot: no 'endheader' line"):
        read_storage(p)


def test_truncated_and_bad_rows(tmp_path: Path) -> None:
    p = tmp_path / "cut.sto"
    p.write_text("x\ninDegrees=no\nendheader\ntime\ta\tb\n0\t1\t2\n0.1\t3\n")
    with pytest.raises(FootmsInputError, match=r"cut\.sto, line 6: truncated row: 2 values for 3"):
        read_storage(p)
    p.write_text("x\ninDegrees=no\nendheader\ntime\ta\tb\n0\t1\tfoo\n")
    with pytest.raises(FootmsInputError, match=r"line 5: value 'foo' in column 'b'"):
        read_storage(p)

    # an empty cell and one value too many in the same row is not read as a shifted full row
    p.write_text("x\ninDegrees=no\nendheader\ntime\ta\tb\n0\t1\t2\n0.1\t\t3\t4\n")
    with pytest.raises(FootmsInputError, match=r"line 6: row too long: 4 values for 3"):
        read_storage(p)


def test_empty_cells_and_c_library_nan_spellings(tmp_path: Path) -> None:
    """Empty tab cells are NaN in place; -nan(ind) / 1.#INF (MSVC's printf) are NaN / inf."""
    p = tmp_path / "cells.sto"
    p.write_text("x\nendheader\ntime\ta\tb\tc\n0\t\t2\t3\n0.1\t-nan(ind)\t-1.#INF\t1.#INF\n"
                 "0.2 4 5 6\n")
    d = read_storage(p).data
    assert d.shape == (3, 4) and math.isnan(d[0, 1]) and d[0, 2:].tolist() == [2.0, 3.0]
    assert math.isnan(d[1, 1]) and d[1, 2:].tolist() == [-math.inf, math.inf]
    assert d[2].tolist() == [0.2, 4.0, 5.0, 6.0]


def test_write_checks(tmp_path: Path) -> None:
    t = Table(columns=["q", "time"], data=np.zeros((2, 2)), in_degrees=False)
    with pytest.raises(FootmsInputError, match="'time' first"):
        write_sto(tmp_path / "a.sto", t)
    t = Table(columns=["time", "q"], data=np.zeros((2, 2)))
    with pytest.raises(FootmsInputError, match="in_degrees is None"):
        write_sto(tmp_path / "a.sto", t)
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(FootmsInputError, match="2 column labels"):
        Table(columns=["time", "q"], data=np.zeros((2, 3)))


def test_column_lookup_errors(tmp_path: Path) -> None:
    t = Table(columns=["time", "knee_angle_r"], data=np.zeros((1, 2)), in_degrees=True)
    with pytest.raises(FootmsInputError, match="similar columns: knee_angle_r"):
        t.column("knee_angle_l")
    t = Table(columns=["a"], data=np.zeros((1, 1)))
    with pytest.raises(FootmsInputError, match="no 'time' column"):
        _ = t.time
