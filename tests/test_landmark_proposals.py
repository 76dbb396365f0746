"""Automatic landmark proposals (issue 5): real feet, robustness, hindfoot subjects, files, CLI.

Run with ``-s`` to see the axis tables (footms vs the published means, and the
seven hindfoot subjects).
"""
from __future__ import annotations

import functools
import glob
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from conftest import GEOMETRY, SHARED_DATA, need_shared

from footms.foot.landmarks import LANDMARKS
from footms.foot.morphology import (
    PUBLISHED_MEANS,
    axes_table,
    axis_angles,
    axis_config,
    compare_axes,
    landmarks_for_axes,
    published_comparison,
    write_axes_table,
)
from footms.foot.propose import AFM_MARKERS, MUSCLE_INSERTIONS, propose_landmarks
from footms.foot.proposal_io import read_landmark_file, write_bone_figures, write_proposals
from footms.io.errors import FootmsInputError

JMA = SHARED_DATA / "jma-hindfoot"

pd.set_option("display.width", 200)
pd.set_option("display.max_columns", 20)


# ------------------------------------------------------------------ data
@functools.lru_cache(maxsize=None)
def _gait2392_meshes(side: str) -> dict:
    """The real Gait2392 foot assembled into one scan (calcn frame), as the README says."""
    from footms.foot.template import gait2392_bones
    from footms.io.meshes import read_mesh

    need_shared(GEOMETRY)
    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for bone, items in gait2392_bones(GEOMETRY, side).items():
            ms = []
            for p, t in items:
                m = read_mesh(p, "m", check_size=False)
                m.apply_translation(t)
                m.metadata["label"] = p.stem
                ms.append(m)
            out[bone] = ms if bone == "phalanges" else ms[0]
    return out


def _copy(meshes: dict, fn) -> dict:
    return {k: [fn(m) for m in v] if isinstance(v, list) else fn(v) for k, v in meshes.items()}


@functools.lru_cache(maxsize=None)
def _proposals(side: str):
    return propose_landmarks(_gait2392_meshes(side), side=side)


def _jma_subjects() -> list[Path]:
    need_shared(JMA)
    return [Path(p) for p in sorted(glob.glob(str(JMA / "*/"))) if glob.glob(str(Path(p) / "*Talus.stl"))]


@functools.lru_cache(maxsize=None)
def _jma_proposals(folder: str):
    from footms.io.meshes import read_mesh

    f = Path(folder)
    cal = sorted(f.glob("*Calcaneus*.stl"))[0]
    side = "left" if "left" in cal.name.lower() else "right"
    meshes = {"talus": read_mesh(sorted(f.glob("*Talus.stl"))[0], "mm"), "calcaneus": read_mesh(cal, "mm")}
    return propose_landmarks(meshes, side=side)


def _max_shift_mm(a, b, inverse=lambda p: p) -> tuple[float, str]:
    d = {k: float(np.linalg.norm(inverse(b.points[k].position) - a.points[k].position)) * 1e3
         for k in a.points}
    k = max(d, key=d.get)
    return d[k], k


# ----------------------------------------------------------- real feet
@pytest.mark.shared
@pytest.mark.parametrize("side", ["right", "left"])
def test_real_foot_every_landmark_proposed(side, tmp_path):
    ps = _proposals(side)
    assert ps.side == side
    assert ps.missing_landmarks() == [], ps.skipped
    for name in AFM_MARKERS:
        assert name in ps.points, (name, ps.skipped.get(name))
    for muscle, (names, _) in MUSCLE_INSERTIONS.items():
        for n in names:
            assert n in ps.points, (muscle, n, ps.skipped.get(n))
    for p in ps.points.values():
        assert 0.0 < p.confidence <= 1.0 and p.method
    # every landmark lies on (or, for the morphological centres, near) its bone
    for name in LANDMARKS:
        p = ps.points[name]
        key = p.bone if p.bone in ps.bones else "phalanx:" + p.bone
        d, _ = ps.bones[key].tree.query(p.position)
        assert d < 1.5e-3, (name, d)
    # the sign of every direction: MT1 medial of MT5, heads anterior of the heel, talus above
    lat = ps.anatomy.lateral
    assert (ps.points["mt5_head_lateral"].position - ps.points["mt1_head_medial"].position) @ lat > 0.03
    assert (ps.points["mt1_head_medial"].position - ps.points["afm_HEE"].position) @ ps.anatomy.anterior > 0.15
    assert (ps.points["talar_neck_superior"].position - ps.points["calcaneus_lateral_process"].position) \
        @ ps.anatomy.superior > 0.03
    pngs = write_bone_figures(ps, tmp_path)
    assert {p.name for p in pngs} >= {"landmarks_talus.png", "landmarks_calcaneus.png", "landmarks_navicular.png"}
    assert all(p.stat().st_size > 10_000 for p in pngs)


