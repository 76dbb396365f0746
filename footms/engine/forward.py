"""Forward dynamics of a footms model: integrate the equations of motion over time.

The state is ``(q, u)``: coordinates (rad, m) and speeds (rad/s, m/s);
``qdot = N(q) u`` (``u = qdot`` except for Ball/Free joints, whose
rotational speeds are angular velocities in the parent frame, as OpenSim's). The equations of motion come
from :class:`~footms.engine.dynamics.Dynamics` (the same CasADi graph as the
kinematics)::

    M(q) udot = tau_applied(q, u, t) - (C(q, u) u + G(q))

Coordinates split into *free* ones (integrated), *locked* ones (held at their
initial value, zero speed, as OpenSim's ``Coordinate.locked``) and
*prescribed* ones (``q_c(t)`` a function of time, as OpenSim's
``prescribed_function``). With ``f`` the free and ``c`` the other indices::

    M_ff(q) udot_f = tau_f - bias_f - M_fc(q) udot_c(t)

and the generalized forces that hold the locked/prescribed coordinates
(OpenSim's constraint/motion forces) are
``tau_c = M_cf udot_f + M_cc udot_c + bias_c - tau_applied_c``.

Applied forces (force elements, contact) plug in as :class:`AppliedForces`:
one CasADi function of ``(q, u, t)`` whose first output is the generalized
force ``tau`` (nq) and whose further outputs are reported per time step
(e.g. contact forces per element). :class:`Monitor` entries on those outputs
stop a run whose value leaves its limit (e.g. a contact penetration blowing
up), with the time and the element at fault.

Integrators (CasADi's ``integrator``), all fit for stiff contact:

* ``cvodes`` (default): SUNDIALS CVODES, variable-order variable-step BDF
  with Newton iterations on the explicit ODE ``udot = M_ff^-1 (...)``;
* ``idas``: SUNDIALS IDAS on the semi-explicit DAE with the free
  accelerations as algebraic unknowns, ``ID(q, u, udot)_f = tau_f``, so no
  mass-matrix inverse is ever formed;
* ``collocation``: fixed-step implicit Radau IIA collocation (order 2d-1
  with d = ``collocation_degree``) on the same DAE, ``steps_per_output``
  finite elements per reporting interval;
* ``adams``: CVODES' variable-order Adams-Moulton with functional
  (fixed-point) iteration: no Jacobian at all, the fastest for non-stiff
  runs (no contact, no stiff springs); a stiff run makes it take tiny steps
  and fail, which stops it with the time.

``accuracy`` is both the relative and the absolute tolerance of the
variable-step methods (what OpenSim's ``Manager.setIntegratorAccuracy``
sets for its error-controlled integrators).

Units: SI throughout (s, rad, m, rad/s, m/s, N·m, N, J).
"""
from __future__ import annotations

import math
import time as _time
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from typing import Mapping, Optional, Sequence

import casadi as ca
import numpy as np

from footms.model import Model, UninterpretedComponentError, check_interpreted

from footms.engine.compile import compile_function, native_mode
from footms.engine.contact import ContactKinematics, contact_pairs, ellipsoid_cap
from footms.engine.dynamics import Dynamics, inertia_matrix
from footms.engine.forces import ForceSet
from footms.engine.functions import function_expr
from footms.engine.joint_reaction import JointReactions
from footms.engine.kinematic_model import KinematicModel
from footms.model.forces import (COORDINATE_FORCES, CONTACT_FORCES, ContactHalfSpace,
                                 EllipsoidContact, HuntCrossleyForce, SmoothSphereHalfSpaceForce,
                                 element_coordinate)

__all__ = [
    "AppliedForces",
    "Monitor",
    "ForwardDynamics",
    "ForwardResult",
    "SimulationError",
    "element_forces",
    "INTEGRATORS",
    "INERT_FORCE_TYPES",
]

#: Integrator names accepted by :meth:`ForwardDynamics.simulate`.
INTEGRATORS = ("cvodes", "idas", "collocation", "adams")

#: ForceSet component types that apply no force in a forward simulation
#: without a controller: an actuator's control is then 0 (OpenSim's default
#: control), so its force ``control * optimal_force`` is 0.
INERT_FORCE_TYPES = ("CoordinateActuator", "PointActuator", "TorqueActuator",
                     "ActivationCoordinateActuator")

#: Internal steps allowed per reporting interval (cvodes, idas).
MAX_STEPS = 20000
#: Smallest internal step, s: a run that needs smaller steps is blowing up.
MIN_STEP = 1e-12

#: Size (CasADi operations) above which compiling the equations of motion is slow.
LARGE_COMPILE = 150_000

class SimulationError(RuntimeError):
    """A forward simulation stopped: unstable, non-finite, or the integrator failed.

    Attributes
    ----------
    time : float
        Time (s) of the fault: the first reporting time at which a value is
        out of bounds or not finite, or the start of the reporting interval
        the integrator could not cross.
    element : str
        The force element, output or state at fault (``''`` if unknown).
    partial : ForwardResult or None
        The run up to the last good reporting time (for diagnosis only).
    """

    def __init__(self, message: str, time: float, element: str = "",
                 partial: Optional["ForwardResult"] = None):
        super().__init__(message)
        self.time = float(time)
        self.element = element
        self.partial = partial


@dataclass(frozen=True)
class Monitor:
    """A bound on one reported value; leaving it stops the simulation.

    Attributes
    ----------
    output : str
        Name of an output of the :class:`AppliedForces` function.
    index : int
        Row of that output (0 for a scalar).
    upper : float
        The value must stay ``<= upper`` (e.g. a contact penetration, m).
    element : str
        The model component the value belongs to (named in the error).
    quantity : str
        What the value is, with its unit, e.g. ``'penetration (m)'``.
    """

    output: str
    index: int
    upper: float
    element: str
    quantity: str = "value"


@dataclass(frozen=True)
class AppliedForces:
    """Generalized forces applied to a model, as one CasADi function of (q, u, t).

    Attributes
    ----------
    function : casadi.Function
        Inputs ``(q (nq,), u (nq,), t (1,))`` in the model's coordinate
        order (rad, m; rad/s, m/s; s). Output 0 is ``tau`` (nq,), the
        generalized force on each coordinate (N·m rotational, N
        translational). Every further output is a dense column vector
        reported per time step.
    labels : mapping of str to sequence of str
        Column labels of each further output (output name -> one label per
        row), e.g. ``{'contact': ['heel.force.X', ...]}``. Outputs without
        labels are labelled ``<output>.<row>``.
    elements : sequence of str
        Names of the model's ForceSet components this function interprets
        (so that the model check knows they are accounted for).
    monitors : sequence of Monitor
        Bounds that stop an unstable run.
    """

    function: ca.Function
    labels: Mapping[str, Sequence[str]] = field(default_factory=dict)
    elements: Sequence[str] = ()
    monitors: Sequence[Monitor] = ()


