"""The conservative CCD filters (Tang, Manocha, Tong 2010 style; issue 13, must-have 3) may only drop
pairs that cannot collide: on every recorded pair, whenever a filter rejects, the unfiltered exact
test (vertex_triangle_ccd / edge_edge_ccd) finds no impact.  Pairs: the primitive pairs of every
candidate triangle pair of a crumpled sheet's swept hierarchy under a random motion, of steps of a
simulated ribbon piling on the floor (with the motion exaggerated so that it crosses itself), and
degenerate motions built to graze the tolerances (coplanar sliding, touching at the end, parallel
edges)."""
import numpy as np
import pytest

import muslin
from muslin import _engine as E
from tests.collision.test_self_collision import floor, ribbon
from tests.helpers.collision_reference import folded_cloth, unique_edges

THICKNESS = 1e-3


def primitive_pairs(T, pairs):
    """(vertex, triangle) and (edge, edge) index pairs of candidate triangle pairs, sharing no vertex."""
    E_ = unique_edges(T)
    edge_id = {tuple(e): k for k, e in enumerate(E_.tolist())}
    tri_edges = [[edge_id[tuple(sorted((t[i], t[(i + 1) % 3])))] for i in range(3)] for t in T.tolist()]
    vt, ee = set(), set()
    for f, g in pairs.tolist():
        for a, b in ((f, g), (g, f)):
            for v in T[a]:
                if v not in T[b]:
                    vt.add((int(v), b))
        for ea in tri_edges[f]:
            for eb in tri_edges[g]:
                if not set(E_[ea]) & set(E_[eb]):
                    ee.add((min(ea, eb), max(ea, eb)))
    return sorted(vt), sorted(ee), E_


def check(X0, X1, T, thickness=THICKNESS):
    """Filter vs exact test on every primitive pair of the swept candidates; returns (pairs, rejected, hits)."""
    bvh = E.KDopBvh(X0, T)
    bvh.refit(X0, X1, margin_m=thickness / 2)
    pairs, _ = E.candidate_pairs_self(bvh, E.WorkEstimate())
    vt, ee, Ed = primitive_pairs(T, pairs)
    total = rejected = hits = 0
    for v, f in vt:
        idx = [v, *T[f]]
        x0, x1 = X0[idx], X1[idx]
        exact = E.vertex_triangle_ccd(x0, x1, thickness)
        hits += exact is not None
        if not E.vertex_triangle_may_collide(x0, x1, thickness):
            rejected += 1
            assert exact is None, f"vertex {v} / triangle {f}: filtered but the exact test finds {exact}"
        total += 1
    for a, b in ee:
        idx = [*Ed[a], *Ed[b]]
        x0, x1 = X0[idx], X1[idx]
        exact = E.edge_edge_ccd(x0, x1, thickness)
        hits += exact is not None
        if not E.edge_edge_may_collide(x0, x1, thickness):
            rejected += 1
            assert exact is None, f"edges {a} / {b}: filtered but the exact test finds {exact}"
        total += 1
    return total, rejected, hits


def test_filters_never_drop_an_impact_of_a_crumpled_sheet(rng):
    X0, T = folded_cloth(12, rng)
    X1 = X0 + 0.08 * rng.standard_normal(X0.shape) + [0.0, 0.0, -0.05]
    total, rejected, hits = check(X0, X1, T, thickness=5e-3)
    assert hits > 20, "the recorded motion must hold impacts"
    assert rejected > 0.5 * total, f"the filters should drop most pairs ({rejected} of {total})"


def test_filters_never_drop_an_impact_of_recorded_ribbon_steps():
    """Steps of the ribbon piling up on the floor (test_self_collision's scene)."""
    V, F = ribbon()
    sim = muslin.Simulator(muslin.Cloth(V, F, "cotton"), colliders=[floor()], self_collision=True)
    T = np.asarray(F)
    found = 0
    for frame in range(24):
        sim.advance_frame()
        if frame < 12 or frame % 4 != 3:
            continue
        x0 = sim.positions().copy()
        sim.step()
        x1 = sim.positions().copy()
        # The step itself is crossing-free; twenty times its motion folds through the pile.
        total, rejected, hits = check(x0, x0 + 20.0 * (x1 - x0), T)
        found += hits
        assert total > 0
    assert found > 0


def test_filters_keep_degenerate_and_grazing_motions(rng):
    tri0 = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    cases = [
        # vertex sliding in the triangle's plane (coplanar throughout: the exact test advances)
        (np.array([[-0.5, 0.2, 0.0], *tri0]), np.array([[0.3, 0.2, 0.0], *tri0])),
        # vertex ending exactly on the face, and starting on it
        (np.array([[0.2, 0.2, 0.3], *tri0]), np.array([[0.2, 0.2, 0.0], *tri0])),
        (np.array([[0.2, 0.2, 0.0], *tri0]), np.array([[0.2, 0.2, 0.3], *tri0])),
        # vertex passing through the face's plane at its edge
        (np.array([[0.5, 0.5, 0.3], *tri0]), np.array([[0.5, 0.5, -0.3], *tri0])),
    ]
    for x0, x1 in cases:
        exact = E.vertex_triangle_ccd(x0, x1, THICKNESS)
        assert exact is not None and E.vertex_triangle_may_collide(x0, x1, THICKNESS)
    edge_cases = [
        # parallel edges sliding onto each other in one plane
        (np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]]), np.array([[0.0, 0, 0], [1, 0, 0], [0.5, 0, 0], [1.5, 0, 0]])),
        # crossing edges meeting exactly at the end of the step
        (np.array([[0.0, 0, 0.2], [1, 0, 0.2], [0.5, -0.5, 0], [0.5, 0.5, 0]]),
         np.array([[0.0, 0, 0.0], [1, 0, 0.0], [0.5, -0.5, 0], [0.5, 0.5, 0]])),
    ]
    for x0, x1 in edge_cases:
        exact = E.edge_edge_ccd(x0, x1, THICKNESS)
        assert exact is not None and E.edge_edge_may_collide(x0, x1, THICKNESS)
    # Random near-misses at the tolerance: the filter may keep what the test rejects, never the reverse.
    for _ in range(3000):
        x0 = rng.standard_normal((4, 3)) * 0.1
        x1 = x0 + rng.standard_normal((4, 3)) * 0.1
        if rng.random() < 0.3:
            x1[:, 2] = x0[:, 2] = 0.0  # coplanar motions
        for exact_test, filt in ((E.vertex_triangle_ccd, E.vertex_triangle_may_collide),
                                 (E.edge_edge_ccd, E.edge_edge_may_collide)):
            if not filt(x0, x1, THICKNESS):
                assert exact_test(x0, x1, THICKNESS) is None
