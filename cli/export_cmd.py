"""`footms export SUBJECT_DIR`: the complete personalized model for the OpenSim GUI."""
from __future__ import annotations

import warnings
from pathlib import Path

import click


@click.command("export")
@click.argument("subject_dir", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--geometry", "geometry", multiple=True, type=click.Path(exists=True, file_okay=False, path_type=Path),
              help="Folder with generic meshes to copy (e.g. opensim-models/Geometry); repeatable.")
@click.option("--generic", default=None, help="Generic model [default: embedded gait2392].")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Output folder [default: SUBJECT_DIR/../derivatives/footms/<id>/export/].")
def export(subject_dir: Path, geometry, generic, out_dir) -> None:
    """Write <id>.osim with a Geometry/ folder next to it (foot meshes, rotated tibia/fibula and the
    generic meshes found), from the torsion stage (else the attach stage)."""
    from footms.io.errors import FootmsInputError
    from footms.leg.attach import export_subject

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            out = export_subject(subject_dir, out_dir, generic, mesh_folders=list(geometry))
    except FootmsInputError as exc:
        raise click.ClickException(str(exc)) from exc
    click.echo(f"{out['subject']}: {out['model']} (from the {out['stage']} stage), {len(out['meshes'])} mesh files")
    if out["missing"]:
        click.echo("  not found (the OpenSim GUI looks for these in its own Geometry folder): "
                   + ", ".join(out["missing"]))
    for n in out["notes"]:
        click.echo(f"  note: {n}")
