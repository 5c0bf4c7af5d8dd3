"""The partitioned solver (paper sec. 4): decomposition invariants, the partitioned symmetric SpMV,
every preconditioner against Eigen's direct solver, float32 storage, thread-count independence."""
import numpy as np
import pytest

import muslin
from muslin import _engine
from tests.helpers.simhelpers import deformed, make_sim, small_sheet

PRECONDITIONERS = ["block_jacobi", "ssor", "global_ssor"]


def system_of(rng, n=12, pinned=None, partitions=4, material="cotton"):
    V, T = small_sheet(n)
    sim = make_sim(V, T, material, pinned=pinned, partitions=partitions)
    x = deformed(V, rng, 0.01)
    sim._engine.overwrite_positions_velocities_for_tests(x, 0.1 * rng.normal(size=x.shape))
    A, b, free = sim._engine.system()
    return sim, A, b, free


def random_block_matrix(rng, n=60, extra_pairs=120, parts=5):
    """A random sparse SPD 3x3-block matrix on a random graph (a ring plus random chords)."""
    pairs = [(i, (i + 1) % n) for i in range(n)]
    pairs += [tuple(rng.choice(n, 2, replace=False)) for _ in range(extra_pairs)]
    dense = np.zeros((3 * n, 3 * n))
    for i, j in pairs:
        B = rng.normal(size=(3, 3))
        dense[3 * i:3 * i + 3, 3 * j:3 * j + 3] += B
        dense[3 * j:3 * j + 3, 3 * i:3 * i + 3] += B.T
    dense += np.diag(np.abs(dense).sum(axis=1) + 1.0)  # diagonally dominant: SPD
    return _engine.PartitionedMatrix.from_dense(dense, [list(map(int, p)) for p in pairs], parts), dense


def to_user_order(A, dense_solver_order):
    perm = np.repeat(3 * np.asarray(A.old_of_new), 3) + np.tile([0, 1, 2], A.num_rows)
    out = np.empty_like(dense_solver_order)
    out[np.ix_(perm, perm)] = dense_solver_order
    return out


def test_partition_invariants(rng):
    sim, A, _, _ = system_of(rng, 20, partitions=6)
    assert A.num_parts == 6 == sim.num_partitions
    assert sorted(A.old_of_new) == list(range(A.num_rows))  # each vertex in exactly one part
    covered = 0
    for p in range(A.num_parts):
        begin, end, interior = A.part_range(p)
        assert begin == covered and end > begin and 0 < interior < end - begin
        covered = end
        for i in range(begin, end):
            loc, ext = A.blocks_of_row(i)
            assert loc[0] == i and all(begin <= j < end for j in loc) and loc[1:] == sorted(loc[1:])
            assert all(j >= i for j in loc)  # upper triangle
            assert all(not (begin <= j < end) for j in ext)
            if i < begin + interior:
                assert ext == []  # interior: no external neighbour, no Aext row
            else:
                assert ext  # interface: couples to another part
    assert covered == A.num_rows


@pytest.mark.parametrize("threads", [1, 2, 3])
def test_partitioned_spmv_equals_dense_product_on_random_matrices(rng, threads):
    A, dense = random_block_matrix(rng)
    np.testing.assert_allclose(to_user_order(A, A.to_dense()), dense, atol=0)
    x = rng.normal(size=3 * A.num_rows)
    np.testing.assert_allclose(A.multiply(x, threads), A.to_dense() @ x, rtol=1e-12, atol=1e-12)


