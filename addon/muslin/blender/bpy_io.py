"""The only module of the add-on that reads or writes Blender data.

Thin: it copies Blender data into numpy arrays (and back, as a Mesh Cache modifier); what the
arrays mean is decided in :mod:`muslin.blender_mapping`, which never imports bpy.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os

import bpy
import numpy as np

#: Name of the Mesh Cache modifier a bake adds; Free Bake removes the modifier with this name.
CACHE_MODIFIER_NAME = "Muslin Cache"


@dataclasses.dataclass
class MeshArrays:
    """An evaluated mesh copied out of Blender.

    positions               #V x 3 float64, object-local Blender units, the mesh's vertex order
    loop_triangle_vertices  #F x 3 int32 vertex indices of ``mesh.loop_triangles``
    matrix_world            4 x 4 float64 object-to-world matrix
    group_weights           #V float64 weights of the requested vertex group (None if not asked)
    loop_triangle_uvs       #F x 3 x 2 float64 (u, v) of each loop triangle's corners in the active UV
                            map (None: the mesh has none, or not asked)
    map_weights             #V float64 weights of each further vertex group asked for, by name
    """

    positions: np.ndarray
    loop_triangle_vertices: np.ndarray
    matrix_world: np.ndarray
    group_weights: np.ndarray | None = None
    map_weights: dict = dataclasses.field(default_factory=dict)
    edges: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 2), np.int32))  #: #E x 2
    loop_triangle_uvs: np.ndarray | None = None


def _positions(mesh: bpy.types.Mesh) -> np.ndarray:
    n = len(mesh.vertices)
    # float32 is Blender's storage type: a float32 buffer is a straight copy (see BUILD-NOTES).
    buf = np.empty(n * 3, dtype=np.float32)
    position = mesh.attributes.get("position")
    if position is not None and position.data_type == "FLOAT_VECTOR":
        position.data.foreach_get("vector", buf)
    else:
        mesh.vertices.foreach_get("co", buf)
    return buf.reshape(n, 3).astype(np.float64)


def _loop_triangles(mesh: bpy.types.Mesh) -> np.ndarray:
    mesh.calc_loop_triangles()
    m = len(mesh.loop_triangles)
    buf = np.empty(m * 3, dtype=np.int32)
    mesh.loop_triangles.foreach_get("vertices", buf)
    return buf.reshape(m, 3)


def _edges(mesh: bpy.types.Mesh) -> np.ndarray:
    buf = np.empty(len(mesh.edges) * 2, dtype=np.int32)
    mesh.edges.foreach_get("vertices", buf)
    return buf.reshape(-1, 2)


def _loop_triangle_uvs(mesh: bpy.types.Mesh) -> np.ndarray | None:
    """(u, v) per loop-triangle corner in the active UV map, or None without one."""
    layer = mesh.uv_layers.active
    if layer is None:
        return None
    mesh.calc_loop_triangles()
    m = len(mesh.loop_triangles)
    loops = np.empty(m * 3, dtype=np.int32)
    mesh.loop_triangles.foreach_get("loops", loops)
    uv = np.empty(len(mesh.loops) * 2, dtype=np.float32)
    layer.data.foreach_get("uv", uv)
    return uv.reshape(-1, 2)[loops].reshape(m, 3, 2).astype(np.float64)


def _group_weights(mesh: bpy.types.Mesh, group_index: int) -> np.ndarray:
    from muslin.blender_mapping import vertex_group_weights

    # Vertex groups are not attributes: a loop over vertices, fine once per bake.
    return vertex_group_weights(
        (((g.group, g.weight) for g in v.groups) for v in mesh.vertices), group_index, len(mesh.vertices)
    )


def read_evaluated_mesh(
    obj: bpy.types.Object, depsgraph: bpy.types.Depsgraph, group_name: str = "", *, triangles: bool = True,
    map_groups=(), uvs: bool = False,
) -> MeshArrays:
    """Copy ``obj``'s evaluated mesh (modifiers, shape keys, animation applied) out of Blender.

    ``group_name``: also read that vertex group's weights (it must exist on ``obj``); ``map_groups``:
    the names of further vertex groups to read (``map_weights``); ``uvs``: also read the active UV
    map per loop-triangle corner (``loop_triangle_uvs``).
    ``triangles=False`` skips the loop triangles (for per-frame pin positions).
    """
    evaluated = obj.evaluated_get(depsgraph)
    mesh = evaluated.to_mesh()
    try:
        group_weights = None
        if group_name:
            group_weights = _group_weights(mesh, obj.vertex_groups[group_name].index)
        return MeshArrays(
            positions=_positions(mesh),
            loop_triangle_vertices=_loop_triangles(mesh) if triangles else np.zeros((0, 3), np.int32),
            matrix_world=np.array(evaluated.matrix_world, dtype=np.float64),
            group_weights=group_weights,
            map_weights={name: _group_weights(mesh, obj.vertex_groups[name].index) for name in map_groups},
            edges=_edges(mesh) if triangles else np.zeros((0, 2), np.int32),
            loop_triangle_uvs=_loop_triangle_uvs(mesh) if uvs and triangles else None,
        )
    finally:
        evaluated.to_mesh_clear()


def object_matrix(obj: bpy.types.Object, depsgraph: bpy.types.Depsgraph) -> np.ndarray:
    """The evaluated object-to-world matrix, 4 x 4 float64."""
    return np.array(obj.evaluated_get(depsgraph).matrix_world, dtype=np.float64)


def has_vertex_group(obj: bpy.types.Object, group_name: str) -> bool:
    return obj.vertex_groups.get(group_name) is not None


# --------------------------------------------------------------------------------------------------
# Scene


def force_fields(scene: bpy.types.Scene, depsgraph: bpy.types.Depsgraph, unit_scale: float, mapping) -> list:
    """The scene's visible Wind and Turbulence field objects as ``blender_mapping.ForceField`` values
    (evaluated placement, world metres), sorted by name."""
    fields = []
    for obj in sorted(scene.objects, key=lambda o: o.name):
        field = getattr(obj, "field", None)
        if field is None or field.type not in ("WIND", "TURBULENCE") or obj.hide_render or field.strength == 0.0:
            continue
        matrix = mapping.world_from_local(np.array(obj.evaluated_get(depsgraph).matrix_world, dtype=np.float64),
                                          unit_scale, obj.name)
        fields.append(mapping.ForceField(field.type, float(field.strength), matrix, noise=float(field.noise),
                                         size=float(field.size) * unit_scale, seed=int(field.seed)))
    return fields


def scene_frame_rate(scene: bpy.types.Scene) -> float:
    return scene.render.fps / scene.render.fps_base


def scene_gravity(scene: bpy.types.Scene) -> tuple[float, float, float]:
    """Scene gravity in m/s^2 (zero when the scene's gravity is switched off)."""
    return tuple(scene.gravity) if scene.use_gravity else (0.0, 0.0, 0.0)


def scene_unit_scale(scene: bpy.types.Scene) -> float:
    """Metres per Blender unit."""
    return float(scene.unit_settings.scale_length) or 1.0


def blend_filepath() -> str:
    """Path of the saved .blend, or "" for an unsaved file."""
    return bpy.data.filepath


def view_layer_of(scene: bpy.types.Scene) -> bpy.types.ViewLayer:
    """The view layer a bake of ``scene`` evaluates: the context's for the context's scene, else
    the scene's first (a file's other scenes, ``muslin bake --scene``)."""
    if scene == bpy.context.scene and bpy.context.view_layer is not None:
        return bpy.context.view_layer
    return scene.view_layers[0]


def evaluated_depsgraph(scene: bpy.types.Scene, view_layer: bpy.types.ViewLayer) -> bpy.types.Depsgraph:
    """The evaluated, up-to-date depsgraph of ``scene``'s ``view_layer`` (which need not be the
    context's: every scene of a file bakes without switching the window to it)."""
    if scene == bpy.context.scene and view_layer == bpy.context.view_layer:
        return bpy.context.evaluated_depsgraph_get()
    if view_layer.depsgraph is None:  # never evaluated yet: frame_set builds and evaluates it
        scene.frame_set(scene.frame_current)
    depsgraph = view_layer.depsgraph
    depsgraph.update()  # pending edits (a muted cache modifier) are evaluated
    return depsgraph


def set_frame(scene: bpy.types.Scene, frame: int) -> None:
    """Go to ``frame`` and re-evaluate (setting ``frame_current`` alone leaves evaluated data stale)."""
    scene.frame_set(int(frame))


# --------------------------------------------------------------------------------------------------
# The Mesh Cache modifier


def find_cache_modifier(obj: bpy.types.Object) -> bpy.types.Modifier | None:
    modifier = obj.modifiers.get(CACHE_MODIFIER_NAME)
    if modifier is not None and modifier.type == "MESH_CACHE":
        return modifier
    return None


def add_cache_modifier(obj: bpy.types.Object, filepath: str, frame_start: int) -> bpy.types.Modifier:
    """Add (or replace) the Mesh Cache modifier that plays a PC2 bake on the timeline.

    The modifier shows sample ``scene frame - frame_start``, so ``frame_start`` is the bake's first
    frame; it stays last in the stack so it overrides what the modifiers before it produce.
    """
    remove_cache_modifier(obj)
    modifier = obj.modifiers.new(CACHE_MODIFIER_NAME, "MESH_CACHE")
    modifier.cache_format = "PC2"
    modifier.filepath = filepath
    modifier.time_mode = "FRAME"
    modifier.play_mode = "SCENE"
    modifier.deform_mode = "OVERWRITE"
    modifier.interpolation = "LINEAR"
    modifier.frame_start = float(frame_start)
    modifier.frame_scale = 1.0
    modifier.factor = 1.0
    # The identity axis mapping: the cache is written in the object's own axes.
    modifier.forward_axis = "POS_Y"
    modifier.up_axis = "POS_Z"
    modifier.flip_axis = (False, False, False)
    if hasattr(modifier, "use_pin_to_last"):
        modifier.use_pin_to_last = True
    return modifier


@contextlib.contextmanager
def cache_modifier_muted(obj: bpy.types.Object):
    """Evaluate ``obj`` without its current bake (the modifier is kept, and restored on exit)."""
    modifier = find_cache_modifier(obj)
    if modifier is None:
        yield
        return
    shown = modifier.show_viewport, modifier.show_render
    modifier.show_viewport = modifier.show_render = False
    try:
        yield
    finally:
        modifier = find_cache_modifier(obj)  # a successful bake has replaced it
        if modifier is not None:
            modifier.show_viewport, modifier.show_render = shown


def remove_cache_modifier(obj: bpy.types.Object) -> bool:
    """Remove the add-on's Mesh Cache modifier; True if there was one."""
    modifier = find_cache_modifier(obj)
    if modifier is None:
        return False
    obj.modifiers.remove(modifier)
    return True


def absolute_path(path: str) -> str:
    """``path`` with Blender's ``//`` expanded against the saved .blend."""
    return os.path.normpath(bpy.path.abspath(path)) if path else ""


def delete_file(path: str) -> bool:
    """Delete a cache file; True if it existed. Leaves folders alone."""
    full = absolute_path(path)
    if full and os.path.isfile(full):
        os.remove(full)
        return True
    return False


@contextlib.contextmanager
def cache_modifiers_muted(objects):
    """Evaluate ``objects`` without their Muslin Cache modifiers (restored on exit)."""
    with contextlib.ExitStack() as stack:
        for obj in objects:
            stack.enter_context(cache_modifier_muted(obj))
        yield


# --------------------------------------------------------------------------------------------------
# Shape keys


def shape_key_positions(obj: bpy.types.Object, name: str) -> np.ndarray | None:
    """#V x 3 float64 object-local positions of shape key ``name`` (None when ``obj`` has no such key)."""
    keys = obj.data.shape_keys if obj.type == "MESH" else None
    key = keys.key_blocks.get(name) if keys is not None else None
    if key is None:
        return None
    buf = np.empty(3 * len(key.data), dtype=np.float32)
    key.data.foreach_get("co", buf)
    return buf.reshape(-1, 3).astype(np.float64)


def write_shape_key(obj: bpy.types.Object, name: str, local_positions: np.ndarray) -> bpy.types.ShapeKey:
    """Set shape key ``name`` (created, with a Basis, if missing) to ``local_positions`` and turn it fully on."""
    mesh = obj.data
    positions = np.asarray(local_positions, dtype=np.float32).reshape(-1)
    if positions.size != 3 * len(mesh.vertices):
        raise ValueError(f"'{obj.name}': {positions.size // 3} positions for {len(mesh.vertices)} vertices")
    if mesh.shape_keys is None:
        obj.shape_key_add(name="Basis", from_mix=False)
    key = mesh.shape_keys.key_blocks.get(name) or obj.shape_key_add(name=name, from_mix=False)
    key.data.foreach_set("co", positions)
    key.value = 1.0
    mesh.update()
    return key
