"""The solver defaults before this round (10 substeps of 1/240 s, SSOR, no strain limit) against the
current defaults, in lockstep (alternating order).

    python benchmarks/old_vs_new_defaults.py SCENE FRAMES THREADS     SCENE: dress | ribbon | sheet
"""
import time, sys, numpy as np, muslin
from muslin import scenes
scene = sys.argv[1]; frames = int(sys.argv[2]); threads = int(sys.argv[3])
OLD = dict(dt=1/240, substeps=10, preconditioner="ssor", strain_limit=0.0, cg_tolerance=1e-5)
NEW = {}
def build(kw):
    if scene == "dress":
        body = scenes.mannequin(); g = scenes.dress(body)
        return muslin.Simulator(muslin.Cloth(g["vertices"], g["triangles"], "cotton", pinned=g["pinned"]),
            colliders=[muslin.Collider(body["vertices"], body["triangles"], contact_distance_m=0.005, friction=0.5)], threads=threads, **kw)
    if scene == "ribbon":
        sc = scenes.ribbon_planes()
        return muslin.Simulator(muslin.Cloth(sc["vertices"], sc["triangles"], "cotton"),
            colliders=[muslin.Collider(c["vertices"], c["triangles"], contact_distance_m=0.005, friction=c["friction"]) for c in sc["colliders"]], threads=threads, **kw)
    sc = scenes.pinned_sheet()
    return muslin.Simulator(muslin.Cloth(sc["vertices"], sc["triangles"], "cotton", pinned=sc["pinned"]), threads=threads, **kw)
sims = {"old (S=10, SSOR)": build(OLD), "new (S=5, AMG, strain limit)": build(NEW)}
wall = dict.fromkeys(sims, 0.0)
for f in range(frames):
    for k in (list(sims) if f % 2 == 0 else list(sims)[::-1]):
        t0 = time.perf_counter(); sims[k].advance_frame(); wall[k] += time.perf_counter() - t0
for k, s in sims.items():
    st = s.stats()
    print(f"{scene} {threads}t {k:30s} {wall[k]/frames:.3f} s/frame  solve+setup {(st['total_solve']+st['total_pc_setup'])/frames:.3f}  coll {st['total_coll_handling']/frames:.3f}  it/step {st['total_cg_iterations']/st['total_steps']:.0f}")
