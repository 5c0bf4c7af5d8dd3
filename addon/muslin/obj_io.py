"""Minimal Wavefront OBJ I/O for triangle meshes.

Only geometry travels: `v` and `f` records. Vertex order is preserved both ways, so an OBJ written
here lines up index for index with a PC2 cache of the same mesh. Units are whatever the caller's
positions are in (metres throughout Muslin).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

__all__ = ["write_obj", "read_obj"]


def write_obj(
    path: str | os.PathLike,
    vertices: np.ndarray,
    triangles: np.ndarray,
    *,
    significant_digits: int = 9,
) -> None:
    """Write a triangle mesh as OBJ.

    vertices: (n, 3) positions. triangles: (m, 3) 0-based vertex indices, written 1-based.
    significant_digits: 9 (default) reproduces float32 values exactly and keeps float64 values to a
    relative 5e-9, finer than a PC2 cache's float32; 17 reproduces float64 exactly.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    triangles = np.asarray(triangles)
    if vertices.ndim != 2 or vertices.shape[1] != 3:
        raise ValueError(f"vertices must have shape (n, 3), got {vertices.shape}")
    if triangles.ndim != 2 or triangles.shape[1] != 3:
        raise ValueError(f"triangles must have shape (m, 3), got {triangles.shape}")
    if triangles.size and not np.issubdtype(triangles.dtype, np.integer):
        raise TypeError(f"triangles must be an integer array, got dtype {triangles.dtype}")
    if not np.isfinite(vertices).all():
        raise ValueError("vertices contain NaN or inf; OBJ cannot represent them")
    if triangles.size and (triangles.min() < 0 or triangles.max() >= len(vertices)):
        raise ValueError(
            f"triangle indices must lie in [0, {len(vertices) - 1}], "
            f"got [{triangles.min()}, {triangles.max()}]"
        )
    number = f"%.{int(significant_digits)}g"
    with open(path, "w", encoding="ascii", newline="\n") as f:
        f.write(f"# Muslin mesh: {len(vertices)} vertices, {len(triangles)} triangles\n")
        np.savetxt(f, vertices, fmt=f"v {number} {number} {number}")
        np.savetxt(f, triangles.astype(np.int64) + 1, fmt="f %d %d %d")


def read_obj(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Read the geometry of an OBJ file.

    Returns (vertices, faces): vertices (n, 3) float64 in file order; faces (m, 3) int32, 0-based.
    Polygons are split into triangle fans (a, b, c), (a, c, d), ...; `f 1/2/3` and `f 1//3` forms
    and negative (relative) indices are accepted; texture coordinates, normals, groups and
    materials are ignored.
    """
    path = Path(path)
    vertices: list[list[float]] = []
    faces: list[tuple[int, int, int]] = []
    with open(path, encoding="utf-8", errors="replace") as f:
        for line_number, line in enumerate(f, start=1):
            fields = line.split()
            if not fields:
                continue
            if fields[0] == "v":
                if len(fields) < 4:
                    raise ValueError(
                        f"{path}:{line_number}: vertex needs x y z, got {line.strip()!r}"
                    )
                vertices.append([float(value) for value in fields[1:4]])
            elif fields[0] == "f":
                corners = [
                    _vertex_index(field, len(vertices), path, line_number) for field in fields[1:]
                ]
                if len(corners) < 3:
                    raise ValueError(
                        f"{path}:{line_number}: face needs at least 3 vertices, "
                        f"got {line.strip()!r}"
                    )
                faces.extend(
                    (corners[0], corners[k], corners[k + 1]) for k in range(1, len(corners) - 1)
                )
    return (
        np.array(vertices, dtype=np.float64).reshape(-1, 3),
        np.array(faces, dtype=np.int32).reshape(-1, 3),
    )


def _vertex_index(field: str, num_vertices: int, path: Path, line_number: int) -> int:
    """0-based vertex index of one face corner ("7", "7/2", "7//3", "7/2/3" or negative "-1")."""
    try:
        index = int(field.split("/", 1)[0])
    except ValueError:
        raise ValueError(f"{path}:{line_number}: bad face corner {field!r}") from None
    resolved = index - 1 if index > 0 else num_vertices + index
    if index == 0 or not 0 <= resolved < num_vertices:
        raise ValueError(
            f"{path}:{line_number}: face corner {field!r} refers to a vertex that is not defined "
            f"({num_vertices} vertices so far)"
        )
    return resolved
