"""Forward simulation of a model (``footms simulate``), OpenSim Manager semantics.

One entry point, :func:`simulate` ``(model, settings) -> SimulationResult``,
on plain data; :func:`write_simulation` writes its files and
:func:`run_simulate_files` does both from a YAML config (what
``footms simulate MODEL --config simulate.yaml`` calls).

What a run does, as OpenSim's ``Manager`` does for a model:

1. initial state: every coordinate at its ``default_value`` and
   ``default_speed_value``, then the values given in the settings, or a
   frame of an IK ``.mot`` (its ``inDegrees`` header decides the unit; the
   speeds from the derivative of OpenSim's natural quintic spline through
   the motion, as the InverseDynamicsTool fits it, or zero);
2. gravity is the model's gravity times ``gravity_scale``;
3. coordinates the model marks ``locked`` or the settings list under
   ``locked`` stay at their initial value with zero speed; coordinates the
   model prescribes (``prescribed`` with a ``prescribed_function``) or the
   settings prescribe from a motion (natural cubic spline through the
   motion's rows, as a NaturalCubicSpline ``prescribed_function``) follow it;
4. integrate ``M(q) udot = tau_applied - bias`` from ``time_range[0]`` to
   ``time_range[1]`` with the chosen integrator and accuracy
   (:mod:`footms.engine.forward`), reporting every ``report_interval``;
5. a component the simulation does not interpret (a force, muscle,
   constraint or controller that would change the motion) stops the run
   before it starts, unless listed under ``ignore``; an unstable run
   (non-finite values, a monitored contact penetration beyond its limit,
   an integrator failure) stops with the time and the element at fault.

Outputs (:func:`write_simulation`), ``<name>`` the settings' name:

* ``<name>_states.sto``: ``/jointset/<joint>/<coordinate>/value`` and
  ``/speed`` (rad, m, rad/s, m/s; inDegrees=no), as OpenSim's Manager
  writes its states table;
* ``<name>_generalized_forces.sto``: the applied generalized force on each
  coordinate (``<coordinate>_moment`` N·m or ``<coordinate>_force`` N, as
  OpenSim's ID names them) and, for locked and prescribed coordinates, the
  force holding them (``..._constraint``);
* ``<name>_forces.sto``: every labelled force-element output (contact forces
  per element, ...), when there are any;
* ``<name>_joint_reactions.sto``: OpenSim's JointReaction columns (on the
  child, in ground: force N, moment N·m at the joint's child frame origin,
  and that point, m);
* ``<name>_energy.sto``: kinetic, gravitational potential and total energy, J;
* ``<name>_simulation.png``: the figure (:func:`footms.plots.simulate.plot_simulation`).

YAML (``simulate:`` section; rotational values in degrees unless
``initial.in_degrees: false``)::

    simulate:
      name: drop                 # output file prefix (default: the model's name)
      time_range: [0.0, 0.5]     # s
      report_interval: 0.001     # s
      gravity_scale: 1.0
      integrator: cvodes         # cvodes | idas | collocation
      accuracy: 1.0e-8           # relative and absolute tolerance
      max_step: null             # s, optional bound on the internal step
      initial:
        in_degrees: true
        coordinates: {knee_angle_r: -5.0, pelvis_ty: 1.0}   # deg or m
        speeds: {pelvis_ty: -1.2}                           # deg/s or m/s
        motion: ik.mot           # optional: take the state from this IK frame
        time: 0.20               # its time, s (default time_range[0])
        speeds_from_motion: true # else speeds are zero unless given
      locked: [hip_flexion_l]    # held at their initial value
      prescribed:
        motion: ik.mot           # coordinates driven by this motion
        coordinates: [knee_angle_l]
      ignore: []                 # components left out knowingly
      max_penetration: 1.0       # contact penetration that stops the run (fraction of radius)
      compile: null              # native code: true / false; null = footms' default ($FOOTMS_NATIVE auto:
                                 # small models compiled once and cached, large ones in CasADi's VM)
      joint_reactions: true      # OpenSim JointReaction loads of all joints (or a list of joints)
      figure: true
"""
from __future__ import annotations

import difflib
import math
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Optional, Sequence

import numpy as np

