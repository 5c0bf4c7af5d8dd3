"""Built-in scenes as plain numpy data (no engine objects), in metres, world space, Z up.

Every function returns vertices as (n, 3) float64 and triangles as (m, 3) int32 0-based indices,
ready for `muslin.Cloth(vertices, triangles, ...)`.
"""

from __future__ import annotations

import numpy as np

__all__ = ["grid_sheet", "pinned_sheet", "ribbon", "large_sheet", "mannequin", "dress", "ribbon_planes",
           "ribbon_on_slope", "sheet_over_mannequin", "rectangle", "skirt_panels"]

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


# --- the paper's test scenes (sec. 6.1) -------------------------------------------------------------
# Body stand-in profile: (height z, half-width rx across the shoulders along x, half-depth ry front to
# back along y), metres.  Below the hips the legs are one closed column ("skirt-like"); arms are left
# out (a dress scene needs hips, waist, bust and shoulders).  The head is an ellipsoid (below).
_BODY_PROFILE = np.array([
    # z      rx     ry
    [0.00, 0.150, 0.110],   # feet / base of the leg column
    [0.10, 0.140, 0.100],
    [0.30, 0.135, 0.095],
    [0.48, 0.140, 0.095],   # knees
    [0.65, 0.160, 0.105],
    [0.80, 0.175, 0.115],   # upper thighs
    [0.92, 0.180, 0.120],   # hips
    [1.04, 0.135, 0.095],   # waist
    [1.14, 0.145, 0.105],
    [1.24, 0.160, 0.120],   # bust
    [1.33, 0.185, 0.105],   # shoulders (widest)
    [1.38, 0.175, 0.095],
    [1.42, 0.130, 0.080],   # shoulder tops
    [1.45, 0.075, 0.065],   # base of the neck
    [1.50, 0.055, 0.058],   # neck
])
_HEAD_CENTRE_Z, _HEAD_SEMI_Z, _HEAD_RX, _HEAD_RY = 1.605, 0.095, 0.075, 0.092  # top of the head 1.70 m
MANNEQUIN_HEIGHT_M = _HEAD_CENTRE_Z + _HEAD_SEMI_Z


def _pchip(x: np.ndarray, y: np.ndarray, xq: np.ndarray) -> np.ndarray:
    """Monotone piecewise-cubic (Fritsch-Carlson) interpolation of y(x) at xq: smooth, no overshoot."""
    h = np.diff(x)
    delta = np.diff(y) / h
    slope = np.zeros_like(y)
    same_sign = delta[:-1] * delta[1:] > 0
    w1, w2 = 2 * h[1:] + h[:-1], h[1:] + 2 * h[:-1]
    with np.errstate(divide="ignore", invalid="ignore"):
        harmonic = (w1 + w2) / (w1 / delta[1:] + w2 / delta[:-1])
    slope[1:-1] = np.where(same_sign, harmonic, 0.0)
    slope[0], slope[-1] = delta[0], delta[-1]
    k = np.clip(np.searchsorted(x, xq, side="right") - 1, 0, len(x) - 2)
    t = (xq - x[k]) / h[k]
    h00, h10, h01, h11 = 2 * t**3 - 3 * t**2 + 1, t**3 - 2 * t**2 + t, -2 * t**3 + 3 * t**2, t**3 - t**2
    return h00 * y[k] + h10 * h[k] * slope[k] + h01 * y[k + 1] + h11 * h[k] * slope[k + 1]


