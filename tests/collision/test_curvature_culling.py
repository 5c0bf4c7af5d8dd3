"""Self-collision culling by curvature (issue 13, must-have 2; Volino & Magnenat-Thalmann 1994,
Provot 1997): a node's region is skipped whole when it is a disk whose normals lie in a 60-degree
cone and whose contour, projected along the cone's axis, stays simple (with the contact distance
as clearance) over the step.  Checked against the unculled detector and a brute force over every
vertex-triangle pair: the culled pass finds every contact the others find except neighbours in
the cloth's own plane, on flat, folded, crumpled and helical sheets and on recorded ribbon steps;
and it does cull.  What a flat region can hold is in-plane proximity: features joined within the
region by a path at most 1 / cos 60 = 2 times their distance (60-degree cone), so at most
2 d / (1 - 0.1) apart at rest for the strain limit's 10% compression.  Every contact lost
must be such a rest neighbour; contacts between layers never are."""
import numpy as np
import pytest

import muslin
from muslin import _engine as E
from tests.collision.test_self_collision import floor, folded_strip, ribbon
from tests.helpers.collision_reference import folded_cloth, grid_mesh, point_triangle_distance

D = 3e-3  # the cloth-cloth contact distance (default)
REST_NEIGHBOUR = 2.0 / 0.9  # in-plane contacts of a flat region span at most this times d at rest


def contact_keys(out):
    return ({(int(v), int(f)) for v, f in zip(out["vt"]["vertex"], out["vt"]["triangle"])},
            {(int(a), int(b)) for a, b in zip(out["ee"]["edge_a"], out["ee"]["edge_b"])})


def detect(X0, T, thickness, X1=None, cull=True, rest=None):
    """(vt, ee, stats) of one self pass, on a fresh hierarchy refitted like the simulator's (the
    cull reads contour neighbours in `rest`, X0 if not given)."""
    bvh, prim = E.KDopBvh(X0, T), E.MeshPrimitives(T)
    mode = "proximity" if X1 is None else "continuous"
    bvh.refit(X0, X1, margin_m=0.5 * thickness)
    curvature = None
    if cull:
        curvature = E.CurvatureCull(bvh, prim, X0 if rest is None else rest)
        curvature.refit(X0, X1)
    out = E.detect_self_contacts(prim, bvh, X0, thickness, mode, E.WorkEstimate(), vertices_end=X1, threads=2,
                                 work_threshold=16, curvature=curvature)
    return (*contact_keys(out), out["stats"])


def rest_close(rest, T, thickness):
    vt, ee, _ = detect(rest, T, thickness, cull=False)
    return vt, ee


def brute_force_vt(X, T, thickness):
    """Every (vertex, triangle) pair within thickness that a triangle pair sharing no vertex holds
    (the others, within a 2-ring, are the response's separately tested adjacency-culled pairs)."""
    d = point_triangle_distance(X[:, None], X[T[:, 0]][None], X[T[:, 1]][None], X[T[:, 2]][None])
    faces_of = [[] for _ in range(len(X))]
    for f, t in enumerate(T.tolist()):
        for v in t:
            faces_of[v].append(set(t))
    return {(v, f) for v, f in np.argwhere(d <= thickness).tolist()
            if any(not (g & set(T[f].tolist())) for g in faces_of[v])}


def check_exact(X0, T, rest, thickness, X1=None):
    """The culled pass keeps every contact of the unculled one except rest neighbours; returns
    (culled stats, unculled stats, contacts of the unculled pass that are not rest neighbours)."""
    vt, ee, culled_stats = detect(X0, T, thickness, X1, rest=rest)
    vt_all, ee_all, full_stats = detect(X0, T, thickness, X1, cull=False)
    near_vt, near_ee = rest_close(rest, T, REST_NEIGHBOUR * thickness)
    assert vt <= vt_all and ee <= ee_all
    lost_vt, lost_ee = (vt_all - vt) - near_vt, (ee_all - ee) - near_ee
    assert not lost_vt and not lost_ee, f"culling lost {len(lost_vt)} vertex-triangle and {len(lost_ee)} edge-edge contacts"
    if X1 is None:
        assert brute_force_vt(X0, T, thickness) - near_vt <= vt
    return culled_stats, full_stats, len(vt_all - near_vt) + len(ee_all - near_ee)


