"""Stage ``so``: static optimization of each walking trial's stride (thesis 2.5.3).

:func:`footms.analyses.static_optimization.static_optimization` (sum of activations^p, Chopart,
Lisfranc and MTP locked) over the first full stride (50 ms of margin) with the same loads as the id
stage (:mod:`footms.pipeline.loads`; not filtered again), reserve actuators on every free
coordinate and residuals on the pelvis: ``<stem>_StaticOptimization_*.sto``, the report and figure,
and ``so_stride_mean.csv`` (activations over the stride, averaged over the trials).
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING, Mapping, Optional, Sequence

from footms.analyses.static_optimization import FOOT_LOCK, SOOptions, SOResult, static_optimization
from footms.io.actuators import read_actuators, reserve_actuators
from footms.io.errors import FootmsInputError
from footms.pipeline.stages.inverse_dynamics import motion_gate_limits
from footms.pipeline.loads import grf_inputs, stage_loads
from footms.pipeline.stage import StageOutput
from footms.pipeline.strides import first_stride, trial_stride_curve, walking_markers, write_stride_mean

if TYPE_CHECKING:  # annotations only: a command does not import the subject pipeline's context
    from footms.pipeline.context import StageContext

__all__ = ["IMPLEMENTATION", "inputs", "applicable", "run", "so_trial", "so_command"]

IMPLEMENTATION = "footms.analyses.static_optimization.static_optimization"

#: s of motion kept beyond the stride at both ends, so the time normalisation has both ends
STRIDE_MARGIN_S = 0.05


def applicable(ctx: StageContext) -> Optional[str]:
    """Needs walking trials."""
    return None if ctx.subject.trial_files("walking") else "no walking trials (subject.yaml trials.walking)"


def inputs(ctx: StageContext) -> list[Path]:
    """The scaled model and per trial its IK motion and loads."""
    return [ctx.model_path("scale")] + grf_inputs(ctx, "so")


def so_trial(model, motion, loads, data, actuators, settings: dict, start: Optional[float] = None,
             end: Optional[float] = None, **options) -> SOResult:
    """SO of one trial: the stage's step, also used by ``footms foot-so``.

    Parameters
    ----------
    model : Model
    motion : path or Table
        Coordinates (the IK motion).
    loads, data : ExternalLoads or None, Table or None
    actuators : list of Actuator
        Reserve and residual actuators.
    settings : dict
        The ``so`` section: ``lowpass_cutoff_frequency_for_coordinates`` (Hz, negative: none) and
        optionally ``activation_exponent``, ``locked_coordinates``, ``solver`` (else the defaults of
        :class:`footms.analyses.static_optimization.SOOptions`).
    start, end : float, optional
        s.
    **options
        Passed to :func:`footms.analyses.static_optimization.static_optimization`.

    Returns
    -------
    SOResult
        Activations, forces (N), the infeasible frames.
    """
    kw = {k: v for k, v in (("exponent", settings.get("activation_exponent")),
                            ("lock", None if settings.get("locked_coordinates") is None
                             else tuple(settings["locked_coordinates"])),
                            ("solver", settings.get("solver"))) if v is not None}
    kw.update(motion_gate_limits(settings))
    kw.update(options)
    return static_optimization(model, motion, external_loads=loads, loads_data=data, actuators=actuators,
                               cutoff=settings["lowpass_cutoff_frequency_for_coordinates"], start=start, end=end, **kw)


def run(ctx: StageContext, out: Path) -> StageOutput:
    """SO of every walking trial's stride into ``out``."""
    cfg = ctx.section("so")
    model = ctx.read_model(ctx.model_path("scale"))
    acts = reserve_actuators({c: (cfg["residual_optimal_force"] if c.startswith("pelvis_") else
                                  cfg["reserve_optimal_force"]) for c in model.coordinate_names}, "so reserves")
    curves, names, infeasible, n, used = [], None, 0, 0, set()
    for wt in ctx.walking_trials():
        loads, data, src = stage_loads(ctx, "so", wt, model)
        used.add(src)
        trial = walking_markers(wt)
        stride = first_stride(ctx, trial, wt=wt)
        mt = getattr(trial, "markers", trial).time
        t0, t1 = (None, None) if stride is None else (max(stride[0] - STRIDE_MARGIN_S, float(mt[0])),
                                                       min(stride[1] + STRIDE_MARGIN_S, float(mt[-1])))
        res = so_trial(model, ctx.stage_dir("ik") / f"{wt.stem}_ik.mot", loads, data, acts, cfg, t0, t1)
        res.write(out, name=wt.stem, figure=cfg["png"], side=ctx.sides()["{s}"], root=ctx.cohort)
        names = res.muscle_names
        infeasible += len(res.infeasible)
        n += 1
        curve = trial_stride_curve(ctx, trial, res.time, res.activations, wt=wt)
        if curve is not None:
            curves.append(curve)
    if names is not None:
        write_stride_mean(out / "so_stride_mean.csv", curves, ["stride_pct"] + list(names))
    return StageOutput(f"{n} trial(s), {len(curves)} stride(s), {infeasible} infeasible frame(s), loads: "
                       f"{'+'.join(sorted(used)) or 'none'}")


