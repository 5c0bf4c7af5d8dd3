"""Collider CCD from the step's proximity pairs: when the cloth's and the collider's largest motion
over a step plus the CCD thickness stays inside the contact distance, every pair CCD could find was
within the contact distance at the step's start, so CCD tests only the proximity pass's pairs.  The
impacts, and so the whole simulation, must equal those of the full traversal; both branches run
(falling fast: traversal; draped: the pairs), for a still and for a moving collider, with soft
contact springs so that the draped sheet keeps reaching the CCD layer (impacts in both branches)."""
import numpy as np
import pytest

import muslin
from muslin import scenes
from muslin.intersections import count_intersections
from tests.helpers.collider_meshes import icosphere


def drape(from_proximity, moving, frames=24):
    V, F = scenes.grid_sheet(0.5, 0.5, 26, 26, origin=(-0.25, -0.25, 0.2), plane="xy")
    S, ST = icosphere(radius=0.15, subdivisions=3)
    sphere = muslin.Collider(S, ST, contact_distance_m=0.005, friction=0.4)
    sim = muslin.Simulator(muslin.Cloth(V, F, "denim"), colliders=[sphere], threads=2, contact_stiffness=2.0,
                           collider_ccd_from_proximity=from_proximity)
    for frame in range(frames):
        if moving:  # the sphere sways 4 mm per frame along x
            sim.set_collider_positions(0, S + [0.004 * np.sin(0.3 * (frame + 1)) / 0.3, 0.0, 0.0])
        sim.advance_frame()
        counts = count_intersections(sim.positions(), F, [(S, ST)])
        assert counts["self"] == 0
    s = sim.stats()
    return sim.positions().copy(), s["total_ccd_from_proximity"], s["total_impulse_passes"], s["total_steps"]


@pytest.mark.parametrize("moving", [False, True])
def test_ccd_from_the_proximity_pairs_finds_the_traversals_impacts(moving):
    x_pairs, from_pairs, impulse_passes, steps = drape(True, moving)
    x_full, none, _, _ = drape(False, moving)
    assert np.array_equal(x_pairs, x_full)
    assert none == 0 and impulse_passes > 10
    assert 0 < from_pairs < steps + impulse_passes, "both the traversal (falling) and the pairs (draped) must run"
