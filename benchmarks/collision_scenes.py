"""coll_handling per step, its parts and the pair funnel on issue 13's three scenes, from a saved state or from the start.

    python benchmarks/collision_scenes.py SCENE FRAMES THREADS [--state-frame F] [--save-at F ...] [--positions OUT.npy]

SCENE: ribbon (`scenes.ribbon_planes`), dress (`scenes.dress` on `scenes.mannequin`), body (an 81 x 81 sheet, 6,561
vertices, dropped on the mannequin: the garment on a body), all as in `muslin bench collisions` (cotton, dt = 1/240 s,
10 substeps).  --save-at F writes the simulator state after frame F to state_SCENE_F.pkl (1 run from the start);
--state-frame F restores that file and runs FRAMES frames after it, so a late, piled-up ribbon frame is measured without
re-running the fall.  Prints ms per step of the step, coll_handling and its parts, and per step the self contacts,
impacts, candidate pairs (leaf_tests) and exact tests.  Compare two builds by running this alternately with each one's
Python, and --positions to check they end bit-identical (docs/benchmarks.md, "Collision response and k-DOP overlap tests").
"""
import argparse
import pickle
import time

import numpy as np

import muslin
from muslin import scenes
from muslin.bench.collisions import CONTACT_DISTANCE_M, build_scene


def scene_data(key):
    if key != "body":
        return build_scene(key, 1.0)
    s = scenes.sheet_over_mannequin()
    body = s["colliders"][0]
    return {"cloth": (s["vertices"], s["triangles"], None),
            "colliders": [(body["vertices"], body["triangles"], body["name"])], "friction": body["friction"]}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("scene", choices=["ribbon", "dress", "body"])
    ap.add_argument("frames", type=int)
    ap.add_argument("threads", type=int)
    ap.add_argument("--state-frame", type=int, default=0)
    ap.add_argument("--save-at", type=int, nargs="*", default=[])
    ap.add_argument("--positions", default=None)
    args = ap.parse_args()
    data = scene_data(args.scene)
    v, t, pinned = data["cloth"]
    cloth = muslin.Cloth(v, t, material="cotton", pinned=pinned)
    colliders = [muslin.Collider(cv, ct, contact_distance_m=CONTACT_DISTANCE_M, friction=data["friction"], name=n)
                 for cv, ct, n in data["colliders"]]
    sim = muslin.Simulator(cloth, colliders=colliders, dt=1 / 240, substeps=10, threads=args.threads)
    if args.state_frame:
        with open(f"state_{args.scene}_{args.state_frame}.pkl", "rb") as fh:
            sim.restore_state(pickle.load(fh))
    before = sim.stats()
    start = time.perf_counter()
    for frame in range(args.state_frame + 1, args.state_frame + args.frames + 1):
        sim.advance_frame()
        if frame in args.save_at:
            with open(f"state_{args.scene}_{frame}.pkl", "wb") as fh:
                pickle.dump(sim.state(), fh)
    wall = time.perf_counter() - start
    after, steps = sim.stats(), args.frames * sim.substeps

    def per_step(key):
        return (after["total_" + key] - before.get("total_" + key, 0)) / steps

    ms = {k: 1e3 * per_step(k) for k in ("step", "coll_handling", "coll_refit", "coll_traversal", "coll_response")}
    print(f"{args.scene} frames {args.state_frame + 1}-{args.state_frame + args.frames}, {args.threads} thread(s), "
          f"{getattr(muslin._engine, 'kdop_overlap_kernel', 'scalar')} k-DOP test: step {ms['step']:.2f} ms, coll_handling "
          f"{ms['coll_handling']:.2f} ({100 * ms['coll_handling'] / ms['step']:.0f}% of the step; refit "
          f"{ms['coll_refit']:.2f}, traversal {ms['coll_traversal']:.2f}, response {ms['coll_response']:.3f}) ms/step; "
          f"per step: self contacts {per_step('self_contacts'):.0f}, impacts {per_step('impacts'):.0f}, candidate pairs "
          f"{per_step('leaf_tests'):.0f}, exact tests {per_step('exact_tests'):.0f}; wall {wall:.1f} s", flush=True)
    if args.positions:
        np.save(args.positions, sim.positions())


if __name__ == "__main__":
    main()
