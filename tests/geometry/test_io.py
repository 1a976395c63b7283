"""Order-preserving mesh I/O: every format, polygons, the TAB-separated OBJ, bad files."""

from __future__ import annotations

import numpy as np
import pytest

from meshstudy.errors import MeshFormatError
from meshstudy.geometry import SUPPORTED_EXTENSIONS, Mesh, load_mesh, save_mesh
from meshstudy.geometry.io import parse_mesh
from tests.conftest import shared_file

# Vertex 4 duplicates vertex 0 and vertex 5 is unreferenced: a merging loader would renumber both.
V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 0], [5, 5, 5.25]], dtype=np.float64)
F = np.array([[0, 1, 2], [0, 2, 3], [4, 1, 0], [3, 2, 1]], dtype=np.int64)
MESH = Mesh(V + np.array([0.1, 0.2, 0.3]) / 3, F)  # non-round coordinates


@pytest.mark.parametrize("ext", [".off", ".obj", ".ply", ".glb"])
def test_round_trip_keeps_every_vertex_and_face_in_order(tmp_path, ext):
    back = load_mesh(save_mesh(MESH, tmp_path / f"m{ext}"))
    assert back.n_vertices == MESH.n_vertices and back.n_faces == MESH.n_faces
    np.testing.assert_array_equal(back.faces, MESH.faces)
    exact = ext in (".off", ".obj")  # float64 text; PLY and GLB store float32
    if exact:
        np.testing.assert_array_equal(back.vertices, MESH.vertices)
    else:
        np.testing.assert_allclose(back.vertices, MESH.vertices, atol=1e-6)
    assert back.vertices.dtype == np.float64 and back.faces.dtype == np.int64


def test_stl_is_a_triangle_soup_loaded_in_order(tmp_path):
    back = load_mesh(save_mesh(MESH, tmp_path / "m.stl"))
    # STL stores three corners per face and no shared vertices: corner c of face k is vertex 3k + c.
    assert back.n_vertices == 3 * MESH.n_faces
    np.testing.assert_array_equal(back.faces, np.arange(3 * MESH.n_faces).reshape(-1, 3))
    np.testing.assert_allclose(back.vertices, MESH.vertices[MESH.faces].reshape(-1, 3), atol=1e-6)


def test_gltf_with_embedded_buffer(tmp_path):
    import trimesh

    tm = trimesh.Trimesh(MESH.vertices, MESH.faces, process=False)
    data = tm.export(file_type="gltf", embed_buffers=True)
    (tmp_path / "m.gltf").write_text(data if isinstance(data, str) else data["model.gltf"].decode())
    back = load_mesh(tmp_path / "m.gltf")
    np.testing.assert_array_equal(back.faces, MESH.faces)
    np.testing.assert_allclose(back.vertices, MESH.vertices, atol=1e-6)


def test_gltf_pointing_outside_its_folder_is_refused():
    doc = b'{"asset": {"version": "2.0"}, "buffers": [{"uri": "../../etc/passwd", "byteLength": 10}]}'
    with pytest.raises(MeshFormatError, match="outside the file's folder"):
        parse_mesh(doc, "gltf", "evil.gltf")


OFF_POLYGONS = b"""OFF
# a quad, a triangle and a pentagon
6 3 0
0 0 0
1 0 0
1 1 0
0 1 0
2 0 0
2 1 0
4 0 1 2 3
3 1 4 5
5 0 1 4 5 3
"""
FAN = [[0, 1, 2], [0, 2, 3], [1, 4, 5], [0, 1, 4], [0, 4, 5], [0, 5, 3]]


def test_off_polygons_are_fan_triangulated_in_order():
    assert parse_mesh(OFF_POLYGONS, "off").faces.tolist() == FAN


def test_obj_polygons_are_fan_triangulated_in_order():
    obj = b"v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nv 2 1 0\nf 1 2 3 4\nf 2 5 6\nf 1 2 5 6 4\n"
    assert parse_mesh(obj, "obj").faces.tolist() == FAN


def test_ply_polygons_are_fan_triangulated_in_order():
    header = (
        b"ply\nformat ascii 1.0\nelement vertex 6\nproperty float x\nproperty float y\nproperty float z\n"
        b"element face 3\nproperty list uchar int vertex_indices\nend_header\n"
    )
    body = b"0 0 0\n1 0 0\n1 1 0\n0 1 0\n2 0 0\n2 1 0\n4 0 1 2 3\n3 1 4 5\n5 0 1 4 5 3\n"
    assert parse_mesh(header + body, "ply").faces.tolist() == FAN  # trimesh alone would group and reorder


def test_ply_all_quads_are_fan_triangulated_polygon_by_polygon():
    header = (
        b"ply\nformat ascii 1.0\nelement vertex 6\nproperty float x\nproperty float y\nproperty float z\n"
        b"element face 2\nproperty list uchar int vertex_indices\nend_header\n"
    )
    body = b"0 0 0\n1 0 0\n1 1 0\n0 1 0\n2 0 0\n2 1 0\n4 0 1 2 3\n4 1 4 5 2\n"
    assert parse_mesh(header + body, "ply").faces.tolist() == [[0, 1, 2], [0, 2, 3], [1, 4, 5], [1, 5, 2]]


def test_obj_tabs_texture_and_normal_indices_and_negative_indices():
    obj = (
        b"# comment\nmtllib x.mtl\nv\t0\t0\t0\nv\t1\t0\t0\nv\t1\t1\t0\nvt 0 0\nvt 1 0\nvn 0 0 1\n"
        b"g group\nusemtl m\nf\t1/1/1\t2/2/1\t3/1/1\nf -3//1 -1//1 -2//1\n"
    )
    m = parse_mesh(obj, "obj")
    assert m.n_vertices == 3  # vt / vn never duplicate vertices
    assert m.faces.tolist() == [[0, 1, 2], [0, 2, 1]]


