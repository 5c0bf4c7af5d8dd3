"""Cloth self-collision response: a folded sheet dropped on a floor and a ribbon piling up on it stay
free of intersections at every frame (checked by an exact brute-force test apart from the engine,
tri_tri.py); without self collision the same scenes do intersect; results are thread-independent."""
import numpy as np
import pytest

import muslin
from muslin.scenes import grid_sheet, rectangle
from tests.helpers.tri_tri import intersecting_triangle_pairs

FLOOR_THICKNESS = 0.005


def floor(size=2.0):
    V = np.array([[-size, -size, 0.0], [size, -size, 0.0], [size, size, 0.0], [-size, size, 0.0]])
    return muslin.Collider(V, np.array([[0, 1, 2], [0, 2, 3]], np.int32), contact_distance_m=FLOOR_THICKNESS, friction=0.3,
                           name="floor")


def folded_strip(length=0.2, width=0.08, columns=11, rows=5, gap=0.004, height=0.05):
    """A strip folded in half about x = length: the lower layer at z = height, the upper one `gap`
    above it, joined by a vertical band at the fold.  Column k < columns is the lower layer,
    column columns + k the upper one, both running along the strip."""
    dx = length / (columns - 1)
    cols = [(k * dx, height) for k in range(columns)] + [(length - k * dx, height + gap) for k in range(columns)]
    ys = np.linspace(0.0, width, rows)
    V = np.array([[x, y, z] for x, z in cols for y in ys])
    F = []
    for c in range(len(cols) - 1):
        for r in range(rows - 1):
            a, b, d, e = c * rows + r, (c + 1) * rows + r, (c + 1) * rows + r + 1, c * rows + r + 1
            F += [(a, b, d), (a, d, e)] if (c + r) % 2 == 0 else [(a, b, e), (b, d, e)]
    return V, np.array(F, np.int32)


def ribbon(width=0.05, length=0.5, nx=3, ny=26, tilt_deg=8.0):
    """A vertical ribbon, its lower end 1 cm above the floor, tilted so it folds over as it piles up."""
    V, F = grid_sheet(width, length, nx, ny, origin=(0.0, 0.0, 0.0), plane="xz")
    a = np.radians(tilt_deg)
    R = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    return V @ R.T + np.array([0.0, 0.0, 0.01]), F


def run(V, F, frames, self_collision=True, threads=1, record=None, **kwargs):
    sim = muslin.Simulator(muslin.Cloth(V, F, "cotton"), colliders=[floor()], threads=threads,
                           self_collision=self_collision, **kwargs)
    worst = 0
    for _ in range(frames):
        sim.advance_frame()
        x = sim.positions()
        assert np.isfinite(x).all()
        assert x[:, 2].min() > 0.0, "a vertex went through the floor"
        worst = max(worst, len(intersecting_triangle_pairs(x, F)))
        if record is not None:
            record.append(x.copy())
    return sim, worst


def test_reference_detects_a_crossing_and_ignores_adjacent_triangles():
    # Two triangles piercing each other, and a fan of adjacent triangles (never counted).
    X = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0.2, 0.2, -0.5], [0.3, 0.2, 0.5], [0.2, 0.3, 0.5], [1, 1, 0]], float)
    F = np.array([[0, 1, 2], [3, 4, 5], [1, 6, 2]])
    assert intersecting_triangle_pairs(X, F).tolist() == [[0, 1]]
    X[3:6, 2] += 1.0  # lifted clear of the plane
    assert len(intersecting_triangle_pairs(X, F)) == 0


def test_folded_sheet_dropped_on_the_floor_never_intersects_itself():
    V, F = folded_strip()
    assert len(intersecting_triangle_pairs(V, F)) == 0
    sim, worst = run(V, F, frames=20)
    assert worst == 0, f"{worst} intersecting triangle pairs"
    x = sim.positions()
    # Both layers landed; every vertex of the upper layer lies above its partner in the lower one.
    half = len(V) // 2
    lower, upper = x[:half].reshape(11, 5, 3), x[half:].reshape(11, 5, 3)[::-1]
    assert x[:, 2].max() < 0.02
    assert (upper[..., 2] > lower[..., 2]).all()
    stats = sim.stats()
    for key in ("self_contacts", "self_impacts", "impact_zones"):
        assert key in stats and f"total_{key}" in stats
    assert stats["total_self_contacts"] > 0


def test_ribbon_piling_up_on_the_floor_never_intersects_itself():
    V, F = ribbon()
    sim, worst = run(V, F, frames=30)
    assert worst == 0, f"{worst} intersecting triangle pairs"
    x = sim.positions()
    # Fallen from 0.51 m and folded onto itself: the orthotropic cotton preset (soft shear) piles it
    # 0.11 m high at frame 30, the former isotropic one below 0.1 m.
    assert x[:, 2].max() < 0.15, "the ribbon has piled up on the floor"
    assert x[:, 2].min() > 0.0
    assert sim.stats()["total_self_contacts"] > 0


