"""Staged per-subject runs: each stage once, again only when its inputs or settings change.

:func:`run_subject` runs the pipeline stages in order (:data:`footms.pipeline.registry.STAGES`:
build-foot, attach, torsion, axes, export, moment-arms, scale, ik, pgrf, id, so), each through
its module's ``run`` (:mod:`footms.pipeline.stage`), writing
``<cohort>/derivatives/footms/<id>/<stage folder>/`` with a ``provenance.json``
(:mod:`footms.pipeline.provenance`). :func:`run_command` runs one stage (or a few) the way its
own command does (``footms attach SUBJECT_DIR``): the same ``run`` with the command's settings.

Skipping: a stage's key (:mod:`footms.pipeline.keys`) hashes its implementation, its config
sections, the content of its input files and the keys of the stages it uses (its ``upstream``).
When the recorded key equals the new one and every recorded output is there unchanged, the stage
is not run and nothing is written. Change one setting of one stage and that stage reruns, then every
stage that uses it (their upstream key changed), and nothing before it.

id and so apply the pgrf stage's partial loads when pgrf is part of the run, else the trial's own
GRF (:mod:`footms.pipeline.loads`); walking trials are the subject's
(:meth:`footms.subject.Subject.walking_trials`); ik, id and so also write
``<stage>_stride_mean.csv`` (:mod:`footms.pipeline.strides`).

Failure: a stage writes into a temporary sibling folder that is renamed over the old one only when
the stage succeeded and its provenance is written (:mod:`footms.pipeline.publish`), so a failed
stage leaves every earlier output - its own previous one included - intact; :class:`StageFailed`
names the stage, the subject, the error (a :class:`~footms.io.errors.FootmsInputError` names the
file and the fix) and the stage's inputs. The stages after a failed one are not run. Warnings a
stage raises are collected in one place (:func:`collect_warnings`): they go to the provenance
record and to the caller (the command prints them).

Cohorts: :func:`run_study` runs the subjects of a study through an executor
(:mod:`footms.pipeline.executor`: this process, local processes, or a dask.distributed cluster).
"""
from __future__ import annotations

import os
import sys
import time
import traceback
import warnings
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Callable, Iterator, Mapping, Optional, Sequence, Union

from footms import __version__
from footms.io.errors import FootmsInputError
from footms.pipeline.context import StageContext, subject_with_axes
from footms.pipeline.keys import files_hash, stage_key
from footms.pipeline.provenance import environment, output_hashes, outputs_intact, read_provenance, write_provenance
from footms.io.locking import LOCK_NAME, RunLock
from footms.pipeline.publish import publish, publish_into, staging, sweep
from footms.pipeline.registry import STAGES
from footms.pipeline.stage import Stage, StageFailed, StageOutput
from footms.study.config import STAGE_ORDER, FootmsConfigError, PipelineConfig, load_config
from footms.subject import REQUIRE_ALL, Subject, load_subject
from footms.util.notices import WarningReport
from footms.util.paths import relativize

__all__ = [
    "StageFailed",
    "StageResult",
    "RunReport",
    "CommandResult",
    "collect_warnings",
    "failure_message",
    "run_subject",
    "run_command",
    "stage_context",
]


@dataclass
class StageResult:
    """What happened to one stage of a run.

    ``status``: ran | unchanged | failed | not-applicable | blocked | excluded.
    """

    stage: str
    status: str
    seconds: float = 0.0
    folder: Optional[Path] = None
    key: Optional[str] = None
    message: str = ""
    warnings: list[str] = field(default_factory=list)


