"""Reserve and residual actuators: OpenSim actuator (ForceSet) XML files or footms YAML.

OpenSim files such as ``gait2392_SO_Residual_Actuators.xml`` hold a
``<ForceSet>`` whose ``<objects>`` are ``CoordinateActuator``,
``PointActuator`` and ``TorqueActuator`` elements; ``<defaults>`` are
ignored, as OpenSim ignores them. Each actuator produces
``control * optimal_force`` (N or N·m) with the control bounded by
``[min_control, max_control]`` (OpenSim's defaults: unbounded, optimal force 1).

What each type applies (OpenSim 4.6 ``implProduceForces``):

* ``CoordinateActuator``: a generalized force on its ``coordinate``;
* ``PointActuator``: a force along ``direction`` (unit vector; in ground
  when ``force_is_global``, else in ``body``) at ``point`` (in ``body``, or
  in ground when ``point_is_global``) of ``body``;
* ``TorqueActuator``: a torque about ``axis`` (unit vector; in ground when
  ``torque_is_global``, else in ``bodyA``) on ``bodyA`` and its opposite on
  ``bodyB`` (none when ``bodyB`` is empty or ground).

The YAML form (``.yaml``/``.yml``), top level or under ``static_optimization:``::

    actuators:                     # any of the three types, OpenSim's property names
      - {name: FX, type: PointActuator, body: pelvis, point: [-0.072, 0, 0],
         direction: [-1, 0, 0], force_is_global: true, optimal_force: 100,
         min_control: -1, max_control: 1}
    reserves:                      # CoordinateActuator 'reserve_<coordinate>', unbounded
      ankle_angle_r: 1.0           # optimal force (N·m or N)
      mtp_angle_r: {optimal_force: 1, min_control: -inf, max_control: inf}

>>> acts = read_actuators("gait2392_SO_Residual_Actuators.xml")
>>> [(a.name, a.type, a.optimal_force) for a in acts][:1]
[('FX', 'PointActuator', 100.0)]
"""
from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Optional, Sequence

import numpy as np

from footms.io.errors import FootmsInputError
from footms.io.yaml_io import read_yaml
from footms.io.setup_xml import parse_number
from footms.io.atomic import atomic_write_text
from footms.io.xml_text import escape, quoteattr
from footms.model.uninterpreted import READ_BY_COMMAND

__all__ = [
    "Actuator",
    "ACTUATOR_TYPES",
    "read_actuators",
    "actuators_from_xml_elements",
    "actuators_from_mapping",
    "reserve_actuators",
    "format_actuators",
    "write_actuators",
]

#: the scalar actuators static optimization reads (in the model's ForceSet or an actuators file)
ACTUATOR_TYPES = tuple(sorted(READ_BY_COMMAND["so"]))


@dataclass
class Actuator:
    """One scalar actuator: force or torque = control * optimal_force.

    Attributes
    ----------
    name, type : str
        ``type`` is one of :data:`ACTUATOR_TYPES`.
    optimal_force : float
        N (point actuators, translational coordinates) or N·m.
    min_control, max_control : float
        Control bounds (may be infinite).
    applies_force : bool
        False for disabled actuators (``appliesForce``/``isDisabled``); the
        static optimization drops them, as OpenSim does.
    coordinate : str
        CoordinateActuator.
    body, point, point_is_global, direction, force_is_global
        PointActuator (point in m).
    body_a, body_b, axis, torque_is_global
        TorqueActuator (``body_b`` None for none/ground).
    """

    name: str
    type: str
    optimal_force: float = 1.0
    min_control: float = -math.inf
    max_control: float = math.inf
    applies_force: bool = True
    coordinate: Optional[str] = None
    body: Optional[str] = None
    point: np.ndarray = field(default_factory=lambda: np.zeros(3))
    point_is_global: bool = False
    direction: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))
    force_is_global: bool = False
    body_a: Optional[str] = None
    body_b: Optional[str] = None
    axis: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    torque_is_global: bool = True
    source: Optional[str] = None

    def unit(self) -> str:
        """'N' or 'N·m' for a point actuator / torque actuator (coordinates: see the model)."""
        return "N" if self.type == "PointActuator" else "N·m"


# ------------------------------------------------------------------ parsing helpers
def _bool(text: str, where: str) -> bool:
    t = str(text).strip().lower()
    if t in ("true", "1", "yes"):
        return True
    if t in ("false", "0", "no"):
        return False
    raise FootmsInputError(f"{where}: {text!r} is not true/false; fix the value")


