"""Read and write OpenSim Storage files (.mot, .sto).

Layout::

    <name line>            (optional in the old version-0 format)
    version=1
    nRows=N
    nColumns=C             (time included)
    inDegrees=yes|no
    <any other key=value or free text lines>
    endheader
    time<tab>col1<tab>...
    t0<tab>v<tab>...

Both the OpenSim 3 style (``version=1``, ``Storage``) and the OpenSim 4
``STOFileAdapter`` style (``version=3``, ``DataType=double``,
``OpenSimVersion=...``) are read, as is the SIMM motion header
(``# SIMM Motion File Header:`` / ``name`` / ``datacolumns`` ...).

Values are returned exactly as printed in the file: **nothing is converted**.
Angles stay in whatever unit the file uses; :attr:`Table.in_degrees` says which
(``None`` when the header does not say; OpenSim then assumes degrees). Use
:meth:`Table.radians` to convert the rotational columns you name.
"""
from __future__ import annotations

import difflib

import math
import os
import re
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Iterable

import numpy as np
import pandas as pd

from footms.io.atomic import atomic_write_text
from footms.io.errors import FootmsInputError
from footms.io.input_files import read_input_text

#: Header keys footms writes itself; other keys in ``Table.header`` are copied.
_RESERVED = {"version", "nrows", "ncolumns", "indegrees", "datatype", "opensimversion"}


@dataclass
class Table:
    """A time table read from / written to a .mot or .sto file.

    Attributes
    ----------
    columns : list of str
        Column labels in file order, normally starting with ``'time'``.
    data : ndarray, shape (N, C)
        Values as printed in the file (no unit conversion).
    name : str
        The name line of the header ('' if absent).
    in_degrees : bool or None
        ``inDegrees`` header value; ``None`` when the file does not say.
    header : dict of str to str
        All ``key=value`` header lines, keys as spelled in the file.
    header_lines : list of str
        Header lines that are not ``key=value`` (e.g. SIMM header lines).
    source : Path or None
        File the table was read from.
    """

    columns: list[str]
    data: np.ndarray
    name: str = ""
    in_degrees: bool | None = None
    header: dict[str, str] = field(default_factory=dict)
    header_lines: list[str] = field(default_factory=list)
    source: Path | None = None

    def __post_init__(self) -> None:
        self.columns = list(self.columns)
        self.data = np.asarray(self.data, dtype=float)
        if self.data.ndim == 1 and len(self.columns) == 1:
            self.data = self.data.reshape(-1, 1)
        if self.data.ndim != 2 or self.data.shape[1] != len(self.columns):
            raise FootmsInputError(
                f"{self._where()}: data has shape {self.data.shape} but there are "
                f"{len(self.columns)} column labels; give one label per column"
            )

    def _where(self) -> str:
        return str(self.source) if self.source else "Table"

    @property
    def n_rows(self) -> int:
        """Number of rows N."""
        return int(self.data.shape[0])

    @property
    def time(self) -> np.ndarray:
        """The ``time`` column, s, shape (N,)."""
        for i, c in enumerate(self.columns):
            if c.lower() == "time":
                return self.data[:, i]
        raise FootmsInputError(
            f"{self._where()}: no 'time' column (columns: {', '.join(self.columns[:8])}"
            f"{'...' if len(self.columns) > 8 else ''}); the first column of an OpenSim "
            "Storage file must be labelled 'time'"
        )

    def has_column(self, name: str) -> bool:
        """True when a column is labelled ``name`` (exact match)."""
        return name in self.columns

    def column(self, name: str) -> np.ndarray:
        """Values of column ``name``, shape (N,), as in the file."""
        try:
            i = self.columns.index(name)
        except ValueError:
            close = difflib.get_close_matches(name, self.columns, n=5, cutoff=0.6)
            hint = f"; similar columns: {', '.join(close)}" if close else ""
            raise FootmsInputError(
                f"{self._where()}: no column named {name!r}{hint}"
            ) from None
        return self.data[:, i]

    def to_dataframe(self) -> "pd.DataFrame":
        """The data as a :class:`pandas.DataFrame` (one column per label)."""
        return pd.DataFrame(self.data.copy(), columns=list(self.columns))

    def _convert(self, names: Iterable[str], factor: float, to_degrees: bool) -> "Table":
        names = set(names)
        data = self.data.copy()
        for i, c in enumerate(self.columns):
            if c in names and c.lower() != "time":
                data[:, i] *= factor
        return replace(self, data=data, in_degrees=to_degrees,
                       header=dict(self.header), header_lines=list(self.header_lines))

    def radians(self, rotational: Iterable[str], *, assume_degrees: bool | None = None) -> "Table":
        """Copy with the named rotational columns in radians.

        Parameters
        ----------
        rotational : iterable of str
            Labels of rotational columns (e.g. the model's rotational
            coordinate names). Labels not in the table are ignored; the other
            columns (translations in m, forces) are never touched.
        assume_degrees : bool, optional
            Unit to assume when the file does not say (``in_degrees is None``).
            OpenSim assumes degrees for such files; footms makes you choose.

        Returns
        -------
        Table
            New table with ``in_degrees=False``; this table is unchanged.
        """
        deg = self._unit(assume_degrees, "radians")
        return self._convert(rotational, math.pi / 180.0 if deg else 1.0, to_degrees=False)

    def degrees(self, rotational: Iterable[str], *, assume_degrees: bool | None = None) -> "Table":
        """Copy with the named rotational columns in degrees (see :meth:`radians`)."""
        deg = self._unit(assume_degrees, "degrees")
        return self._convert(rotational, 1.0 if deg else 180.0 / math.pi, to_degrees=True)

    def _unit(self, assume_degrees: bool | None, target: str) -> bool:
        if self.in_degrees is not None:
            return self.in_degrees
        if assume_degrees is None:
            raise FootmsInputError(
                f"{self._where()}: the header has no inDegrees line, so footms does not "
                f"know the angle unit; fix: call .{target}(..., assume_degrees=True) "
                "(what OpenSim assumes) or add inDegrees=yes/no to the header"
            )
        return bool(assume_degrees)


