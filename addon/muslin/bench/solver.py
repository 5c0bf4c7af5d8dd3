"""`muslin bench solver`: where the linear solver's time goes, and how it scales with threads.

    muslin bench solver [--quick] [--json PATH] [--threads N [N ...]]

Three scenes, measured side by side in one run:

    ribbon        the paper's 0.05 m x 2.00 m ribbon (`scenes.ribbon`, 11 x 377 = 4,147 vertices),
                  hanging from its pinned top edge, released tilted so it swings
    garment       the ~4,500-vertex demo sheet (`scenes.pinned_sheet(67)`, 4,489 vertices)
    large_sheet   `scenes.large_sheet(501)` (251,001 vertices); CG is capped at
                  LARGE_CG_MAX_ITERATIONS iterations and only a few steps are timed, so its
                  per-iteration phase times (SpMV, preconditioner) are the numbers that matter.
                  `--quick` puts a 101 x 101 stand-in (10,201 vertices) in its place.

For every scene it builds one simulator per configuration (preconditioner, matrix precision,
threads):

    * the default solver (partitioned SSOR, float32) and block Jacobi (float32) at every thread
      count 1..N,
    * global (serial) SSOR at 1 and N threads,
    * float64 matrices (SSOR and block Jacobi) at 1 and N threads,

warms each up for a few steps, then steps all of them in lockstep: step k of every simulator
runs before step k + 1 of any, in an order that rotates from step to step, so load from other
processes on a shared machine hits every configuration alike. Results are bit-identical for any
thread count at a given partition count, so the simulators of one (preconditioner, precision)
group do exactly the same work in every step, which the benchmark checks (equal CG iteration
counts). The timed steps are cut into blocks (repeats): a configuration's time per step is the
best (lowest) block mean; a speedup is the median over blocks of the per-block ratio to the
1-thread simulator of its group (same work in each block).

Which matrix work the "spmv" phase holds depends on the preconditioner. The engine runs PCG in
split form with Eisenstat's trick (see cpp/muslin/linalg/preconditioners.hpp): an iteration is
one backward and one forward triangular solve (phase "pc_apply") plus an explicit product with
the blocks the solves leave out (phase "spmv"). For partitioned SSOR those are only the
cross-domain blocks (Aext), so its "spmv" is a fraction of an SpMV and most matrix reads are in
"pc_apply"; for block Jacobi the explicit product takes every block: one full SpMV per
iteration. Every solve also does two full SpMVs for the true residual (before and after the
iterations), charged to "spmv" too. So the full-SpMV time and bandwidth come from the block
Jacobi simulators: seconds per SpMV = spmv / (iterations + SPMV_EXTRA_PER_SOLVE).

SpMV bandwidth = bytes per SpMV / seconds per SpMV, with bytes per SpMV = matrix_blocks *
(9 * sizeof(real) + 4) + 2 * 3 * n * 8 (stored blocks with their column index, read x and
written y in float64). The split product also reads a third vector, the phase holds the
constraint filter and load imbalance, so this is a slight underestimate. Beside it: the STREAM
triad (`_engine.stream_triad_gbps`, the engine's own parallel_for) at the same thread counts,
once on arrays far larger than the cache (3 x 40 M doubles, 960 MB) and once "in cache" on 3
arrays as large in all as the large sheet's float32 matrix; both are measured before and after
the scenes and the better of the two is kept.

Last, the scaling table (`solver_scaling`): the default solver (AMG) and SSOR on pinned sheets of
4k to 1M vertices (--quick: 1k to 16k) at the default step, CG iterations and solve time per step,
and the fitted exponent of time against vertex count.

The module is bpy-free; `run(args)` is the command, `measure(...)` returns the JSON document.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import scenes
from . import solver_scaling
from .common import make_logger, run_and_report, positive_int

__all__ = ["add_arguments", "run", "measure", "PHASES", "PRECONDITIONERS", "PRECISIONS"]

# Reported phases. "assembly" here is the engine's forces + assembly (building the linear system).
PHASES = ("assembly", "pc_setup", "pc_apply", "spmv", "vector_ops", "solve", "step")
# Per-step stats summed over a block (engine names).
_RAW = ("forces", "assembly", "pc_setup", "pc_apply", "spmv", "vector_ops", "solve", "step")
PRECONDITIONERS = ("block_jacobi", "ssor", "global_ssor", "amg")
PRECISIONS = ("float32", "float64")
DEFAULT_PRECONDITIONER, DEFAULT_PRECISION = "amg", "float32"
REAL_BYTES = {"float32": 4, "float64": 8}

LARGE_RESOLUTION = 501  # 251,001 vertices
QUICK_LARGE_RESOLUTION = 101  # 10,201 vertices: --quick's stand-in
LARGE_CG_MAX_ITERATIONS = 150
TRIAD_DRAM_DOUBLES = 40_000_000  # per array: 3 x 320 MB, far beyond the 480 MiB L3
TRIAD_REPEATS = 10
FRAMES_PER_SECOND, SUBSTEPS = 24, 10  # dt = 1/240 s, as the demo
# Full SpMVs per solve beyond one per iteration (block Jacobi): the true residual before and after.
SPMV_EXTRA_PER_SOLVE = 2
# The split system's set-up does two forward solves (r and S b): about one more pc_apply iteration.
PC_APPLY_EXTRA_PER_SOLVE = 1
SPMV_PRECONDITIONER = "block_jacobi"  # its per-iteration "spmv" phase is one full SpMV

TARGETS_TEXT = (
    "large sheet 2 vs 1 thread: spmv >= 1.8x, pc_apply >= 1.8x, solve >= 1.7x; partitioned SSOR "
    "iterations <= 1.3x global SSOR's and <= 0.6x block Jacobi's, solve time below block Jacobi's; "
    "large-sheet SpMV >= 60% of triad bandwidth"
)


# --- command line ---------------------------------------------------------------------------------
def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of `muslin bench solver`."""
    parser.add_argument(
        "--quick",
        action="store_true",
        help="fewer steps and repeats, and a 101 x 101 stand-in for the large sheet (under a minute)",
    )
    parser.add_argument(
        "--json", type=Path, default=None, metavar="PATH", help="also write every number to PATH as JSON"
    )
    parser.add_argument(
        "--threads",
        type=positive_int,
        nargs="+",
        default=None,
        metavar="N",
        help="thread counts to measure (1 is always added as the baseline; default: 1..cores)",
    )
    # Hidden: scales every mesh's vertices per side and the triad arrays, so a smoke test runs in
    # seconds (e.g. --scale 0.1). Numbers measured at a scale below 1 are not the benchmark's.
    parser.add_argument("--scale", type=_positive_float, default=1.0, help=argparse.SUPPRESS)


