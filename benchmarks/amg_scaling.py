"""Why do AMG-CG iterations grow with resolution?  Fresh hierarchies, per variant of AmgSettings, on
pinned 1 m cotton sheets after a few steps (docs/benchmarks.md, "AMG iterations under refinement").

Run:  python benchmarks/amg_scaling.py [--sizes 65,127,253] [--steps 8] [--dt 0.008333] [VARIANT ...]
Each variant is NAME or NAME:key=value,key=value (AmgPreconditioner keyword arguments), e.g.
      python benchmarks/amg_scaling.py default w:cycle=w sweeps2:sweeps=2
(positions=rest|current: the near-nullspace's positions; the simulator passes the rest shape.)
Prints, per variant, CG iterations (from zero to 1e-5, float32 hierarchy, 1 thread) per sheet, the
level sizes, and the time of one preconditioner application (V- or W-cycle) on the largest sheet.
"""
import argparse
import time

import numpy as np

import muslin
from muslin import _engine
from muslin.scenes import grid_sheet


def pinned_sheet_system(n, dt, steps):
    V, T = grid_sheet(1.0, 1.0, n, n, plane="xy")
    sim = muslin.Simulator(muslin.Cloth(V, T, "cotton", pinned=[0, n - 1]), dt=dt, substeps=1)
    for _ in range(steps):
        sim.step()
    A, b, free = sim._engine.system()
    return A, b, list(free), {"rest": np.asarray(V, float), "current": sim.positions().copy()}


def parse_value(text):
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return {"true": True, "false": False}.get(text.lower(), text)


def parse_variant(spec):
    name, _, args = spec.partition(":")
    kwargs = {}
    for item in filter(None, args.split(",")):
        key, _, value = item.partition("=")
        kwargs[key] = parse_value(value)
    return name, kwargs


def apply_seconds(M, b, repeats):
    M.apply(b)
    start = time.perf_counter()
    for _ in range(repeats):
        M.apply(b)
    return (time.perf_counter() - start) / repeats


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="65,127,253")
    ap.add_argument("--steps", type=int, default=8)
    ap.add_argument("--dt", type=float, default=1.0 / 120.0)
    ap.add_argument("--tolerance", type=float, default=1e-5)
    ap.add_argument("--repeats", type=int, default=10)
    ap.add_argument("variants", nargs="*", default=["default"])
    args = ap.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    systems = {}
    for n in sizes:
        start = time.perf_counter()
        systems[n] = pinned_sheet_system(n, args.dt, args.steps)
        print(f"# {n}x{n} = {n * n} v: system after {args.steps} steps in {time.perf_counter() - start:.1f} s, "
              f"{systems[n][0].num_parts if hasattr(systems[n][0], 'num_parts') else '?'} parts", flush=True)
    header = " | ".join(f"it {n * n // 1000}k" for n in sizes)
    print(f"| variant | {header} | ratio | cycle ms @{sizes[-1] ** 2 // 1000}k | setup s | level rows @{sizes[-1] ** 2 // 1000}k |")
    for spec in args.variants:
        name, kwargs = parse_variant(spec)
        iterations, cycle_ms, setup_s, rows = [], None, None, None
        for n in sizes:
            A, b, free, positions = systems[n]
            kwargs = dict(kwargs)
            x = positions[kwargs.pop("positions", "rest")]
            kwargs.setdefault("single_precision", True)
            M = _engine.AmgPreconditioner(A, free, x, **kwargs)
            _, it, residual, converged = M.solve(b, np.zeros_like(b), tolerance=args.tolerance, max_iterations=500)
            iterations.append(f"{it}" + ("" if converged else "!"))
            if n == sizes[-1]:
                setup_s = M.setup_seconds
                cycle_ms = 1e3 * apply_seconds(M, b, args.repeats)
                rows = [M.level_rows(l) for l in range(M.num_levels)]
        first, last = int(iterations[0].rstrip("!")), int(iterations[-1].rstrip("!"))
        print(f"| {spec} | {' | '.join(iterations)} | {last / first:.2f} | {cycle_ms:.1f} | {setup_s:.2f} | "
              f"{'/'.join(str(r) for r in rows)} |", flush=True)


if __name__ == "__main__":
    main()
