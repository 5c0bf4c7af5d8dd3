"""The Blender side of ``muslin bake FILE.blend`` (its arguments are in :mod:`muslin.cli`): the
add-on's bake without the UI, for render farms and scripts.

Runs in any Python that has Blender's module (``pip install bpy==5.0.1``, Python 3.11). It
registers the add-on shipped in the muslin wheel (package ``muslin.blender``, the same code as the
extension), opens the file, bakes its Muslin cloth objects (or ``--objects``) against its Muslin
colliders over the scene's frame range (or ``--frames A:B``) with a progress bar, writes the caches
where the file's settings say, and saves the file with the Mesh Cache modifiers (unless
``--no-save``). The frame loop is :class:`muslin.scene_bake.SceneBake`, as in Blender.

``--scene NAME`` bakes another scene of the file than the one it was saved on, ``--all-scenes``
every scene that has Muslin cloth (one after another).

Exit status: 0 baked, 1 the bake failed or the file cannot be baked (the message says why and
how to fix it), 2 bad arguments or no bpy, 130 interrupted (Ctrl-C), 143 terminated (SIGTERM, what
render-farm managers send): finished frames are kept, and saved into the file unless
``--no-save``; ``--resume`` continues.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys

import bpy

#: Exit status after SIGTERM (128 + 15, the shell's convention).
EXIT_TERMINATED = 128 + signal.SIGTERM
EXIT_INTERRUPTED = 130


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the frame loop like Ctrl-C's KeyboardInterrupt, so it stops the bake the
    same way: between frames' Python calls, keeping every finished frame."""


@contextlib.contextmanager
def sigterm_as_interrupt():
    """While baking, SIGTERM raises :class:`Terminated` (the default action would kill the process
    before it could report what is kept or save the file)."""

    def on_sigterm(signum, frame):
        raise Terminated()

    try:
        previous = signal.signal(signal.SIGTERM, on_sigterm)
    except ValueError:  # not the main thread: leave signals alone
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def load_addon():
    """The add-on package, registered (once per process)."""
    import muslin.blender as addon

    if "muslin" not in bpy.types.Object.bl_rna.properties:
        addon.register()
    return addon


def _scenes(args) -> list:
    from muslin.blender import baking

    if getattr(args, "all_scenes", False):
        scenes = baking.scenes_with_cloth()
        if not scenes:
            raise baking.UserError("Muslin: no scene of this file has Muslin cloth; enable Muslin Cloth on a mesh")
        return scenes
    name = getattr(args, "scene", None)
    if name is None:
        return [bpy.context.scene]
    scene = bpy.data.scenes.get(name)
    if scene is None:
        names = ", ".join(repr(s.name) for s in bpy.data.scenes)
        raise baking.UserError(f"Muslin: the file has no scene named {name!r}; its scenes are {names}")
    return [scene]


def run(args: argparse.Namespace) -> int:
    path = os.path.abspath(args.blend)
    if not os.path.isfile(path):
        print(f"muslin bake: no such file: {path}", file=sys.stderr)
        return 2
    load_addon()
    from muslin.blender import baking

    bpy.ops.wm.open_mainfile(filepath=path)
    status, kept = 0, False
    with sigterm_as_interrupt():
        try:
            for scene in _scenes(args):
                status, baked = _bake_scene(args, scene)
                kept = kept or baked
                if status:
                    break
        except baking.UserError as exc:
            print(f"muslin bake: {exc}", file=sys.stderr)
            status = 1
        except KeyboardInterrupt as exc:  # between scenes
            status = EXIT_TERMINATED if isinstance(exc, Terminated) else EXIT_INTERRUPTED
    # Saved with SIGTERM's default action back: Blender writes the .blend to a temporary file and
    # renames it, so a second SIGTERM during the save cannot leave half a file.
    if kept and not args.no_save:
        bpy.ops.wm.save_mainfile()
        print(f"muslin bake: saved {path}")
    return status


