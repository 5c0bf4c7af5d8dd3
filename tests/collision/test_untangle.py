"""Untangling (issue 15 item 2): a cloth that starts intersecting a collider or itself is moved until
the exact checker (muslin.intersections) finds no intersecting pair, and then stays clean under the
ordinary simulation.  References: the exact checker, the winding number, brute-force pair lists and
finite differences of the contour length."""
import numpy as np
import pytest

import muslin
from muslin import _engine
from muslin.intersections import (brute_force_pairs, intersecting_pairs_between, intersecting_triangle_pairs,
                                  winding_numbers)
from muslin.scenes import grid_sheet
from tests.helpers.tangled_meshes import bumpy_sheet_pair, sheet_in_sphere, strip_folded_through_itself


def edge_strain(V0, V1, F):
    E = np.unique(np.sort(np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1), axis=0)
    rest = np.linalg.norm(V0[E[:, 0]] - V0[E[:, 1]], axis=1)
    now = np.linalg.norm(V1[E[:, 0]] - V1[E[:, 1]], axis=1)
    return np.abs(now / rest - 1.0).max()


# --- the untangling outcomes ----------------------------------------------------------------------

def test_sheet_inside_sphere_ends_clean_and_outside():
    V, F, SV, SF = sheet_in_sphere(depth_m=0.005)
    assert len(intersecting_pairs_between(V, F, SV, SF)) > 0
    assert (winding_numbers(V, SV, SF) > 0.5).sum() > 0
    r = muslin.untangle(V, F, colliders=[(SV, SF)], gap_m=1e-3)
    assert r.converged and r.pairs_after == 0 and r.collider_pairs_before > 0
    assert len(intersecting_pairs_between(r.vertices, F, SV, SF)) == 0
    assert len(intersecting_triangle_pairs(r.vertices, F)) == 0
    assert (winding_numbers(r.vertices, SV, SF) < 0.5).all()
    # Only the sunk disc moved, by about the depth (plus the gap), not the whole sheet.
    assert r.max_displacement_m < 0.005 + 0.003
    moved = np.linalg.norm(r.vertices - V, axis=1) > 0
    assert moved.sum() < 0.25 * len(V)


def test_strip_folded_through_itself_ends_without_self_intersections():
    V, F = strip_folded_through_itself()
    before = intersecting_triangle_pairs(V, F)
    assert len(before) > 0
    r = muslin.untangle(V, F)
    assert r.converged and r.self_pairs_before == len(before)
    assert len(intersecting_triangle_pairs(r.vertices, F)) == 0
    assert r.max_displacement_m < 0.05
    assert edge_strain(V, r.vertices, F) < 1.0


def test_interlocked_triangles_are_pulled_apart():
    # Each triangle's edge pierces the other: cutting one edge separates nothing, so the contour is
    # shrunk along its length gradient instead.
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0.2, 0.2, -0.3], [0.2, 0.2, 0.3], [0.8, -0.6, 0.05]], float)
    F = np.array([[0, 1, 2], [3, 4, 5]], np.int32)
    assert len(intersecting_triangle_pairs(V, F)) == 1
    r = muslin.untangle(V, F)
    assert r.converged and r.iterations >= 1
    assert len(intersecting_triangle_pairs(r.vertices, F)) == 0


def test_sheet_poking_through_another_from_the_side_ends_clean():
    # A vertical sheet through a horizontal one, the contour ending on the horizontal one's border.
    A, FA = grid_sheet(0.3, 0.3, 4, 4, plane="xy")
    B, FB = grid_sheet(0.3, 0.3, 7, 7, origin=(0.05, 0.15, -0.137), plane="xz")
    V, F = np.vstack([A, B]), np.vstack([FA, FB + len(A)])
    assert len(intersecting_triangle_pairs(V, F)) > 0
    r = muslin.untangle(V, F)
    assert r.converged and len(intersecting_triangle_pairs(r.vertices, F)) == 0


@pytest.mark.parametrize("amplitude, seed", [(0.004, 2), (0.008, 4)])
def test_overlapping_bumpy_sheets_end_clean(amplitude, seed):
    # Loops and border-to-border contours between two nearly coincident sheets (these two take 5
    # and 4 passes).  Known failure, not tested: amplitude 0.008 with seed 1 (docs/untangle.md).
    V, F = bumpy_sheet_pair(amplitude_m=amplitude, seed=seed)
    assert len(intersecting_triangle_pairs(V, F)) > 100
    r = muslin.untangle(V, F)
    assert r.converged and len(intersecting_triangle_pairs(r.vertices, F)) == 0
    assert edge_strain(V, r.vertices, F) < 0.2


