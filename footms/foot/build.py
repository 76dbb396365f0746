"""Build the personalized five-segment foot (thesis 2.3.1-2.3.3) and its footms Model.

Pipeline (:func:`build_foot`): bone meshes + landmarks in the scan frame ->

1. scan -> model frame (:mod:`footms.foot.alignment`: floor plane and foot long
   axis, or given by the user);
2. the five hinges from the landmarks (:mod:`footms.foot.axes`, Table 2.2);
3. segment volumes and volume centroids from the meshes (convex hull for an
   open mesh); missing phalanges: toes volume = forefoot volume / 3.17, toes
   COM = bounds centre of the third digit of a phalanx template placed on the
   metatarsal heads (:mod:`footms.foot.template`);
4. masses: foot mass = 1.4 % of body mass, shared by bone volume;
5. inertia about the COM: Appendix-A solids sized by static-trial marker
   distances (``inertia="geometric"``), or the meshes at uniform density
   (``inertia="mesh"``); ``"auto"`` = geometric when dimensions are given.

Body frames: origin at the proximal JRC (talus: talocrural; calcaneus:
subtalar; midfoot: Chopart; forefoot: Lisfranc; toes: MTP), axes parallel to
the model frame in the neutral (scan) pose. Each joint is an OpenSim PinJoint:
parent offset frame at the JRC in the parent body, child offset frame at the
child's origin (the same point), both rotated so that their Z axis is the
hinge axis; all coordinates are 0 in the scan pose. Signs: see
:mod:`footms.foot.axes`.
"""
from __future__ import annotations

import copy
import hashlib
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Optional, Sequence, Union

import numpy as np
import trimesh

from footms.io.errors import FootmsInputError
from footms.io.meshes import MassProperties, MeshWarning, combine_mass_properties, mass_properties
from footms.foot.alignment import ModelFrame, auto_model_frame, model_frame_from_matrix
from footms.foot.angles import plane_angles, projection_angles
from footms.foot.axis_choice import landmarks_for_axes
from footms.foot.axes import JOINTS, POSITIVE_MOTION, joint_axes, raw_axes
from footms.foot.inertia import SegmentDimensions, geometric_inertia, parallel_axis, tensor_to_six
from footms.foot.landmarks import MIN_SEPARATION, validate_landmarks
from footms.foot.midtarsal import MIDTARSAL_OPTIONS, SEED_AXES_DEG, axis_from_projection_angles
from footms.foot.segments import REQUIRED_BONES, SEGMENTS, SHANK_BONES, body_name, normalize_side, side_suffix
from footms.foot.template import PhalanxTemplate
from footms.foot.plausibility import check_foot_input
from footms.util.gates import DEFAULT_MAX_BONE_GAP, DEFAULT_MAX_LANDMARK_DISTANCE
from footms.foot.alignment import up_hint_from_landmarks
from footms.model import Body, Constant, Coordinate, Joint, LinearFunction, Mesh, Model, OffsetFrame, TransformAxis

__all__ = [
    "FootOptions",
    "SegmentParameters",
    "JointParameters",
    "PersonalizedFoot",
    "build_foot",
    "build_subject_foot",
    "to_model",
    "rotation_with_z",
    "euler_xyz",
    "matrix_from_euler_xyz",
    "JOINT_CHAIN",
    "COORDINATE_NAMES",
    "DEFAULT_RANGES_DEG",
]

#: joint -> (parent segment, child segment); the talocrural parent is the shank
JOINT_CHAIN = {
    "talocrural": (None, "talus"),
    "subtalar": ("talus", "calcaneus"),
    "chopart": ("calcaneus", "midfoot"),
    "lisfranc": ("midfoot", "forefoot"),
    "mtp": ("forefoot", "toes"),
}
#: joint -> coordinate stem (Gait2392 names where the joint exists there)
COORDINATE_NAMES = {
    "talocrural": "ankle_angle",
    "subtalar": "subtalar_angle",
    "chopart": "chopart_angle",
    "lisfranc": "lisfranc_angle",
    "mtp": "mtp_angle",
}
#: default coordinate ranges (deg): Gait2392 for ankle/subtalar/mtp
DEFAULT_RANGES_DEG = {
    "talocrural": (-40.0, 30.0),
    "subtalar": (-20.0, 20.0),
    "chopart": (-20.0, 20.0),
    "lisfranc": (-15.0, 15.0),
    "mtp": (-30.0, 30.0),
}

MeshInput = Union["trimesh.Trimesh", Sequence["trimesh.Trimesh"]]


