"""Force elements: Lepton expressions, .osim round trip, generalized forces against OpenSim 4.6.

The oracle (tests/oracle/opensim_forces.py) computes each element's
generalized force in OpenSim as the difference of two
InverseDynamicsSolver solutions (all elements off; only that element on)
at the same states, with every coordinate unlocked and muscles off.
"""
from __future__ import annotations

import dataclasses
import json
import math
import warnings
import zlib

import casadi as ca
import numpy as np
import pytest

from footms.engine.forces import ForceSet, expression_casadi
from footms.io.errors import FootmsInputError
from footms.io.osim import model_to_xml, read_osim, write_osim
from footms.model import (
    CoordinateLimitForce,
    ExpressionBasedCoordinateForce,
    HuntCrossleyForce,
    JointResistance,
    PointToPointSpring,
    SmoothSphereHalfSpaceForce,
    SpringGeneralizedForce,
)
from footms.model.expression import ExpressionError, parse_expression

from tests.conftest import need_shared
from tests.forces_support import (
    MODELS,
    limit_states,
    random_states,
    sphere_plane_pairs,
    states_in_contact,
    write_states,
)
from tests.oracle import need_opensim, run_oracle

REL = 1e-9  # relative to the element's largest generalized force over the states


def _value(text: str, q: float = 0.3, qdot: float = -0.7) -> float:
    tree = parse_expression("".join(text.split()), ("q", "qdot"))
    return float(ca.evalf(expression_casadi(tree, {"q": ca.DM(q), "qdot": ca.DM(qdot)})))


# ----------------------------------------------------------------- Lepton expressions
@pytest.mark.parametrize("text, expected", [
    ("2^3^2", 512.0),                  # ^ is right associative
    ("-2^2", -4.0),                    # unary minus binds below ^
    ("-2*3", -6.0),
    ("2*-3", -6.0),
    ("1-2-3", -4.0),                   # left associative
    ("8/2/2", 2.0),
    ("2+3*4^2", 50.0),
    ("1.5e1+.5", 15.5),
    ("step(0)+step(-1e-300)", 1.0),
    ("delta(0)+delta(1)", 1.0),
    ("min(1,2)+max(1,2)", 3.0),
    ("square(3)+cube(2)+recip(4)", 17.25),
    ("abs(-2)+sqrt(16)", 6.0),
    ("sec(0)+csc(pi2)+cot(pi4);pi2=1.5707963267948966;pi4=0.7853981633974483", 3.0),
    ("a*b; a=q*2; b=3", 1.8),          # subexpressions (q = 0.3)
    ("erf(0.5)+erfc(0.5)", 1.0),
    ("exp(log(3))", 3.0),
    ("-10*(q-0.2)-0.5*qdot", -0.65),
    ("q^2", 0.09),
    ("(-q)^3", -0.027),
])
def test_lepton_expression_values(text, expected):
    assert _value(text) == pytest.approx(expected, rel=1e-14, abs=1e-15)


@pytest.mark.parametrize("q", [-1.3, -0.2, 0.0, 0.4, 2.0])
def test_lepton_functions_match_numpy(q):
    from scipy.special import erf

    text = ("sin(q)+cos(q)+tan(q)+atan(q)+sinh(q)+cosh(q)+tanh(q)+exp(q)+erf(q)"
            "+asin(q/3)+acos(q/3)+log(q^2+1)")
    ref = (math.sin(q) + math.cos(q) + math.tan(q) + math.atan(q) + math.sinh(q) + math.cosh(q)
           + math.tanh(q) + math.exp(q) + erf(q) + math.asin(q / 3) + math.acos(q / 3)
           + math.log(q * q + 1))
    assert _value(text, q) == pytest.approx(ref, rel=1e-14)


