"""Millard2012EquilibriumMuscle's curves and rigid-tendon strength against OpenSim 4.6 (footms.engine.muscle_curves).

Independent source: OpenSim 4.6 in a separate process (tests/oracle/opensim_muscles.py): each
muscle's ActiveForceLengthCurve and ForceVelocityCurve at sampled normalized lengths and
velocities, and, at random states of Rajagopal2016 (80 Millard muscles, every one with its own
curve parameters), every muscle's length, lengthening speed and
``calcInextensibleTendonActiveFiberForce(s, 1.0)``, what StaticOptimization uses as a muscle's
strength. footms' strength is computed from OpenSim's lengths and speeds, so the muscle model is
tested on its own (the paths are tested elsewhere). End to end: static optimization of
Rajagopal2016 against OpenSim's StaticOptimization (AnalyzeTool, converged to 1e-6).
"""
from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest

from conftest import OPENSIM_MODELS, need_shared
from oracle import need_opensim, run_oracle

pytestmark = [pytest.mark.shared]

from footms.engine.bezier_curves import active_force_length_curve, corner_control_points, force_velocity_curve
from footms.engine.muscle_curves import MillardParameters, muscle_parameters, rigid_tendon_active_forces
from footms.io.osim import read_osim

RAJAGOPAL = OPENSIM_MODELS / "Models" / "Rajagopal" / "Rajagopal2016.osim"


@pytest.fixture(scope="module")
def rajagopal():
    need_shared(RAJAGOPAL)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # its CoordinateActuators are named as kept components
        return read_osim(RAJAGOPAL)


def test_curves_equal_opensim(rajagopal, tmp_path):
    need_opensim()
    x = np.r_[np.linspace(-1.3, 2.3, 181), 0.25, 0.77, 1.0, 1.9, -1.0, -0.9, 0.9, 1.0]
    (tmp_path / "x.json").write_text(json.dumps(x.tolist()))
    for name in ("glmax1_r", "soleus_r", "bflh_r", "tibant_l"):
        out = run_oracle("opensim_muscles.py", ["curves", RAJAGOPAL, name, tmp_path / "x.json"])
        p = muscle_parameters(rajagopal.muscles[name])
        assert isinstance(p, MillardParameters)
        np.testing.assert_allclose(p.fal(x), out["fal"], rtol=0, atol=1e-13, err_msg=name)
        np.testing.assert_allclose(p.fv(x), out["fv"], rtol=0, atol=1e-13, err_msg=name)


def test_rigid_tendon_strength_equals_opensim(rajagopal, tmp_path):
    need_opensim()
    coords = rajagopal.coordinates
    rng = np.random.default_rng(2016)
    n = 12
    lo = np.array([c.range[0] for c in coords])
    hi = np.array([c.range[1] for c in coords])
    q = lo + (hi - lo) * rng.random((n, len(coords)))
    u = rng.normal(0.0, 3.0, (n, len(coords)))  # rad/s: from slow to past the maximum contraction velocity
    (tmp_path / "states.json").write_text(json.dumps({"coordinates": [c.name for c in coords], "q": q.tolist(),
                                                      "u": u.tolist()}))
    out = run_oracle("opensim_muscles.py", ["strength", RAJAGOPAL, tmp_path / "states.json"])
    names = out["muscles"]
    params = [muscle_parameters(rajagopal.muscles[m]) for m in names]
    L, V, F = (np.asarray(out[k]) for k in ("length", "speed", "strength"))
    got = rigid_tendon_active_forces(L, V, params, 1.0)
    fmax = np.array([p.max_isometric_force for p in params])
    assert np.count_nonzero(F) > 0.8 * F.size  # most states give a force to compare
    np.testing.assert_allclose(got, F, rtol=0, atol=1e-11 * fmax.max())
    np.testing.assert_allclose([p.min_control for p in params], out["min_control"], rtol=0, atol=0)
    np.testing.assert_allclose([p.max_control for p in params], out["max_control"], rtol=0, atol=0)


def test_corner_is_tangent_at_its_ends():
    """A corner's Bezier control points leave each end along its slope (analytic property)."""
    xs, ys = corner_control_points(0.0, 0.0, 0.0, 1.0, 1.0, 3.0, 0.5)
    assert xs[0] == 0.0 and ys[0] == 0.0 and xs[-1] == 1.0 and ys[-1] == 1.0
    assert ys[1] - ys[0] == 0.0  # slope 0 at the start
    assert math.isclose((ys[-1] - ys[-2]) / (xs[-1] - xs[-2]), 3.0, rel_tol=1e-12)
    with pytest.raises(ValueError, match="C-shaped"):
        corner_control_points(0.0, 0.0, 10.0, 1.0, 0.1, 10.0, 0.5)


