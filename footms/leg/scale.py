"""Scale a generic model to a subject with OpenSim's Scale Tool semantics.

The three steps of OpenSim's ``ScaleTool`` (``GenericModelMaker``,
``ModelScaler``, ``MarkerPlacer``), as pure functions on model copies:

1. :func:`update_marker_set` replaces the model's markers by a marker set
   (``Model::updateMarkerSet``: a marker of the same name is replaced, the
   others are appended).
2. :func:`compute_scale_factors` makes one ``(sx, sy, sz)`` per body
   (ground included) from the measurements and manual scales in
   ``scaling_order``; :func:`scale_model` applies them
   (``Model::scale``):

   * body mass centres, mesh ``scale_factors``, marker and path-point
     locations (muscles, PathSprings) and offset-frame translations
     (joints, BushingForces) are multiplied element-wise by the factors of
     the body they are fixed to (PointToPointSpring points and contact
     geometry are not scaled, as in OpenSim);
   * a CustomJoint's translation functions are wrapped in a
     ``MultiplierFunction`` whose scale is ``|axis| . factors`` of the
     joint's parent body (an existing MultiplierFunction has its scale
     multiplied; a ``LinearFunction`` with slope 1 and intercept 0 is a
     degree of freedom and is left alone);
   * a MovingPathPoint's location functions are wrapped in a
     ``MultiplierFunction`` with the factor of their axis (only the
     components that depend on a coordinate, as OpenSim);
   * inertia follows ``Body::scaleInertialProperties`` (uniform factors:
     times s^2; otherwise OpenSim's cylinder approximation);
     ``preserve_mass_distribution`` false also multiplies masses by
     ``sx*sy*sz``; then, with a subject mass, every mass and inertia is
     multiplied by ``subject mass / model mass``;
   * wrap objects: translations element-wise, sizes as OpenSim's
     ``extendScale`` (:func:`footms.model.wrap.scale_wrap_object`);
   * each muscle's optimal fibre length and tendon slack length are
     multiplied by (muscle-tendon length after / before) at the default
     pose (``extendPostScale`` of all fibre-length muscles; a
     ``RigidTendonMuscle`` is left alone, as in OpenSim), and so is each
     PathSpring's resting length.

   A measurement factor is the mean over its marker pairs of (distance of
   the experimental markers, averaged over the frames of the time range /
   distance of the model markers at the default pose). It is applied to the
   listed axes of the listed bodies; a manual scale sets all three factors.

3. :func:`place_markers` solves one frame of IK on the scaled model (the
   static trial averaged over the time range; marker weights and
   coordinate tasks from the IK task set; OpenSim's objective, see
   :mod:`footms.analyses.ik`) and moves every non-fixed marker to its
   experimental position expressed in its body at that pose
   (:func:`register_markers`). Markers absent from the static trial are
   deleted first (``deleteUnusedMarkers``). By default the pose is found
   the way OpenSim's AssemblySolver finds it (:func:`simbody_lbfgs`:
   Simbody's L-BFGS from the default pose, stopped at accuracy 1e-4),
   because OpenSim stops well before the weakly weighted coordinates
   (e.g. lumbar) converge and the placed markers inherit that pose.

footms addition: the personalized foot segments (``talus``,
``calcaneus``, ``midfoot``, ``forefoot``, ``toes`` of a side that has the
personalized foot, i.e. ``calcaneus_<s>``, ``midfoot_<s>`` or
``forefoot_<s>`` bodies) keep factor 1 by default: their geometry comes
from the subject's CT (:func:`personalized_foot_bodies`). Gait2392's
``talus_r``/``calcn_r``/``toes_r`` are generic and are scaled.

Where footms differs from OpenSim, only for input OpenSim cannot use: a
marker pair distance averages the frames where both markers are seen
(OpenSim gives NaN and drops the measurement); the static-pose target
averages the frames where a marker is seen (OpenSim's table average
propagates NaN and drops the marker from the IK). A unit factor leaves a
function unwrapped (OpenSim wraps it in a MultiplierFunction with scale 1:
the same numbers).

The settings and their YAML live in :mod:`footms.leg.scale_setup`, marker-set
files in :mod:`footms.io.marker_set`, Simbody's L-BFGS in
:mod:`footms.engine.lbfgs`; they are re-exported here.

Units: SI (m, kg, rad) throughout; experimental marker data in metres (the
TRC reader converts).
"""
from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Optional, Sequence

import numpy as np

from footms.foot.gm26.bones import BONES as GM26_BONES
from footms.io.errors import FootmsInputError, require_interpreted
from footms.io.setup_xml import IKCoordinateTask
from footms.io.trc import MarkerTrial
from footms.model import BushingForce, Marker, Model, MovingPathPoint, PathSpring
from footms.model.functions import LinearFunction, MultiplierFunction
from footms.model.wrap import scale_wrap_object
from footms.io.marker_set import read_marker_set, update_marker_set
from footms.engine.forces import path_spring_lengths
from footms.util import gates
from footms.engine.ik_solver import IKSolver
from footms.engine.lbfgs import SIMTK_SIGNIFICANT, simbody_lbfgs
from footms.leg.scale_setup import (ManualScale, MarkerPlacerSettings, Measurement, ModelScalerSettings,
                                    ScaleSetup, SCALING_ORDER, axes_index, load_scale_setup, read_scale_config,
                                    scale_setup_from_mapping)
