"""Multi-segment foot marker protocols with their bony points on the 26 bones.

Every marker of a protocol is a bony point (scan frame) placed on the gm26
bone whose surface is nearest to it, in that bone's body frame, optionally
moved ``offset`` along the outward surface normal (skin and marker radius;
default 0: on the bone, as the five-segment foot's virtual AFM markers, for
the scale stage's marker placer to move onto the static trial).

Protocols (foot markers only; the shank markers live on the tibia of the
attached model, :mod:`footms.leg.gm26_attach`):

``afm``   Amsterdam Foot Model (thesis Table B.1): CAP HEE ST PT TN MT1B MT5B
          MT1 MT5 MT2B MT2 HLX, from the ``afm_<ABBR>`` landmarks or proposals
          (:mod:`footms.foot.propose`); names ``R<ABBR>``/``L<ABBR>``.
``rice``  the Rice et al. multi-segment set of ``rice-multisegment-foot``
          (:data:`footms.datasets.rice_runner.RICE_FROM_AFM` for the markers at an
          AFM landmark; RM3P/RM3D the dorsal base/head of MT3 and RD2 the dorsal
          point of the second distal phalanx, from the bone geometry).
``ofm``   Oxford Foot Model (``openofm`` C3D labels): HEE PCA STL LCA P1M D1M
          P5M D5M HLX from the matching AFM landmarks (HEE, CAP, ST, PT, MT1B,
          MT1, MT5B, MT5, HLX) and TOE midway between the dorsal heads of MT2 and
          MT3 (on MT2); CPG, a wand marker off the bone, is not placed.
``dense`` three points per bone (dorsal proximal, dorsal distal, and medial
          or lateral), 6 mm off the surface: a synthetic protocol for tests and
          for planning marker sets, not a lab protocol.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Optional

import numpy as np
import trimesh

from footms.foot.gm26.bones import BONES
from footms.foot.meshgeom import Bone, surface_distance, unit
from footms.foot.propose import propose_landmarks
from footms.io.errors import FootmsInputError
from footms.model import Marker, Model

__all__ = ["PROTOCOLS", "PlacedBonyMarker", "geometric_point", "protocol_markers", "dense_markers",
           "add_markers", "DENSE_OFFSET", "afm_points", "five_segment_markers_to_bones"]

#: protocol -> marker stem -> ("afm", AFM abbreviation) or ("geometry", point name)
PROTOCOLS: dict[str, dict[str, tuple[str, str]]] = {
    "afm": {a: ("afm", a) for a in ("CAP", "HEE", "ST", "PT", "TN", "MT1B", "MT5B", "MT1", "MT5", "MT2B", "MT2",
                                    "HLX")},
    "rice": {"PC": ("afm", "CAP"), "DC": ("afm", "HEE"), "LC": ("afm", "PT"), "MC": ("afm", "ST"),
             "NAV": ("afm", "TN"), "MB1": ("afm", "MT1B"), "MB2": ("afm", "MT2B"), "MB5": ("afm", "MT5B"),
             "MH1": ("afm", "MT1"), "MH2": ("afm", "MT2"), "MH5": ("afm", "MT5"), "D1": ("afm", "HLX"),
             "M3P": ("geometry", "metatarsal3_base_dorsal"), "M3D": ("geometry", "metatarsal3_head_dorsal"),
             "D2": ("geometry", "distal_phalanx2_dorsal")},
    "ofm": {"HEE": ("afm", "HEE"), "PCA": ("afm", "CAP"), "STL": ("afm", "ST"), "LCA": ("afm", "PT"),
            "P1M": ("afm", "MT1B"), "D1M": ("afm", "MT1"), "P5M": ("afm", "MT5B"), "D5M": ("afm", "MT5"),
            "HLX": ("afm", "HLX"), "TOE": ("geometry", "toe_mt2_mt3")},
}
#: surface offset of the dense synthetic protocol (m)
DENSE_OFFSET = 6e-3


@dataclass
class PlacedBonyMarker:
    """A protocol marker on a gm26 bone: body frame location (m), bony point (model frame), source."""

    name: str
    bone: str
    body: str
    location: np.ndarray
    point_model: np.ndarray
    source: str
    bone_distance: float

    def row(self) -> dict:
        """A markers.csv row (m)."""
        return {"marker": self.name, "bone": self.bone, "body": self.body, "x": self.location[0],
                "y": self.location[1], "z": self.location[2], "source": self.source,
                "bone_distance_mm": 1e3 * self.bone_distance}


def _body_meshes(foot) -> dict[str, trimesh.Trimesh]:
    return {b: foot.body_mesh(b) for b in BONES}


def _model_meshes(foot) -> dict[str, trimesh.Trimesh]:
    out = {}
    for b in BONES:
        m = foot.meshes_scan[b].copy()
        m.vertices = foot.frame.point_to_model(foot.meshes_scan[b].vertices)
        out[b] = m
    return out


def _dorsal(mesh: trimesh.Trimesh, lo: float, hi: float) -> np.ndarray:
    """Dorsal-most vertex (model +y) of the part of ``mesh`` between fractions lo..hi of its x extent."""
    v = np.asarray(mesh.vertices)
    x = v[:, 0]
    f = (x - x.min()) / max(np.ptp(x), 1e-12)
    sel = (f >= lo) & (f <= hi)
    return v[sel][np.argmax(v[sel][:, 1])]


def geometric_point(foot, name: str) -> tuple[str, np.ndarray]:
    """``(bone, point)`` (model frame, m) of a geometry-defined bony point of :data:`PROTOCOLS`."""
    mm = _model_meshes(foot)
    if name == "metatarsal3_base_dorsal":
        return "metatarsal3", _dorsal(mm["metatarsal3"], 0.0, 0.2)
    if name == "metatarsal3_head_dorsal":
        return "metatarsal3", _dorsal(mm["metatarsal3"], 0.8, 1.0)
    if name == "distal_phalanx2_dorsal":
        return "distal_phalanx2", _dorsal(mm["distal_phalanx2"], 0.0, 1.0)
    if name == "toe_mt2_mt3":
        p = 0.5 * (_dorsal(mm["metatarsal2"], 0.8, 1.0) + _dorsal(mm["metatarsal3"], 0.8, 1.0))
        return "metatarsal2", p
    raise KeyError(f"no geometric bony point '{name}'")


def _nearest_bone(p: np.ndarray, bones: Mapping[str, Bone]) -> tuple[str, float, np.ndarray]:
    """``(bone, distance (m), outward unit normal)`` of the bone surface nearest to ``p`` (model frame)."""
    best = None
    for b, bone in bones.items():
        d, _ = surface_distance(p[None], bone)
        if best is None or d[0] < best[1]:
            _, i = bone.tree.query(p)
            best = (b, float(d[0]), unit(bone.normals[int(i)]))
    return best


def protocol_markers(foot, protocol: str, bony_points: Optional[Mapping[str, np.ndarray]] = None,
                     prefix: Optional[str] = None, offset: float = 0.0) -> tuple[list[PlacedBonyMarker], list[str]]:
    """The foot markers of ``protocol`` on the gm26 bones; ``(markers, notes)``.

    Parameters
    ----------
    foot : Gm26Foot
    protocol : "afm" | "rice" | "ofm" | "dense"
    bony_points : mapping ``afm_<ABBR>`` -> scan-frame point (m)
        The AFM bony points (landmark file or proposals); needed by afm, rice and ofm.
    prefix : str
        Marker-name prefix (default ``R``/``L`` by side).
    offset : float
        Distance (m) off the bone along the outward surface normal.
    """
    if protocol == "dense":
        return dense_markers(foot, prefix), []
    if protocol not in PROTOCOLS:
        raise FootmsInputError(f"marker protocol '{protocol}' not known; use {', '.join(PROTOCOLS)} or dense")
    pre = prefix if prefix is not None else ("R" if foot.side == "right" else "L")
    mm = _model_meshes(foot)
    surfaces = {b: Bone.from_mesh(b, m, max_edge=3e-3) for b, m in mm.items()}
    out, notes, missing = [], [], []
    for stem, (kind, key) in PROTOCOLS[protocol].items():
        if kind == "afm":
            p_scan = None if bony_points is None else bony_points.get(f"afm_{key}")
            if p_scan is None:
                missing.append(f"afm_{key} (for {pre}{stem})")
                continue
            p = foot.frame.point_to_model(np.asarray(p_scan, float))
            src = f"AFM bony point afm_{key}"
        else:
            _, p = geometric_point(foot, key)
            src = f"bone geometry: {key}"
        bone, d, normal = _nearest_bone(p, surfaces)
        q = p + offset * normal
        out.append(PlacedBonyMarker(f"{pre}{stem}", bone, foot.body(bone), q - foot.bones[bone].origin_model, q,
                                    src, d))
    if missing:
        raise FootmsInputError(
            f"marker protocol '{protocol}': bony point(s) missing: {', '.join(missing)}. Fix: add them to the "
            "landmark file (footms landmarks propose writes the afm_<ABBR> points).")
    if protocol == "ofm":
        notes.append(f"{pre}CPG (calcaneus wand marker, off the bone) is not placed on a bone")
    return out, notes


def dense_markers(foot, prefix: Optional[str] = None, offset: float = DENSE_OFFSET) -> list[PlacedBonyMarker]:
    """Three markers per bone (the ``dense`` protocol): dorsal proximal, dorsal distal, medial/lateral side.

    Side point: lateral for the bones of rays 3-5 and the calcaneus/cuboid, medial otherwise.
    Names ``<prefix><BONE>_<P|D|S>``; locations ``offset`` (m) off the surface along its normal.
    """
    pre = prefix if prefix is not None else ("R" if foot.side == "right" else "L")
    lateral_sign = 1.0 if foot.side == "right" else -1.0
    out = []
    for b in BONES:
        m = foot.body_mesh(b)
        v = np.asarray(m.vertices)
        n = np.asarray(m.vertex_normals)
        x = v[:, 0]
        f = (x - x.min()) / max(np.ptp(x), 1e-12)
        lat = any(t in b for t in ("3", "4", "5", "calcaneus", "cuboid", "lateral"))
        s = lateral_sign if lat else -lateral_sign
        picks = []
        for tag, sel, key in (("P", f <= 0.35, v[:, 1]), ("D", f >= 0.65, v[:, 1]), ("S", (f > 0.3) & (f < 0.7), s * v[:, 2])):
            idx = np.flatnonzero(sel)
            if idx.size == 0:
                idx = np.arange(len(v))
            i = idx[np.argmax(key[idx])]
            picks.append((tag, v[i] + offset * n[i]))
        for tag, loc in picks:
            out.append(PlacedBonyMarker(f"{pre}{b.upper()}_{tag}", b, foot.body(b), loc,
                                        loc + foot.bones[b].origin_model, "dense synthetic protocol", offset))
    return out


def add_markers(model: Model, markers) -> Model:
    """``model`` with the placed markers added (replacing markers of the same name)."""
    for mk in markers:
        model.markers[mk.name] = Marker(mk.name, mk.body, np.asarray(mk.location, float).copy())
    return model


def afm_points(foot, landmarks: Mapping[str, np.ndarray]) -> tuple[dict[str, np.ndarray], list[str]]:
    """The ``afm_<ABBR>`` bony points (scan frame, m): from ``landmarks``, else proposed on the foot's meshes.

    Returns ``(points, notes)``; the notes say when the points were proposed.
    """
    given = {k: np.asarray(v, float) for k, v in landmarks.items() if k.startswith("afm_")}
    if given:
        return given, []
    meshes = {b: foot.meshes_scan[b] for b in BONES[:12]}
    meshes["phalanges"] = [foot.meshes_scan[b] for b in BONES[12:]]
    ps = propose_landmarks(meshes, foot.side, morphological=False)
    pts = {k: p.position for k, p in ps.points.items() if k.startswith("afm_")}
    return pts, [f"AFM bony points proposed on the meshes ({len(pts)}; the landmark file has none)"]


#: five-segment segment -> the gm26 bones it holds
_SEGMENT_BONES = {"talus": ("talus",), "calcaneus": ("calcaneus",),
                  "midfoot": ("navicular", "cuboid", "medial_cuneiform", "intermediate_cuneiform", "lateral_cuneiform"),
                  "forefoot": tuple(f"metatarsal{k}" for k in range(1, 6)),
                  "toes": tuple(b for b in BONES if "phalanx" in b)}


def five_segment_markers_to_bones(markers: Mapping[str, Marker], gm26_doc: Mapping, side_suffix: str
                                  ) -> tuple[dict[str, Marker], list[str]]:
    """Markers on the five-segment foot's bodies (``calcaneus_r``, ``forefoot_r``...) moved to the gm26 bones.

    ``gm26_doc`` is ``gm26.yaml`` of build-foot (:meth:`footms.foot.gm26.build.Gm26Foot.to_dict`: the
    bone origins and centres of mass and the five segments' origins, model frame, m). A marker keeps its
    place in the foot model frame and goes to the bone of its segment whose centre of mass is nearest
    (location in that bone's body frame). Other markers are kept. Returns ``(markers, notes)``.
    """
    seg_origin = {k: np.asarray(v, float) for k, v in gm26_doc.get("five_segment_origins_model", {}).items()}
    bones = gm26_doc["bones"]
    out, notes = {}, []
    for name, m in markers.items():
        seg = m.body[: -len(side_suffix)] if m.body.endswith(side_suffix) else None
        if seg not in _SEGMENT_BONES or seg not in seg_origin:
            out[name] = m
            continue
        p = seg_origin[seg] + np.asarray(m.location, float)
        best = min(_SEGMENT_BONES[seg], key=lambda b: float(np.linalg.norm(
            np.asarray(bones[b]["origin_model"], float) + np.asarray(bones[b]["mass_center_body"], float) - p)))
        loc = p - np.asarray(bones[best]["origin_model"], float)
        out[name] = Marker(name, f"{best}{side_suffix}", loc, fixed=m.fixed)
        notes.append(f"{name}: {m.body} -> {best}{side_suffix}")
    return out, notes
