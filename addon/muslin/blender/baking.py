"""A scene bake as Blender sees it: which objects, read from the evaluated depsgraph, written back.

Shared by the blocking Bake (background mode, scripts), the modal Bake (the UI) and the
``muslin bake FILE.blend`` command. The frame loop itself is :class:`muslin.scene_bake.SceneBake`;
this module only turns Blender objects into its plain inputs (:func:`prepare_bake`), gives it the
scene at each frame (``motion``), and points the objects at the caches afterwards
(:meth:`BakeJob.attach_caches`). Errors a user can fix are :class:`UserError`, whose message names
the object and the fix; operators turn them into reports.
"""

from __future__ import annotations

import dataclasses
import os
import uuid
from collections.abc import Iterator, Sequence

import bpy
import numpy as np

from . import bpy_io

#: Name of the shape key a Drape writes.
DRAPE_SHAPE_KEY = "Muslin Drape"


class UserError(Exception):
    """Something the user can fix; the message names the object and the fix."""


def _engine():
    try:
        import muslin
        from muslin import blender_mapping, scene_bake
    except ImportError as exc:
        raise UserError(
            f"Muslin: the muslin engine could not be imported ({exc}); install the Muslin extension "
            "built with its bundled wheel (tools/build_extension.py), or install the muslin "
            "package into Blender's Python") from exc
    return muslin, blender_mapping, scene_bake


def object_error(obj: bpy.types.Object, role: str = "cloth") -> str | None:
    """Why ``obj`` cannot be Muslin cloth (or a collider), or None when it can."""
    if obj.type != "MESH":
        kind = obj.type.replace("_", " ").title()
        article = "an" if kind[0] in "AEIOU" else "a"
        return (f"Muslin: '{obj.name}' is {article} {kind} object, not a mesh; a Muslin {role} must be a mesh: "
                f"convert it with Object > Convert > Mesh, or turn Muslin off for it")
    if obj.mode == "EDIT":
        return f"Muslin: '{obj.name}' is in Edit Mode; switch to Object Mode (Tab) and try again"
    return None


def scene_objects(scene: bpy.types.Scene, role: str) -> list[bpy.types.Object]:
    """The scene's Muslin cloth (role 'cloth') or collider (role 'collider') objects, sorted by name."""
    found = []
    for obj in scene.objects:
        s = getattr(obj, "muslin", None)
        if s is None:
            continue
        if (role == "cloth" and s.enabled) or (role == "collider" and s.is_collider and not s.enabled):
            found.append(obj)
    return sorted(found, key=lambda o: o.name)


def bake_objects(context, names: Sequence[str] | None = None, include_active: bool = True) -> list[bpy.types.Object]:
    """The cloth objects a bake covers: every Muslin cloth of the scene; when none is marked and
    ``include_active``, the active object (so a mesh bakes straight from its panel). ``names``
    picks the cloths instead."""
    scene = context.scene
    cloths = scene_objects(scene, "cloth")
    active = getattr(context, "object", None)
    if names is None and include_active and not cloths and active is not None and not active.muslin.is_collider:
        cloths = [active]
    if names is not None:
        by_name = {o.name: o for o in scene.objects}
        missing = [n for n in names if n not in by_name]
        if missing:
            raise UserError(f"Muslin: the scene has no object named {', '.join(repr(n) for n in missing)}; "
                            "check the names (they are case-sensitive)")
        cloths = [by_name[n] for n in names]
    if not cloths:
        raise UserError("Muslin: nothing to bake: enable Muslin Cloth on a mesh (Properties > Physics > Muslin)")
    return sorted(cloths, key=lambda o: o.name)


def settings_object(cloths: Sequence[bpy.types.Object], active) -> bpy.types.Object:
    """Whose material is the bake's default (each cloth has its own): the active cloth, else the first."""
    return active if active in cloths else cloths[0]


def bake_settings(scene, obj, scene_bake):
    """The simulator's settings: the scene's (Scene > Muslin); ``obj`` gives the default material."""
    from muslin import blender_mapping

    s = scene.muslin
    return scene_bake.BakeSettings(
        material=obj.muslin.material,
        frame_rate=bpy_io.scene_frame_rate(scene) if s.use_scene_frame_rate else s.frame_rate,
        substeps=s.substeps or None, quality=s.quality, gravity=bpy_io.scene_gravity(scene), threads=s.threads,
        air_drag=blender_mapping.scene_air_drag(s.override_air_drag, s.air_drag), untangle=s.untangle,
        self_contact_stiffness=s.self_contact_stiffness)


