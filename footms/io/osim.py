"""Read and write OpenSim .osim model files (OpenSim 4.x document format).

``read_osim`` parses bodies, joints (CustomJoint and the built-in joint
types), coordinates, markers, wrap objects (:mod:`footms.io.osim_wrap`) and
muscles (with PathPoint, ConditionalPathPoint and MovingPathPoint paths and
their PathWrapSets) into a
:class:`footms.model.Model`. Components footms does not interpret are kept
verbatim and written back, and a warning lists exactly what was kept
uninterpreted. ``write_osim`` writes a file OpenSim 4.6 loads; writing a
model that footms read gives the same file every time.
"""
from __future__ import annotations

import math
import re
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Iterable, Optional

import numpy as np

from footms.io.xml_write import number_text as _fmt, sub_element as _sub, vector_text as _vecstr
from footms.io import osim_forces
from footms.io.atomic import atomic_write_text
from footms.io.errors import FootmsInputError
from footms.io.osim_wrap import (
    path_wrap_set_xml,
    read_path_wrap_set,
    read_wrap_object_set,
    wrap_object_set_xml,
)
from footms.model import (
    Body,
    ConditionalPathPoint,
    Constant,
    Coordinate,
    GCVSpline,
    GeometryPath,
    Joint,
    LinearFunction,
    Marker,
    Mesh,
    Model,
    MovingPathPoint,
    MultiplierFunction,
    MultivariatePolynomialFunction,
    Muscle,
    NaturalCubicSpline,
    OffsetFrame,
    PathPoint,
    PiecewiseConstantFunction,
    PiecewiseLinearFunction,
    PolynomialFunction,
    SimmSpline,
    Sine,
    StepFunction,
    TransformAxis,
)
from footms.model.components import JOINT_TYPES, MUSCLE_TYPES, PATH_ACTUATOR_TYPES, PathActuator
from footms.model.constraints import CoordinateCouplerConstraint
from footms.model.frames import PhysicalOffsetFrame, xyz_angles, xyz_matrix
from footms.model.functions import FUNCTION_TYPES
from footms.model.uninterpreted import summary

__all__ = ["read_osim", "read_osim_quietly", "write_osim", "model_to_xml", "OsimWarning"]

WRITE_VERSION = "40000"
_FUNCTIONS = tuple(FUNCTION_TYPES)  # the function types footms reads, in model/functions.py order
_MUSCLE_MAIN = (
    "max_isometric_force",
    "optimal_fiber_length",
    "tendon_slack_length",
    "pennation_angle_at_optimal",
    "max_contraction_velocity",
)
_ROTATIONS = ("rotation1", "rotation2", "rotation3")


class OsimWarning(UserWarning):
    """Something in an .osim file was kept but not interpreted by footms."""


