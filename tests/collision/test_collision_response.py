"""Cloth-vs-collider response: sheets on a sphere, a box edge and an incline, checked against
analytic references (sphere radius, exact inside tests, Coulomb sliding), thread independence and
input validation."""
import numpy as np
import pytest

import muslin
from tests.helpers.collider_meshes import box, icosphere, inside_closed_mesh
from tests.helpers.simhelpers import sliding_acceleration
from muslin.intersections import count_intersections, mesh_edges
from muslin.scenes import grid_sheet, rectangle, ribbon_on_slope

THICKNESS = 0.005


def drop_on_sphere(threads=1, frames=30, partitions=0, radius=0.2):
    SV, SF = icosphere(radius, 3)
    V, F = grid_sheet(0.5, 0.5, 12, 12, origin=(-0.25, -0.25, radius + 0.03), plane="xy")
    sim = muslin.Simulator(muslin.Cloth(V, F, "cotton"), threads=threads, partitions=partitions,
                           colliders=[muslin.Collider(SV, SF, contact_distance_m=THICKNESS, friction=0.3, name="sphere")])
    return sim, SV, SF


def test_sheet_dropped_on_a_sphere_rests_outside_it():
    radius = 0.2
    sim, SV, SF = drop_on_sphere(radius=radius)
    # Faces of the icosphere lie inside the sphere by at most their sagitta; the contact layer is 5 mm.
    sagitta = radius - np.linalg.norm(SV[SF].mean(axis=1), axis=1).min()
    assert sagitta < 1e-3
    touched = False
    for _ in range(30):
        sim.advance_frame()
        x = sim.positions()
        d = np.linalg.norm(x, axis=1)
        assert d.min() >= radius - sagitta, "a cloth vertex is inside the sphere"
        assert not inside_closed_mesh(x, SV, SF).any(), "a cloth vertex is inside the collider mesh"
        touched |= sim.stats()["contacts"] > 0
    assert touched
    # It rests on the sphere, within the contact layer, and has draped over it (not bounced away).
    assert d.min() < radius + 1.5 * THICKNESS
    assert d.min() > radius - sagitta + 0.5 * THICKNESS
    assert sim.positions()[:, 2].min() < radius - 0.1
    assert sim.kinetic_energy() < 1e-3
    stats = sim.stats()
    for key in ("coll_handling", "coll_refit", "coll_traversal", "coll_response"):
        assert stats[key] >= 0.0 and stats[f"total_{key}"] > 0.0
    assert stats["coll_handling"] == pytest.approx(stats["coll_refit"] + stats["coll_traversal"] + stats["coll_response"])
    assert stats["contacts"] > 0 and stats["total_contacts"] > 0


def test_sheet_dropped_on_a_box_edge_rests_outside_the_box():
    lo, hi = np.array([-0.2, -0.2, -0.3]), np.array([0.2, 0.2, 0.0])
    BV, BF = box(lo, hi)
    V, F = grid_sheet(0.4, 0.2, 17, 9, origin=(-0.1, -0.1, 0.02), plane="xy")
    sim = muslin.Simulator(muslin.Cloth(V, F, "cotton"),
                           colliders=[muslin.Collider(BV, BF, contact_distance_m=THICKNESS, friction=0.6, name="box")])
    for _ in range(30):
        sim.advance_frame()
        x = sim.positions()
        strictly_inside = np.all((x > lo) & (x < hi), axis=1)
        assert not strictly_inside.any(), "a cloth vertex is inside the box"
        assert not inside_closed_mesh(x, BV, BF).any()
    on_top = (x[:, 0] < hi[0]) & (x[:, 2] > hi[2])
    assert on_top.any() and x[on_top, 2].min() > hi[2] + 0.5 * THICKNESS
    assert x[on_top, 2].max() < hi[2] + 3 * THICKNESS  # resting on the top face, not floating
    hanging = x[:, 0] > hi[0]
    assert x[hanging, 2].min() < hi[2] - 0.05  # the overhang folds down over the edge
    assert x[hanging, 0].min() > hi[0]  # ...and stays off the side face


