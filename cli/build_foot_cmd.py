"""`footms build-foot SUBJECT_DIR`: the personalized foot of one subject, five-segment or gm26 (stage build-foot)."""
from __future__ import annotations

from pathlib import Path

import click

from cli.gate_options import checked
from cli.stage_run import run_stages
from cli.options import FOLDER, NEW_FOLDER


@click.command("build-foot")
@click.argument("subject_dir", type=FOLDER)
@click.option("--out", "out_dir", type=NEW_FOLDER, default=None,
              help="Output folder [default: SUBJECT_DIR/../derivatives/footms/<id>/foot/].")
@click.option("--inertia", type=click.Choice(["auto", "geometric", "mesh"]), default=None,
              help="Segment inertia: Appendix-A solids (geometric), meshes, or auto [default: subject.yaml, else auto].")
@click.option("--phalanx-template", type=FOLDER, default=None,
              help="Folder with template phalanx meshes (opensim-models Geometry) for scans without phalanges.")
@click.option("--max-bone-gap", default=None, callback=checked("build_foot.max_bone_gap_mm"), metavar="MM|off",
              help="Gate bone_gap: stop when two neighbouring bones are further apart than this, mm [15].")
@click.option("--max-landmark-distance", default=None, callback=checked("build_foot.max_landmark_distance_mm"),
              metavar="MM|off", help="Gate landmark_on_bone: stop when a landmark is further than this from "
                                     "its bone's surface, mm [5].")
@click.option("--no-png", is_flag=True, help="Skip the figure.")
@click.option("--model", "foot_model", type=click.Choice(["five_segment", "gm26"]), default=None,
              help="five_segment or gm26 (26 bones, seed-000 rhythms) [default: subject.yaml foot.model, config].")
@click.option("--markers", "gm26_markers", type=click.Choice(["none", "afm", "rice", "ofm", "dense"]), default=None,
              help="gm26: foot markers put on the bones of gm26.osim [default: build_foot.gm26_markers].")
@click.option("--root", "gm26_root", type=click.Choice(["free", "talocrural", "weld"]), default=None,
              help="gm26: ground -> talus free joint, ground as the tibia, or weld [default: free].")
def build_foot(subject_dir: Path, out_dir, inertia, phalanx_template, no_png, foot_model, gm26_markers,
               gm26_root, max_bone_gap=None, max_landmark_distance=None) -> None:
    """Build the personalized foot of SUBJECT_DIR (subject.yaml + bone meshes + landmarks).

    Five-segment: foot.yaml, foot_report.csv, foot.png, Geometry/ and foot.osim. gm26: gm26.osim
    (linear rhythms as couplers), gm26_linearized.osim (arch rhythms too, linearised, for OpenSim),
    gm26_constraints.yaml (for `footms ik --constraints`), gm26.yaml, gm26_joints.csv, Geometry/.
    """
    gates = {"max_bone_gap_mm": max_bone_gap, "max_landmark_distance_mm": max_landmark_distance}
    section = {**({"png": False} if no_png else {}), **{k: v for k, v in gates.items() if v is not None}}
    run_stages(subject_dir, ["build-foot"], out_dir, overrides={"build_foot": section or None},
               options={"inertia": inertia, "phalanx_template": phalanx_template, "foot_model": foot_model,
                        "gm26_markers": gm26_markers, "gm26_root": gm26_root})
