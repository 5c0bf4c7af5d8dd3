"""Exact brute-force triangle-triangle intersection count in numpy, independent of the engine.

Two triangles that share no vertex intersect (transversally) exactly when an edge of one crosses
the other.  Each undirected edge is tested against every triangle sharing none of its vertices with
a Moller-Trumbore segment-triangle test; an edge-triangle pair sharing no vertex belongs only to
triangle pairs sharing no vertex, so adjacent pairs (which always touch) never count.
"""
import numpy as np


def mesh_edges(F):
    E = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    return np.unique(np.sort(E, axis=1), axis=0)


def edge_triangle_crossings(X, F, E=None):
    """(edge, triangle) index pairs where the segment crosses the triangle's interior, for all edges
    and triangles of the mesh (X #V x 3, F #F x 3) that share no vertex."""
    X = np.asarray(X, float)
    F = np.asarray(F, np.int64)
    E = mesh_edges(F) if E is None else E
    p0, p1 = X[E[:, 0]], X[E[:, 1]]
    a, b, c = X[F[:, 0]], X[F[:, 1]], X[F[:, 2]]
    # Broad phase by axis-aligned boxes (exact: a crossing pair's boxes overlap).
    elo, ehi = np.minimum(p0, p1), np.maximum(p0, p1)
    tlo, thi = np.minimum(np.minimum(a, b), c), np.maximum(np.maximum(a, b), c)
    overlap = np.all((elo[:, None] <= thi[None]) & (tlo[None] <= ehi[:, None]), axis=2)
    shares = np.zeros_like(overlap)
    for k in range(3):
        shares |= (E[:, 0:1] == F[None, :, k]) | (E[:, 1:2] == F[None, :, k])
    ei, ti = np.nonzero(overlap & ~shares)
    if len(ei) == 0:
        return np.zeros((0, 2), np.int64)
    o, d = p0[ei], p1[ei] - p0[ei]
    e1, e2 = b[ti] - a[ti], c[ti] - a[ti]
    pv = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, pv)
    ok = np.abs(det) > 1e-30
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    tv = o - a[ti]
    u = np.einsum("ij,ij->i", tv, pv) * inv
    qv = np.cross(tv, e1)
    v = np.einsum("ij,ij->i", d, qv) * inv
    t = np.einsum("ij,ij->i", e2, qv) * inv
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t >= 0) & (t <= 1)
    return np.stack([ei[hit], ti[hit]], axis=1)


def intersecting_triangle_pairs(X, F):
    """Sorted unique (f, g), f < g, of non-adjacent triangles that intersect."""
    F = np.asarray(F, np.int64)
    E = mesh_edges(F)
    hits = edge_triangle_crossings(X, F, E)
    if len(hits) == 0:
        return np.zeros((0, 2), np.int64)
    # Triangles owning each crossing edge.
    owners = {}
    for f, tri in enumerate(F):
        for k in range(3):
            owners.setdefault(tuple(sorted((int(tri[k]), int(tri[(k + 1) % 3])))), []).append(f)
    pairs = set()
    for e, g in hits:
        for f in owners[tuple(E[e])]:
            pairs.add((min(f, int(g)), max(f, int(g))))
    return np.array(sorted(pairs), np.int64).reshape(-1, 2)
