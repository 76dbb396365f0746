"""Forward dynamics (footms.engine.forward, footms.analyses.simulate) against closed forms.

Independent references only: the exact nonlinear pendulum (Jacobi elliptic
functions), free fall under scaled gravity, a pendulum on a prescribed
accelerating slider (effective gravity g + a), a locked joint turning a
double pendulum into one rigid compound pendulum, energy conservation,
the finite blow-up time of ``m s'' = k s^3``, and the monitor stopping a
fall through the floor at the analytic time. OpenSim comparisons are in
tests/test_forward_opensim.py.
"""
from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import cumulative_simpson, quad
from scipy.special import ellipj, ellipk

from footms.analyses.simulate import (SimulateSettings, read_simulate_config, settings_from_mapping,
                                      simulate, write_simulation)
from footms.engine.forward import AppliedForces, ForwardDynamics, Monitor, SimulationError
from footms.io.errors import FootmsInputError
from footms.io.storage import Table, read_storage, write_mot
from footms.model import Body, Coordinate, Joint, LinearFunction, Model, OffsetFrame, PolynomialFunction
from footms.model.constraints import CoordinateCouplerConstraint
from footms.model.uninterpreted import UninterpretedComponentError

G = 9.80665


def _pin(name, parent, child, at=(0.0, 0.0, 0.0), coord=None, q0=0.0):
    return Joint(name, "PinJoint", OffsetFrame(f"{parent}_{name}", parent, list(at)),
                 OffsetFrame(f"{child}_{name}", child), [Coordinate(coord or f"q_{name}", q0)])


def pendulum(m=2.0, lc=0.4, izz=0.03) -> Model:
    body = Body("link", m, [0, -lc, 0], [0.01, 0.02, izz, 0, 0, 0])
    return Model("pendulum", {"link": body}, [_pin("j1", "ground", "link", coord="q")])


def double_pendulum(m1=2.0, m2=1.5, l1=0.8, lc1=0.35, lc2=0.25, i1=0.05, i2=0.03) -> Model:
    b1 = Body("link1", m1, [0, -lc1, 0], [0.01, 0.01, i1, 0, 0, 0])
    b2 = Body("link2", m2, [0, -lc2, 0], [0.01, 0.01, i2, 0, 0, 0])
    return Model("double_pendulum", {"link1": b1, "link2": b2},
                 [_pin("j1", "ground", "link1", coord="q1", q0=1.0),
                  _pin("j2", "link1", "link2", at=(0, -l1, 0), coord="q2", q0=-0.5)])


def slider_block(m=3.0, y0=1.0) -> Model:
    """A block on a vertical slider (the joint frame's X turned to ground's +Y)."""
    j = Joint("slide", "SliderJoint",
              OffsetFrame("ground_slide", "ground", [0, 0, 0], [0, 0, math.pi / 2]),
              OffsetFrame("block_slide", "block"),
              [Coordinate("y", y0, motion_type="translational", range=(-10, 10))])
    return Model("block", {"block": Body("block", m, [0, 0, 0], [0.01, 0.01, 0.01, 0, 0, 0])}, [j])


def chain3d() -> Model:
    """Gimbal on ground, a Slider, a Pin about a tilted frame; general inertias (as test_dynamics)."""
    b1 = Body("a", 3.0, [0.05, -0.2, 0.02], [0.04, 0.03, 0.05, 0.002, -0.001, 0.003])
    b2 = Body("b", 1.2, [0.0, -0.1, 0.03], [0.01, 0.015, 0.012, 0.0005, 0.0002, -0.0004])
    b3 = Body("c", 0.7, [0.02, -0.05, 0.0], [0.004, 0.003, 0.005, 0.0001, 0.0, 0.0002])
    j1 = Joint("ja", "GimbalJoint", OffsetFrame("g_ja", "ground", [0, 1, 0], [0.1, 0.2, 0.3]),
               OffsetFrame("a_ja", "a"), [Coordinate("r1", 0.3), Coordinate("r2", -0.2),
                                          Coordinate("r3", 0.4)])
    j2 = Joint("jb", "SliderJoint", OffsetFrame("a_jb", "a", [0.0, -0.4, 0.0], [0.0, 0.0, -1.2]),
               OffsetFrame("b_jb", "b"), [Coordinate("s", 0.05, motion_type="translational")])
    j3 = Joint("jc", "PinJoint", OffsetFrame("b_jc", "b", [0.0, -0.2, 0.05], [0.4, -0.3, 0.2]),
               OffsetFrame("c_jc", "c", [0.01, 0.02, 0.0], [0.1, 0.0, 0.0]), [Coordinate("p", 0.7)])
    return Model("chain3d", {"a": b1, "b": b2, "c": b3}, [j1, j2, j3])


