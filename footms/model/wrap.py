"""Wrap objects and path wraps with OpenSim semantics (plain data, no math).

A wrap object is a surface fixed in a body (or ground) frame: its own frame
W is placed in the body frame B by ``translation`` (m, origin of W in B) and
``xyz_body_rotation`` (rad, body-fixed X-Y-Z sequence, as OpenSim's
``setRotationToBodyFixedXYZ``). In W:

* ``WrapCylinder``: axis along Z through the origin, ``radius`` (m); wrapping
  is considered only where the tangent points lie within ``length`` (m),
  centred on the origin;
* ``WrapSphere``: centred on the origin, ``radius`` (m);
* ``WrapEllipsoid``: centred on the origin, semi-axes ``dimensions`` (m)
  along X, Y, Z;
* ``WrapTorus``: in the XY plane, ``inner_radius`` (tube) and
  ``outer_radius`` (m).

``quadrant`` restricts wrapping to one side of W (``"+x"``, ``"-y"``, ...;
``"all"`` for no restriction), as in OpenSim. An inactive object
(``active=False``) is skipped by every path.

A path lists the objects it may wrap over as :class:`PathWrap` items, in
order (OpenSim's PathWrapSet); ``range`` holds 1-based indices of the first
and last path point to consider (``-1`` means the first or the last point).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Union

import numpy as np

from footms.model.frames import xyz_matrix

__all__ = [
    "WrapObject",
    "WrapCylinder",
    "WrapSphere",
    "WrapEllipsoid",
    "WrapTorus",
    "AnyWrapObject",
    "PathWrap",
    "WRAP_TYPES",
    "WRAP_METHODS",
    "quadrant_axis_sign",
    "wrap_problems",
    "scale_wrap_object",
]

WRAP_METHODS = ("hybrid", "midpoint", "axial")

_QUADRANTS = {
    **{t: (0, -1) for t in ("-x", "-X")},
    **{t: (0, 1) for t in ("x", "+x", "X", "+X")},
    **{t: (1, -1) for t in ("-y", "-Y")},
    **{t: (1, 1) for t in ("y", "+y", "Y", "+Y")},
    **{t: (2, -1) for t in ("-z", "-Z")},
    **{t: (2, 1) for t in ("z", "+z", "Z", "+Z")},
    **{t: (-1, 0) for t in ("all", "ALL", "All", "Unassigned")},
}


def quadrant_axis_sign(quadrant: str) -> tuple[int, int]:
    """OpenSim's reading of a wrap object's ``quadrant``.

    Returns ``(axis, sign)``: axis 0, 1, 2 for X, Y, Z and sign -1 or +1
    for a constrained object; ``(-1, 0)`` for ``"all"`` (or OpenSim's
    unassigned default). Raises ValueError for any other text, as OpenSim
    does (it accepts x, +x, X, +X, -x, -X, ... and all, All, ALL).
    """
    key = quadrant.strip()
    if key not in _QUADRANTS:
        raise ValueError(f"quadrant '{quadrant}' is not one of +x, -x, +y, -y, +z, -z, all")
    return _QUADRANTS[key]


def _vec(values, n: int = 3) -> np.ndarray:
    arr = np.asarray(values, dtype=float).reshape(-1)
    if arr.size != n:
        raise ValueError(f"expected {n} numbers, got {arr.size}")
    return arr


@dataclass
class WrapObject:
    """Common part of every wrap object (see the module docstring for frames).

    ``extra_xml`` keeps child elements footms does not model (for instance
    ``Appearance``) verbatim, so that a written model keeps them.
    """

    name: str
    body: str
    translation: np.ndarray = field(default_factory=lambda: np.zeros(3))
    xyz_body_rotation: np.ndarray = field(default_factory=lambda: np.zeros(3))
    active: bool = True
    quadrant: str = "all"
    extra_xml: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.translation = _vec(self.translation)
        self.xyz_body_rotation = _vec(self.xyz_body_rotation)

    #: Whether footms computes wrapping over this type (the others are kept,
    #: written back, and a path over one stops the commands it would change;
    #: see :mod:`footms.model.uninterpreted`).
    computed = True

    @property
    def type(self) -> str:
        """The OpenSim class name (``WrapCylinder``, ...)."""
        return type(self).__name__


@dataclass
class WrapCylinder(WrapObject):
    """A cylinder along W's Z axis: ``radius`` and ``length`` (m)."""

    radius: float = 1.0
    length: float = 1.0


@dataclass
class WrapSphere(WrapObject):
    """A sphere centred on W's origin: ``radius`` (m)."""

    radius: float = 0.05


@dataclass
class WrapEllipsoid(WrapObject):
    """An ellipsoid centred on W's origin: semi-axes ``dimensions`` (3,) (m)."""

    dimensions: np.ndarray = field(default_factory=lambda: np.full(3, 0.05))

    def __post_init__(self) -> None:
        super().__post_init__()
        self.dimensions = _vec(self.dimensions)


