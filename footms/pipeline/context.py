"""What a stage sees: the subject, the merged config, the upstream stages it uses, and helpers on them.

A :class:`StageContext` is made by the runner (:func:`footms.pipeline.runner.run_subject`) for
every stage of a run, and by :func:`footms.pipeline.runner.stage_context` for one stage run from
the command line (``footms attach SUBJECT_DIR ...``). A stage reads its inputs through it, so the
command and the staged run read the same files with the same settings.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping, Optional

import numpy as np

from footms.analyses.functional_axes import functional_axes_from_spec, read_kinematics
from footms.data import resolve_model
from footms.foot.angles import foot_frames, parse_frame
from footms.foot.build import FootOptions, build_subject_foot
from footms.foot.segments import SHANK_BONES
from footms.foot.shank import ShankMeasures, shank_measures
from footms.foot.template import PhalanxTemplate
from footms.io.errors import FootmsInputError
from footms.io.osim import read_osim_quietly
from footms.model import Model
from footms.study.config import PipelineConfig
from footms.subject import Subject, WalkingTrial

__all__ = ["StageContext", "side_placeholders", "substitute_sides", "subject_with_axes"]


def side_placeholders(side: str) -> dict[str, str]:
    """The side placeholders of a config for a subject's ``side``.

    Returns
    -------
    dict
        ``{S}``/``{O}``: ``R``/``L`` of the scanned/other side, ``{s}``/``{o}``: ``r``/``l``.
    """
    right = side == "right"
    return {"{S}": "R" if right else "L", "{O}": "L" if right else "R", "{s}": "r" if right else "l",
            "{o}": "l" if right else "r"}


def substitute_sides(obj, table: Mapping[str, str]):
    """Replace the side placeholders (``{S}``, ``{O}``, ``{s}``, ``{o}``) in every string (keys too) of ``obj``."""
    if isinstance(obj, str):
        for k, v in table.items():
            obj = obj.replace(k, v)
        return obj
    if isinstance(obj, Mapping):
        return {substitute_sides(k, table): substitute_sides(v, table) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [substitute_sides(v, table) for v in obj]
    return obj


def subject_with_axes(subject: Subject, config: PipelineConfig) -> Subject:
    """``subject`` with the axis choice of the config's ``axes`` section merged under subject.yaml's
    ``axes`` (a joint subject.yaml names keeps its method; ``frame``/``scan_orientation`` likewise) and,
    when a joint uses its functional axis, the functional axes from ``axes.functional``
    (:func:`footms.analyses.functional_axes.functional_axes_from_spec`, scan frame).

    Raises
    ------
    FootmsInputError
        A joint is ``functional`` without ``axes.functional``, or the kinematics file is bad.
    """
    cfg = config.section("axes")
    own = subject.axes
    own = {"talocrural": own, "subtalar": own} if isinstance(own, str) else dict(own or {})
    merged = {k: cfg[k] for k in ("talocrural", "subtalar", "mtp") if cfg.get(k)}
    if cfg.get("frame") and cfg["frame"] != "model":
        merged["frame"] = cfg["frame"]
    if cfg.get("scan_orientation") and cfg["scan_orientation"] != "LPS":
        merged["scan_orientation"] = cfg["scan_orientation"]
    merged.update(own)
    if not merged:
        return subject
    functional = None
    if "functional" in merged.values():
        if not cfg.get("functional"):
            raise FootmsInputError(f"{subject.yaml_path}: a joint uses its functional axis but no kinematics is "
                                   "given. Fix: set axes.functional: KINEMATICS.yaml (bone poses or marker clusters)")
        spec = read_kinematics(subject.resolve(cfg["functional"]), subject.load_landmarks())
        functional = {j: (a.point, a.direction) for j, a in functional_axes_from_spec(spec).items()}
    return replace(subject, axes=merged, functional_axes=functional)


@dataclass
class StageContext:
    """A subject, its merged pipeline config and the upstream stages a stage uses.

    Attributes
    ----------
    subject : Subject
        The validated subject (a study's trial lists already applied, :meth:`Subject.with_trials`).
    config : PipelineConfig
        Defaults < config file < study overrides < subject overrides (< command-line options).
    chosen : dict
        stage -> the upstream stage it reads (the first of an ``a|b`` entry that is part of the
        run; None: none, e.g. a command run before attach).
    used : dict
        stage -> every upstream stage it uses (optional ones included).
    options : dict
        Command-line inputs that are not config options (extra mesh folders, a static trial, ...);
        empty in a staged run. A stage reads them with :meth:`option`.
    cache : dict
        What several stages of one run compute once (:meth:`shank`).
    """

    subject: Subject
    config: PipelineConfig
    chosen: dict = field(default_factory=dict)
    used: dict = field(default_factory=dict)
    options: dict = field(default_factory=dict)
    cache: dict = field(default_factory=dict, repr=False)

    # ------------------------------------------------------------ folders and settings
    @property
    def subject_dir(self) -> Path:
        """The subject folder, absolute."""
        return self.subject.folder.resolve()

    @property
    def subject_id(self) -> str:
        """The subject's id (``sub-01``)."""
        return self.subject.id

    @property
    def cohort(self) -> Path:
        """The cohort folder (stage keys hold input paths relative to it)."""
        return self.subject.cohort

    @property
    def derivatives(self) -> Path:
        """``<cohort>/derivatives/footms/<id>``."""
        return self.subject.derivatives()

    def stage_dir(self, stage: str) -> Path:
        """Final folder of a stage (an upstream stage's outputs are read from here)."""
        return self.subject.derivatives(stage)

    def section(self, name: str) -> dict:
        """A copy of one config section (``attach``, ``gait``, ...)."""
        return self.config.section(name)

    def option(self, name: str, default: Any = None) -> Any:
        """A command-line input that is not a config option (:attr:`options`)."""
        value = self.options.get(name)
        return default if value is None else value

    def sides(self) -> dict[str, str]:
        """:func:`side_placeholders` of the subject."""
        return side_placeholders(self.subject.side)

    def axes_frame(self) -> tuple[str, str]:
        """(frame, scan orientation) of the axis angles: the command's ``frame``/``scan_orientation``
        options, else subject.yaml ``axes`` (merged over the config's, :func:`subject_with_axes`),
        else the config's ``axes.frame`` (:func:`footms.foot.angles.parse_frame`)."""
        cfg = self.section("axes")
        own = self.subject.axes if isinstance(self.subject.axes, Mapping) else {}
        frame, orient = parse_frame({"frame": own.get("frame", cfg.get("frame", "model")),
                                     "scan_orientation": own.get("scan_orientation", cfg.get("scan_orientation", "LPS"))})
        return self.option("frame", frame), self.option("scan_orientation", orient)

    def axes_choice_settings(self) -> dict:
        """The pipeline config's axis choice for the build (``axes.talocrural``/``subtalar``/``mtp``
        and ``axes.functional`` when set): part of the content key of the stages that build the foot."""
        cfg = self.section("axes")
        return {k: cfg[k] for k in ("talocrural", "subtalar", "mtp", "functional") if cfg.get(k)}

    def subst(self, obj):
        """``obj`` with the side placeholders replaced (:func:`substitute_sides`)."""
        return substitute_sides(obj, self.sides())

    # ------------------------------------------------------------ models
    def model_path(self, stage: str) -> Path:
        """The model a stage writes (:meth:`Subject.stage_model_path`)."""
        return self.subject.stage_model_path(stage)

    def chosen_model_path(self, stage: str) -> Optional[Path]:
        """The model of the upstream stage ``stage`` reads (None: that stage reads none)."""
        up = self.chosen.get(stage)
        return self.model_path(up) if up in ("torsion", "attach", "scale") else None

    @staticmethod
    def read_model(path) -> Model:
        """Read an .osim model (the reader's notes are not repeated: the stage that wrote it said them)."""
        return read_osim_quietly(path)

    def generic_model(self) -> str:
        """The generic leg: the command's ``--generic``, else subject.yaml ``generic_model``, else the
        config's ``attach.generic_model`` (an .osim path or an embedded name)."""
        return (self.option("generic_model") or self.subject.generic_model
                or self.section("attach").get("generic_model"))

    def generic_files(self) -> list[Path]:
        """The generic model file (:meth:`generic_model`), as an input of the stage.

        Raises
        ------
        FootmsInputError
            The model is neither an .osim file nor an embedded name.
        """
        spec = self.generic_model()
        try:
            return [Path(resolve_model(spec))]
        except Exception as exc:  # noqa: BLE001 - reported as a missing input
            raise FootmsInputError(f"attach.generic_model {spec!r}: {exc}") from exc

    def foot_options(self) -> FootOptions:
        """FootOptions of the subject from the ``build_foot`` section (a value in subject.yaml wins,
        a command-line option wins over both)."""
        cfg = self.section("build_foot")
        sub = self.subject
        over: dict[str, Any] = {
            "toes_volume_ratio": cfg["toes_volume_ratio"],
            "toes_length_ratio": cfg["toes_length_ratio"],
            "max_floor_tilt_deg": cfg["max_floor_tilt_deg"],
            "min_separation": cfg["min_separation_mm"] * 1e-3,
            "midtarsal": cfg.get("midtarsal", "chopart"),
            # plausibility gates (config null: off)
            "max_bone_gap": None if cfg.get("max_bone_gap_mm") is None else cfg["max_bone_gap_mm"] * 1e-3,
            "max_landmark_distance": (None if cfg.get("max_landmark_distance_mm") is None
                                      else cfg["max_landmark_distance_mm"] * 1e-3),
        }
        for key in ("foot_mass_fraction", "inertia"):
            if key not in sub.raw:
                over[key] = cfg[key]
        if "floor" not in (sub.scan_to_model or {}):
            over["floor"] = cfg["floor"]
        if self.option("inertia") is not None:
            over["inertia"] = self.option("inertia")
        if self.option("phalanx_template") is not None and "phalanges" not in sub.bones:
            over["phalanx_template"] = PhalanxTemplate.from_opensim_geometry(self.option("phalanx_template"),
                                                                             sub.side)
        return sub.foot_options(**over)

    # ------------------------------------------------------------ shank bones
    def has_shank_bones(self, *bones: str) -> bool:
        """Whether subject.yaml lists these shank bones (default: tibia and fibula)."""
        return all(b in self.subject.bones for b in (bones or SHANK_BONES))

    def model_rotation(self) -> np.ndarray:
        """(3, 3) float: the built foot's model axes (rows) in scan coordinates, from the build-foot
        stage's ``foot.yaml``, else the foot built now."""
        f = self.stage_dir("build-foot") / "foot.yaml"
        if f.is_file():
            return np.asarray(foot_frames(f)["model"], float)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return np.asarray(build_subject_foot(self.subject, self.foot_options()).frame.rotation, float)

    def shank(self) -> Optional[ShankMeasures]:
        """Tibia length and tibial torsion measured on the subject's tibia and fibula meshes
        (:func:`footms.foot.shank.shank_measures`), or None when subject.yaml lists no tibia."""
        if "shank" not in self.cache:
            if not self.has_shank_bones("tibia"):
                self.cache["shank"] = None
            else:
                bones = self.subject.load_bones()
                tib = bones["tibia"][0]
                fib = bones["fibula"][0] if bones.get("fibula") else None
                self.cache["shank"] = shank_measures(tib, fib, self.model_rotation(), self.subject.side)
        return self.cache["shank"]

    # ------------------------------------------------------------ trials
    def walking_trials(self) -> list[WalkingTrial]:
        """The subject's walking trials, ``gait.trials`` of them."""
        return self.subject.walking_trials(self.section("gait")["trials"])

    def static_file(self) -> Optional[Path]:
        """The static trial file: the command's ``static`` option, else subject.yaml's."""
        st = self.option("static")
        return Path(st) if st is not None else self.subject.static_trial()

    def static_markers(self):
        """The static trial's markers (:meth:`Subject.static_markers` of the command's ``static``
        option, else subject.yaml's), or None without one."""
        return self.subject.static_markers(self.option("static"))

    def marker_set_file(self) -> Optional[Path]:
        """The OpenSim MarkerSet merged before scaling (``scale.marker_set_file``, else
        subject.yaml ``trials.marker_set``), or None."""
        name = self.section("scale").get("marker_set_file") or self.subject.trials.get("marker_set")
        return None if not name else self.subject.resolve(name)

    def torsion_names(self) -> Optional[dict]:
        """The static trial's knee and ankle marker names of ``torsion`` (R/L prefix of the
        scanned side added), or None for the common names.

        Raises
        ------
        FootmsInputError
            A marker pair that is not two names.
        """
        cfg = self.section("torsion")
        S = self.sides()["{S}"]
        names = {}
        for key, roles in (("knee_markers", ("knee_lateral", "knee_medial")),
                           ("ankle_markers", ("ankle_lateral", "ankle_medial"))):
            v = cfg.get(key)
            if v:
                if len(v) != 2:
                    raise FootmsInputError(f"torsion.{key}: give two markers (lateral, medial), got {v!r}")
                names.update({r: S + n for r, n in zip(roles, v)})
        for role in ("knee_lateral", "knee_medial", "ankle_lateral", "ankle_medial"):
            if self.option(role):
                names[role] = self.option(role)
        return names or None

    def body_mass(self) -> float:
        """The subject's body mass, kg.

        Raises
        ------
        FootmsInputError
            subject.yaml gives none.
        """
        if self.subject.body_mass is None or not np.isfinite(self.subject.body_mass):
            raise FootmsInputError(f"{self.subject.yaml_path}: no body_mass (kg). Fix: add body_mass to "
                                   "subject.yaml")
        return float(self.subject.body_mass)
