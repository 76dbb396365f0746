"""IK with the gm26 rhythms (seed 000) on real lab recordings of a multi-segment foot marker protocol.

The recording's right foot on the gm26 foot of a subject (any gm26 foot: the real right foot of
opensim-models in the benchmarks and tests), step by step (:func:`prepare_lab_gm26`,
:func:`run_lab_gm26_trial`; SI units, the trials in a frame with Y up):

1. **Model.** The gm26 foot attached to Gait2392 (:func:`footms.leg.gm26_attach.attach_gm26`) with the
   protocol's foot markers on its bones (:func:`footms.foot.gm26.markers.protocol_markers`: ``rice`` or
   ``ofm``) and the AFM malleoli on the tibia (named as the recording names them,
   :attr:`LabSpec.malleoli`), reduced to shank and foot
   (:func:`footms.datasets.rice_runner.shank_foot_model`: a free tibia, the couplers kept).
2. **Scaling.** The 26 bones uniformly by the mean ratio of the protocol's longitudinal foot distances
   (:attr:`LabSpec.foot_distances`; static trial over model), the tibia by the knee-centre to
   malleoli-midpoint length when the recording has a knee pair (else by the foot's factor); the
   arch-height constraints and contact ellipsoids with the bones (:func:`scaled_constraints`).
3. **Marker placement** (OpenSim's MarkerPlacer, :func:`footms.leg.scale.place_markers`) on the
   averaged static trial, the foot coordinates other than ankle and subtalar held at their neutral 0
   (weight :data:`STATIC_HOLD_WEIGHT`); the shank markers without a model landmark
   (:attr:`LabSpec.shank_markers`: cluster, tibial tuberosity, fibular head...) placed from that pose.
4. **IK per trial** with the rhythms (:func:`footms.analyses.ik.run_ik` with the
   :class:`~footms.io.rhythm_constraints.ModelConstraints`: couplers, hard arch heights, the
   inter-tarsal non-penetration penalty), every placed marker weight 1, markers low-pass filtered
   when a cut-off is given; every independent foot coordinate but the ankle and subtalar angles held
   weakly at its neutral 0 (:data:`PRIOR_WEIGHT`, as the pipeline's ik stage does for gm26 subjects): a
   lab protocol leaves bones without a marker (cuboid, cuneiforms, MT4, lesser toes) and chains of two
   joints between marked bones barely determined. The coordinates the markers do not observe at all at
   the static pose (:func:`observability`) are reported. Per trial: marker RMS, the frames with the
   contact penalty active and its deepest penetration, seconds.

Presets: :data:`RICE` (the Rice et al. runner, ../shared/data/rice-multisegment-foot, via
:mod:`footms.datasets.rice_gm26`) and :data:`OFM` (the Oxford Foot Model C3D of
../shared/data/openofm: :func:`load_ofm` turns each trial about the vertical so that the foot points
along +X and finds the right stance by Zeni et al.'s events).
"""
from __future__ import annotations

import copy
import time as _time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from footms.analyses.ik import IKResult, run_ik
from footms.analyses.signal import butter_lowpass
from footms.datasets.rice_runner import initial_pose, shank_foot_model
from footms.engine import KinematicModel
from footms.engine.constrained_ik import ConstrainedIK, unobservable_coordinates
from footms.foot.gm26.build import Gm26Foot
from footms.foot.gm26.markers import afm_points, protocol_markers
from footms.io.errors import FootmsInputError
from footms.io.rhythm_constraints import ModelConstraints
from footms.io.setup_xml import IKCoordinateTask, IKMarkerTask, IKSetup
from footms.io.trc import MarkerTrial
from footms.io.trials import load_trial
from footms.leg.gm26_attach import attach_gm26
from footms.leg.scale import MarkerPlacerSettings, PlacementResult, place_markers, scale_model
from footms.model import Marker, Model
from footms.model.rhythms import BodyPoint
from footms.util.gait_events import zeni_events

__all__ = ["LabSpec", "RICE", "OFM", "STATIC_HOLD_WEIGHT", "PRIOR_WEIGHT", "LabGm26", "Gm26TrialResult",
           "scaled_constraints", "prepare_lab_gm26", "observability", "run_lab_gm26_trial", "load_ofm",
           "OfmTrial"]

#: weight (per rad^2, markers normalised to 1 per m^2) holding the foot coordinates at 0 in the static pose
STATIC_HOLD_WEIGHT = 1.0
#: weight (per rad^2; markers normalised to 1 per m^2) of the neutral prior on the foot coordinates during IK
PRIOR_WEIGHT = 1e-4


