"""The loads the id and so stages apply to a walking trial: the pgrf stage's partial loads, else the
trial's own GRF.

When the pgrf stage is part of the run and wrote ``pgrf/<stem>_pgrf.xml`` + ``.mot`` for the
trial, id and so apply those (calcaneus, midfoot, forefoot, toes of the scanned foot; the other
foot's load on its calcn; already low-passed by pgrf); else the trial's GRF
(:func:`footms.analyses.trial_loads.read_trial_loads`: the scanned foot's force on
``calcaneus_<s>``), low-passed here when the stage asks (id: ``id.grf_cutoff_hz``).
"""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Optional

from footms.analyses.trial_loads import lowpass_loads, read_trial_loads
from footms.io.external_loads import read_external_loads
from footms.io.storage import read_storage
from footms.model import Model

if TYPE_CHECKING:  # annotations only: a command does not import the subject pipeline's context
    from footms.pipeline.context import StageContext
    from footms.subject import WalkingTrial

__all__ = ["pgrf_files", "grf_inputs", "stage_loads"]


def pgrf_files(ctx: StageContext, stage: str, wt: WalkingTrial) -> Optional[tuple[Path, Path]]:
    """The pgrf stage's (xml, mot) of a trial when ``stage`` uses the pgrf stage and it wrote them, else None."""
    if "pgrf" not in ctx.used.get(stage, []):
        return None
    d = ctx.stage_dir("pgrf")
    xml, mot = d / f"{wt.stem}_pgrf.xml", d / f"{wt.stem}_pgrf.mot"
    return (xml, mot) if xml.is_file() and mot.is_file() else None


def grf_inputs(ctx: StageContext, stage: str) -> list[Path]:
    """Per trial: its IK motion and either the pgrf stage's loads or the trial's GRF files."""
    files = []
    for wt in ctx.walking_trials():
        files.append(ctx.stage_dir("ik") / f"{wt.stem}_ik.mot")
        pg = pgrf_files(ctx, stage, wt)
        files.extend([wt.markers] + list(pg) if pg is not None else wt.files())
    return list(dict.fromkeys(files))


def stage_loads(ctx: StageContext, stage: str, wt: WalkingTrial, model: Model, filt: Optional[tuple] = None):
    """(ExternalLoads, data Table, source) for ID/SO of one trial.

    Parameters
    ----------
    ctx : StageContext
    stage : str
        ``id`` or ``so``.
    wt : WalkingTrial
    model : Model
        The scaled model (a force on ``calcn_<s>`` goes to its calcaneus).
    filt : (float, int), optional
        (cutoff Hz, order) of the trial's GRF low-pass; not applied to pgrf's loads.

    Returns
    -------
    (ExternalLoads or None, Table or None, str)
        ``source`` is ``pgrf``, ``grf`` or ``none``.
    """
    pg = pgrf_files(ctx, stage, wt)
    if pg is not None:
        return read_external_loads(pg[0]), read_storage(pg[1]), "pgrf"
    loads, tab = read_trial_loads(wt, model, ctx.subject.side)
    if loads is None:
        return None, None, "none"
    if filt is not None:
        tab = lowpass_loads(tab, filt[0], filt[1])
    return loads, tab, "grf"
