"""Stance under scaled gravity (seed 004): the subject's foot-leg model loaded onto the floor.

Seed 004 simulates stance from heel strike to full forefoot load on a leg with
hinge joints whose torques are non-linear spring-dampers with range-of-motion
limits, ellipsoidal plantar contact elements, calibrated to target
kinematics at gravity 1.0, then compares gravity scaled 1.0 ... 0.2 by three
signatures: kinematic (joint angles), kinetic (joint torques) and "GRF
dissipation" (ankle, knee and hip joint reaction forces against the floor
force), summarised as the shock-transmission table (each joint's peak
reaction as % of the floor peak).

footms' scenario (:class:`StanceSettings`, all of it configurable):

* the model: the subject's personalized foot attached to the leg (five
  segments, or seed 004's two midtarsal hinges with ``midtarsal:
  two_axis``); the plantar contact elements of
  :mod:`footms.foot.contact_elements` (heel, MT1-5 heads, hallux) against a
  floor; on every free joint of the stance leg a
  :class:`~footms.model.forces.JointResistance` (the seed's Fig. 5 curve:
  range of motion from the coordinate's range, neutral angle at the
  initial pose, stiffness per joint, exponent, damping); muscles left out;
* the motion: heel strike posture (hip flexed, knee nearly straight, ankle
  slightly dorsiflexed), the lowest contact element ``clearance`` above the
  floor, the pelvis moving down at ``drop_speed`` (the body's vertical speed
  at heel strike); the pelvis translates vertically, the stance leg's joints
  rotate, the trunk and the other limb are held (locked), as the seed holds
  the other limb;
* calibration (optional) at gravity 1.0 of the joints' stiffness and damping
  to target kinematics (:func:`footms.engine.calibration.calibrate`), the
  other levels simulated with the calibrated model.

Units: SI inside; angles in degrees only in the signature tables and figures.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Optional, Sequence

import numpy as np
import pandas as pd

from footms.engine import KinematicModel
from footms.engine.calibration import CalibrationParameter, CalibrationResult, calibrate
from footms.engine.forward import ForwardDynamics, ForwardResult
from footms.foot.build import PersonalizedFoot, matrix_from_euler_xyz
from footms.foot.contact_elements import ContactOptions, contact_model, place_contact_elements
from footms.model import Model
from footms.model.forces import ContactEllipsoid, ContactSphere, JointResistance
from footms.plots.simulate import plot_gravity_signature

__all__ = ["StanceSettings", "GravityLevel", "GravityStudyResult", "stance_model", "simulate_levels",
           "shock_table", "signature_table", "calibrate_stance", "GRAVITY_LEVELS"]

#: Seed 004's gravity levels (fractions of the model's gravity).
GRAVITY_LEVELS = (1.0, 0.8, 0.6, 0.4, 0.2)

#: Default stiffness (N·m/rad) of the joint resistance by coordinate stem.
DEFAULT_STIFFNESS = {"hip_flexion": 400.0, "knee_angle": 600.0, "ankle_angle": 300.0,
                     "subtalar_angle": 100.0, "chopart_angle": 100.0, "omja_angle": 100.0,
                     "lmja_angle": 100.0, "lisfranc_angle": 100.0, "mtp_angle": 20.0}


@dataclass
class StanceSettings:
    """The stance scenario (see the module notes). Angles in degrees, everything else SI.

    Attributes
    ----------
    joints : sequence of str
        Coordinate stems of the stance leg that move (``<stem>_<side>``;
        stems the model lacks are skipped); ``pelvis_ty`` is free too.
    stiffness : mapping of str to float
        Joint-resistance stiffness by stem, N·m/rad.
    exponent : float
        Joint-resistance stiffness exponent (seed Fig. 5).
    damping_ratio : float
        Damping = stiffness x this, N·m·s/rad.
    initial_deg : mapping of str to float
        Heel-strike posture by stem, deg.
    drop_speed : float
        Initial vertical pelvis speed, m/s (negative: down).
    clearance : float
        Height of the lowest contact element above the floor at the start, m.
    duration, report_interval, accuracy : float
        Simulated span (s), reporting step (s), integrator accuracy.
    gravity_levels : sequence of float
    reaction_joints : mapping of str to str
        Label -> joint name pattern (``{s}``: ``r`` or ``l``, as in the pipeline config) for the
        GRF-dissipation signature.
    contact : ContactOptions
    calibrate : bool
        Fit the stiffness and damping of ``calibrate_joints`` at gravity 1.0.
    calibrate_joints : sequence of str
        Stems whose stiffness and damping are fitted.
    """

    joints: Sequence[str] = ("hip_flexion", "knee_angle", "ankle_angle", "subtalar_angle", "chopart_angle",
                             "omja_angle", "lmja_angle", "lisfranc_angle", "mtp_angle")
    stiffness: Mapping[str, float] = field(default_factory=lambda: dict(DEFAULT_STIFFNESS))
    exponent: float = 2.0
    damping_ratio: float = 0.02
    initial_deg: Mapping[str, float] = field(default_factory=lambda: {"hip_flexion": 20.0, "knee_angle": -5.0,
                                                                      "ankle_angle": 5.0})
    drop_speed: float = -0.25
    clearance: float = 0.005
    duration: float = 0.3
    report_interval: float = 0.005
    accuracy: float = 1e-6
    gravity_levels: Sequence[float] = GRAVITY_LEVELS
    reaction_joints: Mapping[str, str] = field(default_factory=lambda: {
        "ankle": "talocrural_{s}", "knee": "knee_{s}", "hip": "hip_{s}"})
    contact: ContactOptions = field(default_factory=ContactOptions)
    calibrate: bool = False
    calibrate_joints: Sequence[str] = ("knee_angle", "ankle_angle")

    def __post_init__(self) -> None:
        for k in ("duration", "report_interval", "accuracy"):
            v = getattr(self, k)
            if not (isinstance(v, (int, float)) and v > 0 and math.isfinite(v)):
                raise ValueError(f"stance setting '{k}' must be a positive number, got {v!r}")
        if not self.gravity_levels or any(not (g >= 0 and math.isfinite(g)) for g in self.gravity_levels):
            raise ValueError(f"gravity_levels must be non-negative numbers, got {list(self.gravity_levels)}")
        if self.exponent < 1:
            raise ValueError(f"exponent must be >= 1, got {self.exponent}")


@dataclass
class GravityLevel:
    """One gravity level's simulation and its signatures.

    Attributes
    ----------
    gravity_scale : float
    forward : ForwardResult
    angles : DataFrame
        ``time`` (s) and one column per free joint coordinate, deg.
    torques : DataFrame
        ``time`` and the joint-resistance torque per coordinate, N·m.
    reactions : DataFrame
        ``time``, ``floor`` (total contact force magnitude on the foot, N)
        and per reaction joint the magnitude of its reaction force on the
        child (N).
    """

    gravity_scale: float
    forward: ForwardResult
    angles: pd.DataFrame
    torques: pd.DataFrame
    reactions: pd.DataFrame


@dataclass
class GravityStudyResult:
    """A subject's gravity study."""

    model: Model
    levels: list[GravityLevel]
    shock: pd.DataFrame
    calibration: Optional[CalibrationResult] = None
    notes: list[str] = field(default_factory=list)


