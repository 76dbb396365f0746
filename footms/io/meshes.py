"""Bone meshes: read STL (own reader), PLY/OBJ (trimesh) and VTK XML PolyData (.vtp, own reader).

Every mesh returned by :func:`read_mesh` is a :class:`trimesh.Trimesh` in
metres. The subject declares the units of its meshes (``m`` or ``mm``); a
mesh whose size does not fit a foot bone in the declared units is an error
that names the file and the fix. An open (non-watertight) mesh is accepted
with a :class:`MeshWarning` that names the file and the fallback used for
its volume, centroid and inertia (the convex hull).

VTP support: ``<PolyData>`` pieces with ``Points`` and ``Polys``
(connectivity/offsets) stored ``ascii``, ``binary`` (base64, optionally
zlib-compressed) or in an ``AppendedData`` block (raw or base64, optionally
zlib-compressed). Polygons with more than three vertices are fan-triangulated.
``Strips`` are triangulated too; ``Verts`` and ``Lines`` are ignored.
"""
from __future__ import annotations

import base64
import warnings
import xml.etree.ElementTree as ET
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np
import trimesh

from footms.io.atomic import atomic_write_text
from footms.io.errors import FootmsInputError

__all__ = [
    "MeshWarning",
    "MassProperties",
    "UNIT_SCALE",
    "PLAUSIBLE_EXTENT_M",
    "PLAUSIBLE_SHANK_EXTENT_M",
    "read_vtp",
    "read_stl",
    "read_mesh",
    "check_plausible_size",
    "mass_properties",
    "write_vtp",
]

#: metres per declared mesh unit
UNIT_SCALE = {"m": 1.0, "mm": 1e-3}

#: (min, max) largest bounding-box extent of one foot bone, in metres. A
#: child's distal phalanx is a few mm, an adult calcaneus about 9 cm.
PLAUSIBLE_EXTENT_M = (1.5e-3, 0.35)
#: (min, max) for a shank bone (tibia, fibula): a partial scan's distal end up to a tall adult's
#: whole tibia (about 45 cm), m
PLAUSIBLE_SHANK_EXTENT_M = (1.5e-3, 0.6)


class MeshWarning(UserWarning):
    """A mesh was accepted with a fallback (open mesh, flipped normals, ...)."""


# --------------------------------------------------------------------- VTP
_VTK_DTYPES = {
    "Int8": "i1", "UInt8": "u1", "Int16": "i2", "UInt16": "u2",
    "Int32": "i4", "UInt32": "u4", "Int64": "i8", "UInt64": "u8",
    "Float32": "f4", "Float64": "f8",
}


class _VtpContext:
    def __init__(self, path: Path, root: ET.Element, raw_appended: Optional[bytes]):
        self.path = path
        self.byte_order = "<" if root.get("byte_order", "LittleEndian") == "LittleEndian" else ">"
        self.header = "u8" if root.get("header_type", "UInt32") == "UInt64" else "u4"
        self.compressed = root.get("compressor") is not None
        self.compressor = root.get("compressor")
        self.raw_appended = raw_appended
        app = root.find("AppendedData")
        self.appended_encoding = app.get("encoding", "raw") if app is not None else None
        self.appended_text = (app.text or "") if app is not None else ""


def _decode_block(ctx: _VtpContext, data: bytes, dtype: np.dtype, what: str) -> np.ndarray:
    """Decode one binary DataArray payload (header + data), zlib if declared."""
    hsize = np.dtype(ctx.header).itemsize
    hdt = np.dtype(ctx.byte_order + ctx.header)
    if not ctx.compressed:
        (nbytes,) = np.frombuffer(data[:hsize], dtype=hdt)
        return np.frombuffer(data[hsize:hsize + int(nbytes)], dtype=dtype)
    if ctx.compressor != "vtkZLibDataCompressor":
        raise FootmsInputError(
            f"{ctx.path}: {what} uses compressor '{ctx.compressor}'; footms reads only "
            "uncompressed or zlib VTP data. Fix: re-save the mesh as ASCII VTP, STL or PLY."
        )
    nblocks = int(np.frombuffer(data[:hsize], dtype=hdt)[0])
    head = np.frombuffer(data[: hsize * (3 + nblocks)], dtype=hdt)
    sizes = head[3:3 + nblocks].astype(int)
    pos = hsize * (3 + nblocks)
    out = bytearray()
    for s in sizes:
        out += zlib.decompress(data[pos:pos + s])
        pos += s
    return np.frombuffer(bytes(out), dtype=dtype)


