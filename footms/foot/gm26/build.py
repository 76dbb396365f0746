"""Build the 26-bone Glasgow-Maastricht foot (seed 000) from per-bone meshes, and its footms Model.

:func:`build_gm26` (scan frame in, model frame out; SI units):

1. the five-segment foot is built first from the same meshes and landmarks
   (:func:`footms.foot.build.build_foot`): it gives the model frame (x
   anterior, y superior, z right; floor plane and long axis), the
   talocrural and subtalar axes of thesis Table 2.2 (or the morphological
   ones, with ``axes:``) and the foot mass (1.4 % of body mass);
2. the 14 phalanges are assigned to their digits and levels
   (:func:`footms.foot.propose.identify_digits`) unless they are named;
3. every other joint of Table 2 from the articular surfaces
   (:mod:`footms.foot.gm26.joints`: sphere and cylinder fits);
4. one body per bone: origin at its proximal joint centre, axes parallel to
   the model frame in the neutral (scan) pose; mass = foot mass shared by
   bone volume; centre of mass and inertia of the mesh at that uniform
   density (:func:`footms.io.meshes.mass_properties`; the convex hull of an
   open mesh, noted);
5. the rhythms (:mod:`footms.foot.gm26.rhythms`) as couplers and
   point-height constraints, and the inter-tarsal contact ellipsoids
   (:mod:`footms.foot.gm26.contact`).

Joints are OpenSim CustomJoints: parent offset frame at the joint centre
(in the parent body), child offset frame at the child's origin (the same
point), both oriented as the joint frame; rotation axes in that frame in the
order flexion, adduction, inversion (body-fixed); unused axes are constant
0. All coordinates are 0 in the scan pose.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Mapping, Optional, Sequence

import numpy as np
import trimesh

from footms.foot.build import FootOptions, PersonalizedFoot, build_foot, euler_xyz, rotation_with_z
from footms.foot.gm26.bones import BONES, DIGIT_PHALANGES, JOINT_TYPES, JOINTS, coordinate_stems
from footms.foot.gm26.contact import contact_pairs
from footms.foot.gm26.joints import SURFACE_MARGIN, JointFit, fit_joints, rotation_senses
from footms.foot.gm26.rhythms import RhythmConfig, height_constraints, linear_couplers, parse_rhythms
from footms.foot.inertia import tensor_to_six
from footms.foot.meshgeom import Bone, soft_extreme, taper, unit
from footms.foot.axis_choice import landmarks_for_axes
from footms.foot.propose import identify_digits
from footms.foot.segments import REQUIRED_BONES, SHANK_BONES, normalize_side, side_suffix
from footms.io.errors import FootmsInputError
from footms.io.meshes import MeshWarning, mass_properties
from footms.io.rhythm_constraints import ModelConstraints
from footms.model import Body, Constant, Coordinate, Joint, LinearFunction, Mesh, Model, OffsetFrame, TransformAxis
from footms.model.constraints import CoordinateCouplerConstraint
from footms.model.rhythms import BodyPoint, EllipsoidContact, PointHeightConstraint

__all__ = [
    "Gm26Options",
    "BoneSegment",
    "Gm26Joint",
    "Gm26Foot",
    "DEFAULT_RANGES_DEG",
    "assign_bones",
    "build_gm26",
    "gm26_model",
    "neutral_heights",
    "coordinate_groups",
    "body_points_model",
    "gm26_options",
    "build_subject_gm26",
]

#: coordinate stem -> default range (deg); positive plantarflexion, adduction, inversion
DEFAULT_RANGES_DEG: dict[str, tuple[float, float]] = {
    "ankle_angle": (-40.0, 30.0), "subtalar_angle": (-20.0, 20.0),
    "talonavicular": (-30.0, 30.0), "calcaneocuboid": (-30.0, 30.0), "cuneonavicular": (-20.0, 20.0),
    "tmt": (-20.0, 20.0), "mtp_flex": (-90.0, 60.0), "mtp_add": (-30.0, 30.0), "ip1": (-30.0, 90.0),
    "pip": (-30.0, 90.0), "dip": (-30.0, 90.0),
}

_COLORS = {"tarsal": (0.9, 0.85, 0.7), "metatarsal": (0.75, 0.85, 0.75), "phalanx": (0.9, 0.75, 0.75)}


@dataclass
class Gm26Options:
    """Options of :func:`build_gm26`.

    Attributes
    ----------
    foot : FootOptions
        Frame, mass fraction and axes of the five-segment build (its ``inertia`` is not used).
    rhythms : RhythmConfig
    contact : bool
        Inter-tarsal non-penetration ellipsoids.
    surface_margin : float
        Articular-surface margin of the joint fits (m).
    max_edge : float
        Resampling edge of the bone surfaces (m).
    """

    foot: FootOptions = field(default_factory=lambda: FootOptions(inertia="mesh"))
    rhythms: RhythmConfig = field(default_factory=RhythmConfig)
    contact: bool = True
    surface_margin: float = SURFACE_MARGIN
    max_edge: float = 1.5e-3


@dataclass
class BoneSegment:
    """One bone's body: mass (kg), COM (m), inertia about the COM (kg m^2, body frame) and origin."""

    bone: str
    body: str
    volume: float
    volume_source: str
    mass: float
    com_model: np.ndarray
    com_body: np.ndarray
    inertia: np.ndarray  # Ixx Iyy Izz Ixy Ixz Iyz
    origin_model: np.ndarray
    mesh_file: str = ""


