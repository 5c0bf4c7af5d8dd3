"""The k-DOP overlap test of this build (AVX2 or scalar, broad_phase/kdop.hpp) against the scalar test and numpy.

Exact agreement on random boxes, including the cases a vectorised test could get wrong: separation on a single slab
(each slab in turn, so every lane and the 18-DOP's overlapping last group of four is exercised), touching slabs,
empty volumes, infinities, signed zeros and NaN; and the hierarchy's box queries (what the incremental CCD runs)
against a brute force over the leaves.
"""
import numpy as np
import pytest

from tests.helpers.collision_reference import folded_cloth, kdop_project, leaf_kdops, outward_float_boxes
from muslin import _engine as E

BVH = {18: E.KDopBvh, 26: E.KDopBvh26}


def reference_overlaps(a, b):
    """Closed slabs of the boxes rounded outwards to float32 (as the engine stores them): a pair overlaps
    unless some slab has lo_a > hi_b or lo_b > hi_a (NaN compares false)."""
    a, b = outward_float_boxes(a), outward_float_boxes(b)
    k = a.shape[1] // 2
    with np.errstate(invalid="ignore"):
        separated = (a[:, :k] > b[:, k:]) | (b[:, :k] > a[:, k:])
    return ~separated.any(axis=1)


def random_boxes(rng, n, k):
    """k-DOPs of random triangles in a 0.4 m cube (consistent slabs, as a hierarchy's volumes are)."""
    corners = rng.uniform(0.0, 0.4, (n, 1, 3)) + rng.uniform(-0.15, 0.15, (n, 3, 3))
    proj = kdop_project(corners, k)
    return np.c_[proj.min(axis=1), proj.max(axis=1)]


def test_the_build_names_its_overlap_test():
    assert E.kdop_overlap_kernel in ("avx2", "scalar")


@pytest.mark.parametrize("k", [18, 26])
def test_overlap_test_equals_scalar_and_numpy_on_random_boxes(rng, k):
    a, b = random_boxes(rng, 20000, k), random_boxes(rng, 20000, k)
    test, scalar = E.kdop_overlaps(a, b)
    ref = reference_overlaps(a, b)
    assert 0.05 < ref.mean() < 0.95, "the boxes should mix overlapping and separated pairs"
    np.testing.assert_array_equal(test, ref)
    np.testing.assert_array_equal(scalar, ref)


@pytest.mark.parametrize("k", [18, 26])
def test_overlap_test_equals_scalar_on_single_slab_separation_and_edge_values(rng, k):
    slabs = k // 2
    base_a = np.r_[np.full(slabs, -1.0), np.full(slabs, 1.0)]
    rows_a, rows_b = [], []
    for s in range(slabs):
        # separated by one float32 step and by 1e-6, exactly touching, and just overlapping
        ulp = float(np.nextafter(np.float32(1.0), np.float32(2.0))) - 1.0
        for step in (ulp, 1e-6, 0.0, -1e-6):
            for a_first in (True, False):
                b = base_a.copy()
                if a_first:  # b lies above a on slab s only
                    b[s] = 1.0 + step
                    b[slabs + s] = 3.0
                else:  # b lies below a on slab s only
                    b[s] = -3.0
                    b[slabs + s] = -1.0 - step
                rows_a.append(base_a)
                rows_b.append(b)
    special = [np.inf, -np.inf, np.nan, 0.0, -0.0, 5e-324, 1e-40, 3.5e38]  # + a float32 subnormal, beyond float32
    for _ in range(4000):  # special values sprinkled over random boxes
        a, b = random_boxes(rng, 1, k)[0], random_boxes(rng, 1, k)[0]
        for row in (a, b):
            hits = rng.integers(0, k, rng.integers(0, 3))
            row[hits] = rng.choice(special, len(hits))
        rows_a.append(a)
        rows_b.append(b)
    empty = np.r_[np.full(slabs, np.inf), np.full(slabs, -np.inf)]
    rows_a += [empty, base_a, empty]
    rows_b += [base_a, empty, empty]
    a, b = np.array(rows_a), np.array(rows_b)
    test, scalar = E.kdop_overlaps(a, b)
    ref = reference_overlaps(a, b)
    np.testing.assert_array_equal(scalar, ref)
    np.testing.assert_array_equal(test, ref)
    single = ref[: slabs * 8].reshape(slabs, 4, 2)
    assert not single[:, :2].any() and single[:, 2:].all(), "touching overlaps, any gap separates"
    assert not ref[-3:].any(), "an empty volume overlaps nothing"


def test_overlap_test_rejects_boxes_of_the_wrong_width():
    with pytest.raises(ValueError, match="18 or 26 columns"):
        E.kdop_overlaps(np.zeros((2, 6)), np.zeros((2, 6)))
    with pytest.raises(ValueError, match="same number of rows"):
        E.kdop_overlaps(np.zeros((2, 18)), np.zeros((3, 18)))


@pytest.mark.parametrize("k", [18, 26])
def test_box_queries_equal_brute_force_over_the_leaves(rng, k):
    X, T = folded_cloth(16, rng)
    X1 = X + 0.03 * rng.standard_normal(X.shape)
    bvh = BVH[k](X, T)
    bvh.refit(X, X1, margin_m=0.004)
    lo, hi = leaf_kdops(X, T, k, 0.004, X1)
    np.testing.assert_array_equal(bvh.leaf_volumes(), np.c_[lo, hi])
    boxes = np.r_[np.c_[lo, hi][::7], random_boxes(rng, 200, k)]
    pairs = bvh.overlapping_leaves(boxes)
    boxes = outward_float_boxes(boxes)
    leaves = np.c_[lo, hi]
    ref = [(q, f) for q in range(len(boxes))
           for f in np.flatnonzero(reference_overlaps(np.repeat(boxes[q:q + 1], len(leaves), 0), leaves))]
    assert len(ref) > 1000, "the queries should hit many leaves"
    np.testing.assert_array_equal(pairs, np.array(ref).reshape(-1, 2))
    with pytest.raises(ValueError, match=f"K = {k} columns"):
        bvh.overlapping_leaves(np.zeros((1, k + 2)))