def cloth_material(obj, muslin):
    """The object's engine material: its preset, or its custom values."""
    s = obj.muslin
    if s.material_source == "CUSTOM":
        extra = {}
        if s.orthotropic:
            extra.update(warp_stiffness_n_m=s.warp_stiffness_n_m, weft_stiffness_n_m=s.weft_stiffness_n_m,
                         shear_stiffness_n_m=s.shear_stiffness_n_m)
        if s.use_strain_limit:
            extra.update(strain_limit=s.strain_limit)
        material = muslin.Material(density_kg_m2=s.density_kg_m2, thickness_m=s.sheet_thickness_m,
                                   youngs_modulus_pa=s.youngs_modulus_pa, poisson_ratio=s.poisson_ratio,
                                   bending_stiffness_n_m=s.bending_stiffness_n_m, damping_s=s.damping_s, **extra)
    else:
        material = s.material
    if s.use_air_drag:
        from muslin import blender_mapping

        material = blender_mapping.with_air_drag(material, s.drag_normal_n_s_m3, s.drag_tangential_n_s_m3)
    return material


def default_cache_path(obj, scene, mapping=None) -> str:
    """Where ``obj``'s bake in ``scene`` goes without a Cache Path: per .blend and scene."""
    if mapping is None:
        from muslin import blender_mapping as mapping
    return mapping.default_cache_path(obj.name, bpy_io.blend_filepath(), scene_name=scene.name,
                                      session=str(os.getpid()))


def cache_path_of(obj, mapping, scene, resume: bool = False) -> tuple[str, str]:
    """(path as stored, absolute path) of ``obj``'s cache in ``scene``: its Cache Path, else the
    default; a resume continues the object's own bake where it is (the default path follows the
    .blend's name, which a Save As changes)."""
    blend = bpy_io.blend_filepath()
    s = obj.muslin
    if resume and not s.cache_path and s.is_baked and s.baked_filepath:
        stored = s.baked_filepath
    else:
        stored = s.cache_path or default_cache_path(obj, scene, mapping)
    try:
        return stored, mapping.resolve_cache_path(stored, blend)
    except ValueError as exc:
        raise UserError(f"Muslin: cannot bake '{obj.name}': {exc}") from exc


@dataclasses.dataclass
class BakeJob:
    """A prepared scene bake: run ``frames()`` to the end (or close it to cancel), then ``attach_caches``."""

    scene: bpy.types.Scene
    cloth_objects: list
    collider_objects: list
    stored_paths: list[str]
    bake: object            # muslin.scene_bake.SceneBake
    original_frame: int
    resume: bool
    last_frame: int | None = None
    temporary: bool = False  # caches went to the temp folder (unsaved .blend)
    bake_id: str = ""        # written beside each cache and on each object (cache_problem compares them)
    warnings: list[str] = dataclasses.field(default_factory=list)  # for the operator's WARNING reports

    def frames(self) -> Iterator:
        for progress in self.bake.frames(resume=self.resume):
            self.last_frame = progress.frame
            yield progress

    def attach_caches(self) -> None:
        """Point every baked object at its cache (Mesh Cache modifier), for the frames finished so far."""
        if self.last_frame is None:
            return
        for obj, stored in zip(self.cloth_objects, self.stored_paths):
            modifier = bpy_io.find_cache_modifier(obj)
            if modifier is None or modifier.filepath != stored:
                bpy_io.add_cache_modifier(obj, stored, self.bake.frame_start)
            else:
                modifier.frame_start = float(self.bake.frame_start)
            s = obj.muslin
            s.enabled = True
            s.is_baked = True
            s.baked_filepath = stored
            s.baked_id = self.bake_id
            s.baked_frame_start, s.baked_frame_end = self.bake.frame_start, self.last_frame

    def restore_frame(self) -> None:
        bpy_io.set_frame(self.scene, self.original_frame)

    @property
    def summary(self) -> str:
        names = ", ".join(f"'{o.name}'" for o in self.cloth_objects)
        if len(bpy.data.scenes) > 1:
            names += f" of scene '{self.scene.name}'"
        where = os.path.dirname(self.bake.cloths[0].cache_path)
        note = " (the .blend is not saved, so the caches are in the temporary folder)" if self.temporary else ""
        untangled = self.bake.untangle_summary()
        untangled = f"; {untangled}" if untangled else ""
        return f"{names}, frames {self.bake.frame_start}-{self.last_frame}, caches in {where}{note}{untangled}"


