"""Linearized implicit Euler: analytic free fall, settling, mesh convergence, pins, determinism."""
import numpy as np
import pytest

import muslin
from muslin.scenes import grid_sheet
from tests.helpers.simhelpers import isotropic_cotton, make_sim, small_sheet

G = -9.81


@pytest.mark.parametrize("precision, atol", [("float64", 1e-9), ("float32", 2e-6)])
def test_free_fall_follows_discrete_implicit_euler_and_half_g_t_squared(precision, atol):
    """Float32 matrix storage rounds the mass and breaks the exact translation null space of the
    stiffness at the 1e-7 level, hence the looser tolerance there."""
    V, T = small_sheet(6)
    heights = {}
    for dt in (1 / 100, 1 / 200):
        sim = make_sim(V, T, "cotton", dt=dt, air_drag=0.0, cg_tolerance=1e-13, precision=precision)
        steps = int(round(0.5 / dt))
        for _ in range(steps):
            sim.step()
        n = steps
        # Implicit Euler: v_n = n h g, x_n = x_0 + h^2 g n (n + 1) / 2, exactly, for every vertex.
        expected = V[:, 2] + dt * dt * G * n * (n + 1) / 2
        np.testing.assert_allclose(sim.positions()[:, 2], expected, rtol=0, atol=atol)
        np.testing.assert_allclose(sim.positions()[:, :2], V[:, :2], rtol=0, atol=atol)
        heights[dt] = sim.positions()[0, 2] - V[0, 2]
    t = 0.5
    errors = {dt: abs(h - 0.5 * G * t * t) for dt, h in heights.items()}
    for dt, err in errors.items():
        assert err == pytest.approx(0.5 * abs(G) * dt * t, abs=2 * atol)  # the O(dt) term
    assert errors[1 / 200] == pytest.approx(errors[1 / 100] / 2, abs=2 * atol)


def corner_pins(V, n, radius=0.07):
    c1, c2 = V[n * (n - 1)], V[n * n - 1]
    return np.where((np.linalg.norm(V - c1, axis=1) < radius) | (np.linalg.norm(V - c2, axis=1) < radius))[0]


def hang(material, n, frames=240):
    V, T = grid_sheet(0.5, 0.5, n, n, plane="xy")
    sim = make_sim(V, T, material, pinned=corner_pins(V, n), dt=1 / 120, substeps=4)
    energies = []
    for _ in range(frames):
        sim.advance_frame()
        energies.append(sim.kinetic_energy())
    return sim, np.array(energies)


def test_sheet_pinned_at_two_corners_comes_to_rest():
    sim, energies = hang("cotton", 9)
    assert np.isfinite(sim.positions()).all()
    assert energies.max() > 1e-2  # it really swung
    assert energies[-1] < 1e-8 * energies.max()
    assert sim.positions()[:, 2].min() < -0.4  # and hangs below its pins


@pytest.mark.parametrize("material", ["cotton", "jersey"])
def test_sag_converges_under_refinement(material):
    """Drop of the lowest point below the pins, for a mesh and its 4x refinement (same pinned
    regions): within 5%.  Jersey stretches visibly under its weight, so this checks that the
    membrane stiffness is mesh independent, not only the geometry."""
    coarse, _ = hang(material, 9)
    fine, _ = hang(material, 17)
    sag_coarse = -coarse.positions()[:, 2].min()
    sag_fine = -fine.positions()[:, 2].min()
    assert sag_fine == pytest.approx(sag_coarse, rel=0.05)


def test_animated_pins_land_exactly_on_their_targets():
    V, T = small_sheet(7)
    pins = np.array([0, 6])
    sim = make_sim(V, T, "silk", pinned=pins, substeps=5)
    for step in range(20):
        offset = np.array([0.1 * np.sin(0.3 * step), 0.05 * step / 20, 0.02 * np.cos(0.2 * step)])
        target = V[pins] + offset
        sim.step(pin_targets=target)
        np.testing.assert_array_equal(sim.positions()[pins], target)
    frame_target = V[pins] + [0.0, 0.0, 0.3]
    sim.advance_frame(pin_targets=frame_target)
    np.testing.assert_array_equal(sim.positions()[pins], frame_target)
    free = np.setdiff1d(np.arange(len(V)), pins)
    assert np.abs(sim.positions()[free] - V[free]).max() > 1e-3  # the rest of the cloth moved


def test_static_pins_do_not_move():
    V, T = small_sheet(7)
    pins = [0, 3, 6]
    sim = make_sim(V, T, "cotton", pinned=pins)
    for _ in range(3):
        sim.advance_frame()
    np.testing.assert_array_equal(sim.positions()[pins], V[pins])