def exact_pendulum(t, theta0, omega0):
    """theta(t) of theta'' = -omega0^2 sin(theta) released from rest at theta0 (|theta0| < pi)."""
    k = math.sin(abs(theta0) / 2)
    K = ellipk(k * k)
    sn, _, _, _ = ellipj(K - omega0 * np.asarray(t), k * k)
    return math.copysign(1.0, theta0) * 2 * np.arcsin(k * sn)


def _drift(res) -> float:
    """Largest change of total energy over the run, relative to max(|E0|, max kinetic energy)."""
    E = res.total_energy
    return float(np.abs(E - E[0]).max() / max(abs(E[0]), res.kinetic_energy.max()))


# ------------------------------------------------------------------ closed forms
@pytest.mark.parametrize("method", ["cvodes", "idas", "collocation", "adams"])
def test_pendulum_exact_elliptic_solution(method):
    m, lc, izz = 2.0, 0.4, 0.03
    theta0 = 2.0  # rad: far from the small-angle regime
    fd = ForwardDynamics(pendulum(m, lc, izz))
    opts = {"steps_per_output": 8} if method == "collocation" else {}
    res = fd.simulate({"q": theta0}, None, (0.0, 1.0), 0.01, method=method, accuracy=1e-10, **opts)
    omega0 = math.sqrt(m * G * lc / (izz + m * lc ** 2))
    ref = exact_pendulum(res.time, theta0, omega0)
    tol = 1e-7 if method != "collocation" else 1e-6
    np.testing.assert_allclose(res.coordinate("q"), ref, rtol=0, atol=tol)
    assert _drift(res) < 1e-6


@pytest.mark.parametrize("scale", [1.0, 0.4, 0.0])
def test_free_fall_under_scaled_gravity(scale):
    fd = ForwardDynamics(slider_block(), gravity_scale=scale)
    res = fd.simulate(None, {"y": 0.7}, (0.2, 0.7), 0.05, accuracy=1e-10)
    t = res.time - 0.2
    np.testing.assert_allclose(res.coordinate("y"), 1.0 + 0.7 * t - 0.5 * scale * G * t ** 2,
                               rtol=0, atol=1e-9)
    np.testing.assert_allclose(res.speed("y"), 0.7 - scale * G * t, rtol=0, atol=1e-9)
    np.testing.assert_allclose(res.udot[:, 0], -scale * G, rtol=0, atol=1e-9)
    np.testing.assert_allclose(res.gravity, [0, -scale * G, 0])
    assert res.time[0] == pytest.approx(0.2) and res.time[-1] == pytest.approx(0.7)


def _slider_pendulum(a: float, m_s=2.0, m_p=1.0, lc=0.3, izz=0.02) -> Model:
    """A pendulum hanging from a block whose height is prescribed y(t) = a t^2."""
    model = slider_block(m_s, 0.0)
    c = model.joints[0].coordinates[0]
    c.prescribed, c.prescribed_function = True, PolynomialFunction((a, 0.0, 0.0))
    model.bodies["bob"] = Body("bob", m_p, [0, -lc, 0], [0.01, 0.01, izz, 0, 0, 0])
    swing = _pin("swing", "block", "bob", coord="theta", q0=1.2)
    swing.parent_frame.orientation[:] = [0, 0, -math.pi / 2]  # undo the slider frame's turn
    model.joints.append(swing)
    return model


