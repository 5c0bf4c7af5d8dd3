"""Measures k-DOP hierarchies with K = 18 and K = 26 on a crumpled cloth (self) and cloth vs sphere.

Reports per K: refit, self and collider detection times (minimum over interleaved repeats) (traversal with leaf tests),
the traversals alone (candidate pairs: k-DOP overlap tests and the pair list, no leaf tests), BV tests and leaf tests,
and which overlap test the build uses (`kdop_overlap_kernel`: "avx2" or "scalar"; absent before it existed).  Compare two
builds by running this alternately with each one's Python (docs/benchmarks.md, "SIMD k-DOP overlap tests").
Usage: python benchmarks/bench_kdop.py [--n 64] [--threads 1] [--repeat 7]
"""
import argparse
import json
import time

import numpy as np

from muslin import _engine as E


def grid(n):
    u, v = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    T = np.r_[np.c_[a, b, c], np.c_[b, d, c]].astype(np.int32)
    return u.ravel(), v.ravel(), T


def sphere(n, radius, center):
    th, ph = np.meshgrid(np.linspace(0.05, np.pi - 0.05, n), np.linspace(0, 2 * np.pi, n, endpoint=False))
    X = np.c_[np.sin(th).ravel() * np.cos(ph).ravel(), np.sin(th).ravel() * np.sin(ph).ravel(), np.cos(th).ravel()]
    idx = np.arange(n * n).reshape(n, n)
    nxt = np.roll(idx, -1, axis=0)
    a, b, c, d = idx[:, :-1].ravel(), idx[:, 1:].ravel(), nxt[:, :-1].ravel(), nxt[:, 1:].ravel()
    T = np.r_[np.c_[a, b, c], np.c_[b, d, c]].astype(np.int32)
    return radius * X + center, T


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=64)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    u, v, T = grid(args.n)
    # Draped in folds: a cloth lying over a sphere with waves that bring layers within thickness.
    X0 = np.c_[u, v, 0.35 + 0.08 * np.sin(9 * u) * np.cos(7 * v) - 0.3 * ((u - 0.5) ** 2 + (v - 0.5) ** 2)]
    X0[:, 0] += 0.12 * np.sin(5 * v)
    X1 = X0 + [0.0, 0.0, -0.01] + 0.002 * np.sin(13 * X0[:, [1, 2, 0]])
    S, ST = sphere(48, 0.3, np.array([0.5, 0.5, 0.0]))
    thickness = 0.01
    prim, sprim = E.MeshPrimitives(T), E.MeshPrimitives(ST)
    results = {}
    setups = {name: (cls(X0, T), cls(S, ST)) for name, cls in (("k18", E.KDopBvh), ("k26", E.KDopBvh26))}
    times = {name: {"refit": [], "self": [], "collider": [], "self_traversal": [], "collider_traversal": []}
             for name in setups}
    # Interleaved repeats and the minimum: this machine is shared, so medians drift between runs.
    for _ in range(args.repeat):
        for name, (cloth, ball) in setups.items():
            times_k = times[name]
            t = time.perf_counter()
            cloth.refit(X0, X1, margin_m=thickness / 2, threads=args.threads)
            ball.refit(S, S, margin_m=thickness / 2, threads=args.threads)
            times_k["refit"].append(time.perf_counter() - t)
            t = time.perf_counter()
            out_s = E.detect_self_contacts(prim, cloth, X0, thickness, "continuous", E.WorkEstimate(), vertices_end=X1,
                                           threads=args.threads)
            times_k["self"].append(time.perf_counter() - t)
            t = time.perf_counter()
            out_c = E.detect_contacts(prim, cloth, X0, sprim, ball, S, thickness, "continuous", E.WorkEstimate(),
                                      vertices_a_end=X1, vertices_b_end=S, threads=args.threads)
            times_k["collider"].append(time.perf_counter() - t)
            t = time.perf_counter()
            E.candidate_pairs_self(cloth, E.WorkEstimate(), threads=args.threads)
            times_k["self_traversal"].append(time.perf_counter() - t)
            t = time.perf_counter()
            E.candidate_pairs(cloth, ball, E.WorkEstimate(), threads=args.threads)
            times_k["collider_traversal"].append(time.perf_counter() - t)
            results[name] = {
                **{f"{k}_ms": 1e3 * float(np.min(v)) for k, v in times[name].items()},
                "self_bv_tests": out_s["stats"]["bv_tests"], "self_leaf_tests": out_s["stats"]["leaf_tests"],
                "self_contacts": len(out_s["vt"]["toi"]) + len(out_s["ee"]["toi"]),
                "collider_bv_tests": out_c["stats"]["bv_tests"], "collider_leaf_tests": out_c["stats"]["leaf_tests"],
                "collider_contacts": len(out_c["vt"]["toi"]) + len(out_c["tv"]["toi"]) + len(out_c["ee"]["toi"]),
            }
    print(json.dumps({"triangles": int(len(T)), "threads": args.threads,
                      "kdop_overlap_kernel": getattr(E, "kdop_overlap_kernel", "scalar (before the AVX2 test)"),
                      **results}, indent=1))


if __name__ == "__main__":
    main()
