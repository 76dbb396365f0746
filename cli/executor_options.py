"""``--executor``, ``--scheduler`` and ``--jobs`` of the commands that run many jobs (``footms study``,
``footms sensitivity``); apart from :mod:`cli.options` so that other commands do not import the executors."""
from __future__ import annotations

import click

from footms.pipeline.executor import EXECUTORS, make_executor

__all__ = ["executor_options", "executor_from"]


def executor_options(f):
    """Add ``--executor``, ``--scheduler`` and ``--jobs`` to a command (as ``executor``, ``scheduler``, ``jobs``)."""
    f = click.option("--jobs", "-j", type=click.IntRange(min=1), default=1, show_default=True,
                     help="Local worker processes (--executor local).")(f)
    f = click.option("--scheduler", default=None, metavar="ADDRESS",
                     help="dask.distributed scheduler, e.g. tcp://127.0.0.1:8786 (--executor dask).")(f)
    return click.option("--executor", type=click.Choice(EXECUTORS), default="local", show_default=True,
                        help="Where the jobs run: here / local processes, or a dask.distributed cluster.")(f)


def executor_from(executor: str, scheduler, jobs: int):
    """The executor the options name (:func:`footms.pipeline.executor.make_executor`)."""
    return make_executor(executor, jobs=jobs, scheduler=scheduler)

