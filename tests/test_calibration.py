"""Calibration of joint-resistance stiffness and damping to target kinematics (seed 004, issue 18 item 5).

Reference: kinematics simulated with known parameters (footms' variable-step
integrator at accuracy 1e-11); the calibration
(Radau collocation + IPOPT, or single shooting through IDAS + IPOPT)
starts from parameters 50 % off and must recover the known ones within 2 %
(issue 18 acceptance), with the forward simulation of the fitted model
following the target.
"""
from __future__ import annotations

import math
import os
import shutil

import pytest

from footms.engine.calibration import CalibrationParameter, calibrate
from footms.engine.forward import ForwardDynamics
from footms.model.forces import JointResistance

from test_forward import double_pendulum

TRUE = {"r1.stiffness": 40.0, "r1.damping": 1.5, "r2.stiffness": 12.0, "r2.damping": 0.4}


def _model():
    m = double_pendulum()
    m.forces.append(JointResistance(name="r1", coordinate="q1", min_angle=-1.0, max_angle=1.2,
                                    neutral_angle=0.1, stiffness=40.0, exponent=1.0, damping=1.5))
    m.forces.append(JointResistance(name="r2", coordinate="q2", min_angle=-1.5, max_angle=1.0,
                                    neutral_angle=-0.2, stiffness=12.0, exponent=2.0, damping=0.4))
    return m


@pytest.mark.parametrize("scheme", ["collocation", "shooting"])
def test_calibration_recovers_known_stiffness_and_damping(scheme):
    m = _model()
    res = ForwardDynamics(m).simulate({"q1": 0.8, "q2": -0.3}, None, (0, 0.5), 0.01, accuracy=1e-11)
    target = {"q1": res.coordinate("q1"), "q2": res.coordinate("q2")}
    params = [CalibrationParameter("r1", "stiffness", 60.0), CalibrationParameter("r1", "damping", 0.8),
              CalibrationParameter("r2", "stiffness", 6.0), CalibrationParameter("r2", "damping", 0.7)]
    cal = calibrate(m, res.time, target, params, u0={"q1": 0.0, "q2": 0.0}, scheme=scheme)
    assert cal.success, cal.status
    for k, v in cal.parameters.items():
        print(f"{k}: {v:.6g} (true {TRUE[k]:g}, {100 * (v / TRUE[k] - 1):+.2g} %)")
        assert v == pytest.approx(TRUE[k], rel=0.02)
    print("fit RMS (deg):", {c: f"{math.degrees(r):.2g}" for c, r in cal.rms.items()},
          "initial:", {c: f"{math.degrees(r):.2g}" for c, r in cal.rms_initial.items()})
    assert all(math.degrees(r) < 0.01 for r in cal.rms.values())
    assert all(math.degrees(r) > 1.0 for r in cal.rms_initial.values())  # the start was far off
    assert cal.initial_speeds["q1"] == pytest.approx(0.0, abs=1e-3)  # fitted, not given
    assert cal.model.forces[0].stiffness == pytest.approx(cal.parameters["r1.stiffness"])


def test_calibration_refuses_what_it_cannot_fit():
    m = _model()
    t = [0.0, 0.01, 0.02, 0.03]
    y = {"q1": [0.8, 0.8, 0.79, 0.78]}
    with pytest.raises(ValueError, match="not linear in exponent"):
        calibrate(m, t, y, [CalibrationParameter("r2", "exponent", 2.0)])
    with pytest.raises(ValueError, match="no force element 'r9'"):
        calibrate(m, t, y, [CalibrationParameter("r9", "stiffness")])
    with pytest.raises(ValueError, match="not a free coordinate"):
        calibrate(m, t, {"q7": y["q1"]}, [CalibrationParameter("r1", "stiffness")])
    with pytest.raises(ValueError, match="uniform"):
        calibrate(m, [0.0, 0.01, 0.03, 0.04], y, [CalibrationParameter("r1", "stiffness")])


@pytest.mark.skipif(shutil.which(os.environ.get("CC", "cc")) is None and shutil.which("gcc") is None,
                    reason="needs a C compiler (native code)")
def test_calibration_with_native_code_in_the_cache(monkeypatch, tmp_path):
    """footms' default where a compiler exists puts native code of the inverse dynamics in the cache
    (FOOTMS_NATIVE); native code has no derivatives, but IDAS and the shooting calibration differentiate
    the forward dynamics' residual built from it. With native code compiled now (sync) the fit must
    still recover the known parameters (regression: "Derivatives cannot be calculated for
    inverse_dynamics" stopped every calibration once the background compile had finished)."""
    monkeypatch.setenv("FOOTMS_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setenv("FOOTMS_NATIVE", "sync")
    m = _model()
    res = ForwardDynamics(m).simulate({"q1": 0.8, "q2": -0.3}, None, (0, 0.3), 0.01, accuracy=1e-10)
    fd = ForwardDynamics(m)
    assert fd.dynamics.function.class_name() == "External"  # the cache holds native code now
    params = [CalibrationParameter("r1", "stiffness", 60.0), CalibrationParameter("r1", "damping", 0.8)]
    cal = calibrate(m, res.time, {"q1": res.coordinate("q1"), "q2": res.coordinate("q2")}, params,
                    u0={"q1": 0.0, "q2": 0.0}, scheme="shooting", forward_accuracy=1e-10)
    assert cal.success, cal.status
    for k, v in cal.parameters.items():
        assert v == pytest.approx(TRUE[k], rel=0.02)
