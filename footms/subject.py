"""The subject folder: the only module that knows where a subject's files are (subjects/README.md).

A cohort is a folder of subject folders named BIDS-like (``sub-01``, ...).
:func:`load_subject` reads and validates ``subject.yaml``, listing every
problem at once (unknown bone names, missing files, bad values); the meshes
and landmarks are read on demand (:meth:`Subject.load_bones`,
:meth:`Subject.load_landmarks`). Everything else a command needs from a
subject folder comes from its :class:`Subject`, built here from its entities
(cohort, id, stage) the way fMRIPrep's DerivativesDataSink builds every
output path in one place:

* trials: :meth:`Subject.static_trial`, :meth:`Subject.walking_trials`
  (:class:`WalkingTrial`: markers, GRF, pressure), :meth:`Subject.pressure_for`,
  :meth:`Subject.find_trial` (a trial named on the command line);
* derived files: :meth:`Subject.derivatives` (``<cohort>/derivatives/footms/<id>/<stage
  folder>/``), :meth:`Subject.stage_model_path` (the model a stage writes),
  :meth:`Subject.latest_model_path`; :func:`derivatives_root` (the cohort's
  ``derivatives/footms``, where a study writes its report);
* inputs: :meth:`Subject.input_files` (what the foot is built from).
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping, Optional

import numpy as np
import trimesh

from footms.foot.alignment import model_frame_from_matrix
from footms.foot.build import FootOptions
from footms.foot.inertia import SegmentDimensions
from footms.foot.segments import SHANK_BONES
from footms.foot.template import PhalanxTemplate
from footms.io.errors import FootmsInputError
from footms.io.yaml_io import read_yaml
from footms.io.external_loads import read_external_loads
from footms.io.landmarks import LANDMARK_UNITS, read_landmarks
from footms.io.meshes import PLAUSIBLE_EXTENT_M, PLAUSIBLE_SHANK_EXTENT_M, UNIT_SCALE, read_mesh
from footms.io.trials import read_markers

__all__ = ["BoneSource", "Subject", "WalkingTrial", "load_subject", "derivatives_root", "stage_folder", "SUBJECT_FILE",
           "KNOWN_KEYS", "FOOT_MODELS", "STAGE_FOLDERS", "PRESSURE_EXTENSIONS", "TRIAL_EXTENSIONS", "REQUIRE_ALL",
           "REQUIRE_MESHES", "REQUIRE_TRIALS"]

SUBJECT_FILE = "subject.yaml"
ID_PATTERN = re.compile(r"^sub-[A-Za-z0-9]+$")
#: pipeline stage -> its folder under ``derivatives/footms/<id>/`` (other stages: their own name)
STAGE_FOLDERS = {"build-foot": "foot"}
#: file endings of a pressure recording found next to a trial (``<stem>_pressure<ext>``)
PRESSURE_EXTENSIONS = (".npz", ".h5", ".hdf5", ".csv", ".txt", ".asf")
#: file endings tried for a trial named without one
TRIAL_EXTENSIONS = (".trc", ".c3d")
#: what :func:`load_subject` requires: everything (a foot is built) ...
REQUIRE_ALL = ("id", "side", "body_mass", "mesh_units", "bones", "landmarks")
#: ... the meshes (landmarks are proposed on them: the landmark file may not exist yet) ...
REQUIRE_MESHES = ("id", "side", "body_mass", "mesh_units", "bones")
#: ... or the id (trial-level commands: pgrf, power); what is given is always validated
REQUIRE_TRIALS = ("id",)

_BONES = (
    "talus", "calcaneus", "navicular", "cuboid", "medial_cuneiform", "intermediate_cuneiform",
    "lateral_cuneiform", "metatarsal1", "metatarsal2", "metatarsal3", "metatarsal4", "metatarsal5",
)
#: optional: the toe phalanges (a list), and the shank bones the scan may cover (malleoli, tibia length,
#: tibial torsion on the bones, :mod:`footms.foot.shank`)
_OPTIONAL_BONES = ("phalanges", "tibia", "fibula")

KNOWN_KEYS = {
    "id", "group", "side", "body_mass", "height", "mesh_units", "landmark_units", "bones", "landmarks",
    "scan_to_model", "phalanx_template", "inertia", "foot_mass_fraction", "segment_dimensions", "trials",
    "notes", "age", "sex", "axes", "foot", "generic_model",
}
#: ``foot.model`` values: the five-segment foot (default) or the 26-bone Glasgow-Maastricht foot
FOOT_MODELS = ("five_segment", "gm26")
_FOOT_KEYS = {"model", "rhythms", "contact", "template", "template_landmarks"}


@dataclass
class BoneSource:
    """One mesh file of a bone, with the translation (mesh units) that puts it in the scan frame."""

    bone: str
    path: Path
    translation: np.ndarray = field(default_factory=lambda: np.zeros(3))
    label: str = ""


@dataclass
class Subject:
    """A validated subject.yaml (paths resolved, numbers checked).

    Attributes
    ----------
    id : str
        BIDS-like ``sub-<label>``.
    side : str
        The scanned foot, ``right`` or ``left``.
    body_mass : float or None
        kg (None only when loaded with :data:`REQUIRE_TRIALS` and not given).
    mesh_units, landmark_units : str
        ``m`` or ``mm`` of the mesh and landmark files.
    bones : dict of str to list of BoneSource
        Mesh files per bone.
    landmarks_path, yaml_path : Path
        The landmark file (scan frame) and subject.yaml.
    height : float or None
        m.
    trials : dict
        ``static``, ``walking``, ``pressure``, ``marker_set`` entries as written (paths relative to
        the folder); see :meth:`walking_trials`.
    raw : dict
        The YAML document.
    """

    id: str
    side: str
    body_mass: Optional[float]
    mesh_units: str
    bones: dict[str, list[BoneSource]]
    landmarks_path: Path
    yaml_path: Path
    height: Optional[float] = None
    group: Optional[str] = None
    landmark_units: Optional[str] = None
    scan_to_model: Optional[dict] = None
    phalanx_template: Optional[Path] = None
    inertia: str = "auto"
    foot_mass_fraction: float = 0.014
    segment_dimensions: Optional[dict] = None
    trials: dict[str, Any] = field(default_factory=dict)
    axes: Optional[Any] = None  # "landmark"/"morphological", or per joint {talocrural: ..., subtalar: ...}
    foot_model: str = "five_segment"
    #: the ``foot:`` section (``rhythms``, ``contact`` for gm26; parsed by footms.foot.gm26)
    foot_settings: dict[str, Any] = field(default_factory=dict)
    #: joint -> (point, direction) of its functional axis, scan frame, m (set by the pipeline from
    #: ``axes.functional``; used by the build for ``axes: {joint: functional}``)
    functional_axes: Optional[dict] = None
    #: the generic leg this subject's foot is attached to (``generic_model``: an .osim path, resolved
    #: against the subject folder, or an embedded name); None: the config's ``attach.generic_model``
    generic_model: Optional[str] = None
    raw: dict[str, Any] = field(default_factory=dict, repr=False)

    @property
    def folder(self) -> Path:
        """The subject folder (where subject.yaml is)."""
        return self.yaml_path.parent

    def load_bones(self) -> dict[str, list[trimesh.Trimesh]]:
        """Every bone mesh, in metres, in the scan frame (``mesh.metadata['label']`` set)."""
        scale = UNIT_SCALE[self.mesh_units]
        out: dict[str, list[trimesh.Trimesh]] = {}
        for bone, sources in self.bones.items():
            out[bone] = []
            for src in sources:
                m = read_mesh(src.path, self.mesh_units,
                              extent_m=PLAUSIBLE_SHANK_EXTENT_M if bone in SHANK_BONES else PLAUSIBLE_EXTENT_M)
                if np.any(src.translation):
                    m.apply_translation(np.asarray(src.translation, float) * scale)
                m.metadata["label"] = src.label
                m.metadata["open_warned"] = not m.is_watertight
                out[bone].append(m)
        return out

    def load_landmarks(self) -> dict[str, np.ndarray]:
        """The landmarks of the landmark file, scan frame, m."""
        return read_landmarks(self.landmarks_path, self.landmark_units or self.mesh_units)

    def foot_options(self, **overrides) -> FootOptions:
        """:class:`footms.foot.build.FootOptions` from this subject.yaml (``overrides`` win)."""
        kw: dict[str, Any] = {"inertia": self.inertia, "foot_mass_fraction": self.foot_mass_fraction}
        if self.segment_dimensions is not None:
            kw["segment_dimensions"] = SegmentDimensions.from_mapping(
                self.segment_dimensions, f"{self.yaml_path}: segment_dimensions")
        s2m = self.scan_to_model or {}
        if "matrix" in s2m or "rotation" in s2m:
            frame = model_frame_from_matrix(s2m.get("matrix"), s2m.get("rotation"),
                                            _translation_m(s2m, self.mesh_units),
                                            f"{self.yaml_path}: scan_to_model")
            kw["scan_to_model"] = frame.matrix
        if "up" in s2m:
            kw["up"] = np.asarray(s2m["up"], float)
        if "floor" in s2m:
            kw["floor"] = str(s2m["floor"])
        if self.phalanx_template is not None and "phalanges" not in self.bones:
            kw["phalanx_template"] = PhalanxTemplate.from_opensim_geometry(self.phalanx_template, self.side)
        kw.update(overrides)
        return FootOptions(**kw)

    # ------------------------------------------------------------ derived files
    @property
    def cohort(self) -> Path:
        """The cohort folder (the parent of the subject folder), absolute."""
        return self.folder.resolve().parent

    def derivatives(self, stage: Optional[str] = None) -> Path:
        """``<cohort>/derivatives/footms/<id>``, or its folder of ``stage`` (:data:`STAGE_FOLDERS`).

        Parameters
        ----------
        stage : str, optional
            A pipeline stage (``build-foot``, ``attach``, ...) or another command's folder name
            (``landmarks``, ``sensitivity``, ``power``).

        Returns
        -------
        Path
            Absolute folder path (not created).
        """
        root = derivatives_root(self.cohort) / self.id
        return root if stage is None else root / stage_folder(stage)

    def stage_model_path(self, stage: str) -> Path:
        """The model file a stage writes: ``attach/<id>_attached.osim``, ``torsion/<id>_torsion.osim``,
        ``scale/<id>_scaled.osim``, ``export/<id>.osim`` (not checked to exist)."""
        names = {"attach": f"{self.id}_attached.osim", "torsion": f"{self.id}_torsion.osim",
                 "scale": f"{self.id}_scaled.osim", "export": f"{self.id}.osim"}
        if stage not in names:
            raise ValueError(f"stage {stage!r} writes no model; stages with a model: {', '.join(names)}")
        return self.derivatives(stage) / names[stage]

    def latest_model_path(self) -> Optional[Path]:
        """The newest personalized model: the torsion stage's when written (and not older than the
        attach output it was made from), else the attach stage's, else None."""
        tor, att = self.stage_model_path("torsion"), self.stage_model_path("attach")
        if tor.is_file() and (not att.is_file() or tor.stat().st_mtime >= att.stat().st_mtime):
            return tor
        return att if att.is_file() else None

    @property
    def gm26_template(self) -> Optional[Path]:
        """The template subject's folder of gm26 template scaling (``foot.template``), or None."""
        t = self.foot_settings.get("template")
        return self.resolve(t) if t else None

    @property
    def template_landmarks_path(self) -> Optional[Path]:
        """``foot.template_landmarks``: the surface landmarks on the template's scan, or None."""
        t = self.foot_settings.get("template_landmarks")
        return self.resolve(t) if t else None

    def input_files(self) -> list[Path]:
        """subject.yaml, the landmark file, every mesh file and the phalanx template files (what the
        foot is built from); with gm26 template scaling also the template subject's and its landmarks."""
        files = [self.yaml_path, self.landmarks_path]
        if self.gm26_template is not None:
            files += load_subject(self.gm26_template).input_files() + [self.template_landmarks_path]
        for sources in self.bones.values():
            files.extend(s.path for s in sources)
        if self.phalanx_template is not None and "phalanges" not in self.bones:
            files.extend(sorted(p for p in Path(self.phalanx_template).glob("*") if p.is_file()))
        return [Path(f) for f in files if f is not None]

    # ------------------------------------------------------------ trials
    def with_trials(self, trials: Optional[Mapping]) -> "Subject":
        """A copy whose trials of the kinds in ``trials`` (a study's list) replace subject.yaml's."""
        if not trials:
            return self
        return replace(self, trials={**self.trials, **dict(trials)})

    def resolve(self, value) -> Path:
        """A path written in subject.yaml (or a study): absolute as it is, else relative to the folder."""
        p = Path(str(value)).expanduser()
        return p if p.is_absolute() else self.folder.resolve() / p

    def trial_files(self, kind: str) -> list[Path]:
        """Marker files of a trial kind (``static``, ``walking``, ...); a mapping entry gives its
        ``file`` or ``markers``."""
        val = self.trials.get(kind)
        if val is None:
            return []
        out = []
        for it in (val if isinstance(val, list) else [val]):
            if isinstance(it, Mapping):
                it = it.get("file") or it.get("markers")
            if it is not None:
                out.append(self.resolve(it))
        return out

    def static_trial(self) -> Optional[Path]:
        """The static trial (``trials.static``), or None."""
        files = self.trial_files("static")
        return files[0] if files else None

    def static_markers(self, static=None):
        """The static trial's markers (:class:`footms.io.trc.MarkerTrial`, model frame, m), or None.

        Parameters
        ----------
        static : path, optional
            A static trial given on the command line (relative to the subject folder); default
            ``trials.static`` of subject.yaml.

        Raises
        ------
        FootmsInputError
            The file does not exist (the message names it and the fix).
        """
        p = self.resolve(static) if static is not None else self.static_trial()
        if p is None:
            return None
        if not p.is_file():
            raise FootmsInputError(f"{self.yaml_path}: static trial {p} not found. Fix: correct trials.static "
                                   "or pass the file.")
        return read_markers(p)

    def pressure_for(self, stem: str) -> Optional[Path]:
        """The pressure recording of a walking trial: ``trials.pressure.<stem>``, else
        ``<stem>_pressure.npz`` (:data:`PRESSURE_EXTENSIONS`) in the subject folder, else None."""
        pres = self.trials.get("pressure")
        if isinstance(pres, Mapping) and stem in pres:
            return self.resolve(pres[stem])
        return next((p for p in (self.folder.resolve() / f"{stem}_pressure{e}" for e in PRESSURE_EXTENSIONS)
                     if p.is_file()), None)

    def walking_trials(self, limit: Optional[int] = None) -> list["WalkingTrial"]:
        """The walking trials (``trials.walking``), the first ``limit`` of them.

        An entry is a path (``walk1.trc``: GRF ``walk1_grf.xml`` + ``walk1_grf.mot`` next to it
        when there; ``walk1.c3d``: its force plates) or a mapping ``{markers: walk1.trc, grf:
        walk1_grf.xml, pressure: walk1_pressure.npz}`` (``grf``: an ExternalLoads .xml, whose
        datafile holds the data, or a GRF .mot/.sto applied by ``<stem>_grf.xml``; ``file`` is a
        synonym of ``markers``). The pressure recording: :meth:`pressure_for`.

        Raises
        ------
        FootmsInputError
            An entry with unknown keys, no markers file, or a ``grf`` given with a .c3d.
        """
        val = self.trials.get("walking")
        if val is None:
            return []
        items = val if isinstance(val, list) else [val]
        return [self._walking_trial(it) for it in items[:limit]]

    def _walking_trial(self, it) -> "WalkingTrial":
        spec = dict(it) if isinstance(it, Mapping) else {"markers": it}
        unknown = set(spec) - {"markers", "file", "grf", "pressure"}
        if unknown:
            raise FootmsInputError(f"{self.yaml_path}: walking trial {it!r}: unknown key(s) "
                                   f"{', '.join(sorted(unknown))}; use markers, grf, pressure")
        mk = spec.get("markers") or spec.get("file")
        if mk is None:
            raise FootmsInputError(f"{self.yaml_path}: walking trial {it!r} names no markers file")
        wt = self._trial_at(self.resolve(mk), spec.get("grf"))
        if spec.get("pressure") is not None:
            wt.pressure = self.resolve(spec["pressure"])
        return wt

    def _trial_at(self, markers: Path, grf=None) -> "WalkingTrial":
        wt = WalkingTrial(markers)
        if not wt.is_c3d:
            xml, mot = markers.with_name(f"{markers.stem}_grf.xml"), markers.with_name(f"{markers.stem}_grf.mot")
            if grf is not None:
                g = self.resolve(grf)
                if g.suffix.lower() == ".xml":
                    wt.loads = g
                else:
                    wt.loads, wt.data = xml, g
            else:
                wt.loads = xml if xml.is_file() else None
                wt.data = mot if (wt.loads is not None and mot.is_file()) else None
        elif grf is not None:
            raise FootmsInputError(f"{self.yaml_path}: walking trial {markers.name}: a .c3d carries its "
                                   "own force plates; give no grf: with it")
        wt.pressure = self.pressure_for(wt.stem)
        return wt

    def find_trial(self, name: str) -> "WalkingTrial":
        """A trial named on the command line: a walking trial of subject.yaml with that stem or file
        name, else the file ``name`` (as given, or in the subject folder, with or without
        :data:`TRIAL_EXTENSIONS`) with its GRF and pressure found as for a walking trial.

        Raises
        ------
        FootmsInputError
            No such trial (the message lists where it was looked for).
        """
        for wt in self.walking_trials():
            if name in (wt.stem, wt.markers.name, str(wt.markers)):
                return wt
        folder = self.folder.resolve()
        cands = [Path(name), folder / name] + [folder / f"{name}{ext}" for ext in TRIAL_EXTENSIONS]
        for c in cands:
            if c.is_file():
                return self._trial_at(c.resolve() if not c.is_absolute() else c)
        raise FootmsInputError(f"{self.folder}: no trial {name!r} (looked for {', '.join(str(c) for c in cands)})")


