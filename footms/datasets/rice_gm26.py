"""The real runner of Rice et al. (../shared/data/rice-multisegment-foot, S46) on the 26-bone gm26 foot.

IK with the kinematic rhythms (seed 000) on a real lab recording with a multi-segment foot marker
set. Step by step (:func:`prepare_rice_gm26`, :func:`run_rice_gm26_trial`; the data and its frames as
:mod:`footms.datasets.rice_runner`):

1. **Model.** The gm26 foot (the real right foot of opensim-models) attached to Gait2392
   (:func:`footms.leg.gm26_attach.attach_gm26`) with the Rice foot markers on its bones
   (:func:`footms.foot.gm26.markers.protocol_markers`, protocol ``rice``: RPC RDC RLC RMC on the
   calcaneus, RNAV on the navicular, RMB1/RMH1 on MT1, RMB2/RMH2 on MT2, RM3P/RM3D on MT3,
   RMB5/RMH5 on MT5, RD1 on the hallux, RD2 on distal phalanx 2) and the AFM malleoli RLM/RMM on
   the tibia, reduced to shank and foot (:func:`footms.datasets.rice_runner.shank_foot_model`: a
   free tibia, the couplers kept).
2. **Scaling.** The tibia by the knee-centre to malleoli-midpoint length, the 26 bones uniformly by
   the mean ratio of five longitudinal foot distances between the same Rice markers (static trial over
   model), the arch-height constraints and contact ellipsoids with them
   (:func:`scaled_constraints`).
3. **Marker placement** (OpenSim's MarkerPlacer, :func:`footms.leg.scale.place_markers`) on the
   averaged static trial, the foot coordinates other than ankle and subtalar held at their neutral 0
   (coordinate tasks, weight :data:`STATIC_HOLD_WEIGHT`), the shank cluster and knee markers placed
   from that pose.
4. **IK per trial** with the rhythms (:func:`footms.analyses.ik.run_ik` with the
   :class:`~footms.io.rhythm_constraints.ModelConstraints`: couplers, hard arch heights, the
   inter-tarsal non-penetration penalty): markers low-pass filtered at the lab's 25 Hz, every placed
   marker weight 1; every independent foot coordinate but the ankle and subtalar angles held weakly at
   its neutral 0 (:data:`UNOBSERVED_WEIGHT`, as the pipeline's ik stage does for gm26 subjects): the 15
   foot markers leave bones without a marker (cuboid, cuneiforms, MT4, lesser toes) and chains of two
   joints between marked bones (navicular - cuneiform 2 - MT2) barely determined, and the MTP rhythm
   amplifies MTP5 four times from MTP1 and MTP2. The coordinates the markers do not observe at all at the
   static pose (:func:`observability`) are reported. Reported per trial: marker RMS, the frames with the
   contact penalty active and its deepest penetration, seconds.

Units: SI inside (m, rad); tables in mm and deg.
"""
from __future__ import annotations

import copy
import time as _time
import warnings
from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np

from footms.analyses.ik import IKResult, run_ik
from footms.analyses.signal import butter_lowpass
from footms.datasets.rice_runner import RiceData, RiceTrial, initial_pose, shank_foot_model
from footms.engine import KinematicModel
from footms.engine.constrained_ik import ConstrainedIK, unobservable_coordinates
from footms.foot.gm26.build import Gm26Foot
from footms.foot.gm26.markers import afm_points, protocol_markers
from footms.io.errors import FootmsInputError
from footms.io.rhythm_constraints import ModelConstraints
from footms.io.setup_xml import IKCoordinateTask, IKMarkerTask, IKSetup
from footms.io.trc import MarkerTrial
from footms.leg.gm26_attach import attach_gm26
from footms.leg.scale import MarkerPlacerSettings, PlacementResult, place_markers, scale_model
from footms.model import Marker, Model
from footms.model.rhythms import BodyPoint