@dataclass
class RunReport:
    """Every stage's :class:`StageResult` of one subject's run, and the log lines it said."""

    subject: str
    derivatives: Path
    results: list[StageResult]
    log: list[str] = field(default_factory=list)
    failure: str = ""

    def warning_report(self, report: Optional[WarningReport] = None) -> WarningReport:
        """Every stage's warnings (ran or failed), grouped under this subject (added to ``report``)."""
        report = report if report is not None else WarningReport()
        for r in self.results:
            if r.warnings:
                report.add(self.subject, r.stage, r.warnings)
        return report

    @property
    def ran(self) -> list[str]:
        """Stages that ran."""
        return [r.stage for r in self.results if r.status == "ran"]

    @property
    def failed(self) -> Optional[StageResult]:
        """The failed stage, or None."""
        return next((r for r in self.results if r.status == "failed"), None)

    def table(self, compact: bool = False) -> str:
        """One line per stage; ``compact``: stages that did not apply summed up on one line."""
        lines = [f"{self.subject}: {self.derivatives}"]
        idle = []
        for r in self.results:
            if compact and r.status == "excluded":
                idle.append(r.stage)
                continue
            t = f"{r.seconds:6.2f} s" if r.status == "ran" else " " * 8
            msg = f"  {r.message}" if r.message else ""
            lines.append(f"  {r.stage:12s} {r.status:15s} {t}{msg}")
        if idle:
            lines.append(f"  (not run here: {', '.join(idle)})")
        return "\n".join(lines)


@contextmanager
def collect_warnings() -> Iterator[list[str]]:
    """Collect every warning raised in the block (each message once, in order) instead of printing it.

    Yields
    ------
    list of str
        Filled when the block ends.
    """
    out: list[str] = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            yield out
        finally:
            out.extend(dict.fromkeys(str(w.message) for w in caught))


def failure_message(stage: str, sid: str, exc: BaseException, inputs: Sequence[Path], final: Path) -> str:
    """The message of a failed stage: what failed and why, where (for a programming error), the
    stage's inputs, and what was kept."""
    kept = "its previous outputs" if final.exists() else "no outputs (none before)"
    lines = [f"stage {stage} failed for {sid}: {exc}"]
    if not isinstance(exc, FootmsInputError):
        tb = traceback.extract_tb(exc.__traceback__)
        if tb:
            f = tb[-1]
            lines.append(f"  (raised at {f.filename}:{f.lineno} in {f.name}: {type(exc).__name__})")
    if inputs:
        lines.append("  inputs of this stage (fix the one named above):")
        lines.extend(f"    {p}" for p in inputs)
    lines.append(f"  {final}: {kept} kept; earlier stages untouched; later stages not run.")
    return "\n".join(lines)


def _stage_inputs(stage: Stage, ctx: StageContext) -> tuple[list[Path], dict[str, str]]:
    inputs = [Path(p) for p in stage.module.inputs(ctx)]
    absent = [p for p in inputs if not p.is_file()]
    if absent:
        raise FootmsInputError("input file(s) not found:\n    " + "\n    ".join(map(str, absent)))
    return inputs, files_hash(inputs)


def _execute(stage: Stage, ctx: StageContext, final: Path, key: Optional[str], record: Optional[dict],
             into: bool = False, command: Optional[str] = None) -> tuple[StageOutput, list[str], float]:
    """Run ``stage`` into a staging folder, write its provenance (``record`` not None), publish it.

    Returns (output, warnings, seconds). Raises what the stage raised (nothing published).
    """
    with staging(final) as tmp:
        started = datetime.now(timezone.utc).isoformat(timespec="seconds")
        tic = time.perf_counter()
        try:
            with collect_warnings() as caught:
                output = stage.module.run(ctx, tmp)
        except BaseException as exc:
            exc.footms_warnings = list(caught)  # the failed stage's warnings reach the report too
            raise
        seconds = time.perf_counter() - tic
        output.lines = [ln.replace(str(tmp), str(final)) for ln in output.lines]
        if record is not None:
            record.update({"key": key, "implementation": stage.implementation, "outputs": output_hashes(tmp),
                           "environment": environment(), "started": started, "seconds": round(seconds, 3),
                           "summary": output.summary or "", "warnings": sorted(set(caught)),
                           "command": command if command is not None else " ".join(sys.argv)})
            # paths inside the cohort relative to the stage folder: a moved cohort writes the same record
            write_provenance(tmp, relativize(record, final, ctx.cohort, keys=True))
        if into:
            publish_into(tmp, final)
        else:
            publish(tmp, final)
    return output, caught, seconds


