"""Steps per second and CG iterations per step on the ~4,500-vertex demo sheet (67 x 67, pinned
at two corners, dt = 1/240 s), for 1..N threads, measured side by side in one run.

    python benchmarks/step_rate.py [--steps 240] [--threads 1 2] [--json out.json]
"""
import argparse
import json
import time

import muslin
from muslin.scenes import pinned_sheet


def measure(threads: int, steps: int, material: str) -> dict:
    scene = pinned_sheet(resolution=67)
    cloth = muslin.Cloth(scene["vertices"], scene["triangles"], material, pinned=scene["pinned"])
    sim = muslin.Simulator(cloth, dt=1 / 240, substeps=10, threads=threads)
    start = time.perf_counter()
    for _ in range(steps):
        sim.step()
    wall = time.perf_counter() - start
    stats = sim.stats()
    return {
        "threads": threads, "vertices": len(scene["vertices"]), "steps": steps,
        "steps_per_second": steps / wall, "cg_iterations_per_step": stats["total_cg_iterations"] / steps,
        **{phase: stats[f"total_{phase}"] / steps for phase in
           ("forces", "assembly", "pc_setup", "pc_apply", "spmv", "vector_ops", "solve", "step")},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=240)
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--material", default="cotton")
    parser.add_argument("--json")
    args = parser.parse_args()
    rows = [measure(t, args.steps, args.material) for t in args.threads]
    base = rows[0]["step"]
    print(f"{'threads':>7} {'steps/s':>8} {'CG it/step':>10} {'ms/step':>8} {'speedup':>7}  "
          "forces assembly pc_setup pc_apply spmv vector_ops (ms/step)")
    for r in rows:
        print(f"{r['threads']:>7} {r['steps_per_second']:>8.1f} {r['cg_iterations_per_step']:>10.1f} "
              f"{1e3 * r['step']:>8.2f} {base / r['step']:>7.2f}  " +
              " ".join(f"{1e3 * r[p]:.2f}" for p in ("forces", "assembly", "pc_setup", "pc_apply", "spmv", "vector_ops")))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=2)


if __name__ == "__main__":
    main()