@pytest.mark.shared
def test_real_feet_axes_next_to_published_means():
    tables = []
    for side in ("right", "left"):
        ps = _proposals(side)
        t = published_comparison(ps, subject=f"opensim-models {side}")
        tables.append(t)
        lm = t[t["method"] == "landmark"]
        assert set(lm["joint"]) == {"talocrural", "subtalar"}
        for _, r in t.iterrows():
            mean = PUBLISHED_MEANS[r["joint"]][r["quantity"] + "_deg"][0]
            assert r["published_deg"] == mean
            assert r["diff_deg"] == pytest.approx(r["footms_deg"] - mean)
        # landmark axes of the thesis construction are oblique the right way: the subtalar axis rises
        # towards anterior (30-55 deg to the transverse plane) and the talocrural axis is mostly mediolateral
        st = lm[(lm["joint"] == "subtalar") & (lm["quantity"] == "to_transverse_plane")]["footms_deg"].item()
        tc = lm[(lm["joint"] == "talocrural") & (lm["quantity"] == "to_transverse_plane")]["footms_deg"].item()
        assert 30 < st < 55 and tc < 20
    both = pd.concat(tables, ignore_index=True)
    print("\nreal feet (opensim-models Geometry): axes vs Isman & Inman (1969) as quoted in seed 004")
    print(both.drop(columns=["source", "published_low_deg", "published_high_deg"]).round(1).to_string(index=False))
    # left and right (mirrored) give the same angles
    r, l = tables
    assert np.allclose(r["footms_deg"].to_numpy(), l["footms_deg"].to_numpy(), atol=1e-6)
    print("\nlandmark vs morphological axes (right foot):")
    print(compare_axes(_proposals("right")).drop(columns=["how", "axis_x", "axis_y", "axis_z"]).round(1)
          .to_string(index=False))


def _tc_lateral_minus_medial(lm, fa) -> np.ndarray:
    """tc_lateral - tc_medial in the foot frame (anterior, superior, lateral), m."""
    d = np.asarray(lm["tc_lateral"], float) - np.asarray(lm["tc_medial"], float)
    return np.array([d @ fa.anterior, d @ fa.superior, d @ fa.lateral])


@pytest.mark.shared
def test_talocrural_axis_runs_anteromedial_to_posterolateral():
    """Inman: the talocrural axis runs from anteromedial-superior to posterolateral-inferior (the tip of the
    fibular malleolus is posterior and distal of the tibial one): on both real feet, for the proposals and
    the hand-rule landmarks of tests/data, and on the jma-hindfoot tali."""
    from footms.io.landmarks import read_landmarks

    for side in ("right", "left"):
        ps = _proposals(side)
        hand = read_landmarks(Path(__file__).parent / "data" / f"real_foot_{side}_landmarks.yaml")
        for what, lm in (("proposed", ps.landmarks()), ("hand rule", hand)):
            a, u, l = _tc_lateral_minus_medial(lm, ps.anatomy)
            assert l > 0.02, (side, what, l)
            assert a < -0.002 and u < -0.002, (side, what, a, u)  # lateral end posterior and inferior
            assert -30.0 < np.degrees(np.arctan2(a, l)) < -3.0, (side, what)
    for folder in _jma_subjects():
        ps = _jma_proposals(str(folder))
        a, u, l = _tc_lateral_minus_medial(ps.landmarks(), ps.anatomy)
        assert a < 0 and u < 0 and l > 0.02, (folder.name, a, u, l)


# ------------------------------------------------------------ robustness
@pytest.mark.shared
def test_rigid_motion_moves_proposals_with_the_scan():
    base = _proposals("right")
    rot = Rotation.from_rotvec([0.4, -1.1, 0.7]).as_matrix()
    t = np.array([0.3, -0.2, 0.5])
    m = np.eye(4)
    m[:3, :3], m[:3, 3] = rot, t

    def move(x):
        y = x.copy()
        y.apply_transform(m)
        return y

    ps = propose_landmarks(_copy(_gait2392_meshes("right"), move), side="right")
    assert set(ps.points) == set(base.points)
    shift, name = _max_shift_mm(base, ps, lambda p: (p - t) @ rot)
    print(f"\nrigid transform: largest proposal shift {shift:.2e} mm ({name})")
    assert shift < 0.5


@pytest.mark.shared
def test_subdivided_meshes_give_the_same_proposals():
    base = _proposals("right")
    ps = propose_landmarks(_copy(_gait2392_meshes("right"), lambda x: x.subdivide()), side="right")
    assert set(ps.points) == set(base.points)
    shift, name = _max_shift_mm(base, ps)
    print(f"\nsubdivided meshes: largest proposal shift {shift:.3f} mm ({name})")
    assert shift < 1.0


