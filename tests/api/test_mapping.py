"""The add-on's bpy-free mapping (muslin.blender_mapping), tested without Blender."""

from __future__ import annotations

import os

import numpy as np
import pytest

from muslin import blender_mapping as bm
from tests.helpers.simhelpers import flat_grid as grid, transform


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
                                      unit_scale=0.5)
    assert cloth.name == "Sheet" and cloth.vertices.dtype == np.float64
    expected = 0.5 * np.array([(m @ np.append(p, 1.0))[:3] for p in local.astype(np.float32)])
    np.testing.assert_allclose(cloth.vertices, expected, atol=1e-12)   # row i is vertex i
    np.testing.assert_array_equal(cloth.triangles, tris)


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

def test_default_cache_path_is_unique_per_blend_and_scene():
    assert bm.default_cache_path("Cloth.001", "/proj/shot 1.blend") == "//muslin/shot_1/Scene/Cloth.001.pc2"
    assert bm.default_cache_path("my cloth/é", "/proj/a.blend", scene_name="Layout 2") == "//muslin/a/Layout_2/my_cloth.pc2"
    # two shots in one folder, two scenes of one shot: four different caches for one object name
    paths = {bm.default_cache_path("Skirt", f"/proj/{blend}.blend", scene_name=scene)
             for blend in ("shot010", "shot020") for scene in ("Scene", "Alt")}
    assert len(paths) == 4
    assert bm.default_cache_path("Cloth", "", tempdir="/tmp/x", scene_name="S", session="42") == os.path.join(
        "/tmp/x", "muslin", "unsaved-42", "S", "Cloth.pc2")
    assert bm.default_cache_path("Cloth", "", tempdir="/tmp/x").startswith(bm.temporary_cache_root("/tmp/x"))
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


# --- air drag: per material, with a scene override -----------------------------------------------

MATERIAL_FIELDS = ("density_kg_m2", "thickness_m", "youngs_modulus_pa", "poisson_ratio", "bending_stiffness_n_m",
                   "damping_s", "warp_stiffness_n_m", "weft_stiffness_n_m", "shear_stiffness_n_m", "strain_limit")


@pytest.mark.parametrize("source", ["denim", "custom"])
def test_with_air_drag_gives_the_material_its_own_drag_and_changes_nothing_else(source):
    import muslin

    base = muslin.Material.preset("denim") if source == "denim" else muslin.Material(
        0.2, 4e-4, 1e6, 0.3, 1e-5, 1e-3, strain_limit=0.05)
    dragged = bm.with_air_drag("denim" if source == "denim" else base, 2.5, 0.25)
    assert (dragged.drag_normal_n_s_m3, dragged.drag_tangential_n_s_m3) == (2.5, 0.25)
    for field in MATERIAL_FIELDS:
        assert getattr(dragged, field) == getattr(base, field), field
    assert base.drag_normal_n_s_m3 is None  # the caller's material is left as it was
    with pytest.raises(ValueError, match="tangential air drag must be a number >= 0"):
        bm.with_air_drag(base, 1.0, -0.1)


def test_the_scene_air_drag_is_an_override_only_when_asked():
    assert bm.scene_air_drag(False, 3.0) is None  # per material (the engine's default without one)
    assert bm.scene_air_drag(True, 3.0) == 3.0