def _read_cloth(obj, depsgraph, unit_scale, mapping, scene_bake, muslin, cache_path):
    s = obj.muslin
    if s.pin_group and not bpy_io.has_vertex_group(obj, s.pin_group):
        raise UserError(f"Muslin: '{obj.name}' has no vertex group '{s.pin_group}' to pin; pick one of its vertex "
                        "groups under Physics > Muslin > Pin Group, or clear the field to pin nothing")
    if s.rest_shape_key and bpy_io.shape_key_positions(obj, s.rest_shape_key) is None:
        raise UserError(f"Muslin: '{obj.name}' has no shape key '{s.rest_shape_key}' to rest in; pick one under "
                        "Physics > Muslin > Rest Shape Key, or clear the field to rest in the first frame's shape")
    map_groups = {prefix: getattr(s, f"{prefix}_group") for prefix in mapping.MATERIAL_MAPS}
    for prefix, group in map_groups.items():
        if group and not bpy_io.has_vertex_group(obj, group):
            label = s.bl_rna.properties[f"{prefix}_group"].name
            raise UserError(f"Muslin: '{obj.name}' has no vertex group '{group}' ({label}); pick one of its vertex "
                            f"groups under Physics > Muslin > {label}, or clear the field")
    arrays = bpy_io.read_evaluated_mesh(obj, depsgraph, s.pin_group,
                                        map_groups=sorted({g for g in map_groups.values() if g}),
                                        uvs=s.warp_from_uv)
    rest_vertices = None
    try:
        mesh = mapping.cloth_mesh_from_arrays(arrays.positions, arrays.loop_triangle_vertices, arrays.matrix_world,
                                              name=obj.name, unit_scale=unit_scale)
        if s.rest_shape_key:  # the engine's rest shape is the key's (no modifiers), the start the mesh now
            rest_local = bpy_io.shape_key_positions(obj, s.rest_shape_key)
            if len(rest_local) != mesh.num_vertices:
                raise ValueError(f"its shape key '{s.rest_shape_key}' has {len(rest_local)} vertices but the "
                                 f"evaluated mesh has {mesh.num_vertices}; remove the modifiers that add or remove "
                                 "vertices, or clear Rest Shape Key")
            rest_vertices = mapping.cloth_mesh_from_arrays(rest_local, arrays.loop_triangle_vertices,
                                                           arrays.matrix_world, name=obj.name,
                                                           unit_scale=unit_scale).vertices
        maps = {engine: mapping.map_scale(arrays.map_weights[map_groups[prefix]], getattr(s, f"{prefix}_factor"))
                for prefix, engine in mapping.MATERIAL_MAPS.items() if map_groups[prefix]}
        material = cloth_material(obj, muslin)
        if not isinstance(material, str):
            material.validate()
        seams = mapping.seams_from_loose_edges(arrays.edges, mesh.triangles, mesh.num_vertices) if s.sewing else []
        if seams:  # checked here, so a bad seam names the object before anything runs
            muslin.seams.check_seams(obj.name, seams, mesh.vertices, mesh.triangles)
    except (ValueError, TypeError) as exc:
        raise UserError(f"Muslin: cannot bake '{obj.name}': {exc}") from exc
    return scene_bake.ClothSpec(mesh, cache_path, material, pin_weights=arrays.group_weights,
                                pin_threshold=s.pin_threshold, self_collision=s.self_collision,
                                self_contact_distance_m=s.self_contact_distance_m,
                                friction=s.cloth_friction if s.use_cloth_friction else None,
                                rest_vertices=rest_vertices, soft_pins=s.soft_pins,
                                pin_stiffness_n_m=s.pin_stiffness_n_m,
                                collide_with=collision_collection_names(obj), pressure_pa=s.pressure_pa,
                                seams=tuple(seams), seam_stiffness_n_m=s.seam_stiffness_n_m,
                                uv=arrays.loop_triangle_uvs, **maps)


def collision_collection_names(obj):
    """Names of the objects in ``obj``'s Collision Collection (children included), or None: all."""
    collection = obj.muslin.collision_collection
    return None if collection is None else tuple(sorted(o.name for o in collection.all_objects))