@dataclass
class FootOptions:
    """Configurable parts of the method (defaults = the thesis)."""

    foot_mass_fraction: float = 0.014  # Dempster (1955)
    toes_volume_ratio: float = 3.17  # forefoot / toes volume (Pietak et al. 2013)
    toes_length_ratio: float = 1.4  # forefoot / toes length (Pietak et al. 2013)
    inertia: str = "auto"  # "auto", "geometric" (Appendix A) or "mesh"
    segment_dimensions: Optional[SegmentDimensions] = None
    phalanx_template: Optional[PhalanxTemplate] = None
    scan_to_model: Optional[np.ndarray] = None  # 4x4; None = automatic alignment
    up: Optional[np.ndarray] = None  # floor-normal hint in the scan frame
    floor: str = "hull"  # "hull" or "lowest" (with `up`)
    min_separation: float = MIN_SEPARATION
    max_floor_tilt_deg: float = 30.0
    #: "chopart" (the thesis' single hinge) or "two_axis" (seed 004: OMJA and LMJA hinges in
    #: series at the Chopart JRC, see footms.foot.midtarsal)
    midtarsal: str = "chopart"
    #: two_axis: {"omja": (to transverse, to sagittal), "lmja": (...)} projection angles, deg
    midtarsal_axes_deg: Optional[Mapping[str, Sequence[float]]] = None
    # plausibility gates (footms.util.gates), m; None: off
    max_bone_gap: Optional[float] = DEFAULT_MAX_BONE_GAP
    max_landmark_distance: Optional[float] = DEFAULT_MAX_LANDMARK_DISTANCE


@dataclass
class SegmentParameters:
    """One body: mass (kg), COM (m) and inertia about the COM (kg m^2, body frame)."""

    name: str
    body: str
    bones: list[str]
    mesh_files: list[str]
    volume: float
    volume_source: str
    mass: float
    com_scan: np.ndarray
    com_model: np.ndarray
    com_body: np.ndarray
    inertia: np.ndarray  # Ixx Iyy Izz Ixy Ixz Iyz about COM, body frame
    inertia_method: str
    origin_scan: np.ndarray
    origin_model: np.ndarray
    com_source: str = "volume centroid"


@dataclass
class JointParameters:
    """One hinge: JRC and axis in the scan and model frames, and its OpenSim frames."""

    name: str
    joint_name: str
    coordinate: str
    parent: str  # body name; "ground" for the talocrural joint of the foot alone
    child: str
    jrc_scan: np.ndarray
    jrc_model: np.ndarray
    axis_scan: np.ndarray
    axis_model: np.ndarray
    positive: str
    landmarks: tuple[str, ...]
    parent_translation: np.ndarray  # JRC in the parent body frame (ground: model frame)
    child_translation: np.ndarray  # JRC in the child body frame (zero: its origin)
    orientation: np.ndarray  # body-fixed XYZ (rad) of both offset frames; their Z = axis
    range: tuple[float, float]

    @property
    def plane_angles(self) -> dict[str, float]:
        """Line-plane angles (deg) of the axis in the model frame (``to_<plane>_plane``)."""
        return plane_angles(self.axis_model)

    def projection_angles(self, side: str) -> dict[str, float]:
        """Projection angles (deg) of the axis in the model frame (:func:`footms.foot.angles.projection_angles`)."""
        return projection_angles(self.axis_model, side, self.name)