from footms.engine import KinematicModel
from footms.io.atomic import atomic_write_text
from footms.io.osim import read_osim, write_osim
from footms.io.storage import Table, read_storage, write_mot
from footms.io.trials import read_markers

__all__ = [
    "Measurement",
    "ManualScale",
    "ModelScalerSettings",
    "MarkerPlacerSettings",
    "ScaleSetup",
    "MeasurementResult",
    "PlacementResult",
    "ScaleResult",
    "ScaleWarning",
    "FOOT_SEGMENTS",
    "personalized_foot_bodies",
    "read_marker_set",
    "update_marker_set",
    "frame_range",
    "measurement_scale_factor",
    "compute_scale_factors",
    "scale_inertia",
    "scale_model",
    "static_pose_targets",
    "place_markers",
    "register_markers",
    "simbody_lbfgs",
    "write_static_pose",
    "scale_subject",
    "scale_setup_from_mapping",
    "read_scale_config",
    "load_scale_setup",
    "scale_factor_table",
    "write_scale_outputs",
]

#: segments of the personalized five-segment foot (bodies ``<segment>_r``/``_l``)
FOOT_SEGMENTS = ("talus", "calcaneus", "midfoot", "forefoot", "toes")
#: segments that only the personalized foot has (they mark a side as personalized)
_FOOT_MARKERS = ("calcaneus", "midfoot", "forefoot")
_UNITY = np.ones(3)
#: muscle types whose extendPostScale rescales fibre and tendon lengths
_POSTSCALE_MUSCLES = (
    "Thelen2003Muscle",
    "Millard2012EquilibriumMuscle",
    "Millard2012AccelerationMuscle",
    "Schutte1993Muscle_Deprecated",
    "Delp1990Muscle_Deprecated",
    "DeGrooteFregly2016Muscle",
)


class ScaleWarning(UserWarning):
    """A recoverable problem while scaling (unused measurement, moved markers, ...)."""


# ------------------------------------------------------------------ results
@dataclass
class MeasurementResult:
    """One measurement: per pair (marker 1, marker 2, model distance m,
    experimental distance m), the factor (NaN: not used) and why not."""

    name: str
    pairs: list[tuple[str, str, float, float]]
    factor: float
    bodies: dict[str, str]
    problem: str = ""

    @property
    def used(self) -> bool:
        """Whether the measurement gave a factor."""
        return bool(np.isfinite(self.factor))


@dataclass
class PlacementResult:
    """The static pose and marker errors of :func:`place_markers`.

    ``q`` (rad, m) in ``coordinate_names`` order; ``squared_errors`` (m^2)
    per tracked marker before the markers were moved, in ``marker_names``
    order; ``rms`` and ``max`` (m) as OpenSim logs them; ``moved`` lists
    the markers relocated; ``deleted`` the model markers absent from the
    static trial.
    """

    time: float
    q: np.ndarray
    coordinate_names: list[str]
    marker_names: list[str]
    marker_weights: np.ndarray
    squared_errors: np.ndarray
    moved: list[str]
    deleted: list[str]
    iterations: int
    converged: bool

    @property
    def total_squared_error(self) -> float:
        """Sum of the squared marker errors, m^2."""
        return float(np.nansum(self.squared_errors))

    @property
    def rms(self) -> float:
        """RMS marker error, m."""
        n = len(self.marker_names)
        return math.sqrt(self.total_squared_error / n) if n else 0.0

    @property
    def max(self) -> float:
        """Largest marker error, m."""
        return float(np.sqrt(np.nanmax(self.squared_errors))) if len(self.marker_names) else 0.0

    @property
    def worst_marker(self) -> str:
        """The marker with the largest error."""
        return self.marker_names[int(np.nanargmax(self.squared_errors))] if self.marker_names else ""


@dataclass
class ScaleResult:
    """Everything :func:`scale_subject` produced.

    ``model`` is the final model (scaled, markers placed), ``scaled_model``
    the model after scaling only. ``factors`` maps every body (and
    ``ground``) to its ``(sx, sy, sz)``; ``sources`` says where each came
    from (``'unscaled'``, ``'measurement:<name>'``, ``'manual'``,
    ``'excluded'``).
    """

    model: Model
    scaled_model: Model
    factors: dict[str, np.ndarray]
    sources: dict[str, str]
    measurements: list[MeasurementResult]
    placement: Optional[PlacementResult]
    mass_before: float
    mass_after: float
    excluded: list[str]


# ----------------------------------------------------------- feet excluded
def personalized_foot_bodies(model: Model) -> list[str]:
    """Bodies of the personalized five-segment foot present in ``model``.

    A side counts as personalized when it has a ``calcaneus_<s>``,
    ``midfoot_<s>`` or ``forefoot_<s>`` body; then all of that side's
    ``talus``, ``calcaneus``, ``midfoot``, ``forefoot`` and ``toes`` bodies
    are returned; a side with the 26-bone gm26 foot (a ``navicular_<s>``
    body) gives its 26 bone bodies. Gait2392 (``calcn_r``, ...) has none.
    """
    out: list[str] = []
    for side in ("_r", "_l"):
        if any(seg + side in model.bodies for seg in _FOOT_MARKERS):
            out.extend(seg + side for seg in FOOT_SEGMENTS if seg + side in model.bodies)
        elif "navicular" + side in model.bodies:  # the 26-bone gm26 foot: every bone is the subject's own
            out.extend(b + side for b in GM26_BONES if b + side in model.bodies)
    return out


