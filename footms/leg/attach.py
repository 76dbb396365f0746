"""The personalized foot on the generic leg (thesis 2.3.4, 2.5.1), and the .osim export.

:func:`attach_foot` takes a :class:`~footms.foot.build.PersonalizedFoot` and a
generic model (default: the embedded Gait2392; any model with Gait2392's
foot, e.g. Rajagopal2016, whose path wrapping is kept as it is) and returns a
new model in which, on the foot's side:

* Gait2392's ``talus``, ``calcn`` and ``toes`` bodies (and the ankle,
  subtalar and MTP joints) are replaced by the five personalized segments and
  their PinJoints. Body names (ground reaction forces go to these):

  =================  ==========================================================
  ``talus_<s>``      talus (no ground contact)
  ``calcaneus_<s>``  hindfoot: calcaneus (the "hindfoot" partial GRF)
  ``midfoot_<s>``    navicular, cuboid, cuneiforms (the "midfoot" partial GRF)
  ``forefoot_<s>``   metatarsals (the "forefoot" partial GRF)
  ``toes_<s>``       phalanges (the "toes" partial GRF)
  =================  ==========================================================

  Coordinates: ``ankle_angle_<s>`` (joint ``talocrural_<s>``),
  ``subtalar_angle_<s>``, ``chopart_angle_<s>``, ``lisfranc_angle_<s>``,
  ``mtp_angle_<s>``; signs as :mod:`footms.foot.axes`.
* The talocrural joint's parent frame on the tibia sits at the generic
  ankle centre (Gait2392: 0.43 m below the knee centre) with its Z axis the
  personalized talocrural axis; in the neutral pose the foot model frame
  (x anterior, y up from the floor, z right; the foot's own scan-to-model
  alignment) is parallel to the generic talus frame, i.e. to the tibia
  frame, so the foot sits below the tibia as in the scan.
* The foot path points of every muscle (the extrinsic foot muscles of
  Table 2.3) move onto the personal bones (:mod:`footms.leg.muscle_points`:
  landmark named after the path point, else landmark-driven registration),
  each on the segment of its bone.
* Optimal fibre length and tendon slack length of each of these muscles are
  multiplied by (new / generic muscle-tendon length) at the default pose
  (thesis 2.5.1 "pre-scaling"); maximum isometric force is unchanged.
* The Amsterdam Foot Model virtual markers (:mod:`footms.leg.afm_markers`).

:func:`write_attach_outputs` writes ``<id>_attached.osim``,
``muscle_points.csv`` (method per point), ``prescale.csv``, ``markers.csv``,
``attach.yaml`` and ``Geometry/`` (foot meshes in their body frames);
:func:`export_model` writes a model with every mesh file it can find. The
stages that run them for a subject are :mod:`footms.pipeline.stages.attach`
and :mod:`footms.pipeline.stages.export`.
"""
from __future__ import annotations

import shutil
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Optional, Sequence

import numpy as np
import pandas as pd
import yaml

from footms.foot.build import PersonalizedFoot, euler_xyz, matrix_from_euler_xyz, rotation_with_z, to_model
from footms.foot.propose import propose_landmarks
from footms.foot.segments import SEGMENT_ORDER, side_suffix
from footms.io.atomic import atomic_write_stream, atomic_write_text
from footms.io.errors import FootmsInputError
from footms.engine.numeric import muscle_lengths
from footms.model import Model, OffsetFrame
from footms.leg.afm_markers import PlacedMarker, foot_afm_markers, shank_afm_markers
from footms.leg.muscle_points import (EXTRINSIC_FOOT_MUSCLES, GENERIC_FOOT_BODIES, PlacedPoint, default_frames,
                                      place_foot_muscle_points)
from footms.data import resolve_model
from footms.foot.report import write_body_meshes
from footms.io.meshes import write_vtp
from footms.io.osim import read_osim, write_osim
from footms.leg.afm_markers import FOOT
from footms.leg.torsion import find_mesh_file
from footms.model import Marker

__all__ = [
    "AttachResult",
    "attach_foot",
    "splice_foot",
    "talocrural_parent",
    "write_attach_outputs",
    "attach_summary",
    "load_generic",
    "default_mesh_folders",
    "export_model",
    "FOOT_BODIES",
    "GRF_BODIES",
    "proposed_afm_markers",
    "foot_muscles",
    "check_generic_foot",
    "prescale_table",
]

