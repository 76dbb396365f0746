"""Bone meshes: VTP reader, units plausibility, open meshes, mesh inertia vs analytic solids."""
from __future__ import annotations

import base64
import warnings
import zlib

import numpy as np
import pytest
import trimesh

from footms.foot.inertia import mesh_properties
from footms.io.errors import FootmsInputError
from footms.io.meshes import MeshWarning, read_mesh, read_vtp, write_vtp


# ----------------------------------------------------------------- inertia
def test_closed_box_inertia_within_half_percent():
    a, b, c = 0.04, 0.025, 0.015
    box = trimesh.creation.box(extents=[a, b, c])
    box.apply_translation([0.1, -0.02, 0.3])
    p = mesh_properties(box)
    vol = a * b * c
    assert p.volume == pytest.approx(vol, rel=5e-3)
    assert np.allclose(p.centroid, [0.1, -0.02, 0.3], atol=1e-12)
    # unit density: I = V/12 (b^2 + c^2), ...
    want = np.diag([vol / 12 * (b**2 + c**2), vol / 12 * (a**2 + c**2), vol / 12 * (a**2 + b**2)])
    assert np.allclose(np.diag(p.inertia), np.diag(want), rtol=5e-3, atol=0)
    assert np.allclose(p.inertia - np.diag(np.diag(p.inertia)), 0, atol=1e-6 * want.max())


def test_cylinder_mesh_inertia_within_half_percent():
    r, h = 0.012, 0.05
    cyl = trimesh.creation.cylinder(radius=r, height=h, sections=256)  # axis along z
    p = mesh_properties(cyl)
    vol = np.pi * r**2 * h
    assert p.volume == pytest.approx(vol, rel=5e-3)
    izz = 0.5 * vol * r**2
    ixx = vol * (3 * r**2 + h**2) / 12
    assert p.inertia[2, 2] == pytest.approx(izz, rel=5e-3)
    assert p.inertia[0, 0] == pytest.approx(ixx, rel=5e-3)
    assert p.inertia[1, 1] == pytest.approx(ixx, rel=5e-3)


def test_inward_normals_are_flipped(tmp_path):
    box = trimesh.creation.box(extents=[0.03, 0.02, 0.01])
    box.invert()
    path = tmp_path / "inv.stl"
    box.export(path)
    m = read_mesh(path, "m")
    assert m.volume > 0


# -------------------------------------------------------------------- VTP
def _box_vtp_arrays():
    box = trimesh.creation.box(extents=[0.03, 0.02, 0.01])
    return box.vertices.astype(np.float32), box.faces.astype(np.int32)


def test_vtp_ascii_roundtrip(tmp_path):
    v, f = _box_vtp_arrays()
    p = tmp_path / "box.vtp"
    write_vtp(p, v, f)
    v2, f2 = read_vtp(p)
    assert np.allclose(v2, v, atol=1e-6) and np.array_equal(f2, f)
    m = read_mesh(p, "m")
    assert m.is_watertight and m.volume == pytest.approx(0.03 * 0.02 * 0.01, rel=1e-4)


def _b64(ctx_compress: bool, arr: np.ndarray) -> str:
    raw = arr.tobytes()
    if not ctx_compress:
        return base64.b64encode(np.uint32(len(raw)).tobytes()).decode() + base64.b64encode(raw).decode()
    comp = zlib.compress(raw)
    header = np.array([1, len(raw), len(raw), len(comp)], dtype=np.uint32).tobytes()
    return base64.b64encode(header).decode() + base64.b64encode(comp).decode()


def _vtp_binary(v, f, compress: bool) -> str:
    conn = f.reshape(-1).astype(np.int32)
    offs = (np.arange(len(f), dtype=np.int32) + 1) * 3
    comp = ' compressor="vtkZLibDataCompressor"' if compress else ""
    return f"""<?xml version="1.0"?>
<VTKFile type="PolyData" version="0.1" byte_order="LittleEndian"{comp}>
<PolyData><Piece NumberOfPoints="{len(v)}" NumberOfPolys="{len(f)}">
<Points><DataArray type="Float32" NumberOfComponents="3" format="binary">{_b64(compress, v)}</DataArray></Points>
<Polys>
<DataArray type="Int32" Name="connectivity" format="binary">{_b64(compress, conn)}</DataArray>
<DataArray type="Int32" Name="offsets" format="binary">{_b64(compress, offs)}</DataArray>
</Polys></Piece></PolyData></VTKFile>
"""


@pytest.mark.parametrize("compress", [False, True])
def test_vtp_binary_base64(tmp_path, compress):
    v, f = _box_vtp_arrays()
    p = tmp_path / "b.vtp"
    p.write_text(_vtp_binary(v, f, compress))
    v2, f2 = read_vtp(p)
    assert np.allclose(v2, v) and np.array_equal(f2, f)


