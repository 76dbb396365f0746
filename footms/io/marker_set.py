"""OpenSim MarkerSet files (.xml): read them, and merge one into a model (``Model::updateMarkerSet``).

Marker locations in the frame of their body, m.
"""
from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Iterable, Mapping, Optional

import numpy as np

from footms.io.errors import FootmsInputError
from footms.model import Marker, Model

__all__ = ["read_marker_set", "update_marker_set"]


def _child_text(el: ET.Element, tag: str) -> Optional[str]:
    c = el.find(tag)
    if c is None or c.text is None:
        return None
    return c.text.strip()


def _body_from_socket(text: str) -> str:
    s = text.strip()
    if s in ("/ground", "ground", "../ground"):
        return "ground"
    if s.startswith("/bodyset/"):
        return s[len("/bodyset/"):]
    return s.split("/")[-1]


def read_marker_set(path: str | os.PathLike[str]) -> dict[str, Marker]:
    """Markers of an OpenSim ``MarkerSet`` file (3.x ``<body>`` or 4.x ``socket_parent_frame``).

    Returns ``{name: Marker}`` in file order (locations in m, in the body frame).
    """
    p = Path(path)
    if not p.is_file():
        raise FootmsInputError(f"{p}: marker set file not found; check marker_set_file")
    try:
        root = ET.parse(p).getroot()
    except ET.ParseError as e:
        raise FootmsInputError(f"{p}: not valid XML ({e}); fix the file") from None
    mset = root if root.tag == "MarkerSet" else root.find(".//MarkerSet")
    if mset is None:
        raise FootmsInputError(f"{p}: no <MarkerSet> element; give an OpenSim marker set file")
    objs = mset.find("objects")
    out: dict[str, Marker] = {}
    for el in (list(objs) if objs is not None else []):
        if el.tag != "Marker":
            continue
        name = el.get("name", "")
        where = f"{p}: <Marker name={name!r}>"
        body = _child_text(el, "socket_parent_frame") or _child_text(el, "body")
        if not body:
            raise FootmsInputError(f"{where} has no <body> or <socket_parent_frame>; add the body")
        loc = _child_text(el, "location") or "0 0 0"
        try:
            xyz = [float(v) for v in loc.split()]
        except ValueError:
            raise FootmsInputError(f"{where}: <location> {loc!r} is not three numbers") from None
        if len(xyz) != 3:
            raise FootmsInputError(f"{where}: <location> {loc!r} is not three numbers")
        fixed = (_child_text(el, "fixed") or "false").lower() in ("true", "1", "yes")
        out[name] = Marker(name=name, body=_body_from_socket(body), location=np.array(xyz), fixed=fixed)
    return out


def update_marker_set(model: Model, markers: Mapping[str, Marker] | Iterable[Marker]) -> Model:
    """A copy of ``model`` with ``markers`` merged in as ``Model::updateMarkerSet`` does.

    A model marker with the same name is removed and the new one appended;
    markers of the model not in ``markers`` stay. Each new marker's body
    must exist in the model.
    """
    new = list(markers.values()) if isinstance(markers, Mapping) else list(markers)
    out = model.copy()
    known = set(out.bodies) | {"ground"}
    bad = [f"{m.name} (body {m.body})" for m in new if m.body not in known]
    if bad:
        raise FootmsInputError(
            f"marker set: markers on bodies the model '{model.name}' does not have: "
            + ", ".join(bad) + "; fix the marker set or the model"
        )
    for m in new:
        out.markers.pop(m.name, None)
        out.markers[m.name] = Marker(name=m.name, body=m.body, location=np.array(m.location, float),
                                     fixed=bool(m.fixed))
    return out
