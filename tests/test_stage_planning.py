"""The runner plans stages from what a subject has (issue 22 items 2-4).

Independent facts used:

* a subject without trials and without shank bones has nothing to measure a tibial torsion on: the
  torsion stage is skipped with one line and the axes come from the attached model (the same axes
  the attach stage's model gives, so torsion did not touch it);
* the tibial torsion measured on the bones is the twist a synthetic tibia and fibula were built
  with (tests/test_shank.py's leg: posterior condylar axis vs bimalleolar axis, external negative),
  whatever the foot; its tibia length lies between the plateau-to-malleoli distances of that
  construction (360-375 mm);
* an axis angle in another reference frame is the same axis rotated: a_scan = S R_model^T a_model
  with the model frame's rows (scan coordinates) from foot.yaml and S the LPS scan axes written out
  by hand, plain linear algebra.
"""
from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from click.testing import CliRunner

import test_shank

BASE = {"attach": {"max_registration_residual_mm": 30.0}, "build_foot": {"png": False},
        "axes": {"png": False}, "moment_arms": {"png": False, "points": 5}}


def _subject(tmp: Path, trials: bool) -> Path:
    from footms.datasets import demo

    (sub,) = demo.make_demo_cohort(tmp / "cohort", [demo.default_cohort()[0]])
    if not trials:
        y = yaml.safe_load((sub / "subject.yaml").read_text())
        y.pop("trials", None)
        (sub / "subject.yaml").write_text(yaml.safe_dump(y, sort_keys=False))
    return sub


def _config(tmp: Path, extra: dict, name: str = "cfg.yaml") -> Path:
    from footms.study.config import deep_merge

    p = tmp / name
    p.write_text(yaml.safe_dump(deep_merge(BASE, extra)))
    return p


@pytest.fixture(scope="module")
def bare(tmp_path_factory):
    """A demo subject with meshes and landmarks only: `footms run --until axes`."""
    from cli.main import main

    tmp = tmp_path_factory.mktemp("bare")
    sub = _subject(tmp, trials=False)
    cfg = _config(tmp, {})
    res = CliRunner().invoke(main, ["run", str(sub), "--config", str(cfg), "--until", "axes"])
    return {"sub": sub, "tmp": tmp, "cfg": cfg, "result": res}


def test_until_axes_without_trials_skips_torsion_once(bare):
    res = bare["result"]
    print(res.output)
    assert res.exit_code == 0, res.output
    rows = {ln.split()[0]: ln for ln in res.output.splitlines() if ln.startswith("  ") and len(ln.split()) > 1}
    assert rows["build-foot"].split()[1] == "ran" and rows["attach"].split()[1] == "ran"
    assert rows["torsion"].split()[1] == "not-applicable"
    assert rows["axes"].split()[1] == "ran" and "of the attach model" in rows["axes"]
    assert res.output.count("no static trial and no tibia/fibula meshes") == 1
    deriv = bare["sub"].parent / "derivatives" / "footms" / bare["sub"].name
    assert not (deriv / "torsion").exists()
    axes = pd.read_csv(deriv / "axes" / "axes.csv")
    assert set(axes["joint"]) == {"talocrural", "subtalar", "chopart", "lisfranc", "mtp"}
    assert set(axes["frame"]) == {"model"}


