"""Static optimization with OpenSim's StaticOptimization semantics, solved with CasADi.

What OpenSim 4.6 does (``AnalyzeTool`` + ``StaticOptimization`` with
``use_model_force_set`` and ``use_muscle_physiology``), and footms with it:

1. kinematics as the AnalyzeTool loads them: the coordinates file is padded
   and low-passed at the cutoff (:func:`footms.analyses.signal.opensim_filter_coordinates`;
   OpenSim resamples a non-uniform grid, so the analysed times differ from the
   file's); a coordinate missing from the file is 0; ``q`` in rad/m; speeds
   ``u`` are the derivative of natural quintic splines through ``q``, taken at
   the samples; the target accelerations are the derivative of natural
   quintic splines through those ``u`` samples (``GCVSplineSet(5, states)``).
   Locked coordinates stay at their default value with ``u = udot = 0``.
   The frames are the samples from the last one at or before the start time
   to the last one at or before the end time;
2. the unknowns of one frame are every actuator's control: the muscles'
   activations (bounds ``[min_control, max_control]``, Thelen default
   ``[0.01, 1]``) and the reserve/residual actuators' controls (their
   ``min_control``/``max_control``); an actuator makes
   ``control * optimal force``, a muscle ``activation * F0(q, u)`` where F0 is
   its rigid-tendon active fibre force at full activation (active
   force-length, force-velocity and pennation; no passive force, since
   OpenSim overrides the muscle's whole actuation with this value), see
   :func:`footms.engine.muscle_curves.rigid_tendon_active_force`;
3. cost ``sum |control|^p`` over all actuators (``activation_exponent``
   p = 2 by default);
4. constraints: the model's accelerations of the coordinates that are not
   locked equal the targets. These are linear in the controls; footms
   writes them as the equivalent equality of generalized forces
   ``sum_m r_m F0_m a_m + sum_k g_k F_opt,k x_k = tau_ID`` on the free
   coordinates (``tau_ID`` = inverse dynamics with the external loads at the
   target accelerations, less the generalized forces of the model's force
   elements -- springs, limits, bushings, contact -- at (q, u); ``r`` =
   moment arms ``-dL/dq``, ``g`` = the generalized force of a unit
   actuator), which has the same solution;
5. every frame is solved to optimality: by default all frames at once as
   one sparse QP with PIQP (tolerance 1e-10; IPOPT for p != 2), or with
   IPOPT/qpOASES/OSQP/ProxQP, batched or frame by frame (see
   :class:`SOOptions`). An elastic slack on each equality, weighted far
   above any activation cost, makes every frame solvable: a frame whose
   generalized force cannot be produced (beyond all muscles at full
   activation, no reserve) is reported with its frame, time and coordinate
   (:class:`InfeasibleFrame`), never clipped silently. OpenSim's IPOPT
   stops at ``optimizer_convergence_criterion`` 1e-4, which leaves its
   activations up to ~5e-3 above the exact optimum (near the 0.01 bound);
   converged (1e-8) it agrees with footms to 1e-5.

Outputs (:meth:`SOResult.write`): ``<name>_StaticOptimization_activation.sto``
(controls of every actuator, OpenSim's columns), ``..._force.sto`` (N or
N·m per actuator, then each external force as OpenSim's ForceReporter
writes it), ``..._constraint_violation.sto`` and ``..._report.txt``, and a
figure of the lower-leg muscles' activations (thesis Figure 3.10).

By default the Chopart, Lisfranc and MTP joints are locked (coordinates
named ``*chopart*``, ``*lisfranc*``, ``mtp_*``, when the model has them),
the subtalar joint is free, as in the thesis (section 2.5.3).

Units: SI (s, rad, m, N, N·m) everywhere.
"""
from __future__ import annotations

import fnmatch
import math
import os
import time as _time
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable, Optional, Sequence

import numpy as np

from footms.io.actuators import ACTUATOR_TYPES, Actuator, actuators_from_xml_elements, read_actuators
from footms.io.atomic import atomic_write_text
from footms.io.errors import FootmsInputError, require_interpreted
from footms.io.external_loads import ExternalLoads, read_external_loads
from footms.io.storage import Table, write_sto
from footms.model import Model

from footms.analyses.inverse_dynamics import ExternalLoadData, external_load_arrays, tree_order
from footms.analyses.motion import frame_window, opensim_motion_type, prepare_motion, read_motion
from footms.engine.muscle_curves import MuscleParameters, muscle_parameters, rigid_tendon_active_forces
from footms.analyses.signal import NaturalSpline
from footms.engine.actuators import actuator_generalized_forces
from footms.engine.so_solvers import SolverFailure, solve_frames
from footms.engine.dynamics import Dynamics
from footms.engine.forces import ForceSet
from footms.engine.kinematic_model import KinematicModel
from footms.plots.figures import save_figure
from footms.io.errors import FootmsSolverError
from footms.util.gates import DEFAULT_MAX_COORDINATE_EXCESS, DEFAULT_MAX_LOAD_POINT_DISTANCE, GATES
from footms.util.paths import relativize
from footms.util.settings import setting

