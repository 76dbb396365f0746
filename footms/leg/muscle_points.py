"""Foot muscle path points on the personal bones (thesis 2.3.4, Table 2.3).

The thesis moved the via points and insertions of the extrinsic foot muscles
"to the same locations on the bone as in the Gait2392 model", by hand. Here
each Gait2392 path point on ``talus``, ``calcn`` or ``toes`` gets a place on
the personalized bones in one of two ways:

``landmark``
    the subject's landmark file has a point named after the path point
    (``tib_ant_r-P3``, scan frame, like every landmark): it is used as it is;
``registration``
    otherwise the generic point is carried onto the personal foot by a
    landmark-driven map: the Table 2.2 landmarks of a template foot in
    Gait2392's own foot frames (:data:`TEMPLATE_FILE`, the real foot of the
    opensim-models Geometry folder whose meshes are drawn in Gait2392's
    talus/calcn/toes frames) are matched to the subject's landmarks, one
    least-squares map per segment (:data:`REGISTRATION_LANDMARKS`;
    similarity = rotation, uniform scale and translation by default, or
    rigid or affine), and the point follows the map of the segment it is
    assigned to.

Each point belongs to the segment of the bone it lies on
(:data:`GAIT2392_POINT_SEGMENTS`): the insertion bone of Table 2.3 for
insertions, the nearest bone of the template foot for via points (measured
on the opensim-models meshes; one exception, written next to it). So an
insertion on the medial cuneiform moves with the midfoot, one on the fifth
metatarsal with the forefoot, and a tendon crossing the Chopart joint has a
via point on either side.

Another generic leg (Rajagopal2016, Hamner2010, ...) with Gait2392's foot
(its talus, calcn and toes bodies and frames, other muscle and point names:
Rajagopal's ``tibant_r-P4`` is Gait2392's ``tib_ant_r-P3``): each foot point
takes the rule of the Gait2392 foot point at the same place in the calcn
frame at the default pose (within :data:`MATCH_DISTANCE`, on the same body;
:func:`gait2392_point_matches`), so it lands on the same bone. The template
landmarks are in Gait2392's calcn frame, so a generic foot whose points do
not lie where Gait2392's do (fewer than half of them match) cannot be
registered: its points must then be given as landmarks.

A point that cannot be placed raises :class:`FootmsInputError` naming the
muscle, the point and the reason: a landmark named after a path point that
Gait2392 does not have or of the other side, a segment whose landmarks do not
fit the template (degenerate or residual too large), or a placed point
farther than ``max_bone_distance`` from every bone of its segment.
"""
from __future__ import annotations

import re
import warnings
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Mapping, Optional, Sequence

import numpy as np

from footms.foot.segments import SEGMENT_ORDER, normalize_side, side_suffix
from footms.data import embedded_model_path
from footms.io.errors import FootmsInputError
from footms.io.osim import read_osim
from footms.io.yaml_io import read_yaml
from footms.model import Model
import trimesh
from footms.engine import KinematicModel

__all__ = [
    "EXTRINSIC_FOOT_MUSCLES",
    "GENERIC_FOOT_BODIES",
    "GAIT2392_POINT_SEGMENTS",
    "REGISTRATION_LANDMARKS",
    "TEMPLATE_FILE",
    "PlacedPoint",
    "SegmentMap",
    "load_template",
    "fit_map",
    "generic_points_in_calcn",
    "registration_maps",
    "place_foot_muscle_points",
    "mesh_distance",
    "MAX_BONE_DISTANCE",
    "MAX_REGISTRATION_RESIDUAL",
    "MATCH_DISTANCE",
    "gait2392_point_matches",
]

TEMPLATE_FILE = Path(__file__).resolve().parents[1] / "data" / "templates" / "gait2392_foot_landmarks.yaml"

