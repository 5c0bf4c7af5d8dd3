"""Muslin operators: cloth and collider on/off, Drape, Bake (modal in the UI, blocking in
background mode), Resume, Free Bake, Export.

Thin: each one checks its input (an operator report naming the object and the fix, never a
traceback) and leaves the work to :mod:`.baking` (Blender side) and :mod:`muslin.scene_bake`
(the bpy-free frame loop), imported when an operator runs.
"""

from __future__ import annotations

import traceback

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, StringProperty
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
        obj.muslin.is_collider = False
        return {"FINISHED"}


class MUSLIN_OT_collider_enable(_ObjectOperator, Operator):
    bl_idname = "muslin.collider_enable"
    bl_label = "Enable Muslin Collider"
    bl_description = "Let Muslin cloth collide with the active mesh (its evaluated, animated shape)"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        obj = context.object
        if (error := mesh_error(obj)) is not None:
            self.report({"ERROR"}, error)
            return {"CANCELLED"}
        if obj.muslin.enabled:
            _free_bake(obj)
            obj.muslin.enabled = False
        obj.muslin.is_collider = True
        return {"FINISHED"}


class MUSLIN_OT_collider_disable(_ObjectOperator, Operator):
    bl_idname = "muslin.collider_disable"
    bl_label = "Disable Muslin Collider"
    bl_description = "Cloth no longer collides with the active mesh"
    bl_options = {"REGISTER", "UNDO"}

    def execute(self, context):
        context.object.muslin.is_collider = False
        return {"FINISHED"}


def _free_bake(obj: bpy.types.Object) -> tuple[bool, bool]:
    """Remove the bake's modifier, file and checkpoint; (modifier removed, file deleted)."""
    from muslin.cache import identity_path
    from muslin.checkpoint import checkpoint_path

    settings = obj.muslin
    removed = bpy_io.remove_cache_modifier(obj)
    deleted = False
    if settings.baked_filepath:
        deleted = bpy_io.delete_file(settings.baked_filepath)
        bpy_io.delete_file(str(checkpoint_path(settings.baked_filepath)))
        bpy_io.delete_file(str(identity_path(settings.baked_filepath)))
    settings.is_baked = False
    settings.baked_filepath = ""
    settings.baked_id = ""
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


def baking_module():
    from . import baking

    return baking


def _report_error(op, exc: Exception, what: str) -> set[str]:
    """Report ``exc`` (a UserError's message as is; anything else as unexpected, with the console)."""
    from .baking import UserError

    if isinstance(exc, UserError):
        op.report({"ERROR"}, str(exc))
    else:  # the last line of defence: a report, never a traceback in the UI
        traceback.print_exc()
        op.report({"ERROR"}, f"Muslin: {what} failed unexpectedly ({type(exc).__name__}: {exc}); "
                             "see the system console for details")
    return {"CANCELLED"}


def _scene_poll(cls, context) -> bool:
    """Bake and Drape work on the scene's Muslin cloths, so they run without an active object
    (blender -b, scripts) when the scene has one."""
    if context.object is None and not any(getattr(o, "muslin", None) and o.muslin.enabled
                                          for o in context.scene.objects):
        cls.poll_message_set("Select a mesh object or enable Muslin Cloth on one")
        return False
    return True


