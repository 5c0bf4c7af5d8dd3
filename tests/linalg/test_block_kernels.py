"""The 3x3-block kernels (linalg/block_kernels.hpp: AVX2 in the default build, scalar elsewhere)
against dense products: the partitioned symmetric Aloc + Aext SpMV in float64 and float32 storage on
random matrices of odd sizes (single rows, parts of one vertex, rows without off-diagonal blocks,
the last block of the array), vectors whose entries span many magnitudes (so a lane that leaked
from a neighbouring vertex would show), and bit-identity for 1, 2 and 3 threads."""
import numpy as np
import pytest

from muslin import _engine


def random_partitioned(rng, n, pairs_per_vertex, parts, isolated=()):
    """A random symmetric 3x3-block matrix on a random graph, (PartitionedMatrix, dense in user order).
    Vertices in `isolated` couple to nothing (rows with the diagonal block only)."""
    linked = [v for v in range(n) if v not in set(isolated)]
    pairs = set()
    if len(linked) >= 2:
        for k in range(len(linked) - 1):  # a path keeps the graph connected for METIS
            pairs.add((linked[k], linked[k + 1]))
        for _ in range(int(pairs_per_vertex * n)):
            i, j = rng.choice(linked, 2, replace=False)
            pairs.add((int(min(i, j)), int(max(i, j))))
    dense = np.zeros((3 * n, 3 * n))
    for i, j in pairs:
        B = rng.normal(size=(3, 3)) * 10.0 ** rng.uniform(-3, 3)
        dense[3 * i:3 * i + 3, 3 * j:3 * j + 3] = B
        dense[3 * j:3 * j + 3, 3 * i:3 * i + 3] = B.T
    for i in range(n):
        D = rng.normal(size=(3, 3))
        dense[3 * i:3 * i + 3, 3 * i:3 * i + 3] = D + D.T
    pairs = sorted(pairs) if pairs else [(0, 0)]
    return _engine.PartitionedMatrix.from_dense(dense, [list(p) for p in pairs], parts), dense


def user_to_solver(A):
    return np.repeat(3 * np.asarray(A.old_of_new), 3) + np.tile([0, 1, 2], A.num_rows)


def wide_range_vector(rng, n):
    """Per-vertex scales from 1e-8 to 1e8, so that any contribution from a neighbouring vertex's
    entry (a SIMD lane beyond the 3-vector) would exceed the rounding tolerance by far."""
    return rng.normal(size=3 * n) * np.repeat(10.0 ** rng.uniform(-8, 8, size=n), 3)


def reference_product(dense_solver, x):
    """y = A x and |A| |x| (the scale of y's rounding error) in float64."""
    return dense_solver @ x, np.abs(dense_solver) @ np.abs(x)


CASES = [  # (vertices, pairs per vertex, parts, isolated vertices)
    (1, 0, 1, ()),
    (2, 1, 1, ()),
    (3, 1, 2, ()),
    (5, 2, 3, (4,)),
    (7, 3, 2, (0, 3)),
    (13, 4, 5, ()),
    (64, 6, 4, (10, 40)),
    (257, 12, 7, ()),
]


@pytest.mark.parametrize("n,pairs_per_vertex,parts,isolated", CASES)
@pytest.mark.parametrize("single_precision", [False, True])
def test_partitioned_spmv_equals_the_dense_product_to_rounding(rng, n, pairs_per_vertex, parts, isolated,
                                                                single_precision):
    A, dense_user = random_partitioned(rng, n, pairs_per_vertex, parts, isolated)
    perm = user_to_solver(A)
    dense = dense_user[np.ix_(perm, perm)]  # solver order
    np.testing.assert_array_equal(A.to_dense(), dense)
    if single_precision:
        dense = dense.astype(np.float32).astype(np.float64)  # the values the float32 kernel reads
    for _ in range(3):
        x = wide_range_vector(rng, n)
        y = A.multiply(x, 1, single_precision)
        expected, scale = reference_product(dense, x)
        # Sums of at most a few dozen products in float64: a few units of 1e-16 relative to |A||x|.
        assert np.all(np.abs(y - expected) <= 1e-14 * scale), np.max(np.abs(y - expected) / (scale + 1e-300))


@pytest.mark.parametrize("single_precision", [False, True])
def test_partitioned_spmv_is_bit_identical_for_1_2_and_3_threads(rng, single_precision):
    A, _ = random_partitioned(rng, 300, 10, 6)
    x = wide_range_vector(rng, 300)
    y1 = A.multiply(x, 1, single_precision)
    for threads in (2, 3):
        np.testing.assert_array_equal(A.multiply(x, threads, single_precision), y1)


