"""`footms torsion SUBJECT_DIR`: tibial torsion of the attached model (Torsion Tool rule; stage torsion)."""
from __future__ import annotations

from pathlib import Path

import click

from cli.stage_run import run_stages
from cli.options import FILE, FOLDER, NEW_FOLDER


@click.command("torsion")
@click.argument("subject_dir", type=FOLDER)
@click.option("--static", "static", type=FILE, default=None,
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
@click.option("--geometry", "geometry", multiple=True, type=FOLDER,
              help="Folder with the generic tibia/fibula meshes to rotate; repeatable.")
@click.option("--generic", default=None, help="Generic model [default: embedded gait2392].")
@click.option("--out", "out_dir", type=NEW_FOLDER, default=None,
              help="Output folder [default: SUBJECT_DIR/../derivatives/footms/<id>/torsion/].")
def torsion(subject_dir: Path, static, angle, measured, knee_lateral, knee_medial, ankle_lateral, ankle_medial,
            offset_method, geometry, generic, out_dir) -> None:
    """Twist the tibia of the attached model by the subject's tibial torsion.

    Torsion = angle between the knee-epicondyle and malleolus marker lines in
    the static trial minus the same angle on the generic model's virtual
    markers; distal third of the tibia by the full angle, middle third
    linearly, proximal third not (Veerkamp et al. 2021). Negative = external.
    """
    over = {"torsion": {"offset_method": offset_method, **({"angle_deg": angle} if angle is not None else {})},
            "attach": {"generic_model": generic} if generic else None}
    run_stages(subject_dir, ["torsion"], out_dir, overrides=over,
               options={"static": static, "measured": measured, "knee_lateral": knee_lateral,
                        "knee_medial": knee_medial, "ankle_lateral": ankle_lateral, "ankle_medial": ankle_medial,
                        "mesh_folders": list(geometry) or None})