@dataclass(frozen=True)
class LabSpec:
    """A recording's marker protocol on the gm26 foot.

    Attributes
    ----------
    protocol : str
        gm26 marker protocol of the foot markers (``rice``, ``ofm``; names ``R`` + stem).
    malleoli : tuple of (str, str)
        The recording's lateral and medial malleolus markers (the AFM LM and MM on the tibia).
    shank_markers : tuple of str
        Shank markers placed on the tibia from the static pose (weight 0 there).
    knee : tuple of (str, str) or None
        Lateral and medial knee markers (knee centre = midpoint, for the tibia's scale factor).
    foot_distances : tuple of (str, str)
        Marker pairs whose static/model length ratios give the foot's scale factor.
    """

    protocol: str
    malleoli: tuple
    shank_markers: tuple
    knee: Optional[tuple]
    foot_distances: tuple


RICE = LabSpec("rice", ("RLM", "RMM"), ("RS1", "RS2", "RS3", "RS4", "RLKN", "RMKN"), ("RLKN", "RMKN"),
               (("RPC", "RMH1"), ("RPC", "RMH5"), ("RMB1", "RMH1"), ("RMB5", "RMH5"), ("RNAV", "RMH1")))
OFM = LabSpec("ofm", ("RANK", "RMMA"), ("RTUB", "RTIB", "RSHN", "RHFB", "RKNE"), None,
              (("RHEE", "RD1M"), ("RHEE", "RD5M"), ("RP1M", "RD1M"), ("RP5M", "RD5M")))


@dataclass
class LabGm26:
    """The scaled, marker-placed shank + gm26 foot model for a recording, and how it was made."""

    model: Model
    constraints: ModelConstraints
    placement: PlacementResult
    factors: dict
    unobserved: list[str]
    foot_coordinates: list[str]
    static_rms: float  # RMS error of the foot and malleolus markers in the static pose before placement (m)
    spec: LabSpec = RICE
    notes: list[str] = field(default_factory=list)


@dataclass
class Gm26TrialResult:
    """IK with the rhythms of one trial: the IK result, marker RMS (m), contact frames, seconds, stance (s)."""

    name: str
    ik: IKResult
    marker_rms: float
    contact_frames: int
    max_penetration: float
    contact_pairs: list[str]
    seconds: float
    stance: tuple[float, float]


def _scale_point(p: BodyPoint, s: float) -> BodyPoint:
    return BodyPoint(p.body, np.asarray(p.location, float) * s)


def scaled_constraints(c: ModelConstraints, factor: float, bodies: Sequence[str]) -> ModelConstraints:
    """``c`` for the foot scaled uniformly by ``factor`` (the bodies ``bodies``): body-point locations,
    neutral height offsets (m), contact sample points, ellipsoid centres and radii times ``factor``."""
    bs = set(bodies)
    heights = []
    for h in c.heights:
        h2 = copy.deepcopy(h)
        for k in ("base_a", "base_b", "control", "point"):
            p = getattr(h, k)
            setattr(h2, k, _scale_point(p, factor) if p.body in bs else p)
        h2.offset = float(h.offset) * factor
        heights.append(h2)
    contacts = []
    for e in c.contacts:
        e2 = copy.deepcopy(e)
        if e.body_a in bs:
            e2.points = np.asarray(e.points, float) * factor
        if e.body_b in bs:
            e2.centre = np.asarray(e.centre, float) * factor
            e2.radii = np.asarray(e.radii, float) * factor
        contacts.append(e2)
    return ModelConstraints(heights, contacts, list(c.soft_couplers), c.contact_weight, c.source)


def _static_mean(static: MarkerTrial) -> dict[str, np.ndarray]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return {n: np.nanmean(static.positions[:, i], axis=0) for i, n in enumerate(static.marker_names)}


