"""Pipeline and study configuration: one schema, thesis defaults, clear errors.

Two kinds of YAML file:

* a **pipeline config** (``configs/default.yaml``): one section per stage
  (``build_foot``, ``attach``, ``torsion``, ``axes``, ``export``,
  ``moment_arms``, ``scale``, ``ik``, ``pgrf``, ``id``, ``so``) plus ``stages`` and ``gait``. Every
  option and its default (the thesis value, van den Heuvel 2023) is in
  :data:`PIPELINE_SCHEMA`; ``configs/default.yaml`` is exactly
  :func:`default_config_text` (a test checks it). A config file may give any
  subset: the rest are the defaults.
* a **study config** (``configs/study.yaml``, ``configs/demo_study.yaml``):
  subjects, groups, trials, stages, the pipeline config and per-study /
  per-subject overrides, statistics and report settings
  (:data:`STUDY_SCHEMA`; a study file is read by :func:`footms.study.study_file.load_study`).

Validation (:func:`validate`) lists every problem at once, each naming the
file and the dotted key: an unknown key (with the closest known key
suggested), a value of the wrong type or outside its range or choices, a file
that does not exist.

Precedence for a subject: schema defaults < pipeline config file < study
``overrides`` < the subject's ``overrides`` in the study. For the foot,
a method option written in the subject's own ``subject.yaml`` (e.g.
``inertia``, ``foot_mass_fraction``) wins over the config for that subject.
"""
from __future__ import annotations

import copy
import difflib
import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable, Mapping, Optional, Sequence

import yaml

from footms.io.errors import FootmsInputError
from footms.io.yaml_io import read_yaml
from footms.util.settings import SETTINGS
from footms.subject import derivatives_root
from footms.util.gait_events import CONTACT_THRESHOLD_N
import textwrap

__all__ = [
    "Opt",
    "STAGE_ORDER",
    "DEFAULT_STAGES",
    "STAGE_SECTIONS",
    "PIPELINE_SCHEMA",
    "STUDY_SCHEMA",
    "FootmsConfigError",
    "PipelineConfig",
    "Study",
    "StudySubject",
    "validate",
    "defaults",
    "deep_merge",
    "load_config",
    "default_config_text",
    "canonical_hash",
    "DEFAULT_CONFIG",
    "read_config_file",
    "suggest_key",
]


class FootmsConfigError(FootmsInputError):
    """A configuration file problem (the message names the file and the key)."""


@dataclass
class Opt:
    """One option: its kind, default, help text and limits.

    ``kind``: ``float``, ``int``, ``bool``, ``str``, ``choice``, ``list``
    (of ``item`` kind), ``mapping`` (free-form, checked by the stage),
    ``file`` (a path that must exist, relative to the file it is written
    in), ``range`` (two numbers), ``any``. The range of a number whose key has
    a validator in :data:`footms.util.settings.SETTINGS` is that validator's
    (shared with the command line and the library), not ``minimum``/``maximum``.
    """

    kind: str
    default: Any = None
    help: str = ""
    choices: Optional[Sequence[Any]] = None
    minimum: Optional[float] = None
    maximum: Optional[float] = None
    nullable: bool = False
    item: Optional[str] = None


#: the pipeline stages in order; a stage runs when its module is installed
STAGE_ORDER = ("build-foot", "attach", "torsion", "axes", "export", "moment-arms", "scale", "ik", "pgrf", "id", "so",
               "simulate")
#: the stages a run does by default (``simulate``, seed 004's forward simulations, is asked for by name)
DEFAULT_STAGES = tuple(s for s in STAGE_ORDER if s != "simulate")
#: stage -> its config section (``simulate``: ``stance``, so it is not mistaken for the ``simulate:``
#: section of a ``footms simulate MODEL --config`` file)
STAGE_SECTIONS = {s: s.replace("-", "_") for s in STAGE_ORDER} | {"simulate": "stance"}

EXTRINSIC_MUSCLES = ["tib_ant", "ext_hal", "ext_dig", "per_tert", "soleus", "med_gas", "lat_gas",
                     "tib_post", "flex_dig", "flex_hal", "per_long", "per_brev"]

