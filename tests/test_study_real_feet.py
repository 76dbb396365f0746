"""The real-feet study: configs/real_feet_study.yaml on three real feet of ../shared/data: the
right and left foot of opensim-models (sub-R, sub-L) and the BodyParts3D right foot with its tibia
and fibula (sub-BP).

Independent facts used: the shared left meshes are the mirror images (z -> -z) of the right ones
(checked here on the files), so the joint axes of the two subjects must be mirror images too
(an analytic consequence, whatever footms computes); the published ranges of the subtalar axis
(Isman & Inman 1969: 20.5-68.5 deg up from the transverse plane, 4-47 deg medial to the foot's long
axis) and the talocrural axis running from anteromedial-superior to posterolateral-inferior; for
sub-BP the whole tibia's length in bodyparts3d-foot/README.md (347 mm) and the CT tibial torsion of
adults (Strecker et al. 1997, 505 tibiae: 34.9 +- 15.9 deg external; here within two SD).
"""
from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from click.testing import CliRunner

from conftest import GEOMETRY, PIPELINE, REPO, SHARED_DATA, need_shared

BP3D = SHARED_DATA / "bodyparts3d-foot" / "right"

CONFIG = REPO / "configs" / "real_feet_study.yaml"
STAGES = ["build-foot", "attach", "torsion", "axes", "export", "moment-arms", "scale", "ik", "pgrf", "id", "so"]


def _study_copy(tmp: Path, shared=SHARED_DATA) -> Path:
    """configs/real_feet_study.yaml with only its paths moved: subjects in ``tmp``, the repo's pipeline config."""
    doc = yaml.safe_load(CONFIG.read_text())
    doc["subjects_dir"] = str(tmp / "subjects")
    doc["config"] = str(REPO / "configs" / "default.yaml")
    doc["shared_data"] = str(shared)
    p = tmp / "real_feet_study.yaml"
    p.write_text(yaml.safe_dump(doc, sort_keys=False))
    return p


def test_config_validates_and_names_its_trials():
    from footms.study.config import STUDY_SCHEMA, validate

    data = yaml.safe_load(CONFIG.read_text())
    validate(data, STUDY_SCHEMA, CONFIG.name, CONFIG.parent)
    assert data["generate"] == "real-feet"
    assert set(STAGES[:5]) <= set(data["stages"])
    assert "subject01" in CONFIG.read_text() and "not the" in CONFIG.read_text().lower()


def test_missing_shared_data_is_a_clear_error(tmp_path):
    from footms.io.errors import FootmsInputError
    from footms.study.study_file import load_study

    missing = tmp_path / "nowhere" / "data"
    p = _study_copy(tmp_path, shared=missing)
    with pytest.raises(FootmsInputError) as err:
        load_study(p)
    msg = str(err.value)
    assert str(missing / "opensim-models" / "Geometry") in msg
    assert "FOOTMS_SHARED_DATA" in msg and "Fix" in msg
    assert not (tmp_path / "subjects" / "sub-R" / "subject.yaml").exists()


@pytest.fixture(scope="module")
def real_study(tmp_path_factory):
    need_shared(GEOMETRY)
    need_shared(PIPELINE)
    need_shared(BP3D)
    from cli.main import main

    tmp = tmp_path_factory.mktemp("realfeet")
    study = _study_copy(tmp)
    tic = time.perf_counter()
    res = CliRunner().invoke(main, ["study", str(study)], catch_exceptions=False)
    seconds = time.perf_counter() - tic
    print(res.output)
    print(f"real-feet study, first run: {seconds:.1f} s")
    assert res.exit_code == 0, res.output
    return {"study": study, "subjects": tmp / "subjects", "output": res.output, "seconds": seconds}


@pytest.mark.shared
def test_left_meshes_mirror_the_right():
    """The premise of the mirror test, checked on the shared files themselves."""
    need_shared(GEOMETRY)
    from footms.foot.template import gait2392_bones
    from footms.io.meshes import read_mesh

    right, left = gait2392_bones(GEOMETRY, "right"), gait2392_bones(GEOMETRY, "left")
    for bone in ("talus", "calcaneus", "metatarsal1"):
        (pr, tr), (pl, tl) = right[bone][0], left[bone][0]
        vr = np.asarray(read_mesh(pr, units="m").vertices) + tr
        vl = np.asarray(read_mesh(pl, units="m").vertices) + tl
        assert vr.shape == vl.shape
        assert np.abs(vl - vr * [1.0, 1.0, -1.0]).max() < 1e-6, bone