def prepare_lab_gm26(foot: Gm26Foot, static: MarkerTrial, spec: LabSpec, landmarks=None, generic=None) -> LabGm26:
    """The shank + gm26 model of the module doc (steps 1-3) for the recording's right foot.

    ``static`` (ground, m, Y up, the foot along +X); ``landmarks`` (scan frame, m): the foot's landmark
    file, for its ``afm_<ABBR>`` bony points (default: proposed on the bone meshes).
    """
    if foot.side != "right":
        raise FootmsInputError(f"the recordings are of the right foot; the gm26 foot is {foot.side}")
    pts, notes = afm_points(foot, landmarks or {})
    markers, more = protocol_markers(foot, spec.protocol, pts)
    notes += more
    res = attach_gm26(foot, generic, markers=markers, shank_markers=True)
    notes += res.notes
    full = res.model
    for afm, name in zip(("RLM", "RMM"), spec.malleoli):  # the AFM malleoli, named as the recording does
        mk = full.markers.pop(afm)
        full.markers[name] = Marker(name, mk.body, mk.location.copy())
    model = shank_foot_model(full, "right")
    model.constraints = copy.deepcopy(full.constraints)
    keep = {m.name for m in markers} | set(spec.malleoli)
    model.markers = {k: v for k, v in model.markers.items() if k in keep}
    S = _static_mean(static)
    absent = [n for n in keep | set(spec.shank_markers) if n not in S]
    if absent:
        raise FootmsInputError(f"{static.source or 'static trial'}: marker(s) {', '.join(sorted(absent))} of the "
                               f"{spec.protocol} protocol are missing")
    km = KinematicModel(model)
    X = dict(zip(km.marker_names, km.marker_positions(model.default_q())[0]))
    T = km.body_transforms(model.default_q())[0]
    tib = T[km.body_names.index("tibia_r")]
    ratios = [float(np.linalg.norm(S[a] - S[b]) / np.linalg.norm(X[a] - X[b])) for a, b in spec.foot_distances]
    s_foot = float(np.mean(ratios))
    lm, mm = spec.malleoli
    if spec.knee is not None:
        knee = 0.5 * (S[spec.knee[0]] + S[spec.knee[1]])
        s_tib = float(np.linalg.norm(0.5 * (S[lm] + S[mm]) - knee) / np.linalg.norm(0.5 * (X[lm] + X[mm]) - tib[:3, 3]))
    else:
        s_tib = s_foot
        notes.append("no knee marker pair: the tibia is scaled by the foot's factor")
    bones = [b.body for b in foot.bones.values()]
    fac = {"tibia_r": [s_tib] * 3, **{b: [s_foot] * 3 for b in bones}}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        work = scale_model(model, fac)
    cons = scaled_constraints(foot.model_constraints(), s_foot, bones)
    for n in spec.shank_markers:
        work.markers[n] = Marker(n, "tibia_r", np.zeros(3))
    names = [n for n in static.marker_names if n in work.markers]
    pos = static.positions[:, [static.marker_names.index(n) for n in names]]
    extra, extra_pos = [], []
    if spec.knee is not None:  # the knee centre = the tibia origin
        work.markers["V_knee"] = Marker("V_knee", "tibia_r", np.zeros(3))
        extra, extra_pos = ["V_knee"], [0.5 * (static.positions[:, static.marker_names.index(spec.knee[0])]
                                               + static.positions[:, static.marker_names.index(spec.knee[1])])]
    st = MarkerTrial(time=static.time, frames=static.frames, marker_names=names + extra,
                     positions=np.concatenate([pos] + [p[:, None] for p in extra_pos], axis=1), rate=static.rate,
                     units="m", source=static.source)
    foot_coords = foot.coordinate_names()
    ind = [c for c in work.independent_coordinate_names if c in foot_coords]
    hold = [c for c in ind if c not in ("ankle_angle_r", "subtalar_angle_r")]
    tasks = [IKMarkerTask(n, True, 0.0 if n in spec.shank_markers else 1.0) for n in names + extra]
    tasks += [IKCoordinateTask(c, True, STATIC_HOLD_WEIGHT, "manual_value", 0.0) for c in hold]
    settings = MarkerPlacerSettings(tasks=tasks, time_range=(float(st.time[0]), float(st.time[-1])),
                                    solver="exact")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        placed, placement = place_markers(work, st, settings)
    if extra:
        del placed.markers["V_knee"]
    cik = ConstrainedIK(placed, list(placed.markers), np.ones(len(placed.markers)),
                        height_constraints=[h for h in cons.heights if h.hard])
    unobserved = [c for c in observability(cik, placement.q) if c in foot_coords]
    fm = [i for i, n in enumerate(placement.marker_names) if n not in spec.shank_markers and n != "V_knee"]
    static_rms = float(np.sqrt(np.mean(np.asarray(placement.squared_errors, float)[fm])))
    return LabGm26(placed, cons, placement, {"tibia": s_tib, "foot": s_foot, "foot_ratios": ratios}, unobserved,
                   foot_coords, static_rms, spec, notes)


def observability(cik: ConstrainedIK, q: np.ndarray, step: float = 1e-6) -> list[str]:
    """The free coordinates of ``cik`` its markers do not observe at ``q`` (rad, m): the rank-deficient
    columns of the marker Jacobian (central differences, hard constraints solved;
    :func:`footms.engine.constrained_ik.unobservable_coordinates`)."""
    q = np.asarray(q, float)
    cols = []
    for i in cik.free:
        a, b = q.copy(), q.copy()
        a[i] += step
        b[i] -= step
        cols.append(((cik.marker_positions(a) - cik.marker_positions(b)) / (2 * step)).ravel())
    return unobservable_coordinates(np.column_stack(cols), cik.free_names)


