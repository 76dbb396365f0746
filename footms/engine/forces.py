"""Generalized forces of a model's force elements, as CasADi functions of (q, qd).

One symbolic definition serves inverse dynamics, static optimization and
forward dynamics::

    >>> fs = ForceSet(km)                      # all applied elements of km.model
    >>> f = fs.function                        # casadi (q, qd) -> tau (nq,)
    >>> tau = fs.generalized_forces(Q, Qd)     # numeric, (N, nq)

``tau`` is the generalized force the elements *apply* (N·m for rotational,
N for translational coordinates, in model coordinate order); the equations of
motion read ``M qdd + C + G = tau_elements + tau_actuators + J^T F_ext``, so
OpenSim's InverseDynamicsTool reports ``M qdd + C + G - J^T F_ext -
tau_elements``.

Element formulas, read from OpenSim 4.6 / Simbody and written anew:

* CoordinateLimitForce: ``Ku(q) = Ku step((q - qu)/T)``, ``Kl(q) = Kl (1 -
  step((q - ql + T)/T))`` (Simbody's quintic step ``10x^3 - 15x^4 + 6x^5``),
  ``f = -Ku(q)(q - qu) + Kl(q)(ql - q) - c (Ku(q)/Ku + Kl(q)/Kl) qdot``;
* SpringGeneralizedForce: ``f = -k (q - q0) - c qdot``;
* ExpressionBasedCoordinateForce: the Lepton expression of ``q``, ``qdot``;
* JointResistance (seed 004): see :class:`footms.model.forces.JointResistance`;
* PointToPointSpring: ``k (d - d0)`` pulling the two points together;
* BushingForce: Simbody's LinearBushing: X-Y-Z body-fixed angles of M in F
  and the position of M in F, ``f = -(k q + c qdot)``, the rotational part
  applied as the moment ``R_GM N^T f`` (N maps angular velocity in M to the
  angle rates), the translational part as a force at M's origin;
* PathSpring: tension ``k max(L - L0, 0)(1 + d dL/dt)`` along the path,
  generalized force ``-T dL/dq``;
* contact elements: :mod:`footms.engine.contact`.

Body loads become generalized forces by virtual power: a force ``F`` at the
body point now at ``P`` and a couple ``M`` contribute ``J_v(P)^T F + J_w^T
M`` where ``J_v``, ``J_w`` are the Jacobians of the material point's
velocity and of the body's angular velocity with respect to the speeds.
"""
from __future__ import annotations

import re
import warnings
from functools import cached_property
from typing import Optional, Sequence

import casadi as ca
import numpy as np

from footms.model.expression import parse_expression
from footms.model.forces import (
    CONTACT_FORCES,
    BushingForce,
    CoordinateLimitForce,
    EllipsoidContact,
    ExpressionBasedCoordinateForce,
    HuntCrossleyForce,
    JointResistance,
    PathSpring,
    PointToPointSpring,
    SpringGeneralizedForce,
    element_coordinate,
)

from footms.engine.batch import evaluate_frames
from footms.engine.contact import (
    CONTACT_LAWS,
    BodyLoad,
    ContactKinematics,
    contact_potential,
    hunt_crossley_loads,
)
from footms.engine.kinematic_model import KinematicModel
from footms.engine.paths import path_length
from footms.engine.rotations import transform_np

__all__ = [
    "ForceSet",
    "generalized_forces",
    "expression_casadi",
    "quintic_step",
    "excluded",
    "unknown_exclusions",
    "path_spring_lengths",
    "bushing_angles",
    "BodyLoad",
]


# ----------------------------------------------------------------- helpers
def quintic_step(x):
    """Simbody's step: 0 for x <= 0, 1 for x >= 1, ``10x^3 - 15x^4 + 6x^5`` between.

    ``x`` scalar SX (or float), dimensionless; returns an SX of the same shape.
    """
    xc = ca.fmin(ca.fmax(x, 0), 1)
    return xc * xc * xc * (10 + xc * (6 * xc - 15))