@pytest.mark.shared
def test_runs_end_to_end_on_both_feet(real_study):
    from footms.study.study_file import load_study

    subj = real_study["subjects"]
    st = load_study(real_study["study"])
    assert [s.id for s in st.subjects] == ["sub-R", "sub-L", "sub-BP"]
    for sid, side, where in (("sub-R", "right", GEOMETRY), ("sub-L", "left", GEOMETRY), ("sub-BP", "right", BP3D)):
        doc = yaml.safe_load((subj / sid / "subject.yaml").read_text())
        assert doc["side"] == side
        # meshes referenced in place, never copied
        assert Path(doc["bones"]["calcaneus"]["file"]).resolve().is_relative_to(where.resolve())
        assert not list((subj / sid).glob("*.vtp")) and not list((subj / sid).glob("*.stl"))
        assert "proposed@" in (subj / sid / "landmarks.yaml").read_text()
        for stage in STAGES:
            prov = subj / "derivatives" / "footms" / sid / {"build-foot": "foot"}.get(stage, stage) / "provenance.json"
            assert prov.is_file(), (sid, stage)
    report = subj / "derivatives" / "footms" / "real-feet" / "report.html"
    html = report.read_text()
    for word in ("sub-R", "sub-L", "sub-BP", "talocrural", "subtalar", ">= 2 subjects per group", "descriptive",
                 "Partial ground reaction forces", "model for every subject"):
        assert word.replace(">", "&gt;") in html or word in html, word
    assert "<img" in html
    # no trial has a pressure recording: every foot's loads come from the contact split, said per trial
    methods = pd.read_csv(subj / "derivatives" / "footms" / "real-feet" / "pgrf_methods.csv")
    assert methods["subject"].tolist() == ["sub-R", "sub-L", "sub-BP"]
    assert set(methods["method"]) == {"contact"} and "<td>contact</td>" in html
    print(methods.to_string())
    print(f"real-feet study: {real_study['seconds']:.1f} s for three feet, all stages")


@pytest.mark.shared
def test_bodyparts3d_foot_uses_its_own_shank_bones(real_study):
    subj = real_study["subjects"]
    doc = yaml.safe_load((subj / "sub-BP" / "subject.yaml").read_text())
    assert doc["mesh_units"] == "mm" and {"tibia", "fibula"} <= set(doc["bones"])
    assert "not available" in doc["notes"] and "BodyParts3D" in doc["notes"]
    assert "millimetres" in (subj / "sub-BP" / "landmarks.yaml").read_text()  # the landmarks follow the meshes
    deriv = subj / "derivatives" / "footms" / "sub-BP"
    t = yaml.safe_load((deriv / "torsion" / "torsion.yaml").read_text())
    print(f"sub-BP tibial torsion on the bones {t['measured_torsion_deg']:.1f} deg, applied {t['applied_torsion_deg']:.1f}")
    assert "measured on the bones" in t["applied_how"] and t["static_markers"] is None
    assert -34.9 - 2 * 15.9 < t["measured_torsion_deg"] < -34.9 + 2 * 15.9
    summary = json.loads((deriv / "moment-arms" / "provenance.json").read_text())["summary"]
    L = float(summary.split("tibia length ")[1].split(" mm")[0])
    print(f"sub-BP tibia length {L:.1f} mm: {summary}")
    assert "tibia mesh" in summary and abs(L - 347.0) < 20.0


def _axes(subjects: Path) -> pd.DataFrame:
    return pd.read_csv(subjects / "derivatives" / "footms" / "real-feet" / "axes.csv")


