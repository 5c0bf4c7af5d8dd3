"""Wind and pressure (issue 14, item 6): wind is the air's velocity in the drag law, so a free sheet
comes to move with it exactly as implicit Euler integrates m dv/dt = c A (w - v); a pinned sheet
blows in its direction; pressure inflates a closed sphere to the radius membrane theory gives."""
import math

import numpy as np
import pytest

import muslin
from muslin.scenes import grid_sheet
from tests.helpers.collider_meshes import icosphere


def test_a_free_sheet_takes_the_winds_velocity_as_implicit_euler_integrates_the_drag():
    """No gravity, no elastic force (rigid translation): each vertex obeys m dv = h c A (w - v1),
    i.e. v_n = w (1 - (1 + h c / rho)^-n) with rho = m / A (the lumped mass and area agree)."""
    V, T = grid_sheet(0.2, 0.2, 5, 5, plane="xy")
    wind = np.array([1.5, -0.5, 0.25])
    sim = muslin.Simulator(muslin.Cloth(V, T, "cotton"), gravity=(0, 0, 0), air_drag=0.5, self_collision=False,
                           cg_tolerance=1e-10, precision="float64")
    sim.set_wind(wind)
    for _ in range(12):
        sim.advance_frame()
    n, h, rho = sim.step_count, sim.dt, muslin.Material.preset("cotton").density_kg_m2
    expected = wind * (1.0 - (1.0 + h * 0.5 / rho) ** -n)
    np.testing.assert_allclose(sim.velocities(), np.broadcast_to(expected, V.shape), rtol=1e-6)
    sim.set_wind(None)   # still air again: the drag slows it down
    before = np.linalg.norm(sim.velocities()[0])
    sim.advance_frame()
    assert np.linalg.norm(sim.velocities()[0]) < before


def test_wind_blows_a_hanging_sheet_in_its_direction_and_is_thread_independent():
    V, T = grid_sheet(0.3, 0.3, 7, 7, plane="xz")
    top = np.flatnonzero(np.isclose(V[:, 2], V[:, 2].max()))

    def blown(wind, threads=1):
        sim = muslin.Simulator(muslin.Cloth(V, T, "cotton", pinned=top), threads=threads, partitions=2,
                               self_collision=False, air_drag=2.0)
        sim.set_wind(wind)
        for _ in range(24):
            sim.advance_frame()
        return np.array(sim.positions())

    still = blown(None)
    along_y = blown((0.0, 3.0, 0.0))
    against = blown((0.0, -3.0, 0.0))
    assert (along_y[:, 1] - still[:, 1]).mean() > 0.02
    assert (against[:, 1] - still[:, 1]).mean() < -0.02
    assert np.array_equal(blown((0.0, 3.0, 0.0), threads=2), along_y)


def test_pressure_inflates_a_closed_sphere_to_the_membrane_theory_radius():
    """A sphere of radius R0 under gauge pressure p carries the equibiaxial tension p R / 2 =
    E h eps / (1 - nu) (plane stress), R = R0 (1 + eps): eps = a / (1 - a), a = p R0 (1 - nu) / (2 E h)."""
    R0, p = 0.1, 1000.0
    V, T = icosphere(R0)
    assert np.all(np.einsum("ij,ij->i", np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]]), V[T[:, 0]]) > 0)
    material = muslin.Material.preset("cotton")
    sim = muslin.Simulator(muslin.Cloth(V, T, material, pressure_pa=p), gravity=(0, 0, 0), air_drag=5.0,
                           self_collision=False, strain_limit=0.0)
    for _ in range(48):
        sim.advance_frame()
    a = p * R0 * (1 - material.poisson_ratio) / (2 * material.youngs_modulus_pa * material.thickness_m)
    radius = np.linalg.norm(sim.positions(), axis=1).mean()
    assert radius / R0 - 1.0 == pytest.approx(a / (1 - a), rel=0.05)
    assert sim.kinetic_energy() < 1e-9
    flat = muslin.Simulator(muslin.Cloth(V, T, material), gravity=(0, 0, 0), self_collision=False)
    for _ in range(4):
        flat.advance_frame()
    np.testing.assert_allclose(np.linalg.norm(flat.positions(), axis=1), R0, rtol=1e-9)   # no pressure: at rest


def test_bad_wind_and_pressure_raise_value_error():
    V, T = grid_sheet(0.1, 0.1, 3, 3, plane="xy")
    sim = muslin.Simulator(muslin.Cloth(V, T), self_collision=False)
    with pytest.raises(ValueError, match="wind"):
        sim.set_wind(np.zeros((4, 3)))
    with pytest.raises(ValueError, match="NaN"):
        sim.set_wind((np.nan, 0.0, 0.0))
    with pytest.raises(ValueError, match=r"'sail'.*pressure"):
        muslin.Simulator(muslin.Cloth(V, T, name="sail", pressure_pa=math.inf))
