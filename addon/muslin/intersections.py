"""Exact triangle-triangle intersection counts, in numpy, independent of the engine.

Used to judge any simulator's output by the same rule (`muslin bench blender` applies it to Blender's
cloth and to Muslin's alike; the tests apply it to Muslin's self-collision):

    intersecting_triangle_pairs(X, F)            self pairs (f, g), f < g, sharing no vertex
    intersecting_pairs_between(XA, FA, XB, FB)   pairs (a, b) of triangle a of A and b of B
    count_intersections(X, F, colliders)         both counts for a cloth and its colliders

What counts (the tolerance policy: there is none). Two triangles count as intersecting when an edge
of one *properly crosses* the other: the edge's two endpoints lie strictly on opposite sides of the
other triangle's plane and the crossing point lies strictly inside that triangle. Every sign is
decided exactly: orientations are evaluated in float64 with a forward error bound, and the few
whose sign the bound cannot certify are recomputed in exact integer arithmetic (every float64 is an
integer times a power of two). So the count does not depend on rounding or on a chosen epsilon.
Contact without penetration is not counted: triangles touching at a point or along a segment, an
edge grazing the other triangle's boundary, and coplanar triangles (overlapping or not). In general
position two triangles intersect exactly when one's edge properly crosses the other; what is left
out (every crossing degenerate at once) has measure zero and arises only by construction.

Self pairs exclude triangles sharing a vertex (neighbours always touch there). Edge-triangle pairs
are found with a uniform grid over axis-aligned boxes (each candidate pair reported once, in the
cell holding the low corner of the two boxes' overlap), processed in chunks so memory stays bounded
on a 27,000-vertex body against a 4,500-vertex garment.

The add-on's bake set-up uses the last section, a quick float test rather than a count:

    first_crossing(VA, FA, VB, FB)   a point near where meshes A and B cross, or None (a cloth that
                                     starts threaded through a collider is refused)
    winding_numbers(P, V, F)         generalized winding number of a closed mesh at points P
"""

from __future__ import annotations

import numpy as np

__all__ = ["mesh_edges", "edge_triangle_crossings", "intersecting_triangle_pairs", "intersecting_pairs_between",
           "count_intersections", "brute_force_pairs", "segments_cross_triangles", "first_crossing",
           "winding_numbers"]

# Orientation filter: |fl(det) - det| <= _ERR * permanent (Shewchuk's orient3d bound is 7.8e-16; a
# generous margin only sends more signs to the exact path). Below _TINY the products may have
# underflowed, so the exact path decides.
_ERR = 1e-14
_TINY = 1e-280
_PAIR_CHUNK = 2_000_000  # candidate (edge, triangle, cell) rows per batch


def mesh_edges(F) -> np.ndarray:
    """Unique undirected edges (i, j), i < j, of triangles F, sorted."""
    F = np.asarray(F, np.int64).reshape(-1, 3)
    E = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    return np.unique(np.sort(E, axis=1), axis=0)


# --- exact orientation ------------------------------------------------------------------------------

def _orient_float(a, b, c, d):
    """fl(det[a-d, b-d, c-d]) and a bound on its error (rows of points)."""
    ad, bd, cd = a - d, b - d, c - d
    m0 = bd[:, 1] * cd[:, 2] - bd[:, 2] * cd[:, 1]
    m1 = bd[:, 2] * cd[:, 0] - bd[:, 0] * cd[:, 2]
    m2 = bd[:, 0] * cd[:, 1] - bd[:, 1] * cd[:, 0]
    det = ad[:, 0] * m0 + ad[:, 1] * m1 + ad[:, 2] * m2
    p0 = np.abs(bd[:, 1] * cd[:, 2]) + np.abs(bd[:, 2] * cd[:, 1])
    p1 = np.abs(bd[:, 2] * cd[:, 0]) + np.abs(bd[:, 0] * cd[:, 2])
    p2 = np.abs(bd[:, 0] * cd[:, 1]) + np.abs(bd[:, 1] * cd[:, 0])
    perm = np.abs(ad[:, 0]) * p0 + np.abs(ad[:, 1]) * p1 + np.abs(ad[:, 2]) * p2
    return det, _ERR * perm


