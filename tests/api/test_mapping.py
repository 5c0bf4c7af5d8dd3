"""The add-on's bpy-free mapping (muslin.blender_mapping), tested without Blender."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

import muslin
from muslin import blender_mapping as bm
from muslin.cache import PC2Writer, read_pc2


def grid(nx: int = 4, ny: int = 4, size: float = 1.0):
    """(vertices, triangles) of a flat nx x ny quad grid in z = 0, triangulated."""
    xs, ys = np.meshgrid(np.linspace(0, size, nx + 1), np.linspace(0, size, ny + 1))
    vertices = np.column_stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)])
    tris = []
    for j in range(ny):
        for i in range(nx):
            a = j * (nx + 1) + i
            b, c, d = a + 1, a + nx + 2, a + nx + 1
            tris += [(a, b, c), (a, c, d)]
    return vertices, np.array(tris, dtype=np.int32)


def transform(angle_z: float = 0.7, translation=(1.0, -2.0, 3.0), scale=(2.0, 0.5, 1.5)) -> np.ndarray:
    c, s = math.cos(angle_z), math.sin(angle_z)
    m = np.eye(4)
    m[:3, :3] = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ np.diag(scale)
    m[:3, 3] = translation
    return m


class ListWriter:
    def __init__(self):
        self.frames = []

    def write_frame(self, positions):
        self.frames.append(np.array(positions, dtype=np.float64))


# --- meshes and transforms -----------------------------------------------------------------------

def test_apply_matrix_matches_homogeneous_product():
    rng = np.random.default_rng(1)
    m, p = transform(), rng.normal(size=(20, 3))
    expected = np.array([(m @ np.append(q, 1.0))[:3] for q in p])
    np.testing.assert_allclose(bm.apply_matrix(m, p), expected, rtol=0, atol=1e-12)


def test_world_and_local_maps_are_inverse_and_carry_unit_scale():
    m = transform()
    world = bm.world_from_local(m, unit_scale=0.01)
    np.testing.assert_allclose(world, np.diag((0.01, 0.01, 0.01, 1.0)) @ m, atol=1e-15)
    np.testing.assert_allclose(bm.local_from_world(m, 0.01) @ world, np.eye(4), atol=1e-12)
    with pytest.raises(ValueError, match="unit scale"):
        bm.world_from_local(m, unit_scale=0.0)


def test_zero_scale_object_is_rejected_with_a_fix():
    m = transform(scale=(1.0, 0.0, 1.0))
    with pytest.raises(ValueError, match=r"'Sheet' has zero scale.*Apply > Scale"):
        bm.as_matrix(m, "Sheet")


def test_loop_triangles_flat_or_shaped_and_checked():
    flat = np.array([0, 1, 2, 2, 3, 0], dtype=np.int32)
    np.testing.assert_array_equal(bm.triangles_from_loop_triangles(flat, 4), [[0, 1, 2], [2, 3, 0]])
    assert bm.triangles_from_loop_triangles(flat, 4).dtype == np.int64
    with pytest.raises(ValueError, match=r"'Wire' has no faces.*Add faces"):
        bm.triangles_from_loop_triangles(np.zeros(0, np.int32), 4, "Wire")
    with pytest.raises(ValueError, match="outside the mesh's 3 vertices"):
        bm.triangles_from_loop_triangles(flat, 3)
    with pytest.raises(TypeError, match="integers"):
        bm.triangles_from_loop_triangles(flat.astype(float), 4)


def test_cloth_mesh_keeps_vertex_order_and_applies_world_transform():
    local, tris = grid(3, 2)
    m = transform()
    cloth = bm.cloth_mesh_from_arrays(local.astype(np.float32).ravel(), tris.ravel(), m, name="Sheet",
                                      unit_scale=0.5, pinned=[5, 0, 5])
    assert cloth.name == "Sheet" and cloth.vertices.dtype == np.float64
    expected = 0.5 * np.array([(m @ np.append(p, 1.0))[:3] for p in local.astype(np.float32)])
    np.testing.assert_allclose(cloth.vertices, expected, atol=1e-12)   # row i is vertex i
    np.testing.assert_array_equal(cloth.triangles, tris)
    np.testing.assert_array_equal(cloth.pinned, [0, 5])                # sorted, unique


def test_cloth_mesh_rejects_loose_vertices_and_zero_area_faces_with_blender_fixes():
    local, tris = grid(1, 1)
    with_loose = np.vstack([local, [[5.0, 5.0, 5.0]]])
    with pytest.raises(ValueError, match=r"'Sheet' has 1 loose vertices.*vertex 4.*Delete Loose"):
        bm.cloth_mesh_from_arrays(with_loose, tris, name="Sheet")
    flat = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0]])
    with pytest.raises(ValueError, match=r"'Sheet' has 1 faces of zero area.*Degenerate Dissolve"):
        bm.cloth_mesh_from_arrays(flat, [[0, 1, 2], [0, 1, 3]], name="Sheet")
    with pytest.raises(ValueError, match="non-finite"):
        bm.cloth_mesh_from_arrays(np.full((3, 3), np.nan), [[0, 1, 2]])


def test_loose_vertices_brute_force():
    rng = np.random.default_rng(2)
    tris = rng.integers(0, 30, size=(12, 3))
    expected = [i for i in range(30) if not (tris == i).any()]
    np.testing.assert_array_equal(bm.loose_vertices(tris, 30), expected)


def test_validate_indices():
    np.testing.assert_array_equal(bm.validate_indices(None, 4), [])
    np.testing.assert_array_equal(bm.validate_indices(np.array([3, 1, 3], np.int32), 4), [1, 3])
    with pytest.raises(ValueError, match="vertex index 4 is out of range for 4"):
        bm.validate_indices([4], 4)
    with pytest.raises(TypeError, match="integers"):
        bm.validate_indices([1.0], 4)


# --- vertex groups and pins ----------------------------------------------------------------------

def test_vertex_group_weights_from_memberships():
    memberships = [[(0, 1.0)], [], [(1, 0.25), (0, 0.6)], [(1, 1.0)]]
    np.testing.assert_array_equal(bm.vertex_group_weights(memberships, 0), [1.0, 0.0, 0.6, 0.0])
    np.testing.assert_array_equal(bm.vertex_group_weights(memberships, 1), [0.0, 0.0, 0.25, 1.0])
    with pytest.raises(ValueError, match="expected weights for 5 vertices"):
        bm.vertex_group_weights(memberships, 0, num_vertices=5)


def test_pinned_indices_threshold_is_inclusive():
    weights = [0.0, 0.5, 0.49999, 1.0, 0.7]
    np.testing.assert_array_equal(bm.pinned_indices(weights), [1, 3, 4])
    np.testing.assert_array_equal(bm.pinned_indices(weights, threshold=1.0), [3])
    assert bm.pinned_indices(weights).dtype == np.int64
    for bad in (0.0, 1.5):
        with pytest.raises(ValueError, match="threshold"):
            bm.pinned_indices(weights, threshold=bad)


# --- cache paths ---------------------------------------------------------------------------------

def test_default_cache_path_next_to_saved_blend_or_in_temp():
    assert bm.default_cache_path("Cloth.001", "/proj/shot 1.blend") == "//muslin/Cloth.001.pc2"
    assert bm.default_cache_path("my cloth/é", "/proj/a.blend") == "//muslin/my_cloth.pc2"
    assert bm.default_cache_path("Cloth", "", tempdir="/tmp/x") == os.path.join("/tmp/x", "muslin", "Cloth.pc2")
    assert bm.safe_filename("...") == "object"


def test_resolve_cache_path():
    blend = "/proj/shots/shot.blend"
    assert bm.resolve_cache_path("//muslin/shot/Cloth.pc2", blend) == "/proj/shots/muslin/shot/Cloth.pc2"
    assert bm.resolve_cache_path("//../caches/c.pc2", blend) == "/proj/caches/c.pc2"
    assert bm.resolve_cache_path("/abs/c.pc2", "") == "/abs/c.pc2"
    with pytest.raises(ValueError, match="not saved; save the .blend first"):
        bm.resolve_cache_path("//c.pc2", "")
    with pytest.raises(ValueError, match="empty"):
        bm.resolve_cache_path("", blend)
    with pytest.raises(ValueError, match="is a folder"):
        bm.resolve_cache_path("/tmp/", "")


# --- settings ------------------------------------------------------------------------------------

def test_bake_settings_map_to_simulator_arguments():
    s = bm.BakeSettings(material="silk", frame_rate=25.0, substeps=8, quality="HIGH", threads=3, air_drag=0.0)
    kwargs = s.simulator_kwargs()
    assert kwargs["dt"] == pytest.approx(1.0 / 200.0) and kwargs["substeps"] == 8
    assert kwargs["dt"] * kwargs["substeps"] == pytest.approx(s.frame_duration)
    assert (kwargs["cg_tolerance"], kwargs["cg_max_iterations"]) == bm.QUALITY_LEVELS["HIGH"]
    assert kwargs["threads"] == 3 and kwargs["air_drag"] == 0.0
    assert bm.BakeSettings(threads=0).simulator_kwargs()["threads"] == (os.cpu_count() or 1)
    assert "air_drag" not in bm.BakeSettings().simulator_kwargs()
    for bad in ({"frame_rate": 0}, {"substeps": 0}, {"quality": "ULTRA"}, {"threads": -1}, {"gravity": (0, 0)}):
        with pytest.raises(ValueError):
            bm.BakeSettings(**bad)


# --- the frame loop ------------------------------------------------------------------------------

def settings(**kw):
    base = dict(material="cotton", frame_rate=24.0, substeps=5, threads=1)
    base.update(kw)
    return bm.BakeSettings(**base)


def test_bake_frames_equals_a_direct_simulator_run():
    vertices, tris = grid(6, 6, 0.5)
    cloth = bm.ClothMesh("sheet", vertices, tris.astype(np.int64)).with_pinned([0, 6])
    writer = ListWriter()
    result = bm.bake_frames(cloth, 3, 10, writer, settings=settings())
    assert (result.frame_start, result.frame_end, result.samples, result.cancelled) == (3, 10, 8, False)
    assert len(writer.frames) == 8
    np.testing.assert_array_equal(writer.frames[0], vertices)         # first sample: initial positions

    sim = muslin.Simulator(muslin.Cloth(vertices, tris, material="cotton", pinned=[0, 6]),
                           **settings().simulator_kwargs())
    for k in range(1, 8):
        sim.advance_frame()
        np.testing.assert_allclose(writer.frames[k], sim.positions(0), rtol=0, atol=1e-12)
    np.testing.assert_allclose(result.positions, sim.positions(0), rtol=0, atol=1e-12)
    np.testing.assert_allclose(writer.frames[-1][[0, 6]], vertices[[0, 6]], atol=1e-12)  # pins fixed
    assert writer.frames[-1][:, 2].min() < -0.05                         # the rest fell


def test_bake_frames_free_fall_follows_half_g_t_squared():
    vertices, tris = grid(3, 3, 0.3)
    s = settings(air_drag=0.0, substeps=10)
    writer = ListWriter()
    bm.bake_frames(bm.ClothMesh("sheet", vertices, tris.astype(np.int64)), 1, 13, writer, settings=s)
    g, h = 9.81, s.frame_duration / s.substeps
    for k, frame in enumerate(writer.frames):
        t = k * s.frame_duration
        dz = frame[:, 2] - vertices[:, 2]
        np.testing.assert_allclose(dz, dz.mean(), atol=1e-9)              # rigid drop: no strain
        # A first-order integrator is within h*g*t of the exact fall.
        assert abs(dz.mean() + 0.5 * g * t * t) <= h * g * t + 1e-12
    np.testing.assert_allclose(writer.frames[-1][:, :2], vertices[:, :2], atol=1e-9)


def test_bake_frames_moves_pins_to_targets_and_writes_output_coordinates():
    vertices, tris = grid(4, 4, 0.4)
    cloth = bm.ClothMesh("sheet", vertices, tris.astype(np.int64)).with_pinned([0, 4])
    out_matrix = np.linalg.inv(transform())
    velocity = np.array([0.3, 0.0, 0.1])     # m/s, pins carried along
    seen = []

    def motion(frame):
        seen.append(frame)
        shift = (frame - 1) / 24.0 * velocity
        return bm.FrameMotion(pin_targets=vertices[[0, 4]] + shift, output_from_world=out_matrix)

    writer = ListWriter()
    world = []
    bm.bake_frames(cloth, 1, 6, writer, settings=settings(), motion=motion,
                   on_frame=lambda f, p: world.append(p.copy()))
    assert seen == [1, 2, 3, 4, 5, 6]                                   # once per frame, in order
    for k, (written, positions) in enumerate(zip(writer.frames, world)):
        np.testing.assert_allclose(written, bm.apply_matrix(out_matrix, positions), atol=1e-12)
        np.testing.assert_allclose(positions[[0, 4]], vertices[[0, 4]] + k / 24.0 * velocity, atol=1e-9)


def test_bake_frames_on_frame_false_cancels():
    vertices, tris = grid(2, 2)
    writer = ListWriter()
    result = bm.bake_frames(bm.ClothMesh("s", vertices, tris.astype(np.int64)), 1, 10, writer,
                            settings=settings(), on_frame=lambda frame, _: frame < 4)
    assert result.cancelled and result.frame_end == 4 and result.samples == 4 and len(writer.frames) == 4


def test_bake_frames_rejects_bad_ranges_and_pin_target_shapes():
    vertices, tris = grid(2, 2)
    cloth = bm.ClothMesh("s", vertices, tris.astype(np.int64)).with_pinned([0])
    with pytest.raises(ValueError, match="frame range 5..4 is empty"):
        bm.bake_frames(cloth, 5, 4, ListWriter())
    bad = lambda frame: bm.FrameMotion(pin_targets=np.zeros((2, 3)))  # noqa: E731
    with pytest.raises(ValueError, match=r"'s': frame 2 gave pin targets of shape \(2, 3\), expected \(1, 3\)"):
        bm.bake_frames(cloth, 1, 3, ListWriter(), settings=settings(), motion=bad)


def test_bake_frames_into_a_pc2_file(tmp_path):
    vertices, tris = grid(3, 3)
    cloth = bm.ClothMesh("s", vertices, tris.astype(np.int64)).with_pinned([0, 3])
    writer = ListWriter()
    with PC2Writer(tmp_path / "c.pc2", len(vertices), start_frame=7, sample_rate=1.0) as pc2:
        bm.bake_frames(cloth, 7, 11, pc2, settings=settings(),
                       on_frame=lambda f, p: writer.write_frame(p))
    frames, header = read_pc2(tmp_path / "c.pc2")
    assert frames.shape == (5, len(vertices), 3) and header["start_frame"] == 7
    np.testing.assert_allclose(frames, np.array(writer.frames), atol=1e-6)   # float32 storage
