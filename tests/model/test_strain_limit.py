"""Strain limiting (model/strain_limit.*): after every step no edge (for orthotropic materials: no
triangle's warp or weft yarn) is stretched beyond the limit (by more than the projection's 0.1%
tolerance), in a hanging stretchy sheet and at contact (the limit runs again after the collision
response); the limit changes nothing where nothing
reaches it; each material keeps its own limit; results are bit-identical for any thread count."""
import numpy as np
import pytest

import muslin
from muslin.intersections import count_intersections, mesh_edges
from muslin.scenes import dress, grid_sheet, mannequin, ribbon_on_slope
from tests.helpers.collider_meshes import icosphere

def bound(limit):
    """Largest strain the projection leaves: it stops when every edge is within 1.001 (1 + limit)."""
    return (1 + limit) * 1.001 - 1 + 1e-9


def _edge_strains(X, V, T):
    E = mesh_edges(T)
    rest = np.linalg.norm(V[E[:, 1]] - V[E[:, 0]], axis=1)
    return np.linalg.norm(X[E[:, 1]] - X[E[:, 0]], axis=1) / rest - 1.0


def yarn_strains(X, V, T):
    """Warp and weft strain |F e| - 1 of every triangle, the warp the default (+X projected into the
    rest triangle, no triangle here faces X), computed independently of the engine."""
    e1, e2 = V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]]
    n = np.cross(e1, e2)
    n /= np.linalg.norm(n, axis=1)[:, None]
    u = np.array([1.0, 0.0, 0.0]) - n[:, [0]] * n
    u /= np.linalg.norm(u, axis=1)[:, None]
    v = np.cross(n, u)
    Dm = np.stack([np.stack([(e1 * u).sum(1), (e2 * u).sum(1)], -1), np.stack([(e1 * v).sum(1), (e2 * v).sum(1)], -1)], 1)
    Ds = np.stack([X[T[:, 1]] - X[T[:, 0]], X[T[:, 2]] - X[T[:, 0]]], -1)  # (m, 3, 2)
    F = Ds @ np.linalg.inv(Dm)
    return np.linalg.norm(F, axis=1).ravel() - 1.0  # column norms: warp, weft


def _strains(sim, V, T, i=0):
    """What the limit bounds: yarn strains for orthotropic materials (all presets but leather),
    edge strains for isotropic ones."""
    X = np.asarray(sim.positions(i))
    if sim.cloths[i].material.orthotropic:
        return yarn_strains(X, V, T)
    return _edge_strains(X, V, T)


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


# --- the limit as a material field (issue 12 item 3) -------------------------------------------------

def test_presets_carry_their_strain_limit():
    for name in ("cotton", "denim", "silk", "satin", "wool"):
        assert muslin.Material.preset(name).strain_limit == pytest.approx(0.10)  # wovens
    assert muslin.Material.preset("jersey").strain_limit == pytest.approx(0.20)  # the knit
    assert muslin.Material().strain_limit is None  # a custom material: the simulator's


def test_a_hanging_jersey_sheet_keeps_its_presets_limit_at_every_step():
    """No strain_limit given to the simulator: the jersey preset's own 20% holds on every edge at
    every step (within the projection's documented 0.1%)."""
    V, T, sim = _jersey_sheet(self_collision=False)
    worst = 0.0
    for _ in range(12):
        for _ in range(sim.substeps):
            sim.step()
            worst = max(worst, _strains(sim, V, T).max())
    limit = muslin.Material.preset("jersey").strain_limit
    assert worst <= bound(limit), worst
    assert worst > 0.9 * limit  # the unlimited sheet goes far beyond: the limit is what holds it


def test_an_isotropic_material_is_limited_on_every_edge():
    """An isotropic sheet (no yarns): every edge, diagonals included, stays within the limit."""
    n = 21
    V, T = grid_sheet(1.0, 1.0, n, n, origin=(0, 0, 1), plane="xz")
    soft = muslin.Material(density_kg_m2=0.187, thickness_m=6e-4, youngs_modulus_pa=26.0 / 6e-4, poisson_ratio=0.0,
                           bending_stiffness_n_m=4.7e-6, strain_limit=0.1)
    sim = muslin.Simulator(muslin.Cloth(V, T, soft, pinned=[n * (n - 1), n * n - 1]), self_collision=False)
    worst = 0.0
    for _ in range(8 * sim.substeps):
        sim.step()
        worst = max(worst, _edge_strains(sim.positions(), V, T).max())
    assert 0.09 < worst <= bound(0.1), worst