def _parse_bool(value: str) -> bool | None:
    v = value.strip().lower()
    if v in ("yes", "true", "1"):
        return True
    if v in ("no", "false", "0"):
        return False
    return None


def _split(line: str) -> list[str]:
    line = line.rstrip("\r\n")
    if "\t" not in line:
        return line.split()
    return [c.strip() for c in line.split("\t")]


def _to_float(tok: str) -> float:
    """float() that also accepts C-library spellings of NaN/Inf (-nan(ind), 1.#INF)."""
    try:
        return float(tok)
    except ValueError:
        low = tok.lower()
        if low.lstrip("+-").startswith("nan") or low.endswith("#ind"):
            return math.nan
        if low.endswith("#inf"):
            return -math.inf if low.startswith("-") else math.inf
        raise


#: an empty cell between tabs, or at a line's start: the fast parse (whitespace-separated) would
#: shift the row's values, so such files take the careful one
_EMPTY_CELL = re.compile(r"\t[ ]*\t|^[ ]*\t", re.MULTILINE)


def _parse_numbers(rows: list[str], ncol: int) -> np.ndarray | None:
    """The data rows as numbers by numpy's parser, or None where the careful parse is needed.

    Parameters
    ----------
    rows : list of str
        The lines after the column labels (blank lines allowed).
    ncol : int
        The number of column labels.

    Returns
    -------
    numpy.ndarray or None
        Shape (n_rows, ncol), the values exactly as :func:`_parse_rows` gives them; None when a
        row has an empty cell, a count other than ``ncol`` or a token numpy does not read (a
        C-library NaN spelling, a non-number), which :func:`_parse_rows` then handles or reports.
    """
    block = "\n".join(rows)
    if "\t" in block and ("\t\t" in block or "\n\t" in block or block.startswith("\t")
                          or (" \t" in block and _EMPTY_CELL.search(block))):
        return None
    if not any(r.strip() for r in rows):
        return np.empty((0, ncol))
    try:
        data = np.loadtxt(rows, dtype=float, comments=None, ndmin=2)
    except ValueError:
        return None
    if data.shape[1:] != (ncol,) and data.size:
        return None
    return data.reshape(-1, ncol)