@dataclass
class PersonalizedFoot:
    """The personalized five-segment foot of one subject (SI units)."""

    subject_id: str
    side: str
    body_mass: float
    foot_mass: float
    frame: ModelFrame
    segments: dict[str, SegmentParameters]
    joints: dict[str, JointParameters]
    landmarks_scan: dict[str, np.ndarray]
    meshes_scan: dict[str, list[tuple[str, trimesh.Trimesh]]] = field(repr=False, default_factory=dict)
    options: FootOptions = field(default_factory=FootOptions, repr=False)
    notes: list[str] = field(default_factory=list)
    #: the automatic floor + long-axis alignment (axis-angle frame ``foot``); the model frame itself
    #: when no ``scan_to_model`` was given; None when it cannot be found on these bones
    foot_frame: Optional[ModelFrame] = None

    @property
    def suffix(self) -> str:
        """``_r`` or ``_l``."""
        return side_suffix(self.side)

    def landmarks_model(self) -> dict[str, np.ndarray]:
        """The landmarks in the model frame, m: ``{name: (3,) float}``."""
        return {k: self.frame.point_to_model(v) for k, v in self.landmarks_scan.items()}

    def mesh_file_name(self, segment: str, label: str) -> str:
        """File name of a bone mesh expressed in its body frame (see footms.foot.report)."""
        return f"{self.subject_id}_{label}{self.suffix}.vtp"

    def body_meshes(self, segment: str) -> list[tuple[str, trimesh.Trimesh]]:
        """The segment's meshes in its body frame (m)."""
        seg = self.segments[segment]
        out = []
        for label, m in self.meshes_scan.get(segment, []):
            q = m.copy()
            q.vertices = self.frame.point_to_model(m.vertices) - seg.origin_model
            out.append((label, q))
        return out

    def to_dict(self) -> dict:
        """Plain data (lists, floats, strings) for YAML/JSON."""

        def v(a):
            return [float(x) for x in np.asarray(a, float).reshape(-1)]

        return {
            "subject": self.subject_id,
            "side": self.side,
            "units": {"length": "m", "mass": "kg", "inertia": "kg m^2", "angle": "rad"},
            "body_mass": float(self.body_mass),
            "foot_mass_fraction": float(self.options.foot_mass_fraction),
            "foot_mass": float(self.foot_mass),
            "model_frame": {
                "convention": "x anterior, y superior, z right; p_model = R (p_scan - origin)",
                "method": self.frame.method,
                "rotation": [v(r) for r in self.frame.rotation],
                "origin_scan": v(self.frame.origin),
                "scan_to_model": [v(r) for r in self.frame.matrix],
                "floor_point_scan": None if self.frame.floor_point is None else v(self.frame.floor_point),
                "floor_normal_scan": None if self.frame.floor_normal is None else v(self.frame.floor_normal),
                "notes": list(self.frame.notes),
            },
            "foot_frame": None if self.foot_frame is None else {
                "convention": "rows x anterior, y superior, z right in scan coordinates (axis-angle frame 'foot')",
                "method": self.foot_frame.method,
                "rotation": [v(r) for r in self.foot_frame.rotation],
                "notes": list(self.foot_frame.notes),
            },
            "segments": {
                name: {
                    "body": s.body,
                    "bones": list(s.bones),
                    "mesh_files": list(s.mesh_files),
                    "volume": float(s.volume),
                    "volume_source": s.volume_source,
                    "mass": float(s.mass),
                    "mass_center_body": v(s.com_body),
                    "mass_center_model": v(s.com_model),
                    "mass_center_scan": v(s.com_scan),
                    "com_source": s.com_source,
                    "inertia_Ixx_Iyy_Izz_Ixy_Ixz_Iyz": v(s.inertia),
                    "inertia_method": s.inertia_method,
                    "origin_model": v(s.origin_model),
                    "origin_scan": v(s.origin_scan),
                }
                for name, s in self.segments.items()
            },
            "joints": {
                name: {
                    "type": "PinJoint",
                    "joint": j.joint_name,
                    "coordinate": j.coordinate,
                    "positive": j.positive,
                    "parent": j.parent,
                    "child": j.child,
                    "jrc_scan": v(j.jrc_scan),
                    "jrc_model": v(j.jrc_model),
                    "axis_scan": v(j.axis_scan),
                    "axis_model": v(j.axis_model),
                    "angle_to_plane_deg": {k: float(x) for k, x in j.plane_angles.items()},
                    "projection_angles_deg": {k: float(x) for k, x in j.projection_angles(self.side).items()},
                    "landmarks": list(j.landmarks),
                    "parent_offset": {"translation": v(j.parent_translation), "orientation": v(j.orientation)},
                    "child_offset": {"translation": v(j.child_translation), "orientation": v(j.orientation)},
                    "range": [float(x) for x in j.range],
                }
                for name, j in self.joints.items()
            },
            "landmarks_scan": {k: v(p) for k, p in self.landmarks_scan.items()},
            "landmarks_model": {k: v(p) for k, p in self.landmarks_model().items()},
            "notes": list(self.notes),
        }


# ------------------------------------------------------------------ rotations
def matrix_from_euler_xyz(angles) -> np.ndarray:
    """R = Rx(a) Ry(b) Rz(c): body-fixed X-Y-Z sequence (OpenSim offset-frame orientation).

    ``angles`` (3,) float, rad; returns (3, 3) float, ``v_parent = R @ v_frame``.
    """
    a, b, c = np.asarray(angles, float)
    ca, sa, cb, sb, cc, sc = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(c), np.sin(c)
    rx = np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]])
    ry = np.array([[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]])
    rz = np.array([[cc, -sc, 0], [sc, cc, 0], [0, 0, 1]])
    return rx @ ry @ rz


def euler_xyz(r) -> np.ndarray:
    """Body-fixed X-Y-Z angles (rad) of a rotation matrix (inverse of matrix_from_euler_xyz).

    ``r`` (3, 3) float, a proper rotation; returns (3,) float, rad, with the
    middle angle in [-pi/2, pi/2] (at gimbal lock the third angle is 0).
    """
    r = np.asarray(r, float)
    b = np.arcsin(np.clip(r[0, 2], -1.0, 1.0))
    if abs(r[0, 2]) < 1 - 1e-12:
        a = np.arctan2(-r[1, 2], r[2, 2])
        c = np.arctan2(-r[0, 1], r[0, 0])
    else:  # gimbal lock: put everything in a
        a = np.arctan2(r[2, 1], r[1, 1])
        c = 0.0
    return np.array([a, b, c])


def rotation_with_z(axis) -> np.ndarray:
    """A rotation whose third column (Z) is ``axis``; X is the model axis least aligned with it,
    made orthogonal (deterministic, so the same axis always gives the same frame)."""
    z = np.asarray(axis, float) / np.linalg.norm(axis)
    e = np.eye(3)[int(np.argmin(np.abs(z)))]
    x = e - (e @ z) * z
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.column_stack([x, y, z])


# -------------------------------------------------------------------- helpers
def as_list(m: MeshInput) -> list[trimesh.Trimesh]:
    if isinstance(m, trimesh.Trimesh):
        return [m]
    return list(m)