def test_prescribed_slider_gives_effective_gravity():
    a, m_s, m_p, lc, izz = 1.5, 2.0, 1.0, 0.3, 0.02
    fd = ForwardDynamics(_slider_pendulum(a, m_s, m_p, lc, izz))
    assert fd.prescribed == ["y"] and fd.free == ["theta"]
    res = fd.simulate(None, None, (0.0, 0.8), 0.01, accuracy=1e-10)
    t = res.time
    np.testing.assert_allclose(res.coordinate("y"), a * t ** 2, atol=1e-14)
    np.testing.assert_allclose(res.speed("y"), 2 * a * t, atol=1e-14)
    # in the frame accelerating up at 2a the bob feels gravity g + 2a
    omega0 = math.sqrt(m_p * (G + 2 * a) * lc / (izz + m_p * lc ** 2))
    np.testing.assert_allclose(res.coordinate("theta"), exact_pendulum(t, 1.2, omega0), atol=1e-7)
    # force holding the slider on its motion: Newton's second law on both bodies, vertically
    th, w, al = res.coordinate("theta"), res.speed("theta"), res.udot[:, 1]
    ybob_dd = 2 * a + lc * (al * np.sin(th) + w ** 2 * np.cos(th))
    ref = m_s * (2 * a + G) + m_p * (ybob_dd + G)
    np.testing.assert_allclose(res.tau_constraint[:, 0], ref, rtol=1e-9, atol=1e-9)
    assert np.all(res.tau_constraint[:, 1] == 0)


def test_locked_joint_makes_a_rigid_compound_pendulum():
    m1, m2, l1, lc1, lc2, i1, i2 = 2.0, 1.5, 0.8, 0.35, 0.25, 0.05, 0.03
    q2 = 0.6
    model = double_pendulum(m1, m2, l1, lc1, lc2, i1, i2)
    fd = ForwardDynamics(model, locked=["q2"])
    res = fd.simulate({"q1": 1.3, "q2": q2}, {"q2": 5.0}, (0.0, 1.0), 0.01, accuracy=1e-10)
    np.testing.assert_array_equal(res.coordinate("q2"), q2)
    np.testing.assert_array_equal(res.speed("q2"), 0.0)
    # the rigid body: COM of link2 at (l1 + lc2 R(q2)) from the pivot, in link1's frame
    c2 = np.array([0, -l1]) + lc2 * np.array([math.sin(q2), -math.cos(q2)])
    c1 = np.array([0, -lc1])
    mc = m1 * c1 + m2 * c2
    I_o = i1 + i2 + m1 * lc1 ** 2 + m2 * (c2 @ c2)
    offset = math.atan2(mc[0], -mc[1])  # angle of the COM from the downward vertical
    omega0 = math.sqrt(G * np.linalg.norm(mc) / I_o)
    ref = exact_pendulum(res.time, 1.3 + offset, omega0) - offset
    np.testing.assert_allclose(res.coordinate("q1"), ref, atol=1e-7)
    assert _drift(res) < 1e-6


# ------------------------------------------------------------------ energy and methods
@pytest.mark.parametrize("method", ["cvodes", "idas", "collocation", "adams"])
def test_energy_conserved_without_damping_or_contact(method):
    for model in (double_pendulum(), chain3d()):
        fd = ForwardDynamics(model)
        opts = {"steps_per_output": 10, "collocation_degree": 4} if method == "collocation" else {}
        res = fd.simulate(None, None, (0.0, 1.0), 0.01, method=method, accuracy=1e-10, **opts)
        assert res.kinetic_energy.max() > 0.5  # it moves
        assert _drift(res) < 1e-6, (model.name, method, _drift(res))


def test_integrators_agree():
    fd = ForwardDynamics(chain3d())
    runs = [fd.simulate(None, None, (0.0, 0.5), 0.01, method=m, accuracy=1e-10,
                        **({"steps_per_output": 10} if m == "collocation" else {}))
            for m in ("cvodes", "idas", "collocation", "adams")]
    for r in runs[1:]:
        np.testing.assert_allclose(r.q, runs[0].q, atol=1e-6)
    assert runs[0].stats["nsteps"] > 10


def test_energy_matches_closed_form_for_the_pendulum():
    m, lc, izz = 2.0, 0.4, 0.03
    fd = ForwardDynamics(pendulum(m, lc, izz))
    res = fd.simulate({"q": 0.5}, {"q": 1.0}, (0.0, 0.3), 0.1, accuracy=1e-10)
    q, u = res.coordinate("q"), res.speed("q")
    np.testing.assert_allclose(res.kinetic_energy, 0.5 * (izz + m * lc ** 2) * u ** 2, rtol=1e-12)
    np.testing.assert_allclose(res.potential_energy, -m * G * lc * np.cos(q), rtol=1e-12)


