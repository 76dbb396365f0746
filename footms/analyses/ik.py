"""Inverse kinematics with OpenSim's semantics, solved on the CasADi model.

Per frame, over the free (unlocked) coordinates q, footms minimises the
same objective as OpenSim's ``InverseKinematicsSolver`` (Simbody
``Assembler`` with a ``Markers`` goal and one ``QValue`` goal per
coordinate task)::

    sum_i w_i |x_i_obs - x_i(q)|^2 / sum_i w_i  +  sum_j w_j (q_j - q_j_ref)^2

* ``x_i(q)``: model marker i in ground (m); ``x_i_obs``: the trial's marker
  at the frame (nearest row, as OpenSim), m. The marker term is normalised
  by the total weight of the markers seen in that frame (Simbody's
  weighted-RMS goal), so a coordinate task's weight means the same as in
  OpenSim. Markers with NaN in a frame are dropped for that frame.
* ``q_j_ref``: a coordinate task's reference (rad or m): the model's
  default value, a manual value, or a coordinate file (splined).
* Locked coordinates are held at their default value; clamped
  coordinates are bounded by their range; the others are free.

The problem is solved by Levenberg–Marquardt (Gauss–Newton Hessian, active
set for clamped coordinates) on the compiled CasADi marker positions and
Jacobian, warm-started from the previous frames (quadratic extrapolation;
the first frame from the model's default pose, as OpenSim does), until the
estimated distance to the optimum is below ``step_tolerance`` (1e-6 rad or
m by default). OpenSim's own optimizer (LBFGS to ``accuracy``) stops
earlier: footms' objective is lower than OpenSim's in every frame of the
subject01 test, by up to 4e-5 relative, and the solutions differ by
< 0.04 deg RMS.

OpenSim's ``constraint_weight`` only matters for models with kinematic
constraints; footms models have none (a CustomJoint's coupled
translations are functions of its coordinates, not constraints), so it is
read but not used.

Marker errors are reported as OpenSim's IK tool reports them: per frame
the total squared error (m^2), the RMS ``sqrt(total / n_markers)`` and the
maximum error (m) with the marker's name, where ``n_markers`` counts every
marker in use (markers missing in that frame count with error 0, as in
OpenSim). Per marker footms also gives RMS and max over the frames in
which the marker was seen.

All quantities are SI (s, m, rad) in the ground frame of the model; only
the written .mot has degrees (OpenSim's format).
"""
from __future__ import annotations

import math
import os
import time as _time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional, Sequence

import numpy as np

from footms.io.errors import FootmsInputError, require_interpreted
from footms.io.rhythm_constraints import ModelConstraints, check_against, read_constraints
from footms.io.setup_xml import IKCoordinateTask, IKSetup
from footms.io.trc import MarkerTrial
from footms.model import Model
from footms.util.gait_events import runs
from footms.engine.compile import compile_function
from footms.engine.constrained_ik import ConstrainedIKSolver, ConstraintSolveError
from footms.engine.ik_solver import IKSolver, IKWarning
from footms.util import gates
from footms.io.atomic import atomic_write_text
from footms.io.osim import read_osim
from footms.io.setup_xml import read_ik_config, read_ik_setup
from footms.io.storage import Table, read_storage, write_mot, write_sto
from footms.io.trials import read_markers
import scipy.interpolate

__all__ = [
    "IKResult",
    "GapReport",
    "IKSolver",
    "fill_gaps",
    "select_frames",
    "run_ik",
    "run_ik_files",
    "write_ik_motion",
    "write_marker_errors",
    "write_marker_error_summary",
    "IKWarning",
    "coordinate_units",
    "write_ik_outputs",
    "write_frame_errors_csv",
    "compile_function",
    "check_trial_units",
]

ProgressCallback = Callable[[int, int], None]
"""``progress(done, total)``: frames solved so far and the number of frames."""

_MAX_LISTED = 12


# ------------------------------------------------------------------- results
@dataclass
class GapReport:
    """A run of frames in which a used marker was missing (NaN) in the trial.

    Times are those of the first and last missing frame, s. ``filled`` is
    True when the gap was interpolated, False when the marker was dropped
    from the IK for those frames.
    """

    marker: str
    start_time: float
    end_time: float
    n_frames: int
    filled: bool


