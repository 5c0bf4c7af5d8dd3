"""Fresh AMG hierarchies, per variant, of the demo, dress and ribbon systems after FRAMES frames (1 thread,
float32, CG from zero to 1e-5): fine-level blocks, iterations, ms per V-cycle, iterations x ms.

Run:  python benchmarks/amg_scenes_fresh.py FRAMES NAME:kwargs ...   e.g.  old:filter_threshold=0.02 new:
"""
import sys, time
import numpy as np
import muslin
from muslin import scenes, _engine

def build(which):
    if which == "demo":
        s = scenes.pinned_sheet()
        return muslin.Simulator(muslin.Cloth(s["vertices"], s["triangles"], material="cotton", pinned=s["pinned"]))
    if which == "dress":
        body = scenes.mannequin(); g = scenes.dress(body)
        cloth = muslin.Cloth(g["vertices"], g["triangles"], material="cotton", pinned=g["pinned"])
        return muslin.Simulator(cloth, colliders=[muslin.Collider(body["vertices"], body["triangles"], contact_distance_m=0.005, friction=0.5)])
    sc = scenes.ribbon_planes()
    colliders = [muslin.Collider(c["vertices"], c["triangles"], contact_distance_m=0.005, friction=c["friction"]) for c in sc["colliders"]]
    return muslin.Simulator(muslin.Cloth(sc["vertices"], sc["triangles"], material="cotton"), colliders=colliders)

frames = int(sys.argv[1])
variants = [v.split(":") for v in sys.argv[2:]]
for which in ("demo", "dress", "ribbon"):
    sim = build(which)
    for _ in range(frames): sim.advance_frame()
    A, b, free = sim._engine.system()
    x = sim.positions().copy()
    for name, kw in variants:
        kwargs = eval(f"dict({kw})")
        M = _engine.AmgPreconditioner(A, list(free), x, single_precision=True, **kwargs)
        _, it, res, conv = M.solve(b, np.zeros_like(b), tolerance=1e-5, max_iterations=500)
        M.apply(b); t = time.perf_counter()
        for _ in range(20): M.apply(b)
        ms = (time.perf_counter() - t) / 20 * 1e3
        print(f"| {which} | {name} | {M.level_blocks(0)} | {it}{'' if conv else '!'} | {ms:.2f} | {it * ms:.1f} |", flush=True)
