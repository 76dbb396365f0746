"""What every click command shares: the one path from an error or a warning to the console, and
models by path or name (running a stage the way ``footms run`` does: :mod:`cli.stage_run`)."""
from __future__ import annotations

import sys
import warnings
from contextlib import contextmanager
from typing import Iterable, Iterator, Sequence

import click

from footms.data import resolve_model
from footms.io.errors import FootmsInputError
from footms.io.osim import read_osim
from footms.model import Model
from footms.pipeline.stage import StageFailed

__all__ = ["cli_errors", "echo_warnings", "echo_lines", "load_model"]


@contextmanager
def cli_errors() -> Iterator[list]:
    """The one error path of the commands: bad input (:class:`FootmsInputError`) becomes its message
    and exit status 1, a failed stage prints its report and exits 1; the warnings raised in the
    block are collected into the yielded list (print them with :func:`echo_warnings`)."""
    out: list = []
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        try:
            yield out
        except StageFailed as exc:
            click.echo(str(exc), err=True)
            sys.exit(1)
        except (FootmsInputError, NotImplementedError) as exc:
            echo_warnings(str(w.message) for w in rec)
            raise click.ClickException(str(exc)) from None
        finally:
            out.extend(dict.fromkeys(str(w.message) for w in rec))


def echo_warnings(messages: Iterable[str]) -> None:
    """Print warnings to stderr, each once."""
    for m in dict.fromkeys(messages):
        click.echo(f"warning: {m}", err=True)


def echo_lines(lines: Iterable[str]) -> None:
    """Print a command's report lines."""
    for ln in lines:
        click.echo(ln)


def load_model(spec: str | None, ignore_component: Sequence[str] = ()) -> Model:
    """Read a model from a path or an embedded name; its reader warnings are printed, errors are click errors.

    ``ignore_component``: names of uninterpreted components the commands then proceed without
    (``Model.ignored_components``).
    """
    with cli_errors() as caught:
        model = read_osim(resolve_model(spec))
    echo_warnings(caught)
    model.ignored_components = set(ignore_component)
    return model