from footms.engine.forward import INTEGRATORS, AppliedForces, ForwardDynamics, ForwardResult
from footms.io.errors import FootmsInputError
from footms.io.setup_xml import read_yaml_section
from footms.io.storage import Table, read_storage, write_sto
from footms.model import Model, NaturalCubicSpline

from footms.analyses.inverse_dynamics import generalized_force_labels, motion_in_degrees
from footms.analyses.signal import NaturalSpline
from footms.plots.simulate import plot_simulation

__all__ = [
    "SimulateSettings",
    "SimulationResult",
    "simulate",
    "settings_from_mapping",
    "read_simulate_config",
    "write_simulation",
    "run_simulate_files",
    "state_labels",
    "SIMULATE_KEYS",
]

#: Keys of the ``simulate:`` YAML section.
SIMULATE_KEYS = ("name", "time_range", "report_interval", "gravity_scale", "integrator",
                 "accuracy", "max_step", "max_steps", "steps_per_output", "collocation_degree",
                 "initial", "locked", "prescribed", "ignore", "max_penetration", "compile",
                 "joint_reactions", "figure")
_INITIAL_KEYS = ("in_degrees", "coordinates", "speeds", "motion", "time", "speeds_from_motion")
_PRESCRIBED_KEYS = ("motion", "coordinates")


@dataclass
class SimulateSettings:
    """Settings of one forward simulation (plain data, SI units).

    Attributes
    ----------
    time_range : (float, float)
        Start and end time, s.
    report_interval : float
        Reporting step, s (the integrators choose their own internal steps).
    gravity_scale : float
        Factor on the model's gravity.
    integrator : str
        ``'cvodes'``, ``'idas'`` or ``'collocation'`` (see :mod:`footms.engine.forward`).
    accuracy : float
        Integrator tolerance (relative and absolute), as OpenSim's
        ``Manager.setIntegratorAccuracy``.
    initial_coordinates, initial_speeds : dict of str to float
        Initial values and speeds; others keep the model defaults (or come
        from ``initial_motion``). SI (rad, m, rad/s, m/s) unless
        ``initial_in_degrees``.
    initial_in_degrees : bool
        Rotational entries of ``initial_coordinates`` / ``initial_speeds``
        are in degrees (deg/s); the YAML ``initial.in_degrees`` (default true).
    initial_motion : Path or None
        IK .mot (or states .sto) whose frame at ``initial_time`` sets the
        initial coordinates its columns name.
    initial_time : float or None
        Time of that frame, s (``None``: ``time_range[0]``).
    speeds_from_motion : bool
        Initial speeds from the motion's spline derivative (else zero).
    locked : list of str
        Coordinates held at their initial value.
    prescribed_motion : Path or None
        Motion whose columns prescribe ``prescribed_coordinates``.
    prescribed_coordinates : list of str
    ignore : list of str
        Model components left out knowingly.
    name : str or None
        Output prefix (``None``: the model's name).
    figure : bool
        Write the figure.
    max_step : float or None
        Bound on the internal step, s.
    max_penetration : float
        A contact sinking deeper than this fraction of its sphere radius
        (ellipsoid extent) stops the run as unstable.
    compile : bool or None
        Compile the equations of motion to native code (cached on disk);
        None: footms' default (:class:`footms.engine.forward.ForwardDynamics`).
    joint_reactions : bool or list of str
        Report the joint reaction loads of all joints (True), the named
        joints, or none (False).
    options : dict
        Further integrator options (``max_steps``, ``steps_per_output``,
        ``collocation_degree``).
    source : Path or None
        Config file the settings came from.
    """

    time_range: tuple[float, float] = (0.0, 0.5)
    report_interval: float = 0.001
    gravity_scale: float = 1.0
    integrator: str = "cvodes"
    accuracy: float = 1e-8
    initial_coordinates: dict[str, float] = field(default_factory=dict)
    initial_speeds: dict[str, float] = field(default_factory=dict)
    initial_in_degrees: bool = False
    initial_motion: Optional[Path] = None
    initial_time: Optional[float] = None
    speeds_from_motion: bool = True
    locked: list[str] = field(default_factory=list)
    prescribed_motion: Optional[Path] = None
    prescribed_coordinates: list[str] = field(default_factory=list)
    ignore: list[str] = field(default_factory=list)
    name: Optional[str] = None
    figure: bool = True
    max_step: Optional[float] = None
    max_penetration: float = 1.0
    compile: Optional[bool] = None
    joint_reactions: bool | list[str] = True
    options: dict[str, Any] = field(default_factory=dict)
    source: Optional[Path] = None


