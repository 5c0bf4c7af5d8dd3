"""SSOR against AMG on one scene, in lockstep (alternating order), 1 thread.

    python benchmarks/amg_vs_ssor.py SCENE SUBSTEPS FRAMES     SCENE: dress | ribbon | sheet | sheetN

Prints s/frame, solve + preconditioner set-up s/frame and CG iterations per step for each.
"""
import time, sys, numpy as np, muslin
from muslin import scenes
scene = sys.argv[1]; S = int(sys.argv[2]); frames = int(sys.argv[3])
def build(pc):
    if scene == "dress":
        body = scenes.mannequin(); g = scenes.dress(body)
        return muslin.Simulator(muslin.Cloth(g["vertices"], g["triangles"], "cotton", pinned=g["pinned"]),
            colliders=[muslin.Collider(body["vertices"], body["triangles"], contact_distance_m=0.005, friction=0.5)],
            dt=1/(24*S), substeps=S, threads=1, preconditioner=pc)
    if scene == "ribbon":
        sc = scenes.ribbon_planes()
        return muslin.Simulator(muslin.Cloth(sc["vertices"], sc["triangles"], "cotton"),
            colliders=[muslin.Collider(c["vertices"], c["triangles"], contact_distance_m=0.005, friction=c["friction"]) for c in sc["colliders"]],
            dt=1/(24*S), substeps=S, threads=1, preconditioner=pc)
    sc = scenes.pinned_sheet() if scene == "sheet" else scenes.pinned_sheet(int(scene[5:]))
    return muslin.Simulator(muslin.Cloth(sc["vertices"], sc["triangles"], "cotton", pinned=sc["pinned"]), dt=1/(24*S), substeps=S, threads=1, preconditioner=pc)
pcs = ("ssor", "amg"); sims = {pc: build(pc) for pc in pcs}; wall = dict.fromkeys(pcs, 0.0)
for f in range(frames):
    for pc in (pcs if f % 2 == 0 else pcs[::-1]):
        t0 = time.perf_counter(); sims[pc].advance_frame(); wall[pc] += time.perf_counter() - t0
for pc in pcs:
    st = sims[pc].stats()
    print(f"{scene} S={S} {pc:5s} frame {wall[pc]/frames:.3f}s  solve+setup {(st['total_solve']+st['total_pc_setup'])/frames:.3f}s  it/step {st['total_cg_iterations']/st['total_steps']:.0f}")