def _key(stage: Stage, ctx: StageContext, in_hashes: Mapping[str, str], upstream: Mapping[str, str]) -> str:
    sections = {s: ctx.config.section(s) for s in stage.sections}
    choice = ctx.axes_choice_settings()
    if "build_foot" in stage.sections and choice:  # the config's axis choice builds the foot too
        sections["axes_choice"] = choice
    key = stage_key(stage.name, stage.implementation, sections, in_hashes, upstream, __version__, ctx.cohort)
    if ctx.options:  # a command's own inputs decide its outputs too
        key = stage_key(stage.name, stage.implementation, {**sections, "options": _plain(ctx.options)}, in_hashes,
                        upstream, __version__, ctx.cohort)
    return key


def _plain(obj):
    if isinstance(obj, Mapping):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    return str(obj) if isinstance(obj, Path) else obj


def _record(stage: Stage, ctx: StageContext, in_hashes, upstream) -> dict:
    rec = {"stage": stage.name, "subject": ctx.subject_id, "key": None, "implementation": stage.implementation,
           "config": {s: ctx.config.section(s) for s in stage.sections}, "inputs": in_hashes,
           "upstream": dict(upstream)}
    if ctx.options:
        rec["options"] = _plain(ctx.options)
    return rec


def _config(config) -> PipelineConfig:
    return config if isinstance(config, PipelineConfig) else load_config(config)


def run_subject(subject_dir, config: Union[None, str, os.PathLike, PipelineConfig] = None, *,
                until: Optional[str] = None, stages: Optional[Sequence[str]] = None, force: bool = False,
                trials: Optional[Mapping] = None, log: Optional[Callable[[str], None]] = None,
                raise_on_failure: bool = True, command: Optional[str] = None) -> RunReport:
    """Run the pipeline on one subject folder (see the module notes).

    Parameters
    ----------
    subject_dir : path
        The subject folder (``subject.yaml`` inside).
    config : path, PipelineConfig or None
        Pipeline config (None: the defaults).
    until : str, optional
        Last stage to run.
    stages : sequence of str, optional
        Stages to consider (default: the config's ``stages``).
    force : bool
        Run every stage even when unchanged.
    trials : mapping, optional
        Trial files per kind overriding subject.yaml's ``trials`` (from a study).
    log : callable(str), optional
        Called with a progress line as each stage starts and ends.
    raise_on_failure : bool
        Raise :class:`StageFailed` (default) or return the report with the failure.
    command : str, optional
        The command line recorded in the provenance (default: this process's ``sys.argv``; a
        cluster worker is given its client's).

    Returns
    -------
    RunReport
    """
    subject_dir = Path(os.path.abspath(subject_dir))  # outputs give cohort paths relative to themselves
    cfg = _config(config)
    if until is not None and until not in STAGE_ORDER:
        raise FootmsConfigError(f"--until {until!r}: unknown stage; stages are {', '.join(STAGE_ORDER)}")
    wanted = list(stages) if stages is not None else cfg.stages
    bad = [s for s in wanted if s not in STAGE_ORDER]
    if bad:
        raise FootmsConfigError(f"unknown stage(s) {', '.join(bad)}; stages are {', '.join(STAGE_ORDER)}")
    subject = subject_with_axes(load_subject(subject_dir).with_trials(trials), cfg)
    deriv = subject.derivatives()
    ctx = StageContext(subject, cfg)
    lines: list[str] = []

    def say(s: str) -> None:
        lines.append(s)
        if log is not None:
            log(s)

    # one run of a subject at a time; the debris of killed runs goes first
    with RunLock(deriv / LOCK_NAME, subject.id, command):
        sweep(deriv)
        return _run_stages(subject, deriv, ctx, wanted, until, force, raise_on_failure, command, say, lines,
                           plan=cfg.stages)


