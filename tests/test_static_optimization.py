"""footms static optimization against OpenSim 4.6's StaticOptimization, run inside the test.

subject01_simbody.osim with gait2392_SO_Residual_Actuators.xml appended,
subject01_walk1_grf.xml, q = OutputReference/subject01_walk1_ik.mot low-passed
at 6 Hz, the setup's time range 0.5-2.0 s (95 frames after OpenSim pads and
resamples the coordinates), nothing locked in either (the model locks
nothing: footms' default, as OpenSim's; ``--lock-foot`` is the thesis' MTP
locking). OpenSim runs through tests/oracle/opensim_so.py (AnalyzeTool +
StaticOptimization built in code; the pipeline's own setup does not run in
4.6, see issue 8).

Two OpenSim runs:

* converged (``optimizer_convergence_criterion`` 1e-8): the optimum of the
  same problem; every muscle's activation within 0.02 RMS, its force within
  2 % of its peak, residuals within 1 N / 1 N·m RMS (measured: 2e-5, 0.03 %,
  3e-9);
* OpenSim's default 1e-4: its IPOPT stops with activations 1e-3 to 6e-3
  above the 0.01 bound, so lightly loaded muscles (peak force of a few N)
  differ by up to 5 % of their peak while activations stay within 0.003
  RMS; asserted: activations 0.02 RMS, forces 5 % of peak (or 1 N RMS, for
  the lightly loaded muscles), residuals 1 N.

Also: the Thelen curves against a port of OpenSim's Newton inversion, an
analytic one-joint two-muscle case (closed-form optimum), infeasible frames
reported with their coordinate, the actuator reader, solvers agreeing, the
CLI. ``pytest -s`` prints the measured differences.
"""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from conftest import PIPELINE, SUBJECT01, need_shared
from footms.engine.muscle_curves import (
    ThelenParameters,
    muscle_parameters,
    rigid_tendon_active_force,
    rigid_tendon_active_forces,
    thelen_active_force_length,
    thelen_dlceN,
    thelen_fv,
    thelen_passive_force_length,
)
from footms.analyses.static_optimization import (
    SOOptions,
    locked_coordinates,
    solve_frames,
    static_optimization,
)
from footms.io.actuators import Actuator, read_actuators
from footms.io.errors import FootmsInputError
from footms.io.osim import read_osim
from footms.io.storage import Table, read_storage
from footms.model import Body, Coordinate, GeometryPath, Joint, Model, Muscle, OffsetFrame, PathPoint
from oracle import need_opensim, run_oracle

MOTION = PIPELINE / "OutputReference" / "subject01_walk1_ik.mot"
GRF_XML = PIPELINE / "subject01_walk1_grf.xml"
ACTUATORS = PIPELINE / "gait2392_SO_Residual_Actuators.xml"
CUTOFF = 6.0
T0, T1 = 0.5, 2.0  # setup_static_optimization.xml
LOCK: list[str] = []  # footms' default locking on Gait2392: what the model locks (nothing), as OpenSim

ACT_RMS = 0.02
FORCE_REL = 0.02
RESIDUAL_RMS = 1.0
G = 9.80665


def _need_inputs():
    for p in (SUBJECT01, MOTION, GRF_XML, ACTUATORS):
        need_shared(p)


# ------------------------------------------------------------------ fixtures
@pytest.fixture(scope="module")
def model():
    _need_inputs()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return read_osim(SUBJECT01)


@pytest.fixture(scope="module")
def footms_so(model):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return static_optimization(model, MOTION, external_loads=GRF_XML, actuators=ACTUATORS,
                                   cutoff=CUTOFF, start=T0, end=T1)


def _opensim(tmp_path_factory, tol=None):
    _need_inputs()
    need_opensim()
    out = tmp_path_factory.mktemp("opensim_so")
    args = ["so", SUBJECT01, MOTION, out, "--actuators", ACTUATORS, "--loads", GRF_XML,
            "--cutoff", CUTOFF, "--start", T0, "--end", T1, "--name", "subject01"]
    if LOCK:
        args += ["--lock", ",".join(LOCK)]
    if tol is not None:
        args += ["--tol", tol, "--max-iter", 1000]
    res = run_oracle("opensim_so.py", args, timeout=900)
    return read_storage(res["activation"]), read_storage(res["force"]), res["seconds"]


@pytest.fixture(scope="module")
def opensim_converged(tmp_path_factory):
    return _opensim(tmp_path_factory, tol=1e-8)