def _label(mesh: trimesh.Trimesh, default: str) -> str:
    return str(mesh.metadata.get("label", default))


def _props(mesh: trimesh.Trimesh, what: str, notes: list[str]) -> MassProperties:
    p = mass_properties(mesh, what)
    if p.source != "mesh":
        msg = (f"{mesh.metadata.get('file', what)}: mesh is not closed; volume, centroid and inertia "
               f"of {what} use its convex hull")
        notes.append(msg)
        if not mesh.metadata.get("open_warned"):
            warnings.warn(msg, MeshWarning, stacklevel=3)
    return p


def build_foot(
    bones: Mapping[str, MeshInput],
    landmarks: Mapping[str, object],
    side: str,
    body_mass: float,
    *,
    subject_id: str = "sub-XX",
    options: Optional[FootOptions] = None,
    source: str = "",
    phalanx_digits: Optional[Mapping[int, Sequence[trimesh.Trimesh]]] = None,
) -> PersonalizedFoot:
    """The personalized foot from bone meshes (scan frame, m) and landmarks (scan frame, m).

    ``bones`` maps bone names (:data:`footms.foot.segments.BONES`) to a mesh or
    a list of meshes; ``phalanges`` is optional; shank bones
    (:data:`footms.foot.segments.SHANK_BONES`) are accepted and not used here.
    ``phalanx_digits`` optionally says which phalanges belong to which digit
    (only used for reports).
    """
    opt = options or FootOptions()
    side = normalize_side(side)
    if not (np.isfinite(body_mass) and body_mass > 0):
        raise FootmsInputError(f"{source or 'subject'}: body_mass must be a positive number of kg, got {body_mass!r}")
    if opt.inertia not in ("auto", "geometric", "mesh"):
        raise FootmsInputError(f"inertia method '{opt.inertia}' not known; use auto, geometric or mesh")
    if opt.midtarsal not in MIDTARSAL_OPTIONS:
        raise FootmsInputError(f"midtarsal '{opt.midtarsal}' not known; use {' or '.join(MIDTARSAL_OPTIONS)}")
    unknown = sorted(set(bones) - set(REQUIRED_BONES) - {"phalanges"} - set(SHANK_BONES))
    missing = [b for b in REQUIRED_BONES if b not in bones or not as_list(bones[b])]
    if unknown or missing:
        parts = []
        if unknown:
            parts.append("unknown bone name(s): " + ", ".join(unknown))
        if missing:
            parts.append("missing bone(s): " + ", ".join(missing))
        raise FootmsInputError(
            f"{source or 'bones'}: " + "; ".join(parts)
            + f". Known bones: {', '.join(REQUIRED_BONES)}, phalanges (optional list)."
        )
    lm = validate_landmarks(landmarks, source, opt.min_separation)
    check_foot_input(bones, lm, max_bone_gap=opt.max_bone_gap, max_landmark_distance=opt.max_landmark_distance,
                     source=source)
    notes: list[str] = []

    # ---- meshes and their mass properties (scan frame)
    seg_meshes: dict[str, list[tuple[str, trimesh.Trimesh]]] = {s: [] for s in SEGMENTS}
    seg_parts: dict[str, list[MassProperties]] = {s: [] for s in SEGMENTS}
    files: dict[str, list[str]] = {s: [] for s in SEGMENTS}
    for seg, names in SEGMENTS.items():
        for b in names:
            for i, m in enumerate(as_list(bones.get(b, []))):
                lab = _label(m, b if b != "phalanges" else f"phalanx{i + 1}")
                seg_meshes[seg].append((lab, m))
                seg_parts[seg].append(_props(m, lab, notes))
                files[seg].append(str(m.metadata.get("file", "(in memory)")))
    all_vertices = np.vstack([m.vertices for ms in seg_meshes.values() for _, m in ms])
    calc = combine_mass_properties(seg_parts["calcaneus"])

    # ---- model frame (and the automatic "foot" frame of the axis angles)
    def auto_frame() -> ModelFrame:
        up_guess = None if opt.up is None else np.asarray(opt.up, float)
        pre = raw_axes(lm, up_guess if up_guess is not None else rough_up(lm), source, opt.min_separation)
        return auto_model_frame(lm, all_vertices, calc.centroid, pre["talocrural"][0], pre["mtp"][0],
                                up=up_guess, floor=opt.floor, max_tilt_deg=opt.max_floor_tilt_deg)

    if opt.scan_to_model is not None:
        frame = model_frame_from_matrix(opt.scan_to_model)
        try:
            foot_frame: Optional[ModelFrame] = auto_frame()
        except FootmsInputError as exc:
            foot_frame = None
            notes.append(f"no automatic 'foot' frame for the axis angles: {' '.join(str(exc).split())}")
    else:
        frame = auto_frame()
        foot_frame = frame
    check_side(lm, frame, side, source)

    # ---- joints (scan frame), oriented by the sign rules
    axes = joint_axes(lm, frame.anterior, frame.up, frame.right, side, source, opt.min_separation)

    # ---- toes without phalanges: template or rule
    have_toes = bool(seg_meshes["toes"])
    fore = combine_mass_properties(seg_parts["forefoot"])
    toes_com_source = "volume centroid"
    toes_shape: Optional[MassProperties] = None
    if have_toes:
        toes = combine_mass_properties(seg_parts["toes"])
        toes_volume, toes_com, vol_src = toes.volume, toes.centroid, toes.source
        toes_shape = toes
    else:
        toes_volume = fore.volume / opt.toes_volume_ratio
        vol_src = f"forefoot volume / {opt.toes_volume_ratio:g} (no phalanges)"
        if opt.phalanx_template is not None:
            placed = _place_template(opt.phalanx_template, bones, frame, side)
            for k, ms in placed.items():
                for j, m in enumerate(ms):
                    m.metadata["label"] = f"template_digit{k}_phalanx{j + 1}"
                    seg_meshes["toes"].append((m.metadata["label"], m))
                    tfiles = opt.phalanx_template.files.get(k, [])
                    files["toes"].append("template: " + (tfiles[j] if j < len(tfiles) else "(in memory)"))
            d3 = frame.point_to_model(np.vstack([m.vertices for m in placed[3]]))
            toes_com = frame.point_to_scan(0.5 * (d3.min(axis=0) + d3.max(axis=0)))
            toes_com_source = "bounds centre of the third digit (template phalanges)"
            toes_shape = combine_mass_properties([mass_properties(m) for ms in placed.values() for m in ms])
            notes.append(f"no phalanges: toes from the phalanx template {opt.phalanx_template.source}, "
                         f"scaled to foot length and placed on the metatarsal heads")
        else:
            lis, mtp = axes["lisfranc"].jrc, axes["mtp"].jrc
            toe_len = float(np.linalg.norm(mtp - lis)) / opt.toes_length_ratio
            toes_com = mtp + 0.5 * toe_len * frame.anterior
            toes_com_source = "MTP JRC + half the toe length (forefoot length / 1.4) anterior"
            msg = ("no phalanges and no phalanx template (give `phalanx_template:` in subject.yaml or "
                   "--phalanx-template): the toes have no meshes; toes volume = forefoot volume / "
                   f"{opt.toes_volume_ratio:g}, toes COM = {toes_com_source}")
            notes.append(msg)
            warnings.warn(msg, MeshWarning, stacklevel=2)

    volumes = {s: combine_mass_properties(seg_parts[s]).volume for s in ("talus", "calcaneus", "midfoot", "forefoot")}
    volumes["toes"] = toes_volume
    total_v = sum(volumes.values())
    foot_mass = opt.foot_mass_fraction * float(body_mass)

    # ---- inertia method
    method = opt.inertia
    if method == "auto":
        method = "geometric" if opt.segment_dimensions is not None else "mesh"
    if method == "geometric" and opt.segment_dimensions is None:
        raise FootmsInputError(
            f"{source or 'foot'}: inertia 'geometric' (Appendix A) needs segment_dimensions from the "
            "static trial. Fix: add `segment_dimensions:` to subject.yaml or use `inertia: mesh`."
        )

    origins = {"talus": axes["talocrural"].jrc, "calcaneus": axes["subtalar"].jrc, "midfoot": axes["chopart"].jrc,
               "forefoot": axes["lisfranc"].jrc, "toes": axes["mtp"].jrc}
    segments: dict[str, SegmentParameters] = {}
    for seg in SEGMENTS:
        mass = foot_mass * volumes[seg] / total_v
        if seg == "toes":
            com, src, com_src = toes_com, vol_src, toes_com_source
        else:
            p = combine_mass_properties(seg_parts[seg])
            com, src, com_src = p.centroid, p.source, "volume centroid"
        if method == "geometric":
            inertia6 = np.concatenate([geometric_inertia(seg, mass, opt.segment_dimensions.values[seg]), np.zeros(3)])
            imethod = "geometric: " + {"talus": "cuboid", "calcaneus": "cylinder"}.get(seg, "elliptical cylinder")
        else:
            shape = toes_shape if seg == "toes" else combine_mass_properties(seg_parts[seg])
            if shape is not None:
                i_scan = parallel_axis(shape.inertia, shape.volume, shape.centroid - com) * (mass / shape.volume)
                inertia6 = tensor_to_six(frame.tensor_to_model(i_scan))
                imethod = "mesh, uniform density" + ("" if seg != "toes" or have_toes else " (template shape)")
            else:
                inertia6, imethod = _toes_fallback_inertia(mass, axes, frame, seg_meshes, opt, lm)
        com_model = frame.point_to_model(com)
        origin_model = frame.point_to_model(origins[seg])
        segments[seg] = SegmentParameters(
            name=seg, body=body_name(seg, side), bones=[lab for lab, _ in seg_meshes[seg]], mesh_files=files[seg],
            volume=float(volumes[seg]), volume_source=src, mass=float(mass), com_scan=np.asarray(com, float),
            com_model=com_model, com_body=com_model - origin_model, inertia=np.asarray(inertia6, float),
            inertia_method=imethod, origin_scan=np.asarray(origins[seg], float), origin_model=origin_model,
            com_source=com_src,
        )

    # ---- joints with their OpenSim frames
    joints: dict[str, JointParameters] = {}
    suffix = side_suffix(side)
    for j in JOINTS:
        ax = axes[j]
        parent_seg, child_seg = JOINT_CHAIN[j]
        jrc_m = frame.point_to_model(ax.jrc)
        axis_m = frame.vector_to_model(ax.axis)
        axis_m /= np.linalg.norm(axis_m)
        parent_origin = np.zeros(3) if parent_seg is None else segments[parent_seg].origin_model
        lo, hi = DEFAULT_RANGES_DEG[j]
        joints[j] = JointParameters(
            name=j, joint_name=f"{j}{suffix}", coordinate=f"{COORDINATE_NAMES[j]}{suffix}",
            parent="ground" if parent_seg is None else segments[parent_seg].body,
            child=segments[child_seg].body, jrc_scan=ax.jrc, jrc_model=jrc_m, axis_scan=ax.axis,
            axis_model=axis_m, positive=POSITIVE_MOTION[j], landmarks=ax.landmarks,
            parent_translation=jrc_m - parent_origin, child_translation=jrc_m - segments[child_seg].origin_model,
            orientation=euler_xyz(rotation_with_z(axis_m)), range=(np.radians(lo), np.radians(hi)),
        )

    if opt.midtarsal == "two_axis":
        joints = _two_axis_midtarsal(joints, frame, side, opt, source)
        notes.append("midtarsal: two hinges in series at the Chopart JRC (OMJA then LMJA, "
                     + ", ".join(f"{k.upper()} {a:g} deg to transverse / {b:g} deg to sagittal"
                                 for k, (a, b) in _midtarsal_angles(opt, source).items()) + ")")

    return PersonalizedFoot(
        subject_id=subject_id, side=side, body_mass=float(body_mass), foot_mass=foot_mass, frame=frame,
        segments=segments, joints=joints, landmarks_scan=lm, meshes_scan=seg_meshes, options=opt,
        notes=notes + list(frame.notes), foot_frame=foot_frame,
    )