@dataclass
class Gm26Joint:
    """One joint: its OpenSim frames, coordinates and how its centre and axes were found.

    ``frame_model`` columns are the joint frame's axes in the model frame; ``senses`` the
    positive rotation axis of each coordinate in that frame.
    """

    name: str
    type: str
    group: str
    description: str
    parent_body: str
    child_body: str
    coordinates: list[str]
    senses: list[np.ndarray]
    centre_model: np.ndarray
    frame_model: np.ndarray
    parent_translation: np.ndarray
    orientation: np.ndarray
    ranges: list[tuple[float, float]]
    method: str
    details: dict = field(default_factory=dict)


@dataclass
class Gm26Foot:
    """The 26-bone foot of one subject (model frame, SI units).

    ``couplers`` are the linear rhythms (``(rhythm, coupler)``); ``heights`` the arch rhythms;
    ``contacts`` the inter-tarsal non-penetration ellipsoids; ``points`` the rhythm points
    (``metatarsal<k>_head``, ``metatarsal<k>_plantar_base``) in their bodies; ``heights0`` their
    neutral heights (m, ``"<rhythm>:<metatarsal>"``).
    """

    subject_id: str
    side: str
    body_mass: float
    foot_mass: float
    five: PersonalizedFoot
    bones: dict[str, BoneSegment]
    joints: dict[str, Gm26Joint]
    rhythms: RhythmConfig
    couplers: list[tuple[str, CoordinateCouplerConstraint]]
    heights: list[PointHeightConstraint]
    contacts: list[EllipsoidContact]
    points: dict[str, BodyPoint]
    heights0: dict[str, float]
    meshes_scan: dict[str, trimesh.Trimesh] = field(repr=False, default_factory=dict)
    notes: list[str] = field(default_factory=list)

    @property
    def suffix(self) -> str:
        """``_r`` or ``_l``."""
        return side_suffix(self.side)

    @property
    def frame(self):
        """The scan -> model frame (:class:`footms.foot.alignment.ModelFrame`)."""
        return self.five.frame

    def body(self, bone: str) -> str:
        """Body name of a bone."""
        return f"{bone}{self.suffix}"

    def mesh_file_name(self, bone: str) -> str:
        """File name of a bone's mesh in its body frame (``Geometry/<subject>_<bone>_<s>.vtp``)."""
        return f"{self.subject_id}_{bone}{self.suffix}.vtp"

    def body_mesh(self, bone: str) -> trimesh.Trimesh:
        """A bone's mesh in its body frame (m)."""
        m = self.meshes_scan[bone].copy()
        m.vertices = self.frame.point_to_model(self.meshes_scan[bone].vertices) - self.bones[bone].origin_model
        return m

    def model_constraints(self, contact_weight: float = 1e3) -> ModelConstraints:
        """The constraints the .osim cannot carry: arch-height rhythms, soft couplers, contacts."""
        soft = [(c.name, float(self.rhythms[r].weight)) for r, c in self.couplers if not c.enforced]
        return ModelConstraints(list(self.heights), list(self.contacts), soft, contact_weight)

    def coordinate_names(self) -> list[str]:
        """Every coordinate, joint by joint (Table 2 order)."""
        return [c for j in self.joints.values() for c in j.coordinates]

    def to_dict(self) -> dict:
        """Plain data (lists, floats, strings) for YAML: bones, joints, rhythms, contacts."""
        def v(a):
            return [float(x) for x in np.asarray(a, float).reshape(-1)]

        return {
            "subject": self.subject_id, "side": self.side, "model": "gm26",
            "units": {"length": "m", "mass": "kg", "inertia": "kg m^2", "angle": "rad"},
            "body_mass": float(self.body_mass), "foot_mass": float(self.foot_mass),
            "model_frame": {"rotation": [v(r) for r in self.frame.rotation], "origin_scan": v(self.frame.origin)},
            "bones": {b: {"body": s.body, "volume": float(s.volume), "volume_source": s.volume_source,
                          "mass": float(s.mass), "mass_center_body": v(s.com_body),
                          "inertia_Ixx_Iyy_Izz_Ixy_Ixz_Iyz": v(s.inertia), "origin_model": v(s.origin_model)}
                      for b, s in self.bones.items()},
            "joints": {n: {"type": j.type, "group": j.group, "parent": j.parent_body, "child": j.child_body,
                           "coordinates": list(j.coordinates), "centre_model": v(j.centre_model),
                           "frame_model_columns": [v(c) for c in j.frame_model.T], "method": j.method,
                           "range_deg": [[float(np.degrees(a)), float(np.degrees(b))] for a, b in j.ranges]}
                       for n, j in self.joints.items()},
            "rhythms": self.rhythms.to_dict(),
            "couplers": [{"rhythm": r, "name": c.name, "dependent": c.dependent_coordinate,
                          "independent": list(c.independent_coordinates), "enforced": c.enforced}
                         for r, c in self.couplers],
            "height_constraints": [{"name": h.name, "rhythm": h.rhythm, "dependent": h.dependent_coordinate,
                                    "ratio": float(h.ratio), "offset_m": float(h.offset),
                                    "weight": "hard" if h.weight is None else float(h.weight)}
                                   for h in self.heights],
            "neutral_heights_m": {k: float(x) for k, x in self.heights0.items()},
            "five_segment_origins_model": {seg: v(sp.origin_model) for seg, sp in self.five.segments.items()},
            "contacts": [{"name": c.name, "points_of": c.body_a, "ellipsoid_of": c.body_b,
                          "radii_m": v(c.radii), "n_points": int(len(c.points))} for c in self.contacts],
            "notes": list(self.notes),
        }


