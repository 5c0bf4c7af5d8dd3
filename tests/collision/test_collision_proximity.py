"""Exact vertex-triangle and edge-edge proximity against dense numpy references."""
import numpy as np
import pytest

from tests.helpers.collision_reference import (folded_cloth, grid_mesh, point_triangle_distance, segment_segment_distance,
                                 unique_edges)
from muslin import _engine as E


def sampled_triangle_distance(p, a, b, c, n=120):
    i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1))
    keep = i + j <= n
    u, v = i[keep] / n, j[keep] / n
    S = a + u[:, None] * (b - a) + v[:, None] * (c - a)
    return np.linalg.norm(S - p, axis=1).min()


def test_point_triangle_matches_exact_and_sampled_references(rng):
    for _ in range(300):
        a, b, c = rng.standard_normal((3, 3))
        p = rng.standard_normal(3) * rng.choice([0.1, 1.0, 3.0])
        d, w, n = E.point_triangle_proximity(p, a, b, c)
        assert d == pytest.approx(point_triangle_distance(p, a, b, c), rel=1e-10, abs=1e-12)
        assert np.all(w >= -1e-12) and w.sum() == pytest.approx(1.0)
        q = w @ np.array([a, b, c])
        assert np.linalg.norm(p - q) == pytest.approx(d, rel=1e-10, abs=1e-12)
        np.testing.assert_allclose(n * d, p - q, atol=1e-10)
    for _ in range(20):  # the grid bounds the exact distance from above, within its spacing
        a, b, c, p = rng.standard_normal((4, 3))
        d = E.point_triangle_proximity(p, a, b, c)[0]
        ds = sampled_triangle_distance(p, a, b, c)
        span = max(np.linalg.norm(b - a), np.linalg.norm(c - a))
        assert d <= ds + 1e-12 and ds - d <= span / 120


def test_point_exactly_on_face_and_degenerate_triangles():
    a, b, c = np.array([0.0, 0, 0]), np.array([1.0, 0, 0]), np.array([0.0, 1, 0])
    d, w, n = E.point_triangle_proximity(np.array([0.25, 0.25, 0.0]), a, b, c)
    assert d == 0.0
    np.testing.assert_allclose(w, [0.5, 0.25, 0.25])
    np.testing.assert_allclose(np.abs(n), [0, 0, 1])
    # Zero-area (collinear) triangle: the distance is to its longest edge.
    d, w, _ = E.point_triangle_proximity(np.array([0.5, 1.0, 0.0]), a, b, np.array([2.0, 0, 0]))
    assert d == pytest.approx(1.0)
    d, _, _ = E.point_triangle_proximity(np.array([1.0, 1.0, 1.0]), a, a, a)
    assert d == pytest.approx(np.sqrt(3.0))


def test_edge_edge_matches_exact_and_dense_references(rng):
    for _ in range(300):
        p0, p1, q0, q1 = rng.standard_normal((4, 3))
        d, (s, t), n, parallel = E.edge_edge_proximity(p0, p1, q0, q1)
        assert not parallel
        assert d == pytest.approx(segment_segment_distance(p0, p1, q0, q1), rel=1e-9, abs=1e-12)
        assert 0 <= s <= 1 and 0 <= t <= 1
        gap = (p0 + s * (p1 - p0)) - (q0 + t * (q1 - q0))
        assert np.linalg.norm(gap) == pytest.approx(d, rel=1e-9, abs=1e-12)
    g = np.linspace(0, 1, 401)
    for _ in range(10):
        p0, p1, q0, q1 = rng.standard_normal((4, 3))
        P = p0 + g[:, None] * (p1 - p0)
        Q = q0 + g[:, None] * (q1 - q0)
        dense = np.linalg.norm(P[:, None] - Q[None], axis=2).min()
        d = E.edge_edge_proximity(p0, p1, q0, q1)[0]
        assert d <= dense + 1e-12 and dense - d <= 2 * 4.0 / 400