def test_applied_forces_plug_in_as_a_function_of_q_u_t():
    """A damper as an AppliedForces term: the energy lost is the integral of its power."""
    model = pendulum()
    q, u, t = ca.SX.sym("q", 1), ca.SX.sym("u", 1), ca.SX.sym("t")
    c = 0.8
    f = ca.Function("damper", [q, u, t], [-c * u, c * u * u], ["q", "u", "t"], ["tau", "power"])
    fd = ForwardDynamics(model, [AppliedForces(f, labels={"power": ["damper.dissipated_power"]})])
    res = fd.simulate({"q": 1.0}, None, (0.0, 1.0), 0.001, accuracy=1e-10)
    np.testing.assert_allclose(res.tau_applied[:, 0], -c * res.speed("q"), atol=1e-15)
    # energy lost = integral of the dissipated power (Simpson's rule on the 1 ms grid)
    P = res.outputs["damper.dissipated_power"]
    lost = cumulative_simpson(P, x=res.time, initial=0.0)
    np.testing.assert_allclose(res.total_energy[0] - res.total_energy, lost, atol=1e-7)
    assert res.total_energy[-1] < res.total_energy[0] - 0.1


# ------------------------------------------------------------------ stopping unstable runs
def _cubic_spring(k: float, monitor_limit=None) -> AppliedForces:
    q, u, t = ca.SX.sym("q", 1), ca.SX.sym("u", 1), ca.SX.sym("t")
    f = ca.Function("runaway", [q, u, t], [k * q ** 3, q], ["q", "u", "t"], ["tau", "stretch"])
    mons = [Monitor("stretch", 0, monitor_limit, "runaway_spring", "stretch (m)")] if monitor_limit else []
    return AppliedForces(f, labels={"stretch": ["runaway_spring.stretch"]}, elements=("runaway_spring",),
                         monitors=mons)


def test_finite_time_blow_up_stops_with_the_time():
    m, k, s0 = 3.0, 30.0, 0.5
    # m s'' = k s^3 from rest at s0 reaches infinity at t* = sqrt(2m/k)/s0 * int_1^inf dx/sqrt(x^4-1)
    t_star = math.sqrt(2 * m / k) / s0 * quad(lambda x: 1 / math.sqrt(x ** 4 - 1), 1, np.inf)[0]
    fd = ForwardDynamics(slider_block(m, s0), [_cubic_spring(k)], gravity_scale=0.0)
    step = 0.01
    with pytest.raises(SimulationError) as ei:
        fd.simulate(None, None, (0.0, 3.0), step, accuracy=1e-8)
    e = ei.value
    assert t_star - 2 * step < e.time <= t_star + 1e-9
    assert "stopped" in str(e) and f"{e.time:.6g}" in str(e)
    assert e.partial is not None and e.partial.time[-1] == pytest.approx(e.time)
    assert np.all(np.isfinite(e.partial.q))


def test_monitor_stops_a_runaway_with_the_element():
    m, k, s0 = 3.0, 30.0, 0.5
    fd = ForwardDynamics(slider_block(m, s0), [_cubic_spring(k, monitor_limit=2.0)], gravity_scale=0.0)
    with pytest.raises(SimulationError) as ei:
        fd.simulate(None, None, (0.0, 3.0), 0.01, accuracy=1e-8)
    e = ei.value
    assert e.element == "runaway_spring"
    assert "runaway_spring" in str(e) and "stretch (m)" in str(e)
    # the first reporting time with stretch > 2 m, from the energy integral of the motion
    w = math.sqrt(k / (2 * m))
    t_cross = quad(lambda s: 1 / (w * math.sqrt(s ** 4 - s0 ** 4)), s0, 2.0)[0]
    assert e.time == pytest.approx(math.ceil(t_cross / 0.01 - 1e-6) * 0.01, abs=1e-9)
    assert e.partial.outputs["runaway_spring.stretch"].max() <= 2.0