@pytest.fixture(scope="module")
def opensim_default(tmp_path_factory):
    return _opensim(tmp_path_factory)


def _on_our_times(table: Table, name: str, t: np.ndarray) -> np.ndarray:
    """OpenSim column ``name`` interpolated at footms' times (OpenSim resamples when filtering)."""
    return np.interp(t, table.time, table.column(name))


def _compare(res, act: Table, force: Table):
    t = res.time
    inside = (t >= act.time[0] - 1e-9) & (t <= act.time[-1] + 1e-9)
    assert inside.sum() >= 20
    t = t[inside]
    rows = []
    for i, name in enumerate(res.muscle_names):
        da = res.activations[inside, i] - _on_our_times(act, name, t)
        fo = _on_our_times(force, name, t)
        df = res.muscle_forces[inside, i] - fo
        peak = max(float(np.max(np.abs(fo))), 1e-9)
        rows.append((name, float(np.sqrt(np.mean(da ** 2))), float(np.sqrt(np.mean(df ** 2))) / peak, peak))
    resid = {}
    for j, name in enumerate(res.actuator_names):
        d = res.actuator_forces[inside, j] - _on_our_times(force, name, t)
        resid[name] = float(np.sqrt(np.mean(d ** 2)))
    return rows, resid


def _print(title, rows, resid):
    worst_a = max(rows, key=lambda r: r[1])
    worst_f = max(rows, key=lambda r: r[2])
    print(f"\n{title}: {len(rows)} muscles; worst activation RMS {worst_a[1]:.2e} ({worst_a[0]}), "
          f"worst force RMS {100 * worst_f[2]:.3f} % of peak ({worst_f[0]}, peak {worst_f[3]:.1f} N); "
          "residual RMS " + ", ".join(f"{k} {v:.1e}" for k, v in resid.items()))


# ------------------------------------------------------------------ subject01 vs OpenSim
def test_subject01_matches_converged_opensim(footms_so, opensim_converged):
    act, force, seconds = opensim_converged
    assert act.columns[1:] == footms_so.muscle_names + footms_so.actuator_names
    assert force.columns == footms_so.force_table().columns
    rows, resid = _compare(footms_so, act, force)
    _print(f"vs OpenSim SO converged ({seconds:.1f} s)", rows, resid)
    bad_a = [(n, a) for n, a, _, _ in rows if a > ACT_RMS]
    bad_f = [(n, f) for n, _, f, _ in rows if f > FORCE_REL]
    assert not bad_a, f"activation RMS above {ACT_RMS}: {bad_a}"
    assert not bad_f, f"force RMS above {FORCE_REL:.0%} of peak: {bad_f}"
    assert max(resid.values()) < RESIDUAL_RMS, resid
    assert footms_so.feasible
    assert footms_so.locked == LOCK
    # the external-force columns of the force file are OpenSim's
    ext = footms_so.external_labels
    ours = footms_so.external_values
    theirs = np.column_stack([_on_our_times(force, c, footms_so.time) for c in ext])
    np.testing.assert_allclose(ours, theirs, atol=1e-5)


def test_subject01_matches_opensim_default_tolerance(footms_so, opensim_default):
    act, force, seconds = opensim_default
    rows, resid = _compare(footms_so, act, force)
    _print(f"vs OpenSim SO default tolerance 1e-4 ({seconds:.1f} s)", rows, resid)
    bad_a = [(n, a) for n, a, _, _ in rows if a > ACT_RMS]
    # OpenSim's loose default stops short: a lightly loaded muscle's force may differ by a few % of its
    # small peak (flex_hal_r, peak 12 N: 5.2 %, 0.6 N) -- 5 % of peak or 1 N RMS
    bad_f = [(n, f) for n, _, f, peak in rows if f > 0.05 and f * peak > 1.0]
    assert not bad_a, f"activation RMS above {ACT_RMS}: {bad_a}"
    assert not bad_f, f"force RMS above 5 % of peak and 1 N: {bad_f}"
    assert max(resid.values()) < RESIDUAL_RMS, resid


def test_subject01_strength_is_opensims(footms_so, opensim_converged):
    """Force / activation in OpenSim's files = footms' rigid-tendon strength (8 printed digits)."""
    act, force, _ = opensim_converged
    t = footms_so.time
    for i, name in enumerate(footms_so.muscle_names):
        f0 = _on_our_times(force, name, t) / _on_our_times(act, name, t)
        np.testing.assert_allclose(footms_so.strength[:, i], f0, rtol=2e-6, atol=1e-6, err_msg=name)