# ---------------------------------------------------------- scale factors
def frame_range(time: np.ndarray, t0: float, t1: float) -> tuple[int, int]:
    """First and last frame of OpenSim's ``MarkerData::findFrameRange``.

    Start: the last frame at or before ``t0`` (else the first frame); end:
    the first frame from there at or after ``t1`` (else the last frame).
    ``time`` (N,) float, s, increasing; ``t0``, ``t1`` s. Returns the two
    row indices (inclusive).
    """
    time = np.asarray(time, dtype=float)
    if t0 > t1:
        raise FootmsInputError(f"time range [{t0}, {t1}] s: start is after end; fix time_range")
    n = time.size
    start, end = 0, n - 1
    before = np.flatnonzero(time <= t0)
    if before.size:
        start = int(before[-1])
    after = np.flatnonzero(time[start:] >= t1)
    if after.size:
        end = start + int(after[0])
    return start, end


def _model_marker_positions(model: Model, q: Optional[np.ndarray] = None) -> dict[str, np.ndarray]:
    km = KinematicModel(model)
    if not km.marker_names:
        return {}
    X = km.marker_positions(model.default_q() if q is None else q)[0]
    return {n: X[i] for i, n in enumerate(km.marker_names)}


def measurement_scale_factor(
    measurement: Measurement,
    model_positions: Mapping[str, np.ndarray],
    trial: MarkerTrial,
    time_range: tuple[float, float],
) -> MeasurementResult:
    """Scale factor of one measurement (OpenSim's ``computeMeasurementScaleFactor``).

    ``model_positions``: model markers in ground at the default pose (m).
    For each pair, experimental distance = mean over the frames of
    :func:`frame_range` of |p2 - p1| (frames where either marker is missing
    are skipped); factor = mean over the pairs of experimental / model
    distance. NaN (with ``problem`` set) when a marker is missing from the
    model or the trial, or the measurement has no pairs.
    """
    res = MeasurementResult(measurement.name, [], math.nan, dict(measurement.body_scales))
    if not measurement.marker_pairs:
        res.problem = "no marker pairs"
        return res
    i0, i1 = frame_range(trial.time, *time_range)
    ratios = []
    for a, b in measurement.marker_pairs:
        missing = [m for m in (a, b) if m not in model_positions]
        if missing:
            res.problem = f"marker(s) {', '.join(missing)} not in the model"
            return res
        absent = [m for m in (a, b) if m not in trial.marker_names]
        if absent:
            res.problem = f"marker(s) {', '.join(absent)} not in the trial {trial.source or ''}".rstrip()
            return res
        model_d = float(np.linalg.norm(np.asarray(model_positions[b]) - np.asarray(model_positions[a])))
        pa = trial.marker(a)[i0:i1 + 1]
        pb = trial.marker(b)[i0:i1 + 1]
        d = np.linalg.norm(pb - pa, axis=1)
        d = d[np.isfinite(d)]
        if d.size == 0:
            res.problem = f"markers {a}, {b} are never both seen in the time range"
            return res
        exp_d = float(d.mean())
        res.pairs.append((a, b, model_d, exp_d))
        ratios.append(exp_d / model_d if model_d > 0 else math.nan)
    res.factor = float(np.mean(ratios))
    if not np.isfinite(res.factor):
        res.problem = "a model marker distance is zero"
    return res




def compute_scale_factors(
    model: Model,
    settings: ModelScalerSettings,
    trial: Optional[MarkerTrial] = None,
    exclude: Optional[Sequence[str]] = None,
) -> tuple[dict[str, np.ndarray], dict[str, str], list[MeasurementResult]]:
    """Per-body scale factors in ``settings.scaling_order``.

    Model marker distances are taken at the default pose of ``model``
    (with the marker set already merged). ``exclude``: bodies reset to 1
    afterwards (``None``: :func:`personalized_foot_bodies`).

    Returns ``(factors, sources, measurements)``: ``{body: (3,)}`` for
    ``ground`` and every body, where each factor came from, and each
    measurement's result.
    """
    factors = {"ground": _UNITY.copy(), **{b: _UNITY.copy() for b in model.bodies}}
    sources = {b: "unscaled" for b in factors}
    results: list[MeasurementResult] = []
    for step in settings.scaling_order:
        kind = SCALING_ORDER.get(str(step).replace(" ", "").lower())
        if kind is None:
            raise FootmsInputError(
                f"scaling_order: {step!r} is not 'measurements' or 'manualScale'; fix the setup")
        if kind == "measurements":
            active = [m for m in settings.measurements if m.apply]
            if not active:
                continue
            if trial is None:
                raise FootmsInputError(
                    "measurements are used but no marker file (static trial) is given; set "
                    "the ModelScaler's marker_file or pass the trial")
            positions = _model_marker_positions(model)
            for meas in active:
                r = measurement_scale_factor(meas, positions, trial, settings.time_range)
                results.append(r)
                if not r.used:
                    warnings.warn(f"measurement '{meas.name}' not used to scale {model.name}: "
                                  f"{r.problem}", ScaleWarning, stacklevel=2)
                    continue
                for body, axes in meas.body_scales.items():
                    if body not in factors:
                        warnings.warn(f"measurement '{meas.name}': model {model.name} has no body "
                                      f"'{body}' (ignored)", ScaleWarning, stacklevel=2)
                        continue
                    f = factors[body].copy()
                    f[axes_index(axes, f"measurement '{meas.name}' body '{body}'")] = r.factor
                    factors[body] = f
                    sources[body] = f"measurement:{meas.name}"
        else:
            for s in settings.manual_scales:
                if not s.apply:
                    continue
                if s.body not in factors:
                    warnings.warn(f"manual scale: model {model.name} has no body '{s.body}' (ignored)",
                                  ScaleWarning, stacklevel=2)
                    continue
                factors[s.body] = np.array(s.factors, dtype=float)
                sources[s.body] = "manual"
    for b in (personalized_foot_bodies(model) if exclude is None else exclude):
        if b in factors:
            factors[b] = _UNITY.copy()
            sources[b] = "excluded"
    return factors, sources, results