@pytest.mark.shared
def test_jittered_vertices_give_the_same_proposals():
    base = _proposals("right")
    rng = np.random.default_rng(7)

    def jitter(x):
        y = x.copy()
        d = rng.normal(size=y.vertices.shape)
        y.vertices = y.vertices + 1e-4 * d / np.linalg.norm(d, axis=1)[:, None]
        return y

    ps = propose_landmarks(_copy(_gait2392_meshes("right"), jitter), side="right")
    assert set(ps.points) == set(base.points)
    shift, name = _max_shift_mm(base, ps)
    print(f"\nvertices jittered by 0.1 mm: largest proposal shift {shift:.3f} mm ({name})")
    assert shift < 1.0


@pytest.mark.shared
def test_mirrored_foot_gives_mirrored_points():
    base = _proposals("right")
    mirror = np.diag([1.0, 1.0, -1.0, 1.0])

    def mir(x):
        y = x.copy()
        y.apply_transform(mirror)  # trimesh re-winds the faces
        return y

    ps = propose_landmarks(_copy(_gait2392_meshes("right"), mir), side=None)  # side found from MT1/MT5
    assert ps.side == "left"
    shift, name = _max_shift_mm(base, ps, lambda p: p * [1.0, 1.0, -1.0])
    assert shift < 1e-3, name
    # the real left foot of the data set is the mirrored right one: same mirrored points
    left = _proposals("left")
    shift, name = _max_shift_mm(base, left, lambda p: p * [1.0, 1.0, -1.0])
    print(f"\nleft foot vs mirrored right foot: largest difference {shift:.1e} mm ({name})")
    assert shift < 1e-3


# ---------------------------------------------------------- hindfoot
@pytest.mark.shared
def test_jma_hindfoot_subjects_axes_table(tmp_path):
    sets = {}
    for folder in _jma_subjects():
        ps = _jma_proposals(str(folder))
        for n in ("tc_medial", "tc_lateral", "talar_neck_superior", "calcaneus_posterolateral_inferior",
                  "sustentaculum_tali_superior"):
            assert n in ps.points, (folder.name, n, ps.skipped.get(n))
        sets[folder.name] = ps
    assert len(sets) == 7
    table = axes_table(sets)
    path = write_axes_table(table, tmp_path / "jma_axes.csv")
    back = pd.read_csv(path)
    assert len(back) == len(table) == 7 * 2 * 2
    lm = table[table["method"] == "landmark"]
    assert lm[["transverse_deg", "frontal_deg", "sagittal_deg"]].notna().all().all()
    # the subtalar axis rises anteriorly in every subject
    st = lm[lm["joint"] == "subtalar"]["to_transverse_plane_deg"]
    assert ((st > 25) & (st < 65)).all()
    # morphological axes: fitted, or the reason is given (the TAR subjects have a resected talar dome)
    morph = table[table["method"] == "morphological"]
    for _, r in morph.iterrows():
        assert np.isfinite(r["transverse_deg"]) or r["note"], r["subject"]
    cols = ["subject", "side", "joint", "method", "transverse_deg", "frontal_deg", "sagittal_deg",
            "to_transverse_plane_deg", "to_frontal_plane_deg", "to_sagittal_plane_deg", "diff_deg"]
    print("\njma-hindfoot: talocrural and subtalar axes (hindfoot frame; deg)")
    print(table[cols].round(1).to_string(index=False))
    print(table[table["note"] != ""][["subject", "joint", "note"]].to_string(index=False))


# -------------------------------------------------------- files and config
@pytest.mark.shared
def test_landmark_file_keeps_user_points(tmp_path):
    from footms.io.landmarks import read_landmarks

    ps = _proposals("right")
    out = tmp_path / "landmarks.yaml"
    rep = write_proposals(ps, out)
    assert set(rep.values()) == {"new"}
    # readable by the five-segment foot's reader, in metres
    back = read_landmarks(out)
    for k in LANDMARKS:
        assert np.allclose(back[k], ps.points[k].position, atol=1e-6)
    entries = read_landmark_file(out)
    assert all(e["proposed"] for e in entries.values())
    assert "conf=" in entries["tc_medial"]["comment"]
    # the user moves one proposal and adds a point of their own
    text = out.read_text()
    line = next(x for x in text.splitlines() if x.startswith("tc_medial:"))
    text = text.replace(line, line.split(":")[0] + ": [0.01, 0.02, 0.03]  " + line.split("  ", 1)[1])
    text += "my_point: [0.1, 0.2, 0.3]\n"
    out.write_text(text)
    rep = write_proposals(ps, out)
    back = read_landmarks(out)
    assert np.allclose(back["tc_medial"], [0.01, 0.02, 0.03]) and rep["tc_medial"] == "kept (user)"
    assert np.allclose(back["my_point"], [0.1, 0.2, 0.3]) and rep["my_point"] == "kept (user)"
    assert rep["tc_lateral"] == "updated"
    # --overwrite-none: nothing already in the file changes
    rep = write_proposals(ps, out, overwrite_none=True)
    assert rep["tc_lateral"] == "kept (earlier proposal)"
    # a user landmark file's points win as well
    rep = write_proposals(ps, out, user_landmarks={"mt3_base_superior": np.array([0.2, 0.0, 0.0])})
    assert np.allclose(read_landmarks(out)["mt3_base_superior"], [0.2, 0.0, 0.0])


