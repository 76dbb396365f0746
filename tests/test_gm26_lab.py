"""IK with the gm26 rhythms on real lab recordings: the Rice runner's multi-segment foot markers
(../shared/data/rice-multisegment-foot) and the Oxford Foot Model C3D (../shared/data/openofm) on the gm26
foot of the real right foot (footms.datasets.lab_gm26, rice_gm26).

Independent facts: seed 000's rhythms (analytic relations between coordinates, arch heights), which every
solved frame must satisfy."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import SHARED_DATA, need_shared
from gm26_support import real_gm26

from footms.datasets.lab_gm26 import OFM, load_ofm, prepare_lab_gm26, run_lab_gm26_trial
from footms.datasets.rice_gm26 import prepare_rice_gm26, run_rice_gm26_trial
from footms.datasets.rice_runner import load_rice
from footms.engine import KinematicModel
from footms.engine.constrained_ik import height_function

RICE = SHARED_DATA / "rice-multisegment-foot" / "S46OpenSim.mat"
OFM_DIR = SHARED_DATA / "openofm"
pytestmark = pytest.mark.shared


def test_rice_trial_with_the_rhythms():
    need_shared(RICE)
    foot = real_gm26("right")
    data = load_rice(RICE)
    prep = prepare_rice_gm26(foot, data)
    assert 0.7 < prep.factors["foot"] < 1.3 and 0.7 < prep.factors["tibia"] < 1.3
    model = prep.model
    km = KinematicModel(model)
    trial = data.trials[0]
    k0 = int(np.searchsorted(trial.markers.time, trial.stance[0]))
    res = run_rice_gm26_trial(prep, trial, data, kinematic_model=km, frames=slice(k0, k0 + 6))
    ik = res.ik
    print(f"\nRice {trial.name}, {ik.n_frames} frames: marker RMS {1e3 * res.marker_rms:.2f} mm, contact penalty "
          f"active in {res.contact_frames} frame(s) ({', '.join(res.contact_pairs) or 'none'}), "
          f"{res.seconds / ik.n_frames:.3f} s/frame")
    # a skin-marker fit of a different person's bones: plausible, not exact
    assert res.marker_rms < 0.015
    _rhythms_hold(prep, km, ik)


def _rhythms_hold(prep, km, ik):
    # the rhythms hold in every solved frame: seed 000 eqs. 1-4, 7, 8 exactly (analytic) ...
    c = {n: ik.q[:, i] for i, n in enumerate(ik.coordinate_names)}
    for k in range(2, 6):
        assert np.allclose(c[f"dip{k}_flex_r"], 2.2 * c[f"pip{k}_flex_r"], atol=1e-12)
    for k, f in zip((2, 3, 4), (0.25, 0.5, 0.75)):
        assert np.allclose(c[f"mtp{k}_flex_r"], c["mtp1_flex_r"] - f * (c["mtp1_flex_r"] - c["mtp5_flex_r"]),
                           atol=1e-12)
    assert np.allclose(c["talonavicular_flex_r"], 2 * c["tmt1_flex_r"], atol=1e-12)
    assert np.allclose(c["calcaneocuboid_flex_r"], 2 * c["tmt5_flex_r"], atol=1e-12)
    # ... and the arch heights (eqs. 5, 6, tarsal arch): h = ratio * h_control + offset of the scaled foot
    hard = [h for h in prep.constraints.heights if h.hard]
    H = height_function(prep.model, hard, km)(ik.q)
    resid = H[:, :, 0] - np.array([h.ratio for h in hard]) * H[:, :, 1] - np.array([h.offset for h in hard])
    assert np.abs(resid).max() < 1e-8
    assert np.ptp(c["ankle_angle_r"]) > np.radians(0.5)  # the foot moved over these frames


def test_oxford_foot_model_c3d_with_the_rhythms():
    need_shared(OFM_DIR)
    foot = real_gm26("right")
    static, trials = load_ofm(OFM_DIR)
    tr = trials[0]
    assert tr.stance is not None and tr.stance[0] < tr.stance[1]
    prep = prepare_lab_gm26(foot, static, OFM)
    assert set(prep.model.markers) >= {"RHEE", "RSTL", "RP1M", "RD5M", "RHLX", "RTOE", "RANK", "RMMA"}
    km = KinematicModel(prep.model)
    k0 = int(np.searchsorted(tr.markers.time, tr.stance[0]))
    res = run_lab_gm26_trial(prep, tr.markers, tr.name, tr.stance, kinematic_model=km, frames=slice(k0, k0 + 6))
    print(f"\nOFM {tr.name}, {res.ik.n_frames} frames: marker RMS {1e3 * res.marker_rms:.2f} mm, contact penalty "
          f"active in {res.contact_frames} frame(s)")
    assert res.marker_rms < 0.015
    _rhythms_hold(prep, km, res.ik)