def test_parallel_edges():
    x = np.array([1.0, 0, 0])
    # Overlapping parallel segments 0.1 apart: the middle of the overlap, exact distance.
    d, (s, t), n, parallel = E.edge_edge_proximity(0 * x, x, np.array([0.5, 0.1, 0]), np.array([1.5, 0.1, 0]))
    assert parallel and d == pytest.approx(0.1)
    assert s == pytest.approx(0.75) and t == pytest.approx(0.25)
    np.testing.assert_allclose(n, [0, -1, 0], atol=1e-12)
    # Disjoint collinear segments: endpoint to endpoint.
    d, (s, t), _, parallel = E.edge_edge_proximity(0 * x, x, 2 * x, 3 * x)
    assert parallel and d == pytest.approx(1.0) and (s, t) == (1.0, 0.0)
    # Anti-parallel, overlapping, touching: distance 0 with a unit normal perpendicular to both.
    d, _, n, parallel = E.edge_edge_proximity(0 * x, x, x, 0 * x)
    assert parallel and d == 0.0 and abs(n @ x) < 1e-12 and np.linalg.norm(n) == pytest.approx(1.0)
    # Nearly parallel (1e-9 rad): the closest pair stays continuous with the parallel answer.
    d, _, _, _ = E.edge_edge_proximity(0 * x, x, np.array([0.5, 0.1, 0]), np.array([1.5, 0.1 + 1e-9, 0]))
    assert d == pytest.approx(0.1, abs=1e-9)


def brute_force_contacts(X, T, thickness, Xb=None, Tb=None):
    """All vertex-triangle and edge-edge pairs within thickness (self when Xb is None), as sets of keys."""
    self_test = Xb is None
    Xb, Tb = (X, T) if self_test else (Xb, Tb)
    Ea, Eb = unique_edges(T), unique_edges(Tb)
    V = np.arange(len(X))
    d = point_triangle_distance(X[V][:, None], *[Xb[Tb[:, k]][None] for k in range(3)])
    if self_test:
        d[(Tb[None, :, :] == V[:, None, None]).any(axis=2)] = np.inf
    vt = {tuple(p) for p in np.argwhere(d <= thickness)}
    tv = set()
    if not self_test:
        Vb = np.arange(len(Xb))
        d = point_triangle_distance(Xb[Vb][:, None], *[X[T[:, k]][None] for k in range(3)])
        tv = {tuple(p) for p in np.argwhere(d <= thickness)}
    d = segment_segment_distance(X[Ea[:, 0]][:, None], X[Ea[:, 1]][:, None], Xb[Eb[:, 0]][None], Xb[Eb[:, 1]][None])
    if self_test:
        share = (Ea[:, None, :, None] == Eb[None, :, None, :]).any(axis=(2, 3))
        d[share] = np.inf
        d[np.tril_indices(len(Ea))] = np.inf
    ee = {tuple(p) for p in np.argwhere(d <= thickness)}
    return vt, tv, ee


def keys(c, a, b):
    return {(int(x), int(y)) for x, y in zip(c[a], c[b])}


def test_two_mesh_proximity_contacts_equal_brute_force(rng):
    Xa, Ta = folded_cloth(9, rng, amplitude=0.05)
    Xb, Tb = grid_mesh(7, size=1.2)
    Xb = Xb + np.array([-0.1, -0.1, 0.0]) + 0.02 * rng.standard_normal(Xb.shape)
    thickness = 0.03
    pa, pb = E.MeshPrimitives(Ta), E.MeshPrimitives(Tb)
    np.testing.assert_array_equal(pa.edges, unique_edges(Ta))
    A, B = E.KDopBvh(Xa, Ta), E.KDopBvh(Xb, Tb)
    A.refit(Xa, margin_m=thickness / 2)
    B.refit(Xb, margin_m=thickness / 2)
    ref_vt, ref_tv, ref_ee = brute_force_contacts(Xa, Ta, thickness, Xb, Tb)
    assert len(ref_vt) > 5 and len(ref_tv) > 5 and len(ref_ee) > 5
    for threads in (1, 3):
        out = E.detect_contacts(pa, A, Xa, pb, B, Xb, thickness, "proximity", E.WorkEstimate(), threads=threads,
                                work_threshold=32)
        # Some candidate pairs go whole by the plane cull (one triangle beyond the other's plane),
        # and the contacts are still all of brute force's.
        assert out["stats"]["separated_pairs"] > 0.05 * out["stats"]["leaf_tests"]
        assert keys(out["vt"], "vertex", "triangle") == ref_vt
        assert keys(out["tv"], "vertex", "triangle") == ref_tv
        assert keys(out["ee"], "edge_a", "edge_b") == ref_ee
        vt = out["vt"]
        np.testing.assert_allclose(vt["distance"], point_triangle_distance(
            Xa[vt["vertex"]], *[Xb[Tb[vt["triangle"], k]] for k in range(3)]), atol=1e-12)
        order = np.lexsort((vt["triangle"], vt["vertex"]))
        np.testing.assert_array_equal(order, np.arange(len(order)))  # sorted by (vertex, triangle)