def _side_suffix(foot: PersonalizedFoot) -> str:
    return foot.suffix


def stance_model(model: Model, foot: PersonalizedFoot, settings: Optional[StanceSettings] = None,
                 initial: Optional[Mapping[str, float]] = None):
    """The subject's model made ready for the stance simulation.

    Parameters
    ----------
    model : Model
        The personalized foot attached to the leg (bodies of ``foot``).
    foot : PersonalizedFoot
        For the contact elements (its bone meshes).
    settings : StanceSettings, optional
    initial : mapping of str to float, optional
        Initial coordinates (rad, m) that override the heel-strike posture
        (e.g. the calibration target's first frame).

    Returns
    -------
    (Model, dict, dict, list of str)
        The model (contact elements, joint resistances, locks, no muscles),
        the initial coordinates and speeds (SI, by name) and the free
        coordinates.
    """
    st = settings or StanceSettings()
    s = _side_suffix(foot)
    m = contact_model(model, place_contact_elements(foot, st.contact), st.contact)
    m.muscles.clear()
    names = set(m.coordinate_names)
    free = ["pelvis_ty"] + [f"{j}{s}" for j in st.joints if f"{j}{s}" in names]
    if "pelvis_ty" not in names:
        raise ValueError(f"model '{m.name}' has no pelvis_ty: the stance simulation needs the leg "
                         "attached to a pelvis that translates vertically")
    q0 = dict(zip(m.coordinate_names, m.default_q()))
    for stem, deg in st.initial_deg.items():
        if f"{stem}{s}" in names:
            q0[f"{stem}{s}"] = math.radians(float(deg))
    for c, v in (initial or {}).items():
        if c not in names:
            raise ValueError(f"initial coordinate '{c}' is not in model '{m.name}'")
        q0[c] = float(v)
    for c in m.coordinates:
        c.locked = c.name not in free
    for c in free[1:]:
        coord = m.coordinate(c)
        lo, hi = coord.range
        neutral = min(max(q0[c], lo + 1e-3), hi - 1e-3)
        k = float(st.stiffness.get(c[:-len(s)] if s and c.endswith(s) else c, 100.0))
        m.forces.append(JointResistance(name=f"resist_{c}", coordinate=c, min_angle=lo, max_angle=hi,
                                        neutral_angle=neutral, stiffness=k, exponent=st.exponent,
                                        damping=k * st.damping_ratio))
    # the lowest contact element `clearance` above the floor
    km = KinematicModel(m)
    qv = np.array([q0[n] for n in m.coordinate_names])
    T = km.body_transforms(qv)[0]
    lows = []
    for g in m.contact_geometry.values():
        if isinstance(g, (ContactSphere, ContactEllipsoid)):
            b = km.body_names.index(g.body)
            c = T[b, :3, :3] @ g.location + T[b, :3, 3]
            lows.append(c[1] - (g.radius if isinstance(g, ContactSphere) else _ellipsoid_depth(g, T[b, :3, :3])))
    q0["pelvis_ty"] -= min(lows) - st.clearance
    for c in m.coordinates:
        c.default_value = q0[c.name]
    m.validate()
    return m, q0, {"pelvis_ty": float(st.drop_speed)}, free