@dataclass
class SimulationResult:
    """A forward simulation of a model, ready to write.

    Attributes
    ----------
    model_name : str
    name : str
        Output prefix.
    forward : ForwardResult
        Per reporting time: states (N, nq), accelerations, applied and
        constraint generalized forces, element outputs, energies.
    joints : list of str
        Joint of each coordinate (for the state labels), in coordinate order.
    motion_types : list of str
        ``'rotational'``, ``'translational'`` or ``'coupled'`` per coordinate.
    force_labels : list of str
        ``<coordinate>_moment`` / ``_force`` per coordinate.
    settings : SimulateSettings
    """

    model_name: str
    name: str
    forward: ForwardResult
    joints: list[str]
    motion_types: list[str]
    force_labels: list[str]
    settings: SimulateSettings

    @property
    def time(self) -> np.ndarray:
        """(N,) reporting times, s."""
        return self.forward.time

    def states_table(self) -> Table:
        """OpenSim states table: ``/jointset/<joint>/<coord>/value`` and ``/speed`` (SI)."""
        f = self.forward
        cols, data = ["time"], [f.time]
        for j, c, i in zip(self.joints, f.coordinate_names, range(len(f.coordinate_names))):
            cols += [f"/jointset/{j}/{c}/value", f"/jointset/{j}/{c}/speed"]
            data += [f.q[:, i], f.u[:, i]]
        return Table(cols, np.column_stack(data), name=f"{self.name}_states", in_degrees=False)

    def generalized_forces_table(self) -> Table:
        """Applied generalized force per coordinate, and the holding force of locked/prescribed ones."""
        f = self.forward
        cols, data = ["time"], [f.time]
        for lab, i in zip(self.force_labels, range(len(f.coordinate_names))):
            cols.append(lab)
            data.append(f.tau_applied[:, i])
        held = set(f.locked) | set(f.prescribed)
        for lab, c, i in zip(self.force_labels, f.coordinate_names, range(len(f.coordinate_names))):
            if c in held:
                cols.append(f"{lab}_constraint")
                data.append(f.tau_constraint[:, i])
        return Table(cols, np.column_stack(data), name=f"{self.name}_generalized_forces",
                     in_degrees=False)

    def forces_table(self) -> Optional[Table]:
        """Every labelled force-element output (e.g. contact force per element), or None."""
        f = self.forward
        if not f.outputs:
            return None
        cols = ["time", *f.outputs]
        data = np.column_stack([f.time, *f.outputs.values()])
        return Table(cols, data, name=f"{self.name}_forces", in_degrees=False)

    def joint_reactions_table(self) -> Optional[Table]:
        """OpenSim's JointReaction columns (on the child, in ground), or None."""
        f = self.forward
        if not f.joint_reactions:
            return None
        return Table(["time", *f.joint_reactions],
                     np.column_stack([f.time, *f.joint_reactions.values()]),
                     name=f"{self.name}_joint_reactions", in_degrees=False)

    def energy_table(self) -> Table:
        """Kinetic, gravitational potential and total energy, J."""
        f = self.forward
        return Table(["time", "kinetic_energy", "potential_energy", "total_energy"],
                     np.column_stack([f.time, f.kinetic_energy, f.potential_energy, f.total_energy]),
                     name=f"{self.name}_energy", in_degrees=False)


def state_labels(model: Model) -> list[tuple[str, str]]:
    """(value label, speed label) per coordinate, OpenSim's state variable paths."""
    return [(f"/jointset/{j.name}/{c.name}/value", f"/jointset/{j.name}/{c.name}/speed")
            for j in model.joints for c in j.coordinates]


# ------------------------------------------------------------------ settings
def _fail(where: str, msg: str) -> FootmsInputError:
    return FootmsInputError(f"{where}: {msg}")


