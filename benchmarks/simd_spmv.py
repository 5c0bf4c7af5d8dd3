"""SpMV and smoother bandwidth against the STREAM triad, in one process (docs/benchmarks.md,
"SIMD 3x3-block kernels").

    python benchmarks/simd_spmv.py [--resolution R ...] [--threads T ...] [--repeats N] [--json PATH]

For each sheet (`scenes.large_sheet(R)`; 501 -> 251,001 vertices, 67 -> the 4,489-vertex demo
sheet) it takes the step matrix of a fresh simulator and times, on its float32 copy, at each
thread count, the solver's matrix kernels as PCG runs them (`_engine.time_matrix_kernels`: one
team, parts split across threads, best of N passes): the full SpMV (symmetric Aloc kernel + Aext),
the Aext product alone, and the partitioned block SSOR sweep pair (backward + forward over each
part's Aloc, the smoother). The STREAM triad (3 x 320 MB, the engine's parallel_for) is measured at
the same thread counts before and after the sheets; the better of the two is the reference.

Bytes moved per pass (blocks carry 9 float32 + one int32 column; vectors are float64, 3n each):
  spmv        blocks * 40 + 2 vectors (x read, y written)
  aext        Aext blocks * 40 + 2 vectors
  ssor_sweeps 2 * Aloc blocks * 40 + 4 vectors (each sweep reads its input and writes its output)
Vector entries read more than once (gathers, the symmetric kernel's scatter) are counted once, so
these are lower bounds of the traffic, as for the triad's 24 bytes per element.

`benchmarks/simd_spmv_ab.py` runs this script alternately on two builds (old vs new) and prints
same-run ratios. With MUSLIN_ENGINE_DIR set, `muslin` is imported from that folder (a copy of the
package with another build's `_engine` module) instead of the editable install.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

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


def measure_sheet(resolution: int, threads: list[int], repeats: int) -> dict:
    scene = scenes.large_sheet(resolution)
    n = len(scene["vertices"])
    cloth = muslin.Cloth(scene["vertices"], scene["triangles"], material="cotton", pinned=scene["pinned"])
    sim = muslin.Simulator(cloth, dt=1 / 240, substeps=10, threads=max(threads), preconditioner="ssor",
                           precision="float32", self_collision=False)
    A, _, _ = sim._engine.system()  # the step matrix (float64); the kernels run on its float32 copy
    del sim
    aext_blocks = sum(len(A.blocks_of_row(i)[1]) for p in range(A.num_parts)
                      for i in range(A.part_range(p)[0] + A.part_range(p)[2], A.part_range(p)[1]))
    blocks = A.num_blocks
    out = {"vertices": n, "blocks": int(blocks), "aext_blocks": int(aext_blocks), "parts": A.num_parts,
           "seconds": {}, "gbps": {}}
    vec = 3 * n * 8
    moved = {  # bytes per pass: blocks with their column index, and the vectors read and written
        "spmv": blocks * BLOCK_BYTES + 2 * vec,
        "aext": aext_blocks * BLOCK_BYTES + 2 * vec,
        # backward: every Aloc block, in and out; forward: every Aloc block again, in and out
        "ssor_sweeps": 2 * (blocks - aext_blocks) * BLOCK_BYTES + 4 * vec,
    }
    out["bytes"] = moved
    for t in threads:
        times = _engine.time_matrix_kernels(A, t, True, repeats)
        out["seconds"][t] = times
        out["gbps"][t] = {k: moved[k] / times[k] * 1e-9 for k in moved}
    return out


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--resolution", type=int, nargs="+", default=[501, 67])
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    kernels = getattr(_engine, "block_kernels", "scalar (before the SIMD kernels)")
    result = {"engine": os.path.dirname(_engine.__file__), "kernels": kernels, "load": os.getloadavg()}
    t0 = triad(args.threads, TRIAD_DOUBLES)
    result["sheets"] = {r: measure_sheet(r, args.threads, args.repeats) for r in args.resolution}
    t1 = triad(args.threads, TRIAD_DOUBLES)
    result["triad_gbps"] = {t: max(t0[t], t1[t]) for t in args.threads}
    for r, sheet in result["sheets"].items():
        sheet["fraction_of_triad"] = {t: {k: g / result["triad_gbps"][t] for k, g in sheet["gbps"][t].items()}
                                      for t in args.threads}
    result["load_after"] = os.getloadavg()
    text = json.dumps(result)
    print(text)
    if args.json:
        with open(args.json, "w") as f:
            f.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
