"""Scene-level baking, without bpy: many cloths and colliders in one simulator, one PC2 per cloth.

This is the frame loop that the Blender add-on's blocking Bake, its modal (UI) Bake and the
``muslin bake FILE.blend`` command all drive; they differ only in who calls :meth:`SceneBake.frames`
and how often. The Blender side reads the evaluated scene into plain arrays (a :class:`SceneFrame`
per frame, through the ``motion(frame)`` callback) and writes results back; everything here works
on numpy arrays and files and is tested without Blender.

What a bake does per scene frame f (after the first, which writes the start positions):

1. ``motion(f)`` gives the scene at the end of the frame: each collider's world positions, each
   cloth object's own evaluated positions (pin targets: pinned vertices ride the rig) and its pin
   strength, and the map from world metres to the coordinates a cache stores;
2. the simulator advances one frame (colliders and pins are interpolated within it);
3. one sample per cloth is appended to its PC2 (flushed), then the engine state is checkpointed
   beside the first cloth's cache (``<cache>.state.npz``, written atomically).

So a cancelled or crashed bake keeps every finished frame, and :meth:`SceneBake.frames` with
``resume=True`` continues from the checkpoint's frame, bit-identically to an uninterrupted bake.

Pin strength. A vertex is pinned exactly at frame f while ``e = weight * strength(f) >= threshold``;
with soft pins (the default), a vertex with 0 < e < threshold is held by a goal spring of stiffness
e * pin_stiffness_n_m toward its target (:func:`muslin.blender_mapping.pin_set`). The engine's pin
set and weights are fixed per :class:`muslin.Simulator`, so when they change the bake builds a new
Simulator with the new set and moves the state over with ``state()``/``restore_state()`` at that
frame boundary (positions and velocities are per vertex, pinned or not, so they carry over as they
are; a released vertex keeps its velocity and moves freely from then on).

Shapes: positions are #V x 3 float64 world metres; matrices 4 x 4 as in :mod:`.blender_mapping`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import os
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import numpy as np

from .blender_mapping import ClothMesh, ForceField, apply_matrix, pin_set, wind_velocity
from .quality import level as quality_level
from .simulation import DEFAULT_PIN_STIFFNESS_N_M, DEFAULT_SEAM_STIFFNESS_N_M, collider_default, default_setting

#: Drape stops at rest, when no vertex moves faster than this (m/s) at the end of a frame, or after
#: DRAPE_MAX_FRAMES frames, whichever comes first.
DRAPE_REST_SPEED_M_S = 0.01
DRAPE_MAX_FRAMES = 240
#: Default cloth-cloth contact distance, metres (the engine's).
DEFAULT_SELF_CONTACT_DISTANCE_M = default_setting("self_contact_distance_m")

#: Bake quality (the add-on's names) -> the simulator's quality level (muslin.quality): time step,
#: CG tolerance and collision passes.
QUALITY_LEVELS: dict[str, str] = {"DRAFT": "draft", "STANDARD": "default", "HIGH": "high"}


class BakeInputError(ValueError):
    """Input a user can fix (the message names the object and the fix)."""


@dataclasses.dataclass(frozen=True)
class BakeSettings:
    """What a bake needs besides the mesh, in the engine's units.

    material     preset name (see ``muslin.material_presets()``) or a ``muslin.Material``
    frame_rate   scene frames per second; one frame lasts 1/frame_rate s
    substeps     engine steps per frame (dt = 1 / (frame_rate * substeps)); None: the quality
                 level's step (1/72 s at STANDARD), rounded to a whole number per frame
    quality      key of :data:`QUALITY_LEVELS` (time step, CG tolerance, collision passes)
    gravity      m/s^2, world space
    threads      engine threads (0: all cores)
    air_drag     N s/m^3, isotropic, replacing every material's own drag; None: each material's
                 own (``Material.drag_normal_n_s_m3`` / ``drag_tangential_n_s_m3``), and the
                 engine's default for materials without one
    untangle     move cloth that starts through a collider or a cloth clean before the first
                 frame (``muslin.Simulator(untangle=)``, docs/untangle.md); False: such a start
                 is simulated as it is
    self_contact_stiffness  the cloth-cloth contact springs, in units of a pair's effective mass
                 per step squared (``muslin.Simulator(self_contact_stiffness=)``); None: the
                 engine's default; 0: the stopping impulses alone (a layer on a layer never rests)
    """

    material: Any = "cotton"
    frame_rate: float = 24.0
    substeps: int | None = None
    quality: str = "STANDARD"
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    threads: int = 0
    air_drag: float | None = None
    untangle: bool = True
    self_contact_stiffness: float | None = None

    def __post_init__(self) -> None:
        if not (self.frame_rate > 0 and math.isfinite(self.frame_rate)):
            raise ValueError(f"frame rate must be a positive number of frames per second, got {self.frame_rate}")
        if self.quality not in QUALITY_LEVELS:
            raise ValueError(f"quality must be one of {sorted(QUALITY_LEVELS)}, got {self.quality!r}")
        if self.substeps is None:
            substeps = quality_level(QUALITY_LEVELS[self.quality]).substeps_for(self.frame_duration)
            object.__setattr__(self, "substeps", substeps)
        if int(self.substeps) != self.substeps or self.substeps < 1:
            raise ValueError(f"substeps must be a whole number >= 1, got {self.substeps}")
        if len(tuple(self.gravity)) != 3:
            raise ValueError(f"gravity must be three numbers (m/s^2), got {self.gravity!r}")
        if int(self.threads) != self.threads or self.threads < 0:
            raise ValueError(f"threads must be a whole number >= 0 (0: all cores), got {self.threads}")

    @property
    def frame_duration(self) -> float:
        return 1.0 / self.frame_rate

    def simulator_kwargs(self) -> dict[str, Any]:
        """Keyword arguments for :class:`muslin.Simulator`."""
        kwargs: dict[str, Any] = {
            "quality": QUALITY_LEVELS[self.quality],
            "dt": self.frame_duration / self.substeps,
            "substeps": int(self.substeps),
            "gravity": tuple(float(g) for g in self.gravity),
            "threads": int(self.threads) or (os.cpu_count() or 1),
        }
        if self.air_drag is not None:
            kwargs["air_drag"] = float(self.air_drag)
        if self.self_contact_stiffness is not None:
            kwargs["self_contact_stiffness"] = float(self.self_contact_stiffness)
        return kwargs


@dataclasses.dataclass(frozen=True)
class ClothSpec:
    """One cloth object of a scene bake.

    mesh           world-space mesh at the first frame; also the rest shape (unstretched, unbent)
                   unless ``start_positions`` is given
    cache_path     absolute path of the PC2 this cloth is baked to
    material       preset name or ``muslin.Material``
    pin_weights    #V weights of the pin vertex group (None: nothing pinned)
    pin_threshold  a vertex is pinned while weight * strength >= threshold
    self_collision whether this cloth takes part in cloth-cloth collision
    self_contact_distance_m  this cloth's cloth-cloth contact distance (metres; a pair of cloths
                   keeps the mean of their two)
    friction       the cloth's own Coulomb friction, against colliders (None: each collider's
                   alone) and against cloth (None: frictionless); see muslin.Cloth
    start_positions  #V x 3 world positions the bake starts from when they differ from the rest
                   shape ``mesh`` (Blender's Rest Shape Key: rest = the key, start = the evaluated
                   mesh, e.g. a Drape); None: it starts at rest
    rest_vertices  #V x 3 world-space rest shape when it differs from ``mesh``, which is then the
                   start (the engine's ``Cloth(rest_vertices=)``); None: ``mesh`` is the rest shape.
                   Give one of start_positions and rest_vertices, not both
    soft_pins      vertices below the threshold (weight * strength > 0) are held by goal springs
    pin_stiffness_n_m  a soft pin's spring at engine weight 1, N/m (weight e: e times this)
    membrane_scale, bending_scale, mass_scale, rest_length_scale
                   #V per-vertex factors on the material (None: 1), as ``muslin.Cloth`` takes them
    collide_with   names of the colliders this cloth collides with, e.g. a Blender collection's objects
                   (names that are no collider of the bake are ignored); None: all of them
    pressure_pa    gauge pressure inside a closed cloth, Pa (muslin.Cloth)
    seams          (side_a, side_b) vertex index lists sewn together and welded once closed
                   (muslin.Cloth(seams=); from Blender, the loose edges between panels)
    seam_stiffness_n_m  each sewn pair's spring while a seam is open, N/m
    uv             #F x 3 x 2 texture coordinates per triangle corner: the warp direction of an
                   orthotropic material runs along increasing u (muslin.Cloth(uv=)); None: the default
    """

    mesh: ClothMesh
    cache_path: str
    material: Any = "cotton"
    pin_weights: np.ndarray | None = None
    pin_threshold: float = 0.5
    self_collision: bool = True
    self_contact_distance_m: float = DEFAULT_SELF_CONTACT_DISTANCE_M
    friction: float | None = None
    start_positions: np.ndarray | None = None
    rest_vertices: np.ndarray | None = None
    soft_pins: bool = True
    pin_stiffness_n_m: float = DEFAULT_PIN_STIFFNESS_N_M
    membrane_scale: np.ndarray | None = None
    bending_scale: np.ndarray | None = None
    mass_scale: np.ndarray | None = None
    rest_length_scale: np.ndarray | None = None
    collide_with: tuple[str, ...] | None = None
    pressure_pa: float = 0.0
    seams: tuple = ()
    seam_stiffness_n_m: float = DEFAULT_SEAM_STIFFNESS_N_M
    uv: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.start_positions is not None and self.rest_vertices is not None:
            raise BakeInputError(f"cloth '{self.mesh.name}': give start_positions (the mesh is the rest shape) or "
                                 "rest_vertices (the mesh is the start), not both")
        if self.start_positions is not None:
            start = np.asarray(self.start_positions)
            if start.shape != self.mesh.vertices.shape or not np.isfinite(start).all():
                raise BakeInputError(f"cloth '{self.mesh.name}': start_positions must be finite and of shape "
                                     f"{self.mesh.vertices.shape} (one position per mesh vertex); got "
                                     f"{start.shape}")

    @property
    def name(self) -> str:
        return self.mesh.name

    @property
    def start_vertices(self) -> np.ndarray:
        """World positions at the first frame (the rest shape unless start_positions is given)."""
        return self.mesh.vertices if self.start_positions is None else np.asarray(self.start_positions, np.float64)

    def pins_at(self, strength: float) -> tuple[np.ndarray, np.ndarray]:
        """(sorted pinned vertex indices, their engine weights: 1 exact, below 1 soft) at pin
        ``strength`` (0: none, 1: the group's own weights)."""
        if self.pin_weights is None or strength <= 0.0:
            return np.zeros(0, dtype=np.int64), np.zeros(0)
        return pin_set(self.pin_weights, self.pin_threshold, strength, self.soft_pins)

    def pinned_at(self, strength: float) -> np.ndarray:
        """Sorted vertex indices pinned (exactly or softly) at pin ``strength``."""
        return self.pins_at(strength)[0]

    @property
    def maps(self) -> dict[str, np.ndarray]:
        """The per-vertex material maps given, by ``muslin.Cloth`` keyword."""
        return {name: np.asarray(value, np.float64) for name in
                ("membrane_scale", "bending_scale", "mass_scale", "rest_length_scale")
                if (value := getattr(self, name)) is not None}


@dataclasses.dataclass(frozen=True)
class ColliderSpec:
    """One collider object: world-space triangles at the first frame."""

    name: str
    vertices: np.ndarray
    triangles: np.ndarray
    contact_distance_m: float = collider_default("contact_distance_m")
    friction: float = collider_default("friction")
    one_sided: bool = False  # only the faces' fronts repel cloth (muslin.Collider)


@dataclasses.dataclass(frozen=True)
class ClothFrame:
    """A cloth object at one frame.

    pin_source         #V x 3 world positions of the object's own evaluated mesh (pinned vertices
                       go there); None keeps pins where they are
    pin_strength       multiplies the pin group's weights (keyframable in Blender)
    output_from_world  4 x 4 map from world metres to the coordinates its cache stores; None: world
    """

    pin_source: np.ndarray | None = None
    pin_strength: float = 1.0
    output_from_world: np.ndarray | None = None


@dataclasses.dataclass(frozen=True)
class SceneFrame:
    """The scene at one frame: one :class:`ClothFrame` per cloth, world positions per collider, and
    the force fields blowing during the frame (evaluated at each cloth vertex where the frame starts,
    at ``time_s``, the frame's start in seconds)."""

    cloths: Sequence[ClothFrame]
    colliders: Sequence[np.ndarray] = ()
    wind_fields: Sequence[ForceField] = ()
    time_s: float = 0.0


SceneMotion = Callable[[int], SceneFrame]


@dataclasses.dataclass(frozen=True)
class BakeProgress:
    """Yielded after each finished frame: every cache holds frames frame_start..frame."""

    frame: int
    frame_start: int
    frame_end: int
    seconds: float

    @property
    def frames_done(self) -> int:
        return self.frame - self.frame_start + 1

    @property
    def frames_total(self) -> int:
        return self.frame_end - self.frame_start + 1


@dataclasses.dataclass
class SceneBakeResult:
    frame_start: int
    frame_end: int        # last frame in the caches
    resumed_from: int | None  # the checkpoint frame a resumed bake started after
    cancelled: bool
    seconds: float

    @property
    def samples(self) -> int:
        return self.frame_end - self.frame_start + 1


def _material_key(material: Any) -> str:
    if isinstance(material, str):
        return material
    key = tuple(float(getattr(material, f)) for f in (
        "density_kg_m2", "thickness_m", "youngs_modulus_pa", "poisson_ratio", "bending_stiffness_n_m", "damping_s"))
    # Issue 12's fields only where set, so isotropic materials keep their digest.
    extra = tuple(-1.0 if getattr(material, f) is None else float(getattr(material, f)) for f in (
        "warp_stiffness_n_m", "weft_stiffness_n_m", "shear_stiffness_n_m", "strain_limit", "drag_normal_n_s_m3",
        "drag_tangential_n_s_m3"))
    return repr(key + extra if any(x != d for x, d in zip(extra, (0.0, 0.0, 0.0, -1.0, -1.0, -1.0))) else key)


def _scene_digest(cloths: Sequence[ClothSpec], colliders: Sequence[ColliderSpec], settings: BakeSettings) -> str:
    """SHA-256 of everything that shapes the result besides the frame range: rest geometry and
    topology, materials, pin groups, contact settings and the solver settings (not the thread count,
    which changes no result)."""
    h = hashlib.sha256()

    def add(*values: Any) -> None:
        for value in values:
            if isinstance(value, np.ndarray):
                a = np.ascontiguousarray(value)
                h.update(f"{a.dtype.str}{a.shape}".encode())
                h.update(a.tobytes())
            else:
                h.update(repr(value).encode())
            h.update(b"|")

    for c in cloths:
        add("cloth", c.name, np.asarray(c.mesh.vertices, np.float64), np.asarray(c.mesh.triangles, np.int64),
            _material_key(c.material), None if c.pin_weights is None else np.asarray(c.pin_weights, np.float64),
            float(c.pin_threshold), bool(c.self_collision), float(c.self_contact_distance_m), c.friction,
            None if c.start_positions is None else np.asarray(c.start_positions, np.float64),
            None if c.rest_vertices is None else np.asarray(c.rest_vertices, np.float64))
        # Added with soft pins and maps; scenes without them hash as before.
        if not c.soft_pins or c.pin_stiffness_n_m != DEFAULT_PIN_STIFFNESS_N_M or c.maps:
            add("pins and maps", bool(c.soft_pins), float(c.pin_stiffness_n_m), sorted(c.maps), *c.maps.values())
        if c.seams:  # added with seams; scenes without them hash as before
            add("seams", float(c.seam_stiffness_n_m), *[np.asarray(side) for seam in c.seams for side in seam])
        if c.collide_with is not None:
            add("collides with", sorted(c.collide_with))
        if c.pressure_pa:
            add("pressure", float(c.pressure_pa))
        if c.uv is not None:
            add("uv", np.asarray(c.uv, np.float64))
    for c in colliders:
        add("collider", c.name, np.asarray(c.vertices, np.float64), np.asarray(c.triangles, np.int64),
            float(c.contact_distance_m), float(c.friction))
        if c.one_sided:
            add("one-sided")
    kwargs = settings.simulator_kwargs()
    kwargs.pop("threads")
    add("settings", sorted(kwargs.items()), _material_key(settings.material))
    return h.hexdigest()


def _fingerprint(cloths: Sequence[ClothSpec], colliders: Sequence[ColliderSpec], frame_start: int,
                 settings: BakeSettings) -> dict[str, Any]:
    # What must match for a checkpoint to continue this bake: the scene, where it started, the step.
    return {
        "cloth_vertices": [c.mesh.num_vertices for c in cloths] or [0],
        "collider_vertices": [len(c.vertices) for c in colliders] or [0],
        "cloth_names": [c.name for c in cloths] or [""],
        "frame_start": int(frame_start),
        "substeps": int(settings.substeps),
        "frame_rate": float(settings.frame_rate),
        "scene_sha256": _scene_digest(cloths, colliders, settings),
    }


def _check_shape(array: Any, rows: int, what: str, frame: int) -> np.ndarray:
    a = np.asarray(array, dtype=np.float64)
    if a.shape != (rows, 3):
        raise BakeInputError(
            f"{what} has {a.shape[0] if a.ndim else 0} vertices at frame {frame} but {rows} at the first frame; "
            "a bake needs a fixed vertex count, so remove or apply the modifiers that add or remove vertices"
        )
    return a


def _truncate_to_checkpoint(path: str, num_samples: int) -> None:
    """Cut the cache at ``path`` back to the ``num_samples`` frames its checkpoint holds."""
    from .cache import read_pc2_header, truncate_pc2

    held = read_pc2_header(path)["num_samples_readable"]
    if held < num_samples:
        raise BakeInputError(
            f"cache {path} holds {held} frames but its checkpoint is {num_samples} "
            "frames in; the cache and checkpoint do not belong together: bake from the start"
        )
    truncate_pc2(path, num_samples)


class SceneBake:
    """One bake of a scene: all cloths in one :class:`muslin.Simulator` with all colliders.

    ``frames()`` is a generator (one :class:`BakeProgress` per finished frame) for callers that
    interleave the bake with other work (Blender's modal operator); ``run()`` drives it to the end
    for blocking callers. Close the generator (or return False from ``run``'s callback) to cancel;
    the caches then hold every finished frame.
    """

    def __init__(self, cloths: Sequence[ClothSpec], colliders: Sequence[ColliderSpec], frame_start: int,
                 frame_end: int, motion: SceneMotion, settings: BakeSettings | None = None, *,
                 checkpoint: bool = True, identity: dict[str, Any] | None = None):
        if not cloths:
            raise BakeInputError("nothing to bake: mark at least one mesh as Muslin cloth")
        if int(frame_end) < int(frame_start):
            raise BakeInputError(f"frame range {frame_start}..{frame_end} is empty; set the end frame at or after the start")
        paths = [os.path.normpath(c.cache_path) if c.cache_path else f"<no cache {i}>" for i, c in enumerate(cloths)]
        if len(set(paths)) != len(paths):
            dup = next(p for p in paths if paths.count(p) > 1)
            names = [c.name for c, p in zip(cloths, paths) if p == dup]
            raise BakeInputError(f"'{names[0]}' and '{names[1]}' would bake to the same cache {dup}; "
                                 "give one of them another Cache Path")
        self.cloths = list(cloths)
        self.colliders = list(colliders)
        self.frame_start, self.frame_end = int(frame_start), int(frame_end)
        self.motion = motion
        self.settings = settings or BakeSettings()
        self.checkpoint = checkpoint
        # Who writes the caches (e.g. bake_id, blend, scene): written beside each cache, with the
        # cloth's name and size, when a bake starts (muslin.cache.write_cache_identity). None: no sidecar.
        self.identity = None if identity is None else dict(identity)
        self._sim = None
        self._pin_sets: list[np.ndarray] | None = None

    # --- where things go ---------------------------------------------------------------------------
    @property
    def checkpoint_path(self) -> str:
        from .checkpoint import checkpoint_path

        return os.fspath(checkpoint_path(self.cloths[0].cache_path))

    @property
    def fingerprint(self) -> dict[str, Any]:
        return _fingerprint(self.cloths, self.colliders, self.frame_start, self.settings)

    # --- the simulator -----------------------------------------------------------------------------
    def _build(self, pin_sets: list[tuple[np.ndarray, np.ndarray]], state: dict | None = None):
        from . import Cloth, Collider, Simulator  # the compiled engine, imported only when a bake runs

        # Built at the start positions with the rest shape apart, so that untangling (which moves
        # the start, never the rest shape) sees where the cloth really starts.
        engine_cloths = [Cloth(c.start_vertices, c.mesh.triangles, material=c.material,
                               pinned=pins if pins.size else None, name=c.name, friction=c.friction,
                               rest_vertices=c.rest_vertices if c.start_positions is None else c.mesh.vertices,
                               pin_weights=weights if pins.size and (weights < 1.0).any() else None,
                               pin_stiffness_n_m=c.pin_stiffness_n_m, collide_with=self._collision_collection(c),
                               pressure_pa=c.pressure_pa, self_collision=c.self_collision,
                               self_contact_distance_m=c.self_contact_distance_m,
                               seams=list(c.seams) or None, seam_stiffness_n_m=c.seam_stiffness_n_m, uv=c.uv,
                               **c.maps)
                         for c, (pins, weights) in zip(self.cloths, pin_sets)]
        engine_colliders = [Collider(c.vertices, c.triangles, contact_distance_m=c.contact_distance_m, friction=c.friction,
                                     name=c.name, one_sided=c.one_sided) for c in self.colliders]
        self_colliding = [c for c in self.cloths if c.self_collision]
        # Each cloth keeps its own contact distance (a pair the mean of its two); the simulator's,
        # the largest, sets the detection margins (see docs/API.md).
        sim = Simulator(engine_cloths, colliders=engine_colliders, self_collision=bool(self_colliding),
                        self_contact_distance_m=max((c.self_contact_distance_m for c in self_colliding),
                                                    default=DEFAULT_SELF_CONTACT_DISTANCE_M),
                        untangle=bool(self.settings.untangle) and state is None,
                        **self.settings.simulator_kwargs())
        if state is not None:
            sim.restore_state(state)
        self._sim, self._pin_sets = sim, pin_sets
        return sim

    def _collision_collection(self, cloth: ClothSpec) -> list[str] | None:
        if cloth.collide_with is None:
            return None
        wanted = set(cloth.collide_with)
        return [c.name for c in self.colliders if c.name in wanted]

    def _pins_for(self, scene: SceneFrame) -> list[tuple[np.ndarray, np.ndarray]]:
        return [c.pins_at(f.pin_strength) for c, f in zip(self.cloths, scene.cloths)]

    def _ensure_pin_sets(self, pin_sets: list[tuple[np.ndarray, np.ndarray]]):
        """The simulator for ``pin_sets``: the current one, or a rebuilt one carrying its state."""
        if self._sim is not None and all(np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
                                         for a, b in zip(pin_sets, self._pin_sets)):
            return self._sim
        return self._build(pin_sets, self._sim.state() if self._sim is not None else None)

    def _scene(self, frame: int) -> SceneFrame:
        scene = self.motion(frame)
        if len(scene.cloths) != len(self.cloths):
            raise ValueError(f"motion({frame}) gave {len(scene.cloths)} cloth frames for {len(self.cloths)} cloths")
        if len(scene.colliders) not in (0, len(self.colliders)):
            raise ValueError(f"motion({frame}) gave {len(scene.colliders)} collider frames for "
                             f"{len(self.colliders)} colliders")
        return scene

    def _advance(self, frame: int, scene: SceneFrame) -> None:
        sim = self._ensure_pin_sets(self._pins_for(scene))
        for i, (collider, positions) in enumerate(zip(self.colliders, scene.colliders)):
            sim.set_collider_positions(i, _check_shape(positions, len(collider.vertices),
                                                       f"collider '{collider.name}'", frame))
        targets = {}
        for i, (cloth, cloth_frame) in enumerate(zip(self.cloths, scene.cloths)):
            pins = self._pin_sets[i][0]
            if pins.size and cloth_frame.pin_source is not None:
                source = _check_shape(cloth_frame.pin_source, cloth.mesh.num_vertices, f"'{cloth.name}'", frame)
                targets[i] = source[pins]
        if scene.wind_fields:
            sim.set_wind({i: wind_velocity(sim.positions(i), scene.wind_fields, scene.time_s)
                          for i in range(len(self.cloths))})
        else:
            sim.set_wind(None)
        sim.advance_frame(pin_targets=targets or None)

    def _write(self, writers, scene: SceneFrame) -> None:
        for i, (writer, cloth_frame) in enumerate(zip(writers, scene.cloths)):
            positions = self._sim.positions(i)
            if cloth_frame.output_from_world is not None:
                positions = apply_matrix(cloth_frame.output_from_world, positions)
            writer.write_frame(np.asarray(positions))

    def _save_checkpoint(self, frame: int) -> None:
        if self.checkpoint:
            from .checkpoint import save_checkpoint

            save_checkpoint(self.checkpoint_path, self._sim.state(), frame, self.fingerprint)

    def cache_identity(self, cloth: ClothSpec) -> dict[str, Any]:
        """What the sidecar of ``cloth``'s cache says (see :func:`muslin.cache.write_cache_identity`)."""
        return {**(self.identity or {}), "object": cloth.name, "num_vertices": cloth.mesh.num_vertices,
                "frame_start": self.frame_start, "frame_end": self.frame_end,
                "scene_sha256": self.fingerprint["scene_sha256"]}

    def _write_identities(self) -> None:
        if self.identity is not None:
            from .cache import write_cache_identity

            for c in self.cloths:
                write_cache_identity(c.cache_path, self.cache_identity(c))

    # --- the frame loop ----------------------------------------------------------------------------
    def _load_checkpoint(self) -> tuple[dict, int]:
        from .checkpoint import CheckpointError, load_checkpoint

        state, frame = load_checkpoint(self.checkpoint_path, self.fingerprint)
        if not self.frame_start <= frame <= self.frame_end:
            raise CheckpointError(f"checkpoint {self.checkpoint_path} is at frame {frame}, outside the bake's "
                                  f"frames {self.frame_start}-{self.frame_end}: bake from the start")
        return state, frame

    def resume_frame(self) -> int:
        """The frame a resume continues after (raises CheckpointError when there is none to use)."""
        return self._load_checkpoint()[1]

    def frames(self, resume: bool = False) -> Iterator[BakeProgress]:
        """Bake, yielding after each finished frame (first: frame_start, or the checkpoint's frame)."""
        from .cache import PC2Writer

        t0 = time.perf_counter()
        writers: list[PC2Writer] = []
        try:
            if resume:
                state, first = self._load_checkpoint()
                samples = first - self.frame_start + 1
                for c in self.cloths:
                    _truncate_to_checkpoint(c.cache_path, samples)
                    writers.append(PC2Writer.append(c.cache_path, c.mesh.num_vertices))
                # The next frame's pin set, so the simulator is the one an uninterrupted bake would use.
                next_scene = self._scene(first + 1) if first < self.frame_end else None
                pin_sets = self._pins_for(next_scene) if next_scene else self._pins_for(self._scene(first))
                self._build(pin_sets, state)
            else:
                first = self.frame_start
                scene = self._scene(first)
                self._build(self._pins_for(scene))
                for c in self.cloths:
                    os.makedirs(os.path.dirname(c.cache_path) or ".", exist_ok=True)
                    writers.append(PC2Writer(c.cache_path, c.mesh.num_vertices, start_frame=self.frame_start,
                                             sample_rate=1.0))
                self._write(writers, scene)
                self._save_checkpoint(first)
                self._write_identities()
                next_scene = None
            yield BakeProgress(first, self.frame_start, self.frame_end, time.perf_counter() - t0)
            for frame in range(first + 1, self.frame_end + 1):
                scene = next_scene if next_scene is not None else self._scene(frame)
                next_scene = None
                self._advance(frame, scene)
                self._write(writers, scene)
                self._save_checkpoint(frame)
                yield BakeProgress(frame, self.frame_start, self.frame_end, time.perf_counter() - t0)
        finally:
            for w in writers:
                w.close()

    def run(self, on_frame: Callable[[BakeProgress], bool | None] | None = None,
            resume: bool = False) -> SceneBakeResult:
        """Bake to the end (blocking). ``on_frame(progress)`` returning False cancels after that frame."""
        t0 = time.perf_counter()
        resumed_from = self.resume_frame() if resume else None
        last, cancelled = None, False
        frames = self.frames(resume=resume)
        try:
            for progress in frames:
                last = progress.frame
                if on_frame is not None and on_frame(progress) is False:
                    cancelled = progress.frame < self.frame_end
                    break
        finally:
            frames.close()
        return SceneBakeResult(self.frame_start, self.frame_start - 1 if last is None else last, resumed_from,
                               cancelled, time.perf_counter() - t0)

    @property
    def simulator(self):
        """The live simulator (None before the first frame)."""
        return self._sim

    def untangle_summary(self) -> str | None:
        """What untangling did before the first frame ("untangled 48 intersecting pairs in 1
        pass"), or None when the start was clean, untangling was off or no frame ran yet."""
        result = None if self._sim is None else self._sim.untangle_result
        results = [] if result is None else (result if isinstance(result, list) else [result])
        pairs = sum(r.pairs_before for r in results)
        if pairs == 0:
            return None
        passes = max(r.iterations for r in results)
        return f"untangled {pairs} intersecting triangle pairs at the start in {passes} pass{'es' * (passes != 1)}"


def cloth_mass_kg(spec: ClothSpec) -> float:
    """Mass of a cloth from its area and material density (kg)."""
    from . import Material

    material = Material.preset(spec.material) if isinstance(spec.material, str) else spec.material
    v, t = spec.mesh.vertices, spec.mesh.triangles
    area = 0.5 * np.linalg.norm(np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]]), axis=1).sum()
    return float(area * material.density_kg_m2)


