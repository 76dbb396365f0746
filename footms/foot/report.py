"""Outputs of ``footms build-foot``: parameters, report table, figure, body meshes, model.

Files written under the output folder (each atomically: temp file + rename):

* ``foot.yaml``: every parameter of :class:`~footms.foot.build.PersonalizedFoot`
  (SI units, radians);
* ``foot_report.csv``: one row per quantity: ``item,name,quantity,frame,unit,x,y,z``
  (JRC and axis in the scan and model frames, axis plane angles in degrees,
  segment mass, COM in the body frame, inertia moments and products about the
  COM in the body frame);
* ``foot.png``: the bones with the body frames and joint axes in three views
  (sagittal from the right, transverse from above, frontal from the front);
* ``Geometry/<id>_<bone>_<r|l>.vtp``: each bone mesh in its body frame;
* ``foot.osim``: the foot alone (ground -> talus weld), when
  ``footms.io.osim.write_osim`` is available.
"""
from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np
import yaml

from footms.io.atomic import atomic_write_stream, atomic_write_text
from footms.io.meshes import write_vtp
from footms.io.osim import write_osim
from footms.plots.figures import lay_out, png_options
from footms.foot.build import PersonalizedFoot, to_model
from footms.util.paths import relativize

__all__ = [
    "report_rows",
    "write_report_csv",
    "write_foot_yaml",
    "plot_foot",
    "write_body_meshes",
    "write_foot_outputs",
    "REPORT_COLUMNS",
]

REPORT_COLUMNS = ["item", "name", "quantity", "frame", "unit", "x", "y", "z"]


def report_rows(foot: PersonalizedFoot) -> list[list]:
    """Rows of foot_report.csv: item, name, quantity, frame, unit, x, y, z (SI)."""
    rows: list[list] = []

    def add(item, name, q, frame, unit, vals):
        vals = list(np.asarray(vals, float).reshape(-1)) + [None] * 3
        rows.append([item, name, q, frame, unit] + [None if v is None else float(v) for v in vals[:3]])

    for j in foot.joints.values():
        add("joint", j.joint_name, "jrc", "scan", "m", j.jrc_scan)
        add("joint", j.joint_name, "jrc", "model", "m", j.jrc_model)
        add("joint", j.joint_name, "axis", "scan", "1", j.axis_scan)
        add("joint", j.joint_name, "axis", "model", "1", j.axis_model)
        pa = j.plane_angles
        add("joint", j.joint_name, "axis_angle_to_transverse_sagittal_frontal_planes", "model", "deg",
            [pa["to_transverse_plane"], pa["to_sagittal_plane"], pa["to_frontal_plane"]])
        pr = j.projection_angles(foot.side)
        add("joint", j.joint_name, "projection_angles_transverse_frontal_sagittal", "model", "deg",
            [pr["transverse"], pr["frontal"], pr["sagittal"]])
    for s in foot.segments.values():
        add("segment", s.body, "mass", "-", "kg", [s.mass])
        add("segment", s.body, "volume", "-", "m^3", [s.volume])
        add("segment", s.body, "com", "body", "m", s.com_body)
        add("segment", s.body, "com", "model", "m", s.com_model)
        add("segment", s.body, "inertia_Ixx_Iyy_Izz", "body", "kg m^2", s.inertia[:3])
        add("segment", s.body, "inertia_Ixy_Ixz_Iyz", "body", "kg m^2", s.inertia[3:])
        add("segment", s.body, "origin", "model", "m", s.origin_model)
    return rows


