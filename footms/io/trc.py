"""Read and write OpenSim .trc marker files.

A .trc file holds 3-D marker trajectories in the laboratory frame of the
motion-capture system (for OpenSim pipelines: already rotated to OpenSim's
ground frame, Y up). footms always hands positions back in metres; the units of
the source file are kept in :attr:`MarkerTrial.units` for information.

Layout (tab separated; OpenSim's ``TRCFileAdapter`` writes the same)::

    PathFileType  4  (X/Y/Z)  <file name>
    DataRate  CameraRate  NumFrames  NumMarkers  Units  OrigDataRate  OrigDataStartFrame  OrigNumFrames
    60.00     60.00       151        41          mm     60.00         1                   151
    Frame#  Time  M1 <tab> <tab>  M2 ...
                  X1  Y1  Z1  X2  Y2  Z2 ...
    <blank line>
    1  0.000  x y z  x y z ...

Empty cells (or ``NaN``) are gaps: the marker was not seen in that frame.
"""
from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from footms.io.atomic import atomic_write_text
from footms.io.errors import FootmsInputError
from footms.io.input_files import read_input_text

#: Accepted spellings of the Units field -> metres per unit.
UNIT_SCALE: dict[str, float] = {
    "mm": 1e-3,
    "millimeter": 1e-3,
    "millimeters": 1e-3,
    "millimetre": 1e-3,
    "millimetres": 1e-3,
    "cm": 1e-2,
    "centimeter": 1e-2,
    "centimeters": 1e-2,
    "centimetre": 1e-2,
    "centimetres": 1e-2,
    "m": 1.0,
    "meter": 1.0,
    "meters": 1.0,
    "metre": 1.0,
    "metres": 1.0,
}
_HEADER_KEYS = (
    "DataRate",
    "CameraRate",
    "NumFrames",
    "NumMarkers",
    "Units",
    "OrigDataRate",
    "OrigDataStartFrame",
    "OrigNumFrames",
)
#: A time step is irregular when it differs from 1/DataRate by more than this
#: fraction of 1/DataRate (times are often printed with only 3 decimals).
_DT_TOLERANCE = 0.25
_MAX_LISTED = 10


@dataclass
class MarkerTrial:
    """Marker trajectories of one trial.

    Attributes
    ----------
    time : ndarray, shape (N,)
        Time of each frame, s.
    frames : ndarray of int, shape (N,)
        Frame numbers as in the file's ``Frame#`` column.
    marker_names : list of str
        Marker names, M of them, in file order.
    positions : ndarray, shape (N, M, 3)
        Marker positions in metres, in the file's laboratory frame.
        NaN marks a gap (marker not seen).
    rate : float
        ``DataRate`` of the file, Hz.
    units : str
        Units of the source file (``'mm'``, ``'cm'`` or ``'m'``); positions
        are already converted to metres.
    camera_rate, orig_data_rate : float or None
        ``CameraRate`` and ``OrigDataRate`` header fields, Hz.
    orig_data_start_frame, orig_num_frames : int or None
        ``OrigDataStartFrame`` and ``OrigNumFrames`` header fields.
    source : Path or None
        File the trial was read from.
    """

    time: np.ndarray
    frames: np.ndarray
    marker_names: list[str]
    positions: np.ndarray
    rate: float
    units: str = "m"
    camera_rate: float | None = None
    orig_data_rate: float | None = None
    orig_data_start_frame: int | None = None
    orig_num_frames: int | None = None
    source: Path | None = None

    def __post_init__(self) -> None:
        self.time = np.asarray(self.time, dtype=float)
        self.frames = np.asarray(self.frames, dtype=int)
        self.positions = np.asarray(self.positions, dtype=float)
        self.marker_names = list(self.marker_names)
        n, m = self.time.shape[0], len(self.marker_names)
        where = self.source or "MarkerTrial"
        if self.time.ndim != 1 or self.frames.shape != (n,):
            raise FootmsInputError(
                f"{where}: time {self.time.shape} and frames {self.frames.shape} "
                "must both be 1-D with one entry per frame"
            )
        if self.positions.shape != (n, m, 3):
            raise FootmsInputError(
                f"{where}: positions have shape {self.positions.shape}, expected "
                f"(frames, markers, 3) = ({n}, {m}, 3); fix the array or the marker names"
            )

    @property
    def n_frames(self) -> int:
        """Number of frames N."""
        return int(self.time.shape[0])

    @property
    def n_markers(self) -> int:
        """Number of markers M."""
        return len(self.marker_names)

    def marker(self, name: str) -> np.ndarray:
        """Positions of one marker, shape (N, 3), metres (NaN in gaps)."""
        try:
            i = self.marker_names.index(name)
        except ValueError:
            raise FootmsInputError(
                f"{self.source or 'MarkerTrial'}: no marker named {name!r}; "
                f"markers present: {', '.join(self.marker_names)}"
            ) from None
        return self.positions[:, i, :]