def test_subject01_outputs(footms_so, tmp_path):
    paths = footms_so.write(tmp_path, "subject01")
    for key in ("activation", "force", "violation", "report", "figure"):
        assert paths[key].exists(), key
    assert paths["activation"].name == "subject01_StaticOptimization_activation.sto"
    assert paths["force"].name == "subject01_StaticOptimization_force.sto"
    back = read_storage(paths["activation"])
    np.testing.assert_allclose(back.column("soleus_r"), footms_so.activation("soleus_r"), atol=1e-12)
    text = paths["report"].read_text()
    assert "all 95 frames feasible" in text and "ankle_angle_r" in text
    assert np.max(np.abs(footms_so.violation)) < 1e-6
    assert footms_so.lower_leg["r"][:3] == ["med_gas_r", "lat_gas_r", "soleus_r"]
    assert len(footms_so.lower_leg["r"]) == 12


def test_solvers_agree(model):
    kw = dict(external_loads=GRF_XML, actuators=ACTUATORS, cutoff=CUTOFF, start=0.6, end=0.95)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = static_optimization(model, MOTION, solver="qpoases", batch=False, **kw)
        assert ref.time.shape[0] >= 20
        for solver, batch in (("piqp", True), ("piqp", False), ("ipopt", True), ("ipopt", False)):
            r = static_optimization(model, MOTION, solver=solver, batch=batch, **kw)
            np.testing.assert_allclose(r.activations, ref.activations, atol=1e-4, err_msg=f"{solver} {batch}")
            np.testing.assert_allclose(r.actuator_forces, ref.actuator_forces, atol=1e-6)


# ------------------------------------------------------------------ muscle curves
def _opensim_fv_inverse(a, fal, v, Af, Flen, th=0.95):
    """OpenSim's Thelen2003Muscle::calcfvInv (Newton on calcdlceN), ported verbatim."""
    def dlce(F):
        afl = a * fal
        asyE = afl * Flen
        if 0 < F < asyE * th:
            b = afl + F / Af if F <= afl else (2 + 2 / Af) * (afl * Flen - F) / (Flen - 1)
            return (0.25 + 0.75 * a) * (F - afl) / b
        if F <= 0:
            F0, b, db = 0.0, afl, 1 / Af
        else:
            F0 = th * asyE
            b = (2 + 2 / Af) * (afl * Flen - F0) / (Flen - 1)
            db = -(2 + 2 / Af) / (Flen - 1)
        d0 = (0.25 + 0.75 * a) * (F0 - afl) / b
        return d0 + ((0.25 + 0.75 * a) / b - (0.25 + 0.75 * a) * (F0 - afl) / b ** 2 * db) * (F - F0)

    F, err, it = a * fal, 1.0, 0
    while abs(err) >= 1e-6 and it < 100:
        err = dlce(F) - v
        h = 1e-7 * max(1.0, abs(F))
        g = (dlce(F + h) - dlce(F - h)) / (2 * h)
        F -= err / g
        it += 1
    return max(0.0, F / (a * fal))


def test_thelen_fv_is_opensims_inverse():
    Af, Flen = 0.3, 1.8
    v = np.linspace(-1.4, 1.4, 141)
    for a in (1.0, 0.4):
        ref = np.array([_opensim_fv_inverse(a, 0.7, x, Af, Flen) for x in v])
        np.testing.assert_allclose(thelen_fv(v, a, Af, Flen), ref, atol=1e-6)
        inside = v > -(0.25 + 0.75 * a)
        np.testing.assert_allclose(thelen_dlceN(thelen_fv(v[inside], a, Af, Flen), a, Af, Flen),
                                   v[inside], atol=1e-12)
    assert thelen_fv(0.0) == pytest.approx(1.0)
    assert thelen_fv(-2.0) == 0.0


def test_thelen_length_curves_and_casadi():
    import casadi as ca

    assert thelen_active_force_length(1.0, 0.5) == pytest.approx(1.0)
    assert thelen_active_force_length(1.5, 0.5) == pytest.approx(math.exp(-0.25 / 0.5))
    assert thelen_passive_force_length(0.9, 4.0, 0.6) == 0.0
    assert thelen_passive_force_length(1.6, 4.0, 0.6) == pytest.approx(1.0)  # Fmax at FmaxMuscleStrain
    x = ca.SX.sym("x")
    p = ThelenParameters("m", 500.0, 0.1, 0.2, pennation_angle_at_optimal=0.2, Af=0.3, Flen=1.8,
                         KshapeActive=0.5)
    f = ca.Function("f", [x], [rigid_tendon_active_force(x, 0.05 * x, p)])
    L = np.linspace(0.22, 0.36, 15)
    np.testing.assert_allclose(np.array([float(f(v)) for v in L]),
                               rigid_tendon_active_force(L, 0.05 * L, p), rtol=1e-12)
    # pennation with constant thickness: lm sin(phi) = lopt sin(phi_opt)
    lMT = p.tendon_slack_length + p.optimal_fiber_length * math.cos(0.2)
    assert rigid_tendon_active_force(lMT, 0.0, p) == pytest.approx(500.0 * math.cos(0.2))