def incline(angle_deg, friction, frames, n=6, size=0.1, cloth_friction=None):
    """A sheet lying on a plane tilted by `angle_deg` about y; returns down-slope displacements of
    the sheet's centre per frame and the frame duration."""
    a = np.radians(angle_deg)
    R = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])  # +x tilts downwards
    PV = np.array([[-2.0, -1.0, 0.0], [2.0, -1.0, 0.0], [2.0, 1.0, 0.0], [-2.0, 1.0, 0.0]]) @ R.T
    PF = np.array([[0, 1, 2], [0, 2, 3]], np.int32)
    V, F = grid_sheet(size, size, n, n, origin=(-size / 2, -size / 2, THICKNESS - 2e-5), plane="xy")
    sim = muslin.Simulator(muslin.Cloth(V @ R.T, F, "cotton", friction=cloth_friction), air_drag=0.0,
                           colliders=[muslin.Collider(PV, PF, contact_distance_m=THICKNESS, friction=friction)])
    down = R @ np.array([1.0, 0.0, 0.0])
    start = sim.positions().mean(axis=0)
    s = []
    for _ in range(frames):
        sim.advance_frame()
        s.append((sim.positions().mean(axis=0) - start) @ down)
    return np.array(s), sim.frame_duration


def test_sheet_on_an_incline_sticks_with_friction_above_tan_angle():
    angle = 20.0
    mu = 1.2 * np.tan(np.radians(angle))
    s, _ = incline(angle, mu, frames=24)
    assert abs(s[-1]) < 1e-3, f"sheet slid {s[-1]:.4g} m with mu = {mu:.3f} > tan(angle)"


def test_frictionless_incline_slides_with_g_sin_angle_and_kinetic_friction_slows_it():
    angle, g = 20.0, 9.81
    frames = 18
    s, T = incline(angle, 0.0, frames)
    assert sliding_acceleration(s, T) == pytest.approx(g * np.sin(np.radians(angle)), rel=0.005)
    # Coulomb sliding: a = g (sin - mu cos) for mu below tan(angle).
    mu = 0.2
    s, _ = incline(angle, mu, frames)
    a_ref = g * (np.sin(np.radians(angle)) - mu * np.cos(np.radians(angle)))
    assert sliding_acceleration(s, T) == pytest.approx(a_ref, rel=0.005)
    # ...from the first frame on (against the scheme's exact a (1 + h / t)): friction grips with the
    # normal force of the step it acts in, so the sheet sinking into its contact layer over the
    # first steps slides no further for it (with the force at x0 alone: 3.6% further at 1/72 s).
    t_end, h = T * frames, muslin.quality.QUALITY_LEVELS["default"].step_s
    assert 2 * s[-1] / t_end ** 2 == pytest.approx(a_ref * (1 + h / t_end), rel=0.01)


def test_cloth_friction_combines_with_the_colliders_by_geometric_mean():
    angle, g, frames = 20.0, 9.81, 18
    # cloth 0.1 on a 0.4 collider: sqrt(0.04) = 0.2, Coulomb sliding at g (sin - 0.2 cos)
    s, T = incline(angle, 0.4, frames, cloth_friction=0.1)
    a_ref = g * (np.sin(np.radians(angle)) - 0.2 * np.cos(np.radians(angle)))
    assert sliding_acceleration(s, T) == pytest.approx(a_ref, rel=0.005)
    # a frictionless cloth slides freely even on a sticky collider
    s, _ = incline(angle, 1.0, frames, cloth_friction=0.0)
    assert sliding_acceleration(s, T) == pytest.approx(g * np.sin(np.radians(angle)), rel=0.005)
    with pytest.raises(ValueError, match="friction must be in"):
        muslin.Cloth(*grid_sheet(0.1, 0.1, 3, 3), friction=-0.5)


