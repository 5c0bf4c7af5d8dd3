"""Simulator(untangle=True), the default (issue 15 item 2): a cloth that starts through a collider
or through itself is simulated from an untangled start, checked by the exact checker at every
frame; a clean start is untouched bit for bit; untangling follows the per-cloth collision rules."""
import numpy as np
import pytest

import muslin
from muslin.intersections import count_intersections, winding_numbers
from muslin.scenes import grid_sheet
from tests.helpers.tangled_meshes import sheet_in_sphere, strip_folded_through_itself


def _pairs(sim, F, colliders=()):
    counts = count_intersections(np.asarray(sim.positions()), F, [(c.vertices, c.triangles) for c in colliders])
    return counts["self"] + counts["colliders"]


def test_a_sheet_started_inside_a_sphere_is_simulated_clean_from_frame_zero():
    V, F, SV, SF = sheet_in_sphere(depth_m=0.005)
    sphere = muslin.Collider(SV, SF)
    assert count_intersections(V, F, [(SV, SF)])["colliders"] > 0
    sim = muslin.Simulator(muslin.Cloth(V, F, "cotton"), colliders=[sphere])
    assert sim.untangle_result.collider_pairs_before > 0 and sim.untangle_result.converged
    for frame in range(6):
        assert _pairs(sim, F, [sphere]) == 0, f"frame {frame}"
        assert (winding_numbers(np.asarray(sim.positions()), SV, SF) < 0.5).all(), f"frame {frame}: inside"
        sim.advance_frame()
    assert _pairs(sim, F, [sphere]) == 0


def test_untangle_off_keeps_the_crossing_start():
    V, F, SV, SF = sheet_in_sphere(depth_m=0.005)
    sim = muslin.Simulator(muslin.Cloth(V, F, "cotton"), colliders=[muslin.Collider(SV, SF)], untangle=False)
    assert sim.untangle_result is None
    np.testing.assert_array_equal(sim.positions(), V)


def test_a_strip_folded_through_itself_is_simulated_without_self_intersections():
    V, F = strip_folded_through_itself()
    assert count_intersections(V, F)["self"] > 0
    sim = muslin.Simulator(muslin.Cloth(V, F, "cotton"), gravity=(0, 0, 0))
    assert sim.untangle_result.self_pairs_before > 0
    for frame in range(4):
        assert _pairs(sim, F) == 0, f"frame {frame}"
        sim.advance_frame()
    assert _pairs(sim, F) == 0


def test_a_clean_start_is_untouched_and_its_rest_shape_kept():
    V, F = grid_sheet(0.5, 0.5, 15, 15, plane="xy")
    start = V + [0.0, 0.0, 0.01]
    a = muslin.Simulator(muslin.Cloth(start, F, rest_vertices=V, pinned=[0, 14]))
    b = muslin.Simulator(muslin.Cloth(start, F, rest_vertices=V, pinned=[0, 14]), untangle=False)
    assert a.untangle_result.pairs_before == 0
    np.testing.assert_array_equal(a.positions(), start)
    for _ in range(2):
        a.advance_frame()
        b.advance_frame()
    np.testing.assert_array_equal(a.positions(), b.positions())


def test_untangling_follows_the_per_cloth_collision_rules():
    # A cloth that does not self-collide may pass through itself: it is not untangled of itself.
    V, F = strip_folded_through_itself()
    sim = muslin.Simulator(muslin.Cloth(V, F, "cotton", self_collision=False))
    assert sim.untangle_result is None
    np.testing.assert_array_equal(sim.positions(), V)
    # A cloth outside a collider's collection stays through it; one that sees it is moved out.
    S, SF_, SV, SF = sheet_in_sphere(depth_m=0.005)
    sphere, far = muslin.Collider(SV, SF, name="sphere"), muslin.Collider(SV + [5, 0, 0], SF, name="far")
    blind = muslin.Simulator(muslin.Cloth(S, SF_, "cotton", collide_with=["far"]), colliders=[sphere, far])
    np.testing.assert_array_equal(blind.positions(), S)
    seeing = muslin.Simulator(muslin.Cloth(S, SF_, "cotton", collide_with=["sphere"]), colliders=[sphere, far])
    assert [r.collider_pairs_before > 0 for r in seeing.untangle_result] == [True]
    assert count_intersections(np.asarray(seeing.positions()), SF_, [(SV, SF)])["colliders"] == 0


def test_untangle_must_be_a_bool():
    V, F = grid_sheet(0.2, 0.2, 5, 5, plane="xy")
    with pytest.raises(TypeError, match="untangle"):
        muslin.Simulator(muslin.Cloth(V, F), untangle="yes")
