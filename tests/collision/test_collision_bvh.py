"""k-DOP hierarchy and traversal against brute-force all-pairs overlap of the same leaf volumes."""
import numpy as np
import pytest

from tests.helpers.collision_reference import folded_cloth, grid_mesh, leaf_kdops, overlapping_pairs, self_pairs
from muslin import _engine as E

STRATEGIES = [E.SplitStrategy.leftmost, E.SplitStrategy.randomized, E.SplitStrategy.work_estimate]
BVH = {18: E.KDopBvh, 26: E.KDopBvh26}


def two_meshes(rng):
    Xa, Ta = folded_cloth(14, rng)
    Xb, Tb = grid_mesh(9, size=1.2)
    Xb = Xb + np.array([-0.1, -0.1, 0.0]) + 0.03 * rng.standard_normal(Xb.shape)
    return Xa, Ta, Xb, Tb


@pytest.mark.parametrize("k", [18, 26])
def test_leaf_volumes_match_numpy_static_and_swept(rng, k):
    X, T = folded_cloth(10, rng)
    X1 = X + 0.05 * rng.standard_normal(X.shape)
    bvh = BVH[k](X, T)
    assert bvh.num_nodes == 2 * len(T) - 1
    bvh.refit(X, margin_m=0.01)
    lo, hi = leaf_kdops(X, T, k, 0.01)
    np.testing.assert_array_equal(bvh.leaf_volumes(), np.c_[lo, hi])
    bvh.refit(X, X1, margin_m=0.004)
    lo, hi = leaf_kdops(X, T, k, 0.004, X1)
    np.testing.assert_array_equal(bvh.leaf_volumes(), np.c_[lo, hi])


@pytest.mark.parametrize("k", [18, 26])
def test_two_mesh_candidates_equal_brute_force_static_swept_and_after_refit(rng, k):
    Xa, Ta, Xb, Tb = two_meshes(rng)
    A, B = BVH[k](Xa, Ta), BVH[k](Xb, Tb)
    est = E.WorkEstimate()
    cases = []
    # Static, then swept, then a deformation the tree was not built for (refit only).
    cases.append((Xa, None, Xb, None, 0.01))
    cases.append((Xa, Xa + 0.04 * rng.standard_normal(Xa.shape), Xb, Xb + [0, 0, 0.05], 0.003))
    warped = Xa * [1.1, 0.9, 1.0] + 0.05 * np.sin(4 * Xa[:, [1, 2, 0]])
    cases.append((warped, None, Xb, None, 0.02))
    for xa0, xa1, xb0, xb1, margin in cases:
        A.refit(xa0, xa1, margin_m=margin)
        B.refit(xb0, xb1, margin_m=margin)
        pairs, stats = E.candidate_pairs(A, B, est)
        ref = overlapping_pairs(*leaf_kdops(xa0, Ta, k, margin, xa1), *leaf_kdops(xb0, Tb, k, margin, xb1))
        assert len(ref) > 50, "test scene should produce overlaps"
        np.testing.assert_array_equal(pairs, ref)
        assert stats["leaf_tests"] == len(ref)
        assert stats["cull_work"] == 0 and stats["actual_work"] == stats["bv_tests"] + stats["leaf_tests"]


@pytest.mark.parametrize("k", [18, 26])
def test_self_candidates_equal_brute_force_and_cull_adjacent(rng, k):
    X, T = folded_cloth(16, rng)
    bvh = BVH[k](X, T)
    est = E.WorkEstimate()
    for x1, margin in [(None, 0.01), (X + 0.03 * rng.standard_normal(X.shape), 0.002)]:
        bvh.refit(X, x1, margin_m=margin)
        pairs, stats = E.candidate_pairs_self(bvh, est)
        lo, hi = leaf_kdops(X, T, k, margin, x1)
        ref = self_pairs(lo, hi, T)
        assert len(ref) > 20
        np.testing.assert_array_equal(pairs, ref)
        all_overlaps = overlapping_pairs(lo, hi, lo, hi)
        assert stats["leaf_tests"] + stats["culled_adjacent"] == np.sum(all_overlaps[:, 0] < all_overlaps[:, 1])


def awkward_meshes(rng):
    """Meshes the connected split must not trip on: a soup of separate triangles, a fan of five
    triangles on one edge (non-manifold), two grids side by side and a strip whose median split
    leaves islands."""
    soup = rng.uniform(-0.2, 0.2, (300, 3)), np.arange(300, dtype=np.int32).reshape(100, 3)
    fan_x = np.array([[0, 0, 0], [0, 0, 0.1]] + [[0.1 * np.cos(a), 0.1 * np.sin(a), 0.05] for a in np.linspace(0, 5, 5)])
    fan = fan_x, np.array([[0, 1, 2 + i] for i in range(5)], np.int32)
    Xg, Tg = grid_mesh(12, size=0.2)
    two = np.r_[Xg, Xg + [0.205, 0.0, 0.002]], np.r_[Tg, Tg + len(Xg)].astype(np.int32)
    strip = grid_mesh(40, size=0.4)
    strip = strip[0] * [1.0, 0.05, 1.0], np.asarray(strip[1], np.int32)
    return [soup, fan, two, strip]


def test_hierarchies_of_awkward_meshes_find_every_overlap(rng):
    for X, T in awkward_meshes(rng):
        bvh = E.KDopBvh(X, T)
        assert bvh.num_nodes == 2 * len(T) - 1
        bvh.refit(X, margin_m=0.01)
        pairs, stats = E.candidate_pairs_self(bvh, E.WorkEstimate())
        lo, hi = leaf_kdops(X, T, 18, 0.01)
        np.testing.assert_array_equal(pairs, self_pairs(lo, hi, T))
        other = E.KDopBvh(X + [0.003, 0.0, 0.0], T)
        other.refit(X + [0.003, 0.0, 0.0], margin_m=0.01)
        pairs, _ = E.candidate_pairs(bvh, other, E.WorkEstimate())
        np.testing.assert_array_equal(pairs, overlapping_pairs(lo, hi, *leaf_kdops(X + [0.003, 0.0, 0.0], T, 18, 0.01)))