def test_axes_frame_from_the_config_rotates_the_axes(bare):
    from footms.foot.angles import foot_frames
    from footms.pipeline.runner import run_subject

    cfg = _config(bare["tmp"], {"axes": {"frame": "scan", "scan_orientation": "LPS"}}, "scan.yaml")
    deriv = bare["sub"].parent / "derivatives" / "footms" / bare["sub"].name
    model_axes = pd.read_csv(deriv / "axes" / "axes.csv")
    rep = run_subject(bare["sub"], cfg, until="axes")
    assert [r.status for r in rep.results[:4]] == ["unchanged", "unchanged", "not-applicable", "ran"]
    foot_axes = pd.read_csv(deriv / "axes" / "axes.csv")
    assert set(foot_axes["frame"]) == {"scan"}
    fr = foot_frames(rep.results[0].folder / "foot.yaml")
    # LPS: scan +x = patient left, +y = posterior, +z = superior; the angle frame of a right foot is
    # x anterior, y superior, z right, so its rows in scan coordinates are:
    S = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]])
    R = S @ np.asarray(fr["model"]).T
    assert not np.allclose(R, np.eye(3), atol=1e-2)  # the demo scan is yawed: the frames differ
    for (_, a), (_, b) in zip(model_axes.iterrows(), foot_axes.iterrows()):
        va, vb = (np.array([r[f"axis_{c}"] for c in "xyz"]) for r in (a, b))
        assert abs(abs(float((R @ va) @ vb)) - 1.0) < 1e-9, a["joint"]


def test_torsion_source_static_without_a_static_trial_fails_naming_the_fix(bare):
    from footms.pipeline.runner import StageFailed, run_subject

    cfg = _config(bare["tmp"], {"torsion": {"source": "static"}}, "static.yaml")
    with pytest.raises(StageFailed) as err:
        run_subject(bare["sub"], cfg, until="torsion")
    assert "no static trial" in str(err.value) and "Fix" in str(err.value)


def _add_leg(sub: Path, twist: float) -> None:
    """The synthetic right leg of tests/test_shank.py (known twist) over the demo foot's ankle (mm STL)."""
    from footms.foot.build import build_subject_foot
    from footms.subject import load_subject

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        foot = build_subject_foot(load_subject(sub))
    R = np.asarray(foot.frame.rotation, float)  # rows: model x (anterior), y (up), z (right) in the scan
    M = np.column_stack([R[2], R[0], R[1]])  # leg x lateral (right foot), y anterior, z up
    origin = np.asarray(foot.joints["talocrural"].jrc_scan, float) + 0.012 * R[1]
    y = yaml.safe_load((sub / "subject.yaml").read_text())
    for name, mesh in zip(("tibia", "fibula"), test_shank._twisted_leg(twist)):
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = M, origin
        mesh.apply_transform(T)
        mesh.apply_scale(1e3)  # the demo meshes are in mm
        mesh.export(sub / f"{name}.stl")
        y["bones"][name] = f"{name}.stl"
    (sub / "subject.yaml").write_text(yaml.safe_dump(y, sort_keys=False))


def test_torsion_and_tibia_length_from_the_bones(tmp_path):
    from footms.pipeline.runner import run_subject

    twist = 25.0
    sub = _subject(tmp_path, trials=True)
    _add_leg(sub, twist)
    cfg = _config(tmp_path, {"torsion": {"source": "bones"},
                             "stages": ["build-foot", "attach", "torsion", "moment-arms"]})
    rep = run_subject(sub, cfg)
    print(rep.table())
    assert rep.ran == ["build-foot", "attach", "torsion", "moment-arms"]
    t = yaml.safe_load((rep.derivatives / "torsion" / "torsion.yaml").read_text())
    assert t["measured_torsion_deg"] == pytest.approx(-twist, abs=1.0)
    assert "measured on the bones" in t["applied_how"]
    assert t["applied_torsion_deg"] == pytest.approx(t["measured_torsion_deg"] - t["generic_offset_deg"])
    assert t["static_markers"] is None  # the static trial (there) was not used
    ma = next(r for r in rep.results if r.stage == "moment-arms")
    assert "tibia mesh" in ma.message
    L = float(ma.message.split("tibia length ")[1].split(" mm")[0])
    assert 360.0 < L < 375.0