@dataclass
class WrapTorus(WrapObject):
    """A torus in W's XY plane: ``inner_radius`` (tube) and ``outer_radius`` (m).

    Read and written, not computed (``computed`` is False).
    """

    computed = False
    inner_radius: float = 0.01
    outer_radius: float = 0.05


AnyWrapObject = Union[WrapCylinder, WrapSphere, WrapEllipsoid, WrapTorus]

WRAP_TYPES = {c.__name__: c for c in (WrapCylinder, WrapSphere, WrapEllipsoid, WrapTorus)}


@dataclass
class PathWrap:
    """One entry of a path's wrap set: the object (by name), method and point range.

    ``range`` holds 1-based path point indices (first, last) between which
    segments are considered for wrapping; a value below 1 means the first
    (or last) point. ``method`` (``hybrid``, ``midpoint``, ``axial``) matters
    for ellipsoids only.
    """

    wrap_object: str
    name: str = "pathwrap"
    method: str = "hybrid"
    range: tuple[int, int] = (-1, -1)


def _dimension_problems(w) -> list[str]:
    where = f"wrap object '{w.name}' ({w.type} on '{w.body}')"
    out = []
    if isinstance(w, WrapCylinder):
        if w.radius < 0:
            out.append(f"{where}: radius {w.radius} < 0")
        if w.length < 0:
            out.append(f"{where}: length {w.length} < 0")
    elif isinstance(w, WrapSphere):
        if w.radius < 0:
            out.append(f"{where}: radius {w.radius} < 0")
    elif isinstance(w, WrapEllipsoid):
        if np.any(w.dimensions <= 0):
            out.append(f"{where}: dimensions must be > 0, are {w.dimensions.tolist()}")
    elif isinstance(w, WrapTorus):
        if w.inner_radius < 0 or w.outer_radius < 0:
            out.append(f"{where}: radii must be >= 0")
    try:
        quadrant_axis_sign(w.quadrant)
    except ValueError as e:
        out.append(f"{where}: {e}")
    return out


def wrap_problems(wrap_objects: dict, bodies, paths) -> list[str]:
    """Inconsistencies between wrap objects, bodies and path wraps (texts, empty if none).

    Parameters
    ----------
    wrap_objects : dict of str to WrapObject
        The model's wrap objects by name.
    bodies : set of str
        Known frame names (bodies and ``ground``).
    paths : iterable of (str, GeometryPath)
        Owner name and path of every path that may wrap.
    """
    problems: list[str] = []
    for name, w in wrap_objects.items():
        if name != w.name:
            problems.append(f"wrap object '{w.name}' is stored under the name '{name}'")
        if w.body not in bodies:
            problems.append(f"wrap object '{w.name}': body '{w.body}' does not exist")
        problems.extend(_dimension_problems(w))
    for owner, path in paths:
        n = len(path.points)
        for pw in getattr(path, "wraps", []):
            where = f"'{owner}' path wrap '{pw.name}'"
            if pw.wrap_object not in wrap_objects:
                problems.append(f"{where}: wrap object '{pw.wrap_object}' does not exist")
            if pw.method not in WRAP_METHODS:
                problems.append(f"{where}: method '{pw.method}' is not one of "
                                + ", ".join(WRAP_METHODS))
            lo, hi = pw.range
            if (lo >= 1 and lo > n) or (hi >= 1 and hi > n):
                problems.append(f"{where}: range {lo} {hi} does not fit the {n} path points")
    return problems


def scale_wrap_object(w: AnyWrapObject, factors) -> None:
    """Scale a wrap object in place as OpenSim's Scale tool does.

    ``factors`` (3,) are the scale factors of the wrap object's body. The
    translation scales element-wise; a cylinder's radius by the mean of the
    scaled lengths of W's X and Y axes and its length by that of W's Z
    axis; an ellipsoid's dimensions by those of W's axes; a torus' radii
    like a cylinder's radius; a sphere's radius by the mean of the three
    factors.
    """
    s = _vec(factors)
    w.translation = w.translation * s
    R = xyz_matrix(w.xyz_body_rotation)
    axis_scale = np.linalg.norm(R * s[:, None], axis=0)  # |diag(s) @ R[:, k]| for k = X, Y, Z
    if isinstance(w, WrapCylinder):
        w.radius = w.radius * 0.5 * (axis_scale[0] + axis_scale[1])
        w.length = w.length * axis_scale[2]
    elif isinstance(w, WrapEllipsoid):
        w.dimensions = w.dimensions * axis_scale
    elif isinstance(w, WrapSphere):
        w.radius = w.radius * float(s.sum()) / 3.0
    elif isinstance(w, WrapTorus):
        k = 0.5 * (axis_scale[0] + axis_scale[1])
        w.inner_radius = w.inner_radius * k
        w.outer_radius = w.outer_radius * k


