"""`footms attach SUBJECT_DIR`: the personalized foot on the generic leg, Gait2392 by default (stage attach)."""
from __future__ import annotations

from pathlib import Path

import click

from cli.stage_run import run_stages
from cli.options import FOLDER, NEW_FOLDER


@click.command("attach")
@click.argument("subject_dir", type=FOLDER)
@click.option("--out", "out_dir", type=NEW_FOLDER, default=None,
              help="Output folder [default: SUBJECT_DIR/../derivatives/footms/<id>/attach/].")
@click.option("--generic", default=None,
              help="Generic model: .osim path (e.g. Rajagopal2016.osim, wrapping kept) or embedded name "
                   "[default: gait2392].")
@click.option("--geometry", "geometry", multiple=True, type=FOLDER,
              help="Folder with the generic meshes (tibia/fibula for the AFM shank markers); repeatable.")
@click.option("--registration", type=click.Choice(["similarity", "rigid", "affine"]), default="similarity",
              show_default=True, help="Map of the generic foot muscle points onto the personal bones.")
@click.option("--no-prescale", is_flag=True, help="Keep the generic optimal fibre and tendon slack lengths.")
@click.option("--no-propose", is_flag=True, help="Do not propose AFM foot markers missing from the landmarks.")
def attach(subject_dir: Path, out_dir, generic, geometry, registration, no_prescale, no_propose) -> None:
    """Attach the personalized five-segment foot of SUBJECT_DIR to the generic leg.

    Writes <id>_attached.osim, muscle_points.csv (how each foot path point
    was placed), prescale.csv, markers.csv (AFM virtual markers), attach.yaml
    and Geometry/ (foot meshes).
    """
    over = {"registration": registration, "prescale_muscles": not no_prescale, "propose_afm": not no_propose}
    run_stages(subject_dir, ["attach"], out_dir, overrides={"attach": over},
               options={"mesh_folders": list(geometry) or None, "generic_model": generic})
