"""Continuous collision detection against planted crossing events with known times of impact."""
import numpy as np
import pytest

from tests.helpers.collision_reference import grid_mesh, point_triangle_distance, segment_segment_distance
from muslin import _engine as E

TRI = np.array([[0.0, 0, 0], [1.0, 0, 0], [0.0, 1, 0]])


def vt(p0, p1, tri0=TRI, tri1=TRI, thickness=1e-3):
    return E.vertex_triangle_ccd(np.vstack([p0, tri0]), np.vstack([p1, tri1]), thickness)


def test_cubic_roots_match_numpy_including_vanishing_leading_coefficients(rng):
    for lead in (1.0, 1e-6, 1e-14, 0.0):
        for _ in range(200):
            r = np.sort(rng.uniform(-0.5, 1.5, 3))
            c = np.polynomial.polynomial.polyfromroots(r)  # c0 + c1 t + c2 t^2 + c3 t^3
            if lead != 1.0:  # scale the cubic term away: a quadratic (or line) perturbed by lead
                c = np.array([c[0], c[1], c[2] + 1.0, lead])
            found = E.cubic_roots_in_unit_interval(list(c))
            ref = np.roots(c[::-1] if c[3] != 0 else c[2::-1])
            ref = np.sort(ref[(np.abs(ref.imag) < 1e-9) & (ref.real >= 0) & (ref.real <= 1)].real)
            f = np.polynomial.polynomial.polyval(np.array(found), c)
            assert np.all(np.abs(f) <= 1e-9 * np.abs(c).max()), (c, found)
            if len(ref) and np.min(np.abs(np.diff(np.r_[0.0, ref, 1.0]))) > 1e-6:
                np.testing.assert_allclose(found, ref, atol=1e-7)
    assert E.cubic_roots_in_unit_interval([0.0, 0.0, 1.0, 0.0], 1e-12) == [0.0]  # double root at 0
    assert E.cubic_roots_in_unit_interval([-1.0, 1.0, 0.0, 0.0]) == [1.0]  # exact root at the end
    assert E.cubic_roots_in_unit_interval([1.0, 0.0, 0.0, 0.0]) == []


def test_vertex_through_static_triangle_at_half_step():
    toi, w, n, d = vt([0.2, 0.3, 1.0], [0.2, 0.3, -1.0])
    assert toi == pytest.approx(0.5, abs=1e-14) and d < 1e-12
    np.testing.assert_allclose(w, [0.5, 0.2, 0.3], atol=1e-12)
    np.testing.assert_allclose(n, [0, 0, 1], atol=1e-12)  # the side the vertex came from
    toi, _, n, _ = vt([0.2, 0.3, -1.0], [0.2, 0.3, 3.0])
    assert toi == pytest.approx(0.25) and n[2] == pytest.approx(-1.0)


def test_planted_vertex_triangle_crossings_with_moving_triangles(rng):
    hits = 0
    for _ in range(200):
        t_star = rng.uniform(0.05, 0.95)
        tri = rng.standard_normal((3, 3))
        w = rng.dirichlet([2, 2, 2])
        v_tri, v_p = 0.5 * rng.standard_normal((3, 3)), rng.standard_normal(3)
        pt = w @ tri
        tri0, tri1 = tri - t_star * v_tri, tri + (1 - t_star) * v_tri
        p0, p1 = pt - t_star * v_p, pt + (1 - t_star) * v_p
        r = vt(p0, p1, tri0, tri1, thickness=1e-6)
        assert r is not None
        toi, weights, n, d = r
        assert toi <= t_star + 1e-9
        # Whatever root is reported must be a real contact at that time.
        pos = lambda x0, x1: x0 + toi * (x1 - x0)
        assert point_triangle_distance(pos(p0, p1), *pos(tri0, tri1)) <= 1e-6
        if abs(toi - t_star) < 1e-8:
            hits += 1
            np.testing.assert_allclose(weights, w, atol=1e-6)
    # Random motions often cross twice; the earlier crossing, verified above, is then the impact.
    assert hits >= 160


