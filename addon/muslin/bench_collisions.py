"""`muslin bench collisions`: collision-handling time and thread scaling on the paper's two scenes.

    muslin bench collisions [--quick] [--json PATH] [--threads N [N ...]]

Scenes (paper sec. 6.1, `muslin.scenes`):

    dress    `scenes.dress` (~4,500 vertices) draping on `scenes.mannequin` (~27,000 vertices), 1 s
    ribbon   `scenes.ribbon_planes`: the 0.05 m x 2.00 m ribbon (4,147 vertices) falling onto two
             inclined planes and the floor, 5.5 s

Part 1, the simulator: one `muslin.Simulator` per thread count, stepped frame by frame in lockstep
(order rotating each frame so load from other processes hits all alike). Reported per thread count:
ms per step of "coll_handling" and its parts (refit, traversal, response) and of the whole step,
and speedups vs 1 thread (same work: results are identical for any thread count). Over time (per
frame, from the 1-thread run): coll_handling ms/step, proximity contacts and CCD impacts per step.

Part 2, split strategies. The Simulator does not expose the traversal's split strategy (its
SimulatorParams have none), so the strategies are measured directly on the detection layer, on the
same states: after every substep of the 1-thread run, a k-DOP hierarchy of the cloth is refitted
(margin = collider thickness) and traversed with `_engine.candidate_pairs_self` (ribbon:
self-collision candidates, which the paper's Fig. 2 is about) or `_engine.candidate_pairs`
(dress vs body) for every strategy (leftmost, randomized, work_estimate) x thread count, each with
its own WorkEstimate carried from step to step. Reported: traversal ms per pass, speedup vs 1
thread of the same strategy, tasks per pass, and over time the work-estimate error
(estimated - actual) / actual of the work_estimate runs (the paper's Fig. 2; the per node pair
error beside it). Self-collision response is not in the engine yet, so the ribbon passes through
itself; the candidate counts are those of that motion.

`run(args)` is the command; `measure(...)` returns the JSON document.
"""

from __future__ import annotations

import argparse
import platform
from pathlib import Path

import numpy as np

from . import scenes
from .bench_common import make_logger, run_and_report

__all__ = ["add_arguments", "run", "measure", "STRATEGIES", "COLL_PHASES"]

STRATEGIES = ("leftmost", "randomized", "work_estimate")
COLL_PHASES = ("coll_handling", "coll_refit", "coll_traversal", "coll_response", "step")
FRAMES_PER_SECOND, SUBSTEPS = 24, 10
THICKNESS_M = 0.005
SCENE_FRAMES = {"dress": 24, "ribbon": 132}  # 1 s and 5.5 s
QUICK_FRAMES = {"dress": 4, "ribbon": 24}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--quick", action="store_true",
                        help="a few frames of each scene instead of the paper's 1 s and 5.5 s")
    parser.add_argument("--json", type=Path, default=None, metavar="PATH", help="also write every number to PATH")
    parser.add_argument("--threads", type=_positive_int, nargs="+", default=None, metavar="N",
                        help="thread counts (1 is always added; default: 1..cores)")
    parser.add_argument("--frames", type=_positive_int, default=None, metavar="F",
                        help="frames per scene (default: 24 for the dress, 132 for the ribbon; fewer with --quick)")
    # Hidden: scales vertex counts so a smoke test runs in seconds. Not the benchmark's numbers below 1.
    parser.add_argument("--scale", type=float, default=1.0, help=argparse.SUPPRESS)