# ----------------------------------------------------------------- reading
class _Reader:
    def __init__(self, path: Path):
        self.path = path
        self.kept: list[str] = []
        self.body_names: set[str] = set()
        # frame path -> (socket_parent text, translation, orientation, path used to resolve relative sockets)
        self.raw_frames: dict[str, tuple[str, np.ndarray, np.ndarray, str]] = {}
        self.resolved: dict[str, tuple[str, np.ndarray, np.ndarray]] = {}
        self.frame_extra: dict[str, list[tuple[str, str]]] = {}
        self.joint_socketed: set[str] = set()

    def fail(self, where: str, what: str) -> FootmsInputError:
        return FootmsInputError(f"{self.path}: {where}: {what}")

    # -- primitive values
    def text(self, el: ET.Element, tag: str, where: str, default: Optional[str] = None) -> str:
        child = el.find(tag)
        if child is None or child.text is None:
            if default is not None:
                return default
            raise self.fail(where, f"missing <{tag}>")
        return child.text.strip()

    def numbers(self, el: ET.Element, tag: str, where: str, n: Optional[int] = None,
                default: Optional[Iterable[float]] = None) -> np.ndarray:
        child = el.find(tag)
        if child is None or child.text is None or not child.text.strip():
            if default is not None:
                return np.asarray(list(default), dtype=float)
            raise self.fail(where, f"missing <{tag}>")
        try:
            vals = np.array([_parse_float(t) for t in child.text.split()], dtype=float)
        except ValueError:
            raise self.fail(where, f"<{tag}> is not a list of numbers: '{child.text.strip()}'") from None
        if n is not None and vals.size != n:
            raise self.fail(where, f"<{tag}> needs {n} numbers, has {vals.size}")
        return vals

    def number(self, el: ET.Element, tag: str, where: str, default: Optional[float] = None) -> float:
        return float(self.numbers(el, tag, where, 1, None if default is None else [default])[0])

    def boolean(self, el: ET.Element, tag: str, where: str, default: bool) -> bool:
        t = self.text(el, tag, where, default="true" if default else "false").lower()
        if t not in ("true", "false", "1", "0"):
            raise self.fail(where, f"<{tag}> must be true or false, is '{t}'")
        return t in ("true", "1")

    # -- functions
    def function(self, el: ET.Element, where: str, arity: int = 1):
        """A function element; ``arity`` is the number of arguments it will be given."""
        kind = el.tag
        name = el.get("name", "function")
        w = f"{where} ({kind})"
        if kind == "MultivariatePolynomialFunction":
            dim = int(self.number(el, "dimension", w, 0.0))
            order = int(self.number(el, "order", w, 0.0))
            coefs = self.numbers(el, "coefficients", w, default=[])
            f = MultivariatePolynomialFunction(tuple(map(float, coefs)), dim, order, name=name)
            need = len(f.exponents())
            if dim < 1 or order < 0 or coefs.size != need:
                raise self.fail(where, f"MultivariatePolynomialFunction of dimension {dim} and order {order} "
                                       f"needs {need} coefficients, has {coefs.size}")
            if dim != arity:
                raise self.fail(where, f"MultivariatePolynomialFunction of dimension {dim} is given {arity} "
                                       "coordinate(s); list as many coordinates as its dimension")
            return f
        if kind == "MultiplierFunction":
            holder = el.find("function")
            inner_el = None
            if holder is not None and len(holder):
                inner_el = holder[0]
            else:  # older files put the function directly inside
                for child in el:
                    if child.tag in _FUNCTIONS:
                        inner_el = child
            if inner_el is None:
                raise self.fail(where, "MultiplierFunction without a function")
            return MultiplierFunction(self.function(inner_el, where + "/function", arity),
                                      self.number(el, "scale", where, 1.0), name=name)
        if arity != 1 and kind in _FUNCTIONS:
            raise self.fail(where, f"{kind} takes one argument but {arity} coordinates are listed; "
                                   "a function of several coordinates must be a MultivariatePolynomialFunction")
        if kind == "Constant":
            return Constant(self.number(el, "value", where), name=name)
        if kind == "LinearFunction":
            c = self.numbers(el, "coefficients", where, 2)
            return LinearFunction(float(c[0]), float(c[1]), name=name)
        if kind in ("SimmSpline", "NaturalCubicSpline", "PiecewiseLinearFunction", "PiecewiseConstantFunction",
                    "GCVSpline"):
            x = self.numbers(el, "x", where)
            y = self.numbers(el, "y", where)
            if x.size != y.size or x.size < 1:
                raise self.fail(where, f"{kind} needs as many x as y values (has {x.size} x, {y.size} y)")
            if np.any(np.diff(x) <= 0):
                raise self.fail(where, f"{kind} x values must increase")
            if kind == "GCVSpline":
                return self.gcv_spline(el, where, name, x, y)
            cls = {"SimmSpline": SimmSpline, "NaturalCubicSpline": NaturalCubicSpline,
                   "PiecewiseLinearFunction": PiecewiseLinearFunction,
                   "PiecewiseConstantFunction": PiecewiseConstantFunction}[kind]
            return cls(tuple(map(float, x)), tuple(map(float, y)), name=name)
        if kind == "PolynomialFunction":
            return PolynomialFunction(tuple(map(float, self.numbers(el, "coefficients", where))), name=name)
        if kind == "Sine":
            return Sine(amplitude=self.number(el, "amplitude", where, 1.0), omega=self.number(el, "omega", where, 1.0),
                        phase=self.number(el, "phase", where, 0.0), offset=self.number(el, "offset", where, 0.0),
                        name=name)
        if kind == "StepFunction":
            f = StepFunction(transition_start_time=self.number(el, "transition_start_time", where, 0.99),
                             transition_end_time=self.number(el, "transition_end_time", where, 1.01),
                             start_value=self.number(el, "start_value", where, 0.0),
                             end_value=self.number(el, "end_value", where, 1.0), name=name)
            if f.transition_start_time == f.transition_end_time:
                raise self.fail(where, "StepFunction with a zero-length transition (start time = end time)")
            return f
        raise self.fail(where, f"unknown function type <{kind}>; footms reads " + ", ".join(_FUNCTIONS))

    def gcv_spline(self, el: ET.Element, where: str, name: str, x: np.ndarray, y: np.ndarray) -> GCVSpline:
        half = int(self.number(el, "half_order", where, 0.0))
        if half < 1:
            raise self.fail(where, f"GCVSpline '{name}' has half_order {half}; it needs half_order >= 1 "
                                   "(degree 2 half_order - 1), as OpenSim does")
        var = self.number(el, "error_variance", where, 0.0)
        if var != 0.0:
            raise self.fail(where, f"GCVSpline '{name}' has error_variance {var:g}: a smoothing spline, whose "
                                   "fit footms does not reproduce; footms evaluates interpolating GCVSplines "
                                   "(error_variance 0). Set it to 0, or give the smoothed values as y")
        w = self.numbers(el, "weights", where, default=[])  # OpenSim fits with unit weights (ignores these)
        if x.size < 2 * half:
            raise self.fail(where, f"GCVSpline '{name}' of degree {2 * half - 1} needs at least {2 * half} "
                                   f"points, has {x.size} (OpenSim cannot fit it either)")
        coefs = self.numbers(el, "coefficients", where, default=[])
        return GCVSpline(half_order=half, x=tuple(map(float, x)), y=tuple(map(float, y)), error_variance=var,
                         weights=tuple(map(float, w)), coefficients=tuple(map(float, coefs)), name=name)

    def function_child(self, el: ET.Element, where: str, required: bool = True, arity: int = 1):
        for child in el:
            if child.tag in _FUNCTIONS:
                return self.function(child, where, arity)
        for child in el:
            if child.tag not in ("coordinates", "axis") and len(child) and child.tag[0].isupper():
                raise self.fail(where, f"unknown function type <{child.tag}>; footms reads " + ", ".join(_FUNCTIONS))
        if required:
            raise self.fail(where, "no function given")
        return None

    # -- frames
    def abs_path(self, socket: str, base: str) -> str:
        """A socket's target as an absolute component path (``base``: the socket owner's path)."""
        s = socket.strip()
        if not s:
            return s
        if s in ("ground", "../ground"):
            return "/ground"
        if s.startswith("/"):
            parts = []
        else:
            parts = [x for x in base.split("/") if x]
        for x in s.split("/"):
            if x in ("", "."):
                continue
            if x == "..":
                if parts:
                    parts.pop()
                continue
            parts.append(x)
        return "/" + "/".join(parts)

    def locate(self, socket: str, base: str, where: str) -> tuple[str, np.ndarray, np.ndarray, Optional[str]]:
        """A frame socket resolved to ``(body, R, p, frame_path)``; ``frame_path`` None for a body itself.

        ``base`` is the path of the component that holds the socket. Bodies
        may be given as OpenSim 4 paths (``/bodyset/x``, ``/ground``) or, as
        older files do, by bare name.
        """
        s = socket.strip()
        path = self.abs_path(s, base)
        if path == "/ground":
            return "ground", np.eye(3), np.zeros(3), None
        if path.startswith("/bodyset/") and path.count("/") == 2:
            return path[len("/bodyset/"):], np.eye(3), np.zeros(3), None
        if path in self.raw_frames:
            body, R, t = self.resolve_raw(path, where)
            return body, R, t, path
        if "/" not in s:  # an older file's bare body name
            if s in self.body_names or s == "ground":
                return s, np.eye(3), np.zeros(3), None
        known = "a body (/bodyset/<name>, /ground) or a PhysicalOffsetFrame"
        raise self.fail(where, f"cannot resolve frame '{socket}' (as {path}); it must be {known} of the model")

    def resolve_raw(self, path: str, where: str, seen: tuple = ()) -> tuple[str, np.ndarray, np.ndarray]:
        if path in self.resolved:
            return self.resolved[path]
        if path in seen:
            raise self.fail(where, "PhysicalOffsetFrames hang from each other in a loop: "
                            + " -> ".join([*seen, path]))
        parent, t, o, ploc = self.raw_frames[path]
        ppath = self.abs_path(parent, ploc)
        if ppath == "/ground" or (ppath.startswith("/bodyset/") and ppath.count("/") == 2):
            body, Rp, tp = ("ground" if ppath == "/ground" else ppath[len("/bodyset/"):]), np.eye(3), np.zeros(3)
        elif ppath in self.raw_frames:
            body, Rp, tp = self.resolve_raw(ppath, where, (*seen, path))
        elif "/" not in parent.strip() and parent.strip() in self.body_names:
            body, Rp, tp = parent.strip(), np.eye(3), np.zeros(3)
        else:
            raise self.fail(path, f"socket_parent '{parent}' (as {ppath}) is not a body or frame of the model")
        Rl = xyz_matrix(o)
        out = (body, Rp @ Rl, Rp @ t + tp)
        self.resolved[path] = out
        return out

    def parent_path(self, path: str) -> str:
        """The normalized immediate parent path of a raw frame."""
        parent, _, _, ploc = self.raw_frames[path]
        pp = self.abs_path(parent, ploc)
        if pp not in self.raw_frames and not (pp == "/ground" or pp.startswith("/bodyset/")):
            pp = f"/bodyset/{parent.strip()}" if parent.strip() in self.body_names else pp
        return pp

    def collect_frame(self, f: ET.Element, owner: str, where: str) -> str:
        """Record a PhysicalOffsetFrame element found under ``owner``; returns its path."""
        fname = f.get("name", "")
        path = f"{owner}/{fname}" if owner else f"/componentset/{fname}"
        w = f"{where}/{fname}"
        parent = self.text(f, "socket_parent", w)
        self.raw_frames[path] = (parent, self.numbers(f, "translation", w, 3, [0, 0, 0]),
                                 self.numbers(f, "orientation", w, 3, [0, 0, 0]), path)
        extra = []
        for child in f:
            if child.tag in ("socket_parent", "translation", "orientation"):
                continue
            if child.tag == "components":
                kept = ET.Element("components")
                for sub in child:
                    if sub.tag == "PhysicalOffsetFrame":
                        self.collect_frame(sub, path, w + "/components")
                    else:
                        kept.append(_copy(sub))
                if len(kept):
                    extra.append(("components", _canonical(kept)))
                continue
            extra.append(("child", _canonical(child)))
        self.frame_extra[path] = extra
        return path

    def meshes(self, el: ET.Element, where: str) -> list[Mesh]:
        out = []
        ag = el.find("attached_geometry")
        if ag is None:
            return out
        for g in ag:
            if g.tag != "Mesh":
                self.kept.append(f"{where}/attached_geometry/{g.tag}")
                continue
            app = g.find("Appearance")
            color = np.ones(3)
            opacity = 1.0
            visible = True
            if app is not None:
                color = self.numbers(app, "color", where, 3, [1, 1, 1])
                opacity = self.number(app, "opacity", where, 1.0)
                visible = self.boolean(app, "visible", where, True)
            out.append(Mesh(name=g.get("name", ""), mesh_file=self.text(g, "mesh_file", where),
                            scale_factors=self.numbers(g, "scale_factors", where, 3, [1, 1, 1]),
                            color=color, opacity=opacity, visible=visible))
        return out

    # -- components
    def body(self, el: ET.Element, model: Model) -> Body:
        name = el.get("name", "")
        where = f"/bodyset/{name}"
        inertia = self.numbers(el, "inertia", where, default=[0] * 6)
        if inertia.size == 3:
            inertia = np.concatenate([inertia, np.zeros(3)])
        if inertia.size != 6:
            raise self.fail(where, f"<inertia> needs 6 numbers (Ixx Iyy Izz Ixy Ixz Iyz), has {inertia.size}")
        self.wraps(el, where, model, f"WrapObjectSet:{name}")
        return Body(name=name, mass=self.number(el, "mass", where, 0.0),
                    mass_center=self.numbers(el, "mass_center", where, 3, [0, 0, 0]),
                    inertia=inertia, geometry=self.meshes(el, where))

    def wraps(self, el: ET.Element, where: str, model: Model, key: str) -> None:
        body = "ground" if where == "/ground" else where.split("/")[-1]
        for w in read_wrap_object_set(el, body, where, self.fail):
            if w.name in model.wrap_objects:
                other = model.wrap_objects[w.name].body
                raise self.fail(f"{where}/wrapobjectset/{w.name}",
                                f"a wrap object of that name is also on '{other}'; paths name wrap "
                                "objects, so give each a unique name")
            model.wrap_objects[w.name] = w

    def coordinate(self, el: ET.Element, where: str) -> Coordinate:
        name = el.get("name", "")
        w = f"{where}/{name}"
        rng = self.numbers(el, "range", w, 2, [-math.pi, math.pi])
        pf = el.find("prescribed_function")
        pfun = None
        if pf is not None and len(pf):
            pfun = self.function(pf[0], w + "/prescribed_function")
        return Coordinate(
            name=name,
            default_value=self.number(el, "default_value", w, 0.0),
            default_speed_value=self.number(el, "default_speed_value", w, 0.0),
            range=(float(rng[0]), float(rng[1])),
            clamped=self.boolean(el, "clamped", w, False),
            locked=self.boolean(el, "locked", w, False),
            prescribed=self.boolean(el, "prescribed", w, False),
            prescribed_function=pfun,
        )

    def collect_joint_frames(self, el: ET.Element) -> None:
        """First pass over a joint: record its <frames> (they may be referred to from anywhere)."""
        name = el.get("name", "")
        where = f"/jointset/{name}"
        fr = el.find("frames")
        if fr is None:
            return
        for f in fr:
            if f.tag != "PhysicalOffsetFrame":
                raise self.fail(where, f"frame type <{f.tag}> is not supported (PhysicalOffsetFrame is)")
            self.collect_frame(f, where, f"{where}/frames")

    def offset(self, path: str, where: str) -> tuple[str, np.ndarray, np.ndarray, bool]:
        """(body, translation, orientation, on_body) of a recorded frame, in its base body.

        A frame directly on a body keeps the file's numbers exactly; a frame
        on other frames gets the composed transform.
        """
        parent, t, o, _ = self.raw_frames[path]
        pp = self.parent_path(path)
        if pp == "/ground" or (pp.startswith("/bodyset/") and pp.count("/") == 2):
            body = "ground" if pp == "/ground" else pp[len("/bodyset/"):]
            return body, np.array(t, dtype=float), np.array(o, dtype=float), True
        body, R, pt = self.resolve_raw(path, where)
        return body, pt, xyz_angles(R), False

    def joint_frame(self, socket: str, jname: str, side: str) -> OffsetFrame:
        where = f"/jointset/{jname}"
        body, R, pt, fpath = self.locate(socket, where, f"{where}/socket_{side}_frame")
        if fpath is None:
            return OffsetFrame(name="", parent=body)
        body, t, o, on_body = self.offset(fpath, where)
        own = fpath.startswith(where + "/") and fpath.count("/") == 3
        if own:
            self.joint_socketed.add(fpath)
            return OffsetFrame(name=fpath.rsplit("/", 1)[1], parent=body, translation=t, orientation=o,
                               socket_parent=None if on_body else self.parent_path(fpath))
        return OffsetFrame(name="", parent=body, translation=t, orientation=o, ref=fpath)

    def joint(self, el: ET.Element) -> Joint:
        jtype = el.tag
        name = el.get("name", "")
        where = f"/jointset/{name}"
        parent = self.joint_frame(self.text(el, "socket_parent_frame", where), name, "parent")
        child = self.joint_frame(self.text(el, "socket_child_frame", where), name, "child")
        coords = []
        cs = el.find("coordinates")
        if cs is not None:
            coords = [self.coordinate(c, where) for c in cs if c.tag == "Coordinate"]
        axes: list[TransformAxis] = []
        if jtype == "CustomJoint":
            st = el.find("SpatialTransform")
            if st is None:
                raise self.fail(where, "CustomJoint without <SpatialTransform>")
            by_name = {ta.get("name"): ta for ta in st.findall("TransformAxis")}
            for axname in ("rotation1", "rotation2", "rotation3",
                           "translation1", "translation2", "translation3"):
                ta = by_name.get(axname)
                w = f"{where}/SpatialTransform/{axname}"
                if ta is None:
                    raise self.fail(where, f"SpatialTransform lacks TransformAxis '{axname}'")
                cnames = self.text(ta, "coordinates", w, default="").split()
                fun = self.function_child(ta, w, required=False, arity=max(1, len(cnames)))
                if fun is None:
                    if len(cnames) > 1:
                        raise self.fail(w, "several coordinates but no function")
                    fun = LinearFunction() if cnames else Constant(0.0)
                axis = self.numbers(ta, "axis", w, 3)
                if np.linalg.norm(axis) == 0:
                    raise self.fail(w, "axis is zero")
                axes.append(TransformAxis(name=axname, coordinates=cnames, axis=axis, function=fun))
        elif jtype not in JOINT_TYPES:
            raise self.fail(where, f"joint type <{jtype}> is not supported; footms reads "
                            + ", ".join(JOINT_TYPES))
        j = Joint(name=name, type=jtype, parent_frame=parent, child_frame=child,
                  coordinates=coords, transform_axes=axes)
        _set_motion_types(j)
        need = _DOFS.get(jtype)
        if need is not None and len(coords) != need:
            raise self.fail(where, f"{jtype} needs {need} coordinates, has {len(coords)}")
        return j

    def attached(self, socket: str, base: str, where: str, location: np.ndarray
                 ) -> tuple[str, np.ndarray, Optional[str]]:
        """(body, location in the body frame, frame path or None) of a point given in a socket's frame."""
        body, R, pt, fpath = self.locate(socket, base, where)
        if fpath is None:
            return body, location, None
        return body, R @ location + pt, fpath

    def path_point(self, el: ET.Element, where: str):
        name = el.get("name", "")
        w = f"{where}/{name}"
        base = f"{where}/geometrypath/{name}"
        socket = self.text(el, "socket_parent_frame", w)
        if el.tag == "PathPoint":
            body, loc, frame = self.attached(socket, base, w, self.numbers(el, "location", w, 3))
            return PathPoint(name=name, body=body, location=loc, frame=frame)
        if el.tag == "ConditionalPathPoint":
            rng = self.numbers(el, "range", w, 2)
            body, loc, frame = self.attached(socket, base, w, self.numbers(el, "location", w, 3))
            return ConditionalPathPoint(
                name=name, body=body, location=loc, frame=frame,
                coordinate=self.text(el, "socket_coordinate", w).split("/")[-1],
                range=(float(rng[0]), float(rng[1])))
        if el.tag == "MovingPathPoint":
            kw = {}
            for c in "xyz":
                sock = el.find(f"socket_{c}_coordinate")
                kw[f"{c}_coordinate"] = (sock.text.strip().split("/")[-1]
                                         if sock is not None and sock.text and sock.text.strip() else None)
                holder = el.find(f"{c}_location")
                kw[f"{c}_location"] = (self.function(holder[0], f"{w}/{c}_location")
                                       if holder is not None and len(holder) else None)
            body, _, _, frame = self.locate(socket, base, w)
            return MovingPathPoint(name=name, body=body, frame=frame,
                                   location=self.numbers(el, "location", w, 3, [0, 0, 0]), **kw)
        raise self.fail(w, f"path point type <{el.tag}> is not supported "
                           "(PathPoint, ConditionalPathPoint, MovingPathPoint are)")

    def geometry_path(self, el: ET.Element, where: str, what: str) -> tuple[GeometryPath, list[str]]:
        """A force's GeometryPath and its path wrap set (raw XML, if any)."""
        gp = el.find("GeometryPath")
        if gp is None:
            raise self.fail(where, f"{what} without <GeometryPath>")
        pts = []
        pps = gp.find("PathPointSet")
        if pps is not None and pps.find("objects") is not None:
            pts = [self.path_point(p, where) for p in pps.find("objects")]
        if len(pts) < 2:
            raise self.fail(where, f"a path needs at least 2 points, has {len(pts)}")
        color = None
        app = gp.find("Appearance")
        if app is not None and app.find("color") is not None:
            color = self.numbers(app, "color", where, 3)
        wraps = read_path_wrap_set(gp, where, self.fail)
        extra = []
        return GeometryPath(points=pts, color=color, wraps=wraps), extra

    def path_actuator(self, el: ET.Element) -> PathActuator:
        name = el.get("name", "")
        where = f"/forceset/{name}"
        path, extra = self.geometry_path(el, where, el.tag)
        props: dict[str, str] = {}
        for child in el:
            if child.tag in ("GeometryPath", "appliesForce", "optimal_force", "min_control", "max_control"):
                continue
            if len(child) == 0:
                props[child.tag] = (child.text or "").strip()
            else:
                extra.append(_canonical(child))
        return PathActuator(
            name=name, type=el.tag, path=path,
            optimal_force=self.number(el, "optimal_force", where, 1.0),
            min_control=self.number(el, "min_control", where, -math.inf),
            max_control=self.number(el, "max_control", where, math.inf),
            properties=props, extra_xml=extra, applies_force=self.boolean(el, "appliesForce", where, True))

    def muscle(self, el: ET.Element) -> Muscle:
        name = el.get("name", "")
        where = f"/forceset/{name}"
        path, extra = self.geometry_path(el, where, "muscle")
        main = {}
        props: dict[str, str] = {}
        for child in el:
            if child.tag in ("GeometryPath", "appliesForce"):
                continue
            if child.tag in _MUSCLE_MAIN:
                main[child.tag] = self.number(el, child.tag, where)
            elif len(child) == 0:
                props[child.tag] = (child.text or "").strip()
            else:
                extra.append(_canonical(child))
        for key in ("max_isometric_force", "optimal_fiber_length", "tendon_slack_length"):
            if key not in main:
                raise self.fail(where, f"muscle lacks <{key}>")
        return Muscle(
            name=name, type=el.tag, path=path,
            max_isometric_force=main["max_isometric_force"],
            optimal_fiber_length=main["optimal_fiber_length"],
            tendon_slack_length=main["tendon_slack_length"],
            pennation_angle_at_optimal=main.get("pennation_angle_at_optimal", 0.0),
            max_contraction_velocity=main.get("max_contraction_velocity", 10.0),
            properties=props, extra_xml=extra,
            applies_force=self.boolean(el, "appliesForce", where, True),
        )

    def marker(self, el: ET.Element) -> Marker:
        name = el.get("name", "")
        w = f"/markerset/{name}"
        body, loc, frame = self.attached(self.text(el, "socket_parent_frame", w), w, w,
                                         self.numbers(el, "location", w, 3))
        return Marker(name=name, body=body, location=loc, frame=frame,
                      fixed=self.boolean(el, "fixed", w, False))

    def coupler(self, el: ET.Element) -> CoordinateCouplerConstraint:
        name = el.get("name", "")
        where = f"/constraintset/{name}"
        ind = self.text(el, "independent_coordinate_names", where, default="").split()
        dep = self.text(el, "dependent_coordinate_name", where, default="").strip()
        if not ind or not dep:
            raise self.fail(where, "CoordinateCouplerConstraint needs <independent_coordinate_names> and "
                                   "<dependent_coordinate_name>")
        holder = el.find("coupled_coordinates_function")
        if holder is None or not len(holder):
            raise self.fail(where, "CoordinateCouplerConstraint without <coupled_coordinates_function>")
        fun = self.function(holder[0], f"{where}/coupled_coordinates_function", arity=len(ind))
        enforced = self.boolean(el, "isEnforced", where, True)
        if el.find("isDisabled") is not None and el.find("isEnforced") is None:
            enforced = not self.boolean(el, "isDisabled", where, False)
        return CoordinateCouplerConstraint(name=name, independent_coordinates=ind, dependent_coordinate=dep,
                                           function=fun, scale_factor=self.number(el, "scale_factor", where, 1.0),
                                           enforced=enforced)


