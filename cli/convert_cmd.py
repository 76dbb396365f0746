"""`footms convert`: a gait-lab C3D to OpenSim's .trc, GRF .mot and ExternalLoads .xml."""
from __future__ import annotations

import warnings
from pathlib import Path

import click

from footms.io.c3d_mapping import (
    DEFAULT_AXES,
    MappingConfig,
    convert_c3d,
    format_axes,
    load_config,
    load_rename,
    parse_axes,
)
from footms.io.errors import FootmsInputError
from footms.io.trc import gaps


@click.command("convert")
@click.argument("trial", type=click.Path(exists=True, dir_okay=False))
@click.option("--out", "out", type=click.Path(file_okay=False), default=None,
              help="Output folder (default: the C3D's folder).")
@click.option("--axes", default=None,
              help=f"Lab -> model axes, e.g. 'x->x, z->y, y->-z' or 'identity' (default {DEFAULT_AXES!r}: "
                   "Z-up lab to Y-up OpenSim).")
@click.option("--rename", "rename", type=click.Path(exists=True, dir_okay=False), default=None,
              help="YAML map of lab marker labels to model marker names.")
@click.option("--threshold", type=float, default=None,
              help="Vertical force (N) below which a plate is unloaded (COP undefined); default 20.")
@click.option("--config", "config_path", type=click.Path(exists=True, dir_okay=False), default=None,
              help="YAML configuration (axes, threshold, rename, feet, bodies, plates, max_distance); "
                   "the options above override it.")
def convert(
    trial: str,
    out: str | None,
    axes: str | None,
    rename: str | None,
    threshold: float | None,
    config_path: str | None,
) -> None:
    """Convert TRIAL.c3d to TRIAL.trc, TRIAL_grf.mot and TRIAL_grf.xml.

    Markers are written in the C3D's length unit, rotated to the model frame;
    each plate's forces go to the foot found on it (heel/toe markers nearest
    the COP) as an ExternalForce on calcn_r / calcn_l.
    """
    path = Path(trial)
    if path.suffix.lower() != ".c3d":
        raise click.ClickException(f"{path}: footms convert reads .c3d files")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            cfg = load_config(config_path) if config_path else MappingConfig()
            if axes is not None:
                cfg.axes = parse_axes(axes)
            if rename is not None:
                cfg.rename = load_rename(rename)
            if threshold is not None:
                if not threshold >= 0:
                    raise FootmsInputError(f"--threshold {threshold} N must be >= 0")
                cfg.threshold = threshold
            res = convert_c3d(path, out, cfg)
        except FootmsInputError as e:
            for w in caught:
                click.echo(f"warning: {w.message}", err=True)
            raise click.ClickException(str(e)) from None
    for w in caught:
        if str(w.message) != res.trial.plate_note:  # said below
            click.echo(f"warning: {w.message}", err=True)
    m = res.trial.markers
    n_gaps = sum(1 for v in gaps(m).values() if v)
    click.echo(f"axes lab -> model: {format_axes(cfg.axes)}")
    click.echo(
        f"wrote {res.trc}: {m.n_markers} markers, {m.n_frames} frames at {m.rate:g} Hz "
        f"(C3D units {res.trial.point_units or m.units}), {n_gaps} marker(s) with gaps"
    )
    if res.mot is None:
        click.echo(f"no GRF written: {res.trial.plate_note}")
    else:
        plates = res.trial.plates
        click.echo(
            f"wrote {res.mot}: {len(plates)} plate(s) at {plates[0].rate:g} Hz, "
            f"threshold {cfg.threshold:g} N, {len(res.sets)} force set(s)"
        )
        for c in res.contacts:
            d = ", ".join(f"{k} {v:.3f} m" for k, v in c.distance.items())
            click.echo(
                f"  plate {c.plate} {c.t_start:.3f}-{c.t_end:.3f} s: {c.foot or '-'} ({c.how}; {d})"
            )
        assert res.loads is not None
        names = ", ".join(f"{f.name} -> {f.applied_to_body}" for f in res.loads.forces) or "none"
        click.echo(f"wrote {res.xml}: ExternalForces {names}")
    if res.trial.events:
        ev = ", ".join(f"{e.context} {e.label} {e.time:.3f} s" for e in res.trial.events[:12])
        click.echo(f"events: {ev}{' ...' if len(res.trial.events) > 12 else ''}")