@dataclasses.dataclass
class DrapeResult:
    positions: list[np.ndarray]  # per cloth, world metres, in the output coordinates of the scene frame
    frames: int                  # frames simulated
    max_speed_m_s: float         # the fastest vertex's speed at the end (m/s)
    settled: bool                # at rest: max_speed_m_s below the rest speed (False: stopped at the frame cap)
    energy_per_kg: float = 0.0   # kinetic energy per kilogram of cloth at the end (J/kg), for reports


@dataclasses.dataclass(frozen=True)
class DrapeProgress:
    """Yielded after each drape frame."""

    frame: int            # frames simulated so far (1, 2, ...)
    max_frames: int
    max_speed_m_s: float  # the fastest vertex's speed after this frame
    rest_speed_m_s: float

    @property
    def at_rest(self) -> bool:
        return self.max_speed_m_s < self.rest_speed_m_s


class Drape:
    """Let the cloths settle in a frozen scene (colliders and pins held where ``scene`` has them).

    At rest: the fastest vertex of any cloth moves slower than ``rest_speed_m_s`` (m/s; default
    :data:`DRAPE_REST_SPEED_M_S`) at the end of a frame. A maximum speed, not an average, so one
    corner still swinging keeps the drape going. ``frames()`` yields a :class:`DrapeProgress` per
    frame and stops at rest or after ``max_frames``; close it to cancel. ``result()`` gives the
    positions reached.
    """

    def __init__(self, cloths: Sequence[ClothSpec], colliders: Sequence[ColliderSpec], scene: SceneFrame,
                 settings: BakeSettings | None = None, *, rest_speed_m_s: float = None,
                 max_frames: int = DRAPE_MAX_FRAMES):
        rest_speed_m_s = DRAPE_REST_SPEED_M_S if rest_speed_m_s is None else float(rest_speed_m_s)
        if not (rest_speed_m_s > 0.0 and math.isfinite(rest_speed_m_s)):
            raise ValueError(f"rest speed must be a positive speed in m/s, got {rest_speed_m_s}")
        if int(max_frames) != max_frames or max_frames < 1:
            raise ValueError(f"max_frames must be a whole number >= 1, got {max_frames}")
        self.cloths, self.scene = list(cloths), scene
        self.rest_speed_m_s, self.max_frames = rest_speed_m_s, int(max_frames)
        self._bake = SceneBake(cloths, colliders, 0, 0, motion=lambda _f: scene, settings=settings, checkpoint=False)
        self._sim = None
        self.last: DrapeProgress | None = None

    def untangle_summary(self) -> str | None:
        """What untangling did before the first frame (see SceneBake.untangle_summary)."""
        return self._bake.untangle_summary()

    def max_speed_m_s(self) -> float:
        return max(float(np.linalg.norm(np.asarray(self._sim.velocities(i)), axis=1).max(initial=0.0))
                   for i in range(len(self.cloths)))

    def frames(self) -> Iterator[DrapeProgress]:
        self._sim = self._bake._build(self._bake._pins_for(self.scene))
        for frame in range(1, self.max_frames + 1):
            self._bake._advance(frame, self.scene)
            self.last = DrapeProgress(frame, self.max_frames, self.max_speed_m_s(), self.rest_speed_m_s)
            yield self.last
            if self.last.at_rest:
                return

    def result(self) -> DrapeResult:
        if self.last is None:
            raise RuntimeError("the drape has not run a frame yet")
        positions = []
        for i, cloth_frame in enumerate(self.scene.cloths):
            p = np.array(self._sim.positions(i), dtype=np.float64)
            positions.append(apply_matrix(cloth_frame.output_from_world, p)
                             if cloth_frame.output_from_world is not None else p)
        mass = sum(cloth_mass_kg(c) for c in self.cloths) or 1.0
        return DrapeResult(positions, self.last.frame, self.last.max_speed_m_s, self.last.at_rest,
                           self._sim.kinetic_energy() / mass)


def drape(cloths: Sequence[ClothSpec], colliders: Sequence[ColliderSpec], scene: SceneFrame,
          settings: BakeSettings | None = None, *, rest_speed_m_s: float | None = None,
          max_frames: int = DRAPE_MAX_FRAMES,
          on_frame: Callable[[DrapeProgress], bool | None] | None = None) -> DrapeResult:
    """Run a :class:`Drape` to rest (or ``max_frames``); ``on_frame(progress)`` returning False stops early."""
    job = Drape(cloths, colliders, scene, settings, rest_speed_m_s=rest_speed_m_s, max_frames=max_frames)
    frames = job.frames()
    try:
        for progress in frames:
            if on_frame is not None and on_frame(progress) is False:
                break
    finally:
        frames.close()
    return job.result()