_DOFS = {"PinJoint": 1, "SliderJoint": 1, "UniversalJoint": 2, "WeldJoint": 0, "FreeJoint": 6,
         "BallJoint": 3, "GimbalJoint": 3, "PlanarJoint": 3}


def _set_motion_types(j: Joint) -> None:
    """Rotational, translational or coupled, decided as OpenSim 4 decides it.

    For a CustomJoint, a coordinate is Rotational (Translational) when it drives
    a rotation (translation) axis through a LinearFunction of slope +-1 (a later
    axis of that kind wins); any other function makes it Coupled unless a pure
    axis already decided it.
    """
    if j.type == "CustomJoint":
        for c in j.coordinates:
            mt = "undefined"
            for k, ta in enumerate(j.transform_axes):
                if c.name not in ta.coordinates:
                    continue
                f = ta.function
                if isinstance(f, LinearFunction) and f.slope in (1.0, -1.0):
                    mt = "rotational" if k < 3 else "translational"
                elif mt == "undefined":
                    mt = "coupled"
            c.motion_type = mt
        return
    kinds = {"SliderJoint": ["translational"], "FreeJoint": ["rotational"] * 3 + ["translational"] * 3,
             "PlanarJoint": ["rotational", "translational", "translational"]}
    for c, k in zip(j.coordinates, kinds.get(j.type, ["rotational"] * 6)):
        c.motion_type = k