@pytest.mark.shared
def test_axis_config_chooses_morphological_axes():
    ps = _proposals("right")
    lm = ps.positions()
    assert axis_config(None) == {"talocrural": "landmark", "subtalar": "landmark"}
    chosen = landmarks_for_axes(lm, {"axes": {"talocrural": "morphological"}})
    assert np.allclose(chosen["tc_medial"], lm["morph_tc_medial"])
    assert np.allclose(chosen["talar_neck_superior"], lm["talar_neck_superior"])
    with pytest.raises(FootmsInputError, match="method 'cylinder'"):
        axis_config({"talocrural": "cylinder"})
    # the Gait2392 talus and calcaneus do not touch at the anterior facets: no morphological subtalar
    # axis, and asking for it names the missing points and the fix
    with pytest.raises(FootmsInputError, match="morph_st_posterior"):
        landmarks_for_axes(lm, "morphological")
    # the build of the five-segment foot gives the cylinder axis with the morphological choice
    from footms.foot.build import build_foot

    foot = build_foot(_gait2392_meshes("right"), chosen, "right", 60.0)
    ax = foot.joints["talocrural"].axis_scan
    morph = ps.morphology["talocrural"].axis
    assert abs(abs(float(ax @ morph)) - 1.0) < 1e-9


def test_hindfoot_needs_a_side_and_wrong_side_is_named():
    tal = trimesh.creation.icosphere(subdivisions=3, radius=0.02)
    cal = trimesh.creation.icosphere(subdivisions=3, radius=0.03)
    cal.apply_translation([0.0, -0.04, 0.0])
    with pytest.raises(FootmsInputError, match="side"):
        propose_landmarks({"talus": tal, "calcaneus": cal})
    with pytest.raises(FootmsInputError, match="talus and calcaneus"):
        propose_landmarks({"talus": tal})


@pytest.mark.shared
def test_wrong_side_is_caught():
    with pytest.raises(FootmsInputError, match="right foot, but side 'left'"):
        propose_landmarks(_gait2392_meshes("right"), side="left")


def test_axis_angles_signs():
    from footms.foot.propose import FootAnatomy

    fa = FootAnatomy(np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), np.array([0, 0, 1.0]), "right", "test")
    a = axis_angles([np.sin(np.radians(20)), 0, np.cos(np.radians(20))], fa)
    assert a["transverse_deg"] == pytest.approx(20.0) and a["to_frontal_plane_deg"] == pytest.approx(20.0)
    a = axis_angles([np.cos(np.radians(42)), np.sin(np.radians(42)), 0], fa)
    assert a["sagittal_deg"] == pytest.approx(42.0) and a["to_transverse_plane_deg"] == pytest.approx(42.0)
    a = axis_angles([0, -np.sin(np.radians(8)), np.cos(np.radians(8))], fa)
    assert a["frontal_deg"] == pytest.approx(-8.0)


# ------------------------------------------------------------------ CLI
@pytest.mark.shared
def test_cli_landmarks_propose(tmp_path):
    from click.testing import CliRunner

    from cli.main import main
    from foot_support import write_real_subject

    need_shared(GEOMETRY)
    subj = write_real_subject(tmp_path / "sub-01", GEOMETRY, "right", extra={"landmarks": "landmarks.yaml"})
    res = CliRunner().invoke(main, ["landmarks", "propose", str(subj)])
    assert res.exit_code == 0, res.output
    assert "46 points proposed" in res.output or "points proposed" in res.output
    out = subj / "landmarks.yaml"
    assert out.is_file()
    rdir = tmp_path / "derivatives" / "footms" / "sub-01" / "landmarks"
    assert (rdir / "axes.csv").is_file() and (rdir / "landmarks_talus.png").is_file()
    # now the subject's landmark file exists: build-foot reads it
    res = CliRunner().invoke(main, ["build-foot", str(subj), "--no-png"])
    assert res.exit_code == 0, res.output
    # a second run with --overwrite-none changes nothing
    before = out.read_text()
    res = CliRunner().invoke(main, ["landmarks", "propose", str(subj), "--overwrite-none", "--no-png"])
    assert res.exit_code == 0, res.output
    assert out.read_text().split("\n", 20)[-1] == before.split("\n", 20)[-1]
