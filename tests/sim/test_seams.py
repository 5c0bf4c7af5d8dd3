"""Seams (issue 15): panels pulled together by seam springs inside the implicit step, then welded
into one mesh whose rest shape is the sewn pattern's, checked against a sheet built in one piece,
the exact intersection checker, and runs on other thread counts and from restored states."""
import numpy as np
import pytest

import muslin
from muslin.intersections import count_intersections, intersecting_triangle_pairs, winding_numbers
from muslin.scenes import mannequin, skirt_panels
from tests.helpers.simhelpers import deformed, flat_grid

N, SIZE, GAP = 6, 0.3, 0.03


def two_squares(gap=GAP):
    """Two N x N squares side by side in z = 0, `gap` apart, and the seam sewing A's right edge to
    B's left edge (both wound counter-clockwise, so their normals agree)."""
    va, fa = flat_grid(N, N, SIZE)
    V = np.concatenate([va, va + [SIZE + gap, 0.0, 0.0]])
    F = np.concatenate([fa, fa + len(va)])
    right = [j * (N + 1) + N for j in range(N + 1)]
    left = [len(va) + j * (N + 1) for j in range(N + 1)]
    return V, F, (right, left)


def one_sheet():
    """The 2 SIZE x SIZE sheet the two squares make once sewn, built directly (same triangles)."""
    V, F, (right, left) = two_squares(0.0)
    merged = np.arange(len(V))
    merged[left] = right
    keep, inverse = np.unique(merged, return_inverse=True)
    return V[keep], inverse[F].astype(np.int32), inverse


def merged_pairs(sim):
    mesh = sim.welded_mesh()
    x = np.asarray(sim.positions())
    return (x, None) if mesh is None else (x[mesh.merged_to_user], mesh.triangles)


def test_two_sewn_squares_weld_into_one_sheet_with_no_intersection_at_any_frame():
    V, F, seam = two_squares()
    # Pinned along A's top edge and falling under gravity: the seam closes while B swings in.
    top = [N * (N + 1) + i for i in range(N + 1)]
    sim = muslin.Simulator(muslin.Cloth(V, F, pinned=top, seams=[seam]))
    frames_checked = 0
    for frame in range(12):
        sim.advance_frame()
        x, merged_triangles = merged_pairs(sim)
        triangles = F if merged_triangles is None else merged_triangles
        assert len(intersecting_triangle_pairs(x, triangles)) == 0, frame
        frames_checked += 1
    assert 1 <= sim.seam_weld_frames[0][0] <= 3  # the 3 cm gap closes within a few frames
    mesh = sim.welded_mesh()
    p = np.asarray(sim.positions())
    right, left = seam
    np.testing.assert_array_equal(p[right], p[left])  # welded vertices write the same position
    assert len(mesh.rest) == len(V) - len(right) and not mesh.flat_bending_rest
    assert frames_checked == 12 and p[:, 2].min() < -0.05  # it fell and swung


def test_welded_rest_shape_is_a_single_sheets_across_the_seam(rng):
    """The merged rest shape is the sheet built in one piece (B laid flat against A across the
    seam), so the welded cloth's energy is that sheet's everywhere: zero bending when flat (and
    under any in-plane affine map) and equal energy in any deformed state."""
    V, F, seam = two_squares()
    sim = muslin.Simulator(muslin.Cloth(V, F, seams=[seam]), gravity=(0, 0, 0))
    while sim.welded_mesh() is None:
        sim.advance_frame()
        assert sim.frame < 5
    mesh = sim.welded_mesh()
    sheet_V, sheet_F, user_to_sheet = one_sheet()
    np.testing.assert_array_equal(mesh.user_to_merged, user_to_sheet)
    np.testing.assert_array_equal(mesh.triangles, sheet_F)
    np.testing.assert_allclose(mesh.rest, sheet_V, atol=1e-15)
    welded = sim._engine
    direct = muslin.Simulator(muslin.Cloth(sheet_V, sheet_F), gravity=(0, 0, 0))._engine
    flat = sheet_V @ np.array([[1.1, 0.2, 0.0], [-0.1, 0.9, 0.0], [0.0, 0.0, 1.0]]).T + [0.2, -0.1, 0.5]
    bending_free = muslin.Material.preset("cotton")
    assert welded.elastic_energy(sheet_V) < 1e-20
    for x in (flat, deformed(sheet_V, rng, 0.01), deformed(sheet_V, rng, 0.03)):
        np.testing.assert_allclose(welded.elastic_energy(x), direct.elastic_energy(x), rtol=1e-12)
        np.testing.assert_allclose(welded.elastic_forces(x), direct.elastic_forces(x), rtol=1e-9,
                                   atol=1e-12 * np.abs(direct.elastic_forces(x)).max())
    # Bending alone (membrane negligible): zero on the in-plane affine map, as for the sheet.
    soft = muslin.Material(youngs_modulus_pa=1e-9, bending_stiffness_n_m=bending_free.bending_stiffness_n_m)
    sim_soft = muslin.Simulator(muslin.Cloth(V, F, soft, seams=[seam]), gravity=(0, 0, 0))
    while sim_soft.welded_mesh() is None:
        sim_soft.advance_frame()
    assert sim_soft._engine.elastic_energy(flat) < 1e-12 * welded.elastic_energy(deformed(sheet_V, rng, 0.01))


