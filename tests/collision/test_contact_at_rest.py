"""Cloth resting on a finely tessellated collider is at rest (issue 13, must-have 5).

A sheet dropped onto a box or a sphere whose faces are much smaller than the cloth's triangles sees
collider vertices and edges under every cloth triangle.  The contact springs must then be
continuous across those features (one closest-feature contact per cloth vertex and per collider
vertex, fading where they meet), or the cloth keeps buzzing at the substep
rate where it should lie still.  The 12-triangle box is the reference: the same drop ends at rest
there.  Outcomes checked: the largest vertex speed over every substep of the last frames, zero
cloth-collider intersections (exact count), and bit-identical results for 1, 2 and 3 threads."""
import numpy as np
import pytest

import muslin
from muslin.intersections import count_intersections
from muslin.scenes import grid_sheet
from tests.helpers.collider_meshes import box, icosphere, tessellated_box
from tests.helpers.simhelpers import isotropic_cotton

STILL_M_S = 1e-3  # the "at rest": max vertex speed below 1 mm/s after settling
FRAMES = 48       # 2 s at 24 frames/s
CHECKED_FRAMES = 4


def scene(collider, threads=1):
    """A 20 x 20-cell sheet dropped 20 cm onto `collider`: 'box' (0.6 m, 12 triangles),
    'tessellated box' (the same box, 16 x 16 quads per face: 1,538 vertices under a 0.5 m sheet
    of 2.5 cm cells) or 'tessellated sphere' (radius 0.5 m, 10,242 vertices: 1.7 cm edges under a
    0.25 m sheet of 1.25 cm cells, which friction holds on the cap)."""
    lo, hi = (-0.3, -0.3, -0.3), (0.3, 0.3, 0.0)
    if collider == "box":
        (CV, CF), top, size = box(lo, hi), 0.0, 0.5
    elif collider == "tessellated box":
        (CV, CF), top, size = tessellated_box(lo, hi, 16), 0.0, 0.5
    else:
        (CV, CF), top, size = icosphere(0.5, 5), 0.5, 0.25
    V, F = grid_sheet(size, size, 21, 21, origin=(-size / 2, -size / 2, top + 0.2), plane="xy")
    # On the sphere at the default step (1/120 s) the sheet is not yet still after 2 s (max speed
    # 2.2 -> 8.7 mm/s over frames 44-47; 0.5-0.7 mm/s at 1/240 s), but what moves is not in contact
    # and the sheet does not slide: its centre stays within 0.05 mm of the pole, and the fastest
    # vertex is always on a buckled free edge 5-9 mm above the sphere (farther than the contact
    # distance), snapping through as the excess cloth of a flat sheet on a cap settles; by 4 s it
    # is below 1 mm/s (0.14-0.8 mm/s over frames 96-144).  This test checks contact continuity
    # across a tessellation, so it runs the sphere at the high step, where the edges settle sooner.
    quality = "high" if collider == "tessellated sphere" else "default"
    sim = muslin.Simulator(muslin.Cloth(V, F, isotropic_cotton()), threads=threads, quality=quality,
                           colliders=[muslin.Collider(CV, CF, name=collider)])
    return sim, F, (CV, CF)


@pytest.mark.parametrize("collider", ["box", "tessellated box", "tessellated sphere"])
def test_sheet_on_a_collider_comes_to_rest(collider):
    sim, F, (CV, CF) = scene(collider)
    for frame in range(FRAMES):
        if frame < FRAMES - CHECKED_FRAMES:
            sim.advance_frame()
            continue
        speeds = []
        for _ in range(sim.substeps):
            sim.step()
            speeds.append(np.linalg.norm(sim.velocities(), axis=1).max())
        assert max(speeds) < STILL_M_S, f"frame {frame}: cloth still moves at {max(speeds):.2e} m/s"
    counts = count_intersections(sim.positions(), F, [(CV, CF)])
    assert counts["colliders"] == 0 and counts["self"] == 0
    # It lies on the collider within the contact layer (not held up by something else).
    assert sim.stats()["contacts"] > 100


def test_tessellated_contact_is_thread_independent():
    runs = []
    for threads in (1, 2, 3):
        sim, _, _ = scene("tessellated box", threads)
        for _ in range(16):  # through the impact (frame ~8) and the first bounces
            sim.advance_frame()
        runs.append(sim.positions().copy())
    assert np.array_equal(runs[0], runs[1]) and np.array_equal(runs[0], runs[2])