def _read_collider(obj, depsgraph, unit_scale, mapping, scene_bake):
    if (error := object_error(obj, "collider")) is not None:
        raise UserError(error)
    arrays = bpy_io.read_evaluated_mesh(obj, depsgraph)
    name = obj.name
    try:
        if arrays.loop_triangle_vertices.size == 0:
            raise ValueError(f"'{name}' has no faces: a collider needs a surface; add faces or turn Collider off")
        world = mapping.apply_matrix(mapping.world_from_local(arrays.matrix_world, unit_scale, name), arrays.positions)
    except ValueError as exc:
        raise UserError(f"Muslin: cannot use collider '{name}': {exc}") from exc
    s = obj.muslin
    return scene_bake.ColliderSpec(name, world, arrays.loop_triangle_vertices.astype(np.int64),
                                   contact_distance_m=s.collider_contact_distance_m, friction=s.collider_friction,
                                   one_sided=s.collider_one_sided)


def _world_positions(obj, depsgraph, unit_scale, mapping):
    now = bpy_io.read_evaluated_mesh(obj, depsgraph, triangles=False)
    return now, mapping.apply_matrix(mapping.world_from_local(now.matrix_world, unit_scale, obj.name), now.positions)


def make_motion(scene, cloth_objects, specs, collider_objects, unit_scale, mapping, scene_bake, view_layer=None):
    """``motion(frame)`` for SceneBake: go to the frame, read the evaluated scene into arrays."""
    view_layer = view_layer or bpy_io.view_layer_of(scene)

    def motion(frame: int):
        with bpy_io.cache_modifiers_muted(cloth_objects):  # pins follow the rig, not the previous bake
            if frame != scene.frame_current:
                bpy_io.set_frame(scene, frame)
            depsgraph = bpy_io.evaluated_depsgraph(scene, view_layer)
            cloth_frames = []
            for obj, spec in zip(cloth_objects, specs):
                evaluated = obj.evaluated_get(depsgraph)
                strength = float(evaluated.muslin.pin_strength)
                if spec.pin_weights is not None:
                    now, source = _world_positions(obj, depsgraph, unit_scale, mapping)
                    matrix = now.matrix_world
                else:
                    source, matrix = None, np.array(evaluated.matrix_world, dtype=np.float64)
                try:
                    to_local = mapping.local_from_world(matrix, unit_scale, obj.name)
                except ValueError as exc:
                    raise UserError(f"Muslin: at frame {frame}: {exc}") from exc
                cloth_frames.append(scene_bake.ClothFrame(pin_source=source, pin_strength=strength,
                                                          output_from_world=to_local))
            colliders = [_world_positions(obj, depsgraph, unit_scale, mapping)[1] for obj in collider_objects]
            fields = bpy_io.force_fields(scene, depsgraph, unit_scale, mapping)
        # The fields at the frame's start blow during it (the frame loop evaluates them at the cloth).
        return scene_bake.SceneFrame(cloth_frames, colliders, wind_fields=fields,
                                     time_s=(frame - 1) / bpy_io.scene_frame_rate(scene))

    return motion


def prepare_bake(context, names: Sequence[str] | None = None, *, resume: bool = False,
                 frame_start: int | None = None, frame_end: int | None = None,
                 include_active: bool = True, scene: bpy.types.Scene | None = None) -> BakeJob:
    """Read the scene (the context's, or ``scene``) at the first frame into a :class:`BakeJob`
    (raises UserError).

    On failure the scene is back on the frame it was on and nothing in Blender has changed.
    """
    scene = scene or context.scene
    original_frame = scene.frame_current
    try:
        return _prepare_bake(context, scene, names, resume, frame_start, frame_end, include_active)
    except BaseException:
        bpy_io.set_frame(scene, original_frame)
        raise


def scenes_with_cloth() -> list[bpy.types.Scene]:
    """The file's scenes that have Muslin cloth, by name (what Bake All Scenes covers)."""
    return sorted((s for s in bpy.data.scenes if scene_objects(s, "cloth")), key=lambda s: s.name)