def _parse_float(tok: str) -> float:
    t = tok.lower()
    if t in ("inf", "infinity", "+inf", "+infinity"):
        return math.inf
    if t in ("-inf", "-infinity"):
        return -math.inf
    return float(tok)


def _canonical(el: ET.Element) -> str:
    """An element as compact XML text (whitespace-only text and tails dropped)."""
    el = _strip(_copy(el))
    return ET.tostring(el, encoding="unicode")


def _copy(el: ET.Element) -> ET.Element:
    return ET.fromstring(ET.tostring(el))


def _strip(el: ET.Element) -> ET.Element:
    for e in el.iter():
        if e.text is not None and not e.text.strip():
            e.text = None
        elif e.text is not None:
            e.text = e.text.strip()
        e.tail = None
    return el


_SETS = ("BodySet", "JointSet", "ForceSet", "MarkerSet", "ConstraintSet", "ContactGeometrySet",
         "ControllerSet", "ProbeSet", "ComponentSet")


_COLONS = "__osimcolons__"  # stands for '::' in element names while ElementTree holds the document


def _protect_colons(data: bytes) -> bytes:
    """Element names with '::' (OpenSim writes ``<HuntCrossleyForce::ContactParametersSet>``) made parseable."""
    pat = re.compile(rb"(</?[A-Za-z_][\w.\-]*)::")
    while True:
        new = pat.sub(lambda m: m.group(1) + _COLONS.encode(), data)
        if new == data:
            return data
        data = new


