"""BDF2 (Simulator(integrator="bdf2")): second-order free fall against the exact recurrence, less
numerical damping than implicit Euler at a large step, rest, pins, collisions without crossings,
bit-identical threads and resumes."""
import numpy as np
import pytest

import muslin
from muslin.checkpoint import load_checkpoint, save_checkpoint
from muslin.intersections import count_intersections
from muslin.scenes import grid_sheet
from tests.helpers.collider_meshes import icosphere
from tests.helpers.simhelpers import isotropic_cotton, make_sim, small_sheet

G = -9.81


def bdf2_free_fall(h, steps):
    """Height of a point falling from rest under g by the BDF2 recurrence, started from the exact
    previous step of that motion (x_1 = g h^2 / 2, v_1 = -g h)."""
    x_prev, v_prev, x, v = 0.5 * G * h * h, -G * h, 0.0, 0.0
    for _ in range(steps):
        v_next = (4 * v - v_prev) / 3 + (2 * h / 3) * G
        x_next = (4 * x - x_prev) / 3 + (2 * h / 3) * v_next
        x_prev, v_prev, x, v = x, v, x_next, v_next
    return x


def test_free_fall_follows_the_bdf2_recurrence_and_is_exact_for_uniform_acceleration():
    V, T = small_sheet(6)
    for dt in (1 / 50, 1 / 100):
        sim = make_sim(V, T, "cotton", dt=dt, air_drag=0.0, cg_tolerance=1e-13, precision="float64",
                       integrator="bdf2")
        steps = int(round(0.5 / dt))
        for _ in range(steps):
            sim.step()
        drop = sim.positions()[:, 2] - V[:, 2]
        np.testing.assert_allclose(drop, bdf2_free_fall(dt, steps), rtol=0, atol=1e-9)
        np.testing.assert_allclose(sim.positions()[:, :2], V[:, :2], rtol=0, atol=1e-9)
        # A second-order method started on the motion is exact on a parabola (implicit Euler is
        # g h t / 2 off: test_integrator).
        assert drop[0] == pytest.approx(0.5 * G * 0.25, abs=1e-9)


def _swing(integrator, dt, t_end=0.1):
    """A 0.3 m silk sheet held along one edge, released horizontal, after its first 0.1 s of
    swinging down (smooth motion: no fold yet)."""
    n = 9
    V, T = grid_sheet(0.3, 0.3, n, n, plane="xy")
    sim = muslin.Simulator(muslin.Cloth(V, T, "silk", pinned=np.where(V[:, 1] < 1e-9)[0]), dt=dt, substeps=1,
                           air_drag=0.0, self_collision=False, integrator=integrator, precision="float64",
                           cg_tolerance=1e-12, strain_limit=0.0)
    for _ in range(int(round(t_end / dt))):
        sim.step()
    return sim.positions().copy()


def test_bdf2_converges_at_second_order_where_implicit_euler_converges_at_first():
    """Errors against a 1/7680 s run at 1/240, 1/480 and 1/960 s: implicit Euler's halve with the
    step, BDF2's fall about fourfold (measured 2.0, 2.0 against 4.3, 5.0).  Once the cloth folds,
    neither converges this cleanly: see docs/benchmarks.md, "BDF2"."""
    reference = _swing("bdf2", 1 / 7680)
    errors = {integrator: [np.abs(_swing(integrator, dt) - reference).max() for dt in (1 / 240, 1 / 480, 1 / 960)]
              for integrator in ("implicit_euler", "bdf2")}
    euler, bdf2 = errors["implicit_euler"], errors["bdf2"]
    assert 1.7 < euler[0] / euler[1] < 2.5 and 1.7 < euler[1] / euler[2] < 2.5, euler
    assert bdf2[0] / bdf2[1] > 3.5 and bdf2[1] / bdf2[2] > 3.5, bdf2
    assert bdf2[2] < 0.5 * euler[2]


def test_a_sheet_hanging_from_two_corners_comes_to_rest_with_bdf2():
    n = 21
    V, T = grid_sheet(1.0, 1.0, n, n, origin=(0, 0, 1), plane="xy")
    sim = muslin.Simulator(muslin.Cloth(V, T, isotropic_cotton(), pinned=[n * (n - 1), n * n - 1]), threads=2,
                           integrator="bdf2")
    for _ in range(8 * 24):
        sim.advance_frame()
    assert np.linalg.norm(sim.velocities(), axis=1).max() < 1e-3
    assert sim.positions()[:, 2].min() < 0.3  # it hangs, it did not stick