def _prepare_bake(context, scene, names, resume, frame_start, frame_end, include_active) -> BakeJob:
    muslin, mapping, scene_bake = _engine()
    if scene != context.scene:  # another scene of the file: its own objects, no active object
        context = _SceneContext(scene)
    cloth_objects = bake_objects(context, names, include_active)
    for obj in cloth_objects:
        if (error := object_error(obj)) is not None:
            raise UserError(error)
    collider_objects = [o for o in scene_objects(scene, "collider") if o not in cloth_objects]
    start = scene.frame_start if frame_start is None else int(frame_start)
    end = scene.frame_end if frame_end is None else int(frame_end)
    if end < start:
        raise UserError(f"Muslin: the frame range {start}-{end} is empty; set End at or after Start")
    owner = settings_object(cloth_objects, getattr(context, "object", None))
    try:
        settings = bake_settings(scene, owner, scene_bake)
    except ValueError as exc:
        raise UserError(f"Muslin: cannot bake '{owner.name}': {exc}") from exc
    paths = [cache_path_of(o, mapping, scene, resume) for o in cloth_objects]
    unit_scale = bpy_io.scene_unit_scale(scene)
    original_frame = scene.frame_current
    view_layer = bpy_io.view_layer_of(scene)
    with bpy_io.cache_modifiers_muted(cloth_objects):
        bpy_io.set_frame(scene, start)
        depsgraph = bpy_io.evaluated_depsgraph(scene, view_layer)
        specs = [_read_cloth(o, depsgraph, unit_scale, mapping, scene_bake, muslin, full)
                 for o, (_, full) in zip(cloth_objects, paths)]
        colliders = [_read_collider(o, depsgraph, unit_scale, mapping, scene_bake) for o in collider_objects]
    warnings = [pin_warning(obj, spec) for obj, spec in zip(cloth_objects, specs)]
    if not scene.muslin.untangle:
        _check_start_intersections(specs, colliders, scene_bake)
    motion = make_motion(scene, cloth_objects, specs, collider_objects, unit_scale, mapping, scene_bake, view_layer)
    bake_id = uuid.uuid4().hex
    if resume:
        for obj, spec in zip(cloth_objects, specs):
            own = obj.muslin.baked_id if obj.muslin.is_baked else ""  # the attached bake, else by name
            problem = cache_problem_at(spec.cache_path, spec.mesh.num_vertices, obj.name,
                                       expected=bake_identity(scene, obj, own))
            if problem is not None:
                raise UserError(problem + "; bake from the start instead of resuming")
        bake_id = _identity_of(specs[0].cache_path).get("bake_id", bake_id)
    try:
        bake = scene_bake.SceneBake(specs, colliders, start, end, motion, settings,
                                    identity={"bake_id": bake_id, "blend": bpy_io.blend_filepath(),
                                              "scene": scene.name})
    except scene_bake.BakeInputError as exc:
        raise UserError(f"Muslin: {exc}") from exc
    if resume:
        try:
            bake.resume_frame()
        except ValueError as exc:  # CheckpointError
            raise UserError(f"Muslin: cannot resume: {exc}") from exc
    return BakeJob(scene, cloth_objects, collider_objects, [p for p, _ in paths], bake, original_frame, resume,
                   temporary=not bpy_io.blend_filepath() and not cloth_objects[0].muslin.cache_path, bake_id=bake_id, warnings=[w for w in warnings if w])


class _SceneContext:
    """What bake_objects and settings_object read from a context, for a scene other than the context's."""

    def __init__(self, scene):
        self.scene = scene
        self.object = None


def pin_warning(obj, spec) -> str | None:
    """A warning when the pin group pins nothing (a report in the UI, a line on the CLI)."""
    if obj.muslin.pin_group and spec.pinned_at(1.0).size == 0:
        soft = "" if spec.soft_pins else ", turn Soft Pins on"
        return (f"Muslin: no vertex of '{obj.name}' has weight >= {spec.pin_threshold:g} (Pin Weight) in "
                f"'{obj.muslin.pin_group}', so nothing is pinned; lower Pin Weight{soft} or paint the group")
    return None


def _check_start_intersections(specs, colliders, scene_bake) -> None:
    from muslin.intersections import first_crossing

    for spec in specs:
        for collider in colliders:
            hit = first_crossing(spec.start_vertices, spec.mesh.triangles, collider.vertices, collider.triangles)
            if hit is not None:
                raise UserError(
                    f"Muslin: '{spec.name}' starts intersecting the collider '{collider.name}' (near "
                    f"({hit[0]:.3f}, {hit[1]:.3f}, {hit[2]:.3f}) m) at the first frame; move or shrink the cloth "
                    "so it starts outside the collider (or Drape it first with the collider out of the way)")


def bake_identity(scene, obj, bake_id: str = "") -> dict:
    """Who a cache of ``obj`` in ``scene`` must have been written by (compared with its sidecar)."""
    return {"bake_id": bake_id, "blend": bpy_io.blend_filepath(), "scene": scene.name, "object": obj.name}


def _identity_of(path: str) -> dict:
    from muslin.cache import read_cache_identity

    try:
        return read_cache_identity(path) or {}
    except ValueError:
        return {}


