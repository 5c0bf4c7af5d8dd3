"""The paper's test scene 1 (sec. 6.1): a ~4,500-vertex dress drapes on a ~27,000-vertex body for 1 s.

Run:  python examples/03_dress_drape.py [OUT_DIR] [--frames N] [--resolution-scale F] [--threads T]
Writes OUT_DIR/dress.pc2 (one sample per frame, 24 fps), OUT_DIR/rest.obj (the dress, in the
cache's vertex order) and OUT_DIR/mannequin.obj (the collider). In Blender: import both OBJs, add
a Mesh Cache modifier (format PC2) to rest.obj pointing at dress.pc2, play the timeline.
MUSLIN_EXAMPLE_QUICK=1 (set by the test suite) runs a tiny, fast version: 0.1 x the vertices,
12 frames. The dress collides with the body and with itself (self-collision is on by default).
"""
import argparse
import os
import time
from pathlib import Path

import muslin
from muslin.cache import PC2Writer
from muslin.obj_io import write_obj
from muslin.report import phase_summary
from muslin.scenes import dress, mannequin

quick = os.environ.get("MUSLIN_EXAMPLE_QUICK", "") not in ("", "0")
parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("out", nargs="?", default="dress_drape_out", type=Path)
parser.add_argument("--frames", type=int, default=12 if quick else 24, help="frames at 24 fps (24 = 1 s)")
parser.add_argument("--resolution-scale", type=float, default=0.1 if quick else 1.0,
                    help="scales the vertex counts of body and dress")
parser.add_argument("--threads", type=int, default=os.cpu_count() or 1)
args = parser.parse_args()
args.out.mkdir(parents=True, exist_ok=True)

setup = time.perf_counter()
body = mannequin(max(300, int(27000 * args.resolution_scale)))
garment = dress(body, max(100, int(4500 * args.resolution_scale)))
cloth = muslin.Cloth(garment["vertices"], garment["triangles"], material="cotton",
                     pinned=garment["pinned"], name="dress")
collider = muslin.Collider(body["vertices"], body["triangles"], contact_distance_m=0.005, friction=0.5, name="mannequin")
sim = muslin.Simulator(cloth, colliders=[collider], threads=args.threads)
setup = time.perf_counter() - setup
print(f"dress {len(garment['vertices'])} vertices on mannequin {len(body['vertices'])} vertices; "
      f"{args.frames} frames x {sim.substeps} substeps, {args.threads} threads")

write_obj(args.out / "rest.obj", garment["vertices"], garment["triangles"])
write_obj(args.out / "mannequin.obj", body["vertices"], body["triangles"])
bake = time.perf_counter()
with PC2Writer(args.out / "dress.pc2", num_points=len(garment["vertices"]), start_frame=1, sample_rate=1) as cache:
    cache.write_frame(sim.positions())
    for frame in range(args.frames):
        sim.advance_frame()
        cache.write_frame(sim.positions())
bake = time.perf_counter() - bake

print(phase_summary(sim, setup, bake, args.frames))
p = sim.positions()
print(f"after {sim.time:.2f} s: dress z from {p[:, 2].min():.3f} to {p[:, 2].max():.3f} m "
      f"(rest {garment['vertices'][:, 2].min():.3f} to {garment['vertices'][:, 2].max():.3f}); files in {args.out}")