#: Gait2392 muscle stem -> (foot motion, insertion) of thesis Table 2.3 (Schuenke et al. 2016)
EXTRINSIC_FOOT_MUSCLES: dict[str, tuple[str, str]] = {
    "tib_ant": ("dorsiflexion; inversion/supination",
                "medial and plantar surface of medial cuneiform; medial basis first metatarsal"),
    "ext_hal": ("dorsiflexion; inversion/eversion; extension (MTP I)", "base of distal phalanx of hallux"),
    "ext_dig": ("dorsiflexion; eversion/pronation; extension (MTP II-V)", "base of distal phalanges of digits II-V"),
    "per_tert": ("dorsiflexion; eversion/pronation", "base of fifth metatarsal"),
    "soleus": ("plantarflexion; inversion", "tuber calcanei"),
    "med_gas": ("plantarflexion; inversion", "tuber calcanei"),
    "lat_gas": ("plantarflexion; inversion", "tuber calcanei"),
    "tib_post": ("plantarflexion; inversion/supination",
                 "navicular tuberosity, cuneiform bones, base of second to fourth metatarsal"),
    "flex_dig": ("plantarflexion; inversion/supination; flexion (MTP II-V)", "base of distal phalanges of digits II-V"),
    "flex_hal": ("plantarflexion; inversion/supination; flexion (MTP I)", "base of distal phalanx of hallux"),
    "per_long": ("plantarflexion; eversion/pronation", "plantar surface of medial cuneiform, base of first metatarsal"),
    "per_brev": ("plantarflexion; eversion/pronation", "tuberosity of fifth metatarsal"),
}

#: the Gait2392 foot bodies the personalized segments replace (stems; + _r/_l)
GENERIC_FOOT_BODIES = ("talus", "calcn", "toes")

#: "<muscle stem>-P<k>" -> (segment, bone, why). Insertions: Table 2.3; via points: the nearest bone
#: of the opensim-models real foot (distance in mm from the point to that bone's surface).
GAIT2392_POINT_SEGMENTS: dict[str, tuple[str, str, str]] = {
    "tib_ant-P3": ("midfoot", "medial_cuneiform", "insertion (Table 2.3: medial cuneiform), 0.7 mm"),
    "ext_hal-P3": ("midfoot", "intermediate_cuneiform", "via, dorsum of the cuneiforms, 6.9 mm"),
    "ext_hal-P4": ("forefoot", "metatarsal1", "via, dorsal first metatarsal, 4.3 mm"),
    "ext_hal-P5": ("forefoot", "metatarsal1", "via, first metatarsal head, 1.3 mm"),
    "ext_hal-P6": ("toes", "prox_phalanx1", "via, proximal phalanx of the hallux, 1.5 mm"),
    "ext_hal-P7": ("toes", "distal_phalanx1", "insertion (Table 2.3: distal phalanx of the hallux), 4.6 mm"),
    "ext_dig-P3": ("midfoot", "lateral_cuneiform", "via, dorsum of the cuneiforms, 8.3 mm"),
    "ext_dig-P4": ("forefoot", "metatarsal3", "via, third metatarsal head, 1.0 mm"),
    "ext_dig-P5": ("toes", "prox_phalanx3", "via, proximal phalanx 3, 2.3 mm"),
    "ext_dig-P6": ("toes", "distal_phalanx3", "insertion (Table 2.3: distal phalanges II-V), 1.2 mm"),
    "per_tert-P3": ("forefoot", "metatarsal5", "insertion (Table 2.3: base of the fifth metatarsal), 0.6 mm"),
    "soleus-P2": ("calcaneus", "calcaneus", "insertion (Table 2.3: tuber calcanei), 0.5 mm"),
    "med_gas-P3": ("calcaneus", "calcaneus", "insertion (Table 2.3: tuber calcanei), 0.5 mm"),
    "lat_gas-P3": ("calcaneus", "calcaneus", "insertion (Table 2.3: tuber calcanei), 0.5 mm"),
    "tib_post-P3": ("calcaneus", "calcaneus", "via, below the medial malleolus above the sustentaculum, 5.9 mm"),
    "tib_post-P4": ("midfoot", "navicular", "insertion (Table 2.3: navicular tuberosity), 3.6 mm"),
    "flex_dig-P3": ("calcaneus", "calcaneus", "via, at the sustentaculum tali, 4.8 mm"),
    "flex_dig-P4": ("midfoot", "navicular", "via, plantar to the navicular, 5.1 mm"),
    "flex_dig-P5": ("forefoot", "metatarsal3", "via, plantar to the metatarsal heads, 5.3 mm"),
    "flex_dig-P6": ("toes", "prox_phalanx3", "via, proximal phalanx 3, 3.7 mm"),
    "flex_dig-P7": ("toes", "mid_phalanx3", "via, middle phalanx 3, 1.8 mm"),
    "flex_dig-P8": ("toes", "distal_phalanx3", "insertion (Table 2.3: distal phalanges II-V), 0.8 mm"),
    "flex_hal-P3": ("calcaneus", "calcaneus", "via, below the sustentaculum tali, 6.6 mm"),
    "flex_hal-P4": ("midfoot", "medial_cuneiform", "via, plantar medial cuneiform, 0.6 mm"),
    "flex_hal-P5": ("forefoot", "metatarsal1", "via, first metatarsal head, 0.0 mm"),
    "flex_hal-P6": ("toes", "prox_phalanx1", "via, proximal phalanx of the hallux, 0.9 mm"),
    "flex_hal-P7": ("toes", "distal_phalanx1", "insertion (Table 2.3: distal phalanx of the hallux), 1.5 mm"),
    "per_long-P4": ("calcaneus", "calcaneus", "via, lateral calcaneus (peroneal tubercle), 8.6 mm"),
    "per_long-P5": ("midfoot", "cuboid", "via, lateral margin of the cuboid (peroneal groove), 11.2 mm; "
                    "the fifth metatarsal is nearer (6.3 mm) but the path would then cross the Lisfranc "
                    "joint twice"),
    "per_long-P6": ("midfoot", "cuboid", "via, plantar cuboid, 2.2 mm"),
    "per_long-P7": ("forefoot", "metatarsal1", "insertion (Table 2.3: base of the first metatarsal), 1.2 mm"),
    "per_brev-P4": ("calcaneus", "calcaneus", "via, lateral calcaneus, 11.7 mm"),
    "per_brev-P5": ("forefoot", "metatarsal5", "insertion (Table 2.3: tuberosity of the fifth metatarsal), 7.8 mm"),
}