@pytest.mark.shared
def test_left_and_right_axes_are_mirror_images(real_study):
    ax = _axes(real_study["subjects"])
    assert set(ax["subject"]) == {"sub-R", "sub-L", "sub-BP"}
    for joint in ("talocrural", "subtalar", "chopart", "lisfranc", "mtp"):
        r = ax[(ax["subject"] == "sub-R") & (ax["joint"] == joint)].iloc[0]
        l = ax[(ax["subject"] == "sub-L") & (ax["joint"] == joint)].iloc[0]
        ar = np.array([r["axis_x"], r["axis_y"], r["axis_z"]])
        al = np.array([l["axis_x"], l["axis_y"], l["axis_z"]])
        # a mirror in z maps the right axis line onto the left one (axes are lines: sign free)
        cos = abs(float(np.dot(ar, al * [1.0, 1.0, -1.0]))) / (np.linalg.norm(ar) * np.linalg.norm(al))
        mis = math.degrees(math.acos(min(1.0, cos)))
        print(f"{joint}: right {np.round(ar, 4)}, left {np.round(al, 4)}, mirror misfit {mis:.2e} deg; "
              + ", ".join(f"{p} R {r[p + '_deg']:.2f} / L {l[p + '_deg']:.2f}"
                          for p in ("transverse", "frontal", "sagittal")))
        assert mis < 0.1, joint
        # the reported angles mirror the left foot to a right one: they agree ...
        for p in ("transverse", "frontal", "sagittal"):
            assert l[f"{p}_deg"] == pytest.approx(r[f"{p}_deg"], abs=0.1), (joint, p)
        # ... while the raw left axis is the right one with z (mediolateral) flipped
        s = np.sign(np.dot(ar, al * [1.0, 1.0, -1.0]))
        assert np.allclose(al, s * ar * [1.0, 1.0, -1.0], atol=2e-3), joint


@pytest.mark.shared
def test_talocrural_and_subtalar_axes_are_reported(real_study):
    ax = _axes(real_study["subjects"])
    html = (real_study["subjects"] / "derivatives" / "footms" / "real-feet" / "report.html").read_text()
    stats = pd.read_csv(real_study["subjects"] / "derivatives" / "footms" / "real-feet" / "axes_stats.csv")
    for joint in ("talocrural", "subtalar"):
        assert f"{joint} transverse" in html or joint in html
        rows = stats[stats["joint"] == joint]
        assert len(rows) == 6 and rows["p"].isna().all() and not rows["significant"].any()  # 3 planes x 2 groups
        assert (rows["n_reference"] == 1).all() and (rows["n_group"] == 1).all()
    for sid in ("sub-R", "sub-L", "sub-BP"):
        sub = ax[ax["subject"] == sid].set_index("joint")
        # subtalar axis (Isman & Inman 1969), left mirrored to a right foot (x anterior, y up, z lateral)
        a = sub.loc["subtalar", ["axis_x", "axis_y", "axis_z"]].to_numpy(float)
        a = a * ([1.0, 1.0, -1.0] if sid == "sub-L" else 1.0)
        a = a * np.sign(a[1])  # the upward end
        a = a / np.linalg.norm(a)
        incl = math.degrees(math.asin(a[1]))
        dev = math.degrees(math.atan2(-a[2], a[0]))  # medial of the long axis, top view
        print(f"{sid} subtalar: {incl:.1f} deg up from the transverse plane, {dev:.1f} deg medial")
        assert 20.5 <= incl <= 68.5 and 4.0 <= dev <= 47.0
        t = sub.loc["talocrural", ["axis_x", "axis_y", "axis_z"]].to_numpy(float)
        t = t * ([1.0, 1.0, -1.0] if sid == "sub-L" else 1.0)
        t = t * np.sign(t[2])  # the lateral end ...
        assert t[0] < 0 and t[1] < 0  # ... is posterior and inferior (Inman 1976)


@pytest.mark.shared
def test_rerun_is_a_no_op(real_study):
    from footms.study.study_file import load_study
    from footms.pipeline.cohort import run_study

    subj = real_study["subjects"]
    files = [p for p in subj.rglob("*") if p.is_file() and "real-feet" not in p.parts]
    before = {p: (p.stat().st_mtime_ns, p.stat().st_size) for p in files}
    tic = time.perf_counter()
    st = load_study(real_study["study"])
    reports, failures = run_study(st)
    seconds = time.perf_counter() - tic
    print(f"rerun: {seconds:.2f} s")
    assert not failures
    for sid, rep in reports.items():
        assert {r.stage: r.status for r in rep.results if r.stage in STAGES} == {s: "unchanged" for s in STAGES}, sid
    after = {p: (p.stat().st_mtime_ns, p.stat().st_size) for p in files}
    assert after == before
    assert set(p for p in subj.rglob("*") if p.is_file() and "real-feet" not in p.parts) == set(files)