def test_rigid_tendon_active_forces_many_muscles():
    """Analytic strengths of three muscles at once, and the one-muscle function's numbers."""
    ps = [ThelenParameters("a", 500.0, 0.1, 0.2, pennation_angle_at_optimal=0.2),
          ThelenParameters("b", 800.0, 0.05, 0.3),  # no pennation
          ThelenParameters("c", 300.0, 0.08, 0.25, pennation_angle_at_optimal=0.4, Af=0.3, Flen=1.8)]
    at_opt = [p.tendon_slack_length + p.optimal_fiber_length * math.cos(p.pennation_angle_at_optimal) for p in ps]
    L = np.array([at_opt, [0.2, 0.3, 0.25], np.array(at_opt) * 1.1])  # optimal fibres; at the tendon slack length (no fibre)
    V = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.1, -0.2, 0.3]])
    F = rigid_tendon_active_forces(L, V, ps, 1.0)
    np.testing.assert_allclose(F[0], [500.0 * math.cos(0.2), 800.0, 300.0 * math.cos(0.4)], rtol=1e-12)
    assert F[1, 0] == 0.0 and F[1, 2] == 0.0  # fibre not longer than its minimum
    for a in (1.0, 0.3, 0.001):  # the same numbers as muscle by muscle, activation clamped the same
        want = np.column_stack([rigid_tendon_active_force(L[:, i], V[:, i], p, a) for i, p in enumerate(ps)])
        np.testing.assert_array_equal(rigid_tendon_active_forces(L, V, ps, a), want)
    with pytest.raises(ValueError, match="shape"):
        rigid_tendon_active_forces(L[:, :2], V[:, :2], ps)

def test_other_muscle_types_not_implemented(model):
    m = model.muscles["soleus_r"]
    from dataclasses import replace

    with pytest.raises(NotImplementedError, match="Schutte1993Muscle"):
        muscle_parameters(replace(m, type="Schutte1993Muscle"))
    p = muscle_parameters(m)
    assert (p.KshapeActive, p.Af, p.Flen, p.min_control) == (0.5, pytest.approx(0.3), 1.8, 0.01)


# ------------------------------------------------------------------ analytic case
Q0 = 0.3  # rad
GROUND_PTS = [np.array([0.06, -0.02, 0.0]), np.array([0.04, 0.05, 0.02])]
LINK_PTS = [np.array([0.03, -0.30, 0.0]), np.array([-0.01, -0.22, 0.01])]  # moment arms 54, 43 mm
FMAX = [300.0, 500.0]
LOPT = [0.08, 0.06]


def _closed_form_moment_arm(P, c, q):
    """-dL/dq of a path ground point P -> link point c, link rotating by q about z."""
    Rz = np.array([[math.cos(q), -math.sin(q), 0], [math.sin(q), math.cos(q), 0], [0, 0, 1]])
    x = Rz @ c
    L = np.linalg.norm(x - P)
    return (P[1] * x[0] - P[0] * x[1]) / L, L


def _arm(mass: float) -> Model:
    """A pendulum (link hanging along -y, pin about z) with two Thelen muscles at optimal length at Q0."""
    body = Body("link", mass, [0, -0.4, 0], [0.01, 0.02, 0.03, 0, 0, 0])
    joint = Joint("pin", "PinJoint", OffsetFrame("ground_pin", "ground"), OffsetFrame("link_pin", "link"),
                  [Coordinate("q")])
    m = Model("arm", {"link": body}, [joint])
    for i, (P, c) in enumerate(zip(GROUND_PTS, LINK_PTS)):
        _, L = _closed_form_moment_arm(P, c, Q0)
        path = GeometryPath([PathPoint("origin", "ground", P), PathPoint("insertion", "link", c)])
        m.muscles[f"m{i + 1}"] = Muscle(f"m{i + 1}", "Thelen2003Muscle", path, FMAX[i], LOPT[i],
                                        L - LOPT[i], properties={"Af": "0.3", "Flen": "1.8"})
    return m