#: the bodies of the personalized foot (+ side suffix)
FOOT_BODIES = tuple(SEGMENT_ORDER)
#: partial ground reaction force (Appendix C) -> body stem
GRF_BODIES = {"hindfoot": "calcaneus", "midfoot": "midfoot", "forefoot": "forefoot", "toes": "toes"}


@dataclass
class AttachResult:
    """The attached model and how every part of it was made."""

    model: Model
    foot: PersonalizedFoot
    points: list[PlacedPoint]
    prescale: pd.DataFrame
    markers: list[PlacedMarker]
    notes: list[str] = field(default_factory=list)
    generic_name: str = ""

    def points_table(self) -> pd.DataFrame:
        """muscle_points.csv: one row per placed foot path point (how and where, m)."""
        return pd.DataFrame([p.row() for p in self.points])

    def markers_table(self) -> pd.DataFrame:
        """markers.csv: one row per AFM virtual marker (body frame, m)."""
        return pd.DataFrame([m.row() for m in self.markers],
                            columns=["marker", "afm", "body", "x", "y", "z", "source"])


# ------------------------------------------------------------------ helpers
def foot_muscles(model: Model, side: str) -> list[str]:
    """The extrinsic foot muscles of ``side`` in an attached (or generic) model.

    Those with a path point on a foot body (the five personalized segments,
    or a generic talus/calcn/toes): Gait2392's Table 2.3 muscles first in that
    order, then any other (another generic leg's names, e.g. Rajagopal2016's
    ``tibant_r``) in model order.
    """
    sfx = side_suffix(side)
    bodies = {b + sfx for b in FOOT_BODIES} | {b + sfx for b in GENERIC_FOOT_BODIES}
    on_foot = [m.name for m in model.muscles.values() if any(p.body in bodies for p in m.path.points)]
    table = [m + sfx for m in EXTRINSIC_FOOT_MUSCLES if m + sfx in on_foot]
    return table + [m for m in on_foot if m not in table]


def load_generic(generic=None) -> Model:
    """A generic model: a Model as it is, a path, an embedded name, or None (embedded gait2392)."""
    if isinstance(generic, Model):
        return generic

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return read_osim(resolve_model(None if generic is None else str(generic)))


def default_mesh_folders(subject=None, generic: Optional[Model] = None, extra=()) -> list[Path]:
    """Where generic mesh files are looked for: ``extra``, the subject's phalanx_template folder
    (the opensim-models Geometry folder), the generic model's folder and its Geometry/."""
    out: list[Path] = [Path(e) for e in extra if e]
    if subject is not None and getattr(subject, "phalanx_template", None):
        out.append(Path(subject.phalanx_template))
    if generic is not None and generic.source:
        src = Path(generic.source).parent
        out += [src / "Geometry", src]
    seen, res = set(), []
    for p in out:
        if str(p) not in seen and p.is_dir():
            seen.add(str(p))
            res.append(p)
    return res


# ------------------------------------------------------------------- attach
def check_generic_foot(gen: Model, sfx: str) -> tuple[str, set[str]]:
    """The shank body above the generic talus and the generic foot bodies a personal foot replaces.

    Returns ``(tibia, {talus<s>, calcn<s>, toes<s>})``. Raises FootmsInputError when the generic model
    has no joint above the talus, its talus hangs from a foot body, or joints or wrap objects hang
    from the bodies to be replaced.
    """
    old = {b + sfx for b in GENERIC_FOOT_BODIES}
    try:
        ankle = gen.joint_of_child("talus" + sfx)
    except Exception as exc:
        raise FootmsInputError(f"generic model '{gen.name}': no joint above talus{sfx} ({exc})") from None
    tibia = ankle.parent_body
    if tibia in old:
        raise FootmsInputError(f"generic model '{gen.name}': talus{sfx} hangs from {tibia}, not from a shank")
    hanging = [j.name for j in gen.joints if j.parent_body in old and j.child_body not in old]
    if hanging:
        raise FootmsInputError(
            f"generic model '{gen.name}': joint(s) {', '.join(hanging)} hang from the foot bodies that the "
            "personalized foot replaces; footms cannot re-attach them. Fix: remove them from the generic model.")
    on_foot = [f"{w.name} ({w.type} on {w.body})" for w in gen.wrap_objects.values() if w.body in old]
    if on_foot:
        raise FootmsInputError(
            f"generic model '{gen.name}': wrap object(s) {', '.join(on_foot)} sit on the foot bodies that the "
            "personalized foot replaces; footms cannot place them on the personal bones. Fix: remove them (and "
            "the PathWraps over them) from the generic model.")
    return tibia, old


