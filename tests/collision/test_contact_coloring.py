"""Parallel response without losing determinism (issue 13, must-have 4): the stopping impulses and
repulsions are Gauss-Seidel sweeps over colors of the sorted contacts (ContactColoring): contacts
of one color share no free vertex, so they are applied at once, and the colors depend on the
contact list alone.  Cloth-cloth sweeps use greedy colors, the collider's keep each vertex's
impacts in sorted order (they converge only so).  Checked: both colorings against references (no
two contacts of a color share a vertex; greedy: each takes the smallest color its earlier
neighbours leave; kept: the one after them), every contact is applied once per sweep by any team,
a scene with tens of thousands of contacts bakes bit-identically at 1, 2 and 3 threads while its
sweeps do run on a team, and the dress's collider impulses still converge."""
import numpy as np
import pytest

import muslin
import muslin.scenes
from muslin import _engine as E
from tests.helpers.collision_reference import grid_mesh


def random_contacts(rng, n, num_vertices):
    V = rng.integers(0, num_vertices, size=(n, 4))
    V[rng.random((n, 4)) < 0.2] = -1  # pinned or unused entries
    return V


@pytest.mark.parametrize("threads", [1, 2, 3])
def test_coloring_is_greedy_in_contact_order_and_every_contact_is_applied_once(rng, threads):
    V = random_contacts(rng, 4000, 3000)
    out = E.color_contacts(3000, V, threads=threads)
    color = np.asarray(out["color"])
    assert out["colors"] == color.max() + 1 > 1
    taken = [set() for _ in range(3000)]  # reference: the colors each vertex's earlier contacts hold
    for c in range(len(V)):
        mine = {v for v in V[c] if v >= 0}
        near = set().union(*(taken[v] for v in mine))
        smallest = next(k for k in range(len(V) + 1) if k not in near)
        assert color[c] == smallest
        for v in mine:
            taken[v].add(smallest)
    for k in range(out["colors"]):  # independent sets
        members = [v for c in np.flatnonzero(color == k) for v in {v for v in V[c] if v >= 0}]
        assert len(members) == len(set(members))
    order = np.asarray(out["order"])
    assert np.array_equal(order, np.lexsort((np.arange(len(V)), color)))  # by color, then contact order
    assert out["visits"] == [1] * len(V)
    team = threads > 1 and E.hardware_threads() > 1  # a team never has more threads than processors
    assert out["parallel"] == team  # colors of ~250 contacts on average: a team of two


def test_kept_order_applies_each_vertex_s_contacts_in_list_order(rng):
    """The collider's impulses keep each vertex's impacts in sorted order: a contact's color comes
    after every earlier contact sharing a vertex, and is the first such (no idle colors)."""
    V = random_contacts(rng, 3000, 2000)
    out = E.color_contacts(2000, V, threads=2, order="kept")
    color = np.asarray(out["color"])
    last = np.full(2000, -1)
    for c in range(len(V)):
        mine = [v for v in V[c] if v >= 0]
        assert color[c] == (max(last[mine]) + 1 if mine else 0)
        last[mine] = color[c]
    for k in range(out["colors"]):
        members = [v for c in np.flatnonzero(color == k) for v in {v for v in V[c] if v >= 0}]
        assert len(members) == len(set(members))
    assert out["visits"] == [1] * len(V)
    assert out["colors"] > E.color_contacts(2000, V)["colors"]  # the price of the order
    with pytest.raises(ValueError, match="greedy"):
        E.color_contacts(2000, V, order="sorted")


def test_the_paper_dress_s_collider_impulses_converge_in_their_sorted_order():
    """The collider's stopping impulses are order-sensitive: applied greedily by color (each
    vertex's impacts reordered) the paper dress needed 1.4 CCD passes per step instead of 0.5 over
    its first 6 frames and the fail-safe froze 1.8 vertices per step; in sorted order it freezes none."""
    body = muslin.scenes.mannequin()
    garment = muslin.scenes.dress(body)
    sim = muslin.Simulator(muslin.Cloth(garment["vertices"], garment["triangles"], "cotton", pinned=garment["pinned"]),
                           colliders=[muslin.Collider(body["vertices"], body["triangles"], contact_distance_m=0.005,
                                                      friction=0.5)], threads=2)
    for _ in range(6):
        sim.advance_frame()
    s = sim.stats()
    assert s["total_ccd_impacts"] > 500  # it did land
    assert s["total_failsafe_frozen"] == 0
    assert s["total_impulse_passes"] <= 0.6 * s["total_steps"]


def test_a_vertex_in_more_than_64_contacts_gets_as_many_colors():
    V = np.full((100, 4), -1)
    V[:, 0] = 7
    V[:, 1] = np.arange(100) + 10
    out = E.color_contacts(200, V)
    assert out["colors"] == 100 and out["color"] == list(range(100))


def test_color_contacts_rejects_out_of_range_vertices():
    with pytest.raises((ValueError, IndexError), match="vertex"):
        E.color_contacts(5, np.array([[0, 1, 9, -1]]))
    with pytest.raises(ValueError, match="-1"):
        E.color_contacts(5, np.array([[0, 1, -3, -1]]))


def test_two_sheets_pressed_together_bake_the_same_bits_at_1_2_and_3_threads():
    """Two 48 x 48 sheets 2 mm apart on a floor: 38,000 cloth-cloth pairs per frame repelled and
    ~3,000 impacts stopped, in sweeps a team of two runs."""
    X, T = grid_mesh(48, size=0.5)
    floor = np.array([[-2, -2, -0.01], [2, -2, -0.01], [2, 2, -0.01], [-2, 2, -0.01]], float)
    runs = {}
    for threads in (1, 2, 3):
        sheets = [muslin.Cloth(X, T, material="cotton"), muslin.Cloth(X + [0.003, 0.004, 0.002], T, material="cotton")]
        sim = muslin.Simulator(sheets, colliders=[muslin.Collider(floor, np.array([[0, 1, 2], [0, 2, 3]]),
                                                                  contact_distance_m=0.005)], threads=threads)
        for _ in range(6):
            sim.advance_frame()
        runs[threads] = (sim.positions(), sim.stats())
    stats = runs[1][1]
    assert stats["total_self_contacts"] > 100_000 and stats["total_self_impacts"] > 5_000
    assert stats["total_impulse_colors"] > 0 and stats["total_parallel_sweeps"] == 0
    if E.hardware_threads() > 1:  # a team never has more threads than processors
        assert runs[2][1]["total_parallel_sweeps"] > 0 and runs[3][1]["total_parallel_sweeps"] > 0
    for threads in (2, 3):
        assert np.array_equal(runs[threads][0], runs[1][0])
        assert runs[threads][1]["total_impulse_colors"] == stats["total_impulse_colors"]