def _ellipsoid_depth(g: ContactEllipsoid, R_body: np.ndarray) -> float:
    """Half height (m) of an ellipsoid along ground y: sqrt(sum (r_i (R e_i)_y)^2)."""
    R = R_body @ matrix_from_euler_xyz(g.orientation)
    return float(np.sqrt(np.sum((np.asarray(g.radii) * R[1, :]) ** 2)))


def _reaction_joints(model: Model, foot: PersonalizedFoot, st: StanceSettings) -> dict[str, str]:
    s = _side_suffix(foot)
    out = {}
    for lab, pat in st.reaction_joints.items():
        name = pat.replace("{s}", s.lstrip("_"))
        try:
            out[lab] = model.joint(name).name
        except (KeyError, ValueError):
            raise ValueError(f"reaction joint '{name}' ({lab}) is not in model '{model.name}'") from None
    return out


def _level(model: Model, res: ForwardResult, free: Sequence[str], joints: Mapping[str, str],
           g: float) -> GravityLevel:
    t = res.time
    angles = {"time": t}
    torques = {"time": t}
    for c in free:
        if model.coordinate(c).motion_type == "rotational":
            angles[c] = np.degrees(res.coordinate(c))
            lab = f"resist_{c}"
            if lab in res.outputs:
                torques[c] = res.outputs[lab]
    # floor force: the contact forces on the foot bodies (the element's body side), summed
    floor = np.zeros((len(t), 3))
    for lab, v in res.outputs.items():
        parts = lab.split(".")
        if len(parts) == 4 and parts[2] == "force" and parts[0].startswith(tuple(("contact_",))) \
                and parts[1] in model.bodies:
            floor[:, "XYZ".index(parts[3])] += v
    reac = {"time": t, "floor": np.linalg.norm(floor, axis=1)}
    for lab, jn in joints.items():
        j = model.joint(jn)
        key = f"{jn}_on_{j.child_body}_in_ground_f"
        F = np.column_stack([res.joint_reactions[key + a] for a in "xyz"])
        reac[lab] = np.linalg.norm(F, axis=1)
    return GravityLevel(g, res, pd.DataFrame(angles), pd.DataFrame(torques), pd.DataFrame(reac))


