"""muslin.intersections: the exact triangle-pair checker on planted configurations, against a
quadratic all-pairs run and against an independent float Moller-Trumbore reference on random meshes."""
import numpy as np
import pytest

from muslin.intersections import (brute_force_pairs, count_intersections, intersecting_pairs_between,
                                  intersecting_triangle_pairs)
from muslin.scenes import grid_sheet

T0 = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def two(tri_b):
    """Triangle T0 and a second triangle as one mesh (6 vertices, no shared vertex)."""
    return np.concatenate([T0, np.asarray(tri_b, float)]), np.array([[0, 1, 2], [3, 4, 5]])


def n_self(X, F):
    return len(intersecting_triangle_pairs(X, F))


def test_crossing_pair_counts_once():
    X, F = two([[0.2, 0.2, -0.5], [0.3, 0.2, 0.5], [0.2, 0.3, 0.5]])
    assert intersecting_triangle_pairs(X, F).tolist() == [[0, 1]]
    # The same two triangles as separate meshes.
    assert intersecting_pairs_between(X[:3], F[:1], X[3:], F[:1]).tolist() == [[0, 0]]


def test_far_apart_and_parallel_do_not_count():
    assert n_self(*two(T0 + [5.0, 5.0, 5.0])) == 0
    assert n_self(*two(T0 + [0.0, 0.0, 1e-3])) == 0  # parallel, 1 mm above


@pytest.mark.parametrize("tri_b", [
    [[0.2, 0.2, 0.0], [0.3, 0.2, 0.5], [0.2, 0.3, 0.5]],  # a vertex touching the interior
    [[0.0, 0.0, 0.0], [0.3, -0.2, 0.5], [-0.2, 0.3, 0.5]],  # vertex on vertex (distinct indices)
    [[0.5, 0.5, 0.0], [0.5, 0.5, 1.0], [0.9, 0.9, 1.0]],  # a vertex on the hypotenuse
    [[0.5, -0.5, 0.0], [0.5, 0.5, 0.0], [0.5, 0.0, 1.0]],  # an edge lying in the plane, across it
])
def test_touching_is_not_an_intersection(tri_b):
    assert n_self(*two(tri_b)) == 0


def test_coplanar_overlap_is_not_counted():
    assert n_self(*two([[0.1, 0.1, 0.0], [2.0, 0.1, 0.0], [0.1, 2.0, 0.0]])) == 0
    sheet, F = grid_sheet(1.0, 1.0, 9, 9, plane="xy")
    doubled = np.concatenate([sheet, sheet + [0.03, 0.02, 0.0]])
    assert n_self(doubled, np.concatenate([F, F + len(sheet)])) == 0


def test_signs_are_exact_at_one_ulp():
    """A vertex one ulp below or above the plane decides the count; float64 Moller-Trumbore cannot."""
    below = -np.nextafter(0.0, 1.0) * 2**60  # a tiny but normal distance
    for z, expected in ((below, 1), (-below, 0), (0.0, 0)):
        X, F = two([[0.2, 0.2, z], [0.3, 0.2, 0.5], [0.2, 0.3, 0.5]])
        assert n_self(X, F) == expected, z
    # Far from the origin the same -1e-17 is rounded off: the vertex then lies in the plane.
    X, F = two([[0.25, 0.25, -1e-17], [0.3, 0.25, 0.5], [0.25, 0.3, 0.5]])
    assert n_self(X, F) == 1
    assert n_self(X + 1e3, F) == 0


def test_orientation_signs_match_rational_arithmetic_near_a_plane():
    """Points a few ulps off a plane through awkward coordinates: the float filter defers to exact
    integer arithmetic, and every sign equals the one computed with Fractions."""
    from fractions import Fraction

    from muslin.intersections import _ExactPoints, _orient_sign

    a, b, c = np.array([0.1, 0.2, 0.7]), np.array([12.3, -0.4, 0.9]), np.array([-3.1, 7.7, 0.25])
    base = a + 0.3 * (b - a) + 0.45 * (c - a)
    pts = [a, b, c]
    for k in range(-6, 7):
        for axis in range(3):
            d = base.copy()
            for _ in range(abs(k)):
                d[axis] = np.nextafter(d[axis], np.inf if k > 0 else -np.inf)
            pts.append(d)
    X = np.array(pts)
    n = len(X) - 3
    idx = [np.zeros(n, np.int64), np.ones(n, np.int64), np.full(n, 2), np.arange(3, len(X))]
    stats = {"exact_orientations": 0}
    got = _orient_sign(_ExactPoints(X), *idx, stats)
    F_ = [[Fraction(float(v)) for v in row] for row in X]
    want = []
    for i in range(3, len(X)):
        ad, bd, cd = ([F_[j][k] - F_[i][k] for k in range(3)] for j in range(3))
        det = (ad[0] * (bd[1] * cd[2] - bd[2] * cd[1]) + ad[1] * (bd[2] * cd[0] - bd[0] * cd[2])
               + ad[2] * (bd[0] * cd[1] - bd[1] * cd[0]))
        want.append((det > 0) - (det < 0))
    assert got.tolist() == want
    assert stats["exact_orientations"] > 0
    assert len(set(want)) >= 2


