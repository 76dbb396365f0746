"""Inverse dynamics with OpenSim's InverseDynamicsTool semantics.

What OpenSim 4.6 does (``InverseDynamicsTool::run``), and footms with it:

1. read the coordinates file; a ``.mot`` without a version line (SIMM
   header) is in degrees, otherwise ``inDegrees`` decides;
2. when ``lowpass_cutoff_frequency_for_coordinates >= 0``: pad every column
   by half its length (reflect and negate, time too), resample at the
   smallest step if the grid is not uniform, and low-pass with a 3rd-order
   Butterworth run forward and backward (:func:`footms.analyses.signal.opensim_filter_coordinates`);
3. degrees to radians for the rotational coordinates (OpenSim's motion
   type, :func:`opensim_motion_type`: Gait2392's knee angle is rotational);
4. fit natural quintic splines (``GCVSplineSet(5, ...)``, error variance 0)
   and take q, qd, qdd from them at the (filtered) rows inside the time
   range (first row at or before the start time to the last at or before
   the end time); coordinates absent from the file keep their default value;
5. external loads: every enabled ExternalForce of the ExternalLoads file,
   its force, point and torque columns interpolated with natural cubic
   splines (``GCVSpline(3, ...)``) at those times; force and torque in
   ``force_expressed_in_body``, point in ``point_expressed_in_body``, the
   point moving with ``applied_to_body``; no point means the body origin;
6. generalized forces ``tau = M qdd + C + G - J^T F_ext`` ignoring
   constraints, muscles excluded, the model's other force elements
   (passive springs, limits, bushings, contact; :mod:`footms.engine.forces`)
   applied at (q, qd) unless ``forces_to_exclude`` names them (or ``all``);
   output columns ``<coordinate>_moment``
   (rotational) or ``<coordinate>_force`` (others) in the model's multibody
   tree order, N·m and N. Constraints are ignored as OpenSim ignores them:
   a coupler-driven coordinate gets its own column, the residual at its
   splined motion. The forces are conjugate to Simbody's generalized speeds:
   for a BallJoint/FreeJoint rotation that is the torque about the parent
   frame's axes, with the speeds set, as OpenSim's tool sets them, to the
   coordinates' spline derivatives.
"""
from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from footms.io.errors import FootmsInputError, require_interpreted
from footms.io.external_loads import ExternalLoads, load_external_forces, read_external_loads
from footms.io.storage import Table, read_storage, write_sto
from footms.engine.dynamics import AppliedLoad, Dynamics
from footms.engine.forces import ForceSet
from footms.model import Model

from footms.analyses.motion import (id_kinematics, motion_in_degrees, opensim_motion_type, range_text,
                                    read_motion)
from footms.analyses.signal import NaturalSpline
from footms.io.osim import read_osim
from footms.util.gates import DEFAULT_MAX_COORDINATE_EXCESS, DEFAULT_MAX_LOAD_POINT_DISTANCE, GATES, check_load_units
from footms.util.settings import setting

CUTOFF_SETTING = setting("id.lowpass_cutoff_frequency_for_coordinates")
#: how ID's motion_units / load_units gates are relaxed (for their messages)
MOTION_RELAX = GATES["motion_units"].relax(0)
LOAD_RELAX = GATES["load_units"].relax(0)

__all__ = [
    "IDResult",
    "inverse_dynamics",
    "run_inverse_dynamics",
    "tree_order",
    "generalized_force_labels",
    "opensim_motion_type",
    "motion_in_degrees",
    "ExternalLoadData",
    "external_load_arrays",
    "model_weight",
]


@dataclass
class IDResult:
    """Generalized forces over time.

    Attributes
    ----------
    time : ndarray (N,)
        s.
    coordinates : list of str
        Coordinate names in output (multibody tree) order.
    labels : list of str
        ``<coordinate>_moment`` / ``<coordinate>_force``, same order.
    forces : ndarray (N, nq)
        N·m (rotational) or N (translational, coupled), in ``labels`` order.
    q, qd, qdd : ndarray (N, nq)
        The kinematics used, model coordinate order, SI.
    model_order : list of str
        Coordinate names of ``q``/``qd``/``qdd`` columns.
    """

    time: np.ndarray
    coordinates: list[str]
    labels: list[str]
    forces: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    model_order: list[str] = field(default_factory=list)

    def table(self, name: str = "Inverse Dynamics Generalized Forces") -> Table:
        """The result as a Storage table (time first), ready for :func:`write_sto`."""
        data = np.column_stack([self.time, self.forces])
        return Table(columns=["time", *self.labels], data=data, name=name, in_degrees=False)

    def column(self, label: str) -> np.ndarray:
        """One output column by label (e.g. ``'knee_angle_r_moment'``): (N,) float, N·m or N."""
        try:
            return self.forces[:, self.labels.index(label)]
        except ValueError:
            raise KeyError(f"no column {label!r}; columns: {', '.join(self.labels)}") from None

    def write(self, path: str | os.PathLike[str]) -> Path:
        """Write the .sto (OpenSim's column names, inDegrees=no)."""
        return write_sto(path, self.table())


