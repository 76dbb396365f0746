"""The 26-bone gm26 foot (seed 000) on the generic leg, as :mod:`footms.leg.attach` does for five segments.

:func:`attach_gm26` takes a :class:`~footms.foot.gm26.build.Gm26Foot` and a generic model (default: the
embedded Gait2392, or any leg with Gait2392's foot) and returns a new model in which, on the foot's side:

* the generic ``talus``, ``calcn`` and ``toes`` bodies (and the ankle, subtalar and MTP joints) are
  replaced by the 26 bone bodies (``talus_r`` ... ``distal_phalanx5_r``) and their Table 2 joints
  (:func:`footms.foot.gm26.build.gm26_model`), with the linear rhythms as
  CoordinateCouplerConstraints (the generic model's own constraints are kept);
* the talocrural joint hangs from the generic shank (``tibia_<s>``) exactly as in the five-segment
  attach: its parent frame sits at the generic ankle centre with its Z axis the personal talocrural
  axis, and in the neutral pose the foot model frame is parallel to the generic talus frame;
* every foot path point of the generic muscles is placed by the five-segment machinery
  (:func:`footms.leg.muscle_points.place_foot_muscle_points` on the foot's five-segment build: a
  landmark named after the point, else the landmark-driven registration per segment) and then put
  on the *bone* it attaches to: the bone of :data:`footms.leg.muscle_points.GAIT2392_POINT_SEGMENTS`
  (the Table 2.3 insertion bone, or the nearest bone of the template foot for a via point), or,
  for a point that table does not name, the bone of its segment whose surface is nearest;
* muscle pre-scaling as :func:`footms.leg.attach.attach_foot` (optimal fibre and tendon slack length
  times new/generic muscle-tendon length at the default pose);
* markers: the generic ones on the replaced bodies are dropped; the chosen multi-segment protocol's
  bony markers go on the gm26 bones (:func:`footms.foot.gm26.markers.protocol_markers`) and, for the
  AFM protocol, the AFM shank markers on the tibia (:func:`footms.leg.afm_markers.shank_afm_markers`).

The arch-height rhythms are not part of the .osim (OpenSim has no point-height constraint):
:func:`write_gm26_attach_outputs` writes them to ``<id>_constraints.yaml`` for ``footms ik
--constraints`` (body and coordinate names are those of the foot alone) and, for OpenSim,
``<id>_attached_linearized.osim`` with them as couplers linearised at neutral
(:func:`footms.foot.gm26.export.fit_arch_couplers`; they involve foot coordinates only).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional, Sequence

import numpy as np
import pandas as pd
import yaml

from footms.foot.gm26.bones import BONES
from footms.foot.gm26.build import Gm26Foot, gm26_model
from footms.foot.gm26.export import ArchCouplerFit, fit_arch_couplers, write_body_meshes
from footms.foot.gm26.markers import PlacedBonyMarker, add_markers
from footms.foot.segments import SEGMENTS
from footms.io.atomic import atomic_write_text
from footms.io.errors import FootmsInputError
from footms.io.osim import write_osim
from footms.io.rhythm_constraints import write_constraints
from footms.leg.afm_markers import PlacedMarker, shank_afm_markers
from footms.leg.attach import check_generic_foot, load_generic, prescale_table, splice_foot, talocrural_parent
from footms.leg.muscle_points import MAX_BONE_DISTANCE, PlacedPoint, mesh_distance, \
    place_foot_muscle_points
from footms.model import Marker, Model

__all__ = ["SEGMENT_BONES", "Gm26PlacedPoint", "Gm26AttachResult", "attach_gm26", "write_gm26_attach_outputs",
           "gm26_attach_summary"]

#: five-segment segment -> the gm26 bones it holds
SEGMENT_BONES: dict[str, tuple[str, ...]] = {
    **{s: b for s, b in SEGMENTS.items() if s != "toes"},
    "toes": tuple(b for b in BONES if "phalanx" in b),
}


@dataclass
class Gm26PlacedPoint:
    """One foot path point on a gm26 bone: the five-segment placement and the bone it went to."""

    placed: PlacedPoint
    bone: str
    body: str
    location: np.ndarray  # in the bone's body frame (m)
    bone_rule: str
    bone_distance: float  # to that bone's surface (m)

    def row(self) -> dict:
        """The muscle_points.csv row (generic and placed locations, m)."""
        r = self.placed.row()
        r.update({"bone": self.bone, "body": self.body, "x": self.location[0], "y": self.location[1],
                  "z": self.location[2], "bone_rule": self.bone_rule, "bone_distance_mm": 1e3 * self.bone_distance})
        return r


@dataclass
class Gm26AttachResult:
    """The attached model (26 bones on the leg) and how every part of it was made."""

    model: Model
    foot: Gm26Foot
    points: list[Gm26PlacedPoint]
    prescale: pd.DataFrame
    markers: list[PlacedBonyMarker]
    shank_markers: list[PlacedMarker]
    notes: list[str] = field(default_factory=list)
    generic_name: str = ""

    def points_table(self) -> pd.DataFrame:
        """muscle_points.csv: one row per placed foot path point (m)."""
        return pd.DataFrame([p.row() for p in self.points])

    def markers_table(self) -> pd.DataFrame:
        """markers.csv: one row per marker footms placed (body frame, m)."""
        rows = [m.row() for m in self.markers]
        rows += [{"marker": m.name, "bone": "tibia", "body": m.body, "x": m.location[0], "y": m.location[1],
                  "z": m.location[2], "source": m.source, "bone_distance_mm": float("nan")} for m in self.shank_markers]
        return pd.DataFrame(rows, columns=["marker", "bone", "body", "x", "y", "z", "source", "bone_distance_mm"])


def _model_mesh(foot: Gm26Foot, bone: str):
    m = foot.meshes_scan[bone].copy()
    m.vertices = foot.frame.point_to_model(foot.meshes_scan[bone].vertices)
    return m


def _bone_of(p: PlacedPoint, foot: Gm26Foot, meshes: dict) -> tuple[str, str, float]:
    """(bone, rule, distance m) for a placed point (model frame)."""
    named = p.assignment.split(":", 1)[0].strip()
    cands = SEGMENT_BONES[p.segment]
    for b in cands:
        meshes.setdefault(b, _model_mesh(foot, b))
    if named in cands:
        d = float(mesh_distance(p.location_model, [meshes[named]])[0])
        return named, f"{named} (Table 2.3 / template bone)", d
    dist = {b: float(mesh_distance(p.location_model, [meshes[b]])[0]) for b in cands}
    b = min(dist, key=dist.get)
    return b, f"nearest bone of the {p.segment} ({', '.join(cands)})", dist[b]


def attach_gm26(foot: Gm26Foot, generic=None, *, registration: str = "similarity", prescale: bool = True,
                markers: Sequence[PlacedBonyMarker] = (), shank_markers: bool = False,
                mesh_folders: Sequence = (), name: Optional[str] = None, source: str = "",
                max_bone_distance: float = MAX_BONE_DISTANCE, **placement) -> Gm26AttachResult:
    """The generic model with the 26-bone ``foot`` in place of its talus/calcn/toes (see module doc).

    Parameters
    ----------
    foot : Gm26Foot
    generic : Model, path or str, optional
        Default: the embedded Gait2392.
    registration : "similarity" | "rigid" | "affine"
        Map of the generic foot points where no landmark names them.
    prescale : bool
    markers : sequence of PlacedBonyMarker
        Protocol markers on the bones (body frames of the foot alone = of the attached model).
    shank_markers : bool
        Add the AFM shank markers on the tibia (generic tibia/fibula meshes from ``mesh_folders``).
    max_bone_distance : float
        A point farther than this (m) from the surface of its bone cannot be placed.
    **placement
        Passed to :func:`footms.leg.muscle_points.place_foot_muscle_points` (``template``,
        ``max_registration_residual``).

    Raises
    ------
    FootmsInputError
        A generic model whose foot cannot be replaced, or a point that cannot be placed.
    """
    gen = load_generic(generic)
    sfx = foot.suffix
    tibia, old = check_generic_foot(gen, sfx)
    notes: list[str] = []
    placed = place_foot_muscle_points(foot.five, gen, registration=registration, source=source,
                                      max_bone_distance=np.inf, **placement)
    meshes: dict = {}
    points, errors = [], []
    for p in placed:
        bone, rule, d = _bone_of(p, foot, meshes)
        if d > max_bone_distance:
            errors.append(f"muscle {p.muscle}, point {p.point} ({p.method}): {d * 1e3:.1f} mm from the {bone} "
                          f"(limit {max_bone_distance * 1e3:.0f} mm)")
            continue
        loc = np.asarray(p.location_model, float) - foot.bones[bone].origin_model
        points.append(Gm26PlacedPoint(p, bone, foot.body(bone), loc, rule, d))
    if errors:
        where = f"{source}: " if source else ""
        raise FootmsInputError(f"{where}{len(errors)} foot muscle path point(s) cannot be placed on the gm26 bones:"
                               "\n  - " + "\n  - ".join(errors)
                               + "\nFix: check the subject's Table 2.2 landmarks or give the point as a landmark "
                                 "named after it (e.g. tib_ant_r-P3).")

    fm = gm26_model(foot, root="talocrural", couplers=True)
    tc = foot.joints["talocrural"]

    model = gen.copy()
    model.name = name or f"{gen.name}_{foot.subject_id}_gm26{sfx}"
    model.credits = (gen.credits + "\n" if gen.credits else "") + (
        f"Personalized 26-bone (Glasgow-Maastricht) {foot.side} foot of {foot.subject_id} attached by footms.")
    parent = talocrural_parent(gen, tibia, "talus" + sfx, tc.frame_model)
    changed, n0 = splice_foot(model, gen, old, fm, "talus" + sfx, f"talocrural{sfx}", parent,
                              {(p.placed.muscle, p.placed.point): (p.body, p.location) for p in points})
    notes += n0
    shank: list[PlacedMarker] = []
    if shank_markers:
        shank, n2 = shank_afm_markers(model, foot.five, mesh_folders=mesh_folders)
        notes += n2
        for pm in shank:
            model.markers[pm.name] = Marker(pm.name, pm.body, pm.location.copy())
    if markers:
        add_markers(model, markers)
    model.validate()
    table = prescale_table(gen, model, changed, prescale)
    if prescale:
        for _, r in table.iterrows():
            m = model.muscles[r["muscle"]]
            m.optimal_fiber_length = float(r["optimal_fiber_length_new"])
            m.tendon_slack_length = float(r["tendon_slack_length_new"])
    else:
        notes.append(f"pre-scaling off: optimal fibre and tendon slack lengths are {gen.name}'s")
    return Gm26AttachResult(model, foot, points, table, list(markers), shank, notes + list(foot.notes), gen.name)


def _csv(df: pd.DataFrame) -> str:
    return df.to_csv(index=False, float_format="%.9g", lineterminator="\n")


def write_gm26_attach_outputs(res: Gm26AttachResult, out_dir, linearized: bool = True) -> dict[str, object]:
    """Write ``<id>_attached.osim``, ``<id>_constraints.yaml``, ``<id>_attached_linearized.osim`` (when the
    foot has hard arch rhythms and ``linearized``), ``muscle_points.csv``, ``prescale.csv``, ``markers.csv``,
    ``attach.yaml`` and ``Geometry/`` (bone meshes in their body frames); returns ``{kind: path}`` (and the
    arch fit as ``arch_fit``)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    foot = res.foot
    sid = foot.subject_id
    files: dict[str, object] = {"model": write_osim(res.model, out / f"{sid}_attached.osim")}
    files["constraints"] = write_constraints(foot.model_constraints(), out / f"{sid}_constraints.yaml")
    fit: Optional[ArchCouplerFit] = None
    if linearized and any(h.hard for h in foot.heights):
        fit = fit_arch_couplers(foot, root="talocrural")
        lin = res.model.copy()
        lin.name = res.model.name + "_linearized_arches"
        lin.constraints = list(lin.constraints) + list(fit.couplers)
        files["opensim_model"] = write_osim(lin, out / f"{sid}_attached_linearized.osim")
        files["arch_fit"] = fit
    files["muscle_points"] = atomic_write_text(out / "muscle_points.csv", _csv(res.points_table()))
    files["prescale"] = atomic_write_text(out / "prescale.csv", _csv(res.prescale))
    files["markers"] = atomic_write_text(out / "markers.csv", _csv(res.markers_table()))
    files["geometry"] = write_body_meshes(foot, out / "Geometry")
    files["summary"] = atomic_write_text(out / "attach.yaml", "# footms attach, gm26 foot (SI units)\n" + yaml.safe_dump(
        gm26_attach_summary(res, fit), sort_keys=False, default_flow_style=None, width=120))
    return files


