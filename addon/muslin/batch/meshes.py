"""Where a batch job's meshes come from: OBJ or PLY files, or a built-in scene of :mod:`muslin.scenes`.

A mesh source in a job file is either a path (``"meshes/dress_M.obj"``, ``"body.ply"``) or a
table naming a built-in generator and its arguments (``{ builtin = "grid_sheet", width_m = 0.5,
height_m = 0.5, nx = 9, ny = 9, plane = "xy" }``). Everything returns V #V x 3 float64 metres and
F #F x 3 int64 vertex indices, in file order (the order a cache of that mesh uses).
"""

from __future__ import annotations

import os
import struct
from pathlib import Path
from typing import Any

import numpy as np

from .. import obj_io, scenes

__all__ = ["BUILTIN_MESHES", "MESH_EXTENSIONS", "load_mesh", "read_ply", "read_positions"]

#: Built-in generators a job may name; each returns (V, F) or a dict with "vertices" and "triangles".
BUILTIN_MESHES = {
    "grid_sheet": scenes.grid_sheet,
    "pinned_sheet": scenes.pinned_sheet,
    "rectangle": scenes.rectangle,
    "ribbon": scenes.ribbon,
    "mannequin": scenes.mannequin,
}
MESH_EXTENSIONS = (".obj", ".ply")

_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2", "int16": "i2",
    "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}


def load_mesh(source: str | dict, base_dir: str | os.PathLike = ".") -> tuple[np.ndarray, np.ndarray]:
    """(V, F) of a mesh source: a path relative to ``base_dir`` (OBJ or PLY) or a builtin table.

    Raises ValueError saying what is wrong (missing file, unknown builtin, bad arguments).
    """
    if isinstance(source, dict):
        return _builtin(source)
    path = Path(base_dir, os.path.expanduser(str(source)))
    if not path.is_file():
        raise ValueError(f"no mesh file at {path}")
    suffix = path.suffix.lower()
    if suffix == ".obj":
        vertices, triangles = obj_io.read_obj(path)
    elif suffix == ".ply":
        vertices, triangles = read_ply(path)
    else:
        raise ValueError(f"{path}: a mesh must be an OBJ or PLY file (got '{path.suffix}')")
    if len(triangles) == 0:
        raise ValueError(f"{path} has no faces; cloth and colliders need triangles")
    return np.asarray(vertices, np.float64), np.asarray(triangles, np.int64)


def read_positions(path: str | os.PathLike, num_vertices: int) -> np.ndarray:
    """Vertex positions of one frame of a mesh sequence (an OBJ or PLY with ``num_vertices`` vertices)."""
    vertices, _ = load_mesh(os.fspath(path))
    if len(vertices) != num_vertices:
        raise ValueError(f"{path} has {len(vertices)} vertices but the sequence's mesh has {num_vertices}; "
                         "every frame of a sequence must have the same vertices in the same order")
    return vertices


def _builtin(table: dict) -> tuple[np.ndarray, np.ndarray]:
    arguments = dict(table)
    name = arguments.pop("builtin", None)
    if name not in BUILTIN_MESHES:
        raise ValueError(f"builtin mesh {name!r} is not one of {', '.join(sorted(BUILTIN_MESHES))}")
    try:
        made: Any = BUILTIN_MESHES[name](**arguments)
    except TypeError as exc:  # unknown or missing arguments
        raise ValueError(f"builtin mesh {name!r}: {exc}") from None
    if isinstance(made, dict):
        made = made["vertices"], made["triangles"]
    vertices, triangles = made
    return np.asarray(vertices, np.float64), np.asarray(triangles, np.int64)


