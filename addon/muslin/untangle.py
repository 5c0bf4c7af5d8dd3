"""Untangling: recover a cloth that starts intersecting a collider or itself (docs/untangle.md).

    result = muslin.untangle(vertices, triangles, colliders=[(V, F), ...], self_collision=True)
    result.vertices        # (n, 3) positions with no intersecting triangle pair (the input array
                           # itself, untouched, when it had none)

The engine (cpp/muslin/collision/untangle/) finds the intersecting triangle pairs and their
edge-triangle crossings (the intersection contour, Volino and Magnenat-Thalmann 2006), cuts the
cloth along the crossing edges and moves the pieces that are on the wrong side back: a piece inside
a collider to its surface, the smaller piece a self-intersection contour bounds through the surface
it passed (Baraff, Witkin and Kass 2003), a contour that bounds nothing along the gradient of its
length.  It repeats until the cloth is clean, then moves cloth vertices closer than `gap_m` to a
collider out to `gap_m`, if that crosses nothing, so that the ordinary collision handling can take
over.  Colliders do not move.

What counts as intersecting is the exact checker's rule (`muslin.intersections`: an edge properly
crossing a triangle; touching and coplanar contact do not count), here decided in floating point
with a certified-sign filter.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from . import _engine
from ._engine import SimulationError

__all__ = ["UntangleError", "UntangleResult", "untangle", "untangle_scene"]


class UntangleError(SimulationError):
    """The cloth could not be untangled within max_iterations; `.result` holds the last state and
    `.remaining_pairs` its intersecting pairs (rows: cloth triangle, other triangle, collider index
    or -1 for the cloth's own)."""

    def __init__(self, message: str, result: "UntangleResult"):
        super().__init__(message)
        self.result = result
        self.remaining_pairs = result.remaining_pairs


@dataclass(frozen=True)
class UntangleResult:
    """vertices: (n, 3) untangled positions (the input array itself when it was clean);
    pairs_before / pairs_after: intersecting triangle pairs at the start / end (self + collider);
    self_pairs_before, collider_pairs_before: the start's split; iterations: detect-and-move passes;
    converged: pairs_after == 0; remaining_pairs: (k, 3) rows (cloth triangle, other triangle,
    collider index or -1) of what is left; max_displacement_m: largest vertex move; gap_kept: the
    final push off the colliders was kept; relax_passes: strain relaxation passes run; seconds:
    engine time."""

    vertices: np.ndarray
    pairs_before: int
    pairs_after: int
    self_pairs_before: int
    collider_pairs_before: int
    iterations: int
    converged: bool
    remaining_pairs: np.ndarray = field(repr=False)
    initial_pairs: np.ndarray = field(repr=False)
    max_displacement_m: float
    gap_kept: bool
    relax_passes: int
    seconds: float


def _positions(label: str, value) -> np.ndarray:
    array = np.asarray(value)
    if array.dtype.kind not in "fiu":
        raise TypeError(f"{label} must be a float array of shape (n, 3); got dtype {array.dtype}")
    array = np.ascontiguousarray(array, dtype=np.float64)
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(f"{label} must have shape (n, 3); got shape {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"{label} has non-finite values (NaN or inf): pass finite positions in metres")
    return array


def _triangles(label: str, value, num_vertices: int) -> np.ndarray:
    array = np.asarray(value)
    if array.size and array.dtype.kind not in "iu":
        raise TypeError(f"{label} must be an integer array of shape (m, 3); got dtype {array.dtype}")
    array = array.astype(np.int64).reshape(-1, 3) if array.size == 0 else array
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(f"{label} must have shape (m, 3); got shape {array.shape}")
    if len(array) == 0:
        raise ValueError(f"{label} is empty: pass at least one triangle")
    if array.min() < 0 or array.max() >= num_vertices:
        bad = int(np.flatnonzero((array < 0).any(axis=1) | (array >= num_vertices).any(axis=1))[0])
        v = int(array[bad][(array[bad] < 0) | (array[bad] >= num_vertices)][0])
        raise ValueError(f"{label}: triangle {bad} {array[bad].tolist()} is out of range: it uses vertex {v}, "
                         f"out of range for {num_vertices} vertices: "
                         "indices are 0-based rows of the vertex array")
    degenerate = (array[:, 0] == array[:, 1]) | (array[:, 1] == array[:, 2]) | (array[:, 2] == array[:, 0])
    if degenerate.any():
        bad = int(np.flatnonzero(degenerate)[0])
        raise ValueError(f"{label}: triangle {bad} {array[bad].tolist()} repeats a vertex: remove degenerate triangles")
    return np.ascontiguousarray(array, dtype=np.int32)


def _collider_meshes(colliders) -> list:
    out = []
    for k, c in enumerate(colliders):
        if hasattr(c, "vertices") and hasattr(c, "triangles"):
            V, F = c.vertices, c.triangles
        else:
            try:
                V, F = c
            except (TypeError, ValueError):
                raise TypeError(f"colliders[{k}] must be a (vertices, triangles) pair or a muslin.Collider; "
                                f"got {type(c).__name__}") from None
        V = _positions(f"colliders[{k}] vertices", V)
        out.append((V, _triangles(f"colliders[{k}] triangles", F, len(V))))
    return out


def _describe(pairs: np.ndarray, limit: int = 8) -> str:
    parts = [f"cloth triangle {a} x {'cloth triangle' if c < 0 else f'collider {c} triangle'} {b}"
             for a, b, c in pairs[:limit].tolist()]
    more = f", and {len(pairs) - limit} more" if len(pairs) > limit else ""
    return "; ".join(parts) + more


def untangle(vertices, triangles, colliders: Sequence = (), self_collision: bool = True, max_iterations: int = 100,
             gap_m: float = 1e-3, pinned=None, threads: int = 1, raise_on_failure: bool = True, rest_vertices=None,
             relax_iterations: int = 50, strain_tolerance: float = 0.05) -> UntangleResult:
    """Moves a cloth (vertices (n, 3) metres, triangles (m, 3)) until no triangle pair intersects
    the cloth itself (self_collision) or any collider: (vertices, triangles) pairs or
    muslin.Collider objects, outward-oriented (a closed mesh modelled inside out is re-oriented by
    its signed volume), static.  gap_m: how far beyond a surface the moved cloth is put; pinned:
    vertex indices that must not move; threads: engine threads (results identical for any count).
    rest_vertices: (n, 3) rest shape (default: vertices); once the cloth is clean, up to
    relax_iterations Jacobi passes pull the edges the untangling stretched or compressed beyond
    strain_tolerance (and beyond their strain in the input) back towards their rest lengths, each
    pass kept only where it crosses nothing.

    Raises UntangleError (a muslin.SimulationError) naming the remaining pairs if the cloth is not
    clean after max_iterations passes (raise_on_failure=False returns the result instead), and
    ValueError / TypeError for bad input.
    """
    X = _positions("vertices", vertices)
    F = _triangles("triangles", triangles, len(X))
    rest = X if rest_vertices is None else _positions("rest_vertices", rest_vertices)
    if rest.shape != X.shape:
        raise ValueError(f"rest_vertices has shape {rest.shape} but vertices has {X.shape}: one rest position per vertex")
    meshes = _collider_meshes(colliders)
    for label, value, lo in (("max_iterations", max_iterations, 0), ("threads", threads, 1),
                             ("relax_iterations", relax_iterations, 0)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < lo:
            raise ValueError(f"{label} must be an integer >= {lo}; got {value!r}")
    if isinstance(gap_m, bool) or not isinstance(gap_m, (int, float, np.floating, np.integer)) \
            or not np.isfinite(gap_m) or not 0.0 <= gap_m <= 0.1:
        raise ValueError(f"gap_m must be a distance in metres in [0, 0.1] (e.g. 1e-3); got {gap_m!r}")
    if isinstance(strain_tolerance, bool) or not isinstance(strain_tolerance, (int, float, np.floating, np.integer)) \
            or not np.isfinite(strain_tolerance) or strain_tolerance < 0:
        raise ValueError(f"strain_tolerance must be a number >= 0 (e.g. 0.05); got {strain_tolerance!r}")
    pins = np.asarray([] if pinned is None else pinned)
    if pins.size and pins.dtype.kind not in "iu":
        raise TypeError(f"pinned must be integer vertex indices; got dtype {pins.dtype}")
    pins = pins.astype(np.int64).ravel()
    if pins.size and (pins.min() < 0 or pins.max() >= len(X)):
        bad = int(pins[(pins < 0) | (pins >= len(X))][0])
        raise ValueError(f"pinned index {bad} is out of range [0, {len(X)}): pass 0-based vertex indices")

    raw = _engine.untangle(X, rest, F, meshes, pins.tolist(), int(max_iterations), float(gap_m), bool(self_collision),
                           int(threads), int(relax_iterations), float(strain_tolerance))
    before = np.asarray(raw["pairs_before"], dtype=np.int64).reshape(-1, 3)
    after = np.asarray(raw["pairs_after"], dtype=np.int64).reshape(-1, 3)
    out = X if len(before) == 0 else np.asarray(raw["vertices"])
    result = UntangleResult(
        vertices=out, pairs_before=len(before), pairs_after=len(after),
        self_pairs_before=int((before[:, 2] < 0).sum()), collider_pairs_before=int((before[:, 2] >= 0).sum()),
        iterations=int(raw["iterations"]), converged=bool(raw["converged"]), remaining_pairs=after,
        initial_pairs=before, max_displacement_m=float(np.linalg.norm(out - X, axis=1).max()) if len(X) else 0.0,
        gap_kept=bool(raw["gap_kept"]), relax_passes=int(raw["relax_passes"]), seconds=float(raw["seconds"]))
    if not result.converged and raise_on_failure:
        raise UntangleError(
            f"untangle: {len(after)} intersecting triangle pairs remain after {result.iterations} passes "
            f"(of {len(before)} at the start): {_describe(after)}. Raise max_iterations, move the cloth "
            "nearer its intended place, or pass raise_on_failure=False to take the partial result.", result)
    return result


def untangle_scene(cloths: Sequence, colliders: Sequence = (), start_positions: Sequence | None = None,
                   self_collision: bool = True, **settings) -> tuple[list[np.ndarray], UntangleResult]:
    """Untangles the cloths of one scene together: the hook for Simulator / Drape / Bake.

    cloths: muslin.Cloth objects (anything with vertices, triangles, pinned, rest_vertices);
    colliders: muslin.Collider objects or (vertices, triangles) pairs, at the scene's start;
    start_positions: one (n_i, 3) array per cloth where it starts (default: each cloth's vertices).
    The cloths are stacked into one mesh, so contact between different cloths counts as self
    contact (as in the engine, where self_collision covers both).  Pinned vertices stay put.
    Returns (one (n_i, 3) array per cloth, the UntangleResult of the stacked mesh, whose triangle
    indices in remaining_pairs are rows of the stacked triangle list, cloth by cloth).  A cloth
    that was clean comes back as its own start array.  **settings: muslin.untangle's keywords.
    """
    cloths = list(cloths)
    if not cloths:
        raise ValueError("untangle_scene needs at least one cloth")
    starts = [c.vertices for c in cloths] if start_positions is None else list(start_positions)
    if len(starts) != len(cloths):
        raise ValueError(f"start_positions has {len(starts)} arrays for {len(cloths)} cloths: pass one per cloth")
    starts = [_positions(f"start_positions[{i}]", s) for i, s in enumerate(starts)]
    offsets = np.cumsum([0] + [len(s) for s in starts])
    for i, (c, s) in enumerate(zip(cloths, starts)):
        if len(s) != len(c.vertices):
            raise ValueError(f"start_positions[{i}] has {len(s)} rows but cloth {i} has {len(c.vertices)} vertices")
    X = np.concatenate(starts)
    F = np.concatenate([np.asarray(c.triangles, np.int64) + o for c, o in zip(cloths, offsets)])
    rest = np.concatenate([np.asarray(getattr(c, "rest_vertices", c.vertices), np.float64) for c in cloths])
    pins = np.concatenate([np.asarray(getattr(c, "pinned", ()), np.int64).ravel() + o for c, o in zip(cloths, offsets)])
    result = untangle(X, F, colliders=colliders, self_collision=self_collision, pinned=pins, rest_vertices=rest,
                      **settings)
    if result.pairs_before == 0:
        return starts, result
    parts = [result.vertices[offsets[i]:offsets[i + 1]].copy() for i in range(len(cloths))]
    return [s if np.array_equal(p, s) else p for p, s in zip(parts, starts)], result
