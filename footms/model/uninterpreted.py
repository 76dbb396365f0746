"""Components footms keeps in a model without interpreting them, and what each one changes.

The rule (never a silently wrong number): a component footms does not
interpret and that changes what a command computes makes that command stop
with an error naming the component, its path in the model and what to do;
``ignore`` (the commands' ``--ignore-component NAME``) proceeds knowingly.
Components that cannot change a command's result (probes, display geometry,
controllers for the kinematic tools) are only listed, once, when the model
is read.

What footms does not interpret is whatever the reader left as raw XML in
``Model.other_xml`` (and in the muscles' and path actuators' ``extra_xml``),
and the wrap objects of a type footms reads but does not compute (those
whose class has ``computed`` False: WrapTorus), with every path wrap over
them. So when a component type becomes interpreted (the reader turns it
into model data instead of raw XML), it stops being reported here without
any change to this module. A wrap object no path uses changes nothing.

Quantities (what a command computes), as used by :func:`check_interpreted`:

``"lengths"``       muscle-tendon path lengths
``"moment_arms"``   moment arms (and everything built on them)
``"ik"``            inverse kinematics
``"id"``            inverse dynamics
``"so"``            static optimization
``"scale"``         a scaled model (geometry footms would not scale)
``"forward"``       forward dynamics
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Iterable, Optional

# the functions take a footms.model.Model (duck-typed: footms.model.model imports this module)

__all__ = [
    "QUANTITIES",
    "Uninterpreted",
    "UninterpretedComponentError",
    "uninterpreted_components",
    "uninterpreted_for",
    "check_interpreted",
    "summary",
]

QUANTITIES = ("lengths", "moment_arms", "ik", "id", "so", "scale", "forward")

_QUANTITY_TEXT = {
    "lengths": "muscle lengths",
    "moment_arms": "moment arms",
    "ik": "inverse kinematics",
    "id": "inverse dynamics",
    "so": "static optimization",
    "scale": "scaling",
    "forward": "forward dynamics",
}

#: Component classes that a command reads itself although the model keeps them uninterpreted:
#: static optimization takes the model's scalar actuators as OpenSim's does (footms.io.actuators);
#: the reader's summary does not list these commands as changed by them.
READ_BY_COMMAND: dict[str, frozenset[str]] = {
    "so": frozenset({"CoordinateActuator", "PointActuator", "TorqueActuator"}),
}

#: What each category of component changes.
AFFECTS: dict[str, frozenset[str]] = {
    "wrap": frozenset({"lengths", "moment_arms", "so", "scale", "forward"}),
    "unused_wrap": frozenset(),
    "constraint": frozenset({"moment_arms", "ik", "so", "scale", "forward"}),
    "force": frozenset({"id", "so", "forward"}),
    "force_with_geometry": frozenset({"id", "so", "scale", "forward"}),
    "actuator": frozenset({"so", "forward"}),
    "contact_geometry": frozenset({"scale"}),
    "controller": frozenset({"forward"}),
    "probe": frozenset(),
    "display": frozenset(),
    "unknown": frozenset(QUANTITIES),
}

_CATEGORY_TEXT = {
    "wrap": "wrap object",
    "unused_wrap": "unused wrap object",
    "constraint": "constraint",
    "force": "force element",
    "force_with_geometry": "force element",
    "actuator": "actuator",
    "contact_geometry": "contact geometry",
    "controller": "controller",
    "probe": "probe",
    "display": "display geometry",
    "unknown": "component",
}

_ACTUATORS = {"CoordinateActuator", "PointActuator", "TorqueActuator", "BodyActuator",
              "PointToPointActuator", "ActivationCoordinateActuator", "SpringGeneralizedForce_Actuator"}
_GEOMETRIC_FORCES = {"PointToPointSpring", "BushingForce", "PathSpring", "ClutchedPathSpring",
                     "ExpressionBasedPointToPointForce", "ExpressionBasedBushingForce", "FunctionBasedBushingForce",
                     "HuntCrossleyForce", "ElasticFoundationForce", "SmoothSphereHalfSpaceForce",
                     "Blankevoort1991Ligament", "Ligament", "PathActuator", "McKibbenActuator"}
_FORCES = {"CoordinateLimitForce", "SpringGeneralizedForce", "ExpressionBasedCoordinateForce",
           "PrescribedForce", "ExternalForce", "Force"} | _GEOMETRIC_FORCES
_HARMLESS = {"PhysicalOffsetFrame": "display", "Station": "display", "FrameGeometry": "display",
             "Mesh": "display", "Brick": "display", "Sphere": "display", "Cylinder": "display",
             "Ellipsoid": "display", "Cone": "display", "Arrow": "display", "Line": "display",
             "IMU": "probe", "Marker": "display"}


def _force_category(tag: str) -> str:
    if tag in _ACTUATORS:
        return "actuator"
    if tag in _GEOMETRIC_FORCES:
        return "force_with_geometry"
    if tag in _FORCES or tag.endswith("Force") or "Force" in tag or tag.endswith("Spring") \
            or "Ligament" in tag:
        return "force"
    if tag.endswith("Actuator"):
        return "actuator"
    return "unknown"


def _category_of(set_key: str, tag: str) -> str:
    if set_key.startswith("WrapObjectSet:") or tag == "PathWrapSet":
        return "wrap"
    if set_key == "ForceSet":
        return _force_category(tag)
    if set_key == "ConstraintSet":
        return "constraint"
    if set_key == "ContactGeometrySet":
        return "contact_geometry"
    if set_key == "ControllerSet":
        return "controller"
    if set_key == "ProbeSet":
        return "probe"
    # ComponentSet, body components, model-level elements: by kind
    if tag in _HARMLESS:
        return _HARMLESS[tag]
    if tag.endswith("Constraint"):
        return "constraint"
    if tag.startswith("Wrap"):
        return "wrap"
    if tag.startswith("Contact"):
        return "contact_geometry"
    if tag.endswith("Controller"):
        return "controller"
    if tag.endswith("Probe"):
        return "probe"
    cat = _force_category(tag)
    return cat


@dataclass(frozen=True)
class Uninterpreted:
    """One component footms keeps but does not interpret.

    Attributes
    ----------
    name : str
        The component's name (what ``ignore`` / ``--ignore-component`` takes).
    kind : str
        Its OpenSim class (XML tag), e.g. ``WrapCylinder``.
    path : str
        Where it is in the model, e.g. ``/bodyset/r_humerus/WrapObjectSet/TRI``.
    category : str
        A key of :data:`AFFECTS`.
    """

    name: str
    kind: str
    path: str
    category: str

    @property
    def affects(self) -> frozenset[str]:
        """The quantities (``AFFECTS``) this component would change."""
        return AFFECTS[self.category]

    def describe(self) -> str:
        """One line naming the component, its kind and path."""
        return f"{_CATEGORY_TEXT[self.category]} '{self.name}' ({self.kind}) at {self.path}"


def _parse(xml_text: str) -> Optional[ET.Element]:
    try:
        return ET.fromstring(xml_text)
    except ET.ParseError:  # pragma: no cover - the reader wrote it
        return None


def _entries(model) -> Iterable[Uninterpreted]:
    lower = {"ForceSet": "forceset", "ConstraintSet": "constraintset", "ContactGeometrySet": "contactgeometryset",
             "ControllerSet": "controllerset", "ProbeSet": "probeset", "ComponentSet": "componentset"}
    for key, items in model.other_xml.items():
        for text in items:
            el = _parse(text)
            if el is None:
                continue
            tag = el.tag.replace("__osimcolons__", "::")
            if key.startswith("WrapObjectSet:"):
                body = key.split(":", 1)[1]
                base = "/ground" if body == "ground" else f"/bodyset/{body}"
                objs = el.find("objects")
                for w in (objs if objs is not None else []):
                    yield Uninterpreted(w.get("name", ""), w.tag, f"{base}/WrapObjectSet/{w.get('name', '')}",
                                        "wrap")
                continue
            if key.startswith("BodyComponents:"):
                body = key.split(":", 1)[1]
                base = "/ground" if body == "ground" else f"/bodyset/{body}"
                yield Uninterpreted(el.get("name", ""), tag, f"{base}/{el.get('name', '')}",
                                    _category_of("ComponentSet", tag))
                continue
            if key == "Model":
                yield Uninterpreted(el.get("name", tag), tag, f"/{tag}", _category_of("Model", tag))
                continue
            setname = lower.get(key, key.lower())
            yield Uninterpreted(el.get("name", ""), tag, f"/{setname}/{el.get('name', '')}",
                                _category_of(key, tag))
    owners = [("forceset", m) for m in model.muscles.values()]
    owners += [("forceset", a) for a in getattr(model, "path_actuators", {}).values()]
    for setname, m in owners:
        for text in m.extra_xml:
            if not text.startswith("<PathWrapSet"):
                continue
            el = _parse(text)
            objs = el.find("objects") if el is not None else None
            for pw in (objs if objs is not None else []):
                wrap = pw.findtext("wrap_object") or pw.findtext("socket_wrap_object") or pw.get("name", "")
                wrap = wrap.strip().split("/")[-1]
                yield Uninterpreted(wrap, "PathWrap", f"/{setname}/{m.name}/GeometryPath/PathWrapSet/"
                                    f"{pw.get('name', '')} (wraps over '{wrap}')", "wrap")
    # wrap objects read as model data but not computed (WrapTorus), and the path wraps over them
    users: dict[str, list] = {}
    for setname, m in owners:
        for pw in getattr(m.path, "wraps", ()):
            users.setdefault(pw.wrap_object, []).append((setname, m, pw))
    for w in getattr(model, "wrap_objects", {}).values():
        if getattr(w, "computed", True):
            continue
        base = "/ground" if w.body == "ground" else f"/bodyset/{w.body}"
        used = users.get(w.name, [])
        yield Uninterpreted(w.name, w.type, f"{base}/WrapObjectSet/{w.name}", "wrap" if used else "unused_wrap")
        for setname, m, pw in used:
            yield Uninterpreted(w.name, "PathWrap", f"/{setname}/{m.name}/GeometryPath/PathWrapSet/"
                                f"{pw.name} (wraps over '{w.name}')", "wrap")


def uninterpreted_components(model) -> list[Uninterpreted]:
    """Every component of ``model`` footms keeps without interpreting it (model order)."""
    return list(_entries(model))


def uninterpreted_for(model, quantity: str, ignore: Iterable[str] = (),
                      interpreted_kinds: Iterable[str] = ()) -> list[Uninterpreted]:
    """The uninterpreted components that change ``quantity`` (one of :data:`QUANTITIES`).

    ``ignore``: component names (or kinds) to leave out; ``interpreted_kinds``:
    component classes the calling command interprets itself (e.g. static
    optimization reads CoordinateActuators from the raw ForceSet).
    """
    if quantity not in QUANTITIES:
        raise ValueError(f"unknown quantity {quantity!r}; use one of {', '.join(QUANTITIES)}")
    skip = set(ignore)
    kinds = set(interpreted_kinds)
    return [u for u in uninterpreted_components(model)
            if quantity in u.affects and u.name not in skip and u.kind not in skip and u.kind not in kinds]


class UninterpretedComponentError(ValueError):
    """A command would compute a wrong number: the model has components footms does not interpret.

    Attributes
    ----------
    components : list of Uninterpreted
    quantity : str
    """

    def __init__(self, message: str, components: list[Uninterpreted], quantity: str):
        super().__init__(message)
        self.components = components
        self.quantity = quantity


def check_interpreted(model, quantity: str, ignore: Optional[Iterable[str]] = None,
                      interpreted_kinds: Iterable[str] = (), command: Optional[str] = None) -> None:
    """Stop when a component footms does not interpret would change ``quantity``.

    Parameters
    ----------
    model : Model
    quantity : str
        One of :data:`QUANTITIES`.
    ignore : iterable of str, optional
        Names (or kinds) of components to proceed without, knowingly;
        default the model's own ``ignored_components``.
    interpreted_kinds : iterable of str
        Classes the calling command interprets itself.
    command : str, optional
        The command's name for the message (e.g. ``'footms so'``).

    Raises
    ------
    UninterpretedComponentError
        Naming each component, its path and the fix.
    """
    if ignore is None:
        ignore = getattr(model, "ignored_components", ())
    bad = uninterpreted_for(model, quantity, ignore, interpreted_kinds)
    if not bad:
        return
    what = _QUANTITY_TEXT[quantity]
    who = command or what
    shown = bad[:12]
    lines = "\n  - ".join(u.describe() for u in shown)
    more = f"\n  ... and {len(bad) - len(shown)} more" if len(bad) > len(shown) else ""
    names = sorted({u.name for u in bad})
    flag = " ".join(f"--ignore-component {n}" for n in names[:3]) + (" ..." if len(names) > 3 else "")
    raise UninterpretedComponentError(
        f"model '{model.name}': {who} stops: footms does not interpret "
        f"{'this component' if len(bad) == 1 else f'these {len(bad)} components'}, which change(s) the "
        f"{what}, so the result would be wrong:\n  - {lines}{more}\n"
        f"Remove {'it' if len(bad) == 1 else 'them'} from the model, or proceed knowingly without "
        f"{'it' if len(bad) == 1 else 'them'} ({flag}; the result then ignores "
        f"{'it' if len(bad) == 1 else 'them'}).",
        bad, quantity)


def summary(model) -> list[str]:
    """Short lines for the model's uninterpreted components: what they change, grouped by category."""
    comps = uninterpreted_components(model)
    if not comps:
        return []
    by: dict[str, list[Uninterpreted]] = {}
    for u in comps:
        by.setdefault(u.category if u.category != "force_with_geometry" else "force", []).append(u)
    lines = []
    for cat, us in by.items():
        kinds = sorted({u.kind for u in us})
        aff = sorted(set().union(*(u.affects - {q for q, kinds in READ_BY_COMMAND.items() if u.kind in kinds}
                                   for u in us)), key=QUANTITIES.index)
        text = ", ".join(_QUANTITY_TEXT[q] for q in aff) if aff else "nothing footms computes"
        label = _CATEGORY_TEXT[cat] + ("s" if len(us) > 1 and not _CATEGORY_TEXT[cat].endswith("geometry") else "")
        lines.append(f"{len(us)} {label} ({', '.join(kinds)}): changes {text}")
    return lines
