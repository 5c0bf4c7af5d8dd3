"""Blender <-> engine mapping, without bpy.

Everything the Blender add-on does that is not reading or writing Blender data lives here, as plain
functions on numpy arrays, so it is tested without Blender and shared with the command line
(``muslin bake``):

- mesh arrays (local positions, loop-triangle vertex indices, a 4x4 world matrix) -> a validated
  :class:`ClothMesh` in world space, metres, in the mesh's own vertex order;
- vertex-group memberships -> per-vertex weights -> pinned vertex indices;
- where a bake's point cache goes (next to the saved .blend, or a temp folder);
- the bake frame loop :func:`bake_frames`, which drives :class:`muslin.Simulator` and a point-cache
  writer (``write_frame((n, 3))``), one sample per scene frame.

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
import time
from collections.abc import Callable, Iterable, Iterator
from typing import Any, Protocol

import numpy as np

#: Folder, relative to the saved .blend (``//``), that holds baked point caches.
CACHE_DIRNAME = "muslin"
#: Point-cache file extension written by the add-on.
CACHE_EXTENSION = ".pc2"
#: Default minimum vertex-group weight for a vertex to count as pinned.
DEFAULT_PIN_THRESHOLD = 0.5

#: Solver quality levels: name -> (CG relative tolerance, CG iteration limit).
QUALITY_LEVELS: dict[str, tuple[float, int]] = {
    "DRAFT": (1e-3, 200),
    "STANDARD": (1e-5, 1000),
    "HIGH": (1e-7, 4000),
}


# --------------------------------------------------------------------------------------------------
# Meshes and transforms


@dataclasses.dataclass(frozen=True)
class ClothMesh:
    """A cloth ready for :class:`muslin.Cloth`: world space, metres, the mesh's own vertex order.

    vertices  #V x 3 float64, metres
    triangles #F x 3 int64 indices into ``vertices``
    pinned    #P int64, sorted, unique indices into ``vertices``
    """

    name: str
    vertices: np.ndarray
    triangles: np.ndarray
    pinned: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, dtype=np.int64))

    @property
    def num_vertices(self) -> int:
        return int(self.vertices.shape[0])

    def with_pinned(self, pinned: Iterable[int] | np.ndarray) -> ClothMesh:
        """A copy with ``pinned`` (validated) as its pinned vertex indices."""
        return dataclasses.replace(self, pinned=validate_indices(pinned, self.num_vertices, self.name))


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


def validate_indices(indices: Any, num_vertices: int, name: str = "mesh") -> np.ndarray:
    """Sorted unique int64 vertex indices, each in [0, num_vertices)."""
    idx = np.asarray([] if indices is None else indices)
    if idx.size == 0:
        return np.zeros(0, dtype=np.int64)
    if idx.dtype.kind not in "iu":
        raise TypeError(f"'{name}': vertex indices must be integers, got {idx.dtype}")
    idx = np.unique(idx.astype(np.int64).ravel())
    if idx[0] < 0 or idx[-1] >= num_vertices:
        bad = int(idx[0] if idx[0] < 0 else idx[-1])
        raise ValueError(f"'{name}': vertex index {bad} is out of range for {num_vertices} vertices")
    return idx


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
    pinned: Any = None,
) -> ClothMesh:
    """A world-space :class:`ClothMesh` from an (evaluated) mesh's arrays.

    local_positions        #V x 3 (or flat 3*#V) positions in the object's local space
    loop_triangle_vertices #F x 3 (or flat) vertex indices of ``mesh.loop_triangles``
    matrix_world           4 x 4 object-to-world matrix (identity when None)
    unit_scale             metres per Blender unit
    pinned                 optional vertex indices to pin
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
    return ClothMesh(name=name, vertices=vertices, triangles=triangles,
                     pinned=validate_indices(pinned, local.shape[0], name))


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


# --------------------------------------------------------------------------------------------------
# Cache paths

_UNSAFE_FILENAME_CHARS = re.compile(r"[^A-Za-z0-9._-]+")


def safe_filename(name: str) -> str:
    """``name`` reduced to a portable file-name stem (letters, digits, ``.``, ``_``, ``-``)."""
    stem = _UNSAFE_FILENAME_CHARS.sub("_", name).strip("._ ")
    return stem or "object"