# ----------------------------------------------------------------- ordering
def tree_order(model: Model) -> list[str]:
    """Coordinate names in Simbody's multibody tree order (OpenSim's ID columns).

    Bodies are numbered level by level from ground (the pelvis, then the
    bodies hanging from it, ...), joints of one level in file order; within
    a joint its coordinates in order.
    """
    depth = {"ground": 0}
    for j in model.ordered_joints():
        depth[j.child_body] = depth[j.parent_body] + 1
    idx = {j.name: i for i, j in enumerate(model.joints)}
    joints = sorted(model.joints, key=lambda j: (depth[j.child_body], idx[j.name]))
    return [c.name for j in joints for c in j.coordinates]


def generalized_force_labels(model: Model, names: Sequence[str]) -> list[str]:
    """``<name>_moment`` for rotational coordinates, ``<name>_force`` otherwise (OpenSim's rule)."""
    return [f"{n}_moment" if opensim_motion_type(model, n) == "rotational" else f"{n}_force"
            for n in names]


# ----------------------------------------------------------------- inputs
@dataclass
class ExternalLoadData:
    """External loads ready for :class:`Dynamics`: where they act and their data.

    ``applied`` lists one :class:`AppliedLoad` per enabled force; ``ext`` is
    (N, n_loads, 9): force (N), point (m), torque (N·m) at the ID times, in
    the load's frames.
    """

    names: list[str]
    applied: list[AppliedLoad]
    ext: np.ndarray


def _interp_functions(time: np.ndarray, values: np.ndarray, at: np.ndarray) -> np.ndarray:
    """ExternalForce's data functions: constant (1 row), linear (2-3), natural cubic (>3)."""
    n = time.shape[0]
    if n == 1:
        return np.repeat(values[:1], at.shape[0], axis=0)
    if n <= 3:
        return np.column_stack([np.interp(at, time, values[:, j]) for j in range(values.shape[1])])
    return NaturalSpline(time, values, degree=3)(at)


def _interpolate_loads(data: list, times: np.ndarray) -> list[np.ndarray]:
    """Each force's (N, 9) force, point, torque at ``times``: :func:`_interp_functions` of its columns.

    The columns of forces sampled at the same times go through one spline (the same numbers as a
    spline per column, in one solve); a force without point or torque data has zeros there.
    """
    out = [np.zeros((times.shape[0], 9)) for _ in data]
    groups: dict[bytes, list] = {}
    for i, fd in enumerate(data):
        t = np.ascontiguousarray(fd.time, dtype=float)
        for lo, values in ((0, fd.force), (3, fd.point), (6, fd.torque)):
            if values is not None:
                groups.setdefault(t.tobytes(), [t, []])[1].append((i, lo, values))
    for t, parts in groups.values():
        at = _interp_functions(t, np.hstack([v for _, _, v in parts]), times)
        for k, (i, lo, _) in enumerate(parts):
            out[i][:, lo:lo + 3] = at[:, 3 * k: 3 * k + 3]
    return out

