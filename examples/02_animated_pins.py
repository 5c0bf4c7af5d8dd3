"""Wave a silk scarf by its two pinned corners (animated pin targets).

Run:  python examples/02_animated_pins.py [OUT_DIR]
"""
import sys
from pathlib import Path

import numpy as np

import muslin
from muslin.cache import PC2Writer
from muslin.obj_io import write_obj
from muslin.scenes import grid_sheet

out = Path(sys.argv[1] if len(sys.argv) > 1 else "animated_pins_out")
out.mkdir(parents=True, exist_ok=True)

vertices, triangles = grid_sheet(0.3, 1.0, 9, 28, origin=(0.0, 0.0, 1.5), plane="xz")
top = np.flatnonzero(np.isclose(vertices[:, 2], vertices[:, 2].max()))
corners = np.array([top[0], top[-1]])
sim = muslin.Simulator(muslin.Cloth(vertices, triangles, "silk", pinned=corners))

write_obj(out / "rest.obj", vertices, triangles)
with PC2Writer(out / "scarf.pc2", num_points=len(vertices)) as cache:
    cache.write_frame(sim.positions())
    for frame in range(1, 48):
        t = frame * sim.frame_duration
        offset = np.array([0.0, 0.25 * np.sin(2 * np.pi * t), 0.05 * np.sin(4 * np.pi * t)])
        sim.advance_frame(pin_targets=vertices[corners] + offset)  # pinned corners at the end of the frame
        cache.write_frame(sim.positions())

print(f"pins at {sim.positions()[corners].round(3).tolist()}; cache in {out}")