# ------------------------------------------------------------------- bones
def assign_bones(bones: Mapping[str, object], anterior, max_edge: float = 1.5e-3
                 ) -> tuple[dict[str, trimesh.Trimesh], dict[str, Bone], list[str]]:
    """The 26 bones by gm26 name: ``(meshes, resampled Bones, notes)`` (scan frame, m).

    ``bones`` maps the five-segment names (:data:`footms.foot.segments.REQUIRED_BONES`) to a mesh
    (or a one-element list) and either ``phalanges`` to a list of 14 phalanx meshes in any order
    (their digits and levels are found by :func:`footms.foot.propose.identify_digits`) or each
    phalanx by its gm26 name (``prox_phalanx1``...).
    """
    meshes: dict[str, trimesh.Trimesh] = {}
    notes: list[str] = []
    problems: list[str] = []
    for b in REQUIRED_BONES:
        v = bones.get(b)
        items = [v] if isinstance(v, trimesh.Trimesh) else list(v or [])
        if not items:
            problems.append(f"missing bone {b}")
        elif len(items) > 1:
            meshes[b] = trimesh.util.concatenate(items)
        else:
            meshes[b] = items[0]
    named = [p for p in BONES if p in bones and p not in REQUIRED_BONES]
    for p in named:
        v = bones[p]
        meshes[p] = v if isinstance(v, trimesh.Trimesh) else list(v)[0]
    ph = bones.get("phalanges")
    prepared = {k: Bone.from_mesh(k, m, max_edge) for k, m in meshes.items()}
    if ph:
        items = [ph] if isinstance(ph, trimesh.Trimesh) else list(ph)
        tmp = {f"phalanx:{i}": Bone.from_mesh(str(m.metadata.get("label") or f"phalanx {i + 1}"), m, max_edge)
               for i, m in enumerate(items)}
        found = identify_digits({**prepared, **tmp}, anterior)
        for k, keys in found.items():
            want = DIGIT_PHALANGES[k]
            if len(keys) != len(want):
                problems.append(f"digit {k}: {len(keys)} phalanges found in a chain from the metatarsal head, "
                                f"{len(want)} needed ({', '.join(want)})")
                continue
            for key, name in zip(keys, want):
                i = int(key.split(":")[1])
                meshes[name] = items[i]
                prepared[name] = tmp[key]
                prepared[name].name = name
        used = {k for keys in found.values() for k in keys}
        left = [tmp[k].name for k in tmp if k not in used]
        if left:
            problems.append(f"{len(left)} phalanx mesh(es) not in any digit chain: {', '.join(left)}")
        notes.append(f"phalanges assigned to digits by tip-to-tip proximity ({len(items)} meshes)")
    missing = [p for p in BONES if p not in meshes and not any(p in q for q in problems)]
    if missing:
        problems.append("missing phalanges: " + ", ".join(missing))
    if problems:
        raise FootmsInputError(
            "the 26-bone foot needs all 26 bones (7 tarsals, 5 metatarsals, 14 phalanges):\n  - "
            + "\n  - ".join(problems)
            + "\nFix: give the phalanges (`phalanges:` list or one entry per phalanx) or use the five-segment "
              "foot (`foot.model: five_segment`).")
    return meshes, prepared, notes


