"""Rotation matrices as CasADi expressions (and numpy for constant frames)."""
from __future__ import annotations

import casadi as ca
import numpy as np

from footms.model.frames import xyz_matrix as body_fixed_xyz_np  # numpy R = Rx Ry Rz, one definition

__all__ = ["axis_angle", "body_fixed_xyz", "body_fixed_xyz_np", "transform_np"]


def axis_angle(axis, angle):
    """Rotation by ``angle`` (rad) about the unit ``axis`` (Rodrigues), 3x3 CasADi.

    ``axis`` (3,) float (normalised here), ``angle`` a scalar float or SX, rad;
    returns a (3, 3) SX matrix that maps vectors of the rotated frame into the
    frame ``axis`` is expressed in.
    """
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    angle = ca.SX(angle)
    c, s = ca.cos(angle), ca.sin(angle)
    for i in range(3):
        if np.array_equal(a, np.eye(3)[i]):  # principal axis: keep exact zeros
            j, k = (i + 1) % 3, (i + 2) % 3
            R = ca.SX.eye(3)
            R[j, j] = c
            R[k, k] = c
            R[j, k] = -s
            R[k, j] = s
            return R
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return ca.SX.eye(3) * c + s * ca.SX(K) + (1 - c) * ca.SX(np.outer(a, a))


def body_fixed_xyz(a, b, c):
    """Body-fixed X-Y-Z rotation of CasADi angles ``a``, ``b``, ``c`` (scalar SX, rad): (3, 3) SX."""
    return axis_angle([1, 0, 0], a) @ axis_angle([0, 1, 0], b) @ axis_angle([0, 0, 1], c)


def transform_np(translation, orientation) -> tuple[np.ndarray, np.ndarray]:
    """(R, p) of an offset frame from its translation and body-fixed XYZ orientation.

    ``translation`` (3,) float, m, and ``orientation`` (3,) float, rad, both in
    the parent frame (OpenSim's ``translation`` / ``orientation`` properties);
    returns R (3, 3) float and p (3,) float, m, with ``x_parent = R @ x_frame + p``.
    """
    return body_fixed_xyz_np(orientation), np.asarray(translation, dtype=float)