def test_curve_shapes_and_errors():
    fal = active_force_length_curve(0.4441, 0.73, 1.0, 1.8123, 0.1, 0.8616, 1.0)
    assert fal(1.0) == pytest.approx(1.0, abs=1e-14) and fal(0.2) == 0.1 and fal(2.5) == 0.1
    fv = force_velocity_curve(1.4, 0.0, 0.25, 5.0, 0.0, 0.15, 0.6, 0.9)
    assert fv(0.0) == pytest.approx(1.0, abs=1e-14) and fv(-1.0) == pytest.approx(0.0, abs=1e-14)
    assert fv(1.0) == pytest.approx(1.4, abs=1e-14) and fv(-2.0) == 0.0 and fv(3.0) == 1.4
    v = np.linspace(-1, 1, 201)
    assert np.all(np.diff(fv(v)) >= 0)  # force rises with lengthening speed
    with pytest.raises(ValueError, match="lce0"):
        active_force_length_curve(0.5, 0.4, 1.0, 1.8, 0.1, 0.8, 1.0)
    with pytest.raises(ValueError, match="max_eccentric"):
        force_velocity_curve(0.9, 0.0, 0.25, 5.0, 0.0, 0.15, 0.6, 0.9)


GAIT10 = OPENSIM_MODELS / "Models" / "Gait10dof18musc" / "gait10dof18musc.osim"
#: synthetic swings (no ground): amplitudes (rad, m) and centres of the coordinates that move
SWINGS = {
    "Rajagopal2016": (RAJAGOPAL, 80, {"pelvis_tilt": 0.02, "pelvis_tx": 0.02, "pelvis_ty": 0.01, "hip_flexion_r": 0.2,
                                      "knee_angle_r": 0.2, "ankle_angle_r": 0.1, "hip_flexion_l": 0.15,
                                      "knee_angle_l": 0.2, "ankle_angle_l": 0.1},
                      {"knee_angle_r": 0.6, "knee_angle_l": 0.5}),
    "Gait10dof18musc": (GAIT10, 18, {"pelvis_tilt": 0.02, "pelvis_tx": 0.02, "pelvis_ty": 0.01, "hip_flexion_r": 0.2,
                                     "knee_angle_r": 0.2, "ankle_angle_r": 0.1, "hip_flexion_l": 0.15,
                                     "knee_angle_l": 0.2, "ankle_angle_l": 0.1, "lumbar_extension": 0.05},
                        {"knee_angle_r": -0.6, "knee_angle_l": -0.5}),
}


