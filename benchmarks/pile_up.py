"""A ribbon piling up: intersecting pairs at every frame and the stretch of every step's final positions.

Run:  python benchmarks/pile_up.py {ribbon,slope} FRAMES [THREADS]
ribbon: the paper's ribbon scene (scenes.ribbon_planes, 4,147 vertices), piled on the floor from
about frame 50.  slope: scenes.ribbon_on_slope(), a 2 m ribbon (11 x 377) dropped end first onto a
40-degree plane above a floor, piled from about frame 28.  Prints the worst cloth-cloth and cloth-collider
intersecting pairs of any frame (`muslin.intersections.count_intersections`, exact), the largest
stats()["max_strain"] and the steps above 11% and 50%, and the seconds per frame of the steps alone.
docs/benchmarks.md, "Correction (session 10)": 45ad51b crossed itself on both (269 and 475 pairs);
now 0 at every frame.
"""
import sys
import time

import numpy as np

import muslin
from muslin import scenes
from muslin.intersections import count_intersections

which, frames = sys.argv[1], int(sys.argv[2])
threads = int(sys.argv[3]) if len(sys.argv) > 3 else 2
if which not in ("ribbon", "slope"):
    sys.exit("scene must be ribbon or slope")
sc = scenes.ribbon_planes() if which == "ribbon" else scenes.ribbon_on_slope()
V, T = sc["vertices"], sc["triangles"]
meshes = [(c["vertices"], c["triangles"], c["friction"]) for c in sc["colliders"]]
colliders = [muslin.Collider(v, t, contact_distance_m=0.005, friction=mu) for v, t, mu in meshes]
sim = muslin.Simulator(muslin.Cloth(V, T, material="cotton"), colliders=colliders, threads=threads)
worst = {"self": 0, "colliders": 0}
strain, seconds = [], 0.0
for _ in range(frames):
    for _ in range(sim.substeps):
        start = time.perf_counter()
        sim.step()
        seconds += time.perf_counter() - start
        strain.append(sim.stats()["max_strain"])
    found = count_intersections(np.asarray(sim.positions()), T, [(v, t) for v, t, _ in meshes])
    worst = {k: max(worst[k], found[k]) for k in worst}
strain = np.asarray(strain)
print(f"{which}, {frames} frames, {threads} thread(s): worst intersecting pairs per frame {worst['self']} self, "
      f"{worst['colliders']} collider; largest max_strain {strain.max():.3f}, steps above 11% {(strain > 0.11).sum()}, "
      f"above 50% {(strain > 0.5).sum()} of {len(strain)}; {seconds / frames:.3f} s/frame")
