"""`muslin bench fidelity`: does a bending stiffness B mean what it says?

The heavy cantilever (a strip clamped horizontally, sagging under its own weight; FABRICS.md): its
tip-drop-to-reach ratio H/W depends only on Gamma = rho g L^3 / B, with exact values from the
elastica (REFERENCE_H_OVER_W; small Gamma: Gamma / 8).  Each strip is solved statically (Newton on
the engine's full nonlinear elastic energy plus gravity, load-stepped, through
``Simulator.elastic_energy / elastic_forces / stiffness``) on several triangulations: checker
(alternating diagonals), one-way (one diagonal), equilateral, and strips cut at 45 degrees from a
checker or one-way grid, each at two resolutions.  The table prints measured H/W against the
reference with the relative error.

Also here: the mesh builders the bending tests use (``strip_mesh``, ``patch_mesh``, ``roll``).
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from .common import make_logger, run_and_report

# Exact H/W of the heavy cantilever (inextensible elastica) at Gamma = rho g L^3 / B.
REFERENCE_H_OVER_W = {0.1: 0.01249, 1.0: 0.1250, 3.0: 0.3650, 10.0: 1.065, 30.0: 2.554, 100.0: 5.888}

MESH_KINDS = ("checker", "one-way", "equilateral", "checker-45", "one-way-45")
GRAVITY = 9.81


def _grid(nx: int, ny: int, h: float, diagonal: str):
    """(nx+1) x (ny+1) vertices at spacing h from the origin; quads split by `diagonal`."""
    xs, ys = np.meshgrid(np.arange(nx + 1) * h, np.arange(ny + 1) * h)
    V = np.column_stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)])
    T = []
    for j in range(ny):
        for i in range(nx):
            a = j * (nx + 1) + i
            b, c, d = a + 1, a + nx + 2, a + nx + 1
            if diagonal == "one-way" or (i + j) % 2 == 0:
                T += [(a, b, c), (a, c, d)]
            else:
                T += [(a, b, d), (b, c, d)]
    return V, np.array(T, dtype=np.int32)


def _equilateral(nx: int, ny: int, a: float):
    """Rows of equilateral triangles of side a: nx + 1 vertices per row, ny + 1 rows, odd rows shifted."""
    dy = a * math.sqrt(3) / 2
    V = np.array([[i * a + (a / 2 if j % 2 else 0.0), j * dy, 0.0] for j in range(ny + 1) for i in range(nx + 1)])
    T = []
    n = nx + 1
    for j in range(ny):
        for i in range(nx):
            p, q, r, s = j * n + i, j * n + i + 1, (j + 1) * n + i, (j + 1) * n + i + 1
            T += [(p, q, r), (q, s, r)] if j % 2 == 0 else [(p, q, s), (p, s, r)]
    return V, np.array(T, dtype=np.int32)


def _keep(V, T, inside):
    """The triangles whose centroid satisfies `inside`, reindexed."""
    keep = inside(V[T].mean(axis=1))
    T = T[keep]
    used = np.unique(T)
    remap = -np.ones(len(V), dtype=np.int64)
    remap[used] = np.arange(len(used))
    return V[used], remap[T].astype(np.int32)


def patch_mesh(kind: str, size: float, h: float):
    """A flat square patch (z = 0) of side ~size and spacing ~h centred on the origin: kind is
    "checker", "one-way" or "equilateral"."""
    n = int(round(size / h))
    if kind == "equilateral":
        V, T = _equilateral(n, int(round(size / (h * math.sqrt(3) / 2))), h)
    else:
        V, T = _grid(n, n, h, kind)
    V = V - np.r_[V[:, :2].max(axis=0) / 2, 0.0]
    return V, T


def strip_mesh(kind: str, length: float, width: float, h: float, clamp: float):
    """A flat strip along +x in z = 0: x in [-clamp, length], y in [0, width], spacing ~h.

    kind: one of MESH_KINDS; "-45" kinds are the grid rotated by 45 degrees and cut to the strip
    (triangles whose centroid lies inside), so the strip's edges are staircases.
    """
    if kind.endswith("-45"):
        size = (length + clamp + width) * 1.5
        n = int(math.ceil(size / h))
        V, T = _grid(n, n, h, kind[:-3])
        V = V - np.r_[size / 2, size / 2, 0.0]
        c = s = math.sqrt(0.5)
        V = V @ np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])
        V[:, 0] += (length - clamp) / 2
        V[:, 1] += width / 2
        return _keep(V, T, lambda p: (p[:, 0] >= -clamp) & (p[:, 0] <= length) & (p[:, 1] >= 0) & (p[:, 1] <= width))
    nx = int(round((length + clamp) / h))
    if kind == "equilateral":
        ny = max(1, int(round(width / (h * math.sqrt(3) / 2))))
        V, T = _equilateral(nx, ny, (length + clamp) / nx)
        V, T = _keep(V, T, lambda p: (p[:, 0] >= 0) & (p[:, 0] <= length + clamp))
    else:
        ny = max(1, int(round(width / h)))
        V, T = _grid(nx, ny, (length + clamp) / nx, kind)
        V[:, 1] *= width / (ny * (length + clamp) / nx)
    V[:, 0] -= clamp
    return V, T


def roll(V: np.ndarray, kappa: float, angle: float) -> np.ndarray:
    """The flat (z = 0) vertices V rolled isometrically onto a cylinder of curvature kappa whose
    curved direction makes `angle` (radians) with x."""
    c, s = math.cos(angle), math.sin(angle)
    u, w = V[:, 0] * c + V[:, 1] * s, -V[:, 0] * s + V[:, 1] * c
    r = 1.0 / kappa
    return np.c_[r * np.sin(u / r) * c - w * s, r * np.sin(u / r) * s + w * c, r * (1 - np.cos(u / r))]


def _tip(rest: np.ndarray, x: np.ndarray, length: float, h: float) -> np.ndarray:
    """The deformed centre line at arclength `length`: quadratic fits of x and z over the last 3h
    (rest x is arclength for an inextensible strip), so staircase ends measure like straight ones."""
    near = rest[:, 0] >= length - 3 * h
    s = rest[near, 0] - length
    return np.array([np.polyval(np.polyfit(s, x[near, k], 2), 0.0) for k in (0, 2)])


def cantilever(kind: str, gamma: float, h: float, *, length: float = 0.1, width: float = 0.02,
               bending: float = 1.16e-5, membrane_n_m: float = 2.0e3, poisson: float = 0.24,
               tolerance: float = 1e-5, max_iterations: int = 60) -> dict:
    """Static heavy cantilever on mesh `kind` at spacing h: returns H/W and the solve's numbers.

    The strip is pinned (held flat) for x <= 0 and free up to x = length.  Where the clamp sits: a
    stencil of pinned vertices holds zero slope midway between the last two pinned layers (the
    1-D three-point stencil with z_-1 = z_0 = 0 is the second-order clamp at x = -h/2), so the
    clamp line is the mean x of the last pinned vertices (those next to a free one) minus h/2, and
    the free length and the reach are measured from it; the density is set so that
    rho g L_free^3 / B = gamma.
    """
    import muslin

    rest, tris = strip_mesh(kind, length, width, h, 2 * h)
    pinned = np.flatnonzero(rest[:, 0] <= 1e-12)
    is_pinned = np.zeros(len(rest), dtype=bool)
    is_pinned[pinned] = True
    edges = np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]])
    crossing = edges[is_pinned[edges[:, 0]] != is_pinned[edges[:, 1]]]
    last_pinned = np.unique(np.where(is_pinned[crossing[:, 0]], crossing[:, 0], crossing[:, 1]))
    clamp_x = rest[last_pinned, 0].mean() - h / 2
    free_length = length - clamp_x
    density = gamma * bending / (GRAVITY * free_length ** 3)
    thickness = 3.2e-4
    material = muslin.Material(density_kg_m2=density, thickness_m=thickness, youngs_modulus_pa=membrane_n_m / thickness,
                               poisson_ratio=poisson, bending_stiffness_n_m=bending)
    sim = muslin.Simulator(muslin.Cloth(rest, tris, material, pinned=pinned))
    engine = sim._engine
    free = np.flatnonzero(~is_pinned)
    dofs = (3 * free[:, None] + np.arange(3)).ravel()
    gravity_force = np.outer(sim.vertex_masses(), [0.0, 0.0, -GRAVITY])
    scale = np.abs(gravity_force).sum()

    def residual(y, load):
        return (engine.elastic_forces(y) + load * gravity_force).ravel()[dofs]

    # Newton on the full nonlinear energy (the engine's stiffness: exact for the bending, the
    # membrane's co-rotated one), load-stepped for large Gamma, backtracking only a blow-up.
    x = rest.copy()
    iterations = 0
    steps = max(1, int(math.ceil(4 * math.log10(max(gamma, 1.0)))) + 1)
    for load in np.geomspace(min(1.0, 1.0 / gamma), 1.0, steps):
        r = residual(x, load)
        for _ in range(max_iterations):
            if np.abs(r).sum() < tolerance * load * scale:
                break
            step = np.linalg.solve(engine.stiffness(x)[np.ix_(dofs, dofs)], r)
            t = 1.0
            while True:
                trial = x.copy()
                trial.ravel()[dofs] += t * step
                r_trial = residual(trial, load)
                # The linear step stretches the stiff membrane to first order (a residual spike
                # the next step removes), so only a blow-up is backtracked.
                if np.abs(r_trial).sum() < 1e6 * (np.abs(r).sum() + scale) or t < 1e-3:
                    break
                t *= 0.5
            x, r = trial, r_trial
            iterations += 1
    tip = _tip(rest, x, length, h)
    reach, drop = tip[0] - clamp_x, -tip[1]
    return {"kind": kind, "gamma": gamma, "h": h, "vertices": len(rest), "iterations": iterations,
            "residual": float(np.abs(r).sum() / scale), "h_over_w": drop / reach,
            "reference": REFERENCE_H_OVER_W.get(gamma)}


# --- `muslin bench fidelity` -----------------------------------------------------------------------

GAMMAS = (0.1, 1.0, 10.0, 100.0)
SPACINGS_M = (0.005, 0.0025)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of `muslin bench fidelity`."""
    parser.add_argument("--quick", action="store_true", help="only the coarser resolution (5 mm), Gamma 1 and 100")
    parser.add_argument("--json", type=Path, default=None, metavar="PATH", help="also write every number to PATH as JSON")
    parser.add_argument("--kinds", nargs="+", choices=MESH_KINDS, default=list(MESH_KINDS), metavar="KIND",
                        help=f"mesh kinds to run (default: all of {', '.join(MESH_KINDS)})")