def test_one_subject_per_group_is_descriptive():
    """1 vs 1: no test (a group test needs >= 2 per group); 2 vs 2 still tested: exact two-sided
    Mann-Whitney p of fully separated groups is 2 / C(4, 2) = 1/3."""
    from footms.study.stats import compare_groups

    one = pd.DataFrame({"group": ["right", "left"], "quantity": ["q", "q"], "value": [1.0, 3.0]})
    row = compare_groups(one, reference="right", compare=["left"]).iloc[0]
    assert math.isnan(row["p"]) and math.isnan(row["U"]) and not row["significant"]
    assert row["difference"] == pytest.approx(2.0)
    two = pd.DataFrame({"group": ["a", "a", "b", "b"], "quantity": ["q"] * 4, "value": [1.0, 2.0, 3.0, 4.0]})
    assert compare_groups(two, reference="a", compare=["b"]).iloc[0]["p"] == pytest.approx(1 / 3)


GRAVITY_CONFIG = REPO / "configs" / "gravity_real_feet.yaml"


@pytest.mark.shared
def test_gravity_study_on_the_real_right_foot(real_study):
    """configs/gravity_real_feet.yaml reduced to sub-R, two gravity levels, 30 ms of stance and the
    ankle's calibration, on the real-feet study's subjects (its build-foot ... ik outputs are reused:
    the same settings). Checked:
    the earlier stages are not rerun; the stance starts in the IK posture at the heel strike of the
    trial's right force plate (the vertical force rising through 20 N inside the IK range, read here
    from the .mot); the fit lowers the error; the shock table reaches the report; the floor force at
    gravity 1.0 exceeds the one at 0.5 (the same drop, half the weight)."""
    from footms.io.storage import read_storage
    from footms.study.study_file import load_study

    doc = yaml.safe_load(GRAVITY_CONFIG.read_text())
    doc["subjects_dir"] = str(real_study["subjects"])
    doc["config"] = str(REPO / "configs" / "default.yaml")
    doc["shared_data"] = str(SHARED_DATA)
    doc["subjects"] = [s for s in doc["subjects"] if s["id"] == "sub-R"]
    doc["overrides"]["stance"].update(gravity_levels=[1.0, 0.5], duration=0.03, report_interval=0.003,
                                      calibrate_joints=["ankle_angle"])
    study = real_study["study"].with_name("gravity_real_feet.yaml")
    study.write_text(yaml.safe_dump(doc, sort_keys=False))
    load_study(study)  # validates
    from cli.main import main

    res = CliRunner().invoke(main, ["study", str(study)], catch_exceptions=False)
    print(res.output)
    assert res.exit_code == 0, res.output
    for stage in ("build-foot", "attach", "torsion", "scale", "ik"):
        assert f"sub-R {stage}: unchanged" in res.output, stage
    grf = read_storage(PIPELINE / "subject01_walk1_grf.mot")
    t, fy = grf.column("time"), grf.column("ground_force_vy")  # calcn_r's (subject01_walk1_grf.xml)
    rise = np.nonzero((fy[1:] > 20.0) & (fy[:-1] <= 20.0))[0] + 1
    hs = next(t[i] for i in rise if 0.5 <= t[i] <= 2.5 - 0.03)
    d = real_study["subjects"] / "derivatives" / "footms" / "sub-R" / "simulate"
    # the stance starts in the IK posture at that heel strike
    ik = read_storage(d.parent / "ik" / "subject01_walk1_ik.mot")
    ang = pd.read_csv(d / "stance_angles.csv")
    first = ang[ang["gravity_scale"] == 1.0].iloc[0]
    assert first["time"] == 0.0
    for c in ("hip_flexion_r", "knee_angle_r", "ankle_angle_r", "subtalar_angle_r"):
        assert first[c] == pytest.approx(np.interp(hs, ik.column("time"), ik.column(c)), abs=1e-4), c  # deg
    cal = pd.read_csv(d / "stance_calibration.csv").set_index("item")
    assert cal.loc["rms_deg.ankle_angle_r", "fitted"] < cal.loc["rms_deg.ankle_angle_r", "initial"]  # deg
    assert "rms_deg.knee_angle_r" not in cal.index  # only the ankle is fitted here
    shock = pd.read_csv(d / "stance_shock_transmission.csv")
    assert list(shock["gravity_scale"]) == [1.0, 0.5]
    assert shock["floor_peak_N"].iloc[0] > shock["floor_peak_N"].iloc[1] > 0
    html = (real_study["subjects"] / "derivatives" / "footms" / "gravity-real-feet" / "report.html").read_text()
    assert "Forward simulation under scaled gravity" in html and "gravity_shock_transmission.png" in html