@pytest.mark.parametrize("text, match", [
    ("foo(q)", "unknown function 'foo'"),
    ("q+", "unexpected end"),
    ("(q+1", "unbalanced parentheses"),
    ("q*x", "unknown variable"),
    ("min(q)", "takes 2 argument"),
    ("sin(q,1)", "takes 1 argument"),
    ("q 1", "unexpected text"),
    ("q;=3", "does not specify a name"),
])
def test_lepton_errors_are_named(text, match):
    with pytest.raises(ExpressionError, match=match):
        parse_expression(text, ("q", "qdot"))


def test_bad_expression_in_osim_names_file_and_force(tmp_path):
    path = need_shared(MODELS / "Pendulum" / "double_pendulum.osim")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = read_osim(path)
    m.forces.append(ExpressionBasedCoordinateForce(name="bad", coordinate="q1", expression="2*foo(q)"))
    out = tmp_path / "bad.osim"
    write_osim(m, out)
    with pytest.raises(FootmsInputError, match=r"bad\.osim: /forceset/bad: .*unknown function 'foo'"):
        read_osim(out)


# ----------------------------------------------------------------- data and round trip
def _read(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return read_osim(path)


def _same(a, b) -> bool:
    if dataclasses.is_dataclass(a):
        return type(a) is type(b) and all(_same(getattr(a, f.name), getattr(b, f.name))
                                          for f in dataclasses.fields(a))
    if isinstance(a, np.ndarray):
        return np.array_equal(a, b)
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    return a == b


FORCE_MODELS = [
    "ToyLanding/ToyLandingModel.osim",
    "ToyLanding/ToyLandingModel_AFO.osim",
    "Gait10dof18musc/subject01_metabolics_spring.osim",
    "Gait10dof18musc/subject01_metabolics_path_spring.osim",
    "BouncingBlock/bouncing_block.osim",
    "Jumper/DynamicJumperModel.osim",
    "WalkerModel/WalkerModel.osim",
    "WalkerModel/WalkerModelTerrain.osim",
]


@pytest.mark.parametrize("name", FORCE_MODELS)
def test_force_elements_are_read_and_round_trip(name, tmp_path):
    m = _read(need_shared(MODELS / name))
    assert m.forces, "no force element was interpreted"
    assert not m.other_xml.get("ForceSet"), "force elements left uninterpreted"
    out = write_osim(m, tmp_path / "m.osim")
    again = _read(out)
    assert _same(m.forces, again.forces)
    assert _same(m.contact_geometry, again.contact_geometry)
    assert model_to_xml(again) == model_to_xml(m)


def test_toylanding_values_are_si():
    m = _read(need_shared(MODELS / "ToyLanding" / "ToyLandingModel.osim"))
    lim = {f.name: f for f in m.forces}["LumbarExtensionLimit"]
    assert isinstance(lim, CoordinateLimitForce)
    assert lim.upper_limit == 25 * math.pi / 180 and lim.lower_limit == -35 * math.pi / 180
    assert lim.upper_stiffness == 20 / (math.pi / 180)  # 20 N·m/deg
    bush = {f.name: f for f in m.forces}["ankle_r_bushing"]
    assert bush.frame1.parent == "tibia_r" and np.allclose(bush.frame1.translation, [0, -0.43, 0])
    hc = {f.name: f for f in m.forces}["foot_r"]
    assert hc.contact_parameters[0].geometry == ["platform_surface", "heel_r", "ball_big_toe_r",
                                                 "small_toe_r"]
    assert m.contact_geometry["heel_r"].radius == 0.03


def test_joint_resistance_round_trips_through_its_expression(tmp_path):
    m = _read(need_shared(MODELS / "Pendulum" / "double_pendulum.osim"))
    jr = JointResistance(name="jr", coordinate="q2", min_angle=-0.7, max_angle=0.45,
                         neutral_angle=0.05, stiffness=12.5, exponent=3.0, damping=0.25)
    m.forces.append(jr)
    text = model_to_xml(m)
    assert "<ExpressionBasedCoordinateForce name=\"jr\">" in text
    again = _read(write_osim(m, tmp_path / "jr.osim"))
    assert _same(again.forces[-1], jr)
    # new numbers in the same form are read as that JointResistance
    (tmp_path / "edit.osim").write_text(text.replace("-(0.25)*qdot", "-(0.5)*qdot"))
    assert _read(tmp_path / "edit.osim").forces[-1].damping == 0.5
    # another form is an ordinary ExpressionBasedCoordinateForce
    (tmp_path / "edit.osim").write_text(text.replace("-(0.25)*qdot", "-(0.25)*qdot*qdot"))
    edited = _read(tmp_path / "edit.osim").forces[-1]
    assert isinstance(edited, ExpressionBasedCoordinateForce)


def test_joint_resistance_curve():
    """Zero at neutral, -/+ k D at the limits with slope n k there, linear for n = 1."""
    m = _read(need_shared(MODELS / "Pendulum" / "double_pendulum.osim"))
    jr = JointResistance(name="jr", coordinate="q2", min_angle=-0.6, max_angle=0.5,
                         neutral_angle=0.1, stiffness=20.0, exponent=2.0, damping=0.0)
    m.forces = [jr]
    fs = ForceSet(m)
    Q = np.zeros((5, 2))
    Q[:, 1] = [0.1, 0.5, -0.6, 0.5 + 1e-6, 0.3]
    tau = fs.generalized_forces(Q, np.zeros_like(Q))[:, 1]
    assert tau[0] == 0
    assert tau[1] == pytest.approx(-20 * 0.4) and tau[2] == pytest.approx(20 * 0.7)
    assert (tau[3] - tau[1]) / 1e-6 == pytest.approx(-2 * 20, rel=1e-4)
    assert tau[4] == pytest.approx(-20 * 0.4 * 0.5 ** 2)
    with pytest.raises(ValueError, match="min_angle < neutral_angle < max_angle"):
        JointResistance(name="x", coordinate="q2", min_angle=0.2, max_angle=0.5, neutral_angle=0.1)


def test_forces_with_unknown_references_are_refused(tmp_path):
    m = _read(need_shared(MODELS / "Pendulum" / "double_pendulum.osim"))
    m.forces.append(SpringGeneralizedForce(name="s", coordinate="nope"))
    with pytest.raises(ValueError, match="force 's': coordinate 'nope' does not exist"):
        m.validate()
    m.forces[-1] = SmoothSphereHalfSpaceForce(name="c", sphere="ball", half_space="floor")
    with pytest.raises(ValueError, match="contact geometry 'ball' does not exist"):
        m.validate()


# ----------------------------------------------------------------- against OpenSim
def _compare(model, osim_path, Q, U, tmp_path, min_active: int = 1):
    states = write_states(tmp_path / "states.json", model, Q, U)
    out = tmp_path / "forces.json"
    run_oracle("opensim_forces.py", ["forces", osim_path, states, out])
    ref = json.loads(out.read_text())
    assert ref["coordinates"] == model.coordinate_names
    fs = ForceSet(model)
    lines, failures, active = [], [], 0
    for el in fs.elements:
        ours = fs.element_forces(el.name, Q, U)
        theirs = np.asarray(ref["elements"][el.name])
        peak = float(np.abs(theirs).max())
        err = float(np.abs(ours - theirs).max())
        active += peak > 0
        lines.append(f"  {type(el).__name__:30s} {el.name:24s} peak {peak:10.4g}  max|diff| {err:.3g}")
        if err > REL * max(peak, 1.0):
            failures.append(f"{el.name}: {err:.3g} (peak {peak:.4g})")
    labels, records = fs.contact_forces(Q, U)
    for el in fs.contact_elements():
        theirs = np.asarray(ref["records"][el.name])
        ours = records[:, [labels.index(x) for x in fs.record_labels(el)]]
        if not isinstance(el, HuntCrossleyForce):  # OpenSim labels HC records by frame name
            assert fs.record_labels(el) == ref["labels"][el.name]
        err = float(np.abs(ours - theirs).max())
        peak = float(np.abs(theirs).max())
        lines.append(f"  {'  record':30s} {el.name:24s} peak {peak:10.4g}  max|diff| {err:.3g}")
        if err > REL * max(peak, 1.0):
            failures.append(f"{el.name} record: {err:.3g} (peak {peak:.4g})")
    print(f"\n[footms vs OpenSim 4.6] generalized forces of {osim_path}:\n" + "\n".join(lines))
    assert not failures, "; ".join(failures)
    assert active >= min(min_active, len(fs.elements))
    return fs, ref


ORACLE_MODELS = [
    "ToyLanding/ToyLandingModel.osim",
    "ToyLanding/ToyLandingModel_AFO.osim",
    "Gait10dof18musc/subject01_metabolics_spring.osim",
    "Gait10dof18musc/subject01_metabolics_path_spring.osim",
    "Jumper/DynamicJumperModel.osim",
    "WalkerModel/WalkerModel.osim",
]


@pytest.mark.oracle
@pytest.mark.parametrize("name", ORACLE_MODELS)
def test_element_generalized_forces_match_opensim(name, tmp_path):
    need_opensim()
    path = need_shared(MODELS / name)
    m = _read(path)
    # a seed stable across processes (str hash is salted per process)
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    if m.contact_geometry:
        # every sphere-plane pair in contact in its own state (positive depth), so each element acts
        Q, U = states_in_contact(m, max(8, len(sphere_plane_pairs(m))), rng, depth=(0.0005, 0.008),
                                 each=True)
        Q2, U2 = random_states(m, 4, rng)
        Q, U = np.vstack([Q, Q2]), np.vstack([U, U2])
    else:
        Q, U = random_states(m, 10, rng, spread=1.2, speed=3.0)
    Q, U = limit_states(m, Q, U)
    fs, _ = _compare(m, path, Q, U, tmp_path, min_active=len(m.forces))
    # and the model footms writes gives OpenSim the same numbers
    written = write_osim(m, tmp_path / "written.osim")
    _compare(m, written, Q, U, tmp_path)


@pytest.mark.oracle
def test_contact_records_match_opensim(tmp_path):
    """Per-body contact force and torque (OpenSim's getRecordValues of HuntCrossleyForce)."""
    need_opensim()
    path = need_shared(MODELS / "ToyLanding" / "ToyLandingModel.osim")
    m = _read(path)
    Q, U = states_in_contact(m, 12, np.random.default_rng(7), each=True)
    fs, ref = _compare(m, path, Q, U, tmp_path)
    for el in fs.contact_elements():
        bodies, rec = fs.body_forces(el.name, Q, U)
        theirs = np.asarray(ref["records"][el.name])
        labels = ref["labels"][el.name]
        assert [lab.split(".")[1] for lab in labels[::6]] == bodies
        ours = rec.reshape(len(Q), -1)
        assert np.abs(theirs).max() > 10.0
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=REL * np.abs(theirs).max())