def test_seamed_cloth_is_bit_identical_for_any_thread_count():
    V, F, seam = two_squares()
    top = [N * (N + 1) + i for i in range(N + 1)]
    runs = []
    for threads in (1, 2, 3):
        # 10 N/m welds within the first frame at 3 and 5 substeps; at 5 N/m the hanging square's
        # weight holds the seam open at 1/72 s steps (gap 9 mm after a frame, then 20 mm).
        sim = muslin.Simulator(muslin.Cloth(V, F, pinned=top, seams=[seam], seam_stiffness_n_m=10.0),
                               threads=threads, partitions=2)
        trace = []
        for _ in range(6):
            sim.advance_frame()
            trace.append(np.array(sim.positions()))
        runs.append((np.array(trace), sim.seam_weld_frames))
    assert runs[0][1][0][0] is not None  # the weld happened inside the compared run
    for trace, welds in runs[1:]:
        np.testing.assert_array_equal(trace, runs[0][0])
        assert welds == runs[0][1]


def test_open_seam_is_an_implicit_spring_pulling_the_pair_together():
    """Before welding, the pair's gap shrinks as the backward-Euler solution of the zero-length
    spring says: two free vertices of masses m1, m2, spring k, no gravity: the relative coordinate
    obeys d'' = -k (1/m1 + 1/m2) d, one implicit step from rest gives d1 = d0 / (1 + h^2 k (1/m1 + 1/m2))."""
    V = np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0.2, 0, 0], [0.3, 0, 0], [0.2, 0.1, 0.0]])
    F = np.array([[0, 1, 2], [3, 4, 5]], dtype=np.int32)
    k = 0.01
    soft = muslin.Material(youngs_modulus_pa=1e-9, bending_stiffness_n_m=0.0, damping_s=0.0)
    sim = muslin.Simulator(muslin.Cloth(V, F, soft, seams=[([1], [3])], seam_stiffness_n_m=k,
                                        weld_distance_m=0.001), gravity=(0, 0, 0), air_drag=0.0,
                           self_collision=False, strain_limit=0.0, cg_tolerance=1e-12, precision="float64")
    m1, m2 = sim.vertex_masses()[[1, 3]]
    h = sim.dt
    sim.step()
    d1 = sim.positions()[3, 0] - sim.positions()[1, 0]
    np.testing.assert_allclose(d1, 0.1 / (1 + h * h * k * (1 / m1 + 1 / m2)), rtol=1e-6)


def test_restored_welded_state_continues_bit_identically():
    V, F, seam = two_squares()
    top = [N * (N + 1) + i for i in range(N + 1)]

    def build():
        return muslin.Simulator(muslin.Cloth(V, F, pinned=top, seams=[seam]))

    a = build()
    for _ in range(3):
        a.advance_frame()
    assert a.welded_mesh() is not None
    state = a.state()
    assert np.asarray(state["positions"]).shape == V.shape  # states are in the user's vertex order
    b = build()
    b.restore_state(state)
    for _ in range(3):
        a.advance_frame()
        b.advance_frame()
    np.testing.assert_array_equal(a.positions(), b.positions())


@pytest.fixture(scope="module")
def sewn_skirt():
    """The example's skirt (coarse), with the exact checks at every frame, for 18 frames (0.75 s):
    most seams weld in the second frame, but which pair the hips' friction holds a few millimetres
    open is a matter of the trajectory (at gap 0.12 m one pair, held at 7.4 mm with self-collision
    on or off, closed in frame 15)."""
    body = mannequin(3000)
    panels = skirt_panels(spacing_m=0.04, gap_m=0.12)
    cloth = muslin.Cloth(panels["vertices"], panels["triangles"], pinned=panels["pinned"],
                         rest_vertices=panels["rest_vertices"], seams=panels["seams"], name="skirt")
    collider = muslin.Collider(body["vertices"], body["triangles"], contact_distance_m=0.005, friction=0.5)
    sim = muslin.Simulator(cloth, colliders=[collider])
    checks = []
    for _ in range(18):
        sim.advance_frame(pin_targets=panels["waistband_targets"])
        x, merged_triangles = merged_pairs(sim)
        triangles = panels["triangles"] if merged_triangles is None else merged_triangles
        counts = count_intersections(x, triangles, [(body["vertices"], body["triangles"])])
        inside = int((winding_numbers(sim.positions(), body["vertices"], body["triangles"]) > 0.5).sum())
        checks.append((counts["self"], counts["colliders"], inside))
    return sim, panels, body, checks


def test_sewn_skirt_ends_closed_around_the_hips(sewn_skirt):
    sim, panels, body, checks = sewn_skirt
    assert all(f is not None for f in sim.seam_weld_frames[0])
    mesh = sim.welded_mesh()
    p = np.asarray(sim.positions())
    for side_a, side_b in panels["seams"]:
        np.testing.assert_array_equal(p[side_a], p[side_b])
    # Closed: the merged mesh has one boundary loop at the waist and one at the hem, and around the
    # hips (z 0.92) the skirt covers every direction.
    from muslin.seams import boundary_vertices
    boundary = boundary_vertices(mesh.triangles, len(mesh.rest))
    x = p[mesh.merged_to_user]
    # (An open seam would leave boundary vertices all the way between them; the hem of the soft-shear
    # orthotropic cotton preset hangs up to 3 cm uneven.)
    z = x[boundary, 2]
    assert np.all((z <= x[:, 2].min() + 0.03) | (z >= x[:, 2].max() - 0.01)), np.round(np.sort(z), 3)
    ring = x[np.abs(x[:, 2] - 0.92) < 0.03]
    angles = np.sort(np.arctan2(ring[:, 1], ring[:, 0]))
    assert np.diff(np.concatenate([angles, [angles[0] + 2 * np.pi]])).max() < np.radians(20)


def test_sewn_skirt_never_intersects_itself_or_the_body(sewn_skirt):
    _, _, _, checks = sewn_skirt
    assert checks == [(0, 0, 0)] * len(checks)
