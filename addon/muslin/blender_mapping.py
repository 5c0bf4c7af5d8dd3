"""Blender <-> engine mapping, without bpy.

Everything the Blender add-on does that is not reading or writing Blender data lives here, as plain
functions on numpy arrays, so it is tested without Blender and shared with the command line
(``muslin bake``):

- mesh arrays (local positions, loop-triangle vertex indices, a 4x4 world matrix) -> a validated
  :class:`ClothMesh` in world space, metres, in the mesh's own vertex order;
- vertex-group memberships -> per-vertex weights -> pinned vertex indices and soft-pin weights
  (:func:`pin_set`), and per-vertex material maps (:func:`map_scale`);
- where a bake's point cache goes (next to the saved .blend, per .blend and scene, or a temp folder).

The frame loop that bakes these meshes is :class:`muslin.scene_bake.SceneBake`.

Shapes: V is #V x 3 float positions, F is #F x 3 integer vertex indices, M is a 4 x 4 affine matrix
acting on column vectors (Blender's ``Object.matrix_world`` as ``numpy.array(matrix)``).
Blender units become metres through ``unit_scale`` (``scene.unit_settings.scale_length``).
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
import tempfile
from collections.abc import Iterable
from typing import Any

import numpy as np

#: Folder, relative to the saved .blend (``//``), that holds baked point caches.
CACHE_DIRNAME = "muslin"
#: Point-cache file extension written by the add-on.
CACHE_EXTENSION = ".pc2"
#: Default minimum vertex-group weight for a vertex to count as pinned.
DEFAULT_PIN_THRESHOLD = 0.5


# --------------------------------------------------------------------------------------------------
# Meshes and transforms


@dataclasses.dataclass(frozen=True)
class ClothMesh:
    """A cloth ready for :class:`muslin.Cloth`: world space, metres, the mesh's own vertex order.

    vertices  #V x 3 float64, metres
    triangles #F x 3 int64 indices into ``vertices``

    Which vertices are pinned is the bake's business (:class:`muslin.scene_bake.ClothSpec`).
    """

    name: str
    vertices: np.ndarray
    triangles: np.ndarray

    @property
    def num_vertices(self) -> int:
        return int(self.vertices.shape[0])


def as_points(points: Any, name: str = "mesh") -> np.ndarray:
    """``points`` as a finite #V x 3 float64 array (accepts a flat buffer of 3*#V values)."""
    array = np.asarray(points, dtype=np.float64)
    if array.ndim == 1 and array.size % 3 == 0:
        array = array.reshape(-1, 3)
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(f"'{name}': expected vertex positions of shape (n, 3), got {np.shape(points)}")
    if not np.all(np.isfinite(array)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(array), axis=1))[0])
        raise ValueError(f"'{name}': vertex {bad} has a non-finite position; fix or delete it before baking")
    return array


def as_matrix(matrix: Any, name: str = "object") -> np.ndarray:
    """``matrix`` as an invertible affine 4 x 4 float64 array."""
    m = np.asarray(matrix, dtype=np.float64)
    if m.shape != (4, 4):
        raise ValueError(f"'{name}': expected a 4x4 transform matrix, got shape {m.shape}")
    if not np.all(np.isfinite(m)):
        raise ValueError(f"'{name}': its transform has non-finite values; reset its location/rotation/scale")
    if not np.allclose(m[3], (0.0, 0.0, 0.0, 1.0)):
        raise ValueError(f"'{name}': its transform is not affine (bottom row {m[3].tolist()})")
    det = float(np.linalg.det(m[:3, :3]))
    scale = float(np.abs(m[:3, :3]).max())
    if scale == 0.0 or abs(det) <= 1e-12 * scale**3:
        raise ValueError(
            f"'{name}' has zero scale on at least one axis; give it a non-zero scale "
            "(or apply the scale with Object > Apply > Scale) before baking"
        )
    return m


def apply_matrix(matrix: Any, points: Any) -> np.ndarray:
    """``M * [p; 1]`` for each row p of a #V x 3 array; returns #V x 3 float64."""
    m = np.asarray(matrix, dtype=np.float64)
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return p @ m[:3, :3].T + m[:3, 3]