def _vec3(value: Any, where: str) -> np.ndarray:
    if isinstance(value, str):
        parts = value.split()
    else:
        parts = list(value) if isinstance(value, Iterable) else [value]
    if len(parts) != 3:
        raise FootmsInputError(f"{where}: needs 3 numbers, got {value!r}")
    return np.array([parse_number(str(p), where) for p in parts])


def _frame_name(name: Optional[str]) -> Optional[str]:
    """``/bodyset/pelvis`` -> ``pelvis``; empty -> None."""
    if name is None:
        return None
    n = name.strip()
    if not n:
        return None
    if "/" in n:
        n = n.rstrip("/").rsplit("/", 1)[-1]
    return n


def _check(act: Actuator, where: str) -> Actuator:
    if act.type not in ACTUATOR_TYPES:
        raise FootmsInputError(
            f"{where}: actuator {act.name!r} has type {act.type!r}; footms reads "
            f"{', '.join(ACTUATOR_TYPES)} (muscles belong in the model)")
    if not (act.optimal_force > 0 and math.isfinite(act.optimal_force)):
        raise FootmsInputError(f"{where}: actuator {act.name!r}: optimal_force must be > 0, "
                               f"is {act.optimal_force}")
    if act.min_control > act.max_control:
        raise FootmsInputError(f"{where}: actuator {act.name!r}: min_control {act.min_control} "
                               f"> max_control {act.max_control}")
    if act.type == "CoordinateActuator" and not act.coordinate:
        raise FootmsInputError(f"{where}: CoordinateActuator {act.name!r} has no <coordinate>; name one")
    if act.type == "PointActuator":
        if not act.body:
            raise FootmsInputError(f"{where}: PointActuator {act.name!r} has no <body>; name one")
        if not np.linalg.norm(act.direction) > 0:
            raise FootmsInputError(f"{where}: PointActuator {act.name!r}: direction is zero")
    if act.type == "TorqueActuator":
        if not act.body_a:
            raise FootmsInputError(f"{where}: TorqueActuator {act.name!r} has no <bodyA>; name one")
        if not np.linalg.norm(act.axis) > 0:
            raise FootmsInputError(f"{where}: TorqueActuator {act.name!r}: axis is zero")
    act.source = act.source or where
    return act


# ------------------------------------------------------------------ XML
def _from_element(el: ET.Element, where: str) -> Actuator:
    name = el.get("name", "")
    w = f"{where}: {el.tag} {name!r}"

    def text(tag: str) -> Optional[str]:
        c = el.find(tag)
        return None if c is None or c.text is None else c.text.strip()

    act = Actuator(name=name, type=el.tag)
    if (t := text("optimal_force")) is not None:
        act.optimal_force = parse_number(t, f"{w} <optimal_force>")
    if (t := text("min_control")) is not None:
        act.min_control = parse_number(t, f"{w} <min_control>")
    if (t := text("max_control")) is not None:
        act.max_control = parse_number(t, f"{w} <max_control>")
    if (t := text("appliesForce")) is not None:
        act.applies_force = _bool(t, f"{w} <appliesForce>")
    if (t := text("isDisabled")) is not None and _bool(t, f"{w} <isDisabled>"):
        act.applies_force = False
    if el.tag == "CoordinateActuator":
        act.coordinate = text("coordinate") or None
    elif el.tag == "PointActuator":
        act.body = _frame_name(text("body"))
        if (t := text("point")) is not None:
            act.point = _vec3(t, f"{w} <point>")
        if (t := text("point_is_global")) is not None:
            act.point_is_global = _bool(t, f"{w} <point_is_global>")
        if (t := text("direction")) is not None:
            act.direction = _vec3(t, f"{w} <direction>")
        if (t := text("force_is_global")) is not None:
            act.force_is_global = _bool(t, f"{w} <force_is_global>")
    elif el.tag == "TorqueActuator":
        act.body_a = _frame_name(text("bodyA"))
        act.body_b = _frame_name(text("bodyB"))
        if (t := text("axis")) is not None:
            act.axis = _vec3(t, f"{w} <axis>")
        if (t := text("torque_is_global")) is not None:
            act.torque_is_global = _bool(t, f"{w} <torque_is_global>")
    return _check(act, where)


def actuators_from_xml_elements(elements: Sequence[ET.Element | str], where: str,
                                skip_other: bool = False) -> tuple[list[Actuator], list[str]]:
    """Actuators from ForceSet object elements (or their XML text).

    Returns the actuators and the ``'Type name'`` of the elements that are
    not actuators footms reads (an error unless ``skip_other``).
    """
    acts: list[Actuator] = []
    other: list[str] = []
    for e in elements:
        el = ET.fromstring(e) if isinstance(e, str) else e
        if el.tag in ACTUATOR_TYPES:
            acts.append(_from_element(el, where))
        elif skip_other:
            other.append(f"{el.tag} {el.get('name', '')!r}")
        else:
            raise FootmsInputError(
                f"{where}: <{el.tag} name={el.get('name', '')!r}> is not an actuator footms reads "
                f"({', '.join(ACTUATOR_TYPES)}); remove it from the actuator file")
    return acts, other


