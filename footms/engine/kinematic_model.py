"""One symbolic model: compiled CasADi functions of q for a footms Model.

>>> km = KinematicModel(model)
>>> km.marker_positions(Q)        # (N, n_markers, 3), ground frame, m
>>> km.moment_arms(Q, "ankle_angle_r")   # (N, n_muscles), m

All inputs ``Q`` are arrays (N, n_coordinates) in the model's coordinate
order, SI units (rad, m); a single pose (n_coordinates,) is accepted too.
Every quantity derives from the same expression graph: body poses,
marker positions, path lengths, moment arms (OpenSim's generalized force per
unit tension, conjugate to the generalized speeds u and along OpenSim's
coupling vector where CoordinateCouplerConstraints couple coordinates) and
Jacobians.

Coupled models: ``Q`` always holds every coordinate; :meth:`complete` fills
the coupler-driven (dependent) ones from the independent ones, as OpenSim's
assembly does. Ball/Free joints: their rotational speeds are angular
velocities (``qdot = N(q) u``, :meth:`qdot_expr`), so moment arms about
their coordinates are ``-dL/du``, as OpenSim's.
"""
from __future__ import annotations

from functools import cached_property
from typing import Optional, Sequence

import casadi as ca
import numpy as np

from footms.model import Model, MovingPathPoint, check_interpreted

from footms.engine.batch import evaluate_frames
from footms.engine.compile import cached_function, model_digest
from footms.engine.constraints import complete_coordinates, coupler_residuals, coupling_vector
from footms.engine.frames import BodyPoses, kinematic_matrix, path_root
from footms.engine.paths import path_has_wraps, path_length, path_moment_potential, without_ignored_wraps

__all__ = ["KinematicModel"]


def _batch(Q, nq: int) -> np.ndarray:
    Q = np.asarray(Q, dtype=float)
    if Q.ndim == 1:
        Q = Q[None, :]
    if Q.ndim != 2 or Q.shape[1] != nq:
        raise ValueError(f"expected poses of shape (N, {nq}), got {Q.shape}")
    return Q


