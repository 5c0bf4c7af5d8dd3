"""File handlers: bakes that outlive a session.

- ``load_post``: a bake killed mid-run (a crash, a farm kill) leaves its caches, checkpoint and
  identity on disk but never saves the .blend, so the reopened file knows nothing of it. On load,
  every Muslin cloth's cache path is checked; a bake written for this file, scene and object that
  the file was not saved with is attached again (the Mesh Cache modifier plays its frames) and
  reported, so the panel offers **Resume** (:func:`find_unsaved_bakes`).
- ``save_pre``: an unsaved file bakes into the system temp folder; saving the file moves those
  caches next to it (``//muslin/<blend>/<scene>/<object>.pc2``), where Blender would otherwise
  store a ``//../../tmp/...`` path into the shared temp folder (:func:`adopt_temporary_caches`).
"""

from __future__ import annotations

import os
import shutil

import bpy
from bpy.app.handlers import persistent

from . import bpy_io


def _cache_files(path: str) -> list[str]:
    """The cache and what lives beside it: checkpoint and identity."""
    from muslin.cache import identity_path
    from muslin.checkpoint import checkpoint_path

    return [path, os.fspath(checkpoint_path(path)), os.fspath(identity_path(path))]


def _cloths(scene):
    from .baking import scene_objects

    return [o for o in scene_objects(scene, "cloth") if o.type == "MESH"]


def adopt_temporary_caches(filepath: str) -> list[str]:
    """Move the temp-folder caches of default-path bakes next to ``filepath`` (the file being
    saved) and point their objects there. Returns one line per moved cache."""
    from muslin import blender_mapping as mapping
    from muslin.cache import read_cache_identity, write_cache_identity

    root = os.path.normpath(mapping.temporary_cache_root()) + os.sep
    moved = []
    for scene in bpy.data.scenes:
        for obj in _cloths(scene):
            s = obj.muslin
            old = s.baked_filepath
            if not s.is_baked or s.cache_path or not old or old.startswith("//"):
                continue
            old = os.path.normpath(old)
            if not old.startswith(root) or not os.path.isfile(old):
                continue
            stored = mapping.default_cache_path(obj.name, filepath, scene_name=scene.name)
            new = mapping.resolve_cache_path(stored, filepath)
            os.makedirs(os.path.dirname(new), exist_ok=True)
            for source, target in zip(_cache_files(old), _cache_files(new)):
                if os.path.isfile(source):
                    shutil.move(source, target)
            try:
                identity = read_cache_identity(new)
            except ValueError:
                identity = None
            if identity is not None:
                identity.pop("format", None)
                write_cache_identity(new, {**identity, "blend": os.path.abspath(filepath)})
            modifier = bpy_io.find_cache_modifier(obj)
            if modifier is not None and os.path.normpath(bpy.path.abspath(modifier.filepath)) == old:
                modifier.filepath = stored
            s.baked_filepath = stored
            moved.append(f"Muslin: moved the cache of '{obj.name}' from the temporary folder to {new}")
    return moved


def find_unsaved_bakes() -> list[str]:
    """Attach the on-disk bakes of this file that it was not saved with; one line per bake found."""
    from muslin import blender_mapping as mapping
    from muslin.cache import read_cache_identity, read_pc2_header
    from muslin.checkpoint import checkpoint_frame, checkpoint_path

    from .baking import _blend_name, default_cache_path

    blend = bpy_io.blend_filepath()
    found = []
    for scene in bpy.data.scenes:
        for obj in _cloths(scene):
            s = obj.muslin
            stored = s.cache_path or default_cache_path(obj, scene)
            try:
                path = mapping.resolve_cache_path(stored, blend)
                identity = read_cache_identity(path)
                header = read_pc2_header(path) if identity else None
            except (OSError, ValueError):
                continue
            if (identity is None or identity.get("bake_id") == s.baked_id
                    or (identity.get("object"), identity.get("scene")) != (obj.name, scene.name)
                    or _blend_name(identity.get("blend", "")) != _blend_name(blend)
                    or header["num_points"] != len(obj.data.vertices) or header["num_samples_readable"] < 1):
                continue
            start = int(identity["frame_start"])
            last = start + header["num_samples_readable"] - 1
            checkpoint = checkpoint_path(path)
            if os.path.isfile(checkpoint):
                try:
                    last = min(last, checkpoint_frame(checkpoint))
                except ValueError:
                    pass
            bpy_io.add_cache_modifier(obj, stored, start)
            s.is_baked, s.baked_filepath, s.baked_id = True, stored, identity["bake_id"]
            s.baked_frame_start, s.baked_frame_end = start, last
            end = int(identity.get("frame_end", scene.frame_end))
            state = (f"interrupted at frame {last} of {start}-{end}; Physics > Muslin > Resume continues it"
                     if last < end and os.path.isfile(checkpoint) else f"frames {start}-{last}")
            found.append(f"Muslin: found a bake of '{obj.name}' this file was not saved with ({state}); "
                         "it is attached again, save the file to keep it")
    return found


@persistent
def _on_load(filepath, *_):
    try:
        lines = find_unsaved_bakes()
    except Exception as exc:  # a handler must never break file loading
        print(f"Muslin: could not look for interrupted bakes ({type(exc).__name__}: {exc})")
        return
    for line in lines:
        print(line)
    if lines and not bpy.app.background:
        _offer(lines)


def _offer(lines: list[str]) -> None:
    """A popup in the UI, once the window is up, with the bake's Resume button."""

    def show():
        wm = bpy.context.window_manager

        def draw(menu, _context):
            for line in lines:
                menu.layout.label(text=line.removeprefix("Muslin: "))
            if any("Resume" in line for line in lines):
                menu.layout.operator("muslin.bake", text="Resume", icon="PLAY").resume = True

        wm.popup_menu(draw, title="Muslin", icon="INFO")
        return None

    bpy.app.timers.register(show, first_interval=0.5)


@persistent
def _on_save(filepath, *_):
    try:
        lines = adopt_temporary_caches(filepath)
    except Exception as exc:  # never block saving; the caches stay where they are
        print(f"Muslin: could not move temporary caches next to {filepath} ({type(exc).__name__}: {exc})")
        return
    for line in lines:
        print(line)


_HANDLERS = ((bpy.app.handlers.load_post, _on_load), (bpy.app.handlers.save_pre, _on_save))


def register() -> None:
    for handlers, handler in _HANDLERS:
        if handler not in handlers:
            handlers.append(handler)


def unregister() -> None:
    for handlers, handler in _HANDLERS:
        if handler in handlers:
            handlers.remove(handler)
