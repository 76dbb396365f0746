"""configs/gm26_study.yaml in a reduced form: the real right foot (sub-R) as the 26-bone gm26 foot
through build-foot, attach, scale and ik (one stance of subject01's walking trial) and the study report.

Independent facts used: seed 000's linear rhythms (DIP = 2.2 x PIP, MTP2-4 between MTP1 and MTP5,
talonavicular = 2 x TMT1 flexion), which the written .mot must obey (analytic); RoM relative to heel
strike starts at 0 at heel strike and a subject's RoM is max - min of its mean curve (the seed's
definitions, computed here by hand from the stage's table).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from click.testing import CliRunner

from conftest import GEOMETRY, PIPELINE, REPO, SHARED_DATA, need_shared

CONFIG = REPO / "configs" / "gm26_study.yaml"
pytestmark = pytest.mark.shared


def _reduced(tmp: Path) -> Path:
    doc = yaml.safe_load(CONFIG.read_text())
    doc["subjects_dir"] = str(tmp / "subjects")
    doc["config"] = str(REPO / "configs" / "default.yaml")
    doc["shared_data"] = str(SHARED_DATA)
    doc["subjects"] = [{"id": "sub-R", "group": "right"}]
    doc["groups"] = {"reference": "right"}
    doc["stages"] = ["build-foot", "attach", "scale", "ik"]
    doc["overrides"]["ik"]["time_range"] = [1.3, 1.9]  # one right stance: heel strike 1.35 s, toe off 1.83 s
    p = tmp / "gm26_study.yaml"
    p.write_text(yaml.safe_dump(doc, sort_keys=False))
    return p


def test_config_validates():
    from footms.study.config import STUDY_SCHEMA, validate

    data = yaml.safe_load(CONFIG.read_text())
    validate(data, STUDY_SCHEMA, CONFIG.name, CONFIG.parent)
    assert data["overrides"]["build_foot"]["model"] == "gm26" and "ik" in data["stages"]


def test_reduced_study_runs_the_gm26_foot_end_to_end(tmp_path):
    need_shared(GEOMETRY)
    need_shared(PIPELINE)
    from cli.main import main
    from footms.io.storage import read_storage

    res = CliRunner().invoke(main, ["study", str(_reduced(tmp_path))])
    assert res.exit_code == 0, res.output
    assert "gm26 rhythms, inter-tarsal contact penalty active in" in res.output and "1 stance curve(s)" in res.output
    d = tmp_path / "subjects" / "derivatives" / "footms"
    ik = d / "sub-R" / "ik"
    mot = read_storage(ik / "subject01_walk1_ik.mot")
    c = {n: np.asarray(mot.column(n)) for n in mot.columns if n.endswith("_r")}
    assert np.ptp(c["ankle_angle_r"]) > 5.0  # deg: the foot moved
    for k in range(2, 6):
        assert np.allclose(c[f"dip{k}_flex_r"], 2.2 * c[f"pip{k}_flex_r"], atol=1e-6)
    for k, f in zip((2, 3, 4), (0.25, 0.5, 0.75)):
        assert np.allclose(c[f"mtp{k}_flex_r"], c["mtp1_flex_r"] - f * (c["mtp1_flex_r"] - c["mtp5_flex_r"]), atol=1e-6)
    assert np.allclose(c["talonavicular_flex_r"], 2 * c["tmt1_flex_r"], atol=1e-6)
    curves = pd.read_csv(ik / "gm26_rom_stance.csv")
    assert len(curves) == 201 and curves["stance_pct"].iloc[-1] == 100.0 and curves["trials"].iloc[0] == 1
    deg = [k for k in curves.columns if k.endswith("_deg")]
    assert len(deg) == 43 and np.allclose(curves[deg].iloc[0], 0.0)
    table = pd.read_csv(d / "gm26" / "gm26_rom.csv").set_index("coordinate")
    for k in ("ankle_angle", "subtalar_angle", "tmt1_flex"):
        col = curves[f"{k}_r_deg"]
        assert table.loc[k, "mean_rom"] == pytest.approx(col.max() - col.min(), abs=1e-6)
        assert table.loc[k, "max_angle"] == pytest.approx(col.max(), abs=1e-6)
    assert table["subjects"].eq(1).all() and table["cov25"].isna().all()  # COV25 needs >= 2 subjects
    html = (d / "gm26" / "report.html").read_text()
    assert "gm26 foot: range of motion over stance" in html and (d / "gm26" / "figures" / "gm26_rom.png").is_file()
