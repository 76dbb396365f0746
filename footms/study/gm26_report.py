"""The study report's gm26 part (seed 000): range of motion relative to heel strike over stance.

Reads what the ``ik`` stage wrote for each gm26 subject (``gm26_rom_stance.csv``: the subject's mean
over its trials of the foot coordinates relative to heel strike, every 0.5 % of stance, deg; see
:mod:`footms.pipeline.stages.ik`) and makes the seed's Table 4 (:func:`footms.analyses.rom.rom_table`:
mean, max and min RoM over subjects, largest and smallest angle, COV25 with two or more subjects) and
its Fig. 2 (:func:`footms.plots.rom.plot_rom_curves`: population mean, SD band, individual means,
rows rearfoot-midfoot, navicular-cuneiforms, TMT, MTP, IP). Coordinates are named without the side
suffix, so left and right feet (same signs, :mod:`footms.foot.gm26.bones`) pool.
"""
from __future__ import annotations

from pathlib import Path
from typing import Mapping

import numpy as np
import pandas as pd

from footms.analyses.rom import GM26_ROM_FILE, rom_table, stance_grid
from footms.foot.gm26.bones import JOINTS, coordinate_stems
from footms.plots.rom import plot_rom_curves

__all__ = ["GM26_ROM_FILE", "collect_gm26_rom", "gm26_rom_results", "gm26_groups"]



def gm26_groups() -> dict[str, list[str]]:
    """Fig. 2 row -> the coordinate stems of its joints (no side suffix)."""
    out: dict[str, list[str]] = {}
    for j in JOINTS:
        out.setdefault(j.group, []).extend(coordinate_stems(j))
    return out


def collect_gm26_rom(deriv: Path, subjects: Mapping[str, str], folder: str = "ik"
                     ) -> tuple[dict[str, np.ndarray], list[str]]:
    """``({subject: (m, n) deg curves}, coordinate stems)`` of every subject with ``gm26_rom_stance.csv``;
    only the coordinates every subject has."""
    tables = {}
    for sid in subjects:
        p = Path(deriv) / sid / folder / GM26_ROM_FILE
        if p.is_file():
            tables[sid] = pd.read_csv(p)
    if not tables:
        return {}, []

    def stem(c: str) -> str:
        return c[: -len("_r_deg")] if c.endswith(("_r_deg", "_l_deg")) else c

    cols = None
    for t in tables.values():
        have = [stem(c) for c in t.columns if c.endswith("_deg")]
        cols = have if cols is None else [c for c in cols if c in have]
    out = {}
    for sid, t in tables.items():
        by = {stem(c): c for c in t.columns if c.endswith("_deg")}
        out[sid] = t[[by[c] for c in cols]].to_numpy(float)
    return out, cols


def gm26_rom_results(deriv: Path, subjects: Mapping[str, str], out: Path, figures: bool = True,
                     folder: str = "ik") -> tuple[pd.DataFrame, dict[str, Path]]:
    """The RoM table (deg, COV25 %) and the Fig. 2 figure of the study's gm26 subjects (empty without any)."""
    curves, cols = collect_gm26_rom(deriv, subjects, folder)
    if not curves:
        return pd.DataFrame(), {}
    table = rom_table(curves, cols).reset_index()
    figs = {}
    if figures:
        figs["gm26_rom"] = plot_rom_curves(stance_grid(), {k: np.radians(v) for k, v in curves.items()}, cols,
                                           gm26_groups(), Path(out) / "gm26_rom.png",
                                           title="gm26 foot joint angles relative to heel strike over stance "
                                                 "(seed 000 Fig. 2)")
    return table, figs