#: segment -> the Table 2.2 landmarks its map is fitted to: those on the segment's bones and, to have
#: enough points, on the far side of its joints (the cuboid's calcaneocuboid point for the calcaneus,
#: the navicular's talonavicular point for the talus, the metatarsal bases for the midfoot). No
#: landmark of another segment away from the joint: a varus hindfoot or a cavus forefoot moves the
#: segments relative to each other, and each map must follow its own bones.
REGISTRATION_LANDMARKS: dict[str, tuple[str, ...]] = {
    "talus": ("tc_medial", "tc_lateral", "talar_neck_superior", "talonavicular_medial"),
    "calcaneus": ("calcaneus_posterolateral_inferior", "sustentaculum_tali_superior", "calcaneus_lateral_process",
                  "calcaneocuboid_lateral"),
    "midfoot": ("talonavicular_medial", "calcaneocuboid_lateral", "navicular_tuberosity", "mt1_cuneiform_medial",
                "mt5_tuberosity_lateral", "mt3_base_superior"),
    "forefoot": ("mt1_cuneiform_medial", "mt5_tuberosity_lateral", "mt3_base_superior", "mt1_head_medial",
                 "mt5_head_lateral"),
    # the phalanges carry no Table 2.2 landmark: the toes follow the forefoot (neutral scan pose)
    "toes": ("mt1_cuneiform_medial", "mt5_tuberosity_lateral", "mt3_base_superior", "mt1_head_medial",
             "mt5_head_lateral"),
}

#: a placed point farther than this from every bone of its segment cannot be placed (m)
MAX_BONE_DISTANCE = 0.03
#: a segment map with a landmark farther than this from its mapped template landmark cannot be used (m):
#: a mislabelled or swapped landmark, not the shape difference of a child's or a deformed foot (the
#: synthetic demo cohort of footms.datasets.demo, adults and varus children, stays below 13 mm)
MAX_REGISTRATION_RESIDUAL = 0.020

