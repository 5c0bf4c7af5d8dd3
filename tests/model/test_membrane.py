"""Co-rotated membrane: forces against finite differences of the energy, stiffness against
finite differences of the force, rigid-motion invariance (paper sec. 3.1)."""
import numpy as np
import pytest

import muslin
from tests.helpers.simhelpers import deformed, fd_gradient, fd_jacobian, make_sim, random_rotation, small_sheet

MEMBRANE_ONLY = muslin.Material(density_kg_m2=0.15, thickness_m=3e-4, youngs_modulus_pa=1e6, poisson_ratio=0.3,
                                bending_stiffness_n_m=0.0)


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


def rest_frame(rest, a, b, c):
    """Dm^-1 of triangle (a, b, c) in its own 2-D rest frame (first axis along edge ab), and its area."""
    e1, e2 = rest[b] - rest[a], rest[c] - rest[a]
    u = e1 / np.linalg.norm(e1)
    n = np.cross(e1, e2)
    v = np.cross(n, e1)
    v /= np.linalg.norm(v)
    return np.linalg.inv(np.array([[e1 @ u, e2 @ u], [0.0, e2 @ v]])), 0.5 * np.linalg.norm(n)


def frozen_rotation_force(rest, triangles, material, rotations):
    """Independent numpy reference: the co-rotated *linear* membrane force with per-triangle
    rotations held fixed (the model whose Jacobian the implicit step uses)."""
    mu, lam, h = material.lame_mu, material.lame_lambda, material.thickness_m

    def force(x):
        f = np.zeros_like(x)
        for t, (a, b, c) in enumerate(triangles):
            Dm_inv, area = rest_frame(rest, a, b, c)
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
        Dm_inv, _ = rest_frame(rest, a, b, c)
        F = np.column_stack([x[b] - x[a], x[c] - x[a]]) @ Dm_inv
        U, _, Wt = np.linalg.svd(F, full_matrices=False)
        rotations.append(U @ Wt)
    return rotations


def tension_stiffness(rest, triangles, material, x):
    """Independent numpy reference for the tension (geometric) stiffness: per triangle
    T = S^-1 sigma from numpy's eigen-decomposition of F^T F, compressed directions dropped, and
    blocks (g_a^T T g_b) I assembled densely."""
    mu, lam, h = material.lame_mu, material.lame_lambda, material.thickness_m
    K = np.zeros((x.size, x.size))
    for a, b, c in triangles:
        Dm_inv, area = rest_frame(rest, a, b, c)
        F = np.column_stack([x[b] - x[a], x[c] - x[a]]) @ Dm_inv
        c2, Q = np.linalg.eigh(F.T @ F)
        s = np.sqrt(c2)
        sigma = area * h * (2 * mu * (s - 1) + lam * (s - 1).sum())
        tension = Q @ np.diag(np.where(sigma > 0, sigma / s, 0.0)) @ Q.T
        g = [-(Dm_inv[0] + Dm_inv[1]), Dm_inv[0], Dm_inv[1]]
        for i, vi in enumerate((a, b, c)):
            for j, vj in enumerate((a, b, c)):
                K[3 * vi:3 * vi + 3, 3 * vj:3 * vj + 3] += (g[i] @ tension @ g[j]) * np.eye(3)
    return K


def test_stiffness_is_warped_linear_plus_tension_stiffness(rng):
    """Away from rest the step uses the warped stiffness R K0 R^T plus the PSD-projected tension
    stiffness: check the first against finite differences of a numpy implementation of the
    frozen-rotation force (which equals the engine's exact force at the linearisation point), the
    second against a numpy reference of its own."""
    V, T = small_sheet(4)
    sim = make_sim(V, T, MEMBRANE_ONLY)
    x = deformed(V @ random_rotation(rng).T, rng, 0.03)
    force = frozen_rotation_force(V, T, MEMBRANE_ONLY, polar_rotations(V, T, x))
    np.testing.assert_allclose(force(x), sim._engine.elastic_forces(x), rtol=1e-7, atol=1e-9)
    K = sim._engine.stiffness(x)
    K_tension = tension_stiffness(V, T, MEMBRANE_ONLY, x)
    assert np.abs(K_tension).max() > 1e-3 * np.abs(K).max()  # the deformation really stretches it
    J = fd_jacobian(force, x)
    np.testing.assert_allclose(-J + K_tension, K, atol=1e-6 * np.abs(K).max())


@pytest.mark.parametrize("stretch", [1.02, 1.2])
def test_out_of_plane_stiffness_of_a_stretched_sheet_is_the_exact_hessian(stretch):
    """A taut flat sheet's transverse modes: the exact Jacobian of the force in the out-of-plane
    coordinates (finite differences of the engine's exact force) is what the step matrix holds,
    so they are integrated implicitly."""
    V, T = small_sheet(4)
    sim = make_sim(V, T, MEMBRANE_ONLY)
    x = V * np.array([stretch, 0.5 * (1 + stretch), 1.0])
    z = np.arange(2, x.size, 3)
    K = sim._engine.stiffness(x)[np.ix_(z, z)]
    J = fd_jacobian(sim._engine.elastic_forces, x)[np.ix_(z, z)]
    assert np.abs(K).max() > 0
    np.testing.assert_allclose(K, -J, atol=1e-6 * np.abs(K).max())


def test_compression_adds_no_tension_stiffness():
    """A compressed sheet would have an indefinite exact Hessian out of plane; the projection
    drops it, so the out-of-plane stiffness is zero."""
    V, T = small_sheet(4)
    sim = make_sim(V, T, MEMBRANE_ONLY)
    z = np.arange(2, V.size, 3)
    K = sim._engine.stiffness(V * np.array([0.9, 0.95, 1.0]))
    assert np.abs(K[np.ix_(z, z)]).max() == 0.0
    assert np.abs(K).max() > 0


def test_stiffness_symmetric_positive_semidefinite(rng):
    V, T = small_sheet(5)
    sim = make_sim(V, T, "cotton")
    K = sim._engine.stiffness(deformed(V, rng, 0.05))
    np.testing.assert_allclose(K, K.T, atol=1e-12 * np.abs(K).max())
    assert np.linalg.eigvalsh(K).min() > -1e-9 * np.abs(K).max()