def _b64_chars(nbytes: int) -> int:
    return -(-nbytes // 3) * 4


def _b64_block(ctx: _VtpContext, text: str, dtype: np.dtype, what: str) -> np.ndarray:
    """Base64 binary payload (VTK encodes the header separately from the data)."""
    text = "".join(text.split())
    hsize = np.dtype(ctx.header).itemsize
    hdt = np.dtype(ctx.byte_order + ctx.header)
    try:
        if not ctx.compressed:
            hchars = _b64_chars(hsize)
            if text[hchars - 1:hchars] == "=":  # header encoded on its own
                data = base64.b64decode(text[:hchars])[:hsize] + base64.b64decode(text[hchars:])
            else:
                data = base64.b64decode(text)
            return _decode_block(ctx, data, dtype, what)
        nblocks = int(np.frombuffer(base64.b64decode(text[:_b64_chars(hsize)])[:hsize], dtype=hdt)[0])
        hbytes = hsize * (3 + nblocks)
        hchars = _b64_chars(hbytes)
        data = base64.b64decode(text[:hchars])[:hbytes] + base64.b64decode(text[hchars:])
    except (ValueError, IndexError) as exc:
        raise FootmsInputError(f"{ctx.path}: {what}: corrupt base64 data ({exc})") from exc
    return _decode_block(ctx, data, dtype, what)


def _read_array(ctx: _VtpContext, da: ET.Element, what: str) -> np.ndarray:
    vtype = da.get("type", "Float32")
    if vtype not in _VTK_DTYPES:
        raise FootmsInputError(f"{ctx.path}: {what} has unsupported data type '{vtype}'")
    dtype = np.dtype(ctx.byte_order + _VTK_DTYPES[vtype])
    fmt = da.get("format", "ascii")
    if fmt == "ascii":
        text = da.text or ""
        return np.array(text.split(), dtype=float if dtype.kind == "f" else np.int64)
    if fmt == "binary":
        return _b64_block(ctx, da.text or "", dtype, what)
    if fmt == "appended":
        off = int(da.get("offset", "0"))
        if ctx.appended_encoding == "raw":
            if ctx.raw_appended is None:
                raise FootmsInputError(f"{ctx.path}: {what}: AppendedData block not found")
            data = ctx.raw_appended[off:]
            return _decode_block(ctx, data, dtype, what)
        text = "".join(ctx.appended_text.split()).lstrip("_")
        return _b64_block(ctx, text[off:], dtype, what)
    raise FootmsInputError(
        f"{ctx.path}: {what} has format '{fmt}'; expected ascii, binary or appended. "
        "Fix: re-save the mesh as ASCII VTP, STL or PLY."
    )


def _split_raw_appended(blob: bytes) -> tuple[bytes, Optional[bytes]]:
    """Cut a raw ``<AppendedData encoding="raw">_...`` block out of the XML."""
    start = blob.find(b"<AppendedData")
    if start < 0:
        return blob, None
    head_end = blob.find(b">", start)
    if b'encoding="raw"' not in blob[start:head_end]:
        return blob, None
    us = blob.find(b"_", head_end)
    end = blob.rfind(b"</AppendedData>")
    raw = blob[us + 1:end]
    xml = blob[: head_end + 1] + b"</AppendedData>" + blob[end + len(b"</AppendedData>"):]
    return xml, raw


def read_vtp(path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (n, 3) and triangles (m, 3) of a VTK XML PolyData file (all pieces)."""
    path = Path(path)
    blob = path.read_bytes()
    xml, raw = _split_raw_appended(blob)
    try:
        root = ET.fromstring(xml)
    except ET.ParseError as exc:
        raise FootmsInputError(f"{path}: not a readable VTK XML file ({exc})") from exc
    if root.tag != "VTKFile" or root.get("type") != "PolyData":
        raise FootmsInputError(
            f"{path}: expected a VTKFile of type PolyData, got <{root.tag} type="
            f"'{root.get('type')}'>. Fix: export the bone surface as .vtp PolyData, STL or PLY."
        )
    ctx = _VtpContext(path, root, raw)
    verts_all, faces_all, base = [], [], 0
    for piece in root.iter("Piece"):
        da = piece.find("Points/DataArray")
        if da is None:
            raise FootmsInputError(f"{path}: a Piece has no <Points> DataArray")
        ncomp = int(da.get("NumberOfComponents", "3"))
        pts = _read_array(ctx, da, "Points").astype(float).reshape(-1, ncomp)[:, :3]
        tris: list[np.ndarray] = []
        for kind in ("Polys", "Strips"):
            cell = piece.find(kind)
            if cell is None:
                continue
            arrays = {d.get("Name"): d for d in cell.findall("DataArray")}
            if "connectivity" not in arrays or "offsets" not in arrays:
                raise FootmsInputError(f"{path}: <{kind}> needs 'connectivity' and 'offsets' arrays")
            conn = _read_array(ctx, arrays["connectivity"], f"{kind}/connectivity").astype(np.int64)
            offs = _read_array(ctx, arrays["offsets"], f"{kind}/offsets").astype(np.int64)
            starts = np.concatenate([[0], offs[:-1]])
            for s, e in zip(starts, offs):
                poly = conn[s:e]
                if len(poly) < 3:
                    continue
                if kind == "Polys":
                    tris.extend(np.array([poly[0], poly[i], poly[i + 1]]) for i in range(1, len(poly) - 1))
                else:  # triangle strip, alternate winding
                    for i in range(len(poly) - 2):
                        t = poly[i:i + 3]
                        tris.append(t if i % 2 == 0 else t[[1, 0, 2]])
        if tris:
            faces_all.append(np.vstack(tris) + base)
        verts_all.append(pts)
        base += len(pts)
    if not verts_all or not faces_all:
        raise FootmsInputError(f"{path}: no polygons found (a bone mesh needs <Polys>)")
    verts = np.vstack(verts_all)
    faces = np.vstack(faces_all)
    if faces.min() < 0 or faces.max() >= len(verts):
        raise FootmsInputError(f"{path}: polygon connectivity refers to points that do not exist")
    return verts, faces


def write_vtp(path, vertices, faces) -> None:
    """Write an ASCII VTP (points + triangle polys), the format OpenSim displays.

    ``vertices`` (n, 3) float, written as given (OpenSim reads mesh files in
    m, in the frame of the body they are attached to); ``faces`` (m, 3) int,
    0-based vertex indices.
    """
    v = np.asarray(vertices, dtype=float)
    f = np.asarray(faces, dtype=np.int64)
    # rows as Python lists: formatting numpy scalars one by one takes about twice as long (same text)
    pts = "\n".join(f"\t\t\t {a: .6f} {b: .6f} {c: .6f}" for a, b, c in v.tolist())
    conn = "\n".join(f"\t\t\t\t\t{a} {b} {c}" for a, b, c in f.tolist())
    offs = " ".join(str(3 * (i + 1)) for i in range(len(f)))
    text = (
        '<?xml version="1.0"?>\n'
        '<VTKFile type="PolyData" version="0.1" byte_order="LittleEndian">\n'
        "\t<PolyData>\n"
        f'\t\t<Piece NumberOfPoints="{len(v)}" NumberOfVerts="0" NumberOfLines="0" '
        f'NumberOfStrips="0" NumberOfPolys="{len(f)}">\n'
        "\t\t<Points>\n"
        '\t\t<DataArray type="Float32" NumberOfComponents="3" format="ascii">\n'
        f"{pts}\n\t\t</DataArray>\n\t\t</Points>\n"
        "\t\t\t<Polys>\n"
        '\t\t\t\t<DataArray type="Int32" Name="connectivity" format="ascii">\n'
        f"{conn}\n\t\t\t\t</DataArray>\n"
        '\t\t\t\t<DataArray type="Int32" Name="offsets" format="ascii">\n'
        f"\t\t\t\t\t{offs}\n\t\t\t\t</DataArray>\n"
        "\t\t\t</Polys>\n\t\t</Piece>\n\t</PolyData>\n</VTKFile>\n"
    )
    atomic_write_text(Path(path), text, make_folder=True)


# --------------------------------------------------------------- read/check
def check_plausible_size(mesh: trimesh.Trimesh, path, units: str,
                         extent_m: tuple[float, float] = PLAUSIBLE_EXTENT_M) -> None:
    """Raise FootmsInputError when the bone's size does not fit the declared units."""
    ext = float(np.max(mesh.extents)) if len(mesh.vertices) else 0.0
    lo, hi = extent_m
    if ext > hi:
        guess = (
            "the file looks like millimetres declared as metres; set `mesh_units: mm` in subject.yaml"
            if units == "m" and lo <= ext * 1e-3 <= hi
            else "check the units and the scale of the mesh (mesh_units in subject.yaml)"
        )
        raise FootmsInputError(
            f"{path}: bone mesh is {ext:.4g} m across with mesh_units '{units}', too large for a foot "
            f"bone (expected {lo:g}..{hi:g} m). Fix: {guess}."
        )
    if ext < lo:
        guess = (
            "the file looks like metres declared as millimetres; set `mesh_units: m` in subject.yaml"
            if units == "mm" and lo <= ext * 1e3 <= hi
            else "check the units and the scale of the mesh (mesh_units in subject.yaml)"
        )
        raise FootmsInputError(
            f"{path}: bone mesh is {ext:.4g} m across with mesh_units '{units}', too small for a foot "
            f"bone (expected {lo:g}..{hi:g} m). Fix: {guess}."
        )


def read_stl(path) -> tuple[np.ndarray, np.ndarray]:
    """Triangles of an STL file, binary or ASCII: ``(vertices (3T, 3), faces (T, 3))`` in file units.

    Binary when the size is 84 + 50 T bytes for the T triangles its header
    counts (even if the header starts with ``solid``), else ASCII (``solid``
    ... ``vertex x y z`` ... ``endsolid``). Anything else, empty files and
    non-finite coordinates are a :class:`FootmsInputError` naming the file.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise FootmsInputError(f"{path}: cannot read the mesh file ({exc.strerror or exc})") from None
    tri = None
    if len(data) >= 84:
        n = int(np.frombuffer(data, "<u4", 1, 80)[0])
        if len(data) == 84 + 50 * n:
            rec = np.frombuffer(data, np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]), n, 84)
            tri = rec["v"].astype(float)
    if tri is None:
        head = data[:512].lstrip()
        text = None
        if head[:5].lower() == b"solid":
            try:
                text = data.decode("ascii")
            except UnicodeDecodeError:
                text = None
        if text is None:
            n = int(np.frombuffer(data, "<u4", 1, 80)[0]) if len(data) >= 84 else 0
            raise FootmsInputError(
                f"{path}: not an STL file: a binary STL of the {n} triangles its header counts would be "
                f"{84 + 50 * n} bytes, the file has {len(data)}, and it is not ASCII STL text ('solid ...'). "
                "Fix: export the mesh again as STL (binary or ASCII)")
        vals = []
        for k, line in enumerate(text.splitlines(), 1):
            words = line.split()
            if words and words[0].lower() == "vertex":
                try:
                    if len(words) != 4:
                        raise ValueError
                    vals.append([float(w) for w in words[1:]])
                except ValueError:
                    raise FootmsInputError(f"{path}: line {k}: {line.strip()[:60]!r} is not `vertex x y z`. "
                                           "Fix: export the mesh again") from None
        if len(vals) % 3:
            raise FootmsInputError(f"{path}: {len(vals)} vertices, not a multiple of 3 (one triangle is "
                                   "incomplete). Fix: export the mesh again")
        tri = np.asarray(vals, float).reshape(-1, 3, 3)
    if tri.shape[0] == 0:
        raise FootmsInputError(f"{path}: the STL file has no triangles")
    if not np.all(np.isfinite(tri)):
        raise FootmsInputError(f"{path}: the STL file has NaN/Inf coordinates. Fix: export the mesh again")
    return tri.reshape(-1, 3), np.arange(3 * tri.shape[0]).reshape(-1, 3)


def read_mesh(path, units: str = "m", *, check_size: bool = True,
              extent_m: tuple[float, float] = PLAUSIBLE_EXTENT_M) -> trimesh.Trimesh:
    """Read one bone mesh and return it in metres.

    ``units`` is what the subject declared (``"m"`` or ``"mm"``). Duplicate
    vertices are merged so a closed surface is recognised as watertight; a
    closed mesh with inward normals is flipped (with a MeshWarning). Open
    meshes are returned as they are, with a MeshWarning (see
    :func:`mass_properties` for the fallback).
    """
    path = Path(path)
    if units not in UNIT_SCALE:
        raise FootmsInputError(
            f"{path}: mesh units '{units}' not understood; use one of {sorted(UNIT_SCALE)}"
        )
    if not path.is_file():
        raise FootmsInputError(f"{path}: mesh file not found. Fix: correct the path in subject.yaml")
    suffix = path.suffix.lower()
    if suffix == ".vtp":
        v, f = read_vtp(path)
        mesh = trimesh.Trimesh(vertices=v, faces=f, process=True)
    elif suffix == ".stl":
        v, f = read_stl(path)
        mesh = trimesh.Trimesh(vertices=v, faces=f, process=True)
        if len(mesh.faces) == 0:
            raise FootmsInputError(f"{path}: no triangles found in the mesh (all degenerate)")
    elif suffix in (".ply", ".obj", ".off", ".glb", ".gltf"):
        try:
            loaded = trimesh.load(str(path), force="mesh", process=True)
        except ImportError:  # trimesh tried an optional decoder on bytes it could not parse
            raise FootmsInputError(f"{path}: not a readable {suffix} mesh (its bytes are not valid {suffix}; "
                                   "Fix: export the mesh again)") from None
        except Exception as exc:  # trimesh raises many types
            raise FootmsInputError(f"{path}: not a readable {suffix} mesh ({type(exc).__name__}: {exc}). "
                                   "Fix: export the mesh again") from None
        if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
            raise FootmsInputError(f"{path}: no triangles found in the mesh")
        mesh = loaded
    else:
        raise FootmsInputError(
            f"{path}: unsupported mesh format '{suffix}'. Fix: use .stl, .ply, .obj or .vtp"
        )
    mesh.apply_scale(UNIT_SCALE[units])
    if check_size:
        check_plausible_size(mesh, path, units, extent_m)
    mesh.metadata["file"] = str(path)
    if mesh.is_watertight:
        if mesh.volume < 0:
            mesh.invert()
    else:
        warnings.warn(
            f"{path}: mesh is not closed (not watertight); its volume, centroid and inertia use "
            "the convex hull of its vertices instead. Fix: close the surface (fill holes) in the "
            "segmentation software for exact values.",
            MeshWarning,
            stacklevel=2,
        )
    return mesh


# --------------------------------------------------------- mass properties
@dataclass
class MassProperties:
    """Volume (m^3), centroid (m) and unit-density inertia about the centroid (m^5).

    ``inertia`` is the 3x3 tensor at density 1 kg/m^3 in the mesh frame; multiply by
    the density (kg/m^3) for kg m^2. ``source`` is ``"mesh"`` or ``"convex hull"``.
    """

    volume: float
    centroid: np.ndarray
    inertia: np.ndarray
    source: str = "mesh"


def mass_properties(mesh: trimesh.Trimesh, name: str = "") -> MassProperties:
    """Uniform-density mass properties of a closed mesh; convex hull for an open one.

    ``mesh`` vertices in m; the result (m^3, m, m^5) is in the mesh's own frame.
    """
    src = "mesh"
    m = mesh
    if not mesh.is_watertight:
        m = mesh.convex_hull
        src = "convex hull"
    props = trimesh.triangles.mass_properties(m.triangles, density=1.0, skip_inertia=False)
    vol = float(props["volume"])
    if vol < 0:  # inward normals
        m = m.copy()
        m.invert()
        props = trimesh.triangles.mass_properties(m.triangles, density=1.0, skip_inertia=False)
        vol = float(props["volume"])
    if vol <= 0:
        raise FootmsInputError(f"{name or mesh.metadata.get('file', 'mesh')}: mesh has no volume")
    return MassProperties(
        volume=vol,
        centroid=np.asarray(props["center_mass"], dtype=float),
        inertia=np.asarray(props["inertia"], dtype=float),
        source=src,
    )


def combine_mass_properties(parts: list[MassProperties]) -> MassProperties:
    """Volume, centroid and unit-density inertia (about the joint centroid) of several solids."""
    vol = sum(p.volume for p in parts)
    c = sum(p.volume * p.centroid for p in parts) / vol
    inertia = np.zeros((3, 3))
    for p in parts:
        d = p.centroid - c
        inertia += p.inertia + p.volume * (np.dot(d, d) * np.eye(3) - np.outer(d, d))
    kinds = sorted({p.source for p in parts})
    src = kinds[0] if len(kinds) == 1 else " + ".join(kinds)
    return MassProperties(vol, c, inertia, src)


__all__.append("combine_mass_properties")