@pytest.mark.parametrize("springs", [True, False])
def test_self_collision_is_thread_independent(springs):
    # With the contact springs (the default) the ribbon's folds land on them; without, on the
    # repulsion and stopping impulses alone: both paths bit-identical for 1 and 2 threads.
    V, F = ribbon()
    one, two = [], []
    kwargs = {} if springs else {"self_contact_stiffness": 0.0}
    sim, _ = run(V, F, frames=12, threads=1, record=one, **kwargs)
    assert sim.stats()["total_self_contacts"] > 0
    assert springs or sim.stats()["total_self_impacts"] > 0
    run(V, F, frames=12, threads=2, record=two, **kwargs)
    for a, b in zip(one, two):
        assert np.array_equal(a, b)


@pytest.mark.parametrize("impulses, zones", [(0, 16), (0, 0)])
def test_fail_safe_alone_keeps_the_ribbon_free_of_intersections(impulses, zones):
    # No stopping impulses: the rigid impact zones (then the freeze), or the freeze alone, must
    # still leave every frame intersection-free.  The tolerance is pinned: this trajectory is one
    # that needs the zones (at the default 1e-4 the ribbon lands without one).
    V, F = ribbon()
    sim, worst = run(V, F, frames=20, self_impulse_iterations=impulses, self_zone_iterations=zones,
                     cg_tolerance=1e-5)
    assert worst == 0, f"{worst} intersecting triangle pairs"
    stats = sim.stats()
    if zones:
        assert stats["total_impact_zones"] > 0
    else:
        assert stats["total_self_frozen"] > 0


def test_without_self_collision_the_folded_sheet_intersects():
    V, F = folded_strip()
    _, worst = run(V, F, frames=20, self_collision=False)
    assert worst > 0


def test_self_thickness_is_validated():
    V, F = folded_strip()
    with pytest.raises(ValueError, match="self_contact_distance_m"):
        muslin.Simulator(muslin.Cloth(V, F, "cotton"), self_collision=True, self_contact_distance_m=-1.0)


def napkin_in_hammock(self_collision):
    """A small sheet dropped into a larger one pinned at its four corners (contact between two cloths)."""
    A, FA = grid_sheet(0.3, 0.3, 9, 9, origin=(-0.15, -0.15, 0.0), plane="xy")
    pins = [0, 8, 72, 80]
    B, FB = grid_sheet(0.15, 0.15, 6, 6, origin=(-0.07, -0.08, 0.03), plane="xy")
    sim = muslin.Simulator([muslin.Cloth(A, FA, "cotton", pinned=pins, name="hammock"),
                            muslin.Cloth(B, FB, "cotton", name="napkin")], self_collision=self_collision)
    return sim, A, np.concatenate([FA, FB + len(A)]), pins


@pytest.mark.parametrize("self_collision", [True, False])
def test_napkin_caught_by_a_pinned_hammock(self_collision):
    sim, A, F, pins = napkin_in_hammock(self_collision)
    for _ in range(20):
        sim.advance_frame()
        x = np.concatenate([sim.positions(0), sim.positions(1)])
        assert len(intersecting_triangle_pairs(x, F)) == 0
        assert np.array_equal(sim.positions(0)[pins], A[pins]), "pinned vertices (infinite mass) never move"
    if self_collision:
        # Caught: it rests in the sagging hammock, above its lowest point.
        assert sim.positions(1)[:, 2].min() > sim.positions(0)[:, 2].min() - 0.001
        assert sim.positions(1)[:, 2].min() > -0.05
    else:
        assert sim.positions(1)[:, 2].max() < -0.5, "without self collision the napkin falls through"