#: how SO's motion_units / load_units gates are relaxed (for their messages)
MOTION_RELAX = GATES["motion_units"].relax(1)
LOAD_RELAX = GATES["load_units"].relax(1)
CUTOFF_SETTING = setting("so.lowpass_cutoff_frequency_for_coordinates")
EXPONENT_SETTING = setting("so.activation_exponent")

__all__ = [
    "SolverFailure",
    "DEFAULT_LOCK",
    "FOOT_LOCK",
    "SOOptions",
    "InfeasibleFrame",
    "SOResult",
    "SOKinematics",
    "locked_coordinates",
    "analyze_kinematics",
    "static_optimization",
    "solve_frames",
    "lower_leg_muscles",
    "lower_leg_muscles_by_side",
    "plot_activations",
]

#: Coordinates locked by default (thesis): Chopart, Lisfranc, MTP. Subtalar stays free.
#: By default the static optimization locks what the model locks, as OpenSim's does.
DEFAULT_LOCK: tuple[str, ...] = ()

#: The thesis' locked foot joints (Chopart, Lisfranc, MTP): the personalized-foot pipeline's
#: locking, ``footms so --lock-foot``.
FOOT_LOCK: tuple[str, ...] = ("*chopart*", "*lisfranc*", "mtp_*")

#: CasADi QP plugins tried on subject01 (all agree with qpOASES' active-set optimum to 1e-5).


@dataclass
class SOOptions:
    """Settings of a static optimization.

    Attributes
    ----------
    exponent : float
        Activation exponent p of the cost ``sum |x|^p`` (OpenSim's
        ``activation_exponent``).
    lock : sequence of str
        fnmatch patterns of coordinates to lock (added to those the model
        locks), default :data:`DEFAULT_LOCK` (none: what the model locks, as
        OpenSim); :data:`FOOT_LOCK` is the thesis' Chopart/Lisfranc/MTP preset.
    unlock : sequence of str
        Patterns of coordinates to leave free even if ``lock`` or the model
        locks them.
    solver : str
        ``'auto'`` (PIQP for exponent 2, else IPOPT), ``'ipopt'`` (any
        exponent) or a CasADi QP plugin (``'piqp'``, ``'qpoases'``,
        ``'osqp'``, ``'proxqp'``; exponent 2 only). On subject01 (95 frames,
        98 controls) the solve takes about 0.06 s with PIQP batched (0.15 s
        per frame), 0.25 s with qpOASES per frame, 0.6 s with IPOPT (batched or
        per frame with warm start).
    batch : bool
        One problem for all frames (block diagonal) instead of one per frame
        with warm start (qpOASES, a dense solver, only per frame).
    tol : float
        Solver tolerance (IPOPT ``tol``, the QP solvers' absolute and
        relative tolerances). An interior point stops this far from an
        active bound: IPOPT at 1e-8 leaves activations ~1e-4 above 0.01.
    infeasible_tol : float
        N·m (or N): a frame whose equality misses by more is infeasible.
    slack_weight : float
        Cost per N·m of the elastic slack (far above any activation cost).
    on_infeasible : str
        ``'warn'`` (default) or ``'raise'`` (:class:`FootmsInputError`).
    max_iter : int
        Solver iteration limit.
    """

    exponent: float = 2.0
    lock: Sequence[str] = DEFAULT_LOCK
    unlock: Sequence[str] = ()
    solver: str = "auto"
    batch: bool = True
    tol: float = 1e-10
    infeasible_tol: float = 1e-3
    slack_weight: float = 1e3
    on_infeasible: str = "warn"
    max_iter: int = 3000


@dataclass(frozen=True)
class InfeasibleFrame:
    """A frame whose generalized force on ``coordinate`` the actuators cannot produce."""

    frame: int
    time: float
    coordinate: str
    required: float
    achieved: float
    unit: str

    @property
    def missing(self) -> float:
        """required - achieved (N·m or N)."""
        return self.required - self.achieved

    def __str__(self) -> str:
        return (f"frame {self.frame} (t = {self.time:.4f} s): {self.coordinate} needs "
                f"{self.required:.3f} {self.unit}, the actuators reach {self.achieved:.3f} "
                f"{self.unit} (missing {self.missing:.3f} {self.unit})")


@dataclass
class SOKinematics:
    """The states of the analysed frames, model coordinate order, SI.

    ``q`` (rad, m), ``u`` (rad/s, m/s) and the target accelerations ``udot``
    (rad/s^2, m/s^2) at ``time`` (s); ``frames`` are their row indices in
    the (filtered) grid ``grid_time``.
    """

    time: np.ndarray
    q: np.ndarray
    u: np.ndarray
    udot: np.ndarray
    frames: np.ndarray
    grid_time: np.ndarray
    coordinate_names: list[str]