@dataclass
class IKResult:
    """Result of an IK run.

    Attributes
    ----------
    time : ndarray (N,)
        Frame times, s.
    q : ndarray (N, nq)
        Coordinate values in the model's coordinate order, rad or m.
    coordinate_names : list of str
    motion_types : list of str
        ``Coordinate.motion_type`` of each coordinate (OpenSim's: rotational,
        translational or coupled). The rotational ones are written in
        degrees in the .mot (:attr:`in_degrees`), as OpenSim does.
    units : list of str
        ``'rad'`` or ``'m'`` per coordinate (see :func:`coordinate_units`).
    marker_names : list of str
        Markers in use (in the trial, in the model and tracked), trial order.
    marker_weights : ndarray (nm,)
    marker_errors : ndarray (N, nm)
        Distance model marker to trial marker, m, ground frame; NaN where
        the trial marker is missing (after gap filling).
    total_squared_error, marker_error_rms, marker_error_max : ndarray (N,)
        OpenSim's per-frame marker error report, m^2, m, m.
    max_error_marker : list of str
        Name of the marker with the largest error per frame.
    iterations : ndarray of int (N,)
        Levenberg–Marquardt iterations per frame.
    converged : ndarray of bool (N,)
    ignored_trial_markers : list of str
        Trial markers absent from the model (ignored).
    missing_trial_markers : list of str
        Markers with a weight that are not in the trial.
    gaps : list of GapReport
    seconds : float
        Wall time of the solve (excluding model compilation), s.
    name : str
        Trial/tool name used for output file names.
    contact_frames : dict of str to int
        With bone contacts (``constraints``): contact pair -> frames in which its non-penetration
        penalty was active (pairs never active are absent).
    frames_with_contact : int
        Frames in which any contact penalty was active.
    """

    time: np.ndarray
    q: np.ndarray
    coordinate_names: list[str]
    motion_types: list[str]
    marker_names: list[str]
    marker_weights: np.ndarray
    marker_errors: np.ndarray
    total_squared_error: np.ndarray
    marker_error_rms: np.ndarray
    marker_error_max: np.ndarray
    max_error_marker: list[str]
    iterations: np.ndarray
    converged: np.ndarray
    units: list = None  # type: ignore[assignment]
    ignored_trial_markers: list[str] = field(default_factory=list)
    missing_trial_markers: list[str] = field(default_factory=list)
    gaps: list[GapReport] = field(default_factory=list)
    seconds: float = 0.0
    name: str = "ik"
    contact_frames: dict = field(default_factory=dict)
    frames_with_contact: int = 0

    def __post_init__(self) -> None:
        if self.units is None:
            self.units = ["m" if t == "translational" else "rad" for t in self.motion_types]

    @property
    def in_degrees(self) -> np.ndarray:
        """(nq,) bool: coordinates OpenSim writes in degrees (motion type rotational)."""
        return np.array([t == "rotational" for t in self.motion_types], dtype=bool)

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return int(self.time.shape[0])

    @property
    def frames_per_second(self) -> float:
        """Frames solved per second of solver time."""
        return self.n_frames / self.seconds if self.seconds > 0 else math.inf

    def coordinate(self, name: str) -> np.ndarray:
        """Values of one coordinate over the frames, rad or m: (N,) float."""
        return self.q[:, self.coordinate_names.index(name)]

    def q_degrees(self) -> np.ndarray:
        """q with OpenSim's rotational coordinates (:attr:`in_degrees`) in degrees, others as is: (N, nq) float."""
        out = self.q.copy()
        out[:, self.in_degrees] = np.degrees(out[:, self.in_degrees])
        return out

    def per_marker_rms(self) -> np.ndarray:
        """RMS error of each marker over the frames it was seen, m (nm,)."""
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            return np.sqrt(np.nanmean(self.marker_errors**2, axis=0))

    def per_marker_max(self) -> np.ndarray:
        """Max error of each marker over the frames it was seen, m (nm,)."""
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            return np.nanmax(self.marker_errors, axis=0)


# ------------------------------------------------------------- units
def coordinate_units(model: Model) -> list[str]:
    """Unit of each coordinate's value: ``'m'`` or ``'rad'``.

    A CustomJoint coordinate is a length when it drives only translation
    axes, else an angle (Gait2392's knee drives a rotation and, through
    splines, translations: rad). Built-in joints follow their
    ``motion_type``. (``motion_type`` alone is not the unit: OpenSim calls
    Gait2392's pelvis translations "coupled" because their functions are
    MultiplierFunctions.)
    """
    out: dict[str, str] = {}
    for j in model.joints:
        for c in j.coordinates:
            if j.type == "CustomJoint":
                axes = [k for k, ta in enumerate(j.transform_axes[:6]) if c.name in ta.coordinates]
                out[c.name] = "m" if axes and all(k >= 3 for k in axes) else "rad"
            else:
                out[c.name] = "m" if c.motion_type == "translational" else "rad"
    return [out[n] for n in model.coordinate_names]