def run(args: argparse.Namespace) -> int:
    """`muslin bench solver`: measure, print the tables, write JSON. Returns the exit status."""
    from .. import _engine

    cores = _engine.hardware_threads()
    threads = sorted({1, *(args.threads or range(1, cores + 1))})
    if max(threads) > cores:
        print(
            f"muslin bench solver: note: {cores} hardware threads; the engine runs at most {cores} "
            f"threads, so counts above it measure {cores}",
            file=sys.stderr,
        )
    return run_and_report("solver", args, format_report=format_report, measure=lambda: measure(
        threads, quick=args.quick, scale=args.scale, log=_log))


_log = make_logger("solver")


# --- scenes and configurations --------------------------------------------------------------------
@dataclass
class SceneSpec:
    key: str
    label: str
    scene: dict
    warmup_steps: int
    blocks: int
    steps_per_block: int
    cg_max_iterations: int = 1000
    note: str = ""


@dataclass(frozen=True)
class Config:
    preconditioner: str
    precision: str
    threads: int

    @property
    def group(self) -> tuple[str, str]:
        return (self.preconditioner, self.precision)


@dataclass
class Run:
    """One simulator and its per-block sums of the engine's per-step stats."""

    config: Config
    sim: object
    blocks: list = field(default_factory=list)  # [{phase: seconds, "cg_iterations": n, ...}]
    iterations: list = field(default_factory=list)  # per timed step
    residuals: list = field(default_factory=list)
    converged: list = field(default_factory=list)