@dataclass
class ForwardResult:
    """A forward simulation, per reporting time.

    Attributes
    ----------
    time : (N,) float, s
    coordinate_names : list of str, the model's coordinate order (nq)
    q : (N, nq) float, rad or m
    u : (N, nq) float, rad/s or m/s
    udot : (N, nq) float, rad/s^2 or m/s^2
    tau_applied : (N, nq) float, N·m or N
        Sum of the applied generalized forces (all :class:`AppliedForces`).
    tau_constraint : (N, nq) float, N·m or N
        Generalized force holding each locked or prescribed coordinate on
        its motion (0 for free coordinates).
    outputs : dict of str to (N,) float
        Every labelled output of the applied forces.
    joint_reactions : dict of str to (N,) float
        OpenSim's JointReaction columns ``<joint>_on_<child>_in_ground_fx``
        ... ``_mz`` (N, N·m: the load the parent applies to the child at the
        joint's child frame origin, ground frame) and ``_px`` ... ``_pz``
        (that origin, m), when requested.
    kinetic_energy, potential_energy : (N,) float, J
        ``u^T M u / 2`` and the gravitational potential ``-sum m g . c``
        (the ground origin as reference; spring energies not included).
    free, locked, prescribed, dependent : list of str
        How each coordinate was treated (dependent: driven by a
        CoordinateCouplerConstraint from its independent coordinates).
    integrator : str
    accuracy : float
    gravity : (3,) float, m/s^2 (after ``gravity_scale``)
    seconds : float
        Wall time of the integration itself, s.
    cpu_seconds : float
        CPU time of the integration itself, s.
    build_seconds : float
        Wall time to build the integrator (0 when reused), s.
    stats : dict
        The integrator's statistics (steps, function evaluations, ...).
    """

    time: np.ndarray
    coordinate_names: list[str]
    q: np.ndarray
    u: np.ndarray
    udot: np.ndarray
    tau_applied: np.ndarray
    tau_constraint: np.ndarray
    outputs: dict[str, np.ndarray]
    kinetic_energy: np.ndarray
    potential_energy: np.ndarray
    free: list[str]
    locked: list[str]
    prescribed: list[str]
    integrator: str
    accuracy: float
    gravity: np.ndarray
    seconds: float = 0.0
    cpu_seconds: float = 0.0
    build_seconds: float = 0.0
    stats: dict = field(default_factory=dict)
    joint_reactions: dict[str, np.ndarray] = field(default_factory=dict)
    dependent: list[str] = field(default_factory=list)

    @property
    def total_energy(self) -> np.ndarray:
        """(N,) kinetic plus gravitational potential energy, J."""
        return self.kinetic_energy + self.potential_energy

    def coordinate(self, name: str) -> np.ndarray:
        """(N,) values of coordinate ``name`` (rad or m)."""
        return self.q[:, self.coordinate_names.index(name)]

    def speed(self, name: str) -> np.ndarray:
        """(N,) speeds of coordinate ``name`` (rad/s or m/s)."""
        return self.u[:, self.coordinate_names.index(name)]

    def truncated(self, n: int) -> "ForwardResult":
        """The first ``n`` reporting times of this result."""
        sl = slice(0, n)
        return ForwardResult(
            time=self.time[sl], coordinate_names=self.coordinate_names, q=self.q[sl],
            u=self.u[sl], udot=self.udot[sl], tau_applied=self.tau_applied[sl],
            tau_constraint=self.tau_constraint[sl],
            outputs={k: v[sl] for k, v in self.outputs.items()},
            kinetic_energy=self.kinetic_energy[sl], potential_energy=self.potential_energy[sl],
            free=self.free, locked=self.locked, prescribed=self.prescribed,
            integrator=self.integrator, accuracy=self.accuracy, gravity=self.gravity,
            seconds=self.seconds, cpu_seconds=self.cpu_seconds, build_seconds=self.build_seconds,
            stats=dict(self.stats), joint_reactions={k: v[sl] for k, v in self.joint_reactions.items()},
            dependent=list(self.dependent))


def _contact_depths(el, geometry: dict, kin: ContactKinematics) -> list[tuple[str, ca.SX]]:
    """(label, penetration as a fraction of the geometry's reach) of each contact of ``el``.

    A sphere's fraction is its penetration over its radius, an ellipsoid's
    the depth of its deepest point over its extent along the plane normal:
    1 means the centre has reached the plane.
    """
    out = []
    if isinstance(el, HuntCrossleyForce):
        flat = [g for cp in el.contact_parameters for g in cp.geometry]
        for i, j in contact_pairs(el, geometry):
            g1, g2 = geometry[flat[i]], geometry[flat[j]]
            R1, o1 = kin.frame(g1)
            R2, o2 = kin.frame(g2)
            if isinstance(g1, ContactHalfSpace):
                depth = float(g2.radius) + (R1.T @ (o2 - o1))[0]
                out.append((f"{el.name}.{g2.name}.penetration", depth / float(g2.radius)))
            else:  # sphere on sphere
                r = min(float(g1.radius), float(g2.radius))
                depth = float(g1.radius) + float(g2.radius) - ca.norm_2(o2 - o1)
                out.append((f"{el.name}.{g1.name}.{g2.name}.penetration", depth / r))
    elif isinstance(el, SmoothSphereHalfSpaceForce):
        sph, hs = geometry[el.sphere], geometry[el.half_space]
        _, os_ = kin.frame(sph)
        Rh, oh = kin.frame(hs)
        depth = ca.dot(os_ - oh, Rh[:, 0]) + float(sph.radius)
        out.append((f"{el.name}.{sph.name}.penetration", depth / float(sph.radius)))
    elif isinstance(el, EllipsoidContact):
        ell, hs = geometry[el.ellipsoid], geometry[el.half_space]
        Re, oe = kin.frame(ell)
        Rh, oh = kin.frame(hs)
        normal = -Rh[:, 0]
        _, _, depth = ellipsoid_cap(ell.radii, Re, oe, oh, normal)
        M = Re @ ca.DM(np.diag(np.asarray(ell.radii, dtype=float) ** 2)) @ Re.T
        reach = ca.sqrt(ca.dot(normal, M @ normal))
        out.append((f"{el.name}.{ell.name}.penetration", depth / reach))
    return out


def element_forces(km: KinematicModel, ignore: Sequence[str] = (),
                   max_penetration: float = 1.0) -> Optional[AppliedForces]:
    """The model's force elements (``model.forces``) as :class:`AppliedForces`, or None.

    Parameters
    ----------
    km : KinematicModel
        The model's symbolic kinematics (shared with the dynamics).
    ignore : sequence of str
        Element names to leave out.
    max_penetration : float
        Monitor bound on each contact's penetration, as a fraction of the
        sphere radius (of the ellipsoid's extent along the plane normal):
        a run whose contact sinks deeper stops (the contact has blown up).

    Returns
    -------
    AppliedForces or None
        ``tau`` from :class:`footms.engine.forces.ForceSet`; outputs
        ``coordinate`` (each coordinate element's generalized force,
        labelled with its name, N·m or N), ``contact`` (OpenSim's record of
        each contact element with its ForceReporter labels, e.g.
        ``<element>.<body>.force.X/Y/Z`` (N) and ``.torque.X/Y/Z`` (N·m,
        about the body origin), ground frame: see
        :meth:`footms.engine.forces.ForceSet.record_labels`)
        and ``penetration`` (per contact, as a fraction; monitored). None
        when the model has no applied elements.
    """
    u = ca.SX.sym("u", km.nq)
    fs = ForceSet(km, qd=u, exclude=list(ignore))
    if not fs.elements:
        return None
    t = ca.SX.sym("t")
    coord_rows, coord_labels = [], []
    rec_rows, rec_labels = [], []
    pen_rows, pen_labels, monitors = [], [], []
    kin = ContactKinematics(pose=lambda b: km.poses[b], station_velocity=fs.station_velocity)
    for el in fs.elements:
        if isinstance(el, COORDINATE_FORCES) and element_coordinate(el) is not None:
            coord_rows.append(fs.coordinate_force(el))
            coord_labels.append(el.name)
        if isinstance(el, CONTACT_FORCES):
            rec_rows.append(fs.body_force_record(el)[1])
            rec_labels += fs.record_labels(el)
            for lab, expr in _contact_depths(el, fs.geometry, kin):
                monitors.append(Monitor("penetration", len(pen_rows), float(max_penetration),
                                        el.name, f"penetration of {lab.split('.')[1]} (fraction of "
                                        "its radius)"))
                pen_rows.append(expr)
                pen_labels.append(lab)
    outs, names, labels = [fs.tau_expr], ["tau"], {}
    for name, rows, labs in (("coordinate", coord_rows, coord_labels), ("contact", rec_rows, rec_labels),
                             ("penetration", pen_rows, pen_labels)):
        if rows:
            outs.append(ca.vertcat(*rows))
            names.append(name)
            labels[name] = labs
    f = ca.Function("force_elements", [km.q, u, t], outs, ["q", "u", "t"], names)
    return AppliedForces(f, labels=labels, elements=tuple(e.name for e in fs.elements),
                         monitors=tuple(monitors))


