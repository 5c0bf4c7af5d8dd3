"""Stretch of the final positions of every step, where the collision response (which runs after the
strain limit) can stretch the cloth again.

Run:  python benchmarks/strain_after_contact.py {demo,dress,ribbon} FRAMES [THREADS]
Prints, over all steps, the largest triangle area ratio (now / rest: shear keeps it near 1, stretch
does not), the largest edge strain (|e| / |e_rest| - 1; for the woven presets this includes the
diagonals' shear, which is not limited), how many steps leave a triangle above 1.3x its rest area,
the largest stats()["max_strain"] (the limited edge or yarn strain of each step's final
positions) and how many steps it leaves above 11% and 15% (the woven presets' limit is 10%).  2 threads, cotton (10% yarn limit):
  session 8, the limit only before the response: the ribbon over 30 frames reached an area ratio of
  6.5 and an edge strain of 225%, with 51 of 150 steps above 1.3x (the stat, then taken before the
  response, said 0.101); the demo sheet and the dress over 24 frames stayed at 1.04 / 1.12 and 10%.
  session 9, the limit again after the response: ribbon 1.21, yarn strain 0.101 at most, 0 steps
  above 1.3x; demo and dress unchanged.
"""
import sys

import numpy as np

import muslin
from muslin import scenes

which, frames = sys.argv[1], int(sys.argv[2])
threads = int(sys.argv[3]) if len(sys.argv) > 3 else 1
if which == "dress":
    body = scenes.mannequin()
    garment = scenes.dress(body)
    V, T = np.asarray(garment["vertices"]), np.asarray(garment["triangles"])
    collider = muslin.Collider(body["vertices"], body["triangles"], contact_distance_m=0.005, friction=0.5)
    sim = muslin.Simulator(muslin.Cloth(V, T, material="cotton", pinned=garment["pinned"]), colliders=[collider],
                           threads=threads)
elif which == "demo":
    sheet = scenes.pinned_sheet()
    V, T = np.asarray(sheet["vertices"]), np.asarray(sheet["triangles"])
    sim = muslin.Simulator(muslin.Cloth(V, T, material="cotton", pinned=sheet["pinned"]), threads=threads)
elif which == "ribbon":
    scene = scenes.ribbon_planes()
    V, T = np.asarray(scene["vertices"]), np.asarray(scene["triangles"])
    colliders = [muslin.Collider(c["vertices"], c["triangles"], contact_distance_m=0.005, friction=c["friction"])
                 for c in scene["colliders"]]
    sim = muslin.Simulator(muslin.Cloth(V, T, material="cotton"), colliders=colliders, threads=threads)
else:
    sys.exit("scene must be demo, dress or ribbon")


def areas(P):
    return 0.5 * np.linalg.norm(np.cross(P[T[:, 1]] - P[T[:, 0]], P[T[:, 2]] - P[T[:, 0]]), axis=1)


edges = np.unique(np.sort(np.vstack([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]]), axis=1), axis=0)
rest_length = np.linalg.norm(V[edges[:, 0]] - V[edges[:, 1]], axis=1)
rest_area = areas(V)
worst_area = worst_edge = worst_stat = 0.0
above_11 = above_15 = 0
stretched_steps = steps = 0
for _ in range(frames):
    for _ in range(sim.substeps):
        sim.step()
        X = sim.positions()
        steps += 1
        area_ratio = (areas(X) / rest_area).max()
        edge_strain = (np.linalg.norm(X[edges[:, 0]] - X[edges[:, 1]], axis=1) / rest_length).max() - 1.0
        worst_area, worst_edge = max(worst_area, area_ratio), max(worst_edge, edge_strain)
        worst_stat = max(worst_stat, sim.stats()["max_strain"])
        above_11 += sim.stats()["max_strain"] > 0.11
        above_15 += sim.stats()["max_strain"] > 0.15
        stretched_steps += area_ratio > 1.3
print(f"{which}: max area ratio {worst_area:.2f}, max edge strain {worst_edge:.3f}, steps leaving a triangle "
      f"above 1.3x its area: {stretched_steps} of {steps}; largest stats()['max_strain'] {worst_stat:.3f}, "
      f"steps above 11% / 15%: {above_11} / {above_15}")