# ------------------------------------------------------------------ gap fill
def fill_gaps(
    time: np.ndarray,
    positions: np.ndarray,
    names: Sequence[str],
    max_frames: int = 0,
    method: str = "cubic",
) -> tuple[np.ndarray, list[GapReport]]:
    """Fill short interior gaps of marker trajectories.

    Parameters
    ----------
    time : ndarray (N,)
        Frame times, s.
    positions : ndarray (N, M, 3)
        Marker positions, m; NaN marks a missing marker.
    names : sequence of str
        The M marker names (for the report).
    max_frames : int
        Longest gap (in frames) that is filled; 0 fills nothing (OpenSim's
        behaviour: missing markers are dropped for those frames).
    method : {'cubic', 'linear'}
        Cubic spline through all frames where the marker is seen, or
        linear interpolation between the frames bordering the gap.

    Returns
    -------
    positions : ndarray (N, M, 3)
        A copy with the filled gaps; longer gaps and gaps at the start or
        end of the trial stay NaN.
    report : list of GapReport
        Every gap, filled or not.
    """
    if method not in ("cubic", "linear"):
        raise FootmsInputError(f"gap_fill method {method!r} is unknown; use 'cubic' or 'linear'")
    out = np.array(positions, dtype=float, copy=True)
    report: list[GapReport] = []
    missing = np.isnan(out).any(axis=2)
    n = out.shape[0]
    for j, name in enumerate(names):
        col = missing[:, j]
        if not col.any():
            continue
        seen = np.flatnonzero(~col)
        spline = None
        for a, b in runs(col):
            length = int(b - a)
            interior = a > 0 and b < n
            fill = interior and length <= max_frames and seen.size >= 2
            if fill:
                idx = np.arange(a, b)
                if method == "linear" or seen.size < 4:
                    for k in range(3):
                        out[idx, j, k] = np.interp(time[idx], time[seen], out[seen, j, k])
                else:
                    if spline is None:
                        spline = scipy.interpolate.CubicSpline(time[seen], out[seen, j, :], axis=0)
                    out[idx, j, :] = spline(time[idx])
            report.append(GapReport(name, float(time[a]), float(time[b - 1]), length, bool(fill)))
    return out, report


# ------------------------------------------------------------------ frames
def select_frames(trial: MarkerTrial, time_range: Optional[tuple[float, float]]) -> np.ndarray:
    """Indices of the trial frames IK solves, with OpenSim's rule.

    The requested range is clipped to the trial (with an :class:`IKWarning`);
    the first and last frames are the rows nearest to the clipped start and
    end times. A range that does not overlap the trial, or ends before it
    starts, is a :class:`FootmsInputError` naming the file and both ranges.
    ``time_range`` is (start, end) in s; returns (n,) int row indices of ``trial``.
    """
    t = trial.time
    where = trial.source or "marker trial"
    if t.size == 0:
        raise FootmsInputError(f"{where}: the trial has no frames")
    t_lo, t_hi = float(t[0]), float(t[-1])
    if time_range is None:
        return np.arange(t.size)
    t0, t1 = float(time_range[0]), float(time_range[1])
    if t1 < t0:
        raise FootmsInputError(
            f"{where}: IK time range {t0:g}-{t1:g} s ends before it starts; give start <= end"
        )
    eps = 1e-9
    if t0 > t_hi + eps or t1 < t_lo - eps:
        raise FootmsInputError(
            f"{where}: IK time range {t0:g}-{t1:g} s does not overlap the trial's "
            f"{t_lo:g}-{t_hi:g} s; fix the time range (setup/config or --start/--end)"
        )
    if (math.isfinite(t0) and t0 < t_lo - eps) or (math.isfinite(t1) and t1 > t_hi + eps):
        warnings.warn(
            f"{where}: IK time range {t0:g}-{t1:g} s extends beyond the trial's "
            f"{t_lo:g}-{t_hi:g} s; solving {max(t0, t_lo):g}-{min(t1, t_hi):g} s",
            IKWarning,
            stacklevel=2,
        )
    start, end = max(t0, t_lo), min(t1, t_hi)
    i0 = int(np.argmin(np.abs(t - start)))
    i1 = int(np.argmin(np.abs(t - end)))
    return np.arange(i0, i1 + 1)


# ---------------------------------------------------------------- driver
def _coordinate_reference(
    tasks: Sequence[IKCoordinateTask], model: Model, coordinate_table, times: np.ndarray,
    source: object,
) -> np.ndarray:
    """Reference values (N, n_tasks) of the coordinate tasks at ``times``, rad/m."""
    out = np.zeros((times.size, len(tasks)))
    spline_cache = {}
    for k, t in enumerate(tasks):
        if t.value_type == "manual_value":
            out[:, k] = t.value
        elif t.value_type == "default_value":
            out[:, k] = model.coordinate(t.name).default_value
        else:  # from_file
            if coordinate_table is None:
                raise FootmsInputError(
                    f"{source}: coordinate task {t.name!r} takes its value from a file but no "
                    "coordinate_file is given; set coordinate_file or change value_type"
                )
            if not coordinate_table.has_column(t.name):
                raise FootmsInputError(
                    f"{coordinate_table.source or 'coordinate file'}: no column {t.name!r} for "
                    "the coordinate task; add it or change the task's value_type"
                )
            if t.name not in spline_cache:
                tt = coordinate_table.time
                y = coordinate_table.column(t.name)
                coord = model.coordinate(t.name)
                if coord.motion_type == "rotational" and coordinate_table.in_degrees is not False:
                    y = np.radians(y)  # OpenSim converts degrees to radians
                k_deg = min(5, tt.size - 1)
                spline_cache[t.name] = scipy.interpolate.make_interp_spline(tt, y, k=k_deg) if k_deg >= 1 else (
                    lambda x, v=float(y[0]): np.full_like(x, v))
            out[:, k] = spline_cache[t.name](times)
    return out


