"""Independent numpy references for the collision detection tests (brute force, no BVH)."""
import numpy as np

SQRT2 = np.sqrt(2.0)
SQRT3 = np.sqrt(3.0)


def kdop_project(P, k):
    """Projections of points P (#P x 3) onto the k-DOP directions, same order and rounding as kdop.hpp."""
    x, y, z = P[..., 0], P[..., 1], P[..., 2]
    cols = [x, y, z]
    if k >= 18:
        cols += [x + y, x - y, x + z, x - z, y + z, y - z]
    if k == 26:
        cols += [(x + y) + z, (x + y) - z, (x - y) + z, (x - y) - z]
    return np.stack(cols, axis=-1)


def axis_lengths(k):
    return np.array([1.0] * 3 + [SQRT2] * (6 if k >= 18 else 0) + [SQRT3] * (4 if k == 26 else 0))


def float_at_or_below(x):
    """The largest float32 <= each float64 in x (as float64), as the k-DOPs store their lower bounds."""
    x = np.asarray(x, dtype=np.float64)
    with np.errstate(over="ignore", invalid="ignore"):
        f = x.astype(np.float32)
        above = f.astype(np.float64) > x
    f[above] = np.nextafter(f[above], np.float32(-np.inf))
    return f.astype(np.float64)


def float_at_or_above(x):
    """The smallest float32 >= each float64 in x (as float64): the k-DOPs' upper bounds."""
    return -float_at_or_below(-np.asarray(x, dtype=np.float64))


def outward_float_boxes(boxes):
    """k-DOP rows (K/2 lower bounds, then K/2 upper) rounded outwards to float32, as the engine stores them."""
    k = boxes.shape[1] // 2
    return np.c_[float_at_or_below(boxes[:, :k]), float_at_or_above(boxes[:, k:])]


def leaf_kdops(X0, T, k, margin, X1=None):
    """(lo, hi), each #F x k/2: k-DOP of each triangle's corners at X0 (and X1), grown by margin in float64,
    then rounded outwards to the engine's float32 bounds."""
    X1 = X0 if X1 is None else X1
    corners = np.concatenate([X0[T], X1[T]], axis=1)  # F x 6 x 3
    proj = kdop_project(corners, k)  # F x 6 x k/2
    grow = margin * axis_lengths(k)
    return float_at_or_below(proj.min(axis=1) - grow), float_at_or_above(proj.max(axis=1) + grow)


def overlapping_pairs(lo_a, hi_a, lo_b, hi_b):
    """All (f, g) with overlapping volumes, lexicographically sorted, #P x 2."""
    ok = np.all((lo_a[:, None, :] <= hi_b[None, :, :]) & (lo_b[None, :, :] <= hi_a[:, None, :]), axis=2)
    return np.argwhere(ok).astype(np.int64)


def self_pairs(lo, hi, T):
    pairs = overlapping_pairs(lo, hi, lo, hi)
    pairs = pairs[pairs[:, 0] < pairs[:, 1]]
    share = (T[pairs[:, 0]][:, :, None] == T[pairs[:, 1]][:, None, :]).any(axis=(1, 2))
    return pairs[~share]


def grid_mesh(n, size=1.0, z=0.0):
    """(n x n vertices, 2 (n-1)^2 triangles) square in the xy plane."""
    u, v = np.meshgrid(np.linspace(0.0, size, n), np.linspace(0.0, size, n))
    X = np.c_[u.ravel(), v.ravel(), np.full(n * n, z)]
    T = []
    for i in range(n - 1):
        for j in range(n - 1):
            a = i * n + j
            T += [[a, a + 1, a + n], [a + 1, a + n + 1, a + n]]
    return X, np.array(T, dtype=np.int32)


def folded_cloth(n, rng, amplitude=0.25):
    """A grid crumpled so it nears itself in many places (self tests get work)."""
    X, T = grid_mesh(n)
    u, v = X[:, 0], X[:, 1]
    X = np.c_[u + 0.3 * np.sin(3 * v), v, amplitude * np.sin(7 * u) * np.cos(5 * v)]
    return X + 0.002 * rng.standard_normal(X.shape), T


def segment_point_distance(p, a, b):
    """Distance from points p to segments ab (broadcasting, ... x 3)."""
    ab = b - a
    l2 = np.einsum("...i,...i", ab, ab)
    s = np.clip(np.einsum("...i,...i", p - a, ab) / np.where(l2 > 0, l2, 1.0), 0.0, 1.0)
    return np.linalg.norm(p - (a + s[..., None] * ab), axis=-1)


def point_triangle_distance(p, a, b, c):
    """Exact: the in-plane projection when it falls inside, else the nearest of the three edges."""
    n = np.cross(b - a, c - a)
    n2 = np.einsum("...i,...i", n, n)
    d_edges = np.minimum(np.minimum(segment_point_distance(p, a, b), segment_point_distance(p, b, c)),
                         segment_point_distance(p, c, a))
    # Barycentric coordinates of the projection via signed sub-areas.
    q = p - (np.einsum("...i,...i", p - a, n) / np.where(n2 > 0, n2, 1.0))[..., None] * n
    wa = np.einsum("...i,...i", np.cross(c - b, q - b), n)
    wb = np.einsum("...i,...i", np.cross(a - c, q - c), n)
    wc = np.einsum("...i,...i", np.cross(b - a, q - a), n)
    inside = (wa >= 0) & (wb >= 0) & (wc >= 0) & (n2 > 0)
    d_plane = np.linalg.norm(p - q, axis=-1)
    return np.where(inside, np.minimum(d_plane, d_edges), d_edges)


def segment_segment_distance(p0, p1, q0, q1):
    """Exact: interior critical point when it lies in the unit square, else the four endpoint cases."""
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a = np.einsum("...i,...i", d1, d1)
    e = np.einsum("...i,...i", d2, d2)
    b = np.einsum("...i,...i", d1, d2)
    c = np.einsum("...i,...i", d1, r)
    f = np.einsum("...i,...i", d2, r)
    den = a * e - b * b
    ok = den > 1e-12 * a * e
    s = np.where(ok, (b * f - c * e) / np.where(ok, den, 1.0), -1.0)
    t = np.where(ok, (a * f - b * c) / np.where(ok, den, 1.0), -1.0)
    inside = ok & (s >= 0) & (s <= 1) & (t >= 0) & (t <= 1)
    d_in = np.linalg.norm((p0 + s[..., None] * d1) - (q0 + t[..., None] * d2), axis=-1)
    d_b = np.minimum.reduce([segment_point_distance(p0, q0, q1), segment_point_distance(p1, q0, q1),
                             segment_point_distance(q0, p0, p1), segment_point_distance(q1, p0, p1)])
    return np.where(inside, np.minimum(d_in, d_b), d_b)


def unique_edges(T):
    E = np.sort(np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]]), axis=1)
    return np.unique(E, axis=0)
