"""The cloth-cloth pairs the traversal never tests (a vertex and a triangle of its 2-ring, or two edges there,
whose triangle pairs all share a vertex: the boundary rows of a ribbon hold thousands) are tested every proximity
and CCD pass in fixed blocks shared over the threads and joined in block order: a ribbon piling onto a slope comes
out bit-identical at 1, 2 and 3 threads and free of intersections (`muslin.intersections`, exact, apart from the
engine)."""
import numpy as np

import muslin
from muslin.intersections import count_intersections
from muslin.scenes import ribbon_on_slope


def piling_ribbon(threads, frames=26):
    # 2,090 vertices, about 1,200 vertex-triangle and 2,400 edge-edge culled pairs: 8 blocks of 512, enough for a team.
    scene = ribbon_on_slope(190)
    sim = muslin.Simulator(muslin.Cloth(scene["vertices"], scene["triangles"], "cotton"), colliders=[
        muslin.Collider(c["vertices"], c["triangles"], contact_distance_m=0.005, friction=c["friction"])
        for c in scene["colliders"]], threads=threads)
    frames_out = []
    for _ in range(frames):
        sim.advance_frame()
        frames_out.append(np.asarray(sim.positions()).copy())
    return scene, frames_out, sim.stats()


def test_a_piling_ribbon_is_bit_identical_at_1_2_and_3_threads_and_never_intersects():
    scene, one, stats = piling_ribbon(1)
    assert stats["total_self_contacts"] > 5_000, "the ribbon should have piled into layers"
    colliders = [(c["vertices"], c["triangles"]) for c in scene["colliders"]]
    for frame in range(16, len(one)):
        found = count_intersections(one[frame], scene["triangles"], colliders)
        assert found["self"] == 0 and found["colliders"] == 0, (frame + 1, found)
    for threads in (2, 3):
        _, other, _ = piling_ribbon(threads)
        for frame, (a, b) in enumerate(zip(one, other)):
            assert np.array_equal(a, b), f"{threads} threads differ from 1 at frame {frame + 1}"
