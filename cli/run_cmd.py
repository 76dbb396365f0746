"""`footms run SUBJECT_DIR`: the staged pipeline on one subject, skipping what is unchanged."""
from __future__ import annotations

import sys
from pathlib import Path
from typing import Optional

import click

from cli.common import cli_errors
from cli.options import FILE, FOLDER
from footms.pipeline.runner import run_subject
from footms.study.config import STAGE_ORDER
from footms.study.study_file import subject_run_settings


@click.command("run")
@click.argument("subject_dir", type=FOLDER)
@click.option("--config", "config_file", type=FILE, default=None,
              help="Pipeline config [default: the built-in defaults = configs/default.yaml].")
@click.option("--study", "study_file", type=FILE, default=None,
              help="Study config: its pipeline config, overrides, stages and trials apply to this subject.")
@click.option("--until", type=click.Choice(STAGE_ORDER), default=None, help="Last stage to run.")
@click.option("--stage", "stages", multiple=True, type=click.Choice(STAGE_ORDER),
              help="Run only these stages (repeat) [default: the config's stages].")
@click.option("--force", is_flag=True, help="Rerun every stage even when unchanged.")
@click.option("--quiet", "-q", is_flag=True, help="Only the summary table.")
def run(subject_dir: Path, config_file: Optional[Path], study_file: Optional[Path], until: Optional[str],
        stages: tuple[str, ...], force: bool, quiet: bool) -> None:
    """Run the pipeline stages in order on SUBJECT_DIR.

    Stages: build-foot, attach, torsion, axes, export, moment-arms, scale, ik, pgrf, id, so. Outputs
    go to <cohort>/derivatives/footms/<id>/<stage>/ with a provenance.json; a stage whose inputs
    (file contents), settings and upstream stages are unchanged is skipped. A failed stage keeps its
    previous outputs and those of earlier stages, and says which input to fix.
    """
    with cli_errors():
        cfg, trials, study_until = subject_run_settings(subject_dir, config_file, study_file)
        report = run_subject(subject_dir, cfg, until=until or study_until, stages=list(stages) or None, force=force,
                             trials=trials, log=None if quiet else (lambda s: click.echo(s, err=True)),
                             raise_on_failure=False)
    click.echo(report.table(compact=quiet))
    if report.warning_report():  # every stage's warnings, grouped, and their summary
        click.echo(report.warning_report().console_text(), err=True)
    if report.failure:
        if quiet:  # else the log said it already
            click.echo(report.failure, err=True)
        sys.exit(1)