def _parse_rows(path: Path, lines: list[str], idx: int, columns: list[str]) -> np.ndarray:
    """The data rows after the label line ``idx``, cell by cell, with a message naming any bad one.

    Parameters
    ----------
    path : Path
        The file (for messages).
    lines : list of str
        All its lines.
    idx : int
        Index of the column-label line.
    columns : list of str
        The column labels (ncol of them).

    Returns
    -------
    numpy.ndarray
        Shape (n_rows, ncol); an empty cell is NaN.

    Raises
    ------
    FootmsInputError
        A truncated or too long row, or a value that is not a number (file, line, column, fix).
    """
    ncol = len(columns)
    rows: list[list[float]] = []
    for j in range(idx + 1, len(lines)):
        ln = lines[j]
        if not ln.strip():
            continue
        cells = _split(ln)
        if len(cells) > ncol and not any(cells[ncol:]):
            cells = cells[:ncol]
        if len(cells) != ncol:
            kind = "truncated row" if len(cells) < ncol else "row too long"
            raise FootmsInputError(
                f"{path}, line {j + 1}: {kind}: {len(cells)} values for {ncol} column "
                "labels; fix the row or the label line (re-export if the file was cut off)"
            )
        try:
            rows.append([_to_float(c) if c else math.nan for c in cells])
        except ValueError:
            bad = next(k for k, c in enumerate(cells) if c and not _is_float(c))
            raise FootmsInputError(
                f"{path}, line {j + 1}: value {cells[bad]!r} in column {columns[bad]!r} is "
                "not a number"
            ) from None
    return np.asarray(rows, dtype=float).reshape(len(rows), ncol)


def read_storage(path: str | os.PathLike[str]) -> Table:
    """Read an OpenSim .mot or .sto file.

    Parameters
    ----------
    path : path-like
        The file.

    Returns
    -------
    Table
        Values exactly as in the file (angles in the file's unit, see
        :attr:`Table.in_degrees`).

    Raises
    ------
    FootmsInputError
        No ``endheader`` line, no column labels, truncated or non-numeric rows,
        a time that is not a finite number; the message names the file, the
        line and the fix.

    Warns
    -----
    UserWarning
        When ``nRows``/``nColumns`` disagree with the data, or labels repeat.
    """
    path = Path(path)
    text = read_input_text(path, "Storage file")
    lines = text.splitlines()

    end = next((i for i, ln in enumerate(lines) if ln.strip().lower() == "endheader"), None)
    if end is None:
        raise FootmsInputError(
            f"{path}: no 'endheader' line; an OpenSim .mot/.sto header (name, version=, "
            "nRows=, nColumns=, inDegrees=) must end with a line 'endheader'"
        )
    name = ""
    header: dict[str, str] = {}
    header_lines: list[str] = []
    for i in range(end):
        ln = lines[i].strip()  # also drops trailing tabs
        if not ln:
            continue
        if "=" in ln:
            k, v = ln.split("=", 1)
            header[k.strip()] = v.strip()
        elif i == 0:
            name = ln
        else:
            header_lines.append(ln)
    lower = {k.lower(): v for k, v in header.items()}
    in_degrees = _parse_bool(lower["indegrees"]) if "indegrees" in lower else None

    idx = end + 1
    while idx < len(lines) and not lines[idx].strip():
        idx += 1
    if idx >= len(lines):
        raise FootmsInputError(
            f"{path}: nothing after 'endheader'; the next line must hold the column "
            "labels (time<tab>...)"
        )
    columns = _split(lines[idx])
    while columns and not columns[-1]:
        columns.pop()
    if not columns:
        raise FootmsInputError(f"{path}, line {idx + 1}: empty column-label line")
    ncol = len(columns)
    data = _parse_numbers(lines[idx + 1:], ncol)
    if data is None:  # the careful parse, which names the line and the cell at fault
        data = _parse_rows(path, lines, idx, columns)
    tcol = next((k for k, c in enumerate(columns) if c.lower() == "time"), None)
    if tcol is not None and data.shape[0] and not np.all(np.isfinite(data[:, tcol])):
        bad = int(np.flatnonzero(~np.isfinite(data[:, tcol]))[0])
        row_line = [j for j in range(idx + 1, len(lines)) if lines[j].strip()][bad]
        raise FootmsInputError(
            f"{path}, line {row_line + 1}: the time is {lines[row_line].split()[0] if lines[row_line].split() else ''!r}"
            " (not a finite number); every row needs its time in seconds. Fix: repair or re-export the file"
        )

    for key, actual in (("nrows", data.shape[0]), ("ncolumns", ncol)):
        if key in lower:
            try:
                stated = int(float(lower[key]))
            except ValueError:
                stated = None
            if stated != actual:
                warnings.warn(
                    f"{path}: header says {key[0]}{key[1:].capitalize()}={lower[key]} but the "
                    f"file has {actual}; footms uses the data as found",
                    UserWarning,
                    stacklevel=2,
                )
    dup = sorted({c for c in columns if columns.count(c) > 1})
    if dup:
        warnings.warn(
            f"{path}: column labels repeat: {', '.join(dup)}; Table.column() returns the first",
            UserWarning,
            stacklevel=2,
        )
    return Table(
        columns=columns,
        data=data,
        name=name,
        in_degrees=in_degrees,
        header=header,
        header_lines=header_lines,
        source=path,
    )


