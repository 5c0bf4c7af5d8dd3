"""Quality levels (muslin.quality): what each level sets, explicit settings winning, and the quality
gates of the default step (1/72 s) against the "high" step (1/240 s) on a short collision scene:
no intersecting pair at any frame, and yarn strain within the strain limit like high's."""
import numpy as np
import pytest

import muslin
from muslin.intersections import count_intersections, mesh_edges
from muslin.quality import QUALITY_LEVELS
from muslin.scenes import grid_sheet, pinned_sheet
from tests.helpers.collider_meshes import icosphere
from tests.helpers.simhelpers import small_sheet


def _sim(**kwargs):
    V, T = small_sheet(5)
    return muslin.Simulator(muslin.Cloth(V, T, "cotton", pinned=[0]), **kwargs)


@pytest.mark.parametrize("name", sorted(QUALITY_LEVELS))
def test_a_level_sets_step_tolerance_and_collision_passes(name):
    level = QUALITY_LEVELS[name]
    sim = _sim(quality=name)
    params = sim._engine.params
    assert sim.dt == pytest.approx(level.step_s)
    assert sim.substeps * sim.dt == pytest.approx(1 / 24)
    assert params.cg.tolerance == sim.cg_tolerance == level.cg_tolerance
    assert params.collision.impulse_iterations == level.impulse_iterations
    assert params.self_collision.impulse_iterations == level.impulse_iterations


def test_the_default_level_is_what_a_plain_simulator_runs():
    plain, default = _sim(), _sim(quality="default")
    assert (plain.dt, plain.substeps) == (default.dt, default.substeps) == (pytest.approx(1 / 72), 3)
    assert plain._engine.params.cg.tolerance == default._engine.params.cg.tolerance == 1e-4
    assert plain._engine.params.preconditioner == "amg"


def test_explicit_settings_win_over_the_level_and_one_of_dt_substeps_keeps_24_fps():
    sim = _sim(quality="draft", dt=1 / 300, substeps=7, cg_tolerance=1e-8, impulse_iterations=6,
               self_impulse_iterations=5)
    params = sim._engine.params
    assert (sim.dt, sim.substeps) == (pytest.approx(1 / 300), 7)
    assert params.cg.tolerance == 1e-8
    assert (params.collision.impulse_iterations, params.self_collision.impulse_iterations) == (6, 5)
    assert _sim(substeps=10).dt == pytest.approx(1 / 240)
    assert _sim(dt=1 / 240).substeps == 10
    assert _sim(quality="high", substeps=2).dt == pytest.approx(1 / 48)


@pytest.mark.parametrize("bad", ["best", "", None, 3])
def test_an_unknown_level_is_a_clear_error(bad):
    with pytest.raises(ValueError, match="quality must be one of 'draft', 'default', 'high'"):
        _sim(quality=bad)


def _drop_on_sphere(quality, frames=30):
    """A 0.5 m sheet 11 cm above a 15 cm sphere falls, drapes and folds onto itself."""
    n = 26
    V, T = grid_sheet(0.5, 0.5, n, n, origin=(-0.25, -0.25, 0.26), plane="xy")
    S, F = icosphere(0.15, 3)
    sim = muslin.Simulator(muslin.Cloth(V, T, "cotton"), quality=quality, threads=2,
                           colliders=[muslin.Collider(S, F, contact_distance_m=0.005, friction=0.3)])
    E = mesh_edges(T)
    rest = np.linalg.norm(V[E[:, 1]] - V[E[:, 0]], axis=1)
    worst_yarn, worst_edge, pairs = 0.0, 1.0, []
    for _ in range(frames):
        for _ in range(sim.substeps):  # strain after every step: a landing spike lasts a step or two
            sim.step()
            X = np.asarray(sim.positions(), np.float64)
            worst_edge = max(worst_edge, float((np.linalg.norm(X[E[:, 1]] - X[E[:, 0]], axis=1) / rest).max()))
            worst_yarn = max(worst_yarn, sim.stats()["max_strain"])
        c = count_intersections(X, T, [(S, F)])
        pairs.append(c["self"] + c["colliders"])
    return np.asarray(sim.positions()).copy(), (worst_yarn, worst_edge), pairs


def test_the_default_step_keeps_the_quality_gates_of_the_high_step():
    """docs/benchmarks.md "Large steps" measured the gates on the paper scenes; this is the short
    version: the default (1/72 s) against high (1/240 s) on a drop onto a sphere."""
    _, (yarn_high, edge_high), pairs_high = _drop_on_sphere("high")
    _, (yarn_default, edge_default), pairs_default = _drop_on_sphere("default")
    assert pairs_high == [0] * len(pairs_high) and pairs_default == [0] * len(pairs_default)
    # Cotton is a woven: the strain limit (10%) holds its yarns, warp and weft (stats' max_strain),
    # and the landing's spike stays within it at both steps; the collision response, which runs
    # after the limit, may add a little.
    limit = muslin.Simulator(muslin.Cloth(*small_sheet(3), "cotton"))._engine.params.strain_limit
    assert yarn_default <= max(yarn_high, limit) + 0.005, (yarn_default, yarn_high)
    # Its diagonal edges also measure shear, which the limit leaves to the membrane (G h is 1/20 of
    # E h): the impact step, where the CCD impulses stop the vertices that reach the sphere while
    # their neighbours fall on, shears the sheet more at the larger step (diagonal strain measured
    # 1.216 at 1/72 s, 1.116 at 1/120 s, 1.039 at 1/240 s; above 1.1 for four steps at 1/72 s).
    assert edge_default <= 1.25 and edge_high <= 1 + limit, (edge_default, edge_high)
    # The drape itself is not compared here: on a sphere the sheet slides and folds one way or
    # another (mean distance 24 mm between the two at 1.25 s and at 3 s); the distance gate was
    # measured on the paper dress (docs/benchmarks.md, "Large steps": 6 mm mean after 6 s).


def test_the_default_tolerance_swings_a_sheet_as_a_tight_solve_does():
    # The default level's CG tolerance (1e-4) against a 1e-7 solve over the first second of a pinned
    # sheet's swing: 0.47 mm at most, 0.011 mm on average (1e-3: 1.2 / 0.067 mm, 1e-2: 3.6 / 0.65;
    # docs/benchmarks.md, "CG tolerance 1e-4 by default").
    sheet = pinned_sheet(resolution=31)

    def swing(**kwargs):
        sim = muslin.Simulator(muslin.Cloth(sheet["vertices"], sheet["triangles"], "cotton", pinned=sheet["pinned"]),
                               **kwargs)
        for _ in range(24):
            sim.advance_frame()
        return sim.positions()

    distance = np.linalg.norm(swing() - swing(cg_tolerance=1e-7), axis=1)
    assert distance.max() < 1e-3 and distance.mean() < 5e-5, (distance.max(), distance.mean())
