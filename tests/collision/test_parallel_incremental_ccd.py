"""The cloth-cloth CCD passes after a step's first (incremental: only triangles with a vertex the impulses moved are
re-queried against the tree) share their queries over the threads in fixed blocks and sort the pairs, so a crumpling
sheet with many impacts per pass comes out bit-identical at 1, 2 and 3 threads, and free of intersections at every
frame (`muslin.intersections`, exact, apart from the engine)."""
import numpy as np

import muslin
from muslin.intersections import count_intersections
from muslin.scenes import grid_sheet
from tests.collision.test_self_collision import floor


def crumpling_sheet(threads, frames=24):
    # A vertical 30 x 30 sheet (1,682 triangles: 7 query blocks) standing on the floor folds onto itself from
    # frame ~12; its impulse passes then move hundreds of vertices, enough queries for a team.  The
    # cloth-cloth contact springs are off: they catch most folds before CCD does (with them the
    # busiest first pass found 51 impacts), and this is the CCD passes' test.
    V, F = grid_sheet(0.6, 0.6, 30, 30, origin=(-0.3, -0.3, 0.01), plane="xz")
    sim = muslin.Simulator(muslin.Cloth(V, F, "cotton"), colliders=[floor()], threads=threads,
                           self_contact_stiffness=0.0)
    frames_out, busiest = [], 0
    for _ in range(frames):
        sim.advance_frame()
        frames_out.append(sim.positions().copy())
        busiest = max(busiest, sim.stats()["self_impacts"])
    return F, frames_out, busiest, sim.stats()


def test_crumpling_sheet_is_bit_identical_at_1_2_and_3_threads_and_never_intersects():
    F, one, busiest, stats = crumpling_sheet(1)
    assert busiest >= 60, "some step's first CCD pass should find many impacts"
    assert stats["total_impacts"] > stats["total_self_impacts"], "later (incremental) CCD passes must find impacts too"
    floor_collider = floor()
    floor_mesh = [(np.asarray(floor_collider.vertices), np.asarray(floor_collider.triangles), "floor")]
    for x in one:
        found = count_intersections(x, F, floor_mesh)
        assert found["self"] == 0 and found["colliders"] == 0, found
    for threads in (2, 3):
        _, other, _, _ = crumpling_sheet(threads)
        for frame, (a, b) in enumerate(zip(one, other)):
            assert np.array_equal(a, b), f"{threads} threads differ from 1 at frame {frame + 1}"