def gm26_attach_summary(res: Gm26AttachResult, fit: Optional[ArchCouplerFit] = None) -> dict:
    """attach.yaml: bodies, coordinates, the talocrural frame, point placement and notes (SI)."""
    foot, model = res.foot, res.model
    tc = model.joint(f"talocrural{foot.suffix}")
    rules: dict[str, int] = {}
    for p in res.points:
        rules[p.placed.method] = rules.get(p.placed.method, 0) + 1
    doc = {
        "subject": foot.subject_id, "side": foot.side, "foot_model": "gm26", "generic_model": res.generic_name,
        "model": model.name, "bodies": [s.body for s in foot.bones.values()],
        "coordinates": foot.coordinate_names(),
        "independent_coordinates": [c for c in model.independent_coordinate_names if c in foot.coordinate_names()],
        "couplers": [c.name for _, c in foot.couplers],
        "talocrural_parent_frame": {"body": tc.parent_frame.parent,
                                    "translation": [float(x) for x in tc.parent_frame.translation],
                                    "orientation_xyz_rad": [float(x) for x in tc.parent_frame.orientation]},
        "muscle_points": rules,
        "muscle_point_bones": {f"{p.placed.muscle}/{p.placed.point}": p.bone for p in res.points},
        "prescale_ratio": {r["muscle"]: float(r["ratio"]) for _, r in res.prescale.iterrows()},
        "markers": {m.name: m.source for m in res.markers} | {m.name: m.source for m in res.shank_markers},
        "notes": list(res.notes),
    }
    if fit is not None:
        doc["arch_couplers_fit"] = fit.to_dict()
    return doc

