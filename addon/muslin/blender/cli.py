"""The Blender side of ``muslin bake FILE.blend`` (its arguments are in :mod:`muslin.cli`): the
add-on's bake without the UI, for render farms and scripts.

Runs in any Python that has Blender's module (``pip install bpy==5.0.1``, Python 3.11). It
registers the add-on shipped in the muslin wheel (package ``muslin.blender``, the same code as the
extension), opens the file, bakes its Muslin cloth objects (or ``--objects``) against its Muslin
colliders over the scene's frame range (or ``--frames A:B``) with a progress bar, writes the caches
where the file's settings say, and saves the file with the Mesh Cache modifiers (unless
``--no-save``). The frame loop is :class:`muslin.scene_bake.SceneBake`, as in Blender.

Exit status: 0 baked, 1 the bake failed or the file cannot be baked (the message says why and
how to fix it), 2 bad arguments or no bpy, 130 interrupted (finished frames are kept:
``--resume`` continues).
"""

from __future__ import annotations

import argparse
import os
import sys

import bpy


def load_addon():
    """The add-on package, registered (once per process)."""
    import muslin.blender as addon

    if "muslin" not in bpy.types.Object.bl_rna.properties:
        addon.register()
    return addon


def run(args: argparse.Namespace) -> int:
    from muslin.progress import ProgressBar

    path = os.path.abspath(args.blend)
    if not os.path.isfile(path):
        print(f"muslin bake: no such file: {path}", file=sys.stderr)
        return 2
    load_addon()
    from muslin.blender import baking

    bpy.ops.wm.open_mainfile(filepath=path)
    start, end = args.frames if args.frames else (None, None)
    try:
        job = baking.prepare_bake(bpy.context, args.objects, resume=args.resume, frame_start=start,
                                  frame_end=end, include_active=False)
    except baking.UserError as exc:
        print(f"muslin bake: {exc}", file=sys.stderr)
        return 1
    bake = job.bake
    first = bake.resume_frame() if args.resume else bake.frame_start
    print(f"muslin bake: {', '.join(o.name for o in job.cloth_objects)} against "
          f"{len(job.collider_objects)} colliders, frames {first}-{bake.frame_end}", flush=True)
    status = 0
    bar = ProgressBar(total=bake.frame_end - first + 1, label="frames")
    try:
        baking.run_blocking(job, on_frame=lambda p: bar.update(p.frame - first + 1))
        bar.finish()
    except baking.UserError as exc:
        bar.finish("failed")
        print(f"muslin bake: {exc}", file=sys.stderr)
        status = 1
    except KeyboardInterrupt:
        bar.finish("interrupted")
        print(f"muslin bake: interrupted; frames {bake.frame_start}-{job.last_frame} are kept "
              "(run again with --resume to continue)", file=sys.stderr)
        status = 130
    if job.last_frame is not None:
        print(f"muslin bake: {job.summary}")
        if not args.no_save:
            bpy.ops.wm.save_mainfile()
            print(f"muslin bake: saved {path}")
    return status