@dataclass
class WalkingTrial:
    """One walking trial of a subject: markers (.trc/.c3d), its GRF (ExternalLoads .xml + data) and pressure.

    Attributes
    ----------
    markers : Path
        Marker trajectories (.trc) or the whole trial (.c3d: markers, force plates, events).
    loads : Path or None
        ExternalLoads .xml of the GRF (None: a .c3d's plates, or no GRF).
    data : Path or None
        GRF data (.mot/.sto); None: the ExternalLoads' datafile.
    pressure : Path or None
        Plantar pressure recording of the scanned foot.
    """

    markers: Path
    loads: Optional[Path] = None
    data: Optional[Path] = None
    pressure: Optional[Path] = None

    @property
    def stem(self) -> str:
        """The trial name (file stem): output files are ``<stem>_<stage>...``."""
        return self.markers.stem

    @property
    def is_c3d(self) -> bool:
        """Whether the markers file is a C3D (it then carries the force plates)."""
        return self.markers.suffix.lower() == ".c3d"

    @property
    def has_grf(self) -> bool:
        """Whether the trial has ground reaction forces (a .c3d, or an ExternalLoads file)."""
        return self.is_c3d or self.loads is not None

    def files(self) -> list[Path]:
        """The files this trial reads (hashed by the stages using it)."""
        out = [self.markers] + [p for p in (self.loads, self.data, self.pressure) if p is not None]
        if self.loads is not None and self.data is None and self.loads.is_file():
            try:
                df = read_external_loads(self.loads, require_datafile=False).datafile
            except FootmsInputError:
                df = None
            if df is not None:
                out.append(Path(df))
        return out


