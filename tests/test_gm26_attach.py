"""The 26-bone gm26 foot on the Gait2392 leg (footms.leg.gm26_attach), checked against OpenSim 4.6."""
from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from gm26_support import real_gm26

from footms.engine import KinematicModel
from footms.foot.gm26.markers import dense_markers
from footms.io.osim import read_osim
from footms.leg.gm26_attach import attach_gm26, write_gm26_attach_outputs
from footms.leg.muscle_points import GAIT2392_POINT_SEGMENTS

pytestmark = pytest.mark.shared


@pytest.fixture(scope="module")
def attached():
    foot = real_gm26("right")
    return foot, attach_gm26(foot, markers=dense_markers(foot))


def test_generic_foot_is_replaced_by_the_26_bones(attached):
    foot, res = attached
    m = res.model
    assert "calcn_r" not in m.bodies and "toes_r" not in m.bodies
    assert all(s.body in m.bodies for s in foot.bones.values())
    assert m.joint_of_child("talus_r").parent_body == "tibia_r"
    assert "calcn_l" in m.bodies  # the other foot is the generic one
    assert len(m.constraints) == len(foot.couplers)
    # every foot path point on the bone Table 2.3 / the template foot names (Gait2392 keys)
    for p in res.points:
        key = f"{p.placed.muscle[:-2]}-P{p.placed.point.rsplit('-P', 1)[1]}"
        assert p.bone == GAIT2392_POINT_SEGMENTS[key][1], key
        assert p.bone_distance < 0.012
    on_foot = [pp for mu in m.muscles.values() for pp in mu.path.points
               if pp.body.endswith("_r") and pp.body[:-2] in {b for b in foot.bones}]
    assert len(on_foot) == len(res.points) == 33


@pytest.mark.oracle
def test_attached_model_matches_opensim(attached, tmp_path):
    """<id>_attached.osim loads in OpenSim 4.6; with OpenSim assembling the couplers, every body and marker
    matches footms to 1e-9 m, and foot muscles' lengths and moment arms (OpenSim's MomentArmSolver, which
    follows the couplers) match footms'."""
    from oracle import need_opensim, run_oracle

    need_opensim()
    foot, res = attached
    files = write_gm26_attach_outputs(res, tmp_path / "attach")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = read_osim(files["model"])
    km = KinematicModel(model)
    names = model.coordinate_names
    vary = [c for c in model.independent_coordinate_names if c in foot.coordinate_names()] + [
        "knee_angle_r", "hip_flexion_r"]
    rng = np.random.default_rng(26)
    Q = np.zeros((5, len(names)))
    for c in vary:
        lo, hi = model.coordinate(c).range
        Q[1:, names.index(c)] = rng.uniform(0.4 * lo, 0.4 * hi, size=len(Q) - 1)
    Qc = km.complete(Q)
    mus = ["tib_ant_r", "per_long_r", "flex_hal_r", "ext_dig_r", "soleus_r"]
    coords = ["ankle_angle_r", "subtalar_angle_r", "talonavicular_flex_r", "mtp1_flex_r", "tmt1_flex_r",
              "mtp3_flex_r"]
    pairs = [[m, c] for m in mus for c in coords]
    (tmp_path / "poses.json").write_text(json.dumps({"coordinates": vary,
                                                     "poses": Q[:, [names.index(c) for c in vary]].tolist()}))
    (tmp_path / "pairs.json").write_text(json.dumps(pairs))
    run_oracle("opensim_gm26.py", ["assembled", files["model"], tmp_path / "poses.json", tmp_path / "out.json",
                                   "--pairs", tmp_path / "pairs.json"])
    o = json.loads((tmp_path / "out.json").read_text())
    assert sorted(o["dependent"]) == sorted(model.dependent_coordinate_names)
    assert max(o["qerr"]) < 1e-9
    perm = [o["coordinate_names"].index(n) for n in names]
    assert np.abs(np.asarray(o["q"])[:, perm] - Qc).max() < 1e-9
    T = km.body_transforms(Qc)
    bi = [o["body_names"].index(b) for b in km.body_names]
    assert np.abs(np.asarray(o["body_origin"])[:, bi] - T[:, :, :3, 3]).max() < 1e-9
    assert np.abs(np.asarray(o["body_rotation"])[:, bi] - T[:, :, :3, :3]).max() < 1e-9
    X = km.marker_positions(Qc)
    mi = [o["marker_names"].index(m) for m in km.marker_names]
    assert np.abs(np.asarray(o["marker_position"])[:, mi] - X).max() < 1e-9
    L, MA = km.evaluate_many(km.moment_arm_function(coords, mus), Qc)
    li = [mus.index(m) for m in o["muscle_names"]]
    assert np.abs(np.asarray(o["lengths"]) - L[:, li]).max() < 1e-9
    ours = np.array([[MA[n, mus.index(m), coords.index(c)] for m, c in pairs] for n in range(len(Q))])
    theirs = np.asarray(o["moment_arms"])
    diff = float(np.abs(ours - theirs).max())
    print(f"gm26 on Gait2392: max |moment arm footms - OpenSim| = {diff:.2e} m over {ours.size} values")
    assert diff < 1e-6
    assert np.abs(theirs).max() > 0.02


@pytest.mark.oracle
def test_linearized_model_loads_and_assembles_in_opensim(attached, tmp_path):
    """<id>_attached_linearized.osim (the arch rhythms as 16-argument linear couplers too): OpenSim 4.6
    reports the 14 coupled coordinates as dependent and assembles the same pose as footms (1e-9)."""
    from oracle import need_opensim, run_oracle

    need_opensim()
    foot, res = attached
    files = write_gm26_attach_outputs(res, tmp_path / "attach")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = read_osim(files["opensim_model"])
    assert len(model.constraints) == len(foot.couplers) + 4
    km = KinematicModel(model)
    names = model.coordinate_names
    vary = [c for c in model.independent_coordinate_names if c in foot.coordinate_names()]
    rng = np.random.default_rng(7)
    Q = np.zeros((3, len(names)))
    for c in vary:
        lo, hi = model.coordinate(c).range
        Q[:, names.index(c)] = rng.uniform(0.05 * lo, 0.05 * hi, size=len(Q))
    Qc = km.complete(Q)
    (tmp_path / "poses.json").write_text(json.dumps({"coordinates": vary,
                                                     "poses": Q[:, [names.index(c) for c in vary]].tolist()}))
    run_oracle("opensim_gm26.py", ["assembled", files["opensim_model"], tmp_path / "poses.json", tmp_path / "o.json"])
    o = json.loads((tmp_path / "o.json").read_text())
    assert sorted(o["dependent"]) == sorted(model.dependent_coordinate_names)
    assert len(o["dependent"]) == len(foot.couplers) + 4
    perm = [o["coordinate_names"].index(n) for n in names]
    assert np.abs(np.asarray(o["q"])[:, perm] - Qc).max() < 1e-9
    X = km.marker_positions(Qc)
    mi = [o["marker_names"].index(m) for m in km.marker_names]
    assert np.abs(np.asarray(o["marker_position"])[:, mi] - X).max() < 1e-9
