"""Read and write OpenSim ExternalLoads XML files and look up their data.

Reads the OpenSim 3 format (``Version="20302"``, ``<isDisabled>``, optional
``external_loads_model_kinematics_file`` and
``lowpass_cutoff_frequency_for_load_kinematics``) and the OpenSim 4 format
(``<appliesForce>``). Writes the OpenSim 4 format. In OpenSim 4 the load
kinematics file and its filter moved to the tool setup files
(e.g. InverseDynamicsTool), so :func:`write_external_loads` does not write them.

Force data (.mot/.sto) follows OpenSim's convention: the force, point and torque
of force ``f`` are the columns ``f.force_identifier + 'x'|'y'|'z'`` etc., in
N, m and N·m, expressed in ``force_expressed_in_body`` (force, torque) and
``point_expressed_in_body`` (point) frames.
"""
from __future__ import annotations

import difflib
import os
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from footms.io.xml_text import escape, quoteattr

import numpy as np

from footms.io.atomic import atomic_write_text
from footms.io.errors import FootmsInputError
from footms.io.storage import Table, read_storage

#: OpenSimDocument Version written by :func:`write_external_loads` (OpenSim 4.0
#: format, read by OpenSim 4.0 to 4.6).
WRITE_VERSION = "40000"


@dataclass
class ExternalForce:
    """One OpenSim ExternalForce.

    Attributes
    ----------
    name : str
    applied_to_body : str
        Body the force acts on.
    force_expressed_in_body, point_expressed_in_body : str
        Frames of the force/torque and of the point data (default ``ground``).
    force_identifier, point_identifier, torque_identifier : str
        Column prefixes in the data file (``''`` = not given: no point means
        the body origin, no torque means zero torque, as in OpenSim).
    data_source_name : str
        Name of the Storage supplying the data (``'Unassigned'`` = the
        ExternalLoads datafile).
    enabled : bool
        ``appliesForce`` (OpenSim 4) / ``not isDisabled`` (OpenSim 3).
    """

    name: str
    applied_to_body: str
    force_expressed_in_body: str = "ground"
    point_expressed_in_body: str = "ground"
    force_identifier: str = ""
    point_identifier: str = ""
    torque_identifier: str = ""
    data_source_name: str = "Unassigned"
    enabled: bool = True


@dataclass
class ExternalLoads:
    """An OpenSim ExternalLoads set.

    Attributes
    ----------
    name : str
    forces : list of ExternalForce
    datafile : Path or None
        Force data file, resolved relative to the XML file's folder.
    model_kinematics_file : Path or None
        OpenSim 3 ``external_loads_model_kinematics_file`` (resolved likewise).
    lowpass_cutoff_frequency : float or None
        OpenSim 3 ``lowpass_cutoff_frequency_for_load_kinematics``, Hz
        (``None`` or negative: no filtering).
    source : Path or None
        XML file read.
    """

    name: str = ""
    forces: list[ExternalForce] = field(default_factory=list)
    datafile: Path | None = None
    model_kinematics_file: Path | None = None
    lowpass_cutoff_frequency: float | None = None
    source: Path | None = None


@dataclass
class ForceData:
    """Data of one external force, each array shape (N, 3).

    ``point`` is None when the force has no point identifier (applied at the
    body origin); ``torque`` is None when it has no torque identifier.
    Units as in the file (N, m, N·m).
    """

    force: np.ndarray
    point: np.ndarray | None
    torque: np.ndarray | None
    time: np.ndarray


def _text(elem: ET.Element, tag: str, default: str = "") -> str:
    child = elem.find(tag)
    if child is None or child.text is None:
        return default
    return child.text.strip()


def _bool(text: str, where: str) -> bool:
    v = text.strip().lower()
    if v in ("true", "1", "yes"):
        return True
    if v in ("false", "0", "no"):
        return False
    raise FootmsInputError(f"{where} is {text!r}; use true or false")


def _resolve(folder: Path, text: str) -> Path | None:
    if not text or text.lower() == "unassigned":
        return None
    p = Path(text)
    return p if p.is_absolute() else Path(os.path.normpath(folder / p))