def test_neighbours_sharing_a_vertex_never_count():
    # g = (2, 3, 4) pierces f = (0, 1, 2) with its edge 3-4, but they share vertex 2: neighbours.
    X = np.array([[0, 0, 0], [1, 0, 0], [0.4, 0.4, 0.0], [0.5, 0.1, -1], [0.5, 0.1, 1]], float)
    F = np.array([[0, 1, 2], [2, 3, 4]])
    assert n_self(X, F) == 0


def _random_soup(rng, n_vertices, n_triangles, spread=1.0):
    X = rng.random((n_vertices, 3)) * spread
    F = np.array([rng.choice(n_vertices, 3, replace=False) for _ in range(n_triangles)])
    return X, F


def _float_reference(XA, FA, XB=None, FB=None):
    """Independent float64 reference: every triangle pair, each edge of one against the other
    triangle by Moller-Trumbore with strict inequalities (fine for random, non-degenerate data)."""
    self_pairs = XB is None
    XB, FB = (XA, FA) if self_pairs else (XB, FB)
    pairs = set()
    for a, fa in enumerate(FA):
        for b, fb in enumerate(FB):
            if self_pairs and (b <= a or set(fa) & set(fb)):
                continue
            for (P, f), (Q, g) in (((XA, fa), (XB, fb)), ((XB, fb), (XA, fa))):
                A, B, C = Q[g]
                for k in range(3):
                    o, d = P[f[k]], P[f[(k + 1) % 3]] - P[f[k]]
                    e1, e2 = B - A, C - A
                    pv = np.cross(d, e2)
                    det = e1 @ pv
                    if abs(det) < 1e-12:
                        continue
                    tv = o - A
                    u = tv @ pv / det
                    qv = np.cross(tv, e1)
                    v = d @ qv / det
                    t = e2 @ qv / det
                    if u > 0 and v > 0 and u + v < 1 and 0 < t < 1:
                        pairs.add((a, b))
    return sorted(pairs)


@pytest.mark.parametrize("seed", range(4))
def test_random_soups_match_the_references(seed):
    rng = np.random.default_rng(seed)
    X, F = _random_soup(rng, 30, 40)
    got = intersecting_triangle_pairs(X, F)
    assert got.tolist() == np.unique(brute_force_pairs(X, F), axis=0).tolist()
    assert got.tolist() == [list(p) for p in _float_reference(X, F)]
    assert len(got) > 0
    XB, FB = _random_soup(rng, 20, 25)
    got = intersecting_pairs_between(X, F, XB, FB)
    assert got.tolist() == np.unique(brute_force_pairs(X, F, XB, FB), axis=0).tolist()
    assert got.tolist() == [list(p) for p in _float_reference(X, F, XB, FB)]


def test_crumpled_sheet_and_collider_match_brute_force():
    """Mesh-like input (small triangles, many cells) exercises the grid: same pairs as all-pairs."""
    rng = np.random.default_rng(7)
    X, F = grid_sheet(0.3, 0.3, 16, 16, plane="xy")
    X = X + rng.normal(0.0, 0.012, X.shape)
    V, T = grid_sheet(0.4, 0.4, 9, 9, origin=(-0.05, -0.05, 0.0), plane="xy")
    V = V + rng.normal(0.0, 0.01, V.shape)
    got = intersecting_triangle_pairs(X, F)
    assert len(got) > 0
    assert got.tolist() == np.unique(brute_force_pairs(X, F), axis=0).tolist()
    between = intersecting_pairs_between(X, F, V, T)
    assert len(between) > 0
    assert between.tolist() == np.unique(brute_force_pairs(X, F, V, T), axis=0).tolist()
    counts = count_intersections(X, F, [(V, T, "floor")])
    assert counts["self"] == len(got) and counts["per_collider"] == {"floor": len(between)}
    assert counts["colliders"] == len(between)


def test_small_chunks_give_the_same_pairs(monkeypatch):
    from muslin import intersections
    rng = np.random.default_rng(3)
    X, F = grid_sheet(0.3, 0.3, 12, 12, plane="xy")
    X = X + rng.normal(0.0, 0.015, X.shape)
    full = intersecting_triangle_pairs(X, F)
    monkeypatch.setattr(intersections, "_PAIR_CHUNK", 50)
    assert intersecting_triangle_pairs(X, F).tolist() == full.tolist()