def _still(n=30, dt=0.01) -> Table:
    t = np.arange(n) * dt
    return Table(columns=["time", "q"], data=np.column_stack([t, np.full(n, Q0)]), name="still",
                 in_degrees=False)


@pytest.mark.parametrize("solver,batch", [("auto", True), ("ipopt", True), ("ipopt", False), ("qpoases", False)])
def test_analytic_two_muscles(solver, batch):
    mass = 10.0
    tau = mass * G * 0.4 * math.sin(Q0)  # gravity moment held by the muscles
    r = np.array([_closed_form_moment_arm(P, c, Q0)[0] for P, c in zip(GROUND_PTS, LINK_PTS)])
    F = np.array(FMAX)  # fal = fv = cos(phi) = 1 at optimal length, at rest
    rf = r * F
    a = tau * rf / np.sum(rf ** 2)  # argmin a1^2 + a2^2 s.t. r1 F1 a1 + r2 F2 a2 = tau
    assert np.all(r > 0) and np.all((a > 0.01) & (a < 1.0))
    res = static_optimization(_arm(mass), _still(), solver=solver, batch=batch)
    assert res.coordinates == ["q"] and res.feasible
    np.testing.assert_allclose(res.strength, np.tile(F, (30, 1)), rtol=1e-12)
    np.testing.assert_allclose(res.required[:, 0], tau, rtol=1e-9)
    np.testing.assert_allclose(res.activations, np.tile(a, (30, 1)), atol=1e-7)
    np.testing.assert_allclose(res.muscle_forces, np.tile(a * F, (30, 1)), atol=1e-4)


def test_analytic_solve_frames_exponent():
    """solve_frames alone: p = 2 closed form, and p = 3 (a_i ~ sqrt(r_i F_i)) with IPOPT."""
    rf = np.array([[4.0, 9.0]])
    tau = np.array([[3.0]])
    X, _ = solve_frames(rf[None], tau, np.zeros(2), np.ones(2), SOOptions(solver="piqp"))
    np.testing.assert_allclose(X[0], 3.0 * rf[0] / np.sum(rf ** 2), atol=1e-7)
    X, _ = solve_frames(rf[None], tau, np.zeros(2), np.ones(2), SOOptions(solver="ipopt", exponent=3))
    w = np.sqrt(rf[0])  # stationarity: 3 a_i^2 = lambda r_i F_i
    np.testing.assert_allclose(X[0], 3.0 * w / np.sum(rf[0] * w), atol=1e-6)


def test_infeasible_frame_is_reported():
    mass = 100.0  # gravity moment (116 N·m) beyond both muscles at full activation (38 N·m)
    tau = mass * G * 0.4 * math.sin(Q0)
    r = np.array([_closed_form_moment_arm(P, c, Q0)[0] for P, c in zip(GROUND_PTS, LINK_PTS)])
    reach = float(np.sum(r * np.array(FMAX)))  # both muscles at activation 1
    assert tau > reach
    with pytest.warns(UserWarning, match="infeasible at 30 of 30 frames"):
        res = static_optimization(_arm(mass), _still())
    assert not res.feasible and len(res.infeasible) == 30
    f = res.infeasible[7]
    assert (f.frame, f.coordinate, f.unit) == (7, "q", "N·m")
    assert f.time == pytest.approx(0.07)
    assert f.required == pytest.approx(tau) and f.achieved == pytest.approx(reach, rel=1e-6)
    assert f.missing == pytest.approx(tau - reach, rel=1e-6)
    np.testing.assert_allclose(res.activations, 1.0, atol=1e-6)  # saturated, not clipped silently
    assert "INFEASIBLE: 30 of 30 frames" in res.violation_report()
    assert "frame 7 (t = 0.0700 s): q needs" in res.violation_report()
    with pytest.raises(FootmsInputError, match="frame 0 .* q needs"):
        static_optimization(_arm(mass), _still(), on_infeasible="raise")
    # a reserve actuator makes it feasible
    reserve = Actuator("reserve_q", "CoordinateActuator", optimal_force=10.0, coordinate="q")
    ok = static_optimization(_arm(mass), _still(), actuators=[reserve])
    assert ok.feasible
    np.testing.assert_allclose(ok.achieved, ok.required, atol=1e-6)


