"""Quadratic bending: force = -grad E, constant Hessian, plate energy on a cylinder."""
import numpy as np
import pytest

import muslin
from tests.helpers.simhelpers import deformed, fd_gradient, fd_jacobian, make_sim, small_sheet

B = 2e-5
# Membrane made negligible so the checks see bending alone.
BENDING_ONLY = muslin.Material(youngs_modulus_pa=1e-9, bending_stiffness_nm=B)


def test_bending_force_is_minus_energy_gradient(rng):
    V, T = small_sheet(5)
    sim = make_sim(V, T, BENDING_ONLY)
    x = deformed(V, rng, 0.03)
    g = fd_gradient(sim._engine.elastic_energy, x)
    np.testing.assert_allclose(sim._engine.elastic_forces(x), -g, rtol=1e-5, atol=1e-6 * np.abs(g).max())


def test_bending_hessian_is_constant_and_matches_finite_differences(rng):
    V, T = small_sheet(4)
    sim = make_sim(V, T, BENDING_ONLY)
    x1, x2 = deformed(V, rng, 0.05), deformed(V, rng, 0.05)
    K1 = sim._engine.stiffness(x1)
    K2 = sim._engine.stiffness(x2)
    np.testing.assert_allclose(K1, K2, atol=1e-8 * np.abs(K1).max())
    J = fd_jacobian(sim._engine.elastic_forces, x1)
    np.testing.assert_allclose(-J, K1, atol=1e-5 * np.abs(K1).max())


def test_flat_and_rigid_states_store_no_bending_energy(rng):
    V, T = small_sheet(6)
    sim = make_sim(V, T, BENDING_ONLY)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    assert sim._engine.elastic_energy(V @ q.T + 1.0) < 1e-20


def equilateral_sheet(n, size):
    a = size / (n - 1)
    rows = int(round(size / (a * np.sqrt(3) / 2))) + 1
    V = np.array([[i * a + (a / 2 if j % 2 else 0.0), j * a * np.sqrt(3) / 2, 0.0] for j in range(rows) for i in range(n)])
    T = []
    for j in range(rows - 1):
        for i in range(n - 1):
            p, q, r, s = j * n + i, j * n + i + 1, (j + 1) * n + i, (j + 1) * n + i + 1
            T += [[p, q, r], [q, s, r]] if j % 2 == 0 else [[p, q, s], [p, s, r]]
    return V, np.array(T)


@pytest.mark.parametrize("angle_deg", [0, 30, 45, 90])
def test_cylinder_stores_plate_energy(angle_deg):
    """A sheet rolled isometrically onto a cylinder of curvature kappa stores (B/2) kappa^2 A
    (Kirchhoff plate, cylindrical bending), whatever the roll direction."""
    V, T = equilateral_sheet(41, 0.2)
    sim = make_sim(V, T, BENDING_ONLY)
    kappa, c, s = 5.0, np.cos(np.radians(angle_deg)), np.sin(np.radians(angle_deg))
    u, w = V[:, 0] * c + V[:, 1] * s, -V[:, 0] * s + V[:, 1] * c
    r = 1.0 / kappa
    X = np.c_[r * np.sin(u / r) * c - w * s, r * np.sin(u / r) * s + w * c, r * (1 - np.cos(u / r))]
    area = 0.5 * np.abs(np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]])[:, 2]).sum()
    bending = sim._engine.elastic_energy(X) - make_sim(V, T, muslin.Material(
        youngs_modulus_pa=1e-9, bending_stiffness_nm=0.0))._engine.elastic_energy(X)
    # Boundary hinges are missing, so the discrete energy is slightly low on a finite sheet.
    assert bending == pytest.approx(0.5 * B * kappa ** 2 * area, rel=0.04)
