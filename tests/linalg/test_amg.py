"""The smoothed-aggregation AMG preconditioner (linalg only), against independent references: the
dense V-cycle operator (symmetry, positivity), Eigen's direct solve, numpy's Galerkin product and
prolongator smoothing, the rigid modes, and partitioned SSOR's growth under refinement."""
import numpy as np
import pytest

import muslin
from muslin import _engine
from muslin.scenes import grid_sheet
from tests.helpers.simhelpers import deformed, make_sim, small_sheet


def random_system(rng, n=12, pinned=None, partitions=4):
    """A deformed small sheet's step system (solver order) and its positions (user order)."""
    V, T = small_sheet(n)
    sim = make_sim(V, T, "cotton", pinned=pinned, partitions=partitions)
    x = deformed(V, rng, 0.01)
    sim._engine.overwrite_positions_velocities_for_tests(x, 0.1 * rng.normal(size=x.shape))
    A, b, free = sim._engine.system()
    return A, b, np.array(free), x


_SHEETS = {}


def pinned_sheet_system(n, dt=1.0 / 240.0, steps=8):
    """A 1 m cotton sheet pinned at two corners after `steps` substeps (deformed), solver order."""
    key = (n, dt, steps)
    if key not in _SHEETS:
        V, T = grid_sheet(1.0, 1.0, n, n, plane="xy")
        sim = muslin.Simulator(muslin.Cloth(V, T, "cotton", pinned=[0, n - 1]), dt=dt, substeps=1)
        for _ in range(steps):
            sim.step()
        A, b, free = sim._engine.system()
        _SHEETS[key] = (A, b, np.array(free), sim.positions())
    return _SHEETS[key]


def solver_positions(A, x_user):
    return np.asarray(x_user)[np.asarray(A.old_of_new)]


def dense_preconditioner(M, N):
    return np.column_stack([M.apply(e) for e in np.eye(N)])


def rigid_modes(positions):
    """Three translations and three rotations about the origin, (3n x 6)."""
    n = len(positions)
    B = np.zeros((3 * n, 6))
    for k in range(3):
        B[k::3, k] = 1.0
        e = np.zeros(3)
        e[k] = 1.0
        B[:, 3 + k] = np.cross(e, positions).ravel()
    return B


SMOOTHERS = [("gauss_seidel", 1), ("chebyshev", 2), ("chebyshev", 3)]


@pytest.mark.parametrize("single_precision", [False, True])
@pytest.mark.parametrize("sweeps", [1, 2])
@pytest.mark.parametrize("smoother,degree", SMOOTHERS)
def test_vcycle_is_symmetric_and_positive_definite(rng, single_precision, sweeps, smoother, degree):
    A, _, free, x = random_system(rng, 12, pinned=[0, 11, 70])
    # coarse_dofs small forces a three-level hierarchy on this small matrix
    M = _engine.AmgPreconditioner(A, free, x, single_precision=single_precision, coarse_dofs=40, sweeps=sweeps,
                                  smoother=smoother, chebyshev_degree=degree)
    assert M.num_levels >= 3
    N = 3 * A.num_rows
    Minv = dense_preconditioner(M, N)
    scale = np.abs(Minv).max()
    np.testing.assert_allclose(Minv, Minv.T, rtol=0, atol=1e-12 * scale)
    mask = np.repeat(free, 3)
    assert np.all(Minv[~mask] == 0) and np.all(Minv[:, ~mask] == 0)  # z = S M^-1 S r
    assert np.linalg.eigvalsh(0.5 * (Minv + Minv.T)[np.ix_(mask, mask)]).min() > 0
    for _ in range(5):  # u^T M^-1 v = v^T M^-1 u and r^T M^-1 r > 0 on random vectors, through apply()
        u, v = rng.normal(size=N), rng.normal(size=N)
        uMv, vMu = u @ M.apply(v), v @ M.apply(u)
        assert abs(uMv - vMu) <= 1e-12 * np.linalg.norm(u) * np.linalg.norm(M.apply(v))
        assert u @ M.apply(u) > 0