@dataclass
class SOResult:
    """Static optimization results over the frames.

    Attributes
    ----------
    time : ndarray (N,)
        s.
    muscle_names, actuator_names : list of str
        Columns of ``activations``/``muscle_forces`` and ``controls``/``actuator_forces``.
    activations : ndarray (N, n_muscles)
    controls : ndarray (N, n_actuators)
        Reserve/residual controls (force / optimal force).
    muscle_forces : ndarray (N, n_muscles)
        N (activation * strength).
    actuator_forces : ndarray (N, n_actuators)
        N or N·m (control * optimal force).
    strength : ndarray (N, n_muscles)
        N: each muscle's rigid-tendon active force at full activation.
    coordinates : list of str
        The free coordinates constrained (multibody tree order).
    coordinate_units : list of str
        'N·m' or 'N' per free coordinate.
    locked : list of str
        Coordinates locked.
    required, achieved : ndarray (N, n_free)
        Generalized forces the motion needs (inverse dynamics) and those the
        solution makes; N·m or N.
    infeasible : list of InfeasibleFrame
    external_labels : list of str
        OpenSim ForceReporter labels of the external forces.
    external_values : ndarray (N, len(external_labels))
        Force (N) and torque (N·m) in ground, point (m) in the applied body.
    lower_leg : dict of str to list of str
        Muscles crossing the ankle or subtalar joint, per side ('r', 'l').
    timings : dict of str to float
        s per stage.
    solver : str
    options : SOOptions
    """

    time: np.ndarray
    muscle_names: list[str]
    actuator_names: list[str]
    activations: np.ndarray
    controls: np.ndarray
    muscle_forces: np.ndarray
    actuator_forces: np.ndarray
    strength: np.ndarray
    coordinates: list[str]
    coordinate_units: list[str]
    locked: list[str]
    required: np.ndarray
    achieved: np.ndarray
    infeasible: list[InfeasibleFrame] = field(default_factory=list)
    external_labels: list[str] = field(default_factory=list)
    external_values: Optional[np.ndarray] = None
    lower_leg: dict[str, list[str]] = field(default_factory=dict)
    timings: dict[str, float] = field(default_factory=dict)
    solver: str = ""
    options: SOOptions = field(default_factory=SOOptions)
    source: dict[str, str] = field(default_factory=dict)

    # ---------------------------------------------------------------- access
    @property
    def violation(self) -> np.ndarray:
        """required - achieved (N, n_free), N·m or N."""
        return self.required - self.achieved

    @property
    def feasible(self) -> bool:
        """Whether every frame was matched."""
        return not self.infeasible

    def activation(self, name: str) -> np.ndarray:
        """Activation of a muscle, or control of an actuator, by name: (N,) float, dimensionless."""
        if name in self.muscle_names:
            return self.activations[:, self.muscle_names.index(name)]
        if name in self.actuator_names:
            return self.controls[:, self.actuator_names.index(name)]
        raise KeyError(f"no muscle or actuator {name!r}")

    def force(self, name: str) -> np.ndarray:
        """Force (N) of a muscle or force/torque of an actuator, by name."""
        if name in self.muscle_names:
            return self.muscle_forces[:, self.muscle_names.index(name)]
        if name in self.actuator_names:
            return self.actuator_forces[:, self.actuator_names.index(name)]
        raise KeyError(f"no muscle or actuator {name!r}")

    # ---------------------------------------------------------------- tables
    def activation_table(self) -> Table:
        """OpenSim's ``_StaticOptimization_activation.sto`` table (controls of all actuators)."""
        data = np.column_stack([self.time, self.activations, self.controls])
        return Table(columns=["time", *self.muscle_names, *self.actuator_names], data=data,
                     name="Static Optimization", in_degrees=False)

    def force_table(self) -> Table:
        """OpenSim's ``_StaticOptimization_force.sto`` table (ForceReporter columns)."""
        parts = [self.time[:, None], self.muscle_forces, self.actuator_forces]
        labels = ["time", *self.muscle_names, *self.actuator_names]
        if self.external_values is not None and self.external_labels:
            parts.append(self.external_values)
            labels += self.external_labels
        return Table(columns=labels, data=np.column_stack(parts), name="ModelForces", in_degrees=False)

    def violation_table(self) -> Table:
        """required - achieved generalized force per free coordinate (N·m or N)."""
        data = np.column_stack([self.time, self.violation])
        return Table(columns=["time", *self.coordinates], data=data,
                     name="StaticOptimization constraint violation", in_degrees=False)

    def violation_report(self) -> str:
        """Plain-text report: per coordinate the largest and RMS violation, then infeasible frames."""
        v = self.violation
        n = self.time.shape[0]
        lines = [
            "footms static optimization: constraint-violation report",
            f"frames: {n} ({self.time[0]:.4f} to {self.time[-1]:.4f} s)" if n else "frames: 0",
            f"solver: {self.solver}; exponent {self.options.exponent:g}; tolerance "
            f"{self.options.tol:g}; infeasible above {self.options.infeasible_tol:g} N·m/N",
            f"locked coordinates: {', '.join(self.locked) or 'none'}",
        ]
        lines += [f"{k}: {v_}" for k, v_ in self.source.items()]
        lines.append("")
        lines.append(f"{'coordinate':28s} {'unit':4s} {'max |required - achieved|':>26s} {'RMS':>12s} {'peak |required|':>16s}")
        for j, c in enumerate(self.coordinates):
            col = v[:, j] if n else np.zeros(0)
            mx = float(np.max(np.abs(col))) if n else 0.0
            rms = float(np.sqrt(np.mean(col ** 2))) if n else 0.0
            pk = float(np.max(np.abs(self.required[:, j]))) if n else 0.0
            lines.append(f"{c:28s} {self.coordinate_units[j]:4s} {mx:26.3e} {rms:12.3e} {pk:16.3f}")
        lines.append("")
        if self.infeasible:
            frames = sorted({f.frame for f in self.infeasible})
            lines.append(f"INFEASIBLE: {len(frames)} of {n} frames cannot be matched by the actuators "
                         "(add reserve actuators or lock the coordinate):")
            lines += [f"  {f}" for f in self.infeasible]
        else:
            lines.append(f"all {n} frames feasible")
        return "\n".join(lines) + "\n"

    def write(self, out_dir: str | os.PathLike[str], name: str = "footms",
              figure: bool = True, side: Optional[str] = None,
              root: Optional[str | os.PathLike[str]] = None) -> dict[str, Path]:
        """Write the .sto files, the report and (``figure``) the lower-leg figure to ``out_dir``.

        ``root``: a folder (the cohort) whose paths the report gives relative to ``out_dir``
        (a moved cohort writes the same bytes). Returns the written paths keyed ``activation``,
        ``force``, ``violation``, ``report`` and ``figure``.
        """
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        base = f"{name}_StaticOptimization"
        paths = {
            "activation": write_sto(out / f"{base}_activation.sto", self.activation_table()),
            "force": write_sto(out / f"{base}_force.sto", self.force_table()),
            "violation": write_sto(out / f"{base}_constraint_violation.sto", self.violation_table()),
            "report": atomic_write_text(out / f"{base}_report.txt", self.violation_report()
                                        if root is None else relativize(self.violation_report(), out, root),
                                        durable=False),
        }
        if figure:
            sides = [side] if side else [s for s in ("r", "l") if self.lower_leg.get(s)]
            for s in sides[:1]:
                paths["figure"] = plot_activations(self, out / f"{base}_lower_leg_{s}.png", side=s)
        return paths