class KinematicModel:
    """Symbolic kinematics of ``model``; compiled functions are built on first use."""

    def __init__(self, model: Model):
        self.model = model
        self.coordinate_names: list[str] = model.coordinate_names
        self.nq = len(self.coordinate_names)
        self.q = ca.SX.sym("q", self.nq)
        self.qs = {n: self.q[i] for i, n in enumerate(self.coordinate_names)}
        self.body_names: list[str] = [j.child_body for j in model.ordered_joints()]
        self.marker_names: list[str] = list(model.markers)
        self.muscle_names: list[str] = list(model.muscles)
        self.path_actuator_names: list[str] = list(model.path_actuators)
        self.dependent_names: list[str] = model.dependent_coordinate_names
        self.independent_names: list[str] = model.independent_coordinate_names
        #: N(q) with qdot = N u (SX nq x nq), None when u = qdot for every coordinate
        self.N = kinematic_matrix(model, self.qs, self.coordinate_names)
        #: coordinates whose speed OpenSim holds at 0 (locked or prescribed)
        self.constrained_names: list[str] = [c.name for c in model.coordinates
                                             if c.locked or (c.prescribed and c.prescribed_function is not None)]
        #: content digest of the model (the key of its functions in the on-disk cache)
        self.digest: str = model_digest(model)
        self._cache: dict = {}

    @cached_property
    def poses(self) -> dict:
        """Ground pose (R (3x3 SX), p (3x1 SX, m)) of every body, of ``ground`` and of each offset frame.

        Built on first use: functions loaded from the on-disk cache need no expressions.
        """
        return self._poses_needed.complete()

    @cached_property
    def _poses_needed(self) -> BodyPoses:
        """The same poses, each built when a path first needs it (see :class:`~footms.engine.frames.BodyPoses`)."""
        return BodyPoses(self.model, self.qs)

    @property
    def frame_names(self) -> set[str]:
        """Names of the frames :attr:`poses` has: ``ground``, every body and offset frame path."""
        return {"ground", *self.body_names, *self.model.frames}

    # ---------------------------------------------------------- speeds
    def qdot_expr(self, u) -> ca.SX:
        """qdot = N(q) u as an expression (u an SX of size nq)."""
        return u if self.N is None else self.N @ u

    def speeds_from_rates(self, Q, Qdot) -> np.ndarray:
        """Generalized speeds u (N, nq) from coordinate rates: u = N(q)^-1 qdot (rad/s, m/s)."""
        Q = _batch(Q, self.nq)
        Qdot = _batch(Qdot, self.nq)
        if self.N is None:
            return Qdot.copy()
        f = self._function("Ninv", lambda: ca.Function("u_from_qdot", [self.q, self._aux],
                                                      [ca.solve(self.N, self._aux)]))
        return self._eval2(f, Q, Qdot)

    def rates_from_speeds(self, Q, U) -> np.ndarray:
        """Coordinate rates qdot = N(q) u (N, nq)."""
        Q = _batch(Q, self.nq)
        U = _batch(U, self.nq)
        if self.N is None:
            return U.copy()
        f = self._function("N", lambda: ca.Function("qdot_from_u", [self.q, self._aux], [self.N @ self._aux]))
        return self._eval2(f, Q, U)

    @cached_property
    def _aux(self) -> ca.SX:
        return ca.SX.sym("v", self.nq)

    def _eval2(self, f: ca.Function, A, B) -> np.ndarray:
        return evaluate_frames(f, [A, B])[0]

    # ---------------------------------------------------------- couplers
    @cached_property
    def completed_q_expr(self) -> ca.SX:
        """(nq,) q with the dependent coordinates replaced by their couplers' values."""
        full = complete_coordinates(self.model, self.qs)
        return ca.vertcat(*[full[n] for n in self.coordinate_names])

    def complete(self, Q) -> np.ndarray:
        """Poses (N, nq) with every coupler-driven coordinate set from the independent ones.

        The independent columns of ``Q`` are kept; dependent columns are
        overwritten (``q_dep = s f(q_ind)``, chains in order).
        """
        Q = _batch(Q, self.nq)
        if not self.dependent_names:
            return Q.copy()
        f = self._function("complete", lambda: ca.Function("complete", [self.q], [self.completed_q_expr]))
        (out,) = self.evaluate_many(f, Q)
        return out

    def coupler_errors(self, Q) -> np.ndarray:
        """(N, n_couplers) ``s f(q_ind) - q_dep`` of the enforced couplers (rad or m)."""
        r = coupler_residuals(self.model, self.qs)
        f = self._function("coupler_errors", lambda: ca.Function("coupler_errors", [self.q], [r]))
        (out,) = self.evaluate_many(f, Q)
        return out

    def generalized_force_function(self, paths: Optional[Sequence[str]] = None) -> ca.Function:
        """Compiled q -> (lengths (m,), generalized forces per unit tension (m x nq)): ``-dL/du``.

        The partial derivatives, one column per coordinate (no coupling):
        what the equations of motion use (static optimization); for moment
        arms as OpenSim reports them use :meth:`moment_arm_function`. For a
        wrapping path these are OpenSim's (the wrap points held on their
        bodies), not -dL/du.
        ``paths`` name muscles or path actuators (default: all muscles).
        """
        self._check("moment_arms")
        names = list(paths) if paths is not None else self.muscle_names
        key = "gf:" + "|".join(names)

        def build():
            return self._path_force_function("generalized_forces", names, self.generalized_force_expr)
        return self._function(key, build, native=True)

    @cached_property
    def coupling_basis_expr(self) -> ca.SX:
        """(nq, n_independent) speeds of every coordinate per unit speed of each independent one.

        ``u = B(q) u_ind`` on the couplers' velocity constraints: identity
        rows for the independent coordinates, the total derivative
        ``dq_dep/dq_ind`` for the dependent ones (in speeds: ``N^-1 dc/dq N``).
        """
        Jc = ca.jacobian(self.completed_q_expr, self.q)
        if self.N is not None:
            Jc = ca.solve(self.N, Jc @ self.N)
        idx = [self.coordinate_names.index(n) for n in self.independent_names]
        return ca.horzcat(*[Jc[:, i] for i in idx])

    def coupling_basis(self, Q) -> np.ndarray:
        """B(q) (N, nq, n_independent), see :attr:`coupling_basis_expr`."""
        f = self._function("basis", lambda: ca.Function("coupling_basis", [self.q], [self.coupling_basis_expr]))
        (out,) = self.evaluate_many(f, Q)
        return out.reshape(out.shape[0], self.nq, len(self.independent_names))

    def coupling_vector_expr(self, coordinate: str) -> Optional[ca.SX]:
        """OpenSim's coupling vector (nq,) for ``coordinate`` (None: the unit vector)."""
        return coupling_vector(self.model, self.q, self.qs, coordinate, self.N, self.constrained_names)

    # ---------------------------------------------------------- expressions
    def point_expr(self, body: str, location) -> ca.SX:
        """Ground position (3x1 SX) of a point fixed in ``body`` at ``location`` (m)."""
        R, p = self._poses_needed[body]
        return p + R @ ca.SX(np.asarray(location, dtype=float).reshape(3, 1))

    @cached_property
    def marker_expr(self) -> ca.SX:
        """(3*n_markers, 1) SX: stacked ground marker positions (x, y, z per marker, model order), m, of q."""
        pts = [self.point_expr(m.body, m.location) for m in self.model.markers.values()]
        return ca.vertcat(*pts) if pts else ca.SX(0, 1)

    @cached_property
    def length_expr(self) -> ca.SX:
        """(n_muscles, 1) SX: muscle-tendon (path) lengths, m, of q (model muscle order)."""
        return self.lengths_of(self.muscle_names) if self.muscle_names else ca.SX(0, 1)

    def _path_of(self, name: str):
        if name in self.model.muscles:
            return self.model.muscles[name].path
        return self.model.path_actuators[name].path

    def lengths_of(self, muscles: Sequence[str]) -> ca.SX:
        """Path lengths of muscles or path actuators (by name) as a CasADi column of the coordinates, m.

        Returns a (len(muscles), 1) SX in the order of ``muscles``.
        """
        root = self._shared_root([self._path_of(m) for m in muscles])
        return ca.vertcat(*[self.path_length_expr(self._path_of(m), m, root=root) for m in muscles])

    def path_length_expr(self, path, owner: Optional[str] = None, root: Optional[str] = None) -> ca.SX:
        """Length (m) of a path of this model (with its wrapping), an expression of q.

        ``owner`` (a muscle or actuator name) is named in errors. A path without wrapping is
        taken in the frame of the body ``root`` (default: the body nearest its points,
        :func:`~footms.engine.frames.path_root`): a length is the same in every frame, and there
        the joints between that body and ground are not in its expression.
        """
        path = without_ignored_wraps(path, self.model.wrap_objects, self.model.ignored_components)
        if not path_has_wraps(path):
            return path_length(path, self._poses_in(root or self._shared_root([path])), self.qs, owner=owner)
        return path_length(path, self._poses_needed, self.qs, self.model.wrap_objects, owner=owner)

    def _shared_root(self, paths) -> str:
        """The body nearest the points of the wrap-free ``paths`` (one frame for all: shared poses)."""
        frames = [p.frame if isinstance(p, MovingPathPoint) and getattr(p, "frame", None) else p.body
                  for path in paths if not path_has_wraps(path) for p in path.points]
        return path_root(self.model, frames) if frames else "ground"

    def _poses_in(self, root: str) -> BodyPoses:
        """Poses in the frame of ``root`` (ground: :attr:`_poses_needed`), built as they are needed."""
        if root == "ground":
            return self._poses_needed
        key = ("poses in", root)
        poses = self._cache.get(key)
        if poses is None:
            poses = self._cache[key] = BodyPoses(self.model, self.qs, root)
        return poses

    def path_moment_expr(self, path, owner: Optional[str] = None, root: Optional[str] = None):
        """A path's :class:`~footms.engine.paths.PathMoment`, its frozen data of q.

        -d(potential)/dq with the frozen symbols held at their values is
        OpenSim's generalized force per unit tension (see :mod:`footms.engine.paths`). A path
        without wrapping is taken in the frame of ``root`` (as :meth:`path_length_expr`).
        """
        path = without_ignored_wraps(path, self.model.wrap_objects, self.model.ignored_components)
        poses = self._poses_needed if path_has_wraps(path) else self._poses_in(root or self._shared_root([path]))
        return path_moment_potential(path, poses, self.qs, poses, self.qs,
                                     self.model.wrap_objects, owner=owner)

    def _path_force_function(self, name: str, names: Sequence[str], columns) -> ca.Function:
        """Compiled q -> (lengths (m,), columns(X)) for the paths ``names``.

        ``columns`` maps a vector X of path lengths (or, for wrapping paths,
        moment-arm potentials) to the output: its derivatives are OpenSim's
        generalized forces per unit tension. Wrapping paths are split in two
        Functions, the wrapping (of q, never differentiated) and the
        potential (of q and the wrapping's frozen data).
        """
        if not any(path_has_wraps(self._path_of(m)) for m in names):
            L = self.length_expr if list(names) == self.muscle_names else self.lengths_of(names)
            return ca.Function(name, [self.q], [L, columns(L)])
        root = self._shared_root([self._path_of(m) for m in names])
        parts = [self.path_moment_expr(self._path_of(m), m, root=root) for m in names]
        L = ca.vertcat(*[p.length for p in parts])
        phi = ca.vertcat(*[p.potential for p in parts])
        d = ca.vertcat(*[p.frozen for p in parts])
        dsym = ca.vertcat(*[p.frozen_sym for p in parts])
        wrapping = ca.Function(name + "_wrapping", [self.q], [L, d])
        arms = ca.Function(name + "_potential", [self.q, dsym], [columns(phi)])
        q = ca.MX.sym("q", self.nq)
        Lq, dq = wrapping(q)
        return ca.Function(name, [q], [Lq, arms(q, dq)])

    def _check(self, quantity: str) -> None:
        key = ("checked", quantity, frozenset(self.model.ignored_components))
        if key not in self._cache:  # once per quantity (the model's components are fixed for this km)
            check_interpreted(self.model, quantity)
            self._cache[key] = True

    # ------------------------------------------------------------ compiled
    def _function(self, key: str, build, native: bool = False) -> ca.Function:
        """The function ``key``: built once per process, from the on-disk cache across processes.

        ``native``: evaluated often enough to be worth native code
        (:func:`footms.engine.compile.cached_function`).
        """
        f = self._cache.get(key)
        if f is None:
            f = cached_function(build, (self.digest, "KinematicModel", key), native=native)
            self._cache[key] = f
        return f

    def _eval(self, f: ca.Function, Q) -> list[np.ndarray]:
        return self.evaluate_many(f, Q)

    def body_transforms(self, Q) -> np.ndarray:
        """(N, n_bodies, 4, 4) ground <- body homogeneous transforms (m)."""
        def build():
            cols = []
            for b in self.body_names:
                R, p = self.poses[b]
                cols.append(ca.vertcat(ca.reshape(R, 9, 1), p))
            return ca.Function("body_transforms", [self.q], [ca.vertcat(*cols)])
        (flat,) = self._eval(self._function("bodies", build), Q)
        n = flat.shape[0]
        nb = len(self.body_names)
        flat = flat.reshape(n, nb, 12)
        T = np.zeros((n, nb, 4, 4))
        T[:, :, :3, :3] = flat[:, :, :9].reshape(n, nb, 3, 3).transpose(0, 1, 3, 2)
        T[:, :, :3, 3] = flat[:, :, 9:]
        T[:, :, 3, 3] = 1.0
        return T

    def marker_positions(self, Q) -> np.ndarray:
        """(N, n_markers, 3) marker positions in ground (m)."""
        f = self._function("markers", lambda: ca.Function("markers", [self.q], [self.marker_expr]))
        (flat,) = self._eval(f, Q)
        return flat.reshape(flat.shape[0], len(self.marker_names), 3)

    def marker_jacobian_function(self, markers: Optional[Sequence[str]] = None) -> ca.Function:
        """Compiled q -> (positions (3m,), d positions / dq (3m x nq)) for chosen markers.

        With couplers, the markers of the completed pose (:meth:`complete`):
        the dependent coordinates' columns are zero and the independent ones
        carry the total derivative, which is what IK-like fits need.
        """
        names = list(markers) if markers is not None else self.marker_names
        key = "mjac:" + "|".join(names)

        def build():
            mk = self.model.markers
            x = ca.vertcat(*[self.point_expr(mk[n].body, mk[n].location) for n in names])
            if self.dependent_names:
                x = ca.substitute(x, self.q, self.completed_q_expr)
            return ca.Function("marker_jacobian", [self.q], [x, ca.jacobian(x, self.q)])
        return self._function(key, build)

    def muscle_lengths(self, Q) -> np.ndarray:
        """(N, n_muscles) muscle-tendon lengths (m).

        Raises UninterpretedComponentError when components footms does not
        interpret change the lengths, WrapNotSupported for a path over a WrapTorus.
        """
        self._check("lengths")
        f = self._function("lengths", lambda: ca.Function("lengths", [self.q], [self.length_expr]))
        (L,) = self._eval(f, Q)
        return L

    def generalized_force_expr(self, L: ca.SX) -> ca.SX:
        """(m, nq) generalized forces per unit tension of paths with lengths ``L``: -dL/dq N(q)."""
        J = ca.jacobian(L, self.q)
        return -(J @ self.N if self.N is not None else J)

    def moment_arm_function(self, coordinates: Sequence[str],
                            muscles: Optional[Sequence[str]] = None) -> ca.Function:
        """Compiled q -> (lengths (m,), moment arms (m x k)) about ``coordinates``.

        The moment arm is OpenSim's ``computeMomentArm``: the generalized
        force per unit tension (``-dL/du``, which is ``-dL/dq`` except for
        Ball/Free joint rotations) along OpenSim's coupling vector, which is
        the unit vector unless CoordinateCouplerConstraints couple the
        coordinate (see :mod:`footms.engine.constraints`). ``muscles`` may
        name path actuators too.

        Raises UninterpretedComponentError when components footms does not
        interpret (other constraints) change the moment arms, WrapNotSupported
        for a path over a WrapTorus.
        """
        self._check("moment_arms")
        mus = list(muscles) if muscles is not None else self.muscle_names
        unknown = [m for m in mus if m not in self.model.muscles and m not in self.model.path_actuators]
        if unknown:
            raise KeyError(f"model '{self.model.name}' has no muscle(s): {', '.join(unknown)}")
        idx = [self.model.coordinate_index(c) for c in coordinates]
        key = "ma:" + "|".join(mus) + ":" + "|".join(coordinates)

        def build():
            cvecs = [self.coupling_vector_expr(c) for c in coordinates]
            if self.N is None and all(v is None for v in cvecs):
                qk = ca.vertcat(*[self.q[i] for i in idx])
                return self._path_force_function("moment_arms", mus, lambda X: -ca.jacobian(X, qk))

            def columns(X):
                F = self.generalized_force_expr(X)
                return ca.horzcat(*[F[:, i] if v is None else F @ v for i, v in zip(idx, cvecs)])
            return self._path_force_function("moment_arms", mus, columns)
        return self._function(key, build, native=True)

    def moment_arms(self, Q, coordinate: str, muscles: Optional[Sequence[str]] = None) -> np.ndarray:
        """(N, n_muscles) moment arms (m) about ``coordinate`` (see :meth:`moment_arm_function`)."""
        _, MA = self.evaluate_many(self.moment_arm_function([coordinate], muscles), Q)
        return MA

    def evaluate_many(self, f: ca.Function, Q) -> list[np.ndarray]:
        """Evaluate a compiled function of q over N poses; returns each output stacked (N, ...)."""
        Q = _batch(Q, self.nq)
        n = Q.shape[0]
        res = []
        for j, out in enumerate(evaluate_frames(f, [Q])):
            r, c = f.size_out(j)
            res.append(out.reshape(n, c, r).transpose(0, 2, 1) if c > 1 else out)
        return res
