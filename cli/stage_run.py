"""Running pipeline stages on a subject folder from a command, the way ``footms run`` does (apart from
:mod:`cli.common` so that the commands on files, ``footms ik/id/so``, do not import the runner)."""
from __future__ import annotations

from pathlib import Path
from typing import Mapping, Optional, Sequence

from cli.common import cli_errors, echo_lines, echo_warnings
from footms.pipeline.runner import CommandResult, run_command, stage_context
from footms.subject import REQUIRE_ALL

__all__ = ["run_stages"]


def run_stages(subject_dir: Path, stages: Sequence[str], out: Optional[Path] = None, *,
               overrides: Optional[Mapping] = None, options: Optional[Mapping] = None,
               require: tuple[str, ...] = REQUIRE_ALL) -> CommandResult:
    """Run pipeline stages on a subject as their command (:func:`footms.pipeline.runner.run_command`),
    print the warnings and the stages' reports."""
    with cli_errors() as caught:
        res = run_command(stage_context(subject_dir, stages, overrides=overrides, options=options, require=require),
                          stages, out)
    echo_warnings(list(caught) + res.warnings)
    echo_lines(res.lines)
    return res