# A section is a dict name -> Opt | dict (sub-section); "_help" is the section comment.
PIPELINE_SCHEMA: dict[str, Any] = {
    "version": Opt("int", 1, "config format version", minimum=1, maximum=1),
    "stages": Opt("list", list(DEFAULT_STAGES), "stages to run, in pipeline order (a stage whose module is "
                  "not installed is skipped with a note; `simulate` only when listed)", item="choice",
                  choices=STAGE_ORDER),
    "build_foot": {
        "_help": "`footms build-foot`: the foot from meshes + landmarks, five-segment (thesis 2.3.1-2.3.3) or gm26 "
                 "(26 bones, seed 000); "
                 "an option written in subject.yaml wins for that subject",
        "foot_mass_fraction": Opt("float", 0.014, "foot mass / body mass (Dempster 1955)"),
        "toes_volume_ratio": Opt("float", 3.17, "forefoot / toes volume when phalanges are missing (Pietak et al. 2013)",
                                 minimum=0.1),
        "toes_length_ratio": Opt("float", 1.4, "forefoot / toes length (Pietak et al. 2013; Appendix A)", minimum=0.1),
        "inertia": Opt("choice", "auto", "segment inertia: geometric (Appendix-A solids from static-trial "
                       "marker distances), mesh (uniform density), auto (geometric when dimensions are given)",
                       choices=["auto", "geometric", "mesh"]),
        "floor": Opt("choice", "hull", "floor plane: largest downward convex-hull face, or the lowest vertex "
                     "(needs `up` in subject.yaml)", choices=["hull", "lowest"]),
        "max_floor_tilt_deg": Opt("float", 30.0, "largest tilt of the floor face from the landmark floor plane, deg",
                                  minimum=0.0, maximum=89.0),
        "min_separation_mm": Opt("float", 2.0, "smallest distance between two landmarks that define an axis, mm",
                                 minimum=0.0),
        "max_bone_gap_mm": Opt("float", 15.0, "plausibility gate bone_gap: largest gap between neighbouring bones "
                               "(talus-calcaneus, talus-navicular, ...), mm (null: no gate)", nullable=True),
        "max_landmark_distance_mm": Opt("float", 5.0, "plausibility gate landmark_on_bone: largest distance of a "
                                        "landmark from the surface of its bone (AFM skin points: 25 mm more), mm "
                                        "(null: no gate)", nullable=True),
        "png": Opt("bool", True, "write foot.png (three views)"),
        "osim": Opt("bool", True, "write foot.osim (the foot alone)"),
        "midtarsal": Opt("choice", "chopart", "midtarsal joint: the thesis' single Chopart hinge, or seed 004's "
                         "two hinges in series (oblique and longitudinal midtarsal axes at 52/57 and 15/9 deg)",
                         choices=["chopart", "two_axis"]),
        "model": Opt("choice", "five_segment", "foot model: the five-segment foot, or gm26, the 26-bone "
                     "Glasgow-Maastricht foot with kinematic rhythms (seed 000; subject.yaml `foot.model` wins)",
                     choices=["five_segment", "gm26"]),
        "gm26_markers": Opt("choice", "none", "gm26: foot marker protocol placed on the bones of gm26.osim (afm, "
                            "rice, ofm from the afm_* bony points, proposed when the landmark file has none; dense: "
                            "3 synthetic markers per bone)", choices=["none", "afm", "rice", "ofm", "dense"]),
        "gm26_root": Opt("choice", "free", "gm26: how gm26.osim hangs from ground (free: 6 coordinates to the talus, "
                         "for foot markers in the lab; talocrural: ground is the tibia; weld)",
                         choices=["free", "talocrural", "weld"]),
    },
    "attach": {
        "_help": "`footms attach`: the foot on the generic Gait2392 leg, foot muscle points on the personal bones, "
                 "AFM virtual markers (thesis 2.3.4, 2.5.1)",
        "generic_model": Opt("str", "gait2392", "generic full-body model (.osim path or embedded name)"),
        "registration": Opt("choice", "similarity", "map of the generic foot muscle points onto the personal bones "
                            "(landmark-driven, per segment) where no landmark names the point",
                            choices=["similarity", "rigid", "affine"]),
        "max_registration_residual_mm": Opt("float", 15.0, "largest landmark misfit of a segment's registration "
                                            "to the Gait2392 template foot, mm", minimum=0.0),
        "max_bone_distance_mm": Opt("float", 30.0, "largest distance of a placed muscle point from its segment's "
                                    "bones, mm", minimum=0.0),
        "prescale_muscles": Opt("bool", True, "pre-scale optimal fibre and tendon slack length by the new/old "
                                "muscle-tendon length at the default pose"),
        "afm_markers": Opt("bool", True, "add the Amsterdam Foot Model virtual markers (Appendix B)"),
        "propose_afm": Opt("bool", True, "propose AFM foot markers on the bone meshes where the landmark file has "
                           "no afm_<ABBR> point"),
    },
    "torsion": {
        "_help": "`footms torsion`: tibial torsion as the Torsion Tool (Veerkamp et al. 2021); negative = external",
        "apply": Opt("bool", True, "apply the subject's tibial torsion (false: 0 deg)"),
        "angle_deg": Opt("float", None, "torsion to apply, deg (null: measured (torsion.source) minus the generic "
                         "offset)", nullable=True),
        "source": Opt("choice", "auto", "where the subject's torsion is measured: static (the static trial's knee "
                      "epicondyle and malleolus markers, the Torsion Tool), bones (the tibia and fibula meshes of "
                      "subject.yaml: posterior condylar axis of the tibial plateau vs the bimalleolar axis, as CT "
                      "studies measure it), auto (the static trial when there is one, else the bones when subject.yaml "
                      "lists tibia and fibula, else the stage is skipped and the model keeps the generic torsion)",
                      choices=["auto", "static", "bones"]),
        "knee_markers": Opt("list", None, "lateral, medial femoral epicondyle markers without the R/L prefix (null: "
                            "common names, e.g. KNE, KNM)", nullable=True, item="str"),
        "ankle_markers": Opt("list", None, "lateral, medial malleolus markers without the R/L prefix (null: common "
                             "names, e.g. LM, MM)", nullable=True, item="str"),
        "offset_method": Opt("choice", "joint-axes", "virtual markers of the generic model for its own torsion "
                             "(about -6 to -9 deg for Gait2392)", choices=["joint-axes", "meshes"]),
        "generic_offset_deg": Opt("float", None, "generic tibia torsion, deg (null: measured on the generic model's "
                                  "virtual markers)", nullable=True),
    },
    "axes": {
        "_help": "`footms axes`: joint axis orientations (thesis 2.5.2, Figures 3.1-3.2)",
        "joints": Opt("list", ["talocrural", "subtalar", "chopart", "lisfranc", "mtp"], "joints reported",
                      item="choice", choices=["talocrural", "subtalar", "chopart", "lisfranc", "mtp"]),
        "frame": Opt("choice", "model", "reference frame of the axis angles: model (the frame the model was built "
                     "in), foot (the automatic alignment: floor plane and the calcaneus -> MTP long axis), scan (the "
                     "scanner's patient axes, for a standing WBCT; scan_orientation); axes.frame of subject.yaml wins",
                     choices=["model", "foot", "scan"]),
        "scan_orientation": Opt("str", "LPS", "patient direction of the scan's +x +y +z (DICOM code, e.g. LPS) for "
                                "frame: scan"),
        "talocrural": Opt("choice", None, "the axis the build-foot stage gives the talocrural joint: landmark (Table "
                          "2.2), morphological (cylinder fitted to the trochlea, the landmark file's morph_* points), "
                          "functional (from kinematics: axes.functional); null: subject.yaml axes, else landmark",
                          nullable=True, choices=["landmark", "morphological", "functional"]),
        "subtalar": Opt("choice", None, "the subtalar axis of the build-foot stage (as talocrural; morphological: "
                        "the spheres fitted to the talocalcaneal facets)", nullable=True,
                        choices=["landmark", "morphological", "functional"]),
        "mtp": Opt("choice", None, "the MTP axis of the build-foot stage (landmark or functional)", nullable=True,
                   choices=["landmark", "functional"]),
        "functional": Opt("str", None, "kinematics YAML (bone poses or marker clusters, scan frame) the functional "
                          "axes are found from (footms.analyses.functional_axes), relative to the subject folder",
                          nullable=True),
        "png": Opt("bool", True, "write the three-plane figure"),
    },
    "export": {
        "_help": "`footms export`: the complete model (<id>.osim + Geometry/) for the OpenSim GUI, from the torsion "
                 "stage (else attach)",
        "mesh_folders": Opt("list", [], "extra folders searched for the generic meshes (e.g. opensim-models/"
                            "Geometry), relative to the subject folder; the subject's phalanx_template and the generic "
                            "model's folder are always searched", item="str"),
    },
    "moment_arms": {
        "_help": "`footms axes` moment arms: the extrinsic foot muscles about the hindfoot joints, normalized by "
                 "tibia length (knee - malleoli markers of the static trial; thesis 2.5.2, Figures 3.3-3.5)",
        "joints": Opt("list", ["talocrural", "subtalar", "chopart"], "joints swept over their range (the others at "
                      "default)", item="choice", choices=["talocrural", "subtalar", "chopart", "lisfranc", "mtp"]),
        "muscles": Opt("list", list(EXTRINSIC_MUSCLES), "muscles (Table 2.3; side suffix added)", item="str"),
        "points": Opt("int", 41, "angles per sweep", minimum=2, maximum=100000),
        "tibia_length": Opt("choice", "auto", "the tibia length the moment arms are divided by: bones (knee centre "
                            "to the malleoli midpoint on the tibia and fibula meshes of subject.yaml), static (knee "
                            "and malleolus markers of the static trial), model (the model's knee and ankle), auto "
                            "(bones when subject.yaml lists a whole tibia, else static when there is a static trial, "
                            "else model)", choices=["auto", "bones", "static", "model"]),
        "png": Opt("bool", True, "write the plots"),
    },
    "scale": {
        "_help": "`footms scale`: generic body scaled to the subject, personalized foot kept (thesis 2.5.1); "
                 "the keys of the `scale:` section of `footms scale --config`",
        "mass": Opt("float", None, "subject mass, kg (null: subject.yaml body_mass)", nullable=True),
        "marker_set_file": Opt("str", None, "OpenSim MarkerSet merged into the model before scaling (full-body "
                               "markers), relative to the subject folder (null: subject.yaml trials.marker_set, if "
                               "any)", nullable=True),
        "exclude_bodies": Opt("list", None, "bodies kept at factor 1 (null: the personalized foot segments)",
                              nullable=True, item="str"),
        "scaler": Opt("mapping", {
            "preserve_mass_distribution": True,
            "time_range": None,
            "measurements": {
                "pelvis": {"marker_pairs": [["RASI", "LASI"]], "bodies": {"pelvis": "XYZ"}},
                "thigh": {"marker_pairs": [["{S}ASI", "{S}KNE"], ["{O}ASI", "{O}KNE"]],
                          "bodies": {"femur_{s}": "XYZ", "femur_{o}": "XYZ"}},
                "shank": {"marker_pairs": [["{S}KNE", "{S}LM"], ["{O}KNE", "{O}LM"]],
                          "bodies": {"tibia_{s}": "XYZ", "tibia_{o}": "XYZ"}},
                "generic_foot": {"marker_pairs": [["{O}HEE", "{O}TOE"]],
                                 "bodies": {"talus_{o}": "XYZ", "calcn_{o}": "XYZ", "toes_{o}": "XYZ"}},
                "torso": {"marker_pairs": [["SACR", "C7"]], "bodies": {"torso": "XYZ"}},
            }}, "ModelScaler settings: measurements (marker pairs -> bodies and axes; {S}/{O} = R/L of the "
            "scanned/other side, {s}/{o} = r/l), manual_scales, time_range (null: whole static trial), "
            "preserve_mass_distribution"),
        "placer": Opt("mapping", {
            "time_range": None,
            "coordinates": {"chopart_angle_{s}": {"weight": 1.0, "value": 0.0},
                            "lisfranc_angle_{s}": {"weight": 1.0, "value": 0.0}},
            "solver": "opensim"}, "MarkerPlacer settings: marker weights, coordinate tasks (Chopart and Lisfranc "
            "at 0 with a slight weight, thesis 2.5.1), solver"),
        "max_marker_rms_mm": Opt("float", 40.0, "plausibility gate marker_rms: largest marker RMS error of the "
                                 "static pose, mm (null: no gate)", nullable=True),
        "max_marker_scale_ratio": Opt("float", 3.0, "plausibility gate marker_units: largest factor between the "
                                      "static trial's and the model's marker distances (null: no gate)", nullable=True),
    },
    "ik": {
        "_help": "`footms ik`: inverse kinematics of each walking trial (thesis 2.5.3); the keys of `ik:`",
        "markers": Opt("mapping", {}, "marker weights {name: weight} ({}: every trial marker in the model, weight 1)"),
        "coordinates": Opt("mapping", {}, "coordinate tasks {name: weight | {weight, value}}"),
        "time_range": Opt("range", None, "[start, end] s (null: whole trial)", nullable=True),
        "accuracy": Opt("float", 1e-5, "OpenSim's IK accuracy (read; footms converges further)", minimum=0.0),
        "on_missing_marker": Opt("choice", "warn", "trial markers absent from the model", choices=["warn", "error"]),
        "gap_fill": Opt("mapping", {"max_frames": 0, "method": "cubic"}, "fill marker gaps up to max_frames "
                        "(0: none, as OpenSim); method cubic or linear"),
        "max_marker_rms_mm": Opt("float", 40.0, "plausibility gate marker_rms: largest mean (over the frames) marker "
                                 "RMS error of a trial, mm (null: no gate)", nullable=True),
        "max_unconverged_percent": Opt("float", 10.0, "plausibility gate ik_convergence: largest share of frames "
                                       "that did not converge, % (null: no gate)", nullable=True),
        "max_marker_scale_ratio": Opt("float", 3.0, "plausibility gate marker_units: largest factor between the "
                                      "trial's and the model's marker distances (null: no gate)", nullable=True),
        "gm26_prior_weight": Opt("float", 1e-4, "gm26 foot: weight (per rad^2; markers 1 per m^2) holding every "
                                 "independent foot coordinate but ankle and subtalar at neutral (0: off)", minimum=0.0),
    },
    "pgrf": {
        "_help": "`footms pgrf`: the scanned foot's plate GRF of each walking trial split into partial loads on "
                 "calcaneus, midfoot, forefoot and toes (seed 001 Appendix C); id and so then use them (the other "
                 "foot's load stays on its calcn). The loads are low-passed here, so id does not filter them again",
        "method": Opt("choice", "auto", "pressure: Appendix C decomposition of the trial's pressure recording; "
                      "kinematic: the whole load on the segment under the COP, boundaries from the model's AFM "
                      "virtual markers by forward kinematics of the IK motion; contact: the load shared among the "
                      "segments whose bone-mesh soles touch the floor (elastic foundation matching the COP); auto: "
                      "pressure when the trial has a recording, else contact (kinematic without bone meshes); "
                      "none: no split (id/so apply the plate GRF to calcaneus)",
                      choices=["auto", "pressure", "contact", "kinematic", "none"]),
        "grf_cutoff_hz": Opt("float", 6.0, "plate GRF low-pass (Butterworth, forward and backward), Hz; 0: none "
                             "(thesis Appendix C: 6 Hz)"),
        "grf_filter_order": Opt("int", 2, "GRF Butterworth order (single pass)"),
        "threshold_n": Opt("float", CONTACT_THRESHOLD_N, "contact threshold on the plate's normal force, N"),
        "transition_mm": Opt("float", 10.0, "kinematic method: width of the linear blend across a boundary, mm"),
        "sync": Opt("choice", "contact", "pressure method: put the recording on the lab clock by matching contact "
                    "and toe-off with the plate (contact) or keep the file's start time (none)",
                    choices=["contact", "none"]),
        "depth_mm": Opt("float", 10.0, "contact method: the floor presses the deepest sole point this deep "
                        "into the elastic foundation (sole relief more than about this high above the floor carries "
                        "nothing), mm", minimum=0.1, maximum=50.0),
        "tissue_mm": Opt("float", 10.0, "contact method: soft tissue under the bones' plantar surfaces (the heel, "
                         "metatarsal-head and toe pads are set from the standing pose), mm", minimum=0.0, maximum=40.0),
        "png": Opt("bool", True, "write the partial-force figure of each trial"),
    },
    "id": {
        "_help": "`footms id`: inverse dynamics of each walking trial (thesis 2.5.3, Appendix D)",
        "lowpass_cutoff_frequency_for_coordinates": Opt("float", 6.0, "coordinate low-pass, Hz (negative: none)"),
        "grf_cutoff_hz": Opt("float", 6.0, "GRF low-pass (2nd-order Butterworth), Hz (thesis 2.4); not applied to "
                             "the pgrf stage's loads (filtered there)"),
        "grf_filter_order": Opt("int", 2, "GRF Butterworth order"),
        "time_range": Opt("range", None, "[start, end] s (null: whole trial)", nullable=True),
        "max_coordinate_excess_deg": Opt("float", 180.0, "plausibility gate motion_units: largest excursion of a "
                                         "coordinate beyond its model range, deg (translations: 10 m; null: no gate)",
                                         nullable=True),
        "max_load_point_distance_m": Opt("float", 20.0, "plausibility gate load_units: largest distance of an "
                                         "external load's point from its frame's origin, m (null: no gate)",
                                         nullable=True),
    },
    "so": {
        "_help": "static optimization (thesis 2.5.3): sum of squared activations, Chopart/Lisfranc/MTP locked",
        "activation_exponent": Opt("float", 2.0, "exponent of the activations in the cost (>= 1)"),
        "locked_coordinates": Opt("list", ["*chopart*", "*lisfranc*", "mtp_*"], "coordinates locked during SO "
                                  "(fnmatch patterns; no ligaments or intrinsic muscles in the model)", item="str"),
        "reserve_optimal_force": Opt("float", 1.0, "optimal force of the reserve actuator on every free coordinate, "
                                     "N m"),
        "residual_optimal_force": Opt("float", 100.0, "optimal force of the pelvis residual actuators, N or N m"),
        "solver": Opt("choice", "auto", "auto (PIQP for exponent 2, else IPOPT), ipopt (any exponent) or a CasADi "
                      "QP plugin (exponent 2; the same optimum)",
                      choices=["auto", "ipopt", "piqp", "qpoases", "osqp", "proxqp"]),
        "lowpass_cutoff_frequency_for_coordinates": Opt("float", 6.0, "coordinate low-pass, Hz (negative: none)"),
        "png": Opt("bool", True, "write the lower-leg activation figure of each trial"),
        "max_coordinate_excess_deg": Opt("float", 180.0, "plausibility gate motion_units: largest excursion of a "
                                         "coordinate beyond its model range, deg (translations: 10 m; null: no gate)",
                                         nullable=True),
        "max_load_point_distance_m": Opt("float", 20.0, "plausibility gate load_units: largest distance of an "
                                         "external load's point from its frame's origin, m (null: no gate)",
                                         nullable=True),
    },
    "stance": {
        "_help": "stage `simulate` (seed 004): stance from heel strike on the subject's foot-leg model with plantar "
                 "contact elements and joint resistances, at each gravity level; optionally calibrated at 1.0",
        "gravity_levels": Opt("list", [1.0, 0.8, 0.6, 0.4, 0.2], "gravity scales simulated", item="float"),
        "duration": Opt("float", 0.3, "simulated span from heel strike, s", minimum=1e-3),
        "report_interval": Opt("float", 0.005, "reporting step, s", minimum=1e-5),
        "accuracy": Opt("float", 1e-6, "integrator accuracy (relative and absolute)", minimum=1e-14),
        "joints": Opt("list", ["hip_flexion", "knee_angle", "ankle_angle", "subtalar_angle", "chopart_angle",
                               "omja_angle", "lmja_angle", "lisfranc_angle", "mtp_angle"],
                      "stance-leg coordinate stems that move (with pelvis_ty); the rest is held", item="str"),
        "stiffness": Opt("mapping", {}, "joint-resistance stiffness by stem, N m/rad (defaults: hip 400, knee 600, "
                         "ankle 300, subtalar/midtarsal/lisfranc 100, mtp 20)"),
        "exponent": Opt("float", 2.0, "joint-resistance stiffness exponent (seed Fig. 5)", minimum=1.0),
        "damping_ratio": Opt("float", 0.02, "joint damping / stiffness, s", minimum=0.0),
        "initial_deg": Opt("mapping", {"hip_flexion": 20.0, "knee_angle": -5.0, "ankle_angle": 5.0},
                           "heel-strike posture by stem, deg"),
        "drop_speed": Opt("float", -0.25, "vertical pelvis speed at heel strike, m/s"),
        "clearance": Opt("float", 0.005, "lowest contact element above the floor at the start, m", minimum=0.0),
        "reaction_joints": Opt("mapping", {"ankle": "talocrural_{s}", "knee": "knee_{s}", "hip": "hip_{s}"},
                               "GRF-dissipation joints: label -> joint name ({s}: r/l)"),
        "contact": Opt("mapping", {}, "plantar contact elements (footms.foot.contact_elements.ContactOptions: "
                       "kind, force, pad_thickness, stiffness, dissipation, frictions, sites)"),
        "calibrate": Opt("bool", False, "fit the stiffness and damping of calibrate_joints at gravity 1.0 to the "
                         "subject's IK from heel strike (first walking trial; needs the ik stage)"),
        "calibrate_joints": Opt("list", ["knee_angle", "ankle_angle"], "stems whose stiffness and damping are fitted",
                                item="str"),
        "calibration_scheme": Opt("choice", "shooting", "shooting (IDAS, stiff contact) or collocation",
                                  choices=["shooting", "collocation"]),
        "threshold_N": Opt("float", 20.0, "heel strike: the scanned foot's vertical force first above this, N",
                           minimum=0.0),
    },
    "gait": {
        "_help": "strides and averaging (thesis 2.5.3)",
        "trials": Opt("int", 3, "walking trials per subject averaged", minimum=1, maximum=100),
        "events": Opt("choice", "zeni", "initial contact: Zeni et al. 2008 (heel/toe vs sacrum) or force plate",
                      choices=["zeni", "force_plate"]),
        "force_threshold": Opt("float", CONTACT_THRESHOLD_N, "force-plate contact threshold, N"),
        "normalise_points": Opt("int", 101, "samples per stride (0-100 %)", minimum=2, maximum=10001),
        "heel_marker": Opt("str", "HEE", "heel marker for Zeni events (R/L prefix added)"),
        "toe_marker": Opt("str", "MT2", "toe marker for Zeni events (R/L prefix added)"),
        "sacrum_markers": Opt("list", ["SACR"], "sacrum marker(s), averaged (e.g. [RPSI, LPSI])", item="str"),
    },
}