def scene_specs(quick: bool, scale: float) -> list[SceneSpec]:
    def sized(n: int, minimum: int = 3) -> int:
        return max(minimum, int(round(n * scale)))

    small = dict(warmup_steps=3, blocks=3, steps_per_block=3) if quick else dict(
        warmup_steps=10, blocks=5, steps_per_block=8
    )
    large_steps = dict(warmup_steps=2, blocks=3, steps_per_block=1)  # the first step pays page faults
    ribbon = scenes.ribbon(nx=sized(11), ny=sized(377))
    garment = scenes.pinned_sheet(sized(67))
    large_resolution = sized(QUICK_LARGE_RESOLUTION if quick else LARGE_RESOLUTION)
    large = scenes.large_sheet(large_resolution)
    stand_in = quick or scale != 1.0
    large_label = (
        f"large_sheet STAND-IN {large_resolution}x{large_resolution} (not >= 250,000 vertices)"
        if stand_in
        else f"large_sheet {large_resolution}x{large_resolution}"
    )
    return [
        SceneSpec("ribbon", "ribbon 0.05 m x 2.00 m", ribbon, **small),
        SceneSpec("garment", "garment sheet (pinned_sheet 67)", garment, **small),
        SceneSpec(
            "large_sheet",
            large_label,
            large,
            cg_max_iterations=LARGE_CG_MAX_ITERATIONS,
            note=(
                f"CG capped at {LARGE_CG_MAX_ITERATIONS} iterations and only "
                f"{large_steps['blocks'] * large_steps['steps_per_block']} steps timed: compare its "
                "per-iteration times (SpMV, pc_apply), not iteration counts"
            ),
            **large_steps,
        ),
    ]


def configurations(threads: list[int]) -> list[Config]:
    ends = sorted({1, max(threads)})
    configs = []
    for pc in PRECONDITIONERS:
        every = pc in (DEFAULT_PRECONDITIONER, SPMV_PRECONDITIONER)
        configs += [Config(pc, DEFAULT_PRECISION, t) for t in (threads if every else ends)]
    for pc in (DEFAULT_PRECONDITIONER, SPMV_PRECONDITIONER):
        configs += [Config(pc, p, t) for p in PRECISIONS if p != DEFAULT_PRECISION for t in ends]
    return configs


