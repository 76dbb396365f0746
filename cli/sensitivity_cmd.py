"""`footms sensitivity SUBJECT_DIR --sd 2mm --n 200`: landmark sensitivity of axes and moment arms."""
from __future__ import annotations

from pathlib import Path

import click

from cli.common import cli_errors, echo_lines, echo_warnings
from cli.executor_options import executor_from, executor_options
from cli.options import FILE, FOLDER, NEW_FOLDER
from footms.pipeline.stages.sensitivity import sensitivity_command


@click.command("sensitivity")
@click.argument("subject_dir", type=FOLDER)
@click.option("--sd", "sd", default="2mm", show_default=True,
              help="SD of the isotropic Gaussian error of every landmark (e.g. 2mm, 0.2cm; a bare number is mm).")
@click.option("--sd-file", type=FILE, default=None,
              help="YAML 'landmark: SD' (key `default` for the rest); overrides --sd for the landmarks it lists.")
@click.option("--n", "n", default=200, show_default=True, type=click.IntRange(min=1), help="Number of samples.")
@click.option("--seed", default=0, show_default=True, help="Seed of the random generator.")
@click.option("--range/--no-range", "range_summary", default=False, show_default=True,
              help="Also the mean/min/max of each moment arm over the joint's range.")
@click.option("--points", default=21, show_default=True, type=click.IntRange(min=2),
              help="Values over each joint's range (with --range).")
@click.option("--static", type=FILE, default=None,
              help="Static trial for the tibia length [default: trials.static of subject.yaml, else the model].")
@click.option("--generic", default=None, help="Generic model (path or embedded name) [default: gait2392].")
@click.option("--registration", type=click.Choice(["similarity", "rigid", "affine"]), default="similarity",
              show_default=True, help="Landmark map that carries the foot muscle points (as attach).")
@click.option("--no-png", is_flag=True, help="Skip the figure.")
@click.option("--out", "out_dir", type=NEW_FOLDER, default=None,
              help="Output folder [default: SUBJECT_DIR/../derivatives/footms/<id>/sensitivity/].")
@executor_options
def sensitivity(subject_dir: Path, sd, sd_file, n, seed, range_summary, points, static, generic, registration,
                no_png, out_dir, executor, scheduler, jobs) -> None:
    """Perturb the Table 2.2 landmarks (and landmarks named after muscle path points) N times by an
    isotropic Gaussian error, rebuild the foot on Gait2392 each time, and report the spread (SD and
    95 % range) of every joint axis angle and every normalized moment arm of the extrinsic foot
    muscles (thesis section 4.5): summary.csv, samples.csv, perturbations.csv, sensitivity.yaml and
    sensitivity.png."""
    click.echo("building the nominal model ...")
    with cli_errors() as caught, click.progressbar(length=n, label="samples", show_pos=True) as bar:
        state = {"done": 0}

        def progress(done, total):
            bar.update(done - state["done"])
            state["done"] = done

        ex = None if executor == "local" and jobs == 1 else executor_from(executor, scheduler, jobs)
        _, _, lines = sensitivity_command(subject_dir, out_dir, sd=sd, sd_file=sd_file, n=n, seed=seed,
                                          range_summary=range_summary, points=points, static=static, generic=generic,
                                          registration=registration, png=not no_png, executor=ex, progress=progress)
    echo_warnings(caught)
    echo_lines(lines)
