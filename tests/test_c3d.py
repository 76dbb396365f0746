"""footms.io.c3d / c3d_mapping / trials and `footms convert`.

Expected values come from outside footms' C3D code:

* the real Oxford Foot Model recordings (../shared/data/openofm) against
  ezc3d's raw header, parameters and point data read here directly;
* C3D files written here with ezc3d from the subject01 walk (markers from
  its .trc, forces from its GRF .mot): the plate channels are computed from
  the GRF by plain mechanics (force measured on the plate = minus the GRF,
  moment about the sensor = (COP - sensor) × F + free moment, in plate axes,
  type 4 as ``inv(CAL) @ [F; M]``); `footms convert` must give the GRF back;
* ezc3d's own force-platform module (``extract_forceplat_data=True``), an
  independent implementation of the plate equations;
* OpenSim 4.6 (tests/oracle/opensim_c3d_check.py, separate process) reading
  the written .trc, .mot and ExternalLoads.

C3D stores samples as float32, so "equal" means to float32 precision
(relative errors ~1e-7) when the truth is the float64 GRF file.
"""
from __future__ import annotations

import warnings
from pathlib import Path

import ezc3d
import numpy as np
import pytest
from click.testing import CliRunner

from conftest import GAIT2392, PIPELINE, SHARED_DATA, need_shared
from oracle import need_opensim, run_oracle
from c3d_support import add_analogs as _add_analogs
from c3d_support import corners as _corners
from c3d_support import int_param as _int_param
from c3d_support import model_to_lab as _model_to_lab
from c3d_support import new_c3d as _new_c3d
from c3d_support import plate_axes as _plate_axes
from c3d_support import plate_signals as _plate_signals

from cli.main import main as cli_main
from footms.io.c3d import cop_and_free_moment, file_groups, plate_wrench, read_c3d
from footms.io.c3d_mapping import (
    MappingConfig,
    detect_contacts,
    format_axes,
    load_config,
    load_rename,
    parse_axes,
    to_model_frame,
)
from footms.io.errors import FootmsInputError
from footms.io.external_loads import load_external_forces, read_external_loads
from footms.io.storage import read_storage
from footms.io.trc import gaps, read_trc
from footms.io.trials import load_trial

OFM = SHARED_DATA / "openofm"
GRF = PIPELINE / "subject01_walk1_grf.mot"
WALK = PIPELINE / "subject01_walk1.trc"
N_FRAMES = 150  # 2.5 s at 60 Hz; the GRF (600 Hz) gives 10 samples per frame
RATIO = 10
THRESHOLD = 20.0


# --------------------------------------------------------------------------- helpers


CAL = np.array(
    [
        [1.8, 0.05, -0.02, 0.0, 0.01, 0.0],
        [0.04, 1.9, 0.03, -0.01, 0.0, 0.02],
        [0.01, -0.03, 4.5, 0.0, 0.0, 0.0],
        [0.0, 0.2, 0.0, 350.0, 4.0, -2.0],
        [-0.3, 0.0, 0.1, 3.0, 330.0, 1.0],
        [0.0, 0.0, 0.0, -1.5, 2.5, 120.0],
    ]
)


def _grf_truth() -> dict:
    """GRF of subject01 in the lab frame, per foot: force, COP, vertical free moment."""
    t = read_storage(GRF)
    n = N_FRAMES * RATIO
    out = {}
    for key, p in (("right", ""), ("left", "1_")):
        f = np.column_stack([t.column(f"{p}ground_force_v{a}") for a in "xyz"])[:n]
        pt = np.column_stack([t.column(f"{p}ground_force_p{a}") for a in "xyz"])[:n]
        tq = np.column_stack([t.column(f"{p}ground_torque_{a}") for a in "xyz"])[:n]
        # A plate's free moment is about its normal: keep the vertical (model y) part.
        tq_v = np.zeros_like(tq)
        tq_v[:, 1] = tq[:, 1]
        out[key] = {"force": f, "point": pt, "torque": tq_v}
    out["time"] = t.time[:n]
    return out