def gaps(trial: MarkerTrial) -> dict[str, list[tuple[float, float, int]]]:
    """Gaps of every marker.

    Parameters
    ----------
    trial : MarkerTrial

    Returns
    -------
    dict
        ``{marker name: [(start_time, end_time, n_frames), ...]}`` for every
        marker in file order (empty list when the marker has no gap). Times are
        those of the first and last missing frame, s; a frame is missing when
        any of its three coordinates is NaN.
    """
    missing = np.isnan(trial.positions).any(axis=2)
    out: dict[str, list[tuple[float, float, int]]] = {}
    for j, name in enumerate(trial.marker_names):
        runs: list[tuple[float, float, int]] = []
        col = missing[:, j]
        if col.any():
            padded = np.concatenate(([False], col, [False])).astype(np.int8)
            edges = np.diff(padded)
            starts = np.flatnonzero(edges == 1)
            stops = np.flatnonzero(edges == -1)  # exclusive
            for a, b in zip(starts, stops):
                runs.append((float(trial.time[a]), float(trial.time[b - 1]), int(b - a)))
        out[name] = runs
    return out


def _units_scale(units: str, where: object, item: str) -> float:
    key = units.strip().lower()
    if key not in UNIT_SCALE:
        raise FootmsInputError(
            f"{where}: {item} is {units!r}, which is not a length unit footms knows; "
            "accepted units are mm, cm and m; fix the Units field of the header"
        )
    return UNIT_SCALE[key]


def _canonical_units(units: str) -> str:
    scale = UNIT_SCALE[units.strip().lower()]
    return {1e-3: "mm", 1e-2: "cm", 1.0: "m"}[scale]


def _split(line: str) -> list[str]:
    """Tab-split a line, stripping cells; fall back to whitespace if no tabs."""
    line = line.rstrip("\r\n")
    if "\t" not in line and line.strip():
        return line.split()
    return [c.strip() for c in line.split("\t")]


def _header_fields(keys_line: str, values_line: str, path: Path) -> dict[str, str]:
    keys = _split(keys_line)
    vals = _split(values_line)
    while keys and not keys[-1]:
        keys.pop()
    while vals and not vals[-1]:
        vals.pop()
    if len(keys) == len(vals):
        pairs = zip(keys, vals)
    else:  # keys separated by several tabs: pair the non-empty tokens
        k2 = [k for k in keys if k]
        v2 = [v for v in vals if v]
        if len(k2) != len(v2):
            raise FootmsInputError(
                f"{path}: header line 2 names {len(k2)} fields ({' '.join(k2)}) but "
                f"line 3 gives {len(v2)} values; fix line 3 so each field has one value"
            )
        pairs = zip(k2, v2)
    return {k.lower(): v for k, v in pairs if k}


def _float_field(fields: dict[str, str], key: str, path: Path, required: bool) -> float | None:
    raw = fields.get(key.lower(), "")
    if not raw:
        if required:
            raise FootmsInputError(
                f"{path}: the header has no {key} value (line 2 names the fields "
                f"{' '.join(_HEADER_KEYS)}, line 3 gives their values); fix: add {key}"
            )
        return None
    try:
        return float(raw)
    except ValueError:
        raise FootmsInputError(
            f"{path}: header field {key} is {raw!r}, not a number; fix line 3 of the header"
        ) from None


