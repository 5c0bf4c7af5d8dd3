"""Muslin operators: enable/disable cloth on a mesh, bake to a PC2 point cache, free the bake.

Thin: each one checks its input (an operator report naming the object and the fix, never a
traceback), moves data through :mod:`.bpy_io`, and leaves the work to the bpy-free
:mod:`muslin.blender_mapping`, imported when an operator runs.
"""

from __future__ import annotations

import os
import traceback

import bpy
from bpy.types import Operator

from . import bpy_io


def mesh_error(obj: bpy.types.Object | None) -> str | None:
    """Why ``obj`` cannot carry Muslin cloth, or None when it can."""
    if obj is None:
        return "Muslin: no active object; select a mesh object first"
    if obj.type != "MESH":
        kind = obj.type.replace("_", " ").title()
        article = "an" if kind[0] in "AEIOU" else "a"
        return (f"Muslin: '{obj.name}' is {article} {kind} object, not a mesh; select a mesh object, "
                "or convert this one with Object > Convert > Mesh")
    if obj.mode == "EDIT":
        return f"Muslin: '{obj.name}' is in Edit Mode; switch to Object Mode (Tab) and try again"
    return None


def _import_engine():
    """(muslin, blender_mapping, PC2Writer), or raise ImportError with the fix in its message."""
    try:
        import muslin
        from muslin import blender_mapping
        from muslin.cache import PC2Writer
    except ImportError as exc:
        raise ImportError(
            f"Muslin: the muslin engine could not be imported ({exc}); install the Muslin extension "
            "built with its bundled wheel (addon/blender/build_extension.py), or install the muslin "
            "package into Blender's Python"
        ) from exc
    return muslin, blender_mapping, PC2Writer


class _ObjectOperator:
    """Shared poll: an active object; mesh checks happen in execute so they can be reported."""

    @classmethod
    def poll(cls, context):
        if context.object is None:
            cls.poll_message_set("Select a mesh object")
            return False
        return True


class MUSLIN_OT_enable(_ObjectOperator, Operator):
    bl_idname = "muslin.enable"
    bl_label = "Enable Muslin Cloth"
    bl_description = "Simulate the active mesh as Muslin cloth"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        obj = context.object
        if (error := mesh_error(obj)) is not None:
            self.report({"ERROR"}, error)
            return {"CANCELLED"}
        obj.muslin.enabled = True
        return {"FINISHED"}


def _free_bake(obj: bpy.types.Object) -> tuple[bool, bool]:
    """Remove the bake's modifier and file; (modifier removed, file deleted)."""
    settings = obj.muslin
    removed = bpy_io.remove_cache_modifier(obj)
    deleted = bpy_io.delete_file(settings.baked_filepath) if settings.baked_filepath else False
    settings.is_baked = False
    settings.baked_filepath = ""
    settings.baked_frame_start = settings.baked_frame_end = 0
    return removed, deleted


class MUSLIN_OT_disable(_ObjectOperator, Operator):
    bl_idname = "muslin.disable"
    bl_label = "Disable Muslin Cloth"
    bl_description = "Stop simulating the active mesh as Muslin cloth and free its bake"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        obj = context.object
        _free_bake(obj)
        obj.muslin.enabled = False
        return {"FINISHED"}


class MUSLIN_OT_free_bake(_ObjectOperator, Operator):
    bl_idname = "muslin.free_bake"
    bl_label = "Free Bake"
    bl_description = "Delete the active object's Muslin point cache and its Mesh Cache modifier"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        obj = context.object
        if (error := mesh_error(obj)) is not None:
            self.report({"ERROR"}, error)
            return {"CANCELLED"}
        path = obj.muslin.baked_filepath
        removed, deleted = _free_bake(obj)
        if removed or deleted:
            what = " and ".join(w for w, done in (("modifier", removed), (f"cache {path}", deleted)) if done)
            self.report({"INFO"}, f"Muslin: freed the bake of '{obj.name}' ({what})")
        else:
            self.report({"INFO"}, f"Muslin: '{obj.name}' has no bake to free")
        return {"FINISHED"}


