"""Small collider meshes for the response tests, with exact inside tests as independent references."""
import numpy as np


def icosphere(radius=1.0, subdivisions=2, center=(0.0, 0.0, 0.0)):
    """Triangulated sphere: an icosahedron subdivided `subdivisions` times, vertices on the sphere,
    triangles wound counter-clockwise seen from outside."""
    t = (1.0 + 5 ** 0.5) / 2.0
    V = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t),
         (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    F = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2), (10, 7, 6),
         (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10),
         (8, 6, 7), (9, 8, 1)]
    V = [np.array(v, float) / np.linalg.norm(v) for v in V]
    for _ in range(subdivisions):
        cache, G = {}, []

        def mid(a, b):
            key = (min(a, b), max(a, b))
            if key not in cache:
                m = V[a] + V[b]
                V.append(m / np.linalg.norm(m))
                cache[key] = len(V) - 1
            return cache[key]

        for a, b, c in F:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            G += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        F = G
    return radius * np.array(V) + np.asarray(center, float), np.array(F, np.int32)


def box(lo, hi):
    """Axis-aligned box [lo, hi] as 12 outward-wound triangles."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    V = np.array([[hi[0] if i & 1 else lo[0], hi[1] if i & 2 else lo[1], hi[2] if i & 4 else lo[2]] for i in range(8)])
    quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    F = [t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))]
    return V, np.array(F, np.int32)


def inside_closed_mesh(P, V, F):
    """Exact-enough inside test by the generalized winding number (van Oosterom-Strackee solid angles):
    ~1 inside a closed outward-wound mesh, ~0 outside.  Independent of the engine's geometry code."""
    A, B, C = V[F[:, 0]][None] - P[:, None], V[F[:, 1]][None] - P[:, None], V[F[:, 2]][None] - P[:, None]
    la, lb, lc = (np.linalg.norm(X, axis=2) for X in (A, B, C))
    det = np.einsum("pfi,pfi->pf", A, np.cross(B, C))
    den = (la * lb * lc + np.einsum("pfi,pfi->pf", A, B) * lc + np.einsum("pfi,pfi->pf", B, C) * la
           + np.einsum("pfi,pfi->pf", C, A) * lb)
    w = np.arctan2(det, den).sum(axis=1) / (2 * np.pi)
    return w > 0.5


def tessellated_box(lo, hi, n):
    """Axis-aligned box [lo, hi] with each face split into n x n quads (2 n^2 triangles), welded
    and outward-wound: the same surface as box(), with collider vertices and edges everywhere."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    V, F = [], []
    for axis in range(3):
        u, w = [a for a in range(3) if a != axis]
        for side in (lo, hi):
            base = len(V)
            for i in range(n + 1):
                for j in range(n + 1):
                    p = np.empty(3)
                    p[axis], p[u], p[w] = side[axis], lo[u] + (hi[u] - lo[u]) * i / n, lo[w] + (hi[w] - lo[w]) * j / n
                    V.append(p)
            outward = side is hi
            for i in range(n):
                for j in range(n):
                    a, b = base + i * (n + 1) + j, base + (i + 1) * (n + 1) + j
                    quad = (a, b, b + 1, a + 1)
                    # (u, w, axis) is right-handed for axis 0 and 2 and left-handed for axis 1.
                    if outward != (axis == 1):
                        F += [(quad[0], quad[1], quad[2]), (quad[0], quad[2], quad[3])]
                    else:
                        F += [(quad[0], quad[2], quad[1]), (quad[0], quad[3], quad[2])]
    V = np.array(V)
    _, first, inverse = np.unique(np.round(V * 1e12).astype(np.int64), axis=0, return_index=True, return_inverse=True)
    return V[first], inverse.ravel()[np.array(F)].astype(np.int32)
