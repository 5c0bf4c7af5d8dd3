"""Coulomb friction between cloths (issue 14 item 5): each cloth's own `friction` also acts in
cloth-cloth contact, a pair using the geometric mean of the two (a cloth without one counts as 0)."""
import numpy as np
import pytest

import muslin
from muslin.scenes import grid_sheet
from tests.helpers.simhelpers import sliding_acceleration

SELF_DISTANCE = 0.003  # the simulator's default self_contact_distance_m
# The top sheets rest (rest_vertices) well above the bottom ones: pairs already within the contact
# distance in the rest shape count as neighbours and get no repulsion (self_rest_close.cpp).
REST_LIFT = np.array([0.0, 0.0, 0.5])


def tilt(angle_deg):
    a = np.radians(angle_deg)
    return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])  # +x tilts downwards


def spin(angle_deg):
    a = np.radians(angle_deg)
    return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])


def stacked_on_incline(angle_deg, top_friction, bottom_friction=0.8, frames=6, threads=1, partitions=0):
    """A 6 cm sheet (turned 30 degrees about its normal, so that no edge of it runs parallel to one
    below: parallel edges' closest points, and so their contact normals, are arbitrary) lying on a
    pinned 20 cm sheet tilted by `angle_deg`; returns the top sheet's down-slope displacement per
    frame and its final positions."""
    R = tilt(angle_deg)
    BV, BF = grid_sheet(0.2, 0.2, 11, 11, origin=(-0.1, -0.1, 0.0), plane="xy")
    TV, TF = grid_sheet(0.06, 0.06, 4, 4, origin=(-0.03, -0.03, SELF_DISTANCE - 2e-5), plane="xy")
    cloths = [muslin.Cloth(BV @ R.T, BF, "cotton", name="bottom", pinned=np.arange(len(BV)), friction=bottom_friction),
              muslin.Cloth(TV @ spin(30.0).T @ R.T, TF, "cotton", name="top", friction=top_friction,
                           rest_vertices=TV + REST_LIFT)]
    sim = muslin.Simulator(cloths, air_drag=0.0, threads=threads, partitions=partitions)
    down = R @ np.array([1.0, 0.0, 0.0])
    start = sim.positions(1).mean(axis=0)
    top = []
    for _ in range(frames):
        sim.advance_frame()
        top.append((sim.positions(1).mean(axis=0) - start) @ down)
    return np.array(top), sim.positions(1).copy()


def test_top_sheet_stays_on_a_tilted_sheet_with_cloth_friction_and_slides_without():
    angle, g, frames = 20.0, 9.81, 6
    free_slide = g * np.sin(np.radians(angle))
    # without a friction of its own the top sheet's pair with the bottom one is frictionless
    top, _ = stacked_on_incline(angle, top_friction=None, frames=frames)
    assert sliding_acceleration(top, 1 / 24.0, settle_frames=1) == pytest.approx(free_slide, rel=0.05)
    # ...and so is a pair where only the top sheet has one (sqrt(0.8 * 0) = 0)
    top_alone, _ = stacked_on_incline(angle, top_friction=0.8, bottom_friction=None, frames=frames)
    assert sliding_acceleration(top_alone, 1 / 24.0, settle_frames=1) == pytest.approx(free_slide, rel=0.05)
    # sqrt(0.8 * 0.8) = 0.8 > tan 20 = 0.36: static friction holds the top sheet
    held, _ = stacked_on_incline(angle, top_friction=0.8, frames=frames)
    assert abs(held[-1]) < 2e-3 and abs(held[-1]) < 0.02 * top[-1], \
        f"top sheet slid {held[-1]:.4g} m with cloth-cloth friction 0.8 ({top[-1]:.4g} m without)"


def dragged_sheet(top_friction, bottom_friction, v0=0.4, steps=60, threads=1):
    """A 6 cm sheet lying on a pinned 20 cm sheet, started sliding along +x at v0; returns the top
    sheet's mean x velocity after each step.  The top sheet is turned 30 degrees about z so that no
    edge of it runs parallel to one below (parallel edges' closest points, and so their contact
    normals, are arbitrary)."""
    BV, BF = grid_sheet(0.2, 0.2, 11, 11, origin=(-0.1, -0.1, 0.0), plane="xy")
    TV, TF = grid_sheet(0.06, 0.06, 4, 4, origin=(-0.03, -0.03, SELF_DISTANCE - 2e-5), plane="xy")
    TV = TV @ spin(30.0).T
    cloths = [muslin.Cloth(BV, BF, "cotton", name="bottom", pinned=np.arange(len(BV)), friction=bottom_friction),
              muslin.Cloth(TV, TF, "cotton", name="top", friction=top_friction, rest_vertices=TV + REST_LIFT)]
    sim = muslin.Simulator(cloths, air_drag=0.0, threads=threads)
    state = sim.state()
    velocities = np.array(state["velocities"], dtype=np.float64).reshape(-1, 3)
    velocities[len(BV):, 0] = v0
    state["velocities"] = velocities.reshape(np.shape(state["velocities"]))
    sim.restore_state(state)
    vx = []
    for _ in range(steps):
        sim.step()
        vx.append(sim.velocities(1)[:, 0].mean())
    return np.array(vx), sim.dt, sim


def test_dragged_sheet_slows_by_kinetic_friction_without_reversing():
    g, v0 = 9.81, 0.4
    # frictionless: it keeps sliding (no drag; the meshes' contact normals take off a little)
    vx, dt, _ = dragged_sheet(None, 4.0, v0, steps=24)
    assert vx.min() > 0.85 * v0
    # sqrt(0.0225 * 4) = 0.3: Coulomb deceleration mu g while it slides
    # (fitted while it slides: at 2.9 m/s^2 it stops after 0.14 s, 10 steps of 1/72 s)
    vx, dt, _ = dragged_sheet(0.0225, 4.0, v0, steps=14)
    sliding = np.flatnonzero(vx > 0.25 * v0)
    slope = np.polyfit(dt * (1 + sliding), vx[sliding], 1)[0]
    assert -slope == pytest.approx(0.3 * g, rel=0.2)
    # A huge coefficient stops the sliding within a step or two but never reverses it (reversal
    # would send the sheet back at up to mu * dv_N ~ 0.8 m/s; the meshes' contact normals alone
    # jitter a sheet at rest by about 0.01 v0).
    vx, dt, _ = dragged_sheet(10.0, 10.0, v0, steps=30)
    assert vx.min() > -0.05 * v0, f"friction reversed the sliding: v_x = {vx.min():.3g} m/s"
    assert np.abs(vx[-10:]).max() < 0.01 * v0


def test_cloth_friction_is_bit_identical_for_one_and_two_threads():
    runs = [stacked_on_incline(20.0, 0.8, frames=3, threads=threads, partitions=2)[1] for threads in (1, 2)]
    assert np.array_equal(runs[0], runs[1])


def test_zero_cloth_friction_changes_nothing_bitwise():
    # No collider, so a cloth's friction acts only between cloths: 0, none, and a pair with one
    # side at 0 (sqrt(0.5 * 0) = 0) must all take today's frictionless path exactly.
    runs = []
    for top, bottom in ((None, None), (0.0, 0.0), (0.0, 0.5), (None, 0.5)):
        _, _, sim = dragged_sheet(top, bottom, steps=20)
        runs.append(sim.positions(1).copy())
    for r in runs[1:]:
        assert np.array_equal(r, runs[0])