def simulate_levels(model: Model, foot: PersonalizedFoot, q0: Mapping[str, float], u0: Mapping[str, float],
                    free: Sequence[str], settings: Optional[StanceSettings] = None) -> list[GravityLevel]:
    """Simulate the stance at every gravity level (one integrator; gravity is its parameter).

    Returns
    -------
    list of GravityLevel
        In ``settings.gravity_levels`` order.

    Raises
    ------
    footms.engine.forward.SimulationError
        A level became unstable (its time and element in the message).
    """
    st = settings or StanceSettings()
    joints = _reaction_joints(model, foot, st)
    fd = ForwardDynamics(model, joint_reactions=list(joints.values()))
    out = []
    for g in st.gravity_levels:
        res = fd.simulate(q0, u0, (0.0, st.duration), st.report_interval, accuracy=st.accuracy,
                          gravity_scale=float(g))
        out.append(_level(model, res, free, joints, float(g)))
    return out


def shock_table(levels: Sequence[GravityLevel]) -> pd.DataFrame:
    """Seed 004's shock-transmission table: per gravity level the floor's and each joint's peak.

    Returns
    -------
    DataFrame
        One row per level: ``gravity_scale``, ``floor_peak_N``, and per joint
        ``<joint>_peak_N`` and ``<joint>_pct_of_floor`` (peak reaction as %
        of the floor peak).
    """
    rows = []
    for lv in levels:
        r = lv.reactions
        fp = float(r["floor"].max())
        row = {"gravity_scale": lv.gravity_scale, "floor_peak_N": fp}
        for c in r.columns:
            if c in ("time", "floor"):
                continue
            pk = float(r[c].max())
            row[f"{c}_peak_N"] = pk
            row[f"{c}_pct_of_floor"] = 100.0 * pk / fp if fp > 0 else float("nan")
        rows.append(row)
    return pd.DataFrame(rows)


def signature_table(levels: Sequence[GravityLevel], kind: str) -> pd.DataFrame:
    """One long table of a signature over the levels: ``gravity_scale``, ``time`` and its columns.

    ``kind``: ``angles`` (deg), ``torques`` (N·m) or ``reactions`` (N).
    """
    if kind not in ("angles", "torques", "reactions"):
        raise ValueError(f"signature '{kind}': use angles, torques or reactions")
    frames = []
    for lv in levels:
        df = getattr(lv, kind).copy()
        df.insert(0, "gravity_scale", lv.gravity_scale)
        frames.append(df)
    return pd.concat(frames, ignore_index=True)


def calibrate_stance(model: Model, q0: Mapping[str, float], u0: Mapping[str, float], time,
                     target: Mapping[str, np.ndarray], settings: Optional[StanceSettings] = None,
                     side_suffix: str = "_r", **options) -> CalibrationResult:
    """Fit the stiffness and damping of ``settings.calibrate_joints`` at gravity 1.0 to ``target``.

    Parameters
    ----------
    model, q0, u0
        From :func:`stance_model`.
    time : (N,) float, s
        Uniform target times from 0 (heel strike).
    target : mapping of str to (N,) float
        Target coordinates (rad), e.g. the subject's IK from heel strike.
    **options
        Passed to :func:`footms.engine.calibration.calibrate`; ``scheme``
        defaults to ``'shooting'`` (the stiff contact of heel strike).
    """
    options.setdefault("scheme", "shooting")
    st = settings or StanceSettings()
    params = []
    for stem in st.calibrate_joints:
        name = f"resist_{stem}{side_suffix}"
        if not any(e.name == name for e in model.forces):
            raise ValueError(f"calibration: no joint resistance on '{stem}{side_suffix}' in model '{model.name}'")
        el = next(e for e in model.forces if e.name == name)
        # bounded to [0.2, 5] x the starting values: a joint without resistance falls through
        params += [CalibrationParameter(name, "stiffness", lower=0.2 * el.stiffness, upper=5 * el.stiffness),
                   CalibrationParameter(name, "damping", lower=0.2 * el.damping, upper=5 * el.damping)]
    q_start = {k: v for k, v in q0.items() if k not in target}
    # the initial speeds are the target's (not fitted: a fitted speed of tens of rad/s at heel strike
    # would follow the first samples with an unphysical jolt)
    options.setdefault("free_initial_speeds", False)
    return calibrate(model, time, target, params, q0=q_start, u0=dict(u0), gravity_scale=1.0,
                     forward_accuracy=st.accuracy, **options)


# ------------------------------------------------------------------ config, target, outputs
_KEYS = {"joints", "stiffness", "exponent", "damping_ratio", "initial_deg", "drop_speed", "clearance",
         "duration", "report_interval", "accuracy", "gravity_levels", "reaction_joints", "contact",
         "calibrate", "calibrate_joints", "midtarsal", "calibration_target", "threshold_N"}
