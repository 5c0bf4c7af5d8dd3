"""`muslin bench fidelity`: does a bending stiffness B mean what it says, and does each preset drape
in its published band?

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


# Published Cusick drape coefficient bands (%) per preset (FABRICS.md, issue 12), and the two
# measured test materials (Matsudaira et al. 2015): the cotton preset with the bending of cotton
# broadcloth (11.6 uN m, DC 82.9%) and of polyester faille (1.86 uN m, DC 28.3%), +-8 points.
CUSICK_BANDS = {"silk": (20.0, 40.0), "cotton": (50.0, 80.0), "denim": (75.0, 95.0),
                "broadcloth-like": (82.9 - 8, 82.9 + 8), "faille-like": (28.3 - 8, 28.3 + 8)}
CUSICK_TEST_BENDING = {"broadcloth-like": 11.6e-6, "faille-like": 1.86e-6}


def cusick_material(name: str):
    import muslin

    if name in CUSICK_TEST_BENDING:
        material = muslin.Material.preset("cotton")
        material.bending_stiffness_n_m = CUSICK_TEST_BENDING[name]
        return material
    return name


def orthotropic_table() -> list[dict]:
    """Per preset: E h measured along warp, weft and the 45-degree bias of a homogeneous sheet under
    uniaxial stress (transverse stretch and shear free; the engine's energy minimised exactly over
    them, small strain) against the set values and the bias modulus they imply."""
    import muslin

    from ..scenes import grid_sheet

    V, T = grid_sheet(0.3, 0.3, 6, 6, plane="xy")
    rows = []
    for name in muslin.material_presets():
        mat = muslin.Material.preset(name)
        engine = muslin.Simulator(muslin.Cloth(V, T, mat), self_collision=False)._engine
        q11, q12, q22, g = mat.plane_stress_n_m
        warp = mat.warp_stiffness_n_m if mat.orthotropic else mat.youngs_modulus_pa * mat.thickness_m
        weft = mat.weft_stiffness_n_m if mat.orthotropic else warp
        shear = g
        nu = mat.poisson_ratio
        bias = 1.0 / (0.25 * (1 / warp + 1 / weft + 1 / shear - 2 * nu / warp))
        measured = [_uniaxial_stiffness(engine, V, angle) for angle in (0.0, math.pi / 2, math.pi / 4)]
        rows.append({"preset": name, "set": [float(warp), float(weft), float(bias)],
                     "measured": [float(m) for m in measured], "shear": float(shear)})
    return rows


def _uniaxial_stiffness(engine, V, angle: float, strain: float = 1e-4) -> float:
    d, q = np.array([math.cos(angle), math.sin(angle)]), np.array([-math.sin(angle), math.cos(angle)])
    area = np.ptp(V[:, 0]) * np.ptp(V[:, 1])

    def energy(t, g):
        G = np.column_stack([d, q]) @ np.array([[strain, g], [0.0, t]]) @ np.vstack([d, q])
        x = V.copy()
        x[:, :2] += V[:, :2] @ G.T
        return engine.elastic_energy(x)

    h = 1e-4
    w0 = energy(0, 0)
    b = np.array([(energy(h, 0) - energy(-h, 0)) / (2 * h), (energy(0, h) - energy(0, -h)) / (2 * h)])
    H = np.array([[(energy(h, 0) - 2 * w0 + energy(-h, 0)) / h ** 2, 0.0],
                  [0.0, (energy(0, h) - 2 * w0 + energy(0, -h)) / h ** 2]])
    H[0, 1] = H[1, 0] = (energy(h, h) - energy(h, -h) - energy(-h, h) + energy(-h, -h)) / (4 * h ** 2)
    return 2 * (w0 - 0.5 * b @ np.linalg.solve(H, b)) / (area * strain ** 2)


def cusick_table(log=lambda message: None, names=None, spacing: float | None = None, descent_drag=None,
                 seconds: float = 5.0) -> list[dict]:
    """The Cusick drape of every preset and of the two test materials: DC, folds, the largest yarn
    (or edge) strain during the drape against the material's limit, and the published band."""
    import muslin

    from .cusick import cusick

    rows = []
    for name in names or list(muslin.material_presets()) + list(CUSICK_TEST_BENDING):
        result = cusick(cusick_material(name), spacing=spacing, seconds=seconds, descent_drag=descent_drag)
        band = CUSICK_BANDS.get(name)
        result.update(material=name, band=band, in_band=None if band is None else bool(band[0] <= result["dc"] <= band[1]))
        log(f"Cusick {name}: DC {result['dc']:.1f}% folds {result['folds']}")
        rows.append(result)
    return rows


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of `muslin bench fidelity`."""
    parser.add_argument("--quick", action="store_true", help="only the coarser resolution (5 mm), Gamma 1 and 100; Cusick for cotton only")
    parser.add_argument("--no-cantilever", action="store_true", help="skip the cantilever table")
    parser.add_argument("--json", type=Path, default=None, metavar="PATH", help="also write every number to PATH as JSON")
    parser.add_argument("--kinds", nargs="+", choices=MESH_KINDS, default=list(MESH_KINDS), metavar="KIND",
                        help=f"mesh kinds to run (default: all of {', '.join(MESH_KINDS)})")
    parser.add_argument("--cusick-materials", nargs="+", default=None, metavar="NAME",
                        help="Cusick drape of these only (presets, broadcloth-like, faille-like; default: all, "
                             "--quick: cotton)")
    parser.add_argument("--cusick-spacing", type=float, default=None, metavar="M",
                        help="the Cusick disc's mesh spacing in metres (default: 1 cm, or 5 mm where the material's "
                             "bending length is below 1.5 cm: the faille-like material, jersey and wool; docs/materials.md)")
    parser.add_argument("--cusick-descent-drag", type=float, default=None, metavar="N_S_M3",
                        help="an air drag (N s/m^3) for the whole drape, e.g. 20 for a near quasi-static descent "
                             "instead of the drop (default: each material's own)")


def measure(quick: bool = False, kinds=MESH_KINDS, log=lambda message: None, cantilever_table: bool = True,
            cusick_materials=None, cusick_spacing: float | None = None, cusick_descent_drag=None) -> dict:
    """The cantilever table (every mesh kind x resolution x Gamma), the Cusick drape and strain table
    per preset and the orthotropic stiffness table; returns the JSON-ready result."""
    from .. import __version__ as version

    rows = []
    for h in (SPACINGS_M[:1] if quick else SPACINGS_M) if cantilever_table else ():
        for kind in kinds:
            for gamma in (1.0, 100.0) if quick else GAMMAS:
                result = cantilever(kind, gamma, h)
                result["relative_error"] = result["h_over_w"] / result["reference"] - 1.0
                log(f"{kind} h={h * 1e3:.1f} mm Gamma={gamma:g}: H/W {result['h_over_w']:.4f} "
                    f"({result['relative_error']:+.1%})")
                rows.append(result)
    return {"meta": {"benchmark": "muslin bench fidelity", "version": version, "quick": bool(quick),
                     "strip": "0.10 m x 0.02 m, clamped for x <= 0, B 1.16e-5 N*m, E*h 2e3 N/m"},
            "cantilever": rows,
            "cusick": cusick_table(log, cusick_materials or (["cotton"] if quick else None), cusick_spacing,
                                   cusick_descent_drag, seconds=8.0 if cusick_descent_drag else 5.0),
            "orthotropic": orthotropic_table()}


def format_report(result: dict) -> str:
    lines = ["Heavy cantilever: tip drop / reach H/W vs the elastica at Gamma = rho g L^3 / B",
             f"({result['meta']['strip']}; static Newton solve)", "",
             f"{'mesh':<12} {'h mm':>5} {'Gamma':>6} {'H/W':>9} {'reference':>9} {'error':>8}"]
    for r in result["cantilever"]:
        lines.append(f"{r['kind']:<12} {r['h'] * 1e3:5.1f} {r['gamma']:6g} {r['h_over_w']:9.5f} {r['reference']:9.5f} "
                     f"{r['relative_error']:+8.1%}")
    if result["cantilever"]:
        worst = max(abs(r["relative_error"]) for r in result["cantilever"])
        lines += ["", f"largest |error|: {worst:.1%}"]
    first = result["cusick"][0] if result["cusick"] else {}
    protocol = "dropped" if first.get("descent_drag") is None else f"descent drag {first['descent_drag']:g} N s/m^3"
    lines += ["", f"Cusick drape (30 cm disc, 18 cm clamp, {protocol}; DC from the outline) and the strain during the drape",
              "(max strain: yarns of orthotropic materials, edges of isotropic ones, what the limit bounds)",
              f"{'material':<16} {'DC %':>6} {'band %':>11} {'in band':>7} {'folds':>5} {'max strain':>10} {'limit':>6} "
              f"{'max edge':>8} {'mesh mm':>7}"]
    for r in result["cusick"]:
        band = "" if r["band"] is None else f"{r['band'][0]:.0f}-{r['band'][1]:.0f}"
        inside = "" if r["in_band"] is None else ("yes" if r["in_band"] else "NO")
        limit = "-" if r["strain_limit"] is None else f"{r['strain_limit']:.2f}"
        lines.append(f"{r['material']:<16} {r['dc']:6.1f} {band:>11} {inside:>7} {r['folds']:5d} "
                     f"{r['max_strain']:10.4f} {limit:>6} {r['max_edge_strain']:8.4f} {r.get('spacing_m', 0.01) * 1e3:7.1f}")
    lines += ["", "Orthotropic membrane: E*h (N/m) under uniaxial stress along warp, weft and bias, set vs measured",
              f"{'preset':<10} {'warp':>17} {'weft':>17} {'bias (from G*h)':>19}"]
    for r in result["orthotropic"]:
        cells = [f"{s:8.1f}/{m:8.1f}" for s, m in zip(r["set"], r["measured"])]
        lines.append(f"{r['preset']:<10} {cells[0]:>17} {cells[1]:>17} {cells[2]:>19}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """`muslin bench fidelity`: measure, print the table, write JSON. Returns the exit status."""
    log = make_logger("fidelity")
    return run_and_report("fidelity", args,
                          lambda: measure(args.quick, args.kinds, log, not getattr(args, "no_cantilever", False),
                                          getattr(args, "cusick_materials", None), getattr(args, "cusick_spacing", None),
                                          getattr(args, "cusick_descent_drag", None)),
                          format_report)
