"""The real runner of Rice et al. (../shared/data/rice-multisegment-foot, S46) on the 26-bone gm26 foot.

IK with the kinematic rhythms (seed 000) on a real lab recording with a multi-segment foot marker set:
:mod:`footms.datasets.lab_gm26` with its :data:`~footms.datasets.lab_gm26.RICE` preset (the data and its
frames as :mod:`footms.datasets.rice_runner`): RPC RDC RLC RMC on the calcaneus, RNAV on the navicular,
RMB1/RMH1 on MT1, RMB2/RMH2 on MT2, RM3P/RM3D on MT3, RMB5/RMH5 on MT5, RD1 on the hallux, RD2 on distal
phalanx 2 (:func:`footms.foot.gm26.markers.protocol_markers`, protocol ``rice``), the malleoli RLM/RMM on
the tibia; the shank cluster RS1-RS4 and the knee markers placed from the static pose; the tibia scaled
by the knee-centre to malleoli-midpoint length, the 26 bones by five longitudinal foot distances; the
markers low-pass filtered at the lab's 25 Hz before IK.
"""
from __future__ import annotations

from typing import Optional

from footms.datasets.lab_gm26 import RICE, Gm26TrialResult, LabGm26, prepare_lab_gm26, run_lab_gm26_trial
from footms.datasets.rice_runner import RiceData, RiceTrial
from footms.foot.gm26.build import Gm26Foot

__all__ = ["prepare_rice_gm26", "run_rice_gm26_trial"]


def prepare_rice_gm26(foot: Gm26Foot, data: RiceData, landmarks=None, generic=None) -> LabGm26:
    """The shank + gm26 model for ``data``'s runner (:func:`footms.datasets.lab_gm26.prepare_lab_gm26`)."""
    return prepare_lab_gm26(foot, data.static, RICE, landmarks, generic)


def run_rice_gm26_trial(prep: LabGm26, trial: RiceTrial, data: RiceData, *, kinematic_model=None,
                        frames: Optional[slice] = None) -> Gm26TrialResult:
    """IK with the rhythms of one Rice trial (markers filtered at the lab's cut-off); ``frames`` selects
    part of it."""
    return run_lab_gm26_trial(prep, trial.markers, trial.name, trial.stance, cutoff=data.marker_cutoff,
                              kinematic_model=kinematic_model, frames=frames)
