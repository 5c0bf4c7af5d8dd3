"""Seams in the add-on (issue 15), in real Blender (bpy): one mesh object of two panels joined by
loose edges (Blender's sewing springs) sews and bakes; the cache holds the object's own vertex
count, plays back on it, and its welded seam vertices write the same position."""

from __future__ import annotations

import sys

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from muslin import blender_mapping as bm  # noqa: E402
from muslin.cache import read_pc2  # noqa: E402
from muslin.intersections import intersecting_triangle_pairs  # noqa: E402

pytestmark = pytest.mark.usefixtures("addon")
N = 5  # vertices along a panel's side


def run(op, obj, **kwargs):
    with bpy.context.temp_override(active_object=obj, object=obj):
        return op(**kwargs)


def sewn_panels(gap=0.03, size=0.2, z=1.0):
    """Panels A (x in [0, size]) and B (gap to its right) of one mesh, A's right column joined to
    B's left column by loose edges; A's top row in the vertex group 'Pins'."""
    verts, faces = [], []
    for offset in (0.0, size + gap):
        base = len(verts)
        verts += [(offset + size * i / (N - 1), size * j / (N - 1), z) for j in range(N) for i in range(N)]
        faces += [(base + j * N + i, base + j * N + i + 1, base + (j + 1) * N + i + 1, base + (j + 1) * N + i)
                  for j in range(N - 1) for i in range(N - 1)]
    right = [j * N + N - 1 for j in range(N)]
    left = [N * N + j * N for j in range(N)]
    edges = list(zip(right, left))
    mesh = bpy.data.meshes.new("Panels")
    mesh.from_pydata(verts, edges, faces)
    obj = bpy.data.objects.new("Panels", mesh)
    bpy.context.scene.collection.objects.link(obj)
    obj.vertex_groups.new(name="Pins").add([(N - 1) * N + i for i in range(N)], 1.0, "REPLACE")
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 12
    scene.render.fps, scene.render.fps_base = 24, 1.0
    assert run(bpy.ops.muslin.enable, obj) == {"FINISHED"}
    scene.muslin.substeps, scene.muslin.threads, scene.muslin.quality = 5, 1, "DRAFT"
    obj.muslin.pin_group = "Pins"
    return obj, right, left


def evaluated_positions(obj):
    depsgraph = bpy.context.evaluated_depsgraph_get()
    evaluated = obj.evaluated_get(depsgraph)
    mesh = evaluated.to_mesh()
    try:
        local = np.array([v.co for v in mesh.vertices], dtype=np.float64)
    finally:
        evaluated.to_mesh_clear()
    m = np.array(obj.matrix_world)
    return local @ m[:3, :3].T + m[:3, 3]


def test_loose_edges_between_panels_sew_and_bake_on_the_objects_vertex_count():
    obj, right, left = sewn_panels()
    assert run(bpy.ops.muslin.bake, obj) == {"FINISHED"}
    frames, _ = read_pc2(bm.resolve_cache_path(obj.muslin.baked_filepath))
    assert frames.shape == (12, len(obj.data.vertices), 3)
    assert np.linalg.norm(frames[0][right] - frames[0][left], axis=1).min() > 0.02  # open at the start
    np.testing.assert_array_equal(frames[-1][right], frames[-1][left])              # welded: one position
    obj.data.calc_loop_triangles()
    triangles = np.array([t.vertices[:] for t in obj.data.loop_triangles])
    merged = np.arange(len(obj.data.vertices))
    merged[left] = right
    for x in frames:  # no intersection at any frame: the panels apart, then the welded mesh
        welded = np.array_equal(x[right], x[left])
        assert len(intersecting_triangle_pairs(x.astype(np.float64), merged[triangles] if welded else triangles)) == 0
    bpy.context.scene.frame_set(12)  # the Mesh Cache plays the bake back on the object's own vertices
    np.testing.assert_allclose(evaluated_positions(obj), frames[-1], atol=2e-6)


def test_sew_operator_welds_the_seam_into_the_drape_shape_key():
    obj, right, left = sewn_panels()
    basis = np.array([v.co for v in obj.data.vertices])
    assert run(bpy.ops.muslin.sew, obj, max_frames=24, rest_speed_m_s=0.5) == {"FINISHED"}
    key = np.array([p.co for p in obj.data.shape_keys.key_blocks["Muslin Drape"].data])
    assert key.shape == basis.shape
    np.testing.assert_array_equal(key[right], key[left])
    np.testing.assert_array_equal(np.array([v.co for v in obj.data.vertices]), basis)  # Basis kept


def test_sew_without_seams_says_how_to_make_them():
    obj, _, _ = sewn_panels()
    obj.muslin.sewing = False
    baking = sys.modules["muslin_blender_addon.baking"]
    with pytest.raises(baking.UserError, match=r"no seams to sew: join its panels' boundary vertices with loose edges"):
        with bpy.context.temp_override(active_object=obj, object=obj):
            baking.prepare_sew(bpy.context)


def test_a_loose_edge_to_an_interior_vertex_is_refused_naming_the_object():
    obj, right, _ = sewn_panels()
    mesh = obj.data
    interior = N * N + N + 1  # inside panel B
    mesh.edges.add(1)
    mesh.edges[-1].vertices = (right[0], interior)
    mesh.update()
    baking = sys.modules["muslin_blender_addon.baking"]
    with pytest.raises(baking.UserError, match=r"cannot bake 'Panels'.*not on a boundary edge"):
        with bpy.context.temp_override(active_object=obj, object=obj):
            baking.prepare_bake(bpy.context)