def default_cache_path(object_name: str, blend_filepath: str = "", tempdir: str | None = None) -> str:
    """Where a bake of ``object_name`` goes when the user has not chosen a path.

    Saved file ``/proj/shot.blend``: ``//muslin/<object>.pc2`` (Blender-relative, so the cache
    moves with the project).  Two .blend files in one folder baking objects of the same name share
    that path; give one of them its own cache path (the add-on refuses a bake whose cache holds
    another mesh, so nothing is silently mixed).
    Unsaved file: ``<tempdir>/muslin/<object>.pc2`` (``tempfile.gettempdir()`` by default; not
    Blender's per-session temp folder, which is deleted on exit).
    """
    filename = safe_filename(object_name) + CACHE_EXTENSION
    if blend_filepath:
        return "//" + "/".join((CACHE_DIRNAME, filename))
    return os.path.join(tempdir or tempfile.gettempdir(), CACHE_DIRNAME, filename)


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


# --------------------------------------------------------------------------------------------------
# Bake settings and the frame loop


@dataclasses.dataclass(frozen=True)
class BakeSettings:
    """What a bake needs besides the mesh, in the engine's units.

    material     preset name (see ``muslin.material_presets()``) or a ``muslin.Material``
    frame_rate   scene frames per second; one frame lasts 1/frame_rate s
    substeps     engine steps per frame (dt = 1 / (frame_rate * substeps))
    quality      key of :data:`QUALITY_LEVELS` (CG tolerance and iteration limit)
    gravity      m/s^2, world space
    threads      engine threads (0: all cores)
    air_drag     N s/m^3, or None for the engine's default
    """

    material: Any = "cotton"
    frame_rate: float = 24.0
    substeps: int = 10
    quality: str = "STANDARD"
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    threads: int = 0
    air_drag: float | None = None

    def __post_init__(self) -> None:
        if not (self.frame_rate > 0 and math.isfinite(self.frame_rate)):
            raise ValueError(f"frame rate must be a positive number of frames per second, got {self.frame_rate}")
        if int(self.substeps) != self.substeps or self.substeps < 1:
            raise ValueError(f"substeps must be a whole number >= 1, got {self.substeps}")
        if self.quality not in QUALITY_LEVELS:
            raise ValueError(f"quality must be one of {sorted(QUALITY_LEVELS)}, got {self.quality!r}")
        if len(tuple(self.gravity)) != 3:
            raise ValueError(f"gravity must be three numbers (m/s^2), got {self.gravity!r}")
        if int(self.threads) != self.threads or self.threads < 0:
            raise ValueError(f"threads must be a whole number >= 0 (0: all cores), got {self.threads}")

    @property
    def frame_duration(self) -> float:
        return 1.0 / self.frame_rate

    def simulator_kwargs(self) -> dict[str, Any]:
        """Keyword arguments for :class:`muslin.Simulator`."""
        tolerance, max_iterations = QUALITY_LEVELS[self.quality]
        kwargs: dict[str, Any] = {
            "dt": self.frame_duration / self.substeps,
            "substeps": int(self.substeps),
            "gravity": tuple(float(g) for g in self.gravity),
            "threads": int(self.threads) or (os.cpu_count() or 1),
            "cg_tolerance": tolerance,
            "cg_max_iterations": max_iterations,
        }
        if self.air_drag is not None:
            kwargs["air_drag"] = float(self.air_drag)
        return kwargs


@dataclasses.dataclass(frozen=True)
class FrameMotion:
    """What the scene says about one frame.

    pin_targets        #P x 3 world positions (metres) of the pinned vertices at this frame, in the
                       order of ``ClothMesh.pinned``; None keeps pins where they are
    output_from_world  4 x 4 map from world metres to the coordinates written to the cache (for
                       Blender's Mesh Cache modifier: the object's local space); None writes world
    """

    pin_targets: np.ndarray | None = None
    output_from_world: np.ndarray | None = None


class FrameWriter(Protocol):
    def write_frame(self, positions: np.ndarray) -> None: ...


@dataclasses.dataclass
class BakeResult:
    frame_start: int
    frame_end: int          # last frame written (== requested end unless cancelled)
    samples: int            # samples written: frame_end - frame_start + 1
    cancelled: bool
    seconds: float
    positions: np.ndarray   # world positions (metres) at frame_end, a copy


