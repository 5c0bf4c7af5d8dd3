"""The Cusick drape test (FABRICS.md) and the per-preset strain table, for `muslin bench fidelity`.

Cusick drape: a 30 cm disc of fabric clamped between two 18 cm discs (here: every vertex within the
pedestal's radius is pinned, the clamp) drapes under gravity; the drape coefficient is
DC = (shadow area - pedestal area) / (specimen area - pedestal area), the shadow being the outer
outline of the cloth projected on the floor.  The outline is measured as the largest projected
radius in each of 720 angular bins (the cloth's triangle edges sampled finely), its area
(1/2) sum r^2 dtheta; the fold (node) count is the number of local maxima of that outline after a
smoothing over 10 degrees, counting only maxima at least 5 mm above their neighbouring minima.

The disc is an equilateral-triangle mesh cut to the circle (no preferred radial lines).  The cloth
is dropped from flat with a light air drag and run until its kinetic energy is below 1e-9 J per
kg or `seconds` have passed.  The fold pattern of a symmetric start depends on the mesh's
symmetry-breaking, as a real specimen's depends on its cut: a second orientation of the warp
(45 degrees) shows how much.
"""
from __future__ import annotations

import math

import numpy as np

DISC_RADIUS_M = 0.15
PEDESTAL_RADIUS_M = 0.09


def disc_mesh(radius: float = DISC_RADIUS_M, spacing: float = 0.01):
    """(vertices, triangles) of a flat disc in z = 0 centred on the origin, equilateral triangles of
    side ~spacing cut to the circle (triangles with a centroid inside), boundary vertices snapped
    onto the circle."""
    dy = spacing * math.sqrt(3) / 2
    n = int(math.ceil(radius / spacing)) + 2
    m = int(math.ceil(radius / dy)) + 2
    pts, index = [], {}
    for j in range(-m, m + 1):
        for i in range(-n, n + 1):
            index[(i, j)] = len(pts)
            pts.append((i * spacing + (spacing / 2 if j % 2 else 0.0), j * dy, 0.0))
    V = np.array(pts)
    T = []
    for j in range(-m, m):
        for i in range(-n, n):
            p, q = index[(i, j)], index[(i + 1, j)]
            if j % 2 == 0:
                r, s = index[(i, j + 1)], index.get((i - 1, j + 1))
                T.append((p, q, r))
                if s is not None:
                    T.append((p, r, s))
            else:
                r, s = index[(i + 1, j + 1)], index[(i, j + 1)]
                T.append((p, q, r))
                T.append((p, r, s))
    T = np.array(T)
    keep = np.linalg.norm(V[T].mean(axis=1)[:, :2], axis=1) <= radius - 0.25 * spacing
    T = T[keep]
    used = np.unique(T)
    remap = -np.ones(len(V), dtype=np.int64)
    remap[used] = np.arange(len(used))
    V, T = V[used], remap[T].astype(np.int32)
    # Snap the boundary onto the circle so the specimen area is the disc's.
    edges = np.sort(np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]]), axis=1)
    unique, counts = np.unique(edges, axis=0, return_counts=True)
    boundary = np.unique(unique[counts == 1])
    r = np.linalg.norm(V[boundary, :2], axis=1)
    V[boundary, :2] *= (radius / r)[:, None]
    # A real specimen is never perfectly symmetric: the interior vertices jitter in-plane by up to
    # 15% of the spacing (fixed seed), so the folds pick their number instead of the mesh's six-fold
    # symmetry picking it.
    interior = np.setdiff1d(np.arange(len(V)), boundary)
    jitter = np.random.default_rng(12).uniform(-0.15 * spacing, 0.15 * spacing, size=(len(interior), 2))
    V[interior, :2] += jitter
    # Orient every triangle to face +z.
    n_z = np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]])[:, 2]
    T[n_z < 0] = T[n_z < 0][:, [0, 2, 1]]
    return V, T