# ------------------------------------------------------------------ inputs
def test_actuator_reader_xml_and_yaml(tmp_path):
    need_shared(ACTUATORS)
    acts = read_actuators(ACTUATORS)
    assert [a.name for a in acts] == ["FX", "FY", "FZ", "MX", "MY", "MZ"]
    fy = acts[1]
    assert (fy.type, fy.body, fy.optimal_force, fy.min_control, fy.max_control) == (
        "PointActuator", "pelvis", 200.0, -1.0, 1.0)
    np.testing.assert_allclose(fy.point, [-0.0724376, 0, 0])
    np.testing.assert_allclose(fy.direction, [0, -1, 0])
    assert fy.force_is_global and not fy.point_is_global
    mz = acts[5]
    assert (mz.type, mz.body_a, mz.body_b, mz.optimal_force, mz.torque_is_global) == (
        "TorqueActuator", "pelvis", "ground", 80.0, True)
    y = tmp_path / "acts.yaml"
    y.write_text("reserves:\n  ankle_angle_r: 1.0\n  mtp_angle_r: {optimal_force: 2, max_control: 5}\n"
                 "actuators:\n  - {name: FX, type: PointActuator, body: pelvis, direction: [1, 0, 0],"
                 " force_is_global: true, optimal_force: 100}\n")
    ya = read_actuators(y)
    assert [a.name for a in ya] == ["FX", "reserve_ankle_angle_r", "reserve_mtp_angle_r"]
    assert ya[1].min_control == -math.inf and ya[2].max_control == 5.0 and ya[2].optimal_force == 2.0
    bad = tmp_path / "bad.yaml"
    bad.write_text("actuators:\n  - {name: X, type: CoordinateActuator, coordinat: knee}\n")
    with pytest.raises(FootmsInputError, match="unknown key"):
        read_actuators(bad)


def test_default_locking(model):
    from footms.analyses.static_optimization import FOOT_LOCK

    assert locked_coordinates(model) == LOCK == []
    assert locked_coordinates(model, FOOT_LOCK) == ["mtp_angle_r", "mtp_angle_l"]
    assert locked_coordinates(model, FOOT_LOCK, unlock=["mtp_*"]) == []
    assert locked_coordinates(model, lock=["subtalar_angle_*"]) == ["subtalar_angle_r", "subtalar_angle_l"]
    with pytest.raises(FootmsInputError, match="matches no coordinate"):
        locked_coordinates(model, unlock=["chopart"])


def test_cli_so(tmp_path):
    _need_inputs()
    from click.testing import CliRunner

    from cli.main import main

    res = CliRunner().invoke(main, ["so", str(SUBJECT01), str(MOTION), "-e", str(GRF_XML), "-a", str(ACTUATORS),
                                    "--cutoff", "6", "--start", "0.6", "--end", "0.9", "-o", str(tmp_path),
                                    "--name", "walk1", "--no-figure"])
    assert res.exit_code == 0, res.output
    assert "SO: " in res.output and "(locked: none)" in res.output
    act = read_storage(tmp_path / "walk1_StaticOptimization_activation.sto")
    assert act.columns[-6:] == ["FX", "FY", "FZ", "MX", "MY", "MZ"] and act.time.shape[0] >= 18
    assert (tmp_path / "walk1_StaticOptimization_report.txt").exists()
    # without the residual actuators the pelvis cannot be balanced: reported, exit status 1
    res = CliRunner().invoke(main, ["so", str(SUBJECT01), str(MOTION), "-e", str(GRF_XML), "--cutoff", "6",
                                    "--start", "0.6", "--end", "0.7", "-o", str(tmp_path / "bad"),
                                    "--no-figure", "--lock-foot"])
    assert res.exit_code == 1
    assert "locked: mtp_angle_r, mtp_angle_l" in res.output  # the thesis' foot locks, asked for
    assert "infeasible at" in res.output and "pelvis_" in res.output


def test_default_time_range_is_the_motion_not_the_filter_padding(model):
    """Filtered coordinates are padded first; with no time range SO covers the file's own span."""
    from footms.analyses.static_optimization import analyze_kinematics
    from footms.io.storage import read_storage

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        motion = read_storage(MOTION)
        kin = analyze_kinematics(model, motion, cutoff=6.0)
    dt = float(np.median(np.diff(kin.time)))  # OpenSim's findIndex: the grid time at or before each end
    assert motion.time[0] - dt - 1e-9 <= kin.time[0] <= motion.time[0] + 1e-9
    assert motion.time[-1] - dt - 1e-9 <= kin.time[-1] <= motion.time[-1] + 1e-9
