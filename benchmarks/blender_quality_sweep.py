"""Pick `muslin.bench_blender.BLENDER_QUALITY`: Blender's cloth (self-collision on) at a few quality
settings on the paper's two scenes, with the intersecting triangle pairs at the last frame counted by
`muslin.intersections` (the benchmark's checker) and the time per frame.

Run:  python benchmarks/blender_quality_sweep.py [--frames-dress 24] [--frames-ribbon 72] [--json PATH]

The ribbon runs 72 frames (3 s) by default: by then it has slid off both planes and piled up on the
floor, where self-intersections appear. The chosen configuration is the cheapest with the smallest
distances whose counts are zero (or lowest) on both scenes; the measured table is in the commit that
sets BLENDER_QUALITY and in docs of the benchmark.
"""
import argparse
import json
from pathlib import Path

from muslin import bench_blender

CANDIDATES = {
    "defaults": {"use_self_collision": True},
    "q5_d5mm": {"use_self_collision": True, "distance_min": 0.005, "self_distance_min": 0.005},
    "q10_c4_d5mm": {"use_self_collision": True, "quality": 10, "collision_quality": 4,
                    "distance_min": 0.005, "self_distance_min": 0.005},
    "q10_c4_d2.5mm": {"use_self_collision": True, "quality": 10, "collision_quality": 4,
                      "distance_min": 0.0025, "self_distance_min": 0.0025},
    "q20_c8_d2.5mm": {"use_self_collision": True, "quality": 20, "collision_quality": 8,
                      "distance_min": 0.0025, "self_distance_min": 0.0025},
}

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--frames-dress", type=int, default=24)
parser.add_argument("--frames-ribbon", type=int, default=72)
parser.add_argument("--scenes", nargs="+", default=["dress", "ribbon"])
parser.add_argument("--scale", type=float, default=1.0)
parser.add_argument("--json", type=Path, default=None)
args = parser.parse_args()

log = bench_blender.make_logger("blender-sweep")
out = {}
for key in args.scenes:
    frames = args.frames_dress if key == "dress" else args.frames_ribbon
    r = bench_blender.measure([key], frames=frames, scale=args.scale, configs=CANDIDATES, muslin=False, log=log)
    out[key] = r["scenes"][key]
    print(f"== {key}: {frames} frames, load {r['meta']['load_average_start']} -> {r['meta']['load_average_end']}")
    print(f"  {'config':<16} {'s/frame':>8} {'self':>6} {'collider':>9} {'stretch':>8}")
    for name, row in out[key]["runs"].items():
        print(f"  {name:<16} {row['sec_per_frame']:8.3f} {row['self_intersections']:>6} "
              f"{row['collider_intersections']:>9} {row['max_edge_stretch']:7.1%}", flush=True)
if args.json:
    args.json.write_text(json.dumps(out, indent=2) + "\n")