def test_one_and_two_threads_give_bit_identical_positions():
    runs = []
    for threads in (1, 2):
        sim, _, _ = drop_on_sphere(threads=threads, partitions=2)
        for _ in range(12):
            sim.advance_frame()
        assert sim.stats()["total_contacts"] > 0
        runs.append(np.array(sim.positions()))
    assert np.array_equal(runs[0], runs[1])


def test_bad_collider_input_raises_with_clear_messages():
    V, F = box([0, 0, 0], [1, 1, 1])
    with pytest.raises(ValueError, match=r"shape \(n, 3\)"):
        muslin.Collider(V[:, :2], F)
    bad = V.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="row 3 has a NaN"):
        muslin.Collider(bad, F)
    sim, SV, _ = drop_on_sphere()

    def build(bad):  # the simulator checks each collider once, naming its index in the scene
        return muslin.Simulator(sim.cloths, colliders=[muslin.Collider(V, F), bad])

    with pytest.raises(ValueError, match="uses vertex 8, out of range for 8 vertices"):
        build(muslin.Collider(V, np.vstack([F, [[0, 1, 8]]])))
    with pytest.raises(ValueError, match=r"collider 1 .*triangle 12 \[0, 5, 5\] repeats a vertex"):
        build(muslin.Collider(V, np.vstack([F, [[0, 5, 5]]])))
    with pytest.raises(ValueError, match=r"collider 1 \('floor'\): contact_distance_m must be in"):
        build(muslin.Collider(V, F, contact_distance_m=0.0, name="floor"))
    with pytest.raises(ValueError, match="friction must be"):
        build(muslin.Collider(V, F, friction=-0.1))
    with pytest.raises(ValueError, match="is empty"):
        build(muslin.Collider(np.zeros((0, 3)), np.zeros((0, 3), np.int32)))
    with pytest.raises(TypeError, match="muslin.Collider"):
        muslin.Simulator(sim.cloths, colliders=["sphere"])
    with pytest.raises(ValueError, match="rows but it has"):
        sim.set_collider_positions(0, SV[:-1])
    with pytest.raises(IndexError, match="out of range"):
        sim.set_collider_positions(1, SV)