def world_from_local(matrix_world: Any, unit_scale: float = 1.0, name: str = "object") -> np.ndarray:
    """4 x 4 map from an object's local Blender coordinates to world metres."""
    if not (unit_scale > 0.0 and math.isfinite(unit_scale)):
        raise ValueError(f"unit scale must be a positive number of metres per Blender unit, got {unit_scale}")
    s = np.diag((unit_scale, unit_scale, unit_scale, 1.0))
    return s @ as_matrix(matrix_world, name)


def local_from_world(matrix_world: Any, unit_scale: float = 1.0, name: str = "object") -> np.ndarray:
    """4 x 4 map from world metres back to the object's local Blender coordinates."""
    return np.linalg.inv(world_from_local(matrix_world, unit_scale, name))


def triangles_from_loop_triangles(loop_triangle_vertices: Any, num_vertices: int, name: str = "mesh") -> np.ndarray:
    """#F x 3 int64 triangles from Blender's ``loop_triangles`` vertex indices (flat or #F x 3).

    Raises ValueError when the mesh has no faces or an index is out of range.
    """
    tris = np.asarray(loop_triangle_vertices)
    if tris.size == 0:
        raise ValueError(
            f"'{name}' has no faces: Muslin simulates surfaces. Add faces to the mesh "
            "(Edit Mode > Face > Fill, or start from a Plane or Grid) and bake again"
        )
    if tris.dtype.kind not in "iu":
        raise TypeError(f"'{name}': triangle indices must be integers, got {tris.dtype}")
    if tris.size % 3:
        raise ValueError(f"'{name}': triangle index count {tris.size} is not a multiple of 3")
    tris = tris.astype(np.int64).reshape(-1, 3)
    if tris.min() < 0 or tris.max() >= num_vertices:
        raise ValueError(f"'{name}': a triangle refers to a vertex outside the mesh's {num_vertices} vertices")
    return tris


def loose_vertices(triangles: np.ndarray, num_vertices: int) -> np.ndarray:
    """Indices of vertices used by no triangle (loose vertices or wire edges)."""
    used = np.zeros(num_vertices, dtype=bool)
    used[np.asarray(triangles, dtype=np.int64).ravel()] = True
    return np.flatnonzero(~used).astype(np.int64)


def degenerate_triangles(vertices: np.ndarray, triangles: np.ndarray, rel_tol: float = 1e-12) -> np.ndarray:
    """Indices of triangles whose area is at most ``rel_tol`` times the squared size of the mesh."""
    v = np.asarray(vertices, dtype=np.float64)
    a, b, c = (v[triangles[:, k]] for k in range(3))
    double_area = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    size = float(np.ptp(v, axis=0).max()) if v.size else 0.0
    return np.flatnonzero(double_area <= 2.0 * rel_tol * size * size).astype(np.int64)


def cloth_mesh_from_arrays(
    local_positions: Any,
    loop_triangle_vertices: Any,
    matrix_world: Any = None,
    *,
    name: str = "mesh",
    unit_scale: float = 1.0,
) -> ClothMesh:
    """A world-space :class:`ClothMesh` from an (evaluated) mesh's arrays.

    local_positions        #V x 3 (or flat 3*#V) positions in the object's local space
    loop_triangle_vertices #F x 3 (or flat) vertex indices of ``mesh.loop_triangles``
    matrix_world           4 x 4 object-to-world matrix (identity when None)
    unit_scale             metres per Blender unit
    """
    local = as_points(local_positions, name)
    if local.shape[0] == 0:
        raise ValueError(f"'{name}' has no vertices; add geometry to the mesh before baking")
    triangles = triangles_from_loop_triangles(loop_triangle_vertices, local.shape[0], name)
    loose = loose_vertices(triangles, local.shape[0])
    if loose.size:
        raise ValueError(
            f"'{name}' has {loose.size} loose vertices that belong to no face (the first is vertex {loose[0]}); "
            "every vertex of a cloth needs a face: delete them (Edit Mode > Mesh > Clean Up > Delete Loose) "
            "or separate them into another object"
        )
    degenerate = degenerate_triangles(local, triangles)
    if degenerate.size:
        raise ValueError(
            f"'{name}' has {degenerate.size} faces of zero area (the first joins vertices "
            f"{tuple(int(i) for i in triangles[degenerate[0]])}); remove them "
            "(Edit Mode > Mesh > Clean Up > Degenerate Dissolve) and bake again"
        )
    transform = world_from_local(np.eye(4) if matrix_world is None else matrix_world, unit_scale, name)
    vertices = apply_matrix(transform, local)
    return ClothMesh(name=name, vertices=vertices, triangles=triangles)