def test_yarn_limit_leaves_the_bias_free_to_shear():
    """An orthotropic sheet limited along its yarns: the warp and weft stay within the limit while
    diagonal edges shear beyond it, as a woven's bias does."""
    V, T, sim = _jersey_sheet(strain_limit=0.05, self_collision=False)
    for _ in range(8):
        sim.advance_frame()
    X = sim.positions()
    assert yarn_strains(X, V, T).max() <= bound(0.05)
    assert _edge_strains(X, V, T).max() > 0.08


@pytest.mark.parametrize("limit", [None, 0.03])
def test_a_jersey_sheet_dropped_on_a_sphere_keeps_its_limit_at_every_step(limit):
    """The preset's own limit (20%) and a tight 3% one at contact: no yarn jumps beyond it at any
    step.  (Before the limit ran again after the collision response, the 3% limit reached 14%.)"""
    n = 21
    V, T = grid_sheet(0.4, 0.4, n, n, origin=(-0.2, -0.2, 0.2), plane="xy")
    S, F = icosphere(0.12, 3)
    material = muslin.Material.preset("jersey")
    if limit is not None:
        material.strain_limit = limit
    sim = muslin.Simulator(muslin.Cloth(V, T, material), colliders=[muslin.Collider(S, F, contact_distance_m=0.005)])
    worst = 0.0
    for _ in range(10 * sim.substeps):
        sim.step()
        strains = _strains(sim, V, T)
        assert sim.stats()["max_strain"] == pytest.approx(strains.max(), abs=1e-9)  # the stat sees the final positions
        worst = max(worst, strains.max())
        assert worst <= bound(material.strain_limit)
    assert worst > 0.25 * material.strain_limit, worst  # the landing really stretched it


def _ribbon_above_a_slope(rows):
    """scenes.ribbon_on_slope(rows) at defaults: (V, T, simulator, collider meshes)."""
    scene = ribbon_on_slope(rows)
    colliders = [(c["vertices"], c["triangles"]) for c in scene["colliders"]]
    sim = muslin.Simulator(muslin.Cloth(scene["vertices"], scene["triangles"], "cotton"), colliders=[
        muslin.Collider(c["vertices"], c["triangles"], contact_distance_m=0.005, friction=c["friction"])
        for c in scene["colliders"]])
    return scene["vertices"], scene["triangles"], sim, colliders


def test_a_ribbon_falling_onto_a_slope_and_piling_up_keeps_its_limit_at_every_step():
    """A 1 m cotton ribbon (5.3 mm edges) dropped end first onto a 40-degree plane, off it onto the
    floor, folding onto itself: the stopping impulses, the repulsion and the rigid impact zones stop
    some rows while the next still fall, which stretched yarns to 393% (84 of 150 steps beyond the
    limit) when the limit ran only before the response.  Now the limit and the response alternate
    (up to 8 rounds, the response last): every step stays within the limit's projection tolerance
    but for the rare step that needs more rounds, which stays within one point of strain."""
    V, T, sim, colliders = _ribbon_above_a_slope(190)
    limit = muslin.Material.preset("cotton").strain_limit
    beyond = 0
    for step in range(30 * sim.substeps):
        sim.step()
        worst = yarn_strains(np.asarray(sim.positions()), V, T).max()
        assert worst <= limit + 0.01, worst
        beyond += worst > bound(limit)
        if step % sim.substeps == sim.substeps - 1:  # and no strain is bought with a crossing
            found = count_intersections(np.asarray(sim.positions()), T, colliders)
            assert found["self"] == 0 and found["colliders"] == 0, (step, found)
    assert beyond <= 3, beyond
    totals = sim.stats()
    # it piled up (layers in contact: 41,323 cloth-cloth pairs within the distance over the run), and
    # the rounds acted
    assert totals["total_self_contacts"] > 10_000 and totals["total_strain_limit_rounds"] > 0
    assert np.asarray(sim.positions())[:, 2].max() < 0.0  # it slid off the plane onto the floor