class MUSLIN_OT_bake(_ObjectOperator, Operator):
    bl_idname = "muslin.bake"
    bl_label = "Bake"
    bl_description = ("Simulate the scene's Muslin cloths (the active mesh when none is marked) over the frame range into PC2 "
                      "point caches, played back by Mesh Cache modifiers. Esc cancels and keeps the finished frames")
    bl_options = {"REGISTER", "UNDO"}

    resume: BoolProperty(name="Resume", description="Continue a cancelled or interrupted bake from its last "
                         "finished frame", default=False, options={"SKIP_SAVE"})
    all_scenes: BoolProperty(name="All Scenes", description="Bake the Muslin cloths of every scene of the file, "
                             "one scene after another (off: the current scene)", default=False, options={"SKIP_SAVE"})

    _driver = None
    _timer = None
    _pending_scenes = ()
    _baked_any = False

    poll = classmethod(_scene_poll)

    def _scenes(self, context):
        from . import baking

        if not self.all_scenes:
            return [context.scene]
        scenes = baking.scenes_with_cloth()
        if not scenes:
            raise baking.UserError("Muslin: no scene of this file has Muslin cloth; enable Muslin Cloth on a mesh")
        return scenes

    def _prepare(self, context, scene=None):
        from . import baking

        job = baking.prepare_bake(context, resume=self.resume, scene=scene)
        for warning in job.warnings:
            self.report({"WARNING"}, warning)
        return job

    def _finished_report(self, job, cancelled: bool) -> None:
        verb = "cancelled; kept" if cancelled else ("resumed and baked" if self.resume else "baked")
        hint = " (Resume continues)" if cancelled else ""
        self.report({"INFO"}, f"Muslin: {verb} {job.summary}{hint}")

    # Background mode, scripts and `muslin bake`: one blocking loop per scene.
    def execute(self, context):
        from . import baking

        wm = context.window_manager
        kept = False
        try:
            for scene in self._scenes(context):
                job = None
                try:
                    job = self._prepare(context, scene)
                    wm.progress_begin(0, job.bake.frame_end - job.bake.frame_start + 1)
                    try:
                        baking.run_blocking(job, on_frame=lambda p: wm.progress_update(p.frames_done))
                    finally:
                        wm.progress_end()
                finally:
                    kept = kept or (job is not None and job.last_frame is not None)
                self._finished_report(job, cancelled=False)
        except Exception as exc:
            _report_error(self, exc, "the bake")
            # Frames kept from a failed bake are attached: FINISHED records them as one undo step.
            return {"FINISHED"} if kept else {"CANCELLED"}
        return {"FINISHED"}

    # The UI: the same frame generator, one frame per timer event (baking.StepwiseBake), so the
    # viewport shows each finished frame and Esc cancels between frames; All Scenes bakes the
    # scenes one after another.
    def invoke(self, context, event):
        if bpy.app.background or context.window is None:
            return self.execute(context)
        from . import baking

        try:
            scenes = self._scenes(context)
            self._driver = baking.StepwiseBake(self._prepare(context, scenes[0]))
            self._pending_scenes = list(scenes[1:])
        except Exception as exc:
            return _report_error(self, exc, "the bake")
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.001, window=context.window)
        wm.modal_handler_add(self)
        job = self._driver.job
        wm.progress_begin(0, job.bake.frame_end - job.bake.frame_start + 1)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type == "ESC":
            return self._end(context, cancelled=True)
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        try:
            progress = self._driver.step()
        except Exception as exc:
            _report_error(self, exc, "the bake")
            return self._end(context, cancelled=True, report=False)
        if progress is None:
            if self._pending_scenes:  # All Scenes: on to the next one
                self._driver.finish()
                self._finished_report(self._driver.job, cancelled=False)
                self._baked_any = True
                try:
                    self._driver = baking_module().StepwiseBake(self._prepare(context, self._pending_scenes.pop(0)))
                except Exception as exc:
                    _report_error(self, exc, "the bake")
                    return self._end(context, cancelled=True, report=False, driver_done=True)
                bake = self._driver.job.bake
                context.window_manager.progress_begin(0, bake.frame_end - bake.frame_start + 1)
                return {"RUNNING_MODAL"}
            return self._end(context, cancelled=False)
        job = self._driver.job
        context.window_manager.progress_update(progress.frames_done)
        context.workspace.status_text_set(
            f"Muslin: baked frame {progress.frame} of {job.bake.frame_start}-{job.bake.frame_end} "
            f"({progress.seconds:.1f} s); Esc to cancel (finished frames are kept)")
        for area in context.screen.areas:
            if area.type == "VIEW_3D":
                area.tag_redraw()
        return {"RUNNING_MODAL"}

    def _end(self, context, cancelled: bool, report: bool = True, driver_done: bool = False):
        wm = context.window_manager
        if self._timer is not None:
            wm.event_timer_remove(self._timer)
            self._timer = None
        baked = self._baked_any if driver_done else (self._driver.finish() or self._baked_any)
        wm.progress_end()
        context.workspace.status_text_set(None)
        if report and baked:
            self._finished_report(self._driver.job, cancelled)
        # Kept frames are a result: FINISHED pushes one undo step holding the modifiers.
        return {"FINISHED"} if baked else {"CANCELLED"}


