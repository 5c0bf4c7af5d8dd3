"""`muslin bench collisions`: collision-handling time and thread scaling on the paper's two scenes.

    muslin bench collisions [--quick] [--json PATH] [--threads N [N ...]]

Scenes (paper sec. 6.1, `muslin.scenes`):

    dress    `scenes.dress` (~4,500 vertices) draping on `scenes.mannequin` (~27,000 vertices), 1 s
    ribbon   `scenes.ribbon_planes`: the 0.05 m x 2.00 m ribbon (4,147 vertices) falling onto two
             inclined planes and the floor, 5.5 s

Every (split strategy x thread count) gets its own `muslin.Simulator` at default settings
(self-collision on, `collision_strategy=...`), all stepped frame by frame in lockstep (the order
rotating each frame so load from other processes hits all alike). Reported per strategy and thread
count: ms per step of "coll_handling" and its parts (refit, traversal, response) and of the whole
step, speedups vs 1 thread of the same strategy, each strategy's coll_handling time relative to
"randomized", and OpenMP tasks per step. Results do not depend on the strategy or the thread count;
the benchmark checks that all runs end with identical positions. Over time (per frame, from the
work_estimate 1-thread run): coll_handling ms/step, collider contacts, self contacts and CCD impacts
per step, and the work-estimate error (estimated - actual) / actual of the frame's full traversals
(the paper's Fig. 2), with its median over the run. The pair funnel per step (work_estimate, 1
thread): candidate triangle pairs the traversals hand to the leaf tests, exact vertex-triangle and
edge-edge tests, pairs the filters drop, CCD impacts, contacts kept, and refits of the one shared
cloth hierarchy.  The same funnel and coll_handling of one more 1-thread run with curvature culling
off (`self_curvature_culling=False`) show the candidate counts before and after the culling.

`run(args)` is the command; `measure(...)` returns the JSON document.
"""

from __future__ import annotations

import argparse
import platform
from pathlib import Path

import numpy as np

from .. import scenes
from ..simulation import collider_default
from .common import make_logger, run_and_report, positive_int

__all__ = ["add_arguments", "run", "measure", "STRATEGIES", "COLL_PHASES"]

STRATEGIES = ("leftmost", "randomized", "work_estimate")
COLL_PHASES = ("coll_handling", "coll_refit", "coll_traversal", "coll_response", "step")
# Stats of the pair funnel, in order: traversal candidates (less culled regions and plane-separated pairs) ->
# exact tests -> filtered -> impacts/contacts.
FUNNEL = {"candidate_pairs": "leaf_tests", "culled_regions": "culled_regions", "separated_pairs": "separated_pairs",
          "exact_tests": "exact_tests", "filtered_pairs": "filtered_pairs",
          "impacts": "impacts", "contacts": "contacts", "self_contacts": "self_contacts", "cloth_refits": "cloth_refits"}
FRAMES_PER_SECOND, SUBSTEPS = 24, 10
CONTACT_DISTANCE_M = collider_default("contact_distance_m")
SCENE_FRAMES = {"dress": 24, "ribbon": 132}  # 1 s and 5.5 s
QUICK_FRAMES = {"dress": 4, "ribbon": 24}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--quick", action="store_true",
                        help="a few frames of each scene instead of the paper's 1 s and 5.5 s")
    parser.add_argument("--json", type=Path, default=None, metavar="PATH", help="also write every number to PATH")
    parser.add_argument("--threads", type=positive_int, nargs="+", default=None, metavar="N",
                        help="thread counts (1 is always added; default: 1..cores)")
    parser.add_argument("--frames", type=positive_int, default=None, metavar="F",
                        help="frames per scene (default: 24 for the dress, 132 for the ribbon; fewer with --quick)")
    # Hidden: scales vertex counts so a smoke test runs in seconds. Not the benchmark's numbers below 1.
    parser.add_argument("--scale", type=float, default=1.0, help=argparse.SUPPRESS)


def run(args: argparse.Namespace) -> int:
    from .. import _engine

    cores = _engine.hardware_threads()
    threads = sorted({1, *(args.threads or range(1, cores + 1))})
    return run_and_report("collisions", args, format_report=format_report, measure=lambda: measure(
        threads, quick=args.quick, scale=args.scale, frames=args.frames, log=_log))


_log = make_logger("collisions")


def build_scene(key: str, scale: float) -> dict:
    """Cloth and colliders of scene `key` as plain data: dict(cloth=(v, t, pinned), colliders=[(v, t, name)])."""
    if key == "dress":
        body = scenes.mannequin(max(300, int(27000 * scale)))
        d = scenes.dress(body, max(100, int(4500 * scale)))
        return {"cloth": (d["vertices"], d["triangles"], d["pinned"]),
                "colliders": [(body["vertices"], body["triangles"], "mannequin")], "friction": 0.5}
    s = scenes.ribbon_planes(nx=max(3, round(11 * min(1.0, scale ** 0.5))), ny=max(10, round(377 * scale ** 0.5)))
    return {"cloth": (s["vertices"], s["triangles"], s["pinned"]),
            "colliders": [(c["vertices"], c["triangles"], c["name"]) for c in s["colliders"]],
            "friction": s["colliders"][0]["friction"]}