def test_results_are_bit_identical_for_any_thread_count():
    V, T = grid_sheet(0.6, 0.6, 30, 30, plane="xy")
    runs = []
    for threads in (1, 2, 3):
        sim = make_sim(V, T, "cotton", pinned=[0, 29], threads=threads)
        for _ in range(3):
            sim.advance_frame()
        runs.append(sim.positions().copy())
    np.testing.assert_array_equal(runs[0], runs[1])
    np.testing.assert_array_equal(runs[0], runs[2])


def test_two_cloths_in_one_scene_match_separate_runs():
    V, T = small_sheet(6)
    a = muslin.Cloth(V, T, "cotton", pinned=[0], name="a")
    b = muslin.Cloth(V + [1.0, 0.0, 0.0], T, "denim", pinned=[5], name="b")
    # A tight solve in double precision, so the comparison sees the model, not CG's stopping point.
    exact = dict(cg_tolerance=1e-11, precision="float64")
    both = muslin.Simulator([a, b], **exact)
    alone = [muslin.Simulator(a, **exact), muslin.Simulator(b, **exact)]
    for sim in [both, *alone]:
        sim.advance_frame()
    np.testing.assert_allclose(both.positions(0), alone[0].positions(), atol=1e-10)
    np.testing.assert_allclose(both.positions(1), alone[1].positions(), atol=1e-10)
    targets = {1: np.array([[1.3, 0.3, 0.1]])}
    both.advance_frame(pin_targets=targets)
    np.testing.assert_array_equal(both.positions(1)[5], targets[1][0])


def test_positions_view_tracks_the_simulation_without_copies():
    V, T = small_sheet(5)
    sim = make_sim(V, T)
    view = sim.positions()
    before = view.copy()
    assert not view.flags.writeable
    sim.step()
    assert np.shares_memory(view, sim.positions())
    assert not np.array_equal(view, before)


def test_unstable_state_raises_simulation_error_naming_frame_and_step():
    V, T = small_sheet(5)
    sim = make_sim(V, T, substeps=4)
    sim.advance_frame()
    sim.step()
    good = sim.positions().copy()
    velocities = np.zeros((len(V), 3))
    velocities[3] = np.nan
    sim._engine.overwrite_positions_velocities_for_tests(good, velocities)
    with pytest.raises(muslin.SimulationError, match=r"frame 2, step 6 \(substep 2 of 4\).*vertex 3"):
        sim.step()
    np.testing.assert_array_equal(sim.positions(), good)  # last good state kept
    assert sim.step_count == 5


def test_runaway_motion_raises_simulation_error_before_it_turns_non_finite():
    """A free vertex beyond max_speed_m_s is a blown-up step, not a state to keep integrating
    (jersey once reached 1e70 m/s without an error: only inf/NaN were caught)."""
    V, T = small_sheet(5)
    # No strain limit: it would drag vertex 7's neighbours (vertex 0 first) along beyond the limit too.
    sim = make_sim(V, T, substeps=4, max_speed_m_s=50.0, strain_limit=0.0)
    sim.advance_frame()
    good = sim.positions().copy()
    velocities = np.zeros((len(V), 3))
    velocities[7] = [0.0, 0.0, 1e4]
    sim._engine.overwrite_positions_velocities_for_tests(good, velocities)
    with pytest.raises(muslin.SimulationError, match=r"frame 2, step 5 .*vertex 7 moves at .* m/s, beyond max_speed_m_s"):
        sim.step()
    np.testing.assert_array_equal(sim.positions(), good)


def test_fast_pins_are_not_runaway_motion():
    """Pinned vertices move as their targets say: a fully pinned sheet carried at 120 m/s is allowed."""
    V, T = small_sheet(5)
    everything = np.arange(len(V))
    sim = make_sim(V, T, pinned=everything, dt=1 / 240, substeps=2, max_speed_m_s=100.0)
    sim.advance_frame(pin_targets=V + [0.0, 0.0, 1.0])
    assert np.linalg.norm(sim.velocities(), axis=1).min() > 100.0


def test_a_solve_that_does_not_converge_raises_naming_frame_step_and_residual():
    """cg_max_iterations=1 used to leave the cloth at a wrong step with only a stats flag.  The sheet
    starts stretched 2% from its rest shape, so that the membrane drives the solve (a flat sheet at
    rest falls almost uniformly: one iteration can meet even 1e-10)."""
    V, T = small_sheet(20)
    start = V * 1.02
    sim = muslin.Simulator(muslin.Cloth(start, T, pinned=[0, 19], rest_vertices=V), substeps=2, cg_max_iterations=1,
                           cg_tolerance=1e-10)
    with pytest.raises(muslin.SimulationError, match=r"did not converge at frame 1, step 1 .*relative residual"):
        sim.step()
    np.testing.assert_array_equal(sim.positions(), start)
    assert sim.step_count == 0