# ------------------------------------------------------------------ scaling
def _inertia_matrix(i6: np.ndarray) -> np.ndarray:
    xx, yy, zz, xy, xz, yz = (float(v) for v in i6)
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def _inertia_vector(M: np.ndarray) -> np.ndarray:
    return np.array([M[0, 0], M[1, 1], M[2, 2], M[0, 1], M[0, 2], M[1, 2]], dtype=float)


def _numerically_equal(a: float, b: float) -> bool:
    return abs(a - b) <= max(abs(a), abs(b), 1.0) * SIMTK_SIGNIFICANT


def scale_inertia(inertia: Sequence[float], mass: float, factors: Sequence[float],
                  scale_mass: bool) -> tuple[float, np.ndarray]:
    """``Body::scaleInertialProperties``: new (mass, inertia (6,)) of a body.

    ``inertia`` is (Ixx, Iyy, Izz, Ixy, Ixz, Iyz) about the mass centre
    (kg m^2), ``mass`` in kg. Uniform factors s: inertia times s^2 (and
    times the volume ratio when ``scale_mass``). Otherwise the body is taken
    as a cylinder along its smallest principal diagonal entry, whose radius
    and length are scaled; products of inertia are scaled by the two
    factors of their axes. ``factors`` (3,) float, dimensionless, along the
    body frame's x, y, z; the inertia is in the body frame, before and after.
    """
    s = np.asarray(factors, dtype=float).reshape(3)
    unscaled = float(mass)
    vol = abs(s[0] * s[1] * s[2])
    new_mass = unscaled * vol if scale_mass else unscaled
    I = _inertia_matrix(inertia)
    if new_mass <= np.finfo(float).eps:
        return new_mass, np.zeros(6)
    if _numerically_equal(s[0], s[1]) and _numerically_equal(s[1], s[2]):
        if scale_mass:
            I = I * vol
        I = I * (s[0] * s[0])
        return new_mass, _inertia_vector(I)
    if I[0, 0] <= I[1, 1]:
        axis = 0 if I[0, 0] <= I[2, 2] else 2
    elif I[1, 1] <= I[2, 2]:
        axis = 1
    else:
        axis = 2
    term = 2.0 * I[axis, axis] / unscaled
    radius = math.sqrt(term) if term >= 0 else 0.0
    oa = 1 if axis == 0 else 0
    term = 12.0 * (I[oa, oa] - 0.25 * unscaled * radius * radius) / unscaled
    length = math.sqrt(term) if term >= 0 else 0.0
    length *= s[axis]
    others = [k for k in range(3) if k != axis]
    rad_sqr = radius * s[others[0]] * radius * s[others[1]]
    J = I.copy()
    for k in range(3):
        J[k, k] = (0.5 * new_mass * rad_sqr if k == axis
                   else new_mass * (length * length / 12.0 + 0.25 * rad_sqr))
    for a, b in ((0, 1), (0, 2), (1, 2)):
        p = I[a, b] * s[a] * s[b]
        if scale_mass:
            p *= vol
        J[a, b] = J[b, a] = p
    return new_mass, _inertia_vector(J)


def _wrap(fun, scale: float):
    """OpenSim's scaling of a function: wrap in (or update) a MultiplierFunction."""
    if scale == 1.0:
        return fun
    if isinstance(fun, MultiplierFunction):
        return MultiplierFunction(function=fun.function, scale=fun.scale * scale, name=fun.name)
    return MultiplierFunction(function=fun, scale=float(scale), name=getattr(fun, "name", "function"))


def _is_dof_function(fun) -> bool:
    return isinstance(fun, LinearFunction) and fun.slope == 1.0 and fun.intercept == 0.0


def _default_lengths(model: Model) -> np.ndarray:
    if not model.muscles:
        return np.zeros(0)

    return KinematicModel(model).muscle_lengths(model.default_q())[0]


