"""Template scaling of the 26-bone foot by a thin-plate-spline RBF (seed 000, "Scaling").

The seed builds one template foot from CT and scales it to each subject with a
radial basis function (thin plate spline) fitted so that 16 landmarks on the
template's surface scan map onto the same 16 landmarks on the subject's scan;
every point in the volume is moved by that non-affine map. Here:

* :func:`fit_warp`: the map ``x -> f(x)`` (m, scan frames) from matched source and
  target landmarks, :class:`scipy.interpolate.RBFInterpolator` with the
  ``thin_plate_spline`` kernel (``r^2 log r``), no smoothing and a degree-1
  polynomial: it interpolates the landmarks exactly, reproduces any affine map
  exactly (so identical landmark sets give the identity) and is the smoothest
  such map (minimal bending energy);
* :meth:`ThinPlateWarp.points` moves points (meshes, joint centres, muscle
  points, landmarks); :meth:`ThinPlateWarp.directions` moves directions
  attached to points (joint axes) by the map's Jacobian there (central
  differences), renormalised;
* :func:`mirror_z`: a right template as a left one (z -> -z, faces re-wound);
  landmarks and points mirrored alike;
* :func:`warp_inputs`: a template's bone meshes and landmarks (Table 2.2) warped
  to a subject; :func:`template_joint_fits`: the template's joint centres and
  frames under the warp (centres mapped, frame axes mapped by the Jacobian and
  re-orthogonalised as :func:`footms.foot.gm26.joints.joint_frame` does);
* :func:`scale_template`: the subject's gm26 foot: :func:`~footms.foot.gm26.build.build_gm26`
  on the warped bones and landmarks with the warped template joints (not refitted:
  as the seed, the template's CT-defined joints are scaled; masses, inertias,
  rhythm points and contact ellipsoids come from the warped meshes; the
  talocrural and subtalar axes from the warped landmarks);
* :func:`subject_gm26`: a subject's gm26 foot, from its own bones
  (:func:`~footms.foot.gm26.build.build_subject_gm26`) or, when subject.yaml has
  ``foot: {model: gm26, template: <template subject folder>, template_landmarks: <file>}``, by
  template scaling: the template subject's gm26 foot (its CT bones and Table 2.2 landmarks; mirrored
  when its side differs) warped by the thin-plate spline that maps ``template_landmarks`` (the surface
  landmarks on the template's scan, template scan frame) onto the subject's landmark file (the same
  names on the subject's surface scan).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np
import scipy.interpolate
import trimesh

from footms.foot.axis_choice import landmarks_for_axes
from footms.foot.gm26.build import build_gm26, build_subject_gm26, gm26_options
from footms.io.landmarks import read_landmarks
from footms.foot.gm26.joints import JointFit, joint_frame
from footms.foot.meshgeom import unit
from footms.io.errors import FootmsInputError

__all__ = ["MIN_LANDMARKS", "ThinPlateWarp", "fit_warp", "mirror_z", "mirror_points", "warp_inputs",
           "template_joint_fits", "scale_template", "subject_gm26"]

#: fewest landmarks for a 3-D thin-plate spline with its affine part (the seed uses 16)
MIN_LANDMARKS = 5


@dataclass
class ThinPlateWarp:
    """A thin-plate-spline map between two scan frames (m).

    Attributes
    ----------
    names : list of str
        The landmarks it was fitted to.
    source, target : (n, 3) float, m
        Their positions on the template and on the subject.
    """

    names: list
    source: np.ndarray
    target: np.ndarray
    _rbf: scipy.interpolate.RBFInterpolator

    def points(self, p) -> np.ndarray:
        """Mapped points: (3,) or (n, 3) float, m (same shape as ``p``)."""
        a = np.asarray(p, float)
        return self._rbf(a.reshape(-1, 3)).reshape(a.shape)

    def jacobian(self, p, h: float = 1e-5) -> np.ndarray:
        """(n, 3, 3) d f / d x at the points ``p`` (n, 3), central differences with step ``h`` (m)."""
        a = np.asarray(p, float).reshape(-1, 3)
        J = np.zeros((len(a), 3, 3))
        for k in range(3):
            e = np.zeros(3)
            e[k] = h
            J[:, :, k] = (self._rbf(a + e) - self._rbf(a - e)) / (2.0 * h)
        return J

    def directions(self, at, v) -> np.ndarray:
        """Unit directions ``v`` (n, 3) attached at points ``at`` (n, 3), mapped by the Jacobian there.

        ``at`` m, in the source scan frame; returns unit directions of the shape
        of ``v`` in the target scan frame.
        """
        a = np.asarray(at, float).reshape(-1, 3)
        d = np.asarray(v, float).reshape(-1, 3)
        out = np.einsum("nij,nj->ni", self.jacobian(a), d)
        return np.array([unit(x) for x in out]).reshape(np.shape(v))

    def mesh(self, m: trimesh.Trimesh) -> trimesh.Trimesh:
        """A copy of ``m`` with its vertices mapped (faces kept)."""
        out = trimesh.Trimesh(self.points(np.asarray(m.vertices)), np.asarray(m.faces), process=False)
        out.metadata.update(m.metadata)
        return out


def fit_warp(source: Mapping[str, object], target: Mapping[str, object], what: str = "template scaling"
             ) -> ThinPlateWarp:
    """The thin-plate-spline map taking the ``source`` landmarks onto the ``target`` ones (matched by name).

    Parameters
    ----------
    source, target : mapping name -> (3,) float, m
        The same landmark names on the template and on the subject (extra names on either side are
        not used).
    what : str
        Named in error messages.

    Raises
    ------
    FootmsInputError
        Fewer than :data:`MIN_LANDMARKS` common landmarks, or (near-)coplanar ones (the affine part is
        then undetermined), or a landmark given twice at different places.
    """
    names = [n for n in source if n in target]
    missing = sorted(set(source) ^ set(target))
    if len(names) < MIN_LANDMARKS:
        raise FootmsInputError(f"{what}: {len(names)} landmark(s) on both the template and the subject, "
                               f"{MIN_LANDMARKS} or more needed (the seed uses 16)"
                               + (f"; only on one side: {', '.join(missing)}" if missing else ""))
    S = np.array([np.asarray(source[n], float).reshape(3) for n in names])
    T = np.array([np.asarray(target[n], float).reshape(3) for n in names])
    if not (np.isfinite(S).all() and np.isfinite(T).all()):
        raise FootmsInputError(f"{what}: landmark coordinates must be finite")
    for X, side in ((S, "template"), (T, "subject")):
        sv = np.linalg.svd(X - X.mean(0), compute_uv=False)
        if sv[2] < 1e-3 * sv[0]:
            raise FootmsInputError(f"{what}: the {side} landmarks are (nearly) coplanar; spread them over the "
                                   "foot and ankle in all three directions")
        d = np.linalg.norm(X[:, None] - X[None], axis=2) + np.eye(len(X))
        if d.min() < 1e-6:
            i, j = np.unravel_index(int(np.argmin(d)), d.shape)
            raise FootmsInputError(f"{what}: {side} landmarks {names[i]} and {names[j]} coincide")
    rbf = scipy.interpolate.RBFInterpolator(S, T, kernel="thin_plate_spline", smoothing=0.0, degree=1)
    return ThinPlateWarp(names, S, T, rbf)


def mirror_points(p) -> np.ndarray:
    """Points (or directions) with z negated (a right foot as a left one).

    ``p`` (..., 3) float, any unit and frame (as :func:`mirror_z`); returns
    (..., 3) float in the same unit and frame.
    """
    return np.asarray(p, float) * np.array([1.0, 1.0, -1.0])


def mirror_z(m: trimesh.Trimesh) -> trimesh.Trimesh:
    """A mirrored copy (z -> -z) of a mesh, faces re-wound so that normals still point outwards."""
    out = m.copy()
    out.apply_transform(np.diag([1.0, 1.0, -1.0, 1.0]))
    return out


def warp_inputs(bones: Mapping[str, object], landmarks: Mapping[str, object], warp: ThinPlateWarp
                ) -> tuple[dict, dict]:
    """``(bones, landmarks)`` of a template, warped: every mesh (a mesh or a list of meshes per key) and
    every landmark point mapped by ``warp``; the inputs of :func:`~footms.foot.gm26.build.build_gm26`."""
    out_b: dict = {}
    for k, v in bones.items():
        if isinstance(v, trimesh.Trimesh):
            out_b[k] = warp.mesh(v)
        else:
            out_b[k] = [warp.mesh(m) for m in v]
    out_l = {k: warp.points(np.asarray(v, float)) for k, v in landmarks.items()}
    return out_b, out_l


def template_joint_fits(foot, warp: ThinPlateWarp) -> dict[str, JointFit]:
    """The joints of a built template foot (every one below the subtalar joint) under ``warp``, as
    :class:`~footms.foot.gm26.joints.JointFit`\\ s in the subject's scan frame."""
    fr = foot.frame
    out = {}
    for name, j in foot.joints.items():
        if name in ("talocrural", "subtalar"):
            continue
        c = fr.point_to_scan(j.centre_model)
        F = fr.rotation.T @ j.frame_model  # columns X (distal), Y, Z = -flexion axis; template scan frame
        x, z = warp.directions(np.vstack([c, c]), np.vstack([F[:, 0], F[:, 2]]))
        frame = joint_frame(x, -z)
        out[name] = JointFit(name, j.parent_body[:-2], j.child_body[:-2], j.type, warp.points(c), -frame[:, 2], frame,
                             f"template joint under the thin-plate-spline warp ({len(warp.names)} landmarks); "
                             f"template: {j.method}", {"template_centre_scan": c})
    return out