def _blend_name(path: str) -> str:
    return os.path.basename(path) if path else "an unsaved file"


def identity_problem(found: dict | None, expected: dict) -> str | None:
    """Why a cache whose sidecar says ``found`` is not the bake ``expected`` names, or None.

    Same bake id: ours. Otherwise, where ``expected`` has a bake id (the object's stored bake), any
    other bake is foreign; without one (a bake the file never saved, e.g. after a crash), the
    .blend's file name, the scene and the object must match.
    """
    if not found:
        return None  # a cache from before identities: only its vertex count is checked
    if expected.get("bake_id") and found.get("bake_id") == expected["bake_id"]:
        return None
    same_names = (_blend_name(found.get("blend", "")) == _blend_name(expected.get("blend", ""))
                  and found.get("scene") == expected.get("scene") and found.get("object") == expected.get("object"))
    if expected.get("bake_id") or not same_names:
        return (f"holds another bake: '{found.get('object')}' of scene '{found.get('scene')}' in "
                f"{_blend_name(found.get('blend', ''))}")
    return None


def cache_problem_at(path: str, num_vertices: int, name: str, expected: dict | None = None) -> str | None:
    """Why the cache at ``path`` cannot play on ``name`` (missing, unreadable, other mesh, another
    bake's: its sidecar differs from ``expected``, see :func:`identity_problem`), or None."""
    from muslin.cache import read_cache_identity, read_pc2_header

    if not os.path.isfile(path):
        return (f"Muslin: the cache of '{name}' is missing ({path}); bake again, or point Cache Path at the file "
                "if it was moved")
    try:
        header = read_pc2_header(path)
    except (OSError, ValueError) as exc:
        return f"Muslin: the cache of '{name}' is unreadable ({exc}); bake again"
    if expected is not None:
        try:
            found = read_cache_identity(path)
        except ValueError as exc:
            return f"Muslin: the cache of '{name}' has an unreadable identity ({exc})"
        if (why := identity_problem(found, expected)) is not None:
            return (f"Muslin: the cache of '{name}' ({path}) {why}, which overwrote it; bake again, and give "
                    "one of them its own Cache Path (new bakes get one per .blend and scene)")
    if header["num_points"] != num_vertices:
        return (f"Muslin: the cache of '{name}' is from another mesh: it has {header['num_points']} vertices, "
                f"'{name}' has {num_vertices}; bake again (or undo the edit that changed the vertex count)")
    return None


def cache_problem(obj) -> str | None:
    """Why ``obj``'s current bake cannot play, or None (also None when it has no bake)."""
    s = obj.muslin
    if not s.is_baked or obj.type != "MESH":
        return None
    scene = scene_of(obj)
    expected = bake_identity(scene, obj, s.baked_id) if scene is not None else None
    return cache_problem_at(bpy_io.absolute_path(s.baked_filepath), len(obj.data.vertices), obj.name, expected)


def scene_of(obj):
    """The scene ``obj`` is baked in: the context's if it holds it, else the first that does."""
    if obj.name in bpy.context.scene.objects:
        return bpy.context.scene
    return next((s for s in bpy.data.scenes if obj.name in s.objects), None)


def run_blocking(job: BakeJob, on_frame=None):
    """Run the bake to the end (or until ``on_frame(progress)`` returns False); returns the last progress.

    Whatever happens, the frames finished so far stay attached to their objects and the scene goes
    back to the frame it was on. Raises UserError for errors the user can fix, with what was kept.
    """
    muslin, _, scene_bake = _engine()
    last = None
    frames = job.frames()
    try:
        for progress in frames:
            last = progress
            if on_frame is not None and on_frame(progress) is False:
                break
    except (muslin.SimulationError, scene_bake.BakeInputError, ValueError, OSError) as exc:
        raise UserError(failure_message(job, exc)) from exc
    finally:
        frames.close()
        job.attach_caches()
        job.restore_frame()
    return last


class StepwiseBake:
    """The modal (UI) bake's driver: one frame per ``step()``, so the operator can return to the
    event loop between frames (viewport redraws, Esc). The same frame generator as run_blocking."""

    def __init__(self, job: BakeJob):
        self.job = job
        self._frames = job.frames()
        self.done = False

    def step(self):
        """Bake the next frame and show it (its Mesh Cache modifier plays the frames so far).

        Returns the BakeProgress, or None when the bake is complete. Raises UserError on failure,
        after keeping the finished frames (call ``finish()`` either way).
        """
        muslin, _, scene_bake = _engine()
        try:
            progress = next(self._frames)
        except StopIteration:
            self.done = True
            return None
        except (muslin.SimulationError, scene_bake.BakeInputError, ValueError, OSError) as exc:
            self.done = True
            raise UserError(failure_message(self.job, exc)) from exc
        self.job.attach_caches()
        return progress

    def finish(self) -> bool:
        """Stop (cancel, if not done): close the loop, keep the finished frames, go back to the
        original frame. True when a frame was baked."""
        self._frames.close()
        self.job.attach_caches()
        self.job.restore_frame()
        return self.job.last_frame is not None