# --------------------------------------------------------------------------------------------------
# Seams (issue 15): loose edges between panels, as Blender's cloth sewing springs


def loose_edges(edges: Any, triangles: np.ndarray) -> np.ndarray:
    """#L x 2 int64: the mesh edges (#E x 2, ``mesh.edges`` vertex pairs) that are in no face."""
    e = np.asarray(edges, dtype=np.int64).reshape(-1, 2)
    t = np.asarray(triangles, dtype=np.int64)
    in_face = {(min(a, b), max(a, b)) for tri in t.tolist() for a, b in ((tri[0], tri[1]), (tri[1], tri[2]),
                                                                            (tri[2], tri[0]))}
    keep = [k for k, (a, b) in enumerate(e.tolist()) if (min(a, b), max(a, b)) not in in_face]
    return e[keep]


def seams_from_loose_edges(edges: Any, triangles: np.ndarray, num_vertices: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """The seams marked by loose edges (edges in no face, Blender's sewing springs): each loose edge
    sews its two ends; loose edges whose ends run along the boundary side by side (both ends of
    one joined to both ends of the other by mesh edges) are one seam, its pairs in order along it.
    Returns ``muslin.Cloth(seams=...)``'s list of (side_a, side_b); side a is the end in the panel of
    smaller index (connected components in vertex order), so both panels keep their windings'
    meaning for the normal check.  Bad seams (interior vertices, ...) are left to muslin.Cloth."""
    from .seams import panels

    t = np.asarray(triangles, dtype=np.int64)
    loose = loose_edges(edges, t)
    if not len(loose):
        return []
    label = panels(t, num_vertices)
    mesh_edges = {(min(a, b), max(a, b)) for tri in t.tolist() for a, b in ((tri[0], tri[1]), (tri[1], tri[2]),
                                                                              (tri[2], tri[0]))}

    def adjacent(u, v):
        return (min(u, v), max(u, v)) in mesh_edges

    ring: dict = {}
    for a, b in mesh_edges:
        ring.setdefault(a, []).append(b)
        ring.setdefault(b, []).append(a)
    oriented = [(a, b) if label[a] <= label[b] else (b, a) for a, b in loose.tolist()]
    by_vertex: dict = {}
    for k, (a, b) in enumerate(oriented):
        by_vertex.setdefault(a, []).append(k)
    # Neighbouring loose edges: a-ends adjacent, b-ends adjacent.
    neighbours = [[] for _ in oriented]
    for k, (a, b) in enumerate(oriented):
        for a2 in ring.get(a, ()):
            for j in by_vertex.get(a2, ()):
                if adjacent(b, oriented[j][1]):
                    neighbours[k].append(j)
    seen = [False] * len(oriented)
    seams = []
    for start in range(len(oriented)):
        if seen[start]:
            continue
        chain, stack = [], [start]
        seen[start] = True
        while stack:
            k = stack.pop()
            chain.append(k)
            for j in neighbours[k]:
                if not seen[j]:
                    seen[j] = True
                    stack.append(j)
        # Order the chain from one end (a loose edge with at most one neighbour in it).
        members = set(chain)
        ends = [k for k in chain if len([j for j in neighbours[k] if j in members]) <= 1]
        order, previous, current = [], None, (ends[0] if ends else min(chain))
        while current is not None:
            order.append(current)
            following = [j for j in neighbours[current] if j in members and j != previous and j not in order]
            previous, current = current, (following[0] if following else None)
        order += [k for k in sorted(chain) if k not in order]
        seams.append((np.array([oriented[k][0] for k in order]), np.array([oriented[k][1] for k in order])))
    seams.sort(key=lambda s: (int(s[0][0]), int(s[1][0])))
    return seams


# --------------------------------------------------------------------------------------------------
# Vertex groups and pins


def vertex_group_weights(
    memberships: Iterable[Iterable[tuple[int, float]]], group_index: int, num_vertices: int | None = None
) -> np.ndarray:
    """Per-vertex weights (float64, 0 where absent) of one vertex group.

    ``memberships`` has one entry per vertex in vertex order, each an iterable of
    ``(group_index, weight)`` pairs, i.e. ``[(g.group, g.weight) for g in vertex.groups]``.
    """
    weights = []
    for groups in memberships:
        w = 0.0
        for g, weight in groups:
            if g == group_index:
                w = float(weight)
                break
        weights.append(w)
    out = np.asarray(weights, dtype=np.float64)
    if num_vertices is not None and out.shape[0] != num_vertices:
        raise ValueError(f"expected weights for {num_vertices} vertices, got {out.shape[0]}")
    return out


def pinned_indices(weights: Any, threshold: float = DEFAULT_PIN_THRESHOLD) -> np.ndarray:
    """Indices (sorted int64) of vertices whose weight is at least ``threshold`` (0 < threshold <= 1)."""
    if not (0.0 < threshold <= 1.0):
        raise ValueError(f"pin weight threshold must be in (0, 1], got {threshold}")
    w = np.asarray(weights, dtype=np.float64).ravel()
    return np.flatnonzero(w >= threshold).astype(np.int64)


def pin_set(weights: Any, threshold: float = DEFAULT_PIN_THRESHOLD, strength: float = 1.0,
            soft: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """(pinned vertex indices, their engine pin weights) of a pin group at a pin strength.

    With e = weight * strength per vertex: e >= threshold is an exact pin (engine weight 1); with
    ``soft``, 0 < e < threshold is a soft pin of engine weight e, a goal spring of stiffness
    e * pin_stiffness_n_m (see :class:`muslin.Cloth`); e = 0 (or, without ``soft``, e < threshold)
    is free.  Indices sorted, int64; weights float64.
    """
    if not (0.0 < threshold <= 1.0):
        raise ValueError(f"pin weight threshold must be in (0, 1], got {threshold}")
    e = np.asarray(weights, dtype=np.float64).ravel() * max(0.0, float(strength))
    exact = e >= threshold
    held = exact | (e > 0.0) if soft else exact
    indices = np.flatnonzero(held).astype(np.int64)
    return indices, np.where(exact[indices], 1.0, e[indices])


#: Vertex-group material maps: the add-on's property prefix (``<prefix>_group``, ``<prefix>_factor``)
#: -> the engine's per-vertex map (a ``muslin.Cloth`` keyword).
MATERIAL_MAPS = {
    "membrane": "membrane_scale",
    "bending": "bending_scale",
    "mass": "mass_scale",
    "shrink": "rest_length_scale",
}


def map_scale(weights: Any, factor: float) -> np.ndarray:
    """Per-vertex factor of a vertex-group map: 1 + weight * (factor - 1).

    Vertices outside the group (weight 0) keep the material as it is; weight 1 gets ``factor``;
    weights between blend linearly (e.g. a shrink group of factor 0.9 at weight 0.5 shrinks by 5%).
    The engine checks the resulting ranges and names the cloth and the map.
    """
    if not math.isfinite(factor):
        raise ValueError(f"a vertex-group map factor must be a finite number, got {factor}")
    w = np.clip(np.asarray(weights, dtype=np.float64).ravel(), 0.0, 1.0)
    return 1.0 + w * (float(factor) - 1.0)


# --------------------------------------------------------------------------------------------------
# Air drag: per material, with a scene-wide override


def with_air_drag(material: Any, normal_n_s_m3: float, tangential_n_s_m3: float):
    """``material`` (a preset name or ``muslin.Material``) as a ``muslin.Material`` with its own air
    drag: ``normal_n_s_m3`` against motion along the surface normal, ``tangential_n_s_m3`` in its
    plane (N s/m^3, both >= 0). The other fields are the material's, unchanged."""
    from . import Material

    for name, value in (("normal", normal_n_s_m3), ("tangential", tangential_n_s_m3)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
            raise ValueError(f"the material's {name} air drag must be a number >= 0 (N s/m^3), got {value!r}")
    out = Material.preset(material) if isinstance(material, str) else Material(**_material_fields(material))
    out.drag_normal_n_s_m3, out.drag_tangential_n_s_m3 = float(normal_n_s_m3), float(tangential_n_s_m3)
    out.validate()
    return out


def _material_fields(material) -> dict[str, Any]:
    """The keywords that rebuild ``material`` (a copy, so the caller's stays as it is)."""
    names = ("density_kg_m2", "thickness_m", "youngs_modulus_pa", "poisson_ratio", "bending_stiffness_n_m",
             "damping_s", "warp_stiffness_n_m", "weft_stiffness_n_m", "shear_stiffness_n_m", "strain_limit",
             "drag_normal_n_s_m3", "drag_tangential_n_s_m3")
    return {name: getattr(material, name) for name in names}


def scene_air_drag(override: bool, air_drag: float) -> float | None:
    """The simulator's ``air_drag`` for a scene: ``air_drag`` (N s/m^3, isotropic, replacing every
    material's own) when the scene overrides, else None: each material's own drag, and the engine's
    default for materials without one."""
    return float(air_drag) if override else None


# --------------------------------------------------------------------------------------------------
# Force fields (Blender's Wind and Turbulence) -> the air's velocity at the cloth's vertices


@dataclasses.dataclass(frozen=True)
class ForceField:
    """A Wind or Turbulence field object, read into plain values (the engine's wind is the air's
    velocity in its drag law, ``muslin.Simulator.set_wind``).

    kind          "WIND" or "TURBULENCE"
    strength      the air's speed, m/s (Muslin's reading of Blender's Strength)
    matrix_world  4 x 4 field-object-to-world-metres matrix: a Wind blows along its local +Z axis;
                  a Turbulence's noise is anchored at its origin
    noise         Wind only: turbulence added, as a fraction of the strength (Blender's Noise)
    size          Turbulence only: the noise's scale, metres (0: 1 m)
    seed          the noise's seed (Blender's Seed)
    Blender's Flow, Shape and falloff settings are not used: every field is air moving through the
    drag model, the same everywhere (Wind) or varying smoothly in space and time (Turbulence).
    """

    kind: str
    strength: float
    matrix_world: np.ndarray
    noise: float = 0.0
    size: float = 1.0
    seed: int = 0


def _vector_noise(points: np.ndarray, time_s: float, seed: int) -> np.ndarray:
    """A smooth, divergence-free-ish deterministic vector field of unit RMS: a sum of 8 travelling
    waves with directions and phases drawn from ``seed`` (points in units of the noise size)."""
    rng = np.random.default_rng(int(seed) & 0xFFFFFFFF)
    waves = 8
    k = rng.normal(size=(waves, 3))
    k *= (2.0 * math.pi / np.linalg.norm(k, axis=1))[:, None]      # one wavelength per noise size
    amplitude = rng.normal(size=(waves, 3))
    amplitude -= np.einsum("wi,wi->w", amplitude, k)[:, None] * k / np.einsum("wi,wi->w", k, k)[:, None]
    phase = rng.uniform(0.0, 2.0 * math.pi, size=waves)
    omega = rng.uniform(0.5, 2.0, size=waves) * 2.0 * math.pi      # periods of 0.5 to 2 s
    arg = points @ k.T + omega * float(time_s) + phase              # (n, waves)
    field = np.sin(arg) @ amplitude
    rms = math.sqrt(0.5 * float(np.einsum("wi,wi->", amplitude, amplitude)))
    return field / rms


def wind_velocity(points: Any, fields: Iterable[ForceField], time_s: float = 0.0) -> np.ndarray:
    """The air's velocity (m/s, #V x 3) at world ``points`` (#V x 3 metres) at ``time_s``: the sum
    over ``fields`` of strength x direction for a Wind (plus noise x strength x a unit turbulence)
    and strength x a unit smooth turbulence of scale ``size`` for a Turbulence."""
    p = as_points(points, "wind points")
    out = np.zeros_like(p)
    for f in fields:
        m = np.asarray(f.matrix_world, dtype=np.float64)
        if f.kind == "WIND":
            axis = m[:3, 2]
            norm = float(np.linalg.norm(axis))
            if norm > 0.0:
                out += float(f.strength) * axis / norm
            if f.noise:
                out += float(f.noise) * float(f.strength) * _vector_noise(p, time_s, f.seed)
        elif f.kind == "TURBULENCE":
            size = float(f.size) if f.size > 0 else 1.0
            out += float(f.strength) * _vector_noise((p - m[:3, 3]) / size, time_s, f.seed)
        else:
            raise ValueError(f"force field kind must be 'WIND' or 'TURBULENCE', got {f.kind!r}")
    return out


# --------------------------------------------------------------------------------------------------
# Cache paths

_UNSAFE_FILENAME_CHARS = re.compile(r"[^A-Za-z0-9._-]+")


def safe_filename(name: str) -> str:
    """``name`` reduced to a portable file-name stem (letters, digits, ``.``, ``_``, ``-``)."""
    stem = _UNSAFE_FILENAME_CHARS.sub("_", name).strip("._ ")
    return stem or "object"


def default_cache_path(object_name: str, blend_filepath: str = "", tempdir: str | None = None, *,
                       scene_name: str = "Scene", session: str = "") -> str:
    """Where a bake of ``object_name`` in scene ``scene_name`` goes when the user has not chosen a path.

    Saved file ``/proj/shot010.blend``: ``//muslin/shot010/<scene>/<object>.pc2`` (Blender-relative,
    so the cache moves with the project). Each .blend and each of its scenes has its own folder, so
    shot010 and shot020 in one folder, or two scenes of one file, never share a cache.
    Unsaved file: ``<tempdir>/muslin/unsaved-<session>/<scene>/<object>.pc2`` (``tempfile.gettempdir()``
    by default; not Blender's per-session temp folder, which is deleted on exit). ``session`` tells
    apart Blender sessions running side by side (the add-on passes its process id); saving the file
    moves such caches next to it (see the add-on's save handler).
    """
    filename = safe_filename(object_name) + CACHE_EXTENSION
    scene = safe_filename(scene_name)
    if blend_filepath:
        blend = safe_filename(os.path.splitext(os.path.basename(blend_filepath))[0])
        return "//" + "/".join((CACHE_DIRNAME, blend, scene, filename))
    unsaved = f"unsaved-{safe_filename(session)}" if session else "unsaved"
    return os.path.join(tempdir or tempfile.gettempdir(), CACHE_DIRNAME, unsaved, scene, filename)


def temporary_cache_root(tempdir: str | None = None) -> str:
    """The folder under which :func:`default_cache_path` puts the caches of unsaved files."""
    return os.path.join(tempdir or tempfile.gettempdir(), CACHE_DIRNAME)


def resolve_cache_path(path: str, blend_filepath: str = "") -> str:
    """Absolute file path for ``path``, expanding Blender's ``//`` (relative to the .blend's folder).

    Raises ValueError for an empty path, a ``//`` path in an unsaved file, or a folder.
    """
    if not path:
        raise ValueError("the cache path is empty; pick a file path or leave it to the default")
    if path.startswith("//"):
        if not blend_filepath:
            raise ValueError(
                f"cache path '{path}' is relative to the .blend file, but the file is not saved; "
                "save the .blend first or choose an absolute cache path"
            )
        base = os.path.dirname(os.path.abspath(blend_filepath))
        path = os.path.join(base, *path[2:].replace("\\", "/").split("/"))
    path = os.path.abspath(os.path.expanduser(path))
    if os.path.isdir(path) or path.endswith(os.sep):
        raise ValueError(f"cache path '{path}' is a folder; give a file name such as cloth{CACHE_EXTENSION}")
    return path