def _is_float(tok: str) -> bool:
    try:
        _to_float(tok)
    except ValueError:
        return False
    return True


#: Aliases: the format is the same for both extensions.
read_mot = read_storage
read_sto = read_storage


def format_storage(table: Table, name: str | None = None, path: str | os.PathLike[str] | None = None) -> str:
    """Text of an OpenSim Storage file (version=1 header) for ``table``.

    NaN is written as ``nan``: OpenSim's ``TimeSeriesTable`` reads it, but its
    legacy ``Storage`` class (used by e.g. ExternalLoads and the IK/ID tools)
    stops reading at the first NaN row, so a warning is issued.

    Parameters
    ----------
    table : Table
        First column must be ``time``. ``in_degrees`` must be set (True/False)
        so the written file says its angle unit.
    name : str, optional
        Name line; defaults to ``table.name`` or ``'footms'``.
    path : path-like, optional
        Destination, only used to name it in error messages.

    Returns
    -------
    str
        File contents; numbers as Python ``repr`` (shortest text that reads back
        to the same float), NaN as ``nan``.
    """
    where = f"writing {path}" if path is not None else f"writing {table.source or 'Table'}"
    if not table.columns or table.columns[0].lower() != "time":
        raise FootmsInputError(
            f"{where}: the first column is {table.columns[:1]}, but OpenSim needs 'time' "
            "first; reorder the columns"
        )
    if table.in_degrees is None:
        raise FootmsInputError(
            f"{where}: Table.in_degrees is None; set it to True or False before writing "
            "so the file's inDegrees line is right"
        )
    bad = [c for c in table.columns if not c or any(ch in c for ch in "\t\n\r")]
    if bad:
        raise FootmsInputError(f"{where}: column labels {bad!r} are empty or hold tabs/newlines")
    title = (name if name is not None else table.name) or "footms"
    if "=" in title or "\n" in title:
        raise FootmsInputError(f"{where}: name line {title!r} must not contain '=' or a newline")
    n, c = table.data.shape
    out = [
        title,
        "version=1",
        f"nRows={n}",
        f"nColumns={c}",
        f"inDegrees={'yes' if table.in_degrees else 'no'}",
    ]
    for k, v in table.header.items():
        if k.lower() not in _RESERVED:
            out.append(f"{k}={v}")
    out.append("endheader")
    nan = np.isnan(table.data)
    if nan.any():
        cols = [table.columns[j] for j in np.flatnonzero(nan.any(axis=0))]
        warnings.warn(
            f"{where}: {int(nan.sum())} NaN value(s) written as 'nan' (column "
            f"{', '.join(cols[:8])}{'...' if len(cols) > 8 else ''}); OpenSim's "
            "TimeSeriesTable reads them but its legacy Storage class (ExternalLoads, "
            "IK/ID tools) stops at the first NaN row; fill or trim the gaps first",
            UserWarning,
            stacklevel=3,
        )
    out.append("\t".join(table.columns))
    for row in table.data.tolist():
        out.append("\t".join(map(repr, row)))
    return "\n".join(out) + "\n"


def write_sto(path: str | os.PathLike[str], table: Table, name: str | None = None, *, durable: bool = False) -> Path:
    """Write ``table`` as an OpenSim .sto file, atomically (see :func:`format_storage`).

    ``durable``: fsync before the rename. Off by default: a results table can be made again (the
    pipeline checks its outputs' hashes), and a reader still never sees a half-written file; an
    fsync costs 0.05-0.2 s per file on a busy disk, a large part of a whole ``footms id``.
    """
    return atomic_write_text(path, format_storage(table, name=name, path=path), durable=durable)


def write_mot(path: str | os.PathLike[str], table: Table, name: str | None = None, *, durable: bool = False) -> Path:
    """Write ``table`` as an OpenSim .mot file, atomically (same format and ``durable`` as :func:`write_sto`)."""
    return atomic_write_text(path, format_storage(table, name=name, path=path), durable=durable)
