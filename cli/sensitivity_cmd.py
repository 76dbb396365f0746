"""`footms sensitivity SUBJECT_DIR --sd 2mm --n 200`: landmark sensitivity of axes and moment arms."""
from __future__ import annotations

import time
import warnings
from pathlib import Path

import click


@click.command("sensitivity")
@click.argument("subject_dir", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--sd", "sd", default="2mm", show_default=True,
              help="SD of the isotropic Gaussian error of every landmark (e.g. 2mm, 0.2cm; a bare number is mm).")
@click.option("--sd-file", type=click.Path(exists=True, dir_okay=False, path_type=Path), default=None,
              help="YAML 'landmark: SD' (key `default` for the rest); overrides --sd for the landmarks it lists.")
@click.option("--n", "n", default=200, show_default=True, type=click.IntRange(min=1), help="Number of samples.")
@click.option("--seed", default=0, show_default=True, help="Seed of the random generator.")
@click.option("--range/--no-range", "range_summary", default=False, show_default=True,
              help="Also the mean/min/max of each moment arm over the joint's range.")
@click.option("--points", default=21, show_default=True, type=click.IntRange(min=2),
              help="Values over each joint's range (with --range).")
@click.option("--static", type=click.Path(exists=True, dir_okay=False, path_type=Path), default=None,
              help="Static trial for the tibia length [default: trials.static of subject.yaml, else the model].")
@click.option("--generic", default=None, help="Generic model (path or embedded name) [default: gait2392].")
@click.option("--registration", type=click.Choice(["similarity", "rigid", "affine"]), default="similarity",
              show_default=True, help="Landmark map that carries the foot muscle points (as attach).")
@click.option("--no-png", is_flag=True, help="Skip the figure.")
@click.option("--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Output folder [default: SUBJECT_DIR/../derivatives/footms/<id>/sensitivity/].")
def sensitivity(subject_dir: Path, sd, sd_file, n, seed, range_summary, points, static, generic, registration,
                no_png, out_dir) -> None:
    """Perturb the Table 2.2 landmarks (and landmarks named after muscle path points) N times by an
    isotropic Gaussian error, rebuild the foot on Gait2392 each time, and report the spread (SD and
    95 % range) of every joint axis angle and every normalized moment arm of the extrinsic foot
    muscles (thesis section 4.5): summary.csv, samples.csv, perturbations.csv, sensitivity.yaml and
    sensitivity.png."""
    from footms.analyses.sensitivity import (LandmarkModel, landmark_sensitivity, parse_length, read_sd_file,
                                             write_sensitivity)
    from footms.io.errors import FootmsInputError
    from footms.leg.attach import derivatives_dir

    try:
        sd_m = parse_length(sd, "--sd")
        per = read_sd_file(sd_file) if sd_file is not None else None
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            click.echo("building the nominal model ...")
            t0 = time.perf_counter()
            model = LandmarkModel.from_subject(subject_dir, generic=generic, static=static,
                                               registration=registration)
            setup = time.perf_counter() - t0
            with click.progressbar(length=n, label="samples", show_pos=True) as bar:
                state = {"done": 0}

                def progress(done, total):
                    bar.update(done - state["done"])
                    state["done"] = done

                res = landmark_sensitivity(model, sd_m, n, seed=seed, per_landmark=per,
                                           range_summary=range_summary, points=points, progress=progress)
            res.setup_time = setup
            target = out_dir or derivatives_dir(subject_dir, res.subject) / "sensitivity"
            files = write_sensitivity(res, target, png=not no_png)
    except FootmsInputError as exc:
        raise click.ClickException(str(exc)) from exc
    sds = sorted(set(res.sds.values()))
    click.echo(f"{res.subject} ({res.side}): {res.n} samples, landmark SD "
               + (f"{sds[0] * 1e3:g} mm" if len(sds) == 1 else f"{sds[0] * 1e3:g}-{sds[-1] * 1e3:g} mm")
               + f", seed {res.seed}; {res.elapsed:.2f} s (+ {res.setup_time:.2f} s for the nominal model)")
    if res.samples.failed:
        click.echo(f"warning: {len(res.samples.failed)} samples gave no model: {res.notes[0]}", err=True)
    s = res.summary
    click.echo(f"{'joint':11s} {'angle':11s} {'nominal':>8s} {'SD':>6s} {'95% range':>17s}   (deg)")
    for _, r in s[(s["kind"] == "axis_angle") & s["name"].isin(["transverse", "frontal", "sagittal"])].iterrows():
        click.echo(f"{r['joint']:11s} {r['name']:11s} {r['nominal']:8.1f} {r['sd']:6.2f} "
                   f"[{r['p2_5']:7.1f}, {r['p97_5']:7.1f}]")
    click.echo(f"normalized moment arms (default pose; tibia {res.tibia_length * 1e3:.0f} mm): SD per joint")
    m = s[(s["kind"] == "moment_arm") & (s["stat"] == "neutral")]
    for jn, g in m.groupby("joint", sort=False):
        r = g.loc[g["sd"].idxmax()]
        click.echo(f"  {jn:11s} median SD {g['sd'].median():.4f}, largest {r['sd']:.4f} ({r['name']})")
    for k, p in files.items():
        click.echo(f"  wrote {p}")
