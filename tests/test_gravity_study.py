"""Seed 004's stance under scaled gravity (footms.analyses.gravity_study).

References: the impulse-momentum theorem (the pelvis only translates
vertically among the held coordinates, so the floor's vertical impulse equals
the change of the body's vertical momentum plus the weight's impulse), the
heel-strike window of a synthetic force with a known onset, and the
definitions of the shock-transmission table. OpenSim comparisons of the same
machinery: tests/test_forward_foot.py (contact), tests/test_joint_reaction.py
(reactions).
"""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from footms.analyses.gravity_study import (StanceSettings, run_stance_study, stance_model,
                                           stance_settings_from_mapping, stance_target, write_stance_study)
from footms.datasets import demo
from footms.engine import KinematicModel
from footms.pipeline.stages.attach import attach_subject

G = 9.80665


@pytest.fixture(scope="module")
def attached(tmp_path_factory):
    (folder,) = demo.make_demo_cohort(tmp_path_factory.mktemp("cohort"), [demo.default_cohort()[0]],
                                      trials=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return attach_subject(folder)


def _com_height(model, Q):
    km = KinematicModel(model)
    T = np.asarray(km.body_transforms(Q))
    M, s = 0.0, np.zeros(len(Q))
    for i, b in enumerate(km.body_names):
        body = model.bodies[b]
        c = np.einsum("nij,j->ni", T[:, i, :3, :3], np.asarray(body.mass_center)) + T[:, i, :3, 3]
        s += body.mass * c[:, 1]
        M += body.mass
    return s / M, M


def test_floor_impulse_equals_the_change_of_momentum(tmp_path, attached):
    st = StanceSettings(duration=0.1, report_interval=0.0005, gravity_levels=(1.0, 0.4))
    res = run_stance_study(attached.model, attached.foot, st)
    assert [lv.gravity_scale for lv in res.levels] == [1.0, 0.4]
    free = res.levels[0].angles.columns
    assert {"hip_flexion_r", "knee_angle_r", "ankle_angle_r", "chopart_angle_r"} <= set(free)
    for lv in res.levels:
        f = lv.forward
        fy = sum(v for lab, v in f.outputs.items()
                 if lab.startswith("contact_") and lab.endswith(".force.Y") and lab.split(".")[1] in res.model.bodies)
        y, M = _com_height(res.model, f.q)
        v = np.gradient(y, f.time, edge_order=2)
        impulse = np.trapezoid(fy - M * G * lv.gravity_scale, f.time)
        dp = M * (v[-1] - v[0])
        print(f"g x {lv.gravity_scale}: floor impulse - weight {impulse:.4g} N·s, momentum change "
              f"{dp:.4g} N·s, floor peak {lv.reactions['floor'].max():.4g} N")
        # within 1 % of the floor's impulse (trapezoid rule on a 0.5 ms grid over the heel-strike spike)
        assert abs(impulse - dp) < 0.01 * np.trapezoid(fy, f.time)
        assert lv.reactions["floor"].max() > M * G * 0.2  # the foot is loaded
        # the reactions come in the seed's order: ankle, knee, hip
        assert list(lv.reactions.columns) == ["time", "floor", "ankle", "knee", "hip"]
    shock = res.shock
    for j in ("ankle", "knee", "hip"):
        np.testing.assert_allclose(shock[f"{j}_pct_of_floor"], 100 * shock[f"{j}_peak_N"] / shock["floor_peak_N"])
    paths = write_stance_study(res, tmp_path / "out", figures=True)
    for k in ("angles", "torques", "reactions", "shock", "figure_angles", "figure_reactions"):
        assert paths[k].exists()


def test_stance_starts_just_above_the_floor(attached):
    st = StanceSettings(clearance=0.004)
    m, q0, u0, free = stance_model(attached.model, attached.foot, st)
    assert free[0] == "pelvis_ty" and u0 == {"pelvis_ty": st.drop_speed}
    assert math.degrees(q0["hip_flexion_r"]) == pytest.approx(20.0)
    assert all(m.coordinate(c).locked for c in ("hip_flexion_l", "lumbar_extension", "pelvis_tx"))
    assert not m.muscles
    km = KinematicModel(m)
    T = km.body_transforms(np.array([q0[c] for c in m.coordinate_names]))[0]
    low = min((T[km.body_names.index(g.body), :3, :3] @ g.location + T[km.body_names.index(g.body), :3, 3])[1]
              - g.radius for g in m.contact_geometry.values() if hasattr(g, "radius"))
    assert low == pytest.approx(0.004, abs=1e-9)


def test_heel_strike_window():
    t = np.linspace(0, 1, 101)
    motion = {"ankle_angle_r": np.sin(t)}
    gt = np.linspace(0, 1, 1001)
    fz = np.where(gt >= 0.3125, 600.0, 5.0)
    tt, tgt, hs = stance_target(t, motion, gt, fz, 0.2, 0.01)
    assert hs == pytest.approx(0.313)  # first sample above the threshold
    np.testing.assert_allclose(tt, np.arange(21) * 0.01)
    np.testing.assert_allclose(tgt["ankle_angle_r"], np.interp(hs + tt, t, np.sin(t)))
    with pytest.raises(ValueError, match="no heel strike"):
        stance_target(t, motion, gt, np.zeros_like(gt), 0.2, 0.01)
    with pytest.raises(ValueError, match="does not cover"):
        stance_target(t, motion, gt, fz, 0.8, 0.01)
    # a foot already on the plate at the first sample is not a heel strike: the next rise is
    fz2 = np.where((gt < 0.1) | (gt >= 0.5), 600.0, 5.0)
    assert stance_target(t, motion, gt, fz2, 0.2, 0.01)[2] == pytest.approx(0.5)
    # the first heel strike the motion covers (the motion starts at 0.2 s)
    fz3 = np.where((gt >= 0.05) & (gt < 0.15) | (gt >= 0.6), 600.0, 5.0)
    assert stance_target(t[20:], {"ankle_angle_r": np.sin(t[20:])}, gt, fz3, 0.2, 0.01)[2] == pytest.approx(0.6)


def test_settings_from_config():
    st = stance_settings_from_mapping({"duration": 0.2, "gravity_levels": [1, 0.5],
                                       "stiffness": {"ankle_angle": 250}, "contact": {"pad_thickness": 0.01}})
    assert st.duration == 0.2 and st.gravity_levels == (1, 0.5)
    assert st.stiffness["ankle_angle"] == 250 and st.stiffness["knee_angle"] == 600
    assert st.contact.pad_thickness == 0.01
    with pytest.raises(ValueError, match="unknown key"):
        stance_settings_from_mapping({"duraton": 0.2})
    with pytest.raises(ValueError, match="contact: unknown key"):
        stance_settings_from_mapping({"contact": {"radius": 1}})
    with pytest.raises(ValueError, match="duration"):
        stance_settings_from_mapping({"duration": -1})


def test_simulate_stage_and_command(tmp_path):
    """`footms simulate SUBJECT_DIR` runs the simulate stage on the attach stage's model: the tables
    and figures in derivatives/.../simulate/, and the shock table of the report's collector."""
    from click.testing import CliRunner

    from cli.main import main
    from footms.study.gravity_report import collect_shock, shock_summary
    from footms.subject import load_subject

    (folder,) = demo.make_demo_cohort(tmp_path / "cohort", [demo.default_cohort()[0]], trials=False)
    r = CliRunner().invoke(main, ["attach", str(folder)])
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(main, ["simulate", str(folder), "--gravity-levels", "1,0.5"])
    assert r.exit_code == 0, r.output
    assert "shock transmission" in r.output and "g x 0.5" in r.output
    sub = load_subject(folder)
    d = sub.derivatives("simulate")
    for f in ("stance_angles.csv", "stance_torques.csv", "stance_reactions.csv", "stance_shock_transmission.csv",
              "stance_reactions.png"):
        assert (d / f).is_file(), f
    summ = shock_summary(collect_shock(d.parent.parent, {sub.id: "control"}))
    assert list(summ["gravity_scale"]) == [1.0, 0.5]
    assert (summ["ankle_pct_mean"] > summ["hip_pct_mean"]).all()  # dissipated up the leg
    # bad settings name the key; an SO-style typo in the levels is a usage error
    r = CliRunner().invoke(main, ["simulate", str(folder), "--gravity-levels", "1,x"])
    assert r.exit_code != 0 and "gravity-levels" in r.output


def test_calibrated_study_recovers_the_stiffness_of_a_simulated_stance(attached):
    """The calibrated path of the study (run_stance_study with calibrate: the target's first frame as
    the posture, shooting fit of knee and ankle stiffness and damping at gravity 1.0, then the levels)
    on a target simulated with known parameters: the fit starts 30-50 % off and must recover them
    within 2 % (issue 18 acceptance), and the calibrated level 1.0 must reproduce the target's shock
    table (the same model simulated again)."""
    base = dict(duration=0.04, report_interval=0.004, accuracy=1e-9, gravity_levels=(1.0,))
    truth = StanceSettings(**base)
    ref = run_stance_study(attached.model, attached.foot, truth)
    lv = ref.levels[0]
    target = (lv.forward.time, {c: lv.forward.coordinate(c) for c in ("knee_angle_r", "ankle_angle_r")})
    start = StanceSettings(**base, calibrate=True, stiffness={**truth.stiffness, "knee_angle": 400.0,
                                                              "ankle_angle": 450.0})
    res = run_stance_study(attached.model, attached.foot, start, target, free_initial_speeds=True)
    cal = res.calibration
    assert cal is not None and cal.success, cal.status
    for stem in ("knee_angle", "ankle_angle"):
        k, d = truth.stiffness[stem], truth.stiffness[stem] * truth.damping_ratio
        got_k, got_d = cal.parameters[f"resist_{stem}_r.stiffness"], cal.parameters[f"resist_{stem}_r.damping"]
        print(f"{stem}: stiffness {got_k:.5g} (true {k:g}), damping {got_d:.4g} (true {d:g})")
        assert got_k == pytest.approx(k, rel=0.02)
        assert got_d == pytest.approx(d, rel=0.02)
    assert all(math.degrees(r) < 0.01 for r in cal.rms.values())
    assert list(res.shock["gravity_scale"]) == [1.0]
    for col in ("floor_peak_N", "ankle_peak_N", "knee_peak_N", "hip_peak_N"):
        assert res.shock[col].iloc[0] == pytest.approx(ref.shock[col].iloc[0], rel=0.01), col