#: a generic foot path point this close (m, calcn frame, default pose) to a Gait2392 foot path point on the
#: same body takes that point's rule (Rajagopal2016's gastrocnemius insertion is 4.4 mm from Gait2392's)
MATCH_DISTANCE = 0.005

POINT_NAME = re.compile(r"^(?P<muscle>[A-Za-z0-9_]+?)_(?P<side>[rl])-P(?P<k>\d+)$")


@dataclass
class SegmentMap:
    """p_scan = A @ p_template + t, fitted on ``landmarks``; ``rms`` is the fit residual (m)."""

    segment: str
    kind: str
    A: np.ndarray
    t: np.ndarray
    landmarks: tuple[str, ...]
    rms: float
    scale: float
    max_residual: float = 0.0
    worst: str = ""

    def __call__(self, p) -> np.ndarray:
        """The map applied to points (..., 3) m."""
        return np.asarray(p, float) @ self.A.T + self.t


@dataclass
class PlacedPoint:
    """One foot path point of the personalized model and how it was placed."""

    muscle: str
    point: str
    generic_body: str
    generic_location: np.ndarray
    segment: str
    body: str
    location: np.ndarray  # in the new body's frame (m)
    location_model: np.ndarray  # foot model frame (m)
    method: str  # "landmark" | "registration"
    detail: str
    assignment: str
    bone_distance: float = float("nan")  # to the nearest bone of the segment (m); NaN without meshes
    notes: list[str] = field(default_factory=list)

    def row(self) -> dict:
        """The muscle_points.csv row of this point (generic and placed locations, m)."""
        return {
            "muscle": self.muscle, "point": self.point, "generic_body": self.generic_body,
            "generic_x": self.generic_location[0], "generic_y": self.generic_location[1],
            "generic_z": self.generic_location[2], "segment": self.segment, "body": self.body,
            "x": self.location[0], "y": self.location[1], "z": self.location[2],
            "method": self.method, "detail": self.detail, "assignment": self.assignment,
            "bone_distance_mm": self.bone_distance * 1e3,
        }


# ---------------------------------------------------------------- template
def load_template(side: str, path: Optional[Path] = None) -> dict[str, np.ndarray]:
    """The template landmarks for ``side`` in Gait2392's calcn frame of that side (m)."""
    side = normalize_side(side)
    p = Path(path) if path is not None else TEMPLATE_FILE
    if not p.is_file():
        raise FootmsInputError(f"{p}: template landmark file not found (it ships with footms under "
                               "footms/data/templates/). Fix: reinstall footms or pass the file.")
    stat = p.stat()
    doc = _template_doc(str(p.resolve()), stat.st_mtime_ns, stat.st_size)
    lm = {k: np.asarray(v, float) for k, v in doc["landmarks"].items()}
    if normalize_side(doc.get("side", "right")) != side:
        lm = {k: v * np.array([1.0, 1.0, -1.0]) for k, v in lm.items()}
    return lm


@lru_cache(maxsize=16)
def _template_doc(path: str, mtime_ns: int, size: int) -> dict:
    """The parsed template file (once per file version: attach places every muscle point with it)."""
    return read_yaml(path, "template landmark file")