def neutral_heights(points_model: Mapping[str, np.ndarray], sign: float) -> dict[str, float]:
    """Neutral heights (m) of the rhythm points above their base lines (model frame, anterior = +x)."""
    d = np.array([1.0, 0.0, 0.0])

    def h(p, a, b):
        u = unit(b - a)
        return float(sign * np.cross(p - a, u) @ d)

    out = {}
    for rhythm, kind in (("metatarsal_arch", "head"), ("tarsal_arch", "plantar_base")):
        a, b = points_model[f"metatarsal1_{kind}"], points_model[f"metatarsal5_{kind}"]
        for k in (2, 3, 4):
            out[f"{rhythm}:metatarsal{k}"] = h(points_model[f"metatarsal{k}_{kind}"], a, b)
    return out


def _range(stem: str, coord: str) -> tuple[float, float]:
    if stem.startswith("mtp"):
        lo, hi = DEFAULT_RANGES_DEG["mtp_flex" if coord.endswith("flex") else "mtp_add"]
    else:
        key = next((k for k in DEFAULT_RANGES_DEG if stem.startswith(k)), None)
        lo, hi = DEFAULT_RANGES_DEG[key] if key else (-30.0, 30.0)
    return float(np.radians(lo)), float(np.radians(hi))


def build_gm26(bones: Mapping[str, object], landmarks: Mapping[str, object], side: str, body_mass: float, *,
               subject_id: str = "sub-XX", options: Optional[Gm26Options] = None, source: str = "",
               joint_fits: Optional[Mapping[str, JointFit]] = None) -> Gm26Foot:
    """The 26-bone foot from bone meshes and landmarks (scan frame, m); see the module doc.

    Parameters
    ----------
    bones : mapping
        See :func:`assign_bones`.
    landmarks : mapping
        Thesis Table 2.2 landmarks (scan frame, m), as for the five-segment foot.
    side : "right" | "left"
    body_mass : float
        kg.
    subject_id : str
    options : Gm26Options
    source : str
        Named in error messages.
    joint_fits : mapping joint -> JointFit, optional
        Centres, axes and frames (scan frame) to use instead of fitting them to the articular
        surfaces (every joint below the subtalar joint): a scaled template's joints
        (:func:`footms.foot.gm26.template.template_joint_fits`).
    """
    opt = options or Gm26Options()
    side = normalize_side(side)
    sfx = side_suffix(side)
    notes: list[str] = []
    five_bones = {b: bones[b] for b in REQUIRED_BONES if b in bones}
    # the phalanges too: landmarks on them (toe-muscle insertions) are checked against them
    named_ph = [bones[p] for p in BONES if "phalanx" in p and p in bones]
    ph = bones.get("phalanges") or [m for v in named_ph for m in ([v] if isinstance(v, trimesh.Trimesh) else v)]
    if ph:
        five_bones["phalanges"] = ph
    five_bones.update({b: bones[b] for b in SHANK_BONES if b in bones})  # AFM shank points lie on them
    fopt = opt.foot
    if fopt.inertia != "mesh":
        fopt = FootOptions(**{**fopt.__dict__, "inertia": "mesh"})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        five = build_foot(five_bones, landmarks, side, body_mass, subject_id=subject_id, options=fopt,
                          source=source)
    for w in caught:
        if "phalanges" not in str(w.message):
            warnings.warn(str(w.message), w.category, stacklevel=2)
    fr = five.frame
    meshes, prepared, n0 = assign_bones(bones, fr.anterior, opt.max_edge)
    notes += n0
    if joint_fits is None:
        fits = fit_joints(prepared, fr.anterior, fr.up, fr.right, opt.surface_margin)
    else:
        missing = [j.name for j in JOINTS if j.name not in ("talocrural", "subtalar") and j.name not in joint_fits]
        if missing:
            raise FootmsInputError(f"gm26: joint_fits lacks {', '.join(missing)}")
        fits = dict(joint_fits)
    # ---- joint centres (model frame) and body origins
    centres = {"talocrural": fr.point_to_model(five.joints["talocrural"].jrc_scan),
               "subtalar": fr.point_to_model(five.joints["subtalar"].jrc_scan)}
    for n, f in fits.items():
        centres[n] = fr.point_to_model(f.centre)
    origin = {}
    for j in JOINTS:
        origin[j.child] = centres[j.name]
    # ---- mass properties
    props = {}
    for b in BONES:
        p = mass_properties(meshes[b], b)
        if p.source != "mesh":
            msg = (f"{meshes[b].metadata.get('file', b)}: mesh is not closed; volume, centroid and inertia of {b} "
                   "use its convex hull")
            notes.append(msg)
            if not meshes[b].metadata.get("open_warned"):  # the subject loader has already warned
                warnings.warn(msg, MeshWarning, stacklevel=2)
        props[b] = p
    total_v = sum(p.volume for p in props.values())
    foot_mass = five.foot_mass
    segs: dict[str, BoneSegment] = {}
    for b in BONES:
        p = props[b]
        mass = foot_mass * p.volume / total_v
        com = fr.point_to_model(p.centroid)
        inertia = tensor_to_six(fr.tensor_to_model(p.inertia) * (mass / p.volume))
        segs[b] = BoneSegment(b, f"{b}{sfx}", float(p.volume), p.source, float(mass), com, com - origin[b], inertia,
                              origin[b])
    # ---- joints
    senses = rotation_senses(side)
    joints: dict[str, Gm26Joint] = {}
    for j in JOINTS:
        parent_body = "ground" if j.parent == "tibia" else f"{j.parent}{sfx}"
        parent_origin = np.zeros(3) if j.parent == "tibia" else origin[j.parent]
        stems = coordinate_stems(j)
        coords = [f"{s}{sfx}" for s in stems]
        if j.name in ("talocrural", "subtalar"):
            jp = five.joints[j.name]
            Fm = rotation_with_z(jp.axis_model)
            sv = [np.array([0.0, 0.0, 1.0])]
            rng = [tuple(float(x) for x in jp.range)]
            method = (f"{'landmark' if 'morph' not in ''.join(jp.landmarks) else 'morphological'} axis of the "
                      f"five-segment foot (landmarks {', '.join(jp.landmarks)}); positive {jp.positive}")
            details = {}
        else:
            f: JointFit = fits[j.name]
            Fm = fr.rotation @ f.frame
            sv = [senses[s] for s in JOINT_TYPES[j.type]]
            rng = [_range(j.name, c) for c in stems]
            method, details = f.method, f.details
        joints[j.name] = Gm26Joint(
            j.name, j.type, j.group, j.description, parent_body, f"{j.child}{sfx}", coords, sv, centres[j.name],
            Fm, centres[j.name] - parent_origin, euler_xyz(Fm), rng, method, details)
    # ---- rhythm points
    pts_model = {}
    for k in range(1, 6):
        mt = f"metatarsal{k}"
        pts_model[f"{mt}_head"] = centres[f"mtp{k}"]
        bone = prepared[mt]
        ax = bone.long_axis(fr.anterior)
        base = taper(bone.fraction(ax), -np.inf, 0.2, 0.05)
        pts_model[f"{mt}_plantar_base"] = fr.point_to_model(soft_extreme(bone, -fr.up, base))
    sign = 1.0 if side == "right" else -1.0
    heights0 = neutral_heights(pts_model, sign)
    points = {k: BodyPoint(f"{k.split('_')[0]}{sfx}", p - origin[k.split("_")[0]]) for k, p in pts_model.items()}
    rc = parse_rhythms(opt.rhythms)
    couplers = linear_couplers(rc, sfx)
    heights = height_constraints(rc, points, heights0, sfx, f"calcaneus{sfx}", np.array([1.0, 0.0, 0.0]), sign)
    contacts: list[EllipsoidContact] = []
    if opt.contact:
        contacts, cn = contact_pairs(prepared, fr, origin, sfx)
        notes += cn
    return Gm26Foot(subject_id, side, float(body_mass), float(foot_mass), five, segs, joints, rc, couplers, heights,
                    contacts, points, heights0, meshes, notes + [n for n in five.notes if "phalanges" not in n])