def scale_model(
    model: Model,
    factors: Mapping[str, Sequence[float]],
    mass: Optional[float] = None,
    preserve_mass_distribution: bool = True,
) -> Model:
    """A scaled copy of ``model`` (OpenSim's ``Model::scale``).

    ``factors``: ``{body: (sx, sy, sz)}``; bodies not listed (and ground)
    keep factor 1. ``mass`` (kg): the total mass after scaling (``None`` or
    ``<= 0``: no mass normalisation). ``preserve_mass_distribution`` false
    multiplies each body's mass by ``sx*sy*sz`` before the normalisation.
    See the module docstring for every property that changes.
    """
    unknown = [b for b in factors if b != "ground" and b not in model.bodies]
    if unknown:
        raise FootmsInputError(f"scale factors for bodies the model '{model.name}' does not have: "
                               + ", ".join(unknown))

    def f(body: str) -> np.ndarray:
        return np.asarray(factors.get(body, _UNITY), dtype=float).reshape(3)

    # components footms does not interpret and OpenSim would scale (wrap objects, contact geometry,
    # forces with attachment points, constraints) stop the scaling, naming them
    require_interpreted(model, "scale", "footms scale")
    lengths_before = _default_lengths(model)
    springs_before = path_spring_lengths(model)
    out = model.copy()
    # bodies: mass centre and geometry (Frame::scaleAttachedGeometry)
    for name, b in out.bodies.items():
        s = f(name)
        b.mass_center = b.mass_center * s
        for g in b.geometry:
            g.scale_factors = np.asarray(g.scale_factors, float) * s
    for g in out.ground_geometry:
        g.scale_factors = np.asarray(g.scale_factors, float) * f("ground")
    # wrap objects (WrapObject::extendScale and its subclasses)
    for w in out.wrap_objects.values():
        if not np.all(f(w.body) == 1.0):
            scale_wrap_object(w, f(w.body))
    # joints: offset frames and CustomJoint translation functions
    for j in out.joints:
        sp = f(j.parent_body)
        j.parent_frame.translation = j.parent_frame.translation * sp
        j.child_frame.translation = j.child_frame.translation * f(j.child_body)
        if j.type == "CustomJoint":
            for ta in j.transform_axes[3:6]:
                if ta.function is None or _is_dof_function(ta.function):
                    continue
                k = float(np.abs(np.asarray(ta.axis, float)) @ sp)
                ta.function = _wrap(ta.function, k)
    # markers and path points
    for m in out.markers.values():
        m.location = m.location * f(m.body)
    # (a PathSpring's path too; a BushingForce's offset frames as joint frames; OpenSim scales
    # neither PointToPointSpring points nor contact geometry)
    paths = [mus.path for mus in out.muscles.values()]
    paths += [el.path for el in out.forces if isinstance(el, PathSpring)]
    for el in out.forces:
        if isinstance(el, BushingForce):
            for fr in (el.frame1, el.frame2):
                if fr.name:
                    fr.translation = fr.translation * f(fr.parent)
    for path in paths:
        for p in path.points:
            s = f(p.body)
            p.location = p.location * s
            if isinstance(p, MovingPathPoint):
                for k, c in enumerate("xyz"):
                    fun = getattr(p, f"{c}_location")
                    if fun is not None and getattr(p, f"{c}_coordinate"):
                        setattr(p, f"{c}_location", _wrap(fun, float(s[k])))
    # inertial properties, then the total mass
    for name, b in out.bodies.items():
        b.mass, b.inertia = scale_inertia(b.inertia, b.mass, f(name), not preserve_mass_distribution)
    if mass is not None and mass > 0:
        total = sum(b.mass for b in out.bodies.values())
        if total > 0:
            k = float(mass) / total
            for b in out.bodies.values():
                b.mass *= k
                b.inertia = b.inertia * k
    # muscles: fibre and tendon lengths follow the path length at the default pose
    if out.muscles:
        lengths_after = _default_lengths(out)
        for i, mus in enumerate(out.muscles.values()):
            if mus.type not in _POSTSCALE_MUSCLES or lengths_before[i] <= 0:
                continue
            ratio = float(lengths_after[i] / lengths_before[i])
            mus.optimal_fiber_length *= ratio
            mus.tendon_slack_length *= ratio
    # PathSprings: the resting length follows the path length at the default pose (extendPostScale)
    if springs_before:
        springs_after = path_spring_lengths(out)
        for el in out.forces:
            if isinstance(el, PathSpring) and springs_before[el.name] > 0:
                el.resting_length *= springs_after[el.name] / springs_before[el.name]
    return out


# --------------------------------------------------------- marker placement
def _unit_scale(units: str) -> float:
    return {"mm": 1e-3, "cm": 1e-2, "m": 1.0}.get(str(units).strip().lower(), 1.0)