def test_a_converged_step_meets_the_tolerance_in_the_true_residual():
    V, T = small_sheet(12)
    sim = make_sim(V, T, "silk", pinned=[0, 11], dt=1 / 960, substeps=4, cg_tolerance=1e-6)
    for _ in range(3):
        sim.advance_frame()
        stats = sim.stats()
        assert stats["cg_converged"] and stats["cg_residual"] <= 1e-6


def test_stats_report_phases_and_cg():
    V, T = small_sheet(8)
    sim = make_sim(V, T, pinned=[0])
    sim.advance_frame()
    s = sim.stats()
    for key in ("forces", "assembly", "pc_setup", "pc_apply", "spmv", "vector_ops", "solve", "step"):
        assert s[key] >= 0.0
    assert s["solve"] <= s["step"]
    assert s["cg_iterations"] >= 1 and s["cg_converged"] and s["cg_residual"] <= 1e-5
    assert s["total_steps"] == sim.substeps and s["total_seconds"] >= s["step"]


def max_speed_after(vertices, triangles, pinned, dt, seconds, material=None, threads=2):
    material = isotropic_cotton() if material is None else material
    sim = muslin.Simulator(muslin.Cloth(vertices, triangles, material, pinned=pinned), dt=dt,
                           substeps=int(round(1 / 24 / dt)), threads=threads)
    for _ in range(int(seconds * 24)):
        sim.advance_frame()
    return np.linalg.norm(sim.velocities(), axis=1).max()


@pytest.mark.parametrize("n, dt, seconds", [(21, 1 / 240, 7), (41, 1 / 240, 7), (41, 1 / 48, 7), (81, 1 / 48, 7)],
                         ids=["21x21-240Hz", "41x41-240Hz", "41x41-48Hz", "81x81-48Hz"])
def test_sheet_hanging_from_two_corners_comes_to_rest(n, dt, seconds):
    """A 1 m sheet held at two corners is stretched by its own weight; without the tension
    stiffness in the step's Jacobian its transverse modes were integrated explicitly and it still
    moved at 2-5 m/s after 20 s.  At rest means below 1 mm/s everywhere."""
    V, T = grid_sheet(1.0, 1.0, n, n, origin=(0, 0, 1), plane="xy")
    assert max_speed_after(V, T, [n * (n - 1), n * n - 1], dt, seconds) < 1e-3


def test_demo_sheet_comes_to_rest():
    """`muslin demo`'s 67x67 sheet (it moved at 8.3 m/s after 8 s before the tension stiffness)."""
    from muslin.scenes import pinned_sheet
    scene = pinned_sheet()
    assert max_speed_after(scene["vertices"], scene["triangles"], scene["pinned"], 1 / 48, 7) < 1e-3


@pytest.mark.parametrize("n", [21, 31])
def test_the_cotton_preset_hanging_from_two_corners_comes_to_rest_at_the_default_step(n):
    """The preset itself (orthotropic, with cotton's measured in-plane shear, 8x softer than the
    isotropic model's and lightly damped) settles more slowly than the isotropic cotton the tests
    above use, but settles: measured 0.15 / 0.85 mm/s at 6 s and 0.003 / 0.017 mm/s at 8 s."""
    V, T = grid_sheet(1.0, 1.0, n, n, origin=(0, 0, 1), plane="xy")
    sim = muslin.Simulator(muslin.Cloth(V, T, "cotton", pinned=[n * (n - 1), n * n - 1]), threads=2)
    for _ in range(8 * 24):
        sim.advance_frame()
    assert np.linalg.norm(sim.velocities(), axis=1).max() < 1e-3


@pytest.mark.parametrize("material", ["silk", "jersey"])
def test_light_and_stretchy_fabrics_at_a_small_step_do_not_diverge(material):
    """Silk and jersey at dt = 1/960: their diagonal blocks are small, which the old absolute
    determinant check replaced by the identity, and both diverged (jersey to 1e70 m/s)."""
    n = 41
    V, T = grid_sheet(1.0, 1.0, n, n, origin=(0, 0, 1), plane="xy")
    sim = muslin.Simulator(muslin.Cloth(V, T, material, pinned=[n * (n - 1), n * n - 1]), dt=1 / 960, substeps=40,
                           threads=2)
    for _ in range(24):
        sim.advance_frame()
        assert sim.stats()["cg_converged"]
    assert np.linalg.norm(sim.velocities(), axis=1).max() < 3.0  # a 1 m sheet swinging, not exploding
