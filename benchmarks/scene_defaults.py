"""Seconds per frame and CG iterations per step of a built-in scene at the simulator's defaults.

Run:  python benchmarks/scene_defaults.py THREADS FRAMES {demo,dress,ribbon}
Compare two builds by running this alternately with each one's Python (docs/benchmarks.md). On a
loaded machine compare the CPU seconds of 1-thread runs: they hold still where wall times do not.
"""
import sys
import time

import muslin
from muslin import scenes

threads, frames, which = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
if which == "demo":
    s = scenes.pinned_sheet()
    sim = muslin.Simulator(muslin.Cloth(s["vertices"], s["triangles"], material="cotton", pinned=s["pinned"]),
                           threads=threads)
elif which == "dress":
    body = scenes.mannequin()
    g = scenes.dress(body)
    cloth = muslin.Cloth(g["vertices"], g["triangles"], material="cotton", pinned=g["pinned"])
    collider = muslin.Collider(body["vertices"], body["triangles"], contact_distance_m=0.005, friction=0.5)
    sim = muslin.Simulator(cloth, colliders=[collider], threads=threads)
elif which == "ribbon":
    sc = scenes.ribbon_planes()
    colliders = [muslin.Collider(c["vertices"], c["triangles"], contact_distance_m=0.005, friction=c["friction"])
                 for c in sc["colliders"]]
    sim = muslin.Simulator(muslin.Cloth(sc["vertices"], sc["triangles"], material="cotton"), colliders=colliders,
                           threads=threads)
else:
    sys.exit("scene must be demo, dress or ribbon")
start, start_cpu = time.perf_counter(), time.process_time()
for _ in range(frames):
    sim.advance_frame()
wall, cpu = time.perf_counter() - start, time.process_time() - start_cpu
stats = sim.stats()
steps = stats["total_steps"]
print(f"{which}: {threads} thread(s), dt {sim.dt:.5f} x {sim.substeps} substeps: {wall / frames:.3f} s/frame ({cpu / frames:.3f} CPU s/frame), "
      f"{stats['total_cg_iterations'] / steps:.1f} CG iterations/step, "
      f"{stats.get('total_amg_refreshes', 0) / steps:.2f} AMG refreshes/step")
for phase in ("forces", "assembly", "pc_setup", "pc_apply", "solve", "coll_handling", "step"):
    print(f"  {phase:14s} {stats['total_' + phase] / steps * 1e3:8.2f} ms/step")