__all__ = ["FOOT_DISTANCES", "STATIC_HOLD_WEIGHT", "UNOBSERVED_WEIGHT", "RiceGm26", "Gm26TrialResult",
           "scaled_constraints", "prepare_rice_gm26", "observability", "run_rice_gm26_trial"]

#: longitudinal foot distances (Rice marker pairs) of the foot scale factor
FOOT_DISTANCES = (("RPC", "RMH1"), ("RPC", "RMH5"), ("RMB1", "RMH1"), ("RMB5", "RMH5"), ("RNAV", "RMH1"))
#: shank markers placed from the static pose (no model landmark); the knee midpoint is the tibia origin
SHANK_MARKERS = ("RS1", "RS2", "RS3", "RS4", "RLKN", "RMKN")
#: weight (per rad^2, markers normalised to 1 per m^2) holding the foot coordinates at 0 in the static pose
STATIC_HOLD_WEIGHT = 1.0
#: weight (per rad^2; markers normalised to 1 per m^2) of the neutral prior on the foot coordinates during IK
UNOBSERVED_WEIGHT = 1e-4


@dataclass
class RiceGm26:
    """The scaled, marker-placed shank + gm26 foot model for the Rice runner, and how it was made."""

    model: Model
    constraints: ModelConstraints
    placement: PlacementResult
    factors: dict
    unobserved: list[str]
    foot_coordinates: list[str]
    static_rms: float  # RMS error of the foot and malleolus markers in the static pose before placement (m)
    notes: list[str] = field(default_factory=list)


@dataclass
class Gm26TrialResult:
    """IK with the rhythms of one Rice trial: the IK result, marker RMS (m), contact frames, seconds."""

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


def prepare_rice_gm26(foot: Gm26Foot, data: RiceData, landmarks=None, generic=None) -> RiceGm26:
    """The shank + gm26 model of the module doc (steps 1-3) for ``data``'s runner (right foot).

    ``landmarks`` (scan frame, m): the foot's landmark file, for its ``afm_<ABBR>`` bony points (default:
    proposed on the bone meshes).
    """
    if foot.side != "right":
        raise FootmsInputError("the Rice runner's recordings are of the right foot; the gm26 foot is "
                               f"{foot.side}")
    pts, notes = afm_points(foot, landmarks or {})
    markers, more = protocol_markers(foot, "rice", pts)
    notes += more
    res = attach_gm26(foot, generic, markers=markers, shank_markers=True)
    notes += res.notes
    full = res.model
    model = shank_foot_model(full, "right")
    model.constraints = copy.deepcopy(full.constraints)
    model.markers = {k: v for k, v in model.markers.items() if k in {m.name for m in markers} | {"RLM", "RMM"}}
    # scale factors from the static trial
    S = _static_mean(data.static)
    km = KinematicModel(model)
    X = dict(zip(km.marker_names, km.marker_positions(model.default_q())[0]))
    T = km.body_transforms(model.default_q())[0]
    tib = T[km.body_names.index("tibia_r")]
    ratios = [float(np.linalg.norm(S[a] - S[b]) / np.linalg.norm(X[a] - X[b])) for a, b in FOOT_DISTANCES]
    knee = 0.5 * (S["RLKN"] + S["RMKN"])
    s_tib = float(np.linalg.norm(0.5 * (S["RLM"] + S["RMM"]) - knee)
                  / np.linalg.norm(0.5 * (X["RLM"] + X["RMM"]) - tib[:3, 3]))
    s_foot = float(np.mean(ratios))
    bones = [b.body for b in foot.bones.values()]
    fac = {"tibia_r": [s_tib] * 3, **{b: [s_foot] * 3 for b in bones}}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        work = scale_model(model, fac)
    cons = scaled_constraints(foot.model_constraints(), s_foot, bones)
    for n in SHANK_MARKERS:
        work.markers[n] = Marker(n, "tibia_r", np.zeros(3))
    work.markers["V_knee"] = Marker("V_knee", "tibia_r", np.zeros(3))
    names = [n for n in data.static.marker_names if n in work.markers]
    pos = data.static.positions[:, [data.static.marker_names.index(n) for n in names]]
    knee_t = 0.5 * (data.static.positions[:, data.static.marker_names.index("RLKN")]
                    + data.static.positions[:, data.static.marker_names.index("RMKN")])
    st = MarkerTrial(time=data.static.time, frames=data.static.frames, marker_names=names + ["V_knee"],
                     positions=np.concatenate([pos, knee_t[:, None]], axis=1), rate=data.static.rate, units="m",
                     source=data.static.source)
    foot_coords = foot.coordinate_names()
    ind = [c for c in work.independent_coordinate_names if c in foot_coords]
    hold = [c for c in ind if c not in ("ankle_angle_r", "subtalar_angle_r")]
    tasks = [IKMarkerTask(n, True, 0.0 if n in SHANK_MARKERS else 1.0) for n in names + ["V_knee"]]
    tasks += [IKCoordinateTask(c, True, STATIC_HOLD_WEIGHT, "manual_value", 0.0) for c in hold]
    settings = MarkerPlacerSettings(tasks=tasks, time_range=(float(st.time[0]), float(st.time[-1])),
                                    solver="exact")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        placed, placement = place_markers(work, st, settings)
    del placed.markers["V_knee"]
    # which independent foot coordinates the markers observe (Jacobian rank at the static pose)
    cik = ConstrainedIK(placed, list(placed.markers), np.ones(len(placed.markers)),
                        height_constraints=[h for h in cons.heights if h.hard])
    unobserved = [c for c in observability(cik, placement.q) if c in foot_coords]
    foot_markers = [i for i, n in enumerate(placement.marker_names) if n not in SHANK_MARKERS and n != "V_knee"]
    static_rms = float(np.sqrt(np.mean(np.asarray(placement.squared_errors, float)[foot_markers])))
    return RiceGm26(placed, cons, placement, {"tibia": s_tib, "foot": s_foot, "foot_ratios": ratios}, unobserved,
                    foot_coords, static_rms, notes)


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


