"""`footms export SUBJECT_DIR`: the complete personalized model for the OpenSim GUI (stage export)."""
from __future__ import annotations

from pathlib import Path

import click

from cli.stage_run import run_stages
from cli.options import FOLDER, NEW_FOLDER


@click.command("export")
@click.argument("subject_dir", type=FOLDER)
@click.option("--geometry", "geometry", multiple=True, type=FOLDER,
              help="Folder with generic meshes to copy (e.g. opensim-models/Geometry); repeatable.")
@click.option("--generic", default=None, help="Generic model [default: embedded gait2392].")
@click.option("--out", "out_dir", type=NEW_FOLDER, default=None,
              help="Output folder [default: SUBJECT_DIR/../derivatives/footms/<id>/export/].")
def export(subject_dir: Path, geometry, generic, out_dir) -> None:
    """Write <id>.osim with a Geometry/ folder next to it (foot meshes, rotated tibia/fibula and the
    generic meshes found), from the torsion stage (else the attach stage)."""
    run_stages(subject_dir, ["export"], out_dir, overrides={"attach": {"generic_model": generic} if generic else None},
               options={"mesh_folders": list(geometry) or None})