# --- measurement ----------------------------------------------------------------------------------
def measure(threads: list[int], quick: bool = False, scale: float = 1.0, log=lambda message: None) -> dict:
    """Run the whole benchmark; returns the JSON-ready result."""
    from .. import _engine

    threads = sorted({1, *threads})
    load_before = _load_average()
    specs = scene_specs(quick, scale)
    triad_dram_n = max(1 << 20, int(TRIAD_DRAM_DOUBLES * min(scale, 1.0)))

    triad_samples = {"dram": {t: [] for t in threads}, "in_cache": {t: [] for t in threads}}
    large_matrix_bytes = None  # known once the large sheet is built; in-cache triad sized from it

    def measure_triad(kind: str, n: int) -> None:
        for t in threads:
            triad_samples[kind][t].append(_engine.stream_triad_gbps(int(n), TRIAD_REPEATS, int(t)))

    log(f"STREAM triad, {triad_dram_n:,} doubles per array, threads {threads}")
    measure_triad("dram", triad_dram_n)

    scene_results = {}
    for spec in specs:
        scene_results[spec.key] = _measure_scene(spec, threads, log)
        if spec.key == "large_sheet":
            large_matrix_bytes = scene_results[spec.key]["matrix_bytes"]["float32"]

    in_cache_n = max(1 << 20, large_matrix_bytes // 24)  # 3 arrays of 8-byte doubles
    log(f"STREAM triad again (DRAM, and in cache: {in_cache_n:,} doubles per array)")
    measure_triad("dram", triad_dram_n)
    for _ in range(2):
        measure_triad("in_cache", in_cache_n)

    triad = {
        "dram": {
            "doubles_per_array": triad_dram_n,
            "bytes": 24 * triad_dram_n,
            "gbps": {str(t): max(v) for t, v in triad_samples["dram"].items()},
            "samples_gbps": {str(t): v for t, v in triad_samples["dram"].items()},
        },
        "in_cache": {
            "doubles_per_array": in_cache_n,
            "bytes": 24 * in_cache_n,
            "sized_like": "the large sheet's float32 matrix (3 arrays in all)",
            "gbps": {str(t): max(v) for t, v in triad_samples["in_cache"].items()},
            "samples_gbps": {str(t): v for t, v in triad_samples["in_cache"].items()},
        },
        "repeats_per_sample": TRIAD_REPEATS,
        "note": "best of repeats per sample; best of samples (before and after the scenes) kept",
    }
    for key, scene in scene_results.items():
        _add_bandwidth_fractions(scene, triad)

    result = {
        "meta": {
            "benchmark": "muslin bench solver",
            "version": _version(),
            "quick": bool(quick),
            "scale": scale,
            "stand_in": bool(quick or scale != 1.0),
            "threads": threads,
            "hardware_threads": _engine.hardware_threads(),
            "block_kernels": _engine.block_kernels,  # "avx2" or "scalar" (linalg/block_kernels.hpp)
            "default_solver": {"preconditioner": DEFAULT_PRECONDITIONER, "precision": DEFAULT_PRECISION},
            "dt": 1.0 / (FRAMES_PER_SECOND * SUBSTEPS),
            "phases": list(PHASES),
            "phase_note": "assembly = forces + assembly; solve holds pc_apply, spmv and vector_ops; step "
            "holds everything. Split PCG (Eisenstat): pc_apply = the two triangular solves, spmv = the "
            "explicit product of the blocks they leave out (ssor: only Aext; block_jacobi: every block, "
            "i.e. one full SpMV) + two true-residual SpMVs per solve",
            "timing_note": "ms per step: best (lowest) block mean over the timed blocks; speedup: "
            "median over blocks of the per-block ratio to 1 thread (identical work per block)",
            "load_average_1min": {"before": load_before, "after": _load_average()},
            "load_note": "other processes on the machine (1-minute load average, this run included "
            "at 'after') slow multi-threaded configurations most: a team thread that waits for a core "
            "stalls every barrier",
            "python": platform.python_version(),
            "machine": platform.machine(),
            "processor": platform.processor(),
            "date": time.strftime("%Y-%m-%d %H:%M:%S %z"),
        },
        "triad": triad,
        "scenes": scene_results,
    }
    resolutions = solver_scaling.QUICK_RESOLUTIONS if quick else solver_scaling.RESOLUTIONS
    result["scaling"] = solver_scaling.measure_scaling(
        [max(3, int(round(r * min(scale, 1.0)))) for r in resolutions], max(threads), log)
    result["targets"] = _targets(result)
    return result


def _measure_scene(spec: SceneSpec, threads: list[int], log) -> dict:
    import muslin

    scene = spec.scene
    cloth = muslin.Cloth(scene["vertices"], scene["triangles"], material="cotton", pinned=scene["pinned"],
                         name=scene["name"])
    configs = configurations(threads)
    n = len(scene["vertices"])
    log(f"{spec.key}: {n:,} vertices, building {len(configs)} simulators")
    runs = []
    for config in configs:
        sim = muslin.Simulator(
            cloth,
            dt=1.0 / (FRAMES_PER_SECOND * SUBSTEPS),
            substeps=SUBSTEPS,
            threads=config.threads,
            cg_max_iterations=spec.cg_max_iterations,
            preconditioner=config.preconditioner,
            precision=config.precision,
            self_collision=False,  # this benchmark times the solver; the scenes never touch themselves
        )
        runs.append(Run(config, sim))

    log(f"{spec.key}: warm-up, {spec.warmup_steps} steps each")
    for k in range(spec.warmup_steps):
        for r in _rotated(runs, k):
            r.sim.step()

    log(f"{spec.key}: timing {spec.blocks} blocks x {spec.steps_per_block} steps, lockstep")
    step_index = spec.warmup_steps
    for _ in range(spec.blocks):
        for r in runs:
            r.blocks.append(dict.fromkeys((*_RAW, "cg_iterations", "steps"), 0.0))
        for _ in range(spec.steps_per_block):
            for r in _rotated(runs, step_index):
                r.sim.step()
                stats = r.sim.stats()
                block = r.blocks[-1]
                for key in (*_RAW, "cg_iterations"):
                    block[key] += stats[key]
                block["steps"] += 1
                r.iterations.append(int(stats["cg_iterations"]))
                r.residuals.append(float(stats["cg_residual"]))
                r.converged.append(bool(stats["cg_converged"]))
            step_index += 1

    blocks = runs[0].sim._engine.matrix_blocks
    matrix_bytes = {p: int(blocks * (9 * REAL_BYTES[p] + 4)) for p in PRECISIONS}
    spmv_bytes = {p: matrix_bytes[p] + 2 * 3 * n * 8 for p in PRECISIONS}

    # Same (preconditioner, precision) group -> bit-identical trajectories -> same iterations.
    identical = True
    for r in runs:
        base = _baseline(runs, r.config)
        if r.iterations != base.iterations:
            identical = False
            log(f"{spec.key}: warning: {r.config} did other CG iterations than its 1-thread twin")

    config_rows = [_summarize(r, _baseline(runs, r.config), spmv_bytes, spec) for r in runs]

    def row(pc, precision, t):
        return next(c for c in config_rows if (c["preconditioner"], c["precision"], c["threads"]) == (pc, precision, t))

    top = max(threads)
    ends = sorted({1, top})
    result = {
        "label": spec.label,
        "name": scene["name"],
        "vertices": n,
        "triangles": int(len(scene["triangles"])),
        "pinned": int(len(scene["pinned"])),
        "partitions": int(runs[0].sim.num_partitions),
        "matrix_blocks": int(blocks),
        "matrix_bytes": matrix_bytes,
        "spmv_bytes": spmv_bytes,
        "warmup_steps": spec.warmup_steps,
        "blocks": spec.blocks,
        "steps_per_block": spec.steps_per_block,
        "timed_steps": spec.blocks * spec.steps_per_block,
        "cg_max_iterations": spec.cg_max_iterations,
        "cg_tolerance": runs[0].sim.cg_tolerance,
        "note": spec.note,
        "identical_work_across_threads": identical,
        "configs": config_rows,
        # The default solver at every thread count.
        "threads": {str(t): row(DEFAULT_PRECONDITIONER, DEFAULT_PRECISION, t) for t in threads},
        "preconditioners": {pc: {str(t): row(pc, DEFAULT_PRECISION, t) for t in ends} for pc in PRECONDITIONERS},
        "precision": {
            p: {
                str(t): {
                    # the default solver (SSOR) in this precision
                    "iterations_per_step": row(DEFAULT_PRECONDITIONER, p, t)["iterations_per_step"],
                    "ms_per_step": row(DEFAULT_PRECONDITIONER, p, t)["ms_per_step"],
                    "seconds_per_step": row(DEFAULT_PRECONDITIONER, p, t)["seconds_per_step"],
                    "ssor_spmv_phase_seconds_per_iteration": row(DEFAULT_PRECONDITIONER, p, t)[
                        "spmv_seconds_per_iteration"],
                    "pc_apply_seconds_per_iteration": row(DEFAULT_PRECONDITIONER, p, t)[
                        "pc_apply_seconds_per_iteration"],
                    # one full SpMV in this precision (block Jacobi's per-iteration product)
                    "spmv_seconds_per_spmv": row(SPMV_PRECONDITIONER, p, t)["spmv_seconds_per_spmv"],
                    "spmv_gbps": row(SPMV_PRECONDITIONER, p, t)["spmv_gbps"],
                }
                for t in ends
            }
            for p in PRECISIONS
        },
    }
    result["bandwidth"] = {
        p: {
            str(t): {
                "measured_with": f"{SPMV_PRECONDITIONER} (one full SpMV per CG iteration)",
                "spmv_bytes": spmv_bytes[p],
                "spmv_seconds": row(SPMV_PRECONDITIONER, p, t)["spmv_seconds_per_spmv"],
                "spmv_gbps": row(SPMV_PRECONDITIONER, p, t)["spmv_gbps"],
                "speedup_vs_1_thread": row(SPMV_PRECONDITIONER, p, t)["spmv_speedup_vs_1_thread"],
            }
            for t in (threads if p == DEFAULT_PRECISION else ends)
        }
        for p in PRECISIONS
    }
    del runs  # free the simulators (the large sheet's take ~0.35 GB each)
    return result


def _rotated(runs: list, k: int) -> list:
    s = k % len(runs)
    return runs[s:] + runs[:s]


def _baseline(runs: list, config: Config) -> Run:
    return next(r for r in runs if r.config.group == config.group and r.config.threads == 1)


def _summarize(r: Run, base: Run, spmv_bytes: dict, spec: SceneSpec) -> dict:
    def phase_seconds(block: dict, phase: str) -> float:
        return block["forces"] + block["assembly"] if phase == "assembly" else block[phase]

    per_step = {
        phase: min(phase_seconds(b, phase) / b["steps"] for b in r.blocks) for phase in PHASES
    }
    per_step["forces"] = min(b["forces"] / b["steps"] for b in r.blocks)
    speedup = {}
    for phase in PHASES:
        ratios = [
            phase_seconds(b0, phase) / phase_seconds(b, phase)
            for b0, b in zip(base.blocks, r.blocks)
            if phase_seconds(b, phase) > 0
        ]
        speedup[phase] = statistics.median(ratios) if ratios else float("nan")

    def per_call(block: dict, phase: str, extra: int) -> float:
        return block[phase] / (block["cg_iterations"] + extra * block["steps"])

    def per_iteration(phase: str, extra: int) -> float:  # best block: phase seconds per call
        return min(per_call(b, phase, extra) for b in r.blocks)

    # A full SpMV only for block Jacobi (see the module notes); for the others it is just the
    # "spmv" phase per iteration.
    spmv_per_spmv = per_iteration("spmv", SPMV_EXTRA_PER_SOLVE)
    spmv_ratios = [per_call(b0, "spmv", SPMV_EXTRA_PER_SOLVE) / per_call(b, "spmv", SPMV_EXTRA_PER_SOLVE)
                   for b0, b in zip(base.blocks, r.blocks)]
    iterations = np.asarray(r.iterations, dtype=float)
    out = {
        "preconditioner": r.config.preconditioner,
        "precision": r.config.precision,
        "threads": r.config.threads,
        "partitions": int(r.sim.num_partitions),
        "iterations_per_step": float(iterations.mean()),
        "iterations_min": int(iterations.min()),
        "iterations_max": int(iterations.max()),
        "steps_at_iteration_cap": int((iterations >= spec.cg_max_iterations).sum()),
        "converged_steps": int(sum(r.converged)),
        "timed_steps": len(r.iterations),
        "cg_residual_mean": float(np.mean(r.residuals)),
        "seconds_per_step": per_step,
        "ms_per_step": {k: 1e3 * v for k, v in per_step.items()},
        "speedup_vs_1_thread": speedup,
        "spmv_seconds_per_iteration": spmv_per_spmv,
        "pc_apply_seconds_per_iteration": per_iteration("pc_apply", PC_APPLY_EXTRA_PER_SOLVE),
        "solve_seconds_per_iteration": per_iteration("solve", PC_APPLY_EXTRA_PER_SOLVE),
    }
    if r.config.preconditioner == SPMV_PRECONDITIONER:
        out.update({
            "spmv_seconds_per_spmv": spmv_per_spmv,
            "spmv_speedup_vs_1_thread": statistics.median(spmv_ratios),
            "spmv_bytes": spmv_bytes[r.config.precision],
            "spmv_gbps": spmv_bytes[r.config.precision] / spmv_per_spmv * 1e-9,
        })
    out["blocks"] = [dict(b) for b in r.blocks]
    return out


def _add_bandwidth_fractions(scene: dict, triad: dict) -> None:
    for rows in scene["bandwidth"].values():
        for t, entry in rows.items():
            dram, cache = triad["dram"]["gbps"][t], triad["in_cache"]["gbps"][t]
            entry["triad_dram_gbps"] = dram
            entry["triad_in_cache_gbps"] = cache
            entry["fraction_of_triad_dram"] = entry["spmv_gbps"] / dram
            entry["fraction_of_triad_in_cache"] = entry["spmv_gbps"] / cache


def _targets(result: dict) -> list[dict]:
    """The issue's performance targets against this run's numbers (reported, never asserted)."""
    out = []
    threads = result["meta"]["threads"]
    scenes_ = result["scenes"]

    def add(name, value, op, goal, scene):
        ok = value >= goal if op == ">=" else value <= goal if op == "<=" else value < goal
        out.append({"target": name, "scene": scene, "value": value, "op": op, "goal": goal, "met": bool(ok)})

    large = scenes_["large_sheet"]
    if 2 in threads:
        s = large["threads"]["2"]["speedup_vs_1_thread"]
        add("full SpMV speedup 2 vs 1 thread (block_jacobi's product)",
            large["bandwidth"][DEFAULT_PRECISION]["2"]["speedup_vs_1_thread"], ">=", 1.8, "large_sheet")
        add("ssor 'spmv' phase (Aext product) speedup 2 vs 1 thread", s["spmv"], ">=", 1.8, "large_sheet")
        add("ssor pc_apply speedup 2 vs 1 thread", s["pc_apply"], ">=", 1.8, "large_sheet")
        add("ssor solve speedup 2 vs 1 thread", s["solve"], ">=", 1.7, "large_sheet")
    top = str(max(threads))
    # Converged solves only: on the large sheet CG runs to its iteration cap, so every
    # preconditioner does the same number of iterations (compare its residuals instead).
    for key in ("ribbon", "garment"):
        pcs = scenes_[key]["preconditioners"]
        ssor, glob, bj = (pcs[pc]["1"]["iterations_per_step"] for pc in ("ssor", "global_ssor", "block_jacobi"))
        add("ssor iterations / global_ssor iterations", ssor / glob, "<=", 1.3, key)
        add("ssor iterations / block_jacobi iterations", ssor / bj, "<=", 0.6, key)
        for t in sorted({"1", top}, key=int):
            add(
                f"ssor solve / block_jacobi solve ({t} thread{'s' if t != '1' else ''})",
                pcs["ssor"][t]["seconds_per_step"]["solve"] / pcs["block_jacobi"][t]["seconds_per_step"]["solve"],
                "<",
                1.0,
                key,
            )
    for t, entry in large["bandwidth"][DEFAULT_PRECISION].items():
        add(f"SpMV / triad (out of cache) bandwidth, {t} thread(s)", entry["fraction_of_triad_dram"], ">=", 0.6,
            "large_sheet")
        add(f"SpMV / triad (in cache) bandwidth, {t} thread(s)", entry["fraction_of_triad_in_cache"], ">=", 0.6,
            "large_sheet")
    return out


# --- report ---------------------------------------------------------------------------------------
def format_report(result: dict) -> str:
    meta, triad = result["meta"], result["triad"]
    threads = meta["threads"]
    top = str(max(threads))
    ends = sorted({"1", top}, key=int)
    flags = (", QUICK" if meta["quick"] else "") + (f", scale {meta['scale']:g}" if meta["scale"] != 1.0 else "")
    lines = [
        f"muslin bench solver  (muslin {meta['version']}, {meta['hardware_threads']} hardware threads, "
        f"threads {threads}{flags}; dt {meta['dt'] * 1e3:.3g} ms)",
        f"  {meta['timing_note']}",
        f"  {meta['phase_note']}",
    ]
    load = meta["load_average_1min"]
    if load["before"] is not None:
        busy = load["before"] > 0.5
        lines.append(
            f"  1-minute load average {load['before']:.2f} before, {load['after']:.2f} after"
            + ("  [WARNING: the machine was busy before the run; multi-thread numbers may suffer]" if busy else "")
        )

    def speedup_cell(value: float, ms: float, baseline: bool) -> str:
        return f"{ms:9.3f}       " if baseline else f"{ms:9.3f} ({value:4.2f})"

    for sc in result["scenes"].values():
        lines += ["", f"== {sc['label']}: {sc['vertices']:,} vertices, {sc['triangles']:,} triangles, "
                  f"{sc['pinned']} pinned, {sc['partitions']} partitions, {sc['matrix_blocks']:,} stored blocks; "
                  f"{sc['warmup_steps']} warm-up + {sc['blocks']} x {sc['steps_per_block']} timed steps"
                  + ("" if sc["identical_work_across_threads"] else "  [WARNING: work differed across threads]")]
        if sc["note"]:
            lines.append(f"   NOTE: {sc['note']}")
        lines.append(f"  thread scaling, default solver ({DEFAULT_PRECONDITIONER}, {DEFAULT_PRECISION}): "
                     "ms per step (speedup vs 1 thread)")
        lines.append(f"  {'threads':>7} {'CG it':>7} " + " ".join(f"{p:>16}" for p in PHASES))
        for t in threads:
            r = sc["threads"][str(t)]
            cells = [speedup_cell(r["speedup_vs_1_thread"][p], r["ms_per_step"][p], t == 1) for p in PHASES]
            lines.append(f"  {t:>7} {r['iterations_per_step']:>7.1f} " + " ".join(f"{c:>16}" for c in cells))
        bw = sc["bandwidth"][DEFAULT_PRECISION]
        lines.append(f"  full SpMV ({DEFAULT_PRECISION}, {SPMV_PRECONDITIONER}'s per-iteration product): "
                     + ", ".join(f"{t} thread(s) {1e6 * e['spmv_seconds']:.2f} us"
                                 + ("" if t == "1" else f" ({e['speedup_vs_1_thread']:.2f}x)")
                                 for t, e in bw.items()))

        lines.append(f"  preconditioners ({DEFAULT_PRECISION}): CG iterations per step (1 thread; identical at "
                     "any count), solve ms per step, us per iteration of pc_apply / spmv phase")
        head = " ".join(f"{'solve@' + t:>10} {'pc@' + t:>8} {'spmv@' + t:>8}" for t in ends)
        lines.append(f"  {'':>13} {'CG it':>7} {'vs ssor':>7} {'at cap':>6} {'residual':>9} {head}")
        for pc in PRECONDITIONERS:
            rows = sc["preconditioners"][pc]
            r1 = rows["1"]
            ratio = r1["iterations_per_step"] / sc["preconditioners"]["ssor"]["1"]["iterations_per_step"]
            cells = " ".join(
                f"{rows[t]['ms_per_step']['solve']:>10.3f} {1e6 * rows[t]['pc_apply_seconds_per_iteration']:>8.2f} "
                f"{1e6 * rows[t]['spmv_seconds_per_iteration']:>8.2f}"
                for t in ends
            )
            cap = f"{r1['steps_at_iteration_cap']}/{r1['timed_steps']}"
            lines.append(f"  {pc:>13} {r1['iterations_per_step']:>7.1f} {ratio:>7.2f} {cap:>6} "
                         f"{r1['cg_residual_mean']:>9.2e} {cells}")

        lines.append("  float32 vs float64: full SpMV us (block_jacobi), ssor solve ms per step and CG iterations")
        for t in ends:
            f32, f64 = sc["precision"]["float32"][t], sc["precision"]["float64"][t]
            lines.append(
                f"  {t:>2} thread(s): SpMV {1e6 * f32['spmv_seconds_per_spmv']:9.2f} / "
                f"{1e6 * f64['spmv_seconds_per_spmv']:9.2f} us ({f64['spmv_seconds_per_spmv'] / f32['spmv_seconds_per_spmv']:4.2f}x)"
                f"; solve {f32['ms_per_step']['solve']:9.3f} / {f64['ms_per_step']['solve']:9.3f} ms "
                f"({f64['seconds_per_step']['solve'] / f32['seconds_per_step']['solve']:4.2f}x)"
                f"; CG it {f32['iterations_per_step']:.1f} / {f64['iterations_per_step']:.1f}"
            )

        lines.append("  SpMV effective bandwidth (block_jacobi's full product) vs STREAM triad, same thread count")
        for p in PRECISIONS:
            for t, e in sc["bandwidth"][p].items():
                lines.append(
                    f"  {p} {t:>2} thread(s): {e['spmv_bytes'] / 1e6:7.2f} MB/SpMV in {1e6 * e['spmv_seconds']:9.2f} us "
                    f"= {e['spmv_gbps']:6.2f} GB/s = {e['fraction_of_triad_dram']:5.0%} of triad out of cache "
                    f"({e['triad_dram_gbps']:.1f}), {e['fraction_of_triad_in_cache']:5.0%} of triad in cache "
                    f"({e['triad_in_cache_gbps']:.1f})"
                )
    lines += ["", "== STREAM triad (GB/s, best of repeats and of two samples)"]
    for kind, label in (("dram", "out of cache"), ("in_cache", "in cache")):
        tr = triad[kind]
        lines.append(
            f"  {label:>12}: 3 x {tr['doubles_per_array']:,} doubles ({tr['bytes'] / 1e6:,.0f} MB): "
            + ", ".join(f"{t} thread(s) {g:.2f}" for t, g in tr["gbps"].items())
        )
    if "scaling" in result:
        lines += ["", "== " + solver_scaling.format_scaling(result["scaling"])]
    lines += ["", f"== targets (reported, not asserted): {TARGETS_TEXT}"]
    if meta["stand_in"]:
        lines.append("   (this run uses stand-in sizes: the large-sheet targets do not apply to it)")
    for tg in result["targets"]:
        lines.append(
            f"  [{'met' if tg['met'] else 'MISSED':>6}] {tg['scene']:>11}: {tg['target']}: "
            f"{tg['value']:.3g} {tg['op']} {tg['goal']:g}"
        )
    wall = meta.get("wall_seconds")
    if wall is not None:
        lines.append(f"wall time {wall:.1f} s")
    return "\n".join(lines)


# --- helpers --------------------------------------------------------------------------------------
def _load_average() -> float | None:
    try:
        return os.getloadavg()[0]
    except (AttributeError, OSError):  # not on this platform
        return None


def _version() -> str:
    try:
        from importlib.metadata import version

        return version("muslin")
    except Exception:  # running from a source tree
        return "unknown"



def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {value}")
    return value