def test_vtp_appended_raw(tmp_path):
    v, f = _box_vtp_arrays()
    blocks = [v.tobytes(), f.reshape(-1).astype(np.int32).tobytes(),
              ((np.arange(len(f)) + 1) * 3).astype(np.int32).tobytes()]
    offsets, payload = [], b""
    for blk in blocks:
        offsets.append(len(payload))
        payload += np.uint32(len(blk)).tobytes() + blk
    head = f"""<?xml version="1.0"?>
<VTKFile type="PolyData" version="0.1" byte_order="LittleEndian">
<PolyData><Piece NumberOfPoints="{len(v)}" NumberOfPolys="{len(f)}">
<Points><DataArray type="Float32" NumberOfComponents="3" format="appended" offset="{offsets[0]}"/></Points>
<Polys>
<DataArray type="Int32" Name="connectivity" format="appended" offset="{offsets[1]}"/>
<DataArray type="Int32" Name="offsets" format="appended" offset="{offsets[2]}"/>
</Polys></Piece></PolyData>
<AppendedData encoding="raw">_""".encode()
    p = tmp_path / "a.vtp"
    p.write_bytes(head + payload + b"</AppendedData></VTKFile>\n")
    v2, f2 = read_vtp(p)
    assert np.allclose(v2, v) and np.array_equal(f2, f)


def test_vtp_quads_are_triangulated(tmp_path):
    p = tmp_path / "q.vtp"
    p.write_text("""<?xml version="1.0"?><VTKFile type="PolyData"><PolyData><Piece NumberOfPoints="4" NumberOfPolys="1">
<Points><DataArray type="Float32" NumberOfComponents="3" format="ascii">0 0 0 0.01 0 0 0.01 0.01 0 0 0.01 0</DataArray></Points>
<Polys><DataArray type="Int32" Name="connectivity" format="ascii">0 1 2 3</DataArray>
<DataArray type="Int32" Name="offsets" format="ascii">4</DataArray></Polys></Piece></PolyData></VTKFile>""")
    _, f = read_vtp(p)
    assert f.tolist() == [[0, 1, 2], [0, 2, 3]]


def test_vtp_not_polydata_is_clear_error(tmp_path):
    p = tmp_path / "u.vtp"
    p.write_text('<?xml version="1.0"?><VTKFile type="UnstructuredGrid"></VTKFile>')
    with pytest.raises(FootmsInputError, match="PolyData"):
        read_vtp(p)


# ---------------------------------------------------- units / open meshes
def test_mm_given_as_m_is_caught_with_file_and_fix(tmp_path):
    box = trimesh.creation.box(extents=[30.0, 20.0, 10.0])  # a 30 mm bone written in mm
    p = tmp_path / "calcaneus.stl"
    box.export(p)
    with pytest.raises(FootmsInputError) as e:
        read_mesh(p, "m")
    msg = str(e.value)
    assert "calcaneus.stl" in msg and "mesh_units: mm" in msg
    m = read_mesh(p, "mm")  # declared correctly: fine, in metres
    assert np.max(m.extents) == pytest.approx(0.03)


def test_m_given_as_mm_is_caught(tmp_path):
    box = trimesh.creation.box(extents=[0.03, 0.02, 0.01])
    p = tmp_path / "talus.ply"
    box.export(p)
    with pytest.raises(FootmsInputError, match="mesh_units: m"):
        read_mesh(p, "mm")
    assert read_mesh(p, "m").is_watertight  # 0.03 "m" is a plausible bone


def test_open_mesh_warns_with_file_and_fallback(tmp_path):
    box = trimesh.creation.box(extents=[0.03, 0.02, 0.01])
    open_box = trimesh.Trimesh(box.vertices, box.faces[:-2], process=False)  # one side removed
    p = tmp_path / "navicular_open.obj"
    open_box.export(p)
    with pytest.warns(MeshWarning) as rec:
        m = read_mesh(p, "m")
    msg = str(rec[0].message)
    assert "navicular_open.obj" in msg and "convex hull" in msg
    props = mesh_properties(m)
    assert props.source == "convex hull"
    assert props.volume == pytest.approx(0.03 * 0.02 * 0.01, rel=1e-6)


def test_missing_and_unsupported_files(tmp_path):
    with pytest.raises(FootmsInputError, match="not found"):
        read_mesh(tmp_path / "nope.stl")
    (tmp_path / "x.step").write_text("x")
    with pytest.raises(FootmsInputError, match="unsupported"):
        read_mesh(tmp_path / "x.step")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(FootmsInputError, match="units"):
            read_mesh(tmp_path / "x.step", "cm")