def test_animated_pins_land_exactly_on_their_targets_with_bdf2():
    V, T = small_sheet(7)
    pins = np.array([0, 6])
    sim = make_sim(V, T, "silk", pinned=pins, substeps=5, integrator="bdf2")
    for step in range(20):
        target = V[pins] + np.array([0.1 * np.sin(0.3 * step), 0.05 * step / 20, 0.02 * np.cos(0.2 * step)])
        sim.step(pin_targets=target)
        np.testing.assert_array_equal(sim.positions()[pins], target)
    free = np.setdiff1d(np.arange(len(V)), pins)
    assert np.abs(sim.positions()[free] - V[free]).max() > 1e-3


def _drop(integrator, threads=2, frames=24):
    n = 21
    V, T = grid_sheet(0.4, 0.4, n, n, origin=(-0.2, -0.2, 0.2), plane="xy")
    S, F = icosphere(0.12, 3)
    sim = muslin.Simulator(muslin.Cloth(V, T, "cotton"), threads=threads, integrator=integrator,
                           colliders=[muslin.Collider(S, F, contact_distance_m=0.005, friction=0.3)])
    return sim, T, (S, F), frames


def test_bdf2_drapes_a_sheet_on_a_sphere_without_any_crossing():
    sim, T, sphere, frames = _drop("bdf2")
    for _ in range(frames):
        sim.advance_frame()
        c = count_intersections(np.asarray(sim.positions(), np.float64), T, [sphere])
        assert c["self"] == 0 and c["colliders"] == 0
    assert sim.positions()[:, 2].min() < 0.0  # it draped over the sphere's sides


def test_bdf2_is_bit_identical_for_any_thread_count_and_after_a_resume(tmp_path):
    runs = []
    for threads in (1, 2, 3):
        sim, _, _, _ = _drop("bdf2", threads=threads)
        for _ in range(8):
            sim.advance_frame()
        runs.append(sim.positions().copy())
    np.testing.assert_array_equal(runs[0], runs[1])
    np.testing.assert_array_equal(runs[0], runs[2])
    first, _, _, _ = _drop("bdf2")
    for _ in range(4):
        first.advance_frame()
    state = first.state()
    assert {"bdf2_positions", "bdf2_velocities", "bdf2_forces"} <= set(state)
    save_checkpoint(tmp_path / "bdf2.npz", state, frame=4)
    loaded, frame = load_checkpoint(tmp_path / "bdf2.npz")
    resumed, _, _, _ = _drop("bdf2")
    resumed.restore_state(loaded)
    for _ in range(4):
        first.advance_frame()
        resumed.advance_frame()
    np.testing.assert_array_equal(resumed.positions(), first.positions())
    np.testing.assert_array_equal(resumed.positions(), runs[0])


def test_implicit_euler_states_carry_no_bdf2_history_and_the_integrator_is_checked():
    sim = make_sim(*small_sheet(4), "cotton")
    sim.advance_frame()
    assert not any(key.startswith("bdf2") for key in sim.state())
    with pytest.raises(ValueError, match="bdf2"):
        make_sim(*small_sheet(4), "cotton", integrator="rk4")
    bdf2 = make_sim(*small_sheet(4), "cotton", integrator="bdf2")
    bdf2.advance_frame()
    state = bdf2.state()
    state["bdf2_forces"] = state["bdf2_forces"][:-1]
    with pytest.raises(ValueError, match="BDF2 history"):
        make_sim(*small_sheet(4), "cotton", integrator="bdf2").restore_state(state)


def test_bdf2_refuses_seams_with_a_clear_error():
    """Measured: the seam springs, which implicit Euler closes in a frame, swing and bounce off the
    other panel under BDF2 (gap 30 -> 9 -> 62 mm with self-collision), and the seam did not weld in
    8 frames."""
    from tests.sim.test_seams import N, two_squares
    V, F, seam = two_squares()
    with pytest.raises(ValueError, match="implicit_euler"):
        muslin.Simulator(muslin.Cloth(V, F, pinned=[N * (N + 1)], seams=[seam]), integrator="bdf2")
