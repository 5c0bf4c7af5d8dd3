"""Air drag per material with a normal and a tangential part (issue 12 item 5), taken implicitly.

Reference: a free flat sheet in a uniform wind moves rigidly (no elastic force), so each vertex of
mass rho A obeys the linearized implicit Euler step (m + h c A) dv = h c A (w - v) per direction:
v_k - w = (v_0 - w) / (1 + h c / rho)^k, with c the normal coefficient along the sheet's normal and
the tangential one in its plane.  Materials without drag of their own use the simulator's isotropic
air_drag, and an air_drag given to the simulator overrides every material."""
import numpy as np
import pytest

import muslin
from muslin.scenes import grid_sheet
from tests.helpers.simhelpers import random_rotation

RHO, CN, CT = 0.2, 1.5, 0.1


def draggy(**drag):
    return muslin.Material(density_kg_m2=RHO, **drag)


def expected_velocity(wind, normal, cn, ct, steps, dt):
    """Mean velocity after `steps` implicit steps from rest, split along the normal and in-plane."""
    along = (wind @ normal) * normal
    plane = wind - along
    gain = lambda c: 1.0 - (1.0 / (1.0 + dt * c / RHO)) ** steps
    return along * gain(cn) + plane * gain(ct)


def run_in_wind(material, wind, rotation=np.eye(3), steps=12, **sim_kwargs):
    V, T = grid_sheet(0.4, 0.4, 7, 7, plane="xy")
    V = V @ rotation.T
    sim = muslin.Simulator(muslin.Cloth(V, T, material), gravity=(0, 0, 0), self_collision=False,
                           cg_tolerance=1e-10, precision="float64", **sim_kwargs)
    sim.set_wind(np.asarray(wind, float))
    for _ in range(steps):
        sim.step()
    return sim, sim.velocities(0).mean(axis=0), rotation @ [0.0, 0.0, 1.0]


@pytest.mark.parametrize("wind", [(0, 0, 1.0), (1.0, 0, 0), (0.6, -0.3, 0.8)])
def test_drag_acts_with_the_normal_coefficient_along_the_normal_and_the_tangential_in_plane(wind, rng):
    rotation = random_rotation(rng)
    wind = rotation @ np.asarray(wind)
    sim, v, normal = run_in_wind(draggy(drag_normal_n_s_m3=CN, drag_tangential_n_s_m3=CT), wind, rotation)
    np.testing.assert_allclose(v, expected_velocity(wind, normal, CN, CT, 12, sim.dt), atol=1e-6)
    # Every vertex alike: the sheet moves rigidly (still flat, no elastic force).
    assert np.ptp(sim.velocities(0), axis=0).max() < 1e-6


def test_materials_without_own_drag_use_the_simulators_isotropic_drag():
    wind = np.array([0.3, 0.0, 1.0])
    sim, v, normal = run_in_wind(draggy(), wind)
    c = muslin.simulation.default_setting("air_drag")
    np.testing.assert_allclose(v, expected_velocity(wind, normal, c, c, 12, sim.dt), atol=1e-6)


def test_an_air_drag_given_to_the_simulator_overrides_the_materials():
    wind = np.array([0.3, 0.0, 1.0])
    own = draggy(drag_normal_n_s_m3=CN, drag_tangential_n_s_m3=CT)
    sim, v, normal = run_in_wind(own, wind, air_drag=2.0)
    _, v_plain, _ = run_in_wind(draggy(), wind, air_drag=2.0)
    np.testing.assert_allclose(v, expected_velocity(wind, normal, 2.0, 2.0, 12, sim.dt), atol=1e-6)
    np.testing.assert_array_equal(v, v_plain)  # the isotropic path, bit for bit


def test_a_sheet_falls_faster_edge_on_than_flat():
    """Falling flat the normal drag brakes it; falling edge-on only the tangential one does."""
    def fall(plane):
        V, T = grid_sheet(0.3, 0.3, 7, 7, plane=plane)
        sim = muslin.Simulator(muslin.Cloth(V, T, draggy(drag_normal_n_s_m3=CN, drag_tangential_n_s_m3=CT)),
                               self_collision=False)
        for _ in range(12):
            sim.advance_frame()
        return -sim.velocities(0)[:, 2].mean()
    flat, edge_on = fall("xy"), fall("xz")
    terminal_flat = RHO * 9.81 / CN
    assert flat == pytest.approx(terminal_flat, rel=0.05)
    assert edge_on > 3 * flat


def test_anisotropic_drag_is_bit_identical_for_any_thread_count():
    runs = []
    for threads in (1, 3):
        V, T = grid_sheet(0.5, 0.5, 15, 15, origin=(0, 0, 1), plane="xz")
        sim = muslin.Simulator(muslin.Cloth(V, T, draggy(drag_normal_n_s_m3=CN, drag_tangential_n_s_m3=CT),
                                            pinned=[14 * 15, 15 * 15 - 1]),
                               threads=threads, partitions=3, self_collision=False)
        sim.set_wind(np.array([0.0, 2.0, 0.0]))
        for _ in range(3):
            sim.advance_frame()
        runs.append(sim.positions(0).copy())
    np.testing.assert_array_equal(runs[0], runs[1])


def test_drag_coefficients_are_validated():
    with pytest.raises(ValueError, match="set both"):
        muslin.Material(drag_normal_n_s_m3=1.0)
    with pytest.raises(ValueError, match="drag_normal_n_s_m3"):
        muslin.Material(drag_normal_n_s_m3=1e6, drag_tangential_n_s_m3=0.1)
    m = draggy(drag_normal_n_s_m3=CN, drag_tangential_n_s_m3=CT)
    assert (m.drag_normal_n_s_m3, m.drag_tangential_n_s_m3) == (CN, CT)
    assert muslin.Material().drag_normal_n_s_m3 is None
