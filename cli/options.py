"""Option types and parsers shared by the click commands."""
from __future__ import annotations

from pathlib import Path
from typing import Optional

import click
import numpy as np

__all__ = ["FILE", "FOLDER", "NEW_FOLDER", "out_dir", "floats", "ignore_component_option"]

#: click path types of the commands
FILE = click.Path(exists=True, dir_okay=False, path_type=Path)
FOLDER = click.Path(exists=True, file_okay=False, path_type=Path)
NEW_FOLDER = click.Path(file_okay=False, path_type=Path)


def out_dir(path: str | Path) -> Path:
    """The output folder of a file-level command (created)."""
    p = Path(path)
    p.mkdir(parents=True, exist_ok=True)
    return p


def floats(text: Optional[str], n: int, what: str) -> Optional[np.ndarray]:
    """``n`` comma-separated numbers of an option (None when not given)."""
    if text is None:
        return None
    try:
        vals = np.array([float(x) for x in text.replace(";", ",").split(",") if x.strip()])
    except ValueError:
        raise click.BadParameter(f"{what}: {text!r} is not {n} comma-separated numbers") from None
    if vals.size != n:
        raise click.BadParameter(f"{what}: needs {n} comma-separated numbers, got {vals.size}")
    return vals


def ignore_component_option(f):
    """``--ignore-component NAME`` (repeatable): proceed without an uninterpreted component, knowingly."""
    return click.option("--ignore-component", "ignore_component", multiple=True, metavar="NAME",
                        help="Proceed without this model component, which footms does not interpret and "
                             "which would change the result (repeatable; the command names them).")(f)