def test_candidates_are_conservative_for_close_triangles(rng):
    """Any two triangles closer than 2 * margin (sampled points) must be a candidate pair."""
    Xa, Ta, Xb, Tb = two_meshes(rng)
    margin = 0.02
    A, B = E.KDopBvh(Xa, Ta), E.KDopBvh(Xb, Tb)
    A.refit(Xa, margin_m=margin)
    B.refit(Xb, margin_m=margin)
    pairs, _ = E.candidate_pairs(A, B, E.WorkEstimate())
    w = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1 / 3, 1 / 3, 1 / 3], [0.5, 0.5, 0], [0, 0.5, 0.5], [0.5, 0, 0.5]])
    Pa = np.einsum("sk,fkd->fsd", w, Xa[Ta])
    Pb = np.einsum("sk,fkd->fsd", w, Xb[Tb])
    d = np.linalg.norm(Pa[:, None, :, None, :] - Pb[None, :, None, :, :], axis=-1).min(axis=(2, 3))
    close = {tuple(p) for p in np.argwhere(d <= 2 * margin)}
    assert close and close <= {tuple(p) for p in pairs}


@pytest.mark.parametrize("self_test", [False, True])
def test_every_strategy_and_thread_count_gives_identical_results(rng, self_test):
    Xa, Ta, Xb, Tb = two_meshes(rng)
    A, B = E.KDopBvh(Xa, Ta), E.KDopBvh(Xb, Tb)
    A.refit(Xa, margin_m=0.01)
    B.refit(Xb, margin_m=0.01)
    reference = None
    for strategy in STRATEGIES:
        for threads in (1, 2, 3):
            est = E.WorkEstimate()
            for seed in (0, 7):
                # Two passes: the second one splits by the first one's work estimate.
                for _ in range(2):
                    if self_test:
                        pairs, stats = E.candidate_pairs_self(A, est, strategy=strategy, threads=threads, seed=seed,
                                                              work_threshold=64)
                    else:
                        pairs, stats = E.candidate_pairs(A, B, est, strategy=strategy, threads=threads, seed=seed,
                                                         work_threshold=64)
                    counts = (stats["bv_tests"], stats["leaf_tests"], stats["culled_adjacent"], stats["actual_work"])
                    if reference is None:
                        reference = (pairs, counts)
                    np.testing.assert_array_equal(pairs, reference[0])
                    assert counts == reference[1]
                    if threads > 1:
                        assert stats["tasks"] > 0


def test_work_estimate_is_exact_for_an_unchanged_scene_and_tracks_motion(rng):
    X, T = folded_cloth(24, rng)
    bvh = E.KDopBvh(X, T)
    est = E.WorkEstimate()
    bvh.refit(X, margin_m=0.01)
    _, first = E.candidate_pairs_self(bvh, est, threads=2, work_threshold=128)
    assert first["estimated_work"] == 0 and est.total == first["actual_work"] and est.size > 0
    # The root pair's recorded work is the whole pass: back-propagation reached the top.
    assert est.lookup(0, 0) == first["actual_work"]
    _, same = E.candidate_pairs_self(bvh, est, threads=2, work_threshold=128)
    assert same["estimated_work"] == first["actual_work"]
    assert same["estimate_error"] == 0.0 and same["node_estimate_error"] == 0.0
    errors = []
    for step in range(1, 4):
        Xs = X + 0.004 * step * np.sin(9 * X[:, [1, 0, 2]])
        bvh.refit(Xs, margin_m=0.01)
        prev = est.total
        _, s = E.candidate_pairs_self(bvh, est, threads=2, work_threshold=128)
        assert s["estimated_work"] == prev
        assert s["estimate_error"] == pytest.approx((prev - s["actual_work"]) / s["actual_work"])
        errors.append(s["node_estimate_error"])
    assert all(0.0 < e < 0.5 for e in errors), errors  # coherent motion: small but non-zero error (Fig. 2)


def test_work_estimate_lookup_finds_every_recorded_pair_and_nothing_else(rng):
    # The lookups are hashed: a pair the pass recorded gives its work, any other pair 0.
    X, T = folded_cloth(24, rng)
    bvh = E.KDopBvh(X, T)
    est = E.WorkEstimate()
    assert est.lookup(0, 0) == 0  # empty
    bvh.refit(X, margin_m=0.01)
    E.candidate_pairs_self(bvh, est, threads=1, work_threshold=16)
    n = bvh.num_nodes
    found = {(a, b): est.lookup(a, b) for a in range(n) for b in range(a, n) if est.lookup(a, b) != 0}
    assert len(found) == est.size > 100
    assert all(w > 0 for w in found.values())
    assert est.lookup(0, 0) == est.total == max(found.values())
    assert est.lookup(n, n) == 0 and est.lookup(-1, 0) == 0


def test_bad_input_raises_with_a_fix(rng):
    X, T = grid_mesh(4)
    with pytest.raises(ValueError, match="vertices"):
        E.KDopBvh(X, T + 100)
    bvh = E.KDopBvh(X, T)
    with pytest.raises(ValueError, match="build a new KDopBvh"):
        bvh.refit(X[:-1])
    with pytest.raises(ValueError, match="threads"):
        E.candidate_pairs_self(bvh, E.WorkEstimate(), threads=0)
