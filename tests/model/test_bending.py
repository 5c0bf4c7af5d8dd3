"""Bending: force = -grad E, the flat-rest Hessian is constant and exact, the plate energy of a
rolled sheet in every direction and on every mesh, and the clamped strip's master curve."""
import math

import numpy as np
import pytest

import muslin
from muslin.bench.fidelity import REFERENCE_H_OVER_W, cantilever, patch_mesh, roll, strip_mesh
from tests.helpers.simhelpers import deformed, fd_gradient, fd_jacobian, make_sim, random_rotation, small_sheet

B = 2e-5
# Membrane made negligible so the checks see bending alone.
BENDING_ONLY = muslin.Material(youngs_modulus_pa=1e-9, bending_stiffness_n_m=B)
NO_BENDING = muslin.Material(youngs_modulus_pa=1e-9, bending_stiffness_n_m=0.0)


def bending_energy(V, T, X, rest=None):
    """Bending energy alone of positions X (the negligible membrane's share subtracted)."""
    def energy(material):
        return muslin.Simulator(muslin.Cloth(V, T, material, rest_vertices=rest))._engine.elastic_energy(X)
    return energy(BENDING_ONLY) - energy(NO_BENDING)


def test_bending_force_is_minus_energy_gradient(rng):
    V, T = small_sheet(5)
    sim = make_sim(V, T, BENDING_ONLY)
    x = deformed(V, rng, 0.03)
    g = fd_gradient(sim._engine.elastic_energy, x)
    np.testing.assert_allclose(sim._engine.elastic_forces(x), -g, rtol=1e-5, atol=1e-6 * np.abs(g).max())


def test_bending_hessian_is_constant_and_matches_finite_differences(rng):
    V, T = small_sheet(5)
    sim = make_sim(V, T, BENDING_ONLY)
    x1, x2 = deformed(V, rng, 0.05), deformed(V, rng, 0.05)
    K1 = sim._engine.stiffness(x1)
    K2 = sim._engine.stiffness(x2)
    np.testing.assert_allclose(K1, K2, atol=1e-8 * np.abs(K1).max())
    J = fd_jacobian(sim._engine.elastic_forces, x1)
    np.testing.assert_allclose(-J, K1, atol=1e-5 * np.abs(K1).max())


@pytest.mark.parametrize("kind", ["checker", "one-way", "equilateral", "checker-45"])
def test_flat_affine_and_rigid_states_store_no_bending_energy_and_feel_no_force(rng, kind):
    """Every in-plane (affine) deformation of the flat rest shape, moved rigidly, is bending-free:
    the boundary rows included (a one-sided cotangent row would pull a flat edge)."""
    V, T = strip_mesh(kind, 0.05, 0.02, 0.005, 0.0)
    sim = make_sim(V, T, BENDING_ONLY)
    stretch = np.eye(3)
    stretch[:2, :2] += 0.2 * rng.normal(size=(2, 2))
    X = V @ stretch.T @ random_rotation(rng).T + 1.0
    assert bending_energy(V, T, X) < 1e-18
    f = sim._engine.elastic_forces(X) - make_sim(V, T, NO_BENDING)._engine.elastic_forces(X)
    assert np.abs(f).max() < 1e-12


def test_a_crinkled_edge_costs_bending_energy():
    """Leaving boundary rows out would let an edge zig-zag at no bending energy; here the
    zig-zag of the edge row alone costs about what its curvature says."""
    V, T = patch_mesh("checker", 0.1, 0.005)
    edge = np.isclose(V[:, 1], V[:, 1].min())
    X = V.copy()
    X[edge, 2] = 1e-4 * (-1.0) ** np.round(V[edge, 0] / 0.005)
    # Curvature of the zig-zag ~ 4 a / h^2 along the edge over a band ~h/2 wide: order of magnitude.
    estimate = 0.5 * B * (4e-4 / 0.005 ** 2) ** 2 * 0.1 * 0.0025
    assert bending_energy(V, T, X) > 0.1 * estimate


@pytest.mark.parametrize("kind", ["checker", "one-way", "equilateral"])
@pytest.mark.parametrize("direction", range(8))
def test_rolled_sheet_stores_plate_energy_in_every_direction(kind, direction):
    """A sheet rolled isometrically onto a cylinder of curvature kappa stores (B/2) kappa^2 A
    (Kirchhoff plate, cylindrical bending), whatever the roll direction and triangulation; the
    former hinge model gave 1.49x (checker) and 2.97x (one-way) at 45 degrees."""
    V, T = patch_mesh(kind, 0.2, 0.005)
    kappa = 5.0
    X = roll(V, kappa, direction * math.pi / 8)
    area = 0.5 * np.abs(np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]])[:, 2]).sum()
    assert bending_energy(V, T, X) == pytest.approx(0.5 * B * kappa ** 2 * area, rel=0.03)


@pytest.mark.parametrize("kind", ["checker", "one-way"])
@pytest.mark.parametrize("gamma", [0.1, 1.0, 10.0, 100.0])
def test_heavy_cantilever_follows_the_master_curve(kind, gamma):
    """Tip drop over reach of a strip clamped horizontally under its own weight: H/W depends only
    on Gamma = rho g L^3 / B (elastica; Gamma/8 for small Gamma).  Static Newton solve on the full
    nonlinear energy, so B must mean N*m per unit width exactly."""
    result = cantilever(kind, gamma, 0.004)
    assert result["residual"] < 1e-5
    assert result["h_over_w"] == pytest.approx(REFERENCE_H_OVER_W[gamma], rel=0.05)