def read_external_loads(path: str | os.PathLike[str], *, require_datafile: bool = True) -> ExternalLoads:
    """Read an OpenSim ExternalLoads XML file (OpenSim 3 or 4 format).

    Parameters
    ----------
    path : path-like
        The XML file.
    require_datafile : bool
        If True (default), a ``<datafile>`` that does not exist raises.

    Returns
    -------
    ExternalLoads
        Paths resolved relative to the XML file's folder.

    Raises
    ------
    FootmsInputError
        File missing, not XML, no ``<ExternalLoads>`` element, or a datafile
        that does not exist; the message names the file, the item and the fix.
    """
    path = Path(path)
    try:
        root = ET.parse(path).getroot()
    except FileNotFoundError:
        raise FootmsInputError(f"{path}: ExternalLoads file not found; fix the path") from None
    except ET.ParseError as exc:
        raise FootmsInputError(f"{path}: not valid XML ({exc}); fix the file") from None
    el = root if root.tag == "ExternalLoads" else root.find("ExternalLoads")
    if el is None:
        raise FootmsInputError(
            f"{path}: no <ExternalLoads> element under <{root.tag}>; this is not an "
            "OpenSim ExternalLoads file"
        )
    folder = path.parent
    forces: list[ExternalForce] = []
    objects = el.find("objects")
    for fe in (objects.findall("ExternalForce") if objects is not None else []):
        fname = fe.get("name", "")
        where = f"{path}: ExternalForce {fname!r}"
        if fe.find("appliesForce") is not None:
            enabled = _bool(_text(fe, "appliesForce"), f"{where} <appliesForce>")
        elif fe.find("isDisabled") is not None:
            enabled = not _bool(_text(fe, "isDisabled"), f"{where} <isDisabled>")
        else:
            enabled = True
        body = _text(fe, "applied_to_body")
        if not body:
            raise FootmsInputError(
                f"{where} has no <applied_to_body>; name the body the force acts on"
            )
        forces.append(
            ExternalForce(
                name=fname,
                applied_to_body=body,
                force_expressed_in_body=_text(fe, "force_expressed_in_body", "ground"),
                point_expressed_in_body=_text(fe, "point_expressed_in_body", "ground"),
                force_identifier=_text(fe, "force_identifier"),
                point_identifier=_text(fe, "point_identifier"),
                torque_identifier=_text(fe, "torque_identifier"),
                data_source_name=_text(fe, "data_source_name", "Unassigned"),
                enabled=enabled,
            )
        )
    datafile = _resolve(folder, _text(el, "datafile"))
    if require_datafile and datafile is not None and not datafile.exists():
        raise FootmsInputError(
            f"{path}: <datafile> {_text(el, 'datafile')!r} does not exist (looked for "
            f"{datafile}; relative paths are relative to the XML file's folder); fix the "
            "<datafile> entry or put the force data file there"
        )
    kin = _resolve(folder, _text(el, "external_loads_model_kinematics_file"))
    cutoff_txt = _text(el, "lowpass_cutoff_frequency_for_load_kinematics")
    try:
        cutoff = float(cutoff_txt) if cutoff_txt else None
    except ValueError:
        raise FootmsInputError(
            f"{path}: <lowpass_cutoff_frequency_for_load_kinematics> is {cutoff_txt!r}, "
            "not a number (Hz; -1 for no filter)"
        ) from None
    return ExternalLoads(
        name=el.get("name", ""),
        forces=forces,
        datafile=datafile,
        model_kinematics_file=kin,
        lowpass_cutoff_frequency=cutoff,
        source=path,
    )


def _similar(wanted: list[str], columns: list[str], prefix: str) -> list[str]:
    out: list[str] = []
    for w in wanted:
        out.extend(difflib.get_close_matches(w, columns, n=4, cutoff=0.6))
    stem = prefix.rstrip("_").lstrip("0123456789_")
    if stem:
        out.extend(c for c in columns if stem in c)
    seen: dict[str, None] = {}
    for c in out:
        seen.setdefault(c, None)
    return list(seen)[:12]


def load_external_forces(
    loads: ExternalLoads,
    table: Table | None = None,
    *,
    include_disabled: bool = False,
) -> dict[str, ForceData]:
    """Force, point and torque arrays of each external force.

    Parameters
    ----------
    loads : ExternalLoads
    table : Table, optional
        The force data; read from ``loads.datafile`` when omitted.
    include_disabled : bool
        Also return forces whose ``enabled`` is False.

    Returns
    -------
    dict of str to ForceData
        Keyed by force name, arrays (N, 3) taken from the columns
        ``identifier + 'x'/'y'/'z'`` (units and frames as in the file).

    Raises
    ------
    FootmsInputError
        A needed column is missing; the message names the data file, the
        ExternalLoads file, the force, the missing columns and similar columns
        present.
    """
    if table is None:
        if loads.datafile is None:
            raise FootmsInputError(
                f"{loads.source or 'ExternalLoads'}: no <datafile> given; pass the force "
                "data Table to load_external_forces or set the datafile"
            )
        if not loads.datafile.exists():
            raise FootmsInputError(
                f"{loads.source or 'ExternalLoads'}: <datafile> {loads.datafile} does not "
                "exist; fix the <datafile> entry"
            )
        table = read_storage(loads.datafile)
    cols = table.columns
    out: dict[str, ForceData] = {}
    for f in loads.forces:
        if not (f.enabled or include_disabled):
            continue
        if not f.force_identifier:
            raise FootmsInputError(
                f"{loads.source or 'ExternalLoads'}: ExternalForce {f.name!r} has no "
                "<force_identifier>; set it to the prefix of the force columns"
            )
        parts: dict[str, str] = {"force": f.force_identifier}
        if f.point_identifier:
            parts["point"] = f.point_identifier
        if f.torque_identifier:
            parts["torque"] = f.torque_identifier
        missing: list[str] = []
        prefixes: list[str] = []
        for prefix in parts.values():
            for ax in "xyz":
                if prefix + ax not in cols:
                    missing.append(prefix + ax)
                    prefixes.append(prefix)
        if missing:
            similar: list[str] = []
            for p in dict.fromkeys(prefixes):
                similar.extend(_similar([m for m in missing if m.startswith(p)], cols, p))
            similar = list(dict.fromkeys(similar))
            hint = (f"; similar columns present: {', '.join(similar)}" if similar
                    else f"; columns present: {', '.join(cols[:12])}")
            raise FootmsInputError(
                f"{table.source or 'force data'} (datafile of {loads.source or 'ExternalLoads'}): "
                f"ExternalForce {f.name!r} needs column(s) {', '.join(missing)}, which are "
                f"missing{hint}; fix the identifiers in the ExternalLoads file or the "
                "column labels of the data file"
            )
        arrays = {
            k: np.column_stack([table.column(p + ax) for ax in "xyz"]) for k, p in parts.items()
        }
        out[f.name] = ForceData(
            force=arrays["force"],
            point=arrays.get("point"),
            torque=arrays.get("torque"),
            time=table.time.copy(),
        )
    return out