def test_float32_spmv_differs_from_float64_only_by_the_blocks_rounding(rng):
    """float32 storage rounds each block entry (relative 6e-8) and nothing else: the vectors and sums
    stay float64 (a float32 accumulation would miss this bound on vectors spanning 16 decades)."""
    A, dense_user = random_partitioned(rng, 120, 8, 4)
    perm = user_to_solver(A)
    dense = dense_user[np.ix_(perm, perm)]
    x = wide_range_vector(rng, 120)
    y32, y64 = A.multiply(x, 2, True), A.multiply(x, 2, False)
    scale = np.abs(dense) @ np.abs(x)
    difference = np.abs(y32 - y64)
    assert np.all(difference <= 6e-8 * scale)
    assert np.any(difference > 1e-14 * scale)  # the float32 copy was really used


def test_the_build_reports_its_block_kernels():
    assert _engine.block_kernels in ("avx2", "scalar")


def spd_partitioned(rng, n, pairs_per_vertex, parts):
    """random_partitioned made SPD by diagonal dominance."""
    A, dense = random_partitioned(rng, n, pairs_per_vertex, parts)
    dense = dense + np.diag(np.abs(dense).sum(axis=1) + 1.0)
    pairs = [list(map(int, p)) for p in {(i, j) for i in range(n) for j in range(i + 1, n)
                                         if np.any(dense[3 * i:3 * i + 3, 3 * j:3 * j + 3])}] or [[0, 0]]
    return _engine.PartitionedMatrix.from_dense(dense, pairs, parts), dense


def ssor_reference(A, dense_solver, r, free, kind, omega):
    """(D~ + U)^-1 D~ (D~ + L)^-1 r by dense solves, per part (partitioned SSOR, Aext dropped) or over
    the whole matrix (global SSOR), on the free rows; block Jacobi: D^-1 r."""
    n = A.num_rows
    groups = [range(*A.part_range(p)[:2]) for p in range(A.num_parts)] if kind != "global_ssor" else [range(n)]
    z = np.zeros(3 * n)
    for rows in groups:
        idx = np.array([3 * i + k for i in rows if free[i] for k in range(3)], dtype=int)
        if idx.size == 0:
            continue
        M = dense_solver[np.ix_(idx, idx)]
        blocks = np.arange(idx.size) // 3
        D = np.where(blocks[:, None] == blocks[None, :], M, 0.0)
        if kind == "block_jacobi":
            z[idx] = np.linalg.solve(D, r[idx])
            continue
        Dt = D / omega
        L = np.where(blocks[:, None] > blocks[None, :], M, 0.0)
        z[idx] = np.linalg.solve(Dt + L.T, Dt @ np.linalg.solve(Dt + L, r[idx]))
    return z


@pytest.mark.parametrize("kind", ["ssor", "global_ssor", "block_jacobi"])
@pytest.mark.parametrize("single_precision", [False, True])
def test_ssor_sweeps_equal_dense_triangular_solves_and_are_symmetric_positive(rng, kind, single_precision):
    """The sweep kernels (backward and forward block solves with the scatter) against dense solves;
    M^-1 symmetric and positive, with pinned (constrained) vertices, for 1, 2 and 3 threads."""
    n = 37
    A, dense_user = spd_partitioned(rng, n, 5, 4)
    perm = user_to_solver(A)
    dense = dense_user[np.ix_(perm, perm)]
    if single_precision:
        dense = dense.astype(np.float32).astype(np.float64)
    free = [True] * n
    for i in rng.choice(n, 4, replace=False):
        free[int(i)] = False
    omega = 1.0 if kind == "block_jacobi" else 1.3
    u, v = rng.normal(size=3 * n), rng.normal(size=3 * n)
    zu = _engine.ssor_apply(A, u, free, kind, omega, single_precision, 1)
    np.testing.assert_allclose(zu, ssor_reference(A, dense, u, free, kind, omega), rtol=1e-10, atol=1e-12 * np.abs(zu).max())
    zv = _engine.ssor_apply(A, v, free, kind, omega, single_precision, 2)
    assert abs(v @ zu - u @ zv) <= 1e-12 * (np.abs(v) @ np.abs(zu))
    assert u @ zu > 0 and v @ zv > 0
    for threads in (2, 3):
        np.testing.assert_array_equal(_engine.ssor_apply(A, u, free, kind, omega, single_precision, threads), zu)
