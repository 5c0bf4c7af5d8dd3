"""The implicit system and its PCG solve, against dense algebra and Eigen's direct solver."""
import numpy as np
import pytest

from muslin import _engine
from simhelpers import deformed, make_sim, small_sheet


def system_of(rng, n=8, pinned=None, threads=1):
    V, T = small_sheet(n)
    sim = make_sim(V, T, "cotton", pinned=pinned, threads=threads)
    x = deformed(V, rng, 0.01)
    sim._engine.set_state(x, 0.1 * rng.normal(size=x.shape))
    A, b = sim._engine.system()
    return sim, A, b


def test_system_matrix_is_symmetric_positive_definite(rng):
    _, A, _ = system_of(rng, 6)
    D = A.to_dense()
    np.testing.assert_allclose(D, D.T, atol=0)
    assert np.linalg.eigvalsh(D).min() > 0


@pytest.mark.parametrize("threads", [1, 2])
def test_symmetric_block_spmv_equals_dense_product(rng, threads):
    _, A, _ = system_of(rng, 7)
    x = rng.normal(size=3 * A.num_rows)
    np.testing.assert_allclose(A.multiply(x, threads), A.to_dense() @ x, rtol=1e-12, atol=1e-12)


def test_pcg_matches_direct_solver(rng):
    sim, A, b = system_of(rng, 12)
    free = sim._engine.free_mask
    x, iterations, residual, converged = _engine.pcg_block_jacobi(A, b, np.zeros_like(b), free, tolerance=1e-12)
    reference = _engine.solve_direct(A, b, np.zeros_like(b), free)
    assert converged and iterations > 1
    assert np.linalg.norm(x - reference) <= 1e-6 * np.linalg.norm(reference)


def test_filtered_pcg_matches_direct_solver_with_pins(rng):
    n = 10
    pinned = [0, n - 1, n * n - 1]
    sim, A, b = system_of(rng, n, pinned=pinned)
    free = sim._engine.free_mask
    assert sum(not f for f in free) == 3
    x0 = np.zeros_like(b)
    for p in pinned:  # prescribed velocity changes on the pinned vertices
        x0[3 * p:3 * p + 3] = rng.normal(size=3)
    x, _, _, converged = _engine.pcg_block_jacobi(A, b, x0.copy(), free, tolerance=1e-12)
    reference = _engine.solve_direct(A, b, x0, free)
    assert converged
    for p in pinned:
        np.testing.assert_array_equal(x[3 * p:3 * p + 3], x0[3 * p:3 * p + 3])
    assert np.linalg.norm(x - reference) <= 1e-6 * np.linalg.norm(reference)
    # The free rows satisfy A x = b; the pinned rows are excluded by the filter.
    r = A.to_dense() @ x - b
    mask = np.repeat(np.array(free), 3)
    assert np.linalg.norm(r[mask]) <= 1e-9 * np.linalg.norm(b[mask])


def test_pcg_reports_non_convergence_as_status(rng):
    sim, A, b = system_of(rng, 12)
    _, iterations, residual, converged = _engine.pcg_block_jacobi(A, b, np.zeros_like(b), sim._engine.free_mask,
                                                                 tolerance=1e-14, max_iterations=3)
    assert not converged and iterations == 3 and residual > 1e-14
