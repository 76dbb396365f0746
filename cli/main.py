"""The ``footms`` command: one sub-command per pipeline stage and tool.

A command's module is imported when the command runs (``footms --help`` and
``footms --version`` import none of them), and the heavy third-party modules
a command may not need (pandas, matplotlib, scipy.signal, trimesh, ...) are
imported on first use (:mod:`footms.util.lazy`). BLAS runs one thread per process
(:mod:`footms.util.threads`, before numpy loads).
"""
from __future__ import annotations

import importlib

from footms.util import lazy, threads

threads.limit_blas_threads()
lazy.install()

import click  # noqa: E402

from cli.group import FootmsGroup, debug_option  # noqa: E402

from footms import __version__  # noqa: E402

from cli.commands import COMMAND_TABLE, COMMANDS  # noqa: E402,F401  (re-exported)


class _Commands(FootmsGroup):
    """A click group that imports a command's module only when that command is used."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(COMMAND_TABLE)

    def get_command(self, ctx: click.Context, name: str):
        spec = COMMAND_TABLE.get(name)
        if spec is None:
            return None
        return getattr(importlib.import_module(spec[0]), spec[1])

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        names = self.list_commands(ctx)
        limit = formatter.width - 6 - max(len(n) for n in names)
        rows = [(n, click.Command(n, help=COMMAND_TABLE[n][2]).get_short_help_str(limit)) for n in names]
        with formatter.section("Commands"):
            formatter.write_dl(rows)


@click.group(cls=_Commands, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="footms")
@debug_option
def main(debug: bool = False) -> None:
    """footms: personalized five-segment foot models from weight-bearing CT.

    Stages run per subject. Units are SI inside, degrees only in tables and
    plots, as in OpenSim. A failure prints one paragraph (what, where, the
    fix) and exits non-zero; --debug adds the traceback.
    """


if __name__ == "__main__":  # pragma: no cover
    main()