def run_lab_gm26_trial(prep: LabGm26, markers: MarkerTrial, name: str, stance: tuple[float, float], *,
                       cutoff: Optional[float] = None, kinematic_model=None, frames: Optional[slice] = None
                       ) -> Gm26TrialResult:
    """IK with the rhythms of one trial (module doc, step 4); ``frames`` selects part of it, ``cutoff`` (Hz)
    low-pass filters the markers first (2nd order, zero lag)."""
    pos = markers.positions.copy()
    if cutoff and cutoff < 0.5 * markers.rate:
        pos = butter_lowpass(pos, markers.rate, cutoff, 2, axis=0)
    sel = frames if frames is not None else slice(None)
    filt = MarkerTrial(time=markers.time[sel], frames=markers.frames[sel], marker_names=markers.marker_names,
                       positions=pos[sel], rate=markers.rate, units="m", source=markers.source)
    model = prep.model
    tasks = [IKMarkerTask(k, True, 1.0) for k in model.markers if k in markers.marker_names]
    driven = {h.dependent_coordinate for h in prep.constraints.heights if h.hard}
    held = [c for c in model.independent_coordinate_names if c in prep.foot_coordinates and c not in driven
            and c not in ("ankle_angle_r", "subtalar_angle_r")]
    ctasks = [IKCoordinateTask(c, True, PRIOR_WEIGHT, "manual_value", 0.0) for c in held]
    setup = IKSetup(name=name, tasks=tasks + ctasks)
    shank = [n for n in prep.spec.shank_markers + prep.spec.malleoli if n in model.markers]
    t0 = _time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ik = run_ik(model, filt, setup, kinematic_model=kinematic_model, constraints=prep.constraints,
                    initial_q=initial_pose(model, filt, prep.placement.q, shank=shank,
                                           kinematic_model=kinematic_model))
    seconds = _time.perf_counter() - t0
    for w in caught:  # the trial's trunk and thigh markers are not on the shank-foot model: expected
        if "are not in model" not in str(w.message):
            warnings.warn(str(w.message), w.category, stacklevel=2)
    cik = ConstrainedIK(model, [], np.zeros(0), height_constraints=[h for h in prep.constraints.heights if h.hard],
                        contacts=prep.constraints.contacts, kinematic_model=kinematic_model)
    n_act, deepest, pairs = 0, 0.0, set()
    for q in ik.q:
        k, d, names = cik.contact_state(q)
        if k:
            n_act += 1
            deepest = max(deepest, d)
            pairs.update(names)
    return Gm26TrialResult(name, ik, float(np.mean(ik.marker_error_rms)), n_act, deepest, sorted(pairs), seconds,
                           stance)


# ------------------------------------------------------------------ the openofm recordings
@dataclass
class OfmTrial:
    """An Oxford Foot Model trial turned so that the right foot points along +X; right stance (s) or None."""

    name: str
    markers: MarkerTrial
    stance: Optional[tuple[float, float]]


def _turned(trial: MarkerTrial) -> MarkerTrial:
    """``trial`` turned about the vertical (Y) so that the mean right heel -> toe direction is +X."""
    P = trial.positions
    d = np.nanmean(P[:, trial.marker_names.index("RTOE")] - P[:, trial.marker_names.index("RHEE")], axis=0)
    a = float(np.arctan2(-d[2], d[0]))  # rotation about +Y taking d onto +X
    c, s = np.cos(a), np.sin(a)
    R = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    return MarkerTrial(time=trial.time, frames=trial.frames, marker_names=list(trial.marker_names),
                       positions=P @ R.T, rate=trial.rate, units="m", source=trial.source)


def load_ofm(folder) -> tuple[MarkerTrial, list[OfmTrial]]:
    """``static.c3d`` and ``dynamic.c3d`` of ../shared/data/openofm: (static, [dynamic]), ground Y up, m,
    each turned so that the right foot points along +X (joint angles do not depend on that turn); the
    dynamic trial's right stance from Zeni et al.'s events (heel RHEE, toe RTOE, sacrum mid-PSIS)."""
    folder = Path(folder)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # no force plates in these files (said by the reader)
        static = load_trial(folder / "static.c3d").markers
        dyn = load_trial(folder / "dynamic.c3d").markers
    static, dyn = _turned(static), _turned(dyn)
    P = dyn.positions
    sac = 0.5 * (P[:, dyn.marker_names.index("LPSI")] + P[:, dyn.marker_names.index("RPSI")])
    ev = zeni_events(dyn.time, P[:, dyn.marker_names.index("RHEE")], P[:, dyn.marker_names.index("RTOE")], sac)
    stance = None
    for hs in ev.heel_strike:
        after = [to for to in ev.toe_off if to > hs]
        if after:
            stance = (float(hs), float(after[0]))
            break
    return static, [OfmTrial("dynamic", dyn, stance)]
