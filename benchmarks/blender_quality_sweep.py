"""Pick `muslin.bench.blender.BLENDER_QUALITY`: Blender's cloth (self-collision on) at a few quality
settings on the paper's two scenes, with the intersecting triangle pairs at the last frame counted by
`muslin.intersections` (the benchmark's checker) and the time per frame.

Run:  python benchmarks/blender_quality_sweep.py [--frames-dress 24] [--frames-ribbon 72] [--json PATH]
          [--configs NAME ...]

The ribbon runs 72 frames (3 s) by default: by then it has slid off both planes and piled up on the
floor, where self-intersections appear. The chosen configuration is the one with no intersecting pairs on either
scene, preferring fewer steps and smaller distances among those.

The results that chose it are in docs/benchmarks.md.
"""
import argparse
import json
from pathlib import Path

from muslin.bench.blender import use_temporary_blender_profile
from muslin.bench.common import make_logger

use_temporary_blender_profile()
from muslin.blender import bench  # noqa: E402  (imports bpy, after the profile is set)

CANDIDATES = {
    "defaults": {"use_self_collision": True},
    "q5_d5mm": {"use_self_collision": True, "distance_min": 0.005, "self_distance_min": 0.005},
    "q10_c4_d5mm": {"use_self_collision": True, "quality": 10, "collision_quality": 4,
                    "distance_min": 0.005, "self_distance_min": 0.005},
    "q10_c4_d2.5mm": {"use_self_collision": True, "quality": 10, "collision_quality": 4,
                      "distance_min": 0.0025, "self_distance_min": 0.0025},
    "q20_c8_d2.5mm": {"use_self_collision": True, "quality": 20, "collision_quality": 8,
                      "distance_min": 0.0025, "self_distance_min": 0.0025},
    "q5_d2.5mm": {"use_self_collision": True, "distance_min": 0.0025, "self_distance_min": 0.0025},
    "q10_c4_d1mm": {"use_self_collision": True, "quality": 10, "collision_quality": 4,
                    "distance_min": 0.001, "self_distance_min": 0.001},
}

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--frames-dress", type=int, default=24)
parser.add_argument("--frames-ribbon", type=int, default=72)
parser.add_argument("--scenes", nargs="+", default=["dress", "ribbon"])
parser.add_argument("--scale", type=float, default=1.0)
parser.add_argument("--json", type=Path, default=None)
parser.add_argument("--configs", nargs="+", choices=list(CANDIDATES), default=list(CANDIDATES))
args = parser.parse_args()

log = make_logger("blender-sweep")
out = {}
for key in args.scenes:
    frames = args.frames_dress if key == "dress" else args.frames_ribbon
    r = bench.measure([key], frames=frames, scale=args.scale, configs={k: CANDIDATES[k] for k in args.configs}, muslin=False, log=log)
    out[key] = r["scenes"][key]
    print(f"== {key}: {frames} frames, load {r['meta']['load_average_start']} -> {r['meta']['load_average_end']}")
    print(f"  {'config':<16} {'s/frame':>8} {'self':>6} {'collider':>9} {'stretch':>8}")
    for name, row in out[key]["runs"].items():
        print(f"  {name:<16} {row['sec_per_frame']:8.3f} {row['self_intersections']:>6} "
              f"{row['collider_intersections']:>9} {row['max_edge_stretch']:7.1%}", flush=True)
if args.json:
    args.json.write_text(json.dumps(out, indent=2) + "\n")