def _listed(names: Sequence[str]) -> str:
    names = list(names)
    more = len(names) - _MAX_LISTED
    return ", ".join(names[:_MAX_LISTED]) + (f" and {more} more" if more > 0 else "")


def _option(explicit, setup: Optional[IKSetup], key: str, default):
    if explicit is not None:
        return explicit
    if setup is not None and key in setup.options:
        return setup.options[key]
    return default


def _gate_limit(explicit: Optional[float], setup: Optional[IKSetup], key: str, default: float,
                scale: float) -> Optional[float]:
    """A gate limit in SI (None: gate off): ``explicit`` (SI; ``inf``: off), else the setup's option
    ``key`` (config units, ``scale`` to SI; null: off), else ``default``."""
    if explicit is not None:
        return None if math.isinf(explicit) else float(explicit)
    if setup is not None and key in setup.options:
        v = setup.options[key]
        return None if v is None or math.isinf(float(v)) else float(v) * scale
    return default


def check_trial_units(model: Model, trial: MarkerTrial, names: Sequence[str],
                      max_ratio: Optional[float] = gates.DEFAULT_MAX_MARKER_SCALE_RATIO,
                      positions: Optional[dict] = None, frames: Optional[np.ndarray] = None,
                      relax: Optional[str] = None) -> tuple[float, int]:
    """Gate ``marker_units`` on a trial: its marker distances against the model's.

    Pairs of ``names`` on one body of ``model`` (else every pair at the
    default pose, ``positions``: ``{name: (3,) float}`` ground positions, m) are compared
    (:func:`footms.util.gates.marker_scale_ratio` over ``frames``, default
    all). Raises :class:`~footms.io.errors.FootmsGateError` when the median
    ratio is beyond ``max_ratio`` either way; returns ``(ratio, n_pairs)``.
    """
    pairs = gates.model_marker_pairs(names, {n: m.body for n, m in model.markers.items()},
                                     {n: m.location for n, m in model.markers.items()}, positions)
    cols = [trial.marker_names.index(n) for n in names]
    pos = trial.positions[:, cols, :] if frames is None else trial.positions[frames][:, cols, :]
    ratio, n = gates.marker_scale_ratio(pos, list(names), pairs)
    gates.check_marker_units(ratio, n, trial.units, f"model '{model.name}'", max_ratio,
                             str(trial.source or "marker trial"), relax)
    return ratio, n


