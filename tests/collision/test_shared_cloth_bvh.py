"""One cloth hierarchy shared by every pass of a step (issue 13, must-have 1).

The collider pass runs on the cloth tree the cloth-cloth pass refitted, with the cloth-cloth
margins (half the self thickness per side), and the collider's own margin shrunk by as much: the
contacts must be exactly those of two separate trees (cloth margin 0, collider margin = contact
distance), for proximity and for swept CCD volumes, and those a brute force over every
vertex-triangle pair finds.  In the simulator, a quiet step refits the shared tree once statically
and once swept, where the two trees took four refits."""
import numpy as np
import pytest

import muslin
from muslin import _engine as E
from muslin.scenes import grid_sheet
from tests.helpers.collider_meshes import box, icosphere
from tests.helpers.collision_reference import folded_cloth, point_triangle_distance

CONTACT = 0.06       # collider contact distance (the meshes are 1 m across)
SELF_CONTACT = 0.04  # the cloth-cloth pass's thickness: shared margins are half of it
CCD_FRACTION = 0.1


def contact_sets(out):
    return {kind: sorted(zip(*(out[kind][k].tolist() for k in ("vertex", "triangle")))) if kind != "ee"
            else sorted(zip(out[kind]["edge_a"].tolist(), out[kind]["edge_b"].tolist())) for kind in ("vt", "tv", "ee")}


def detect(X0, X1, T, CV, CT, cloth_margin, collider_margin, mode, thickness):
    cloth, collider = E.KDopBvh(X0, T), E.KDopBvh(CV, CT)
    cloth.refit(X0, X1, margin_m=cloth_margin)
    collider.refit(CV, CV, margin_m=collider_margin)
    return E.detect_contacts(E.MeshPrimitives(T), cloth, X0, E.MeshPrimitives(CT), collider, CV, thickness, mode,
                             E.WorkEstimate(), vertices_a_end=X1, vertices_b_end=CV, threads=2, work_threshold=16)


@pytest.mark.parametrize("mode", ["proximity", "continuous"])
def test_shared_tree_finds_the_contacts_of_two_trees_and_of_brute_force(rng, mode):
    X0, T = folded_cloth(14, rng)
    CV, CT = icosphere(0.3, 2, center=(0.5, 0.5, 0.0))
    X1 = X0 + 0.05 * rng.standard_normal(X0.shape) if mode == "continuous" else X0
    thickness = CONTACT if mode == "proximity" else CCD_FRACTION * CONTACT
    shared_cloth_margin = 0.5 * SELF_CONTACT if mode == "proximity" else 0.5 * CCD_FRACTION * SELF_CONTACT
    separate = detect(X0, X1, T, CV, CT, 0.0, CONTACT, mode, thickness)
    shared = detect(X0, X1, T, CV, CT, shared_cloth_margin, CONTACT - 0.5 * SELF_CONTACT, mode, thickness)
    assert len(separate["vt"]["vertex"]) > 10 and len(separate["tv"]["vertex"]) > 10 and len(separate["ee"]["edge_a"]) > 10
    for kind in ("vt", "tv", "ee"):
        for field in separate[kind]:
            np.testing.assert_array_equal(shared[kind][field], separate[kind][field])
    if mode == "proximity":
        # Brute force: every (cloth vertex, collider triangle) and (collider vertex, cloth triangle) pair.
        def close(P, V, F):
            d = point_triangle_distance(P[:, None], V[F[:, 0]][None], V[F[:, 1]][None], V[F[:, 2]][None])
            return sorted(map(tuple, np.argwhere(d <= thickness).tolist()))
        sets = contact_sets(shared)
        assert sets["vt"] == close(X0, CV, CT)
        assert sets["tv"] == close(CV, X0, T)


def test_a_quiet_step_refits_the_shared_cloth_tree_once_static_once_swept():
    lo, hi = (-0.3, -0.3, -0.3), (0.3, 0.3, 0.0)
    CV, CF = box(lo, hi)
    V, F = grid_sheet(0.3, 0.3, 9, 9, origin=(-0.15, -0.15, 0.004), plane="xy")
    sim = muslin.Simulator(muslin.Cloth(V, F, "cotton"), self_collision=True, colliders=[muslin.Collider(CV, CF)])
    for _ in range(12):
        sim.advance_frame()
    sim.step()
    s = sim.stats()
    assert s["contacts"] > 0 and s["self_impacts"] == 0 and s["ccd_impacts"] == 0
    assert s["cloth_refits"] == 2  # two trees: collider static + swept, cloth-cloth static + swept
    assert s["leaf_tests"] > 0 and s["exact_tests"] >= s["leaf_tests"] and s["impacts"] == 0
