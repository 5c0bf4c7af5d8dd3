"""Per-stage milliseconds per step of a built-in scene at the simulator's defaults, and the
collision share: what the collision tables of docs/benchmarks.md are measured with.

Run:  python benchmarks/scene_stages.py SCENE FRAMES THREADS      SCENE: dress, ribbon, body, demo
Compare two builds by running this alternately with each one's Python; the work counts (BV, leaf
and exact tests per step) hold still on a loaded machine where the times do not.
"""
import sys
import time

import muslin
from muslin import scenes


def build(which, threads):
    if which == "dress":
        body = scenes.mannequin()
        garment = scenes.dress(body)
        cloth = muslin.Cloth(garment["vertices"], garment["triangles"], material="cotton", pinned=garment["pinned"])
        colliders = [muslin.Collider(body["vertices"], body["triangles"], contact_distance_m=0.005, friction=0.5)]
    elif which in ("ribbon", "body"):
        scene = scenes.ribbon_planes() if which == "ribbon" else scenes.sheet_over_mannequin(resolution=81)
        cloth = muslin.Cloth(scene["vertices"], scene["triangles"], material="cotton")
        colliders = [muslin.Collider(c["vertices"], c["triangles"], contact_distance_m=0.005,
                                     friction=c.get("friction", 0.5)) for c in scene["colliders"]]
    elif which == "demo":
        sheet = scenes.pinned_sheet()
        cloth = muslin.Cloth(sheet["vertices"], sheet["triangles"], material="cotton", pinned=sheet["pinned"])
        colliders = []
    else:
        raise SystemExit(f"unknown scene {which!r}: use dress, ribbon, body or demo")
    return muslin.Simulator(cloth, colliders=colliders, threads=threads)


def main():
    which, frames, threads = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
    sim = build(which, threads)
    start = time.perf_counter()
    for _ in range(frames):
        sim.advance_frame()
    wall = time.perf_counter() - start
    s = sim.stats()
    steps = s["total_steps"]
    ms = {k[6:]: 1e3 * v / steps for k, v in s.items() if k.startswith("total_") and isinstance(v, float)}
    counts = {k[6:]: v / steps for k, v in s.items() if k.startswith("total_") and isinstance(v, int)}
    print(f"{which} {frames} frames, {threads} threads: {wall / frames:.3f} s/frame, {ms['seconds']:.1f} ms/step, "
          f"CG {counts['cg_iterations']:.1f} it/step, collision share {ms['coll_handling'] / ms['seconds']:.0%}")
    print("  ms/step: " + ", ".join(f"{k} {v:.2f}" for k, v in ms.items() if v > 1e-4 * ms["seconds"]))
    print("  per step: " + ", ".join(f"{k} {counts[k]:,.0f}" for k in ("bv_tests", "leaf_tests", "exact_tests",
                                                                       "contacts", "self_contacts") if k in counts))


if __name__ == "__main__":
    main()