def _check_model(model: Model, elements: set[str], ignore: set[str]) -> None:
    """Refuse components that would change the motion and that nothing interprets.

    The engine's rule (:func:`footms.model.check_interpreted` for the
    quantity ``'forward'``) on what the reader kept uninterpreted, with what
    forward dynamics knows besides: components another applied force
    interprets (``elements``), components that apply nothing (a force with
    ``appliesForce`` false, a constraint or controller not enforced /
    enabled, an actuator without a controller: its control is 0) and the
    model's muscles (model data that footms does not simulate). Enforced
    CoordinateCouplerConstraints are simulated (dependent coordinates follow
    their couplers).

    Raises
    ------
    footms.model.UninterpretedComponentError
        (a ValueError) naming each component, its path and the fix.
    """
    skip = set(ignore) | set(elements) | set(getattr(model, "ignored_components", ()) or ())
    for key in ("ForceSet", "ConstraintSet", "ControllerSet"):
        for text in model.other_xml.get(key, []):
            el = ET.fromstring(text)
            off = ((el.findtext("appliesForce") or "true") if key == "ForceSet" else
                   (el.findtext("isEnforced") or el.findtext("enabled") or "true"))
            if off.strip().lower() == "false":
                skip.add(el.get("name", ""))
    has_controller = any(n not in skip for n in _set_names(model, "ControllerSet"))
    inert = () if has_controller else INERT_FORCE_TYPES
    all_muscles = any(i.lower() == "muscles" for i in skip)
    muscles = [m for m in model.muscles.values()
               if m.applies_force and m.name not in skip and not all_muscles]
    try:
        check_interpreted(model, "forward", ignore=skip, interpreted_kinds=inert,
                          command="forward dynamics")
    except UninterpretedComponentError as e:
        if not muscles:
            raise
        raise UninterpretedComponentError(f"{e}\n{_muscle_text(model, muscles)}", e.components,
                                          e.quantity) from None
    if muscles:
        raise UninterpretedComponentError(_muscle_text(model, muscles), [], "forward")


def _set_names(model: Model, key: str) -> list[str]:
    return [ET.fromstring(t).get("name", "") for t in model.other_xml.get(key, [])]


def _muscle_text(model: Model, muscles) -> str:
    shown = ", ".join(f"'{m.name}' ({m.type})" for m in muscles[:8])
    more = f" and {len(muscles) - 8} more" if len(muscles) > 8 else ""
    return (f"model '{model.name}': forward dynamics does not simulate muscles (activation and "
            f"fibre dynamics): {shown}{more}. Fix: remove them, set appliesForce false, or list "
            "them (or 'muscles' for all) under 'ignore' / --ignore-component to simulate without "
            "them knowingly")


