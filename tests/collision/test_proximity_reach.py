"""Cloth-cloth proximity tests an edge pair beyond the contact distance only as far as it can
matter (issue 13: less work in a pile).  Outside the distance a pair is a candidate for the
landing-band springs alone, which take it when the step's trial motion would bring it inside: its
gap closes at most by 1.25 h max |v_i - v_j| over a vertex of each side (plus g h^2 where one is
pinned).  Vertex-triangle pairs are all kept (nearer ones shade farther ones in the response).
Checked: the engine's filter keeps exactly the edge pairs of the unfiltered pass within each pair's
own reach, computed here from the velocities, and every vertex-triangle pair (randomized crumpled
sheets, leaf early-outs included); and a simulation of layers moving together bakes the same bits
with it on and off while testing far fewer pairs."""
import numpy as np
import pytest

import muslin
from muslin import _engine as E
from tests.helpers.collision_reference import folded_cloth, grid_mesh


def reach_of(vertices_a, vertices_b, reach, velocities, base, time, thickness):
    relative = max(np.linalg.norm(velocities[i] - velocities[j]) for i in vertices_a for j in vertices_b)
    fixed = max(reach[i] for i in (*vertices_a, *vertices_b))
    return min(thickness, base + fixed + time * relative)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_reach_filter_keeps_exactly_the_pairs_within_their_own_reach(seed):
    rng = np.random.default_rng(seed)
    X, T = folded_cloth(24, rng, amplitude=0.05)
    n = len(X)
    thickness, base, time = 0.03, 0.01, 0.02  # a band twice the base, speeds up to ~0.5 m/s
    velocities = 0.3 * rng.standard_normal((n, 3)) * rng.random((n, 1))
    reach = np.where(rng.random(n) < 0.05, thickness, 1e-5)  # a few "pinned" vertices
    bvh, prim = E.KDopBvh(X, T), E.MeshPrimitives(T)
    bvh.refit(X, None, margin_m=0.5 * thickness)
    full = E.detect_self_contacts(prim, bvh, X, thickness, "proximity", E.WorkEstimate(), threads=2)
    cut = E.detect_self_contacts(prim, bvh, X, thickness, "proximity", E.WorkEstimate(), threads=2,
                                 vertex_reach=list(reach), reach_velocities=velocities, reach_base_m=base,
                                 reach_time_s=time)
    edges = np.asarray(prim.edges)
    want_vt = set(zip(full["vt"]["vertex"], full["vt"]["triangle"]))
    want_ee = {(a, b) for a, b, d in zip(full["ee"]["edge_a"], full["ee"]["edge_b"], full["ee"]["distance"])
               if d <= reach_of(edges[a], edges[b], reach, velocities, base, time, thickness)}
    got_vt = set(zip(cut["vt"]["vertex"], cut["vt"]["triangle"]))
    got_ee = set(zip(cut["ee"]["edge_a"], cut["ee"]["edge_b"]))
    assert got_vt == want_vt and got_ee == want_ee
    assert 50 < len(want_ee) < 0.8 * len(full["ee"]["edge_a"])
    # Leaf pairs whose triangles lie beyond their reach test no edge pair at all.
    assert cut["stats"]["edge_edge_tests"] < full["stats"]["edge_edge_tests"]
    assert cut["stats"]["vertex_triangle_tests"] == full["stats"]["vertex_triangle_tests"]


def test_reach_needs_velocities_for_every_vertex():
    X, T = grid_mesh(4)
    bvh, prim = E.KDopBvh(X, T), E.MeshPrimitives(T)
    bvh.refit(X, None, margin_m=0.01)
    with pytest.raises(ValueError, match="together"):
        E.detect_self_contacts(prim, bvh, X, 0.02, "proximity", E.WorkEstimate(), vertex_reach=[0.0] * len(X))
    with pytest.raises(ValueError, match="one entry per vertex"):
        E.detect_self_contacts(prim, bvh, X, 0.02, "proximity", E.WorkEstimate(), vertex_reach=[0.0] * 3,
                               reach_velocities=np.zeros((len(X), 3)))


def test_layers_falling_together_bake_the_same_bits_with_far_fewer_tests():
    """Two sheets 4 mm apart (inside the 3 mm + 2.4 mm band at 1/72 s) falling onto a floor: in
    free fall they move alike and their pairs cannot come within the distance, so none is tested."""
    X, T = grid_mesh(40, size=0.4)
    floor = np.array([[-2, -2, -0.05], [2, -2, -0.05], [2, 2, -0.05], [-2, 2, -0.05]], float)
    runs = {}
    for on in (False, True):
        sheets = [muslin.Cloth(X, T, material="cotton"), muslin.Cloth(X + [0.002, 0.003, 0.004], T, material="cotton")]
        sim = muslin.Simulator(sheets, colliders=[muslin.Collider(floor, np.array([[0, 1, 2], [0, 2, 3]]),
                                                                  contact_distance_m=0.005)],
                               threads=2, self_proximity_by_approach=on)
        for _ in range(8):
            sim.advance_frame()
        runs[on] = (sim.positions(), sim.stats())
    assert np.array_equal(runs[True][0], runs[False][0])
    off, on = runs[False][1], runs[True][1]
    assert on["total_self_contacts"] == off["total_self_contacts"] > 0  # they did land on each other
    assert on["total_exact_tests"] < 0.7 * off["total_exact_tests"]