def outline(x: np.ndarray, triangles: np.ndarray, bins: int = 720) -> np.ndarray:
    """The outer outline of the cloth seen from above: on each of `bins` rays from the axis (angles
    -pi + 2 pi k / bins), the largest radius at which the projected cloth crosses it, exactly: every
    edge that crosses a ray is intersected with it.  (Sampling each edge at a few points and keeping
    the largest per angular bin left the bins between two samples of the hem with an inner point, and
    the largest radius in a bin is biased outward: a flat 30 cm disc on a 1 cm mesh measured 95.8%.)"""
    edges = np.unique(np.sort(np.concatenate([triangles[:, [0, 1]], triangles[:, [1, 2]], triangles[:, [2, 0]]]),
                              axis=1), axis=0)
    p, q = x[edges[:, 0], :2], x[edges[:, 1], :2]
    scale = bins / (2 * math.pi)
    u0 = (np.arctan2(p[:, 1], p[:, 0]) + math.pi) * scale            # continuous ray coordinate
    turn = np.arctan2(np.cross(p, q), (p * q).sum(axis=1))           # signed angle p -> q, (-pi, pi]
    u1 = u0 + turn * scale
    # Rays k (integer u) met by the edge, ends included.  An edge turning by more than 90 degrees
    # passes within its own length of the axis, inside the pedestal: left out.
    first, last = np.ceil(np.minimum(u0, u1)).astype(int), np.floor(np.maximum(u0, u1)).astype(int)
    count = np.where(np.abs(turn) < math.pi / 2, np.maximum(last - first + 1, 0), 0)
    which = np.repeat(np.arange(len(edges)), count)
    k = first[which] + (np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count))
    ray = k / scale - math.pi
    d = np.column_stack([np.cos(ray), np.sin(ray)])
    a, b = p[which], q[which] - p[which]
    across = np.cross(d, b)                                          # p + t b on the ray: cross(d, p + t b) = 0
    t = np.clip(np.divide(-np.cross(d, a), across, out=np.zeros_like(across), where=across != 0), 0.0, 1.0)
    radius = np.zeros(bins)
    np.maximum.at(radius, k % bins, np.linalg.norm(a + t[:, None] * b, axis=1))
    return radius


def drape_coefficient(radius: np.ndarray, disc_radius: float = DISC_RADIUS_M,
                      pedestal_radius: float = PEDESTAL_RADIUS_M) -> float:
    shadow = 0.5 * np.sum(np.maximum(radius, pedestal_radius) ** 2) * (2 * math.pi / len(radius))
    pedestal = math.pi * pedestal_radius ** 2
    return (shadow - pedestal) / (math.pi * disc_radius ** 2 - pedestal)