def write_report_csv(foot: PersonalizedFoot, path) -> Path:
    """Write foot_report.csv (JRCs, axes, masses, COMs, inertias; SI) atomically."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(REPORT_COLUMNS)
    for r in report_rows(foot):
        w.writerow(["" if v is None else (f"{v:.9g}" if isinstance(v, float) else v) for v in r])
    path = Path(path)
    atomic_write_text(path, buf.getvalue(), make_folder=True)
    return path


def write_foot_yaml(foot: PersonalizedFoot, path, root=None) -> Path:
    """Write foot.yaml (the foot's parameters; SI, angles rad) atomically.

    ``root``: a folder (the cohort) whose paths (the bone ``mesh_files``) are written relative to
    foot.yaml's folder, so a moved cohort writes the same bytes.
    """
    path = Path(path)
    data = foot.to_dict() if root is None else relativize(foot.to_dict(), path.parent, root)
    text = "# footms personalized five-segment foot (SI units; angles in rad)\n" + yaml.safe_dump(
        data, sort_keys=False, default_flow_style=None, width=120)
    atomic_write_text(path, text, make_folder=True)
    return path


def write_body_meshes(foot: PersonalizedFoot, folder) -> list[Path]:
    """Each bone mesh in its body frame as ASCII VTP (file names from ``foot.mesh_file_name``)."""
    folder = Path(folder)
    out = []
    for seg in foot.segments:
        for label, m in foot.body_meshes(seg):
            p = folder / foot.mesh_file_name(seg, label)
            write_vtp(p, m.vertices, m.faces)
            out.append(p)
    return out


_COLORS = {"talus": "#d9b26f", "calcaneus": "#c49a6c", "midfoot": "#7fa7c9", "forefoot": "#8cbf88", "toes": "#d98c8c"}
_VIEWS = (  # (title, horizontal axis, vertical axis, depth axis)
    ("sagittal (from the right)", 0, 1, 2),
    ("transverse (from above)", 0, 2, 1),
    ("frontal (from the front)", 2, 1, 0),
)


def plot_foot(foot: PersonalizedFoot, path, dpi: int = 110) -> Path:
    """PNG of the bones (model frame) with body frames, COMs and joint axes in three views."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.collections import PolyCollection
    from matplotlib.colors import to_rgba
    from matplotlib.figure import Figure

    fig = Figure(figsize=(16, 6.2))
    axs = fig.subplots(1, 3)
    meshes = {s: [(lab, foot.frame.point_to_model(m.vertices), m.faces) for lab, m in foot.meshes_scan.get(s, [])]
              for s in foot.segments}
    allv = np.vstack([v for ms in meshes.values() for _, v, _ in ms] or [np.zeros((1, 3))])
    span = float(np.ptp(allv, axis=0).max()) or 0.1
    L = 0.12 * span
    names = "xyz"
    # every bone's triangles of a view in one collection, in the order of the bones (the same
    # picture as a collection per bone, drawn in one pass); the limits are set below
    colors = np.concatenate([np.repeat([to_rgba(_COLORS[seg])], len(faces), axis=0)
                             for seg, ms in meshes.items() for _, _, faces in ms] or [np.zeros((0, 4))])
    for ax, (title, h, v, d) in zip(axs, _VIEWS):
        tris = [verts[faces][:, :, [h, v]] for ms in meshes.values() for _, verts, faces in ms]
        if tris:
            ax.add_collection(PolyCollection(np.concatenate(tris), facecolors=colors, edgecolors="none", alpha=0.18),
                              autolim=False)
        for seg in foot.segments.values():
            o = seg.origin_model
            for k, col in enumerate(("r", "g", "b")):
                e = np.eye(3)[k] * L * 0.6
                if abs(e[h]) + abs(e[v]) > 0:
                    ax.annotate("", xy=(o[h] + e[h], o[v] + e[v]), xytext=(o[h], o[v]),
                                arrowprops=dict(arrowstyle="->", color=col, lw=1.2))
            c = seg.com_model
            ax.plot(c[h], c[v], "k.", ms=6)
        for j in foot.joints.values():
            p, a = j.jrc_model, j.axis_model
            q0, q1 = p - 1.5 * L * a, p + 1.5 * L * a
            ax.plot([q0[h], q1[h]], [q0[v], q1[v]], "-", color="m", lw=1.8)
            ax.annotate("", xy=(q1[h], q1[v]), xytext=(p[h], p[v]),
                        arrowprops=dict(arrowstyle="->", color="m", lw=1.8))
            ax.plot(p[h], p[v], "o", color="m", ms=4)
            ax.annotate(j.name, (q1[h], q1[v]), fontsize=8, color="purple")
        ax.set_xlabel(f"model {names[h]} (m)")
        ax.set_ylabel(f"model {names[v]} (m)")
        ax.set_title(title, fontsize=10)
        ax.set_aspect("equal")
        ax.autoscale_view()
        lo, hi = allv.min(axis=0) - L, allv.max(axis=0) + L
        ax.set_xlim(lo[h], hi[h])
        ax.set_ylim(lo[v], hi[v])
        if h == 2:
            ax.invert_xaxis()  # frontal view from the front: the subject's right on the viewer's left
        if v == 2:
            ax.invert_yaxis()  # transverse view from above: +z (right) points down the page
        ax.grid(alpha=0.3)
    fig.suptitle(f"{foot.subject_id} {foot.side} foot: body frames (x red, y green, z blue), "
                 "joint axes (magenta, arrow = positive), COM (black)", fontsize=11)
    lay_out(fig)  # one tight layout; the figure is then drawn once, into the file
    path = Path(path)
    atomic_write_stream(path, lambda fh: fig.savefig(fh, format="png", dpi=dpi, **png_options(".png")),
                        make_folder=True)
    return path


def write_foot_outputs(foot: PersonalizedFoot, out_dir, *, png: bool = True, osim: bool = True,
                       root=None) -> dict[str, object]:
    """Write every output (see module doc); returns {kind: path} and ``skipped`` notes (``root``: as
    :func:`write_foot_yaml`)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    res: dict[str, object] = {"skipped": []}
    res["parameters"] = write_foot_yaml(foot, out / "foot.yaml", root)
    res["report"] = write_report_csv(foot, out / "foot_report.csv")
    res["meshes"] = write_body_meshes(foot, out / "Geometry")
    if png:
        res["figure"] = plot_foot(foot, out / "foot.png")
    if osim:
        res["model"] = write_osim(to_model(foot), out / "foot.osim")  # write_osim is atomic
    return res