def _run_stages(subject: Subject, deriv: Path, ctx: StageContext, wanted, until, force: bool, raise_on_failure: bool,
                command, say, lines: list[str], plan: Sequence[str] = ()) -> RunReport:
    """The stages of :func:`run_subject` in order (its lock held).

    ``plan``: the config's stages. Those of them not ``wanted`` (``--stage``) are not run but
    checked: when up to date, the stages that are run use their outputs as a whole run would; when
    not, the stages that need them are blocked (never a silent fallback to another upstream).
    """
    failure = ""
    results: list[StageResult] = []
    keys: dict[str, str] = {}
    stop_at = STAGE_ORDER.index(until) if until else len(STAGE_ORDER) - 1
    failed = None
    skipped: set[str] = set()  # stages that do not apply to this subject (run or only checked)
    stale: set[str] = set()  # stages of the plan, not run here, without current outputs
    for i, name in enumerate(STAGE_ORDER):
        stage = STAGES[name]
        final = deriv / stage.folder
        if i > stop_at:
            results.append(StageResult(name, "excluded", folder=final, message="after --until"))
            continue
        if name not in wanted:
            later = any(STAGE_ORDER.index(w) > i for w in wanted)
            status = ""
            if name in plan and later and failed is None:  # its outputs may serve the stages run here
                status = _check_up_to_date(stage, ctx, final, keys, skipped, stale)
                if status not in ("up to date", "not applicable"):
                    stale.add(name)
            results.append(StageResult(name, "excluded", folder=final, key=keys.get(name),
                                       message="not in stages" + (f" ({status})" if status else "")))
            continue
        if failed is not None:
            results.append(StageResult(name, "blocked", folder=final, message=f"{failed} failed"))
            continue
        used, missing_up = _upstream(stage, keys, stale)
        if missing_up:
            if _only_skipped(missing_up, skipped):
                # its inputs do not exist for this subject: skipped with its upstream, not blocked
                skipped.add(name)
                results.append(StageResult(name, "not-applicable", folder=final,
                                           message=f"needs {', '.join(missing_up)} (skipped)"))
            else:
                old = [u for m in missing_up for u in m.split(" or ") if u in stale]
                hint = (f"; {', '.join(old)} not in this run and not up to date: run "
                        f"{'it' if len(old) == 1 else 'them'} too") if old else ""
                results.append(StageResult(name, "blocked", folder=final,
                                           message=f"needs {', '.join(missing_up)} (not run{hint})"))
            continue
        ctx.chosen[name] = used[0] if used else None
        ctx.used[name] = list(used)
        reason = stage.module.applicable(ctx)
        if reason:
            skipped.add(name)
            results.append(StageResult(name, "not-applicable", folder=final, message=reason))
            continue
        inputs: list[Path] = []
        running = False
        tic = time.perf_counter()
        try:
            inputs, in_hashes = _stage_inputs(stage, ctx)
            upstream = {u: keys[u] for u in used}
            key = _key(stage, ctx, in_hashes, upstream)
            if not force and _current(final, key, read_provenance(final)):
                keys[name] = key
                results.append(StageResult(name, "unchanged", folder=final, key=key))
                say(f"{subject.id} {name}: unchanged")
                continue
            say(f"{subject.id} {name}: running")
            running = True
            output, caught, seconds = _execute(stage, ctx, final, key, _record(stage, ctx, in_hashes, upstream),
                                               command=command)
        except Exception as exc:  # noqa: BLE001 - a stage may raise anything; report and stop
            msg = failure_message(name, subject.id, exc, inputs, final)
            results.append(StageResult(name, "failed", time.perf_counter() - tic, final,
                                       message=str(exc).splitlines()[0] if str(exc) else type(exc).__name__,
                                       warnings=list(getattr(exc, "footms_warnings", []))))
            failed = name
            failure = msg
            if running and not raise_on_failure:  # raised: the caller prints the message (once)
                say(msg)
            if raise_on_failure:
                raise StageFailed(msg, name, subject.id, exc) from exc
            continue
        keys[name] = key
        results.append(StageResult(name, "ran", seconds, final, key, output.summary or "", caught))
        say(f"{subject.id} {name}: done in {seconds:.2f} s")
    return RunReport(subject.id, deriv, results, lines, failure)