def measure(quick: bool = False, kinds=MESH_KINDS, log=lambda message: None) -> dict:
    """The cantilever table: every mesh kind x resolution x Gamma; returns the JSON-ready result."""
    from .. import __version__ as version

    rows = []
    for h in SPACINGS_M[:1] if quick else SPACINGS_M:
        for kind in kinds:
            for gamma in (1.0, 100.0) if quick else GAMMAS:
                result = cantilever(kind, gamma, h)
                result["relative_error"] = result["h_over_w"] / result["reference"] - 1.0
                log(f"{kind} h={h * 1e3:.1f} mm Gamma={gamma:g}: H/W {result['h_over_w']:.4f} "
                    f"({result['relative_error']:+.1%})")
                rows.append(result)
    return {"meta": {"benchmark": "muslin bench fidelity", "version": version, "quick": bool(quick),
                     "strip": "0.10 m x 0.02 m, clamped for x <= 0, B 1.16e-5 N*m, E*h 2e3 N/m"},
            "cantilever": rows}


def format_report(result: dict) -> str:
    lines = ["Heavy cantilever: tip drop / reach H/W vs the elastica at Gamma = rho g L^3 / B",
             f"({result['meta']['strip']}; static Newton solve)", "",
             f"{'mesh':<12} {'h mm':>5} {'Gamma':>6} {'H/W':>9} {'reference':>9} {'error':>8}"]
    for r in result["cantilever"]:
        lines.append(f"{r['kind']:<12} {r['h'] * 1e3:5.1f} {r['gamma']:6g} {r['h_over_w']:9.5f} {r['reference']:9.5f} "
                     f"{r['relative_error']:+8.1%}")
    worst = max(abs(r["relative_error"]) for r in result["cantilever"])
    lines += ["", f"largest |error|: {worst:.1%}"]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """`muslin bench fidelity`: measure, print the table, write JSON. Returns the exit status."""
    log = make_logger("fidelity")
    return run_and_report("fidelity", args, lambda: measure(args.quick, args.kinds, log), format_report)
