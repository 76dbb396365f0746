"""What a pipeline stage is: its registry entry (:class:`Stage`), what it returns (:class:`StageOutput`)
and how its failure is raised (:class:`StageFailed`).

A stage is a module of :mod:`footms.pipeline.stages` with

* ``IMPLEMENTATION`` (str): the library function it runs, recorded in the provenance and part of
  the content key (the names are those earlier footms versions recorded, some of a function that
  has since moved, so that existing derivatives keep their keys and are not rerun);
* ``inputs(ctx) -> list[Path]``: the files it reads (hashed into its key; a missing one stops it);
* ``applicable(ctx) -> str | None``: a reason when it does not apply to this subject (no walking
  trials, ...): it is then skipped, not failed;
* ``run(ctx, out) -> StageOutput``: THE entry point, called by ``footms run``/``footms study``
  and by the stage's own command (``footms attach SUBJECT_DIR``): it writes every output into the
  folder ``out`` (a temporary folder that is published when it returns).

``ctx`` is a :class:`footms.pipeline.context.StageContext`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from types import ModuleType
from typing import Any

__all__ = ["Stage", "StageFailed", "StageOutput", "foot_model"]


@dataclass
class StageOutput:
    """What a stage's ``run`` returns.

    Attributes
    ----------
    summary : str
        One line for the run table and the provenance record.
    lines : list of str
        The command's console report (paths under the temporary folder are shown as published).
    result : object
        The stage's result (a dataclass of the library), for callers that use it.
    """

    summary: str
    lines: list[str] = field(default_factory=list)
    result: Any = None


@dataclass
class Stage:
    """A pipeline stage: name, output folder, config sections, the stages it uses and its module.

    Attributes
    ----------
    name : str
        ``build-foot``, ``attach``, ...
    folder : str
        Its folder under ``derivatives/footms/<id>/``.
    sections : tuple of str
        Config sections that decide its outputs (hashed into its key).
    upstream : tuple of str
        Stages it reads: ``"a|b"`` the first of a, b that is part of the run, ``"a?"`` a when it is.
    module : module
        The stage module (see the module notes).
    """

    name: str
    folder: str
    sections: tuple[str, ...]
    upstream: tuple[str, ...]
    module: ModuleType

    @property
    def implementation(self) -> str:
        """The library function the stage runs (recorded in its provenance)."""
        return self.module.IMPLEMENTATION


class StageFailed(RuntimeError):
    """A stage raised; the message says which stage, why, and which inputs it read.

    Attributes
    ----------
    stage, subject : str
    cause : BaseException
        What the stage raised.
    """

    def __init__(self, message: str, stage: str, subject: str, cause: BaseException):
        super().__init__(message)
        self.stage = stage
        self.subject = subject
        self.cause = cause

    def __reduce__(self):  # picklable (a cluster worker sends it back)
        return (StageFailed, (str(self), self.stage, self.subject, RuntimeError(str(self.cause))))


def foot_model(ctx) -> str:
    """``five_segment`` or ``gm26``: the foot model a stage works on for ``ctx`` (a
    :class:`footms.pipeline.context.StageContext`): the command line's ``--model``, else subject.yaml
    ``foot.model``, else the ``build_foot.model`` option."""
    if ctx.option("foot_model") is not None:
        return str(ctx.option("foot_model"))
    if "model" in ctx.subject.foot_settings:
        return ctx.subject.foot_model
    return str(ctx.section("build_foot")["model"])