def test_a_flat_sheet_is_culled_whole_in_proximity_and_in_its_own_plane_motion(rng):
    X, T = grid_mesh(21, size=0.08)  # 4 mm cells: every vertex is within 3 mm of its 2-ring
    culled, full, kept = check_exact(X, T, X, D)
    assert full["leaf_tests"] > 1000 and culled["leaf_tests"] == 0 and culled["culled_regions"] == 1
    # Swept: slid and turned a little in its plane plus a small wave, still one flat disk over the step.
    a = 0.002
    R = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    X1 = X @ R.T + [0.05, 0.02, -0.01] + np.c_[np.zeros((len(X), 2)), 2e-3 * np.sin(40 * X[:, 0])]
    culled, full, _ = check_exact(X, T, X, 0.1 * D, X1)
    assert culled["leaf_tests"] < 0.01 * full["leaf_tests"] and culled["culled_regions"] >= 1


def test_a_border_of_cells_narrower_than_the_clearance_is_culled_its_segments_are_rest_neighbours():
    """At the default step the proximity pass reaches 5.4 mm (3 mm plus the landing band), more than
    a 5 mm cell: two segments of a straight border one segment apart are within the clearance.  They
    were as close at rest, so they are neighbours, not the sides of a notch: the sheet is still
    culled whole (it was not: the paper ribbon's free fall made 226k BV tests per step, not 6).
    The same contour compressed from a rest shape 2.5 times larger is not."""
    X, T = grid_mesh(21, size=0.1)  # 5 mm cells
    clearance = 5.4e-3
    culled, full, _ = check_exact(X, T, X, clearance)
    assert full["leaf_tests"] > 1000 and culled["leaf_tests"] == 0 and culled["culled_regions"] == 1
    bvh, prim = E.KDopBvh(X, T), E.MeshPrimitives(T)
    assert E.CurvatureCull(bvh, prim, X).region_is_flat(0, clearance)
    compressed = E.CurvatureCull(bvh, prim, 2.5 * X)
    compressed.refit(X)
    assert compressed.cone_cos(0) > 0.99 and not compressed.region_is_flat(0, clearance)
    assert compressed.region_is_flat(0, 0.8 * 5e-3)  # the border's segments apart by more than it


def test_the_paper_ribbon_falling_at_the_default_step_is_culled_whole():
    """4,147 vertices, 5 mm cells, falling in its own plane before it lands: one flat disk."""
    from muslin import scenes
    sc = scenes.ribbon_planes()
    sim = muslin.Simulator(muslin.Cloth(sc["vertices"], sc["triangles"], "cotton"),
                           colliders=[muslin.Collider(c["vertices"], c["triangles"]) for c in sc["colliders"]])
    sim.advance_frame()
    stats = sim.stats()
    assert stats["self_contacts"] == 0 and stats["leaf_tests"] == 0 and stats["bv_tests"] < 20


def test_a_sheet_in_waves_up_to_55_degrees_is_culled_whole():
    """Slopes between the former 45-degree cone and 60 degrees: still one height field, skipped whole
    (a 45-degree cone tests 1,302 of its 1,482 overlapping leaf pairs)."""
    X, T = grid_mesh(21, size=0.08)
    wavelength = 0.04
    slope = np.tan(np.radians(55.0))
    k = 2 * np.pi / wavelength
    X = X.copy()
    X[:, 2] = (slope / k) * np.sin(k * X[:, 0])
    rest, _ = grid_mesh(21, size=0.08)
    culled, full, _ = check_exact(X, T, rest, D)
    assert full["leaf_tests"] > 1000 and culled["leaf_tests"] == 0 and culled["culled_regions"] == 1