def _rel(target: Path | None, folder: Path) -> str:
    if target is None:
        return ""
    t, f = Path(target).resolve(), folder.resolve()
    try:
        common = Path(os.path.commonpath([t, f]))
    except ValueError:  # different drive on Windows
        return str(t)
    if common == Path(common.anchor):  # only the root in common: keep it absolute
        return str(t)
    return os.path.relpath(t, f)


def format_external_loads(loads: ExternalLoads, folder: Path) -> str:
    """XML text (OpenSim 4 format) for ``loads``; paths made relative to ``folder``."""
    def tag(name: str, value: str, indent: str) -> str:
        return f"{indent}<{name}>{escape(value)}</{name}>"

    names = [f.name for f in loads.forces]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup or any(not n for n in names):
        raise FootmsInputError(
            f"write_external_loads: ExternalForce names must be unique and non-empty "
            f"(repeated: {', '.join(dup) or 'none'}); rename the forces"
        )
    i3, i4 = "\t\t\t", "\t\t\t\t"
    lines = [
        '<?xml version="1.0" encoding="UTF-8" ?>',
        f'<OpenSimDocument Version="{WRITE_VERSION}">',
        f"\t<ExternalLoads name={quoteattr(loads.name)}>",
        "\t\t<objects>",
    ]
    for f in loads.forces:
        lines.append(f"{i3}<ExternalForce name={quoteattr(f.name)}>")
        lines.append(tag("appliesForce", "true" if f.enabled else "false", i4))
        lines.append(tag("applied_to_body", f.applied_to_body, i4))
        lines.append(tag("force_expressed_in_body", f.force_expressed_in_body, i4))
        lines.append(tag("point_expressed_in_body", f.point_expressed_in_body, i4))
        lines.append(tag("force_identifier", f.force_identifier, i4))
        lines.append(tag("point_identifier", f.point_identifier, i4))
        lines.append(tag("torque_identifier", f.torque_identifier, i4))
        lines.append(tag("data_source_name", f.data_source_name or "Unassigned", i4))
        lines.append(f"{i3}</ExternalForce>")
    lines += [
        "\t\t</objects>",
        "\t\t<groups />",
        tag("datafile", _rel(loads.datafile, folder), "\t\t"),
        "\t</ExternalLoads>",
        "</OpenSimDocument>",
    ]
    return "\n".join(lines) + "\n"


def write_external_loads(path: str | os.PathLike[str], loads: ExternalLoads) -> Path:
    """Write ``loads`` as an OpenSim 4 ExternalLoads XML file, atomically.

    The datafile is written relative to the new file's folder. OpenSim 3's
    ``model_kinematics_file`` and ``lowpass_cutoff_frequency`` have no place in
    the OpenSim 4 format: when set, a warning says to put them in the tool setup.

    Returns
    -------
    Path
        The written file (loads with ``opensim.ExternalLoads(path, True)``).
    """
    path = Path(path)
    if loads.model_kinematics_file is not None or (
        loads.lowpass_cutoff_frequency is not None and loads.lowpass_cutoff_frequency > 0
    ):
        warnings.warn(
            f"{path}: OpenSim 4 ExternalLoads has no external_loads_model_kinematics_file "
            "or lowpass_cutoff_frequency_for_load_kinematics; they are not written; set "
            "the kinematics and filter in the tool setup (e.g. InverseDynamicsTool) instead",
            UserWarning,
            stacklevel=2,
        )
    return atomic_write_text(path, format_external_loads(loads, path.parent))