def _is_number(tok: str) -> bool:
    try:
        float(tok)
    except ValueError:
        return False
    return True


def _read_lines(path: Path) -> list[str]:
    return read_input_text(path, "marker file").splitlines()

def _problem(msg: str, strict: bool) -> None:
    if strict:
        raise FootmsInputError(msg)
    warnings.warn(msg, UserWarning, stacklevel=3)


def read_trc(path: str | os.PathLike[str], *, strict: bool = True) -> MarkerTrial:
    """Read an OpenSim .trc marker file.

    Parameters
    ----------
    path : path-like
        The .trc file.
    strict : bool
        If True (default), missing frames (frame numbers not consecutive or time
        steps not 1/DataRate), a NumFrames or NumMarkers header that disagrees
        with the data raise :class:`FootmsInputError`; if False they only warn.

    Returns
    -------
    MarkerTrial
        Positions in metres (converted from the file's Units), time in s.

    Raises
    ------
    FootmsInputError
        Missing or unknown Units, truncated rows, non-numeric cells, duplicate
        marker names, and (when ``strict``) missing frames. The message names the
        file, the line and the fix.

    Warns
    -----
    UserWarning
        When some markers have gaps (empty or NaN cells); see :func:`gaps`.
    """
    path = Path(path)
    lines = _read_lines(path)
    if len(lines) < 4 or not lines[0].strip().lower().startswith("pathfiletype"):
        raise FootmsInputError(
            f"{path}: not a TRC file: line 1 should start with 'PathFileType' and be "
            "followed by the DataRate/Units header and the marker-name line"
        )
    fields = _header_fields(lines[1], lines[2], path)
    units_raw = fields.get("units", "")
    if not units_raw:
        raise FootmsInputError(
            f"{path}: the header gives no Units, so the marker positions cannot be "
            "converted to metres; accepted units are mm, cm and m; fix: add a Units "
            "field to header line 2 and its value to line 3"
        )
    scale = _units_scale(units_raw, path, "header field Units")
    rate = _float_field(fields, "DataRate", path, required=True)
    assert rate is not None
    if not (rate > 0 and math.isfinite(rate)):
        raise FootmsInputError(f"{path}: DataRate is {rate}; it must be a positive rate in Hz")
    camera_rate = _float_field(fields, "CameraRate", path, required=False)
    orig_rate = _float_field(fields, "OrigDataRate", path, required=False)
    n_frames_hdr = _float_field(fields, "NumFrames", path, required=False)
    n_markers_hdr = _float_field(fields, "NumMarkers", path, required=False)
    orig_start = _float_field(fields, "OrigDataStartFrame", path, required=False)
    orig_n = _float_field(fields, "OrigNumFrames", path, required=False)

    name_cells = _split(lines[3])
    if not name_cells or not name_cells[0].lower().startswith("frame"):
        raise FootmsInputError(
            f"{path}: line 4 should start with 'Frame#<tab>Time' followed by the marker "
            f"names, found {lines[3][:60]!r}"
        )
    names = [c for c in name_cells[2:] if c]
    if not names:
        raise FootmsInputError(f"{path}: line 4 names no markers after 'Frame#<tab>Time'")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise FootmsInputError(
            f"{path}: marker names appear more than once on line 4: {', '.join(dup)}; "
            "rename them so each marker name is unique"
        )
    m = len(names)
    if n_markers_hdr is not None and int(n_markers_hdr) != m:
        _problem(
            f"{path}: header NumMarkers is {int(n_markers_hdr)} but line 4 names {m} "
            "markers; fix NumMarkers or the marker-name line",
            strict,
        )

    first = 4
    if first < len(lines):
        cells = [c for c in _split(lines[first]) if c]
        if cells and not _is_number(cells[0]):
            first += 1  # the X1 Y1 Z1 ... component line

    ncol = 2 + 3 * m
    frames: list[int] = []
    times: list[float] = []
    rows: list[list[float]] = []
    line_numbers: list[int] = []
    for idx in range(first, len(lines)):
        line = lines[idx]
        if not line.strip():
            continue
        lineno = idx + 1
        cells = _split(line)
        if len(cells) > ncol:
            extra = cells[ncol:]
            if any(extra):
                raise FootmsInputError(
                    f"{path}, line {lineno}: {len(cells)} columns but the header names "
                    f"{m} markers ({ncol} columns: Frame#, Time, 3 per marker); fix the "
                    "marker-name line or the row"
                )
            cells = cells[:ncol]
        if len(cells) < ncol:
            raise FootmsInputError(
                f"{path}, line {lineno}: truncated row with {len(cells)} of {ncol} columns "
                f"(Frame#, Time and X/Y/Z for {m} markers); re-export the file, or write "
                "empty tab-separated cells for markers that are missing in this frame"
            )
        try:
            frame = int(float(cells[0]))
            t = float(cells[1])
        except ValueError:
            raise FootmsInputError(
                f"{path}, line {lineno}: Frame# {cells[0]!r} / Time {cells[1]!r} is not a "
                "number; every data row must start with a frame number and a time"
            ) from None
        vals: list[float] = []
        for k, c in enumerate(cells[2:]):
            if not c:
                vals.append(math.nan)
                continue
            try:
                vals.append(float(c))
            except ValueError:
                raise FootmsInputError(
                    f"{path}, line {lineno}: cell {c!r} for marker {names[k // 3]} "
                    f"({'XYZ'[k % 3]}) is not a number; use an empty cell or NaN for gaps"
                ) from None
        frames.append(frame)
        times.append(t)
        rows.append(vals)
        line_numbers.append(lineno)

    if not rows:
        raise FootmsInputError(f"{path}: no data rows after the header")
    n = len(rows)
    if n_frames_hdr is not None and int(n_frames_hdr) != n:
        _problem(
            f"{path}: header NumFrames is {int(n_frames_hdr)} but the file has {n} data "
            "rows; the file may be truncated; fix NumFrames or re-export the file",
            strict,
        )
    frames_a = np.asarray(frames, dtype=int)
    time_a = np.asarray(times, dtype=float)
    _check_frames(path, frames_a, time_a, line_numbers, rate, strict)

    positions = np.asarray(rows, dtype=float).reshape(n, m, 3) * scale
    trial = MarkerTrial(
        time=time_a,
        frames=frames_a,
        marker_names=names,
        positions=positions,
        rate=rate,
        units=_canonical_units(units_raw),
        camera_rate=camera_rate,
        orig_data_rate=orig_rate,
        orig_data_start_frame=None if orig_start is None else int(orig_start),
        orig_num_frames=None if orig_n is None else int(orig_n),
        source=path,
    )
    g = {k: v for k, v in gaps(trial).items() if v}
    if g:
        listed = [f"{k} ({len(v)} gap(s), {sum(r[2] for r in v)} frames)" for k, v in g.items()]
        warnings.warn(
            f"{path}: {len(g)} marker(s) have gaps (empty or NaN cells): "
            + ", ".join(listed)
            + "; see footms.io.trc.gaps(trial) for start/end times",
            UserWarning,
            stacklevel=2,
        )
    return trial