@pytest.mark.parametrize("springs", [True, False])
def test_sheet_draped_over_a_sphere_never_intersects_itself(springs):
    # Coarse drape whose folds close within a 2-ring of the mesh: vertex-triangle and edge-edge pairs
    # there are never tested by the traversal (every triangle pair holding them shares a vertex), so
    # this checks that the response tests them separately: in proximity (the contact springs catch
    # the closing folds) and, with the springs off, in the CCD of the stopping impulses.
    from tests.helpers.collider_meshes import icosphere
    SV, SF = icosphere(0.2, 3)
    V, F = grid_sheet(0.8, 0.8, 24, 24, origin=(-0.4, -0.4, 0.23), plane="xy")
    # A limp jersey: stretchy enough that its folds close fast enough for stopping impulses (cotton's
    # close under repulsion alone once the step is implicit in the tension stiffness).  A quarter of
    # the preset's bending: with the calibrated plate bending the preset's folds no longer close
    # within 16 frames (the former hinge bending was 18-30% too soft and zig-zagged), and at half of
    # it whether a fold closes by impact within 20 frames changed with rounding-level changes of the
    # solver (measured: impacts from frame 10, or none); at a quarter both closed by impact.
    limp_jersey = muslin.Material.preset("jersey")
    limp_jersey.bending_stiffness_n_m *= 0.25
    sim = muslin.Simulator(muslin.Cloth(V, F, limp_jersey), self_collision=True,
                           colliders=[muslin.Collider(SV, SF, contact_distance_m=0.005, friction=0.3)],
                           **({} if springs else {"self_contact_stiffness": 0.0}))
    for _ in range(20):
        sim.advance_frame()
        assert len(intersecting_triangle_pairs(sim.positions(), F)) == 0
    assert sim.stats()["total_self_contacts" if springs else "total_self_impacts"] > 0


def test_vertical_sheet_crumpling_on_the_floor_stays_above_it_and_unintersected():
    # Impact zones form against the floor here; a zone touching a collider never rotates with its
    # momentum (colliders are infinite mass; moving it so once carried a vertex through the floor):
    # it slides with its floor contacts, or, if the floor then has to correct it, is held at x0.
    V, F = grid_sheet(0.6, 0.6, 20, 20, origin=(-0.3, -0.3, 0.01), plane="xz")
    sim, worst = run(V, F, frames=30)  # at the default step its folds meet after 15 frames
    assert worst == 0, f"{worst} intersecting triangle pairs"
    assert sim.stats()["total_self_impacts"] > 0


def test_fine_sheet_is_not_pushed_apart_in_its_own_plane():
    # 2 mm cells: a vertex is ~1.4 mm from triangles of its 2-ring, inside the 3 mm self thickness.
    # Those rest-state neighbours are not contacts; repelling them would stretch the falling sheet.
    V, F = grid_sheet(0.06, 0.06, 30, 30, plane="xy")
    runs = []
    for self_collision in (False, True):
        sim = muslin.Simulator(muslin.Cloth(V, F, "cotton"), self_collision=self_collision)
        for _ in range(3):
            sim.advance_frame()
        runs.append(np.array(sim.positions()))
    assert sim.stats()["total_self_contacts"] == 0
    assert np.array_equal(runs[0], runs[1])


def sheets_on_an_incline(layers, frames=12):
    """`layers` 0.3 m cotton sheets stacked 4 mm and 20 mm above a frictionless 30-degree incline,
    released at rest: each layer's mean downhill speed after `frames` frames, and the simulator."""
    CV, CF = rectangle((0.0, 0.0, 0.0), (2.0, 3.0), tilt_deg=30.0, subdivisions=6)
    normal = np.cross(CV[CF[0, 1]] - CV[CF[0, 0]], CV[CF[0, 2]] - CV[CF[0, 0]])
    normal /= np.linalg.norm(normal)
    downhill = np.cross(normal, [1.0, 0.0, 0.0])
    downhill *= -np.sign(downhill[2])
    V, F = rectangle((0.0, 0.0, 0.0), (0.3, 0.3), tilt_deg=30.0, subdivisions=15)
    cloths = [muslin.Cloth(V + height * normal, F, "cotton") for height in (0.004, 0.020)[:layers]]
    sim = muslin.Simulator(cloths, threads=2, colliders=[muslin.Collider(CV, CF, contact_distance_m=0.005, friction=0.0)])
    for _ in range(frames):
        sim.advance_frame()
    speeds = [float((sim.velocities(i) @ downhill).mean()) for i in range(layers)]
    layered = np.vstack([sim.positions(i) for i in range(layers)])
    return speeds, sim, intersecting_triangle_pairs(layered, np.vstack([F + k * len(V) for k in range(layers)]))


def test_two_sheets_stacked_on_a_frictionless_incline_slide_as_one_sheet_does():
    """The top sheet lands on the bottom one and rigid impact zones form between them while the
    bottom sheet touches the incline.  Such a zone was held at x0 (the collider is infinite mass),
    every step: both sheets stayed where they landed (downhill speed 0.000 m/s after 0.5 s, against
    one sheet's 1.18, air drag its terminal speed's limit).  Now the zone slides with its members
    on the incline."""
    (alone,), _, _ = sheets_on_an_incline(1)
    (bottom, top), sim, crossing = sheets_on_an_incline(2)
    assert sim.stats()["total_impact_zones"] > 0  # the path under test
    assert alone > 1.0
    assert bottom == pytest.approx(alone, rel=0.05) and top == pytest.approx(alone, rel=0.05), (alone, bottom, top)
    assert len(crossing) == 0