STUDY_SCHEMA: dict[str, Any] = {
    "name": Opt("str", None, "study name (output folder derivatives/footms/<name>/)"),
    "description": Opt("str", "", "free text"),
    "subjects_dir": Opt("str", ".", "folder of the subject folders, relative to this file"),
    "generate": Opt("choice", None, "make the cohort first when subjects_dir is missing: `demo` "
                    "(footms demo) or `real-feet` (the right and left foot of ../shared/data as sub-R and "
                    "sub-L, footms.datasets.real_feet; kept up to date on every load)", choices=["demo", "real-feet"],
                    nullable=True),
    "shared_data": Opt("str", None, "the shared data folder for `generate: real-feet`, relative to this file "
                       "(null: $FOOTMS_SHARED_DATA, else ../shared/data next to the repository)", nullable=True),
    "config": Opt("file", None, "pipeline config, relative to this file (null: the defaults)", nullable=True),
    "subjects": Opt("list", None, "subject ids or {id, group, trials, overrides}; null: every sub-* folder",
                    nullable=True, item="any"),
    "groups": {
        "_help": "the comparison",
        "reference": Opt("str", "control", "reference group (as in subject.yaml `group`)"),
        "compare": Opt("list", None, "groups compared with the reference (null: every other group)",
                       nullable=True, item="str"),
    },
    "trials": Opt("mapping", {}, "trial names per kind, e.g. {walking: [walk1.trc, walk2.trc, walk3.trc]} "
                  "(default: subject.yaml `trials`)"),
    "stages": Opt("list", None, "stages to run (null: the pipeline config's)", nullable=True, item="choice",
                  choices=STAGE_ORDER),
    "until": Opt("choice", None, "last stage to run", choices=STAGE_ORDER, nullable=True),
    "overrides": Opt("mapping", {}, "pipeline config values for every subject of the study"),
    "statistics": {
        "_help": "group comparison (thesis 2.5.2)",
        "test": Opt("choice", "mann-whitney-u", "non-parametric test", choices=["mann-whitney-u"]),
        "alternative": Opt("choice", "two-sided", "alternative hypothesis",
                           choices=["two-sided", "less", "greater"]),
        "alpha": Opt("float", 0.05, "significance level", minimum=0.0, maximum=1.0),
        "method": Opt("choice", "exact", "p-value: exact (small samples) or asymptotic",
                      choices=["exact", "asymptotic", "auto"]),
    },
    "report": {
        "_help": "the HTML report",
        "out": Opt("str", None, "report file (null: <subjects_dir>/derivatives/footms/<name>/report.html)",
                   nullable=True),
        "figures": Opt("bool", True, "embed the figures"),
        "title": Opt("str", None, "report title (null: the study name)", nullable=True),
    },
}


