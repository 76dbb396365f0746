"""The personalized five-segment foot: segments, landmarks, hinge axes, alignment, inertia.

Method: van den Heuvel (2023), sections 2.3.1-2.3.3, Table 2.2 and Appendix A.
Entry points: :func:`build_foot` (meshes + landmarks in memory),
:func:`build_subject_foot` (a subject folder), :func:`to_model` (footms Model),
:func:`footms.foot.report.write_foot_outputs` (files).
"""
import importlib

#: the package's names and their modules, imported on first use (``footms.foot.segments`` alone, as
#: ``footms id`` needs it, then does not import the foot builder, trimesh and the landmark machinery)
_EXPORTS = {
    **dict.fromkeys(["FootOptions", "JointParameters", "PersonalizedFoot", "SegmentParameters",
                     "build_foot", "build_subject_foot", "to_model"], "footms.foot.build"),
    **dict.fromkeys(["JOINT_LANDMARKS", "LANDMARKS", "validate_landmarks"], "footms.foot.landmarks"),
    **dict.fromkeys(["BONES", "SEGMENTS"], "footms.foot.segments"),
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    """``footms.foot.<name>`` of :data:`_EXPORTS`, from its module (PEP 562)."""
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'footms.foot' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)