def _upstream(stage: Stage, keys: Mapping[str, str], stale: frozenset = frozenset()) -> tuple[list[str], list[str]]:
    """(upstream stages used, required upstream missing) of ``stage``, given the stages with a key.

    ``a|b``: the first of them with a key, unless an earlier one is ``stale`` (of the plan, not
    run, out of date): then it is missing; ``a?``: used with a key, missing when stale.
    """
    used, missing = [], []
    for entry in stage.upstream:
        if entry.endswith("?"):  # optional: used when part of the run
            if entry[:-1] in keys:
                used.append(entry[:-1])
            elif entry[:-1] in stale:
                missing.append(entry[:-1])
            continue
        hit = None
        for u in entry.split("|"):
            if u in keys:
                hit = u
                break
            if u in stale:
                break
        (used.append(hit) if hit else missing.append(entry.replace("|", " or ")))
    return used, missing


def _check_up_to_date(stage: Stage, ctx: StageContext, final: Path, keys: dict, skipped: set,
                      stale: frozenset = frozenset()) -> str:
    """Whether a stage of the config's stages that ``--stage`` leaves out has current outputs.

    When its key (inputs, settings, upstream keys) equals the one in its provenance and its
    outputs are intact, its key goes into ``keys`` so the stages that are run can use its
    outputs, and ``"up to date"`` is returned; otherwise ``"out of date"`` (or ``"not
    applicable"``, ``"not run yet"``) and the stages that need it are blocked. Nothing is run
    or written.
    """
    used, missing = _upstream(stage, keys, stale)
    if missing:
        if _only_skipped(missing, skipped):
            skipped.add(stage.name)
            return "not applicable"
        return "upstream not up to date"
    ctx.chosen[stage.name] = used[0] if used else None
    ctx.used[stage.name] = list(used)
    try:
        if stage.module.applicable(ctx):
            skipped.add(stage.name)
            return "not applicable"
        _, in_hashes = _stage_inputs(stage, ctx)
        key = _key(stage, ctx, in_hashes, {u: keys[u] for u in used})
    except Exception:  # noqa: BLE001 - inputs missing or unreadable: its outputs cannot be used
        return "out of date"
    old = read_provenance(final)
    if old is None:
        return "not run yet"
    if not _current(final, key, old):
        return "out of date"
    keys[stage.name] = key
    return "up to date"


def _only_skipped(missing: Sequence[str], skipped: set) -> bool:
    """Whether every missing upstream entry (``"a or b"``) names only stages that do not apply here."""
    return all(any(u in skipped for u in m.split(" or ")) for m in missing)


def _current(final: Path, key: str, record: Optional[Mapping]) -> bool:
    """Whether the stage folder ``final``, with its provenance ``record``, holds intact outputs of the
    stage run with ``key``."""
    return record is not None and record.get("key") == key and outputs_intact(final, record)


# ----------------------------------------------------------------- one stage as a command
@dataclass
class CommandResult:
    """What :func:`run_command` did: the outputs of each stage, the warnings, where they went."""

    outputs: dict[str, StageOutput]
    warnings: list[str]
    folder: Path
    context: Optional[StageContext] = None

    @property
    def lines(self) -> list[str]:
        """Every stage's console report, in order."""
        return [ln for out in self.outputs.values() for ln in out.lines]


def _present(subject: Subject, stage: str) -> bool:
    d = subject.derivatives(stage)
    if stage in ("attach", "torsion", "scale"):
        return subject.stage_model_path(stage).is_file()
    return d.is_dir() and any(d.iterdir())