_CONTACT_KEYS = {"sites", "kind", "force", "pad_thickness", "heel_fraction", "head_fraction", "hallux_fraction",
                 "stiffness", "dissipation", "static_friction", "dynamic_friction", "viscous_friction",
                 "transition_velocity"}


def stance_settings_from_mapping(cfg: Optional[Mapping], where: str = "simulate") -> StanceSettings:
    """:class:`StanceSettings` from a config section (the ``simulate`` section of a study config).

    Keys are the attribute names (plus ``midtarsal``, ``calibration_target``
    and ``threshold_N``, read by the stage); ``contact`` holds
    :class:`~footms.foot.contact_elements.ContactOptions` keys.

    Raises
    ------
    ValueError
        An unknown key (naming it and the known ones) or a bad value.
    """
    cfg = dict(cfg or {})
    bad = sorted(set(cfg) - _KEYS)
    if bad:
        raise ValueError(f"{where}: unknown key(s) {', '.join(bad)}; known: {', '.join(sorted(_KEYS))}")
    kw = {k: v for k, v in cfg.items() if k not in ("contact", "midtarsal", "calibration_target", "threshold_N")}
    if "stiffness" in kw:
        kw["stiffness"] = dict(DEFAULT_STIFFNESS, **{str(k): float(v) for k, v in kw["stiffness"].items()})
    for k in ("joints", "gravity_levels", "calibrate_joints"):
        if k in kw:
            kw[k] = tuple(kw[k])
    if "contact" in cfg:
        c = dict(cfg["contact"] or {})
        badc = sorted(set(c) - _CONTACT_KEYS)
        if badc:
            raise ValueError(f"{where}.contact: unknown key(s) {', '.join(badc)}; known: "
                             f"{', '.join(sorted(_CONTACT_KEYS))}")
        if "sites" in c:
            c["sites"] = tuple(c["sites"])
        kw["contact"] = ContactOptions(**c)
    try:
        return StanceSettings(**kw)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{where}: {e}") from None


def stance_target(motion_time, motion: Mapping[str, np.ndarray], grf_time, grf_vertical,
                  duration: float, step: float, threshold_N: float = 20.0):
    """Target kinematics from heel strike: the motion over ``duration`` after the force rises through
    ``threshold_N`` (the first such heel strike the motion covers), resampled every ``step`` from 0.

    Parameters
    ----------
    motion_time : (M,) float, s
    motion : mapping of str to (M,) float
        Coordinates (rad), e.g. the IK motion of a walking trial.
    grf_time, grf_vertical : (K,) float, s and N
        The stance foot's vertical ground reaction force.
    duration, step : float, s

    Returns
    -------
    (time (N,) s from 0, dict of str to (N,) rad, heel-strike time s)

    Raises
    ------
    ValueError
        The force never rises through the threshold, or the motion covers no heel strike + duration.
    """
    gt = np.asarray(grf_time, dtype=float)
    fz = np.asarray(grf_vertical, dtype=float)
    # heel strike: the force rises through the threshold (a foot already on the plate at the first
    # sample is not a heel strike)
    edges = np.nonzero((fz[1:] > threshold_N) & (fz[:-1] <= threshold_N))[0] + 1
    if edges.size == 0:
        raise ValueError(f"the vertical force never rises through {threshold_N:g} N: no heel strike")
    mt = np.asarray(motion_time, dtype=float)
    fit = [float(gt[i]) for i in edges if gt[i] >= mt[0] and gt[i] + duration <= mt[-1] + 1e-9]
    if not fit:
        raise ValueError(f"the motion ({mt[0]:g}-{mt[-1]:g} s) does not cover heel strike "
                         f"{', '.join(f'{gt[i]:g}' for i in edges)} s + {duration:g} s")
    hs = fit[0]
    n = int(round(duration / step))
    t = np.arange(n + 1) * step
    return t, {c: np.interp(hs + t, mt, np.asarray(v, dtype=float)) for c, v in motion.items()}, hs


