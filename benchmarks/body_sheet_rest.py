"""A garment-sized sheet dropped on the mannequin: does it come to rest?  (Nearly: after 5 s with
self-collision the median vertex moves at 1.3 mm/s and 669 of 6,561 above 1 cm/s, the fastest at 0.16 m/s
in a fold on the head; 1.5 m/s before the cloth-cloth contact springs; docs/benchmarks.md, "Cloth-cloth
contact springs in the step".)

Run:  python benchmarks/body_sheet_rest.py [SUBSTEPS] [SECONDS] [--no-self-collision]
`scenes.sheet_over_mannequin()`: an 81 x 81 cotton sheet (0.8 m, 1 cm cells) 5 cm above the
27,000-vertex mannequin, collider contact distance 5 mm, friction 0.5, 1 thread.  Prints every
half second the largest vertex speed over that frame's substeps (and where: row, column, height),
the 99th percentile and median, and how many vertices move faster than 1 cm/s.
"""
import sys

import numpy as np

import muslin
from muslin import scenes

args = [a for a in sys.argv[1:] if not a.startswith("--")]
substeps = int(args[0]) if args else 5
seconds = float(args[1]) if len(args) > 1 else 4.0
self_collision = "--no-self-collision" not in sys.argv

n = 81
scene = scenes.sheet_over_mannequin(n)
V, T, body = scene["vertices"], scene["triangles"], scene["colliders"][0]
collider = muslin.Collider(body["vertices"], body["triangles"], contact_distance_m=0.005, friction=body["friction"])
sim = muslin.Simulator(muslin.Cloth(V, T, material="cotton"), colliders=[collider], threads=1,
                       substeps=substeps, dt=1 / (24 * substeps), self_collision=self_collision)
frames = int(round(seconds * 24))
for frame in range(frames):
    speed = np.zeros(len(V))
    for _ in range(sim.substeps):
        sim.step()
        speed = np.maximum(speed, np.linalg.norm(sim.velocities(), axis=1))
    if frame % 12 == 11 or frame == frames - 1:
        i = int(speed.argmax())
        print(f"t {(frame + 1) / 24:.2f} s: max {speed.max():.3f} m/s at row {i // n}, column {i % n} "
              f"(z {sim.positions()[i, 2]:.3f} m), 99th percentile {np.percentile(speed, 99):.4f}, "
              f"median {np.median(speed):.4f} m/s, {int((speed > 0.01).sum())} vertices above 1 cm/s", flush=True)