def test_monitor_on_penetration_gives_the_analytic_time():
    q, u, t = ca.SX.sym("q", 1), ca.SX.sym("u", 1), ca.SX.sym("t")
    f = ca.Function("floor", [q, u, t], [ca.SX.zeros(1), -q], ["q", "u", "t"], ["tau", "depth"])
    af = AppliedForces(f, labels={"depth": ["floor.penetration"]},
                       monitors=[Monitor("depth", 0, 0.01, "floor", "penetration (m)")])
    fd = ForwardDynamics(slider_block(1.0, 0.2), [af])
    with pytest.raises(SimulationError) as ei:
        fd.simulate(None, None, (0.0, 1.0), 0.001, accuracy=1e-10)
    t_hit = math.sqrt(2 * 0.21 / G)
    assert ei.value.time == pytest.approx(math.ceil(t_hit / 0.001) * 0.001, abs=1e-9)
    assert ei.value.element == "floor" and "unstable" in str(ei.value)


# ------------------------------------------------------------------ model checks
def test_uninterpreted_components_stop_the_constructor():
    model = double_pendulum()
    model.other_xml["ForceSet"] = [
        '<PointToPointSpring name="spring"><stiffness>10</stiffness></PointToPointSpring>',
        '<CoordinateActuator name="act"><coordinate>q1</coordinate></CoordinateActuator>',
        '<PathSpring name="off"><appliesForce>false</appliesForce></PathSpring>']
    with pytest.raises(ValueError, match=r"force element 'spring' \(PointToPointSpring\) at /forceset/spring") as ei:
        ForwardDynamics(model)
    assert "act" not in str(ei.value) and "off" not in str(ei.value)
    assert "--ignore-component spring" in str(ei.value)
    assert isinstance(ei.value, UninterpretedComponentError)  # the engine's rule
    ForwardDynamics(model, ignore=["spring"])  # knowingly without it
    model.ignored_components = {"spring"}  # as --ignore-component sets it
    ForwardDynamics(model)
    model.ignored_components = set()
    model.other_xml["ControllerSet"] = ['<PrescribedController name="ctl"/>']
    with pytest.raises(ValueError, match="actuator 'act'") as ei:  # a controlled actuator acts
        ForwardDynamics(model, ignore=["spring"])
    assert "controller 'ctl'" in str(ei.value)
    ForwardDynamics(model, ignore=["spring", "ctl"])  # no controller: the actuator's control is 0
    model.other_xml.pop("ControllerSet")
    model.other_xml["ConstraintSet"] = ['<WeldConstraint name="weld"/>']
    with pytest.raises(ValueError, match="constraint 'weld'"):
        ForwardDynamics(model, ignore=["spring"])


def test_bad_arguments():
    fd = ForwardDynamics(pendulum())
    with pytest.raises(ValueError, match="whole number"):
        fd.simulate(None, None, (0, 0.105), 0.01)
    with pytest.raises(ValueError, match="integrator 'rk45'"):
        fd.simulate(None, None, (0, 0.1), 0.01, method="rk45")
    with pytest.raises(ValueError, match="not in model"):
        ForwardDynamics(pendulum(), locked=["knee"])
    model = _slider_pendulum(1.0)
    with pytest.raises(ValueError, match="both locked and prescribed"):
        ForwardDynamics(model, locked=["y"])


# ------------------------------------------------------------------ settings, files, CLI
def _write_config(tmp_path, text: str):
    p = tmp_path / "simulate.yaml"
    p.write_text(text)
    return p


