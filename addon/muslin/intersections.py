"""Does a cloth start out crossing a collider?  A numpy check for bake set-up, before the engine runs.

The engine's collision response keeps cloth outside colliders that it starts outside of; a cloth
that begins threaded through a body can never get out, so the add-on refuses such a start with a
report instead. Two meshes cross when an edge of one passes through a triangle of the other
(edges of A against triangles of B, and of B against A). A uniform grid whose cell is the largest
edge/triangle extent limits the pairs tested to neighbours; the exact test is the segment-triangle
form of Moller-Trumbore.

Shapes: V #V x 3 float positions, F #F x 3 int vertex indices.
"""

from __future__ import annotations

import numpy as np

#: Pair tests are done in chunks of this many, to bound memory.
_CHUNK = 200_000


def mesh_edges(triangles: np.ndarray) -> np.ndarray:
    """Unique undirected edges (#E x 2, sorted pairs) of a triangle mesh."""
    t = np.asarray(triangles, dtype=np.int64)
    e = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    return np.unique(np.sort(e, axis=1), axis=0)


def segments_cross_triangles(p0, p1, a, b, c, eps: float = 1e-12) -> np.ndarray:
    """Per row: does segment p0-p1 pass through triangle abc (interior or edges)?  All #N x 3."""
    d = p1 - p0
    e1, e2 = b - a, c - a
    h = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, h)
    ok = np.abs(det) > eps * (np.linalg.norm(d, axis=1) * np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1) + 1e-300)
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = p0 - a
    u = inv * np.einsum("ij,ij->i", s, h)
    q = np.cross(s, e1)
    v = inv * np.einsum("ij,ij->i", d, q)
    t = inv * np.einsum("ij,ij->i", e2, q)
    return ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t >= 0) & (t <= 1)


def _cells(lo: np.ndarray, hi: np.ndarray, origin: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """(cell keys, item index) for every grid cell an item's box touches (at most 2 per axis)."""
    i0 = np.floor((lo - origin) / h).astype(np.int64)
    i1 = np.floor((hi - origin) / h).astype(np.int64)
    span = np.minimum(i1 - i0, 1)
    keys, items = [], []
    index = np.arange(len(lo))
    for dx in (0, 1):
        for dy in (0, 1):
            for dz in (0, 1):
                offset = np.array([dx, dy, dz])
                take = np.all(offset <= span, axis=1)
                cell = i0[take] + offset
                keys.append((cell[:, 0] * 73856093) ^ (cell[:, 1] * 19349663) ^ (cell[:, 2] * 83492791))
                items.append(index[take])
    return np.concatenate(keys), np.concatenate(items)


def _crossing(seg_v, seg_e, tri_v, tri_f, h: float, origin: np.ndarray) -> np.ndarray | None:
    p0, p1 = seg_v[seg_e[:, 0]], seg_v[seg_e[:, 1]]
    a, b, c = tri_v[tri_f[:, 0]], tri_v[tri_f[:, 1]], tri_v[tri_f[:, 2]]
    s_keys, s_items = _cells(np.minimum(p0, p1), np.maximum(p0, p1), origin, h)
    t_keys, t_items = _cells(np.minimum(np.minimum(a, b), c), np.maximum(np.maximum(a, b), c), origin, h)
    order = np.argsort(t_keys, kind="stable")
    t_keys, t_items = t_keys[order], t_items[order]
    left = np.searchsorted(t_keys, s_keys, "left")
    counts = np.searchsorted(t_keys, s_keys, "right") - left
    has = counts > 0
    s_items, left, counts = s_items[has], left[has], counts[has]
    if counts.size == 0:
        return None
    seg_of_pair = np.repeat(s_items, counts)
    starts = np.repeat(left - np.concatenate([[0], np.cumsum(counts)[:-1]]), counts)
    tri_of_pair = t_items[np.arange(seg_of_pair.size) + starts]
    for k in range(0, seg_of_pair.size, _CHUNK):
        s, t = seg_of_pair[k:k + _CHUNK], tri_of_pair[k:k + _CHUNK]
        hit = segments_cross_triangles(p0[s], p1[s], a[t], b[t], c[t])
        if hit.any():
            j = int(np.flatnonzero(hit)[0])
            return 0.5 * (p0[s[j]] + p1[s[j]])
    return None


def first_crossing(va, fa, vb, fb) -> np.ndarray | None:
    """A point (3,) near where meshes A and B cross, or None when they do not."""
    va, vb = np.asarray(va, dtype=np.float64), np.asarray(vb, dtype=np.float64)
    fa, fb = np.asarray(fa, dtype=np.int64), np.asarray(fb, dtype=np.int64)
    if len(fa) == 0 or len(fb) == 0:
        return None
    lo = np.maximum(va.min(axis=0), vb.min(axis=0))
    hi = np.minimum(va.max(axis=0), vb.max(axis=0))
    if np.any(lo > hi):  # the bounding boxes are apart
        return None
    extents = [np.ptp(v[f], axis=1).max() for v, f in ((va, fa), (vb, fb))]
    h = max(float(max(extents)), 1e-9)
    origin = np.minimum(va.min(axis=0), vb.min(axis=0))
    ea, eb = mesh_edges(fa), mesh_edges(fb)
    hit = _crossing(va, ea, vb, fb, h, origin)
    return hit if hit is not None else _crossing(vb, eb, va, fa, h, origin)


def winding_numbers(points, vertices, triangles) -> np.ndarray:
    """Generalized winding number of a closed, outward-oriented triangle mesh at each point (#P).

    About 1 inside, 0 outside (Jacobson et al. 2013, solid angles by Van Oosterom and Strackee).
    """
    p = np.asarray(points, dtype=np.float64)
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(triangles, dtype=np.int64)
    out = np.zeros(len(p))
    for k in range(0, len(p), max(1, _CHUNK // max(len(f), 1))):
        q = p[k:k + max(1, _CHUNK // max(len(f), 1))][:, None, :]
        a, b, c = v[f[:, 0]] - q, v[f[:, 1]] - q, v[f[:, 2]] - q
        la, lb, lc = (np.linalg.norm(x, axis=2) for x in (a, b, c))
        num = np.einsum("pti,pti->pt", a, np.cross(b, c))
        den = (la * lb * lc + np.einsum("pti,pti->pt", a, b) * lc + np.einsum("pti,pti->pt", b, c) * la
               + np.einsum("pti,pti->pt", c, a) * lb)
        out[k:k + len(q)] = np.arctan2(num, den).sum(axis=1) / (2 * np.pi)
    return out