def fit_map(src: np.ndarray, dst: np.ndarray, kind: str = "similarity") -> tuple[np.ndarray, np.ndarray, float, float]:
    """Least-squares map dst ~ A src + t: ``kind`` rigid, similarity (Umeyama) or affine.

    ``src``, ``dst`` (n, 3) float, m, corresponding points (``src`` in the
    source frame, ``dst`` in the target frame). Returns (A (3, 3) float, t (3,)
    float m, rms residual m, scale dimensionless). Raises ValueError for a degenerate
    point set (collinear for rigid/similarity, coplanar for affine).
    """
    X, Y = np.asarray(src, float), np.asarray(dst, float)
    n = len(X)
    mx, my = X.mean(axis=0), Y.mean(axis=0)
    Xc, Yc = X - mx, Y - my
    sv = np.linalg.svd(Xc, compute_uv=False)
    size = max(float(sv[0]), 1e-12)
    if kind == "affine":
        if n < 4 or sv[2] < 1e-3 * size:
            raise ValueError("the landmarks are (nearly) coplanar: an affine map is not defined")
        B, *_ = np.linalg.lstsq(Xc, Yc, rcond=None)
        A = B.T
        scale = float(abs(np.linalg.det(A)) ** (1.0 / 3.0))
    elif kind in ("similarity", "rigid"):
        if n < 3 or sv[1] < 1e-3 * size:
            raise ValueError("the landmarks are (nearly) collinear: the rotation is not defined")
        S = Yc.T @ Xc / n
        U, D, Vt = np.linalg.svd(S)
        E = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt)) or 1.0])
        R = U @ E @ Vt
        scale = float(np.trace(np.diag(D) @ E) / (np.sum(Xc ** 2) / n)) if kind == "similarity" else 1.0
        A = scale * R
    else:
        raise ValueError(f"registration '{kind}' not known; use rigid, similarity or affine")
    t = my - A @ mx
    res = Y - (X @ A.T + t)
    return A, t, float(np.sqrt(np.mean(np.sum(res ** 2, axis=1)))), scale


def registration_maps(subject_landmarks: Mapping[str, np.ndarray], side: str, kind: str = "similarity",
                      template: Optional[Mapping[str, np.ndarray]] = None, source: str = "") -> dict[str, SegmentMap]:
    """Template (Gait2392 calcn frame) -> subject scan frame, one map per segment.

    ``subject_landmarks`` ``{name: (3,) float}``, scan frame, m; ``template``
    ``{name: (3,) float}``, Gait2392 calcn frame, m (default :func:`load_template`).

    A segment whose landmarks are missing or degenerate is left out;
    :func:`place_foot_muscle_points` then names the muscles that needed it and why.
    """
    tpl = dict(template) if template is not None else load_template(side)
    maps: dict[str, SegmentMap] = {}
    for seg, names in REGISTRATION_LANDMARKS.items():
        missing = [n for n in names if n not in subject_landmarks or n not in tpl]
        if missing:
            continue
        src = np.vstack([tpl[n] for n in names])
        dst = np.vstack([np.asarray(subject_landmarks[n], float) for n in names])
        try:
            A, t, rms, s = fit_map(src, dst, kind)
        except ValueError:
            continue
        res = np.linalg.norm(dst - (src @ A.T + t), axis=1)
        k = int(np.argmax(res))
        maps[seg] = SegmentMap(seg, kind, A, t, tuple(names), rms, s, float(res[k]), names[k])
    return maps


def _map_problem(seg: str, subject_landmarks, side, kind, template, max_rms) -> Optional[str]:
    tpl = dict(template) if template is not None else load_template(side)
    names = REGISTRATION_LANDMARKS[seg]
    missing = [n for n in names if n not in subject_landmarks]
    if missing:
        return f"landmark(s) {', '.join(missing)} missing for the {seg} registration"
    src = np.vstack([tpl[n] for n in names])
    dst = np.vstack([np.asarray(subject_landmarks[n], float) for n in names])
    try:
        A, t, rms, s = fit_map(src, dst, kind)
    except ValueError as exc:
        return f"the {seg} registration landmarks ({', '.join(names)}): {exc}"
    res = np.linalg.norm(dst - (src @ A.T + t), axis=1)
    k = int(np.argmax(res))
    if res[k] > max_rms:
        return (f"the {seg} landmarks ({', '.join(names)}) do not fit the Gait2392 template: after the {kind} "
                f"map '{names[k]}' is {res[k] * 1e3:.1f} mm > {max_rms * 1e3:.0f} mm from its template place "
                f"(RMS {rms * 1e3:.1f} mm); check these landmarks or the side")
    if not (0.4 < s < 2.5):
        return f"the {seg} registration scale {s:.2f} is implausible (check the landmark units)"
    return None


