"""A skirt sewn from two flat panels (issue 15): front and back placed around the mannequin's hips,
pulled together at the side seams, welded into one mesh, hanging from a waistband pin group.

Run:  python examples/05_sewn_skirt.py [OUT_DIR] [--frames N] [--spacing M] [--threads T]
Writes OUT_DIR/skirt.pc2 (one sample per frame, 24 fps, in the panels' own vertex order: the two
vertices of a welded seam pair write the same position), OUT_DIR/rest.obj (the two panels where
they start, in the cache's vertex order) and OUT_DIR/mannequin.obj (the collider). In Blender:
import both OBJs, add a Mesh Cache modifier (format PC2) to rest.obj pointing at skirt.pc2.
MUSLIN_EXAMPLE_QUICK=1 (set by the test suite) runs a coarse, short version (4 cm spacing, 12 frames).
"""
import argparse
import os
import time
from pathlib import Path

import numpy as np

import muslin
from muslin.cache import PC2Writer
from muslin.obj_io import write_obj
from muslin.scenes import mannequin, skirt_panels

quick = os.environ.get("MUSLIN_EXAMPLE_QUICK", "") not in ("", "0")
parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("out", nargs="?", default="sewn_skirt_out", type=Path)
parser.add_argument("--frames", type=int, default=12 if quick else 48, help="frames at 24 fps (24 = 1 s)")
parser.add_argument("--spacing", type=float, default=0.04 if quick else 0.015, help="panel grid spacing, metres")
parser.add_argument("--threads", type=int, default=os.cpu_count() or 1)
args = parser.parse_args()
args.out.mkdir(parents=True, exist_ok=True)

setup = time.perf_counter()
body = mannequin(3000 if quick else 20000)
panels = skirt_panels(spacing_m=args.spacing, gap_m=0.12)
cloth = muslin.Cloth(panels["vertices"], panels["triangles"], material="cotton", pinned=panels["pinned"],
                     rest_vertices=panels["rest_vertices"], seams=panels["seams"], name="skirt")
collider = muslin.Collider(body["vertices"], body["triangles"], contact_distance_m=0.005, friction=0.5, name="mannequin")
sim = muslin.Simulator(cloth, colliders=[collider], threads=args.threads)
setup = time.perf_counter() - setup
print(f"skirt {len(panels['vertices'])} vertices in 2 panels, 2 seams of {len(panels['seams'][0][0])} pairs; "
      f"mannequin {len(body['vertices'])} vertices; {args.frames} frames x {sim.substeps} substeps, {args.threads} threads")

write_obj(args.out / "rest.obj", panels["vertices"], panels["triangles"])
write_obj(args.out / "mannequin.obj", body["vertices"], body["triangles"])
bake = time.perf_counter()
with PC2Writer(args.out / "skirt.pc2", num_points=len(panels["vertices"]), start_frame=1, sample_rate=1) as cache:
    cache.write_frame(sim.positions())
    for frame in range(args.frames):
        # The waistband is held where it lies once sewn, so the pins never hold the seams open.
        sim.advance_frame(pin_targets=panels["waistband_targets"])
        cache.write_frame(sim.positions())
bake = time.perf_counter() - bake

p = np.asarray(sim.positions())
print(f"seams welded at frames {sim.seam_weld_frames[0]}; largest pair gap now {max(sim.seam_gaps()):.4f} m")
print(f"{bake / max(args.frames, 1):.3f} s/frame (setup {setup:.2f} s); skirt z from {p[:, 2].min():.3f} to "
      f"{p[:, 2].max():.3f} m; files in {args.out}")