def _check_frames(
    path: Path,
    frames: np.ndarray,
    time: np.ndarray,
    line_numbers: list[int],
    rate: float,
    strict: bool,
) -> None:
    """Report frame-number jumps and time steps that are not 1/rate."""
    if frames.size < 2:
        return
    problems: list[str] = []
    dframe = np.diff(frames)
    for i in np.flatnonzero(dframe != 1):
        problems.append(
            f"frame {frames[i]} -> {frames[i + 1]} (line {line_numbers[i + 1]})"
        )
    dt = np.diff(time)
    step = 1.0 / rate
    bad_t = np.flatnonzero(np.abs(dt - step) > _DT_TOLERANCE * step)
    for i in bad_t:
        if dframe[i] != 1:
            continue  # already reported as a frame jump
        problems.append(
            f"time {time[i]:.6g} s -> {time[i + 1]:.6g} s at frame {frames[i + 1]} "
            f"(line {line_numbers[i + 1]})"
        )
    if problems:
        shown = "; ".join(problems[:_MAX_LISTED])
        more = f"; and {len(problems) - _MAX_LISTED} more" if len(problems) > _MAX_LISTED else ""
        _problem(
            f"{path}: missing or irregular frames (DataRate {rate:g} Hz, step "
            f"{step:.6g} s): {shown}{more}; fix: re-export without dropped frames, or "
            "read with strict=False to accept them",
            strict,
        )