def _unknown(keys, known, where: str, section: str) -> None:
    extra = [k for k in keys if k not in known]
    if extra:
        hints = []
        for k in extra:
            close = difflib.get_close_matches(str(k), list(known), n=1)
            hints.append(f"'{k}'" + (f" (did you mean '{close[0]}'?)" if close else ""))
        raise _fail(where, f"unknown key(s) in {section}: {', '.join(hints)}; known keys: "
                    f"{', '.join(known)}")


def _number(value, where: str, key: str, positive: bool = False, allow_none: bool = False):
    if value is None and allow_none:
        return None
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise _fail(where, f"{key} must be a number, got {value!r}") from None
    if not math.isfinite(x) or (positive and x <= 0):
        raise _fail(where, f"{key} must be a {'positive ' if positive else ''}finite number, "
                    f"got {value!r}")
    return x


def _names(value, where: str, key: str) -> list[str]:
    if value is None:
        return []
    if isinstance(value, str):
        return [value]
    if not isinstance(value, Sequence) or not all(isinstance(v, str) for v in value):
        raise _fail(where, f"{key} must be a list of names, got {value!r}")
    return list(value)


def _path(value, base: Path, where: str, key: str) -> Optional[Path]:
    if value is None:
        return None
    p = Path(str(value))
    p = p if p.is_absolute() else (base / p)
    if not p.is_file():
        raise _fail(where, f"{key}: file {p} not found; give a path relative to the config file")
    return p.resolve()


def settings_from_mapping(cfg: Mapping[str, Any], base: str | os.PathLike[str] = ".",
                          where: str = "simulate") -> SimulateSettings:
    """Settings from the ``simulate:`` mapping of a YAML config (see the module docstring).

    Rotational initial values are in degrees (deg/s) unless
    ``initial.in_degrees`` is false; they are kept as given with the unit
    recorded (``initial_in_degrees``) and converted once the model says
    which coordinates are rotational (:func:`simulate`). Relative paths are
    relative to ``base``; ``where`` names the file in error messages.
    """
    base = Path(base)
    if not isinstance(cfg, Mapping):
        raise _fail(where, "the simulate: section must be a mapping")
    _unknown(cfg, SIMULATE_KEYS, where, "simulate")
    s = SimulateSettings()
    tr = cfg.get("time_range", list(s.time_range))
    if not isinstance(tr, Sequence) or isinstance(tr, str) or len(tr) != 2:
        raise _fail(where, f"time_range must be [start, end] in s, got {tr!r}")
    t0 = _number(tr[0], where, "time_range[0]")
    t1 = _number(tr[1], where, "time_range[1]")
    if t1 <= t0:
        raise _fail(where, f"time_range end {t1} must be after its start {t0}")
    s.time_range = (t0, t1)
    s.report_interval = _number(cfg.get("report_interval", s.report_interval), where,
                                "report_interval", positive=True)
    s.gravity_scale = _number(cfg.get("gravity_scale", 1.0), where, "gravity_scale")
    s.integrator = str(cfg.get("integrator", s.integrator))
    if s.integrator not in INTEGRATORS:
        raise _fail(where, f"integrator '{s.integrator}': choose one of {', '.join(INTEGRATORS)}")
    s.accuracy = _number(cfg.get("accuracy", s.accuracy), where, "accuracy", positive=True)
    s.max_step = _number(cfg.get("max_step"), where, "max_step", positive=True, allow_none=True)
    for k in ("max_steps", "steps_per_output", "collocation_degree"):
        if cfg.get(k) is not None:
            v = cfg[k]
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                raise _fail(where, f"{k} must be a positive integer, got {v!r}")
            s.options[k] = v
    ini = cfg.get("initial") or {}
    if not isinstance(ini, Mapping):
        raise _fail(where, "initial must be a mapping")
    _unknown(ini, _INITIAL_KEYS, where, "simulate.initial")
    deg = ini.get("in_degrees", True)
    if not isinstance(deg, bool):
        raise _fail(where, f"initial.in_degrees must be true or false, got {deg!r}")
    for key, dest in (("coordinates", s.initial_coordinates), ("speeds", s.initial_speeds)):
        vals = ini.get(key) or {}
        if not isinstance(vals, Mapping):
            raise _fail(where, f"initial.{key} must map coordinate names to numbers")
        for n, v in vals.items():
            dest[str(n)] = _number(v, where, f"initial.{key}.{n}")
    s.initial_in_degrees = deg
    s.initial_motion = _path(ini.get("motion"), base, where, "initial.motion")
    s.initial_time = _number(ini.get("time"), where, "initial.time", allow_none=True)
    sfm = ini.get("speeds_from_motion", True)
    if not isinstance(sfm, bool):
        raise _fail(where, f"initial.speeds_from_motion must be true or false, got {sfm!r}")
    s.speeds_from_motion = sfm
    s.locked = _names(cfg.get("locked"), where, "locked")
    pr = cfg.get("prescribed") or {}
    if not isinstance(pr, Mapping):
        raise _fail(where, "prescribed must be a mapping with 'motion' and 'coordinates'")
    _unknown(pr, _PRESCRIBED_KEYS, where, "simulate.prescribed")
    s.prescribed_coordinates = _names(pr.get("coordinates"), where, "prescribed.coordinates")
    s.prescribed_motion = _path(pr.get("motion"), base, where, "prescribed.motion")
    if s.prescribed_coordinates and s.prescribed_motion is None:
        raise _fail(where, "prescribed.coordinates given without prescribed.motion; add the "
                    "motion (.mot) whose columns drive them")
    s.ignore = _names(cfg.get("ignore"), where, "ignore")
    if cfg.get("name") is not None:
        s.name = str(cfg["name"])
        if not s.name or any(ch in s.name for ch in "/\\"):
            raise _fail(where, f"name must be a plain file prefix, got {s.name!r}")
    for key in ("figure", "compile"):
        v = cfg.get(key, getattr(s, key))
        if not isinstance(v, bool) and not (key == "compile" and v is None):
            raise _fail(where, f"{key} must be true or false{' (or null)' if key == 'compile' else ''}, got {v!r}")
        setattr(s, key, v)
    s.max_penetration = _number(cfg.get("max_penetration", s.max_penetration), where,
                                "max_penetration", positive=True)
    jr = cfg.get("joint_reactions", True)
    s.joint_reactions = jr if isinstance(jr, bool) else _names(jr, where, "joint_reactions")
    return s