def read_osim(path: str | Path) -> Model:
    """Read an OpenSim 4.x .osim file into a :class:`~footms.model.Model`.

    Raises :class:`FootmsInputError` naming the file and the element for
    malformed XML, unknown joint, path point or function types, and missing
    required values. Components footms does not interpret (other forces,
    constraints, contact geometry, controllers, probes, WrapTorus paths) are
    kept for writing; one :class:`OsimWarning` lists them briefly with what
    they change (the commands whose results they change stop and name
    them, see :mod:`footms.model.uninterpreted`).
    """
    path = Path(path)
    if not path.exists():
        raise FootmsInputError(f"{path}: model file not found")
    try:
        root = ET.fromstring(_protect_colons(path.read_bytes()))
    except ET.ParseError as e:
        raise FootmsInputError(f"{path}: malformed XML ({e}); check that the file is a complete "
                               ".osim file") from None
    r = _Reader(path)
    mel = root.find("Model") if root.tag == "OpenSimDocument" else (root if root.tag == "Model" else None)
    if mel is None:
        raise FootmsInputError(f"{path}: no <Model> element: is this an .osim model file?")
    version = int(root.get("Version", "40000")) if root.tag == "OpenSimDocument" else 40000
    if version < 40000:
        raise FootmsInputError(f"{path}: OpenSim document version {version} (3.x format); footms reads "
                               "4.x files: open the model in OpenSim 4 and save it, then retry")
    model = Model(name=mel.get("name", path.stem), source=str(path))
    model.gravity = r.numbers(mel, "gravity", "/gravity", 3, [0, -9.80665, 0])
    model.credits = r.text(mel, "credits", "/credits", "")
    model.publications = r.text(mel, "publications", "/publications", "")
    model.length_units = r.text(mel, "length_units", "/length_units", "meters")
    model.force_units = r.text(mel, "force_units", "/force_units", "N")
    if model.length_units.lower() not in ("meters", "m"):
        raise FootmsInputError(f"{path}: length_units '{model.length_units}'; footms works in meters")
    known_children = {"Ground", "gravity", "credits", "publications", "length_units", "force_units",
                      *_SETS}
    footms_blocks = [c for c in mel if c.tag == osim_forces.FOOTMS_BLOCK]
    for child in mel:
        if child.tag == osim_forces.FOOTMS_BLOCK:
            continue
        if child.tag not in known_children and child.tag not in ("defaults",):
            model.other_xml.setdefault("Model", []).append(_canonical(child))

    def objects(setname: str) -> list[ET.Element]:
        s = mel.find(setname)
        if s is None or s.find("objects") is None:
            return []
        return list(s.find("objects"))

    # bodies, then every PhysicalOffsetFrame (of bodies, ground, joints, the ComponentSet): sockets may
    # name any of them
    body_els = objects("BodySet")
    r.body_names = {b.get("name", "") for b in body_els}
    ground = mel.find("Ground")
    holders = ([("ground", "/ground", ground)] if ground is not None else []) + \
        [(b.get("name", ""), f"/bodyset/{b.get('name', '')}", b) for b in body_els]
    for key, owner, el in holders:
        comps = el.find("components")
        if comps is None:
            continue
        for c in comps:
            if c.tag == "PhysicalOffsetFrame":
                r.collect_frame(c, owner, f"{owner}/components")
            else:
                model.other_xml.setdefault(f"BodyComponents:{key}", []).append(_canonical(c))
    component_set = []
    for c in objects("ComponentSet"):
        if c.tag == "PhysicalOffsetFrame":
            r.collect_frame(c, "", "/componentset")
        else:
            component_set.append(_canonical(c))
    joint_els = objects("JointSet")
    for j in joint_els:
        r.collect_joint_frames(j)

    if ground is not None:
        model.ground_geometry = r.meshes(ground, "/ground")
        r.wraps(ground, "/ground", model, "WrapObjectSet:ground")
    for b in body_els:
        if b.tag != "Body":
            raise r.fail(f"/bodyset/{b.get('name')}", f"body type <{b.tag}> is not supported")
        body = r.body(b, model)
        model.bodies[body.name] = body
    for j in joint_els:
        model.joints.append(r.joint(j))
    for fpath in r.raw_frames:  # frames that are not a joint's parent/child frame
        if fpath in r.joint_socketed:
            continue
        parent, t, o, _ = r.raw_frames[fpath]
        owner, fname = fpath.rsplit("/", 1)
        if owner == "/componentset":
            owner = ""
        extra = [x for kind, x in r.frame_extra.get(fpath, [])]
        model.frames[fpath] = PhysicalOffsetFrame(name=fname, parent=r.parent_path(fpath), translation=t,
                                                  orientation=o, owner=owner, extra_xml=extra)
    for f in objects("ForceSet"):
        if f.tag in MUSCLE_TYPES:
            m = r.muscle(f)
            model.muscles[m.name] = m
        elif f.tag in PATH_ACTUATOR_TYPES:
            a = r.path_actuator(f)
            model.path_actuators[a.name] = a
        elif (fe := osim_forces.read_force_element(f, model, r)) is not None:
            model.forces.append(fe)
        else:
            model.other_xml.setdefault("ForceSet", []).append(_canonical(f))
    for mk in objects("MarkerSet"):
        m = r.marker(mk)
        model.markers[m.name] = m
    for g in objects("ContactGeometrySet"):
        cg = osim_forces.read_contact_geometry(g, model, r)
        if cg is not None:
            model.contact_geometry[cg.name] = cg
    for block in footms_blocks:
        model.forces.extend(osim_forces.read_footms_elements(block, model, r))
    others = []
    for c in objects("ConstraintSet"):
        if c.tag == "CoordinateCouplerConstraint":
            model.constraints.append(r.coupler(c))
        else:
            others.append(_canonical(c))
    if others:
        model.other_xml["ConstraintSet"] = others
    if component_set:
        model.other_xml["ComponentSet"] = component_set
    for setname in ("ContactGeometrySet", "ControllerSet", "ProbeSet"):
        objs = objects(setname)
        if setname == "ContactGeometrySet":
            objs = [o for o in objs if o.get("name") not in model.contact_geometry]
        if objs:
            model.other_xml[setname] = [_canonical(o) for o in objs]
    try:
        model.validate()
    except ValueError as e:
        raise FootmsInputError(f"{path}: {e}") from None
    lines = summary(model)
    if r.kept:
        lines.append("dropped (display only): " + ", ".join(r.kept))
    if lines:
        warnings.warn(f"{path}: footms keeps these components without interpreting them (written back "
                      "unchanged; a command whose result they change stops and names them): "
                      + "; ".join(lines), OsimWarning, stacklevel=2)
    return model