# ----------------------------------------------------------------- helpers
def _is_section(v) -> bool:
    return isinstance(v, dict)


def defaults(schema: Mapping[str, Any] = PIPELINE_SCHEMA) -> dict:
    """The defaults of a schema as a plain nested dict."""
    out = {}
    for k, v in schema.items():
        if k == "_help":
            continue
        out[k] = defaults(v) if _is_section(v) else copy.deepcopy(v.default)
    return out


def deep_merge(base: Mapping, over: Mapping) -> dict:
    """``base`` updated by ``over``, recursively for mappings (``over`` wins; lists replace)."""
    out = copy.deepcopy(dict(base))
    for k, v in (over or {}).items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = deep_merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def canonical_hash(obj) -> str:
    """sha256 of a JSON-canonical form (sorted keys) of plain data."""
    text = json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def suggest_key(key: str, known: Iterable[str]) -> str:
    """`` (did you mean 'x'?)`` for the closest of ``known`` to a misspelt ``key`` ('' when none is close)."""
    close = difflib.get_close_matches(str(key), list(known), n=1, cutoff=0.5)
    return f" (did you mean '{close[0]}'?)" if close else ""


def _type_name(v) -> str:
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string", list: "a list",
            dict: "a mapping", type(None): "null"}.get(type(v), type(v).__name__)