def read_simulate_config(path: str | os.PathLike[str],
                         overrides: Optional[Mapping[str, Any]] = None) -> SimulateSettings:
    """Settings from the ``simulate:`` section of a YAML file (paths relative to it).

    ``overrides`` (e.g. ``{'gravity_scale': 0.4}`` from the command line)
    replace top-level keys of the section before it is checked.
    """
    p, section = read_yaml_section(path, "simulate", "footms.analyses.simulate")
    section = dict(section)
    section.update({k: v for k, v in (overrides or {}).items() if v is not None})
    s = settings_from_mapping(section, base=p.parent, where=str(p))
    s.source = p
    return s


# ------------------------------------------------------------------ motion input
def _motion_columns(table: Table, model: Model) -> dict[str, int]:
    """Coordinate name -> column index: plain names or OpenSim state paths ``/.../<c>/value``."""
    names = set(model.coordinate_names)
    out: dict[str, int] = {}
    for i, lab in enumerate(table.columns):
        if lab in names:
            out.setdefault(lab, i)
            continue
        parts = [p for p in lab.split("/") if p]
        if len(parts) >= 2 and parts[-1] == "value" and parts[-2] in names:
            out.setdefault(parts[-2], i)
    return out


def _motion_si(path: Path, model: Model) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """(time (N,), {coordinate: values (N,) rad or m}) of a coordinates file."""
    table = read_storage(path)
    cols = _motion_columns(table, model)
    if not cols:
        raise FootmsInputError(f"{path}: no column names a coordinate of model '{model.name}'; "
                               "give the IK .mot of this model")
    deg = motion_in_degrees(table)
    t = table.time
    if t.size < 2 or np.any(np.diff(t) <= 0):
        raise FootmsInputError(f"{path}: the time column must increase strictly over at least "
                               "two rows")
    out = {}
    for c, i in cols.items():
        v = table.data[:, i].astype(float)
        if deg and model.coordinate(c).motion_type == "rotational":
            v = np.deg2rad(v)
        out[c] = v
    return t, out