def run_ik(
    model: Model,
    trial: MarkerTrial,
    setup: Optional[IKSetup] = None,
    *,
    time_range: Optional[tuple[float, float]] = None,
    on_missing_marker: Optional[str] = None,
    gap_fill_frames: Optional[int] = None,
    gap_fill_method: Optional[str] = None,
    coordinate_table=None,
    kinematic_model=None,
    initial_q: Optional[np.ndarray] = None,
    progress: Optional[ProgressCallback] = None,
    step_tolerance: float = 1e-6,
    compile: Optional[bool] = None,
    constraints: "Optional[ModelConstraints]" = None,
    max_marker_rms: Optional[float] = None,
    max_unconverged_fraction: Optional[float] = None,
    max_marker_scale_ratio: Optional[float] = None,
) -> IKResult:
    """Run IK over a marker trial.

    Parameters
    ----------
    model : Model
    trial : MarkerTrial
        Marker positions in the model's ground frame, m.
    setup : IKSetup, optional
        Tasks and settings (from an OpenSim setup XML or footms YAML). When
        absent, or when it has no marker task, every trial marker that is in
        the model is tracked with weight 1 (OpenSim's default).
    time_range : (float, float), optional
        Overrides the setup's time range, s.
    on_missing_marker : {'warn', 'error'}
        Trial markers absent from the model: ignored with one warning
        listing them (default) or an error.
    gap_fill_frames : int
        Fill interior gaps up to this many frames (default 0: none, as
        OpenSim); longer gaps drop the marker for those frames.
    gap_fill_method : {'cubic', 'linear'}
    coordinate_table : footms.io.storage.Table, optional
        Coordinate values for ``from_file`` tasks (else read from the
        setup's ``coordinate_file``).
    kinematic_model : KinematicModel, optional
        Reuse compiled functions.
    initial_q : ndarray (nq,), optional
        Start of the first frame (default: the model's default pose).
    progress : callable(done, total), optional
        Called as frames are solved.
    step_tolerance : float
        Per-frame convergence tolerance on the estimated distance of q to
        the optimum, rad/m (1e-6 rad = 6e-5 deg: far below what OpenSim's
        accuracy 1e-5 achieves; see :class:`IKSolver`).
    compile : bool, optional
        Native code for the objective: True compiles it now if the cache
        lacks it, False never, None (default) as ``$FOOTMS_NATIVE`` says
        (see :class:`IKSolver`).
    constraints : ModelConstraints, optional
        Constraints the .osim cannot carry (:mod:`footms.io.rhythm_constraints`: the gm26 arch
        rhythms, soft couplers, bone contacts): the frames are then solved by
        :class:`footms.engine.constrained_ik.ConstrainedIKSolver` (hard height constraints drive
        their coordinates; a warning names the contact pairs that were active).
    max_marker_rms, max_unconverged_fraction, max_marker_scale_ratio : float, optional
        Plausibility gates (:mod:`footms.util.gates`): the stage stops with
        a :class:`~footms.io.errors.FootmsGateError` when the trial's marker
        distances differ from the model's by more than this factor (checked
        before solving: a .trc in mm labelled m), when the mean marker RMS
        error exceeds ``max_marker_rms`` (m) or when more than this fraction
        of the frames did not converge. None: the setup's option
        (``max_marker_scale_ratio``, ``max_marker_rms_mm``,
        ``max_unconverged_percent``; null there: off), else the defaults
        (3, 40 mm, 10 %); ``inf``: off.

    Returns
    -------
    IKResult
    """
    src = trial.source or "marker trial"
    require_interpreted(model, "ik", "footms ik")
    on_missing = _option(on_missing_marker, setup, "on_missing_marker", "warn")
    if on_missing not in ("warn", "error"):
        raise FootmsInputError(f"on_missing_marker {on_missing!r} must be 'warn' or 'error'")
    gap_cfg = _option(None, setup, "gap_fill", {}) or {}
    if not isinstance(gap_cfg, dict):
        raise FootmsInputError("gap_fill must be a mapping {max_frames: n, method: cubic|linear}")
    max_gap = int(gap_fill_frames if gap_fill_frames is not None else gap_cfg.get("max_frames", 0))
    method = str(gap_fill_method or gap_cfg.get("method", "cubic"))
    lim_ratio = _gate_limit(max_marker_scale_ratio, setup, "max_marker_scale_ratio",
                            gates.DEFAULT_MAX_MARKER_SCALE_RATIO, 1.0)
    lim_rms = _gate_limit(max_marker_rms, setup, "max_marker_rms_mm", gates.DEFAULT_MAX_MARKER_RMS, 1e-3)
    lim_conv = _gate_limit(max_unconverged_fraction, setup, "max_unconverged_percent",
                           gates.DEFAULT_MAX_UNCONVERGED_FRACTION, 1e-2)

    # Markers: OpenSim tracks trial markers that have an applied task (or all,
    # when there is no marker task) and exist in the model, in trial order.
    weights = setup.marker_weights() if setup is not None else {}
    in_model = set(model.markers)
    ignored = [n for n in trial.marker_names if n not in in_model]
    if ignored:
        msg = (f"{src}: {len(ignored)} trial marker(s) are not in model '{model.name}': "
               f"{_listed(ignored)}")
        if on_missing == "error":
            raise FootmsInputError(msg + "; remove them from the trial, add them to the model, "
                                   "or set on_missing_marker: warn to ignore them")
        warnings.warn(msg + "; they are ignored", IKWarning, stacklevel=2)
    if weights:
        missing_trial = [n for n, w in weights.items() if n not in trial.marker_names]
        if missing_trial:
            warnings.warn(
                f"{src}: {len(missing_trial)} marker(s) with a weight are not in the trial: "
                f"{_listed(missing_trial)}; they are not tracked",
                IKWarning, stacklevel=2,
            )
        used = [n for n in trial.marker_names if n in weights and n in in_model]
    else:
        missing_trial = []
        used = [n for n in trial.marker_names if n in in_model]
    w_used = np.array([weights.get(n, 1.0) for n in used], dtype=float)
    if not used:
        raise FootmsInputError(
            f"{src}: no trial marker matches a tracked model marker of '{model.name}'; "
            "check the marker names (trial and model) and the marker tasks"
        )

    # Frames, gaps.
    tr = setup.time_range if (time_range is None and setup is not None) else time_range
    frames = select_frames(trial, tr)
    cols = [trial.marker_names.index(n) for n in used]
    pos_all, gap_report = fill_gaps(trial.time, trial.positions[:, cols, :], used, max_gap, method)
    t_sel = trial.time[frames]
    gap_report = [g for g in gap_report  # gaps that touch the solved frames
                  if g.end_time >= t_sel[0] - 1e-12 and g.start_time <= t_sel[-1] + 1e-12]
    dropped = [g for g in gap_report if not g.filled]
    if gap_report:
        n_fill = sum(g.n_frames for g in gap_report if g.filled)
        n_drop = sum(g.n_frames for g in dropped)
        detail = _listed([f"{g.marker} {g.start_time:g}-{g.end_time:g} s ({g.n_frames} fr"
                          f"{', filled' if g.filled else ', dropped'})" for g in gap_report])
        warnings.warn(
            f"{src}: marker gaps in the IK frames: {n_fill} marker-frame(s) gap-filled "
            f"(gaps up to {max_gap} frames, {method}), {n_drop} dropped: {detail}",
            IKWarning, stacklevel=2,
        )
    obs_all = pos_all[frames]

    # Coordinate tasks.
    ctasks = setup.applied_coordinate_tasks() if setup is not None else []
    for t in ctasks:
        model.coordinate(t.name)  # raises naming the coordinate
    if coordinate_table is None and setup is not None and setup.coordinate_file is not None and any(
            t.value_type == "from_file" for t in ctasks):
        coordinate_table = read_storage(setup.coordinate_file)
    q_ref_all = _coordinate_reference(ctasks, model, coordinate_table, t_sel, setup.source if setup else src)

    if constraints:
        solver = _constrained_solver(model, used, w_used, [(t.name, t.weight) for t in ctasks], constraints,
                                     kinematic_model)
    else:
        solver = IKSolver(model, used, w_used, [(t.name, t.weight) for t in ctasks],
                          kinematic_model=kinematic_model, step_tolerance=step_tolerance,
                          compile=compile)
    contact_frames: dict[str, int] = {}
    any_contact = 0
    names = model.coordinate_names
    # gate marker_units before solving: mm data labelled m would be "fitted" for nothing
    default_x = np.asarray(solver.marker_positions(model.default_q())).reshape(-1, 3)
    check_trial_units(model, trial, used, lim_ratio, positions=dict(zip(used, default_x)), frames=frames,
                      relax=gates.GATES["marker_units"].relax(0))

    n = frames.size
    Q = np.zeros((n, solver.nq))
    errs = np.full((n, len(used)), np.nan)
    its = np.zeros(n, dtype=int)
    conv = np.zeros(n, dtype=bool)
    q = np.array(initial_q if initial_q is not None else model.default_q(), dtype=float)
    every = max(1, n // 100)
    t_start = _time.perf_counter()
    for i in range(n):
        obs = obs_all[i]
        # Warm start: the previous frames' solutions extrapolated (quadratic).
        if i >= 3:
            start = 3.0 * (Q[i - 1] - Q[i - 2]) + Q[i - 3]
        elif i == 2:
            start = 2.0 * Q[i - 1] - Q[i - 2]
        else:
            start = q
        try:
            q, its[i], conv[i] = solver.solve(obs, start, q_ref_all[i], damping=1e-3 if i == 0 else 1e-8)
        except ConstraintSolveError as exc:  # the gm26 arch rhythms from an extrapolated start
            if i == 0:
                raise _rhythm_error(src, t_sel[i], exc) from None
            try:
                q, its[i], conv[i] = solver.solve(obs, Q[i - 1], q_ref_all[i], damping=1e-8)
            except ConstraintSolveError as exc2:
                raise _rhythm_error(src, t_sel[i], exc2) from None
        Q[i] = q
        errs[i] = np.sqrt(np.sum((solver.last_marker_positions() - obs) ** 2, axis=1))
        active = getattr(getattr(solver, "last", None), "active_contacts", ())
        for pair in active:
            contact_frames[pair] = contact_frames.get(pair, 0) + 1
        any_contact += bool(active)
        if progress is not None and ((i + 1) % every == 0 or i + 1 == n):
            progress(i + 1, n)
    seconds = _time.perf_counter() - t_start
    if not conv.all():
        bad = t_sel[~conv]
        warnings.warn(f"{src}: IK did not converge in {bad.size} frame(s) (first at t = {bad[0]:g} s)",
                      IKWarning, stacklevel=2)

    if contact_frames:
        warnings.warn(f"{src}: the bone-contact penalty is active (bones pressed into each other) in: "
                      + _listed([f"{k} ({v} frame(s))" for k, v in sorted(contact_frames.items())]),
                      IKWarning, stacklevel=2)
    sq = np.nan_to_num(errs**2)  # OpenSim: a missing marker contributes 0
    total = sq.sum(axis=1)
    rms = np.sqrt(total / len(used))
    worst = np.argmax(sq, axis=1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        per_marker = np.sqrt(np.nanmean(errs**2, axis=0))
    top = np.argsort(-np.nan_to_num(per_marker, nan=-1.0))[:3]
    gates.check_marker_fit(
        rms, conv, t_sel, max_rms=lim_rms, max_unconverged_fraction=lim_conv, source=str(src), what="IK",
        worst="largest per-marker RMS: " + ", ".join(f"{used[k]} {1e3 * per_marker[k]:.3g} mm" for k in top),
        relax_rms=gates.GATES["marker_rms"].relax(0), relax_convergence=gates.GATES["ik_convergence"].relax(0))
    coords = model.coordinates
    return IKResult(
        time=t_sel.copy(),
        q=Q,
        coordinate_names=list(names),
        motion_types=[c.motion_type for c in coords],
        units=coordinate_units(model),
        marker_names=used,
        marker_weights=w_used,
        marker_errors=errs,
        total_squared_error=total,
        marker_error_rms=rms,
        marker_error_max=np.sqrt(sq.max(axis=1)),
        max_error_marker=[used[k] for k in worst],
        iterations=its,
        converged=conv,
        ignored_trial_markers=ignored,
        missing_trial_markers=missing_trial,
        gaps=gap_report,
        seconds=seconds,
        name=(setup.name if setup is not None else None) or (Path(str(src)).stem if trial.source else "ik"),
        contact_frames=dict(contact_frames),
        frames_with_contact=int(any_contact),
    )


def _rhythm_error(src, t: float, exc: Exception) -> FootmsInputError:
    """The clear stop when no pose obeys the arch-height rhythms at a frame (markers leave coordinates free)."""
    return FootmsInputError(
        f"{src}: at t = {t:g} s {exc}. The markers leave foot coordinates undetermined (bones without a marker), "
        "and they drift to where the arch rhythms have no solution. Fix: hold the foot coordinates the markers do "
        "not determine with IK coordinate tasks (weight ~1e-4 per rad^2, value 0, e.g. in the IK setup's "
        "IKCoordinateTasks); `footms run` does this for gm26 subjects (ik.gm26_prior_weight), or use more foot "
        "markers (a multi-segment protocol: build-foot --markers afm|rice|ofm)")


def _constrained_solver(model: Model, used, w_used, tasks, constraints: "ModelConstraints", kinematic_model):
    """The constrained per-frame solver for ``constraints`` (checked against ``model``)."""
    couplers = {c.name: c for c in model.constraints}
    check_against(constraints, list(model.bodies), model.coordinate_names, list(couplers))
    soft = [(couplers[n], w) for n, w in constraints.soft_couplers]
    return ConstrainedIKSolver(model, used, w_used, tasks, height_constraints=constraints.heights,
                               soft_couplers=soft, contacts=constraints.contacts,
                               contact_weight=constraints.contact_weight, kinematic_model=kinematic_model)


# ---------------------------------------------------------------- writers
def write_ik_motion(path: str | os.PathLike[str], result: IKResult) -> Path:
    """Write the motion as OpenSim's IK tool does (.mot, ``inDegrees=yes``).

    Columns: ``time`` (s) then every coordinate in model order; coordinates
    of motion type rotational in degrees, the others as they are (m; a
    coupled coordinate in its own unit), as OpenSim's Kinematics reporter.
    """
    data = np.column_stack([result.time, result.q_degrees()])
    table = Table(columns=["time", *result.coordinate_names], data=data, name="Coordinates",
                  in_degrees=True)
    return write_mot(path, table)


def write_marker_errors(path: str | os.PathLike[str], result: IKResult) -> Path:
    """Write OpenSim's ``<name>_ik_marker_errors.sto``.

    Columns ``time`` (s), ``total_squared_error`` (m^2), ``marker_error_RMS``
    (m) and ``marker_error_max`` (m), one row per frame.
    """
    data = np.column_stack([result.time, result.total_squared_error, result.marker_error_rms,
                            result.marker_error_max])
    table = Table(columns=["time", "total_squared_error", "marker_error_RMS", "marker_error_max"],
                  data=data, name="Model Marker Errors from IK", in_degrees=False)
    return write_sto(path, table)


def write_marker_error_summary(path: str | os.PathLike[str], result: IKResult) -> Path:
    """Write per-marker errors as CSV: marker, weight, rms_m, max_m, frames_seen, frames_missing.

    RMS and max are over the frames in which the marker was seen (after gap
    filling), m.
    """
    seen = np.isfinite(result.marker_errors)
    rms, mx = result.per_marker_rms(), result.per_marker_max()
    lines = ["marker,weight,rms_m,max_m,frames_seen,frames_missing"]
    for k, name in enumerate(result.marker_names):
        lines.append(f"{name},{result.marker_weights[k]:.9g},{rms[k]:.9g},{mx[k]:.9g},"
                     f"{int(seen[:, k].sum())},{int((~seen[:, k]).sum())}")
    return atomic_write_text(path, "\n".join(lines) + "\n", durable=False)  # a result: made again


def write_frame_errors_csv(path: str | os.PathLike[str], result: IKResult) -> Path:
    """Write per-frame errors as CSV with the worst marker's name and each marker's error (m)."""
    head = ["time", "total_squared_error", "marker_error_RMS", "marker_error_max", "max_error_marker",
            *result.marker_names]
    lines = [",".join(head)]
    for i in range(result.n_frames):
        row = [f"{result.time[i]:.9g}", f"{result.total_squared_error[i]:.9g}",
               f"{result.marker_error_rms[i]:.9g}", f"{result.marker_error_max[i]:.9g}",
               result.max_error_marker[i]]
        row += ["" if not np.isfinite(e) else f"{e:.9g}" for e in result.marker_errors[i]]
        lines.append(",".join(row))
    return atomic_write_text(path, "\n".join(lines) + "\n", durable=False)  # a result: made again


def write_ik_outputs(out_dir: str | os.PathLike[str], result: IKResult,
                     motion_file: Optional[str | os.PathLike[str]] = None) -> dict[str, Path]:
    """Write the .mot, OpenSim's marker-error .sto and footms' CSVs into ``out_dir``.

    Returns ``{'motion', 'marker_errors', 'marker_errors_csv', 'marker_summary'}`` paths.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if motion_file is None:
        mot = out / f"{result.name}_ik.mot"
    else:  # a relative motion file name is relative to out_dir (joined once)
        mot = Path(motion_file)
        if not mot.is_absolute():
            mot = out / mot
    return {
        "motion": write_ik_motion(mot, result),
        "marker_errors": write_marker_errors(out / f"{result.name}_ik_marker_errors.sto", result),
        "marker_errors_csv": write_frame_errors_csv(out / f"{result.name}_ik_marker_errors.csv", result),
        "marker_summary": write_marker_error_summary(
            out / f"{result.name}_ik_marker_errors_per_marker.csv", result),
    }


def run_ik_files(
    model_file: "str | os.PathLike[str] | Model | None",
    trial_file: "str | os.PathLike[str] | None",
    *,
    setup_file: Optional[str | os.PathLike[str]] = None,
    config_file: Optional[str | os.PathLike[str]] = None,
    out_dir: Optional[str | os.PathLike[str]] = None,
    time_range: Optional[tuple[Optional[float], Optional[float]]] = None,
    on_missing_marker: Optional[str] = None,
    gap_fill_frames: Optional[int] = None,
    progress: Optional[ProgressCallback] = None,
    compile: Optional[bool] = None,
    mapping: "Optional[str | os.PathLike[str]]" = None,
    constraints_file: "Optional[str | os.PathLike[str]]" = None,
    max_marker_rms: Optional[float] = None,
    max_unconverged_fraction: Optional[float] = None,
    max_marker_scale_ratio: Optional[float] = None,
) -> tuple[IKResult, dict[str, Path]]:
    """Read model, trial and settings, run IK and write the outputs (the CLI's job).

    ``model_file`` is an .osim path or an already loaded :class:`Model`.

    ``time_range`` entries that are None keep the setup's value. Outputs go
    to ``out_dir`` (default: the current folder), named after the trial:
    ``<trial>_ik.mot``, ``<trial>_ik_marker_errors.sto`` (OpenSim's
    columns), ``<trial>_ik_marker_errors.csv`` (per frame, with the worst
    marker and every marker's error) and
    ``<trial>_ik_marker_errors_per_marker.csv``.

    With a setup and no ``trial_file`` (and no ``model_file``, or the model
    the setup names, loaded), it runs what the setup names, as OpenSim's
    InverseKinematicsTool does: its ``model_file`` and ``marker_file``, the
    motion written to its
    ``output_motion_file``, the marker errors to its ``results_directory``
    (else the motion's folder) as ``<tool name>_ik_marker_errors.sto``. The gate limits are those
    of :func:`run_ik` (SI; ``inf``: off).

    ``constraints_file``: a ``<model>_constraints.yaml`` (:mod:`footms.io.rhythm_constraints`) with the
    constraints the .osim cannot carry (the gm26 arch rhythms, soft couplers, bone contacts).
    """
    if setup_file is not None and config_file is not None:
        raise FootmsInputError("give either an OpenSim setup XML or a footms YAML config, not both")
    setup = None
    if setup_file is not None:
        setup = read_ik_setup(setup_file)
    elif config_file is not None:
        setup = read_ik_config(config_file)
    from_setup = setup is not None and trial_file is None  # OpenSim's tool: the setup names the trial
    if model_file is None:
        if setup is None or setup.model_file is None:
            raise FootmsInputError("no model: give MODEL_FILE, or a setup whose <model_file> names it")
        model_file = setup.model_file
    if trial_file is None:
        if setup is None or setup.marker_file is None:
            raise FootmsInputError("no marker trial: give TRIAL_FILE, or a setup whose <marker_file> names it")
        trial_file = setup.marker_file
    motion_file = None
    if from_setup and out_dir is None:
        motion_file = setup.output_motion_file
        if setup.results_directory is not None:
            out_dir = setup.results_directory
        elif motion_file is not None:
            out_dir = Path(motion_file).parent
    model = model_file if isinstance(model_file, Model) else read_osim(model_file)
    trial = read_markers(trial_file, mapping)
    tr = None
    if time_range is not None and any(v is not None for v in time_range):
        base = setup.time_range if setup is not None else (-math.inf, math.inf)
        tr = (base[0] if time_range[0] is None else float(time_range[0]),
              base[1] if time_range[1] is None else float(time_range[1]))
    extra = read_constraints(constraints_file) if constraints_file is not None else None
    result = run_ik(model, trial, setup, time_range=tr, on_missing_marker=on_missing_marker,
                    gap_fill_frames=gap_fill_frames, progress=progress, compile=compile, constraints=extra,
                    max_marker_rms=max_marker_rms, max_unconverged_fraction=max_unconverged_fraction,
                    max_marker_scale_ratio=max_marker_scale_ratio)
    result.name = setup.name if from_setup else Path(trial_file).stem
    paths = write_ik_outputs(out_dir if out_dir is not None else Path.cwd(), result, motion_file)
    return result, paths