def test_vertex_moving_exactly_onto_face_and_starting_on_it():
    toi, w, n, d = vt([0.2, 0.3, 1.0], [0.2, 0.3, 0.0], thickness=0.0)
    assert toi == 1.0 and d < 1e-15
    np.testing.assert_allclose(n, [0, 0, 1])
    toi, _, n, _ = vt([0.2, 0.3, 0.0], [0.2, 0.3, -1.0], thickness=0.0)
    assert toi == 0.0 and n[2] == pytest.approx(1.0)  # normal opposes the motion


def test_no_false_positive_for_a_near_miss_beyond_thickness():
    # Passes the plane at (0.6, 0.6): 0.2 / sqrt(2) = 0.1414 outside the hypotenuse.
    gap = 0.2 / np.sqrt(2)
    assert vt([0.6, 0.6, 1.0], [0.6, 0.6, -1.0], thickness=0.14) is None
    toi, w, _, d = vt([0.6, 0.6, 1.0], [0.6, 0.6, -1.0], thickness=0.15)
    assert toi == pytest.approx(0.5) and d == pytest.approx(gap)
    np.testing.assert_allclose(w, [0, 0.5, 0.5])
    # Moving parallel to the face 1 mm above it never becomes coplanar.
    assert vt([0.2, 0.3, 1e-3], [0.4, 0.3, 1e-3], thickness=1e-4) is None


def test_planted_edge_edge_crossings(rng):
    hits = 0
    for _ in range(200):
        t_star = rng.uniform(0.05, 0.95)
        X = rng.standard_normal(3)
        da, db = rng.standard_normal((2, 3))
        s, u = rng.uniform(0.1, 0.9, 2)
        ea = np.array([X - s * da, X + (1 - s) * da])
        eb = np.array([X - u * db, X + (1 - u) * db])
        va, vb = 0.5 * rng.standard_normal((2, 2, 3))
        x0 = np.vstack([ea - t_star * va, eb - t_star * vb])
        x1 = np.vstack([ea + (1 - t_star) * va, eb + (1 - t_star) * vb])
        r = E.edge_edge_ccd(x0, x1, 1e-6)
        assert r is not None
        toi, (ss, uu), n, d = r
        assert toi <= t_star + 1e-9
        xt = x0 + toi * (x1 - x0)
        assert segment_segment_distance(*xt) <= 1e-6
        if abs(toi - t_star) < 1e-8:
            hits += 1
            assert ss == pytest.approx(s, abs=1e-6) and uu == pytest.approx(u, abs=1e-6)
    assert hits >= 160


def test_edge_edge_crossing_normal_and_near_miss():
    x0 = np.array([[0.0, -1, 1], [0.0, 1, 1], [-1.0, 0, 0], [1.0, 0, 0]])
    x1 = x0 - [[0, 0, 2], [0, 0, 2], [0, 0, 0], [0, 0, 0]]
    toi, (s, t), n, d = E.edge_edge_ccd(x0, x1, 1e-4)
    assert toi == pytest.approx(0.5) and (s, t) == pytest.approx((0.5, 0.5))
    np.testing.assert_allclose(n, [0, 0, 1], atol=1e-12)
    # Shift edge a past the end of edge b by 0.05 in x... 0.05 beyond b's end: miss for thickness < 0.05.
    shifted0, shifted1 = x0 + [[1.05, 0, 0], [1.05, 0, 0], [0, 0, 0], [0, 0, 0]], x1 + [[1.05, 0, 0], [1.05, 0, 0], [0, 0, 0], [0, 0, 0]]
    assert E.edge_edge_ccd(shifted0, shifted1, 0.04) is None
    assert E.edge_edge_ccd(shifted0, shifted1, 0.06)[0] == pytest.approx(0.5)