# ------------------------------------------------------------------ the Model
def _custom_joint(j: Gm26Joint, parent: str, translation: np.ndarray, name: Optional[str] = None) -> Joint:
    all_senses = list(j.senses)
    basis = [np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0])]
    for e in basis:  # complete to three independent rotation axes (constant ones)
        if len(all_senses) == 3:
            break
        if all(abs(float(e @ s)) < 0.5 for s in all_senses):
            all_senses.append(e)
    axes = []
    for k in range(3):
        if k < len(j.coordinates):
            axes.append(TransformAxis(f"rotation{k + 1}", [j.coordinates[k]], np.asarray(all_senses[k], float),
                                      LinearFunction(1.0, 0.0)))
        else:
            axes.append(TransformAxis(f"rotation{k + 1}", [], np.asarray(all_senses[k], float), Constant(0.0)))
    for k, e in enumerate(np.eye(3)):
        axes.append(TransformAxis(f"translation{k + 1}", [], e.copy(), Constant(0.0)))
    coords = [Coordinate(c, range=r) for c, r in zip(j.coordinates, j.ranges)]
    return Joint(name=name or f"{j.name}{j.child_body[-2:]}", type="CustomJoint",
                 parent_frame=OffsetFrame(f"{parent}_offset", parent, translation=np.asarray(translation, float).copy(),
                                          orientation=j.orientation.copy()),
                 child_frame=OffsetFrame(f"{j.child_body}_offset", j.child_body, translation=np.zeros(3),
                                         orientation=j.orientation.copy()),
                 coordinates=coords, transform_axes=axes)