def _bake_scene(args, scene) -> tuple[int, bool]:
    """Bake one scene: (exit status, whether frames were kept)."""
    from muslin.progress import ProgressBar

    from muslin.blender import baking

    start, end = args.frames if args.frames else (None, None)
    try:
        job = baking.prepare_bake(bpy.context, args.objects, resume=args.resume, frame_start=start,
                                  frame_end=end, include_active=False, scene=scene)
    except baking.UserError as exc:
        print(f"muslin bake: {exc}", file=sys.stderr)
        return 1, False
    for warning in job.warnings:
        print(f"muslin bake: warning: {warning}", file=sys.stderr)
    bake = job.bake
    first = bake.resume_frame() + 1 if args.resume else bake.frame_start
    where = f" of scene '{scene.name}'" if len(bpy.data.scenes) > 1 else ""
    print(f"muslin bake: {', '.join(o.name for o in job.cloth_objects)}{where} against "
          f"{len(job.collider_objects)} colliders, frames {first}-{bake.frame_end}", flush=True)
    status = 0
    bar = ProgressBar(total=bake.frame_end - first + 1, label="frames")
    try:
        baking.run_blocking(job, on_frame=lambda p: bar.update(max(0, p.frame - first + 1)))
        bar.finish()
    except baking.UserError as exc:
        bar.finish("failed")
        print(f"muslin bake: {exc}", file=sys.stderr)
        status = 1
    except KeyboardInterrupt as exc:
        terminated = isinstance(exc, Terminated)
        bar.finish("terminated" if terminated else "interrupted")
        kept = (f"frames {bake.frame_start}-{job.last_frame} are kept" if job.last_frame is not None
                else "no frame was finished")
        print(f"muslin bake: {'terminated (SIGTERM)' if terminated else 'interrupted'}; {kept} "
              "(run again with --resume to continue)", file=sys.stderr)
        status = EXIT_TERMINATED if terminated else EXIT_INTERRUPTED
    if job.last_frame is not None:
        print(f"muslin bake: {job.summary}")
    return status, job.last_frame is not None


def run_drape(args: argparse.Namespace) -> int:
    """``muslin drape FILE.blend``: the add-on's Drape, with a progress bar; saves unless --no-save."""
    from muslin.progress import ProgressBar

    path = os.path.abspath(args.blend)
    if not os.path.isfile(path):
        print(f"muslin drape: no such file: {path}", file=sys.stderr)
        return 2
    load_addon()
    from muslin.blender import baking, bpy_io

    bpy.ops.wm.open_mainfile(filepath=path)
    with sigterm_as_interrupt():
        try:
            (scene,) = _scenes(args)
            if args.frame is not None:
                bpy_io.set_frame(scene, args.frame)
            job = baking.prepare_drape(bpy.context, args.objects, rest_speed_m_s=args.rest_speed,
                                       max_frames=args.max_frames, scene=scene)
        except baking.UserError as exc:
            print(f"muslin drape: {exc}", file=sys.stderr)
            return 1
        drape = job.drape
        names = ", ".join(o.name for o in job.cloth_objects)
        print(f"muslin drape: {names} at frame {scene.frame_current}, until no vertex moves faster than "
              f"{drape.rest_speed_m_s:g} m/s (at most {drape.max_frames} frames)", flush=True)
        bar = ProgressBar(total=drape.max_frames, label="frames")
        try:
            result = job.run(on_frame=lambda p: bar.update(p.frame))
        except baking.UserError as exc:
            bar.finish("failed")
            print(f"muslin drape: {exc}", file=sys.stderr)
            return 1
        except KeyboardInterrupt as exc:
            terminated = isinstance(exc, Terminated)
            bar.finish("terminated" if terminated else "interrupted")
            print(f"muslin drape: {'terminated (SIGTERM)' if terminated else 'interrupted'}; nothing was changed",
                  file=sys.stderr)
            return EXIT_TERMINATED if terminated else EXIT_INTERRUPTED
        bar.finish("at rest" if result.settled else "not at rest")
        if untangled := job.drape.untangle_summary():
            print(f"muslin drape: {untangled}")
        if result.settled:
            print(f"muslin drape: {names} at rest after {result.frames} frames (fastest vertex "
                  f"{result.max_speed_m_s:.4f} m/s); shape key '{baking.DRAPE_SHAPE_KEY}'")
        else:
            print(f"muslin drape: warning: not at rest after {result.frames} frames (fastest vertex "
                  f"{result.max_speed_m_s:.4f} m/s); raise --max-frames; the shape so far is in "
                  f"'{baking.DRAPE_SHAPE_KEY}'", file=sys.stderr)
    if not args.no_save:
        bpy.ops.wm.save_mainfile()
        print(f"muslin drape: saved {path}")
    return 0