def _midtarsal_angles(opt: FootOptions, source: str) -> dict[str, tuple[float, float]]:
    given = dict(opt.midtarsal_axes_deg or {})
    bad = sorted(set(given) - set(SEED_AXES_DEG))
    if bad:
        raise FootmsInputError(f"{source or 'foot'}: midtarsal_axes_deg: unknown axis {bad}; use omja, lmja")
    out = {}
    for k, default in SEED_AXES_DEG.items():
        v = given.get(k, default)
        try:
            a, b = (float(x) for x in v)
        except (TypeError, ValueError):
            raise FootmsInputError(f"{source or 'foot'}: midtarsal_axes_deg.{k} must be two angles in deg "
                                   f"(to the transverse, to the sagittal plane), got {v!r}") from None
        out[k] = (a, b)
    return out


def _two_axis_midtarsal(joints: dict, frame: ModelFrame, side: str, opt: FootOptions, source: str) -> dict:
    """``joints`` with the Chopart hinge replaced by the OMJA and LMJA hinges (same JRC)."""
    ch = joints["chopart"]
    out = {}
    for name, jp in joints.items():
        if name != "chopart":
            out[name] = jp
            continue
        for k, (a, b) in _midtarsal_angles(opt, source).items():
            try:
                axis_m = axis_from_projection_angles(a, b, side)
            except ValueError as e:
                raise FootmsInputError(f"{source or 'foot'}: midtarsal_axes_deg.{k}: {e}") from None
            out[k] = JointParameters(
                name=k, joint_name=f"midtarsal{side_suffix(side)}", coordinate=f"{k}_angle{side_suffix(side)}",
                parent=ch.parent, child=ch.child, jrc_scan=ch.jrc_scan, jrc_model=ch.jrc_model,
                axis_scan=frame.vector_to_scan(axis_m), axis_model=axis_m,
                positive=f"rotation about the {k.upper()} (anterior, superior, medial; right hand)",
                landmarks=ch.landmarks, parent_translation=ch.parent_translation.copy(),
                child_translation=ch.child_translation.copy(),
                orientation=euler_xyz(rotation_with_z(axis_m)), range=ch.range)
    return out