def test_clean_input_is_returned_unchanged():
    V, F, SV, SF = sheet_in_sphere(depth_m=-0.01)  # 1 cm above the sphere
    r = muslin.untangle(V, F, colliders=[(SV, SF)])
    assert r.pairs_before == 0 and r.iterations == 0 and r.converged
    assert r.vertices is V or np.array_equal(r.vertices.view(np.uint64), V.view(np.uint64))
    assert r.max_displacement_m == 0.0


def test_pinned_vertices_do_not_move():
    V, F, SV, SF = sheet_in_sphere(depth_m=0.005)
    centre = int(np.argmin(np.linalg.norm(V[:, :2], axis=1)))
    r = muslin.untangle(V, F, colliders=[(SV, SF)], pinned=[0, 5], raise_on_failure=False)
    assert np.array_equal(r.vertices[[0, 5]], V[[0, 5]])
    assert not np.array_equal(r.vertices[centre], V[centre])


def test_threads_give_bit_identical_results():
    V, F = strip_folded_through_itself()
    a = muslin.untangle(V, F, threads=1)
    b = muslin.untangle(V, F, threads=2)
    assert np.array_equal(a.vertices.view(np.uint64), b.vertices.view(np.uint64))
    assert a.iterations == b.iterations


def test_failure_names_the_remaining_pairs():
    V, F = strip_folded_through_itself()
    with pytest.raises(muslin.UntangleError) as info:
        muslin.untangle(V, F, max_iterations=0)
    assert isinstance(info.value, muslin.SimulationError)
    assert "cloth triangle" in str(info.value) and "max_iterations" in str(info.value)
    assert len(info.value.remaining_pairs) == len(intersecting_triangle_pairs(V, F))


# --- the pieces -----------------------------------------------------------------------------------

def test_engine_pairs_match_brute_force():
    rng = np.random.default_rng(7)
    V, F = strip_folded_through_itself(spacing_m=0.02, across=5)
    V = V + 1e-3 * rng.normal(size=V.shape)
    mine = _engine.untangle_find_pairs(V, F, [], True, 1)
    assert np.array_equal(mine[:, :2], brute_force_pairs(V, F)) and (mine[:, 2] == -1).all()
    SV, SF = sheet_in_sphere()[2:]
    S, SFs = sheet_in_sphere(depth_m=0.02, n=9)[:2]
    mine = _engine.untangle_find_pairs(S, SFs, [(SV, SF)], False, 2)
    ref = brute_force_pairs(S, SFs, SV, SF)
    assert len(ref) > 0 and np.array_equal(mine[:, :2], ref) and (mine[:, 2] == 0).all()


def test_triangle_crossings_are_the_segment_ends():
    t0 = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    t1 = np.array([[0.2, 0.2, -0.5], [0.2, 0.2, 0.5], [0.9, -0.4, 0.1]])
    hits = _engine.triangle_crossings(t0, t1)
    assert len(hits) == 2
    for side, edge, point in hits:
        tri = (t0, t1)[side]
        p, q = tri[edge], tri[(edge + 1) % 3]
        other = (t1, t0)[side]
        n = np.cross(other[1] - other[0], other[2] - other[0])
        assert abs(np.dot(point - other[0], n)) < 1e-12  # on the other triangle's plane
        assert np.linalg.norm(np.cross(point - p, q - p)) < 1e-12  # on the edge


def test_contour_segment_gradient_matches_finite_differences():
    rng = np.random.default_rng(3)
    checked = 0
    while checked < 20:
        t0, t1 = rng.normal(size=(3, 3)), rng.normal(size=(3, 3))
        got = _engine.contour_segment_gradient(t0, t1)
        if got is None:
            continue
        length, grad = got
        X = np.vstack([t0, t1])
        eps = 1e-6
        fd = np.zeros_like(X)
        ok = True
        for k in range(X.size):
            Xp, Xm = X.copy(), X.copy()
            Xp.flat[k] += eps
            Xm.flat[k] -= eps
            lp, lm = _engine.contour_segment_gradient(Xp[:3], Xp[3:]), _engine.contour_segment_gradient(Xm[:3], Xm[3:])
            if lp is None or lm is None:  # the perturbation changed which edges cross: not smooth here
                ok = False
                break
            fd.flat[k] = (lp[0] - lm[0]) / (2 * eps)
        if not ok:
            continue
        assert np.allclose(grad, fd, rtol=1e-5, atol=1e-6 * max(1.0, np.abs(fd).max()))
        checked += 1