def run(args: argparse.Namespace) -> int:
    from . import _engine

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
    from . import _engine

    threads = sorted({1, *threads})
    result = {"meta": {"threads": threads, "quick": bool(quick), "scale": scale, "substeps": SUBSTEPS,
                       "dt": 1.0 / (FRAMES_PER_SECOND * SUBSTEPS), "hardware_threads": _engine.hardware_threads(),
                       "machine": platform.machine(), "python": platform.python_version(),
                       "strategy_in_simulator": False},
              "scenes": {}}
    for key in ("dress", "ribbon"):
        n_frames = frames or (QUICK_FRAMES if quick else SCENE_FRAMES)[key]
        data = build_scene(key, scale)
        v, t, pinned = data["cloth"]
        sims = {}
        for th in threads:
            cloth = muslin.Cloth(v, t, material="cotton", pinned=pinned, name=key)
            colliders = [muslin.Collider(cv, ct, thickness_m=THICKNESS_M, friction=data["friction"], name=name)
                         for cv, ct, name in data["colliders"]]
            sims[th] = muslin.Simulator(cloth, colliders=colliders, dt=result["meta"]["dt"], substeps=SUBSTEPS,
                                        threads=th)
        log(f"{key}: cloth {len(v)} vertices, colliders {sum(len(c[0]) for c in data['colliders'])} vertices, "
            f"{n_frames} frames, threads {threads}")
        # Detection-layer runs of every strategy x threads on the 1-thread simulator's states.
        cloth_bvh = _engine.KDopBvh(v, t)
        body_bvh = None
        if key == "dress":
            cv, ct, _ = data["colliders"][0]
            body_bvh = _engine.KDopBvh(cv, ct)
            body_bvh.refit(cv, margin_m=0.0)
        configs = [(s, th) for s in STRATEGIES for th in threads]
        estimates = {c: _engine.WorkEstimate() for c in configs}
        strat = {c: {"seconds": [], "tasks": [], "estimate_error": [], "node_estimate_error": [], "pairs": []}
                 for c in configs}
        actual_work = []
        per_frame = {th: {p: [] for p in COLL_PHASES} for th in threads}
        over_time = {"time_s": [], "contacts_per_step": [], "ccd_impacts_per_step": [], "coll_handling_ms_per_step": [],
                     "estimate_error": [], "node_estimate_error": [], "candidate_pairs": []}
        for frame in range(n_frames):
            order = threads[frame % len(threads):] + threads[:frame % len(threads)]
            frame_err, frame_node_err, frame_pairs = [], [], []
            for th in order:
                sim = sims[th]
                before = sim.stats()
                if th != 1:
                    sim.advance_frame()
                else:
                    for _ in range(SUBSTEPS):
                        sim.step()
                        x = np.array(sim.positions(0))
                        cloth_bvh.refit(x, margin_m=THICKNESS_M)
                        for c in configs:
                            s_name, s_threads = c
                            strategy = getattr(_engine.SplitStrategy, s_name)
                            if body_bvh is None:
                                pairs, st = _engine.candidate_pairs_self(cloth_bvh, estimates[c], strategy, s_threads)
                            else:
                                pairs, st = _engine.candidate_pairs(cloth_bvh, body_bvh, estimates[c], strategy, s_threads)
                            rec = strat[c]
                            rec["seconds"].append(st["traversal_seconds"])
                            rec["tasks"].append(st["tasks"])
                            rec["estimate_error"].append(st["estimate_error"])
                            rec["node_estimate_error"].append(st["node_estimate_error"])
                            if c == ("work_estimate", 1):
                                frame_err.append(st["estimate_error"])
                                frame_node_err.append(st["node_estimate_error"])
                                frame_pairs.append(len(pairs))
                                actual_work.append(st["actual_work"])
                after = sim.stats()
                for p in COLL_PHASES:
                    per_frame[th][p].append(after[f"total_{p}"] - before[f"total_{p}"])
                if th == 1:
                    over_time["time_s"].append(sim.time)
                    over_time["contacts_per_step"].append((after["total_contacts"] - before["total_contacts"]) / SUBSTEPS)
                    over_time["ccd_impacts_per_step"].append(
                        (after["total_ccd_impacts"] - before["total_ccd_impacts"]) / SUBSTEPS)
                    over_time["coll_handling_ms_per_step"].append(
                        1e3 * (after["total_coll_handling"] - before["total_coll_handling"]) / SUBSTEPS)
            over_time["estimate_error"].append(float(np.mean(np.abs(frame_err[1:] if frame == 0 else frame_err))))
            over_time["node_estimate_error"].append(
                float(np.mean(frame_node_err[1:] if frame == 0 else frame_node_err)))
            over_time["candidate_pairs"].append(float(np.mean(frame_pairs)))
        steps = n_frames * SUBSTEPS
        sim_rows = {}
        for th in threads:
            ms = {p: 1e3 * sum(per_frame[th][p]) / steps for p in COLL_PHASES}
            sim_rows[str(th)] = {"ms_per_step": ms,
                                 "speedup_vs_1_thread": {p: _ratio(sum(per_frame[1][p]), sum(per_frame[th][p]))
                                                         for p in COLL_PHASES},
                                 "coll_share_of_step": _ratio(ms["coll_handling"], ms["step"])}
        strat_rows = {}
        for s_name in STRATEGIES:
            strat_rows[s_name] = {}
            base = np.sum(strat[(s_name, 1)]["seconds"][1:])
            for th in threads:
                rec = strat[(s_name, th)]
                secs = np.asarray(rec["seconds"][1:])  # the first pass has no estimate
                errors = np.abs(np.asarray(rec["estimate_error"][1:]))
                strat_rows[s_name][str(th)] = {
                    "traversal_ms_per_pass": 1e3 * float(secs.mean()) if len(secs) else 0.0,
                    "speedup_vs_1_thread": _ratio(base, float(secs.sum())),
                    "tasks_per_pass": float(np.mean(rec["tasks"])),
                    "mean_abs_estimate_error": float(errors.mean()) if len(errors) else 0.0,
                    "max_abs_estimate_error": float(errors.max()) if len(errors) else 0.0,
                    "mean_node_estimate_error": float(np.mean(rec["node_estimate_error"][1:] or [0.0])),
                }
        result["scenes"][key] = {
            "cloth_vertices": int(len(v)),
            "collider_vertices": int(sum(len(c[0]) for c in data["colliders"])),
            "frames": n_frames, "steps": steps,
            "detection": "cloth self (candidate_pairs_self)" if key == "ribbon" else "cloth vs body (candidate_pairs)",
            "threads": sim_rows, "strategies": strat_rows, "over_time": over_time,
            "mean_actual_work_per_pass": float(np.mean(actual_work)) if actual_work else 0.0,
        }
    return result