def measure(threads, quick=False, scale=1.0, frames=None, log=lambda m: None) -> dict:
    import muslin
    from .. import _engine

    threads = sorted({1, *threads})
    result = {"meta": {"threads": threads, "quick": bool(quick), "scale": scale, "substeps": SUBSTEPS,
                       "dt": 1.0 / (FRAMES_PER_SECOND * SUBSTEPS), "hardware_threads": _engine.hardware_threads(),
                       "machine": platform.machine(), "python": platform.python_version(),
                       "kdop_overlap_kernel": _engine.kdop_overlap_kernel,
                       "strategies": list(STRATEGIES)},
              "scenes": {}}
    configs = [(s, th) for s in STRATEGIES for th in threads]
    for key in ("dress", "ribbon"):
        n_frames = frames or (QUICK_FRAMES if quick else SCENE_FRAMES)[key]
        data = build_scene(key, scale)
        v, t, pinned = data["cloth"]
        sims = {}
        for strategy, th in configs:
            cloth = muslin.Cloth(v, t, material="cotton", pinned=pinned, name=key)
            colliders = [muslin.Collider(cv, ct, contact_distance_m=CONTACT_DISTANCE_M, friction=data["friction"], name=name)
                         for cv, ct, name in data["colliders"]]
            sims[strategy, th] = muslin.Simulator(cloth, colliders=colliders, dt=result["meta"]["dt"],
                                                  substeps=SUBSTEPS, threads=th, collision_strategy=strategy)
        # Before the curvature culling: the same scene with it off, funnel and time only.
        cloth = muslin.Cloth(v, t, material="cotton", pinned=pinned, name=key)
        colliders = [muslin.Collider(cv, ct, contact_distance_m=CONTACT_DISTANCE_M, friction=data["friction"], name=name)
                     for cv, ct, name in data["colliders"]]
        unculled = muslin.Simulator(cloth, colliders=colliders, dt=result["meta"]["dt"], substeps=SUBSTEPS, threads=1,
                                    self_curvature_culling=False)
        log(f"{key}: cloth {len(v)} vertices, colliders {sum(len(c[0]) for c in data['colliders'])} vertices, "
            f"{n_frames} frames, strategies {list(STRATEGIES)} x threads {threads}")
        totals = {c: {p: 0.0 for p in COLL_PHASES + ("traversal_tasks",)} for c in configs}
        over_time = {"time_s": [], "contacts_per_step": [], "self_contacts_per_step": [], "ccd_impacts_per_step": [],
                     "self_impacts_per_step": [], "coll_handling_ms_per_step": [], "estimate_error": []}
        reference = ("work_estimate", 1)
        funnel = {name: 0 for name in FUNNEL}
        for frame in range(n_frames):
            shift = frame % len(configs)
            for c in configs[shift:] + configs[:shift]:
                sim = sims[c]
                before = sim.stats()
                sim.advance_frame()
                after = sim.stats()
                delta = {k: after[f"total_{k}"] - before[f"total_{k}"] for k in
                         COLL_PHASES + ("traversal_tasks", "contacts", "self_contacts", "ccd_impacts", "self_impacts",
                                        "estimated_work", "estimated_actual_work", *FUNNEL.values())}
                for p in totals[c]:
                    totals[c][p] += delta[p]
                if c == reference:
                    for name, stat in FUNNEL.items():
                        funnel[name] += delta[stat]
                    over_time["time_s"].append(sim.time)
                    for name in ("contacts", "self_contacts", "ccd_impacts", "self_impacts"):
                        over_time[f"{name}_per_step"].append(delta[name] / SUBSTEPS)
                    over_time["coll_handling_ms_per_step"].append(1e3 * delta["coll_handling"] / SUBSTEPS)
                    actual = delta["estimated_actual_work"]
                    over_time["estimate_error"].append(
                        (delta["estimated_work"] - actual) / actual if actual > 0 else None)
            unculled.advance_frame()
            if frame % max(1, n_frames // 6) == 0:
                log(f"{key}: frame {frame + 1}/{n_frames}")
        steps = n_frames * SUBSTEPS
        strategy_rows = {}
        for strategy in STRATEGIES:
            rows = {}
            for th in threads:
                tot = totals[strategy, th]
                ms = {p: 1e3 * tot[p] / steps for p in COLL_PHASES}
                rows[str(th)] = {
                    "ms_per_step": ms,
                    "speedup_vs_1_thread": {p: _ratio(totals[strategy, 1][p], tot[p]) for p in COLL_PHASES},
                    "coll_handling_vs_randomized": _ratio(tot["coll_handling"], totals["randomized", th]["coll_handling"]),
                    "tasks_per_step": tot["traversal_tasks"] / steps,
                    "coll_share_of_step": _ratio(ms["coll_handling"], ms["step"]),
                }
            strategy_rows[strategy] = rows
        final = {c: np.array(sims[c].positions(0)) for c in configs}
        identical = all(np.array_equal(final[c], final[reference]) for c in configs)
        errors = [abs(e) for e in over_time["estimate_error"] if e is not None]
        result["scenes"][key] = {
            "cloth_vertices": int(len(v)),
            "collider_vertices": int(sum(len(c[0]) for c in data["colliders"])),
            "frames": n_frames, "steps": steps,
            "strategies": strategy_rows, "over_time": over_time,
            "funnel_per_step": {name: funnel[name] / steps for name in FUNNEL},
            "unculled_funnel_per_step": {name: unculled.stats()[f"total_{stat}"] / steps for name, stat in FUNNEL.items()},
            "unculled_coll_handling_ms_per_step": 1e3 * unculled.stats()["total_coll_handling"] / steps,
            "median_abs_estimate_error": float(np.median(errors)) if errors else None,
            "identical_results": bool(identical),
        }
    return result


def format_report(result: dict) -> str:
    lines = []
    meta = result["meta"]
    lines.append(f"muslin bench collisions: threads {meta['threads']}, {meta['hardware_threads']} hardware threads, "
                 f"{meta.get('kdop_overlap_kernel', 'scalar')} k-DOP overlap test"
                 + (f", SCALE {meta['scale']} (not the benchmark's sizes)" if meta["scale"] != 1.0 else "")
                 + (" --quick" if meta["quick"] else ""))
    for key, sc in result["scenes"].items():
        lines.append("")
        lines.append(f"== {key}: cloth {sc['cloth_vertices']} vertices, colliders {sc['collider_vertices']} vertices, "
                     f"{sc['frames']} frames ({sc['steps']} steps); all runs identical: "
                     f"{'yes' if sc['identical_results'] else 'NO'}")
        lines.append("ms per step (speedup vs 1 thread of the same strategy); coll_handling vs randomized; tasks/step:")
        lines.append(f"  {'strategy':<14}{'threads':>7} " + " ".join(f"{p:>22}" for p in COLL_PHASES)
                     + "  vs rand  tasks  coll share")
        for strategy, rows in sc["strategies"].items():
            for th, row in rows.items():
                cells = " ".join(f"{row['ms_per_step'][p]:10.3f} ({row['speedup_vs_1_thread'][p]:5.2f}x)   "
                                 for p in COLL_PHASES)
                lines.append(f"  {strategy:<14}{th:>7} {cells} {row['coll_handling_vs_randomized']:6.2f} "
                             f"{row['tasks_per_step']:6.1f} {row['coll_share_of_step']:6.1%}")
        fn = sc["funnel_per_step"]
        lines.append("pairs per step (work_estimate, 1 thread): " + ", ".join(
            f"{name.replace('_', ' ')} {fn[name]:,.1f}" for name in FUNNEL))
        before = sc["unculled_funnel_per_step"]
        culled_ms = sc["strategies"]["work_estimate"]["1"]["ms_per_step"]["coll_handling"]
        lines.append(f"curvature culling (1 thread), off -> on: candidate pairs {before['candidate_pairs']:,.1f} -> "
                     f"{fn['candidate_pairs']:,.1f}, exact tests {before['exact_tests']:,.1f} -> {fn['exact_tests']:,.1f}, "
                     f"coll_handling {sc['unculled_coll_handling_ms_per_step']:.3f} -> {culled_ms:.3f} ms/step")
        ot = sc["over_time"]
        median = sc["median_abs_estimate_error"]
        lines.append("over time (work_estimate, 1 thread): t, contacts/step, self contacts/step, CCD impacts/step, "
                     "self impacts/step, coll_handling ms/step, work-estimate error (Fig. 2); median |error| "
                     + ("n/a" if median is None else f"{median:.2%}"))
        every = max(1, len(ot["time_s"]) // 12)
        for k in range(0, len(ot["time_s"]), every):
            err = ot["estimate_error"][k]
            lines.append(f"  {ot['time_s'][k]:5.2f} s {ot['contacts_per_step'][k]:8.1f} {ot['self_contacts_per_step'][k]:9.1f} "
                         f"{ot['ccd_impacts_per_step'][k]:7.1f} {ot['self_impacts_per_step'][k]:7.1f} "
                         f"{ot['coll_handling_ms_per_step'][k]:9.3f} " + ("     n/a" if err is None else f"{err:8.2%}"))
    return "\n".join(lines)


def _ratio(a: float, b: float) -> float:
    return float(a / b) if b > 0 else 0.0

