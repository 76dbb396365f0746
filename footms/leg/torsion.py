"""Tibial torsion (thesis 2.3.4) applied as the Torsion Tool does (Veerkamp et al. 2021).

Measuring
---------
The torsion angle is the angle between the line through the knee epicondyle
markers and the line through the malleolus markers, in the tibia's transverse
plane (the plane normal to the shank axis, knee-marker midpoint to
malleolus-marker midpoint). Both lines run medial -> lateral; the angle is
measured about the upward shank axis on a right leg and about the downward
one on a left leg, so that on both sides external torsion (lateral malleolus
posterior to the medial one, relative to the knee axis) is negative, as the
thesis' -9.25 deg for Gait2392.

:func:`static_torsion` measures it on the static trial (marker names
configurable; :data:`DEFAULT_MARKER_NAMES` knows common sets), and
:func:`generic_torsion_offset` on the generic model's own virtual markers,
because the Torsion Tool takes the generic tibia as 0 deg. Gait2392 has no
markers, so the virtual markers are placed from documented bony locations
(:func:`virtual_torsion_markers`):

* ``joint-axes`` (default): the knee epicondyles at the ends of the knee
  flexion axis (through the knee joint centre in the tibia, +-half
  ``knee_width``) and the malleoli at the ends of the generic talocrural axis
  (Inman's axis runs just distal to both malleolar tips; through the ankle
  joint centre, +-half ``ankle_width``). For Gait2392 this gives about -6.1 deg.
* ``meshes``: the malleoli at the distal apexes of the generic tibia and
  fibula meshes (AFM definitions MM and LM, Appendix B), the knee as above
  (Gait2392's femur mesh is not available). About -13.4 deg for Gait2392.

The thesis' -9.25 deg came from markers placed by hand on the meshes,
including the femoral epicondyles; neither rule reproduces that exactly.
The applied torsion is measured minus offset.

Applying
--------
:func:`apply_tibial_torsion` rotates, about the tibia's long axis (the line
through the knee joint centre and the ankle joint centre in the tibia frame),
each point of the tibia by the angle at its height: 0 over the proximal
third, rising linearly over the middle third, the full angle over the distal
third (and below it). Rotated: the tibia and fibula mesh vertices (when the
mesh files are found; written as new files), the muscle path points,
markers and wrap objects (about their centres' height, e.g. Rajagopal2016's
gastrocnemius cylinders) on the tibia body, and the parent frame of every joint on the tibia
below the knee (the ankle): its orientation turns by the full angle, so the
foot turns with the distal tibia and stays flat. An angle of 0 changes
nothing.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Optional, Sequence

import numpy as np

from footms.foot.segments import normalize_side, side_suffix
from footms.io.errors import FootmsInputError
from footms.model import Joint, Model, MovingPathPoint
from footms.engine.functions import function_value
from footms.model.frames import xyz_matrix
from footms.foot.build import euler_xyz, matrix_from_euler_xyz
from footms.io.meshes import read_vtp

__all__ = [
    "DEFAULT_MARKER_NAMES",
    "TibiaAxes",
    "tibia_axes",
    "virtual_torsion_markers",
    "torsion_angle",
    "generic_torsion_offset",
    "StaticTorsion",
    "static_torsion",
    "torsion_fraction",
    "axis_rotation",
    "TorsionResult",
    "apply_tibial_torsion",
    "find_mesh_file",
    "tibia_mesh_vertices",
    "KNEE_WIDTH",
    "ANKLE_WIDTH",
]

#: default distance between the virtual knee epicondyle markers (m): Gait2392's scale marker set
#: places R.Knee.Lat/R.Knee.Med 0.10 m apart
KNEE_WIDTH = 0.10
#: default distance between the virtual malleolus markers on the ankle axis (m)
ANKLE_WIDTH = 0.07

#: role -> candidate marker names ("{S}" = R or L), tried in order, case-insensitive:
#: OpenSim Gait2392 example, HBM/CAST-style epicondyle and malleolus names, Plug-in Gait extras, AFM
DEFAULT_MARKER_NAMES: dict[str, tuple[str, ...]] = {
    "knee_lateral": ("{S}.Knee.Lat", "{S}LEK", "{S}LFE", "{S}LE", "{S}_LEK", "{S}_LFE", "{S}KNE", "{S}_KNE",
                     "{S}KNEL", "{S}LKNE", "{S}_Knee_Lat"),
    "knee_medial": ("{S}.Knee.Med", "{S}MEK", "{S}MFE", "{S}ME", "{S}_MEK", "{S}_MFE", "{S}KNM", "{S}KNEM",
                    "{S}MKNE", "{S}_KNM", "{S}_Knee_Med"),
    "ankle_lateral": ("{S}.Ankle.Lat", "{S}LM", "{S}_LM", "{S}LMAL", "{S}ANK", "{S}_ANK", "{S}LMA", "{S}LANK",
                      "{S}_Ankle_Lat"),
    "ankle_medial": ("{S}.Ankle.Med", "{S}MM", "{S}_MM", "{S}MMAL", "{S}MED", "{S}ANM", "{S}MMA", "{S}MANK",
                     "{S}_Ankle_Med"),
}
ROLES = tuple(DEFAULT_MARKER_NAMES)

#: mesh files of the generic tibia body and the names they are also shipped under
MESH_ALIASES = {"fibula.vtp": ("fibula_r.vtp",), "l_fibula.vtp": ("fibula_l.vtp",)}


# ------------------------------------------------------------------ geometry
def axis_rotation(axis, angle: float) -> np.ndarray:
    """Rotation matrix by ``angle`` (rad) about the unit ``axis`` (right-hand rule).

    ``axis`` (3,) float (normalised here); returns (3, 3) float in the frame
    ``axis`` is expressed in (``v_rotated = R @ v``).
    """
    a = np.asarray(axis, float)
    a = a / np.linalg.norm(a)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * K + (1 - math.cos(angle)) * (K @ K)


def _function_value(f, x: float) -> float:
    return function_value(f, x)


def _rot_matrix(joint: Joint, model: Model) -> tuple[np.ndarray, np.ndarray]:
    """(axis of the joint's first rotational degree of freedom in F, R_FM at the default pose)."""
    q = {c.name: c.default_value for c in joint.coordinates}
    if joint.type == "PinJoint":
        a = np.array([0.0, 0.0, 1.0])
        return a, axis_rotation(a, q[joint.coordinates[0].name])
    if joint.type == "CustomJoint":
        first, R = None, np.eye(3)
        for ta in joint.transform_axes[:3]:
            x = q[ta.coordinates[0]] if ta.coordinates else 0.0
            ang = _function_value(ta.function, x)
            if first is None and ta.coordinates:
                first = np.asarray(ta.axis, float) / np.linalg.norm(ta.axis)
            R = R @ axis_rotation(ta.axis, ang)
        if first is None:
            raise FootmsInputError(f"joint '{joint.name}' has no rotational degree of freedom")
        return first, R
    if joint.type in ("BallJoint", "GimbalJoint"):
        vals = [c.default_value for c in joint.coordinates]
        return np.array([1.0, 0.0, 0.0]), xyz_matrix(vals)
    raise FootmsInputError(f"joint '{joint.name}' of type {joint.type}: no hinge axis to use")


@dataclass
class TibiaAxes:
    """Knee and ankle joint centres and axes in the tibia frame (m), at the default pose.

    ``up`` is the unit long axis from the ankle centre to the knee centre,
    ``lateral`` the subject's lateral direction in the tibia frame (+z on a
    right leg, -z on a left one: OpenSim frames have z to the right).
    """

    side: str
    tibia: str
    knee_joint: str
    ankle_joint: str
    knee_centre: np.ndarray
    knee_axis: np.ndarray
    ankle_centre: np.ndarray
    ankle_axis: np.ndarray

    @property
    def up(self) -> np.ndarray:
        """(3,) float: unit vector ankle centre -> knee centre, tibia frame."""
        d = self.knee_centre - self.ankle_centre
        return d / np.linalg.norm(d)

    @property
    def length(self) -> float:
        """Knee centre to ankle centre, m."""
        return float(np.linalg.norm(self.knee_centre - self.ankle_centre))

    @property
    def lateral(self) -> np.ndarray:
        """(3,) float: the lateral direction of the tibia frame (z on the right, -z on the left)."""
        return np.array([0.0, 0.0, 1.0 if self.side == "right" else -1.0])

    @property
    def torsion_axis(self) -> np.ndarray:
        """The axis torsion angles turn about: up on a right leg, down on a left leg ((3,) float, unit, tibia frame)."""
        return self.up if self.side == "right" else -self.up

    def height_fraction(self, points) -> np.ndarray:
        """0 at the knee centre, 1 at the ankle centre, along the long axis (tibia frame points).

        ``points`` (..., 3) float, m, in the tibia frame; returns (...,) float,
        dimensionless (below 0 above the knee, above 1 below the ankle).
        """
        p = np.asarray(points, float)
        return (self.knee_centre - p) @ self.up / self.length


def tibia_axes(model: Model, side: str) -> TibiaAxes:
    """Knee/ankle centres and hinge axes of ``side`` in the tibia frame of ``model``."""
    side = normalize_side(side)
    sfx = side_suffix(side)
    tibia = "tibia" + sfx
    if tibia not in model.bodies:
        raise FootmsInputError(f"model '{model.name}' has no body '{tibia}' (footms works on Gait2392-like legs)")
    knee = model.joint_of_child(tibia)
    below = [j for j in model.joints if j.parent_body == tibia]
    if not below:
        raise FootmsInputError(f"model '{model.name}': no joint below '{tibia}' (the ankle)")
    ankle = below[0]

    a_f, R_fm = _rot_matrix(knee, model)
    a_m = R_fm.T @ a_f  # the flexion axis (first rotation, fixed in F) expressed in M at the default pose
    R_cm = xyz_matrix(knee.child_frame.orientation)
    knee_axis = R_cm @ a_m
    a_af, _ = _rot_matrix(ankle, model)
    ankle_axis = xyz_matrix(ankle.parent_frame.orientation) @ a_af
    return TibiaAxes(side, tibia, knee.name, ankle.name, np.asarray(knee.child_frame.translation, float).copy(),
                     knee_axis / np.linalg.norm(knee_axis), np.asarray(ankle.parent_frame.translation, float).copy(),
                     ankle_axis / np.linalg.norm(ankle_axis))


# -------------------------------------------------------------------- meshes
def find_mesh_file(name: str, folders: Sequence[Optional[os.PathLike]]) -> Optional[Path]:
    """The first existing ``folder/name`` (or one of its :data:`MESH_ALIASES`)."""
    for f in folders:
        if f is None:
            continue
        for n in (name,) + MESH_ALIASES.get(name, ()):
            p = Path(f) / n
            if p.is_file():
                return p
    return None


def tibia_mesh_vertices(model: Model, side: str, folders: Sequence[Optional[os.PathLike]]):
    """{"tibia": (V, F, path), "fibula": (V, F, path)} of the tibia body's meshes found in ``folders``."""
    tibia = "tibia" + side_suffix(side)
    out = {}
    for g in model.bodies[tibia].geometry:
        p = find_mesh_file(g.mesh_file, folders)
        if p is None or p.suffix.lower() != ".vtp":
            continue
        v, f = read_vtp(p)
        v = np.asarray(v, float) * np.asarray(g.scale_factors, float)
        kind = "fibula" if "fibula" in g.mesh_file.lower() else ("tibia" if "tibia" in g.mesh_file.lower() else g.name)
        out[kind] = (v, np.asarray(f), p)
    return out


# --------------------------------------------------------------- measuring
def torsion_angle(knee_lateral, knee_medial, ankle_lateral, ankle_medial, side: str) -> float:
    """Torsion angle (deg): malleolus line relative to knee line in the shank's transverse plane.

    Points in any common frame. External torsion is negative on both sides.
    """
    side = normalize_side(side)
    kl, km, al, am = (np.asarray(x, float) for x in (knee_lateral, knee_medial, ankle_lateral, ankle_medial))
    up = 0.5 * (kl + km) - 0.5 * (al + am)
    n = np.linalg.norm(up)
    if not n > 0:
        raise FootmsInputError("knee and malleolus markers coincide: no shank axis")
    up /= n
    axis = up if side == "right" else -up
    k = kl - km
    m = al - am
    k = k - (k @ up) * up
    m = m - (m @ up) * up
    return float(np.degrees(math.atan2(float(np.cross(k, m) @ axis), float(k @ m))))


def virtual_torsion_markers(model: Model, side: str, method: str = "joint-axes",
                            mesh_folders: Sequence[Optional[os.PathLike]] = (),
                            knee_width: float = KNEE_WIDTH, ankle_width: float = ANKLE_WIDTH) -> dict:
    """Virtual knee epicondyle and malleolus markers on ``model`` (tibia frame, m).

    Returns {"knee_lateral", "knee_medial", "ankle_lateral", "ankle_medial": point,
    "method": text, "tibia": body name}. See the module doc for the methods.
    """
    side = normalize_side(side)
    ax = tibia_axes(model, side)
    s = 1.0 if ax.knee_axis @ ax.lateral > 0 else -1.0
    out = {
        "knee_lateral": ax.knee_centre + 0.5 * knee_width * s * ax.knee_axis,
        "knee_medial": ax.knee_centre - 0.5 * knee_width * s * ax.knee_axis,
        "tibia": ax.tibia,
    }
    if method == "joint-axes":
        s = 1.0 if ax.ankle_axis @ ax.lateral > 0 else -1.0
        out["ankle_lateral"] = ax.ankle_centre + 0.5 * ankle_width * s * ax.ankle_axis
        out["ankle_medial"] = ax.ankle_centre - 0.5 * ankle_width * s * ax.ankle_axis
        out["method"] = (f"joint-axes: knee epicondyles = ends of the {ax.knee_joint} flexion axis "
                         f"(+-{knee_width / 2:g} m about the knee centre), malleoli = ends of the generic "
                         f"{ax.ankle_joint} (talocrural) axis (+-{ankle_width / 2:g} m about the ankle centre)")
    elif method == "meshes":
        meshes = tibia_mesh_vertices(model, side, mesh_folders)
        if "tibia" not in meshes or "fibula" not in meshes:
            raise FootmsInputError(
                f"torsion offset method 'meshes' needs the tibia and fibula meshes of '{ax.tibia}' "
                f"({', '.join(g.mesh_file for g in model.bodies[ax.tibia].geometry)}); not found in "
                f"{', '.join(str(f) for f in mesh_folders if f) or '(no folder given)'}. Fix: give the "
                "OpenSim Geometry folder or use method 'joint-axes'."
            )
        lm, mm = malleolus_apexes(ax, meshes["tibia"][0], meshes["fibula"][0])
        out["ankle_lateral"], out["ankle_medial"] = lm, mm
        out["method"] = ("meshes: malleoli = distal apexes of the generic fibula and tibia meshes "
                         f"({meshes['fibula'][2].name}, {meshes['tibia'][2].name}); knee epicondyles = ends "
                         f"of the {ax.knee_joint} flexion axis (+-{knee_width / 2:g} m)")
    else:
        raise FootmsInputError(f"torsion offset method '{method}' not known; use joint-axes or meshes")
    return out


def malleolus_apexes(ax: TibiaAxes, tibia_vertices, fibula_vertices) -> tuple[np.ndarray, np.ndarray]:
    """(lateral, medial) malleolus: lowest fibula vertex; lowest tibia vertex medial of its centre.

    ``tibia_vertices`` (n, 3) and ``fibula_vertices`` (k, 3) float, m, in the
    tibia frame of ``ax``; "lowest" is along ``ax.up``. Returns two (3,)
    float points, m, tibia frame.
    """
    fv = np.asarray(fibula_vertices, float)
    tv = np.asarray(tibia_vertices, float)
    lm = fv[np.argmin((fv - ax.ankle_centre) @ ax.up)]
    lat = tv @ ax.lateral
    med = tv[lat <= np.median(lat)]
    mm = med[np.argmin((med - ax.ankle_centre) @ ax.up)]
    return lm.copy(), mm.copy()


def generic_torsion_offset(generic: Model, side: str, method: str = "joint-axes",
                           mesh_folders: Sequence[Optional[os.PathLike]] = (), **widths) -> tuple[float, dict]:
    """(offset in deg, the virtual markers) of the generic model: its tibia counts as 0 deg."""
    vm = virtual_torsion_markers(generic, side, method, mesh_folders, **widths)
    ang = torsion_angle(vm["knee_lateral"], vm["knee_medial"], vm["ankle_lateral"], vm["ankle_medial"], side)
    return ang, vm


@dataclass
class StaticTorsion:
    """Torsion measured on a static trial."""

    angle_deg: float
    markers: dict[str, str]  # role -> marker name used
    positions: dict[str, np.ndarray]  # role -> mean position (m, lab frame)
    frames: int
    tibia_length: float  # knee-marker midpoint to malleolus-marker midpoint (m)
    source: str = ""


def _resolve_names(trial, side: str, names: Optional[Mapping[str, str]]) -> tuple[dict[str, str], list[str]]:
    S = "R" if normalize_side(side) == "right" else "L"
    present = {n.lower(): n for n in trial.marker_names}
    chosen, missing = {}, []
    for role in ROLES:
        if names and names.get(role):
            cands = (names[role],)
        else:
            cands = tuple(c.format(S=S) for c in DEFAULT_MARKER_NAMES[role])
        hit = next((present[c.lower()] for c in cands if c.lower() in present), None)
        if hit is None:
            missing.append(f"{role} (tried {', '.join(cands)})")
        else:
            chosen[role] = hit
    return chosen, missing


def static_torsion(trial, side: str, names: Optional[Mapping[str, str]] = None,
                   time_range: Optional[tuple[float, float]] = None) -> StaticTorsion:
    """Tibial torsion (deg) of the static trial (a :class:`footms.io.trc.MarkerTrial`, m).

    Marker positions are averaged over the frames (of ``time_range``) in which
    each is seen. ``names`` maps roles (knee_lateral, knee_medial,
    ankle_lateral, ankle_medial) to marker names; missing roles use
    :data:`DEFAULT_MARKER_NAMES`.
    """
    src = str(trial.source or "static trial")
    chosen, missing = _resolve_names(trial, side, names)
    if missing:
        raise FootmsInputError(
            f"{src}: the static trial lacks the marker(s) for tibial torsion ({normalize_side(side)} leg):\n  - "
            + "\n  - ".join(missing)
            + f"\nmarkers present: {', '.join(trial.marker_names)}"
            + "\nFix: name them (footms torsion --knee-lateral/--knee-medial/--ankle-lateral/--ankle-medial)."
        )
    sel = np.ones(trial.n_frames, bool)
    if time_range is not None:
        sel = (trial.time >= time_range[0] - 1e-9) & (trial.time <= time_range[1] + 1e-9)
    pos = {}
    for role, name in chosen.items():
        x = trial.marker(name)[sel]
        seen = np.all(np.isfinite(x), axis=1)
        if not seen.any():
            raise FootmsInputError(f"{src}: marker '{name}' ({role}) is never seen in the static trial")
        pos[role] = x[seen].mean(axis=0)
    ang = torsion_angle(pos["knee_lateral"], pos["knee_medial"], pos["ankle_lateral"], pos["ankle_medial"], side)
    length = float(np.linalg.norm(0.5 * (pos["knee_lateral"] + pos["knee_medial"])
                                  - 0.5 * (pos["ankle_lateral"] + pos["ankle_medial"])))
    return StaticTorsion(ang, chosen, pos, int(sel.sum()), length, src)


# ----------------------------------------------------------------- applying
def torsion_fraction(s) -> np.ndarray:
    """Share of the torsion angle at height fraction ``s`` (0 knee, 1 ankle): 0, linear, 1 by thirds.

    ``s`` (...,) float (see :meth:`TibiaAxes.height_fraction`); returns (...,)
    float in [0, 1].
    """
    s = np.asarray(s, float)
    return np.clip(3.0 * s - 1.0, 0.0, 1.0)


@dataclass
class TorsionResult:
    """The rotated model, rotated mesh vertices (tibia frame) and what was done."""

    model: Model
    angle_deg: float
    meshes: dict[str, tuple[np.ndarray, np.ndarray, Path, str]] = field(default_factory=dict)  # kind -> (V, F, src, new file)
    points: list[dict] = field(default_factory=list)
    frames: list[dict] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def _rotate_point(p, ax: TibiaAxes, theta: float) -> tuple[np.ndarray, float]:
    s = float(ax.height_fraction(p))
    phi = theta * float(torsion_fraction(s))
    if phi == 0.0:
        return np.asarray(p, float).copy(), 0.0
    R = axis_rotation(ax.torsion_axis, phi)
    return ax.knee_centre + R @ (np.asarray(p, float) - ax.knee_centre), phi


def apply_tibial_torsion(model: Model, side: str, angle_deg: float, *,
                         mesh_folders: Sequence[Optional[os.PathLike]] = (),
                         mesh_prefix: str = "", axes: Optional[TibiaAxes] = None) -> TorsionResult:
    """A copy of ``model`` with the tibia of ``side`` twisted by ``angle_deg`` (see module doc).

    ``axes`` defaults to :func:`tibia_axes` of ``model``. Meshes of the tibia
    body found in ``mesh_folders`` are rotated vertex by vertex; the model then
    names ``<mesh_prefix><stem>_torsion.vtp`` (write them with
    :func:`footms.io.meshes.write_vtp` from :attr:`TorsionResult.meshes`).
    """
    side = normalize_side(side)
    out = model.copy()
    res = TorsionResult(out, float(angle_deg))
    if angle_deg == 0.0:
        res.notes.append("torsion angle 0: model unchanged")
        return res
    ax = axes or tibia_axes(model, side)
    theta = math.radians(angle_deg)
    tibia = ax.tibia
    for m in out.muscles.values():
        for p in m.path.points:
            if p.body != tibia:
                continue
            new, phi = _rotate_point(p.location, ax, theta)
            if isinstance(p, MovingPathPoint) and phi != 0.0 and any(
                    getattr(p, f"{c}_location") is not None for c in "xyz"):
                res.notes.append(f"{m.name} point {p.name}: a moving path point at a twisted height; its "
                                 "coordinate functions are not rotated")
            p.location = new
            res.points.append({"muscle": m.name, "point": p.name, "height_fraction": float(ax.height_fraction(new)),
                               "angle_deg": math.degrees(phi)})
    for mk in out.markers.values():
        if mk.body == tibia:
            mk.location, phi = _rotate_point(mk.location, ax, theta)
            res.points.append({"muscle": "(marker)", "point": mk.name,
                               "height_fraction": float(ax.height_fraction(mk.location)),
                               "angle_deg": math.degrees(phi)})

    for w in out.wrap_objects.values():  # a wrap surface turns with the bone at its centre's height
        if w.body != tibia:
            continue
        new, phi = _rotate_point(w.translation, ax, theta)
        if phi == 0.0:
            continue
        w.translation = new
        w.xyz_body_rotation = euler_xyz(axis_rotation(ax.torsion_axis, phi) @ matrix_from_euler_xyz(w.xyz_body_rotation))
        res.points.append({"muscle": "(wrap object)", "point": w.name,
                           "height_fraction": float(ax.height_fraction(new)), "angle_deg": math.degrees(phi)})
    for j in out.joints:
        if j.parent_body != tibia:
            continue
        fr = j.parent_frame
        s = float(ax.height_fraction(fr.translation))
        phi = theta * float(torsion_fraction(s))
        if phi == 0.0:
            continue
        R = axis_rotation(ax.torsion_axis, phi)
        fr.translation = ax.knee_centre + R @ (fr.translation - ax.knee_centre)
        fr.orientation = euler_xyz(R @ matrix_from_euler_xyz(fr.orientation))
        res.frames.append({"joint": j.name, "frame": fr.name, "height_fraction": s, "angle_deg": math.degrees(phi)})
    meshes = tibia_mesh_vertices(model, side, mesh_folders)
    body = out.bodies[tibia]
    for g in body.geometry:
        kind = "fibula" if "fibula" in g.mesh_file.lower() else ("tibia" if "tibia" in g.mesh_file.lower() else g.name)
        if kind not in meshes:
            res.notes.append(f"mesh {g.mesh_file} of {tibia} not found in "
                             f"{', '.join(str(f) for f in mesh_folders if f) or '(no folder)'}: not rotated "
                             "(the model still shows the generic mesh)")
            continue
        v, f, src = meshes[kind]
        s = ax.height_fraction(v)
        phi = theta * torsion_fraction(s)
        nv = np.empty_like(v)
        for i in range(len(v)):
            if phi[i] == 0.0:
                nv[i] = v[i]
            else:
                nv[i] = ax.knee_centre + axis_rotation(ax.torsion_axis, phi[i]) @ (v[i] - ax.knee_centre)
        new_name = f"{mesh_prefix}{src.stem}_torsion.vtp"
        nv = nv / np.asarray(g.scale_factors, float)
        res.meshes[kind] = (nv, f, src, new_name)
        g.mesh_file = new_name
    return res


# ----------------------------------------------------------------- subjects