def _resolve_initial(model: Model, s: SimulateSettings) -> tuple[dict, dict, dict]:
    """(coordinates, speeds given, coordinate rates from the motion), SI, by name."""
    deg = s.initial_in_degrees
    q0: dict[str, float] = {}
    u0: dict[str, float] = {}
    rates: dict[str, float] = {}
    where = str(s.source) if s.source else "simulate"
    if s.initial_motion is not None:
        t, cols = _motion_si(s.initial_motion, model)
        at = s.time_range[0] if s.initial_time is None else s.initial_time
        if not (t[0] - 1e-9 <= at <= t[-1] + 1e-9):
            raise FootmsInputError(f"{s.initial_motion}: initial time {at} s is outside the "
                                   f"motion ({t[0]:g}-{t[-1]:g} s); set initial.time")
        names = list(cols)
        spl = NaturalSpline(t, np.column_stack([cols[c] for c in names]), 5)
        vals = np.asarray(spl(np.array([at]), 0)).reshape(-1)
        vels = np.asarray(spl(np.array([at]), 1)).reshape(-1)
        for c, v, w in zip(names, vals, vels):
            q0[c] = float(v)
            if s.speeds_from_motion:
                rates[c] = float(w)
    for key, given, dest, unit in (("coordinates", s.initial_coordinates, q0, ""),
                                   ("speeds", s.initial_speeds, u0, "/s")):
        for c, v in given.items():
            if c not in model.coordinate_names:
                close = difflib.get_close_matches(c, model.coordinate_names, n=1)
                raise FootmsInputError(
                    f"{where}: initial.{key}: '{c}' is not a coordinate of model '{model.name}'"
                    + (f" (did you mean '{close[0]}'?)" if close else ""))
            rot = model.coordinate(c).motion_type == "rotational"
            dest[c] = math.radians(v) if (deg and rot) else float(v)
    return q0, u0, rates


def _prescribed_functions(model: Model, s: SimulateSettings) -> dict[str, NaturalCubicSpline]:
    if not s.prescribed_coordinates:
        return {}
    t, cols = _motion_si(s.prescribed_motion, model)
    t0, t1 = s.time_range
    if t[0] > t0 + 1e-9 or t[-1] < t1 - 1e-9:
        raise FootmsInputError(f"{s.prescribed_motion}: covers {t[0]:g}-{t[-1]:g} s, but the "
                               f"simulation runs {t0:g}-{t1:g} s; shorten time_range or give a "
                               "longer motion")
    # the rows over the simulated span and three more each side keep the spline local
    lo = max(int(np.searchsorted(t, t0, side="right")) - 4, 0)
    hi = min(int(np.searchsorted(t, t1, side="left")) + 4, t.size)
    out = {}
    for c in s.prescribed_coordinates:
        if c not in cols:
            raise FootmsInputError(f"{s.prescribed_motion}: no column for prescribed coordinate "
                                   f"'{c}'")
        out[c] = NaturalCubicSpline(x=tuple(float(v) for v in t[lo:hi]),
                                    y=tuple(float(v) for v in cols[c][lo:hi]), name=f"{c}_motion")
    return out


