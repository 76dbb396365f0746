"""Landmarks for the real right and left foot of opensim-models/Geometry (reproducible).

Reads the bone meshes from ../shared/data/opensim-models/Geometry (never copied
into the repository), assembles each foot into one "scan" in the Gait2392
calcn frame (talus moved by minus the subtalar offset, phalanges by the MTP
offset; left = right with z mirrored; see footms.foot.template.gait2392_bones)
and picks every Table-2.2 landmark by a fixed geometric rule, written next to
each point in the YAML. The calcn frame is close to the model frame (x
anterior, y up, z right), so "anterior", "up", "lateral" below are its +x, +y
and +z (right foot) / -z (left foot). Meshes are subdivided twice (edge
midpoints, still on the surface) so that picks are not limited to the coarse
original vertices.

Run:  python tests/data/make_real_foot_landmarks.py [GEOMETRY_DIR]
Writes tests/data/real_foot_right_landmarks.yaml and real_foot_left_landmarks.yaml.
"""
from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from footms.foot.template import gait2392_bones
from footms.io.landmarks import write_landmarks_yaml
from footms.io.meshes import read_mesh

HERE = Path(__file__).resolve().parent
GEOMETRY = HERE.parents[1].parent / "shared" / "data" / "opensim-models" / "Geometry"

RULES = {
    "tc_medial": "medial malleolar facet: talar body (posterior 60 % of the talus along x) above 30 % of the "
                 "talus height, normal within 30 deg of medial; of its points in the anterior half of the body "
                 "(30-60 % of the talus length) the one farthest inferior + half anterior: the deep anterior end "
                 "of the comma-shaped facet, just below the tip of the tibial malleolus",
    "tc_lateral": "inferior apex of the lateral (fibular) facet: talar body point farthest lateral + inferior (the "
                  "lateral process), just below the tip of the fibular malleolus",
    "talar_neck_superior": "talus cut in 1 mm-thick slabs along x over 45-85 % of its length; in the "
                           "narrowest slab (medio-lateral width) the highest point within 2 mm of the "
                           "slab's mid-width",
    "calcaneus_posterolateral_inferior": "calcaneus point farthest along posterior + inferior + lateral "
                                         "(the lower lateral corner of its posterior side)",
    "sustentaculum_tali_superior": "most medial point of the calcaneus over 35-75 % of its length (the "
                                   "sustentaculum apex), then the highest point within 6 mm of it",
    "talonavicular_medial": "navicular points in the 20 % closest to the talus (the articular surface); "
                            "of those within 2 mm of the most medial one, the one at the surface's median height",
    "calcaneocuboid_lateral": "cuboid points in the 20 % closest to the calcaneus; of those within 2 mm of "
                              "the most lateral one, the one at the surface's median height",
    "calcaneus_lateral_process": "posterior 30 % of the calcaneus, lowest 25 % of its height, surface facing "
                                 "down (normal within 37 deg of -y): the most lateral point, the lateral edge "
                                 "of the plantar tuberosity",
    "mt1_cuneiform_medial": "proximal 25 % of MT1, its 20 % closest to the medial cuneiform; of those "
                            "within 2 mm of the most medial one, the one at median height",
    "mt5_tuberosity_lateral": "most lateral point of the proximal 30 % of MT5 (the tuberosity)",
    "navicular_tuberosity": "navicular point farthest along medial + 0.3 inferior",
    "mt3_base_superior": "highest point of the proximal 20 % of MT3",
    "mt1_head_medial": "distal 20 % of MT1, its 20 % closest to proximal phalanx 1; of those within 2 mm "
                       "of the most medial one, the one at median height",
    "mt5_head_lateral": "distal 20 % of MT5, its 20 % closest to proximal phalanx 5; of those within 2 mm "
                        "of the most lateral one, the one at median height",
}


def assemble(geometry: Path, side: str) -> dict[str, trimesh.Trimesh]:
    """Bone -> mesh (m) in the calcn frame; phalanges keyed by file stem."""
    out = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # distal_phalanx2 is open; irrelevant for landmarks
        for bone, items in gait2392_bones(geometry, side).items():
            for path, t in items:
                m = read_mesh(path, "m", check_size=False)
                m.apply_translation(t)
                out[path.name.rsplit("_", 1)[0] if bone == "phalanges" else bone] = m
    return out


def _dense(m: trimesh.Trimesh) -> trimesh.Trimesh:
    return m.subdivide().subdivide()