def static_pose_targets(trial: MarkerTrial, time_range: tuple[float, float],
                        max_marker_movement: float = -1.0) -> tuple[float, np.ndarray, np.ndarray]:
    """Averaged static pose as MarkerPlacer makes it.

    Returns ``(t0, ik_targets, place_targets)``, both (n_markers, 3) in m in
    trial order. The time range is first clipped to the trial; the IK
    targets average the frames with ``t0 <= t <= t1`` (TimeSeriesTable's
    ``averageRow``), the placement targets the frames of
    :func:`frame_range` (MarkerData's ``averageFrames``); both skip
    missing (NaN) samples. Markers moving more than ``max_marker_movement``
    (trial file units, if positive) along an axis give a warning.
    """
    t = trial.time
    t0, t1 = float(time_range[0]), float(time_range[1])
    t0 = max(t0, float(t[0]))
    t1 = min(t1, float(t[-1]))
    rows = np.flatnonzero((t >= t0) & (t <= t1))
    if t1 <= t0 or rows.size == 0:
        rows = np.array([int(np.argmin(np.abs(t - t0)))])
    i0, i1 = frame_range(t, t0, t1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        ik = np.nanmean(trial.positions[rows], axis=0)
        win = trial.positions[i0:i1 + 1]
        place = np.nanmean(win, axis=0)
        if max_marker_movement > 0:
            span = np.nanmax(win, axis=0) - np.nanmin(win, axis=0)
            limit = max_marker_movement * _unit_scale(trial.units)
            moving = [n for n, sp in zip(trial.marker_names, span) if np.nanmax(sp) > limit]
            if moving:
                warnings.warn(f"{trial.source or 'trial'}: markers move more than "
                              f"{max_marker_movement:g} {trial.units} between {t0:g} and {t1:g} s: "
                              + ", ".join(moving), ScaleWarning, stacklevel=2)
    return t0, ik, place


def _coordinate_references(tasks: Sequence[IKCoordinateTask], model: Model, t0: float,
                           coordinate_file: Optional[Path]) -> list[float]:
    table = None
    out = []
    for task in tasks:
        if task.value_type == "manual_value":
            out.append(float(task.value))
        elif task.value_type == "from_file":
            if coordinate_file is None:
                raise FootmsInputError(
                    f"coordinate task '{task.name}' takes its value from a file but the "
                    "MarkerPlacer has no coordinate_file; set it or change value_type")
            if table is None:
                table = read_storage(coordinate_file)
            if not table.has_column(task.name):
                raise FootmsInputError(f"{coordinate_file}: no column '{task.name}' for its coordinate task")
            y = table.column(task.name)
            if model.coordinate(task.name).motion_type == "rotational" and table.in_degrees is not False:
                y = np.radians(y)
            out.append(float(np.interp(t0, table.time, y)))
        else:
            out.append(float(model.coordinate(task.name).default_value))
    return out


def _opensim_static_ik(km, model: Model, markers: Sequence[str], weights: np.ndarray,
                       tasks: Sequence[tuple[str, float]], obs: np.ndarray, q_ref: np.ndarray,
                       accuracy: float) -> tuple[np.ndarray, int, bool]:
    """The static pose as OpenSim's AssemblySolver finds it (Simbody's goals and L-BFGS).

    Goal = sum_i w_i |x_i - m_i|^2 / (2 sum_i w_i) + sum_j w_j (q_j - v_j)^2 / 2
    over the unlocked coordinates (locked ones at their default value), from
    the default pose; markers with NaN targets are left out.
    """
    coords = model.coordinates
    locked = np.array([c.locked for c in coords], dtype=bool)
    dependent = set(km.dependent_names)  # coupler-driven: they follow the others (markers of the completed pose)
    free = np.flatnonzero(~locked & ~np.array([c.name in dependent for c in coords], dtype=bool))
    names = model.coordinate_names
    on_dep = [n for n, _ in tasks if n in dependent]
    if on_dep:
        raise FootmsInputError(f"model '{model.name}': coordinate task(s) on {', '.join(on_dep)}, which "
                               "coordinate couplers drive; put the task on the independent coordinate")
    ti = np.array([names.index(n) for n, _ in tasks], dtype=int)
    tw = np.array([float(w) for _, w in tasks], dtype=float)
    keep = ~locked[ti] if ti.size else np.zeros(0, dtype=bool)
    ti, tw, q_ref = ti[keep], tw[keep], np.asarray(q_ref, dtype=float)[keep]
    seen = np.isfinite(obs).all(axis=1)
    w = np.where(seen, np.asarray(weights, dtype=float), 0.0)
    wtot = w.sum()
    a = w / wtot if wtot > 0 else w
    obs0 = np.nan_to_num(obs)
    fun = km.marker_jacobian_function(list(markers)) if len(markers) else None
    q = model.default_q()

    def fg(xf):
        q[free] = xf
        grad = np.zeros(q.size)
        f = 0.0
        if fun is not None:
            X, J = fun(q)
            X = np.asarray(X).reshape(-1, 3)
            r = (X - obs0) * a[:, None]
            f += 0.5 * float(np.sum((X - obs0) * r))
            grad += np.asarray(J).T @ r.reshape(-1)
        if ti.size:
            dq = q[ti] - q_ref
            f += 0.5 * float(tw @ (dq * dq))
            np.add.at(grad, ti, tw * dq)
        return f, grad[free]

    xf, it, ok = simbody_lbfgs(fg, q[free].copy(), accuracy=accuracy)
    q[free] = xf
    if dependent:
        q = km.complete(q)[0]
    return q.copy(), it, ok


def register_markers(model: Model, q: np.ndarray, targets: Mapping[str, np.ndarray],
                     kinematic_model=None, source: object = "the targets") -> tuple[Model, list[str]]:
    """Move each non-fixed marker of a copy of ``model`` onto its target at pose ``q``.

    ``q`` (nq,) float, rad/m. ``targets``: (3,) float ground positions (m) by
    marker name (NaN: not moved, with a warning). A marker's new location is its target expressed in its body
    at ``q`` (``MarkerPlacer::moveModelMarkersToPose``). Returns the copy and
    the names of the markers moved.
    """
    out = model.copy()
    km = kinematic_model if kinematic_model is not None else KinematicModel(out)
    T = km.body_transforms(np.asarray(q, dtype=float))[0]
    pose = {b: T[i] for i, b in enumerate(km.body_names)}
    pose["ground"] = np.eye(4)
    moved = []
    for name, mk in out.markers.items():
        if mk.fixed or name not in targets:
            continue
        x = np.asarray(targets[name], dtype=float)
        if not np.all(np.isfinite(x)):
            warnings.warn(f"marker {name} has no valid coordinates in {source}; it is not moved",
                          ScaleWarning, stacklevel=2)
            continue
        Tb = pose[mk.body]
        mk.location = Tb[:3, :3].T @ (x - Tb[:3, 3])
        moved.append(name)
    return out, moved


def place_markers(
    model: Model,
    trial: MarkerTrial,
    settings: MarkerPlacerSettings,
) -> tuple[Model, PlacementResult]:
    """OpenSim's ``MarkerPlacer`` on a copy of ``model``.

    Deletes model markers absent from ``trial``; solves the static pose by
    IK (markers weighted by the applied IK marker tasks, all markers with
    weight 1 if there are none; coordinate tasks as OpenSim: default value,
    manual value or the coordinate file at the start time); then, if
    ``settings.move_model_markers``, moves each non-fixed marker to its
    averaged experimental position expressed in its body.
    """
    out = model.copy()
    in_trial = set(trial.marker_names)
    deleted = [n for n in out.markers if n not in in_trial]
    for n in deleted:
        del out.markers[n]
    t0, ik_targets, place_targets = static_pose_targets(trial, settings.time_range,
                                                        settings.max_marker_movement)
    applied = [t for t in settings.marker_tasks if t.apply]
    if applied:
        weights = {t.name: float(t.weight) for t in applied}
    else:
        weights = {n: 1.0 for n in trial.marker_names}
    tracked = [n for n in trial.marker_names if n in weights and n in out.markers]
    w = np.array([weights[n] for n in tracked], dtype=float)
    ctasks = [t for t in settings.coordinate_tasks if t.apply]
    cnames = set(out.coordinate_names)
    missing = [t.name for t in ctasks if t.name not in cnames]
    if missing:
        raise FootmsInputError(f"coordinate task(s) for coordinates the model '{out.name}' does not "
                               f"have: {', '.join(missing)}; fix the IK task set")
    q_ref = np.array(_coordinate_references(ctasks, out, t0, settings.coordinate_file), dtype=float)
    km = KinematicModel(out)
    idx = [trial.marker_names.index(n) for n in tracked]
    obs = ik_targets[idx]
    tasks = [(t.name, t.weight) for t in ctasks]
    method = str(settings.solver).lower()
    if method not in ("opensim", "exact"):
        raise FootmsInputError(f"MarkerPlacer solver {settings.solver!r}: use 'opensim' or 'exact'")
    if method == "opensim" and any(c.clamped and not c.locked for c in out.coordinates):
        warnings.warn("clamped coordinates: OpenSim would use L-BFGS-B, which footms does not "
                      "emulate; solving the static pose exactly instead", ScaleWarning, stacklevel=2)
        method = "exact"
    if method == "opensim":
        q, iterations, converged = _opensim_static_ik(km, out, tracked, w, tasks, obs, q_ref,
                                                      settings.accuracy)
    else:
        solver = IKSolver(out, tracked, w, tasks, kinematic_model=km)
        q, iterations, converged = solver.solve(obs, out.default_q(), q_ref)
    if not converged:
        warnings.warn(f"static-pose IK did not converge in {iterations} iterations", ScaleWarning,
                      stacklevel=2)
    if tracked:
        X = np.asarray(km.marker_jacobian_function(tracked)(q)[0]).reshape(-1, 3)
        sq = np.sum((X - obs) ** 2, axis=1)
    else:
        sq = np.zeros(0)
    moved: list[str] = []
    if settings.move_model_markers:
        targets = {n: place_targets[i] for i, n in enumerate(trial.marker_names)}
        out, moved = register_markers(out, q, targets, kinematic_model=km,
                                      source=trial.source or "the trial")
    res = PlacementResult(time=t0, q=q, coordinate_names=out.coordinate_names, marker_names=tracked,
                          marker_weights=w, squared_errors=sq, moved=moved, deleted=deleted,
                          iterations=int(iterations), converged=bool(converged))
    return out, res


# ---------------------------------------------------------------- the tool
def _read_trial(path: Optional[Path], what: str) -> MarkerTrial:
    if path is None:
        raise FootmsInputError(f"{what}: no marker file (static trial); set marker_file or pass the trial")
    return read_markers(path)


def _gate_limit(explicit: Optional[float], from_setup: Optional[float]) -> Optional[float]:
    """A gate limit (None: off): ``explicit`` (``inf``: off) else the setup's (None: off)."""
    v = from_setup if explicit is None else explicit
    return None if v is None or math.isinf(v) else float(v)


def _check_units(model: Model, trial: MarkerTrial, max_ratio: Optional[float]) -> None:
    """Gate ``marker_units``: the static trial's marker distances against the model's (before scaling)."""
    if max_ratio is None:
        return
    names = [n for n in trial.marker_names if n in model.markers]
    bodies = {n: model.markers[n].body for n in names}
    locations = {n: model.markers[n].location for n in names}
    pairs = gates.model_marker_pairs(names, bodies, locations)
    if not pairs and len(names) >= 2:
        pairs = gates.model_marker_pairs(names, bodies, locations, _model_marker_positions(model))
    cols = [trial.marker_names.index(n) for n in names]
    ratio, n = gates.marker_scale_ratio(trial.positions[:, cols, :], names, pairs)
    gates.check_marker_units(ratio, n, trial.units, f"model '{model.name}'", max_ratio,
                             str(trial.source or "static trial"), gates.GATES["marker_units"].relax(1))


def scale_subject(
    setup: ScaleSetup,
    model: Optional[Model] = None,
    trial: Optional[MarkerTrial] = None,
    mass: Optional[float] = None,
    exclude: Optional[Sequence[str]] = None,
    marker_set: Optional[Mapping[str, Marker]] = None,
    *,
    max_marker_rms: Optional[float] = None,
    max_marker_scale_ratio: Optional[float] = None,
) -> ScaleResult:
    """Run the Scale Tool: marker set, scaling, marker placement.

    ``model`` (default: read ``setup.model_file``), ``trial`` (default: the
    marker files of the setup; one trial serves both steps when given),
    ``mass`` (kg; default ``setup.mass``), ``exclude`` (default
    ``setup.exclude_bodies``, else the personalized foot bodies) and
    ``marker_set`` (default: ``setup.marker_set_file``) override the setup.
    The scaled model is named after the setup, as OpenSim does.

    Plausibility gates (:mod:`footms.util.gates`): the static trial's marker
    distances must match the model's within ``max_marker_scale_ratio``
    (checked before scaling: a .trc in mm labelled m would scale the body
    1000x) and the static pose's marker RMS error must not exceed
    ``max_marker_rms`` (m); a :class:`~footms.io.errors.FootmsGateError`
    stops the tool otherwise. None: the setup's values (default 3 and
    40 mm; None there: off); ``inf``: off.
    """
    if model is None:
        if setup.model_file is None:
            raise FootmsInputError("scale: no model given and the setup names no model_file")

        model = read_osim(setup.model_file)
    if marker_set is None and setup.marker_set_file is not None:
        marker_set = read_marker_set(setup.marker_set_file)
    work = update_marker_set(model, marker_set) if marker_set else model.copy()
    if setup.name:
        work.name = setup.name
    mass = setup.mass if mass is None else mass
    exclude = setup.exclude_bodies if exclude is None else exclude
    excluded = list(personalized_foot_bodies(work) if exclude is None else exclude)
    mass_before = sum(b.mass for b in work.bodies.values())
    lim_ratio = _gate_limit(max_marker_scale_ratio, setup.max_marker_scale_ratio)
    lim_rms = _gate_limit(max_marker_rms, setup.max_marker_rms)
    checked: set[int] = set()
    factors = {"ground": _UNITY.copy(), **{b: _UNITY.copy() for b in work.bodies}}
    sources = {b: "unscaled" for b in factors}
    measurements: list[MeasurementResult] = []
    scaled = work
    sc = setup.scaler
    if sc is not None and sc.apply:
        needs_trial = any(m.apply for m in sc.measurements) and any(
            SCALING_ORDER.get(str(s).lower()) == "measurements" for s in sc.scaling_order)
        t_scale = trial if trial is not None else (
            _read_trial(sc.marker_file, "ModelScaler") if needs_trial else None)
        if t_scale is not None:
            _check_units(work, t_scale, lim_ratio)
            checked.add(id(t_scale))
        factors, sources, measurements = compute_scale_factors(work, sc, t_scale, excluded)
        scaled = scale_model(work, factors, mass, sc.preserve_mass_distribution)
    placement = None
    final = scaled
    pl = setup.placer
    if pl is not None and pl.apply:
        t_place = trial if trial is not None else _read_trial(pl.marker_file, "MarkerPlacer")
        if id(t_place) not in checked:
            _check_units(scaled, t_place, lim_ratio)
        final, placement = place_markers(scaled, t_place, pl)
        if placement.marker_names:
            sq = placement.squared_errors
            top = np.argsort(-np.nan_to_num(sq, nan=-1.0))[:3]
            gates.check_marker_fit(
                [placement.rms], max_rms=lim_rms, max_unconverged_fraction=None,
                source=str(t_place.source or "static trial"), what=f"the static pose at t = {placement.time:g} s",
                worst="largest marker errors: " + ", ".join(
                    f"{placement.marker_names[k]} {1e3 * math.sqrt(sq[k]):.3g} mm" for k in top),
                relax_rms=gates.GATES["marker_rms"].relax(1))
    return ScaleResult(model=final, scaled_model=scaled, factors=factors, sources=sources,
                       measurements=measurements, placement=placement, mass_before=mass_before,
                       mass_after=sum(b.mass for b in final.bodies.values()), excluded=excluded)


# ------------------------------------------------------------------ outputs
def scale_factor_table(result: ScaleResult) -> str:
    """CSV text: ``body, x, y, z, source`` (one row per body, ground first)."""
    lines = ["body,x,y,z,source"]
    for b, f in result.factors.items():
        x, y, z = (repr(float(v)) for v in f)
        lines.append(f"{b},{x},{y},{z},{result.sources.get(b, '')}")
    return "\n".join(lines) + "\n"


def write_static_pose(path: str | os.PathLike[str], placement: PlacementResult, model: Model) -> Path:
    """The static pose as a one-row .mot (rotational coordinates in degrees, as OpenSim)."""
    kinds = [c.motion_type for c in model.coordinates]
    q = np.array([np.degrees(v) if k == "rotational" else v for v, k in zip(placement.q, kinds)])
    table = Table(columns=["time", *placement.coordinate_names], data=np.r_[placement.time, q][None, :],
                  name="static pose", in_degrees=True)
    return write_mot(path, table)


def write_scale_outputs(result: ScaleResult, out_model: str | os.PathLike[str],
                        scaled_only: Optional[str | os.PathLike[str]] = None) -> dict[str, Path]:
    """Write the final model (.osim), ``<stem>_scale_factors.csv`` and, when
    markers were placed, ``<stem>_static_pose.mot`` next to it; optionally
    the model before marker placement. All writes are atomic."""
    out_model = Path(out_model)
    written = {"model": write_osim(result.model, out_model)}
    csv = out_model.with_name(out_model.stem + "_scale_factors.csv")
    written["scale_factors"] = atomic_write_text(csv, scale_factor_table(result))
    if result.placement is not None:
        written["static_pose"] = write_static_pose(
            out_model.with_name(out_model.stem + "_static_pose.mot"), result.placement, result.model)
    if scaled_only is not None:
        written["scaled_only"] = write_osim(result.scaled_model, scaled_only)
    return written