# ------------------------------------------------------------------ coordinates
def locked_coordinates(model: Model, lock: Sequence[str] = DEFAULT_LOCK,
                       unlock: Sequence[str] = ()) -> list[str]:
    """Coordinates to lock: those the model locks plus those matching ``lock``, minus ``unlock``.

    Patterns are ``fnmatch`` style (``'mtp_*'``); exact names work too. A
    pattern of ``unlock`` that matches nothing is an error (a typo).
    """
    names = model.coordinate_names
    out = [c.name for c in model.coordinates if c.locked]
    for pat in lock:
        out += [n for n in names if fnmatch.fnmatchcase(n, pat) and n not in out]
    for pat in unlock:
        hit = [n for n in names if fnmatch.fnmatchcase(n, pat)]
        if not hit:
            raise FootmsInputError(f"unlock: {pat!r} matches no coordinate of model '{model.name}'")
        out = [n for n in out if n not in hit]
    return [n for n in names if n in out]


def analyze_kinematics(model: Model, motion: Table, cutoff: float = -1.0,
                       start: float = -math.inf, end: float = math.inf,
                       locked: Sequence[str] = (),
                       max_coordinate_excess: Optional[float] = DEFAULT_MAX_COORDINATE_EXCESS) -> SOKinematics:
    """States and target accelerations of the frames, as OpenSim's AnalyzeTool builds them.

    See the module notes (step 1). ``motion`` is a coordinates table in the
    unit its header says; ``cutoff`` Hz (negative: no filter); ``start``,
    ``end`` s; ``max_coordinate_excess`` rad, the ``motion_units`` gate
    (None or inf: off).
    """
    names = model.coordinate_names
    prep = prepare_motion(model, motion, float(cutoff), "zero", locked, setting=CUTOFF_SETTING.names,
                          max_coordinate_excess=max_coordinate_excess, relax=MOTION_RELAX)
    grid, data, present = prep.grid, prep.data, prep.present
    nq = len(names)
    Q = np.zeros((grid.shape[0], nq))
    Q[:, [names.index(n) for n in present]] = data
    lk = [names.index(n) for n in locked]
    default = model.default_q()
    if lk:
        Q[:, lk] = default[lk]
    U = NaturalSpline(grid, Q, degree=5)(grid, 1)
    if lk:
        U[:, lk] = 0.0
    i0, i1 = frame_window(prep, start, end)
    frames = np.arange(i0, i1 + 1)
    times = grid[frames]
    Udot = NaturalSpline(grid, U, degree=5)(times, 1)
    if lk:
        Udot[:, lk] = 0.0
    return SOKinematics(time=times.copy(), q=Q[frames].copy(), u=U[frames].copy(), udot=Udot,
                        frames=frames, grid_time=grid, coordinate_names=list(names))