def rough_up(lm: Mapping[str, np.ndarray]) -> np.ndarray:
    """Floor-normal hint used before the floor is known (subtalar JRC needs a height).

    ``lm`` maps landmark names to (3,) float positions, scan frame, m; returns
    a (3,) float unit vector in the scan frame, pointing towards the
    talocrural landmarks (see :func:`~footms.foot.alignment.up_hint_from_landmarks`).
    """
    tc = 0.5 * (np.asarray(lm["tc_medial"], float) + np.asarray(lm["tc_lateral"], float))
    return up_hint_from_landmarks(lm, tc)


def check_side(lm, frame: ModelFrame, side: str, source: str) -> None:
    """On a right foot the fifth MT head is at +z (right) of the first; on a left foot at -z.

    ``lm`` maps landmark names to (3,) float scan-frame positions, m; the
    test is along ``frame.right`` (the model z axis, in scan coordinates).
    """
    dz = float((np.asarray(lm["mt5_head_lateral"]) - np.asarray(lm["mt1_head_medial"])) @ frame.right)
    if (side == "right") != (dz > 0):
        other = "left" if side == "right" else "right"
        raise FootmsInputError(
            f"{source or 'foot'}: side is '{side}' but in the model frame (z to the right) the fifth "
            f"metatarsal head is on the {'left' if dz < 0 else 'right'} of the first, as on a {other} foot. "
            f"Fix: set `side: {other}` or check the landmarks/scan_to_model."
        )