def test_bad_input_raises_value_error():
    V, F = strip_folded_through_itself(spacing_m=0.02, across=3)
    with pytest.raises(ValueError, match="shape"):
        muslin.untangle(V[:, :2], F)
    with pytest.raises(ValueError, match="out of range"):
        muslin.untangle(V, F + len(V))
    with pytest.raises(ValueError, match="non-finite"):
        muslin.untangle(np.where(np.arange(len(V))[:, None] == 3, np.nan, V), F)
    with pytest.raises(ValueError, match="repeats a vertex"):
        muslin.untangle(V, np.vstack([F, [[0, 0, 1]]]))
    with pytest.raises(ValueError, match="gap_m"):
        muslin.untangle(V, F, gap_m=-1.0)
    with pytest.raises(ValueError, match="max_iterations"):
        muslin.untangle(V, F, max_iterations=-1)
    with pytest.raises(ValueError, match="pinned"):
        muslin.untangle(V, F, pinned=[len(V)])
    with pytest.raises(TypeError, match="colliders"):
        muslin.untangle(V, F, colliders=[3])
    with pytest.raises(ValueError, match="colliders\\[0\\] triangles"):
        muslin.untangle(V, F, colliders=[(V, F + 1)])


# --- hand-over to the simulation ------------------------------------------------------------------

def test_simulation_after_untangling_stays_clean():
    V, F, SV, SF = sheet_in_sphere(depth_m=0.005, n=17)
    r = muslin.untangle(V, F, colliders=[(SV, SF)])
    assert r.converged
    sim = muslin.Simulator(muslin.Cloth(r.vertices, F, "cotton", rest_vertices=V),
                           colliders=[muslin.Collider(SV, SF)], quality="draft")
    for frame in range(4):
        sim.advance_frame()
        X = sim.positions()
        assert len(intersecting_pairs_between(X, F, SV, SF)) == 0, frame
        assert len(intersecting_triangle_pairs(X, F)) == 0, frame
        assert (winding_numbers(X, SV, SF) < 0.5).all(), frame


def test_simulation_after_self_untangling_stays_clean():
    V, F = strip_folded_through_itself(spacing_m=0.02, across=6)
    r = muslin.untangle(V, F)
    assert r.converged
    sim = muslin.Simulator(muslin.Cloth(r.vertices, F, "cotton", rest_vertices=V), gravity=(0, 0, 0),
                           quality="draft")
    for frame in range(4):
        sim.advance_frame()
        assert len(intersecting_triangle_pairs(sim.positions(), F)) == 0, frame


def test_scene_of_two_cloths_and_a_sphere_untangles_and_simulates_clean():
    # Cloth A sunk into the sphere; cloth B a smaller sheet tilted through A above the sphere.
    A, FA, SV, SF = sheet_in_sphere(depth_m=0.005, n=15)
    B, FB = grid_sheet(0.12, 0.12, 7, 7, origin=(-0.06, -0.06, 0.0), plane="xy")
    tilt = np.radians(20)
    B = B @ np.array([[1, 0, 0], [0, np.cos(tilt), np.sin(tilt)], [0, -np.sin(tilt), np.cos(tilt)]]).T
    B[:, 2] += 0.255
    cloths = [muslin.Cloth(A, FA, "cotton", name="a"), muslin.Cloth(B, FB, "silk", pinned=[0], name="b")]
    assert len(intersecting_pairs_between(A, FA, B, FB)) > 0
    starts, r = muslin.untangle_scene(cloths, [muslin.Collider(SV, SF)])
    assert r.converged and r.collider_pairs_before > 0 and r.self_pairs_before > 0
    assert np.array_equal(starts[1][0], B[0])  # pinned
    sim = muslin.Simulator([muslin.Cloth(s, c.triangles, c.material, pinned=c.pinned, rest_vertices=c.vertices)
                            for s, c in zip(starts, cloths)], colliders=[muslin.Collider(SV, SF)], quality="draft")
    for frame in range(3):
        X = [sim.positions(0), sim.positions(1)]
        assert len(intersecting_pairs_between(X[0], FA, X[1], FB)) == 0, frame
        assert len(intersecting_pairs_between(X[0], FA, SV, SF)) == 0, frame
        assert len(intersecting_pairs_between(X[1], FB, SV, SF)) == 0, frame
        assert all(len(intersecting_triangle_pairs(x, f)) == 0 for x, f in zip(X, (FA, FB))), frame
        sim.advance_frame()