# ------------------------------------------------------------------ actuators
def _model_actuators(model: Model) -> list[Actuator]:
    """Actuators in the model's own ForceSet (use_model_force_set), its PathActuators included.

    Other forces (and actuators footms does not model) stop the static
    optimization, naming them (:func:`footms.io.errors.require_interpreted`).
    """
    require_interpreted(model, "so", "footms so", interpreted_kinds=ACTUATOR_TYPES)
    paths = []
    for a in model.path_actuators.values():
        if a.type != "PathActuator":
            raise FootmsInputError(
                f"model '{model.name}': {a.type} '{a.name}' (/forceset/{a.name}): its force is not "
                "control x optimal_force, which footms' static optimization assumes; remove it or "
                "make it a PathActuator")
        paths.append(Actuator(name=a.name, type="PathActuator", optimal_force=a.optimal_force,
                              min_control=a.min_control, max_control=a.max_control,
                              applies_force=a.applies_force, source=model.source))
    raw = model.other_xml.get("ForceSet", [])
    if not raw:
        return paths
    acts, _ = actuators_from_xml_elements(raw, f"{model.source or model.name} ForceSet", skip_other=True)
    return acts + paths


def lower_leg_muscles(model: Model, side: str = "r") -> list[str]:
    """Muscles of one side crossing the ankle or subtalar joint (the lower-leg muscles), model order."""
    return lower_leg_muscles_by_side(model, (side,))[side]


def lower_leg_muscles_by_side(model: Model, sides: Sequence[str] = ("r", "l")) -> dict[str, list[str]]:
    """:func:`lower_leg_muscles` of each side, each muscle's path walked once."""
    coords = {s: {c for c in model.coordinate_names
                  if c.endswith(f"_{s}") and any(k in c for k in ("ankle", "subtalar"))} for s in sides}
    out: dict[str, list[str]] = {s: [] for s in sides}
    if not any(coords.values()):
        return out
    for m in model.muscles:
        crossed = model.coordinates_crossed(m)
        for s in sides:
            if not coords[s].isdisjoint(crossed):
                out[s].append(m)
    return out


# ------------------------------------------------------------------ the analysis
def _external_record(km, eld: ExternalLoadData, loads: ExternalLoads, Q: np.ndarray):
    """ForceReporter columns of the external forces: F, T in ground; point in the applied body."""
    if not eld.names:
        return [], None
    byname = {f.name: f for f in loads.forces}
    T = km.body_transforms(Q)  # (N, nb, 4, 4) ground <- body
    bidx = {b: i for i, b in enumerate(km.body_names)}
    n = Q.shape[0]

    def rot(frame):
        if frame == "ground":
            return np.broadcast_to(np.eye(3), (n, 3, 3)), np.zeros((n, 3))
        X = T[:, bidx[frame]]
        return X[:, :3, :3], X[:, :3, 3]

    labels: list[str] = []
    cols: list[np.ndarray] = []
    for k, (nm, ld) in enumerate(zip(eld.names, eld.applied)):
        f = byname[nm]
        e = eld.ext[:, k, :]
        Rf, _ = rot(ld.force_frame)
        pre = f"{f.applied_to_body}_{nm}"
        labels += [f"{pre}_Fx", f"{pre}_Fy", f"{pre}_Fz"]
        cols.append(np.einsum("nij,nj->ni", Rf, e[:, 0:3]))
        if f.point_identifier and ld.point_frame is not None:
            Rp, pp = rot(ld.point_frame)
            Rb, pb = rot(ld.body)
            pg = pp + np.einsum("nij,nj->ni", Rp, e[:, 3:6])
            labels += [f"{pre}_px", f"{pre}_py", f"{pre}_pz"]
            cols.append(np.einsum("nji,nj->ni", Rb, pg - pb))
        if f.torque_identifier:
            labels += [f"{pre}_Tx", f"{pre}_Ty", f"{pre}_Tz"]
            cols.append(np.einsum("nij,nj->ni", Rf, e[:, 6:9]))
    return labels, np.column_stack(cols)