def so_command(model, motion_file: str, *, external_loads: Optional[str] = None, actuators: Sequence[str] = (),
               cutoff: float = -1.0, start: Optional[float] = None, end: Optional[float] = None, out: str = ".",
               name: Optional[str] = None, lock: Sequence[str] = (), lock_foot: bool = False,
               unlock: Sequence[str] = (), exponent: float = 2.0, solver: str = "auto", per_frame: bool = False, figure: bool = True,
               progress=None, gates: Optional[Mapping] = None) -> tuple[SOResult, list[str], Optional[str]]:
    """``footms so``: OpenSim's StaticOptimization on files.

    Returns (result, console lines, infeasibility message or None). The .sto files, report and figure
    go to ``out`` as ``<name>_StaticOptimization_*`` (default name: the motion's stem). Locked: what
    the model locks (as OpenSim), the ``lock`` patterns and, with ``lock_foot``, the thesis' foot
    joints (:data:`footms.analyses.static_optimization.FOOT_LOCK`); ``unlock`` frees a coordinate again.

    Raises
    ------
    FootmsInputError
        Bad input files or options.
    """
    acts = [a for path in actuators for a in read_actuators(path)]
    opts = SOOptions(exponent=exponent, lock=tuple(lock) + (FOOT_LOCK if lock_foot else ()), unlock=tuple(unlock),
                     solver=solver, batch=not per_frame)
    tic = time.perf_counter()
    try:
        res = static_optimization(model, motion_file, external_loads=external_loads, actuators=acts, cutoff=cutoff,
                                  start=start, end=end, options=opts, progress=progress, **dict(gates or {}))
    except ValueError as exc:
        raise FootmsInputError(str(exc)) from None
    seconds = time.perf_counter() - tic
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    paths = res.write(folder, name or Path(motion_file).stem, figure=figure)
    n = res.time.shape[0]
    filt = f"{cutoff:g} Hz low-pass" if cutoff >= 0 else "no filter"
    lines = [f"SO: {n} frames {res.time[0]:.4f}-{res.time[-1]:.4f} s, {len(res.muscle_names)} muscles, "
             f"{len(res.actuator_names)} actuators, {len(res.coordinates)} free coordinates "
             f"(locked: {', '.join(res.locked) or 'none'}), {filt}, {res.solver}, {seconds:.2f} s; "
             f"wrote {', '.join(str(p) for p in paths.values())}"]
    msg = None
    if res.infeasible:
        frames = sorted({f.frame for f in res.infeasible})
        listed = "\n".join(f"  {f}" for f in res.infeasible[:10])
        more = f"\n  ... {len(res.infeasible) - 10} more in {paths['report']}" if len(res.infeasible) > 10 else ""
        msg = (f"infeasible at {len(frames)} of {n} frames (add reserve actuators with --actuators "
               f"or lock the coordinate):\n{listed}{more}")
    return res, lines, msg
