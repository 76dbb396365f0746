"""Forward kinematics of a footms model as CasADi expressions of q.

Each body's pose in ground is ``(R, p)``: ``R`` rotates body-frame vectors
into ground, ``p`` is the body origin in ground (m). For a joint with
parent frame F (on the parent body P) and child frame M (on the child C):
``X_GC = X_GP * X_PF * X_FM(q) * inv(X_CM)``, as in Simbody.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from footms.model import Joint, Model

from footms.engine.functions import function_expr
from footms.engine.rotations import axis_angle, body_fixed_xyz, transform_np

__all__ = ["joint_transform", "body_poses", "BodyPoses", "joint_local_transform", "path_root", "joint_kinematic_matrix", "kinematic_matrix",
           "ANGULAR_VELOCITY_JOINTS"]

#: Joint types whose rotational generalized speeds are the angular velocity of M in F,
#: expressed in F (Simbody's Ball and Free mobilizers), not the coordinate rates.
ANGULAR_VELOCITY_JOINTS = ("BallJoint", "FreeJoint")


def _zero3():
    return ca.SX.zeros(3, 1)


def _is_zero(v) -> bool:
    """True when ``v`` is the constant 0 (an SX/DM expression or a number)."""
    if isinstance(v, (ca.SX, ca.DM)):
        return v.is_scalar() and v.is_zero()
    return isinstance(v, (int, float)) and v == 0.0


def joint_transform(joint: Joint, qs: dict[str, ca.SX]):
    """X_FM of a joint: rotation (3x3) and translation (3,) of M in F."""
    t = joint.type
    q = [qs[c.name] for c in joint.coordinates]
    if t == "CustomJoint":
        vals = []
        for ta in joint.transform_axes:
            if len(ta.coordinates) > 1:
                arg = [qs[c] for c in ta.coordinates]
            else:
                arg = qs[ta.coordinates[0]] if ta.coordinates else ca.SX(0)
            vals.append(function_expr(ta.function, arg))
        # an axis whose function is the constant 0 (most of a CustomJoint's six) turns or moves
        # nothing: skipped, the expression is the one multiplying by the identity would simplify to
        R = None  # the identity
        for ta, v in zip(joint.transform_axes[:3], vals[:3]):
            if not _is_zero(v):
                A = axis_angle(ta.axis, v)
                R = A if R is None else R @ A
        R = ca.SX.eye(3) if R is None else R
        p = _zero3()
        for ta, v in zip(joint.transform_axes[3:], vals[3:]):
            if not _is_zero(v):
                a = np.asarray(ta.axis, dtype=float)
                p = p + v * (a / np.linalg.norm(a))
        return R, p
    if t == "WeldJoint":
        return ca.SX.eye(3), _zero3()
    if t == "PinJoint":
        return axis_angle([0, 0, 1], q[0]), _zero3()
    if t == "SliderJoint":
        return ca.SX.eye(3), ca.vertcat(q[0], 0, 0)
    if t == "UniversalJoint":
        return axis_angle([1, 0, 0], q[0]) @ axis_angle([0, 1, 0], q[1]), _zero3()
    if t in ("BallJoint", "GimbalJoint"):
        return body_fixed_xyz(q[0], q[1], q[2]), _zero3()
    if t == "FreeJoint":
        return body_fixed_xyz(q[0], q[1], q[2]), ca.vertcat(q[3], q[4], q[5])
    if t == "PlanarJoint":
        return axis_angle([0, 0, 1], q[0]), ca.vertcat(q[1], q[2], 0)
    raise NotImplementedError(f"joint type {t}")


class BodyPoses(dict):
    """Poses ``name -> (R (3x3 SX), p (3x1 SX, m))`` of the bodies and offset frames of a model in the
    frame of the body ``root`` (default ``ground``), each built when first looked up.

    A path's length needs only the bodies its points, wrap objects and frames are on: the
    expressions of the others are never built; and a length is the same in every frame, so it
    can be taken in the frame of a body near its points (:func:`path_root`), without the joints
    between that body and ground (the pelvis' six coordinates, the hip and knee for the foot
    muscles). A body below ``root`` gets ``X_RC = X_RP * X_PF * X_FM(q) * inv(X_CM)`` (with ``root``
    ground, the expression :func:`body_poses` builds); one on ``root``'s chain to ground the inverse
    of its child's joint transform, ``X_RP = X_RC * inv(X_PC)``. :meth:`complete` builds the rest;
    ``in``, ``len`` and iteration see the poses built so far.
    """

    def __init__(self, model: Model, qs: dict[str, ca.SX], root: str = "ground"):
        super().__init__({root: (ca.SX.eye(3), _zero3())})
        self.model = model
        self.qs = qs
        self.root = root
        self._joints = {j.child_body: j for j in model.ordered_joints()}
        self._up: dict[str, str] = {}  # ancestor of root -> its child on root's chain
        b = root
        while b in self._joints and len(self._up) <= len(self._joints):
            self._up[self._joints[b].parent_body] = b
            b = self._joints[b].parent_body

    def __missing__(self, name: str):
        j = self._joints.get(name)
        if name in self._up:  # above root: through the inverse of the joint to its child on root's chain
            c = self._up[name]
            Rrc, prc = self[c]
            Rpc, ppc = joint_local_transform(self._joints[c], self.qs)
            Rcp = Rpc.T
            pose = (Rrc @ Rcp, prc - Rrc @ (Rcp @ ppc))
        elif j is not None:
            RP, pP = self[j.parent_body]
            RPF, pPF = transform_np(j.parent_frame.translation, j.parent_frame.orientation)
            RCM, pCM = transform_np(j.child_frame.translation, j.child_frame.orientation)
            RFM, pFM = joint_transform(j, self.qs)
            RGF = RP @ RPF
            pGF = pP + RP @ pPF
            RGM = RGF @ RFM
            pGM = pGF + RGF @ pFM
            RMC = RCM.T
            RGC = RGM @ RMC
            pGC = pGM - RGC @ pCM
            pose = (RGC, pGC)
        elif name in self.model.frames:  # PhysicalOffsetFrames outside joints, keyed by their path
            body, Rb, pb = self.model.frame_in_body(name)
            RB, oB = self[body]
            pose = (RB @ Rb, oB + RB @ pb)
        else:
            raise KeyError(name)
        self[name] = pose
        return pose

    def complete(self) -> "BodyPoses":
        """Build every pose (bodies in the multibody tree's order, then the offset frames); returns self."""
        for name in self._joints:
            self[name]  # noqa: B018 - built on lookup
        for path in self.model.frames:
            self[path]  # noqa: B018
        return self


def joint_local_transform(joint: Joint, qs: dict[str, ca.SX]) -> tuple[ca.SX, ca.SX]:
    """X_PC of a joint: the child body's rotation (3x3 SX) and origin (3x1 SX, m) in its parent body."""
    RPF, pPF = transform_np(joint.parent_frame.translation, joint.parent_frame.orientation)
    RCM, pCM = transform_np(joint.child_frame.translation, joint.child_frame.orientation)
    RFM, pFM = joint_transform(joint, qs)
    RPC = ca.SX(RPF) @ RFM @ ca.SX(RCM.T)
    return RPC, ca.SX(pPF) + ca.SX(RPF) @ pFM - RPC @ ca.SX(pCM)


def path_root(model: Model, frames) -> str:
    """The body (or ``ground``) nearest, in joints, to the bodies of ``frames`` (bodies or offset-frame
    paths, one entry per path point: a multiset); the first in the tree's order on a tie."""
    near: dict[str, set] = {}
    for j in model.joints:
        near.setdefault(j.child_body, set()).add(j.parent_body)
        near.setdefault(j.parent_body, set()).add(j.child_body)
    weight: dict[str, int] = {}
    for name in frames:
        body = model.frame_in_body(name)[0] if name in model.frames else name
        weight[body] = weight.get(body, 0) + 1
    best, best_cost = "ground", None
    for cand in ["ground"] + [j.child_body for j in model.ordered_joints()]:
        dist, front = {cand: 0}, [cand]
        while front:  # breadth first over the joint tree
            nxt = []
            for b in front:
                for n in near.get(b, ()):
                    if n not in dist:
                        dist[n] = dist[b] + 1
                        nxt.append(n)
            front = nxt
        if any(b not in dist for b in weight):
            continue  # a body of the paths not connected to it
        cost = sum(w * dist[b] for b, w in weight.items())
        if best_cost is None or cost < best_cost:
            best, best_cost = cand, cost
    return best


def body_poses(model: Model, qs: dict[str, ca.SX]) -> dict[str, tuple[ca.SX, ca.SX]]:
    """Pose (R_G, p_G) of every body, of ``ground`` and of every frame in ``model.frames`` (by path)."""
    return BodyPoses(model, qs).complete()


def _xyz_rates_from_parent_angular_velocity(a, b) -> ca.SX:
    """N with qdot = N w_F for body-fixed X-Y-Z angles (a, b, c); w_F in the parent frame F.

    From w_F = qdot_a x + qdot_b Rx(a) y + qdot_c Rx(a) Ry(b) z (singular at
    cos b = 0, as Simbody's Euler-angle Ball and Free mobilizers are).
    """
    sa, ca_ = ca.sin(a), ca.cos(a)
    sb, cb = ca.sin(b), ca.cos(b)
    N = ca.SX.zeros(3, 3)
    N[0, 0] = 1
    N[0, 1] = sa * sb / cb
    N[0, 2] = -ca_ * sb / cb
    N[1, 1] = ca_
    N[1, 2] = sa
    N[2, 1] = -sa / cb
    N[2, 2] = ca_ / cb
    return N


def joint_kinematic_matrix(joint: Joint, qs: dict[str, ca.SX]):
    """The block N_j of ``qdot = N(q) u`` for one joint's coordinates, or None when it is identity.

    Simbody's Ball and Free mobilizers (OpenSim's BallJoint and FreeJoint,
    which OpenSim builds with Euler angles) take the angular velocity of the
    child frame M in the parent frame F, expressed in F, as their
    rotational speeds; Free's translational speeds are the velocity of M's
    origin in F, the translation rates. Every other joint has u = qdot.
    """
    if joint.type not in ANGULAR_VELOCITY_JOINTS:
        return None
    q = [qs[c.name] for c in joint.coordinates]
    n = len(q)
    N = ca.SX.eye(n)
    N[0:3, 0:3] = _xyz_rates_from_parent_angular_velocity(q[0], q[1])
    return N


def kinematic_matrix(model: Model, qs: dict[str, ca.SX], names: list[str]):
    """N(q) (nq x nq, SX) with ``qdot = N u`` in the order ``names``, or None when N = I."""
    blocks = []
    for j in model.joints:
        Nj = joint_kinematic_matrix(j, qs)
        if Nj is not None:
            blocks.append(([names.index(c.name) for c in j.coordinates], Nj))
    if not blocks:
        return None
    N = ca.SX.eye(len(names))
    for idx, Nj in blocks:
        for a, ia in enumerate(idx):
            for b, ib in enumerate(idx):
                N[ia, ib] = Nj[a, b]
    return N