def _write_walk_c3d(path: Path, *, with_events: bool = True) -> dict:
    """subject01 walk as a lab (Z-up) C3D: markers (prefixed 'S01:') + 2 plates (type 2, type 4)."""
    walk = read_trc(WALK)
    truth = _grf_truth()
    mk = _model_to_lab(walk.positions[:N_FRAMES]) * 1e3
    labels = [f"S01:{n}" for n in walk.marker_names]
    c = _new_c3d(labels, mk, 60.0)
    # Plate geometry (mm): right-foot data on plate 1, left on plate 2 (turned 180°).
    geo = {
        "right": (np.array([525.0, -150.0, -7.5]), _plate_axes("a"), np.array([-1.0, 2.0, -40.0])),
        "left": (np.array([525.0, 150.0, -7.5]), _plate_axes("b"), np.array([0.5, 0.3, -35.0])),
    }
    sig = {}
    for side in ("right", "left"):
        centre, rp, o_true = geo[side]
        tr = truth[side]
        sig[side] = _plate_signals(
            _model_to_lab(tr["force"]), _model_to_lab(tr["point"]), _model_to_lab(tr["torque"]),
            centre, rp, o_true,
        )
    raw2 = sig["left"] @ np.linalg.inv(CAL).T  # type 4: CAL @ raw gives Fx..Mz back
    values = np.hstack([sig["right"], raw2])
    names = [f"{q}{k}" for k in (1, 2) for q in ("Fx", "Fy", "Fz", "Mx", "My", "Mz")]
    units = ["N", "N", "N", "Nmm", "Nmm", "Nmm"] + ["V"] * 6
    scale = [1.0, 0.5, 2.0, 1.0, 4.0, 0.25] + [1.0] * 6
    _add_analogs(c, names, values, 600.0, units, scale)
    corners = np.stack(
        [_corners(geo[s][0], geo[s][1], 350.0, 150.0) for s in ("right", "left")], axis=2
    )
    # Plate 1 stores ORIGIN with z > 0 (the vector the other way), plate 2 with z < 0.
    origin = np.column_stack([-geo["right"][2], geo["left"][2]])
    _int_param(c, "FORCE_PLATFORM", "USED", np.array([2]))
    _int_param(c, "FORCE_PLATFORM", "TYPE", np.array([2, 4]))
    _int_param(c, "FORCE_PLATFORM", "CHANNEL", np.arange(1, 13).reshape(2, 6).T)
    c.add_parameter("FORCE_PLATFORM", "CORNERS", corners)
    c.add_parameter("FORCE_PLATFORM", "ORIGIN", origin)
    cal = np.zeros((6, 6, 2))
    cal[:, :, 0] = np.eye(6)
    cal[:, :, 1] = CAL
    c.add_parameter("FORCE_PLATFORM", "CAL_MATRIX", cal)
    if with_events:
        c.add_event([0, 0.5], "Left", "Foot Strike")
        c.add_event([0, 0.25], "Right", "Foot Off")
    c.write(str(path))
    return {"truth": truth, "walk": walk, "geo": geo}


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    """max |a - b| / max |b| (b the truth)."""
    scale = float(np.max(np.abs(b)))
    return float(np.max(np.abs(a - b))) / (scale if scale > 0 else 1.0)


@pytest.fixture(scope="module")
def walk_c3d(tmp_path_factory) -> tuple[Path, dict]:
    need_shared(GRF)
    need_shared(WALK)
    path = tmp_path_factory.mktemp("c3d") / "walk.c3d"
    info = _write_walk_c3d(path)
    return path, info


# --------------------------------------------------------------------------- real OFM files


@pytest.mark.shared
@pytest.mark.parametrize("name", ["static.c3d", "dynamic.c3d"])
def test_ofm_markers_units_rate_against_ezc3d(name: str) -> None:
    path = need_shared(OFM / name)
    raw = ezc3d.c3d(str(path))
    hdr, par = raw["header"]["points"], raw["parameters"]["POINT"]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        trial = read_c3d(path)
    m = trial.markers
    assert par["UNITS"]["value"] == ["mm"]
    assert trial.point_units == "mm" and m.units == "mm"
    assert m.rate == hdr["frame_rate"] == par["RATE"]["value"][0]
    assert m.n_markers == hdr["size"] == par["USED"]["value"][0]
    assert m.marker_names == par["LABELS"]["value"]
    n = hdr["last_frame"] - hdr["first_frame"] + 1
    assert m.n_frames == n == par["FRAMES"]["value"][0]
    assert m.frames[0] == hdr["first_frame"] + 1
    assert m.time[0] == pytest.approx(hdr["first_frame"] / hdr["frame_rate"])
    assert np.allclose(np.diff(m.time), 1.0 / hdr["frame_rate"])
    xyz = np.transpose(raw["data"]["points"][:3], (2, 1, 0))
    invalid = raw["data"]["meta_points"]["residuals"][0].T < 0
    assert np.array_equal(np.isnan(m.positions).any(axis=2), invalid)
    np.testing.assert_allclose(m.positions[~invalid], xyz[~invalid] * 1e-3, rtol=1e-15)
    # no force plates in these files: said clearly, markers still there
    assert trial.plates == [] and "FORCE_PLATFORM:USED is 0" in trial.plate_note
    assert any("FORCE_PLATFORM:USED is 0" in str(w.message) for w in caught)
    # gaps reported (the unlabelled '*NN' trajectories are empty)
    assert any("have gaps" in str(w.message) and "footms.io.trc.gaps" in str(w.message) for w in caught)