def _drape_default(name: str, fallback):
    """A drape default from the engine (muslin.scene_bake), so it is stated once."""
    try:
        from muslin import scene_bake
    except ImportError:
        return fallback
    return getattr(scene_bake, name)


class _DrapeOperator(_ObjectOperator):
    """Drape and Sew: a drape of the scene's cloths, modal in the UI, blocking in scripts."""
    bl_options = {"REGISTER", "UNDO"}

    rest_speed_m_s: FloatProperty(name="Rest Speed (m/s)", description="At rest when the fastest vertex moves "
                                  "slower than this at the end of a frame",
                                  default=_drape_default("DRAPE_REST_SPEED_M_S", 0.01), min=1e-6, max=10.0,
                                  precision=4)
    max_frames: IntProperty(name="Max Frames", description="Stop after this many frames even if not at rest",
                            default=_drape_default("DRAPE_MAX_FRAMES", 240), min=1, max=10000)

    _job = None
    _timer = None

    poll = classmethod(_scene_poll)

    def _prepare(self, context):
        from . import baking

        return baking.prepare_drape(context, rest_speed_m_s=self.rest_speed_m_s, max_frames=self.max_frames)

    def _report_result(self, job, result) -> None:
        from . import baking

        names = ", ".join(f"'{o.name}'" for o in job.cloth_objects)
        state = ("at rest" if result.settled else
                 f"not yet at rest: fastest vertex {100 * result.max_speed_m_s:.2f} cm/s (raise Max Frames above "
                 f"{self.max_frames})")
        untangled = job.drape.untangle_summary()
        untangled = f"; {untangled}" if untangled else ""
        self.report({"INFO" if result.settled else "WARNING"},
                    f"Muslin: draped {names} in {result.frames} frames, {state}; shape key "
                    f"'{baking.DRAPE_SHAPE_KEY}'{untangled}")
        for obj in job.cloth_objects:
            if modifiers := baking.deforming_modifiers(obj):
                self.report({"WARNING"}, f"Muslin: '{obj.name}' has modifiers ({', '.join(modifiers)}) that deform "
                                         f"the draped shape key again; drape it in its rest pose, or apply them first")

    # Background mode and scripts: blocking.
    def execute(self, context):
        try:
            job = self._prepare(context)
            result = job.run()
        except Exception as exc:
            return _report_error(self, exc, "the drape")
        self._report_result(job, result)
        return {"FINISHED"}

    # The UI: one frame per timer event, progress in the status bar, Esc cancels (nothing changes).
    def invoke(self, context, event):
        if bpy.app.background or context.window is None:
            return self.execute(context)
        try:
            self._job = self._prepare(context)
        except Exception as exc:
            return _report_error(self, exc, "the drape")
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.001, window=context.window)
        wm.modal_handler_add(self)
        wm.progress_begin(0, self.max_frames)
        return {"RUNNING_MODAL"}

    def modal(self, context, event):
        if event.type == "ESC":
            self._job.cancel()
            self._end(context)
            self.report({"INFO"}, "Muslin: drape cancelled; nothing was changed")
            return {"CANCELLED"}
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        try:
            progress = self._job.step()
        except Exception as exc:
            self._end(context)
            return _report_error(self, exc, "the drape")
        if progress is None:
            self._end(context)
            try:
                result = self._job.finish()
            except Exception as exc:
                return _report_error(self, exc, "the drape")
            self._report_result(self._job, result)
            return {"FINISHED"}
        context.window_manager.progress_update(progress.frame)
        context.workspace.status_text_set(
            f"Muslin: draping, frame {progress.frame} of at most {progress.max_frames}, fastest vertex "
            f"{100 * progress.max_speed_m_s:.2f} cm/s (at rest below {100 * progress.rest_speed_m_s:.2f}); Esc cancels")
        return {"RUNNING_MODAL"}

    def _end(self, context) -> None:
        wm = context.window_manager
        if self._timer is not None:
            wm.event_timer_remove(self._timer)
            self._timer = None
        wm.progress_end()
        context.workspace.status_text_set(None)


