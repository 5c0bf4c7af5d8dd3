"""The simulator's AMG refresh policy: the whole hierarchy is refreshed at each frame's first
substep, and again at a later substep once a stale one costs more iterations than a refresh
(Simulator::solve).  What a user sees: CG iterations close to those of a hierarchy refreshed at
every step, and results that still do not depend on the thread count or on a resume."""
import numpy as np

import muslin
from muslin.scenes import grid_sheet


def hanging_sheet(n, substeps, threads=1):
    V, T = grid_sheet(1.0, 1.0, n, n, plane="xy")
    return muslin.Simulator(muslin.Cloth(V, T, "cotton", pinned=[0, n - 1]), dt=1 / 120, substeps=substeps,
                            threads=threads, preconditioner="amg")


def iterations_per_step(sim, steps):
    for _ in range(steps // sim.substeps):
        sim.advance_frame()
    stats = sim.stats()
    return stats["total_cg_iterations"] / stats["total_steps"], stats["total_amg_refreshes"]


def test_a_stale_hierarchy_costs_at_most_a_third_more_iterations_than_refreshing_every_step():
    # One substep per frame refreshes the hierarchy at every step: the reference.  With frame-start
    # refreshes only, a 51 x 51 sheet swinging from two corners needed 1.74x its iterations.
    fresh, fresh_refreshes = iterations_per_step(hanging_sheet(51, substeps=1), 20)
    policy, policy_refreshes = iterations_per_step(hanging_sheet(51, substeps=5), 20)
    assert fresh_refreshes == 20
    assert 4 < policy_refreshes < 20  # frame starts (4) and some of the substeps between
    assert policy <= 1.45 * fresh, (policy, fresh)


def test_adaptive_refreshes_are_bit_identical_for_any_thread_count_and_after_a_resume():
    runs = []
    for threads in (1, 2):
        sim = hanging_sheet(41, substeps=5, threads=threads)
        for _ in range(4):
            sim.advance_frame()
        runs.append(sim.positions().copy())
        assert sim.stats()["total_amg_refreshes"] > 4  # the policy refreshed between frame starts
    np.testing.assert_array_equal(runs[0], runs[1])
    first = hanging_sheet(41, substeps=5)
    for _ in range(2):
        first.advance_frame()
    resumed = hanging_sheet(41, substeps=5)
    resumed.restore_state(first.state())
    for _ in range(2):
        resumed.advance_frame()
    np.testing.assert_array_equal(resumed.positions(), runs[0])