def gm26_model(foot: Gm26Foot, root: str = "talocrural", name: Optional[str] = None,
               couplers: bool = True) -> Model:
    """A footms Model of the 26-bone foot alone.

    ``root``: ``"talocrural"`` (ground acts as the tibia: the ankle joint hangs from ground, its
    parent frame at the talocrural centre of the model frame), ``"free"`` (a 6-coordinate
    CustomJoint ground -> talus at the talocrural centre: rotations about the model x, y, z axes, then
    translations; for foot-only IK) or ``"weld"``. ``couplers``: add the linear rhythms'
    CoordinateCouplerConstraints (the arch rhythms are not couplers: see
    :mod:`footms.foot.gm26.export`). Body meshes refer to :meth:`Gm26Foot.mesh_file_name`.
    """
    if root not in ("talocrural", "free", "weld"):
        raise ValueError(f"root must be 'talocrural', 'free' or 'weld', got {root!r}")
    sfx = foot.suffix
    model = Model(name=name or f"{foot.subject_id}_gm26{sfx}")
    model.credits = ("footms 26-bone Glasgow-Maastricht foot (Oosterwaal et al. 2016 rhythms; van den Heuvel 2023 "
                     "mesh personalization)")
    for b, s in foot.bones.items():
        from_group = _COLORS["tarsal" if b in BONES[:7] else "metatarsal" if b.startswith("meta") else "phalanx"]
        model.bodies[s.body] = Body(s.body, mass=s.mass, mass_center=s.com_body.copy(), inertia=s.inertia.copy(),
                                    geometry=[Mesh(name=f"{s.body}_geom", mesh_file=foot.mesh_file_name(b),
                                                   color=np.array(from_group))])
    talus = foot.bones["talus"]
    for jname, j in foot.joints.items():
        if jname == "talocrural":
            if root == "talocrural":
                model.joints.append(_custom_joint(j, "ground", j.centre_model, f"talocrural{sfx}"))
            elif root == "free":
                rots = [("rx", np.array([1.0, 0.0, 0.0])), ("ry", np.array([0.0, 1.0, 0.0])),
                        ("rz", np.array([0.0, 0.0, 1.0]))]
                coords = [Coordinate(f"foot{sfx}_{n}", range=(-np.pi, np.pi)) for n, _ in rots] + [
                    Coordinate(f"foot{sfx}_t{a}", motion_type="translational", range=(-5.0, 5.0)) for a in "xyz"]
                axes = [TransformAxis(f"rotation{k + 1}", [coords[k].name], e, LinearFunction(1.0, 0.0))
                        for k, (_, e) in enumerate(rots)]
                axes += [TransformAxis(f"translation{k + 1}", [coords[3 + k].name], np.eye(3)[k].copy(),
                                       LinearFunction(1.0, 0.0)) for k in range(3)]
                model.joints.append(Joint(
                    name=f"ground_talus{sfx}", type="CustomJoint",
                    parent_frame=OffsetFrame("ground_offset", "ground", translation=talus.origin_model.copy()),
                    child_frame=OffsetFrame(f"{talus.body}_offset", talus.body), coordinates=coords,
                    transform_axes=axes))
            else:
                model.joints.append(Joint(
                    name=f"ground_talus{sfx}", type="WeldJoint",
                    parent_frame=OffsetFrame("ground_offset", "ground", translation=talus.origin_model.copy()),
                    child_frame=OffsetFrame(f"{talus.body}_offset", talus.body)))
            continue
        model.joints.append(_custom_joint(j, j.parent_body, j.parent_translation, f"{jname}{sfx}"))
    if couplers:
        model.constraints = [c for _, c in foot.couplers]
    model.validate()
    return model