def _place_template(template: PhalanxTemplate, bones, frame: ModelFrame, side: str) -> dict[int, list[trimesh.Trimesh]]:
    """Template phalanges on the subject's metatarsal heads, returned in the scan frame."""
    t = template.for_side(side)
    tips, xs = {}, []
    for i in range(1, 6):
        v = frame.point_to_model(np.vstack([m.vertices for m in as_list(bones[f"metatarsal{i}"])]))
        tips[i] = v[np.argmax(v[:, 0])]
        xs.append(v[:, 0])
    for m in as_list(bones["calcaneus"]):
        xs.append(frame.point_to_model(m.vertices)[:, 0])
    foot_len = float(np.ptp(np.concatenate(xs)))
    placed = t.place(tips, foot_len)
    for ms in placed.values():
        for m in ms:
            m.vertices = frame.point_to_scan(m.vertices)
    return placed


def _toes_fallback_inertia(mass, axes, frame, seg_meshes, opt: FootOptions, lm):
    """Toes with no meshes and mesh inertia: Appendix-A elliptical cylinder sized from the forefoot."""
    lis, mtp = axes["lisfranc"].jrc, axes["mtp"].jrc
    length = float(np.linalg.norm(mtp - lis)) / opt.toes_length_ratio
    v = frame.point_to_model(np.vstack([m.vertices for _, m in seg_meshes["forefoot"]]))
    rz = 0.5 * float(np.ptp(v[:, 2]))
    h = [frame.point_to_model(lm[n])[1] for n in ("mt1_head_medial", "mt5_head_lateral")]
    ry = max(0.5 * float(np.mean(h)), 1e-3)
    i3 = geometric_inertia("toes", mass, {"length": length, "radius_y": ry, "radius_z": rz})
    return np.concatenate([i3, np.zeros(3)]), (
        "geometric: elliptical cylinder (no toe meshes; length = forefoot length / 1.4, "
        "radius_z = half the forefoot width, radius_y = half the MT-head landmark height)"
    )


def build_subject_foot(subject, options: Optional[FootOptions] = None) -> PersonalizedFoot:
    """Build the foot of a :class:`footms.subject.Subject` (its options from subject.yaml).

    ``axes:`` in subject.yaml chooses landmark (Table 2.2, default) or
    morphological or functional talocrural/subtalar axes (:mod:`footms.foot.axis_choice`).
    """
    opt = options or subject.foot_options()
    key = _subject_foot_key(subject, opt)
    last = _LAST_BUILT[0]  # one read of the (key, foot, warnings) entry: safe with threads
    if key is not None and last is not None and last[0] == key:
        # the same subject.yaml, options and file contents as the last build of this process (the
        # pipeline's stages in one worker: build-foot, attach, export): a copy of that foot, and
        # the warnings its build gave, again
        for w in last[2]:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        return copy.deepcopy(last[1])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        bones = subject.load_bones()
        lm = subject.load_landmarks()
        if subject.axes is not None:
            lm = landmarks_for_axes(lm, subject.axes, getattr(subject, "functional_axes", None))
        foot = build_foot(bones, lm, subject.side, subject.body_mass, subject_id=subject.id, options=opt,
                          source=str(subject.yaml_path))
    for w in caught:
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    _LAST_BUILT[0] = None if key is None else (key, copy.deepcopy(foot), list(caught))
    return foot


#: the last foot :func:`build_subject_foot` built in this process: [(key, foot, warnings)] or [None]
_LAST_BUILT: list = [None]


def _subject_foot_key(subject, options) -> Optional[str]:
    """SHA-256 of what a subject's foot is built from: subject.yaml's settings, the options and the
    content of every input file (None when a file cannot be read: no reuse)."""
    h = hashlib.sha256(repr(subject).encode())
    h.update(repr(options).encode())
    try:
        for f in subject.input_files():
            h.update(str(f).encode())
            h.update(hashlib.sha256(Path(f).read_bytes()).digest())
    except OSError:
        return None
    return h.hexdigest()