def stage_folder(stage: str) -> str:
    """The folder of a stage (or command) under ``derivatives/footms/<id>/`` (:data:`STAGE_FOLDERS`)."""
    return STAGE_FOLDERS.get(stage, stage)


def derivatives_root(cohort) -> Path:
    """``<cohort>/derivatives/footms``: every subject's and study's derived files go under it."""
    return Path(cohort) / "derivatives" / "footms"


def _translation_m(s2m: dict, units: str):
    t = s2m.get("translation")
    if t is None:
        return None
    tu = s2m.get("units", "m")
    return np.asarray(t, float) * UNIT_SCALE.get(tu, 1.0)


def _resolve(folder: Path, p) -> Path:
    q = Path(str(p)).expanduser()
    return q if q.is_absolute() else (folder / q)


def _bone_entries(bone: str, value, folder: Path, problems: list[str]) -> list[BoneSource]:
    """str | [str | mapping] | mapping(file/files, translation) -> BoneSource list."""
    items = value if isinstance(value, list) else [value]
    out = []
    for k, item in enumerate(items):
        trans = np.zeros(3)
        if isinstance(item, dict):
            unknown = sorted(set(item) - {"file", "files", "translation"})
            if unknown:
                problems.append(f"bones.{bone}: unknown key(s) {', '.join(unknown)} (use file/files, translation)")
            if "translation" in item:
                try:
                    trans = np.asarray(item["translation"], float).reshape(3)
                except (TypeError, ValueError):
                    problems.append(f"bones.{bone}: translation {item['translation']!r} is not [x, y, z]")
            paths = item.get("files", [item["file"]] if "file" in item else [])
            if not paths:
                problems.append(f"bones.{bone}: entry {item!r} has no `file`")
        elif isinstance(item, (str, Path)):
            paths = [item]
        else:
            problems.append(f"bones.{bone}: {item!r} is not a file name")
            continue
        for p in paths:
            out.append(BoneSource(bone, _resolve(folder, p), trans))
    many = len(out) > 1
    for i, src in enumerate(out):
        if bone == "phalanges":
            stem = re.sub(r"[^A-Za-z0-9_]+", "_", src.path.stem)
            src.label = stem or f"phalanx{i + 1}"
        else:
            src.label = f"{bone}_{i + 1}" if many else bone
    if bone == "phalanges":  # labels must be unique
        seen: dict[str, int] = {}
        for src in out:
            n = seen.get(src.label, 0)
            seen[src.label] = n + 1
            if n:
                src.label = f"{src.label}_{n + 1}"
    return out