def _extended_toylanding():
    """ToyLanding without muscles plus one of each element the collection lacks."""
    m = _read(need_shared(MODELS / "ToyLanding" / "ToyLandingModel.osim"))
    m.muscles.clear()
    m.other_xml.pop("ControllerSet", None)
    m.forces += [
        SmoothSphereHalfSpaceForce(name="smooth_heel_l", sphere="heel_l", half_space="platform_surface",
                                   stiffness=2e6, dissipation=1.5, static_friction=0.8,
                                   dynamic_friction=0.6, viscous_friction=0.2, transition_velocity=0.05),
        SmoothSphereHalfSpaceForce(name="smooth_toe_l", sphere="ball_big_toe_l",
                                   half_space="platform_surface", stiffness=1e6, dissipation=0.0),
        ExpressionBasedCoordinateForce(
            name="expr_hip", coordinate="hip_flexion_r",
            expression="-20*(q-0.2)^3-0.5*qdot*abs(qdot)+3*sin(2*q)*exp(-q^2)+max(q,0.1)*step(qdot)"
                       "-sqrt(1+q^2)+min(1,cube(q))+tanh(qdot)/(2+cos(q))+a*q;a=square(qdot)"),
        SpringGeneralizedForce(name="spring_knee_l", coordinate="knee_angle_l", stiffness=30.0,
                               rest_length=-0.5, viscosity=2.0),
        JointResistance(name="resist_ankle_r", coordinate="ankle_angle_r", min_angle=-0.6,
                        max_angle=0.4, neutral_angle=0.05, stiffness=40.0, exponent=2.5, damping=1.5),
        PointToPointSpring(name="p2p", body1="pelvis", point1=[0.1, 0.0, 0.05], body2="tibia_r",
                           point2=[0.0, -0.2, 0.0], stiffness=500.0, rest_length=0.4),
    ]
    m.validate()
    return m