def attach_foot(foot: PersonalizedFoot, generic=None, *, proposals: Optional[Mapping[str, np.ndarray]] = None,
                mesh_folders: Sequence = (), registration: str = "similarity", prescale: bool = True,
                markers: bool = True, marker_prefix: Optional[str] = None, name: Optional[str] = None,
                source: str = "", **placement) -> AttachResult:
    """The generic model with ``foot`` in place of its talus/calcn/toes (see module doc).

    ``proposals`` (scan frame, ``afm_<ABBR>`` names) supply AFM foot markers
    the landmark file lacks; ``mesh_folders`` are searched for the generic
    tibia/fibula meshes (AFM shank markers). ``placement`` goes to
    :func:`footms.leg.muscle_points.place_foot_muscle_points`
    (``max_bone_distance``, ``max_registration_residual``, ``template``).
    """
    gen = load_generic(generic)
    sfx = foot.suffix
    notes: list[str] = []
    tibia, old = check_generic_foot(gen, sfx)

    points = place_foot_muscle_points(foot, gen, registration=registration, source=source, **placement)
    ins = sorted(k for k in foot.landmarks_scan if k.startswith("ins_"))
    if ins:
        notes.append(f"landmarks {', '.join(ins)} are not used for path points (the points stay where Gait2392 "
                     "has them on the bone); name a landmark <muscle>_<r|l>-P<k> to place that point")
    fm = to_model(foot, root="talocrural")

    tc = foot.joints["talocrural"]

    model = gen.copy()
    model.name = name or f"{gen.name}_{foot.subject_id}_foot{sfx}"
    model.credits = (gen.credits + "\n" if gen.credits else "") + (
        f"Personalized five-segment {foot.side} foot of {foot.subject_id} attached by footms "
        "(van den Heuvel 2023 method).")
    parent = talocrural_parent(gen, tibia, "talus" + sfx, rotation_with_z(tc.axis_model))
    changed, n0 = splice_foot(model, gen, old, fm, "talus" + sfx, tc.joint_name, parent,
                              {(p.muscle, p.point): (p.body, p.location) for p in points})
    notes += n0

    placed_markers: list[PlacedMarker] = []
    if markers:
        fmk, n1 = foot_afm_markers(foot, proposals, marker_prefix)
        smk, n2 = shank_afm_markers(model, foot, mesh_folders=mesh_folders, prefix=marker_prefix)
        notes += n1 + n2

        for pm in smk + fmk:
            if pm.name in model.markers:
                notes.append(f"marker {pm.name} replaced the generic marker of that name")
            model.markers[pm.name] = Marker(pm.name, pm.body, pm.location.copy())
            placed_markers.append(pm)

    model.validate()
    table = prescale_table(gen, model, changed, prescale)
    if prescale:
        for _, r in table.iterrows():
            m = model.muscles[r["muscle"]]
            m.optimal_fiber_length = float(r["optimal_fiber_length_new"])
            m.tendon_slack_length = float(r["tendon_slack_length_new"])
    else:
        notes.append(f"pre-scaling off: optimal fibre and tendon slack lengths are {gen.name}'s")
    return AttachResult(model, foot, points, table, placed_markers, notes + list(foot.notes), gen.name)


def prescale_table(gen: Model, new: Model, muscles: Sequence[str], apply: bool) -> pd.DataFrame:
    """Pre-scaling of ``muscles``: generic and new muscle-tendon length (m) at the default pose, their ratio,
    and the optimal fibre / tendon slack lengths (m) scaled by it when ``apply``."""
    if not muscles:
        return pd.DataFrame(columns=["muscle"])
    L0 = muscle_lengths(gen, muscles)
    L1 = muscle_lengths(new, muscles)
    rows = []
    for m, l0, l1 in zip(muscles, L0, L1):
        g = gen.muscles[m]
        r = float(l1 / l0) if apply else 1.0
        rows.append({
            "muscle": m, "length_generic_m": float(l0), "length_new_m": float(l1), "ratio": float(l1 / l0),
            "optimal_fiber_length_generic": g.optimal_fiber_length, "optimal_fiber_length_new": g.optimal_fiber_length * r,
            "tendon_slack_length_generic": g.tendon_slack_length, "tendon_slack_length_new": g.tendon_slack_length * r,
            "max_isometric_force": g.max_isometric_force,
        })
    return pd.DataFrame(rows)