def run_stance_study(model: Model, foot: PersonalizedFoot, settings: Optional[StanceSettings] = None,
                     target=None, **calibration_options) -> GravityStudyResult:
    """The seed-004 study on one subject: (calibrate at 1.0), simulate every level, the table.

    Parameters
    ----------
    model : Model
        The subject's foot attached to the leg.
    foot : PersonalizedFoot
    settings : StanceSettings, optional
    target : (time (N,), mapping of str to (N,) rad), optional
        Calibration target from heel strike (:func:`stance_target`); needed
        when ``settings.calibrate``. Its first frame sets the initial
        posture of every coordinate it has; the fit follows the coordinates
        of ``settings.calibrate_joints``.
    **calibration_options
        Passed to :func:`calibrate_stance` (``scheme``, ``max_iter``, ...).
    """
    st = settings or StanceSettings()
    cal = None
    notes = []
    if st.calibrate:
        if target is None:
            raise ValueError("calibrate: true needs target kinematics (calibration_target)")
        t, tgt = target
        m, q0, u0, free = stance_model(model, foot, st, initial={c: float(v[0]) for c, v in tgt.items()
                                                                  if c in model.coordinate_names})
        # the initial speeds of the leg's joints from the target at heel strike (one-sided second-order
        # difference); the pelvis drops at drop_speed
        dt = float(t[1] - t[0])
        for c, v in tgt.items():
            if c in free[1:] and len(v) >= 3:
                u0[c] = float((-3 * v[0] + 4 * v[1] - v[2]) / (2 * dt))
        # the target's first frame gives the whole posture; the fit follows the calibrated joints
        fit = {f"{j}{foot.suffix}" for j in st.calibrate_joints}
        tgt = {c: v for c, v in tgt.items() if c in free and c in fit}
        if not tgt:
            raise ValueError(f"calibration target has none of the calibrated coordinates {', '.join(sorted(fit))}")
        cal = calibrate_stance(m, q0, u0, t, tgt, st, side_suffix=foot.suffix, **calibration_options)
        m = cal.model
        u0 = dict(cal.initial_speeds)
        if not cal.success:
            notes.append(f"calibration did not converge ({cal.status}); the levels use its last iterate")
    else:
        m, q0, u0, free = stance_model(model, foot, st)
    levels = simulate_levels(m, foot, q0, u0, free, st)
    return GravityStudyResult(model=m, levels=levels, shock=shock_table(levels), calibration=cal, notes=notes)


def write_stance_study(result: GravityStudyResult, out, name: str = "stance", figures: bool = True) -> dict:
    """Write the study's tables and figures into ``out``; their paths by kind.

    ``<name>_angles.csv`` (deg), ``<name>_torques.csv`` (N·m),
    ``<name>_reactions.csv`` (N) over the gravity levels,
    ``<name>_shock_transmission.csv``, ``<name>_calibration.csv`` (fitted
    parameters, fit RMS per joint in deg) and one figure per signature.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = {}
    for kind in ("angles", "torques", "reactions"):
        p = out / f"{name}_{kind}.csv"
        signature_table(result.levels, kind).to_csv(p, index=False, float_format="%.6g")
        paths[kind] = p
    p = out / f"{name}_shock_transmission.csv"
    result.shock.to_csv(p, index=False, float_format="%.4g")
    paths["shock"] = p
    if result.calibration is not None:
        cal = result.calibration
        rows = [{"item": k, "initial": cal.initial[k], "fitted": v} for k, v in cal.parameters.items()]
        rows += [{"item": f"rms_deg.{c}", "initial": math.degrees(cal.rms_initial[c]),
                  "fitted": math.degrees(r)} for c, r in cal.rms.items()]
        p = out / f"{name}_calibration.csv"
        pd.DataFrame(rows).to_csv(p, index=False, float_format="%.6g")
        paths["calibration"] = p
    if figures:
        units = {"angles": "deg", "torques": "N·m", "reactions": "N"}
        titles = {"angles": "kinematic signature: joint angles", "torques": "kinetic signature: joint torques",
                  "reactions": "GRF dissipation: floor force and joint reaction forces"}
        for kind in ("angles", "torques", "reactions"):
            curves = {}
            for lv in result.levels:
                df = getattr(lv, kind)
                curves[lv.gravity_scale] = {c: (df["time"].to_numpy(), df[c].to_numpy())
                                            for c in df.columns if c != "time"}
            paths[f"figure_{kind}"] = plot_gravity_signature(curves, out / f"{name}_{kind}.png",
                                                             unit=units[kind], title=titles[kind])
    return paths