def _unary(name: str, a):
    if name == "sqrt":
        return ca.sqrt(a)
    if name == "exp":
        return ca.exp(a)
    if name == "log":
        return ca.log(a)
    if name == "sin":
        return ca.sin(a)
    if name == "cos":
        return ca.cos(a)
    if name == "sec":
        return 1.0 / ca.cos(a)
    if name == "csc":
        return 1.0 / ca.sin(a)
    if name == "tan":
        return ca.tan(a)
    if name == "cot":
        return 1.0 / ca.tan(a)
    if name == "asin":
        return ca.asin(a)
    if name == "acos":
        return ca.acos(a)
    if name == "atan":
        return ca.atan(a)
    if name == "sinh":
        return ca.sinh(a)
    if name == "cosh":
        return ca.cosh(a)
    if name == "tanh":
        return ca.tanh(a)
    if name == "erf":
        return ca.erf(a)
    if name == "erfc":
        return 1.0 - ca.erf(a)
    if name == "step":
        return ca.if_else(a >= 0, 1.0, 0.0)
    if name == "delta":
        return ca.if_else(a == 0, 1.0, 0.0)
    if name == "square":
        return a * a
    if name == "cube":
        return a * a * a
    if name == "recip":
        return 1.0 / a
    if name == "abs":
        return ca.fabs(a)
    raise ValueError(f"unknown function '{name}'")  # pragma: no cover - the parser refuses it


def expression_casadi(tree, env: dict):
    """CasADi expression of a parsed Lepton tree (:func:`footms.model.expression.parse_expression`).

    ``env`` maps variable names to CasADi expressions (or floats).
    """
    kind = tree[0]
    if kind == "num":
        return ca.SX(tree[1])
    if kind == "var":
        return env[tree[1]]
    if kind == "neg":
        return -expression_casadi(tree[1], env)
    if kind == "bin":
        op = tree[1]
        a = expression_casadi(tree[2], env)
        b = expression_casadi(tree[3], env)
        if op == "+":
            return a + b
        if op == "-":
            return a - b
        if op == "*":
            return a * b
        if op == "/":
            return a / b
        if tree[3][0] == "num" and float(tree[3][1]).is_integer():
            return ca.power(a, int(tree[3][1]))  # Lepton: integer powers by multiplication
        return ca.power(a, b)
    args = [expression_casadi(a, env) for a in tree[2]]
    if tree[1] == "min":
        return ca.fmin(*args)
    if tree[1] == "max":
        return ca.fmax(*args)
    return _unary(tree[1], args[0])


def excluded(element, exclude: Sequence[str]) -> bool:
    """True when OpenSim's ``forces_to_exclude`` list disables ``element``.

    ``all`` (any case) excludes every force; a name excludes that force;
    ``muscles`` and ``actuators`` name no element of this module (they are
    not actuators).
    """
    for e in exclude:
        if e.upper() == "ALL" or e == element.name:
            return True
    return False


def unknown_exclusions(model, exclude: Sequence[str]) -> list[str]:
    """Entries of ``forces_to_exclude`` that name no force of ``model`` nor a keyword."""
    names = {f.name for f in model.forces} | set(model.muscles)
    for x in model.other_xml.get("ForceSet", []):
        m = re.match(r'\s*<[^>]*\bname="([^"]*)"', x)
        if m:
            names.add(m.group(1))
    return [e for e in exclude if e.upper() not in ("ALL", "MUSCLES", "ACTUATORS") and e not in names]


def bushing_angles(R):
    """X-Y-Z body-fixed angles of a rotation matrix, as Simbody computes them (3,)."""
    rsum = ca.sqrt((R[0, 0] ** 2 + R[0, 1] ** 2 + R[1, 2] ** 2 + R[2, 2] ** 2) / 2)
    return ca.vertcat(ca.atan2(-R[1, 2], R[2, 2]), ca.atan2(R[0, 2], rsum), ca.atan2(-R[0, 1], R[0, 0]))


def _n_body_xyz(q):
    """Simbody's N for body-fixed XYZ angles: angle rates from angular velocity in the body frame."""
    s1, c1 = ca.sin(q[1]), ca.cos(q[1])
    s2, c2 = ca.sin(q[2]), ca.cos(q[2])
    return ca.vertcat(ca.horzcat(c2 / c1, -s2 / c1, 0),
                      ca.horzcat(s2, c2, 0),
                      ca.horzcat(-s1 * c2 / c1, s1 * s2 / c1, 1))


def _vee(S):
    return 0.5 * ca.vertcat(S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1])


