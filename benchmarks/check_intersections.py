"""Count intersecting triangle pairs at every frame of a baked cache, with the exact checker.

    python benchmarks/check_intersections.py OUT_DIR [--cloth NAME] [--every K]

OUT_DIR is what examples/03_dress_drape.py or examples/04_ribbon_planes.py wrote: one PC2 cache,
rest.obj (the cloth in the cache's vertex order) and one OBJ per collider. For every frame (or every
K-th) it counts cloth-cloth pairs (sharing no vertex) and cloth-collider pairs that properly cross,
by `muslin.intersections.count_intersections` (engine-independent, exact signs), and prints the
per-frame counts that are not zero plus the totals. Exit status 1 if any frame has a crossing.
"""
import argparse
import sys
import time
from pathlib import Path

import numpy as np

from muslin.cache import read_pc2
from muslin.intersections import count_intersections
from muslin.obj_io import read_obj

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("out", type=Path)
parser.add_argument("--every", type=int, default=1, help="check every K-th frame (default: all)")
args = parser.parse_args()

caches = sorted(args.out.glob("*.pc2"))
if len(caches) != 1:
    sys.exit(f"expected one .pc2 in {args.out}, found {[c.name for c in caches]}")
_, F = read_obj(args.out / "rest.obj")
colliders = [(*read_obj(p), p.stem) for p in sorted(args.out.glob("*.obj")) if p.stem not in ("rest", "final")]
frames, _ = read_pc2(caches[0])
start = time.perf_counter()
worst = {"self": 0, "colliders": 0}
bad_frames = 0
for k in range(0, len(frames), args.every):
    counts = count_intersections(frames[k], F, colliders)
    if counts["self"] or counts["colliders"]:
        bad_frames += 1
        print(f"frame {k}: self {counts['self']}, colliders {counts['per_collider']}")
    for key in worst:
        worst[key] = max(worst[key], counts[key])
checked = len(range(0, len(frames), args.every))
print(f"{caches[0].name}: {checked} of {len(frames)} frames checked ({len(frames[0])} cloth vertices, colliders "
      f"{[c[2] for c in colliders]}), {bad_frames} with crossings; most per frame: cloth-cloth {worst['self']}, "
      f"cloth-collider {worst['colliders']}; {time.perf_counter() - start:.1f} s")
sys.exit(1 if bad_frames else 0)