# ------------------------------------------------------------ generic points
def _stem(name: str, suffix: str) -> str:
    return name[: -len(suffix)] if name.endswith(suffix) else name


def generic_points_in_calcn(generic: Model, side: str) -> dict[tuple[str, str], tuple[str, np.ndarray, np.ndarray]]:
    """(muscle, point) -> (generic body, location in that body, location in the calcn frame).

    Every path point on the generic talus/calcn/toes of ``side``, in the
    calcn frame at the default pose (the template frame).
    """
    sfx = side_suffix(side)
    bodies = {b + sfx for b in GENERIC_FOOT_BODIES}
    missing = [b for b in bodies if b not in generic.bodies]
    if missing:
        raise FootmsInputError(
            f"generic model '{generic.name}' has no {', '.join(sorted(missing))}: footms attaches the foot to "
            "Gait2392 (talus, calcn, toes bodies). Fix: use the embedded gait2392 or a model with those bodies."
        )
    frames = default_frames(generic, sorted(bodies))
    Rc, pc = frames["calcn" + sfx]
    out = {}
    for m in generic.muscles.values():
        for p in m.path.points:
            if p.body in bodies:
                R, o = frames[p.body]
                x_ground = o + R @ p.location
                out[(m.name, p.name)] = (p.body, p.location.copy(), Rc.T @ (x_ground - pc))
    return out


def _point_key(muscle: str, point: str, suffix: str) -> str:
    """``tib_ant_r``, ``tib_ant_r-P3`` -> ``tib_ant-P3`` (the key of :data:`GAIT2392_POINT_SEGMENTS`)."""
    return f"{_stem(muscle, suffix)}-P{point.rsplit('-P', 1)[-1]}"