def failure_message(job: BakeJob, exc: Exception) -> str:
    import muslin

    kept = (f"frames {job.bake.frame_start}-{job.last_frame} are kept (Resume continues from there)"
            if job.last_frame is not None else "nothing was baked")
    if isinstance(exc, muslin.SimulationError):
        return f"Muslin: the simulation failed ({exc}); {kept}. Try more Substeps or a higher Quality"
    if isinstance(exc, OSError):
        return f"Muslin: cannot write a cache ({exc}); {kept}. Choose another Cache Path under Physics > Muslin"
    return f"Muslin: {str(exc).removeprefix('Muslin: ')}; {kept}"


# --------------------------------------------------------------------------------------------------
# Drape


class DrapeJob:
    """A prepared drape: ``step()`` one frame at a time (the modal operator) or ``run()`` to rest;
    ``finish()`` writes the shape keys. Nothing in Blender changes before ``finish()``, so a
    cancelled (or failed) drape leaves the objects as they were."""

    def __init__(self, cloth_objects, drape):
        self.cloth_objects = cloth_objects
        self.drape = drape
        self._frames = drape.frames()
        self.done = False

    def step(self):
        """Simulate the next frame: its DrapeProgress, or None when at rest or at Max Frames.
        Raises UserError when the simulation fails."""
        import muslin

        try:
            return next(self._frames)
        except StopIteration:
            self.done = True
            return None
        except (muslin.SimulationError, ValueError) as exc:
            self.done = True
            raise UserError(f"Muslin: the drape failed ({exc}); nothing was changed. Try more Substeps") from exc

    def run(self, on_frame=None):
        """Drape to rest (or Max Frames, or until ``on_frame(progress)`` returns False)."""
        while (progress := self.step()) is not None:
            if on_frame is not None and on_frame(progress) is False:
                break
        return self.finish()

    def cancel(self) -> None:
        self._frames.close()
        self.done = True

    def finish(self):
        """Store the shape key 'Muslin Drape' on every cloth; returns the DrapeResult."""
        self._frames.close()
        result = self.drape.result()
        for obj, local in zip(self.cloth_objects, result.positions):
            bpy_io.write_shape_key(obj, DRAPE_SHAPE_KEY, local)
        return result


def prepare_drape(context, names: Sequence[str] | None = None, *, rest_speed_m_s: float | None = None,
                  max_frames: int | None = None, scene=None) -> DrapeJob:
    """Read the cloths and colliders at the current frame into a :class:`DrapeJob` (raises UserError)."""
    muslin, mapping, scene_bake = _engine()
    scene = scene or context.scene
    if scene != context.scene:
        context = _SceneContext(scene)
    cloth_objects = bake_objects(context, names)
    for obj in cloth_objects:
        if (error := object_error(obj)) is not None:
            raise UserError(error)
    collider_objects = [o for o in scene_objects(scene, "collider") if o not in cloth_objects]
    owner = settings_object(cloth_objects, getattr(context, "object", None))
    settings = bake_settings(scene, owner, scene_bake)
    unit_scale = bpy_io.scene_unit_scale(scene)
    frame = scene.frame_current
    view_layer = bpy_io.view_layer_of(scene)
    with bpy_io.cache_modifiers_muted(cloth_objects):
        bpy_io.set_frame(scene, frame)
        depsgraph = bpy_io.evaluated_depsgraph(scene, view_layer)
        specs = [_read_cloth(o, depsgraph, unit_scale, mapping, scene_bake, muslin, "") for o in cloth_objects]
        colliders = [_read_collider(o, depsgraph, unit_scale, mapping, scene_bake) for o in collider_objects]
    if not settings.untangle:
        _check_start_intersections(specs, colliders, scene_bake)
    scene_frame = make_motion(scene, cloth_objects, specs, collider_objects, unit_scale, mapping, scene_bake,
                              view_layer)(frame)
    kwargs = {} if max_frames is None else {"max_frames": max_frames}
    try:
        job = scene_bake.Drape(specs, colliders, scene_frame, settings, rest_speed_m_s=rest_speed_m_s, **kwargs)
    except ValueError as exc:
        raise UserError(f"Muslin: cannot drape: {exc}") from exc
    return DrapeJob(cloth_objects, job)


