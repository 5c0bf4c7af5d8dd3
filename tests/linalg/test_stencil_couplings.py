"""The cloth-cloth springs' four-vertex couplings in the solve's operator (linalg/stencil_couplings.hpp):
PCG multiplies by A + sum_p c_p (u_p u_p^T - L_p) while its preconditioner is built from A alone;
every preconditioner reaches the dense solution of that operator, the reported residual is the
operator's, and the result is bit-identical for any thread count."""
import numpy as np
import pytest

from muslin import _engine
from tests.linalg.test_amg import random_system

PRECONDITIONERS = ["block_jacobi", "ssor", "global_ssor", "amg"]


def random_couplings(rng, free, terms, coefficient, lumped):
    """`terms` random vertex-triangle stencils (weights 1 and minus barycentric ones) on distinct
    solver rows, unit normals; lumped: each free row's Gershgorin share |w_q| sum_r |w_r| (the
    diagonal the engine adds to A for it), else none."""
    n = len(free)
    rows = np.array([rng.choice(n, 4, replace=False) for _ in range(terms)], dtype=np.int32)
    bary = rng.dirichlet(np.ones(3), size=terms)
    weights = np.column_stack([np.ones(terms), -bary])
    normals = rng.normal(size=(terms, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    coefficients = coefficient * rng.uniform(0.5, 1.0, size=terms)
    shares = np.abs(weights) * np.abs(weights).sum(axis=1, keepdims=True) * np.asarray(free)[rows]
    return rows, weights, normals, coefficients, shares if lumped else np.zeros_like(shares)


def dense_couplings(couplings, n):
    rows, weights, normals, coefficients, lumped = couplings
    C = np.zeros((3 * n, 3 * n))
    for r, w, nrm, c, l in zip(rows, weights, normals, coefficients, lumped):
        u = np.zeros(3 * n)
        for q in range(4):
            u[3 * r[q]:3 * r[q] + 3] += w[q] * nrm
            C[3 * r[q]:3 * r[q] + 3, 3 * r[q]:3 * r[q] + 3] -= c * l[q] * np.outer(nrm, nrm)
        C += c * np.outer(u, u)
    return C


def solve(A, b, x0, free, couplings, preconditioner, single_precision=False, threads=1, positions=None):
    if preconditioner == "amg":
        M = _engine.AmgPreconditioner(A, free, positions, single_precision=single_precision, coarse_dofs=40,
                                      threads=threads)
        return M.solve(b, x0.copy(), tolerance=1e-12, max_iterations=2000, threads=threads,
                       float_operator=single_precision, couplings=couplings)  # CG on float32 A, as the simulator
    return _engine.pcg(A, b, x0.copy(), free, preconditioner, single_precision=single_precision, tolerance=1e-12,
                       threads=threads, couplings=couplings)


@pytest.mark.parametrize("lumped", [False, True])
@pytest.mark.parametrize("precision", ["float64", "float32"])
@pytest.mark.parametrize("preconditioner", PRECONDITIONERS)
def test_pcg_with_couplings_reaches_the_dense_solution(rng, preconditioner, precision, lumped):
    A, b, free, x = random_system(rng, 12, pinned=[0, 11, 70])
    D = A.to_dense()
    if precision == "float32":  # what CG multiplies by: A as stored
        D = D.astype(np.float32).astype(np.float64)
    mask = np.repeat(free, 3)
    if lumped:  # soft couplings whose lumped diagonal A does not hold, small enough to keep A + C SPD
        shares = random_couplings(rng, free, 40, 1.0, True)
        most = np.bincount(shares[0].ravel(), weights=shares[4].ravel(), minlength=len(free)).max()
        coefficient = 0.5 * np.linalg.eigvalsh(D[np.ix_(mask, mask)]).min() / most
    else:  # stiff couplings on top of A
        coefficient = 10.0 * np.mean(np.diag(D))
    couplings = random_couplings(rng, free, 40, coefficient, lumped)
    operator = D + dense_couplings(couplings, len(free))
    assert np.linalg.eigvalsh(operator[np.ix_(mask, mask)]).min() > 0
    x0 = np.zeros_like(b)
    x0[~mask] = rng.normal(size=(~mask).sum())  # prescribed velocity changes on pinned rows
    reference = x0.copy()
    reference[mask] = np.linalg.solve(operator[np.ix_(mask, mask)],
                                      b[mask] - operator[np.ix_(mask, ~mask)] @ x0[~mask])
    xs, iterations, residual, converged = solve(A, b, x0, free, couplings, preconditioner,
                                                precision == "float32", positions=x)
    assert converged and iterations > 1
    np.testing.assert_array_equal(xs[~mask], x0[~mask])
    # the reported residual is the operator's (A + C), not A's
    true = np.linalg.norm((b - operator @ xs)[mask]) / np.linalg.norm(b[mask])
    assert residual <= 1e-12 and true == pytest.approx(residual, rel=1e-3, abs=1e-14)
    error = np.linalg.norm(xs - reference) / np.linalg.norm(reference)
    assert error <= 1e-8, error
    # and the couplings matter: A alone gives another answer
    without, *_ = solve(A, b, x0, free, None, preconditioner, precision == "float32", positions=x)
    assert np.linalg.norm(without - reference) / np.linalg.norm(reference) > 1e-3


@pytest.mark.parametrize("preconditioner", ["ssor", "amg"])
def test_pcg_with_couplings_is_bit_identical_for_any_thread_count(rng, preconditioner):
    A, b, free, x = random_system(rng, 12, pinned=[0, 11, 70])
    couplings = random_couplings(rng, free, 40, 5.0 * np.mean(np.diag(A.to_dense())), True)
    runs = [solve(A, b, np.zeros_like(b), free, couplings, preconditioner, True, threads, positions=x)[0]
            for threads in (1, 2, 3)]
    assert np.array_equal(runs[0], runs[1]) and np.array_equal(runs[0], runs[2])


def test_bad_couplings_are_refused(rng):
    A, b, free, _ = random_system(rng, 6)
    rows, weights, normals, coefficients, lumped = random_couplings(rng, free, 3, 1.0, True)
    with pytest.raises(ValueError, match="one row per term"):
        _engine.pcg(A, b, np.zeros_like(b), free, couplings=(rows, weights[:2], normals, coefficients, lumped))
    with pytest.raises(ValueError, match="coefficient must be >= 0"):
        _engine.pcg(A, b, np.zeros_like(b), free, couplings=(rows, weights, normals, -coefficients, lumped))
    rows[0, 0] = len(free)
    with pytest.raises(IndexError, match="outside"):
        _engine.pcg(A, b, np.zeros_like(b), free, couplings=(rows, weights, normals, coefficients, lumped))