class MUSLIN_OT_bake(_ObjectOperator, Operator):
    bl_idname = "muslin.bake"
    bl_label = "Bake"
    bl_description = ("Simulate the active mesh over the scene's frame range into a PC2 point cache, "
                      "played back by a Mesh Cache modifier")
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        obj = context.object
        if (error := mesh_error(obj)) is not None:
            self.report({"ERROR"}, error)
            return {"CANCELLED"}
        try:
            engine = _import_engine()
        except ImportError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        scene = context.scene
        original_frame = scene.frame_current
        wm = context.window_manager
        try:
            return self._bake(context, obj, *engine)
        except Exception as exc:  # the last line of defence: a report, never a traceback
            traceback.print_exc()
            self.report({"ERROR"}, f"Muslin: baking '{obj.name}' failed unexpectedly ({type(exc).__name__}: {exc}); "
                                   "see the system console for details")
            return {"CANCELLED"}
        finally:
            wm.progress_end()
            bpy_io.set_frame(scene, original_frame)

    def _bake(self, context, obj, muslin, mapping, PC2Writer):  # noqa: N803 (a class)
        scene = context.scene
        settings = obj.muslin
        name = obj.name
        frame_start, frame_end = scene.frame_start, scene.frame_end

        if settings.pin_group and not bpy_io.has_vertex_group(obj, settings.pin_group):
            self.report({"ERROR"}, f"Muslin: '{name}' has no vertex group '{settings.pin_group}' to pin; pick one "
                                   "of its vertex groups under Physics > Muslin > Pin Group, or clear the field "
                                   "to pin nothing")
            return {"CANCELLED"}
        blend = bpy_io.blend_filepath()
        cache_path = settings.cache_path or mapping.default_cache_path(name, blend)
        try:
            bake_settings = mapping.BakeSettings(
                material=settings.material,
                frame_rate=bpy_io.scene_frame_rate(scene) if settings.use_scene_frame_rate else settings.frame_rate,
                substeps=settings.substeps,
                quality=settings.quality,
                gravity=bpy_io.scene_gravity(scene),
                threads=settings.threads,
            )
            full_path = mapping.resolve_cache_path(cache_path, blend)
        except ValueError as exc:
            self.report({"ERROR"}, f"Muslin: cannot bake '{name}': {exc}")
            return {"CANCELLED"}

        # The previous bake stays until this one succeeds; meanwhile the scene is evaluated without it.
        with bpy_io.cache_modifier_muted(obj):
            return self._bake_unmuted(context, obj, muslin, mapping, PC2Writer, bake_settings, cache_path, full_path)

    def _bake_unmuted(self, context, obj, muslin, mapping, PC2Writer, bake_settings, cache_path, full_path):  # noqa: N803
        scene = context.scene
        settings = obj.muslin
        name = obj.name
        frame_start, frame_end = scene.frame_start, scene.frame_end
        bpy_io.set_frame(scene, frame_start)
        unit_scale = bpy_io.scene_unit_scale(scene)
        arrays = bpy_io.read_evaluated_mesh(obj, context.evaluated_depsgraph_get(), settings.pin_group)
        try:
            cloth = mapping.cloth_mesh_from_arrays(arrays.positions, arrays.loop_triangle_vertices,
                                                   arrays.matrix_world, name=name, unit_scale=unit_scale)
            if arrays.group_weights is not None:
                cloth = cloth.with_pinned(mapping.pinned_indices(arrays.group_weights, settings.pin_threshold))
        except (ValueError, TypeError) as exc:
            self.report({"ERROR"}, f"Muslin: cannot bake '{name}': {exc}")
            return {"CANCELLED"}
        if settings.pin_group and cloth.pinned.size == 0:
            self.report({"WARNING"}, f"Muslin: no vertex of '{name}' has weight >= {settings.pin_threshold:g} in "
                                     f"'{settings.pin_group}', so nothing is pinned; assign vertices to the group")
        num_vertices = cloth.num_vertices

        def motion(frame: int):
            if frame != scene.frame_current:
                bpy_io.set_frame(scene, frame)
            depsgraph = context.evaluated_depsgraph_get()
            targets = None
            if cloth.pinned.size:  # pins follow the evaluated (animated) mesh
                now = bpy_io.read_evaluated_mesh(obj, depsgraph, triangles=False)
                if now.positions.shape[0] != num_vertices:
                    raise ValueError(f"'{name}' has {now.positions.shape[0]} vertices at frame {frame} but "
                                     f"{num_vertices} at frame {frame_start}; a point cache needs a fixed vertex "
                                     "count, so remove or apply the modifiers that change it")
                matrix = now.matrix_world
                targets = mapping.apply_matrix(mapping.world_from_local(matrix, unit_scale, name),
                                               now.positions[cloth.pinned])
            else:
                matrix = bpy_io.object_matrix(obj, depsgraph)
            return mapping.FrameMotion(pin_targets=targets,
                                       output_from_world=mapping.local_from_world(matrix, unit_scale, name))

        wm = context.window_manager
        wm.progress_begin(0, max(frame_end - frame_start, 1))
        last_frame = frame_start - 1

        def on_frame(frame, _positions):
            nonlocal last_frame
            last_frame = frame
            wm.progress_update(frame - frame_start)

        old_path = bpy_io.absolute_path(settings.baked_filepath) if settings.is_baked else ""
        opened = False

        def discard():  # a half-written file is no bake; if it held the previous bake, that is gone too
            if opened:
                bpy_io.delete_file(full_path)
                if os.path.normpath(full_path) == old_path:
                    _free_bake(obj)

        try:
            os.makedirs(os.path.dirname(full_path), exist_ok=True)
            with PC2Writer(full_path, num_vertices, start_frame=frame_start, sample_rate=1.0) as writer:
                opened = True
                result = mapping.bake_frames(cloth, frame_start, frame_end, writer, settings=bake_settings,
                                             motion=motion, on_frame=on_frame)
        except muslin.SimulationError as exc:
            if last_frame >= frame_start:  # keep what was baked: it shows where the cloth went wrong
                self._replace_bake(obj, old_path, full_path, cache_path, frame_start, last_frame)
                kept = f"frames {frame_start}-{last_frame} are kept"
            else:
                discard()
                kept = "nothing was baked"
            self.report({"ERROR"}, f"Muslin: the simulation of '{name}' failed ({exc}); {kept}. "
                                   "Try more Substeps or a higher Quality")
            return {"CANCELLED"}
        except OSError as exc:
            discard()
            self.report({"ERROR"}, f"Muslin: cannot write the cache of '{name}' ({exc}); choose another "
                                   "Cache Path under Physics > Muslin")
            return {"CANCELLED"}
        except (ValueError, TypeError) as exc:
            discard()
            self.report({"ERROR"}, f"Muslin: cannot bake '{name}': {exc}")
            return {"CANCELLED"}

        self._replace_bake(obj, old_path, full_path, cache_path, frame_start, result.frame_end)
        self.report({"INFO"}, f"Muslin: baked '{name}', frames {frame_start}-{result.frame_end} "
                              f"({num_vertices} vertices, {result.seconds:.2f} s) to {full_path}")
        return {"FINISHED"}

    @staticmethod
    def _replace_bake(obj, old_path: str, full_path: str, cache_path: str, frame_start: int, frame_end: int) -> None:
        """Point the object at the new bake; delete the previous bake's file if it was elsewhere."""
        if old_path and old_path != os.path.normpath(full_path):
            bpy_io.delete_file(old_path)
        bpy_io.add_cache_modifier(obj, cache_path, frame_start)
        settings = obj.muslin
        settings.enabled = True
        settings.is_baked = True
        settings.baked_filepath = cache_path
        settings.baked_frame_start = frame_start
        settings.baked_frame_end = frame_end


classes = (MUSLIN_OT_enable, MUSLIN_OT_disable, MUSLIN_OT_bake, MUSLIN_OT_free_bake)


def register() -> None:
    for cls in classes:
        bpy.utils.register_class(cls)


def unregister() -> None:
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