def _solve(B, req, lb, ub, opts: "SOOptions", progress, time, source) -> tuple[np.ndarray, dict]:
    """:func:`solve_frames`, with failures named by frame and setting (FootmsSolverError).

    Frames whose required generalized forces or strengths are not finite are
    refused first; a failed batched solve is repeated frame by frame to find
    the failing frame (when every frame then solves, that result is used,
    with a warning).
    """
    settings = {"activation_exponent": opts.exponent, "solver": opts.solver,
                "batch": opts.batch, "tol": opts.tol, "max_iter": opts.max_iter}
    text = ", ".join(f"{k} {v}" for k, v in settings.items())
    finite = np.all(np.isfinite(req), axis=1) & np.all(np.isfinite(B.reshape(B.shape[0], -1)), axis=1)
    if not finite.all():
        k = int(np.flatnonzero(~finite)[0])
        raise FootmsSolverError(
            f"{source}: static optimization: frame {k} (t = {float(time[k]):g} s) and {int((~finite).sum()) - 1} "
            "more have NaN/Inf generalized forces or muscle strengths (from the motion or the loads). Fix: check "
            "the motion and the external loads at that time", frame=k, time=float(time[k]), settings=settings)

    def fail(e: SolverFailure):
        at = "" if e.frame is None else f" at frame {e.frame} (t = {float(time[e.frame]):g} s)"
        raise FootmsSolverError(
            f"{source}: static optimization: {e.solver} failed{at} ({e.status}) with {text}. Fix: check the "
            "motion and loads at that time, add reserve actuators (--actuators), or try another --solver",
            frame=e.frame, time=None if e.frame is None else float(time[e.frame]), settings=settings) from None

    try:
        return solve_frames(B, req, lb, ub, opts, progress)
    except SolverFailure as e:
        if e.frame is not None or not opts.batch:
            fail(e)
        first = e
    try:  # find the frame: the same problem, frame by frame
        X, info = solve_frames(B, req, lb, ub, replace(opts, batch=False), progress)
    except SolverFailure as e:
        fail(e)
    warnings.warn(f"{source}: the batched static optimization failed ({first.solver}: {first.status}); "
                  "solved frame by frame instead", UserWarning, stacklevel=3)
    return X, info