# ------------------------------------------------------------------ entry point
def simulate(model: Model, settings: SimulateSettings,
             forces: Sequence[AppliedForces] = ()) -> SimulationResult:
    """Forward simulation of ``model`` with ``settings`` (see the module docstring).

    Parameters
    ----------
    model : Model
    settings : SimulateSettings
    forces : sequence of AppliedForces
        Applied generalized forces (force elements, contact) as CasADi
        functions of (q, u, t); components of the model they interpret are
        named in their ``elements``.

    Returns
    -------
    SimulationResult

    Raises
    ------
    FootmsInputError
        Bad settings (unknown coordinates, motions that do not cover the
        span) or model components the simulation does not interpret.
    footms.engine.forward.SimulationError
        The run became unstable (time and element in the message).
    """
    where = str(settings.source) if settings.source else "simulate"
    for c in [*settings.locked, *settings.prescribed_coordinates]:
        if c not in model.coordinate_names:
            close = difflib.get_close_matches(c, model.coordinate_names, n=1)
            raise FootmsInputError(f"{where}: '{c}' is not a coordinate of model '{model.name}'"
                                   + (f" (did you mean '{close[0]}'?)" if close else ""))
    q0, u_given, rates = _resolve_initial(model, settings)
    presc = _prescribed_functions(model, settings)
    if forces and settings.joint_reactions:
        warnings.warn("simulate: no joint reactions with extra generalized forces (they act on no "
                      "body); give the force elements in the model instead", UserWarning, stacklevel=2)
    try:
        fd = ForwardDynamics(model, forces, gravity_scale=settings.gravity_scale,
                             locked=settings.locked, prescribed=presc, ignore=settings.ignore,
                             max_penetration=settings.max_penetration, compile=settings.compile,
                             joint_reactions=settings.joint_reactions if not forces else False)
    except ValueError as e:
        raise FootmsInputError(f"{model.source or model.name}: {e}") from None
    # speeds: the motion's rates as speeds (u = N(q)^-1 qdot: Ball/Free rotations), then the given
    u0 = dict(zip(model.coordinate_names, fd.speeds_from_rates(
        fd.initial_state(q0)[0], fd.initial_state(None, rates)[1]))) if rates else {}
    u0.update(u_given)
    opts = dict(settings.options)
    if settings.max_step is not None:
        opts["max_step_size"] = settings.max_step
    try:
        fwd = fd.simulate(q0, u0, settings.time_range, settings.report_interval,
                          method=settings.integrator, accuracy=settings.accuracy, **opts)
    except ValueError as e:
        raise FootmsInputError(f"{where}: {e}") from None
    joints = [model.joint_of_coordinate(c).name for c in model.coordinate_names]
    return SimulationResult(
        model_name=model.name, name=settings.name or model.name, forward=fwd, joints=joints,
        motion_types=[c.motion_type for c in model.coordinates],
        force_labels=generalized_force_labels(model, model.coordinate_names), settings=settings)


# ------------------------------------------------------------------ output
def write_simulation(result: SimulationResult, out_dir: str | os.PathLike[str]) -> dict[str, Path]:
    """Write the .sto files and the figure of a simulation into ``out_dir``; their paths by kind."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    n = result.name
    paths = {"states": write_sto(out / f"{n}_states.sto", result.states_table()),
             "generalized_forces": write_sto(out / f"{n}_generalized_forces.sto",
                                             result.generalized_forces_table())}
    ft = result.forces_table()
    if ft is not None:
        paths["forces"] = write_sto(out / f"{n}_forces.sto", ft)
    jt = result.joint_reactions_table()
    if jt is not None:
        paths["joint_reactions"] = write_sto(out / f"{n}_joint_reactions.sto", jt)
    paths["energy"] = write_sto(out / f"{n}_energy.sto", result.energy_table())
    if result.settings.figure:
        f = result.forward
        coords, torques = {}, {}
        for i, c in enumerate(f.coordinate_names):
            if c in f.locked:
                continue
            rot = result.motion_types[i] == "rotational"
            coords[f"{c} ({'deg' if rot else 'm'})"] = np.rad2deg(f.q[:, i]) if rot else f.q[:, i]
            if np.any(f.tau_applied[:, i]):
                torques[result.force_labels[i]] = f.tau_applied[:, i]
        paths["figure"] = plot_simulation(
            f.time, coords, torques, out / f"{n}_simulation.png", forces=f.outputs,
            energy={"kinetic": f.kinetic_energy, "potential": f.potential_energy,
                    "total": f.total_energy},
            coordinate_unit="deg or m",
            title=f"{result.model_name}: forward simulation, gravity x {result.settings.gravity_scale:g}")
    return paths


def run_simulate_files(model: Model, config_file: str | os.PathLike[str],
                       out_dir: str | os.PathLike[str], forces: Sequence[AppliedForces] = (),
                       overrides: Optional[Mapping[str, Any]] = None
                       ) -> tuple[SimulationResult, dict[str, Path]]:
    """Read the config, simulate, write the outputs (``footms simulate``); nothing is written on failure."""
    settings = read_simulate_config(config_file, overrides)
    result = simulate(model, settings, forces)
    return result, write_simulation(result, out_dir)
