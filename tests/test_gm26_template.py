"""Template scaling of the 26-bone foot by a thin-plate-spline RBF (seed 000, issue 19 item 4).

Analytic properties of the thin-plate spline (exact at the landmarks, identity
for identical sets, exact for affine maps), and on the real feet: the mirrored
right template warped onto the left foot's 16 landmarks is the left foot, and a
template scaled by a similarity carries the template's joints, mapped.
"""
from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from conftest import GEOMETRY, need_shared
from foot_support import write_real_subject
from gm26_support import real_gm26
from footms.foot.gm26.template import fit_warp, mirror_points, mirror_z, warp_inputs
from footms.io.errors import FootmsInputError
from footms.subject import load_subject


def _landmarks(n=16, seed=0):
    rng = np.random.default_rng(seed)
    pts = rng.uniform([0.0, 0.0, -0.05], [0.25, 0.1, 0.05], size=(n, 3))  # a foot-sized box, m
    return {f"lm{k:02d}": p for k, p in enumerate(pts)}


def test_warp_interpolates_the_landmarks_exactly():
    src = _landmarks()
    rng = np.random.default_rng(1)
    tgt = {k: p + 0.01 * np.sin(20.0 * p[::-1]) + rng.normal(0, 2e-3, 3) for k, p in src.items()}  # non-affine
    w = fit_warp(src, tgt)
    assert len(w.names) == 16
    mapped = w.points(np.array(list(src.values())))
    assert np.abs(mapped - np.array(list(tgt.values()))).max() < 1e-9


def test_identical_landmarks_give_the_identity():
    src = _landmarks()
    w = fit_warp(src, dict(src))
    p = np.random.default_rng(2).uniform([0.0, 0.0, -0.05], [0.25, 0.1, 0.05], size=(500, 3))
    assert np.abs(w.points(p) - p).max() < 1e-12
    assert np.allclose(w.directions(p[:3], np.eye(3)), np.eye(3), atol=1e-8)


def test_affine_maps_are_reproduced_everywhere():
    src = _landmarks()
    A = Rotation.from_rotvec([0.1, -0.2, 0.3]).as_matrix() @ np.diag([1.1, 0.9, 1.05])
    b = np.array([0.01, -0.02, 0.03])
    w = fit_warp(src, {k: A @ p + b for k, p in src.items()})
    p = np.random.default_rng(3).uniform(-0.1, 0.3, size=(300, 3))
    assert np.abs(w.points(p) - (p @ A.T + b)).max() < 1e-9
    assert np.abs(w.jacobian(p[:5]) - A).max() < 1e-6


def test_bad_landmark_sets_are_refused():
    src = _landmarks(4)
    with pytest.raises(FootmsInputError, match="5 or more"):
        fit_warp(src, src)
    flat = {k: p * np.array([1.0, 1.0, 0.0]) for k, p in _landmarks().items()}
    with pytest.raises(FootmsInputError, match="coplanar"):
        fit_warp(flat, flat)


def _extremes(bones, sign=1.0):
    """Two more surface landmarks: the most posterior calcaneus vertex and the most anterior hallux vertex."""
    calc = np.asarray(bones["calcaneus"][0].vertices)
    hallux = np.vstack([np.asarray(m.vertices) for m in bones["phalanges"][:2]])
    return {"heel": calc[np.argmin(calc[:, 0])], "hallux_tip": hallux[np.argmax(hallux[:, 0])]}


@pytest.fixture(scope="module")
def real(tmp_path_factory):
    need_shared(GEOMETRY)
    out = {}
    for side in ("right", "left"):
        folder = write_real_subject(tmp_path_factory.mktemp(f"tpl_{side}") / "sub", GEOMETRY, side)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            s = load_subject(folder)
            bones, lm = s.load_bones(), s.load_landmarks()
        out[side] = (bones, {**lm, **_extremes(bones)})
    return out


@pytest.mark.shared
def test_mirrored_right_template_gives_the_left_foot(real):
    (rb, rl), (lb, ll) = real["right"], real["left"]
    assert len(rl) == 16
    mb = {k: [mirror_z(m) for m in v] for k, v in rb.items()}
    ml = {k: mirror_points(p) for k, p in rl.items()}
    w = fit_warp(ml, ll)
    wb, wl = warp_inputs(mb, ml, w)
    for k in lb:
        for a, b in zip(wb[k], lb[k]):
            # the same surface (two cuneiform files list their vertices in another order)
            d1 = cKDTree(np.asarray(b.vertices)).query(np.asarray(a.vertices))[0]
            d2 = cKDTree(np.asarray(a.vertices)).query(np.asarray(b.vertices))[0]
            assert max(d1.max(), d2.max()) < 1e-9, k
            assert abs(a.volume) == pytest.approx(abs(b.volume), rel=1e-9), k
    for k in ll:
        assert np.abs(wl[k] - np.asarray(ll[k])).max() < 1e-9, k