# ----------------------------------------------------------------- writing

def read_osim_quietly(path: str | Path) -> Model:
    """:func:`read_osim` without repeating its warnings: for a model an earlier footms stage wrote
    (and whose reader notes that stage already printed)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return read_osim(path)

def _function_xml(parent: ET.Element, fun, name: Optional[str] = "function") -> ET.Element:
    kind = type(fun).__name__
    attrib = {} if name is None else {"name": name}
    e = _sub(parent, kind, **attrib)
    if isinstance(fun, Constant):
        _sub(e, "value", _fmt(fun.value))
    elif isinstance(fun, LinearFunction):
        _sub(e, "coefficients", _vecstr([fun.slope, fun.intercept]))
    elif isinstance(fun, (SimmSpline, NaturalCubicSpline, PiecewiseLinearFunction)):
        _sub(e, "x", _vecstr(fun.x))
        _sub(e, "y", _vecstr(fun.y))
    elif isinstance(fun, PolynomialFunction):
        _sub(e, "coefficients", _vecstr(fun.coefficients))
    elif isinstance(fun, MultiplierFunction):
        _function_xml(_sub(e, "function"), fun.function, None)
        _sub(e, "scale", _fmt(fun.scale))
    elif isinstance(fun, GCVSpline):
        _sub(e, "half_order", str(int(fun.half_order)))
        _sub(e, "error_variance", _fmt(fun.error_variance))
        _sub(e, "x", _vecstr(fun.x))
        _sub(e, "y", _vecstr(fun.y))
        if fun.weights:
            _sub(e, "weights", _vecstr(fun.weights))
        if fun.coefficients:
            _sub(e, "coefficients", _vecstr(fun.coefficients))
    elif isinstance(fun, PiecewiseConstantFunction):
        _sub(e, "x", _vecstr(fun.x))
        _sub(e, "y", _vecstr(fun.y))
    elif isinstance(fun, Sine):
        for key in ("amplitude", "omega", "phase", "offset"):
            _sub(e, key, _fmt(getattr(fun, key)))
    elif isinstance(fun, StepFunction):
        for key in ("transition_start_time", "transition_end_time", "start_value", "end_value"):
            _sub(e, key, _fmt(getattr(fun, key)))
    elif isinstance(fun, MultivariatePolynomialFunction):
        _sub(e, "coefficients", _vecstr(fun.coefficients))
        _sub(e, "dimension", str(int(fun.dimension)))
        _sub(e, "order", str(int(fun.order)))
    else:  # pragma: no cover - guarded by the data model
        raise TypeError(f"cannot write function {fun!r}")
    return e


def _meshes_xml(parent: ET.Element, meshes: list[Mesh]) -> None:
    ag = _sub(parent, "attached_geometry")
    for m in meshes:
        me = _sub(ag, "Mesh", name=m.name)
        _sub(me, "socket_frame", "..")
        _sub(me, "scale_factors", _vecstr(m.scale_factors))
        app = _sub(me, "Appearance")
        _sub(app, "visible", "true" if m.visible else "false")
        _sub(app, "opacity", _fmt(m.opacity))
        _sub(app, "color", _vecstr(m.color))
        _sub(me, "mesh_file", m.mesh_file)


def _raw(parent: ET.Element, xml_text: str) -> None:
    parent.append(ET.fromstring(xml_text))


def _frame_path(body: str) -> str:
    return "/ground" if body == "ground" else f"/bodyset/{body}"


def _wrapset(parent: ET.Element, model: Model, key: str) -> None:
    body = key.split(":", 1)[1]
    wrap_object_set_xml(parent, [w for w in model.wrap_objects.values() if w.body == body])


def _local(model: Model, parent_path: str, body: str, translation, orientation):
    """(translation, orientation) of a frame given in ``body`` relative to the frame ``parent_path``.

    None when ``parent_path`` does not hang from ``body`` (then the frame is written on the body).
    """
    try:
        pbody, Rp, tp = model.frame_in_body(parent_path)
    except ValueError:
        return None
    if pbody != body:
        return None
    R = Rp.T @ xyz_matrix(orientation)
    t = Rp.T @ (np.asarray(translation, dtype=float) - tp)
    return t, xyz_angles(R)


def _offset_frame_xml(parent: ET.Element, name: str, socket_parent: str, translation, orientation,
                      extra: list[str] = (), nested: list[PhysicalOffsetFrame] = (), model: Optional[Model] = None
                      ) -> ET.Element:
    fe = _sub(parent, "PhysicalOffsetFrame", name=name)
    comps_raw = [x for x in extra if x.startswith("<components")]
    for x in extra:
        if not x.startswith("<components"):
            _raw(fe, x)
    if nested or comps_raw:
        ce = ET.fromstring(comps_raw[0]) if comps_raw else ET.Element("components")
        fe.append(ce)
        for f in nested:
            _registry_frame_xml(ce, f, model)
    _sub(fe, "socket_parent", socket_parent)
    _sub(fe, "translation", _vecstr(translation))
    _sub(fe, "orientation", _vecstr(orientation))
    return fe


def _registry_frame_xml(parent: ET.Element, f: PhysicalOffsetFrame, model: Model) -> None:
    nested = [g for g in model.frames.values() if g.owner == f.path]
    _offset_frame_xml(parent, f.name, f.parent, f.translation, f.orientation, f.extra_xml, nested, model)


def _owned_frames(model: Model, owner: str) -> list[PhysicalOffsetFrame]:
    return [f for f in model.frames.values() if f.owner == owner]


def _joint_xml(parent: ET.Element, j: Joint, model: Model) -> None:
    e = _sub(parent, j.type, name=j.name)
    written: list[tuple[OffsetFrame, str, str, np.ndarray, np.ndarray]] = []  # frames this joint writes
    for side, sock, fr in (("parent", "socket_parent_frame", j.parent_frame),
                           ("child", "socket_child_frame", j.child_frame)):
        if fr.ref is not None and not fr.name:
            try:
                body, R, t = model.frame_in_body(fr.ref)
                same = (body == fr.parent and np.allclose(R, xyz_matrix(fr.orientation), atol=1e-12, rtol=0)
                        and np.allclose(t, fr.translation, atol=1e-12, rtol=0))
            except ValueError:
                same = False
            if same:
                _sub(e, sock, fr.ref)
                continue
            local = _local(model, fr.ref, fr.parent, fr.translation, fr.orientation)
            fname = f"{j.name}_{side}_offset"
            if local is not None:
                written.append((fr, fname, fr.ref, *local))
            else:
                written.append((fr, fname, _frame_path(fr.parent), fr.translation, fr.orientation))
            _sub(e, sock, fname)
            continue
        if not fr.name:
            _sub(e, sock, _frame_path(fr.parent))
            continue
        _sub(e, sock, fr.name)
        local = None
        if fr.socket_parent:
            local = _local(model, fr.socket_parent, fr.parent, fr.translation, fr.orientation)
        if local is not None:
            written.append((fr, fr.name, fr.socket_parent, *local))
        else:
            written.append((fr, fr.name, _frame_path(fr.parent), fr.translation, fr.orientation))
    cs = _sub(e, "coordinates")
    for c in j.coordinates:
        ce = _sub(cs, "Coordinate", name=c.name)
        _sub(ce, "default_value", _fmt(c.default_value))
        _sub(ce, "default_speed_value", _fmt(c.default_speed_value))
        _sub(ce, "range", _vecstr(c.range))
        _sub(ce, "clamped", "true" if c.clamped else "false")
        _sub(ce, "locked", "true" if c.locked else "false")
        pf = _sub(ce, "prescribed_function")
        if c.prescribed_function is not None:
            _function_xml(pf, c.prescribed_function)
        _sub(ce, "prescribed", "true" if c.prescribed else "false")
    frames = _sub(e, "frames")
    owner = f"/jointset/{j.name}"
    for fr, fname, sp, t, o in written:
        nested = [g for g in model.frames.values() if g.owner == f"{owner}/{fname}"]
        _offset_frame_xml(frames, fname, sp, t, o, (), nested, model)
    for f in _owned_frames(model, owner):
        _registry_frame_xml(frames, f, model)
    if j.type == "CustomJoint":
        st = _sub(e, "SpatialTransform")
        for ta in j.transform_axes:
            te = _sub(st, "TransformAxis", name=ta.name)
            _sub(te, "coordinates", " ".join(ta.coordinates))
            _sub(te, "axis", _vecstr(ta.axis))
            _function_xml(te, ta.function)


def _in_frame(model: Model, frame: Optional[str], body: str, location) -> tuple[str, np.ndarray]:
    """(socket, location) for a point stored in its body's frame and attached to ``frame`` in the file."""
    if frame:
        try:
            fbody, R, t = model.frame_in_body(frame)
        except ValueError:
            fbody = None
        if fbody == body:
            return frame, R.T @ (np.asarray(location, dtype=float) - t)
    return _frame_path(body), np.asarray(location, dtype=float)