def prepare_sew(context, *, rest_speed_m_s: float | None = None, max_frames: int | None = None) -> DrapeJob:
    """A drape of the scene's cloths in which the active object's seams (loose edges between its
    panels) close and weld; raises UserError where the active object has none to sew."""
    job = prepare_drape(context, rest_speed_m_s=rest_speed_m_s, max_frames=max_frames)
    active = getattr(context, "object", None)
    specs = {spec.name: spec for spec in job.drape.cloths}
    target = active if active in job.cloth_objects else job.cloth_objects[0]
    if not specs[target.name].seams:
        raise UserError(f"Muslin: '{target.name}' has no seams to sew: join its panels' boundary vertices with "
                        "loose edges (Edit Mode: select one vertex on each panel, press F), and keep Sewing on")
    return job


def sew_summary(job: DrapeJob) -> str:
    """Which seams welded, and at which frame, per cloth with seams."""
    sim = job.drape._sim
    parts = []
    for i, spec in enumerate(job.drape.cloths):
        if not spec.seams:
            continue
        frames = sim.seam_weld_frames[i] if sim is not None else [None] * len(spec.seams)
        welded = [f for f in frames if f is not None]
        parts.append(f"'{spec.name}': {len(welded)} of {len(frames)} seams welded"
                     + (f" (by frame {max(welded)})" if welded else ""))
    return "; ".join(parts)


def drape(context, names: Sequence[str] | None = None, *, rest_speed_m_s: float | None = None,
          max_frames: int | None = None):
    """Settle the cloths at the current frame; store the result as the shape key 'Muslin Drape'.

    Returns (cloth objects, DrapeResult). Shape keys are written only after the simulation succeeded.
    """
    job = prepare_drape(context, names, rest_speed_m_s=rest_speed_m_s, max_frames=max_frames)
    return job.cloth_objects, job.run()


def deforming_modifiers(obj) -> list[str]:
    """Names of ``obj``'s enabled modifiers other than the Muslin cache. A shape key sits before
    them in the stack, so a draped shape (already deformed) would be deformed by them again."""
    return [m.name for m in obj.modifiers if m.name != bpy_io.CACHE_MODIFIER_NAME and m.show_viewport]


# --------------------------------------------------------------------------------------------------
# Export


def export_bake(context, filepath: str, file_format: str, objects: Sequence[bpy.types.Object]) -> None:
    """Export ``objects`` with their caches applied to Alembic ('ABC') or USD ('USD'), over their baked frames."""
    for obj in objects:
        if not obj.muslin.is_baked:
            raise UserError(f"Muslin: '{obj.name}' has no bake to export; bake it first")
        if (problem := cache_problem(obj)) is not None:
            raise UserError(problem)
    start = min(o.muslin.baked_frame_start for o in objects)
    end = max(o.muslin.baked_frame_end for o in objects)
    scene = context.scene
    saved = scene.frame_start, scene.frame_end, [o for o in context.view_layer.objects if o.select_get()]
    active = context.view_layer.objects.active
    try:
        for o in context.view_layer.objects:
            o.select_set(o in objects)
        context.view_layer.objects.active = objects[0]
        scene.frame_start, scene.frame_end = start, end
        os.makedirs(os.path.dirname(os.path.abspath(filepath)) or ".", exist_ok=True)
        if file_format == "ABC":
            bpy.ops.wm.alembic_export(filepath=filepath, selected=True, start=start, end=end)
        elif file_format == "USD":
            # Shape keys and armatures would go out as USD blend shapes and skeletons, and the
            # exporter then writes no per-frame points: the bake (the Mesh Cache modifier's output)
            # is lost on a cloth that carries the Drape shape key. Evaluated points only.
            bpy.ops.wm.usd_export(filepath=filepath, selected_objects_only=True, export_animation=True,
                                  export_shapekeys=False, export_armatures=False)
        else:
            raise UserError(f"Muslin: unknown export format {file_format!r}; use ABC or USD")
    finally:
        scene.frame_start, scene.frame_end = saved[0], saved[1]
        for o in context.view_layer.objects:
            o.select_set(o in saved[2])
        context.view_layer.objects.active = active
