"""Equations of motion of a footms model, derived from the symbolic kinematics.

Inverse dynamics (generalized forces from motion and loads)::

    tau(q, u, udot, ext) = sum_bodies  J_c^T m (a_c - g)
                                     + J_w^T (I_G alpha + w x I_G w)
                         - sum_loads (J_P^T F + J_w^T M)

with ``J_c`` the Jacobian of a body's mass centre, ``w`` its angular
velocity ``vee(R^T Rdot)`` (here in the body frame, so the inertia about the
COM is constant), ``alpha = dw/dt``, ``g`` the model gravity, and for each
external load a force ``F`` applied at a point ``P`` that moves with its body
plus a couple ``M``. Velocities and accelerations come from CasADi
directional derivatives of the same pose expressions the kinematics uses
(``d/dt f(q) = df/dq N(q) u``), so every joint type, including the CustomJoint
spline couplings of the knee, is handled exactly.

This is Simbody's ``calcResidualForceIgnoringConstraints`` (what OpenSim's
InverseDynamicsSolver calls), in Simbody's generalized speeds ``u``: the
coordinate rates for every joint except OpenSim's BallJoint and FreeJoint,
whose rotational speeds are the angular velocity of the child frame in the
parent frame, expressed in the parent frame (Free: translational speeds
the origin's velocity in the parent frame). Then ``qdot = N(q) u``
(:func:`footms.engine.frames.kinematic_matrix`), every velocity is taken
along ``N u``, and ``tau`` is conjugate to ``u`` (``tau = J_u^T F``), as
OpenSim reports it. OpenSim's InverseDynamicsTool fills ``u`` and ``udot``
with the first and second time derivatives of each coordinate's spline, also
for Ball/Free joints; pass the same to get its numbers.

Units: SI throughout. q in rad/m, u in rad/s or m/s, udot in rad/s^2 or
m/s^2; forces N, points m, moments N·m; tau in N·m (rotational coordinates)
or N (translational).

>>> dyn = Dynamics(km, loads=[AppliedLoad("calcn_r")])
>>> tau = dyn.inverse_dynamics(Q, U, Udot, ext)  # (N, nq)
>>> M = dyn.mass_matrix(Q)                         # (N, nq, nq)
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import casadi as ca
import numpy as np

from footms.model import Model

from footms.engine.batch import evaluate_frames
from footms.engine.compile import cached_function, model_digest
from footms.engine.kinematic_model import KinematicModel

__all__ = ["AppliedLoad", "Dynamics", "inertia_matrix"]

#: Numbers per external load in the ``ext`` input: force (3), point (3), moment (3).
LOAD_SIZE = 9


@dataclass(frozen=True)
class AppliedLoad:
    """Where an external load acts and in which frames its data are given.

    Attributes
    ----------
    body : str
        Body the load is applied to (OpenSim ``applied_to_body``).
    force_frame : str
        Frame (body name or ``'ground'``) in which the force and the moment
        are expressed (OpenSim ``force_expressed_in_body``).
    point_frame : str or None
        Frame in which the point of application is expressed (OpenSim
        ``point_expressed_in_body``). ``None``: there is no point, the force
        acts at the origin of ``body`` (the point data are then ignored).
    """

    body: str
    force_frame: str = "ground"
    point_frame: Optional[str] = "ground"


def inertia_matrix(inertia) -> np.ndarray:
    """3x3 inertia matrix from OpenSim's ``(Ixx, Iyy, Izz, Ixy, Ixz, Iyz)`` (kg m^2)."""
    xx, yy, zz, xy, xz, yz = np.asarray(inertia, dtype=float)
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def _vee_skew(S: ca.SX) -> ca.SX:
    """Axial vector of the skew-symmetric part of a 3x3 matrix."""
    return 0.5 * ca.vertcat(S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1])


def _batch(arr, n: Optional[int], width: int, what: str) -> np.ndarray:
    a = np.asarray(arr, dtype=float)
    if a.ndim == 1:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != width or (n is not None and a.shape[0] != n):
        want = f"({n if n is not None else 'N'}, {width})"
        raise ValueError(f"{what}: expected an array of shape {want}, got {a.shape}")
    return a