def coordinate_groups(foot: Gm26Foot) -> dict[str, list[str]]:
    """Fig. 2 group -> the coordinates of its joints."""
    out: dict[str, list[str]] = {}
    for j in foot.joints.values():
        out.setdefault(j.group, []).extend(j.coordinates)
    return out




def body_points_model(foot: Gm26Foot, names: Sequence[str]) -> dict[str, np.ndarray]:
    """Rhythm points (model frame, neutral pose) by name: ``{name: (3,) float}``, m."""
    return {n: foot.points[n].location + foot.bones[n.split("_")[0]].origin_model for n in names}



def gm26_options(subject, rhythms=None, contact: Optional[bool] = None,
                 foot: Optional[FootOptions] = None) -> Gm26Options:
    """:class:`Gm26Options` of a :class:`footms.subject.Subject` (its ``foot:`` section; arguments win).

    ``rhythms``: a ``rhythms:`` mapping or :class:`RhythmConfig` replacing the subject's; ``foot``: the
    five-segment options (default: the subject's, with mesh inertia).
    """
    settings = getattr(subject, "foot_settings", {}) or {}
    src = f"{subject.yaml_path}: foot.rhythms"
    rc = parse_rhythms(rhythms if rhythms is not None else settings.get("rhythms"), src)
    use_contact = bool(settings.get("contact", True)) if contact is None else bool(contact)
    fopt = foot if foot is not None else subject.foot_options(inertia="mesh")
    return Gm26Options(foot=fopt, rhythms=rc, contact=use_contact)


def build_subject_gm26(subject, options: Optional[Gm26Options] = None) -> Gm26Foot:
    """The 26-bone foot of a :class:`footms.subject.Subject` (bones, landmarks, ``foot:`` settings).

    Raises FootmsInputError (naming subject.yaml) when the subject lacks bones the gm26 foot needs.
    """
    opt = options or gm26_options(subject)
    bones = subject.load_bones()
    lm = subject.load_landmarks()
    if subject.axes is not None:
        lm = landmarks_for_axes(lm, subject.axes)
    try:
        return build_gm26(bones, lm, subject.side, subject.body_mass, subject_id=subject.id, options=opt,
                          source=str(subject.yaml_path))
    except FootmsInputError as exc:
        raise FootmsInputError(f"{subject.yaml_path}: {exc}") from None
