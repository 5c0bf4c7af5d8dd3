"""Rest neighbours left out of the cloth-cloth proximity tests: a pair of features already within
the contact distance in the rest shape is a neighbour, not a contact, and the response drops it
after the exact test; on a piled ribbon half the proximity contacts were such pairs.  The self pass
now skips them before the test (per triangle pair, a mask of its 15 feature pairs): checked against
the unmasked pass on a crumpled fold, and seen to act in a simulation."""
import numpy as np
import pytest

import muslin
from muslin import _engine as E
from tests.collision.test_curvature_culling import crumpled_fold
from tests.collision.test_self_collision import floor, ribbon
from tests.helpers.collision_reference import grid_mesh

D = 3e-3


def self_pass(X, T, thickness, masks=None):
    bvh, prim = E.KDopBvh(X, T), E.MeshPrimitives(T)
    bvh.refit(X, margin_m=0.5 * thickness)
    out = E.detect_self_contacts(prim, bvh, X, thickness, "proximity", E.WorkEstimate(), threads=2,
                                 work_threshold=16, skipped_pairs=masks)
    vt = set(zip(out["vt"]["vertex"].tolist(), out["vt"]["triangle"].tolist()))
    ee = set(zip(out["ee"]["edge_a"].tolist(), out["ee"]["edge_b"].tolist()))
    return vt, ee, out["stats"]


def masks_of(T, near_vt, near_ee):
    """The triangle pairs (f < g, sharing no vertex) holding a feature pair of near_*, each with the
    bits of all its feature pairs in near_*."""
    prim = E.MeshPrimitives(T)
    tri_edges = np.asarray(prim.triangle_edges)
    faces_of = {}
    for f, t in enumerate(T.tolist()):
        for v in t:
            faces_of.setdefault(v, []).append(f)
    candidates = {tuple(sorted((f, t))) for v, t in near_vt for f in faces_of[v]}
    pairs, masks = [], []
    for f, g in sorted(candidates):
        if set(T[f].tolist()) & set(T[g].tolist()):
            continue
        mask = 0
        for c in range(3):
            mask |= ((int(T[f, c]), g) in near_vt) << c
            mask |= ((int(T[g, c]), f) in near_vt) << (3 + c)
        for i in range(3):
            for j in range(3):
                a, b = sorted((int(tri_edges[f, i]), int(tri_edges[g, j])))
                mask |= ((a, b) in near_ee) << (6 + 3 * i + j)
        pairs.append((f, g))
        masks.append(mask)
    return E.FeaturePairMasks(np.array(pairs, np.int32).reshape(-1, 2), np.array(masks, np.int64), len(T))


def test_masked_feature_pairs_are_exactly_the_ones_left_out(rng):
    X, T = crumpled_fold(rng, n=30, size=0.12)  # 4.1 mm cells, the layers 2.4 mm apart
    T = np.asarray(T, np.int32)
    rest, _ = grid_mesh(30, size=0.12)
    thickness = 1.5 * D
    near_vt, near_ee, _ = self_pass(rest, T, thickness)  # rest neighbours: the 2-ring within 4.5 mm
    assert near_vt and near_ee
    masks = masks_of(T, near_vt, near_ee)
    vt, ee, full = self_pass(X, T, thickness)
    vt_masked, ee_masked, stats = self_pass(X, T, thickness, masks)
    assert vt_masked == vt - near_vt and ee_masked == ee - near_ee
    assert vt - vt_masked and ee - ee_masked, "the fold's layers hold rest neighbours too"
    assert vt_masked and ee_masked, "and contacts between its layers"
    assert stats["skipped_pairs"] > 0
    tests = lambda s: s["vertex_triangle_tests"] + s["edge_edge_tests"]
    assert tests(stats) < tests(full)
    with pytest.raises(ValueError, match="triangles"):
        self_pass(X, T[:-1], thickness, masks)


def test_feature_pair_masks_reject_bad_input():
    with pytest.raises(ValueError, match="f < g"):
        E.FeaturePairMasks(np.array([[3, 1]], np.int32), np.array([1]), 4)
    with pytest.raises(ValueError, match="twice"):
        E.FeaturePairMasks(np.array([[0, 1], [0, 1]], np.int32), np.array([1, 2]), 4)
    with pytest.raises(ValueError, match="15-bit"):
        E.FeaturePairMasks(np.array([[0, 1]], np.int32), np.array([1 << 15]), 4)
    m = E.FeaturePairMasks(np.array([[0, 2], [0, 1]], np.int32), np.array([5, 7]), 4)
    assert (m.find(0, 1), m.find(0, 2), m.find(1, 2), m.find(2, 0)) == (7, 5, 0, 0)


def test_a_piling_ribbon_leaves_its_rest_neighbours_out_and_stays_intersection_free():
    from muslin.intersections import count_intersections
    V, F = ribbon(nx=11, ny=101)  # 5 mm cells: the 2-ring within the proximity reach
    sim = muslin.Simulator(muslin.Cloth(V, F, "cotton"), colliders=[floor()])
    left_out = 0
    for _ in range(16):
        sim.advance_frame()
        left_out += sim.stats()["neighbour_pairs"]
        assert count_intersections(sim.positions(), F)["self"] == 0
    assert left_out > 0