def pick(meshes: dict[str, trimesh.Trimesh], side: str) -> dict[str, np.ndarray]:
    A, U = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
    L = np.array([0, 0, 1.0 if side == "right" else -1.0])  # lateral
    dense = {b: _dense(m) for b, m in meshes.items()}
    V = {b: np.asarray(m.vertices) for b, m in dense.items()}

    def ext(v, d):
        return v[np.argmax(v @ d)]

    def frac(v, axis, lo, hi):
        s = v @ axis
        a, b = s.min(), s.max()
        return v[(s >= a + lo * (b - a)) & (s <= a + hi * (b - a))]

    def contact_edge(v, other, side_dir, q=0.2):
        d, _ = cKDTree(V[other]).query(v)
        c = v[d <= np.quantile(d, q)]
        e = c @ side_dir
        band = c[e >= e.max() - 0.002]
        return band[np.argmin(np.abs(band @ U - np.median(c @ U)))]

    p: dict[str, np.ndarray] = {}
    t = V["talus"]
    tn = np.asarray(dense["talus"].vertex_normals)
    tx, th = t @ A, t @ U
    xf = (tx - tx.min()) / np.ptp(tx)
    hf = (th - th.min()) / np.ptp(th)
    in_body = xf <= 0.6
    facet = in_body & (xf >= 0.3) & (hf >= 0.3) & (tn @ -L > np.cos(np.radians(30.0)))
    p["tc_medial"] = ext(t[facet], (-U + 0.5 * A) / np.hypot(1.0, 0.5))
    p["tc_lateral"] = ext(t[in_body], (L - U) / np.sqrt(2.0))
    best = None
    for f in np.linspace(0.45, 0.85, 17):
        x0 = tx.min() + f * np.ptp(tx)
        sl = t[np.abs(tx - x0) < 0.0005]
        if len(sl) < 5:
            continue
        w = float(np.ptp(sl @ L))
        if best is None or w < best[0]:
            best = (w, sl)
    sl = best[1]
    mid = 0.5 * ((sl @ L).max() + (sl @ L).min())
    p["talar_neck_superior"] = ext(sl[np.abs(sl @ L - mid) < 0.002], U)

    c = V["calcaneus"]
    p["calcaneus_posterolateral_inferior"] = ext(c, (-A - U + L) / np.sqrt(3.0))
    midc = frac(c, A, 0.35, 0.75)
    apex = ext(midc, -L)
    p["sustentaculum_tali_superior"] = ext(midc[np.linalg.norm(midc - apex, axis=1) < 0.006], U)
    cn = np.asarray(dense["calcaneus"].vertex_normals)
    cs, ch = c @ A, c @ U
    plantar = ((cs <= cs.min() + 0.3 * np.ptp(cs)) & (ch <= ch.min() + 0.25 * np.ptp(ch)) & (cn @ -U > 0.8))
    p["calcaneus_lateral_process"] = ext(c[plantar], L)

    p["talonavicular_medial"] = contact_edge(V["navicular"], "talus", -L)
    p["calcaneocuboid_lateral"] = contact_edge(V["cuboid"], "calcaneus", L)
    p["navicular_tuberosity"] = ext(V["navicular"], (-L - 0.3 * U) / np.hypot(1.0, 0.3))
    p["mt1_cuneiform_medial"] = contact_edge(frac(V["metatarsal1"], A, 0.0, 0.25), "medial_cuneiform", -L)
    p["mt5_tuberosity_lateral"] = ext(frac(V["metatarsal5"], A, 0.0, 0.3), L)
    p["mt3_base_superior"] = ext(frac(V["metatarsal3"], A, 0.0, 0.2), U)
    p["mt1_head_medial"] = contact_edge(frac(V["metatarsal1"], A, 0.8, 1.0), "prox_phalanx1", -L)
    p["mt5_head_lateral"] = contact_edge(frac(V["metatarsal5"], A, 0.8, 1.0), "prox_phalanx5", L)
    return {k: p[k] for k in RULES}


def landmarks(side: str, geometry: Path = GEOMETRY) -> dict[str, np.ndarray]:
    return pick(assemble(Path(geometry), side), side)


def main(argv=None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    geometry = Path(argv[0]) if argv else GEOMETRY
    for side in ("right", "left"):
        lm = landmarks(side, geometry)
        header = (
            f"Table-2.2 landmarks of the real {side} foot of opensim-models/Geometry (*_{side[0]}v.vtp,\n"
            f"*_{side[0]}vs.vtp), in the assembled scan frame = the Gait2392 calcn frame, metres.\n"
            "Generated by tests/data/make_real_foot_landmarks.py (do not edit by hand); each comment\n"
            "is the rule that picked the point."
        )
        out = HERE / f"real_foot_{side}_landmarks.yaml"
        write_landmarks_yaml(out, lm, RULES, header)
        print(f"wrote {out}")


if __name__ == "__main__":
    main()