def test_cloth_system_is_symmetric_positive_definite_and_spmv_matches(rng):
    _, A, _, _ = system_of(rng, 7, partitions=3)
    D = A.to_dense()
    np.testing.assert_allclose(D, D.T, atol=0)
    assert np.linalg.eigvalsh(D).min() > 0
    x = rng.normal(size=3 * A.num_rows)
    np.testing.assert_allclose(A.multiply(x, 2), D @ x, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("precision", ["float64", "float32"])
@pytest.mark.parametrize("preconditioner", PRECONDITIONERS)
def test_every_preconditioner_reaches_the_direct_solution(rng, preconditioner, precision):
    n = 14
    pinned = [0, n - 1, n * n - 1]
    sim, A, b, free = system_of(rng, n, pinned=pinned)
    x0 = np.zeros_like(b)
    for i in np.flatnonzero(~np.array(free)):  # prescribed velocity changes on pinned vertices
        x0[3 * i:3 * i + 3] = rng.normal(size=3)
    reference = _engine.solve_direct(A, b, x0, free)
    x, iterations, residual, converged = _engine.pcg(A, b, x0.copy(), free, preconditioner,
                                                     single_precision=precision == "float32", tolerance=1e-12)
    assert converged and iterations > 1 and residual <= 1e-12
    for i in np.flatnonzero(~np.array(free)):
        np.testing.assert_array_equal(x[3 * i:3 * i + 3], x0[3 * i:3 * i + 3])
    error = np.linalg.norm(x - reference) / np.linalg.norm(reference)
    if precision == "float64":
        assert error <= 1e-6
    else:
        # float32 storage perturbs each entry by <= 2^-24 relative: |dx|/|x| <~ cond(A) * 2^-24.
        D = A.to_dense()
        mask = np.repeat(free, 3)
        eig = np.linalg.eigvalsh(D[np.ix_(mask, mask)])
        assert error <= 4 * (eig.max() / eig.min()) * 2.0 ** -24
        assert error <= 1e-4


def test_ssor_needs_fewer_iterations_than_block_jacobi(rng):
    _, A, b, free = system_of(rng, 24, partitions=4)
    iterations = {p: _engine.pcg(A, b, np.zeros_like(b), free, p, tolerance=1e-8)[1] for p in PRECONDITIONERS}
    assert iterations["global_ssor"] <= iterations["ssor"] < iterations["block_jacobi"]


@pytest.mark.parametrize("preconditioner", PRECONDITIONERS)
def test_pcg_is_bit_identical_for_any_thread_count(rng, preconditioner):
    _, A, b, free = system_of(rng, 24, partitions=5)
    runs = [_engine.pcg(A, b, np.zeros_like(b), free, preconditioner, tolerance=1e-9, threads=t) for t in (1, 2, 3)]
    for x, iterations, residual, _ in runs[1:]:
        np.testing.assert_array_equal(x, runs[0][0])
        assert iterations == runs[0][1] and residual == runs[0][2]


def test_pcg_reports_non_convergence_as_status(rng):
    _, A, b, free = system_of(rng, 12)
    _, iterations, residual, converged = _engine.pcg(A, b, np.zeros_like(b), free, "block_jacobi",
                                                     tolerance=1e-14, max_iterations=3)
    assert not converged and iterations == 3 and residual > 1e-14


@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_single_and_double_precision_simulations_agree(precision):
    V, T = small_sheet(15, size=0.5)
    runs = {}
    for p in ("float32", "float64"):
        sim = make_sim(V, T, "cotton", pinned=[0, 14], precision=p, cg_tolerance=1e-7)
        for _ in range(3):
            sim.advance_frame()
        runs[p] = sim.positions().copy()
    drop = np.abs(runs["float64"] - V).max()
    assert np.abs(runs["float32"] - runs["float64"]).max() <= 1e-4 * drop


def test_partition_count_is_a_setting_independent_of_threads():
    V, T = small_sheet(80, size=1.0)
    assert make_sim(V, T).num_partitions == 6  # 6400 vertices / 1024
    assert make_sim(V, T, partitions=3, threads=2).num_partitions == 3
    assert make_sim(V, T, partitions=1).num_partitions == 1  # METIS is not called for one part
    with pytest.raises(ValueError, match="partitions"):
        make_sim(V, T, partitions=-1)
    with pytest.raises(ValueError, match="preconditioner"):
        make_sim(V, T, preconditioner="ilu")
    with pytest.raises(ValueError, match="precision"):
        make_sim(V, T, precision="half")
    with pytest.raises(ValueError, match="ssor_omega"):
        make_sim(V, T, ssor_omega=2.0)


def random_spd_block(rng, condition):
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return Q @ np.diag([1.0, condition ** 0.5, condition]) @ Q.T


@pytest.mark.parametrize("scale", [1e-20, 1e-12, 1e-4, 1.0, 1e8, 1e20])
def test_diagonal_block_inverse_is_exact_at_any_scale(rng, scale):
    """A healthy block inverts to rounding whatever its magnitude; Eigen's absolute 1e-12
    determinant check used to swap small blocks (light fabric, small dt) for the identity."""
    for condition in (1.0, 1e3, 1e6):
        block = scale * random_spd_block(rng, condition)
        inverse = _engine.invert_spd_block(block)
        exact = np.linalg.inv(block)
        np.testing.assert_allclose(inverse, exact, rtol=0, atol=1e-13 * condition * np.abs(exact).max())


def test_indefinite_or_singular_block_is_rejected(rng):
    block = random_spd_block(rng, 10.0)
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    for bad in (Q @ np.diag([1.0, 2.0, -1e-3]) @ Q.T, Q @ np.diag([1.0, 2.0, 0.0]) @ Q.T, -block,
                np.full((3, 3), np.nan)):
        with pytest.raises(ValueError, match="not symmetric positive definite"):
            _engine.invert_spd_block(bad)


def test_pcg_with_a_non_spd_diagonal_block_raises_naming_the_row(rng):
    A, dense = random_block_matrix(rng, n=20, extra_pairs=30, parts=3)
    dense[0:3, 0:3] = -np.eye(3)
    pairs = [[int(i), int(j)] for i in range(20) for j in range(i + 1, 20)
             if np.abs(dense[3 * i:3 * i + 3, 3 * j:3 * j + 3]).max() > 0]
    A = _engine.PartitionedMatrix.from_dense(dense, pairs, 3)
    b = rng.normal(size=60)
    with pytest.raises(ValueError, match="solver row"):
        _engine.pcg(A, b, np.zeros_like(b), [True] * 20, "ssor")


@pytest.mark.parametrize("preconditioner", PRECONDITIONERS)
@pytest.mark.parametrize("precision", ["float64", "float32"])
def test_converged_means_the_true_residual_meets_the_tolerance(rng, preconditioner, precision):
    """Rows scaled over 16 orders of magnitude (D A D stays SPD): the preconditioned norm and the
    true residual disagree widely, and 'converged' must still mean the true residual."""
    A0, dense = random_block_matrix(rng, n=40, extra_pairs=80, parts=4)
    s = np.repeat(10.0 ** rng.uniform(-8, 0, size=40), 3)
    scaled = dense * s[:, None] * s[None, :]
    pairs = [[int(i), int(j)] for i in range(40) for j in range(i + 1, 40)
             if np.abs(dense[3 * i:3 * i + 3, 3 * j:3 * j + 3]).max() > 0]
    A = _engine.PartitionedMatrix.from_dense(scaled, pairs, 4)
    D = A.to_dense()
    b = D @ rng.normal(size=120)
    tolerance = 1e-6
    x, iterations, residual, converged = _engine.pcg(A, b, np.zeros_like(b), [True] * 40, preconditioner,
                                                     single_precision=precision == "float32",
                                                     tolerance=tolerance, max_iterations=5000)
    stored = D.astype(np.float32).astype(np.float64) if precision == "float32" else D
    true_residual = np.linalg.norm(b - stored @ x) / np.linalg.norm(b)
    assert residual == pytest.approx(true_residual, rel=1e-6, abs=1e-12)
    assert converged and true_residual <= tolerance