def _check_value(opt: Opt, value, where: str, base: Optional[Path], problems: list[str]) -> None:
    if value is None:
        if not opt.nullable and opt.default is not None:
            problems.append(f"{where}: null is not allowed; give {opt.kind} ({opt.help})")
        return
    k = opt.kind
    if k == "any":
        return
    if k == "bool":
        if not isinstance(value, bool):
            problems.append(f"{where}: expected true or false, got {_type_name(value)} {value!r}")
        return
    if k in ("float", "int"):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or (k == "int" and isinstance(value, float)
                                                                             and not value.is_integer()):
            want = "an integer" if k == "int" else "a number"
            problems.append(f"{where}: expected {want}, got {_type_name(value)} {value!r}")
            return
        shared = SETTINGS.get(where)
        if shared is not None:  # one validator for the config, the command line and the library
            p = shared.problem(value)
            if p is not None:
                flags = f" (as {', '.join(shared.flags)})" if shared.flags else ""
                problems.append(f"{where}: {p}{flags}")
            return
        if opt.minimum is not None and value < opt.minimum:
            problems.append(f"{where}: {value!r} is below the minimum {opt.minimum:g}")
        if opt.maximum is not None and value > opt.maximum:
            problems.append(f"{where}: {value!r} is above the maximum {opt.maximum:g}")
        return
    if k == "str":
        if not isinstance(value, str):
            problems.append(f"{where}: expected a string, got {_type_name(value)} {value!r}")
        return
    if k == "choice":
        if value not in (opt.choices or ()):
            problems.append(f"{where}: {value!r} is not one of {', '.join(map(str, opt.choices or ()))}"
                            + suggest_key(str(value), map(str, opt.choices or ())))
        return
    if k == "range":
        ok = (isinstance(value, (list, tuple)) and len(value) == 2
              and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in value))
        if not ok:
            problems.append(f"{where}: expected [start, end] (two numbers), got {value!r}")
        elif value[1] < value[0]:
            problems.append(f"{where}: end {value[1]!r} is before start {value[0]!r}")
        return
    if k == "mapping":
        if not isinstance(value, Mapping):
            problems.append(f"{where}: expected a mapping (key: value), got {_type_name(value)} {value!r}")
        return
    if k == "file":
        if not isinstance(value, str):
            problems.append(f"{where}: expected a file name, got {_type_name(value)} {value!r}")
            return
        p = Path(value).expanduser()
        if base is not None and not p.is_absolute():
            p = base / p
        if not p.is_file():
            problems.append(f"{where}: file not found: {p}")
        return
    if k == "list":
        if not isinstance(value, (list, tuple)):
            problems.append(f"{where}: expected a list, got {_type_name(value)} {value!r}")
            return
        sub = Opt(opt.item or "any", None, opt.help, choices=opt.choices)
        for i, x in enumerate(value):
            _check_value(sub, x, f"{where}[{i}]", base, problems)
        return
    raise AssertionError(f"unknown option kind {k!r}")  # pragma: no cover