@lru_cache(maxsize=2)
def _gait2392_points(side: str) -> tuple[tuple[str, str, np.ndarray], ...]:
    """(key, generic body stem, location in calcn) of every foot path point of the embedded Gait2392."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        g2392 = read_osim(embedded_model_path("gait2392"))
    sfx = side_suffix(side)
    return tuple((_point_key(m, p, sfx), _stem(body, sfx), x)
                 for (m, p), (body, _, x) in generic_points_in_calcn(g2392, side).items())


def gait2392_point_matches(generic: Model, side: str) -> dict[tuple[str, str], tuple[str, float]]:
    """(muscle, point) -> (Gait2392 key, distance in m) for the generic foot points of ``side``.

    For a generic model other than Gait2392: the Gait2392 foot path point
    (``tib_ant-P3``, a key of :data:`GAIT2392_POINT_SEGMENTS`) on the same
    body stem nearest to it in the calcn frame at the default pose, when it
    is within :data:`MATCH_DISTANCE`. Points without such a neighbour are
    left out.
    """
    sfx = side_suffix(side)
    ref = _gait2392_points(normalize_side(side))
    out = {}
    for (m, p), (body, _, x) in generic_points_in_calcn(generic, side).items():
        best = None
        for key, stem, y in ref:
            if stem != _stem(body, sfx) or key not in GAIT2392_POINT_SEGMENTS:
                continue
            d = float(np.linalg.norm(x - y))
            if best is None or d < best[1]:
                best = (key, d)
        if best is not None and best[1] <= MATCH_DISTANCE:
            out[(m, p)] = best
    return out


def default_frames(model: Model, bodies: Sequence[str]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """``{body: (R (3, 3), p (3,) m)}``: ground <- body rotation and origin of ``bodies`` at the default pose."""
    km = KinematicModel(model)
    T = km.body_transforms(model.default_q())[0]
    idx = {b: i for i, b in enumerate(km.body_names)}
    return {b: (T[idx[b], :3, :3], T[idx[b], :3, 3]) for b in bodies}


# ------------------------------------------------------------------ meshes
def mesh_distance(points, meshes) -> np.ndarray:
    """Distance (m) from each point to the nearest surface of ``meshes`` (exact, point-triangle)."""
    pts = np.asarray(points, float).reshape(-1, 3)
    best = np.full(len(pts), np.inf)
    for m in meshes:
        tri = np.asarray(m.triangles)
        if len(tri) == 0:
            continue
        for i, p in enumerate(pts):
            cp = trimesh.triangles.closest_point(tri, np.repeat(p[None], len(tri), axis=0))
            best[i] = min(best[i], float(np.min(np.linalg.norm(cp - p, axis=1))))
    return best


# ------------------------------------------------------------------- place
def place_foot_muscle_points(foot, generic: Model, *, registration: str = "similarity",
                             template: Optional[Mapping[str, np.ndarray]] = None,
                             max_bone_distance: float = MAX_BONE_DISTANCE,
                             max_registration_residual: float = MAX_REGISTRATION_RESIDUAL,
                             source: str = "") -> list[PlacedPoint]:
    """Place every generic foot path point of ``foot.side`` on the personalized segments.

    ``foot`` is a :class:`footms.foot.build.PersonalizedFoot` (its
    ``landmarks_scan`` may hold points named after path points; its
    ``meshes_scan`` are used for the bone-distance check when present).
    """
    side = foot.side
    sfx = side_suffix(side)
    where = f"{source}: " if source else ""
    lm = foot.landmarks_scan
    generic_pts = generic_points_in_calcn(generic, side)
    known = {p for _, p in generic_pts}

    # landmarks named after path points: of this side, and existing in the generic model
    named = {}
    problems = []
    for name in lm:
        mt = POINT_NAME.match(name)
        if not mt:
            continue
        muscle = f"{mt.group('muscle')}_{mt.group('side')}"
        if f"_{mt.group('side')}" != sfx:
            problems.append(f"landmark '{name}' is a path point of the {'left' if sfx == '_r' else 'right'} "
                            f"side but the foot is {side}; rename it to '{mt.group('muscle')}{sfx}-P{mt.group('k')}'")
            continue
        if muscle not in generic.muscles:
            problems.append(f"landmark '{name}' looks like a path point but {generic.name} has no muscle "
                            f"'{muscle}'")
            continue
        if name not in known:
            pts = [p.name for p in generic.muscles[muscle].path.points]
            problems.append(f"muscle {muscle}: landmark '{name}' names no path point on the foot of "
                            f"{generic.name} (its points: {', '.join(pts)})")
            continue
        named[name] = np.asarray(lm[name], float)
    if problems:
        raise FootmsInputError(f"{where}muscle path point landmark(s) cannot be used:\n  - " + "\n  - ".join(problems))

    # another generic leg with Gait2392's foot: each point takes the rule of the Gait2392 point at its place
    own = {(m, p): _point_key(m, p, sfx) for m, p in generic_pts}
    matches = {}
    if not all(k in GAIT2392_POINT_SEGMENTS for k in own.values()):
        matches = gait2392_point_matches(generic, side)
        unnamed = [mp for mp in generic_pts if mp not in named]
        if unnamed and 2 * len(matches) < len(generic_pts):
            raise FootmsInputError(
                f"{where}generic model '{generic.name}': only {len(matches)} of its {len(generic_pts)} foot muscle "
                f"path points lie within {MATCH_DISTANCE * 1e3:.0f} mm of Gait2392's (calcn frame, default pose), "
                "so its foot is not Gait2392's and the Gait2392 template landmarks cannot map its points. Fix: "
                "give every foot path point as a landmark named after it (e.g. "
                f"'{unnamed[0][1]}'), or attach to Gait2392 or a model with its foot (Rajagopal2016, Hamner2010).")

    maps = registration_maps(lm, side, registration, template)
    seg_meshes = {s: [m for _, m in foot.meshes_scan.get(s, [])] for s in SEGMENT_ORDER}
    out: list[PlacedPoint] = []
    errors: list[str] = []
    for (muscle, pname), (gbody, gloc, xcalcn) in generic_pts.items():
        key = own[(muscle, pname)]
        rule = GAIT2392_POINT_SEGMENTS.get(key)
        if (muscle, pname) in matches:  # another generic leg: by place, not by name
            gkey, dist_g = matches[(muscle, pname)]
            r = GAIT2392_POINT_SEGMENTS[gkey]
            rule = (r[0], r[1], f"{r[2]}; as Gait2392's {gkey}, {dist_g * 1e3:.1f} mm from it")
        notes = []
        if pname in named:
            p_scan = named[pname]
            method, detail = "landmark", f"subject landmark '{pname}'"
            if rule is None:
                seg = _nearest_segment(p_scan, seg_meshes) or _default_segment(gbody, sfx)
                assignment = "not in Table 2.3 table: nearest personal bone" if seg_meshes.get(seg) else \
                    f"not in Table 2.3 table: the generic body {gbody}"
            else:
                seg, assignment = rule[0], f"{rule[1]}: {rule[2]}"
        else:
            if rule is None:
                cands = {s: maps[s](xcalcn) for s in maps}
                seg = _nearest_segment_of(cands, seg_meshes) or _default_segment(gbody, sfx)
                assignment = ("not in the Table 2.3 table: the segment whose mapped point is nearest to its bones"
                              if any(seg_meshes.values()) else f"not in the Table 2.3 table: the generic body {gbody}")
            else:
                seg, assignment = rule[0], f"{rule[1]}: {rule[2]}"
            problem = _map_problem(seg, lm, side, registration, template, max_registration_residual)
            if problem is not None or seg not in maps:
                errors.append(f"muscle {muscle}, point {pname} ({seg}): cannot be registered: "
                              f"{problem or 'no map'}")
                continue
            mp = maps[seg]
            p_scan = mp(xcalcn)
            method = "registration"
            detail = (f"{mp.kind} map of the {seg} landmarks ({len(mp.landmarks)} points, residual "
                      f"{mp.rms * 1e3:.2f} mm RMS, {mp.max_residual * 1e3:.2f} mm max, scale {mp.scale:.3f})")
        dist = float("nan")
        if seg_meshes.get(seg):
            dist = float(mesh_distance(p_scan, seg_meshes[seg])[0])
            if dist > max_bone_distance:
                errors.append(
                    f"muscle {muscle}, point {pname} ({method}): {dist * 1e3:.1f} mm from the nearest bone of "
                    f"the {seg} (limit {max_bone_distance * 1e3:.0f} mm)"
                    + (f"; fix the landmark '{pname}'" if method == "landmark" else
                       "; check the subject's Table 2.2 landmarks or give the point as a landmark")
                )
                continue
        elif seg == "toes" and not foot.meshes_scan.get("toes"):
            notes.append("no toe meshes: bone distance not checked")
        segp = foot.segments[seg]
        p_model = foot.frame.point_to_model(p_scan)
        out.append(PlacedPoint(
            muscle=muscle, point=pname, generic_body=gbody, generic_location=gloc, segment=seg,
            body=segp.body, location=p_model - segp.origin_model, location_model=p_model, method=method,
            detail=detail, assignment=assignment, bone_distance=dist, notes=notes,
        ))
    if errors:
        raise FootmsInputError(
            f"{where}{len(errors)} foot muscle path point(s) cannot be placed:\n  - " + "\n  - ".join(errors)
        )
    return out


def _default_segment(gbody: str, sfx: str) -> str:
    return {"talus": "talus", "calcn": "calcaneus", "toes": "toes"}[_stem(gbody, sfx)]


def _nearest_segment(p, seg_meshes) -> Optional[str]:
    best = None
    for s, ms in seg_meshes.items():
        if ms:
            d = float(mesh_distance(p, ms)[0])
            if best is None or d < best[0]:
                best = (d, s)
    return None if best is None else best[1]


def _nearest_segment_of(cands: Mapping[str, np.ndarray], seg_meshes) -> Optional[str]:
    best = None
    for s, p in cands.items():
        if seg_meshes.get(s):
            d = float(mesh_distance(p, seg_meshes[s])[0])
            if best is None or d < best[0]:
                best = (d, s)
    return None if best is None else best[1]