class ForwardDynamics:
    """Forward dynamics of a model with applied forces, locks and prescribed motion.

    Parameters
    ----------
    model : Model or KinematicModel or Dynamics
        The model (a Dynamics or KinematicModel shares its expressions).
    forces : sequence of AppliedForces
        Applied generalized forces besides the model's own elements. Their
        ``elements`` mark model components as interpreted.
    gravity_scale : float
        Factor on the model's gravity vector (seed 004 studies 1.0 to 0.2);
        :meth:`simulate` can override it per run (gravity is a parameter of
        the integrator, not a constant in it).
    locked : sequence of str
        Coordinates held at their initial value with zero speed, in addition
        to those the model marks ``locked``.
    prescribed : mapping of str to footms Function
        Coordinates whose value is the given function of time (s -> rad or
        m; the function must be twice differentiable), in addition to those
        the model prescribes (``prescribed`` with a ``prescribed_function``).
    ignore : sequence of str
        Model components (forces, muscles, constraints, controllers) to leave
        out knowingly, by name (``muscles``: every muscle, as OpenSim's
        ``forces_to_exclude``); any other component that changes the motion
        and that is not interpreted stops the constructor. (footms does not
        simulate muscles: their passive forces and activation dynamics are
        left out.)
    model_forces : bool
        Apply the model's own force elements (``model.forces``: coordinate
        limits, springs, bushings, contact, ... see :func:`element_forces`).
    max_penetration : float
        Monitor bound on contact penetration (fraction of the sphere radius).
    compile : bool, optional
        Compile the equations of motion and their Jacobian to native code
        (C, gcc, cached on disk by :func:`footms.engine.compile.compile_function`:
        a model compiles once, later runs load the library). Same numbers as
        CasADi's virtual machine, several times faster; falls back to it
        with a warning when there is no C compiler. None (default): footms'
        native-code setting (``$FOOTMS_NATIVE``, :func:`footms.engine.compile.native_mode`):
        ``auto`` compiles (once, then from the cache) equations of motion of
        up to ``LARGE_COMPILE`` operations with their Jacobian (seconds of
        the compiler; larger ones, e.g. a foot-leg model with contact, take
        minutes and stay in the virtual machine), ``sync`` compiles any,
        ``off`` none; without a compiler the virtual machine runs (a notice).
    compile_flags : sequence of str
        Compiler flags (``-O1``: big generated functions compile in seconds
        at -O1, in minutes at -O2 for little gain).
    joint_reactions : bool or sequence of str
        Report OpenSim's JointReaction loads (on the child, in ground) of all
        joints (True) or of the named ones, from the simulated states and
        accelerations (:class:`footms.engine.joint_reaction.JointReactions`
        with the model's force elements). Not with extra ``forces``: they
        are generalized forces and act on no body.

    Raises
    ------
    ValueError
        Unknown coordinate names, a coordinate both locked and prescribed,
        or model components forward dynamics does not interpret.
    """

    def __init__(self, model, forces: Sequence[AppliedForces] = (), *, gravity_scale: float = 1.0,
                 locked: Sequence[str] = (), prescribed: Optional[Mapping[str, object]] = None,
                 ignore: Sequence[str] = (), model_forces: bool = True,
                 max_penetration: float = 1.0, compile: Optional[bool] = None,
                 compile_flags: Sequence[str] = ("-O1",),
                 joint_reactions: bool | Sequence[str] = False):
        if isinstance(model, Dynamics):
            km, base = model.km, model
        elif isinstance(model, KinematicModel):
            km, base = model, None
        else:
            km, base = KinematicModel(model), None
        self.km = km
        self.model: Model = km.model
        self.coordinate_names: list[str] = list(km.coordinate_names)
        self.nq = km.nq
        self.gravity_scale = _finite(gravity_scale, "gravity_scale")
        # gravity enters as a parameter (see _gravity_function): the dynamics without it
        if base is not None and not np.any(base.gravity):
            self.dynamics = base
        else:
            self.dynamics = Dynamics(km, gravity=np.zeros(3))
        self.forces: list[AppliedForces] = list(forces)
        if joint_reactions and self.forces:
            raise ValueError("joint reactions need the applied loads on the bodies: give the force "
                             "elements in the model (model.forces), not as extra generalized forces")
        if joint_reactions is True:
            self.reaction_joints = [j.name for j in self.model.joints]
        elif joint_reactions:
            self.reaction_joints = [self.model.joint(n).name for n in joint_reactions]
        else:
            self.reaction_joints = []
        self._ignore = list(ignore)
        self._reactions: dict = {}
        if model_forces and getattr(self.model, "forces", None):
            own = element_forces(km, ignore, max_penetration)
            if own is not None:
                self.forces.insert(0, own)
        for af in self.forces:
            f = af.function
            if f.n_in() != 3 or f.size1_in(0) != self.nq or f.size1_in(1) != self.nq or f.numel_in(2) != 1:
                raise ValueError(
                    f"applied forces '{f.name()}': expected inputs (q ({self.nq}), u ({self.nq}), "
                    f"t (1)), got {[f.size_in(i) for i in range(f.n_in())]}")
            if f.numel_out(0) != self.nq:
                raise ValueError(f"applied forces '{f.name()}': output 0 must be tau ({self.nq}), "
                                 f"got {f.size_out(0)}")
        elements = {e for af in self.forces for e in af.elements}
        _check_model(self.model, elements, set(ignore))
        self._split_coordinates(locked, prescribed or {})
        self.compile = None if compile is None else bool(compile)
        self.compile_flags = tuple(compile_flags)
        self._build_expressions()
        self._integrators: dict = {}
        self._compiled: dict = {}

    def _split_coordinates(self, locked: Sequence[str], prescribed: Mapping[str, object]) -> None:
        names = set(self.coordinate_names)
        presc: dict = {}
        lock: list[str] = []
        for c in self.model.coordinates:
            if c.prescribed and c.prescribed_function is not None:
                presc[c.name] = c.prescribed_function
            elif c.locked:
                lock.append(c.name)
        for n in locked:
            if n not in names:
                raise ValueError(f"locked coordinate '{n}' is not in model '{self.model.name}'; "
                                 f"coordinates: {', '.join(self.coordinate_names)}")
            if n not in lock:
                lock.append(n)
        for n, fun in prescribed.items():
            if n not in names:
                raise ValueError(f"prescribed coordinate '{n}' is not in model '{self.model.name}'; "
                                 f"coordinates: {', '.join(self.coordinate_names)}")
            presc[n] = fun
        both = [n for n in lock if n in presc]
        if both:
            raise ValueError(f"coordinate(s) {', '.join(both)} both locked and prescribed; "
                             "choose one")
        if getattr(self.km, "N", None) is not None:
            # Ball/Free rotations: speeds are angular velocity components (qdot = N(q) u), so a
            # rotation is only held with the others of its joint (u = 0 for all three)
            for j in self.model.joints:
                if j.type not in ("BallJoint", "FreeJoint"):
                    continue
                rot = [c.name for c in j.coordinates[:3]]
                if any(n in presc for n in rot):
                    raise ValueError(f"joint '{j.name}' ({j.type}): its rotations cannot be "
                                     "prescribed (their speeds are angular velocities); lock them "
                                     "or leave them free")
                held = [n for n in rot if n in lock]
                if held and len(held) != len(rot):
                    raise ValueError(f"joint '{j.name}' ({j.type}): lock all of {', '.join(rot)} "
                                     f"or none (locked: {', '.join(held)})")
        # coupler-driven coordinates follow their independent ones (OpenSim enforces
        # CoordinateCouplerConstraints); they are neither integrated nor held
        dep = set(getattr(self.km, "dependent_names", ()) or ())
        for c in getattr(self.model, "constraints", None) or []:
            if not getattr(c, "enforced", True):
                continue
            d = getattr(c, "dependent_coordinate", None)
            if d is None:
                raise ValueError(f"model '{self.model.name}': forward dynamics does not enforce "
                                 f"constraint '{getattr(c, 'name', '')}' ({type(c).__name__}); "
                                 "remove or disable it (isEnforced false) to simulate without it")
            if d in lock or d in presc:
                raise ValueError(f"coordinate '{d}' is driven by coupler '{c.name}'; it cannot be "
                                 "locked or prescribed (lock or prescribe its independent "
                                 f"coordinates {', '.join(c.independent_coordinates)} instead)")
            if getattr(self.km, "N", None) is not None:
                ball = {cc.name for j in self.model.joints if j.type in ("BallJoint", "FreeJoint")
                        for cc in j.coordinates}
                hit = sorted(ball & ({d} | set(c.independent_coordinates)))
                if hit:
                    raise ValueError(f"coupler '{c.name}' involves Ball/Free-joint coordinate(s) "
                                     f"{', '.join(hit)}, whose speeds are not their rates: forward "
                                     "dynamics does not simulate that; remove the coupler")
        self.locked = [n for n in self.coordinate_names if n in lock]
        self.prescribed = [n for n in self.coordinate_names if n in presc]
        self.dependent = [n for n in self.coordinate_names if n in dep]
        self.free = [n for n in self.coordinate_names
                     if n not in lock and n not in presc and n not in dep]
        self._prescribed_functions = presc
        idx = {n: i for i, n in enumerate(self.coordinate_names)}
        self.free_index = [idx[n] for n in self.free]
        self.locked_index = [idx[n] for n in self.locked]
        self.prescribed_index = [idx[n] for n in self.prescribed]
        self.dependent_index = [idx[n] for n in self.dependent]

    # --------------------------------------------------------- expressions
    def _rates(self, u: ca.SX) -> ca.SX:
        """qdot = N(q) u (an expression of ``km.q`` and ``u``); u itself when u = qdot."""
        to_rates = getattr(self.km, "qdot_expr", None)
        return u if to_rates is None else to_rates(u)

    def _mass_functions(self) -> tuple[ca.Function, ca.Function]:
        """(gravity force (q, g) -> (nq,), energies (q, u, g) -> (kinetic, potential)).

        The gravitational generalized force is ``sum_b m_b J_c^T g`` (one
        reverse sweep over the COM positions), the kinetic energy
        ``sum_b (m_b |v_c|^2 + w_b^T I_b w_b) / 2`` from the body velocities,
        the potential ``-sum_b m_b g . c_b`` (ground origin as reference).
        """
        km = self.km
        q, u, g = km.q, ca.SX.sym("u", self.nq), ca.SX.sym("g", 3)
        coms, rots, masses, inertias = [], [], [], []
        for name in km.body_names:
            body = self.model.bodies.get(name)
            if body is None:
                continue
            Ib = inertia_matrix(body.inertia)
            if float(body.mass) == 0.0 and not Ib.any():
                continue
            R, pos = km.poses[name]
            coms.append(pos + R @ ca.DM(np.asarray(body.mass_center, dtype=float).reshape(3, 1)))
            rots.append(R)
            masses.append(float(body.mass))
            inertias.append(Ib)
        if not coms:
            zero = ca.SX.zeros(self.nq, 1)
            return (ca.Function("gravity_force", [q, g], [zero]),
                    ca.Function("energy", [q, u, g], [ca.SX(0), ca.SX(0)]))
        C = ca.vertcat(*coms)
        seed = ca.vertcat(*[m * g for m in masses])
        qdot = self._rates(u)
        # conjugate to the speeds: (dC/dq N)^T m g (N = I unless Ball/Free joints)
        tau_g = ca.jtimes(ca.jtimes(C, q, qdot), u, seed, True)
        X = ca.vertcat(C, *[ca.reshape(R, 9, 1) for R in rots])
        Xd = ca.jtimes(X, q, qdot)
        nb = len(masses)
        ke, pe = ca.SX(0), ca.SX(0)
        for k, (m, Ib, R) in enumerate(zip(masses, inertias, rots)):
            v = Xd[3 * k: 3 * k + 3]
            Rdot = ca.reshape(Xd[3 * nb + 9 * k: 3 * nb + 9 * k + 9], 3, 3)
            w = _vee_skew(R.T @ Rdot)
            ke = ke + 0.5 * (m * ca.dot(v, v) + ca.dot(w, ca.DM(Ib) @ w))
            pe = pe - m * ca.dot(g, C[3 * k: 3 * k + 3])
        return (ca.Function("gravity_force", [q, g], [tau_g]),
                ca.Function("energy", [q, u, g], [ke, pe]))

    def _build_expressions(self) -> None:
        nq, nf, nl = self.nq, len(self.free), len(self.locked)
        dyn = self.dynamics
        qf = ca.SX.sym("q_free", nf)
        uf = ca.SX.sym("u_free", nf)
        af = ca.SX.sym("udot_free", nf)
        t = ca.SX.sym("t")
        # parameters: start time (absolute time = t0 + t), gravity (3), the locked values
        p = ca.SX.sym("p", 4 + nl)
        tabs, g = p[0] + t, p[1:4]
        qs, us, acs = [None] * nq, [None] * nq, [None] * nq
        for k, i in enumerate(self.free_index):
            qs[i], us[i] = qf[k], uf[k]
        for k, i in enumerate(self.locked_index):
            qs[i], us[i], acs[i] = p[4 + k], ca.SX(0), ca.SX(0)
        for n, i in zip(self.prescribed, self.prescribed_index):
            val = function_expr(self._prescribed_functions[n], tabs)
            vel = ca.jacobian(val, t)
            acc = ca.jacobian(vel, t)
            qs[i], us[i], acs[i] = val, vel, acc
        coupled = bool(self.dependent_index)
        if coupled:
            # q = c(q_ind), u = (dc/dq) u_ind, udot = (dc/dq) udot_ind + d(dc/dq)/dt u_ind:
            # the dependent entries of the independent vectors are placeholders (c ignores them)
            for i in self.dependent_index:
                qs[i], us[i], acs[i] = ca.SX(0), ca.SX(0), ca.SX(0)
            qc = self.km.completed_q_expr
            v, w = ca.SX.sym("v", nq), ca.SX.sym("w", nq)
            vel = ca.jtimes(qc, self.km.q, v)
            acc = ca.jtimes(vel, self.km.q, v) + ca.jtimes(qc, self.km.q, w)
            coupling = ca.Function("coupling", [self.km.q, v, w], [qc, vel, acc])
            q_ind, u_ind = ca.vertcat(*qs), ca.vertcat(*us)
            q, u, _ = coupling(q_ind, u_ind, ca.SX.zeros(nq, 1))
        else:
            q = ca.vertcat(*qs) if nq else ca.SX(0, 1)
            u = ca.vertcat(*us) if nq else ca.SX(0, 1)
        gravity_force, energy = self._mass_functions()
        tau_app = ca.SX.zeros(nq, 1)
        extra, labels = [], []
        for af_ in self.forces:
            outs = af_.function(q, u, tabs)
            outs = outs if isinstance(outs, (list, tuple)) else [outs]
            tau_app = tau_app + ca.reshape(outs[0], nq, 1)
            for j in range(1, af_.function.n_out()):
                name = af_.function.name_out(j)
                o = ca.reshape(outs[j], -1, 1)
                lab = list(af_.labels.get(name, [f"{name}.{r}" for r in range(o.shape[0])]))
                if len(lab) != o.shape[0]:
                    raise ValueError(f"applied forces '{af_.function.name()}' output '{name}': "
                                     f"{len(lab)} labels for {o.shape[0]} rows")
                extra.append(o)
                labels.extend(lab)
        self.output_labels: list[str] = labels
        tau_g = gravity_force(q, g)
        cidx = self.locked_index + self.prescribed_index
        fidx = self.free_index
        ac = ca.vertcat(*[acs[i] for i in cidx]) if cidx else ca.SX(0, 1)
        ext0 = ca.SX.zeros(dyn.ext.shape[0], 1)

        def full(a_free_part):
            out = [None] * nq
            for k, i in enumerate(fidx):
                out[i] = a_free_part[k]
            for k, i in enumerate(cidx):
                out[i] = ac[k]
            if coupled:
                for i in self.dependent_index:
                    out[i] = ca.SX(0)
                return coupling(q_ind, u_ind, ca.vertcat(*out))[2]
            return ca.vertcat(*out) if nq else ca.SX(0, 1)

        if coupled and nf:
            # udot = B udot_f + a0 on the couplers; the constraint forces do no work along B:
            # (B^T M B) udot_f = B^T (tau + tau_g - bias - M a0)
            a_lin = full(af)
            B = ca.jacobian(a_lin, af)
            a0 = ca.substitute(a_lin, af, ca.SX.zeros(nf, 1))
            M = dyn.mass_matrix_function(q)
            rhs = tau_app + tau_g - dyn.bias_function(q, u) - M @ a0
            a_free = ca.solve(B.T @ M @ B, B.T @ rhs)
            resid = B.T @ (dyn.expression_function(q, u, a_lin, ext0) - tau_g - tau_app)
        # explicit ODE: M_ff udot_f = (tau + tau_g - C(q, u) u - M_fc udot_c)_f
        elif nf:
            M = dyn.mass_matrix_function(q)
            rhs = tau_app + tau_g - dyn.bias_function(q, u)
            if cidx:
                rhs = rhs - M[:, cidx] @ ac
            a_free = ca.solve(M[fidx, fidx], rhs[fidx])
        else:
            a_free = ca.SX(0, 1)
        # implicit (DAE) residual with the free accelerations as unknowns
        if not (coupled and nf):
            resid = (dyn.expression_function(q, u, full(af), ext0) - tau_g - tau_app)[fidx] if nf else ca.SX(0, 1)
        # outputs at a reported state, given its free accelerations
        a_full = full(af)
        tau_c = ca.SX.zeros(nq, 1)
        if cidx:
            id_full = dyn.expression_function(q, u, a_full, ext0)
            for i in cidx:
                tau_c[i] = id_full[i] - tau_g[i] - tau_app[i]
        ke, pe = energy(q, u, g)
        x = ca.vertcat(qf, uf)
        self._x, self._z, self._p, self._t = x, af, p, t
        # kinematics: qdot = N(q) u, the free rows (N = I unless Ball/Free joints)
        usym = ca.SX.sym("u", nq)
        rates = ca.Function("rates", [self.km.q, usym], [self._rates(usym)])(q, u)
        qdot_free = rates[fidx] if nf else ca.SX(0, 1)
        self._ode = ca.vertcat(qdot_free, a_free)
        self._ode_implicit = ca.vertcat(qdot_free, af)
        self._alg = resid
        # how a generalized force (nq) on the full model enters the free residual: the free rows,
        # or B^T on the couplers
        if coupled and nf:
            self._projection = B.T
        else:
            sel = np.zeros((nf, nq))
            sel[np.arange(nf), fidx] = 1.0
            self._projection = ca.SX(ca.DM(sel))
        self._full_q, self._full_u = q, u
        extra_v = ca.vertcat(*extra) if extra else ca.SX(0, 1)
        self._outputs = ca.Function(
            "forward_outputs", [x, af, t, p],
            [q, u, a_full, tau_app, tau_c, extra_v, ke, pe],
            ["x", "a", "t", "p"], ["q", "u", "udot", "tau_applied", "tau_constraint", "extra", "ke", "pe"])
        self._accel = ca.Function("forward_accel", [x, t, p], [a_free])
        self._monitors = []
        if self.forces:
            offsets, off = {}, 0
            for af_ in self.forces:
                for j in range(1, af_.function.n_out()):
                    offsets[(id(af_), af_.function.name_out(j))] = off
                    off += af_.function.numel_out(j)
            for af_ in self.forces:
                for mon in af_.monitors:
                    key = (id(af_), mon.output)
                    if key not in offsets:
                        raise ValueError(f"monitor on '{mon.element}': applied forces "
                                         f"'{af_.function.name()}' have no output '{mon.output}'")
                    self._monitors.append((offsets[key] + mon.index, mon))

    # --------------------------------------------------------- integration
    def _dae_function(self, method: str):
        """The DAE as one CasADi Function (t, x, z, p, u) -> (ode, alg, quad, zero), maybe compiled."""
        key = {"cvodes": "ode", "adams": "ode_nojac"}.get(method, "dae")
        if key in self._compiled:
            return self._compiled[key]
        empty = ca.SX(0, 1)
        if key.startswith("ode"):
            f = ca.Function("footms_forward_ode", [self._t, self._x, empty, self._p, empty],
                            [self._ode, empty, empty, empty], ["t", "x", "z", "p", "u"],
                            ["ode", "alg", "quad", "zero"])
        else:
            f = ca.Function("footms_forward_dae", [self._t, self._x, self._z, self._p, empty],
                            [self._ode_implicit, self._alg, empty, empty], ["t", "x", "z", "p", "u"],
                            ["ode", "alg", "quad", "zero"])
        want = self.compile
        size = None  # operations of f and its Jacobian (building the Jacobian costs tens of ms: once)
        if want is None:  # footms' default: native code unless it is large or off
            mode = native_mode()
            if mode == "auto":
                size = f.n_instructions() + (0 if key == "ode_nojac" else f.jacobian().n_instructions())
            want = mode == "sync" or (mode == "auto" and size <= LARGE_COMPILE)
        if want and key == "ode_nojac":
            # functional iteration never evaluates derivatives: compile the ODE alone
            fc = compile_function(f, self.compile_flags, options={"enable_fd": True})
            if fc is None:
                if self.compile:
                    warnings.warn("forward dynamics: no C compiler (or it failed); the equations of "
                                  "motion run in CasADi's virtual machine (same numbers, slower)",
                                  RuntimeWarning, stacklevel=3)
            else:
                f = fc
        elif want:
            if size is None:
                size = f.n_instructions() + f.jacobian().n_instructions()
            if size > LARGE_COMPILE:
                warnings.warn(f"forward dynamics: compiling {size} operations (equations of motion "
                              f"of '{self.model.name}' and their Jacobian) to C; the first time this "
                              "takes minutes and a lot of memory (the library is cached for later "
                              "runs)", RuntimeWarning, stacklevel=3)
            fc = compile_function(f, self.compile_flags, jacobian=True)
            if fc is None:
                if self.compile:
                    warnings.warn("forward dynamics: no C compiler (or it failed); the equations of "
                                  "motion run in CasADi's virtual machine (same numbers, slower)",
                                  RuntimeWarning, stacklevel=3)
            else:
                f = fc
        self._compiled[key] = f
        return f

    def _integrator(self, method: str, accuracy: float, grid: tuple, opts: dict) -> ca.Function:
        key = (method, accuracy, grid, tuple(sorted(opts.items())))
        F = self._integrators.get(key)
        if F is not None:
            return F
        if method not in INTEGRATORS:
            raise ValueError(f"integrator '{method}': choose one of {', '.join(INTEGRATORS)}")
        dae = self._dae_function(method)
        plugin = "cvodes" if method == "adams" else method
        if method in ("cvodes", "idas", "adams"):
            o = {"reltol": accuracy, "abstol": accuracy,
                 "max_num_steps": int(opts.get("max_steps", MAX_STEPS)),
                 "disable_internal_warnings": True}
            if opts.get("max_step_size"):
                o["max_step_size"] = float(opts["max_step_size"])
            if method == "adams":
                o.update(linear_multistep_method="adams", nonlinear_solver_iteration="functional",
                         min_step_size=float(opts.get("min_step_size", MIN_STEP)))
            elif method == "cvodes":
                # a run that needs steps below min_step_size (a blow-up) fails at once
                o["min_step_size"] = float(opts.get("min_step_size", MIN_STEP))
            else:
                # the accelerations (algebraic) are left out of the error test: the
                # states (q, u) carry the accuracy, as for the ODE methods
                o["suppress_algebraic"] = True
        else:  # collocation
            o = {"number_of_finite_elements": int(opts.get("steps_per_output", 4)),
                 "interpolation_order": int(opts.get("collocation_degree", 3)),
                 "collocation_scheme": "radau",
                 "rootfinder": "newton",
                 "rootfinder_options": {"abstol": max(accuracy * 1e-2, 1e-14),
                                        "max_iter": 50}}
        F = ca.integrator("forward", plugin, dae, 0.0, list(grid), o)
        self._integrators[key] = F
        return F

    def initial_state(self, q0=None, u0=None) -> tuple[np.ndarray, np.ndarray]:
        """Full (nq,) coordinates and speeds: model defaults where not given.

        Parameters
        ----------
        q0, u0 : mapping of str to float, or array (nq,), optional
            Initial coordinates (rad, m) and speeds (rad/s, m/s). A mapping
            sets the named coordinates; the others keep the model's
            ``default_value`` / ``default_speed_value``, as OpenSim does.
        """
        q = self.model.default_q()
        u = np.array([c.default_speed_value for c in self.model.coordinates], dtype=float)
        for arr, given, what in ((q, q0, "q0"), (u, u0, "u0")):
            if given is None:
                continue
            if isinstance(given, Mapping):
                for n, v in given.items():
                    if n not in self.coordinate_names:
                        raise ValueError(f"{what}: coordinate '{n}' is not in model "
                                         f"'{self.model.name}'")
                    arr[self.coordinate_names.index(n)] = float(v)
            else:
                g = np.asarray(given, dtype=float).reshape(-1)
                if g.size != self.nq:
                    raise ValueError(f"{what}: expected {self.nq} values, got {g.size}")
                arr[:] = g
        return q, u

    def speeds_from_rates(self, q, qdot) -> np.ndarray:
        """Speeds u (nq,) from coordinate rates (nq,) at q: ``N(q)^-1 qdot`` (u = qdot unless
        Ball/Free joints, whose rotational speeds are angular velocities, rad/s).

        ``q`` (nq,) float, rad/m; ``qdot`` (nq,) float, rad/s or m/s.
        """
        q = np.asarray(q, dtype=float).reshape(-1)
        qdot = np.asarray(qdot, dtype=float).reshape(-1)
        if getattr(self.km, "N", None) is None:
            return qdot.copy()
        return np.asarray(self.km.speeds_from_rates(q[None, :], qdot[None, :])).reshape(-1)

    def gravity(self, gravity_scale: Optional[float] = None) -> np.ndarray:
        """Gravity in ground (3,), m/s^2: the model's times the scale."""
        s = self.gravity_scale if gravity_scale is None else _finite(gravity_scale, "gravity_scale")
        return np.asarray(self.model.gravity, dtype=float) * s

    def parameters(self, t0: float, q, gravity_scale: Optional[float] = None) -> np.ndarray:
        """The integrator parameters: start time (s), gravity (3, m/s^2), locked values."""
        return np.r_[float(t0), self.gravity(gravity_scale), np.asarray(q, dtype=float)[self.locked_index]]

    def simulate(self, q0=None, u0=None, t_span=(0.0, 1.0), step: float = 0.01,
                 method: str = "cvodes", accuracy: float = 1e-8,
                 gravity_scale: Optional[float] = None, **options) -> ForwardResult:
        """Integrate from an initial state over ``t_span``, reporting every ``step``.

        Parameters
        ----------
        q0, u0 : mapping or array (nq,), optional
            Initial coordinates (rad, m) and speeds (rad/s, m/s); see
            :meth:`initial_state`. Locked coordinates keep their value in
            ``q0`` with zero speed; prescribed ones follow their function
            (their entries in q0/u0 are ignored).
        t_span : (float, float)
            Start and end time, s.
        step : float
            Reporting interval, s (the grid is uniform; the span must be a
            whole number of steps within 1e-9 s).
        method : {'cvodes', 'idas', 'collocation', 'adams'}
        accuracy : float
            Relative and absolute tolerance (variable-step methods) or
            Newton tolerance x 100 (collocation).
        gravity_scale : float, optional
            Overrides the constructor's scale for this run (same integrator).
        **options
            ``max_steps`` (cvodes/idas internal steps per reporting interval),
            ``max_step_size``, ``min_step_size`` (s), ``steps_per_output`` and
            ``collocation_degree`` (collocation).

        Returns
        -------
        ForwardResult

        Raises
        ------
        SimulationError
            The integrator failed, a state or output is not finite, or a
            :class:`Monitor` bound was crossed; carries the time, the element
            at fault and the run up to there.
        """
        t0, t1 = (float(t_span[0]), float(t_span[1]))
        if not (math.isfinite(t0) and math.isfinite(t1) and t1 > t0):
            raise ValueError(f"t_span: need a finite start < end, got {t_span}")
        if not (step > 0 and math.isfinite(step)):
            raise ValueError(f"step: need a positive reporting interval, got {step}")
        if not (accuracy > 0):
            raise ValueError(f"accuracy must be > 0, got {accuracy}")
        if method not in INTEGRATORS:
            raise ValueError(f"integrator '{method}': choose one of {', '.join(INTEGRATORS)}")
        n = int(round((t1 - t0) / step))
        if n < 1 or abs(n * step - (t1 - t0)) > 1e-9:
            raise ValueError(f"time span {t0}-{t1} s is not a whole number of {step} s steps")
        grid = tuple(float(k * step) for k in range(1, n + 1))
        opts = {k: v for k, v in options.items() if v is not None}
        q, u = self.initial_state(q0, u0)
        p = self.parameters(t0, q, gravity_scale)
        x0 = np.r_[q[self.free_index], u[self.free_index]]
        tb = _time.perf_counter()
        F = self._integrator(method, float(accuracy), grid, opts)
        build = _time.perf_counter() - tb
        args = {"x0": x0, "p": p}
        if method in ("idas", "collocation"):
            args["z0"] = np.asarray(self._accel(x0, 0.0, p)).reshape(-1)
        ts, cs = _time.perf_counter(), _time.process_time()
        failure, X, Z = None, None, None
        try:
            out = F(**args)
            X = np.asarray(out["xf"]).reshape(len(x0), n)
            if "z0" in args:
                Z = np.asarray(out["zf"]).reshape(len(self.free), n)
            if not F.stats().get("success", True):
                failure = F.stats().get("return_status", "integrator failed")
        except RuntimeError as e:
            failure = str(e).strip().splitlines()[-1] if str(e).strip() else "integrator failed"
        seconds = _time.perf_counter() - ts
        stats = _plain_stats(F.stats())
        stats["cpu_seconds"] = _time.process_time() - cs
        times = t0 + np.r_[0.0, grid]
        if failure is not None:
            X, k_bad = self._localize(method, float(accuracy), step, opts, x0, p, n, args)
            Z = None
            if k_bad < n:
                partial = self._result(times[:k_bad + 1], np.c_[x0, X], None, p, method, accuracy,
                                       seconds, build, stats)
                self._check(partial)  # an earlier fault (a monitor, a non-finite value) first
                element, detail = self._blame(partial)
                raise SimulationError(
                    f"simulation of '{self.model.name}' stopped: the {method} integrator could "
                    f"not advance past t = {times[k_bad]:.6g} s (next report at "
                    f"{times[k_bad + 1]:.6g} s): {failure}{detail}", times[k_bad], element, partial)
            stats["restarted_at_each_report"] = True
        A = None if Z is None else np.c_[args["z0"], Z]
        res = self._result(times, np.c_[x0, X], A, p, method, accuracy, seconds, build, stats)
        self._check(res)
        return res

    def _localize(self, method, accuracy, step, opts, x0, p, n, args):
        """Re-run one reporting interval at a time; (states (nx, k), k good intervals)."""
        F1 = self._integrator(method, accuracy, (float(step),), opts)
        xs, x = [], np.asarray(x0, dtype=float)
        for k in range(n):
            pk = np.array(p, dtype=float)
            pk[0] = p[0] + k * step
            a = {"x0": x, "p": pk}
            if "z0" in args:
                a["z0"] = np.asarray(self._accel(x, 0.0, pk)).reshape(-1)
            try:
                o = F1(**a)
                if not F1.stats().get("success", True):
                    break
            except RuntimeError:
                break
            x = np.asarray(o["xf"]).reshape(-1)
            if not np.all(np.isfinite(x)):
                break
            xs.append(x)
        X = np.stack(xs, axis=1) if xs else np.zeros((len(x0), 0))
        return X, len(xs)

    def _free_accelerations(self, X, T, P) -> np.ndarray:
        """(nf, N) free accelerations at N states (from the integrator's own ODE function)."""
        n = X.shape[1]
        nf = len(self.free)
        if nf == 0:
            return np.zeros((0, n))
        f = self._compiled.get("ode", self._compiled.get("ode_nojac"))
        if f is not None:
            fm = f.map(n, "serial") if n > 1 else f
            out = fm(T, X, np.zeros((0, n)), P, np.zeros((0, n)))
            ode = np.asarray(out[0] if isinstance(out, (list, tuple)) else out)
            return ode[nf:, :].reshape(nf, n)
        fm = self._accel.map(n, "serial") if n > 1 else self._accel
        return np.asarray(fm(X, T, P)).reshape(nf, n)

    def _result(self, times, X, A, p, method, accuracy, seconds, build, stats) -> ForwardResult:
        n = len(times)
        P = np.repeat(np.asarray(p, dtype=float).reshape(-1, 1), n, axis=1)
        T = (times - p[0]).reshape(1, -1)
        with np.errstate(all="ignore"):
            if A is None:
                A = self._free_accelerations(X, T, P)
            f = self._outputs.map(n, "serial") if n > 1 else self._outputs
            outs = f(X, A, T, P)
        arr = [np.asarray(o) for o in outs]
        q, u, a, tau, tc, extra, ke, pe = arr
        nq = self.nq
        outputs = {lab: extra[i, :].reshape(n).copy() for i, lab in enumerate(self.output_labels)}
        reactions = {}
        if self.reaction_joints:
            g = np.asarray(p[1:4], dtype=float)
            key = tuple(g)
            jr = self._reactions.get(key)
            if jr is None:
                jr = JointReactions(self.km, joints=self.reaction_joints, exclude=self._ignore,
                                    gravity=g)
                self._reactions[key] = jr
            Q, U, Ud = (v.reshape(nq, n).T for v in (q, u, a))
            with np.errstate(all="ignore"):
                vals = jr.table_values(Q, U, Ud, on="child", frame="ground")
            reactions = {lab: vals[:, i].copy() for i, lab in enumerate(jr.labels("child", "ground"))}
        return ForwardResult(
            time=np.asarray(times, dtype=float), coordinate_names=list(self.coordinate_names),
            q=q.reshape(nq, n).T.copy(), u=u.reshape(nq, n).T.copy(), udot=a.reshape(nq, n).T.copy(),
            tau_applied=tau.reshape(nq, n).T.copy(), tau_constraint=tc.reshape(nq, n).T.copy(),
            outputs=outputs, kinetic_energy=ke.reshape(n).copy(), potential_energy=pe.reshape(n).copy(),
            free=list(self.free), locked=list(self.locked), prescribed=list(self.prescribed),
            integrator=method, accuracy=float(accuracy), gravity=np.asarray(p[1:4], dtype=float).copy(),
            seconds=seconds, cpu_seconds=float(stats.get("cpu_seconds", 0.0)), build_seconds=build,
            stats=stats, joint_reactions=reactions, dependent=list(self.dependent))

    def _first_bad(self, res: ForwardResult) -> Optional[tuple[int, str, str]]:
        """(row, element, description) of the first non-finite or out-of-bounds value."""
        bad_rows = []
        for name, arr in (("coordinate", res.q), ("speed", res.u), ("acceleration", res.udot),
                          ("applied force", res.tau_applied)):
            nonfinite = ~np.isfinite(arr)
            if nonfinite.any():
                r, c = np.argwhere(nonfinite)[0]
                bad_rows.append((int(r), res.coordinate_names[c],
                                 f"{name} of '{res.coordinate_names[c]}' is not finite"))
        for lab, v in res.outputs.items():
            nf = ~np.isfinite(v)
            if nf.any():
                r = int(np.argmax(nf))
                bad_rows.append((r, lab.split(".")[0], f"output '{lab}' is not finite"))
        for row, mon in self._monitors:
            v = res.outputs[self.output_labels[row]]
            over = v > mon.upper
            if over.any():
                r = int(np.argmax(over))
                bad_rows.append((r, mon.element,
                                 f"{mon.quantity} of '{mon.element}' is {v[r]:.4g}, beyond its "
                                 f"limit {mon.upper:.4g}"))
        if not bad_rows:
            return None
        return min(bad_rows, key=lambda b: b[0])

    def _check(self, res: ForwardResult) -> None:
        bad = self._first_bad(res)
        if bad is None:
            return
        r, element, what = bad
        raise SimulationError(
            f"simulation of '{self.model.name}' is unstable at t = {res.time[r]:.6g} s: {what}; "
            "the results are discarded (fix: reduce the reporting step or the accuracy, check "
            "the contact parameters and the initial state)",
            res.time[r], element, res.truncated(max(r, 1)))

    def _blame(self, partial: ForwardResult) -> tuple[str, str]:
        """Element most likely at fault at the last good state, and a sentence."""
        bad = self._first_bad(partial)
        if bad is not None:
            return bad[1], f"; {bad[2]} at t = {partial.time[bad[0]]:.6g} s"
        worst, ratio = "", 0.0
        for row, mon in self._monitors:
            v = partial.outputs[self.output_labels[row]][-1]
            if mon.upper > 0 and v / mon.upper > ratio:
                worst, ratio = mon.element, v / mon.upper
        if worst:
            return worst, (f"; at the last good state the element closest to its limit is "
                           f"'{worst}' ({100 * ratio:.0f} % of its limit)")
        a = np.abs(partial.udot[-1])
        if a.size and np.isfinite(a).all():
            c = partial.coordinate_names[int(np.argmax(a))]
            return c, f"; the largest acceleration at the last good state is on '{c}'"
        return "", ""

    # ----------------------------------------------------------- utilities
    def implicit_function(self) -> ca.Function:
        """The equations of motion in implicit form, for optimal-control use (calibration).

        Returns
        -------
        casadi.Function
            ``(t, x, a, p) -> (qdot, residual, P, q, u)``: ``t`` time since the
            start (s), ``x = (q_free, u_free)`` (2 nf), ``a`` free accelerations
            (nf), ``p`` :meth:`parameters`; ``qdot`` the free coordinate rates
            (nf), ``residual`` (nf) zero on the equations of motion
            ``ID(q, u, udot) - tau_gravity - tau_applied`` (free rows, or along
            the coupling basis), ``P`` (nf x nq) how a further generalized force
            tau on the full model enters (``residual - P tau = 0``), and the
            full coordinates and speeds ``q``, ``u`` (nq).
        """
        return ca.Function("forward_implicit", [self._t, self._x, self._z, self._p],
                           [self._ode_implicit[:len(self.free)], self._alg, self._projection,
                            self._full_q, self._full_u], ["t", "x", "a", "p"],
                           ["qdot", "residual", "P", "q", "u"])

    def accelerations(self, q, u, t: float = 0.0) -> np.ndarray:
        """Free-coordinate accelerations (nf,) at one full state (q, u (nq,), t s), constructor gravity.

        ``q`` rad/m, ``u`` rad/s or m/s; the result is rad/s^2 or m/s^2.
        """
        q = np.asarray(q, dtype=float).reshape(-1)
        u = np.asarray(u, dtype=float).reshape(-1)
        x = np.r_[q[self.free_index], u[self.free_index]]
        return np.asarray(self._accel(x, 0.0, self.parameters(t, q))).reshape(-1)


def _finite(value, what: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be a finite number, got {value!r}") from None
    if not math.isfinite(x):
        raise ValueError(f"{what} must be a finite number, got {value!r}")
    return x


def _vee_skew(S):
    """Axial vector of the skew-symmetric part of a 3x3 matrix."""
    return 0.5 * ca.vertcat(S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1])


def _plain_stats(stats: dict) -> dict:
    out = {}
    for k, v in stats.items():
        if isinstance(v, (bool, int, float, str)):
            out[k] = v
    return out

