"""Strain limiting (model/strain_limit.*): after every step no edge is stretched beyond the limit
(by more than the projection's 0.1% tolerance), in a hanging stretchy sheet and at contact; the
limit changes nothing where no edge reaches it; results are bit-identical for any thread count."""
import numpy as np
import pytest

import muslin
from muslin.intersections import mesh_edges
from muslin.scenes import grid_sheet
from tests.helpers.collider_meshes import icosphere

def bound(limit):
    """Largest strain the projection leaves: it stops when every edge is within 1.001 (1 + limit)."""
    return (1 + limit) * 1.001 - 1 + 1e-9


def _strains(sim, V, T):
    E = mesh_edges(T)
    rest = np.linalg.norm(V[E[:, 1]] - V[E[:, 0]], axis=1)
    X = np.asarray(sim.positions())
    return np.linalg.norm(X[E[:, 1]] - X[E[:, 0]], axis=1) / rest - 1.0


def _jersey_sheet(**kwargs):
    n = 21
    V, T = grid_sheet(1.0, 1.0, n, n, origin=(0, 0, 1), plane="xz")
    return V, T, muslin.Simulator(muslin.Cloth(V, T, "jersey", pinned=[n * (n - 1), n * n - 1]), **kwargs)


def test_a_hanging_jersey_sheet_never_exceeds_the_limit():
    V, T, sim = _jersey_sheet(strain_limit=0.05, self_collision=False)
    _, _, free = _jersey_sheet(strain_limit=0.0, self_collision=False)
    worst, worst_free = 0.0, 0.0
    for _ in range(12):
        for _ in range(sim.substeps):
            sim.step()
            free.step()
            worst = max(worst, _strains(sim, V, T).max())
            worst_free = max(worst_free, _strains(free, V, T).max())
    assert worst <= bound(0.05), worst
    assert worst_free > 0.2  # without the limit jersey stretches far beyond it
    assert sim.stats()["strain_limited_edges"] > 0 and sim.stats()["max_strain"] == pytest.approx(worst, abs=1e-3)


def test_a_sheet_dropped_on_a_sphere_has_no_edge_beyond_the_limit_at_contact():
    n = 21
    V, T = grid_sheet(0.4, 0.4, n, n, origin=(-0.2, -0.2, 0.2), plane="xy")
    S, F = icosphere(0.12, 3)
    sim = muslin.Simulator(muslin.Cloth(V, T, "cotton"), strain_limit=0.08,
                           colliders=[muslin.Collider(S, F, contact_distance_m=0.005)])
    limited = 0
    for _ in range(10 * sim.substeps):
        sim.step()
        assert _strains(sim, V, T).max() <= bound(0.08)
        limited += sim.stats()["strain_limited_edges"]
    assert limited > 0  # the landing stretched edges that the limit then shortened


def test_the_limit_changes_nothing_where_no_edge_reaches_it():
    runs = []
    for limit in (0.0, 5.0):
        V, T, sim = _jersey_sheet(strain_limit=limit, self_collision=False)
        for _ in range(3):
            sim.advance_frame()
        runs.append(sim.positions().copy())
    np.testing.assert_array_equal(runs[0], runs[1])


def test_limited_runs_are_bit_identical_for_any_thread_count():
    runs = []
    for threads in (1, 2, 3):
        _, _, sim = _jersey_sheet(strain_limit=0.03, threads=threads, partitions=3)
        for _ in range(3):
            sim.advance_frame()
        assert sim.stats()["total_strain_limited_edges"] > 0
        runs.append(sim.positions().copy())
    np.testing.assert_array_equal(runs[0], runs[1])
    np.testing.assert_array_equal(runs[0], runs[2])


@pytest.mark.parametrize("bad", [-0.1, float("nan"), 11.0])
def test_an_absurd_limit_is_a_clear_error(bad):
    with pytest.raises(ValueError, match="strain_limit must be a stretch fraction"):
        _jersey_sheet(strain_limit=bad)
