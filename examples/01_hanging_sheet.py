"""Drop a cotton sheet pinned at two corners and write its animation as a PC2 cache.

Run:  python examples/01_hanging_sheet.py [OUT_DIR]
Open OUT_DIR/rest.obj in Blender, add a Mesh Cache modifier (format PC2) pointing at
OUT_DIR/sheet.pc2, and play the timeline.
"""
import sys
from pathlib import Path

import muslin
from muslin.cache import PC2Writer
from muslin.obj_io import write_obj
from muslin.scenes import grid_sheet

out = Path(sys.argv[1] if len(sys.argv) > 1 else "hanging_sheet_out")
out.mkdir(parents=True, exist_ok=True)

# A 0.8 m x 0.8 m horizontal sheet at 1 m height, 33 x 33 vertices, pinned at the corners of one edge.
vertices, triangles = grid_sheet(0.8, 0.8, 33, 33, origin=(0.0, 0.0, 1.0), plane="xy")
pinned = [0, 32]
cloth = muslin.Cloth(vertices, triangles, material="cotton", pinned=pinned, name="sheet")
sim = muslin.Simulator(cloth, threads=2)  # 24 frames per second, 5 substeps (quality="default")

write_obj(out / "rest.obj", vertices, triangles)
with PC2Writer(out / "sheet.pc2", num_points=len(vertices), start_frame=1, sample_rate=1) as cache:
    cache.write_frame(sim.positions())
    for frame in range(2, 25):
        sim.advance_frame()
        cache.write_frame(sim.positions())

stats = sim.stats()
print(f"{sim.step_count} steps, {stats['total_seconds']:.2f} s, "
      f"{stats['total_cg_iterations'] / sim.step_count:.0f} CG iterations per step")
print(f"lowest point after {sim.time:.2f} s: z = {sim.positions()[:, 2].min():.3f} m; cache in {out}")