def external_load_arrays(model: Model, loads: ExternalLoads, times: np.ndarray,
                         data: Optional[Table] = None, *,
                         kinematics_source: Optional[str] = None,
                         max_load_point_distance: Optional[float] = DEFAULT_MAX_LOAD_POINT_DISTANCE,
                         relax: str = "") -> ExternalLoadData:
    """Interpolate each enabled ExternalForce at ``times`` (s).

    Each force's data pass the ``load_units`` gate
    (:func:`footms.util.gates.check_load_units`; ``max_load_point_distance``
    m, None/inf: off; ``relax`` names its config key / flag in the message).

    Raises
    ------
    FootmsInputError
        A force, point or torque column is missing (named), a body is not in
        the model, or the load data and the ID times do not overlap at all
        (both files and both ranges named). Partial overlap warns: OpenSim
        then extrapolates the splines, and so does footms.
    """
    table = data if data is not None else (read_storage(loads.datafile) if loads.datafile else None)
    if table is None:
        raise FootmsInputError(
            f"{loads.source or 'ExternalLoads'}: no <datafile> with the force data; set it"
        )
    forces = load_external_forces(loads, table)
    where = loads.source or "ExternalLoads"
    frames = set(model.bodies) | {"ground"}
    applied: list[AppliedLoad] = []
    names: list[str] = []
    cols: list[np.ndarray] = []
    grf_time = table.time
    data_file = table.source or loads.datafile or "force data"
    kin = kinematics_source or "coordinates (ID times"
    if times.size and grf_time.size:
        g0, g1 = float(np.nanmin(grf_time)), float(np.nanmax(grf_time))
        k0, k1 = float(times[0]), float(times[-1])
        if k1 < g0 or k0 > g1:
            raise FootmsInputError(
                f"time ranges do not overlap: the kinematics {kin} {range_text(k0, k1)}) "
                f"but the force data {data_file} cover "
                f"{range_text(g0, g1)}; use the GRF file of the same trial or fix the time range"
            )
        if k0 < g0 - 1e-9 or k1 > g1 + 1e-9:
            warnings.warn(
                f"the kinematics {kin} {range_text(k0, k1)}) but the force data "
                f"{data_file} only {range_text(g0, g1)}; the loads are extrapolated outside "
                "(as OpenSim does); narrow the time range to avoid it",
                UserWarning, stacklevel=2,
            )
    def body_name(name: str) -> str:
        # OpenSim 4 also accepts component paths such as /bodyset/calcn_r
        if "/" in name:
            tail = name.rstrip("/").rsplit("/", 1)[-1]
            if tail in frames:
                return tail
        return name

    chosen = []  # (force, data, body, force frame, point frame)
    for f in loads.forces:
        if not f.enabled:
            continue
        body = body_name(f.applied_to_body)
        if body not in model.bodies:
            raise FootmsInputError(
                f"{where}: ExternalForce {f.name!r} is applied to body {f.applied_to_body!r}, "
                f"which model '{model.name}' does not have; bodies: {', '.join(model.bodies)}"
            )
        fd = forces[f.name]

        def frame(name: str, what: str) -> str:
            if name in frames:
                return name
            warnings.warn(
                f"{where}: ExternalForce {f.name!r}: {what} {name!r} is not a body of the "
                "model; ground is assumed (as OpenSim does)", UserWarning, stacklevel=3)
            return "ground"

        fframe = frame(body_name(f.force_expressed_in_body), "force_expressed_in_body")
        pframe = (frame(body_name(f.point_expressed_in_body), "point_expressed_in_body")
                  if fd.point is not None else None)
        chosen.append((f, fd, body, fframe, pframe))
    for (f, fd, body, fframe, pframe), arr in zip(chosen, _interpolate_loads([c[1] for c in chosen], times)):
        if not np.all(np.isfinite(arr)):
            raise FootmsInputError(
                f"{data_file}: the data of ExternalForce {f.name!r} have NaN/Inf values in "
                f"{range_text(float(times[0]), float(times[-1]))}; fill the gaps (zero force "
                "out of contact) before ID"
            )
        check_load_units(f.name, arr[:, 0:3], arr[:, 3:6] if fd.point is not None else None,
                         arr[:, 6:9] if fd.torque is not None else None, pframe or fframe, model_weight(model),
                         str(data_file), max_point_distance=max_load_point_distance, relax=relax)
        applied.append(AppliedLoad(body, fframe, pframe))
        names.append(f.name)
        cols.append(arr)
    ext = np.stack(cols, axis=1) if cols else np.zeros((times.shape[0], 0, 9))
    return ExternalLoadData(names, applied, ext)


# ----------------------------------------------------------------- the tool
def model_weight(model: Model) -> float:
    """The model's weight, N: the sum of its body masses times 9.80665 m/s^2."""
    return float(sum(b.mass for b in model.bodies.values())) * 9.80665


