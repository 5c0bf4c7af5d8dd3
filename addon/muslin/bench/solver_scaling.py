"""The scaling table of `muslin bench solver`: CG iterations and solve time per step on pinned
sheets from about 4k to 1M vertices, with the fitted exponent of time against vertex count.

Each sheet is `scenes.large_sheet(R)` (1 m, pinned at two corners, R x R vertices) at the default
quality's step (1/72 s) and CG tolerance, warmed up for WARMUP_STEPS steps (the sheet starts
falling; the first step also pays page faults), then STEPS steps are timed. "solve" is the
preconditioner's set-up plus CG, per step. The exponent is the least-squares slope of
log(solve time) against log(vertices) over the sheets measured; a preconditioner whose cost is
proportional to the size has 1. SSOR runs only up to SSOR_MAX_VERTICES: its iterations grow with
the resolution, so on the 1M sheet a step takes minutes.
"""

from __future__ import annotations

import math
import time

import numpy as np

from .. import scenes

__all__ = ["RESOLUTIONS", "QUICK_RESOLUTIONS", "measure_scaling", "format_scaling", "fitted_exponent"]

RESOLUTIONS = (65, 127, 253, 501, 1001)  # 4,225 / 16,129 / 64,009 / 251,001 / 1,002,001 vertices
QUICK_RESOLUTIONS = (33, 65, 127)
PRECONDITIONERS = ("amg", "ssor")
SSOR_MAX_VERTICES = 70_000
WARMUP_STEPS, STEPS = 2, 3


def fitted_exponent(vertices, seconds) -> float | None:
    """Slope of log(seconds) against log(vertices) (least squares); None below two points."""
    points = [(math.log(n), math.log(s)) for n, s in zip(vertices, seconds) if n > 0 and s > 0]
    if len(points) < 2:
        return None
    x, y = np.array(points).T
    return float(np.polyfit(x, y, 1)[0])


def measure_scaling(resolutions, threads: int, log=lambda message: None) -> dict:
    """Rows per (preconditioner, sheet) and the fitted exponents, JSON-ready."""
    import muslin

    rows = []
    for resolution in resolutions:
        sheet = scenes.large_sheet(resolution)
        n = len(sheet["vertices"])
        for preconditioner in PRECONDITIONERS:
            if preconditioner == "ssor" and n > SSOR_MAX_VERTICES:
                continue
            log(f"scaling: {n:,} vertices, {preconditioner}, {threads} thread(s)")
            start = time.perf_counter()
            cloth = muslin.Cloth(sheet["vertices"], sheet["triangles"], "cotton", pinned=sheet["pinned"])
            sim = muslin.Simulator(cloth, threads=threads, preconditioner=preconditioner, self_collision=False)
            setup = time.perf_counter() - start
            for _ in range(WARMUP_STEPS):
                sim.step()
            iterations, solve, step = [], 0.0, 0.0
            for _ in range(STEPS):
                sim.step()
                stats = sim.stats()
                iterations.append(stats["cg_iterations"])
                solve += stats["pc_setup"] + stats["solve"]
                step += stats["step"]
            rows.append({
                "preconditioner": preconditioner, "resolution": resolution, "vertices": n,
                "threads": threads, "setup_s": setup, "cg_iterations_per_step": float(np.mean(iterations)),
                "solve_ms_per_step": 1e3 * solve / STEPS, "step_ms_per_step": 1e3 * step / STEPS,
            })
    exponents = {}
    for preconditioner in PRECONDITIONERS:
        mine = [r for r in rows if r["preconditioner"] == preconditioner]
        exponents[preconditioner] = fitted_exponent([r["vertices"] for r in mine],
                                                    [r["solve_ms_per_step"] for r in mine])
    return {"rows": rows, "exponents": exponents, "dt": sim.dt, "steps_timed": STEPS,
            "warmup_steps": WARMUP_STEPS, "threads": threads}


def format_scaling(result: dict) -> str:
    lines = [f"Scaling: pinned 1 m sheets, dt {result['dt'] * 1e3:.3g} ms, {result['threads']} thread(s), "
             f"{result['steps_timed']} steps timed after {result['warmup_steps']}",
             f"{'preconditioner':<15}{'vertices':>11}{'set-up s':>10}{'CG it/step':>12}{'solve ms/step':>15}"
             f"{'step ms/step':>14}"]
    for r in result["rows"]:
        lines.append(f"{r['preconditioner']:<15}{r['vertices']:>11,}{r['setup_s']:>10.2f}"
                     f"{r['cg_iterations_per_step']:>12.1f}{r['solve_ms_per_step']:>15.1f}{r['step_ms_per_step']:>14.1f}")
    for preconditioner, exponent in result["exponents"].items():
        shown = "n/a" if exponent is None else f"{exponent:.2f}"
        lines.append(f"  {preconditioner}: solve time ~ vertices^{shown}")
    return "\n".join(lines)