# ----------------------------------------------------------------- subjects
def proposed_afm_markers(subject, foot: PersonalizedFoot, notes: list[str]) -> Optional[dict]:
    """AFM foot marker proposals on a subject's bone meshes (``{afm_<ABBR>: (3,) scan point, m}``),
    or None when the landmark file names every AFM foot marker; a failure becomes a note."""
    if all(f"afm_{a}" in foot.landmarks_scan for a in FOOT):
        return None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ps = propose_landmarks(subject.load_bones(), foot.side, morphological=False)
        return {k: np.asarray(v, float) for k, v in ps.positions(["afm_marker"]).items()}
    except Exception as exc:
        notes.append(f"AFM marker proposals failed ({type(exc).__name__}: {exc})")
        return None


def _csv(df: pd.DataFrame) -> str:
    return df.to_csv(index=False, float_format="%.9g", lineterminator="\n")


def write_attach_outputs(res: AttachResult, out_dir, meshes: bool = True) -> dict[str, Path]:
    """Write the attached model and its tables (see module doc); returns {kind: path}."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    foot = res.foot
    files = {"model": write_osim(res.model, out / f"{foot.subject_id}_attached.osim")}
    files["muscle_points"] = atomic_write_text(out / "muscle_points.csv", _csv(res.points_table()))
    files["prescale"] = atomic_write_text(out / "prescale.csv", _csv(res.prescale))
    files["markers"] = atomic_write_text(out / "markers.csv", _csv(res.markers_table()))
    if meshes:
        (out / "Geometry").mkdir(exist_ok=True)
        write_body_meshes(foot, out / "Geometry")
        files["geometry"] = out / "Geometry"
    files["summary"] = atomic_write_text(out / "attach.yaml", "# footms attach (SI units)\n" + yaml.safe_dump(
        attach_summary(res), sort_keys=False, default_flow_style=None, width=120))
    return files


def attach_summary(res: AttachResult) -> dict:
    """attach.yaml: the bodies, coordinates, talocrural frame, placement methods and notes (SI)."""
    foot, model = res.foot, res.model
    sfx = foot.suffix
    tc = model.joint(foot.joints["talocrural"].joint_name)
    methods = {}
    for p in res.points:
        methods.setdefault(p.method, 0)
        methods[p.method] += 1
    return {
        "subject": foot.subject_id,
        "side": foot.side,
        "generic_model": res.generic_name,
        "model": model.name,
        "bodies": [s + sfx for s in FOOT_BODIES],
        "ground_reaction_force_bodies": {k: v + sfx for k, v in GRF_BODIES.items()},
        "coordinates": [foot.joints[j].coordinate for j in foot.joints],
        "talocrural_parent_frame": {
            "body": tc.parent_frame.parent,
            "translation": [float(x) for x in tc.parent_frame.translation],
            "orientation_xyz_rad": [float(x) for x in tc.parent_frame.orientation],
            "z_axis_in_tibia": [float(x) for x in matrix_from_euler_xyz(tc.parent_frame.orientation)[:, 2]],
        },
        "muscle_points": methods,
        "prescale_ratio": {r["muscle"]: float(r["ratio"]) for _, r in res.prescale.iterrows()},
        "markers": {m.name: m.source for m in res.markers},
        "notes": list(res.notes),
    }


# ------------------------------------------------------------------- export
def export_model(model: Model, out_path, mesh_sources: Mapping[str, object] = None,
                 mesh_folders: Sequence = ()) -> dict:
    """Write ``model`` and a ``Geometry/`` folder next to it with every mesh it names that can be found.

    ``mesh_sources`` maps mesh file names to (vertices, faces) arrays or to
    files; other names are looked up in ``mesh_folders``. Returns
    {"model": path, "meshes": [...], "missing": [...]}.
    """
    out_path = Path(out_path)
    geo = out_path.parent / "Geometry"
    geo.mkdir(parents=True, exist_ok=True)
    sources = dict(mesh_sources or {})
    written, missing = [], []
    names = [g.mesh_file for b in model.bodies.values() for g in b.geometry]
    names += [g.mesh_file for g in model.ground_geometry]
    for n in dict.fromkeys(names):
        dest = geo / n
        src = sources.get(n)
        if src is None:
            src = find_mesh_file(n, mesh_folders)
        if src is None:
            missing.append(n)
            continue
        if isinstance(src, (str, Path)):
            with open(src, "rb") as fh_in:
                atomic_write_stream(dest, lambda fh, fin=fh_in: shutil.copyfileobj(fin, fh))
        else:
            v, f = src
            write_vtp(dest, v, f)
        written.append(dest)
    return {"model": write_osim(model, out_path), "meshes": written, "missing": missing}


def splice_foot(model: Model, generic: Model, old, foot: Model, talus: str, talocrural: str,
                parent: OffsetFrame, points: Mapping[tuple[str, str], tuple[str, np.ndarray]]
                ) -> tuple[list[str], list[str]]:
    """Put a personal foot's bodies and joints where a generic leg's foot bodies were (in place).

    Parameters
    ----------
    model : Model
        A copy of ``generic``, changed in place: the bodies in ``old`` go, ``foot``'s bodies stand
        where the generic ``talus`` was (body order kept), ``foot``'s joints replace the joints of
        the ``old`` bodies, and ``foot``'s joint ``talocrural`` hangs from ``parent``; ``foot``'s
        constraints are added to the model's.
    generic : Model
        The generic leg (its body order).
    old : collection of str
        The generic foot bodies replaced (talus, calcn, toes of one side).
    foot : Model
        The personal foot as a model (its root joint named ``talocrural``).
    talus, talocrural : str
        The generic talus body's name; the name of ``foot``'s joint that hangs from the tibia.
    parent : OffsetFrame
        ``talocrural``'s new parent frame on the tibia (translation m, orientation rad).
    points : mapping (muscle, path point) -> (body, (3,) float location, m, in that body)
        Where each muscle path point on an ``old`` body goes.

    Returns
    -------
    changed : list of str
        The muscles with a point moved.
    notes : list of str
        What was dropped: the generic markers on the replaced bodies, uninterpreted components
        that refer to them.
    """
    bodies = {}
    for b in generic.bodies:
        if b == talus:
            bodies.update(foot.bodies)
        elif b not in old:
            bodies[b] = model.bodies[b]
    model.bodies = bodies
    joints = []
    for j in model.joints:
        if j.child_body in old:
            if j.child_body == talus:
                for nj in foot.joints:
                    if nj.name == talocrural:
                        nj.parent_frame = parent
                    joints.append(nj)
            continue
        joints.append(j)
    model.joints = joints
    model.constraints = list(model.constraints) + list(foot.constraints)
    changed, notes = [], []
    for m in model.muscles.values():
        hit = False
        for pp in m.path.points:
            if pp.body in old:
                pp.body, loc = points[(m.name, pp.name)]
                pp.location = np.asarray(loc, float).copy()
                hit = True
        if hit:
            changed.append(m.name)
    gone = [mk for mk in model.markers.values() if mk.body in old]
    for mk in gone:
        del model.markers[mk.name]
    if gone:
        notes.append("generic marker(s) on the replaced bodies dropped: " + ", ".join(mk.name for mk in gone))
    for key, items in list(model.other_xml.items()):
        keep = []
        for x in items:
            if any(f"/bodyset/{b}<" in x or f"/bodyset/{b}/" in x or f">{b}<" in x for b in old):
                notes.append(f"{key} component dropped (it refers to a replaced foot body): {x[:80]}...")
            else:
                keep.append(x)
        model.other_xml[key] = keep
    return changed, notes


def talocrural_parent(generic: Model, tibia: str, talus: str, joint_rotation: np.ndarray) -> OffsetFrame:
    """The talocrural joint's parent frame on the tibia for a foot put where the generic talus is.

    In the neutral pose the personal foot's model frame is the generic talus frame (both in the
    tibia at the generic model's default pose).

    Parameters
    ----------
    generic : Model
        The generic leg.
    tibia, talus : str
        Its tibia and talus bodies (one side).
    joint_rotation : (3, 3) float
        The talocrural joint frame's axes (columns) in the foot's model frame.

    Returns
    -------
    OffsetFrame
        ``<tibia>_offset`` on ``tibia``: translation (m) and body-fixed XYZ orientation (rad) in the
        tibia frame.
    """
    frames = default_frames(generic, [tibia, talus])
    Rt, pt = frames[tibia]
    Ra, pa = frames[talus]
    return OffsetFrame(f"{tibia}_offset", tibia, translation=Rt.T @ (pa - pt),
                       orientation=euler_xyz(Rt.T @ Ra @ joint_rotation))
