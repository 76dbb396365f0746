"""Study files: a study config read, validated and its subjects resolved, the demo or real-feet cohort
generated first when the file asks for it (``generate:``).

Kept apart from :mod:`footms.study.config` (schemas, pipeline configs) so that a stage command, which
needs a pipeline config, does not import the cohort generators (the demo cohort, the foot builder).
"""
from __future__ import annotations

from pathlib import Path
from typing import Mapping, Optional

from footms.datasets.demo import make_demo_cohort
from footms.datasets.real_feet import SUBJECTS, make_real_feet_cohort, shared_data_dir
from footms.study.config import (PIPELINE_SCHEMA, STUDY_SCHEMA, FootmsConfigError, PipelineConfig, Study,
                                 StudySubject, deep_merge, defaults, load_config, read_config_file, suggest_key,
                                 validate)

__all__ = ["load_study", "subject_run_settings"]


_SUBJECT_KEYS = ("id", "group", "trials", "overrides", "folder")


def load_study(path, *, generate: bool = True) -> Study:
    """Read and validate a study config; subjects resolved (all problems listed at once).

    With ``generate`` and ``generate: demo`` in the file, a missing
    ``subjects_dir`` is filled with the demo cohort first; with ``generate:
    real-feet`` the two real-feet subjects are written (or left as they are
    when up to date) from the shared data (:mod:`footms.datasets.real_feet`).
    """
    path = Path(path)
    raw = read_config_file(path, "study config")
    validate(raw, STUDY_SCHEMA, str(path), path.parent)
    data = deep_merge(defaults(STUDY_SCHEMA), raw)
    name = data.get("name") or path.stem
    sdir = Path(str(data.get("subjects_dir") or ".")).expanduser()
    if not sdir.is_absolute():
        sdir = (path.parent / sdir).resolve()
    if data.get("generate") == "demo" and generate and not any(sdir.glob("sub-*/subject.yaml")):
        make_demo_cohort(sdir, study_config=False)
    if data.get("generate") == "real-feet" and generate:
        ids = [str(e["id"] if isinstance(e, Mapping) else e) for e in (data.get("subjects") or SUBJECTS)]
        make_real_feet_cohort(sdir, shared_data_dir(data.get("shared_data"), path.parent),
                              subjects=[i for i in ids if i in SUBJECTS])
    if not sdir.is_dir():
        raise FootmsConfigError(f"{path}: subjects_dir: folder not found: {sdir}. Fix: correct subjects_dir "
                                "(relative to the study file)" + ("" if data.get("generate") else
                                                                  " or add `generate: demo`"))
    problems = []
    if data.get("overrides"):
        try:
            validate(data["overrides"], PIPELINE_SCHEMA, f"{path}: overrides")
        except FootmsConfigError as exc:
            problems.append(str(exc))
    subjects: list[StudySubject] = []
    entries = data.get("subjects")
    if entries is None:
        entries = sorted(p.parent.name for p in sdir.glob("sub-*/subject.yaml"))
        if not entries:
            problems.append(f"subjects: none given and no sub-*/subject.yaml in {sdir}")
    seen = set()
    for i, e in enumerate(entries):
        where = f"subjects[{i}]"
        if isinstance(e, str):
            e = {"id": e}
        if not isinstance(e, Mapping) or "id" not in e:
            problems.append(f"{where}: expected a subject id or a mapping with `id`, got {e!r}")
            continue
        unknown = [k for k in e if k not in _SUBJECT_KEYS]
        for k in unknown:
            problems.append(f"{where}.{k}: unknown key{suggest_key(k, _SUBJECT_KEYS)}; known keys: "
                            f"{', '.join(_SUBJECT_KEYS)}")
        sid = str(e["id"])
        if sid in seen:
            problems.append(f"{where}: subject {sid} listed twice")
        seen.add(sid)
        folder = Path(str(e.get("folder", sid)))
        folder = folder if folder.is_absolute() else sdir / folder
        if not (folder / "subject.yaml").is_file():
            problems.append(f"{where}: subject folder {folder} has no subject.yaml")
        over = e.get("overrides") or {}
        if over:
            try:
                validate(over, PIPELINE_SCHEMA, f"{where}.overrides")
            except FootmsConfigError as exc:
                problems.append(str(exc))
        subjects.append(StudySubject(sid, folder, e.get("group"), dict(e.get("trials") or {}), dict(over)))
    if problems:
        raise FootmsConfigError(f"{path}: {len(problems)} problem(s):\n  - " + "\n  - ".join(problems))
    cfg = data.get("config")
    cfg_path = None
    if cfg:
        cfg_path = Path(cfg).expanduser()
        cfg_path = cfg_path if cfg_path.is_absolute() else (path.parent / cfg_path).resolve()
    return Study(str(name), path.resolve(), data, sdir, cfg_path, subjects)


def subject_run_settings(subject_dir, config_file=None, study_file=None) -> tuple[PipelineConfig, Optional[dict],
                                                                                  Optional[str]]:
    """The pipeline config, trial lists and ``until`` of ``footms run SUBJECT_DIR [--config] [--study]``.

    With a study, its pipeline config (``config_file`` replaces it), overrides, stages and the
    subject's trials and overrides apply; else ``config_file`` (None: the defaults).

    Returns
    -------
    (PipelineConfig, dict or None, str or None)
    """
    if study_file is None:
        return load_config(config_file), None, None
    study = load_study(study_file)
    if config_file is not None:  # --config replaces the study's pipeline config
        study.config_path = Path(config_file).resolve()
    me = next((s for s in study.subjects if s.folder.resolve() == Path(subject_dir).resolve()), None)
    return study.pipeline_config(me), (me.trials if me is not None else None), study.data.get("until")