def _point_xml(parent: ET.Element, p, model: Model) -> None:
    e = _sub(parent, type(p).__name__, name=p.name)
    if isinstance(p, MovingPathPoint):
        socket = _frame_path(p.body)
        if p.frame:
            try:
                if model.frame_in_body(p.frame)[0] == p.body:
                    socket = p.frame
            except ValueError:
                pass
        _sub(e, "socket_parent_frame", socket)
        for c in "xyz":
            cn = getattr(p, f"{c}_coordinate")
            if cn:
                _sub(e, f"socket_{c}_coordinate", cn)
        for c in "xyz":
            fun = getattr(p, f"{c}_location")
            if fun is not None:
                _function_xml(_sub(e, f"{c}_location"), fun, None)
        return
    socket, loc = _in_frame(model, p.frame, p.body, p.location)
    _sub(e, "socket_parent_frame", socket)
    _sub(e, "location", _vecstr(loc))
    if isinstance(p, ConditionalPathPoint):
        _sub(e, "socket_coordinate", p.coordinate)
        _sub(e, "range", _vecstr(p.range))


def _coordinate_paths(model: Model, root: ET.Element) -> None:
    """Point coordinate sockets at their absolute paths /jointset/<joint>/<coord>."""
    owner = {c.name: j.name for j in model.joints for c in j.coordinates}
    for tag in ("socket_coordinate", "socket_x_coordinate", "socket_y_coordinate", "socket_z_coordinate"):
        for e in root.iter(tag):
            if e.text and "/" not in e.text:
                e.text = f"/jointset/{owner[e.text]}/{e.text}"


