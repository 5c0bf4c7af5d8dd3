"""SpMV and smoother bandwidth against the STREAM triad, in one process (docs/benchmarks.md,
"SIMD 3x3-block kernels").

    python benchmarks/simd_spmv.py [--resolution R ...] [--threads T ...] [--steps S] [--json PATH]

For each sheet (`scenes.large_sheet(R)`; 501 -> 251,001 vertices, 67 -> the 4,489-vertex demo
sheet) and thread count it steps a float32 block-Jacobi simulator (its "spmv" phase is one full
symmetric Aloc + Aext product per CG iteration, plus two true-residual products per solve, as in
`muslin bench solver`) and a float32 partitioned-SSOR simulator (its "pc_apply" phase is the two
per-part triangular sweeps over Aloc, the smoother kernels), and measures the STREAM triad
(960 MB, the engine's parallel_for) at the same thread counts before and after.

  SpMV GB/s  = (blocks * (9 * 4 + 4) + 2 * 3 * n * 8) / seconds per SpMV
  sweep GB/s = (2 * Aloc blocks * (9 * 4 + 4) + 4 * 3 * n * 8) / seconds per pc_apply iteration
                 (both sweeps read every Aloc block and about two vectors each)

`benchmarks/simd_spmv_ab.py` runs this script alternately on two builds (old vs new) and prints
same-run ratios. With MUSLIN_ENGINE_DIR set, `muslin` is imported from that folder (a copy of the
package with another build's `_engine` module) instead of the editable install.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

if os.environ.get("MUSLIN_ENGINE_DIR"):  # run another build side by side (see the docstring)
    sys.meta_path[:] = [f for f in sys.meta_path if "editable" not in type(f).__module__.lower()
                        and "scikit_build" not in type(f).__module__.lower()]
    sys.path.insert(0, os.environ["MUSLIN_ENGINE_DIR"])

import numpy as np  # noqa: E402

import muslin  # noqa: E402
from muslin import _engine, scenes  # noqa: E402

TRIAD_DOUBLES = 40_000_000
BLOCK_BYTES = 9 * 4 + 4


def triad(threads: list[int], n: int) -> dict:
    return {t: _engine.stream_triad_gbps(n, 5, t) for t in threads}


def measure_sheet(resolution: int, threads: list[int], steps: int, cg_max: int) -> dict:
    scene = scenes.large_sheet(resolution)
    n = len(scene["vertices"])
    cloth = muslin.Cloth(scene["vertices"], scene["triangles"], material="cotton", pinned=scene["pinned"])
    out = {"vertices": n}
    sims = {}
    for pc in ("block_jacobi", "ssor"):
        for t in threads:
            sims[pc, t] = muslin.Simulator(cloth, dt=1 / 240, substeps=10, threads=t, cg_max_iterations=cg_max,
                                           preconditioner=pc, precision="float32", self_collision=False)
    blocks = sims["block_jacobi", threads[0]]._engine.matrix_blocks
    out["blocks"] = int(blocks)
    for sim in sims.values():  # warm-up: page faults, first hierarchy
        sim.step()
    best = {}
    for k in range(steps):  # lockstep, rotating order
        keys = list(sims)
        keys = keys[k % len(keys):] + keys[:k % len(keys)]
        for key in keys:
            sims[key].step()
            s = sims[key].stats()
            it = s["cg_iterations"]
            if key[0] == "block_jacobi":
                value = s["spmv"] / (it + 2)
            else:
                value = s["pc_apply"] / (it + 1)
            best[key] = min(best.get(key, 1e300), value)
            out.setdefault("iterations", {})[f"{key[0]}/{key[1]}"] = it
    spmv_bytes = blocks * BLOCK_BYTES + 2 * 3 * n * 8
    # Aloc blocks: every block minus the Aext ones; Aext is a small share (interfaces only).
    out["spmv_seconds"] = {t: best["block_jacobi", t] for t in threads}
    out["spmv_gbps"] = {t: spmv_bytes / best["block_jacobi", t] * 1e-9 for t in threads}
    out["sweep_seconds"] = {t: best["ssor", t] for t in threads}
    sweep_bytes = 2 * blocks * BLOCK_BYTES + 4 * 3 * n * 8
    out["sweep_gbps"] = {t: sweep_bytes / best["ssor", t] * 1e-9 for t in threads}
    return out


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--resolution", type=int, nargs="+", default=[501, 67])
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--steps", type=int, default=4)
    ap.add_argument("--cg-max", type=int, default=60)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    kernels = getattr(_engine, "block_kernels", "scalar (before the SIMD kernels)")
    result = {"engine": os.path.dirname(_engine.__file__), "kernels": kernels, "load": os.getloadavg()}
    t0 = triad(args.threads, TRIAD_DOUBLES)
    result["sheets"] = {r: measure_sheet(r, args.threads, args.steps, args.cg_max) for r in args.resolution}
    t1 = triad(args.threads, TRIAD_DOUBLES)
    result["triad_gbps"] = {t: max(t0[t], t1[t]) for t in args.threads}
    for r, sheet in result["sheets"].items():
        sheet["spmv_fraction_of_triad"] = {t: sheet["spmv_gbps"][t] / result["triad_gbps"][t] for t in args.threads}
        sheet["sweep_fraction_of_triad"] = {t: sheet["sweep_gbps"][t] / result["triad_gbps"][t] for t in args.threads}
    result["load_after"] = os.getloadavg()
    text = json.dumps(result)
    print(text)
    if args.json:
        with open(args.json, "w") as f:
            f.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
