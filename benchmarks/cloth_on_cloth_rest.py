"""A cloth resting on another cloth: does it come to rest?  (0.06 mm/s after 2 s at 5 substeps; 1.85 mm/s
while the repulsion pushed out what the springs held, 118 mm/s with the impulses alone,
`self_contact_stiffness=0`: docs/benchmarks.md, "Cloth-cloth contact springs in the step".)

Run:  python benchmarks/cloth_on_cloth_rest.py [SUBSTEPS] [SECONDS]
A 0.2 m cotton sheet (11 x 11, turned 30 degrees so no edge runs parallel to one below) laid 2.9 mm
above a pinned 0.4 m sheet (21 x 21), self-collision at defaults (3 mm), 24 frames/s.  Prints, every
half second, the largest vertex speed of the top sheet over that frame's substeps and the range of
its height above the bottom sheet.  At rest means below 1 mm/s (the issue's bar).
"""
import sys

import numpy as np

import muslin
from muslin.scenes import grid_sheet

substeps = int(sys.argv[1]) if len(sys.argv) > 1 else 5
seconds = float(sys.argv[2]) if len(sys.argv) > 2 else 2.0

bottom_v, bottom_f = grid_sheet(0.4, 0.4, 21, 21, origin=(-0.2, -0.2, 0.0), plane="xy")
top_v, top_f = grid_sheet(0.2, 0.2, 11, 11, origin=(-0.1, -0.1, 0.0029), plane="xy")
turn = np.radians(30.0)
spin = np.array([[np.cos(turn), -np.sin(turn), 0], [np.sin(turn), np.cos(turn), 0], [0, 0, 1]])
cloths = [muslin.Cloth(bottom_v, bottom_f, "cotton", name="bottom", pinned=np.arange(len(bottom_v))),
          # rest shape lifted away, so the layers are not rest-close neighbours of each other
          muslin.Cloth(top_v @ spin.T, top_f, "cotton", name="top", rest_vertices=top_v + [0, 0, 0.5])]
sim = muslin.Simulator(cloths, threads=1, substeps=substeps, dt=1 / (24 * substeps))
frames = int(round(seconds * 24))
for frame in range(frames):
    speed = 0.0
    for _ in range(sim.substeps):
        sim.step()
        speed = max(speed, float(np.linalg.norm(sim.velocities(1), axis=1).max()))
    if frame % 12 == 11 or frame == frames - 1:
        z = np.asarray(sim.positions(1))[:, 2] * 1e3
        print(f"{substeps} substeps, t = {(frame + 1) / 24:.2f} s: max speed {speed * 1e3:.2f} mm/s, "
              f"height above the bottom sheet {z.min():.2f}..{z.max():.2f} mm", flush=True)