def test_a_two_metre_ribbon_piling_on_a_slope_never_crosses_itself_and_keeps_its_limit():
    """The same slope with a 2 m ribbon (4,147 vertices), which piles up on the floor in layers: the
    rounds of limit and response stopped after a limit whose motion no response had checked, and
    the pile crossed itself (45ad51b: from frame 28, 475 intersecting triangle pairs by frame 60).
    A round that stops keeps the limited motion only if the response finds nothing in it.  And no
    step leaves a yarn beyond the limit: impact zones on the slope held at x0 while the ribbon slid
    into them compressed its yarns to -72%, and the solve that released it made a step with 92%
    yarn strain at frame 14 (before zones touching a collider slid)."""
    V, T, sim, colliders = _ribbon_above_a_slope(377)
    limit = muslin.Material.preset("cotton").strain_limit
    for frame in range(32):
        for _ in range(sim.substeps):
            sim.step()
            worst = yarn_strains(np.asarray(sim.positions()), V, T).max()
            assert worst <= limit + 0.01, (frame + 1, worst)
        if frame >= 24:
            found = count_intersections(np.asarray(sim.positions()), T, colliders)
            assert found["self"] == 0 and found["colliders"] == 0, (frame + 1, found)
    assert sim.stats()["total_self_contacts"] > 100_000  # it piled up (980,295 pairs in contact over the run)


def _two_sheets(**kwargs):
    n = 13
    loose = muslin.Material.preset("jersey")
    tight = muslin.Material.preset("jersey")
    tight.strain_limit = 0.05
    cloths, meshes = [], []
    for k, material in enumerate((loose, tight)):
        V, T = grid_sheet(0.6, 0.6, n, n, origin=(k * 1.0, 0, 1), plane="xz")
        cloths.append(muslin.Cloth(V, T, material, pinned=[n * (n - 1), n * n - 1], name=f"sheet{k}"))
        meshes.append((V, T))
    return meshes, muslin.Simulator(cloths, self_collision=False, **kwargs)


def _cloth_strains(sim, i, V, T):
    return _strains(sim, V, T, i)


def test_each_cloth_keeps_its_own_materials_limit_and_the_simulators_overrides_them():
    meshes, sim = _two_sheets()
    worst = [0.0, 0.0]
    for _ in range(8 * sim.substeps):
        sim.step()
        for i in range(2):
            worst[i] = max(worst[i], _cloth_strains(sim, i, *meshes[i]).max())
    assert worst[0] <= bound(0.20) and worst[1] <= bound(0.05)
    assert worst[0] > 0.1  # the loose one really stretched past the tight one's limit
    meshes, sim = _two_sheets(strain_limit=0.05)  # given: every edge, both materials
    worst = [0.0, 0.0]
    for _ in range(8 * sim.substeps):
        sim.step()
        for i in range(2):
            worst[i] = max(worst[i], _cloth_strains(sim, i, *meshes[i]).max())
    assert max(worst) <= bound(0.05)


def test_the_paper_dress_landing_at_the_draft_step_keeps_its_yarns_near_the_limit():
    """At 2 substeps a frame the dress lands on the mannequin with 1,637 CCD impacts in one step, and
    limit and response take all 8 rounds.  The rounds used to stop when the count of long yarns did
    not halve, whatever their strain: 28.1% yarn strain left in that step against the 10% limit.
    Now a round that finds a yarn more than 5% beyond its length is never the last: 15.7%."""
    body = mannequin()
    garment = dress(body)
    sim = muslin.Simulator(muslin.Cloth(garment["vertices"], garment["triangles"], "cotton", pinned=garment["pinned"]),
                           quality="draft", colliders=[muslin.Collider(body["vertices"], body["triangles"],
                                                                       contact_distance_m=0.005, friction=0.5)])
    worst, impacts = 0.0, 0
    for _ in range(5 * sim.substeps):
        sim.step()
        worst = max(worst, sim.stats()["max_strain"])
        impacts = max(impacts, sim.stats()["ccd_impacts"])
    assert impacts > 1000  # the landing happened inside the run
    assert worst < 0.2, worst