def test_w_cycle_is_symmetric_positive_definite_and_thread_count_independent(rng):
    A, b, free, x = random_system(rng, 18, pinned=[0, 17, 70], partitions=3)
    M = _engine.AmgPreconditioner(A, free, x, coarse_dofs=12, cycle_index=2)
    assert M.num_levels >= 4  # the W-cycle iterates at least one level that is not the direct solve
    N = 3 * A.num_rows
    Minv = dense_preconditioner(M, N)
    mask = np.repeat(free, 3)
    np.testing.assert_allclose(Minv, Minv.T, rtol=0, atol=1e-12 * np.abs(Minv).max())
    assert np.linalg.eigvalsh(0.5 * (Minv + Minv.T)[np.ix_(mask, mask)]).min() > 0
    V = _engine.AmgPreconditioner(A, free, x, coarse_dofs=12)
    assert not np.allclose(Minv, dense_preconditioner(V, N))  # not the V-cycle
    r = rng.normal(size=N)
    z = [_engine.AmgPreconditioner(A, free, x, coarse_dofs=12, cycle_index=2, threads=t).apply(r, threads=t)
         for t in (1, 2, 3)]
    np.testing.assert_array_equal(z[1], z[0])
    np.testing.assert_array_equal(z[2], z[0])


@pytest.mark.parametrize("single_precision", [False, True])
def test_fine_level_refresh_keeps_the_vcycle_spd_and_pcg_exact(rng, single_precision):
    """The simulator refreshes only the fine level between frames: coarse levels from one step's
    matrix, the fine operator and smoother from a later one's.  M^-1 must stay symmetric positive
    definite and CG with it must reach the later system's direct solution."""
    V, T = small_sheet(12)
    sim = make_sim(V, T, "cotton", pinned=[0, 11, 70], partitions=4)
    sim._engine.overwrite_positions_velocities_for_tests(deformed(V, rng, 0.01), 0.1 * rng.normal(size=V.shape))
    A1, _, free = sim._engine.system()
    x = sim.positions().copy()
    sim._engine.overwrite_positions_velocities_for_tests(deformed(V, rng, 0.03), 0.3 * rng.normal(size=V.shape))
    A2, b2, _ = sim._engine.system()
    M = _engine.AmgPreconditioner(A1, list(free), x, single_precision=single_precision, coarse_dofs=40)
    assert M.num_levels >= 3
    M.refresh_fine(A2)
    np.testing.assert_array_equal(M.level_dense(0), _engine.AmgPreconditioner(
        A2, list(free), x, single_precision=single_precision, coarse_dofs=40).level_dense(0))
    N = 3 * A2.num_rows
    Minv = dense_preconditioner(M, N)
    mask = np.repeat(np.array(free), 3)
    np.testing.assert_allclose(Minv, Minv.T, rtol=0, atol=1e-12 * np.abs(Minv).max())
    assert np.linalg.eigvalsh(0.5 * (Minv + Minv.T)[np.ix_(mask, mask)]).min() > 0
    dense = A2.to_dense()[np.ix_(mask, mask)]
    exact = np.zeros(N)
    exact[mask] = np.linalg.solve(dense, b2[mask])
    solution, iterations, residual, converged = M.solve(b2, np.zeros(N), tolerance=1e-10, A=A2)
    assert converged and residual <= 1e-10
    np.testing.assert_allclose(solution, exact, atol=1e-7 * np.abs(exact).max())


@pytest.mark.parametrize("precision", ["float64", "float32"])
@pytest.mark.parametrize("pins", ["none", "pinned"])
@pytest.mark.parametrize("smoother", ["gauss_seidel", "chebyshev"])
def test_amg_pcg_reaches_the_direct_solution(rng, precision, pins, smoother):
    n = 16
    pinned = [0, n - 1, n * n - 1, 40] if pins == "pinned" else None
    A, b, free, x = random_system(rng, n, pinned=pinned)
    x0 = np.zeros_like(b)
    for i in np.flatnonzero(~free):  # prescribed velocity changes on pinned vertices
        x0[3 * i:3 * i + 3] = rng.normal(size=3)
    reference = _engine.solve_direct(A, b, x0, free)
    single = precision == "float32"
    xs, iterations, residual, converged = _engine.amg_pcg(A, b, x0.copy(), free, x, tolerance=1e-10,
                                                          single_precision=single, coarse_dofs=60, smoother=smoother)
    assert converged and 1 < iterations < 40 and residual <= 1e-10
    for i in np.flatnonzero(~free):
        np.testing.assert_array_equal(xs[3 * i:3 * i + 3], x0[3 * i:3 * i + 3])
    assert np.linalg.norm(xs - reference) <= 1e-6 * np.linalg.norm(reference)
    if single:  # also CG's own matrix in float32, as pcg(single_precision=True): the bound of test_solver
        xf, _, residual, converged = _engine.amg_pcg(A, b, x0.copy(), free, x, tolerance=1e-10, single_precision=True,
                                                     float_operator=True, coarse_dofs=60)
        assert converged
        D = A.to_dense()
        mask = np.repeat(free, 3)
        eig = np.linalg.eigvalsh(D[np.ix_(mask, mask)])
        error = np.linalg.norm(xf - reference) / np.linalg.norm(reference)
        assert error <= 4 * (eig.max() / eig.min()) * 2.0 ** -24 and error <= 1e-4


