"""Pipeline and study configs: the default file, validation errors that name the key and the file."""
from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from footms.study.config import STUDY_SCHEMA, FootmsConfigError, default_config_text, defaults, load_config, validate
from footms.study.study_file import load_study

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"


def test_default_yaml_is_the_schema():
    text = (CONFIGS / "default.yaml").read_text(encoding="utf-8")
    assert text == default_config_text(), "configs/default.yaml is stale: regenerate it with default_config_text()"
    assert yaml.safe_load(text) == defaults()
    cfg = load_config(CONFIGS / "default.yaml")
    assert cfg.data == defaults()
    # thesis values
    assert cfg.section("build_foot")["foot_mass_fraction"] == 0.014
    assert cfg.section("build_foot")["toes_volume_ratio"] == 3.17
    assert cfg.section("id")["grf_cutoff_hz"] == 6.0
    assert cfg.section("gait")["trials"] == 3
    assert cfg.section("moment-arms")["joints"] == ["talocrural", "subtalar", "chopart"]
    assert cfg.section("so")["locked_coordinates"] == ["*chopart*", "*lisfranc*", "mtp_*"]


def test_every_option_is_commented():
    from footms.study.config import PIPELINE_SCHEMA, Opt

    text = " ".join(line.split("#", 1)[1].strip() for line in default_config_text().splitlines() if "#" in line)

    def walk(schema, prefix=""):
        for k, v in schema.items():
            if k == "_help":
                continue
            if isinstance(v, dict):
                assert v.get("_help"), f"section {prefix}{k} has no comment"
                yield from walk(v, f"{prefix}{k}.")
            else:
                yield f"{prefix}{k}", v

    for key, opt in walk(PIPELINE_SCHEMA):
        assert isinstance(opt, Opt) and opt.help, f"{key} has no help text"
        assert " ".join(opt.help.split()) in text, f"{key}: its help is not in default.yaml"


def test_study_configs_validate():
    for name in ("study.yaml", "demo_study.yaml"):
        data = yaml.safe_load((CONFIGS / name).read_text(encoding="utf-8"))
        validate(data, STUDY_SCHEMA, name, CONFIGS)  # also checks that `config:` exists


def _write(tmp_path, name, doc) -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(doc), encoding="utf-8")
    return p


def test_unknown_key_suggests_the_close_one(tmp_path):
    p = _write(tmp_path, "cfg.yaml", {"build_foot": {"foot_mass_fractoin": 0.012}, "momnet_arms": {}})
    with pytest.raises(FootmsConfigError) as e:
        load_config(p)
    msg = str(e.value)
    assert str(p) in msg
    assert "build_foot.foot_mass_fractoin: unknown key (did you mean 'foot_mass_fraction'?)" in msg
    assert "momnet_arms: unknown key (did you mean 'moment_arms'?)" in msg
    assert "2 problem(s)" in msg


def test_wrong_types_and_ranges_name_the_key(tmp_path):
    p = _write(tmp_path, "cfg.yaml", {
        "moment_arms": {"points": "many", "joints": ["subtalar", "knee"]},
        "build_foot": {"inertia": "meshy", "png": "yes", "foot_mass_fraction": 2.0},
        "ik": {"time_range": [2.0, 1.0]},
        "stages": "build-foot",
    })
    with pytest.raises(FootmsConfigError) as e:
        load_config(p)
    msg = str(e.value)
    assert "moment_arms.points: expected an integer, got a string 'many'" in msg
    assert "moment_arms.joints[1]: 'knee' is not one of" in msg
    assert "build_foot.inertia: 'meshy' is not one of auto, geometric, mesh (did you mean 'mesh'?)" in msg
    assert "build_foot.png: expected true or false" in msg
    assert "build_foot.foot_mass_fraction: 2.0 is above the maximum 0.2" in msg
    assert "ik.time_range: end 1.0 is before start 2.0" in msg
    assert "stages: expected a list" in msg


