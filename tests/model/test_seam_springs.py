"""Seam springs (issue 15): the zero-length spring's forces are -grad E, its Hessian is the
constant k [I -I; -I I] of finite differences, and its (a, b) blocks are in the step matrix."""
import numpy as np

import muslin
from tests.helpers.simhelpers import deformed, fd_gradient, fd_jacobian, flat_grid

# Membrane and bending negligible, so the checks see the seams alone.
SEAMS_ONLY = muslin.Material(youngs_modulus_pa=1e-9, bending_stiffness_n_m=0.0)


def two_panels():
    va, fa = flat_grid(2, 2, 0.1)
    V = np.concatenate([va, va + [0.15, 0.02, 0.01]])
    F = np.concatenate([fa, fa + len(va)])
    return V, F, [([2, 5, 8], [9, 12, 15])]


def test_seam_force_is_minus_energy_gradient_and_hessian_is_constant_and_exact(rng):
    V, F, seams = two_panels()
    k = 7.0
    sim = muslin.Simulator(muslin.Cloth(V, F, SEAMS_ONLY, seams=seams, seam_stiffness_n_m=k))
    engine = sim._engine
    x = deformed(V, rng, 0.02)
    g = fd_gradient(engine.elastic_energy, x)
    np.testing.assert_allclose(engine.elastic_forces(x), -g, rtol=1e-6, atol=1e-7 * np.abs(g).max())
    K1, K2 = engine.stiffness(x), engine.stiffness(deformed(V, rng, 0.05))
    np.testing.assert_allclose(K1, K2, atol=1e-9 * k)
    np.testing.assert_allclose(-fd_jacobian(engine.elastic_forces, x), K1, atol=1e-5 * k)
    # The energy is (k/2) sum |x_a - x_b|^2 (the membrane's share is ~1e-9 of it).
    pairs = np.concatenate([np.stack(s, axis=1) for s in seams])
    expected = 0.5 * k * ((x[pairs[:, 0]] - x[pairs[:, 1]]) ** 2).sum()
    np.testing.assert_allclose(engine.elastic_energy(x), expected, rtol=1e-6)
    for a, b in pairs:
        np.testing.assert_allclose(K1[3 * a:3 * a + 3, 3 * b:3 * b + 3], -k * np.eye(3), atol=1e-9 * k)


def test_without_seams_nothing_changes(rng):
    """A cloth with no seams has no seam term: the same energy as before seams existed (the
    two panels then are two unrelated squares)."""
    V, F, seams = two_panels()
    plain = muslin.Simulator(muslin.Cloth(V, F, "cotton"))._engine
    sewn = muslin.Simulator(muslin.Cloth(V, F, "cotton", seams=seams))._engine
    x = deformed(V, rng, 0.01)
    pairs = np.concatenate([np.stack(s, axis=1) for s in seams])
    k = muslin.simulation.DEFAULT_SEAM_STIFFNESS_N_M
    spring = 0.5 * k * ((x[pairs[:, 0]] - x[pairs[:, 1]]) ** 2).sum()
    np.testing.assert_allclose(sewn.elastic_energy(x) - plain.elastic_energy(x), spring, rtol=1e-9)