@pytest.mark.oracle
@pytest.mark.parametrize("name", list(SWINGS))
def test_static_optimization_on_a_swing_matches_opensim(name, tmp_path):
    """Rajagopal2016 (80 Millard muscles, wrapping, knee couplers, its own 17 CoordinateActuators)
    and Gait10dof18musc (18 Millard muscles): footms' SO on a synthetic gait-like swing (no ground)
    with reserves equals OpenSim's converged StaticOptimization (AnalyzeTool, tolerance 1e-6)."""
    need_opensim()
    from footms.analyses.static_optimization import static_optimization
    from footms.datasets.synthetic_trials import gait_like_motion
    from footms.engine import KinematicModel
    from footms.io.storage import read_storage, write_mot

    path, n_muscles, amp, centres = SWINGS[name]
    need_shared(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = read_osim(path)
    km = KinematicModel(model)
    motion = gait_like_motion(model, amp, centres=centres, duration=1.0, rate=100.0, seed=5)
    motion.q = km.complete(motion.q)
    mot = write_mot(tmp_path / "swing.mot", motion.table())
    free = [c.name for c in model.coordinates if not c.locked and c.name not in km.dependent_names]
    acts = "".join(
        f'<CoordinateActuator name="reserve_{c}"><coordinate>{c}</coordinate>'
        f'<optimal_force>{1000.0 if c.startswith("pelvis") else 100.0}</optimal_force>'
        "<min_control>-inf</min_control><max_control>inf</max_control></CoordinateActuator>" for c in free)
    reserves = tmp_path / "reserves.xml"
    reserves.write_text('<?xml version="1.0" encoding="UTF-8" ?>\n<OpenSimDocument Version="40000">'
                        f'<ForceSet name="reserves"><objects>{acts}</objects></ForceSet></OpenSimDocument>\n')
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = static_optimization(model, mot, actuators=str(reserves), start=0.3, end=0.4, kinematic_model=km)
    assert res.feasible and len(res.muscle_names) == n_muscles
    out = run_oracle("opensim_so.py", ["so", path, mot, tmp_path / "opensim", "--actuators", reserves,
                                       "--start", 0.3, "--end", 0.4, "--name", "swing", "--tol", 1e-6,
                                       "--max-iter", 200], timeout=900)
    act, force = read_storage(out["activation"]), read_storage(out["force"])
    t = res.time
    act_rms = max(float(np.sqrt(np.mean((res.activations[:, i] - np.interp(t, act.time, act.column(n))) ** 2)))
                  for i, n in enumerate(res.muscle_names))
    force_rms = max(float(np.sqrt(np.mean((res.actuator_forces[:, j] - np.interp(t, force.time, force.column(n))) ** 2)))
                    for j, n in enumerate(res.actuator_names))
    print(f"\n{name} SO vs OpenSim: worst activation RMS {act_rms:.1e}, actuator force RMS {force_rms:.1e}")
    assert res.activations.max() > 0.05  # the muscles carry the motion
    assert act_rms < 1e-3  # OpenSim converged to 1e-6: measured 4.0e-4 (Rajagopal2016), 1.3e-4 (Gait10dof18musc)
    assert force_rms < 0.05  # N, N·m; measured 0.011 and 0.0065


@pytest.mark.oracle
def test_static_optimization_of_gait2392_millard_on_walking_matches_opensim(tmp_path):
    """Gait2392 with Millard2012EquilibriumMuscle muscles (opensim-models' gait2392_millard2012muscle.osim)
    on subject01's walk (its IK, plate GRF, residual actuators, 6 Hz): footms' SO equals OpenSim's
    converged StaticOptimization over 0.6-0.9 s (stance and swing of both legs)."""
    need_opensim()
    from footms.analyses.static_optimization import static_optimization
    from footms.io.storage import read_storage

    pipeline = OPENSIM_MODELS / "Pipelines" / "Gait2392_Simbody"
    model_path = OPENSIM_MODELS / "Models" / "Gait2392_Simbody" / "gait2392_millard2012muscle.osim"
    motion = pipeline / "OutputReference" / "subject01_walk1_ik.mot"
    grf, acts = pipeline / "subject01_walk1_grf.xml", pipeline / "gait2392_SO_Residual_Actuators.xml"
    for p in (model_path, motion, grf, acts):
        need_shared(p)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = read_osim(model_path)
        res = static_optimization(model, motion, external_loads=grf, actuators=acts, cutoff=6.0, start=0.6, end=0.9)
    assert res.feasible and len(res.muscle_names) == 92
    out = run_oracle("opensim_so.py", ["so", model_path, motion, tmp_path / "opensim", "--actuators", acts,
                                       "--loads", grf, "--cutoff", 6.0, "--start", 0.6, "--end", 0.9,
                                       "--name", "millard", "--tol", 1e-8, "--max-iter", 1000], timeout=900)
    act, force = read_storage(out["activation"]), read_storage(out["force"])
    t = res.time
    act_rms = {n: float(np.sqrt(np.mean((res.activations[:, i] - np.interp(t, act.time, act.column(n))) ** 2)))
               for i, n in enumerate(res.muscle_names)}
    force_rms = {n: float(np.sqrt(np.mean((res.actuator_forces[:, j] - np.interp(t, force.time, force.column(n))) ** 2)))
                 for j, n in enumerate(res.actuator_names)}
    worst = max(act_rms, key=act_rms.get)
    print(f"\ngait2392 Millard SO vs OpenSim: worst activation RMS {act_rms[worst]:.1e} ({worst}), "
          f"worst residual/reserve RMS {max(force_rms.values()):.1e}")
    assert res.activations.max() > 0.2
    assert act_rms[worst] < 1e-4  # measured 7.3e-6 (OpenSim converged to 1e-8)
    assert max(force_rms.values()) < 1e-3  # N, N·m; measured 3.4e-9