def _fmt(x: float) -> str:
    return "" if math.isnan(x) else f"{x:.15g}"


def _fmt_rate(r: float) -> str:
    return f"{r:.2f}" if abs(r - round(r, 2)) < 1e-9 else f"{r:.15g}"


def format_trc(trial: MarkerTrial, units: str = "mm", file_name: str = "") -> str:
    """Text of a .trc file for ``trial`` (positions written in ``units``).

    Parameters
    ----------
    trial : MarkerTrial
        Positions in metres.
    units : {'mm', 'cm', 'm'}
        Units written in the file; positions are scaled from metres.
    file_name : str
        Name written on the PathFileType line.

    Returns
    -------
    str
        File contents, ``\\n`` line endings, 15 significant digits, gaps
        (NaN) as empty cells, each data row ending in a tab (as OpenSim writes).
    """
    scale = _units_scale(units, trial.source or "write_trc", "units")
    units = _canonical_units(units)
    for nm in trial.marker_names:
        if not nm or "\t" in nm or "\n" in nm:
            raise FootmsInputError(
                f"write_trc: marker name {nm!r} is empty or contains a tab/newline; rename it"
            )
    n, m = trial.n_frames, trial.n_markers
    camera = trial.camera_rate if trial.camera_rate is not None else trial.rate
    orig_rate = trial.orig_data_rate if trial.orig_data_rate is not None else trial.rate
    orig_start = (
        trial.orig_data_start_frame
        if trial.orig_data_start_frame is not None
        else (int(trial.frames[0]) if n else 1)
    )
    orig_n = trial.orig_num_frames if trial.orig_num_frames is not None else n
    out = [
        f"PathFileType\t4\t(X/Y/Z)\t{file_name}",
        "\t".join(_HEADER_KEYS),
        "\t".join(
            [
                _fmt_rate(trial.rate),
                _fmt_rate(camera),
                str(n),
                str(m),
                units,
                _fmt_rate(orig_rate),
                str(orig_start),
                str(orig_n),
            ]
        ),
        "Frame#\tTime\t" + "\t".join(f"{nm}\t\t" for nm in trial.marker_names),
        "\t\t" + "\t".join(f"X{i}\tY{i}\tZ{i}" for i in range(1, m + 1)),
        "",
    ]
    values = trial.positions.reshape(n, 3 * m) / scale
    for i in range(n):
        cells = [str(int(trial.frames[i])), _fmt(float(trial.time[i]))]
        cells.extend(_fmt(v) for v in values[i].tolist())
        # Trailing tab as OpenSim writes: its reader drops one empty last token,
        # so a gap in the last marker would otherwise lose a column.
        out.append("\t".join(cells) + "\t")
    return "\n".join(out) + "\n"


def write_trc(path: str | os.PathLike[str], trial: MarkerTrial, units: str = "mm") -> Path:
    """Write ``trial`` as an OpenSim .trc file, atomically.

    Parameters
    ----------
    path : path-like
        Destination .trc file.
    trial : MarkerTrial
        Positions in metres; NaN is written as an empty cell (gap).
    units : {'mm', 'cm', 'm'}
        Units of the written file (default mm, as motion-capture exports).

    Returns
    -------
    Path
        The written file. Reading it back with :func:`read_trc` gives the same
        data to ~1e-15 relative.
    """
    path = Path(path)
    return atomic_write_text(path, format_trc(trial, units=units, file_name=path.name))