def folded_sheet(n, gap, rng):
    """A sheet folded in half at x = 0.5: two layers `gap` apart joined by one strip of triangles."""
    X, T = grid_mesh(n)
    u = X[:, 0]
    X = np.c_[np.minimum(u, 1.0 - u), X[:, 1], np.where(u > 0.5, gap, 0.0)]
    return X + 0.002 * rng.standard_normal(X.shape), T


def test_self_proximity_contacts_equal_brute_force_for_every_strategy(rng):
    X, T = folded_sheet(12, 0.03, rng)
    thickness = 0.04
    prim, bvh = E.MeshPrimitives(T), E.KDopBvh(X, T)
    bvh.refit(X, margin_m=thickness / 2)
    ref_vt, _, ref_ee = brute_force_contacts(X, T, thickness)
    # Culling whole adjacent triangle pairs may drop a primitive pair of the 2-ring; the rest is exact.
    first = None
    for strategy in (E.SplitStrategy.leftmost, E.SplitStrategy.randomized, E.SplitStrategy.work_estimate):
        for threads in (1, 2, 3):
            out = E.detect_self_contacts(prim, bvh, X, thickness, "proximity", E.WorkEstimate(), strategy=strategy,
                                         threads=threads, work_threshold=32)
            vt, ee = keys(out["vt"], "vertex", "triangle"), keys(out["ee"], "edge_a", "edge_b")
            assert vt <= ref_vt and ee <= ref_ee
            if first is None:
                first = out
                assert len(vt) > 10 and len(vt) >= 0.9 * len(ref_vt) and len(ee) >= 0.9 * len(ref_ee)
            for kind in ("vt", "ee"):
                for field, value in out[kind].items():
                    np.testing.assert_array_equal(value, first[kind][field])


@pytest.mark.parametrize("tilt", [0.0, 0.3])
def test_the_plane_cull_drops_a_triangle_pair_only_beyond_the_contact_distance(tilt):
    # Two triangles, the second above the first's plane (tilted about x: its lowest edge is then
    # the closest feature), the whole turned so the first's normal is (1, 1, 1), which no 18-DOP
    # slab follows, so the leaves overlap beyond the distance: just beyond it the pair goes whole,
    # just inside it its contacts stay.
    thickness = 0.005
    lower = np.array([[0.0, 0.0, 0.0], [0.02, 0.0, 0.0], [0.0, 0.02, 0.0]])
    upper = np.array([[0.0, 0.0, 0.0], [0.02, 0.0, 0.0], [0.0, 0.02 * np.cos(tilt), 0.02 * np.sin(tilt)]])
    n = np.ones(3) / np.sqrt(3.0)
    axis = np.cross([0.0, 0.0, 1.0], n)
    angle = np.arcsin(np.linalg.norm(axis))
    axis /= np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    R = np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K
    T = np.array([[0, 1, 2]], dtype=np.int32)
    for gap, culled in ((thickness * (1 + 1e-6), True), (thickness * (1 - 1e-6), False)):
        Xa = lower @ R.T
        Xb = (upper + np.array([0.002, 0.002, gap])) @ R.T
        A, B = E.KDopBvh(Xa, T), E.KDopBvh(Xb, T)
        A.refit(Xa, margin_m=thickness / 2)
        B.refit(Xb, margin_m=thickness / 2)
        out = E.detect_contacts(E.MeshPrimitives(T), A, Xa, E.MeshPrimitives(T), B, Xb, thickness, "proximity",
                                E.WorkEstimate())
        found = len(out["vt"]["vertex"]) + len(out["tv"]["vertex"]) + len(out["ee"]["edge_a"])
        assert out["stats"]["leaf_tests"] == 1
        assert out["stats"]["separated_pairs"] == int(culled)
        assert (found == 0) == culled
