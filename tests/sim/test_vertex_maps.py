"""Soft pins and per-vertex maps (issue 14, item 4): what a user sees, against analytic laws and
equivalent uniform materials.

- A soft pin is a goal spring k = w * pin_stiffness_n_m inside the implicit solve: a cloth hanging
  from one soft pin settles m_total g / k below its target (static balance), however stiff the
  spring; weight 1 is an exact pin, weight 0 a free vertex; animated targets drive soft pins.
- membrane / bending / mass maps of a uniform value equal the material scaled by that value; a
  bending map of 0.1 sags a cantilever more; a mass map changes the masses and the sag.
- rest_length_scale 0.9 (1.1) makes a free ring rest 10% shorter (longer).
- Bad maps raise ValueError naming the cloth and the map.
"""
import math

import numpy as np
import pytest

import muslin
from muslin.checkpoint import load_checkpoint, save_checkpoint
from muslin.scenes import grid_sheet
from tests.helpers.simhelpers import isotropic_cotton

G = 9.81
QUIET = dict(self_collision=False, air_drag=3.0)  # strong drag: settles fast, no force at rest


def hanging_sheet(n=4, size=0.1):
    """A vertical sheet (xz plane) and the index of its top-centre-most vertex."""
    V, T = grid_sheet(size, size, n, n, plane="xz")
    top = np.flatnonzero(np.isclose(V[:, 2], V[:, 2].max()))
    return V, T, int(top[len(top) // 2])


def settle(sim, frames=72, targets=None):
    for _ in range(frames):
        sim.advance_frame(targets)


@pytest.mark.parametrize("weight, stiffness", [(0.3, 2.0), (0.5, 5.0), (0.99, 1e6)])
def test_a_cloth_on_one_soft_pin_hangs_m_g_over_k_below_its_target(weight, stiffness):
    """Static balance: the spring carries the whole cloth's weight, k d = M g.  k = 1e6 N/m on a
    1.5 g cloth (k / m ~ 1e9 s^-2, far beyond what an explicit spring survives at dt = 1/120 s)
    sags ~15 nm: the spring is in the implicit solve."""
    V, T, pin = hanging_sheet()
    cloth = muslin.Cloth(V, T, "cotton", pinned=[pin], pin_weights=[weight], pin_stiffness_n_m=stiffness)
    sim = muslin.Simulator(cloth, **QUIET)
    settle(sim)
    k = weight * stiffness
    expected = sim.vertex_masses().sum() * G / k
    d = V[pin] - sim.positions()[pin]
    assert sim.kinetic_energy() < 1e-12
    assert d[2] == pytest.approx(expected, rel=5e-3, abs=1e-9)
    assert abs(d[0]) < 1e-3 * max(expected, 1e-6) + 1e-9 and abs(d[1]) < 1e-3 * max(expected, 1e-6) + 1e-9


def test_a_mass_map_changes_the_vertex_masses_and_the_sag():
    V, T, pin = hanging_sheet()
    scale = np.linspace(1.0, 3.0, len(V))
    plain = muslin.Simulator(muslin.Cloth(V, T, pinned=[pin], pin_weights=[0.5], pin_stiffness_n_m=4.0), **QUIET)
    heavy = muslin.Simulator(muslin.Cloth(V, T, pinned=[pin], pin_weights=[0.5], pin_stiffness_n_m=4.0,
                                          mass_scale=scale), **QUIET)
    np.testing.assert_allclose(heavy.vertex_masses(), plain.vertex_masses() * scale, rtol=1e-14)
    settle(plain)
    settle(heavy)
    sag = [V[pin, 2] - s.positions()[pin, 2] for s in (plain, heavy)]
    assert sag[1] / sag[0] == pytest.approx(heavy.vertex_masses().sum() / plain.vertex_masses().sum(), rel=5e-3)


def test_weight_one_is_an_exact_pin_and_weight_zero_a_free_vertex():
    V, T = grid_sheet(0.2, 0.2, 5, 5, plane="xy")
    corners = [0, 4]
    exact = muslin.Simulator(muslin.Cloth(V, T, pinned=corners), self_collision=False)
    weighted = muslin.Simulator(muslin.Cloth(V, T, pinned=corners, pin_weights=[1.0, 1.0]), self_collision=False)
    free = muslin.Simulator(muslin.Cloth(V, T), self_collision=False)
    zero = muslin.Simulator(muslin.Cloth(V, T, pinned=corners, pin_weights=[0.0, 0.0]), self_collision=False)
    for _ in range(6):
        for s in (exact, weighted, free, zero):
            s.advance_frame()
    assert np.array_equal(weighted.positions(), exact.positions())
    assert np.array_equal(weighted.positions()[corners], V[corners])
    assert np.array_equal(zero.positions(), free.positions())
    assert free.positions()[corners, 2].max() < -0.05  # it fell


def test_a_soft_pin_follows_its_animated_target():
    """Targets moving 10 cm along x over a second: the soft pin ends m g / k below the final target."""
    V, T, pin = hanging_sheet()
    sim = muslin.Simulator(muslin.Cloth(V, T, pinned=[pin], pin_weights=[0.5], pin_stiffness_n_m=4.0), **QUIET)
    for f in range(1, 25):
        sim.advance_frame(V[[pin]] + [0.1 * f / 24, 0.0, 0.0])
    np.testing.assert_array_equal(sim.pin_targets(), V[[pin]] + [0.1, 0.0, 0.0])
    settle(sim, 72)  # no new targets: the spring keeps aiming at the last one
    expected = sim.vertex_masses().sum() * G / 2.0
    np.testing.assert_allclose(sim.positions()[pin], V[pin] + [0.1, 0.0, -expected], atol=5e-3 * expected)


def test_soft_pins_and_maps_are_bit_identical_for_any_thread_count_and_across_a_checkpoint(tmp_path):
    V, T = grid_sheet(0.3, 0.3, 9, 9, plane="xy")
    rng = np.random.default_rng(3)
    pins = np.arange(9)
    cloth = muslin.Cloth(V, T, "cotton", pinned=pins, pin_weights=np.linspace(0.0, 1.0, 9), pin_stiffness_n_m=20.0,
                         membrane_scale=rng.uniform(0.5, 2.0, len(V)), bending_scale=rng.uniform(0.1, 2.0, len(V)),
                         mass_scale=rng.uniform(0.5, 2.0, len(V)), rest_length_scale=rng.uniform(0.95, 1.05, len(V)))
    targets = [V[pins] + [0.0, 0.01 * f, 0.005 * f] for f in range(1, 7)]

    def run(threads, frames):
        sim = muslin.Simulator(cloth, threads=threads, partitions=2)
        for f in frames:
            sim.advance_frame(targets[f] if f < 3 else None)
        return sim

    one, two = run(1, range(6)), run(2, range(6))
    assert np.array_equal(one.positions(), two.positions())
    half = run(1, range(3))
    save_checkpoint(tmp_path / "c.npz", half.state(), 3)
    state, _ = load_checkpoint(tmp_path / "c.npz")
    resumed = muslin.Simulator(cloth, threads=2, partitions=2)
    resumed.restore_state(state)
    for f in range(3, 6):
        resumed.advance_frame(None)
    assert np.array_equal(resumed.positions(), one.positions())


def test_uniform_maps_equal_the_scaled_material():
    """A map of one value everywhere is the material with that factor (to round-off)."""
    V, T = grid_sheet(0.2, 0.2, 6, 6, plane="xy")
    base = muslin.Material.preset("cotton")
    x = V + np.random.default_rng(1).normal(scale=0.01, size=V.shape)

    def scaled(**fields):
        m = muslin.Material.preset("cotton")
        for name, factor in fields.items():
            setattr(m, name, getattr(base, name) * factor)
        return m

    n = len(V)
    for kwargs, material in (
        # The cotton preset is orthotropic: its membrane stiffness is warp, weft and shear.
        (dict(membrane_scale=np.full(n, 0.3)),
         scaled(warp_stiffness_n_m=0.3, weft_stiffness_n_m=0.3, shear_stiffness_n_m=0.3)),
        (dict(bending_scale=np.full(n, 0.1)), scaled(bending_stiffness_n_m=0.1)),
    ):
        mapped = muslin.Simulator(muslin.Cloth(V, T, base, **kwargs))
        reference = muslin.Simulator(muslin.Cloth(V, T, material))
        f, g = mapped._engine.elastic_forces(x), reference._engine.elastic_forces(x)
        np.testing.assert_allclose(f, g, rtol=1e-10, atol=1e-12 * np.abs(g).max())
        assert mapped._engine.elastic_energy(x) == pytest.approx(reference._engine.elastic_energy(x), rel=1e-10)
    iso = isotropic_cotton()
    stiff = isotropic_cotton()
    stiff.youngs_modulus_pa *= 0.3  # an isotropic membrane: E alone
    mapped = muslin.Simulator(muslin.Cloth(V, T, iso, membrane_scale=np.full(n, 0.3)))
    reference = muslin.Simulator(muslin.Cloth(V, T, stiff))
    np.testing.assert_allclose(mapped._engine.elastic_forces(x), reference._engine.elastic_forces(x), rtol=1e-10,
                               atol=1e-12 * np.abs(reference._engine.elastic_forces(x)).max())
    mapped = muslin.Simulator(muslin.Cloth(V, T, base, mass_scale=np.full(n, 2.5)))
    reference = muslin.Simulator(muslin.Cloth(V, T, scaled(density_kg_m2=2.5)))
    np.testing.assert_allclose(mapped.vertex_masses(), reference.vertex_masses(), rtol=1e-14)


def cantilever(bending_scale=None):
    """A 6 cm x 2 cm strip clamped along its first two columns, stiff enough to stay near-linear."""
    V, T = grid_sheet(0.06, 0.02, 13, 5, plane="xy")
    clamped = np.flatnonzero(V[:, 0] < 0.006)
    material = muslin.Material(bending_stiffness_n_m=2e-4)
    cloth = muslin.Cloth(V, T, material, pinned=clamped,
                         bending_scale=None if bending_scale is None else np.full(len(V), bending_scale))
    sim = muslin.Simulator(cloth, **QUIET)
    settle(sim, 48)
    return V[:, 2].max() - sim.positions()[:, 2].min()


def test_a_bending_map_of_a_tenth_sags_a_cantilever_more():
    """Linear plate theory: the tip deflection of a clamped strip under its weight is q L^4 / (8 B),
    so a tenth of the bending stiffness sags it up to 10x (less once the deflection is large)."""
    stiff, soft = cantilever(1.0), cantilever(0.1)
    free_length, q, B = 0.06 - 0.005, 0.15 * G, 2e-4
    assert stiff == pytest.approx(q * free_length**4 / (8 * B), rel=0.1)
    assert 4.0 < soft / stiff <= 10.5


def tube(radius=0.05, height=0.03, around=32, rows=4):
    """An open cylinder (a waistband ring) around z, consistently wound."""
    theta = 2 * math.pi * np.arange(around) / around
    z = np.linspace(0.0, height, rows)
    V = np.array([(radius * math.cos(t), radius * math.sin(t), h) for h in z for t in theta])
    T = []
    for j in range(rows - 1):
        for i in range(around):
            a, b = j * around + i, j * around + (i + 1) % around
            c, d = a + around, b + around
            T += [(a, b, d), (a, d, c)]
    return V, np.array(T, dtype=np.int32)


def mean_radius(x):
    return float(np.linalg.norm(x[:, :2] - x[:, :2].mean(axis=0), axis=1).mean())


@pytest.mark.parametrize("scale", [0.9, 1.1])
def test_a_ring_with_rest_length_scale_rests_that_much_shorter_or_longer(scale):
    V, T = tube()
    cloth = muslin.Cloth(V, T, "cotton", rest_length_scale=np.full(len(V), scale))
    sim = muslin.Simulator(cloth, gravity=(0.0, 0.0, 0.0), **QUIET)
    settle(sim, 48)
    assert sim.kinetic_energy() < 1e-10
    assert mean_radius(sim.positions()) / mean_radius(V) == pytest.approx(scale, abs=0.01)


def test_only_the_mapped_band_shrinks():
    """A shrink of 0.9 on the top row of a tube (a waistband) tightens the top, not the bottom."""
    V, T = tube(rows=6, height=0.06)
    scale = np.where(np.isclose(V[:, 2], V[:, 2].max()), 0.9, 1.0)
    sim = muslin.Simulator(muslin.Cloth(V, T, "cotton", rest_length_scale=scale), gravity=(0.0, 0.0, 0.0), **QUIET)
    settle(sim, 48)
    x = sim.positions()
    top, bottom = np.isclose(V[:, 2], V[:, 2].max()), np.isclose(V[:, 2], 0.0)
    r0 = mean_radius(V)
    assert mean_radius(x[top]) / r0 < 0.96
    assert mean_radius(x[bottom]) / r0 > 0.97


@pytest.mark.parametrize("kwargs, pattern", [
    (dict(membrane_scale=np.ones(5)), r"cloth 'skirt'.*membrane_scale.*shape \(16,\)"),
    (dict(bending_scale=np.r_[np.ones(15), np.nan]), r"cloth 'skirt'.*bending_scale\[15\]"),
    (dict(membrane_scale=np.r_[np.ones(15), -1.0]), r"'skirt'.*membrane_scale\[15\] = -1 is outside"),
    (dict(mass_scale=np.zeros(16)), r"'skirt'.*mass_scale\[0\] = 0 is outside"),
    (dict(rest_length_scale=np.full(16, 0.1)), r"'skirt'.*rest_length_scale\[0\] = 0.1 is outside"),
    (dict(bending_scale=np.full(16, 1e4)), r"'skirt'.*bending_scale\[0\] = 10000 is outside"),
    (dict(pinned=[0, 1], pin_weights=[0.5]), r"cloth 'skirt'.*pin_weights.*shape \(2,\)"),
    (dict(pinned=[0, 1], pin_weights=[0.5, 1.5]), r"'skirt'.*pin_weights\[1\] = 1.5 is outside"),
    (dict(pinned=[0], pin_weights=[0.5], pin_stiffness_n_m=-1.0), r"'skirt'.*pin_stiffness"),
])
def test_bad_maps_raise_value_error_naming_the_cloth_and_the_map(kwargs, pattern):
    V, T = grid_sheet(0.1, 0.1, 4, 4, plane="xy")
    with pytest.raises(ValueError, match=pattern):
        muslin.Simulator(muslin.Cloth(V, T, name="skirt", **kwargs))