def _read_xml(path: Path) -> list[Actuator]:
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as e:
        raise FootmsInputError(f"{path}: not valid XML ({e}); fix the file") from None
    fs = root if root.tag == "ForceSet" else root.find(".//ForceSet")
    if fs is None:
        raise FootmsInputError(f"{path}: no <ForceSet> (root is <{root.tag}>); give an OpenSim "
                               "actuator file such as gait2392_SO_Residual_Actuators.xml")
    objs = fs.find("objects")
    acts, _ = actuators_from_xml_elements(list(objs) if objs is not None else [], str(path))
    return acts


# ------------------------------------------------------------------ YAML / mappings
_KEYS = {
    "CoordinateActuator": {"coordinate"},
    "PointActuator": {"body", "point", "point_is_global", "direction", "force_is_global"},
    "TorqueActuator": {"bodyA", "bodyB", "body_a", "body_b", "axis", "torque_is_global"},
}
_COMMON = {"name", "type", "optimal_force", "min_control", "max_control", "applies_force", "appliesForce"}


def _from_mapping(spec: Mapping[str, Any], where: str) -> Actuator:
    typ = str(spec.get("type", "CoordinateActuator"))
    name = str(spec.get("name", ""))
    w = f"{where}: actuator {name or '?'}"
    if typ not in ACTUATOR_TYPES:
        raise FootmsInputError(f"{w}: type {typ!r} is not one of {', '.join(ACTUATOR_TYPES)}")
    extra = set(spec) - _COMMON - _KEYS[typ]
    if extra:
        raise FootmsInputError(f"{w}: unknown key(s) {sorted(extra)} for a {typ}; known: "
                               f"{', '.join(sorted(_COMMON | _KEYS[typ]))}")
    act = Actuator(name=name, type=typ)
    for key in ("optimal_force", "min_control", "max_control"):
        if key in spec:
            setattr(act, key, parse_number(str(spec[key]), f"{w}.{key}"))
    for key in ("applies_force", "appliesForce"):
        if key in spec:
            act.applies_force = _bool(spec[key], f"{w}.{key}")
    if typ == "CoordinateActuator":
        act.coordinate = spec.get("coordinate")
        if not name and act.coordinate:
            act.name = f"reserve_{act.coordinate}"
    elif typ == "PointActuator":
        act.body = _frame_name(spec.get("body"))
        if "point" in spec:
            act.point = _vec3(spec["point"], f"{w}.point")
        if "direction" in spec:
            act.direction = _vec3(spec["direction"], f"{w}.direction")
        for key in ("point_is_global", "force_is_global"):
            if key in spec:
                setattr(act, key, _bool(spec[key], f"{w}.{key}"))
    else:
        act.body_a = _frame_name(spec.get("bodyA", spec.get("body_a")))
        act.body_b = _frame_name(spec.get("bodyB", spec.get("body_b")))
        if "axis" in spec:
            act.axis = _vec3(spec["axis"], f"{w}.axis")
        if "torque_is_global" in spec:
            act.torque_is_global = _bool(spec["torque_is_global"], f"{w}.torque_is_global")
    if not act.name:
        raise FootmsInputError(f"{where}: an actuator has no name; give one")
    return _check(act, where)


def reserve_actuators(reserves: Mapping[str, Any], where: str = "reserves") -> list[Actuator]:
    """CoordinateActuators ``reserve_<coordinate>`` from ``{coordinate: optimal_force | mapping}``.

    Controls are unbounded unless the mapping gives ``min_control``/``max_control``.
    """
    acts = []
    for coord, spec in reserves.items():
        if isinstance(spec, Mapping):
            d = {"type": "CoordinateActuator", "coordinate": str(coord), **spec}
        else:
            d = {"type": "CoordinateActuator", "coordinate": str(coord), "optimal_force": spec}
        d.setdefault("name", f"reserve_{coord}")
        acts.append(_from_mapping(d, where))
    return acts