# ---------------------------------------------------------------- footms Model
def to_model(foot: PersonalizedFoot, root: str = "weld", name: Optional[str] = None):
    """A footms Model of the foot alone.

    ``root``: ``"weld"`` (ground -> talus WeldJoint at the talocrural JRC),
    ``"free"`` (FreeJoint there) or ``"talocrural"`` (ground acts as the shank:
    PinJoint about the talocrural axis). The other four joints are PinJoints.
    Body meshes refer to :meth:`PersonalizedFoot.mesh_file_name` files written
    by :func:`footms.foot.report.write_body_meshes`.
    """
    if root not in ("weld", "free", "talocrural"):
        raise ValueError(f"root must be 'weld', 'free' or 'talocrural', got {root!r}")
    sfx = foot.suffix
    model = Model(name=name or f"{foot.subject_id}_foot{sfx}")
    model.credits = "footms personalized five-segment foot (van den Heuvel 2023 method)"
    colors = {"talus": (0.9, 0.85, 0.7), "calcaneus": (0.85, 0.8, 0.65), "midfoot": (0.8, 0.85, 0.9),
              "forefoot": (0.75, 0.85, 0.75), "toes": (0.9, 0.75, 0.75)}
    for seg_name, seg in foot.segments.items():
        geoms = [Mesh(name=f"{seg.body}_{lab}", mesh_file=foot.mesh_file_name(seg_name, lab),
                      color=np.array(colors[seg_name])) for lab, _ in foot.meshes_scan.get(seg_name, [])]
        model.bodies[seg.body] = Body(seg.body, mass=seg.mass, mass_center=seg.com_body.copy(),
                                      inertia=seg.inertia.copy(), geometry=geoms)
    talus = foot.segments["talus"]
    tc = foot.joints["talocrural"]
    if root == "talocrural":
        model.joints.append(_pin(tc, "ground", Joint, OffsetFrame, Coordinate))
    else:
        jt = "WeldJoint" if root == "weld" else "FreeJoint"
        coords = []
        if root == "free":
            coords = [Coordinate(f"foot{sfx}_{c}", range=(-np.pi, np.pi)) for c in ("rx", "ry", "rz")] + [
                Coordinate(f"foot{sfx}_{c}", motion_type="translational", range=(-5.0, 5.0))
                for c in ("tx", "ty", "tz")]
        model.joints.append(Joint(
            name=f"ground_talus{sfx}", type=jt,
            parent_frame=OffsetFrame("ground_offset", "ground", translation=talus.origin_model.copy()),
            child_frame=OffsetFrame(f"{talus.body}_offset", talus.body), coordinates=coords))
    for j in ("subtalar", "chopart", "omja", "lisfranc", "mtp"):
        if j not in foot.joints:
            continue
        jp = foot.joints[j]
        if j == "omja":
            model.joints.append(_two_hinges(jp, foot.joints["lmja"], Joint, OffsetFrame, Coordinate))
        else:
            model.joints.append(_pin(jp, jp.parent, Joint, OffsetFrame, Coordinate))
    model.validate()
    return model


def _two_hinges(first: JointParameters, second: JointParameters, Joint, OffsetFrame, Coordinate):
    """One CustomJoint: rotation1 about ``first``'s axis, rotation2 about ``second``'s carried by it.

    Both offset frames are parallel to the bodies (the body frames are parallel
    to the model frame in the scan pose), so the axes are the model-frame axes.
    """
    a1, a2 = first.axis_model, second.axis_model
    a3 = np.cross(a1, a2)
    a3 /= np.linalg.norm(a3)
    axes = [TransformAxis("rotation1", [first.coordinate], a1, LinearFunction(1.0, 0.0)),
            TransformAxis("rotation2", [second.coordinate], a2, LinearFunction(1.0, 0.0)),
            TransformAxis("rotation3", [], a3, Constant(0.0))]
    axes += [TransformAxis(f"translation{i + 1}", [], np.eye(3)[i], Constant(0.0)) for i in range(3)]
    return Joint(
        name=first.joint_name, type="CustomJoint",
        parent_frame=OffsetFrame(f"{first.parent}_offset", first.parent,
                                 translation=first.parent_translation.copy()),
        child_frame=OffsetFrame(f"{first.child}_offset", first.child,
                                translation=first.child_translation.copy()),
        coordinates=[Coordinate(jp.coordinate, range=tuple(float(x) for x in jp.range))
                     for jp in (first, second)],
        transform_axes=axes,
    )


def _pin(jp: JointParameters, parent: str, Joint, OffsetFrame, Coordinate):
    return Joint(
        name=jp.joint_name, type="PinJoint",
        parent_frame=OffsetFrame(f"{parent}_offset", parent, translation=jp.parent_translation.copy(),
                                 orientation=jp.orientation.copy()),
        child_frame=OffsetFrame(f"{jp.child}_offset", jp.child, translation=jp.child_translation.copy(),
                                orientation=jp.orientation.copy()),
        coordinates=[Coordinate(jp.coordinate, range=tuple(float(x) for x in jp.range))],
    )