def load_subject(folder, require: tuple[str, ...] = REQUIRE_ALL) -> Subject:
    """Read and validate ``folder/subject.yaml`` (every problem listed at once).

    Parameters
    ----------
    folder : path
        The subject folder (or its subject.yaml).
    require : tuple of str
        Keys that must be given (:data:`REQUIRE_ALL`: a foot is built; :data:`REQUIRE_MESHES`: the
        landmark file may not exist yet; :data:`REQUIRE_TRIALS`: a trial-level command). Every key
        that is given is validated whatever ``require`` says.

    Returns
    -------
    Subject

    Raises
    ------
    FootmsInputError
        The file is missing or not valid YAML, or has problems (all listed, each with its key).
    """
    folder = Path(folder)
    yp = folder / SUBJECT_FILE if folder.is_dir() or folder.suffix.lower() not in (".yaml", ".yml") else folder
    folder = yp.parent
    if not yp.is_file():
        raise FootmsInputError(
            f"{yp}: subject file not found. Fix: create {SUBJECT_FILE} in the subject folder "
            "(see subjects/README.md)."
        )
    data = read_yaml(yp, "subject file") or {}
    if not isinstance(data, dict):
        raise FootmsInputError(f"{yp}: expected a mapping of keys (id, side, body_mass, ...)")
    problems: list[str] = []

    unknown_keys = sorted(set(data) - KNOWN_KEYS)
    if unknown_keys:
        problems.append(f"unknown key(s): {', '.join(unknown_keys)} (known: {', '.join(sorted(KNOWN_KEYS))})")
    raw_foot = data.get("foot") if isinstance(data.get("foot"), dict) else {}
    from_template = bool(raw_foot.get("template"))  # the gm26 template route: no bone meshes of its own
    for key in require:
        if key not in data and not (from_template and key == "bones"):
            problems.append(f"missing required key `{key}`")

    sid = str(data.get("id", ""))
    if "id" in data and not ID_PATTERN.match(sid):
        problems.append(f"id '{sid}' is not BIDS-like; use sub-<label> (letters/digits), e.g. sub-01")
    side = str(data.get("side", "")).strip().lower()
    side = {"r": "right", "l": "left"}.get(side, side)
    if "side" in data and side not in ("right", "left"):
        problems.append(f"side '{data['side']}' must be right or left")

    def positive(key, lo, hi, unit):
        if key not in data:
            return None
        try:
            v = float(data[key])
        except (TypeError, ValueError):
            problems.append(f"{key} {data[key]!r} is not a number ({unit})")
            return None
        if not (np.isfinite(v) and lo <= v <= hi):
            problems.append(f"{key} {v:g} {unit} is out of range ({lo:g}..{hi:g} {unit})")
            return None
        return v

    body_mass = positive("body_mass", 1.0, 400.0, "kg")
    height = positive("height", 0.3, 2.6, "m")
    fmf = positive("foot_mass_fraction", 1e-4, 0.2, "") if "foot_mass_fraction" in data else 0.014

    units = str(data.get("mesh_units", ""))
    if "mesh_units" in data and units not in UNIT_SCALE:
        problems.append(f"mesh_units '{units}' must be one of {', '.join(UNIT_SCALE)}")
    lunits = data.get("landmark_units")
    if lunits is not None and lunits not in LANDMARK_UNITS:
        problems.append(f"landmark_units '{lunits}' must be one of {', '.join(LANDMARK_UNITS)}")

    bones: dict[str, list[BoneSource]] = {}
    raw_bones = data.get("bones")
    if "bones" in data:
        if not isinstance(raw_bones, dict):
            problems.append("bones must map bone names to mesh files")
        else:
            unknown = [b for b in raw_bones if b not in _BONES + _OPTIONAL_BONES]
            if unknown:
                problems.append(
                    f"unknown bone name(s): {', '.join(map(str, unknown))}; known: "
                    f"{', '.join(_BONES)}; optional: phalanges (a list), tibia, fibula"
                )
            absent = [b for b in _BONES if b not in raw_bones]
            if absent:
                problems.append(f"bone(s) missing: {', '.join(absent)}")
            for b, v in raw_bones.items():
                if b in unknown:
                    continue
                bones[b] = _bone_entries(b, v, folder, problems)
            missing_files = [f"{s.bone}: {s.path}" for v in bones.values() for s in v if not s.path.is_file()]
            if missing_files:
                problems.append("mesh file(s) not found:\n      " + "\n      ".join(missing_files))

    lm_path = None
    if "landmarks" in data:
        lm_path = _resolve(folder, data["landmarks"])
        if not lm_path.is_file() and "landmarks" in require:
            problems.append(f"landmark file not found: {lm_path}")

    tmpl = None
    if data.get("phalanx_template"):
        tmpl = _resolve(folder, data["phalanx_template"])
        if not tmpl.is_dir():
            problems.append(f"phalanx_template folder not found: {tmpl}")

    inertia = str(data.get("inertia", "auto"))
    if inertia not in ("auto", "geometric", "mesh"):
        problems.append(f"inertia '{inertia}' must be auto, geometric or mesh")
    s2m = data.get("scan_to_model")
    if s2m is not None:
        if not isinstance(s2m, dict) or not set(s2m) & {"matrix", "rotation", "up"}:
            problems.append("scan_to_model needs `matrix` (4x4), `rotation` + `translation`, or `up` (+ `floor`)")
        elif set(s2m) - {"matrix", "rotation", "translation", "units", "up", "floor"}:
            problems.append(f"scan_to_model: unknown key(s) {sorted(set(s2m) - {'matrix', 'rotation', 'translation', 'units', 'up', 'floor'})}")
    generic = data.get("generic_model")
    if generic is not None:
        if not isinstance(generic, str) or not generic.strip():
            problems.append(f"generic_model must be an .osim path or an embedded model name, got {generic!r}")
            generic = None
        elif not generic.lower().endswith(".osim"):
            generic = generic.strip()  # an embedded name (checked by the attach stage)
        else:
            path = _resolve(folder, generic)
            if not path.is_file():
                problems.append(f"generic_model file not found: {path}")
            generic = str(path)
    foot = data.get("foot") or {}
    foot_model = "five_segment"
    if not isinstance(foot, dict):
        problems.append(f"foot must be a mapping like {{model: gm26}}, got {foot!r}")
        foot = {}
    else:
        bad = sorted(set(foot) - _FOOT_KEYS)
        if bad:
            problems.append(f"foot: unknown key(s) {', '.join(bad)} (known: {', '.join(sorted(_FOOT_KEYS))})")
        foot_model = str(foot.get("model", "five_segment"))
        if foot_model not in FOOT_MODELS:
            problems.append(f"foot.model '{foot_model}' must be one of {', '.join(FOOT_MODELS)}")
        if "contact" in foot and not isinstance(foot["contact"], bool):
            problems.append(f"foot.contact must be true or false, got {foot['contact']!r}")
        if foot.get("template"):
            if foot_model != "gm26":
                problems.append("foot.template (template scaling) needs foot.model: gm26")
            tdir = _resolve(folder, foot["template"])
            if not (tdir / SUBJECT_FILE).is_file():
                problems.append(f"foot.template: no {SUBJECT_FILE} in {tdir} (give the template subject's folder)")
            if not foot.get("template_landmarks"):
                problems.append("foot.template needs foot.template_landmarks: the surface landmarks on the "
                                "template's scan, with the names of this subject's landmark file")
            elif not _resolve(folder, foot["template_landmarks"]).is_file():
                problems.append(f"foot.template_landmarks file not found: {_resolve(folder, foot['template_landmarks'])}")
    trials = data.get("trials") or {}
    if not isinstance(trials, dict):
        problems.append("trials must be a mapping (e.g. static: file.trc, walking: [a.trc, b.trc])")
        trials = {}

    if problems:
        raise FootmsInputError(f"{yp}: {len(problems)} problem(s):\n  - " + "\n  - ".join(problems))
    return Subject(
        id=sid, side=side, body_mass=None if body_mass is None else float(body_mass), mesh_units=units, bones=bones, landmarks_path=lm_path,
        yaml_path=yp, height=height, group=None if data.get("group") is None else str(data["group"]),
        landmark_units=lunits, scan_to_model=s2m, phalanx_template=tmpl, inertia=inertia,
        foot_mass_fraction=float(fmf), segment_dimensions=data.get("segment_dimensions"),
        trials=trials, axes=data.get("axes"), foot_model=foot_model, foot_settings=dict(foot), generic_model=generic,
        raw=data,
    )