def test_scripted_collider_lifts_the_sheet_resting_on_it():
    PV = np.array([[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [1.0, 1.0, 0.0], [-1.0, 1.0, 0.0]])
    PF = np.array([[0, 1, 2], [0, 2, 3]], np.int32)
    V, F = grid_sheet(0.2, 0.2, 8, 8, origin=(-0.1, -0.1, THICKNESS - 2e-5), plane="xy")
    sim = muslin.Simulator(muslin.Cloth(V, F, "cotton"), colliders=[muslin.Collider(PV, PF, contact_distance_m=THICKNESS)])
    lift = 0.004  # per frame: 0.96 m/s, several times the thickness per frame
    for frame in range(1, 13):
        sim.set_collider_positions(0, PV + [0.0, 0.0, lift * frame])
        sim.advance_frame()
        z = sim.positions()[:, 2]
        assert z.min() > lift * frame, "a cloth vertex is below the moving floor"
    assert z.min() < lift * 12 + 2 * THICKNESS  # carried along, not thrown off
    for _ in range(3):  # no new target: the floor stays where it is
        sim.advance_frame()
    assert sim.positions()[:, 2].min() > lift * 12


def ridge(half_width=0.01, height=0.1, length=0.4):
    """A closed tent-shaped prism along y whose sharp top edge (z = 0) is its only feature."""
    y0, y1 = -length / 2, length / 2
    V = np.array([[0, y0, 0], [-half_width, y0, -height], [half_width, y0, -height],
                  [0, y1, 0], [-half_width, y1, -height], [half_width, y1, -height]], float)
    F = np.array([[0, 2, 1], [3, 4, 5], [0, 1, 4], [0, 4, 3], [0, 3, 5], [0, 5, 2], [1, 2, 5], [1, 5, 4]], np.int32)
    return V, F


def drape_without_crossing(V, F, CV, CF, name, frames=24):
    """Drops the sheet (V, F) on collider (CV, CF) for `frames` frames, asserting at every frame that
    no cloth triangle crosses a collider triangle (exact check); returns the simulator."""
    from tests.helpers.tri_tri import intersecting_triangle_pairs

    sim = muslin.Simulator(muslin.Cloth(V, F, "cotton"), self_collision=False,
                           colliders=[muslin.Collider(CV, CF, contact_distance_m=THICKNESS, friction=0.5, name=name)])
    X_all_F = np.vstack([F, CF + len(V)])
    for frame in range(frames):
        sim.advance_frame()
        pairs = intersecting_triangle_pairs(np.vstack([sim.positions(), CV]), X_all_F)
        crossing = [(f, g) for f, g in pairs if (f < len(F)) != (g < len(F))]
        assert not crossing, f"frame {frame + 1}: cloth crosses the {name} at triangle pairs {crossing[:5]}"
    return sim


def test_coarse_sheet_on_a_sharp_ridge_is_held_by_its_edge_without_crossing_it():
    # 7.5 cm cells and the ridge's edge midway between two vertex columns: no cloth vertex ever
    # meets a ridge face, so only the edge-edge and ridge-vertex impacts can hold the sheet.
    V, F = grid_sheet(0.3, 0.3, 4, 4, origin=(-0.1125, -0.15, 0.02), plane="xy")
    sim = drape_without_crossing(V, F, *ridge(), name="ridge")
    assert sim.stats()["total_contacts"] > 0  # edge-edge springs hold it (CCD impulses stop what they miss)
    assert sim.positions()[:, 2].max() > -0.02, "the sheet fell through the ridge"


def shallow_roof(crease_deg=5.0, turn_deg=0.0, half_width=1.0, length=1.0):
    """Two faces (two triangles each) meeting at z = 0 along y turned by turn_deg about z, with a
    convex crease of crease_deg: an edge smooth by the collider's ~10 degree rule, like a bump of a
    finely tessellated body."""
    drop = -half_width * np.tan(np.radians(crease_deg / 2))
    y0, y1 = -length / 2, length / 2
    V = np.array([[-half_width, y0, drop], [-half_width, y1, drop], [0, y0, 0], [0, y1, 0],
                  [half_width, y0, drop], [half_width, y1, drop]], float)
    F = np.array([[0, 2, 3], [0, 3, 1], [2, 4, 5], [2, 5, 3]], np.int32)
    a = np.radians(turn_deg)
    return V @ np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]]).T, F


@pytest.mark.parametrize("turn_deg", [0.0, 30.0])
def test_a_coarse_sheet_on_a_smooth_convex_crease_never_crosses_it(turn_deg):
    # Edges 25 cm long across a 5 degree crease: when the cloth vertices rest on the faces at the
    # contact distance, the crease stands 5.9 mm above the chord between them, so the crease cuts
    # through the cloth edges unless the edge-edge impacts stop it; no cloth vertex meets a face
    # on the way and the crease's ends lie outside the sheet.  Turned 30 degrees, the crease runs
    # across the quad's edges obliquely.  (Found on a sheet dropped on the mannequin at 10
    # substeps: a smooth vertex of the chin crossed a cloth edge.)
    V, F = grid_sheet(0.5, 0.2, 2, 3, origin=(-0.25, -0.1, 0.01), plane="xy")
    drape_without_crossing(V, F, *shallow_roof(turn_deg=turn_deg), name="roof")


