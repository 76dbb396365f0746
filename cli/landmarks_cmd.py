"""`footms landmarks propose SUBJECT_DIR`: landmark proposals from the bone meshes."""
from __future__ import annotations

import warnings
from pathlib import Path
from typing import Optional

import click


def _default_report_dir(subject_dir: Path, subject_id: str) -> Path:
    """BIDS-like derivatives folder: SUBJECT_DIR/../derivatives/footms/<id>/landmarks/."""
    return Path(subject_dir).resolve().parent / "derivatives" / "footms" / subject_id / "landmarks"


@click.group("landmarks")
def landmarks() -> None:
    """Landmarks on the bone meshes: automatic proposals."""


@landmarks.command("propose")
@click.argument("subject_dir", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--out", "out_file", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Landmark file to write or update [default: SUBJECT_DIR/landmarks.yaml].")
@click.option("--overwrite-none", is_flag=True,
              help="Change no point already in the file (earlier proposals too); only add missing ones.")
@click.option("--report-dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Folder for the per-bone PNGs and axes.csv [default: SUBJECT_DIR/../derivatives/footms/<id>/landmarks/].")
@click.option("--no-png", is_flag=True, help="Skip the per-bone figures.")
@click.option("--subtalar-surface", type=click.Choice(["talus", "calcaneus"]), default="talus",
              help="Facets for the morphological subtalar spheres [default: talus].")
def propose(subject_dir: Path, out_file: Optional[Path], overwrite_none: bool, report_dir: Optional[Path],
            no_png: bool, subtalar_surface: str) -> None:
    """Propose every landmark of SUBJECT_DIR from its bone meshes alone.

    Writes the Table 2.2 landmarks, the morphological-axis points (morph_*),
    the Amsterdam Foot Model markers (afm_*) and the muscle insertions (ins_*)
    with method and confidence to landmarks.yaml (metres, scan frame). Points
    the user placed (in that file or in the subject's own landmark file) are
    never overwritten. Also writes axes.csv (landmark and morphological axes
    side by side, with the published means) and one PNG per bone.
    """
    from footms.foot.morphology import compare_axes, published_comparison
    from footms.foot.propose import propose_subject
    from footms.foot.proposal_io import write_bone_figures, write_proposals
    from footms.io.atomic import atomic_write_text
    from footms.io.errors import FootmsInputError

    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            ps, info = propose_subject(subject_dir, subtalar_surface=subtalar_surface)
            out = out_file or (Path(subject_dir) / "landmarks.yaml")
            lf = info["landmark_file"]
            if lf is not None and Path(lf).resolve() == out.resolve() and info["landmark_units"] != "m":
                raise FootmsInputError(
                    f"{out}: subject.yaml reads this landmark file in {info['landmark_units']}, but proposals are "
                    "written in metres. Fix: set `landmark_units: m` in subject.yaml or give another --out file."
                )
            report = write_proposals(ps, out, overwrite_none=overwrite_none,
                                     user_landmarks=info["user_landmarks"], source=info["id"])
            rdir = report_dir or _default_report_dir(subject_dir, info["id"])
            rdir.mkdir(parents=True, exist_ok=True)
            table = compare_axes(ps)
            atomic_write_text(rdir / "axes.csv", table.to_csv(index=False, float_format="%.6g"))
            pub = published_comparison(ps, subject=info["id"])
            atomic_write_text(rdir / "axes_vs_published.csv", pub.to_csv(index=False, float_format="%.6g"))
            pngs = [] if no_png else write_bone_figures(ps, rdir)
    except FootmsInputError as exc:
        raise click.ClickException(str(exc)) from exc
    for w in caught:
        click.echo(f"warning: {w.message}", err=True)
    counts: dict[str, int] = {}
    for v in report.values():
        counts[v] = counts.get(v, 0) + 1
    click.echo(f"{info['id']} ({ps.side}): {len(ps.points)} points proposed -> {out} "
               f"({', '.join(f'{n} {k}' for k, n in sorted(counts.items()))})")
    missing = ps.missing_landmarks()
    if missing:
        click.echo(f"  Table 2.2 landmarks not proposed: {', '.join(missing)}")
    kept = [k for k, v in report.items() if v == "kept (user)" and k in ps.points]
    if kept:
        click.echo(f"  user-placed, kept as they are: {', '.join(kept)}")
    for _, r in table.iterrows():
        click.echo(f"  {r['joint']:10s} {r['method']:13s} transverse {r['transverse_deg']:+6.1f}  frontal "
                   f"{r['frontal_deg']:+6.1f}  sagittal {r['sagittal_deg']:+6.1f} deg"
                   + (f"  (differs {r['diff_deg']:.1f} deg from the landmark axis)"
                      if r["method"] == "morphological" and r["diff_deg"] == r["diff_deg"] else ""))
    for k, v in ps.skipped.items():
        if not k.startswith("afm_") or k in ("afm_LM", "afm_MM"):
            click.echo(f"  not proposed: {k}: {v}")
    click.echo(f"  report: {rdir / 'axes.csv'}, {rdir / 'axes_vs_published.csv'}"
               + (f", {len(pngs)} PNG(s)" if pngs else ""))