class MUSLIN_OT_drape(_DrapeOperator, Operator):
    bl_idname = "muslin.drape"
    bl_label = "Drape"
    bl_description = ("Let the scene's Muslin cloths settle on the colliders at the current frame, until no vertex "
                      "moves faster than Rest Speed; the result is stored as the shape key 'Muslin Drape'. "
                      "Esc cancels and changes nothing")


class MUSLIN_OT_sew(_DrapeOperator, Operator):
    bl_idname = "muslin.sew"
    bl_label = "Sew"
    bl_description = ("Pull the active cloth's panels together along its seams (loose edges between panels, as "
                      "Blender's sewing springs), weld each seam once closed, and let the garment settle at the "
                      "current frame; the sewn shape is stored as the shape key 'Muslin Drape' (set Rest Shape "
                      "Key to the flat panels' Basis to bake from it). Esc cancels and changes nothing")

    def _prepare(self, context):
        from . import baking

        return baking.prepare_sew(context, rest_speed_m_s=self.rest_speed_m_s, max_frames=self.max_frames)

    def _report_result(self, job, result) -> None:
        from . import baking

        _DrapeOperator._report_result(self, job, result)
        self.report({"INFO"}, f"Muslin: sewn: {baking.sew_summary(job)}")


class MUSLIN_OT_export(Operator):
    bl_idname = "muslin.export"
    bl_label = "Export Bake"
    bl_description = "Export the baked Muslin cloths, with their caches applied, to Alembic or USD"
    bl_options = {"REGISTER"}

    filepath: StringProperty(name="File Path", subtype="FILE_PATH", default="")
    file_format: EnumProperty(name="Format", items=(("ABC", "Alembic", "Alembic (.abc)"), ("USD", "USD", "USD (.usd, .usdc, .usda)")),
                              default="ABC")

    def invoke(self, context, event):
        if not self.filepath:
            self.filepath = bpy.path.abspath("//muslin/bake.abc") if bpy.data.filepath else "bake.abc"
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        from . import baking

        try:
            objects = [o for o in baking.scene_objects(context.scene, "cloth") if o.muslin.is_baked]
            if not objects:
                raise baking.UserError("Muslin: no baked cloth to export; bake first")
            if not self.filepath:
                raise baking.UserError("Muslin: choose a file to export to")
            path = bpy.path.abspath(self.filepath)
            baking.export_bake(context, path, self.file_format, objects)
        except Exception as exc:
            return _report_error(self, exc, "the export")
        self.report({"INFO"}, f"Muslin: exported {len(objects)} baked cloths to {path}")
        return {"FINISHED"}


classes = (MUSLIN_OT_enable, MUSLIN_OT_disable, MUSLIN_OT_collider_enable, MUSLIN_OT_collider_disable,
           MUSLIN_OT_bake, MUSLIN_OT_drape, MUSLIN_OT_sew, MUSLIN_OT_free_bake, MUSLIN_OT_export)


def register() -> None:
    for cls in classes:
        bpy.utils.register_class(cls)


def unregister() -> None:
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