def test_settings_from_yaml_and_errors(tmp_path):
    cfg = _write_config(tmp_path, """
simulate:
  time_range: [0, 0.2]
  report_interval: 0.01
  gravity_scale: 0.6
  integrator: idas
  accuracy: 1.0e-9
  initial: {coordinates: {q1: 30}, speeds: {q2: -90}}
  locked: [q2]
""")
    s = read_simulate_config(cfg)
    assert s.time_range == (0.0, 0.2) and s.integrator == "idas" and s.gravity_scale == 0.6
    assert s.initial_in_degrees and s.initial_coordinates == {"q1": 30.0} and s.locked == ["q2"]
    with pytest.raises(FootmsInputError, match=r"'gravity_scal' \(did you mean 'gravity_scale'\?\)"):
        settings_from_mapping({"gravity_scal": 1}, where="x.yaml")
    with pytest.raises(FootmsInputError, match="integrator 'euler'"):
        settings_from_mapping({"integrator": "euler"})
    with pytest.raises(FootmsInputError, match="time_range end"):
        settings_from_mapping({"time_range": [1, 0]})
    with pytest.raises(FootmsInputError, match="not found"):
        settings_from_mapping({"initial": {"motion": "missing.mot"}}, base=tmp_path)
    res = simulate(double_pendulum(), s)
    f = res.forward
    assert f.locked == ["q2"] and f.gravity[1] == pytest.approx(-0.6 * G)
    assert f.q[0, 0] == pytest.approx(math.radians(30)) and np.all(f.u[:, 1] == 0)
    with pytest.raises(FootmsInputError, match="'q3' is not a coordinate"):
        simulate(double_pendulum(), SimulateSettings(initial_coordinates={"q3": 1.0}))


def _sine_motion(tmp_path, name="motion.mot"):
    t = np.arange(0, 1.0001, 0.01)
    q1 = 40 * np.sin(2 * t) + 10  # degrees
    q2 = -20 * np.cos(3 * t)
    p = tmp_path / name
    write_mot(p, Table(["time", "q1", "q2"], np.column_stack([t, q1, q2]), name="ik", in_degrees=True))
    return p


def test_initial_state_from_an_ik_frame_and_prescribed_motion(tmp_path):
    mot = _sine_motion(tmp_path)
    s = settings_from_mapping({"time_range": [0.2, 0.6], "report_interval": 0.01,
                               "initial": {"motion": mot.name, "time": 0.25},
                               "prescribed": {"motion": mot.name, "coordinates": ["q1"]}},
                              base=tmp_path)
    res = simulate(double_pendulum(), s).forward
    assert res.prescribed == ["q1"] and res.free == ["q2"]
    # q1 follows the motion (natural cubic spline through 10 ms samples of a sine)
    np.testing.assert_allclose(np.rad2deg(res.coordinate("q1")), 40 * np.sin(2 * res.time) + 10,
                               atol=2e-4)
    np.testing.assert_allclose(np.rad2deg(res.speed("q1")), 80 * np.cos(2 * res.time), atol=2e-2)
    # q2 starts at the frame at 0.25 s, with the motion's speed there
    s2 = settings_from_mapping({"time_range": [0.25, 0.3], "report_interval": 0.05,
                                "initial": {"motion": mot.name}}, base=tmp_path)
    r2 = simulate(double_pendulum(), s2).forward
    assert np.rad2deg(r2.q[0, 1]) == pytest.approx(-20 * math.cos(0.75), abs=1e-5)
    assert np.rad2deg(r2.u[0, 1]) == pytest.approx(60 * math.sin(0.75), abs=1e-3)
    bad = settings_from_mapping({"time_range": [0.5, 1.5], "prescribed": {
        "motion": mot.name, "coordinates": ["q1"]}}, base=tmp_path)
    with pytest.raises(FootmsInputError, match="covers 0-1 s"):
        simulate(double_pendulum(), bad)


def test_write_simulation_uses_opensim_state_names(tmp_path):
    s = SimulateSettings(time_range=(0, 0.1), report_interval=0.01, locked=["q2"], name="run")
    res = simulate(double_pendulum(), s)
    paths = write_simulation(res, tmp_path)
    st = read_storage(paths["states"])
    assert st.columns == ["time", "/jointset/j1/q1/value", "/jointset/j1/q1/speed",
                          "/jointset/j2/q2/value", "/jointset/j2/q2/speed"]
    assert st.in_degrees is False
    np.testing.assert_allclose(st.column("/jointset/j1/q1/value"), res.forward.q[:, 0], rtol=1e-15)
    gf = read_storage(paths["generalized_forces"])
    assert gf.columns == ["time", "q1_moment", "q2_moment", "q2_moment_constraint"]
    en = read_storage(paths["energy"])
    np.testing.assert_allclose(en.column("total_energy"), res.forward.total_energy, rtol=1e-14)
    assert paths["figure"].stat().st_size > 10000
    assert "forces" not in paths
    jr = read_storage(paths["joint_reactions"])
    assert jr.columns[1:10] == [f"j1_on_link1_in_ground_{c}" for c in
                                ("fx", "fy", "fz", "mx", "my", "mz", "px", "py", "pz")]