def stage_context(subject: Union[Subject, str, os.PathLike], stages: Sequence[str], *,
                  config: Union[None, str, os.PathLike, PipelineConfig] = None,
                  overrides: Optional[Mapping] = None, options: Optional[Mapping] = None,
                  require: tuple[str, ...] = REQUIRE_ALL) -> StageContext:
    """The context of stages run by their command: the subject, the config with the command's options,
    and as upstream what the subject's derivatives hold (the newest model of torsion/attach).

    Parameters
    ----------
    subject : Subject or path
    stages : sequence of str
        The stages the command runs.
    config : path or PipelineConfig, optional
        Pipeline config (default: the defaults).
    overrides : mapping, optional
        Config values from the command's options (``{"attach": {"registration": "rigid"}}``).
    options : mapping, optional
        Command inputs that are not config options (:attr:`StageContext.options`; None values dropped).
    require : tuple of str
        What subject.yaml must give (:func:`footms.subject.load_subject`).
    """
    sub = subject if isinstance(subject, Subject) else load_subject(os.path.abspath(subject), require=require)
    cfg = _config(config).with_overrides({k: v for k, v in (overrides or {}).items() if v}, "command-line options")
    ctx = StageContext(subject_with_axes(sub, cfg), cfg,
                       options={k: v for k, v in (options or {}).items() if v is not None})
    latest = sub.latest_model_path()
    for name in stages:
        used = []
        for entry in STAGES[name].upstream:
            alts = entry.rstrip("?").split("|")
            if {"torsion", "attach"} & set(alts):
                hit = latest.parent.name if latest is not None and latest.parent.name in alts else None
            else:
                hit = next((u for u in alts if _present(sub, u)), None)
            if hit is not None:
                used.append(hit)
        ctx.chosen[name] = used[0] if used else None
        ctx.used[name] = used
    return ctx


def run_command(ctx: StageContext, stages: Sequence[str], out: Optional[os.PathLike] = None) -> CommandResult:
    """Run stages as their command does: always (no skipping), into ``out`` or the stage's folder.

    Into the stage's own folder (``out`` None, one stage) the outputs replace the old ones and get a
    provenance record, as in a staged run; into a folder given with ``--out`` the files are added
    (several stages: into one folder).

    Parameters
    ----------
    ctx : StageContext
        :func:`stage_context`.
    stages : sequence of str
    out : path, optional

    Returns
    -------
    CommandResult

    Raises
    ------
    FootmsInputError
        Bad input (the message names the file and the fix); nothing is published.
    """
    folder = Path(out) if out is not None else None
    # into the subject's derivatives: one run of the subject at a time, the debris of killed runs swept
    with RunLock(ctx.subject.derivatives() / LOCK_NAME, ctx.subject_id) if folder is None else nullcontext():
        return _command_stages(ctx, stages, folder)


def _command_stages(ctx: StageContext, stages: Sequence[str], folder: Optional[Path]) -> CommandResult:
    """The stages of :func:`run_command` (into ``folder``, None: their own folders)."""
    outputs, caught_all = {}, []
    for name in stages:
        stage = STAGES[name]
        own = folder is None
        final = ctx.stage_dir(name) if own else folder
        sweep(final.parent)
        inputs, in_hashes = _stage_inputs(stage, ctx)
        upstream = {u: (read_provenance(ctx.stage_dir(u)) or {}).get("key") for u in ctx.used.get(name, [])}
        record = _record(stage, ctx, in_hashes, upstream) if own else None
        key = _key(stage, ctx, in_hashes, upstream) if own else None
        output, caught, _ = _execute(stage, ctx, final, key, record, into=not own)
        outputs[name] = output
        caught_all.extend(w for w in caught if w not in caught_all)
    return CommandResult(outputs, caught_all, folder if folder is not None else ctx.stage_dir(stages[-1]), ctx)