def _output(motion: FrameMotion | None, positions: np.ndarray) -> np.ndarray:
    if motion is None or motion.output_from_world is None:
        return np.array(positions, dtype=np.float64)
    return apply_matrix(motion.output_from_world, positions)


def _pin_targets(cloth: ClothMesh, motion: FrameMotion | None, frame: int) -> np.ndarray | None:
    if motion is None or motion.pin_targets is None or cloth.pinned.size == 0:
        return None
    targets = np.asarray(motion.pin_targets, dtype=np.float64)
    if targets.shape != (cloth.pinned.size, 3):
        raise ValueError(
            f"'{cloth.name}': frame {frame} gave pin targets of shape {targets.shape}, expected "
            f"({cloth.pinned.size}, 3); the mesh's vertex count must not change during the bake"
        )
    return targets


def iter_bake_frames(
    cloth: ClothMesh,
    frame_start: int,
    frame_end: int,
    writer: FrameWriter,
    *,
    settings: BakeSettings | None = None,
    motion: Callable[[int], FrameMotion] | None = None,
) -> Iterator[tuple[int, np.ndarray]]:
    """Bake ``cloth`` one frame per iteration; see :func:`bake_frames`.

    Yields ``(frame, positions)`` after each sample is written, the first being ``frame_start``
    with the initial positions. ``positions`` is the simulator's live #V x 3 world view: copy it to
    keep it. A modal operator steps this generator from a timer; closing it stops the bake.
    """
    from . import Cloth, Simulator  # the compiled engine, imported only when a bake runs

    frame_start, frame_end = int(frame_start), int(frame_end)
    if frame_end < frame_start:
        raise ValueError(f"frame range {frame_start}..{frame_end} is empty; set the end frame at or after the start")
    settings = settings or BakeSettings()
    engine_cloth = Cloth(cloth.vertices, cloth.triangles, material=settings.material,
                         pinned=cloth.pinned if cloth.pinned.size else None, name=cloth.name)
    sim = Simulator(engine_cloth, **settings.simulator_kwargs())

    start_motion = motion(frame_start) if motion else None
    positions = sim.positions(0)
    writer.write_frame(_output(start_motion, positions))
    yield frame_start, positions
    for frame in range(frame_start + 1, frame_end + 1):
        frame_motion = motion(frame) if motion else None
        sim.advance_frame(pin_targets=_pin_targets(cloth, frame_motion, frame))
        positions = sim.positions(0)
        writer.write_frame(_output(frame_motion, positions))
        yield frame, positions


def bake_frames(
    cloth: ClothMesh,
    frame_start: int,
    frame_end: int,
    writer: FrameWriter,
    *,
    settings: BakeSettings | None = None,
    motion: Callable[[int], FrameMotion] | None = None,
    on_frame: Callable[[int, np.ndarray], bool | None] | None = None,
) -> BakeResult:
    """Simulate ``cloth`` over ``frame_start..frame_end`` (inclusive), one cache sample per frame.

    The first sample is the initial positions at ``frame_start``; each later frame advances the
    simulator by one frame (``settings.substeps`` steps) and writes one sample, so a range of N
    frames writes N samples. ``motion(frame)`` (optional) is called once per frame, before that
    frame is simulated, for pin targets and the output transform. ``on_frame(frame, positions)``
    is called after each sample is written; returning False stops the bake (``cancelled``).
    The caller owns ``writer`` (opens and closes it). Engine errors (``muslin.SimulationError``,
    ValueError for bad input) propagate.
    """
    t0 = time.perf_counter()
    last_frame, last_positions, cancelled = int(frame_start), None, False
    frames = iter_bake_frames(cloth, frame_start, frame_end, writer, settings=settings, motion=motion)
    try:
        for frame, positions in frames:
            last_frame, last_positions = frame, positions
            if on_frame is not None and on_frame(frame, positions) is False:
                cancelled = frame < int(frame_end)
                break
    finally:
        frames.close()
    return BakeResult(
        frame_start=int(frame_start),
        frame_end=last_frame,
        samples=last_frame - int(frame_start) + 1,
        cancelled=cancelled,
        seconds=time.perf_counter() - t0,
        positions=np.array(last_positions, dtype=np.float64),
    )