@pytest.mark.oracle
def test_written_elements_give_opensim_the_same_numbers(tmp_path):
    """SmoothSphereHalfSpaceForce, ExpressionBasedCoordinateForce, SpringGeneralizedForce,
    JointResistance (as its expression) and PointToPointSpring, written by footms."""
    need_opensim()
    m = _extended_toylanding()
    path = write_osim(m, tmp_path / "extended.osim")
    rng = np.random.default_rng(11)
    Q, U = states_in_contact(m, 10, rng, each=True)
    Q2, U2 = random_states(m, 4, rng, spread=1.0, speed=2.0)
    Q, U = limit_states(m, np.vstack([Q, Q2]), np.vstack([U, U2]))
    _compare(m, path, Q, U, tmp_path, min_active=len(m.forces))


@pytest.mark.oracle
@pytest.mark.parametrize("name", ["ToyLanding/ToyLandingModel_AFO.osim",
                                  "Gait10dof18musc/subject01_metabolics_path_spring.osim"])
def test_scaled_elements_match_opensims_scaling(name, tmp_path):
    """Bushing frames and PathSpring points scale; spring points and contact geometry do not."""
    need_opensim()
    from footms.leg.scale import scale_model

    path = need_shared(MODELS / name)
    m = _read(path)
    rng = np.random.default_rng(31)
    factors = {b: rng.uniform(0.8, 1.25, 3).tolist() for b in m.bodies}
    (tmp_path / "factors.json").write_text(json.dumps(factors))
    theirs = tmp_path / "scaled_by_opensim.osim"
    run_oracle("opensim_forces.py", ["scale", path, tmp_path / "factors.json", theirs])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ours = scale_model(m, factors)
    if ours.contact_geometry:
        Q, U = states_in_contact(ours, 8, rng, each=True)
    else:
        Q, U = random_states(ours, 8, rng, spread=1.0, speed=2.0)
    _compare(ours, theirs, Q, U, tmp_path)