def test_axes_choice_in_the_config_reaches_the_build(tmp_path):
    """`axes.talocrural: morphological` in the pipeline config: the built talocrural axis is the line of
    the landmark file's morph_tc_* points (put there by hand: a known line); `functional` without
    kinematics stops naming `axes.functional`."""
    from footms.io.errors import FootmsInputError
    from footms.pipeline.runner import run_subject

    sub = _subject(tmp_path, trials=False)
    lm = yaml.safe_load((sub / "landmarks.yaml").read_text())
    a, b = np.array(lm["tc_medial"], float), np.array(lm["tc_lateral"], float)
    up = np.cross(b - a, np.array(lm["talar_neck_superior"], float) - a)
    tilt = 0.25 * np.linalg.norm(b - a) * up / np.linalg.norm(up)  # about 14 deg off the landmark axis
    lm["morph_tc_medial"], lm["morph_tc_lateral"] = (a + tilt).tolist(), (b - tilt).tolist()
    (sub / "landmarks.yaml").write_text(yaml.safe_dump(lm))
    plain = run_subject(sub, _config(tmp_path, {"stages": ["build-foot"]}, "plain.yaml"))
    assert plain.ran == ["build-foot"]
    cfg = _config(tmp_path, {"axes": {"talocrural": "morphological"}, "stages": ["build-foot"]})
    rep = run_subject(sub, cfg)
    assert rep.ran == ["build-foot"]  # the choice is part of the stage's key: rebuilt, not "unchanged"
    foot = yaml.safe_load((rep.results[0].folder / "foot.yaml").read_text())
    axis = np.asarray(foot["joints"]["talocrural"]["axis_scan"], float)
    want = (b - tilt) - (a + tilt)
    assert abs(abs(axis @ want) / np.linalg.norm(want) - 1.0) < 1e-9
    assert abs(abs(axis @ (b - a)) / np.linalg.norm(b - a) - 1.0) > 1e-3  # not the landmark axis
    with pytest.raises(FootmsInputError, match="axes.functional"):
        run_subject(sub, _config(tmp_path, {"axes": {"subtalar": "functional"}, "stages": ["build-foot"]}, "f.yaml"))


def test_one_stage_runs_on_the_outputs_of_earlier_runs_when_they_are_current(tmp_path):
    """`footms run SUB --stage axes` after a run up to axes: the earlier stages are not run but
    checked (same inputs, settings and upstream as their provenance records), so axes runs on their
    outputs; after a change of attach's settings attach is out of date and axes is blocked, naming
    attach, and nothing is written."""
    from cli.main import main

    sub = _subject(tmp_path, trials=False)
    cfg = _config(tmp_path, {})
    first = CliRunner().invoke(main, ["run", str(sub), "--config", str(cfg), "--until", "axes"])
    assert first.exit_code == 0, first.output
    deriv = sub.parent / "derivatives" / "footms" / sub.name
    before = {p: p.stat().st_mtime_ns for p in (deriv / "attach").rglob("*") if p.is_file()}

    again = CliRunner().invoke(main, ["run", str(sub), "--config", str(cfg), "--stage", "axes", "--force"])
    assert again.exit_code == 0, again.output
    rows = {ln.split()[0]: ln for ln in again.output.splitlines() if ln.startswith("  ") and len(ln.split()) > 1}
    assert rows["axes"].split()[1] == "ran", again.output
    assert "(up to date)" in rows["build-foot"] and "(up to date)" in rows["attach"]
    assert "(not applicable)" in rows["torsion"]
    assert {p: p.stat().st_mtime_ns for p in (deriv / "attach").rglob("*") if p.is_file()} == before

    changed = _config(tmp_path, {"attach": {"max_registration_residual_mm": 31.0}}, "changed.yaml")
    stale = CliRunner().invoke(main, ["run", str(sub), "--config", str(changed), "--stage", "axes"])
    rows = {ln.split()[0]: ln for ln in stale.output.splitlines() if ln.startswith("  ") and len(ln.split()) > 1}
    assert "(out of date)" in rows["attach"] and "(up to date)" in rows["build-foot"], stale.output
    assert rows["axes"].split()[1] == "blocked" and "not in this run and not up to date" in rows["axes"]
    assert "attach" in rows["axes"].split("needs", 1)[1]
    assert {p: p.stat().st_mtime_ns for p in (deriv / "attach").rglob("*") if p.is_file()} == before