def _geometry_path_xml(e: ET.Element, path: GeometryPath, extra_xml: list[str], model: Model) -> None:
    gp = _sub(e, "GeometryPath", name="geometrypath")
    pps = _sub(gp, "PathPointSet", name="pathpointset")
    objs = _sub(pps, "objects")
    for p in path.points:
        _point_xml(objs, p, model)
    _sub(pps, "groups")
    path_wrap_set_xml(gp, path.wraps)
    if path.color is not None:
        _sub(_sub(gp, "Appearance"), "color", _vecstr(path.color))


def _muscle_xml(parent: ET.Element, m: Muscle, model: Model) -> None:
    e = _sub(parent, m.type, name=m.name)
    _sub(e, "appliesForce", "true" if m.applies_force else "false")
    _geometry_path_xml(e, m.path, m.extra_xml, model)
    for key in ("min_control", "max_control", "optimal_force"):
        if key in m.properties:
            _sub(e, key, m.properties[key])
    for key in _MUSCLE_MAIN:
        _sub(e, key, _fmt(getattr(m, key)))
    for key, val in m.properties.items():
        if key not in ("min_control", "max_control", "optimal_force"):
            _sub(e, key, val)
    for x in m.extra_xml:
        _raw(e, x)


def _path_actuator_xml(parent: ET.Element, a: PathActuator, model: Model) -> None:
    e = _sub(parent, a.type, name=a.name)
    _sub(e, "appliesForce", "true" if a.applies_force else "false")
    _sub(e, "min_control", _fmt(a.min_control))
    _sub(e, "max_control", _fmt(a.max_control))
    _geometry_path_xml(e, a.path, a.extra_xml, model)
    _sub(e, "optimal_force", _fmt(a.optimal_force))
    for key, val in a.properties.items():
        _sub(e, key, val)
    for x in a.extra_xml:
        _raw(e, x)


def _coupler_xml(parent: ET.Element, c: CoordinateCouplerConstraint) -> None:
    e = _sub(parent, "CoordinateCouplerConstraint", name=c.name)
    _sub(e, "isEnforced", "true" if c.enforced else "false")
    _function_xml(_sub(e, "coupled_coordinates_function"), c.function)
    _sub(e, "independent_coordinate_names", " ".join(c.independent_coordinates))
    _sub(e, "dependent_coordinate_name", c.dependent_coordinate)
    _sub(e, "scale_factor", _fmt(c.scale_factor))


def _components_xml(parent: ET.Element, model: Model, key: str, owner: str) -> None:
    frames = _owned_frames(model, owner)
    raw = model.other_xml.get(f"BodyComponents:{key}", [])
    if not frames and not raw:
        return
    ce = _sub(parent, "components")
    for f in frames:
        _registry_frame_xml(ce, f, model)
    for x in raw:
        _raw(ce, x)


def _set(parent: ET.Element, tag: str, name: str) -> ET.Element:
    s = _sub(parent, tag, name=name)
    return s


def model_to_xml(model: Model) -> str:
    """The model as .osim XML text (OpenSim 4 document format)."""
    doc = ET.Element("OpenSimDocument", Version=WRITE_VERSION)
    me = _sub(doc, "Model", name=model.name)
    ground = _sub(me, "Ground", name="ground")
    _meshes_xml(ground, model.ground_geometry)
    _wrapset(ground, model, "WrapObjectSet:ground")
    _components_xml(ground, model, "ground", "/ground")
    _sub(me, "gravity", _vecstr(model.gravity))
    _sub(me, "credits", model.credits)
    _sub(me, "publications", model.publications)
    _sub(me, "length_units", model.length_units)
    _sub(me, "force_units", model.force_units)
    for x in model.other_xml.get("Model", []):
        _raw(me, x)
    bs = _sub(_set(me, "BodySet", "bodyset"), "objects")
    for b in model.bodies.values():
        be = _sub(bs, "Body", name=b.name)
        _meshes_xml(be, b.geometry)
        _wrapset(be, model, f"WrapObjectSet:{b.name}")
        _components_xml(be, model, b.name, f"/bodyset/{b.name}")
        _sub(be, "mass", _fmt(b.mass))
        _sub(be, "mass_center", _vecstr(b.mass_center))
        _sub(be, "inertia", _vecstr(b.inertia))
    js = _sub(_set(me, "JointSet", "jointset"), "objects")
    for j in model.joints:
        _joint_xml(js, j, model)
    cset = _sub(_set(me, "ConstraintSet", "constraintset"), "objects")
    for c in model.constraints:
        _coupler_xml(cset, c)
    for x in model.other_xml.get("ConstraintSet", []):
        _raw(cset, x)
    fs = _sub(_set(me, "ForceSet", "forceset"), "objects")
    for m in model.muscles.values():
        _muscle_xml(fs, m, model)
    for a in model.path_actuators.values():
        _path_actuator_xml(fs, a, model)
    osim_forces.force_elements_xml(fs, model, lambda e, path: _geometry_path_xml(e, path, [], model))
    for x in model.other_xml.get("ForceSet", []):
        _raw(fs, x)
    ms = _sub(_set(me, "MarkerSet", "markerset"), "objects")
    for mk in model.markers.values():
        e = _sub(ms, "Marker", name=mk.name)
        socket, loc = _in_frame(model, mk.frame, mk.body, mk.location)
        _sub(e, "socket_parent_frame", socket)
        _sub(e, "location", _vecstr(loc))
        _sub(e, "fixed", "true" if mk.fixed else "false")
    for setname, lower in (("ContactGeometrySet", "contactgeometryset"), ("ControllerSet", "controllerset"),
                           ("ProbeSet", "probeset"), ("ComponentSet", "componentset")):
        items = model.other_xml.get(setname, [])
        frames = _owned_frames(model, "") if setname == "ComponentSet" else []
        geometry = setname == "ContactGeometrySet" and model.contact_geometry
        if items or frames or geometry:
            s = _sub(_set(me, setname, lower), "objects")
            if geometry:
                osim_forces.contact_geometry_xml(s, model)
            for f in frames:
                _registry_frame_xml(s, f, model)
            for x in items:
                _raw(s, x)
    osim_forces.footms_elements_xml(me, model, model.source or model.name)
    _coordinate_paths(model, me)
    _strip(doc)
    ET.indent(doc, space="\t")
    text = ET.tostring(doc, encoding="unicode").replace(_COLONS, "::")
    return '<?xml version="1.0" encoding="UTF-8" ?>\n' + text + "\n"


def write_osim(model: Model, path: str | Path) -> Path:
    """Write ``model`` as an .osim file (atomically: temporary file, then rename)."""
    model.validate()
    path = Path(path)
    atomic_write_text(path, model_to_xml(model))
    return path