def _two_point_states(m, n, rng):
    """ToyLanding poses with the right heel and big-toe spheres both in the platform (0.5-4 mm)."""
    from footms.engine.kinematic_model import KinematicModel

    from tests.forces_support import sphere_depth

    km = KinematicModel(m)
    g = m.contact_geometry
    ix = m.coordinate_index
    Q, U = random_states(m, n, rng, spread=0.3)
    moved = [ix("pelvis_ty"), ix("ankle_angle_r")]
    for q in Q:
        target = rng.uniform(0.0005, 0.004, 2)
        for _ in range(8):  # Newton on (pelvis height, ankle angle)
            d = np.array([sphere_depth(km, q, g[s], g["platform_surface"])
                          for s in ("heel_r", "ball_big_toe_r")])
            J = np.zeros((2, 2))
            for k, i in enumerate(moved):
                dq = q.copy()
                dq[i] += 1e-6
                J[:, k] = (np.array([sphere_depth(km, dq, g[s], g["platform_surface"])
                                     for s in ("heel_r", "ball_big_toe_r")]) - d) / 1e-6
            q[moved] += np.linalg.solve(J, target - d)
    return Q, U


@pytest.mark.oracle
def test_hunt_crossley_stops_as_simbody_does(tmp_path):
    """Fast-leaving contacts (f <= 0) cancel the contacts after them in Simbody's order."""
    need_opensim()
    path = need_shared(MODELS / "ToyLanding" / "ToyLandingModel.osim")
    m = _read(path)
    rng = np.random.default_rng(41)
    Q, U = _two_point_states(m, 40, rng)
    right = [m.coordinate_index(c) for c in ("hip_flexion_r", "knee_angle_r", "ankle_angle_r",
                                             "subtalar_angle_r", "mtp_angle_r")]
    U[:, right] = rng.uniform(-25, 25, (len(U), len(right)))
    fs_all = ForceSet(m, simbody_stop=False)
    stop = ForceSet(m).element_forces("foot_r", Q, U)
    free = fs_all.element_forces("foot_r", Q, U)
    differs = np.abs(stop - free).max(axis=1) > 1e-6 * np.abs(free).max()
    assert differs.sum() >= 2, "no state where a leaving contact cancels another"
    _compare(m, path, Q, U, tmp_path)


