"""OBJ write/read: same vertex order, float32-exact by default, polygon fans on read."""

import numpy as np
import pytest

from muslin.obj_io import read_obj, write_obj
from muslin.scenes import grid_sheet


def test_round_trip_keeps_order_and_nine_digits(tmp_path):
    vertices, triangles = grid_sheet(1.3, 0.7, 9, 6, origin=(0.1, -2.0, 1.0 / 3.0), plane="xz")
    vertices += np.random.default_rng(1).normal(scale=1e-3, size=vertices.shape)
    path = tmp_path / "mesh.obj"
    write_obj(path, vertices, triangles)

    read_vertices, read_faces = read_obj(path)
    assert read_vertices.dtype == np.float64 and read_vertices.shape == vertices.shape
    np.testing.assert_allclose(read_vertices, vertices, rtol=5e-9, atol=0)  # half a unit in digit 9
    np.testing.assert_array_equal(read_faces, triangles)


def test_nine_digits_reproduce_float32(tmp_path):
    vertices = np.random.default_rng(3).normal(scale=10.0, size=(200, 3)).astype(np.float32)
    path = tmp_path / "mesh.obj"
    write_obj(path, vertices, np.array([[0, 1, 2]]))
    read_vertices, _ = read_obj(path)
    np.testing.assert_array_equal(read_vertices.astype(np.float32), vertices)


def test_seventeen_digits_reproduce_float64(tmp_path):
    vertices = np.random.default_rng(2).normal(size=(20, 3))
    triangles = np.array([[0, 1, 2], [2, 1, 19]])
    path = tmp_path / "mesh.obj"
    write_obj(path, vertices, triangles, significant_digits=17)
    read_vertices, read_faces = read_obj(path)
    np.testing.assert_array_equal(read_vertices, vertices)
    np.testing.assert_array_equal(read_faces, triangles)


def test_faces_are_one_based_in_the_file(tmp_path):
    path = tmp_path / "mesh.obj"
    write_obj(path, np.eye(3), np.array([[0, 1, 2]]))
    records = [line.split() for line in path.read_text().splitlines() if not line.startswith("#")]
    assert records == [
        ["v", "1", "0", "0"],
        ["v", "0", "1", "0"],
        ["v", "0", "0", "1"],
        ["f", "1", "2", "3"],
    ]


def test_read_fans_polygons_and_ignores_attributes(tmp_path):
    path = tmp_path / "mixed.obj"
    path.write_text(
        "# comment\nmtllib a.mtl\no thing\n"
        "v 0 0 0\nv 1 0 0\nv 1 1 0 1.0\nv 0 1 0\nv 0.5 2 0\n"
        "vt 0 0\nvt 1 0\nvt 1 1\nvn 0 0 1\n"
        "g group\nusemtl red\ns off\n"
        "f 1/1/1 2/2/1 3/3/1 4//1\n"  # quad, v/vt/vn and v//vn corners
        "f -2 -1 -5\n"  # relative indices: vertices 4, 5, 1
        "f 3/1 5/2 4/3\n"
    )
    vertices, faces = read_obj(path)
    np.testing.assert_array_equal(
        vertices, [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0.5, 2, 0]]
    )
    np.testing.assert_array_equal(faces, [[0, 1, 2], [0, 2, 3], [3, 4, 0], [2, 4, 3]])


def test_read_rejects_undefined_vertex_with_line_number(tmp_path):
    path = tmp_path / "bad.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n")
    with pytest.raises(ValueError, match=r"bad.obj:4: face corner '4'"):
        read_obj(path)


def test_write_rejects_bad_input(tmp_path):
    path = tmp_path / "mesh.obj"
    with pytest.raises(ValueError, match=r"vertices must have shape \(n, 3\)"):
        write_obj(path, np.zeros((3, 2)), np.array([[0, 1, 2]]))
    with pytest.raises(ValueError, match=r"indices must lie in \[0, 2\]"):
        write_obj(path, np.zeros((3, 3)), np.array([[0, 1, 3]]))
    with pytest.raises(ValueError, match="NaN or inf"):
        write_obj(path, np.full((3, 3), np.nan), np.array([[0, 1, 2]]))