def test_cli_simulate(tmp_path):
    from click.testing import CliRunner

    from cli.main import main
    from footms.io.osim import write_osim

    model = tmp_path / "dp.osim"
    write_osim(double_pendulum(), model)
    cfg = _write_config(tmp_path, "simulate:\n  time_range: [0, 0.2]\n  report_interval: 0.01\n"
                                  "  initial: {coordinates: {q1: 20}}\n  figure: false\n")
    out = tmp_path / "out"
    r = CliRunner().invoke(main, ["simulate", str(model), "--config", str(cfg), "--out", str(out),
                                  "--gravity-scale", "0.5", "--name", "half"])
    assert r.exit_code == 0, r.output
    assert "gravity x 0.5" in r.output
    assert sorted(p.name for p in out.iterdir()) == [
        "half_energy.sto", "half_generalized_forces.sto", "half_joint_reactions.sto",
        "half_states.sto"]
    bad = _write_config(tmp_path, "simulate:\n  locked: [q9]\n")
    r = CliRunner().invoke(main, ["simulate", str(model), "--config", str(bad), "--out",
                                  str(tmp_path / "bad")])
    assert r.exit_code != 0 and "'q9' is not a coordinate" in r.output
    assert "Traceback" not in r.output
    assert not (tmp_path / "bad").exists() or not any((tmp_path / "bad").iterdir())


def test_compiled_equations_give_the_same_motion(tmp_path, monkeypatch):
    import shutil

    if not (shutil.which("gcc") or shutil.which("cc")):
        pytest.skip("needs a C compiler")
    monkeypatch.setenv("FOOTMS_CACHE_DIR", str(tmp_path / "cache"))
    ref = ForwardDynamics(double_pendulum()).simulate(None, None, (0, 0.5), 0.01, accuracy=1e-10)
    for method in ("cvodes", "idas", "adams"):
        fd = ForwardDynamics(double_pendulum(), compile=True)
        res = fd.simulate(None, None, (0, 0.5), 0.01, method=method, accuracy=1e-10)
        np.testing.assert_allclose(res.q, ref.q, atol=1e-8)
        np.testing.assert_allclose(res.udot, ref.udot, atol=1e-6)
    assert any((tmp_path / "cache" / "native").glob("footms_forward_ode_*.so"))  # the native-code cache
    assert any((tmp_path / "cache" / "native").glob("footms_forward_dae_*.so"))
    # footms' default (compile=None) follows $FOOTMS_NATIVE: auto uses native code for a small model
    # (here from the cache just filled), off the virtual machine; same motion either way
    for mode, native in (("auto", True), ("off", False)):
        monkeypatch.setenv("FOOTMS_NATIVE", mode)
        fd = ForwardDynamics(double_pendulum())
        res = fd.simulate(None, None, (0, 0.5), 0.01, accuracy=1e-10)
        assert (fd._compiled["ode"].class_name() == "External") is native, mode
        np.testing.assert_allclose(res.q, ref.q, atol=1e-8)


def test_gravity_scale_per_run_reuses_the_integrator():
    fd = ForwardDynamics(slider_block())
    a = fd.simulate(None, None, (0, 0.2), 0.1, gravity_scale=0.2)
    b = fd.simulate(None, None, (0, 0.2), 0.1)
    assert len(fd._integrators) == 1
    np.testing.assert_allclose(a.udot[:, 0], -0.2 * G, atol=1e-12)
    np.testing.assert_allclose(b.udot[:, 0], -G, atol=1e-12)
    np.testing.assert_allclose(a.gravity, [0, -0.2 * G, 0])


