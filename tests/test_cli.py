"""The command line: every stage listed, version, and the moment-arm sweep."""
from __future__ import annotations

import importlib

import numpy as np
import pandas as pd
from click.testing import CliRunner

import footms
from cli.main import COMMANDS, main


def test_every_stage_module_exists_and_is_listed():
    runner = CliRunner()
    res = runner.invoke(main, ["--help"])
    assert res.exit_code == 0, res.output
    for module, attr in COMMANDS:
        cmd = getattr(importlib.import_module(module), attr)  # fails if a stage is missing
        assert cmd.name in res.output


def test_version():
    res = CliRunner().invoke(main, ["--version"])
    assert res.exit_code == 0 and footms.__version__ in res.output


def test_model_info_embedded():
    res = CliRunner().invoke(main, ["model", "info"])
    assert res.exit_code == 0, res.output
    assert "coordinates (23)" in res.output and "muscles (92)" in res.output


def test_moment_arms_sweep_matches_length_derivative(tmp_path):
    out = tmp_path / "ma"
    res = CliRunner().invoke(main, ["moment-arms", "gait2392", "-c", "ankle_angle_r", "-n", "201",
                                    "-m", "soleus_r,tib_ant_r", "--out", str(out)])
    assert res.exit_code == 0, res.output
    table = pd.read_csv(out / "moment_arms_ankle_angle_r.csv")
    assert list(table.columns) == ["muscle", "coordinate", "angle_deg", "length_m", "moment_arm_m"]
    assert (out / "moment_arms_ankle_angle_r.png").stat().st_size > 10_000
    for muscle, g in table.groupby("muscle"):
        q = np.radians(g["angle_deg"].to_numpy())
        # independent check: moment arm = -dL/dq by central differences of the length column
        fd = -np.gradient(g["length_m"].to_numpy(), q)
        np.testing.assert_allclose(g["moment_arm_m"].to_numpy()[1:-1], fd[1:-1], atol=2e-5)
    # soleus plantarflexes (negative moment arm about ankle_angle_r at neutral), tibialis anterior dorsiflexes
    neutral = table[np.isclose(table["angle_deg"], 0.0, atol=0.5)]
    assert neutral[neutral.muscle == "soleus_r"].moment_arm_m.iloc[0] < 0
    assert neutral[neutral.muscle == "tib_ant_r"].moment_arm_m.iloc[0] > 0


def test_moment_arms_unknown_muscle_is_named(tmp_path):
    res = CliRunner().invoke(main, ["moment-arms", "-c", "ankle_angle_r", "-m", "soleus_x",
                                    "--out", str(tmp_path)])
    assert res.exit_code != 0 and "soleus_x" in res.output


def test_unknown_coordinate_lists_the_coordinates(tmp_path):
    res = CliRunner().invoke(main, ["moment-arms", "-c", "ankle_r", "--out", str(tmp_path)])
    assert res.exit_code != 0 and "ankle_angle_r" in res.output