def test_amg_pcg_reaches_the_direct_solution_on_a_deformed_pinned_sheet():
    A, b, free, x = pinned_sheet_system(33)
    x0 = np.zeros_like(b)
    reference = _engine.solve_direct(A, b, x0, free)
    for single in (False, True):
        xs, iterations, residual, converged = _engine.amg_pcg(A, b, x0, free, x, tolerance=1e-9,
                                                              single_precision=single)
        assert converged and iterations < 40
        assert np.linalg.norm(xs - reference) <= 1e-6 * np.linalg.norm(reference)


@pytest.mark.parametrize("smoother", ["gauss_seidel", "chebyshev"])
def test_iterations_stay_bounded_under_refinement_while_ssor_grows(smoother):
    amg, ssor = [], []
    for n in (17, 33, 65):  # 4x refinement: twice 2x per side
        A, b, free, x = pinned_sheet_system(n)
        x0 = np.zeros_like(b)
        _, it, _, converged = _engine.amg_pcg(A, b, x0, free, x, tolerance=1e-6, smoother=smoother)
        assert converged
        amg.append(it)
        _, it, _, converged = _engine.pcg(A, b, x0, free, "ssor", tolerance=1e-6)
        assert converged
        ssor.append(it)
    # AMG: bounded (at most +50% and a few iterations over 16x the vertices); SSOR: grows by >= 1.8x.
    assert max(amg) <= 1.5 * amg[0] + 3 and amg[-1] <= 25, (amg, ssor)
    assert ssor[-1] >= 1.8 * ssor[0] and ssor[-1] >= 3 * amg[-1], (amg, ssor)


def test_iterations_stay_bounded_under_refinement_at_the_large_step():
    """Fresh float32 hierarchies, CG from zero to 1e-5, pinned sheets at dt = 1/120: at most 1.5x the
    iterations from 33x33 to 129x129 (16x the vertices).  Lumping every bending coupling below the
    aggregation's strength threshold (0.02) onto the diagonal, as the filter did before, stiffens
    the slack sheet's smooth bending modes by a factor growing as 1/h^2 and fails this (15 -> 24)."""
    iterations = {}
    for n in (33, 129):
        A, b, free, x = pinned_sheet_system(n, dt=1.0 / 120.0)
        for name, threshold in (("default", None), ("old", 0.02)):
            kwargs = {} if threshold is None else {"filter_threshold": threshold}
            M = _engine.AmgPreconditioner(A, free, x, single_precision=True, **kwargs)
            _, it, _, converged = M.solve(b, np.zeros_like(b), tolerance=1e-5, max_iterations=300)
            assert converged
            iterations[name, n] = it
    assert iterations["default", 129] <= 1.5 * iterations["default", 33], iterations
    assert iterations["old", 129] > 1.5 * iterations["old", 33], iterations  # the test tells the two apart