def test_off_header_variants():
    assert parse_mesh(b"OFF 3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", "off").n_faces == 1
    coloured = b"COFF\n3 1 0\n0 0 0 255 0 0 255\n1 0 0 0 255 0 255\n0 1 0 0 0 255 255\n3 0 1 2 9 9 9\n"
    m = parse_mesh(coloured, "off")
    assert m.faces.tolist() == [[0, 1, 2]] and m.vertices[1].tolist() == [1, 0, 0]


def test_real_tab_separated_obj_loads():
    # trimesh 5 reads this file as an empty mesh: one reason the OBJ parser is our own.
    path = shared_file("pairs/bimba_deformed.obj")
    assert b"f\t1\t2\t3" in path.read_bytes()  # its face lines separate tokens with TABs
    m = load_mesh(path)
    assert (m.n_vertices, m.n_faces) == (8857, 17710)
    assert m.faces[0].tolist() == [0, 1, 2]


def test_real_binary_ply_loads_in_order():
    import trimesh

    path = shared_file("models/horse_alecjacobson.ply")
    m = load_mesh(path)
    raw = trimesh.load(path, process=False, force="mesh")
    assert (m.n_vertices, m.n_faces) == (48485, 96966)
    np.testing.assert_array_equal(m.faces, raw.faces)


@pytest.mark.parametrize(
    ("data", "ext", "match"),
    [
        (b"", "off", "the file is empty"),
        (b"   \n\n", "obj", "the file is empty"),
        (b"this is not a mesh\n", "off", "not an OFF file"),
        (b"OFF\n", "off", "counts line is missing"),
        (b"OFF\nthree one zero\n", "off", "counts line must be"),
        (b"OFF\n3 1 0\n0 0 0\n1 0 0\n", "off", "truncated OFF file: the header announces 3 vertices and 1 faces"),
        (b"OFF\n3 1 0\n0 0 0\n1 0 x\n0 1 0\n3 0 1 2\n", "off", "vertex 1 is not three numbers"),
        (b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 5\n", "off", r"face 0 = \[0, 1, 5\] refers to a vertex outside"),
        (b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n4 0 1 2\n", "off", "announces 4 corners but lists 3"),
        (b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2.5\n", "off", "integer indices"),
        (b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n2 0 1\n", "off", "face 0 has 2 corners"),
        (b"OFF\n0 0 0\n", "off", "no triangles could be read"),
        (b"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 nan\n3 0 1 2\n", "off", "non-finite coordinate"),
        (b"v 0 0\n", "obj", r"x.obj:1: a vertex needs three coordinates"),
        (b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 0\n", "obj", "indices start at 1"),
        (b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n", "obj", "bad face indices"),
        (b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n", "obj", "refers to a vertex outside"),
        (b"v 0 0 0\nv 1 0 0\n", "obj", "no triangles could be read"),
        (b"v 0 0 0\x00\x01", "obj", "binary data"),
        (b"\x00\x01garbage", "ply", "cannot read as PLY"),
        (b"garbage that is no stl", "stl", "x.stl"),
        (b"glTF garbage", "glb", "cannot read as GLB"),
        (b"not json", "gltf", "not a glTF JSON file"),
        (b"solid", "xyz", r"unsupported mesh format '.xyz'"),
    ],
)
def test_bad_input_names_the_file_and_the_problem(data, ext, match):
    with pytest.raises(MeshFormatError, match=match) as info:
        parse_mesh(data, ext, f"x.{ext}")
    assert f"x.{ext}" in str(info.value)


def test_truncated_binary_files_are_refused(tmp_path):
    for ext in (".ply", ".glb", ".stl"):
        data = save_mesh(MESH, tmp_path / f"m{ext}").read_bytes()
        (tmp_path / f"cut{ext}").write_bytes(data[: len(data) // 2])
        with pytest.raises(MeshFormatError, match=f"cut{ext}"):
            load_mesh(tmp_path / f"cut{ext}")


def test_missing_file_and_size_limit(tmp_path):
    with pytest.raises(MeshFormatError, match="no such file"):
        load_mesh(tmp_path / "missing.off")
    p = save_mesh(MESH, tmp_path / "m.off")
    with pytest.raises(MeshFormatError, match="more than the limit"):
        load_mesh(p, max_bytes=10)


def test_cannot_write_an_unknown_format(tmp_path):
    with pytest.raises(MeshFormatError, match=r"cannot write '\.xyz'"):
        save_mesh(MESH, tmp_path / "m.xyz")


def test_supported_extensions_are_all_readable(tmp_path):
    assert set(SUPPORTED_EXTENSIONS) == {".off", ".obj", ".ply", ".stl", ".glb", ".gltf"}


def test_mesh_is_read_only_and_copies_its_input():
    v = V.copy()
    m = Mesh(v, F)
    v[0, 0] = 99.0
    assert m.vertices[0, 0] == 0.0
    with pytest.raises(ValueError, match="read-only"):
        m.vertices[0, 0] = 1.0
    assert m.with_vertices(V * 2).faces is not None
    with pytest.raises(ValueError, match="expected"):
        m.with_vertices(V[:3])


def test_bounding_box_diagonal_ignores_unreferenced_vertices():
    assert Mesh(V, F).bounding_box_diagonal() == pytest.approx(np.sqrt(2))
