"""The paper's test scene 2 (sec. 6.1): a 0.05 m x 2.00 m ribbon falls onto two inclined planes and the floor.

Run:  python examples/04_ribbon_planes.py [OUT_DIR] [--frames N] [--resolution-scale F] [--threads T]
Writes OUT_DIR/ribbon.pc2 (one sample per frame, 24 fps; 132 frames = 5.5 s), OUT_DIR/rest.obj
(the ribbon, in the cache's vertex order) and one OBJ per collider (plane_1.obj, plane_2.obj,
floor.obj). MUSLIN_EXAMPLE_QUICK=1 (set by the test suite) runs a coarse ribbon for 24 frames.
The ribbon collides with itself where it piles up (self-collision is on by default).
"""
import argparse
import os
import time
from pathlib import Path

import muslin
from muslin.cache import PC2Writer
from muslin.obj_io import write_obj
from muslin.report import phase_summary
from muslin.scenes import ribbon_planes

quick = os.environ.get("MUSLIN_EXAMPLE_QUICK", "") not in ("", "0")
parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("out", nargs="?", default="ribbon_planes_out", type=Path)
parser.add_argument("--frames", type=int, default=24 if quick else 132, help="frames at 24 fps (132 = 5.5 s)")
parser.add_argument("--resolution-scale", type=float, default=0.25 if quick else 1.0,
                    help="scales the vertices along each side of the ribbon")
parser.add_argument("--threads", type=int, default=os.cpu_count() or 1)
args = parser.parse_args()
args.out.mkdir(parents=True, exist_ok=True)

setup = time.perf_counter()
scene = ribbon_planes(nx=max(3, round(11 * args.resolution_scale)), ny=max(10, round(377 * args.resolution_scale)))
cloth = muslin.Cloth(scene["vertices"], scene["triangles"], material="cotton", name="ribbon")
colliders = [muslin.Collider(c["vertices"], c["triangles"], contact_distance_m=0.005, friction=c["friction"], name=c["name"])
             for c in scene["colliders"]]
sim = muslin.Simulator(cloth, colliders=colliders, threads=args.threads)
setup = time.perf_counter() - setup
print(f"ribbon {len(scene['vertices'])} vertices, colliders {[c['name'] for c in scene['colliders']]}; "
      f"{args.frames} frames x {sim.substeps} substeps, {args.threads} threads")

write_obj(args.out / "rest.obj", scene["vertices"], scene["triangles"])
for c in scene["colliders"]:
    write_obj(args.out / f"{c['name']}.obj", c["vertices"], c["triangles"])
bake = time.perf_counter()
contacts = []
with PC2Writer(args.out / "ribbon.pc2", num_points=len(scene["vertices"]), start_frame=1, sample_rate=1) as cache:
    cache.write_frame(sim.positions())
    for frame in range(args.frames):
        before = sim.stats()
        sim.advance_frame()
        after = sim.stats()
        contacts.append((after["total_contacts"] - before["total_contacts"]) / sim.substeps)
        cache.write_frame(sim.positions())
bake = time.perf_counter() - bake

print(phase_summary(sim, setup, bake, args.frames))
every = max(1, len(contacts) // 12)
print("contacts per step by second: " + ", ".join(f"{k / 24:.1f}s:{contacts[k]:.0f}" for k in range(0, len(contacts), every)))
p = sim.positions()
print(f"after {sim.time:.2f} s: ribbon z from {p[:, 2].min():.3f} to {p[:, 2].max():.3f} m, "
      f"y from {p[:, 1].min():.3f} to {p[:, 1].max():.3f} m; files in {args.out}")