def read_ply(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Geometry of a PLY file (ascii, binary_little_endian or binary_big_endian).

    Returns (V #V x 3 float64 from the vertex element's x, y, z; F #F x 3 int64, polygons split
    into triangle fans). Other elements and properties are read past and dropped.
    """
    path = Path(path)
    with open(path, "rb") as f:
        if f.readline().strip() != b"ply":
            raise ValueError(f"{path} is not a PLY file (it does not start with 'ply')")
        fmt, elements = None, []  # elements: [name, count, [(property name, dtype or (count dtype, item dtype))]]
        while True:
            line = f.readline()
            if not line:
                raise ValueError(f"{path}: the PLY header has no end_header line")
            words = line.decode("ascii", "replace").split()
            if not words or words[0] in ("comment", "obj_info"):
                continue
            if words[0] == "end_header":
                break
            if words[0] == "format":
                fmt = words[1]
            elif words[0] == "element":
                elements.append([words[1], int(words[2]), []])
            elif words[0] == "property" and elements:
                if words[1] == "list":
                    elements[-1][2].append((words[4], (_ply_type(words[2], path), _ply_type(words[3], path))))
                else:
                    elements[-1][2].append((words[2], _ply_type(words[1], path)))
        if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
            raise ValueError(f"{path}: unknown PLY format {fmt!r}")
        data = f.read()
    reader = _PlyAscii(data) if fmt == "ascii" else _PlyBinary(data, "<" if fmt == "binary_little_endian" else ">")
    vertices = np.zeros((0, 3))
    faces: list[tuple[int, int, int]] = []
    for name, count, properties in elements:
        rows = [reader.row(properties) for _ in range(count)]
        if name == "vertex":
            names = [p for p, _ in properties]
            if not {"x", "y", "z"} <= set(names):
                raise ValueError(f"{path}: the vertex element needs x, y and z properties")
            columns = [names.index(axis) for axis in "xyz"]
            vertices = np.array([[row[c] for c in columns] for row in rows], np.float64).reshape(-1, 3)
        elif name == "face":
            index = next((i for i, (p, t) in enumerate(properties) if p in ("vertex_indices", "vertex_index")
                          and isinstance(t, tuple)), None)
            if index is None:
                raise ValueError(f"{path}: the face element needs a vertex_indices list property")
            for row in rows:
                corners = [int(c) for c in row[index]]
                faces.extend((corners[0], corners[k], corners[k + 1]) for k in range(1, len(corners) - 1))
    triangles = np.array(faces, np.int64).reshape(-1, 3)
    if triangles.size and (triangles.min() < 0 or triangles.max() >= len(vertices)):
        raise ValueError(f"{path}: a face refers to a vertex that is not defined ({len(vertices)} vertices)")
    return vertices, triangles


def _ply_type(name: str, path: Path) -> str:
    if name not in _PLY_TYPES:
        raise ValueError(f"{path}: unknown PLY property type {name!r}")
    return _PLY_TYPES[name]


class _PlyAscii:
    def __init__(self, data: bytes):
        self._words = iter(data.decode("ascii", "replace").split())

    def _next(self, dtype: str):
        word = next(self._words)
        return float(word) if dtype.startswith("f") else int(word)

    def row(self, properties) -> list:
        out = []
        for _, dtype in properties:
            if isinstance(dtype, tuple):
                count = self._next(dtype[0])
                out.append([self._next(dtype[1]) for _ in range(count)])
            else:
                out.append(self._next(dtype))
        return out


class _PlyBinary:
    def __init__(self, data: bytes, byte_order: str):
        self._data, self._offset, self._order = data, 0, byte_order

    def _next(self, dtype: str, count: int = 1):
        code = {"i1": "b", "u1": "B", "i2": "h", "u2": "H", "i4": "i", "u4": "I", "f4": "f", "f8": "d"}[dtype]
        fmt = f"{self._order}{count}{code}"
        values = struct.unpack_from(fmt, self._data, self._offset)
        self._offset += struct.calcsize(fmt)
        return values

    def row(self, properties) -> list:
        out = []
        for _, dtype in properties:
            if isinstance(dtype, tuple):
                (count,) = self._next(dtype[0])
                out.append(list(self._next(dtype[1], int(count))))
            else:
                out.append(self._next(dtype)[0])
        return out
