"""`footms torsion SUBJECT_DIR`: tibial torsion of the attached model (Torsion Tool rule)."""
from __future__ import annotations

import warnings
from pathlib import Path

import click


@click.command("torsion")
@click.argument("subject_dir", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--static", "static", type=click.Path(exists=True, dir_okay=False, path_type=Path), default=None,
              help="Static trial (.trc/.c3d) [default: trials.static of subject.yaml].")
@click.option("--angle", type=float, default=None, help="Apply this torsion (deg) instead of measuring it.")
@click.option("--measured", type=float, default=None,
              help="Measured tibial torsion (deg); the generic offset is subtracted.")
@click.option("--knee-lateral", default=None, help="Marker on the lateral femoral epicondyle.")
@click.option("--knee-medial", default=None, help="Marker on the medial femoral epicondyle.")
@click.option("--ankle-lateral", default=None, help="Marker on the lateral malleolus.")
@click.option("--ankle-medial", default=None, help="Marker on the medial malleolus.")
@click.option("--offset-method", type=click.Choice(["joint-axes", "meshes"]), default="joint-axes",
              show_default=True, help="Virtual markers of the generic model for its torsion offset.")
@click.option("--geometry", "geometry", multiple=True, type=click.Path(exists=True, file_okay=False, path_type=Path),
              help="Folder with the generic tibia/fibula meshes to rotate; repeatable.")
@click.option("--generic", default=None, help="Generic model [default: embedded gait2392].")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Output folder [default: SUBJECT_DIR/../derivatives/footms/<id>/torsion/].")
def torsion(subject_dir: Path, static, angle, measured, knee_lateral, knee_medial, ankle_lateral, ankle_medial,
            offset_method, geometry, generic, out_dir) -> None:
    """Twist the tibia of the attached model by the subject's tibial torsion.

    Torsion = angle between the knee-epicondyle and malleolus marker lines in
    the static trial minus the same angle on the generic model's virtual
    markers; distal third of the tibia by the full angle, middle third
    linearly, proximal third not (Veerkamp et al. 2021). Negative = external.
    """
    from footms.io.errors import FootmsInputError
    from footms.leg.torsion import torsion_subject

    names = {k: v for k, v in (("knee_lateral", knee_lateral), ("knee_medial", knee_medial),
                               ("ankle_lateral", ankle_lateral), ("ankle_medial", ankle_medial)) if v}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            out = torsion_subject(subject_dir, static=static, angle=angle, measured=measured, names=names or None,
                                  method=offset_method, generic=generic, mesh_folders=list(geometry),
                                  out_dir=out_dir)
    except FootmsInputError as exc:
        raise click.ClickException(str(exc)) from exc
    s = out["summary"]
    click.echo(f"{s['subject']} ({s['side']}): {out['files']['model']}")
    if s["measured_torsion_deg"] is not None:
        click.echo(f"  measured torsion {s['measured_torsion_deg']:+.2f} deg"
                   + (f" ({', '.join(s['static_markers'].values())})" if s["static_markers"] else ""))
    click.echo(f"  generic offset {s['generic_offset_deg']:+.2f} deg ({s['offset_method']})")
    click.echo(f"  applied torsion {s['applied_torsion_deg']:+.2f} deg ({s['applied_how']})")
    for k, v in s["rotated_meshes"].items():
        click.echo(f"  rotated mesh: {v}")
    for n in s["notes"]:
        click.echo(f"  note: {n}")
