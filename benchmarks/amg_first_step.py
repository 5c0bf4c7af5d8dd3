"""CG iterations of fresh AMG hierarchies on pinned sheets' systems after WARM steps (0: the first
step of a sheet released flat, whose normal direction is bending and mass alone), per variant of the
binding's AmgPreconditioner keywords (docs/benchmarks.md, "AMG at 1M vertices and on a tension-free
sheet").

Run:  python benchmarks/amg_first_step.py RESOLUTIONS WARM [VARIANT ...]
      e.g. python benchmarks/amg_first_step.py 65,127,253 0 "" "filtered_operator=False" "sweeps=2"
Each VARIANT is the inside of dict(...); "" is the default.  Prints, per variant, the iterations from
zero to 1e-5 (float32 hierarchy, 1 thread; "!" not converged in 500) and one V-cycle's ms per sheet.
"""
import sys
import time

import numpy as np

import muslin
from muslin import _engine, scenes

resolutions = [int(x) for x in sys.argv[1].split(",")]
warm = int(sys.argv[2])
variants = [eval("dict(" + v + ")") for v in sys.argv[3:]] or [{}]
systems = {}
for r in resolutions:
    sheet = scenes.large_sheet(r)
    cloth = muslin.Cloth(sheet["vertices"], sheet["triangles"], "cotton", pinned=sheet["pinned"])
    sim = muslin.Simulator(cloth, self_collision=False)
    for _ in range(warm):
        sim.step()
    A, b, free = sim._engine.system()
    systems[r] = (A, b, list(free), np.asarray(sheet["vertices"], float))
for kwargs in variants:
    row = []
    for r in resolutions:
        A, b, free, rest = systems[r]
        M = _engine.AmgPreconditioner(A, free, rest, **{"single_precision": True, **kwargs})
        _, iterations, _, converged = M.solve(b, np.zeros_like(b), tolerance=1e-5, max_iterations=500)
        start = time.perf_counter()
        M.apply(b)
        M.apply(b)
        cycle_ms = (time.perf_counter() - start) / 2 * 1e3
        row.append(f"{r * r // 1000}k: {iterations}{'' if converged else '!'} ({cycle_ms:.0f} ms)")
    print(kwargs or "default", " | ".join(row), flush=True)