def _validate(schema: Mapping[str, Any], data, prefix: str, base: Optional[Path], problems: list[str]) -> None:
    if not isinstance(data, Mapping):
        problems.append(f"{prefix or 'top level'}: expected a mapping, got {_type_name(data)} {data!r}")
        return
    known = [k for k in schema if k != "_help"]
    for key, value in data.items():
        where = f"{prefix}.{key}" if prefix else str(key)
        if key not in schema or key == "_help":
            problems.append(f"{where}: unknown key{suggest_key(str(key), known)}; known keys"
                            f"{' of ' + prefix if prefix else ''}: {', '.join(known)}")
            continue
        spec = schema[key]
        if _is_section(spec):
            if value is None:
                continue
            _validate(spec, value, where, base, problems)
        else:
            _check_value(spec, value, where, base, problems)


def validate(data, schema: Mapping[str, Any] = PIPELINE_SCHEMA, source: str = "config",
             base: Optional[Path] = None) -> None:
    """Raise :class:`FootmsConfigError` listing every problem of ``data`` against ``schema``."""
    problems: list[str] = []
    _validate(schema, data if data is not None else {}, "", base, problems)
    if problems:
        raise FootmsConfigError(f"{source}: {len(problems)} problem(s):\n  - " + "\n  - ".join(problems))