@pytest.mark.parametrize("theta", [0.02, 0.0, 10.0])
def test_aggregates_cover_every_free_vertex_once_and_never_cross_parts(rng, theta):
    n = 20
    pinned = list(range(n)) + [n * n - 1]  # a pinned row and a corner
    A, _, free, x = random_system(rng, n, pinned=pinned, partitions=6)
    M = _engine.AmgPreconditioner(A, free, x, strength_threshold=theta, coarse_dofs=30)
    assert M.num_levels >= 2
    for level in range(M.num_levels - 1):
        agg = np.asarray(M.aggregates(level))
        rows_per_node = 1 if level == 0 else 2
        node_part_begin = np.asarray(M.level_part_begin(level)) // rows_per_node
        agg_part_begin = np.asarray(M.aggregate_part_begin(level))
        num_aggregates = agg_part_begin[-1]
        active = free if level == 0 else np.ones(len(agg), bool)
        assert len(agg) == node_part_begin[-1]
        assert np.all(agg[~active] == -1) and np.all((agg[active] >= 0) & (agg[active] < num_aggregates))
        assert np.array_equal(np.unique(agg[active]), np.arange(num_aggregates))  # none empty, ids dense
        node_part = np.searchsorted(node_part_begin, np.arange(len(agg)), side="right") - 1
        agg_part = np.searchsorted(agg_part_begin, agg[active], side="right") - 1
        assert np.array_equal(node_part[active], agg_part)  # an aggregate lies in its nodes' part
        assert M.level_rows(level + 1) == 2 * num_aggregates  # 6 dofs per aggregate, two 3x3 block rows
        assert np.array_equal(M.level_part_begin(level + 1), 2 * agg_part_begin)


def test_tentative_prolongator_reproduces_the_rigid_modes(rng):
    A, _, free, x = random_system(rng, 14, pinned=[0, 13, 100], partitions=5)
    M = _engine.AmgPreconditioner(A, free, x, coarse_dofs=40)
    assert M.num_levels >= 3
    mask = np.repeat(free, 3)
    for level in range(M.num_levels - 1):
        T = M.tentative_prolongator(level)
        Bf, Bc = M.near_nullspace(level), M.near_nullspace(level + 1)
        np.testing.assert_allclose(T @ Bc, Bf, rtol=0, atol=1e-12 * np.abs(Bf).max())  # P_tent B_c = B_f
        active = np.abs(T).sum(axis=0) > 0
        np.testing.assert_allclose(T[:, active].T @ T[:, active], np.eye(active.sum()), atol=1e-12)
    # The global rigid modes (rotations about the origin, not about the aggregates' centroids) lie in
    # the range of P_tent on the free vertices, and the fine near-nullspace is zero on pinned ones.
    B = rigid_modes(solver_positions(A, x))
    B[~mask] = 0
    T0 = M.tentative_prolongator(0)
    np.testing.assert_allclose(T0 @ (T0.T @ B), B, rtol=0, atol=1e-10 * np.abs(B).max())
    assert np.all(M.near_nullspace(0)[~mask] == 0)
    # Aggregates of one or two vertices keep 3 or 5 independent columns; of three or more, 6.
    agg = np.asarray(M.aggregates(0))
    for a in range(agg.max() + 1):
        members = np.flatnonzero(agg == a)
        columns = np.count_nonzero(np.abs(T0[:, 6 * a:6 * a + 6]).sum(axis=0) > 0)
        assert columns == {1: 3, 2: 5}.get(len(members), 6)


def test_rank_deficient_aggregates_in_tiny_parts_keep_the_cycle_spd(rng):
    # 12 parts on 36 vertices: aggregates of one and two vertices (3 and 5 modes) appear.
    A, _, free, x = random_system(rng, 6, pinned=[0], partitions=12)
    M = _engine.AmgPreconditioner(A, free, x, coarse_dofs=10)
    agg = np.asarray(M.aggregates(0))
    sizes = np.bincount(agg[agg >= 0])
    assert sizes.min() <= 2
    T0 = M.tentative_prolongator(0)
    np.testing.assert_allclose(T0 @ M.near_nullspace(1), M.near_nullspace(0), atol=1e-12)
    assert np.linalg.eigvalsh(M.level_dense(1)).min() > 0
    Minv = dense_preconditioner(M, 3 * A.num_rows)
    mask = np.repeat(free, 3)
    np.testing.assert_allclose(Minv, Minv.T, atol=1e-12 * np.abs(Minv).max())
    assert np.linalg.eigvalsh(Minv[np.ix_(mask, mask)]).min() > 0