def _body_radii(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The mannequin's cross-section half-axes (rx, ry) at heights z (0 above the head)."""
    z = np.asarray(z, dtype=np.float64)
    zp = _BODY_PROFILE[:, 0]
    zb = np.clip(z, zp[0], zp[-1])
    rx, ry = _pchip(zp, _BODY_PROFILE[:, 1], zb), _pchip(zp, _BODY_PROFILE[:, 2], zb)
    rx = np.where(z > _HEAD_CENTRE_Z, 0.0, rx)  # the neck column runs on into the head
    ry = np.where(z > _HEAD_CENTRE_Z, 0.0, ry)
    u = np.clip(1.0 - ((z - _HEAD_CENTRE_Z) / _HEAD_SEMI_Z) ** 2, 0.0, None)
    return np.maximum(rx, _HEAD_RX * np.sqrt(u)), np.maximum(ry, _HEAD_RY * np.sqrt(u))


def _revolve(z: np.ndarray, rx: np.ndarray, ry: np.ndarray, segments: int,
             close_bottom: bool, close_top: bool) -> tuple[np.ndarray, np.ndarray]:
    """Rings of elliptical sections (z[i], rx[i], ry[i]) joined into a quad-strip tube, triangulated.

    A ring of zero radius at an end becomes one pole vertex when that end is closed.  Triangles face
    outwards (counter-clockwise seen from outside) for rings ordered bottom to top.
    """
    phi = 2 * np.pi * np.arange(segments) / segments
    c, s = np.cos(phi), np.sin(phi)
    rings = len(z)
    first = 1 if close_bottom else 0
    last = rings - 1 if close_top else rings
    body = np.stack([np.outer(rx[first:last], c), np.outer(ry[first:last], s),
                     np.repeat(z[first:last, None], segments, axis=1)], axis=-1).reshape(-1, 3)
    parts, offset = [], 0
    if close_bottom:
        parts.append(np.array([[0.0, 0.0, z[0]]]))
        offset = 1
    parts.append(body)
    if close_top:
        parts.append(np.array([[0.0, 0.0, z[-1]]]))
    vertices = np.concatenate(parts)
    n_rings = last - first
    j = np.arange(segments)
    jn = (j + 1) % segments
    tris = []
    for i in range(n_rings - 1):
        a, b = offset + i * segments + j, offset + i * segments + jn
        c_, d = b + segments, a + segments
        tris.append(np.stack([a, b, c_], axis=1))
        tris.append(np.stack([a, c_, d], axis=1))
    if close_bottom:  # fan from the bottom pole (vertex 0), facing down
        tris.append(np.stack([np.zeros(segments, dtype=np.int64), offset + jn, offset + j], axis=1))
    if close_top:
        pole = len(vertices) - 1
        top = offset + (n_rings - 1) * segments
        tris.append(np.stack([top + j, top + jn, np.full(segments, pole)], axis=1))
    return vertices, np.concatenate(tris).astype(np.int32)


def _resample_by_arc_length(curve: np.ndarray, count: int, metric_columns=(0, 1)) -> np.ndarray:
    """`count` points spaced evenly by arc length along the polyline `curve` (rows)."""
    step = np.linalg.norm(np.diff(curve[:, list(metric_columns)], axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(step)])
    sq = np.linspace(0.0, s[-1], count)
    return np.stack([np.interp(sq, s, curve[:, k]) for k in range(curve.shape[1])], axis=1)


def mannequin(target_vertices: int = 27000) -> dict:
    """A procedural body stand-in for the paper's dress scene: one closed, outward-facing triangle mesh.

    A surface of swept ellipses (a surface of revolution with elliptical sections) standing on the
    origin, Z up, MANNEQUIN_HEIGHT_M (1.70 m) tall, facing -y: a closed leg column (legs as one
    skirt-like body down to a flat base at z = 0), hips 0.36 m wide at z = 0.92, waist at 1.04, bust at
    1.24, shoulders 0.37 m wide at 1.33, neck and an ellipsoidal head; no arms. Rings are spaced
    evenly along the profile (flat base, sides, head) so triangles are near uniform; both ends close
    at a pole vertex. target_vertices: about how many vertices (27,000 gives ~27,000).

    Returns dict(vertices (n, 3) float64, triangles (m, 3) int32, name str).
    """
    if int(target_vertices) != target_vertices or target_vertices < 50:
        raise ValueError(f"target_vertices must be an integer >= 50, got {target_vertices!r}")
    # Profile in (radius-like, z): the base disk from the centre out, then up the side to the crown.
    r0x, r0y = _BODY_PROFILE[0, 1], _BODY_PROFILE[0, 2]
    t = np.linspace(0.0, 1.0, 60)
    base = np.stack([t * r0x, np.zeros_like(t), t * r0x, t * r0y], axis=1)
    z = np.linspace(0.0, MANNEQUIN_HEIGHT_M, 4000)
    rx, ry = _body_radii(z)
    rx[-1] = ry[-1] = 0.0
    side = np.stack([rx, z, rx, ry], axis=1)
    curve = np.concatenate([base, side[1:]])  # columns: metric r, z, rx, ry
    length = np.linalg.norm(np.diff(curve[:, :2], axis=0), axis=1).sum()
    mean_circumference = 2 * np.pi * 0.11
    segments = max(8, int(round(np.sqrt(target_vertices * mean_circumference / length))))
    rings = max(4, int(round((target_vertices - 2) / segments)) + 2)
    samples = _resample_by_arc_length(curve, rings)
    vertices, triangles = _revolve(samples[:, 1], samples[:, 2], samples[:, 3], segments,
                                   close_bottom=True, close_top=True)
    return {"vertices": vertices, "triangles": triangles, "name": "mannequin"}


def dress(body: dict | None = None, target_vertices: int = 4500, clearance_m: float = 0.03,
          top_z: float = 1.40, hem_z: float = 0.40, flare: float = 0.12) -> dict:
    """A tube-and-cone dress pre-positioned around :func:`mannequin` (the paper's scene 1 garment).

    An open tube of elliptical rings from the shoulder tops (top_z) down to below the knees (hem_z),
    kept at least clearance_m from the body: each ring's half-axes are the body's, dilated in the
    profile plane by a disk of radius clearance_m (so the sloped shoulders keep the clearance too);
    below the hips the skirt flares out as a cone, `flare` metres of radius per metre of drop.
    Released under gravity its top edge settles onto the shoulders. No pins are suggested
    (pinned is empty); the top ring's vertices are returned as `top_ring` should a caller want straps.

    body: the mannequin dict the dress is fitted to (only its profile is used; its shape must be the
    built-in one); target_vertices: about how many vertices (4,500 gives ~4,500).
    Vertex index = ring * segments + k, rings from the hem (ring 0) up to the top.

    Returns dict(vertices, triangles, pinned (0,) int64, top_ring (segments,) int64, name,
    segments, rings).
    """
    if body is not None and body.get("name") != "mannequin":
        raise ValueError("dress() fits the built-in mannequin(); pass muslin.scenes.mannequin() or None")
    if int(target_vertices) != target_vertices or target_vertices < 16:
        raise ValueError(f"target_vertices must be an integer >= 16, got {target_vertices!r}")
    if not (0.0 < hem_z < top_z < _BODY_PROFILE[-1, 0]):
        raise ValueError(f"need 0 < hem_z < top_z < {_BODY_PROFILE[-1, 0]} m, got {hem_z!r} and {top_z!r}")
    # Dilate the body's rx(z), ry(z) profiles by a disk of radius clearance_m.
    zb = np.linspace(0.0, MANNEQUIN_HEIGHT_M, 3401)
    bx, by = _body_radii(zb)
    zd = np.linspace(hem_z, top_z, 600)
    dz = zd[:, None] - zb[None, :]
    reach = np.sqrt(np.clip(clearance_m**2 - dz**2, 0.0, None))
    inside = np.abs(dz) <= clearance_m
    dx = np.where(inside, bx[None, :] + reach, 0.0).max(axis=1)
    dy = np.where(inside, by[None, :] + reach, 0.0).max(axis=1)
    hip_z = _BODY_PROFILE[6, 0]
    below = np.clip(hip_z - zd, 0.0, None)
    hip_x, hip_y = np.interp(hip_z, zd, dx), np.interp(hip_z, zd, dy)
    dx = np.maximum(dx, np.where(zd < hip_z, hip_x + flare * below, 0.0))
    dy = np.maximum(dy, np.where(zd < hip_z, hip_y + flare * below, 0.0))
    curve = np.stack([zd, 0.5 * (dx + dy), dx, dy], axis=1)
    length = np.linalg.norm(np.diff(curve[:, :2], axis=0), axis=1).sum()
    circumference = np.pi * (dx + dy).mean()
    segments = max(6, int(round(np.sqrt(target_vertices * circumference / length))))
    rings = max(2, int(round(target_vertices / segments)))
    samples = _resample_by_arc_length(curve, rings, metric_columns=(0, 1))
    vertices, triangles = _revolve(samples[:, 0], samples[:, 2], samples[:, 3], segments,
                                   close_bottom=False, close_top=False)
    top_ring = np.arange((rings - 1) * segments, rings * segments, dtype=np.int64)
    return {"vertices": vertices, "triangles": triangles, "pinned": np.zeros(0, dtype=np.int64),
            "top_ring": top_ring, "name": "dress", "segments": segments, "rings": rings}


def rectangle(centre, size_m, tilt_deg: float = 0.0, subdivisions: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """A flat rectangle (a collider plane): size_m = (along x, along y) metres, centred on `centre`,
    tilted by tilt_deg about the x axis (positive: the +y side goes down), (subdivisions + 1)**2
    vertices. Triangles face +z before the tilt."""
    n = int(subdivisions) + 1
    sx, sy = size_m
    vertices, triangles = grid_sheet(sx, sy, n, n, origin=(-0.5 * sx, -0.5 * sy, 0.0), plane="xy")
    a = np.radians(tilt_deg)
    y = vertices[:, 1].copy()
    vertices[:, 1] = y * np.cos(a)
    vertices[:, 2] = -y * np.sin(a)
    return vertices + np.asarray(centre, dtype=np.float64), triangles


def ribbon_planes(nx: int = 11, ny: int = 377, bottom_m: float = 1.25) -> dict:
    """The paper's scene 2: a 0.05 m x 2.00 m ribbon held vertically above two inclined planes and a floor.

    The ribbon (nx x ny vertices, default 11 x 377 = 4,147, the paper's 4,141 within a row) hangs
    straight down in the XZ plane (width along x, centred on x = 0, length along z from bottom_m to
    bottom_m + 2.0) and is released free (no pins): it falls onto plane 1 (0.5 m x 0.7 m, tilted 55
    degrees, sloping down towards +y, centre (0, 0.12, 0.95)), slides off its lower edge onto plane 2
    (0.5 m x 0.8 m, tilted -40 degrees, sloping back towards -y, centre (0, 0.55, 0.45)), and from
    there onto the floor (4 m x 4 m at z = 0), which it reaches after about 3 s and piles up on
    (with the suggested friction 0.1, at the engine's defaults): more friction holds the ribbon on
    plane 1's lower edge for most of the paper's 5.5 s (docs/benchmarks.md). Ribbon vertex (i, j)
    has index j * nx + i, j = 0 at the bottom end.

    Returns dict(vertices, triangles, pinned (0,) int64, name, colliders: list of dict(vertices,
    triangles, name, friction)).
    """
    if int(nx) != nx or int(ny) != ny or nx < 2 or ny < 2:
        raise ValueError(f"nx and ny must be integers >= 2, got {nx!r} and {ny!r}")
    vertices, triangles = grid_sheet(0.05, 2.0, int(nx), int(ny), origin=(-0.025, 0.0, bottom_m), plane="xz")
    planes = [
        ("plane_1", rectangle((0.0, 0.12, 0.95), (0.5, 0.7), tilt_deg=55.0, subdivisions=8)),
        ("plane_2", rectangle((0.0, 0.55, 0.45), (0.5, 0.8), tilt_deg=-40.0, subdivisions=8)),
        ("floor", rectangle((0.0, 0.3, 0.0), (4.0, 4.0), subdivisions=8)),
    ]
    colliders = [{"vertices": v, "triangles": t, "name": name, "friction": 0.1} for name, (v, t) in planes]
    return {"vertices": vertices, "triangles": triangles, "pinned": np.zeros(0, dtype=np.int64),
            "name": "ribbon_planes", "colliders": colliders}


def ribbon_on_slope(rows: int = 377) -> dict:
    """A pile-up test: a 0.05 m wide ribbon (11 columns) of `rows` rows (5.3 mm spacing; 377 rows = 2 m,
    4,147 vertices) hanging end down in the XZ plane from z = 0.5 m, above one plane (0.4 m x 0.6 m,
    tilted -40 degrees, centre (0, 0.1, 0)) and a floor (2 m x 2 m at z = -0.25 m), friction 0.1.
    Released free, it slides off the plane and piles up on the floor in layers from about frame 28
    (at 377 rows): the scene of tests/model/test_strain_limit.py and benchmarks/pile_up.py.

    Returns dict(vertices, triangles, pinned (0,) int64, name, colliders: list of dict(vertices,
    triangles, name, friction)), like ribbon_planes().
    """
    if int(rows) != rows or rows < 2:
        raise ValueError(f"rows must be an integer >= 2, got {rows!r}")
    rows = int(rows)
    vertices, triangles = grid_sheet(0.05, (rows - 1) * 2.0 / 376, 11, rows, origin=(-0.025, 0.0, 0.5), plane="xz")
    planes = [
        ("slope", rectangle((0.0, 0.1, 0.0), (0.4, 0.6), tilt_deg=-40.0, subdivisions=4)),
        ("floor", rectangle((0.0, 0.0, -0.25), (2.0, 2.0), subdivisions=2)),
    ]
    colliders = [{"vertices": v, "triangles": t, "name": name, "friction": 0.1} for name, (v, t) in planes]
    return {"vertices": vertices, "triangles": triangles, "pinned": np.zeros(0, dtype=np.int64),
            "name": "ribbon_on_slope", "colliders": colliders}


def sheet_over_mannequin(resolution: int = 81, body_vertices: int = 27000) -> dict:
    """The garment on a body of issue 13: a flat 0.8 m x 0.8 m sheet of resolution x resolution vertices
    (81: 1 cm cells, 6,561 vertices) 5 cm above :func:`mannequin` (body_vertices), centred over it,
    to be dropped and draped (collider friction 0.5).  The scene of benchmarks/collision_scenes.py
    ("body") and benchmarks/body_sheet_rest.py.

    Returns dict(vertices, triangles, pinned (0,) int64, name, colliders: [dict(vertices, triangles,
    name, friction)]), like ribbon_planes().
    """
    if int(resolution) != resolution or resolution < 2:
        raise ValueError(f"resolution must be an integer >= 2, got {resolution!r}")
    resolution = int(resolution)
    body = mannequin(body_vertices)
    vertices, triangles = grid_sheet(0.8, 0.8, resolution, resolution,
                                     origin=(-0.4, -0.4, body["vertices"][:, 2].max() + 0.05), plane="xy")
    vertices = vertices + [*body["vertices"][:, :2].mean(0), 0.0]
    collider = {"vertices": body["vertices"], "triangles": body["triangles"], "name": "mannequin", "friction": 0.5}
    return {"vertices": vertices, "triangles": triangles, "pinned": np.zeros(0, dtype=np.int64),
            "name": "sheet_over_mannequin", "colliders": [collider]}


def skirt_panels(spacing_m: float = 0.03, length_m: float = 0.40, waist_z: float = 1.02, clearance_m: float = 0.03,
                 gap_m: float = 0.02, waistband_margin_m: float = 0.04) -> dict:
    """Two flat rectangular skirt panels (front, back) of one cloth, placed around :func:`mannequin`'s
    hips for sewing (issue 15; examples/05_sewn_skirt.py).

    Each panel's rest shape is a flat rectangle (grid_sheet, "xy"), half the sewn skirt's
    circumference: an elliptical cylinder ``clearance_m`` out from the body's widest hip section,
    from ``waist_z`` down ``length_m``.  The panels start wrapped onto a larger cylinder on which
    they lie ``gap_m`` apart at each side (the side seams).  Both panels' normals face outward.  Vertices: the front panel's (y < 0, the
    mannequin faces -y), then the back's; each row-major from the hem, index j * nu + i.

    Returns dict(vertices (start), rest_vertices, triangles, seams [(front, back) at +x, (back,
    front) at -x] of equal length, pinned (the waistband: each panel's top row, less
    ``waistband_margin_m`` at the seams), waistband_targets (where the pinned vertices lie once
    the skirt is sewn closed: the pin targets that let the seams close), name).
    """
    if not (0.005 <= spacing_m <= 0.2):
        raise ValueError(f"spacing_m must be in [0.005, 0.2] metres, got {spacing_m!r}")
    hip_z = _BODY_PROFILE[6, 0]
    zs = np.linspace(waist_z - length_m, waist_z, 400)
    rx, ry = _body_radii(np.concatenate([zs, [hip_z]]))
    # The sewn skirt's ring (clearance_m out from the widest hip), and the larger one the panels
    # start on, gap_m apart at each side.
    a, b = rx.max() + clearance_m, ry.max() + clearance_m
    theta = np.linspace(0.0, 2.0 * np.pi, 20001)
    sewn_ring = np.stack([a * np.cos(theta), b * np.sin(theta)], axis=1)
    sewn_arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(sewn_ring, axis=0), axis=1))])
    width = sewn_arc[-1] / 2.0
    grow = (2.0 * width + 2.0 * gap_m) / (2.0 * width)
    a, b = a * grow, b * grow
    ring, arc = sewn_ring * grow, sewn_arc * grow
    perimeter = arc[-1]
    nu = max(3, int(round(width / spacing_m)) + 1)
    nv = max(3, int(round(length_m / spacing_m)) + 1)
    rest, tris = grid_sheet(width, length_m, nu, nv, plane="xy")
    vertices, rests, triangles = [], [], []
    for k, centre in enumerate((0.75, 0.25)):  # front around theta = 3 pi / 2, back around pi / 2
        s = centre * perimeter - width / 2.0 + rest[:, 0]  # u grows with theta: normals face outward
        t = np.interp(s, arc, theta)
        vertices.append(np.stack([a * np.cos(t), b * np.sin(t), waist_z - length_m + rest[:, 1]], axis=1))
        rests.append(rest + [0.0, 0.0, 0.0] if k == 0 else rest + [0.0, length_m + 0.1, 0.0])
        triangles.append(tris + k * len(rest))
    n = len(rest)
    rows = np.arange(nv) * nu
    front_end, front_start = rows + nu - 1, rows
    back_start, back_end = n + rows, n + rows + nu - 1
    top = (nv - 1) * nu + np.arange(nu)
    u = rest[top, 0]
    band = top[(u >= waistband_margin_m) & (u <= width - waistband_margin_m)]
    # Where the waistband goes once sewn: the same rows on the closed ring (perimeter 2 * width).
    closed, closed_arc = sewn_ring, sewn_arc
    targets = []
    for centre in (0.75, 0.25):
        t = np.interp(centre * 2.0 * width - width / 2.0 + rest[band, 0], closed_arc, theta)
        targets.append(np.stack([np.interp(t, theta, closed[:, 0]), np.interp(t, theta, closed[:, 1]),
                                 np.full(len(band), waist_z)], axis=1))
    return {"vertices": np.concatenate(vertices), "rest_vertices": np.concatenate(rests),
            "waistband_targets": np.concatenate(targets),
            "triangles": np.concatenate(triangles).astype(np.int32),
            "seams": [(front_end, back_start), (back_end, front_start)],
            "pinned": np.concatenate([band, n + band]).astype(np.int64), "name": "skirt"}
