"""Co-rotated membrane: forces against finite differences of the energy, stiffness against
finite differences of the force, rigid-motion invariance (paper sec. 3.1)."""
import numpy as np
import pytest

import muslin
from tests.helpers.simhelpers import deformed, fd_gradient, fd_jacobian, make_sim, random_rotation, small_sheet

MEMBRANE_ONLY = muslin.Material(density_kg_m2=0.15, thickness_m=3e-4, youngs_modulus_pa=1e6, poisson_ratio=0.3,
                                bending_stiffness_nm=0.0)


def test_membrane_force_is_minus_energy_gradient(rng):
    V, T = small_sheet(4)
    sim = make_sim(V, T, MEMBRANE_ONLY)
    x = deformed(V, rng)
    f = sim._engine.elastic_forces(x)
    g = fd_gradient(sim._engine.elastic_energy, x)
    np.testing.assert_allclose(f, -g, rtol=1e-5, atol=1e-6 * np.abs(g).max())


def test_rigid_motion_gives_zero_force_and_energy(rng):
    V, T = small_sheet(6)
    sim = make_sim(V, T, MEMBRANE_ONLY)
    x = V @ random_rotation(rng).T + np.array([0.3, -1.0, 2.0])
    f = sim._engine.elastic_forces(x)
    scale = np.abs(sim._engine.elastic_forces(deformed(V, rng))).max()
    assert np.abs(f).max() < 1e-9 * scale
    assert abs(sim._engine.elastic_energy(x)) < 1e-12


def test_stretch_energy_matches_linear_elasticity():
    """Uniform uniaxial stretch e along x: E = A h (mu e^2 + lambda/2 e^2) (plane stress)."""
    V, T = small_sheet(5, size=0.4)
    sim = make_sim(V, T, MEMBRANE_ONLY)
    e = 0.01
    x = V.copy()
    x[:, 0] *= 1 + e
    m = MEMBRANE_ONLY
    expected = 0.4 * 0.4 * m.thickness_m * (m.lame_mu * e ** 2 + 0.5 * m.lame_lambda * e ** 2)
    assert sim._engine.elastic_energy(x) == pytest.approx(expected, rel=1e-9)


def test_stiffness_is_exact_hessian_at_rotated_rest(rng):
    V, T = small_sheet(4)
    sim = make_sim(V, T, MEMBRANE_ONLY)
    x = V @ random_rotation(rng).T
    K = sim._engine.stiffness(x)
    J = fd_jacobian(sim._engine.elastic_forces, x)
    np.testing.assert_allclose(-J, K, atol=1e-5 * np.abs(K).max())


def frozen_rotation_force(rest, triangles, material, rotations):
    """Independent numpy reference: the co-rotated *linear* membrane force with per-triangle
    rotations held fixed (the model whose Jacobian the implicit step uses)."""
    mu, lam, h = material.lame_mu, material.lame_lambda, material.thickness_m

    def force(x):
        f = np.zeros_like(x)
        for t, (a, b, c) in enumerate(triangles):
            e1, e2 = rest[b] - rest[a], rest[c] - rest[a]
            u = e1 / np.linalg.norm(e1)
            n = np.cross(e1, e2)
            area = 0.5 * np.linalg.norm(n)
            v = np.cross(n, e1)
            v /= np.linalg.norm(v)
            Dm_inv = np.linalg.inv(np.array([[e1 @ u, e2 @ u], [0.0, e2 @ v]]))
            F = np.column_stack([x[b] - x[a], x[c] - x[a]]) @ Dm_inv
            R = rotations[t]
            eps = 0.5 * (R.T @ F + F.T @ R) - np.eye(2)
            P = R @ (2 * mu * eps + lam * np.trace(eps) * np.eye(2))
            G = area * h * P @ Dm_inv.T  # columns: forces (negated) on b and c
            f[b] -= G[:, 0]
            f[c] -= G[:, 1]
            f[a] += G[:, 0] + G[:, 1]
        return f

    return force


def polar_rotations(rest, triangles, x):
    rotations = []
    for a, b, c in triangles:
        e1, e2 = rest[b] - rest[a], rest[c] - rest[a]
        u = e1 / np.linalg.norm(e1)
        v = np.cross(np.cross(e1, e2), e1)
        v /= np.linalg.norm(v)
        Dm_inv = np.linalg.inv(np.array([[e1 @ u, e2 @ u], [0.0, e2 @ v]]))
        F = np.column_stack([x[b] - x[a], x[c] - x[a]]) @ Dm_inv
        U, _, Wt = np.linalg.svd(F, full_matrices=False)
        rotations.append(U @ Wt)
    return rotations


def test_stiffness_is_jacobian_of_corotated_linear_force(rng):
    """Away from rest the step uses the warped stiffness R K0 R^T: check it against finite
    differences of a numpy implementation of the frozen-rotation force, and check that this
    force equals the engine's exact force at the linearisation point."""
    V, T = small_sheet(4)
    sim = make_sim(V, T, MEMBRANE_ONLY)
    x = deformed(V @ random_rotation(rng).T, rng, 0.03)
    force = frozen_rotation_force(V, T, MEMBRANE_ONLY, polar_rotations(V, T, x))
    np.testing.assert_allclose(force(x), sim._engine.elastic_forces(x), rtol=1e-7, atol=1e-9)
    K = sim._engine.stiffness(x)
    J = fd_jacobian(force, x)
    np.testing.assert_allclose(-J, K, atol=1e-6 * np.abs(K).max())


def test_stiffness_symmetric_positive_semidefinite(rng):
    V, T = small_sheet(5)
    sim = make_sim(V, T, "cotton")
    K = sim._engine.stiffness(deformed(V, rng, 0.05))
    np.testing.assert_allclose(K, K.T, atol=1e-12 * np.abs(K).max())
    assert np.linalg.eigvalsh(K).min() > -1e-9 * np.abs(K).max()