@pytest.mark.shared
def test_ofm_convert_trc_round_trip(tmp_path: Path) -> None:
    path = need_shared(OFM / "dynamic.c3d")
    res = CliRunner().invoke(cli_main, ["convert", str(path), "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert "no GRF written" in res.output
    assert not (tmp_path / "dynamic_grf.mot").exists()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        back = read_trc(tmp_path / "dynamic.trc")
        model = to_model_frame(read_c3d(path)).markers
    assert back.marker_names == model.marker_names
    assert np.array_equal(back.frames, model.frames)
    np.testing.assert_allclose(back.time, model.time, rtol=0, atol=1e-12)
    assert back.rate == model.rate and back.units == "mm"
    assert np.array_equal(np.isnan(back.positions), np.isnan(model.positions))
    np.testing.assert_allclose(back.positions, model.positions, rtol=1e-14, atol=1e-15, equal_nan=True)
    # model frame = Z-up lab turned to Y up: model y is lab z, model z is -lab y
    raw = ezc3d.c3d(str(path))["data"]["points"]
    lab = np.transpose(raw[:3], (2, 1, 0)) * 1e-3
    ok = ~np.isnan(model.positions[..., 0])
    np.testing.assert_allclose(model.positions[ok][:, 1], lab[ok][:, 2], rtol=1e-15)
    np.testing.assert_allclose(model.positions[ok][:, 2], -lab[ok][:, 1], rtol=1e-15)
    # the same markers with --axes identity are the raw lab numbers (mm) in the file
    res = CliRunner().invoke(
        cli_main, ["convert", str(path), "--out", str(tmp_path / "id"), "--axes", "identity"]
    )
    assert res.exit_code == 0, res.output
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        same = read_trc(tmp_path / "id" / "dynamic.trc")
    np.testing.assert_allclose(same.positions[ok], lab[ok], rtol=1e-14)


# --------------------------------------------------------------------------- force plates


@pytest.mark.shared
def test_convert_gives_back_the_grf(walk_c3d, tmp_path: Path) -> None:
    path, info = walk_c3d
    truth = info["truth"]
    res = CliRunner().invoke(
        cli_main, ["convert", str(path), "--out", str(tmp_path), "--threshold", str(THRESHOLD)]
    )
    assert res.exit_code == 0, res.output
    mot = read_storage(tmp_path / "walk_grf.mot")
    loads = read_external_loads(tmp_path / "walk_grf.xml")
    bodies = {f.force_identifier: f.applied_to_body for f in loads.forces}
    # contact detection: plate 1 carries the right foot, plate 2 the left
    assert bodies == {"ground_force_v": "calcn_r", "1_ground_force_v": "calcn_l"}
    np.testing.assert_allclose(mot.time, truth["time"], atol=6e-5)  # .mot times printed to 0.1 ms
    errors = {}
    for side, p in (("right", ""), ("left", "1_")):
        tr = truth[side]
        f = np.column_stack([mot.column(f"{p}ground_force_v{a}") for a in "xyz"])
        pt = np.column_stack([mot.column(f"{p}ground_force_p{a}") for a in "xyz"])
        tq = np.column_stack([mot.column(f"{p}ground_torque_{a}") for a in "xyz"])
        on = tr["force"][:, 1] >= THRESHOLD
        assert on.sum() > 300 and (~on).sum() > 300
        errors[side] = (
            _rel(f[on], tr["force"][on]),
            _rel(pt[on], tr["point"][on]),
            _rel(tq[on], tr["torque"][on]),
        )
        assert errors[side][0] < 1e-6, errors
        assert errors[side][1] < 1e-6, errors
        assert errors[side][2] < 1e-6, errors
        # unloaded: no force, no torque; point held (finite) so OpenSim reads every row
        assert np.all(f[~on] == 0) and np.all(tq[~on] == 0)
        assert np.isfinite(pt).all()
    print("relative errors (force, COP, free moment):", errors)


@pytest.mark.shared
def test_plates_agree_with_ezc3d_module(walk_c3d) -> None:
    path, info = walk_c3d
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        trial = read_c3d(path, threshold=THRESHOLD)
    ez = ezc3d.c3d(str(path), extract_forceplat_data=True)["data"]["platform"]
    assert [p.type for p in trial.plates] == [2, 4]
    for plate, e in zip(trial.plates, ez):
        on = plate.loaded
        np.testing.assert_allclose(plate.force[on], -e["force"].T[on], rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(plate.cop[on], e["center_of_pressure"].T[on] * 1e-3, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(plate.free_moment[on], -e["Tz"].T[on] * 1e-3, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(plate.moment[on], -e["moment"].T[on] * 1e-3, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(plate.corners, e["corners"].T * 1e-3, rtol=1e-15)
        # wrench consistency: moment about the centre = (cop - centre) x F + free moment
        lever = np.cross(plate.cop[on] - plate.centre, plate.force[on]) + plate.free_moment[on]
        np.testing.assert_allclose(lever, plate.moment[on], atol=1e-9)
        assert np.all(plate.force[~on] == 0) and np.isnan(plate.cop[~on]).all()
        # COP on the plate surface
        np.testing.assert_allclose((plate.cop[on] - plate.centre) @ plate.normal, 0, atol=1e-12)
    np.testing.assert_allclose(trial.plates[1].cal_matrix, CAL)


@pytest.mark.shared
def test_events_and_prefixes(walk_c3d) -> None:
    path, info = walk_c3d
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        trial = read_c3d(path)
    assert [(e.side, e.kind, e.time) for e in trial.events] == [
        ("right", "foot_off", 0.25),
        ("left", "foot_strike", 0.5),
    ]
    assert trial.events[1].frame == 31  # 0.5 s at 60 Hz, frame numbers from 1
    assert trial.markers.marker_names == info["walk"].marker_names
    assert trial.labels["R.Heel"] == "S01:R.Heel"
    assert trial.events_of("foot_strike", "left")[0].time == 0.5


@pytest.mark.shared
def test_contacts_follow_the_feet(walk_c3d) -> None:
    path, _ = walk_c3d
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        trial = to_model_frame(read_c3d(path))
    contacts = detect_contacts(trial)
    assert contacts and all(c.how == "detected" for c in contacts)
    assert {c.plate: c.foot for c in contacts} == {1: "right", 2: "left"}
    for c in contacts:
        assert c.distance[c.foot] < 0.05  # COP within 5 cm of the heel-toe line
    # fixed assignment wins over detection
    cfg = MappingConfig(plates={1: "left"})
    assert {c.plate: c.foot for c in detect_contacts(trial, cfg) if c.plate == 1} == {1: "left"}


def test_type3_and_type1_plates() -> None:
    """Kistler (8 channels) and type 1 (COP channels) from a known wrench."""
    rng = np.random.default_rng(3)
    n = 40
    f = np.column_stack([rng.normal(0, 60, n), rng.normal(0, 40, n), rng.uniform(100, 900, n)])
    cop = np.column_stack([rng.uniform(-0.15, 0.15, n), rng.uniform(-0.2, 0.2, n), np.zeros(n)])
    tz = rng.normal(0, 3, n)
    m_centre = np.cross(cop, f)
    m_centre[:, 2] += tz
    a, b, az0 = 0.120, 0.200, -0.045  # m
    # Kistler forward map (sensor layout 1 (+a,+b), 2 (-a,+b), 3 (-a,-b), 4 (+a,-b))
    ch = np.zeros((n, 8))
    for k in range(n):
        fx, fy, fz = f[k]
        mx = m_centre[k, 0] - fy * az0
        my = m_centre[k, 1] + fx * az0
        mz = m_centre[k, 2]
        mat = np.array(
            [
                [1, 1, 0, 0, 0, 0, 0, 0],
                [0, 0, 1, 1, 0, 0, 0, 0],
                [0, 0, 0, 0, 1, 1, 1, 1],
                [0, 0, 0, 0, b, b, -b, -b],
                [0, 0, 0, 0, -a, a, a, -a],
                [-b, b, a, -a, 0, 0, 0, 0],
            ]
        )
        ch[k] = np.linalg.lstsq(mat, [fx, fy, fz, mx, my, mz], rcond=None)[0]
    f3, m3 = plate_wrench(3, ch * 1e0, np.array([a, b, az0]) * 1e3, length_scale=1e-3)
    np.testing.assert_allclose(f3, f, rtol=1e-12)
    np.testing.assert_allclose(m3, m_centre, rtol=1e-10, atol=1e-10)
    c3, t3 = cop_and_free_moment(f3, m3)
    np.testing.assert_allclose(c3, cop, atol=1e-12)
    np.testing.assert_allclose(t3, tz, atol=1e-10)
    # type 1: channels Fx Fy Fz COPx COPy Tz (mm, N·mm)
    sig1 = np.column_stack([f, cop[:, :2] * 1e3, tz * 1e3])
    f1, m1 = plate_wrench(1, sig1, np.zeros(3), moment_scale=1e-3, length_scale=1e-3)
    np.testing.assert_allclose(m1, m_centre, rtol=1e-12, atol=1e-12)


def test_kistler_c3d_against_ezc3d(tmp_path: Path) -> None:
    """A type 3 plate in a C3D: footms and ezc3d's module agree."""
    rng = np.random.default_rng(5)
    n = 50
    ch = np.column_stack([rng.normal(0, 20, (n, 4)), rng.uniform(50, 250, (n, 4))])
    c = _new_c3d(["RHEE"], np.ones((n // 5, 1, 3)), 100.0)
    _add_analogs(c, [f"ch{i}" for i in range(8)], ch, 500.0, ["N"] * 8, [1.0] * 8)
    _int_param(c, "FORCE_PLATFORM", "USED", np.array([1]))
    _int_param(c, "FORCE_PLATFORM", "TYPE", np.array([3]))
    _int_param(c, "FORCE_PLATFORM", "CHANNEL", np.arange(1, 9).reshape(8, 1))
    c.add_parameter("FORCE_PLATFORM", "CORNERS", _corners(np.array([300.0, 200, 0]), _plate_axes("a"), 200, 300)[:, :, None])
    c.add_parameter("FORCE_PLATFORM", "ORIGIN", np.array([[120.0], [200.0], [-45.0]]))
    path = tmp_path / "kistler.c3d"
    c.write(str(path))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        plate = read_c3d(path).plates[0]
    e = ezc3d.c3d(str(path), extract_forceplat_data=True)["data"]["platform"][0]
    assert plate.loaded.all()
    np.testing.assert_allclose(plate.force, -e["force"].T, rtol=1e-12)
    np.testing.assert_allclose(plate.cop, e["center_of_pressure"].T * 1e-3, rtol=1e-12)
    np.testing.assert_allclose(plate.free_moment, -e["Tz"].T * 1e-3, rtol=1e-9, atol=1e-12)


def _patch_int_param(path: Path, group: str, name: str, values: list[int]) -> None:
    """Overwrite an INT parameter's values in a C3D file (ezc3d never writes ANALOG:OFFSET)."""
    raw = bytearray(path.read_bytes())
    pos = (raw[0] - 1) * 512 + 4
    groups: dict[str, int] = {}
    records = []
    while True:
        nchar = int.from_bytes(raw[pos:pos + 1], "little", signed=True)
        if nchar == 0:
            break
        gid = int.from_bytes(raw[pos + 1:pos + 2], "little", signed=True)
        n = abs(nchar)
        label = raw[pos + 2:pos + 2 + n].decode()
        nxt = int.from_bytes(raw[pos + 2 + n:pos + 4 + n], "little", signed=True)
        if gid < 0:
            groups[label] = -gid
        else:
            records.append((label, gid, pos + 4 + n))
        if nxt == 0:
            break
        pos += 2 + n + nxt
    for label, gid, q in records:
        if label == name and gid == groups[group]:
            typ, nd = raw[q], raw[q + 1]
            dims = list(raw[q + 2:q + 2 + nd])
            assert typ == 2 and int(np.prod(dims)) == len(values), (typ, dims)
            q += 2 + nd
            for i, v in enumerate(values):
                raw[q + 2 * i:q + 2 * i + 2] = int(v).to_bytes(2, "little", signed=True)
            path.write_bytes(bytes(raw))
            return
    raise AssertionError(f"no {group}:{name} in {path}")


def test_analog_scale_offset_gen_scale_applied_once(tmp_path: Path) -> None:
    """(raw - OFFSET) * SCALE * GEN_SCALE is applied (by ezc3d), and only once."""
    n = 20
    rng = np.random.default_rng(7)
    f = np.column_stack([rng.normal(0, 50, n), rng.normal(0, 50, n), rng.uniform(300, 800, n)])
    cop_mm = np.column_stack([rng.uniform(-100, 100, n), rng.uniform(-150, 150, n), np.zeros(n)])
    m = np.cross(cop_mm, f)  # N·mm about the centre, sensor origin at the centre
    values = np.hstack([f, m])
    scale = np.array([0.5, 0.25, 2.0, 10.0, 20.0, 5.0])
    gen, offset = 0.5, np.array([3, -7, 100, 0, 12, -5])
    written = values + offset * scale * gen  # what ezc3d must store for the offsets to cancel
    c = _new_c3d(["A"], np.ones((n // 4, 1, 3)), 100.0)
    _add_analogs(c, [f"c{i}" for i in range(6)], written, 400.0, ["N"] * 3 + ["Nmm"] * 3, scale)
    c.add_parameter("ANALOG", "GEN_SCALE", [gen])
    _int_param(c, "FORCE_PLATFORM", "USED", np.array([1]))
    _int_param(c, "FORCE_PLATFORM", "TYPE", np.array([2]))
    _int_param(c, "FORCE_PLATFORM", "CHANNEL", np.arange(1, 7).reshape(6, 1))
    rp = _plate_axes("a")
    c.add_parameter("FORCE_PLATFORM", "CORNERS", _corners(np.zeros(3), rp, 200, 300)[:, :, None])
    c.add_parameter("FORCE_PLATFORM", "ORIGIN", np.zeros((3, 1)))
    path = tmp_path / "offset.c3d"
    c.write(str(path))
    _patch_int_param(path, "ANALOG", "OFFSET", offset.tolist())
    assert ezc3d.c3d(str(path))["parameters"]["ANALOG"]["OFFSET"]["value"].tolist() == offset.tolist()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        trial = read_c3d(path)
    np.testing.assert_allclose(trial.analogs.data, values, rtol=1e-6, atol=1e-3)
    plate = trial.plates[0]
    np.testing.assert_allclose(plate.force, -(f @ rp.T), rtol=1e-6, atol=1e-4)
    np.testing.assert_allclose(plate.cop, (cop_mm @ rp.T) * 1e-3, atol=1e-6)
    np.testing.assert_allclose(plate.free_moment, 0.0, atol=1e-4)


# --------------------------------------------------------------------------- bad input


def _marker_only_c3d(path: Path, *, drop_fp_group: bool = True) -> np.ndarray:
    """C3D with prefixed labels, a gap, and (by default) no FORCE_PLATFORM group."""
    n = 30
    t = np.arange(n) / 100.0
    pts = np.zeros((n, 3, 3))
    pts[:, 0] = np.column_stack([1000 * t, 100 + 0 * t, 50 + 0 * t])
    pts[:, 1] = np.column_stack([1000 * t + 200, 100 + 0 * t, 40 + 0 * t])
    pts[:, 2] = np.column_stack([1000 * t + 100, -100 + 0 * t, 900 + 0 * t])
    c = _new_c3d(["S46:RHEE", "S46:RTOE", "S46:LASI"], pts, 100.0)
    res = np.zeros((1, 3, n))
    res[0, 1, 10:14] = -1  # RTOE invalid in frames 10..13 (0-based)
    c["data"]["meta_points"]["residuals"] = res
    c["data"]["meta_points"]["camera_masks"] = np.zeros((7, 3, n), dtype=bool)
    c.write(str(path))
    if drop_fp_group:
        # ezc3d always writes a FORCE_PLATFORM group; rename it in the parameter
        # section (same length) so the file has none, as marker-only systems write.
        raw = path.read_bytes()
        assert raw.count(b"FORCE_PLATFORM") == 1
        path.write_bytes(raw.replace(b"FORCE_PLATFORM", b"UNUSED_GROUP_X"))
    return pts


def test_no_force_platform_group(tmp_path: Path) -> None:
    path = tmp_path / "nofp.c3d"
    pts = _marker_only_c3d(path)
    # ezc3d adds an empty FORCE_PLATFORM group on reading; the file has none
    assert b"FORCE_PLATFORM" not in path.read_bytes()
    assert "FORCE_PLATFORM" not in file_groups(path) and "POINT" in file_groups(path)
    with pytest.warns(UserWarning) as rec:
        trial = read_c3d(path)
    msgs = [str(w.message) for w in rec]
    assert any("no FORCE_PLATFORM group" in s and "markers are read" in s for s in msgs)
    assert trial.plates == []
    with pytest.raises(FootmsInputError, match="no FORCE_PLATFORM group"):
        trial.require_plates()
    # prefixes stripped, originals kept
    assert trial.markers.marker_names == ["RHEE", "RTOE", "LASI"]
    assert trial.labels == {"RHEE": "S46:RHEE", "RTOE": "S46:RTOE", "LASI": "S46:LASI"}
    ok = ~np.isnan(trial.markers.positions[..., 0])
    np.testing.assert_allclose(trial.markers.positions[ok], pts[ok] * 1e-3, rtol=1e-6)
    # gaps as for .trc
    g = gaps(trial.markers)
    assert g["RTOE"] == [(trial.markers.time[10], trial.markers.time[13], 4)]
    assert g["RHEE"] == [] and g["LASI"] == []
    assert any("1 marker(s) have gaps" in s and "RTOE (1 gap(s), 4 frames)" in s for s in msgs)
    # CLI: only the .trc, and the reason
    out = tmp_path / "out"
    res = CliRunner().invoke(cli_main, ["convert", str(path), "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "no FORCE_PLATFORM group" in res.output
    assert sorted(p.name for p in out.iterdir()) == ["nofp.trc"]
    with pytest.warns(UserWarning, match="have gaps"):
        back = read_trc(out / "nofp.trc")
    assert gaps(back) == g
    # prefixes kept on request
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert read_c3d(path, strip_prefixes=False).markers.marker_names[0] == "S46:RHEE"


def test_bad_files(tmp_path: Path) -> None:
    with pytest.raises(FootmsInputError, match="not found"):
        read_c3d(tmp_path / "missing.c3d")
    bad = tmp_path / "bad.c3d"
    bad.write_text("PathFileType\t4\n")
    with pytest.raises(FootmsInputError, match="not a C3D file"):
        read_c3d(bad)
    path = tmp_path / "m.c3d"
    _marker_only_c3d(path)
    with pytest.raises(FootmsInputError, match="not a length unit"):
        read_c3d(path, units="furlong")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert np.nanmax(read_c3d(path, units="m").markers.positions) == pytest.approx(900.0)


def test_type4_without_cal_matrix_is_named(tmp_path: Path) -> None:
    c = _new_c3d(["A"], np.ones((10, 1, 3)), 100.0)
    _add_analogs(c, [f"c{i}" for i in range(6)], np.ones((100, 6)), 1000.0, ["V"] * 6, [1.0] * 6)
    _int_param(c, "FORCE_PLATFORM", "USED", np.array([1]))
    _int_param(c, "FORCE_PLATFORM", "TYPE", np.array([4]))
    _int_param(c, "FORCE_PLATFORM", "CHANNEL", np.arange(1, 7).reshape(6, 1))
    c.add_parameter("FORCE_PLATFORM", "CORNERS", _corners(np.zeros(3), _plate_axes("a"), 200, 300)[:, :, None])
    c.add_parameter("FORCE_PLATFORM", "ORIGIN", np.array([[0.0], [0.0], [-40.0]]))
    path = tmp_path / "t4.c3d"
    c.write(str(path))
    with pytest.raises(FootmsInputError, match="type 4 but there is no CAL_MATRIX"):
        read_c3d(path)


# --------------------------------------------------------------------------- mapping config


def test_axes_parsing() -> None:
    r = parse_axes("x->x, z->y, y->-z")
    np.testing.assert_array_equal(r, [[1, 0, 0], [0, 0, 1], [0, -1, 0]])
    np.testing.assert_array_equal(parse_axes("z-up"), r)
    np.testing.assert_array_equal(parse_axes("identity"), np.eye(3))
    np.testing.assert_array_equal(parse_axes(r.tolist()), r)
    assert parse_axes(format_axes(r)).tolist() == r.tolist()
    np.testing.assert_allclose(r @ [0, 0, 1.0], [0, 1, 0])  # lab up -> OpenSim up
    with pytest.raises(FootmsInputError, match="mirror"):
        parse_axes("x->x, z->y, y->z")
    with pytest.raises(FootmsInputError, match="used twice"):
        parse_axes("x->x, y->x, z->z")
    with pytest.raises(FootmsInputError, match="cannot read"):
        parse_axes("x to y")
    with pytest.raises(FootmsInputError, match="not orthonormal"):
        parse_axes([[1, 0, 0], [0, 2, 0], [0, 0, 1]])


def test_rename_and_config_files(tmp_path: Path) -> None:
    path = tmp_path / "m.c3d"
    _marker_only_c3d(path)
    ren = tmp_path / "rename.yaml"
    ren.write_text("RHEE: R.Heel\nS46:RTOE: R.Toe.Tip\nXXX: Y\n")
    cfg_file = tmp_path / "cfg.yaml"
    cfg_file.write_text(
        "axes: identity\nthreshold: 35\nrename: {LASI: L.ASIS}\nplates: {1: right}\n"
        "feet: {right: {heel: R.Heel}}\nbodies: {right: calcn_r_custom}\n"
    )
    assert load_rename(ren) == {"RHEE": "R.Heel", "S46:RTOE": "R.Toe.Tip", "XXX": "Y"}
    cfg = load_config(cfg_file)
    assert cfg.threshold == 35 and cfg.plates == {1: "right"} and cfg.bodies["right"] == "calcn_r_custom"
    np.testing.assert_array_equal(cfg.axes, np.eye(3))
    cfg.rename = load_rename(ren)
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        trial = to_model_frame(read_c3d(path), cfg)
    assert trial.markers.marker_names == ["R.Heel", "R.Toe.Tip", "LASI"]
    assert trial.labels["R.Heel"] == "S46:RHEE"
    assert any("XXX" in str(w.message) and "match no marker" in str(w.message) for w in rec)
    bad = tmp_path / "bad.yaml"
    bad.write_text("axis: identity\n")
    with pytest.raises(FootmsInputError, match="unknown key"):
        load_config(bad)
    bad.write_text("A: X\nB: X\n")
    with pytest.raises(FootmsInputError, match="renamed to X"):
        load_rename(bad)
    res = CliRunner().invoke(cli_main, ["convert", str(path), "--axes", "x->x, z->y, y->z"])
    assert res.exit_code != 0 and "mirror" in res.output


# --------------------------------------------------------------------------- load_trial


@pytest.mark.shared
def test_load_trial_c3d_and_trc_pair(walk_c3d, tmp_path: Path) -> None:
    path, info = walk_c3d
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tc = load_trial(path)
    assert tc.grf is not None and tc.external_loads is not None
    forces = load_external_forces(tc.external_loads, tc.grf)
    assert sorted(forces) == ["FP1_calcn_r", "FP2_calcn_l"]
    on = info["truth"]["right"]["force"][:, 1] >= THRESHOLD
    assert _rel(forces["FP1_calcn_r"].force[on], info["truth"]["right"]["force"][on]) < 1e-6
    # the model-frame markers are the subject01 .trc again (float32 in the C3D)
    walk = info["walk"]
    np.testing.assert_allclose(tc.markers.positions, walk.positions[:N_FRAMES], rtol=0, atol=1e-6)
    assert tc.markers.marker_names == walk.marker_names
    # .trc/.mot pair written by convert: same content
    res = CliRunner().invoke(cli_main, ["convert", str(path), "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    tt = load_trial(tmp_path / "walk.trc")
    assert tt.grf_source == tmp_path / "walk_grf.mot"
    assert tt.grf.columns == tc.grf.columns
    np.testing.assert_allclose(tt.grf.data, tc.grf.data, rtol=1e-13, atol=1e-12)
    np.testing.assert_allclose(tt.markers.positions, tc.markers.positions, rtol=1e-13, atol=1e-15)
    assert [f.name for f in tt.external_loads.forces] == [f.name for f in tc.external_loads.forces]
    with pytest.raises(FootmsInputError, match="not .csv"):
        load_trial(tmp_path / "walk.csv")


# --------------------------------------------------------------------------- OpenSim oracle


@pytest.mark.shared
@pytest.mark.oracle
def test_opensim_reads_converted_files(walk_c3d, tmp_path: Path) -> None:
    need_opensim()
    path, info = walk_c3d
    res = CliRunner().invoke(cli_main, ["convert", str(path), "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    trc, mot, xml = tmp_path / "walk.trc", tmp_path / "walk_grf.mot", tmp_path / "walk_grf.xml"
    table = read_storage(mot)
    rows = [5, 200, 437, 800, 1203]
    times = [float(table.time[i]) for i in rows]
    out = run_oracle("opensim_c3d_check.py", [trc, mot, xml, *times])
    walk = info["walk"]
    assert out["trc"]["n_rows"] == N_FRAMES
    assert out["trc"]["labels"] == walk.marker_names
    assert out["trc"]["meta"]["Units"] == "mm" and float(out["trc"]["meta"]["DataRate"]) == 60.0
    np.testing.assert_allclose(np.array(out["trc"]["row0"]) * 1e-3, walk.positions[0], atol=1e-6)
    assert out["mot"]["storage_size"] == table.n_rows == out["mot"]["table_rows"]
    assert out["mot"]["labels"] == table.columns
    assert out["mot"]["last_time"] == pytest.approx(table.time[-1])
    forces = {f["name"]: f for f in out["loads"]["forces"]}
    assert forces["FP1_calcn_r"]["applied_to_body"] == "calcn_r"
    assert forces["FP2_calcn_l"]["applied_to_body"] == "calcn_l"
    assert forces["FP2_calcn_l"]["point_identifier"] == "1_ground_force_p"
    for name, p in (("FP1_calcn_r", ""), ("FP2_calcn_l", "1_")):
        vals = out["loads"]["values"][name]
        for key, stem in (("force", "ground_force_v"), ("point", "ground_force_p"), ("torque", "ground_torque_")):
            want = np.column_stack([table.column(f"{p}{stem}{a}") for a in "xyz"])[rows]
            np.testing.assert_allclose(vals[key], want, rtol=1e-9, atol=1e-9)


# --------------------------------------------------------------------------- stages take a C3D


def _mot_columns(path: Path) -> tuple[list[str], np.ndarray]:
    t = read_storage(path)
    return t.columns, t.data


@pytest.mark.shared
def test_ik_and_id_take_the_c3d_directly(walk_c3d, tmp_path: Path) -> None:
    """`footms ik MODEL TRIAL.c3d` and `footms id ... -e TRIAL.c3d` give what the subject01 .trc and GRF
    .xml give (those are checked against OpenSim in test_ik/test_inverse_dynamics); the C3D holds the same
    data in float32 in a Z-up lab frame, so only rounding may differ."""
    path, _ = walk_c3d
    model = need_shared(PIPELINE / "OutputReference" / "subject01_simbody.osim")
    setup = need_shared(PIPELINE / "subject01_Setup_IK.xml")
    runs = {}
    for key, trial in (("c3d", path), ("trc", WALK)):
        out = tmp_path / key
        res = CliRunner().invoke(cli_main, ["ik", str(model), str(trial), "--setup", str(setup), "-q",
                                            "--start", "0.6", "--end", "0.8", "--out", str(out)])
        assert res.exit_code == 0, res.output
        runs[key] = _mot_columns(out / f"{trial.stem}_ik.mot")
    (cc, qc), (ct, qt) = runs["c3d"], runs["trc"]
    assert cc == ct and qc.shape == qt.shape and qc.shape[0] == 13
    rot = [i for i, c in enumerate(ct) if c != "time" and not c.startswith("pelvis_t")]
    tra = [ct.index(c) for c in ("pelvis_tx", "pelvis_ty", "pelvis_tz")]
    assert np.max(np.abs(qc[:, rot] - qt[:, rot])) < 1e-3  # deg
    assert np.max(np.abs(qc[:, tra] - qt[:, tra])) < 1e-6  # m
    # ID with the plates of the C3D vs the pipeline's GRF as the C3D carries it: each foot's force only
    # while loaded (>= THRESHOLD), its free moment about the vertical only (a plate measures no other)
    from footms.analyses.inverse_dynamics import inverse_dynamics
    from footms.io.osim import read_osim
    from footms.io.storage import Table

    motion = need_shared(PIPELINE / "OutputReference" / "subject01_walk1_ik.mot")
    out = tmp_path / "id_c3d.sto"
    res = CliRunner().invoke(cli_main, ["id", str(model), str(motion), "-e", str(path), "--cutoff", "6",
                                        "--start", "0.6", "--end", "2.2", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert "2 external force(s)" in res.output
    cc, gc = _mot_columns(out)
    grf = read_storage(GRF)
    data = grf.data.copy()
    data[:, 0] = np.arange(len(data)) / 600.0  # the .mot stores 600 Hz times rounded to 0.1 ms
    for p in ("", "1_"):
        off = grf.column(f"{p}ground_force_vy") < THRESHOLD
        for q in ("ground_force_vx", "ground_force_vy", "ground_force_vz", "ground_torque_y"):
            data[off, grf.columns.index(p + q)] = 0.0
        for q in ("ground_torque_x", "ground_torque_z"):
            data[:, grf.columns.index(p + q)] = 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = inverse_dynamics(read_osim(model), motion, cutoff=6.0, start=0.6, end=2.2,
                               external_loads=read_external_loads(PIPELINE / "subject01_walk1_grf.xml"),
                               loads_data=Table(columns=list(grf.columns), data=data, name="grf", in_degrees=False))
    assert list(ref.labels) == cc[1:]
    np.testing.assert_allclose(gc[:, 0], ref.time, atol=1e-9)
    # the COP of an unloaded foot is not data (the pipeline's .mot and the C3D hold different values
    # there): frames within 25 ms of a contact edge, where the load interpolation sees it, are left out
    edges = np.concatenate([grf.time[1:][np.diff((grf.column(f"{p}ground_force_vy") >= THRESHOLD).astype(int)) != 0]
                            for p in ("", "1_")])
    keep = np.min(np.abs(ref.time[:, None] - edges[None, :]), axis=1) > 0.025
    assert keep.sum() > 60
    peak = np.max(np.abs(ref.forces), axis=0)
    assert np.max(np.abs(gc[keep, 1:] - ref.forces[keep]) / np.maximum(peak, 1.0)) < 1e-5


@pytest.mark.shared
def test_scale_takes_a_static_c3d(tmp_path: Path) -> None:
    """`footms scale MODEL static.c3d --setup ...` gives the scale factors and placed markers of the .trc."""
    static = need_shared(PIPELINE / "subject01_static.trc")
    setup = need_shared(PIPELINE / "subject01_Setup_Scale.xml")
    generic = need_shared(GAIT2392)
    tr = read_trc(static)
    c = _new_c3d([f"S01:{n}" for n in tr.marker_names], _model_to_lab(tr.positions) * 1e3, tr.rate)
    c3d_path = tmp_path / "static.c3d"
    c.write(str(c3d_path))
    factors = {}
    for key, trial in (("c3d", c3d_path), ("trc", static)):
        out = tmp_path / key / "s01.osim"
        res = CliRunner().invoke(cli_main, ["scale", str(generic), str(trial), "--setup", str(setup),
                                            "--out", str(out)])
        assert res.exit_code == 0, res.output
        rows = (out.parent / "s01_scale_factors.csv").read_text().splitlines()
        factors[key] = {r.split(",")[0]: np.array([float(x) for x in r.split(",")[1:4]]) for r in rows[1:]}
    assert factors["c3d"].keys() == factors["trc"].keys()
    for body, f in factors["trc"].items():
        np.testing.assert_allclose(factors["c3d"][body], f, rtol=0, atol=1e-6, err_msg=body)