def run_rice_gm26_trial(prep: RiceGm26, trial: RiceTrial, data: RiceData, *, kinematic_model=None,
                        frames: Optional[slice] = None) -> Gm26TrialResult:
    """IK with the rhythms of one trial (module doc, step 4); ``frames`` selects part of it."""
    mk = trial.markers
    pos = mk.positions.copy()
    if data.marker_cutoff and data.marker_cutoff < 0.5 * mk.rate:
        pos = butter_lowpass(pos, mk.rate, data.marker_cutoff, 2, axis=0)
    sel = frames if frames is not None else slice(None)
    filt = MarkerTrial(time=mk.time[sel], frames=mk.frames[sel], marker_names=mk.marker_names, positions=pos[sel],
                       rate=mk.rate, units="m", source=mk.source)
    model = prep.model
    tasks = [IKMarkerTask(k, True, 1.0) for k in model.markers if k in mk.marker_names]
    driven = {h.dependent_coordinate for h in prep.constraints.heights if h.hard}
    held = [c for c in model.independent_coordinate_names if c in prep.foot_coordinates and c not in driven
            and c not in ("ankle_angle_r", "subtalar_angle_r")]
    ctasks = [IKCoordinateTask(c, True, UNOBSERVED_WEIGHT, "manual_value", 0.0) for c in held]
    setup = IKSetup(name=trial.name, tasks=tasks + ctasks)
    t0 = _time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ik = run_ik(model, filt, setup, kinematic_model=kinematic_model, constraints=prep.constraints,
                    initial_q=initial_pose(model, filt, prep.placement.q, kinematic_model=kinematic_model))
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
    return Gm26TrialResult(trial.name, ik, float(np.mean(ik.marker_error_rms)), n_act, deepest, sorted(pairs),
                           seconds, trial.stance)