def read_config_file(path: Path, what: str) -> dict:
    """The mapping a YAML config file holds (``what`` names the kind of file in the messages).

    Raises
    ------
    FootmsConfigError
        The file is unreadable, not YAML, or not a mapping.
    """
    try:
        data = read_yaml(path, what)
    except FootmsInputError as exc:
        raise FootmsConfigError(str(exc)) from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise FootmsConfigError(f"{path}: expected a mapping of keys, got {_type_name(data)}")
    return data


# ----------------------------------------------------------------- pipeline config
@dataclass
class PipelineConfig:
    """A validated, merged pipeline config (defaults < file < overrides)."""

    data: dict
    source: Optional[Path] = None
    layers: list[str] = field(default_factory=list)

    def section(self, name: str) -> dict:
        """A copy of one section (``attach``, ``gait``, or a stage name)."""
        key = STAGE_SECTIONS.get(name, name)
        return copy.deepcopy(self.data.get(key, {}))

    def section_hash(self, name: str) -> str:
        """sha256 of a section's canonical JSON."""
        return canonical_hash(self.section(name))

    @property
    def stages(self) -> list[str]:
        """The stages to run, in pipeline order."""
        return list(self.data.get("stages") or DEFAULT_STAGES)

    def with_overrides(self, overrides: Optional[Mapping], source: str = "overrides") -> "PipelineConfig":
        """A copy with ``overrides`` applied (validated; FootmsConfigError naming ``source``)."""
        if not overrides:
            return self
        validate(overrides, PIPELINE_SCHEMA, source, None)
        return PipelineConfig(deep_merge(self.data, overrides), self.source, self.layers + [source])