@pytest.mark.parametrize("dt, height", [(1.0 / 120.0, 0.405), (1.0 / 72.0, 0.41)])
def test_a_sheet_falling_fast_onto_a_floor_lands_at_the_contact_distance_and_stays_there(dt, height):
    """A flat sheet 11.8 mm (dt 1/120 s) or 13.9 mm (1/72 s) above a floor at a step's start, falling
    further than that in the step: the stopping impulse takes it to the contact distance and no
    further (an impulse that stops it dead leaves it hovering that high, to fall again and bounce
    off the penalty layer), and it rests there.  The heights put the impact step's start well
    above the contact distance at each step size."""
    V, F = grid_sheet(0.2, 0.2, 5, 5, origin=(-0.1, -0.1, height), plane="xy")
    sim = muslin.Simulator(muslin.Cloth(V, F, "cotton"), self_collision=False, dt=dt,
                           colliders=[muslin.Collider(*rectangle((0.0, 0.0, 0.0), (1.0, 1.0)), contact_distance_m=THICKNESS)])
    while sim.stats().get("ccd_impacts", 0) == 0:
        start = sim.positions()[:, 2].min()
        sim.step()
        assert sim.step_count < 100
    assert start > 2 * THICKNESS  # the impact step began well above the contact distance
    z = sim.positions()[:, 2]
    assert z.min() > 0.1 * THICKNESS and z.max() == pytest.approx(THICKNESS, rel=1e-6)
    for _ in range(20):
        sim.step()
        z = sim.positions()[:, 2]
        assert 0.8 * THICKNESS < z.min() and z.max() < 1.01 * THICKNESS
    assert np.abs(sim.velocities()).max() < 1e-3


def ribbon_landing_on_a_slope(subdivisions, strain_limit=None, frames=16):
    """A 0.63 m ribbon (11 x 120, 5.3 mm edges) dropped end first onto a 40-degree plane cut into
    subdivisions^2 squares: the largest edge strain of any step and the final positions."""
    scene = ribbon_on_slope(120)
    V, T = scene["vertices"], scene["triangles"]
    SV, ST = rectangle((0.0, 0.1, 0.0), (0.4, 0.6), tilt_deg=-40.0, subdivisions=subdivisions)
    sim = muslin.Simulator(muslin.Cloth(V, T, "cotton"), strain_limit=strain_limit, threads=2,
                           colliders=[muslin.Collider(SV, ST, contact_distance_m=THICKNESS, friction=0.1)])
    E = mesh_edges(T)
    rest = np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1)
    worst = 0.0
    for _ in range(frames * sim.substeps):
        sim.step()
        x = sim.positions()
        worst = max(worst, float((np.linalg.norm(x[E[:, 0]] - x[E[:, 1]], axis=1) / rest - 1.0).max()))
    return worst, sim.positions(), (SV, ST), T


def test_a_ribbon_lands_on_a_finely_cut_plane_as_on_two_triangles():
    """A flat plane's interior vertices are no corners cloth can catch on.  Where the falling ribbon
    bends onto the plane, CCD found them crossing the faces of its still-upright part and stopped
    those faces along their own normals (across the ribbon's motion), stretching edges 7.6-fold in a
    step with the strain limit off (0.58 on two triangles) and leaving the limit's rounds to fight
    the impulses: the paper ribbon kept 485% yarn strain at cg_tolerance 1e-5."""
    plain, plain_x, _, _ = ribbon_landing_on_a_slope(1, strain_limit=0.0)
    cut, cut_x, _, _ = ribbon_landing_on_a_slope(16, strain_limit=0.0)
    assert cut < 1.2 * plain, (cut, plain)  # the response alone: 0.585 against 0.575 (7.584 before)
    assert np.abs(cut_x - plain_x).max() < 0.03  # 9 mm (0.28 m before)
    limit = muslin.Material.preset("cotton").strain_limit
    worst, x, (SV, ST), T = ribbon_landing_on_a_slope(16)
    assert worst < limit + 0.01, worst  # 0.101 (0.503 before)
    found = count_intersections(x, T, [(SV, ST)])
    assert found["self"] == 0 and found["colliders"] == 0, found
