"""`footms run` / `footms study`: reruns are no-ops, a changed setting reruns that stage and its
dependents only, failures keep earlier outputs, the cohort makefile reruns only what changed."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from cli.main import main
from footms.datasets import demo
from footms.study.study_file import load_study
from footms.pipeline.makefile import write_study_makefile
from footms.pipeline.runner import StageFailed, run_subject
from footms.util.paths import relative_path

FAST = {"stages": ["build-foot", "axes"], "build_foot": {"png": False}, "axes": {"png": False}}


@pytest.fixture()
def cohort(tmp_path):
    specs = [demo.default_cohort()[0], demo.default_cohort()[4]]  # one control, one varus
    paths = demo.make_demo_cohort(tmp_path / "cohort", specs)
    return tmp_path / "cohort", paths


def _mtimes(folder: Path) -> dict[str, int]:
    return {p.relative_to(folder).as_posix(): p.stat().st_mtime_ns for p in sorted(folder.rglob("*")) if p.is_file()}


def _cfg(tmp_path, doc, name="cfg.yaml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(doc), encoding="utf-8")
    return p


def test_rerun_is_a_noop_and_a_setting_reruns_its_stage_and_after(cohort, tmp_path):
    folder, (sub, _) = cohort
    cfg = _cfg(tmp_path, FAST)
    r1 = run_subject(sub, cfg)
    assert r1.ran == ["build-foot", "axes"]
    deriv = folder / "derivatives" / "footms" / "sub-01"
    prov = json.loads((deriv / "foot" / "provenance.json").read_text())
    assert prov["stage"] == "build-foot" and prov["environment"]["footms"]
    # paths inside the cohort are given relative to the stage folder (a moved cohort writes the same record)
    assert relative_path(sub / "landmarks.yaml", deriv / "foot") in prov["inputs"] and "foot.yaml" in prov["outputs"]
    assert prov["config"]["build_foot"]["png"] is False
    before = _mtimes(deriv)

    r2 = run_subject(sub, cfg)
    assert r2.ran == []
    assert {r.stage: r.status for r in r2.results}["build-foot"] == "unchanged"
    assert _mtimes(deriv) == before, "a rerun must not touch any output"

    # a setting of the last stage: only that stage reruns
    cfg2 = _cfg(tmp_path, {**FAST, "axes": {"png": True}}, "cfg2.yaml")  # axes: the last stage here
    r3 = run_subject(sub, cfg2)
    assert r3.ran == ["axes"]
    after = _mtimes(deriv)
    assert all(after[k] == before[k] for k in before if k.startswith("foot/"))
    assert "axes/axes.png" in after

    # a setting of the first stage: it and the stage that uses it rerun
    cfg3 = _cfg(tmp_path, {**FAST, "axes": {"png": True}, "build_foot": {"png": False, "toes_length_ratio": 1.5}},
                "cfg3.yaml")
    assert run_subject(sub, cfg3).ran == ["build-foot", "axes"]
    assert run_subject(sub, cfg3).ran == []

    # touching an input without changing it is not a change; changing its content is
    lm = sub / "landmarks.yaml"
    os.utime(lm, None)
    assert run_subject(sub, cfg3).ran == []
    lm.write_text(lm.read_text() + "# edited\n")
    assert run_subject(sub, cfg3).ran == ["build-foot", "axes"]

    # an output deleted by hand is rebuilt
    (deriv / "axes" / "axes.csv").unlink()
    assert run_subject(sub, cfg3).ran == ["axes"]
    # --until and --force
    assert run_subject(sub, cfg3, until="build-foot", force=True).ran == ["build-foot"]


def test_failed_stage_keeps_earlier_outputs_and_names_the_input(cohort, tmp_path):
    folder, (sub, _) = cohort
    cfg = _cfg(tmp_path, FAST)
    run_subject(sub, cfg)
    deriv = folder / "derivatives" / "footms" / "sub-01"
    before = {p: p.read_bytes() for p in deriv.rglob("*") if p.is_file()}
    lm = sub / "landmarks.yaml"
    data = yaml.safe_load(lm.read_text())
    del data["talar_neck_superior"]
    lm.write_text(yaml.safe_dump(data))
    with pytest.raises(StageFailed) as e:
        run_subject(sub, cfg)
    msg = str(e.value)
    assert e.value.stage == "build-foot"
    assert "talar_neck_superior" in msg and str(lm) in msg
    assert "kept" in msg and "later stages not run" in msg
    after = {p: p.read_bytes() for p in deriv.rglob("*") if p.is_file()}
    assert after == before, "the failed stage must leave every output as it was"
    assert not [p for p in deriv.iterdir() if ".tmp-" in p.name], "no temporary folder left"
    rep = run_subject(sub, cfg, raise_on_failure=False)
    status = {r.stage: r.status for r in rep.results}
    assert status["build-foot"] == "failed" and status["axes"] == "blocked"
    # the CLI says the same and exits 1
    r = CliRunner().invoke(main, ["run", str(sub), "--config", str(cfg)])
    assert r.exit_code == 1 and "talar_neck_superior" in r.output


def test_run_cli_and_study_report(cohort, tmp_path):
    folder, (sub, sub2) = cohort
    runner = CliRunner()
    r = runner.invoke(main, ["run", str(sub), "--until", "build-foot", "-q"])
    assert r.exit_code == 0, r.output
    assert "build-foot   ran" in r.output and "not run here: attach" in r.output
    r = runner.invoke(main, ["run", str(sub), "--until", "build-foot", "-q"])
    assert "build-foot   unchanged" in r.output

    study = folder / "study.yaml"
    doc = yaml.safe_load(study.read_text())
    doc["overrides"] = FAST
    study.write_text(yaml.safe_dump(doc))
    r = runner.invoke(main, ["study", str(study), "-q"])
    assert r.exit_code == 0, r.output
    report = folder / "derivatives" / "footms" / "demo" / "report.html"
    assert f"report: {report}" in r.output
    html = report.read_text()
    assert "subtalar" in html and "data:image/png;base64," in html and "Mann-Whitney" in html
    assert "<script" not in html and "src=\"http" not in html  # self-contained
    stats = (folder / "derivatives" / "footms" / "demo" / "axes_stats.csv").read_text()
    assert "subtalar frontal" in stats


@pytest.mark.skipif(shutil.which("make") is None, reason="needs GNU make")
def test_cohort_makefile_reruns_only_what_changed(cohort, tmp_path):
    folder, (sub, sub2) = cohort
    study = folder / "study.yaml"
    doc = yaml.safe_load(study.read_text())
    doc["overrides"] = FAST
    doc["stages"] = ["build-foot"]
    study.write_text(yaml.safe_dump(doc))
    mk = write_study_makefile(load_study(study))
    assert mk == folder / "derivatives" / "footms" / "demo" / "subjects.mk"
    text = mk.read_text()
    assert "sub-01.stamp" in text and "sub-05.stamp" in text and str(sub / "landmarks.yaml") in text
    footms = Path(sys.executable).with_name("footms")
    make = ["make", "--no-print-directory", "-f", str(mk), f"FOOTMS={footms}", "cohort"]
    p = subprocess.run(make + ["-j2"], capture_output=True, text=True, timeout=1800)  # hang guard only
    assert p.returncode == 0, p.stdout + p.stderr
    assert (folder / "derivatives" / "footms" / "sub-05" / "foot" / "foot.yaml").is_file()
    p = subprocess.run(make, capture_output=True, text=True, timeout=1800)  # hang guard only
    assert "Nothing to be done" in p.stdout and "footms run" not in p.stdout
    # change one subject's landmarks: only that subject reruns
    lm = sub2 / "landmarks.yaml"
    lm.write_text(lm.read_text() + "# edited\n")
    p = subprocess.run(make, capture_output=True, text=True, timeout=1800)  # hang guard only
    assert p.returncode == 0, p.stdout + p.stderr
    assert str(sub2) in p.stdout and f"run {sub} " not in p.stdout


def test_whole_pipeline_and_a_change_in_the_middle(cohort, tmp_path):
    """Every stage on a varus foot; changing the torsion reruns torsion and what uses it only."""
    folder, (_, sub) = cohort
    over = {"attach": {"max_registration_residual_mm": 30.0}, "gait": {"trials": 1},
            "build_foot": {"png": False}, "axes": {"png": False}, "moment_arms": {"png": False, "points": 11},
            "so": {"png": False}}
    cfg = _cfg(tmp_path, over)
    r1 = run_subject(sub, cfg)
    assert r1.ran == ["build-foot", "attach", "torsion", "axes", "export", "moment-arms", "scale", "ik", "pgrf",
                      "id", "so"], r1.table()
    deriv = folder / "derivatives" / "footms" / "sub-05"
    for f in ("attach/sub-05_attached.osim", "torsion/sub-05_torsion.osim", "axes/axes.csv",
              "moment-arms/moment_arms_summary.csv", "scale/sub-05_scaled.osim", "ik/walk1_ik.mot",
              "ik/ik_stride_mean.csv", "id/walk1_id.sto", "id/id_stride_mean.csv", "so/so_stride_mean.csv",
              "export/sub-05.osim", "pgrf/walk1_pgrf.xml", "pgrf/walk1_pgrf.mot"):
        assert (deriv / f).is_file(), f
    before = _mtimes(deriv)
    assert run_subject(sub, cfg).ran == []
    assert _mtimes(deriv) == before
    cfg2 = _cfg(tmp_path, {**over, "torsion": {"angle_deg": -10.0}}, "cfg2.yaml")
    r3 = run_subject(sub, cfg2)
    assert r3.ran == ["torsion", "axes", "export", "moment-arms", "scale", "ik", "pgrf", "id", "so"], r3.table()
    after = _mtimes(deriv)
    assert all(after[k] == before[k] for k in before if k.startswith(("foot/", "attach/")))
    # a setting of ik: ik and the stages using it (id, so) only
    cfg3 = _cfg(tmp_path, {**over, "torsion": {"angle_deg": -10.0}, "ik": {"gap_fill": {"max_frames": 3}}},
                "cfg3.yaml")
    assert run_subject(sub, cfg3).ran == ["ik", "pgrf", "id", "so"]
    # a setting of pgrf: pgrf and the stages using its loads (id, so) only; id and so record it as upstream
    before = _mtimes(deriv)
    cfg4 = _cfg(tmp_path, {**over, "torsion": {"angle_deg": -10.0}, "ik": {"gap_fill": {"max_frames": 3}},
                           "pgrf": {"threshold_n": 30.0}}, "cfg4.yaml")
    assert run_subject(sub, cfg4).ran == ["pgrf", "id", "so"]
    after = _mtimes(deriv)
    assert all(after[k] == before[k] for k in before if not k.startswith(("pgrf/", "id/", "so/")))
    for stage in ("id", "so"):
        prov = json.loads((deriv / stage / "provenance.json").read_text())
        assert "pgrf" in prov["upstream"], stage
        assert "../pgrf/walk1_pgrf.xml" in prov["inputs"], stage
    # without the pgrf stage id and so apply the trial's GRF again (and rerun)
    cfg5 = _cfg(tmp_path, {**over, "torsion": {"angle_deg": -10.0}, "ik": {"gap_fill": {"max_frames": 3}},
                           "pgrf": {"method": "none"}}, "cfg5.yaml")
    r5 = run_subject(sub, cfg5)
    assert r5.ran == ["id", "so"], r5.table()
    prov = json.loads((deriv / "id" / "provenance.json").read_text())
    assert "pgrf" not in prov["upstream"] and relative_path(sub / "walk1_grf.xml", deriv / "id") in prov["inputs"]


def test_force_plate_events_are_the_known_heel_strikes(cohort):
    """gait.events: force_plate takes the strides from the scanned foot's plate contacts: on the demo's
    trials they are the generator's known heel strikes (demo_truth.yaml), delayed only by the rise of
    the force to the 20 N threshold (~2 ms) and the 500 Hz sampling."""
    import yaml as _yaml

    from footms.study.config import load_config
    from footms.pipeline.context import StageContext
    from footms.pipeline.strides import first_stride, plate_strikes
    from footms.subject import load_subject

    root = cohort[0]
    sub = root / "sub-01"
    known = {k: v["heel_strikes_s"] for k, v in
             _yaml.safe_load((sub / "demo_truth.yaml").read_text())["walking"].items()}
    cfg = load_config(None, {"gait": {"events": "force_plate"}})
    ctx = StageContext(load_subject(sub.resolve()), cfg)
    wts = ctx.walking_trials()
    assert wts
    for wt in wts:
        hs = plate_strikes(ctx, wt)
        ref = np.asarray(known[wt.stem])
        assert hs is not None and hs.shape == ref.shape
        assert np.all(hs >= ref - 1e-9) and np.all(hs - ref < 0.006), (wt.stem, hs, ref)
        st = first_stride(ctx, None, wt=wt)
        assert st == pytest.approx((hs[0], hs[1]))