def test_ellipsoid_contact_comes_to_rest_at_the_analytic_depth():
    """A block on a vertical slider with an ellipsoidal pad (seed 004's contact, no OpenSim
    equivalent) dropped on the floor: once damped out, k V = m g, with V the analytic cap volume
    pi a b c t^2 (3 - t) / 3 at normalized depth t."""
    from scipy.optimize import brentq

    from footms.model.forces import ContactEllipsoid, ContactHalfSpace, EllipsoidContact

    m, k, radii = 2.0, 4e6, (0.03, 0.015, 0.02)  # kg, N/m^3, m (b = 15 mm along the normal)
    model = slider_block(m, 0.03)
    model.contact_geometry["floor"] = ContactHalfSpace(name="floor", body="ground",
                                                       orientation=[0, 0, -math.pi / 2])
    model.contact_geometry["pad"] = ContactEllipsoid(name="pad", body="block", radii=radii,
                                                     orientation=[0, 0, -math.pi / 2])
    model.forces.append(EllipsoidContact(name="pad_contact", ellipsoid="pad", half_space="floor",
                                         stiffness=k, dissipation=20.0, friction=0.0))
    fd = ForwardDynamics(model)
    res = fd.simulate(None, None, (0, 1.5), 0.01, accuracy=1e-9)
    a, b, c = radii
    t = brentq(lambda t: k * math.pi * a * b * c * t * t * (3 - t) / 3 - m * G, 1e-9, 1.0)
    # the block frame is turned so that its x is up: the pad's normal extent is its y radius, b
    assert res.coordinate("y")[-1] == pytest.approx(b - t * b, abs=1e-7)
    assert res.speed("y")[-1] == pytest.approx(0.0, abs=1e-5)
    fy = [v for lab, v in res.outputs.items() if lab.startswith("pad_contact") and lab.endswith("force.Y")
          and "HalfSpace" not in lab]
    assert fy and fy[0][-1] == pytest.approx(m * G, rel=1e-5)
    assert res.outputs["pad_contact.pad.penetration"][-1] == pytest.approx(t, rel=1e-6)


def test_coupler_refusals_name_the_constraint():
    """A coupler-driven coordinate cannot be locked; a constraint type forward dynamics does not
    simulate stops the run by name."""
    from dataclasses import dataclass

    model = double_pendulum()
    model.constraints = [CoordinateCouplerConstraint("q2_follows_q1", ["q1"], "q2",
                                                     LinearFunction(0.5, 0.0))]
    fd = ForwardDynamics(model)
    assert fd.free == ["q1"] and fd.dependent == ["q2"]
    with pytest.raises(ValueError, match="driven by coupler 'q2_follows_q1'"):
        ForwardDynamics(model, locked=["q2"])

    @dataclass
    class Weld:
        name: str
        enforced: bool = True

    model.constraints = [Weld("weld_it")]
    with pytest.raises(ValueError, match=r"constraint 'weld_it' \(Weld\)"):
        ForwardDynamics(model)
    model.constraints = [Weld("off", enforced=False)]
    ForwardDynamics(model)


def test_coupler_with_zero_slope_is_a_lock_and_conserves_energy():
    """q2 = 0 q1 - 0.5 holds q2 as a lock does (the same motion); with slope 0.7 the coupled
    pendulum follows its coupler exactly and conserves its total energy (ideal constraint)."""
    model = double_pendulum()
    model.constraints = [CoordinateCouplerConstraint("hold", ["q1"], "q2", LinearFunction(0.0, -0.5))]
    coupled = ForwardDynamics(model).simulate({"q1": 1.0, "q2": -0.5}, None, (0, 0.5), 0.01,
                                              accuracy=1e-10)
    locked = ForwardDynamics(double_pendulum(), locked=["q2"]).simulate(
        {"q1": 1.0, "q2": -0.5}, None, (0, 0.5), 0.01, accuracy=1e-10)
    assert coupled.dependent == ["q2"]
    np.testing.assert_allclose(coupled.q, locked.q, atol=1e-8)
    model.constraints[0].function = LinearFunction(0.7, -0.5)
    res = ForwardDynamics(model).simulate({"q1": 1.0}, None, (0, 0.5), 0.01, accuracy=1e-10)
    np.testing.assert_allclose(res.coordinate("q2"), 0.7 * res.coordinate("q1") - 0.5, atol=1e-12)
    np.testing.assert_allclose(res.speed("q2"), 0.7 * res.speed("q1"), atol=1e-12)
    assert res.kinetic_energy.max() > 1.0
    assert _drift(res) < 1e-7
