"""The paper's dress scene baked through the Blender add-on's background path, timed.

    python benchmarks/blender_dress_bake.py [--frames 100] [--threads N] [--resolution-scale 1.0]
                                            [--substeps 10] [--out DIR]

Builds the scene in Blender (the bpy module): the dress (muslin.scenes.dress, ~4,500 vertices) as
a Muslin cloth object and the mannequin (muslin.scenes.mannequin, ~27,000 vertices) as a Muslin
collider (thickness 5 mm, friction 0.5, as examples/03_dress_drape.py), then runs the add-on's
Bake operator in background mode: the same blocking loop `blender -b` and `muslin bake` use
(reading the evaluated scene every frame, one PC2, a checkpoint per frame). Prints seconds in
total, per frame, and the engine's share.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=100)
    parser.add_argument("--threads", type=int, default=os.cpu_count() or 1)
    parser.add_argument("--resolution-scale", type=float, default=1.0)
    parser.add_argument("--substeps", type=int, default=10)
    parser.add_argument("--out", type=Path, default=None, help="folder for the .blend and cache (default: temp)")
    args = parser.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="muslin-dress-bake-"))
    out.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault("BLENDER_USER_RESOURCES", str(out / "blender-user"))

    import bpy
    import numpy as np

    from muslin.blender.cli import load_addon
    from muslin.scenes import dress, mannequin

    load_addon()
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, args.frames
    scene.render.fps, scene.render.fps_base = 24, 1.0

    body = mannequin(max(300, int(27000 * args.resolution_scale)))
    garment = dress(body, max(100, int(4500 * args.resolution_scale)))
    objects = {}
    for name, data in (("Mannequin", body), ("Dress", garment)):
        mesh = bpy.data.meshes.new(name)
        mesh.from_pydata(np.asarray(data["vertices"]).tolist(), [], np.asarray(data["triangles"]).tolist())
        obj = bpy.data.objects.new(name, mesh)
        scene.collection.objects.link(obj)
        objects[name] = obj
    collider, cloth = objects["Mannequin"], objects["Dress"]
    collider.muslin.is_collider = True
    collider.muslin.collider_contact_distance_m, collider.muslin.collider_friction = 0.005, 0.5
    s = cloth.muslin
    s.enabled, s.material, s.self_collision = True, "cotton", True
    scene.muslin.substeps, scene.muslin.threads, scene.muslin.quality = args.substeps, args.threads, "STANDARD"
    bpy.ops.wm.save_as_mainfile(filepath=str(out / "dress.blend"))
    cloth = bpy.data.objects["Dress"]
    print(f"dress {len(garment['vertices'])} vertices on mannequin {len(body['vertices'])} vertices; "
          f"{args.frames} frames x {args.substeps} substeps, {args.threads} threads, load average "
          f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores", flush=True)

    t0 = time.perf_counter()
    with bpy.context.temp_override(active_object=cloth, object=cloth):
        result = bpy.ops.muslin.bake()
    seconds = time.perf_counter() - t0
    if result != {"FINISHED"}:
        print("bake failed", file=sys.stderr)
        return 1
    simulated = args.frames - 1  # the first frame is the start positions
    print(f"bake: {seconds:.1f} s total, {seconds / simulated:.2f} s per simulated frame "
          f"({simulated} frames), cache {bpy.path.abspath(cloth.muslin.baked_filepath)}; "
          f"load average after {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
