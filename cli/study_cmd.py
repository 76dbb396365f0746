"""`footms study STUDY.yaml`: run a cohort, compare the groups, write the figures and the report."""
from __future__ import annotations

import sys
import time
from pathlib import Path
from typing import Optional

import click

from cli.common import cli_errors
from cli.executor_options import executor_from, executor_options
from cli.options import FILE
from footms.pipeline.cohort import run_study, study_warnings
from footms.pipeline.makefile import write_study_makefile
from footms.study.config import STAGE_ORDER
from footms.study.study_file import load_study
from footms.study.report import study_results, summary_lines, write_report


@click.command("study")
@click.argument("study_file", type=FILE)
@click.option("--no-run", is_flag=True, help="Do not run the subjects; only collect what is there.")
@click.option("--makefile", is_flag=True,
              help="Only write the per-study makefile fragment (one stamp per subject) and print its path.")
@click.option("--until", type=click.Choice(STAGE_ORDER), default=None, help="Last stage to run.")
@click.option("--force", is_flag=True, help="Rerun every stage of every subject.")
@click.option("--no-figures", is_flag=True, help="Tables only.")
@click.option("--quiet", "-q", is_flag=True, help="Less output.")
@executor_options
def study(study_file: Path, no_run: bool, makefile: bool, until: Optional[str], force: bool,
          no_figures: bool, quiet: bool, executor: str, scheduler: Optional[str], jobs: int) -> None:
    """Run every subject of STUDY_FILE (skipping unchanged stages; here, in --jobs local processes or
    on a dask.distributed cluster), then the group statistics (Mann-Whitney U of axis orientations
    and normalized moment arms), the thesis figures and one self-contained HTML report in
    <subjects_dir>/derivatives/footms/<study name>/.
    """
    tic = time.perf_counter()
    with cli_errors():
        st = load_study(study_file)
        if makefile:
            click.echo(str(write_study_makefile(st)))
            return
        reports, failures = {}, []
        if not no_run:
            reports, failures = run_study(st, until=until, force=force, executor=executor_from(executor, scheduler, jobs),
                                          log=None if quiet else (lambda s: click.echo(s, err=True)))
            if not quiet:
                for r in reports.values():
                    click.echo(r.table(compact=True))
            if study_warnings(reports):  # every subject's and stage's warnings, grouped, and their summary
                click.echo(study_warnings(reports).console_text(), err=True)
        res = study_results(st, reports, figures=not no_figures)
        path = write_report(res)
    for line in summary_lines(res, st, time.perf_counter() - tic, path):
        click.echo(line)
    for f in failures:
        click.echo(f"FAILED {f}", err=True)
    if failures:
        sys.exit(1)
