"""Built-in scenes as plain numpy data (no engine objects), in metres, world space, Z up.

Every function returns vertices as (n, 3) float64 and triangles as (m, 3) int32 0-based indices,
ready for `muslin.Cloth(vertices, triangles, ...)`.
"""

from __future__ import annotations

import numpy as np

__all__ = ["grid_sheet", "pinned_sheet", "ribbon", "large_sheet"]

# Plane name -> (axis along the width, axis along the height).
_PLANE_AXES = {"xy": (0, 1), "xz": (0, 2)}


def grid_sheet(
    width_m: float,
    height_m: float,
    nx: int,
    ny: int,
    origin=(0.0, 0.0, 0.0),
    plane: str = "xz",
) -> tuple[np.ndarray, np.ndarray]:
    """A flat rectangular sheet of nx x ny vertices, each grid quad split into two triangles.

    width_m, height_m: sheet size in metres along the plane's first and second axis ("xz": x then
    z, a vertical sheet; "xy": x then y, a horizontal one). nx, ny: vertices along each (>= 2).
    origin: position of the corner vertex 0, metres; the sheet extends in +width, +height.

    Vertex (i, j), i < nx along the width and j < ny along the height, has index j * nx + i.
    Quads alternate their diagonal in a checkerboard so the mesh has no preferred shear direction.
    Triangles wind counter-clockwise in (width, height) coordinates: normals face +z for "xy"
    and -y for "xz".
    """
    if plane not in _PLANE_AXES:
        raise ValueError(f"plane must be one of {sorted(_PLANE_AXES)}, got {plane!r}")
    if not (width_m > 0 and height_m > 0):
        raise ValueError(f"width_m and height_m must be positive, got {width_m!r} and {height_m!r}")
    if int(nx) != nx or int(ny) != ny or nx < 2 or ny < 2:
        raise ValueError(
            f"nx and ny must be integers >= 2 (vertices per side), got {nx!r} and {ny!r}"
        )
    nx, ny = int(nx), int(ny)
    origin = np.asarray(origin, dtype=np.float64)
    if origin.shape != (3,):
        raise ValueError(f"origin must be 3 numbers (x, y, z) in metres, got shape {origin.shape}")

    u, v = np.meshgrid(np.linspace(0.0, width_m, nx), np.linspace(0.0, height_m, ny))
    width_axis, height_axis = _PLANE_AXES[plane]
    vertices = np.tile(origin, (nx * ny, 1))
    vertices[:, width_axis] += u.ravel()
    vertices[:, height_axis] += v.ravel()

    i, j = np.meshgrid(np.arange(nx - 1), np.arange(ny - 1))
    i, j = i.ravel(), j.ravel()
    a = j * nx + i  # quad corners counter-clockwise: a (i, j), b (i+1, j), c (i+1, j+1), d (i, j+1)
    b, c, d = a + 1, a + nx + 1, a + nx
    even = (i + j) % 2 == 0
    first = np.where(even[:, None], np.stack([a, b, c], axis=1), np.stack([a, b, d], axis=1))
    second = np.where(even[:, None], np.stack([a, c, d], axis=1), np.stack([b, c, d], axis=1))
    triangles = np.stack([first, second], axis=1).reshape(-1, 3).astype(np.int32)
    return vertices, triangles


def pinned_sheet(resolution: int = 67, size_m: float = 1.0) -> dict:
    """The default demo: a square sheet held at two corners, released flat so it swings down.

    The sheet starts horizontal (XY plane) at height 1.0 m, spanning x in [-size_m/2, size_m/2]
    and y in [0, size_m]. It is pinned at the two corners of its y = 0 edge, so under gravity it
    swings down to hang in the XZ plane below those pins. resolution: vertices per side
    (resolution**2 in all; 67 gives 4,489).

    Returns dict(vertices (n, 3) float64, triangles (m, 3) int32, pinned (2,) int64 vertex
    indices, name str).
    """
    if int(resolution) != resolution or resolution < 2:
        raise ValueError(
            f"resolution must be an integer >= 2 (vertices per side), got {resolution!r}"
        )
    vertices, triangles = grid_sheet(
        size_m, size_m, resolution, resolution, origin=(-0.5 * size_m, 0.0, 1.0), plane="xy"
    )
    pinned = np.array([0, resolution - 1], dtype=np.int64)  # both corners of the j = 0 (y = 0) edge
    return {"vertices": vertices, "triangles": triangles, "pinned": pinned, "name": "pinned_sheet"}


def ribbon(
    nx: int = 11,
    ny: int = 377,
    width_m: float = 0.05,
    length_m: float = 2.0,
    tilt_deg: float = 30.0,
    top_m: float = 2.2,
) -> dict:
    """The paper's ribbon: a 0.05 m x 2.00 m strip hanging from its top short edge, released tilted.

    nx x ny vertices (default 11 x 377 = 4,147, cells 5.0 mm x 5.3 mm, near square), nx across the
    width (along x, centred on x = 0) and ny along the length. The top short edge lies on the
    x axis at height top_m (y = 0) and is pinned (its nx vertices); the strip hangs down from it,
    tilted by tilt_deg out of the vertical towards +y (rotated about the x axis), so under gravity
    it swings like a pendulum through the vertical XZ plane. The strip must fit above z = 0:
    top_m > length_m * cos(tilt).

    Vertex (i, j), i < nx across and j < ny down from the top, has index j * nx + i; the pinned
    top row is indices 0 .. nx - 1.

    Returns dict(vertices (n, 3) float64, triangles (m, 3) int32, pinned (nx,) int64 vertex
    indices, name str).
    """
    if not (0.0 <= tilt_deg < 90.0):
        raise ValueError(f"tilt_deg must be in [0, 90) degrees from the vertical, got {tilt_deg!r}")
    # Lay the strip out in the XY plane (x across, y along its length from the top edge), then
    # turn "along the length" into a tilted downward direction.
    vertices, triangles = grid_sheet(width_m, length_m, nx, ny, origin=(-0.5 * width_m, 0.0, 0.0),
                                     plane="xy")
    tilt = np.radians(tilt_deg)
    along = vertices[:, 1].copy()
    vertices[:, 1] = along * np.sin(tilt)
    vertices[:, 2] = top_m - along * np.cos(tilt)
    pinned = np.arange(int(nx), dtype=np.int64)  # the j = 0 (top) row
    return {"vertices": vertices, "triangles": triangles, "pinned": pinned, "name": "ribbon"}


def large_sheet(resolution: int = 501, size_m: float = 1.0) -> dict:
    """A large square sheet for scaling benchmarks: `pinned_sheet`'s set-up at many vertices.

    resolution**2 vertices (501 gives 251,001), size_m on a side, starting flat at 1.0 m height
    and pinned at the two corners of its y = 0 edge, like :func:`pinned_sheet`.

    Returns dict(vertices (n, 3) float64, triangles (m, 3) int32, pinned (2,) int64 vertex
    indices, name str).
    """
    scene = pinned_sheet(resolution=resolution, size_m=size_m)
    scene["name"] = "large_sheet"
    return scene