def test_parallel_edges_crossing_and_missing():
    thickness = 1e-3
    # Edge a along x at z = 1 moves to z = -1 through edge b along x at z = 0: coplanar throughout.
    x0 = np.array([[0.0, 0, 1], [1.0, 0, 1], [0.5, 0, 0], [1.5, 0, 0]])
    x1 = x0 - [[0, 0, 2], [0, 0, 2], [0, 0, 0], [0, 0, 0]]
    toi, (s, t), n, d = E.edge_edge_ccd(x0, x1, thickness)
    assert toi == pytest.approx((1 - thickness) / 2, abs=1e-9)  # first time within thickness
    assert d == pytest.approx(thickness, rel=1e-6)
    assert s == pytest.approx(0.75) and t == pytest.approx(0.25)
    np.testing.assert_allclose(n, [0, 0, 1], atol=1e-9)
    # Same motion 2 mm to the side: never within 1 mm.
    side = np.array([[0, 2e-3, 0], [0, 2e-3, 0], [0, 0, 0], [0, 0, 0]])
    assert E.edge_edge_ccd(x0 + side, x1 + side, thickness) is None
    assert E.edge_edge_ccd(x0 + side, x1 + side, 3e-3) is not None
    # Fast parallel crossing (the gap closes 20 m per step): conservative advancement still stops.
    r = E.edge_edge_ccd(x0 * [1, 1, 10], x1 * [1, 1, 10], thickness)
    assert r is not None and r[0] == pytest.approx((10 - thickness) / 20, abs=1e-9)


def test_continuous_detection_pass_finds_a_sheet_falling_through_a_collider(rng):
    Xc, Tc = grid_mesh(6, size=1.4)
    Xc = Xc - [0.2, 0.2, 0.0]
    Xs, Ts = grid_mesh(5, size=0.8)
    Xs = Xs + [0.1, 0.13, 0.0]
    z0, z1 = 0.1, -0.3
    xs0, xs1 = Xs + [0, 0, z0], Xs + [0, 0, z1] + 0.01 * rng.standard_normal(Xs.shape) * [1, 1, 0]
    thickness = 1e-3
    ps, pc = E.MeshPrimitives(Ts), E.MeshPrimitives(Tc)
    S, C = E.KDopBvh(xs0, Ts), E.KDopBvh(Xc, Tc)
    S.refit(xs0, xs1, margin_m=thickness / 2)
    C.refit(Xc, Xc, margin_m=thickness / 2)
    est = E.WorkEstimate()
    outs = [E.detect_contacts(ps, S, xs0, pc, C, Xc, thickness, "continuous", est, vertices_a_end=xs1,
                              vertices_b_end=Xc, threads=th, work_threshold=16) for th in (1, 2, 3)]
    vt = outs[0]["vt"]
    assert set(vt["vertex"]) == set(range(len(Xs)))  # every falling vertex hits the collider
    np.testing.assert_allclose(vt["toi"], z0 / (z0 - z1), atol=1e-12)
    np.testing.assert_allclose(vt["normal"], np.tile([0, 0, 1.0], (len(vt["toi"]), 1)), atol=1e-12)
    assert len(outs[0]["ee"]["toi"]) > 0
    np.testing.assert_allclose(outs[0]["ee"]["toi"], z0 / (z0 - z1), atol=1e-12)
    for o in outs[1:]:
        for kind in ("vt", "tv", "ee"):
            for field in o[kind]:
                np.testing.assert_array_equal(o[kind][field], outs[0][kind][field])
    # Without the swept volumes (static refit at the start) the same pass must find nothing.
    S.refit(xs0, margin_m=thickness / 2)
    out = E.detect_contacts(ps, S, xs0, pc, C, Xc, thickness, "proximity", E.WorkEstimate())
    assert len(out["vt"]["toi"]) == 0