def static_optimization(
    model: Model,
    motion: Table | str | os.PathLike[str],
    *,
    external_loads: ExternalLoads | str | os.PathLike[str] | None = None,
    loads_data: Optional[Table] = None,
    actuators: Sequence[Actuator] | str | os.PathLike[str] | None = None,
    cutoff: float = -1.0,
    start: Optional[float] = None,
    end: Optional[float] = None,
    options: Optional[SOOptions] = None,
    kinematic_model=None,
    dynamics=None,
    progress: Optional[Callable[[str, int, int], None]] = None,
    max_coordinate_excess: Optional[float] = DEFAULT_MAX_COORDINATE_EXCESS,
    max_load_point_distance: Optional[float] = DEFAULT_MAX_LOAD_POINT_DISTANCE,
    **option_overrides,
) -> SOResult:
    """Muscle activations and forces of ``model`` along ``motion`` (OpenSim's StaticOptimization).

    Parameters
    ----------
    model : Model
        Thelen2003Muscle and Millard2012EquilibriumMuscle muscles (others raise
        NotImplementedError naming the type); CoordinateActuator/PointActuator/TorqueActuator in its ForceSet
        are used too (``use_model_force_set``).
    motion : Table or path
        Coordinates (.mot/.sto, e.g. IK output), unit as its header says.
    external_loads : ExternalLoads or path, optional
        OpenSim ExternalLoads XML.
    loads_data : Table, optional
        Force data (default: the ExternalLoads datafile).
    actuators : list of Actuator or path, optional
        Reserve/residual actuators appended to the model's (an OpenSim
        actuator XML such as gait2392_SO_Residual_Actuators.xml, or YAML; see
        :mod:`footms.io.actuators`).
    cutoff : float
        Low-pass cutoff of the coordinates, Hz; negative: none.
    start, end : float, optional
        Time range, s (default the whole file).
    options : SOOptions, optional
        Solver and locking settings; ``option_overrides`` (e.g.
        ``solver='qpoases'``, ``lock=()``) replace single fields.
    kinematic_model, dynamics : optional
        Prebuilt :class:`KinematicModel` / :class:`Dynamics` to reuse.
    progress : callable(stage, done, total), optional
        Called as the stages (``'kinematics'``, ``'muscles'``, ``'solve'``) advance.
    max_coordinate_excess : float or None
        Gate ``motion_units``: largest excursion of a coordinate beyond its
        model range, rad (default pi; None or inf: off).
    max_load_point_distance : float or None
        Gate ``load_units``: largest distance of a load's point from its
        frame, m (default 20; None or inf: off).

    Returns
    -------
    SOResult
    """
    opts = replace(options or SOOptions(), **option_overrides)
    EXPONENT_SETTING.check(opts.exponent)
    CUTOFF_SETTING.check(float(cutoff))
    if opts.on_infeasible not in ("warn", "raise"):
        raise ValueError(f"on_infeasible must be 'warn' or 'raise', not {opts.on_infeasible!r}")
    timings: dict[str, float] = {}
    tic = _time.perf_counter()

    def lap(key: str) -> None:
        nonlocal tic
        now = _time.perf_counter()
        timings[key] = timings.get(key, 0.0) + now - tic
        tic = now

    # ---- model parts
    muscles = [m for m in model.muscles.values() if m.applies_force]
    params: list[MuscleParameters] = [muscle_parameters(m) for m in muscles]
    for c in model.coordinates:
        if c.prescribed:
            raise FootmsInputError(f"model '{model.name}': coordinate {c.name!r} is prescribed; "
                                   "footms' static optimization does not support prescribed motion")
    if isinstance(actuators, (str, os.PathLike)):
        actuators = read_actuators(actuators)
    acts = [a for a in [*_model_actuators(model), *(actuators or [])] if a.applies_force]
    names = [m.name for m in muscles] + [a.name for a in acts]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise FootmsInputError(f"actuator name(s) {', '.join(dup)} repeat (muscles and actuators "
                               "must have unique names)")
    locked = locked_coordinates(model, opts.lock, opts.unlock)
    coords = model.coordinate_names
    # OpenSim matches the accelerations of the unconstrained coordinates: not locked, not coupler-driven
    dependent = set(model.dependent_coordinate_names)
    free = [c for c in tree_order(model) if c not in locked and c not in dependent]
    free_idx = [coords.index(c) for c in free]
    units = ["N·m" if opensim_motion_type(model, c) == "rotational" else "N" for c in free]

    # ---- kinematics and loads
    table = motion if isinstance(motion, Table) else read_motion(motion, model)
    kin = analyze_kinematics(model, table, cutoff,
                             -math.inf if start is None else float(start),
                             math.inf if end is None else float(end), locked, max_coordinate_excess)
    N = kin.time.shape[0]
    if isinstance(external_loads, (str, os.PathLike)):
        external_loads = read_external_loads(external_loads)
    if external_loads is not None:
        eld = external_load_arrays(model, external_loads, kin.time, loads_data,
                                   kinematics_source=f"{table.source or 'coordinates'} (SO times",
                                   max_load_point_distance=max_load_point_distance, relax=LOAD_RELAX)
    else:
        eld = ExternalLoadData([], [], np.zeros((N, 0, 9)))
    km = kinematic_model if kinematic_model is not None else (
        dynamics.km if dynamics is not None else KinematicModel(model))
    if dynamics is None:
        dynamics = Dynamics(km, eld.applied)
    elif list(dynamics.loads) != list(eld.applied):
        raise ValueError("the given Dynamics was built for other external loads; build one for these")
    lap("setup")
    if progress is not None:
        progress("kinematics", 0, 1)
    tau = dynamics.inverse_dynamics(kin.q, kin.u, kin.udot, eld.ext.reshape(N, -1))
    if model.forces:  # passive and contact force elements are applied forces, as in OpenSim
        tau = tau - ForceSet(km).generalized_forces(kin.q, kin.u)
    lap("inverse_dynamics")
    if progress is not None:
        progress("kinematics", 1, 1)

    # ---- muscles: lengths, speeds, strengths, moment arms
    mnames = [m.name for m in muscles]
    nm, na = len(mnames), len(acts)
    if nm:
        f = km.generalized_force_function(mnames)  # -dL/du per coordinate
        L, MA = km.evaluate_many(f, kin.q)
        MA = MA.reshape(N, nm, len(coords))
        vMT = -np.einsum("nmq,nq->nm", MA, kin.u)
        strength = rigid_tendon_active_forces(L, vMT, params, 1.0)
    else:
        MA = np.zeros((N, 0, len(coords)))
        strength = np.zeros((N, 0))
    if na:
        G = actuator_generalized_forces(km, acts, kin.q)
    else:
        G = np.zeros((N, len(coords), 0))
    lap("muscles")
    if progress is not None:
        progress("muscles", 1, 1)
    fopt = np.array([a.optimal_force for a in acts])
    if dependent:
        # with couplers, the generalized forces that must balance are those along the constraint
        # manifold: B^T tau per independent coordinate (u = B u_ind), the constraint forces absorb the rest
        Bc = km.coupling_basis(kin.q)  # (N, nq, n_ind)
        cols = [km.independent_names.index(c) for c in free]
        Bc = Bc[:, :, cols]
        tau = np.concatenate([np.einsum("nqk,nq->nk", Bc, tau), np.zeros((N, len(coords) - len(free)))], axis=1)
        MA = np.concatenate([np.einsum("nmq,nqk->nmk", MA, Bc), np.zeros((N, nm, len(coords) - len(free)))], axis=2)
        G = np.concatenate([np.einsum("nqk,nqa->nka", Bc, G), np.zeros((N, len(coords) - len(free), na))], axis=1)
        free_idx = list(range(len(free)))
    B = np.concatenate([MA[:, :, free_idx].transpose(0, 2, 1) * strength[:, None, :],
                        G[:, free_idx, :] * fopt[None, None, :]], axis=2)
    lb = np.array([p.min_control for p in params] + [a.min_control for a in acts])
    ub = np.array([p.max_control for p in params] + [a.max_control for a in acts])
    req = tau[:, free_idx]

    # ---- solve
    X, info = _solve(B, req, lb, ub, opts, progress, kin.time, str(table.source or "motion"))
    lap("solve")
    achieved = np.einsum("nck,nk->nc", B, X)
    act = X[:, :nm]
    ctrl = X[:, nm:]
    infeasible: list[InfeasibleFrame] = []
    viol = req - achieved
    for k, j in zip(*np.nonzero(np.abs(viol) > opts.infeasible_tol)):
        infeasible.append(InfeasibleFrame(int(k), float(kin.time[k]), free[j], float(req[k, j]),
                                          float(achieved[k, j]), units[j]))
    ext_labels, ext_values = ([], None)
    if external_loads is not None:
        ext_labels, ext_values = _external_record(km, eld, external_loads, kin.q)
    result = SOResult(
        time=kin.time, muscle_names=mnames, actuator_names=[a.name for a in acts],
        activations=act, controls=ctrl, muscle_forces=act * strength,
        actuator_forces=ctrl * fopt[None, :], strength=strength,
        coordinates=free, coordinate_units=units, locked=locked,
        required=req, achieved=achieved, infeasible=infeasible,
        external_labels=ext_labels, external_values=ext_values,
        lower_leg=lower_leg_muscles_by_side(model, ("r", "l")),
        timings=timings, solver=info["solver"], options=opts,
        source={"model": str(model.source or model.name),
                "motion": str(table.source or "table"),
                "external loads": str(getattr(external_loads, "source", None) or "none"),
                "actuators": ", ".join(a.name for a in acts) or "none",
                "cutoff": f"{cutoff:g} Hz"},
    )
    if infeasible:
        frames = sorted({f.frame for f in infeasible})
        shown = "; ".join(str(f) for f in infeasible[:5])
        more = f" (and {len(infeasible) - 5} more)" if len(infeasible) > 5 else ""
        msg = (f"static optimization is infeasible at {len(frames)} of {N} frames: {shown}{more}; "
               "add reserve actuators (--actuators) or lock the coordinate")
        if opts.on_infeasible == "raise":
            raise FootmsInputError(msg)
        warnings.warn(msg, UserWarning, stacklevel=2)
    return result