def fold_count(radius: np.ndarray, prominence_m: float = 0.005) -> int:
    """Folds (nodes) of an outline: local maxima of the outline smoothed over 10 degrees whose
    prominence (height above the higher of the two lowest points reached before a higher maximum
    on either side) is at least `prominence_m`."""
    bins = len(radius)
    width = max(1, bins // 36)
    kernel = np.ones(width) / width
    smooth = np.convolve(np.r_[radius[-width:], radius, radius[:width]], kernel, mode="same")[width:-width]
    count = 0
    for i in range(bins):
        if not (smooth[i] > smooth[i - 1] and smooth[i] >= smooth[(i + 1) % bins]):
            continue
        lows = []
        for step in (-1, 1):
            low, k = smooth[i], i
            for _ in range(bins - 1):
                k = (k + step) % bins
                if smooth[k] > smooth[i]:
                    break
                low = min(low, smooth[k])
            lows.append(low)
        if smooth[i] - max(lows) >= prominence_m:
            count += 1
    return count


def yarn_strains(rest: np.ndarray, triangles: np.ndarray, x: np.ndarray, warp) -> np.ndarray:
    """Warp and weft strain |F e| - 1 of every triangle, the warp `warp` projected into each rest
    triangle (the orthotropic membrane's material frame), from numpy alone."""
    e1, e2 = rest[triangles[:, 1]] - rest[triangles[:, 0]], rest[triangles[:, 2]] - rest[triangles[:, 0]]
    n = np.cross(e1, e2)
    n /= np.linalg.norm(n, axis=1)[:, None]
    u = np.asarray(warp, float)[None, :] - (n @ np.asarray(warp, float))[:, None] * n
    u /= np.linalg.norm(u, axis=1)[:, None]
    v = np.cross(n, u)
    Dm = np.stack([np.stack([(e1 * u).sum(1), (e2 * u).sum(1)], -1), np.stack([(e1 * v).sum(1), (e2 * v).sum(1)], -1)], 1)
    Ds = np.stack([x[triangles[:, 1]] - x[triangles[:, 0]], x[triangles[:, 2]] - x[triangles[:, 0]]], -1)
    return np.linalg.norm(Ds @ np.linalg.inv(Dm), axis=1).ravel() - 1.0


def bending_length(material) -> float:
    """(B / (rho g))^(1/3), metres: the length over which the fabric's own weight bends it (Peirce)."""
    return (material.bending_stiffness_n_m / (material.density_kg_m2 * 9.81)) ** (1.0 / 3.0)


RESOLUTIONS_M = (0.01, 0.005)


def resolving_spacing(material) -> float:
    """The disc's mesh spacing for `material`: the coarsest of 1 cm and 5 mm that is at most 2/3 of
    its bending length.  Measured: the faille-like material (bending length 1.1 cm) drapes at DC 53%
    with 8 folds on the 1 cm mesh and 40% with 11 folds on a 5 mm one, while cotton (2.0 cm) gives
    66% on both: a mesh too coarse for the limp fabric's narrow folds lets its membrane (stiff
    in-plane, on linear triangles) hold the disc up instead (docs/materials.md)."""
    length = bending_length(material)
    return next((h for h in RESOLUTIONS_M if h <= 2.0 * length / 3.0), RESOLUTIONS_M[-1])


def cusick(material, spacing: float | None = None, seconds: float = 5.0, warp_angle: float = 0.0,
           log=lambda message: None, descent_drag: float | None = None) -> dict:
    """Drapes `material` (a preset name or muslin.Material) in the Cusick test, on a mesh of `spacing`
    metres (None: :func:`resolving_spacing`); returns DC (%), folds,
    the largest strain during the drape that the limit bounds (yarns of an orthotropic material,
    edges of an isotropic one), the largest edge strain, and the material's limit.

    `descent_drag` (N s/m^3): an isotropic air drag for every material instead of their own, e.g. 20
    for a near quasi-static descent (terminal speed rho g / drag, 7 cm/s for cotton): drag changes
    the path to rest, not the equilibria, so the drop's inertia is taken out of the fold pattern."""
    import muslin

    mat = muslin.Material.preset(material) if isinstance(material, str) else material
    if spacing is None:
        spacing = resolving_spacing(mat)
    V, T = disc_mesh(DISC_RADIUS_M, spacing)
    V[:, 2] = 0.5  # the pedestal top at z = 0.5 m
    pinned = np.flatnonzero(np.linalg.norm(V[:, :2], axis=1) <= PEDESTAL_RADIUS_M)
    frame_kwargs = {}
    if getattr(mat, "orthotropic", False):
        frame_kwargs["warp_direction"] = [math.cos(warp_angle), math.sin(warp_angle), 0.0]
    drag = {} if descent_drag is None else {"air_drag": float(descent_drag)}
    sim = muslin.Simulator(muslin.Cloth(V, T, mat, pinned=pinned, **frame_kwargs), self_collision=False, **drag)
    mass = sim.vertex_masses().sum()
    E = np.unique(np.sort(np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]]), axis=1), axis=0)
    rest = np.linalg.norm(V[E[:, 1]] - V[E[:, 0]], axis=1)
    worst, worst_yarn, calm = 0.0, 0.0, 0
    orthotropic = bool(getattr(mat, "orthotropic", False))
    frames = int(round(seconds / sim.frame_duration))
    for frame in range(frames):
        for _ in range(sim.substeps):
            sim.step()
            x = sim.positions()
            worst = max(worst, float((np.linalg.norm(x[E[:, 1]] - x[E[:, 0]], axis=1) / rest - 1.0).max()))
            if orthotropic:
                worst_yarn = max(worst_yarn, float(yarn_strains(V, T, x, frame_kwargs["warp_direction"]).max()))
        # At rest: the kinetic energy below 1e-9 J/kg (rms speed ~0.05 mm/s) for half a second, after 1 s.
        calm = calm + 1 if sim.kinetic_energy() < 1e-9 * mass else 0
        if frame * sim.frame_duration > 1.0 and calm * sim.frame_duration >= 0.5:
            break
    x = sim.positions()
    radius = outline(x, T)
    return {"dc": float(100.0 * drape_coefficient(radius)), "folds": int(fold_count(radius)), "max_edge_strain": worst,
            "max_strain": worst_yarn if orthotropic else worst,
            "strain_limit": getattr(mat, "strain_limit", None), "seconds": (frame + 1) * sim.frame_duration,
            "vertices": len(V), "spacing_m": spacing, "descent_drag": descent_drag,
            "kinetic_energy_per_kg": sim.kinetic_energy() / mass}