@pytest.mark.shared
def test_scaled_template_carries_the_template_joints(real):
    """A template scaled by a similarity (10 % larger, turned, moved; the thin-plate spline reproduces it
    exactly): every joint centre and frame of the scaled foot is the template's, mapped."""
    from footms.engine import KinematicModel
    from footms.foot.gm26.build import gm26_model
    from footms.foot.gm26.template import scale_template

    bones, lm = real["right"]
    R = Rotation.from_rotvec([0.05, 0.3, -0.1]).as_matrix()
    b = np.array([0.2, -0.1, 0.05])
    target = {k: 1.1 * R @ np.asarray(p, float) + b for k, p in lm.items()}
    w = fit_warp(lm, target)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tpl = real_gm26("right")  # built from these bones and the 14 Table 2.2 landmarks
        sub = scale_template(tpl, bones, lm, w, 75.0, subject_id="sub")
    for name, j in sub.joints.items():
        t = tpl.joints[name]
        c = sub.frame.point_to_scan(j.centre_model)
        assert np.abs(c - (1.1 * R @ tpl.frame.point_to_scan(t.centre_model) + b)).max() < 1e-9, name
        F_sub = sub.frame.rotation.T @ j.frame_model
        F_tpl = tpl.frame.rotation.T @ t.frame_model
        assert np.abs(F_sub - R @ F_tpl).max() < 1e-6, name
        if name not in ("talocrural", "subtalar"):
            assert "template joint under the thin-plate-spline warp" in j.method
    # the model frame turns with the foot: the joints are where they were in the model frame, 10 % further out
    for name in sub.joints:
        assert np.abs(sub.joints[name].centre_model - 1.1 * tpl.joints[name].centre_model).max() < 1e-6, name
    assert sum(s.mass for s in sub.bones.values()) == pytest.approx(0.014 * 75.0)
    for bone, s in sub.bones.items():  # mesh inertias at the subject's density: they scale with the bone
        assert s.volume == pytest.approx(1.1 ** 3 * tpl.bones[bone].volume, rel=1e-9), bone
    # the scaled model's neutral pose reassembles the warped meshes
    model = gm26_model(sub)
    T = KinematicModel(model).body_transforms(np.zeros(len(model.coordinates)))[0]
    assert np.allclose(T[:, :3, :3], np.eye(3), atol=1e-12)


@pytest.mark.shared
def test_subject_yaml_template_route(real, tmp_path):
    """A subject with only 16 surface landmarks and ``foot: {model: gm26, template: ...}``: build-foot warps the
    template subject's gm26 foot onto it (here by a similarity, which the spline reproduces exactly: every joint
    centre is the template's, 10 % further from the model origin), and attach puts it on the leg."""
    import yaml
    from click.testing import CliRunner

    from cli.main import main

    bones, lm = real["right"]
    write_real_subject(tmp_path / "tpl", GEOMETRY, "right")
    fmt = lambda d: "".join(f"{k}: [{', '.join(f'{x:.9f}' for x in np.asarray(v, float))}]\n" for k, v in d.items())  # noqa: E731
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "template_surface.yaml").write_text(fmt(lm))
    R = Rotation.from_rotvec([0.05, 0.3, -0.1]).as_matrix()
    b = np.array([0.2, -0.1, 0.05])
    (tmp_path / "sub" / "surface_landmarks.yaml").write_text(fmt({k: 1.1 * R @ np.asarray(p) + b for k, p in lm.items()}))
    (tmp_path / "sub" / "subject.yaml").write_text(yaml.safe_dump({
        "id": "sub-T", "side": "right", "body_mass": 75.0, "mesh_units": "m", "landmarks": "surface_landmarks.yaml",
        "foot": {"model": "gm26", "template": "../tpl", "template_landmarks": "template_surface.yaml"}}))
    runner = CliRunner()
    res = runner.invoke(main, ["build-foot", str(tmp_path / "sub")])
    assert res.exit_code == 0, res.output
    assert "template scaling: sub-01's gm26 foot (right) warped by a thin-plate spline on 16 surface landmarks" \
        in res.output
    doc = yaml.safe_load((tmp_path / "derivatives" / "footms" / "sub-T" / "foot" / "gm26.yaml").read_text())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = real_gm26("right")
    for name, j in ref.joints.items():
        assert np.abs(np.asarray(doc["joints"][name]["centre_model"]) - 1.1 * j.centre_model).max() < 1e-6, name
    assert sum(v["mass"] for v in doc["bones"].values()) == pytest.approx(0.014 * 75.0)
    res = runner.invoke(main, ["attach", str(tmp_path / "sub")])
    assert res.exit_code == 0, res.output
    assert "foot muscle path points: 33 on" in res.output, res.output