def scale_template(template, bones: Mapping[str, object], landmarks: Mapping[str, object], warp: ThinPlateWarp,
                   body_mass: float, *, subject_id: str = "sub-XX", options=None):
    """A subject's gm26 foot from a built template foot and its scan-frame inputs (see the module doc).

    Parameters
    ----------
    template : Gm26Foot
        Built from ``bones`` and ``landmarks`` (the template's CT).
    bones, landmarks : mapping
        The template's inputs of :func:`~footms.foot.gm26.build.build_gm26` (scan frame, m).
    warp : ThinPlateWarp
        Template surface landmarks -> subject surface landmarks (:func:`fit_warp`); for a left
        subject and a right template, fit it on the mirrored template (:func:`mirror_z`,
        :func:`mirror_points`) and give the mirrored template here.
    body_mass : float, kg
    """
    wb, wl = warp_inputs(bones, landmarks, warp)
    return build_gm26(wb, wl, template.side, body_mass, subject_id=subject_id, options=options,
                      source="template scaling", joint_fits=template_joint_fits(template, warp))


def subject_gm26(subject, options=None, template_subject=None):
    """The gm26 foot of a :class:`footms.subject.Subject`: built from its bones, or by template scaling
    (see the module doc) when subject.yaml names ``foot.template``.

    ``template_subject``: that template subject, loaded (:func:`footms.subject.load_subject` of
    ``subject.gm26_template``; the caller reads it: this layer does no subject-folder I/O).

    Raises FootmsInputError naming subject.yaml for landmark sets that cannot define the warp (fewer
    than :data:`MIN_LANDMARKS` shared names, degenerate or repeated points).
    """
    if subject.gm26_template is None:
        return build_subject_gm26(subject, options)
    if template_subject is None:
        raise ValueError(f"{subject.yaml_path}: foot.template {subject.gm26_template}: pass the loaded template "
                         "subject")
    tpl_sub = template_subject
    opt = options or gm26_options(subject)
    bones = tpl_sub.load_bones()
    lm = tpl_sub.load_landmarks()
    if tpl_sub.axes is not None:
        lm = landmarks_for_axes(lm, tpl_sub.axes)
    surf = read_landmarks(subject.template_landmarks_path, tpl_sub.landmark_units or tpl_sub.mesh_units)
    if tpl_sub.side != subject.side:
        bones = {k: [mirror_z(m) for m in v] for k, v in bones.items()}
        lm = {k: mirror_points(p) for k, p in lm.items()}
        surf = {k: mirror_points(p) for k, p in surf.items()}
    target = subject.load_landmarks()
    where = f"{subject.yaml_path}: foot.template_landmarks ({subject.template_landmarks_path.name}) and the landmark file"
    try:
        warp = fit_warp(surf, target, where)
        template = build_gm26(bones, lm, subject.side, tpl_sub.body_mass or subject.body_mass,
                              subject_id=tpl_sub.id, options=opt, source=str(tpl_sub.yaml_path))
        foot = scale_template(template, bones, lm, warp, subject.body_mass, subject_id=subject.id, options=opt)
    except FootmsInputError as exc:
        raise FootmsInputError(f"{subject.yaml_path}: {exc}") from None
    foot.notes.append(f"template scaling: {tpl_sub.id}'s gm26 foot ({tpl_sub.side}"
                      + (", mirrored" if tpl_sub.side != subject.side else "")
                      + f") warped by a thin-plate spline on {len(warp.names)} surface landmarks")
    return foot