def test_overrides_merge_and_validate(tmp_path):
    p = _write(tmp_path, "cfg.yaml", {"moment_arms": {"points": 20}})
    cfg = load_config(p, overrides={"moment_arms": {"png": False}})
    ma = cfg.section("moment_arms")
    assert ma["points"] == 20 and ma["png"] is False and ma["muscles"] == defaults()["moment_arms"]["muscles"]
    with pytest.raises(FootmsConfigError, match=r"(?s)my overrides: .*axes.jonts: unknown key \(did you mean 'joints'\?\)"):
        load_config(p, overrides={"axes": {"jonts": []}}, overrides_source="my overrides")


def test_not_yaml_and_missing_file(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("build_foot: [unclosed\n", encoding="utf-8")
    with pytest.raises(FootmsConfigError, match="bad.yaml: not valid YAML"):
        load_config(bad)
    with pytest.raises(FootmsConfigError, match="nope.yaml: pipeline config not found"):
        load_config(tmp_path / "nope.yaml")


def test_study_errors_name_key_and_file(tmp_path):
    cohort = tmp_path / "cohort"
    (cohort / "sub-01").mkdir(parents=True)
    (cohort / "sub-01" / "subject.yaml").write_text("id: sub-01\n", encoding="utf-8")
    p = _write(tmp_path, "study.yaml", {
        "name": "t", "subjects_dir": "cohort", "config": "missing.yaml",
        "subjects": ["sub-01", "sub-02", {"id": "sub-01", "grup": "x"}],
        "statistcs": {},
        "overrides": {"build_foot": {"inertia": 3}},
    })
    with pytest.raises(FootmsConfigError) as e:
        load_study(p, generate=False)
    msg = str(e.value)
    assert str(p) in msg
    assert "config: file not found:" in msg and "missing.yaml" in msg
    assert "statistcs: unknown key (did you mean 'statistics'?)" in msg
    # fix the top-level problems: now the subjects are checked
    p = _write(tmp_path, "study.yaml", {
        "name": "t", "subjects_dir": "cohort",
        "subjects": ["sub-01", "sub-02", {"id": "sub-01", "grup": "x"}],
        "overrides": {"build_foot": {"inertia": 3}},
    })
    with pytest.raises(FootmsConfigError) as e:
        load_study(p, generate=False)
    msg = str(e.value)
    assert f"subjects[1]: subject folder {cohort / 'sub-02'} has no subject.yaml" in msg
    assert "subjects[2].grup: unknown key (did you mean 'group'?)" in msg
    assert "subjects[2]: subject sub-01 listed twice" in msg
    assert "overrides: 1 problem(s)" in msg and "build_foot.inertia: 3 is not one of" in msg
    p = _write(tmp_path, "study2.yaml", {"subjects_dir": "elsewhere"})
    with pytest.raises(FootmsConfigError, match="subjects_dir: folder not found: .*elsewhere"):
        load_study(p, generate=False)


def test_study_precedence(tmp_path):
    cohort = tmp_path / "c"
    (cohort / "sub-01").mkdir(parents=True)
    (cohort / "sub-01" / "subject.yaml").write_text("id: sub-01\n", encoding="utf-8")
    cfg = _write(tmp_path, "pipe.yaml", {"moment_arms": {"points": 30, "png": False}})
    p = _write(tmp_path, "s.yaml", {
        "subjects_dir": "c", "config": "pipe.yaml", "stages": ["build-foot", "axes"],
        "overrides": {"moment_arms": {"points": 40}},
        "subjects": [{"id": "sub-01", "overrides": {"moment_arms": {"points": 60}}}],
    })
    st = load_study(p, generate=False)
    assert st.name == "s" and st.config_path == cfg.resolve()
    assert st.pipeline_config().section("moment_arms")["points"] == 40
    c1 = st.pipeline_config(st.subjects[0])
    assert c1.section("moment_arms")["points"] == 60 and c1.section("moment_arms")["png"] is False
    assert c1.stages == ["build-foot", "axes"]