def smoothing_matrix(Al, rows_per_node, theta):
    """Al with the couplings between nodes that fail the strength test (||A_IJ||_F >= theta
    sqrt(||A_II||_F ||A_JJ||_F), a node being rows_per_node block rows) lumped onto the diagonal
    blocks: the filtered matrix of Vanek, Mandel, Brezina 1996."""
    if theta == 0.0:
        return Al
    n = len(Al) // 3
    node = 3 * rows_per_node
    norms = np.array([[np.linalg.norm(Al[I * node:(I + 1) * node, J * node:(J + 1) * node]) for J in range(n // rows_per_node)]
                      for I in range(n // rows_per_node)])
    F = Al.copy()
    for i in range(n):
        for j in range(n):
            I, J = i // rows_per_node, j // rows_per_node
            if I != J and norms[I, J] < theta * np.sqrt(norms[I, I] * norms[J, J]):
                block = F[3 * i:3 * i + 3, 3 * j:3 * j + 3].copy()
                F[3 * i:3 * i + 3, 3 * j:3 * j + 3] = 0.0
                F[3 * i:3 * i + 3, 3 * i:3 * i + 3] += block
    return F


def weak_couplings_lumped_as_identity(Al, theta):
    """Al without the blocks that fail the strength test, each dropped block B adding
    sqrt(||B||_1 ||B||_inf) I (an upper bound of its largest singular value) to its row's diagonal."""
    n = len(Al) // 3
    blocks = Al.reshape(n, 3, n, 3).transpose(0, 2, 1, 3)
    norms = np.linalg.norm(blocks, axis=(2, 3))
    F = Al.copy()
    for i in range(n):
        for j in range(n):
            if i != j and np.any(blocks[i, j]) and norms[i, j] < theta * np.sqrt(norms[i, i] * norms[j, j]):
                B = np.abs(blocks[i, j])
                F[3 * i:3 * i + 3, 3 * j:3 * j + 3] = 0.0
                F[3 * i:3 * i + 3, 3 * i:3 * i + 3] += np.sqrt(B.sum(0).max() * B.sum(1).max()) * np.eye(3)
    return F


@pytest.mark.parametrize("filtered, operator", [(True, False), (False, False), (True, True)])
def test_filtered_operator_smoothed_prolongator_and_galerkin_product_match_numpy(rng, filtered, operator):
    A, _, free, x = random_system(rng, 12, pinned=[0, 11, 50], partitions=3)
    theta = 0.02
    M = _engine.AmgPreconditioner(A, free, x, coarse_dofs=40, strength_threshold=theta, filtered_smoothing=filtered,
                                  filtered_operator=operator)
    # Prefiltering: A^ = S A S + (I - S).
    pinned = ~np.repeat(free, 3)
    Ahat = A.to_dense()
    Ahat[pinned, :] = 0.0
    Ahat[:, pinned] = 0.0
    Ahat[pinned, pinned] = 1.0
    if operator:  # the fine level is A^F, A^'s weak couplings lumped (to rounding of the lumps)
        np.testing.assert_allclose(M.level_dense(0), weak_couplings_lumped_as_identity(Ahat, theta),
                                   rtol=0, atol=1e-13 * np.abs(Ahat).max())
    else:
        np.testing.assert_array_equal(M.level_dense(0), Ahat)
    for level in range(M.num_levels - 1):
        Al = M.level_dense(level)
        T, P = M.tentative_prolongator(level), M.prolongator(level)
        Dinv = np.zeros_like(Al)
        for i in range(0, len(Al), 3):
            Dinv[i:i + 3, i:i + 3] = np.linalg.inv(Al[i:i + 3, i:i + 3])
        rho = np.abs(np.linalg.eigvals(Dinv @ Al)).max()
        omega = M.omega(level)
        assert 4 / (3 * rho) <= omega <= 1.05 * 4 / (3 * rho)  # power iterations: rho from below
        Af = smoothing_matrix(Al, 1 if level == 0 else 2, theta if filtered else 0.0)
        if filtered and level == 0 and not operator:
            assert np.count_nonzero(Af) < np.count_nonzero(Al)  # the bending's second ring is weak
        np.testing.assert_allclose(P, T - omega * Dinv @ Af @ T, atol=1e-12 * np.abs(P).max())
        Ac = P.T @ Al @ P
        inactive = np.abs(T).sum(axis=0) == 0
        Ac[inactive, inactive] += 1.0  # dofs without a column: identity
        np.testing.assert_allclose(M.level_dense(level + 1), Ac, rtol=0, atol=1e-12 * np.abs(Ac).max())


def test_refresh_values_keeps_aggregates_and_recomputes_the_coarse_operators():
    V, T = small_sheet(14)
    sim = make_sim(V, T, "cotton", pinned=[0, 13], partitions=4)
    A1, b1, free = sim._engine.system()
    M = _engine.AmgPreconditioner(A1, free, sim.positions(), coarse_dofs=40)
    aggregates = [M.aggregates(level) for level in range(M.num_levels - 1)]
    z1 = M.apply(b1)
    for _ in range(5):
        sim.step()
    A2, b2, free2 = sim._engine.system()
    assert free2 == free and not np.array_equal(A1.to_dense(), A2.to_dense())
    M.refresh(A2)
    assert [M.aggregates(level) for level in range(M.num_levels - 1)] == aggregates
    P, T0 = M.prolongator(0), M.tentative_prolongator(0)
    Ac = P.T @ M.level_dense(0) @ P + np.diag((np.abs(T0).sum(axis=0) == 0).astype(float))
    np.testing.assert_allclose(M.level_dense(1), Ac, rtol=0, atol=1e-12 * np.abs(Ac).max())
    x0 = np.zeros_like(b2)
    reference = _engine.solve_direct(A2, b2, x0, free)
    xs, _, _, converged = M.solve(b2, x0, tolerance=1e-10)
    assert converged and np.linalg.norm(xs - reference) <= 1e-6 * np.linalg.norm(reference)
    # Keeping the spectral radii of A2's refresh for A2 changes nothing; for A1 only omega stays A2's,
    # and the cycle is still a good preconditioner.
    z2 = M.apply(b2)
    M.refresh(A2, reuse_spectral_radius=True)
    np.testing.assert_array_equal(M.apply(b2), z2)
    omega2 = M.omega(0)
    M.refresh(A1, reuse_spectral_radius=True)
    assert M.omega(0) == omega2
    _, kept_rho_iterations, _, converged = M.solve(b1, x0, tolerance=1e-8)
    assert converged
    M.refresh(A1)  # back to the first values: the same preconditioner, bit for bit
    np.testing.assert_array_equal(M.apply(b1), z1)
    _, fresh_iterations, _, _ = M.solve(b1, x0, tolerance=1e-8)
    assert kept_rho_iterations <= 1.5 * fresh_iterations + 2, (kept_rho_iterations, fresh_iterations)
    other, _, _, _ = random_system(np.random.default_rng(0), 9)
    with pytest.raises(ValueError):
        M.refresh(other)


@pytest.mark.parametrize("single_precision", [False, True])
@pytest.mark.parametrize("smoother", ["gauss_seidel", "chebyshev"])
def test_amg_pcg_is_bit_identical_for_any_thread_count(rng, single_precision, smoother):
    A, b, free, x = random_system(rng, 24, pinned=[0, 23], partitions=5)
    runs = [_engine.amg_pcg(A, b, np.zeros_like(b), free, x, tolerance=1e-9, single_precision=single_precision,
                            threads=t, smoother=smoother) for t in (1, 2, 3)]
    assert runs[0][3]
    for xs, iterations, residual, _ in runs[1:]:
        np.testing.assert_array_equal(xs, runs[0][0])
        assert iterations == runs[0][1] and residual == runs[0][2]
    r = rng.normal(size=b.size)
    z = []
    for t in (1, 2, 3):  # setup, refresh and apply on t threads
        M = _engine.AmgPreconditioner(A, free, x, single_precision=single_precision, threads=t, smoother=smoother)
        M.refresh(A, threads=t)
        z.append(M.apply(r, threads=t))
    np.testing.assert_array_equal(z[1], z[0])
    np.testing.assert_array_equal(z[2], z[0])


@pytest.mark.parametrize("threads", [1, 2])
def test_a_non_spd_diagonal_block_is_an_error_not_a_crash(rng, threads):
    n = 80
    pairs = [(i, (i + 1) % n) for i in range(n)] + [(i, (i + 7) % n) for i in range(n)]
    dense = np.zeros((3 * n, 3 * n))
    for i, j in pairs:
        B = 0.1 * rng.normal(size=(3, 3))
        dense[3 * i:3 * i + 3, 3 * j:3 * j + 3] += B
        dense[3 * j:3 * j + 3, 3 * i:3 * i + 3] += B.T
    dense += np.diag(np.abs(dense).sum(axis=1) + 1.0)
    dense[3 * 41:3 * 41 + 3, 3 * 41:3 * 41 + 3] *= -1.0  # vertex 41 (user order): not SPD
    A = _engine.PartitionedMatrix.from_dense(dense, [list(p) for p in pairs], 4)
    positions = rng.normal(size=(n, 3))
    with pytest.raises(ValueError, match="not symmetric positive definite"):
        _engine.AmgPreconditioner(A, [True] * n, positions, coarse_dofs=30, threads=threads)


def test_against_pyamg_smoothed_aggregation_on_a_pinned_sheet():
    """pyamg (a test reference only) with the same ingredients: block strength with the same theta,
    standard aggregation, rigid modes, Jacobi-smoothed P, forward/backward block Gauss-Seidel."""
    pyamg = pytest.importorskip("pyamg")
    sparse = pytest.importorskip("scipy.sparse")
    A, b, free, x = pinned_sheet_system(33)
    M = _engine.AmgPreconditioner(A, free, x)
    mask = np.repeat(free, 3)
    B = rigid_modes(solver_positions(A, x) - np.mean(x, axis=0))
    B[~mask] = 0
    ml = pyamg.smoothed_aggregation_solver(
        sparse.bsr_matrix(M.level_dense(0), blocksize=(3, 3)), B=B, BH=B.copy(), symmetry="symmetric",
        strength=("symmetric", {"theta": 0.02}), smooth=("jacobi", {"omega": 4.0 / 3.0}),
        presmoother=("block_gauss_seidel", {"sweep": "forward", "blocksize": 3}),
        postsmoother=("block_gauss_seidel", {"sweep": "backward", "blocksize": 3}), max_coarse=200)
    residuals = []
    ml.solve(np.where(mask, b, 0.0), x0=np.zeros_like(b), tol=1e-6, accel="cg", residuals=residuals, maxiter=200)
    ours = _engine.amg_pcg(A, b, np.zeros_like(b), free, x, tolerance=1e-6)[1]
    theirs = len(residuals) - 1
    assert A.num_parts == 1  # one part: the same aggregation problem as pyamg's
    aggregates = M.aggregate_part_begin(0)[-1]
    assert abs(6 * aggregates - ml.levels[1].A.shape[0]) <= 0.05 * ml.levels[1].A.shape[0]
    assert ours <= 1.5 * theirs + 3, (ours, theirs)


def amg_sheet_sim(threads=1, precision="float32", **kwargs):
    n = 33
    V, T = grid_sheet(1.0, 1.0, n, n, origin=(0, 0, 1), plane="xy")
    return V, muslin.Simulator(muslin.Cloth(V, T, "cotton", pinned=[n * (n - 1), n * n - 1]), dt=1 / 48, substeps=2,
                               threads=threads, precision=precision, partitions=3, **kwargs)


@pytest.mark.parametrize("precision", ["float32", "float64"])
def test_simulator_with_amg_matches_ssor_with_far_fewer_iterations(precision):
    results = {}
    for preconditioner in ("ssor", "amg"):
        _, sim = amg_sheet_sim(precision=precision, preconditioner=preconditioner, cg_tolerance=1e-7)
        for _ in range(12):
            sim.advance_frame()
            assert sim.stats()["cg_converged"]
        results[preconditioner] = (sim.positions().copy(), sim.stats()["total_cg_iterations"])
    (x_ssor, it_ssor), (x_amg, it_amg) = results["ssor"], results["amg"]
    np.testing.assert_allclose(x_amg, x_ssor, atol=1e-5)  # both solve each step to 1e-7
    assert it_amg < it_ssor / 4


def test_simulator_with_amg_is_bit_identical_for_any_thread_count_and_after_a_resume():
    runs = []
    for threads in (1, 2, 3):
        _, sim = amg_sheet_sim(threads=threads, preconditioner="amg")
        for _ in range(4):
            sim.advance_frame()
        runs.append(sim.positions().copy())
    np.testing.assert_array_equal(runs[0], runs[1])
    np.testing.assert_array_equal(runs[0], runs[2])
    # Resume: the hierarchy's structure comes from the rest state, so a simulator restored at frame 2
    # builds the same one and continues bit-identically.
    _, first = amg_sheet_sim(preconditioner="amg")
    for _ in range(2):
        first.advance_frame()
    _, resumed = amg_sheet_sim(preconditioner="amg")
    resumed.restore_state(first.state())
    for _ in range(2):
        resumed.advance_frame()
    np.testing.assert_array_equal(resumed.positions(), runs[0])


def test_filtered_smoothing_thins_the_coarse_operators_without_costing_iterations():
    # The bending stencils' second ring is ~1e-5 of the membrane's couplings: left out of the
    # prolongator's smoothing (lumped), it no longer widens P and every coarse operator.
    A, b, free, x = pinned_sheet_system(41, dt=1 / 120)
    results = {}
    for filtered in (True, False):
        # (the filtered operator, on by default, would narrow P in both runs)
        M = _engine.AmgPreconditioner(A, free, x, single_precision=True, filtered_smoothing=filtered,
                                      filtered_operator=False)
        _, iterations, _, converged = M.solve(b, np.zeros_like(b), tolerance=1e-6)
        assert converged
        results[filtered] = (M.level_blocks(1), iterations)
    (blocks_f, it_f), (blocks_u, it_u) = results[True], results[False]
    assert blocks_f <= 0.7 * blocks_u, (blocks_f, blocks_u)
    assert it_f <= it_u + 2, (it_f, it_u)


def test_the_filtered_fine_operator_bounds_the_matrix_from_above_and_keeps_the_strong_stencil():
    # A^F drops the weak couplings (the bending stencils' second ring) and lumps them onto the
    # diagonal: A^F - A^ must be PSD (so the hierarchy built on it is SPD), equal to A^ on every
    # kept block.
    A, b, free, x = pinned_sheet_system(13, dt=1 / 120)
    full = _engine.AmgPreconditioner(A, free, x, coarse_dofs=40, filtered_operator=False)
    filtered = _engine.AmgPreconditioner(A, free, x, coarse_dofs=40, filtered_operator=True)
    A_hat, A_f = full.level_dense(0), filtered.level_dense(0)
    assert filtered.level_blocks(0) <= 0.5 * full.level_blocks(0), (filtered.level_blocks(0), full.level_blocks(0))
    difference = A_f - A_hat
    scale = np.abs(np.diag(A_hat)).max()
    assert np.linalg.eigvalsh(difference).min() >= -1e-12 * scale
    n = A_hat.shape[0] // 3
    kept_off_diagonal = 0
    for i in range(n):
        for j in range(n):
            block_f = A_f[3 * i:3 * i + 3, 3 * j:3 * j + 3]
            if i != j and np.any(block_f):
                kept_off_diagonal += 1
                np.testing.assert_array_equal(block_f, A_hat[3 * i:3 * i + 3, 3 * j:3 * j + 3])
    assert kept_off_diagonal > 0
    # the lumped diagonal is a small multiple of the identity on top of A^'s
    lumps = np.array([difference[3 * i:3 * i + 3, 3 * i:3 * i + 3] for i in range(n)])
    np.testing.assert_allclose(lumps - lumps[:, :1, :1] * np.eye(3), 0.0, atol=1e-14 * scale)
    assert lumps[:, 0, 0].max() < 1e-2 * scale


@pytest.mark.parametrize("filtered_operator", [False, True])
def test_amg_pcg_with_either_fine_operator_reaches_the_direct_solution(filtered_operator):
    A, b, free, x = pinned_sheet_system(21, dt=1 / 120)
    M = _engine.AmgPreconditioner(A, free, x, single_precision=True, filtered_operator=filtered_operator)
    solution, iterations, residual, converged = M.solve(b, np.zeros_like(b), tolerance=1e-8)
    assert converged and residual <= 1e-8
    dense = A.to_dense()
    mask = np.repeat(np.asarray(free, bool), 3)
    exact = np.zeros_like(b)
    exact[mask] = np.linalg.solve(dense[np.ix_(mask, mask)], b[mask])
    np.testing.assert_allclose(solution, exact, rtol=0, atol=1e-6 * np.abs(exact).max())
    assert iterations <= 40