def test_potential_energy_gradient_is_minus_the_elastic_force():
    """At zero speed, with damping off, each conservative element's force is -dV/dq."""
    m = _extended_toylanding()
    for f in m.forces:  # damping and friction off
        for key in ("damping", "viscosity", "dissipation", "rotational_damping", "translational_damping"):
            if hasattr(f, key):
                setattr(f, key, np.zeros(3) if key.endswith("_damping") else 0.0)
        for cp in getattr(f, "contact_parameters", []):
            cp.dissipation = cp.static_friction = cp.dynamic_friction = cp.viscous_friction = 0.0
    fs = ForceSet(m)
    rng = np.random.default_rng(8)
    Q, _ = states_in_contact(m, 6, rng, each=True)
    Q, _ = limit_states(m, Q, np.zeros_like(Q))
    checked = []
    for el in fs.elements:
        pe = fs.potential_energy_of(el)
        if pe is None:
            assert isinstance(el, (ExpressionBasedCoordinateForce, SmoothSphereHalfSpaceForce))
            continue
        grad = ca.Function("g", [fs.q], [ca.jacobian(pe, fs.q).T])
        tau = fs.element_forces(el.name, Q, np.zeros_like(Q))
        G = np.column_stack([np.asarray(grad(q)).ravel() for q in Q]).T
        scale = max(np.abs(tau).max(), 1e-9)
        np.testing.assert_allclose(tau, -G, rtol=0, atol=1e-9 * scale, err_msg=el.name)
        checked.append(type(el).__name__)
    assert {"CoordinateLimitForce", "BushingForce", "HuntCrossleyForce", "JointResistance",
            "SpringGeneralizedForce", "PointToPointSpring"} <= set(checked)


def test_path_spring_potential_energy():
    m = _read(need_shared(MODELS / "Gait10dof18musc" / "subject01_metabolics_path_spring.osim"))
    m.forces[0].dissipation = 0.0
    fs = ForceSet(m)
    Q, _ = random_states(m, 6, np.random.default_rng(2), spread=1.0)
    pe = fs.potential_energy_of(m.forces[0])
    grad = ca.Function("g", [fs.q], [ca.jacobian(pe, fs.q).T])
    tau = fs.generalized_forces(Q, np.zeros_like(Q))
    assert np.abs(tau).max() > 1.0
    for q, t in zip(Q, tau):
        np.testing.assert_allclose(t, -np.asarray(grad(q)).ravel(), atol=1e-9 * np.abs(tau).max())
