"""Curved rest shapes: bending is measured against the rest shape (a collar keeps its form), the
rest term rotates with the cloth, its forces are -grad E, and flat rest shapes are unchanged."""
import math

import numpy as np
import pytest

import muslin
from muslin.bench.fidelity import patch_mesh, roll
from tests.helpers.simhelpers import fd_gradient, random_rotation

RADIUS = 0.02


def collar(h=0.004):
    """A half-cylinder of radius 2 cm (axis along y, opening downwards) and its flat development."""
    V, T = patch_mesh("checker", math.pi * RADIUS, h)
    V = V[:, :] * np.r_[1.0, 0.05 / (math.pi * RADIUS), 1.0]  # 5 cm along the axis
    V[:, 0] += math.pi * RADIUS / 2
    # roll() bends towards +z from x = 0: flip it to open downwards, centre the arch on x = 0.
    curved = roll(V, 1.0 / RADIUS, 0.0)
    curved[:, 2] = -curved[:, 2]
    curved[:, 0] -= RADIUS
    return V, curved, T


def test_curved_rest_forces_are_minus_energy_gradient(rng):
    flat, rest, T = collar(0.008)
    material = muslin.Material(youngs_modulus_pa=1e-9, bending_stiffness_n_m=2e-5)
    sim = muslin.Simulator(muslin.Cloth(rest, T, material))
    x = rest @ random_rotation(rng).T + 0.003 * rng.normal(size=rest.shape)
    g = fd_gradient(sim._engine.elastic_energy, x)
    np.testing.assert_allclose(sim._engine.elastic_forces(x), -g, rtol=1e-5, atol=1e-6 * np.abs(g).max())


def test_a_curved_rest_shape_moved_rigidly_stores_nothing_and_stays_put(rng):
    """Without gravity a collar placed anywhere, turned any way, stays within 1 mm of that placement
    (a rest term that did not rotate would push it back towards the modelled orientation)."""
    flat, rest, T = collar()
    q = random_rotation(rng)
    start = rest @ q.T + np.r_[0.1, -0.2, 0.3]
    sim = muslin.Simulator(muslin.Cloth(start, T, "cotton", rest_vertices=rest), gravity=(0.0, 0.0, 0.0))
    assert sim._engine.elastic_energy(start) < 1e-15
    for _ in range(24):
        sim.advance_frame()
    assert np.linalg.norm(sim.positions() - start, axis=1).max() < 1e-3


def test_a_collar_released_flat_springs_back_to_its_rest_curvature():
    """Started flat, a collar with a curved rest shape curls back to it (without gravity); with the
    flat rest shape of before, it would stay flat."""
    flat, rest, T = collar(0.005)
    sim = muslin.Simulator(muslin.Cloth(flat, T, muslin.Material(bending_stiffness_n_m=5e-5, damping_s=0.02),
                                        rest_vertices=rest), gravity=(0.0, 0.0, 0.0))
    for _ in range(48):
        sim.advance_frame()
    x = sim.positions()
    # Best rigid fit to the rest shape (Kabsch): the shape, not the placement, is compared.
    a, b = x - x.mean(axis=0), rest - rest.mean(axis=0)
    u, _, vt = np.linalg.svd(b.T @ a)
    d = np.sign(np.linalg.det(u @ vt))
    r = u @ np.diag([1, 1, d]) @ vt
    assert np.linalg.norm(b @ r - a, axis=1).max() < 0.1 * RADIUS