def actuators_from_mapping(cfg: Mapping[str, Any], where: str = "config") -> list[Actuator]:
    """Actuators from a YAML mapping with ``actuators:`` (list) and/or ``reserves:`` (mapping)."""
    if "static_optimization" in cfg and isinstance(cfg["static_optimization"], Mapping):
        cfg = cfg["static_optimization"]
    acts: list[Actuator] = []
    lst = cfg.get("actuators") or []
    if not isinstance(lst, Sequence) or isinstance(lst, (str, bytes)):
        raise FootmsInputError(f"{where}: 'actuators' must be a list of actuator mappings")
    for spec in lst:
        if not isinstance(spec, Mapping):
            raise FootmsInputError(f"{where}: each entry of 'actuators' must be a mapping, got {spec!r}")
        acts.append(_from_mapping(spec, where))
    res = cfg.get("reserves") or {}
    if not isinstance(res, Mapping):
        raise FootmsInputError(f"{where}: 'reserves' must map coordinate names to optimal forces")
    acts.extend(reserve_actuators(res, where))
    if "actuators" not in cfg and "reserves" not in cfg:
        raise FootmsInputError(f"{where}: no 'actuators:' or 'reserves:' section; add one")
    names = [a.name for a in acts]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise FootmsInputError(f"{where}: actuator name(s) repeat: {', '.join(dup)}; names must be unique")
    return acts


def read_actuators(path: str | os.PathLike[str]) -> list[Actuator]:
    """Read actuators from an OpenSim ForceSet ``.xml`` or a footms ``.yaml``/``.yml`` file."""
    p = Path(path)
    if not p.is_file():
        raise FootmsInputError(f"{p}: actuator file not found; check the path")
    if p.suffix.lower() in (".yaml", ".yml"):
        doc = read_yaml(p, "actuator file") or {}
        if not isinstance(doc, Mapping):
            raise FootmsInputError(f"{p}: expected a mapping with 'actuators:'/'reserves:'")
        acts = actuators_from_mapping(doc, str(p))
    else:
        acts = _read_xml(p)
    for a in acts:
        a.source = str(p)
    return acts


# ------------------------------------------------------------------ writing
def _fmt_num(x: float) -> str:
    x = float(x)
    if math.isinf(x):
        return "Inf" if x > 0 else "-Inf"  # as OpenSim writes it
    return repr(x)


def format_actuators(actuators: Iterable[Actuator], name: str = "actuators") -> str:
    """OpenSim 4 ForceSet XML (``<ForceSet><objects>...``) of ``actuators``.

    Bodies are written by name (OpenSim 4.6's PointActuator ``body`` and
    TorqueActuator ``bodyA``/``bodyB`` are body-name properties, not socket
    paths); :func:`read_actuators` reads the file back.
    """
    def frame(b: Optional[str]) -> str:
        return b or ""

    def vec(v) -> str:
        return " ".join(_fmt_num(x) for x in np.asarray(v, float).reshape(3))

    def boolean(b: bool) -> str:
        return "true" if b else "false"

    i3, i4 = "\t" * 3, "\t" * 4
    lines = ['<?xml version="1.0" encoding="UTF-8" ?>', '<OpenSimDocument Version="40000">',
             f"\t<ForceSet name={quoteattr(name)}>", "\t\t<objects>"]
    for a in actuators:
        if a.type not in ACTUATOR_TYPES:
            raise FootmsInputError(f"actuator {a.name!r}: type {a.type!r} cannot be written "
                                   f"({', '.join(ACTUATOR_TYPES)})")
        body = [("appliesForce", boolean(a.applies_force)), ("min_control", _fmt_num(a.min_control)),
                ("max_control", _fmt_num(a.max_control)), ("optimal_force", _fmt_num(a.optimal_force))]
        if a.type == "CoordinateActuator":
            body.append(("coordinate", a.coordinate or ""))
        elif a.type == "PointActuator":
            body += [("body", frame(a.body)), ("point", vec(a.point)),
                     ("point_is_global", boolean(a.point_is_global)), ("direction", vec(a.direction)),
                     ("force_is_global", boolean(a.force_is_global))]
        else:
            body += [("bodyA", frame(a.body_a)), ("bodyB", frame(a.body_b)), ("axis", vec(a.axis)),
                     ("torque_is_global", boolean(a.torque_is_global))]
        lines.append(f"{i3}<{a.type} name={quoteattr(a.name)}>")
        lines += [f"{i4}<{k}>{escape(v)}</{k}>" for k, v in body]
        lines.append(f"{i3}</{a.type}>")
    lines += ["\t\t</objects>", "\t\t<groups />", "\t</ForceSet>", "</OpenSimDocument>"]
    return "\n".join(lines) + "\n"


def write_actuators(path: str | os.PathLike[str], actuators: Iterable[Actuator],
                    name: str = "actuators") -> Path:
    """Write ``actuators`` as an OpenSim ForceSet XML file, atomically (``opensim.ForceSet(path)`` loads it)."""
    return atomic_write_text(path, format_actuators(actuators, name))