def inverse_dynamics(model: Model, motion: Table | str | os.PathLike[str], *,
                     external_loads: ExternalLoads | str | os.PathLike[str] | None = None,
                     loads_data: Optional[Table] = None,
                     cutoff: float = -1.0,
                     start: Optional[float] = None, end: Optional[float] = None,
                     forces_to_exclude: Sequence[str] = ("muscles",),
                     dynamics: Optional[Dynamics] = None,
                     kinematic_model=None,
                     max_coordinate_excess: Optional[float] = DEFAULT_MAX_COORDINATE_EXCESS,
                     max_load_point_distance: Optional[float] = DEFAULT_MAX_LOAD_POINT_DISTANCE) -> IDResult:
    """Generalized forces of ``model`` along ``motion``, as OpenSim's ID computes them.

    Parameters
    ----------
    model : Model
    motion : Table or path
        Coordinates file (.mot/.sto, e.g. IK output); angles in the unit the
        file says (see :func:`motion_in_degrees`).
    external_loads : ExternalLoads or path, optional
        OpenSim ExternalLoads XML (any number of forces, each on its body).
    loads_data : Table, optional
        Force data; default the ExternalLoads ``<datafile>``.
    cutoff : float
        ``lowpass_cutoff_frequency_for_coordinates``, Hz; negative: none.
    start, end : float, optional
        Time range, s (default the whole file; OpenSim's tool with a filter
        and no time range also reports the frames it padded beyond the
        file, which are not data: footms does not).
    forces_to_exclude : sequence of str
        OpenSim's list: force names, or ``all``. footms never applies muscle
        forces in ID; anything but excluding the muscles warns, since
        OpenSim would then add muscle forces at default states. The model's
        other force elements (``model.forces``) are applied unless named.
    dynamics : Dynamics, optional
        A prebuilt :class:`Dynamics` whose loads match ``external_loads``
        (reused across trials to skip the symbolic build).
    kinematic_model : KinematicModel, optional
        Reused when building the Dynamics.
    max_coordinate_excess : float or None
        Gate ``motion_units``: largest excursion of a coordinate beyond its
        model range, rad (default pi; None or inf: off).
    max_load_point_distance : float or None
        Gate ``load_units``: largest distance of a load's point from its
        frame, m (default 20; None or inf: off).

    Returns
    -------
    IDResult
    """
    excluded = {f.lower() for f in forces_to_exclude}
    if "all" not in excluded:  # forces footms does not apply change the result unless excluded
        require_interpreted(model, "id", "footms id",
                            ignore=set(model.ignored_components) | set(forces_to_exclude))
    table = motion if isinstance(motion, Table) else read_motion(motion, model)
    if model.muscles and not any(f.lower() in ("muscles", "all", "actuators") for f in forces_to_exclude):
        warnings.warn(
            "forces_to_exclude does not exclude the muscles; footms' ID never applies muscle "
            "forces (OpenSim would add them at default states)", UserWarning, stacklevel=2)
    t_start = -math.inf if start is None else float(start)
    t_end = math.inf if end is None else float(end)
    times, Q, Qd, Qdd = id_kinematics(model, table, float(cutoff), t_start, t_end, setting=CUTOFF_SETTING.names,
                                      max_coordinate_excess=max_coordinate_excess, relax=MOTION_RELAX)

    if isinstance(external_loads, (str, os.PathLike)):
        external_loads = read_external_loads(external_loads)
    if external_loads is not None:
        raw_t = table.time
        kin_src = (f"{table.source or 'coordinates'} (file {range_text(float(raw_t[0]), float(raw_t[-1]))}, "
                   f"ID times")
        eld = external_load_arrays(model, external_loads, times, loads_data, kinematics_source=kin_src,
                                   max_load_point_distance=max_load_point_distance, relax=LOAD_RELAX)
    else:
        eld = ExternalLoadData([], [], np.zeros((times.shape[0], 0, 9)))
    if dynamics is None:
        dynamics = Dynamics(kinematic_model if kinematic_model is not None else model, eld.applied)
    elif list(dynamics.loads) != list(eld.applied):
        raise ValueError("the given Dynamics was built for other external loads; build one for these")
    tau = dynamics.inverse_dynamics(Q, Qd, Qdd, eld.ext.reshape(times.shape[0], -1))
    if model.forces:  # passive and contact force elements: applied, as OpenSim includes them
        tau = tau - ForceSet(dynamics.km, exclude=forces_to_exclude).generalized_forces(Q, Qd)
    order = tree_order(model)
    names = model.coordinate_names
    idx = [names.index(n) for n in order]
    return IDResult(
        time=times.copy(),
        coordinates=order,
        labels=generalized_force_labels(model, order),
        forces=tau[:, idx],
        q=Q, qd=Qd, qdd=Qdd,
        model_order=list(names),
    )


def run_inverse_dynamics(setup, *, model: Optional[Model] = None, out: str | os.PathLike[str] | None = None,
                         **overrides) -> tuple[IDResult, Optional[Path]]:
    """Run an :class:`footms.io.setup_xml.IDSetup` (from ``read_id_setup``) and write its .sto.

    ``overrides`` (``cutoff``, ``start``, ``end``, ``motion``,
    ``external_loads``) replace the setup's values when not None. Returns the
    result and the written path (None when neither ``out`` nor the setup's
    results folder is set).
    """
    if model is None:
        if setup.model_file is None:
            raise FootmsInputError(f"{setup.source}: no <model_file>; give the model")
        model = read_osim(setup.model_file)
    motion = overrides.get("motion") or setup.coordinates_file
    if motion is None:
        raise FootmsInputError(f"{setup.source}: no <coordinates_file>; give the motion (.mot)")
    loads = overrides.get("external_loads") or setup.external_loads_file
    cutoff = overrides.get("cutoff")
    start = overrides.get("start")
    end = overrides.get("end")
    res = inverse_dynamics(
        model, motion, external_loads=loads,
        cutoff=setup.lowpass_cutoff_frequency_for_coordinates if cutoff is None else cutoff,
        start=setup.time_range[0] if start is None else start,
        end=setup.time_range[1] if end is None else end,
        forces_to_exclude=setup.forces_to_exclude,
    )
    path = Path(out) if out is not None else setup.output_path
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        res.write(path)
    return res, path