def format_report(result: dict) -> str:
    lines = []
    meta = result["meta"]
    lines.append(f"muslin bench collisions: threads {meta['threads']}, {meta['hardware_threads']} hardware threads"
                 + (f", SCALE {meta['scale']} (not the benchmark's sizes)" if meta["scale"] != 1.0 else "")
                 + (" --quick" if meta["quick"] else ""))
    for key, sc in result["scenes"].items():
        lines.append("")
        lines.append(f"== {key}: cloth {sc['cloth_vertices']} vertices, colliders {sc['collider_vertices']} vertices, "
                     f"{sc['frames']} frames ({sc['steps']} steps)")
        lines.append("simulator thread scaling (ms per step; speedup vs 1 thread):")
        lines.append(f"  {'threads':>7} " + " ".join(f"{p:>22}" for p in COLL_PHASES) + "  coll share")
        for th, row in sc["threads"].items():
            cells = " ".join(f"{row['ms_per_step'][p]:10.3f} ({row['speedup_vs_1_thread'][p]:5.2f}x)   "
                             for p in COLL_PHASES)
            lines.append(f"  {th:>7} {cells} {row['coll_share_of_step']:6.1%}")
        lines.append(f"split strategies on the detection layer, {sc['detection']}, one pass per step "
                     f"(~{sc['mean_actual_work_per_pass']:.0f} tests per pass):")
        lines.append(f"  {'strategy':<14}{'threads':>7} {'ms/pass':>9} {'speedup':>8} {'tasks':>8} "
                     f"{'|est err| mean':>15} {'max':>8} {'node err':>9}")
        for s_name, rows in sc["strategies"].items():
            for th, row in rows.items():
                lines.append(f"  {s_name:<14}{th:>7} {row['traversal_ms_per_pass']:9.3f} "
                             f"{row['speedup_vs_1_thread']:7.2f}x {row['tasks_per_pass']:8.1f} "
                             f"{row['mean_abs_estimate_error']:14.2%} {row['max_abs_estimate_error']:8.2%} "
                             f"{row['mean_node_estimate_error']:8.2%}")
        ot = sc["over_time"]
        lines.append("over time (1 thread): t, contacts/step, CCD impacts/step, coll_handling ms/step, "
                     "candidate pairs, work-estimate error (Fig. 2), node error")
        every = max(1, len(ot["time_s"]) // 12)
        for k in range(0, len(ot["time_s"]), every):
            lines.append(f"  {ot['time_s'][k]:5.2f} s {ot['contacts_per_step'][k]:8.1f} {ot['ccd_impacts_per_step'][k]:7.1f} "
                         f"{ot['coll_handling_ms_per_step'][k]:9.3f} {ot['candidate_pairs'][k]:9.0f} "
                         f"{ot['estimate_error'][k]:8.2%} {ot['node_estimate_error'][k]:8.2%}")
    return "\n".join(lines)


def _ratio(a: float, b: float) -> float:
    return float(a / b) if b > 0 else 0.0


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value