def load_config(path=None, overrides: Optional[Mapping] = None, overrides_source: str = "overrides") -> PipelineConfig:
    """The pipeline config of ``path`` (None: the defaults) with ``overrides`` applied, validated."""
    data = defaults(PIPELINE_SCHEMA)
    layers = ["defaults"]
    src = None
    if path is not None:
        src = Path(path)
        user = read_config_file(src, "pipeline config")
        validate(user, PIPELINE_SCHEMA, str(src), src.parent)
        data = deep_merge(data, user)
        layers.append(str(src))
    cfg = PipelineConfig(data, src, layers)
    return cfg.with_overrides(overrides, overrides_source)


def _comment_lines(text: str, indent: str, width: int = 100) -> list[str]:
    return [f"{indent}# {line}" for line in textwrap.wrap(text, width - len(indent) - 2, break_on_hyphens=False)]


def _dump_value(v) -> str:
    text = yaml.safe_dump(v, default_flow_style=True, width=10_000, sort_keys=False).strip()
    if text.endswith("\n..."):
        text = text[:-4].strip()
    if text == "...":
        text = "null"
    return text.replace("\n", " ")


def default_config_text(schema: Mapping[str, Any] = PIPELINE_SCHEMA) -> str:
    """The commented ``configs/default.yaml``: every option with its default and its meaning."""
    lines = [
        "# footms pipeline configuration: every option of every stage, with the thesis values",
        "# (van den Heuvel 2023) as defaults. Generated by footms.study.config.default_config_text();",
        "# a config file may give any subset of these keys (the rest keep these values).",
        "# Units: SI unless the key says otherwise (_deg, _mm, _hz).",
        "",
    ]

    def emit(sch: Mapping[str, Any], indent: str) -> None:
        for key, spec in sch.items():
            if key == "_help":
                continue
            if _is_section(spec):
                lines.append("")
                lines.extend(_comment_lines(spec.get("_help", ""), indent))
                lines.append(f"{indent}{key}:")
                emit(spec, indent + "  ")
                continue
            if spec.kind == "mapping" and isinstance(spec.default, dict) and spec.default:
                lines.extend(_comment_lines(spec.help, indent))
                block = yaml.safe_dump({key: spec.default}, default_flow_style=None, sort_keys=False, width=100)
                for ln in block.rstrip().splitlines():
                    lines.append(indent + ln)
                continue
            extra = ""
            if spec.kind == "choice":
                extra = f" [{' | '.join(map(str, spec.choices or ()))}]"
            lines.append(f"{indent}{key}: {_dump_value(spec.default)}  # {spec.help}{extra}")

    emit(schema, "")
    return "\n".join(lines) + "\n"


DEFAULT_CONFIG = Path(__file__).resolve().parents[2] / "configs" / "default.yaml"


# ----------------------------------------------------------------- study config
@dataclass
class StudySubject:
    """One subject of a study: id, folder, group, trial lists and pipeline overrides."""
    id: str
    folder: Path
    group: Optional[str] = None
    trials: dict = field(default_factory=dict)
    overrides: dict = field(default_factory=dict)


@dataclass
class Study:
    """A validated study config with its subjects resolved."""

    name: str
    path: Path
    data: dict
    subjects_dir: Path
    config_path: Optional[Path]
    subjects: list[StudySubject]

    @property
    def derivatives(self) -> Path:
        """``<subjects_dir>/derivatives/footms`` (:func:`footms.subject.derivatives_root`)."""
        return derivatives_root(self.subjects_dir)

    @property
    def out_dir(self) -> Path:
        """The study's folder: ``<subjects_dir>/derivatives/footms/<name>``."""
        return self.derivatives / self.name

    def pipeline_config(self, subject: Optional[StudySubject] = None) -> PipelineConfig:
        """The pipeline config of the study, or of one subject (defaults < file < study overrides < subject overrides)."""
        cfg = load_config(self.config_path)
        over = dict(self.data.get("overrides") or {})
        if self.data.get("stages"):
            over["stages"] = list(self.data["stages"])
        cfg = cfg.with_overrides(over, f"{self.path}: overrides")
        if subject is not None and subject.overrides:
            cfg = cfg.with_overrides(subject.overrides, f"{self.path}: subjects.{subject.id}.overrides")
        return cfg

    def section(self, name: str) -> dict:
        """A copy of one section (``attach``, ``gait``, or a stage name)."""
        return copy.deepcopy(self.data.get(name) or {})