# ------------------------------------------------------------------ figure
def plot_activations(result: SOResult, path: str | os.PathLike[str], side: str = "r",
                     muscles: Optional[Sequence[str]] = None, title: str = "",
                     stride: Optional[tuple[float, float]] = None) -> Path:
    """Activations of the lower-leg muscles over time, one panel per muscle (thesis Figure 3.10).

    ``muscles`` default: ``result.lower_leg[side]``. With ``stride = (t0, t1)``
    the x axis is % of that stride, else time (s).
    """
    import matplotlib.pyplot as plt

    names = list(muscles) if muscles is not None else result.lower_leg.get(side, [])
    if not names:
        raise ValueError(f"no lower-leg muscles for side {side!r}; pass muscles=[...]")
    ncol = 4
    nrow = int(math.ceil(len(names) / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(2.6 * ncol, 1.9 * nrow), sharex=True, sharey=True,
                             squeeze=False)
    t = result.time
    if stride is not None:
        t0, t1 = stride
        x = (t - t0) / (t1 - t0) * 100.0
        xlabel = "% stride"
    else:
        x, xlabel = t, "time (s)"
    for ax, name in zip(axes.flat, names):
        ax.plot(x, result.activation(name), color="C0", lw=1.5)
        ax.set_title(name, fontsize=9)
        ax.set_ylim(0.0, 1.0)
        ax.spines[["top", "right"]].set_visible(False)
    for ax in axes.flat[len(names):]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel(xlabel)
    for ax in axes[:, 0]:
        ax.set_ylabel("activation")
    fig.suptitle(title or f"Static optimization: lower-leg muscle activations ({'right' if side == 'r' else 'left'})",
                 fontsize=11)
    fig.tight_layout()
    return save_figure(fig, Path(path))