class Dynamics:
    """Compiled equations of motion of a model, with optional external loads.

    Parameters
    ----------
    model : KinematicModel or Model
        The symbolic kinematics (a :class:`Model` is wrapped in a new
        :class:`KinematicModel`). Reusing the KinematicModel shares its
        pose expressions.
    loads : sequence of AppliedLoad
        External loads, in the order of the ``ext`` input.
    gravity : array (3,), optional
        Gravity in ground, m/s^2; default the model's gravity.

    Notes
    -----
    The compiled CasADi function ``function`` maps
    ``(q (nq), u (nq), udot (nq), ext (9 * n_loads))`` to ``tau (nq)``;
    ``ext`` holds, for each load, ``[F (3), P (3), M (3)]`` in the load's
    frames (``force_frame`` for F and M, ``point_frame`` for P).
    """

    def __init__(self, model, loads: Sequence[AppliedLoad] = (), gravity=None):
        km = model if isinstance(model, KinematicModel) else KinematicModel(model)
        self.km: KinematicModel = km
        self.model: Model = km.model
        self.coordinate_names: list[str] = list(km.coordinate_names)
        self.nq: int = km.nq
        self.loads: list[AppliedLoad] = list(loads)
        g = self.model.gravity if gravity is None else gravity
        self.gravity = np.asarray(g, dtype=float).reshape(3)
        frames = km.frame_names
        for ld in self.loads:
            for what, name in (("body", ld.body), ("force_frame", ld.force_frame),
                               ("point_frame", ld.point_frame)):
                if name is not None and name not in frames:
                    raise ValueError(
                        f"external load {what} '{name}' is not a body of model "
                        f"'{self.model.name}'; bodies: {', '.join(km.body_names)}"
                    )
        self.u = ca.SX.sym("u", self.nq)
        self.udot = ca.SX.sym("udot", self.nq)
        self.qd, self.qdd = self.u, self.udot  # the names of footms < 0.x (u = qdot for most joints)
        self.ext = ca.SX.sym("ext", LOAD_SIZE * len(self.loads))
        self._cache: dict = {}

    # --------------------------------------------------------- expressions
    def _tau_expr(self, gravity: np.ndarray, with_loads: bool) -> ca.SX:
        """tau = sum_b J_c^T m (a_c - g) + J_w^T (I alpha + w x I w) [- sum_k J_P^T F + J_w^T M].

        All time derivatives are taken in a few stacked directional
        derivatives (one forward sweep for velocities, two for
        accelerations, one reverse sweep for the J^T products), which keeps
        the symbolic build fast for large models.
        """
        q, u, udot = self.km.q, self.u, self.udot
        qdot = self.km.qdot_expr(u)
        poses = self.km.poses
        massive = []
        for name in self.km.body_names:
            body = self.model.bodies.get(name)
            if body is None:
                continue
            Ib = inertia_matrix(body.inertia)
            if float(body.mass) == 0.0 and not Ib.any():
                continue
            massive.append((name, float(body.mass), Ib, np.asarray(body.mass_center, dtype=float)))
        loads = self.loads if with_loads else []
        if not massive and not loads:
            return ca.SX.zeros(self.nq, 1)
        rot_names = list(dict.fromkeys([b[0] for b in massive] + [ld.body for ld in loads]))
        coms = [poses[n][1] + poses[n][0] @ ca.DM(c.reshape(3, 1)) for n, _, _, c in massive]
        origins = [poses[ld.body][1] for ld in loads]
        X = ca.vertcat(*coms, *origins, *[ca.reshape(poses[n][0], 9, 1) for n in rot_names])
        Xd = ca.jtimes(X, q, qdot)  # one forward sweep: all velocities
        nb, nl = len(massive), len(loads)
        com_vel = [Xd[3 * i: 3 * i + 3] for i in range(nb)]
        org_vel = [Xd[3 * (nb + k): 3 * (nb + k) + 3] for k in range(nl)]
        off = 3 * (nb + nl)
        Rdot = {n: ca.reshape(Xd[off + 9 * i: off + 9 * i + 9], 3, 3) for i, n in enumerate(rot_names)}
        # body-frame angular velocities of the massive bodies: w = vee(R^T Rdot)
        w_body = [_vee_skew(poses[n][0].T @ Rdot[n]) for n, _, _, _ in massive]
        VW = ca.vertcat(*com_vel, *w_body)  # linear in u
        acc = ca.jtimes(VW, q, qdot) + ca.jtimes(VW, u, udot)
        g = ca.DM(np.asarray(gravity, dtype=float).reshape(3, 1))
        forces, moments = [], []
        for i, (_, m, Ib, _) in enumerate(massive):
            a = acc[3 * i: 3 * i + 3]
            alpha = acc[3 * (nb + i): 3 * (nb + i) + 3]
            w = w_body[i]
            I = ca.DM(Ib)
            forces.append(m * (a - g))
            moments.append(I @ alpha + ca.cross(w, I @ w))
        rows, seeds = [VW], [ca.vertcat(*forces, *moments)]
        if loads:
            # ground-frame angular velocities of the loaded bodies: w = vee(Rdot R^T)
            w_g = [_vee_skew(Rdot[ld.body] @ poses[ld.body][0].T) for ld in loads]
            lf, lm = [], []
            for k, ld in enumerate(loads):
                e = self.ext[LOAD_SIZE * k: LOAD_SIZE * (k + 1)]
                Rf = poses[ld.force_frame][0]
                F = Rf @ e[0:3]
                M = Rf @ e[6:9]
                if ld.point_frame is None:
                    r = ca.SX.zeros(3, 1)
                else:
                    Rp, pp = poses[ld.point_frame]
                    r = pp + Rp @ e[3:6] - origins[k]  # body origin -> P, ground frame
                lf.append(-F)
                lm.append(-(ca.cross(r, F) + M))
            rows.append(ca.vertcat(*org_vel, *w_g))
            seeds.append(ca.vertcat(*lf, *lm))
        # one reverse sweep: sum of J^T (force, moment) over bodies and loads
        return ca.jtimes(ca.vertcat(*rows), u, ca.vertcat(*seeds), True)

    # ------------------------------------------------------------ compiled
    def _function(self, key: str, build, native: bool = False) -> ca.Function:
        """The function ``key``: built once per process, from the on-disk cache across processes."""
        f = self._cache.get((key, native))
        if f is None:
            content = (self.km.digest, "Dynamics", key, model_digest(self.loads), self.gravity)
            f = cached_function(build, content, native=native)
            self._cache[(key, native)] = f
        return f

    def _id_build(self) -> ca.Function:
        tau = self._tau_expr(self.gravity, True)
        return ca.Function("inverse_dynamics", [self.km.q, self.u, self.udot, self.ext], [tau],
                           ["q", "u", "udot", "ext"], ["tau"])

    @property
    def function(self) -> ca.Function:
        """Compiled ``(q, u, udot, ext) -> tau`` (see class notes); native code when the cache has it
        (no derivatives then: build expressions with :attr:`expression_function`)."""
        return self._function("id", self._id_build, native=True)

    @property
    def expression_function(self) -> ca.Function:
        """``(q, u, udot, ext) -> tau`` as CasADi expressions, never native code: for building other
        functions from it that are differentiated (forward dynamics' residual, calibration)."""
        return self._function("id", self._id_build, native=False)

    @property
    def mass_matrix_function(self) -> ca.Function:
        """Compiled ``q -> M(q)`` (nq x nq, symmetric): d tau / d udot."""
        def build():
            tau = self._tau_expr(np.zeros(3), False)
            M = ca.jacobian(tau, self.udot)
            M = ca.substitute(M, ca.vertcat(self.u, self.udot), ca.SX.zeros(2 * self.nq, 1))
            return ca.Function("mass_matrix", [self.km.q], [M], ["q"], ["M"])
        return self._function("M", build)

    @property
    def bias_function(self) -> ca.Function:
        """Compiled ``(q, u) -> C(q, u) u + G(q)``: tau at udot = 0 without loads."""
        def build():
            tau = self._tau_expr(self.gravity, False)
            b = ca.substitute(tau, self.udot, ca.SX.zeros(self.nq, 1))
            return ca.Function("bias", [self.km.q, self.u], [b], ["q", "u"], ["bias"])
        return self._function("bias", build)

    # ---------------------------------------------------------- evaluation
    def _run(self, f: ca.Function, args: list[np.ndarray]) -> np.ndarray:
        """The output of ``f`` at the frames of ``args`` (each (N, ...)): (N, numel), column-major per frame."""
        (out,) = evaluate_frames(f, args)
        return out

    def inverse_dynamics(self, Q, Qd, Qdd, ext=None) -> np.ndarray:
        """Generalized forces (N, nq) conjugate to the speeds u: N·m (rotational), N (translational).

        Parameters
        ----------
        Q, Qd, Qdd : array (N, nq) or (nq,)
            Coordinates (rad, m), the generalized speeds u and their time
            derivatives, in ``coordinate_names`` order. u is the coordinate
            rates except for Ball/Free joint rotations (angular velocity in
            the parent frame, rad/s); :meth:`KinematicModel.speeds_from_rates`
            converts. OpenSim's InverseDynamicsTool passes the coordinate
            rates there too.
        ext : array (N, n_loads, 9) or (N, 9 * n_loads), optional
            Per load ``[F, P, M]`` (N, m, N·m) in the load's frames; zeros
            when omitted.
        """
        Q = _batch(Q, None, self.nq, "Q")
        n = Q.shape[0]
        Qd = _batch(Qd, n, self.nq, "Qd")
        Qdd = _batch(Qdd, n, self.nq, "Qdd")
        ne = LOAD_SIZE * len(self.loads)
        if ext is None:
            E = np.zeros((n, ne))
        else:
            E = _batch(np.asarray(ext, dtype=float).reshape(n, -1) if np.size(ext) else
                       np.zeros((n, 0)), n, ne, "ext")
        return self._run(self.function, [Q, Qd, Qdd, E])

    def mass_matrix(self, Q) -> np.ndarray:
        """Mass matrix M(q), (N, nq, nq), kg m^2 / kg m / kg entries."""
        Q = _batch(Q, None, self.nq, "Q")
        n = Q.shape[0]
        out = self._run(self.mass_matrix_function, [Q])  # (n, nq * nq), column-major
        return out.reshape(n, self.nq, self.nq).transpose(0, 2, 1)

    def bias_forces(self, Q, Qd) -> np.ndarray:
        """Coriolis, centrifugal and gravity terms C(q, u) u + G(q), (N, nq); ``Qd`` holds u."""
        Q = _batch(Q, None, self.nq, "Q")
        n = Q.shape[0]
        Qd = _batch(Qd, n, self.nq, "Qd")
        return self._run(self.bias_function, [Q, Qd])

    def gravity_forces(self, Q) -> np.ndarray:
        """G(q) (N, nq): generalized forces that hold the model still against gravity."""
        Q = _batch(Q, None, self.nq, "Q")
        return self.bias_forces(Q, np.zeros_like(Q))