class _ExactPoints:
    """The points as exact integers: X = N * 2**-shift, N Python ints (object array), built on demand."""

    def __init__(self, X: np.ndarray):
        self.X = X
        self._N = None

    def ints(self) -> np.ndarray:
        if self._N is None:
            flat = self.X.ravel()
            _, exps = np.frexp(flat)  # x = m * 2**e, m in [0.5, 1): x * 2**(53 - e) is an integer
            nz = flat != 0
            shift = int(max(0, (53 - exps[nz].astype(np.int64)).max())) if nz.any() else 0
            N = np.empty(flat.shape, dtype=object)
            for k, x in enumerate(flat.tolist()):
                num, den = x.as_integer_ratio()  # den is a power of two <= 2**shift
                N[k] = num * ((1 << shift) // den)
            self._N = N.reshape(self.X.shape)
        return self._N


def _orient_exact(P: _ExactPoints, ia, ib, ic, id_) -> np.ndarray:
    """Exact sign of det[a-d, b-d, c-d] for index rows (object-array integer arithmetic)."""
    N = P.ints()
    a, b, c, d = N[ia], N[ib], N[ic], N[id_]
    ad, bd, cd = a - d, b - d, c - d
    det = (ad[:, 0] * (bd[:, 1] * cd[:, 2] - bd[:, 2] * cd[:, 1])
           + ad[:, 1] * (bd[:, 2] * cd[:, 0] - bd[:, 0] * cd[:, 2])
           + ad[:, 2] * (bd[:, 0] * cd[:, 1] - bd[:, 1] * cd[:, 0]))
    return np.array([(x > 0) - (x < 0) for x in det], dtype=np.int8)


def _orient_sign(P: _ExactPoints, ia, ib, ic, id_, stats) -> np.ndarray:
    """Exact signs (-1, 0, 1) of orient3d for index rows into P.X."""
    X = P.X
    det, err = _orient_float(X[ia], X[ib], X[ic], X[id_])
    sign = np.sign(det).astype(np.int8)
    unsure = (np.abs(det) <= err) | (err < _TINY)
    if unsure.any():
        # Four points sharing one coordinate exactly are coplanar: exactly zero, no big integers.
        same = np.zeros(len(ia), bool)
        for k in range(3):
            xk = X[ia, k]
            same |= (X[ib, k] == xk) & (X[ic, k] == xk) & (X[id_, k] == xk)
        sign[unsure & same] = 0
        rest = np.nonzero(unsure & ~same)[0]
        if len(rest):
            stats["exact_orientations"] += len(rest)
            sign[rest] = _orient_exact(P, ia[rest], ib[rest], ic[rest], id_[rest])
    return sign


def _proper_crossing(P: _ExactPoints, p, q, a, b, c, stats) -> np.ndarray:
    """Mask: segment p-q properly crosses triangle a-b-c (index rows into P.X), decided exactly."""
    sp = _orient_sign(P, a, b, c, p, stats)
    sq = _orient_sign(P, a, b, c, q, stats)
    hit = (sp * sq) < 0
    idx = np.nonzero(hit)[0]
    if len(idx):
        p, q, a, b, c = p[idx], q[idx], a[idx], b[idx], c[idx]
        s1 = _orient_sign(P, p, q, a, b, stats)
        s2 = _orient_sign(P, p, q, b, c, stats)
        s3 = _orient_sign(P, p, q, c, a, stats)
        inside = ((s1 > 0) & (s2 > 0) & (s3 > 0)) | ((s1 < 0) & (s2 < 0) & (s3 < 0))
        hit[idx] = inside
    return hit


# --- broad phase ------------------------------------------------------------------------------------

def _boxes(X, idx):
    pts = X[idx]  # (n, k, 3)
    return pts.min(axis=1), pts.max(axis=1)


def _candidate_batches(elo, ehi, tlo, thi):
    """Yields (edge, triangle) index arrays whose closed boxes overlap, each pair exactly once."""
    chunk = _PAIR_CHUNK
    if len(elo) == 0 or len(tlo) == 0:
        return
    ext = np.concatenate([(ehi - elo).max(axis=1), (thi - tlo).max(axis=1)])
    cell = float(np.median(ext)) * 1.5
    lo = np.minimum(elo.min(axis=0), tlo.min(axis=0))
    hi = np.maximum(ehi.max(axis=0), thi.max(axis=0))
    span = float((hi - lo).max())
    if not np.isfinite(span):
        raise ValueError("positions must be finite")
    if cell <= 0 or not np.isfinite(cell):
        cell = span if span > 0 else 1.0

    def cells_of(blo, bhi, size):
        return (np.floor((blo - lo) / size).astype(np.int64), np.floor((bhi - lo) / size).astype(np.int64))

    # Keep the number of (box, cell) entries bounded: grow the cells until it is.
    budget = 4 * chunk
    while True:
        ea, eb = cells_of(elo, ehi, cell)
        ta, tb = cells_of(tlo, thi, cell)
        entries = np.prod(eb - ea + 1, axis=1).sum() + np.prod(tb - ta + 1, axis=1).sum()
        if entries <= budget or cell >= span:
            break
        cell *= 2.0
    dims = np.maximum(np.concatenate([eb, tb]).max(axis=0) + 1, 1)

    def expand(a, b):
        counts = np.prod(b - a + 1, axis=1)
        owner = np.repeat(np.arange(len(a)), counts)
        start = np.concatenate([[0], np.cumsum(counts)[:-1]])
        local = np.arange(counts.sum()) - np.repeat(start, counts)
        size = (b - a + 1)[owner]
        i = a[owner, 0] + local % size[:, 0]
        j = a[owner, 1] + (local // size[:, 0]) % size[:, 1]
        k = a[owner, 2] + local // (size[:, 0] * size[:, 1])
        return owner, (i * dims[1] + j) * dims[2] + k

    e_own, e_key = expand(ea, eb)
    t_own, t_key = expand(ta, tb)
    eo = np.argsort(e_key, kind="stable")
    e_own, e_key = e_own[eo], e_key[eo]
    to = np.argsort(t_key, kind="stable")
    t_own, t_key = t_own[to], t_key[to]
    keys = np.intersect1d(e_key, t_key)
    if len(keys) == 0:
        return
    e_start, e_end = np.searchsorted(e_key, keys, "left"), np.searchsorted(e_key, keys, "right")
    t_start, t_end = np.searchsorted(t_key, keys, "left"), np.searchsorted(t_key, keys, "right")
    work = (e_end - e_start) * (t_end - t_start)
    bounds = np.searchsorted(np.cumsum(work), np.arange(chunk, work.sum() + chunk, chunk), "left")
    first = 0
    for last in np.unique(np.minimum(bounds + 1, len(keys))):
        sl = slice(first, last)
        first = last
        ne, nt = e_end[sl] - e_start[sl], t_end[sl] - t_start[sl]
        w = ne * nt
        if w.sum() == 0:
            continue
        rows = np.repeat(np.arange(len(w)), w)
        start = np.concatenate([[0], np.cumsum(w)[:-1]])
        local = np.arange(w.sum()) - np.repeat(start, w)
        ei = e_own[e_start[sl][rows] + local // nt[rows]]
        ti = t_own[t_start[sl][rows] + local % nt[rows]]
        key = keys[sl][rows]
        overlap = np.all((elo[ei] <= thi[ti]) & (tlo[ti] <= ehi[ei]), axis=1)
        ei, ti, key = ei[overlap], ti[overlap], key[overlap]
        # Report each pair once: in the cell holding the low corner of the boxes' overlap.
        c = np.floor((np.maximum(elo[ei], tlo[ti]) - lo) / cell).astype(np.int64)
        keep = ((c[:, 0] * dims[1] + c[:, 1]) * dims[2] + c[:, 2]) == key
        if keep.any():
            yield ei[keep], ti[keep]


# --- narrow phase and counts ------------------------------------------------------------------------

def _edge_triangle_hits(P, E, F, exclude_shared, stats):
    """(edge, triangle) pairs where edge E[e] properly crosses triangle F[t] (points P)."""
    X = P.X
    elo, ehi = _boxes(X, E)
    tlo, thi = _boxes(X, F)
    out_e, out_t = [], []
    for ei, ti in _candidate_batches(elo, ehi, tlo, thi):
        if exclude_shared:
            shares = np.zeros(len(ei), bool)
            for k in range(3):
                shares |= (E[ei, 0] == F[ti, k]) | (E[ei, 1] == F[ti, k])
            ei, ti = ei[~shares], ti[~shares]
        stats["tested_edge_triangle"] += len(ei)
        hit = _proper_crossing(P, E[ei, 0], E[ei, 1], F[ti, 0], F[ti, 1], F[ti, 2], stats)
        out_e.append(ei[hit])
        out_t.append(ti[hit])
    if not out_e:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    return np.concatenate(out_e), np.concatenate(out_t)


def _edge_owners(F, E):
    """For each edge row of E (sorted unique edges of F), the up to two triangles owning it (-1: none)."""
    half = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    half = np.sort(half, axis=1)
    tri = np.tile(np.arange(len(F)), 3)
    n = int(F.max()) + 1 if len(F) else 1
    key = half[:, 0] * n + half[:, 1]
    ekey = E[:, 0] * n + E[:, 1]
    order = np.argsort(key, kind="stable")
    key, tri = key[order], tri[order]
    pos = np.searchsorted(key, ekey)
    owners = np.full((len(E), 4), -1, np.int64)  # non-manifold edges: up to 4 owners kept
    for slot in range(4):
        at = pos + slot
        ok = at < len(key)
        ok[ok] &= key[at[ok]] == ekey[ok]
        owners[ok, slot] = tri[at[ok]]
    return owners


def _stats():
    return {"tested_edge_triangle": 0, "exact_orientations": 0}


def _prepare(X, F):
    X = np.ascontiguousarray(X, dtype=np.float64).reshape(-1, 3)
    F = np.asarray(F, np.int64).reshape(-1, 3)
    if len(F) and (F.min() < 0 or F.max() >= len(X)):
        raise ValueError("triangle indices out of range")
    if not np.isfinite(X).all():
        raise ValueError("positions must be finite")
    return X, F


def intersecting_triangle_pairs(X, F, stats: dict | None = None) -> np.ndarray:
    """Sorted unique (f, g), f < g, of triangles of one mesh that share no vertex and intersect.

    X: (n, 3) positions; F: (m, 3) vertex indices. `stats`, if given, receives the number of
    edge-triangle pairs tested and of orientations decided in exact arithmetic.
    """
    X, F = _prepare(X, F)
    st = _stats()
    E = mesh_edges(F)
    P = _ExactPoints(X)
    he, ht = _edge_triangle_hits(P, E, F, exclude_shared=True, stats=st)
    if stats is not None:
        stats.update(st)
    if len(he) == 0:
        return np.zeros((0, 2), np.int64)
    owners = _edge_owners(F, E)[he]  # (h, 4)
    f = owners.ravel()
    g = np.repeat(ht, owners.shape[1])
    ok = f >= 0
    f, g = f[ok], g[ok]
    share = np.zeros(len(f), bool)  # the owner's third vertex may belong to g: then f, g are neighbours
    for i in range(3):
        for j in range(3):
            share |= F[f, i] == F[g, j]
    f, g = f[~share], g[~share]
    pairs = np.stack([np.minimum(f, g), np.maximum(f, g)], axis=1)
    return np.unique(pairs, axis=0).reshape(-1, 2)


def intersecting_pairs_between(XA, FA, XB, FB, stats: dict | None = None) -> np.ndarray:
    """Sorted unique (a, b): triangle a of mesh A and triangle b of mesh B that intersect."""
    XA, FA = _prepare(XA, FA)
    XB, FB = _prepare(XB, FB)
    X = np.concatenate([XA, XB])
    FBo = FB + len(XA)
    P = _ExactPoints(X)
    st = _stats()
    found = []
    EA, EB = mesh_edges(FA), mesh_edges(FBo)
    he, ht = _edge_triangle_hits(P, EA, FBo, exclude_shared=False, stats=st)
    if len(he):
        own = _edge_owners(FA, EA)[he]
        a, b = own.ravel(), np.repeat(ht, own.shape[1])
        found.append(np.stack([a, b], axis=1)[a >= 0])
    he, ht = _edge_triangle_hits(P, EB, FA, exclude_shared=False, stats=st)
    if len(he):
        own = _edge_owners(FBo - len(XA), EB - len(XA))[he]
        b, a = own.ravel(), np.repeat(ht, own.shape[1])
        found.append(np.stack([a, b], axis=1)[b >= 0])
    if stats is not None:
        stats.update(st)
    if not found:
        return np.zeros((0, 2), np.int64)
    return np.unique(np.concatenate(found), axis=0).reshape(-1, 2)


def count_intersections(X, F, colliders=()) -> dict:
    """Intersecting triangle pairs of a cloth (X, F) with itself and with each collider (V, T[, name]).

    Returns dict(self=int, colliders=int (all colliders), per_collider={name: int}, tested_edge_triangle,
    exact_orientations).
    """
    st = _stats()
    out = {"self": int(len(intersecting_triangle_pairs(X, F, stats=st))), "per_collider": {}}
    total = dict(st)
    for k, col in enumerate(colliders):
        V, T = col[0], col[1]
        name = col[2] if len(col) > 2 else f"collider_{k}"
        s = _stats()
        out["per_collider"][name] = int(len(intersecting_pairs_between(X, F, V, T, stats=s)))
        for key in total:
            total[key] += s[key]
    out["colliders"] = int(sum(out["per_collider"].values()))
    out.update(total)
    return out


def edge_triangle_crossings(X, F, E=None) -> np.ndarray:
    """(edge, triangle) index pairs, sorted, where edge E[e] (default: mesh_edges(F)) properly crosses
    triangle F[t], for edges and triangles of one mesh sharing no vertex."""
    X, F = _prepare(X, F)
    E = mesh_edges(F) if E is None else np.asarray(E, np.int64).reshape(-1, 2)
    he, ht = _edge_triangle_hits(_ExactPoints(X), E, F, exclude_shared=True, stats=_stats())
    pairs = np.stack([he, ht], axis=1)
    return pairs[np.lexsort((pairs[:, 1], pairs[:, 0]))] if len(pairs) else np.zeros((0, 2), np.int64)


def brute_force_pairs(XA, FA, XB=None, FB=None) -> np.ndarray:
    """Reference for tests: every triangle pair, no broad phase, the same exact crossing rule.

    XB, FB omitted: self pairs (f < g, sharing no vertex) of A; else pairs (a, b) between A and B.
    Quadratic: small meshes only.
    """
    XA, FA = _prepare(XA, FA)
    self_pairs = XB is None
    if self_pairs:
        X, FBo = XA, FA
    else:
        XB, FB = _prepare(XB, FB)
        X, FBo = np.concatenate([XA, XB]), FB + len(XA)
    P = _ExactPoints(X)
    st = _stats()
    a, b = np.meshgrid(np.arange(len(FA)), np.arange(len(FBo)), indexing="ij")
    a, b = a.ravel(), b.ravel()
    if self_pairs:
        keep = a < b
        for i in range(3):
            for j in range(3):
                keep &= FA[a, i] != FA[b, j]
        a, b = a[keep], b[keep]
    hit = np.zeros(len(a), bool)
    for s, t, U, W in ((a, b, FA, FBo), (b, a, FBo, FA)):  # edges of one against the other triangle
        for k in range(3):
            p, q = U[s, k], U[s, (k + 1) % 3]
            hit |= _proper_crossing(P, p, q, W[t, 0], W[t, 1], W[t, 2], st)
    return np.stack([a[hit], b[hit]], axis=1).reshape(-1, 2)


# --- start-intersection check for the add-on (float, tolerant; not the exact count above) ------------------

#: Pair tests are done in chunks of this many, to bound memory.
_CHUNK = 200_000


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