def test_a_pinned_collar_keeps_its_curvature_under_gravity():
    """Pinned along its crown, the collar under gravity keeps its arch: the two free edges stay
    about a diameter apart (with the flat rest shape of before, it springs open towards flat).
    Each half is a curved cantilever with rho g L^3 / B ~ 0.9 (a stiff interlined collar), so it
    sags a little, not a lot."""
    flat, rest, T = collar()
    crown = np.flatnonzero(np.isclose(flat[:, 0], np.median(np.unique(flat[:, 0]))))
    edges = [np.flatnonzero(np.isclose(flat[:, 0], flat[:, 0].min())),
             np.flatnonzero(np.isclose(flat[:, 0], flat[:, 0].max()))]

    def gap(rest_vertices):
        sim = muslin.Simulator(muslin.Cloth(rest, T, muslin.Material(density_kg_m2=0.15, bending_stiffness_n_m=5e-5),
                                            pinned=crown,
                                            rest_vertices=rest_vertices))
        # 2.5 s: at the default step (1/120 s) implicit Euler's damping slows the flat-rest collar's
        # springing open (after 1 s its gap is 3.5 cm, against 5.4 cm at 1/240 s; both reach 6.3 cm).
        for _ in range(60):
            sim.advance_frame()
        x = sim.positions()
        return abs(x[edges[0], 0].mean() - x[edges[1], 0].mean())

    curved_gap, flat_gap = gap(rest), gap(flat)
    assert curved_gap == pytest.approx(2 * RADIUS, rel=0.25)
    assert flat_gap > 0.75 * math.pi * RADIUS, (curved_gap, flat_gap)


def test_a_flat_rest_shape_given_explicitly_is_the_default():
    V, T = patch_mesh("one-way", 0.05, 0.01)
    x = roll(V, 20.0, 0.3)
    a = muslin.Simulator(muslin.Cloth(V, T))._engine
    b = muslin.Simulator(muslin.Cloth(V, T, rest_vertices=V.copy()))._engine
    assert a.elastic_energy(x) == b.elastic_energy(x)
    np.testing.assert_array_equal(a.elastic_forces(x), b.elastic_forces(x))


def test_starting_away_from_rest_starts_there():
    V, T = patch_mesh("one-way", 0.05, 0.01)
    start = V + np.r_[0.0, 0.0, 0.5]
    sim = muslin.Simulator(muslin.Cloth(start, T, rest_vertices=V))
    np.testing.assert_array_equal(sim.positions(), start)


@pytest.mark.parametrize("bad, error, match", [
    (lambda V: V[:-1], ValueError, "rest_vertices has shape"),
    (lambda V: np.where(np.arange(len(V))[:, None] == 3, np.nan, V), ValueError, "rest_vertices row 3"),
    (lambda V: V.astype(str), TypeError, "rest_vertices must be a numeric array"),
    (lambda V: V * np.r_[1.0, 0.0, 0.0], ValueError, "zero area in the rest shape"),
])
def test_bad_rest_shapes_raise_saying_what_to_fix(bad, error, match):
    V, T = patch_mesh("one-way", 0.05, 0.01)
    with pytest.raises(error, match=match):
        muslin.Simulator(muslin.Cloth(V, T, rest_vertices=bad(V)))


def test_the_checkpoint_scene_hash_includes_the_rest_shape():
    flat, rest, T = collar(0.008)
    a = muslin.Simulator(muslin.Cloth(flat, T))
    b = muslin.Simulator(muslin.Cloth(flat, T, rest_vertices=rest))
    assert a.state()["scene_hash"] != b.state()["scene_hash"]
    with pytest.raises(ValueError, match="another scene"):
        b.restore_state(a.state())


def test_curved_rest_step_matrix_is_constant_and_close_to_the_exact_hessian_at_rest(rng):
    """The step uses the constant quadratic part (rotation derivatives left out, as Projective
    Dynamics does): constant in x, and at rest within a few percent of the finite-difference Hessian
    (3.9% here, a coarse collar with spacing / radius = 0.4; it shrinks with the spacing)."""
    from tests.helpers.simhelpers import fd_jacobian
    flat, rest, T = collar(0.008)
    sim = muslin.Simulator(muslin.Cloth(rest, T, muslin.Material(youngs_modulus_pa=1e-9, bending_stiffness_n_m=2e-5)))
    K = sim._engine.stiffness(rest)
    # (the negligible membrane's co-rotated stiffness aside, ~1e-12 of it)
    np.testing.assert_allclose(K, sim._engine.stiffness(rest + 0.01 * rng.normal(size=rest.shape)),
                               atol=1e-10 * np.abs(K).max())
    J = -fd_jacobian(sim._engine.elastic_forces, rest)
    assert np.linalg.norm(K - J) < 0.06 * np.linalg.norm(J)