# ----------------------------------------------------------------- the set
class ForceSet:
    """The model's force elements (not muscles) as one symbolic generalized force.

    Parameters
    ----------
    model : KinematicModel or Model
        Symbolic kinematics (a Model is wrapped in a new KinematicModel).
    qd : casadi.SX (nq, 1), optional
        Symbol of the generalized speeds to build on (default a new one), so
        that callers can combine these forces with their own expressions.
    elements : sequence, optional
        The elements (default ``model.forces``); elements with
        ``applies_force`` false are skipped.
    exclude : sequence of str
        OpenSim's ``forces_to_exclude`` (names, ``all``), see :func:`excluded`.
    simbody_stop : bool
        HuntCrossleyForce as Simbody computes it (default): a contact leaving
        so fast that its force is not positive also cancels the contacts
        after it in Simbody's internal order; false counts every contact on
        its own (see :mod:`footms.engine.contact`).

    Notes
    -----
    ``qd`` are OpenSim's generalized speeds u: the coordinate derivatives,
    except where the kinematic model maps them (``km.qdot_expr``, Ball/Free
    joints); every velocity is ``d/dt f(q) = df/dq qdot(q, u)`` (see
    :meth:`rate`), and generalized forces are conjugate to u.
    """

    def __init__(self, model, qd: Optional[ca.SX] = None, elements: Optional[Sequence] = None,
                 exclude: Sequence[str] = (), simbody_stop: bool = True):
        km = model if isinstance(model, KinematicModel) else KinematicModel(model)
        self.km = km
        self.model = km.model
        self.nq = km.nq
        self.q = km.q
        self.qd = qd if qd is not None else ca.SX.sym("qd", self.nq)
        src = self.model.forces if elements is None else elements
        self.elements = [e for e in src if e.applies_force and not excluded(e, exclude)]
        unknown = unknown_exclusions(self.model, exclude)
        if unknown:
            warnings.warn(
                f"forces_to_exclude: {', '.join(repr(u) for u in unknown)} is not a force of model "
                f"'{self.model.name}' (force names, 'all', 'muscles' and 'actuators' are; footms does "
                "not read ForceSet groups): nothing is excluded for it", UserWarning, stacklevel=2)
        self.geometry = self.model.contact_geometry
        self.simbody_stop = simbody_stop
        self._vel: dict = {}
        self.kin = ContactKinematics(pose=lambda b: km.poses[b], station_velocity=self.station_velocity)

    # ------------------------------------------------------- kinematics
    @cached_property
    def qdot(self) -> ca.SX:
        """Coordinate rates as an expression of the speeds (``N(q) u`` for Ball/Free joints)."""
        to_rates = getattr(self.km, "qdot_expr", None)
        return to_rates(self.qd) if to_rates is not None else self.qd

    def rate(self, expr: ca.SX) -> ca.SX:
        """Time derivative of an expression of q: ``d expr/dq qdot(q, u)``."""
        return ca.jtimes(expr, self.q, self.qdot)

    def body_velocity(self, body: str) -> tuple[ca.SX, ca.SX]:
        """(origin velocity, angular velocity) of ``body`` in ground, (3,) each."""
        if body not in self._vel:
            R, p = self.km.poses[body]
            if body == "ground":
                self._vel[body] = (ca.SX.zeros(3, 1), ca.SX.zeros(3, 1))
            else:
                X = ca.vertcat(p, ca.reshape(R, 9, 1))
                Xd = self.rate(X)
                Rdot = ca.reshape(Xd[3:], 3, 3)
                self._vel[body] = (Xd[:3], _vee(Rdot @ R.T))
        return self._vel[body]

    def station_velocity(self, body: str, point: ca.SX) -> ca.SX:
        """Ground velocity of the material point of ``body`` now at ground ``point``.

        ``point`` (3, 1) SX, m, ground frame; returns (3, 1) SX, m/s, ground frame.
        """
        v, w = self.body_velocity(body)
        return v + ca.cross(w, point - self.km.poses[body][1])

    def frame_pose(self, frame) -> tuple[ca.SX, ca.SX]:
        """Ground pose (R, p) of an OffsetFrame on a body."""
        R, p = self.km.poses[frame.parent]
        Rf, pf = transform_np(frame.translation, frame.orientation)
        return R @ ca.DM(Rf), p + R @ ca.DM(pf.reshape(3, 1))

    # ------------------------------------------------------- elements
    def coordinate_force(self, el) -> ca.SX:
        """Scalar generalized force of a coordinate element (N·m or N)."""
        i = self.model.coordinate_index(element_coordinate(el))
        q, u = self.q[i], self.qd[i]
        if isinstance(el, CoordinateLimitForce):
            T = el.transition
            if T > 0:
                s_up = quintic_step((q - el.upper_limit) / T)
                s_lo = 1 - quintic_step((q - (el.lower_limit - T)) / T)
            else:
                s_up = ca.if_else(q > el.upper_limit, 1.0, 0.0)
                s_lo = ca.if_else(q < el.lower_limit, 1.0, 0.0)
            f_up = -el.upper_stiffness * s_up * (q - el.upper_limit)
            f_lo = el.lower_stiffness * s_lo * (el.lower_limit - q)
            return f_up + f_lo - el.damping * (s_up + s_lo) * u
        if isinstance(el, SpringGeneralizedForce):
            return -el.stiffness * (q - el.rest_length) - el.viscosity * u
        if isinstance(el, ExpressionBasedCoordinateForce):
            text = "".join(el.expression.split())
            tree = parse_expression(text, ("q", "qdot"), f"force '{el.name}'")
            return expression_casadi(tree, {"q": q, "qdot": u})
        if isinstance(el, JointResistance):
            d = q - el.neutral_angle
            dp = el.max_angle - el.neutral_angle
            dm = el.neutral_angle - el.min_angle
            n = float(el.exponent)
            up = ca.power(ca.fmax(d, 0) / dp, n)
            lo = ca.power(ca.fmax(-d, 0) / dm, n)
            return -el.stiffness * (dp * up - dm * lo) - el.damping * u
        raise TypeError(f"not a coordinate force: {el!r}")

    def body_loads(self, el) -> list[BodyLoad]:
        """Body loads of a point/frame element or a contact element (path springs: none)."""
        zero = ca.SX.zeros(3, 1)
        if isinstance(el, PointToPointSpring):
            R1, o1 = self.km.poses[el.body1]
            R2, o2 = self.km.poses[el.body2]
            p1 = o1 + R1 @ ca.DM(el.point1.reshape(3, 1))
            p2 = o2 + R2 @ ca.DM(el.point2.reshape(3, 1))
            r = p2 - p1
            d = ca.norm_2(r)
            f1 = (el.stiffness * (d - el.rest_length) / d) * r
            return [BodyLoad(el.body1, f1, p1, zero), BodyLoad(el.body2, -f1, p2, zero)]
        if isinstance(el, BushingForce):
            RF, pF = self.frame_pose(el.frame1)
            RM, pM = self.frame_pose(el.frame2)
            RFM = RF.T @ RM
            ang = bushing_angles(RFM)
            pos = RF.T @ (pM - pF)
            qb = ca.vertcat(ang, pos)
            qbd = self.rate(qb)
            k = np.concatenate([el.rotational_stiffness, el.translational_stiffness])
            c = np.concatenate([el.rotational_damping, el.translational_damping])
            f = -(ca.DM(k) * qb + ca.DM(c) * qbd)
            m_M = _n_body_xyz(ang).T @ f[:3]
            m_G = RM @ m_M
            f_G = RF @ f[3:]
            return [BodyLoad(el.frame2.parent, f_G, pM, m_G),
                    BodyLoad(el.frame1.parent, -f_G, pM, -m_G)]
        if isinstance(el, HuntCrossleyForce):
            return hunt_crossley_loads(el, self.geometry, self.kin, self.simbody_stop)
        for cls, law in CONTACT_LAWS.items():
            if isinstance(el, cls):
                return law(el, self.geometry, self.kin)
        return []

    def path_tension(self, el: PathSpring) -> tuple[ca.SX, ca.SX]:
        """(length L (m), tension T (N)) of a PathSpring, expressions of (q, qd)."""
        L = path_length(el.path, self.km.poses, self.km.qs)
        Ldot = self.rate(L)
        stretch = ca.fmax(L - el.resting_length, 0)
        return L, el.stiffness * stretch * (1 + el.dissipation * Ldot)

    # ------------------------------------------------------- potential energy
    def potential_energy_of(self, el) -> Optional[ca.SX]:
        """Potential energy (J) of an element's conservative part as an expression of q, or None.

        The integral of the elastic force (damping and friction excluded):
        CoordinateLimitForce (as OpenSim's), SpringGeneralizedForce ``k (q -
        q0)^2 / 2``, JointResistance ``k D^2 |x|^(n+1) / (n+1)``,
        PointToPointSpring ``k (d - d0)^2 / 2``, BushingForce ``sum k q^2 /
        2``, PathSpring ``k max(L - L0, 0)^2 / 2``, HuntCrossleyForce
        ``2/5 fH d`` per contact, EllipsoidContact ``k pi a b c h (t^3/3 -
        t^4/12)``. None for ExpressionBasedCoordinateForce and
        SmoothSphereHalfSpaceForce (no closed form). (OpenSim reports none for
        SpringGeneralizedForce and PathSpring.)
        """
        q = self.q
        if isinstance(el, CoordinateLimitForce):
            x = q[self.model.coordinate_index(el.coordinate)]
            T = el.transition

            def side(K, delta):
                if T <= 0:
                    return ca.if_else(delta > 0, 0.5 * K * delta * delta, 0)
                t = delta / T
                inside = K * T * T * t ** 5 * (2.0 - 2.5 * t + (6.0 / 7.0) * t * t)
                beyond = K * ((-2.0 / 14.0) * T * T + 0.5 * delta * delta)
                return ca.if_else(delta <= 0, 0, ca.if_else(delta >= T, beyond, inside))

            return side(el.upper_stiffness, x - el.upper_limit) + side(el.lower_stiffness, el.lower_limit - x)
        if isinstance(el, SpringGeneralizedForce):
            x = q[self.model.coordinate_index(el.coordinate)]
            return 0.5 * el.stiffness * (x - el.rest_length) ** 2
        if isinstance(el, JointResistance):
            d = q[self.model.coordinate_index(el.coordinate)] - el.neutral_angle
            dp = el.max_angle - el.neutral_angle
            dm = el.neutral_angle - el.min_angle
            n = float(el.exponent)
            return el.stiffness / (n + 1) * (dp * dp * ca.power(ca.fmax(d, 0) / dp, n + 1)
                                             + dm * dm * ca.power(ca.fmax(-d, 0) / dm, n + 1))
        if isinstance(el, PointToPointSpring):
            R1, o1 = self.km.poses[el.body1]
            R2, o2 = self.km.poses[el.body2]
            d = ca.norm_2(o2 + R2 @ ca.DM(el.point2.reshape(3, 1)) - o1 - R1 @ ca.DM(el.point1.reshape(3, 1)))
            return 0.5 * el.stiffness * (d - el.rest_length) ** 2
        if isinstance(el, BushingForce):
            RF, pF = self.frame_pose(el.frame1)
            RM, pM = self.frame_pose(el.frame2)
            qb = ca.vertcat(bushing_angles(RF.T @ RM), RF.T @ (pM - pF))
            k = np.concatenate([el.rotational_stiffness, el.translational_stiffness])
            return 0.5 * ca.dot(ca.DM(k) * qb, qb)
        if isinstance(el, PathSpring):
            L = path_length(el.path, self.km.poses, self.km.qs)
            return 0.5 * el.stiffness * ca.fmax(L - el.resting_length, 0) ** 2
        if isinstance(el, (HuntCrossleyForce, EllipsoidContact)):
            return contact_potential(el, self.geometry, self.kin)
        return None

    def potential_energy_expr(self) -> tuple[ca.SX, list[str]]:
        """(total potential energy (J) of the elements, names of elements without one)."""
        pe = ca.SX(0)
        missing = []
        for el in self.elements:
            e = self.potential_energy_of(el)
            if e is None:
                missing.append(el.name)
            else:
                pe = pe + e
        return pe, missing

    @cached_property
    def potential_energy_function(self) -> ca.Function:
        """Compiled ``q -> V`` (J): :meth:`potential_energy_expr`'s total."""
        pe, _ = self.potential_energy_expr()
        return ca.Function("force_potential", [self.q], [pe], ["q"], ["V"])

    def potential_energy(self, Q) -> np.ndarray:
        """(N,) potential energy (J) of the elements that have one, at poses Q."""
        Q = np.atleast_2d(np.asarray(Q, dtype=float))
        f = self.potential_energy_function
        fm = f.map(Q.shape[0], "serial") if Q.shape[0] > 1 else f
        return np.asarray(fm(Q.T)).ravel()

    # ------------------------------------------------------- generalized forces
    def loads_to_generalized(self, loads: Sequence[BodyLoad]) -> ca.SX:
        """Generalized force (nq,) of body loads by virtual power (one reverse sweep)."""
        if not loads:
            return ca.SX.zeros(self.nq, 1)
        per_body: dict[str, list] = {}
        for ld in loads:
            if ld.body == "ground":
                continue
            o = self.km.poses[ld.body][1]
            F, Mo = per_body.setdefault(ld.body, [ca.SX.zeros(3, 1), ca.SX.zeros(3, 1)])
            per_body[ld.body] = [F + ld.force, Mo + ld.moment + ca.cross(ld.point - o, ld.force)]
        if not per_body:
            return ca.SX.zeros(self.nq, 1)
        rows, seeds = [], []
        for b, (F, Mo) in per_body.items():
            v, w = self.body_velocity(b)
            rows += [v, w]
            seeds += [F, Mo]
        return ca.jtimes(ca.vertcat(*rows), self.qd, ca.vertcat(*seeds), True)

    def element_expr(self, el) -> ca.SX:
        """Generalized force (nq,) of one element."""
        if element_coordinate(el) is not None:
            tau = ca.SX.zeros(self.nq, 1)
            tau[self.model.coordinate_index(element_coordinate(el))] = self.coordinate_force(el)
            return tau
        if isinstance(el, PathSpring):
            L, T = self.path_tension(el)
            return ca.jtimes(self.rate(L), self.qd, -T, True)
        return self.loads_to_generalized(self.body_loads(el))

    @cached_property
    def tau_expr(self) -> ca.SX:
        """Total generalized force (nq,) of all elements, expression of (q, qd)."""
        tau = ca.SX.zeros(self.nq, 1)
        loads: list[BodyLoad] = []
        for el in self.elements:
            c = element_coordinate(el)
            if c is not None:
                tau[self.model.coordinate_index(c)] += self.coordinate_force(el)
            elif isinstance(el, PathSpring):
                L, T = self.path_tension(el)
                tau += ca.jtimes(self.rate(L), self.qd, -T, True)
            else:
                loads.extend(self.body_loads(el))
        return tau + self.loads_to_generalized(loads)

    @cached_property
    def function(self) -> ca.Function:
        """Compiled ``(q, qd) -> tau`` (nq,): the generalized forces the elements apply."""
        return ca.Function("force_elements", [self.q, self.qd], [self.tau_expr], ["q", "qd"], ["tau"])

    def element_function(self, name: str) -> ca.Function:
        """Compiled ``(q, qd) -> tau`` (nq,) of one element."""
        for el in self.elements:
            if el.name == name:
                return ca.Function(f"force_{name}", [self.q, self.qd], [self.element_expr(el)],
                                   ["q", "qd"], ["tau"])
        raise KeyError(f"no applied force element '{name}'; elements: "
                       + ", ".join(e.name for e in self.elements))

    def contact_elements(self) -> list:
        """The contact elements among the applied elements."""
        return [e for e in self.elements if isinstance(e, CONTACT_FORCES)]

    def body_force_record(self, el) -> tuple[list[str], ca.SX]:
        """OpenSim's record of a body-force element: per body, force and torque on it.

        Returns the bodies (one per geometry of a HuntCrossleyForce, in its
        order, as OpenSim labels ``<force>.<frame>.force.X``...; sphere then
        half space for SmoothSphereHalfSpaceForce; ellipsoid then half space
        for EllipsoidContact; body1 then body2 otherwise) and a (6 * n,)
        expression: force (N) and torque about the body origin (N·m), ground.
        """
        loads = self.body_loads(el)
        if hasattr(el, "contact_parameters"):
            bodies = [self.geometry[g].body for cp in el.contact_parameters for g in cp.geometry]
        elif hasattr(el, "sphere"):
            bodies = [self.geometry[el.sphere].body, self.geometry[el.half_space].body]
        elif hasattr(el, "ellipsoid"):
            bodies = [self.geometry[el.ellipsoid].body, self.geometry[el.half_space].body]
        elif isinstance(el, BushingForce):
            bodies = [el.frame1.parent, el.frame2.parent]
        else:
            bodies = [el.body1, el.body2]
        out = []
        for b in bodies:
            o = self.km.poses[b][1]
            F = ca.SX.zeros(3, 1)
            M = ca.SX.zeros(3, 1)
            for ld in loads:
                if ld.body == b:
                    F += ld.force
                    M += ld.moment + ca.cross(ld.point - o, ld.force)
            out += [F, M]
        return bodies, ca.vertcat(*out)

    def record_labels(self, el) -> list[str]:
        """OpenSim's ForceReporter labels of a contact element's record (6 per body).

        ``<force>.<body>.force.X`` ... ``.torque.Z`` per geometry for a
        HuntCrossleyForce, ``<force>.Sphere...``/``<force>.HalfSpace...`` for a
        SmoothSphereHalfSpaceForce, ``<force>.Ellipsoid...``/``.HalfSpace...``
        for an EllipsoidContact.
        """
        if hasattr(el, "contact_parameters"):
            parts = [self.geometry[g].body for cp in el.contact_parameters for g in cp.geometry]
        elif hasattr(el, "sphere"):
            parts = ["Sphere", "HalfSpace"]
        elif hasattr(el, "ellipsoid"):
            parts = ["Ellipsoid", "HalfSpace"]
        else:
            raise TypeError(f"'{el.name}' is not a contact element")
        return [f"{el.name}.{p}.{kind}.{c}" for p in parts for kind in ("force", "torque")
                for c in "XYZ"]

    @cached_property
    def contact_function(self) -> tuple[list[str], ca.Function]:
        """(labels, casadi ``(q, qd) -> values``): every contact element's record, OpenSim's labels.

        Values are forces (N) and torques about the body origin (N·m) on each
        body of each contact element, ground frame (see :meth:`record_labels`).
        """
        labels, rows = [], []
        for el in self.contact_elements():
            labels += self.record_labels(el)
            rows.append(self.body_force_record(el)[1])
        out = ca.vertcat(*rows) if rows else ca.SX(0, 1)
        return labels, ca.Function("contact_forces", [self.q, self.qd], [out], ["q", "qd"], ["record"])

    def contact_forces(self, Q, Qd) -> tuple[list[str], np.ndarray]:
        """(labels, (N, n_labels)): contact records at (Q, Qd) (see :attr:`contact_function`)."""
        labels, f = self.contact_function
        if not labels:
            return labels, np.zeros((np.atleast_2d(Q).shape[0], 0))
        return labels, self._run(f, Q, Qd)

    # ------------------------------------------------------- numeric
    def _run(self, f: ca.Function, Q, Qd) -> np.ndarray:
        Q = np.atleast_2d(np.asarray(Q, dtype=float))
        Qd = np.atleast_2d(np.asarray(Qd, dtype=float))
        if Q.shape != Qd.shape or Q.shape[1] != self.nq:
            raise ValueError(f"expected Q and Qd of shape (N, {self.nq}), got {Q.shape} and {Qd.shape}")
        (out,) = evaluate_frames(f, [Q, Qd])
        return out

    def generalized_forces(self, Q, Qd) -> np.ndarray:
        """(N, nq) generalized forces the elements apply (N·m / N) at (Q, Qd) (rad, m; rad/s, m/s)."""
        return self._run(self.function, Q, Qd)

    def element_forces(self, name: str, Q, Qd) -> np.ndarray:
        """(N, nq) generalized forces of one element."""
        return self._run(self.element_function(name), Q, Qd)

    def body_forces(self, name: str, Q, Qd) -> tuple[list[str], np.ndarray]:
        """(bodies, (N, n_bodies, 6)): OpenSim's record of a body-force element (see :meth:`body_force_record`)."""
        for el in self.elements:
            if el.name == name:
                bodies, expr = self.body_force_record(el)
                f = ca.Function(f"record_{name}", [self.q, self.qd], [expr])
                out = self._run(f, Q, Qd)
                return bodies, out.reshape(out.shape[0], len(bodies), 6)
        raise KeyError(f"no applied force element '{name}'")


def path_spring_lengths(model, q=None) -> dict[str, float]:
    """Path length (m) of every PathSpring of ``model`` at pose ``q`` (default: the default pose)."""
    springs = [f for f in model.forces if isinstance(f, PathSpring)]
    if not springs:
        return {}
    km = KinematicModel(model)
    L = ca.vertcat(*[path_length(f.path, km.poses, km.qs) for f in springs])
    q = model.default_q() if q is None else np.asarray(q, dtype=float)
    vals = np.asarray(ca.Function("path_spring_lengths", [km.q], [L])(q)).ravel()
    return {f.name: float(v) for f, v in zip(springs, vals)}


def generalized_forces(model, exclude: Sequence[str] = ()) -> ca.Function:
    """``(q, qd) -> tau`` (nq,): generalized forces of a model's force elements (see :class:`ForceSet`)."""
    return ForceSet(model, exclude=exclude).function