def crumpled_fold(rng, n=24, size=0.2, radius=1.2e-3):
    """A sheet folded in half over a 1.2 mm radius (its layers 2.4 mm apart), both layers crumpled
    by small waves and noise: contacts between the layers everywhere, flat-ish regions in each."""
    X, T = grid_mesh(n, size=size)
    u, v = X[:, 0], X[:, 1]
    half = 0.5 * size
    theta = np.clip((u - half) / radius, 0.0, np.pi)
    beyond = np.maximum(u - half - np.pi * radius, 0.0)
    x = np.where(u <= half, u, half + radius * np.sin(theta) - beyond)
    z = np.where(u <= half, 0.0, radius * (1.0 - np.cos(theta)))
    z = z + 3e-4 * np.sin(40 * u) * np.cos(30 * v) + 1e-4 * rng.standard_normal(len(u))
    return np.c_[x, v, z], T


@pytest.mark.parametrize("shape", ["folded strip", "crumpled", "crumpled fold"])
def test_culling_keeps_every_contact_of_folded_and_crumpled_sheets(rng, shape):
    if shape == "folded strip":
        X, T = folded_strip(gap=0.002)
        rest = X.copy()
        rest[:, 2] = 0.0
        rest[len(X) // 2:, 0] = 2 * X[:, 0].max() - X[len(X) // 2:, 0]  # the strip unfolded flat
    elif shape == "crumpled":
        X, T = folded_cloth(24, rng, amplitude=0.05)
        X = 0.2 * X
        rest, _ = grid_mesh(24, size=0.2)
    else:
        X, T = crumpled_fold(rng)
        rest, _ = grid_mesh(24, size=0.2)
    T = np.asarray(T, np.int32)
    culled, full, kept = check_exact(X, T, rest, D)
    if shape != "crumpled":  # the gently crumpled sheet comes near itself only in its plane
        assert kept > 0, "the sheet must touch itself somewhere"
    assert culled["culled_regions"] > 0 and culled["leaf_tests"] <= full["leaf_tests"]
    X1 = X + 0.01 * rng.standard_normal(X.shape)
    check_exact(X, T, rest, 0.1 * D, X1)


def test_a_flat_helix_is_not_culled_its_layers_touch():
    """A strip wound 1.5 turns with 2 mm pitch: nearly horizontal everywhere (its normals pass the
    cone test), a disk, but its contour overlaps itself in projection: only the contour condition
    keeps its layers' contacts."""
    turns, n_along, n_across = 1.5, 150, 4
    s, r = np.meshgrid(np.linspace(0.0, 2 * np.pi * turns, n_along), np.linspace(0.05, 0.08, n_across), indexing="ij")
    X = np.c_[(r * np.cos(s)).ravel(), (r * np.sin(s)).ravel(), (0.002 * s / (2 * np.pi)).ravel()]
    T = []
    for i in range(n_along - 1):
        for j in range(n_across - 1):
            a = i * n_across + j
            T += [[a, a + n_across, a + 1], [a + 1, a + n_across, a + n_across + 1]]
    T = np.array(T, np.int32)
    bvh, prim = E.KDopBvh(X, T), E.MeshPrimitives(T)
    curvature = E.CurvatureCull(bvh, prim, X)
    assert curvature.cone_cos(0) > 0.99 and len(curvature.contour(0)) == 2 * (n_along - 1) + 2 * (n_across - 1)
    assert not curvature.region_is_flat(0, D)
    rest = np.c_[(r * s).ravel(), r.ravel(), np.zeros(r.size)]  # unrolled: the layers far apart
    culled, full, kept = check_exact(X, T, rest, D)
    assert kept > 50


def tube(n_around=48, n_along=20, radius=0.05, height=0.1):
    """A closed cylinder (6.5 mm cells): curved all round, so no region holding a whole
    circumference is flat, while every strip of it is."""
    a, z = np.meshgrid(np.arange(n_around) * 2 * np.pi / n_around, np.linspace(0, height, n_along), indexing="ij")
    X = np.c_[(radius * np.cos(a)).ravel(), (radius * np.sin(a)).ravel(), z.ravel()]
    T = []
    for i in range(n_around):
        for j in range(n_along - 1):
            p, q = i * n_along + j, ((i + 1) % n_around) * n_along + j
            T += [[p, q, p + 1], [p + 1, q, q + 1]]
    return X, np.array(T, np.int32)


def test_hierarchy_regions_are_disks():
    """The hierarchy's median splits hand each side's islands across, so nearly every inner node is
    a disk the cull can judge (a plain median split: 57% of the grid's, 56% of the tube's, 53% of
    the paper dress's)."""
    from muslin import scenes
    dress = scenes.dress(scenes.mannequin())
    for X, T in (grid_mesh(41, size=0.2), tube(), (dress["vertices"], dress["triangles"])):
        T = np.asarray(T, np.int32)
        X = np.asarray(X, float)
        cc = E.CurvatureCull(E.KDopBvh(X, T), E.MeshPrimitives(T), X)
        assert cc.num_disk_nodes >= 0.98 * (len(T) - 1)


def test_a_tube_is_culled_along_its_seams(rng):
    """Two flat strips of a tube side by side overlap along their common edge, and without the
    union test every level of the hierarchy follows that seam down to adjacent leaves (20,107 BV
    tests with the node test alone); the union of the two strips is flat, so the pair is skipped
    whole.  Nothing is lost against the unculled pass, at rest and over a noisy step."""
    X, T = tube()
    culled, full, _ = check_exact(X, T, X, D)
    assert culled["bv_tests"] < 0.05 * full["bv_tests"] and culled["leaf_tests"] < 0.05 * full["leaf_tests"]
    X1 = X + 5e-4 * rng.standard_normal(X.shape)
    culled, full, _ = check_exact(X, T, X, 0.1 * D, X1)
    assert culled["bv_tests"] < 0.2 * full["bv_tests"]


def test_a_flat_ring_keeps_the_contacts_across_its_narrow_gap():
    """A flat ring cut open, its ends 2-3 mm apart: each half is flat with a simple contour, and the
    two halves meet along one edge, so their union is a disk; but its contour passes within the
    contact distance of itself across the gap, so the union test keeps that pair (rest shape
    unrolled: the ends far apart)."""
    n_theta, n_r = 60, 4  # 4.2-6.3 mm along, 6.7 mm across: segments longer than the distance
    opening = 2 * np.pi - 0.05  # the gap: 2 mm at the inner radius, 3 mm at the outer
    t, r = np.meshgrid(np.linspace(0.0, opening, n_theta + 1), np.linspace(0.04, 0.06, n_r), indexing="ij")
    X = np.c_[(r * np.cos(t)).ravel(), (r * np.sin(t)).ravel(), np.zeros(r.size)]
    T = []
    for i in range(n_theta):
        for j in range(n_r - 1):
            a = i * n_r + j
            T += [[a, a + n_r, a + 1], [a + 1, a + n_r, a + n_r + 1]]
    T = np.array(T, np.int32)
    rest = np.c_[(0.05 * t).ravel(), r.ravel(), np.zeros(r.size)]
    culled, full, kept = check_exact(X, T, rest, D)
    assert kept > 0 and culled["culled_regions"] > 0 and culled["bv_tests"] < full["bv_tests"]


def test_contours_are_the_boundary_loops_of_disks():
    X, T = grid_mesh(9)
    bvh, prim = E.KDopBvh(X, T), E.MeshPrimitives(T)
    cc = E.CurvatureCull(bvh, prim, X)
    loop = cc.contour(0)
    boundary = {i for i in range(len(X)) if X[i, 0] in (0.0, 1.0) or X[i, 1] in (0.0, 1.0)}
    assert set(loop.tolist()) == boundary and len(loop) == len(boundary)
    step = np.abs(X[loop] - X[np.roll(loop, -1)]).sum(axis=1)
    assert np.allclose(step, 1.0 / 8)  # consecutive loop vertices are neighbours on the border
    # A hole (two boundary loops) is no disk; a folded sheet is flat nowhere near its root.
    holed = np.delete(T, [54, 55, 56, 57], axis=0)  # cells (3, 3) and (3, 4): inside
    assert len(E.CurvatureCull(E.KDopBvh(X, holed), E.MeshPrimitives(holed), X).contour(0)) == 0
    Xf, Tf = folded_strip()
    cf = E.CurvatureCull(E.KDopBvh(Xf, np.asarray(Tf, np.int32)), E.MeshPrimitives(np.asarray(Tf, np.int32)), Xf)
    assert cf.cone_cos(0) <= 0.0 and not cf.region_is_flat(0, D)
    with pytest.raises(ValueError, match="another hierarchy"):
        other = E.KDopBvh(X, T[:-2])
        E.detect_self_contacts(E.MeshPrimitives(T[:-2]), other, X, D, "proximity", E.WorkEstimate(), curvature=cc)


def test_culling_keeps_every_contact_of_recorded_ribbon_steps():
    """Steps of the ribbon piling up on the floor; the motion exaggerated 5x for CCD."""
    V, F = ribbon()
    T = np.asarray(F, np.int32)
    sim = muslin.Simulator(muslin.Cloth(V, F, "cotton"), colliders=[floor()], self_collision=True)
    rest = np.asarray(V, float)
    kept = culled_regions = 0
    for frame in range(24):
        sim.advance_frame()
        if frame < 8 or frame % 4 != 3:
            continue
        x0 = sim.positions().copy()
        sim.step()
        x1 = sim.positions().copy()
        stats, _, k = check_exact(x0, T, rest, D)
        kept += k
        culled_regions += stats["culled_regions"]
        check_exact(x0, T, rest, 0.1 * D, x0 + 5.0 * (x1 - x0))
    assert kept > 0 and culled_regions > 0
    assert sim.stats()["culled_regions"] > 0


def test_simulation_with_and_without_culling_stays_intersection_free_and_thread_independent():
    from muslin.intersections import count_intersections
    V, F = ribbon()
    runs = {}
    for threads in (1, 2):
        sim = muslin.Simulator(muslin.Cloth(V, F, "cotton"), colliders=[floor()], threads=threads)
        for _ in range(16):
            sim.advance_frame()
            assert count_intersections(sim.positions(), F)["self"] == 0
        runs[threads] = sim.positions().copy()
    assert np.array_equal(runs[1], runs[2])
    off = muslin.Simulator(muslin.Cloth(V, F, "cotton"), colliders=[floor()], self_curvature_culling=False)
    for _ in range(4):
        off.advance_frame()
    assert off.stats()["culled_regions"] == 0


def test_the_cull_s_contour_tests_count_as_traversal_work():
    """A tube's self pass spends most of its time in contour tests of its flat strips (the paper
    dress's: 3,000 BV tests and 2.7 ms).  The work estimate counts them (kContourSegmentWork per
    segment), so such a pass is split into tasks though its BV tests alone are too few to start a
    team (4 x work_threshold), and the contacts do not depend on it."""
    X, T = grid_mesh(40, size=0.4)
    angle = X[:, 0] / 0.4 * 2 * np.pi * 0.9  # rolled nine tenths of the way round
    radius = 0.4 / (2 * np.pi)
    tube = np.c_[radius * np.cos(angle), radius * np.sin(angle), X[:, 1]]
    bvh, prim = E.KDopBvh(tube, T), E.MeshPrimitives(T)
    bvh.refit(tube, None, margin_m=0.5 * D)
    curvature = E.CurvatureCull(bvh, prim, tube)
    curvature.refit(tube, tube)
    outs = {}
    for threads in (1, 2):
        estimate = E.WorkEstimate()
        for _ in range(2):  # the second pass splits by the first one's estimate
            outs[threads] = E.detect_self_contacts(prim, bvh, tube, D, "proximity", estimate, threads=threads,
                                                   curvature=curvature)
        s = outs[threads]["stats"]
        assert s["culled_regions"] > 0 and s["cull_work"] > 2 * (s["bv_tests"] + s["leaf_tests"])
        assert s["actual_work"] == s["bv_tests"] + s["leaf_tests"] + s["cull_work"] == estimate.total
        assert s["bv_tests"] + s["leaf_tests"] < 4 * 1024 <= s["actual_work"]
    assert outs[1]["stats"]["tasks"] == 0
    assert outs[2]["stats"]["tasks"] > 0 or E.hardware_threads() == 1  # no team beyond the processors
    assert contact_keys(outs[1]) == contact_keys(outs[2])
