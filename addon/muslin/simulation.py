"""Scripting API: cloths and the simulator.  Validates input, then delegates to ``muslin._engine``."""
from __future__ import annotations

from typing import Mapping, Sequence, Union

import numpy as np

from . import _engine
from ._engine import Material
from .quality import DEFAULT_QUALITY, level as quality_level, resolve_step

MaterialLike = Union[str, Material]


def material_presets() -> list[str]:
    """Names accepted by ``Material.preset`` and by ``Cloth(material=...)``."""
    return list(Material.preset_names())


def _as_float_array(name: str, value, columns: int) -> np.ndarray:
    array = np.asarray(value)
    if array.dtype == object or not (np.issubdtype(array.dtype, np.floating) or np.issubdtype(array.dtype, np.integer)):
        raise TypeError(f"{name} must be a numeric array of shape (n, {columns}); got dtype {array.dtype}")
    if array.ndim != 2 or array.shape[1] != columns:
        raise ValueError(f"{name} must have shape (n, {columns}); got shape {array.shape}")
    array = np.ascontiguousarray(array, dtype=np.float64)
    if not np.isfinite(array).all():
        row = int(np.argwhere(~np.isfinite(array))[0][0])
        raise ValueError(f"{name} row {row} has a NaN or infinite coordinate: pass finite values")
    return array


def _as_index_array(name: str, value, shape_hint: str) -> np.ndarray:
    array = np.asarray(value)
    if array.size == 0 and array.dtype == np.float64:  # e.g. [] or np.empty((0, 3))
        array = array.astype(np.int64)
    if not np.issubdtype(array.dtype, np.integer):
        raise TypeError(f"{name} must be an integer array {shape_hint}; got dtype {array.dtype} "
                        f"(convert with .astype(np.int32) if the values are whole numbers)")
    if array.size and (array.min() < np.iinfo(np.int32).min or array.max() > np.iinfo(np.int32).max):
        raise ValueError(f"{name} has indices beyond the 32-bit range")
    return np.ascontiguousarray(array, dtype=np.int32)


def _as_vertex_map(cloth: str, name: str, value, num_vertices: int) -> np.ndarray | None:
    """A per-vertex map as a float64 array of length ``num_vertices`` (None stays None); its values'
    ranges are checked by the engine, which names the cloth, the map and the vertex."""
    if value is None:
        return None
    array = np.asarray(value)
    if array.dtype == object or not (np.issubdtype(array.dtype, np.floating) or np.issubdtype(array.dtype, np.integer)):
        raise TypeError(f"cloth '{cloth}': {name} must be a numeric array of one value per vertex; got dtype {array.dtype}")
    if array.ndim != 1 or len(array) != num_vertices:
        raise ValueError(f"cloth '{cloth}': {name} must have one value per vertex, shape ({num_vertices},); "
                         f"got shape {array.shape}")
    array = np.ascontiguousarray(array, dtype=np.float64)
    if not np.isfinite(array).all():
        vertex = int(np.flatnonzero(~np.isfinite(array))[0])
        raise ValueError(f"cloth '{cloth}': {name}[{vertex}] is {array[vertex]}: pass finite values")
    return array


#: The engine's soft-pin spring at weight 1 (N/m): a soft pin of weight w pulls with w times this.
DEFAULT_PIN_STIFFNESS_N_M = _engine.ClothDesc(np.zeros((3, 3)), np.zeros((0, 3), np.int32), Material(), []).pin_stiffness_n_m
#: The engine's seam spring per sewn pair (N/m).
DEFAULT_SEAM_STIFFNESS_N_M = _engine.ClothDesc(np.zeros((3, 3)), np.zeros((0, 3), np.int32), Material(), []).seam_stiffness_n_m


def _warp_frame(cloth: str, warp_direction, uv, triangles: np.ndarray, num_vertices: int):
    """Validated (warp_direction as (k, 3), uv per triangle corner as (3 m, 2)) arrays or None."""
    num_triangles = len(triangles)
    if warp_direction is not None and uv is not None:
        raise ValueError(f"cloth '{cloth}': pass warp_direction or uv, not both (the warp comes from one)")
    if warp_direction is not None:
        d = np.asarray(warp_direction, dtype=np.float64)
        if d.shape == (3,):
            d = d[None, :]
        if d.ndim != 2 or d.shape[1] != 3 or len(d) not in (1, num_triangles):
            raise ValueError(f"cloth '{cloth}': warp_direction must have shape (3,) or ({num_triangles}, 3), one "
                             f"direction per triangle; got shape {np.shape(warp_direction)}")
        if not np.all(np.isfinite(d)) or np.any(np.linalg.norm(d, axis=1) == 0):
            raise ValueError(f"cloth '{cloth}': warp_direction must be finite and non-zero")
        return np.ascontiguousarray(d), None
    if uv is not None:
        t = np.asarray(uv, dtype=np.float64)
        if t.shape == (num_triangles, 3, 2):
            t = t.reshape(-1, 2)
        elif t.shape != (num_vertices, 2):
            raise ValueError(f"cloth '{cloth}': uv must have shape ({num_vertices}, 2) (per vertex) or "
                             f"({num_triangles}, 3, 2) (per triangle corner); got shape {np.shape(uv)}")
        if not np.all(np.isfinite(t)):
            raise ValueError(f"cloth '{cloth}': uv has NaN or infinite values")
        indices_ok = triangles.size == 0 or (triangles.min() >= 0 and triangles.max() < num_vertices)
        if t.shape == (num_vertices, 2) and np.shape(uv) != (num_triangles, 3, 2) and indices_ok:
            t = t[triangles].reshape(-1, 2)  # per corner: unambiguous for the engine
        return None, np.ascontiguousarray(t)
    return None, None


class Cloth:
    """One piece of cloth: a triangle mesh, its material and its pinned vertices.

    vertices: (n, 3) positions in metres where the cloth starts; triangles: (m, 3) vertex indices;
    rest_vertices: (n, 3) rest shape in metres (what stretching and bending are measured against,
    e.g. a collar modelled curved), same vertex order; None (the default): the cloth starts at rest;
    material: a preset name (see :func:`material_presets`) or a :class:`Material`;
    pinned: vertex indices held at their targets (default: where they start).
    friction: this cloth's Coulomb coefficient against colliders and other cloths; a collider
    contact then uses the geometric mean sqrt(cloth * collider) of the two (0 on either side:
    frictionless), a cloth-cloth contact sqrt(cloth_a * cloth_b) (self contact: the cloth's own).
    None (the default): each collider's friction alone, and no friction of its own against cloth
    (it counts as 0, so every cloth-cloth pair with this cloth is frictionless, as before).

    Soft pins: pin_weights gives each entry of ``pinned`` a weight w in [0, 1] (None: all 1).
    w = 1 is an exact pin (the vertex lands on its target); w < 1 is a goal spring of stiffness
    k = w * pin_stiffness_n_m (N/m, per vertex) pulling the vertex toward its target inside the
    implicit solve, so a vertex of mass m hangs m g / k below it; w = 0 leaves it free.  Pin targets
    (``Simulator.step(pin_targets=...)``) drive exact and soft pins alike.

    Per-vertex maps (one value per vertex, None: 1 everywhere), each a factor on the material:
    membrane_scale (in [0, 1000]): a triangle's membrane stiffness, times the mean of its corners';
    bending_scale (in [0, 1000]): the bending stiffness at each vertex;
    mass_scale (in (0, 1000]): each vertex's lumped mass;
    rest_length_scale (in [0.25, 4]): shrink (< 1) or extend (> 1) the rest shape per triangle
    (the mean of its corners'), e.g. 0.9 on a waistband makes it rest 10% shorter; bending keeps the
    unscaled rest shape's curvature, masses the unscaled shape's.  Out-of-range values raise
    ValueError naming the cloth, the map and the vertex.

    collide_with: the cloth's collision collection, the colliders it collides with, as
    :class:`Collider` objects or their names (None, the default: all of the simulator's colliders;
    ``()``: none); the others it passes through.
    pressure_pa: gauge pressure inside a closed cloth (pillows, balloons), Pa: each triangle pushes
    its corners with p times a third of its area vector, along its winding's normal (outward for a
    closed mesh wound counter-clockwise seen from outside), taken explicitly at each step's start.
    self_collision: whether this cloth takes part in cloth-cloth contact (with itself and the other
    cloths) when the simulator's ``self_collision`` is on (default True); off, it passes through
    cloth, itself included.
    self_contact_distance_m: this cloth's cloth-cloth contact distance, metres, at most the
    simulator's (which sets the detection margins); a pair of cloths keeps the mean of the two
    cloths' distances, a cloth's self contact its own.  None (the default): the simulator's.  A thin
    lining given 0.001 rests closer to the cloth around it.  The CCD thickness stays the simulator's.

    Seams (docs/seams.md): seams=[(indices_a, indices_b), ...] sews vertex a[k] to b[k], boundary
    vertices of this cloth's panels (connected components); each open pair is a zero-length spring
    of seam_stiffness_n_m (N/m) inside the implicit step, and a seam whose pairs are all within
    weld_distance_m (None: twice the simulator's cloth-cloth contact distance) is welded into one
    mesh.  Bad seams raise ValueError saying how to fix them.
    Warp direction of an orthotropic material (``Material(warp_stiffness_n_m=...)``; ignored by
    isotropic ones): warp_direction, one 3-D direction for the cloth (shape (3,)) or one per triangle
    (m, 3), projected into each rest triangle; or uv, texture coordinates per vertex (n, 2) or per
    triangle corner (m, 3, 2), the warp running along increasing u (as a UV layout of a sewing
    pattern draws the grain).  Neither (the default): +X projected into each triangle (+Y where a
    triangle faces within ~17 degrees of X).  A triangle with a degenerate UV image gets the default.
    """

    def __init__(self, vertices, triangles, material: MaterialLike = "cotton", pinned=None, name: str = "cloth",
                 friction: float | None = None, rest_vertices=None, *, pin_weights=None,
                 pin_stiffness_n_m: float = DEFAULT_PIN_STIFFNESS_N_M, membrane_scale=None, bending_scale=None,
                 mass_scale=None, rest_length_scale=None, collide_with=None, pressure_pa: float = 0.0,
                 self_collision: bool = True, self_contact_distance_m: float | None = None, seams=None,
                 seam_stiffness_n_m: float = DEFAULT_SEAM_STIFFNESS_N_M, weld_distance_m: float | None = None,
                 warp_direction=None, uv=None):
        self.vertices = _as_float_array("vertices", vertices, 3)
        if rest_vertices is None:
            self.rest_vertices = self.vertices
        else:
            self.rest_vertices = _as_float_array("rest_vertices", rest_vertices, 3)
            if self.rest_vertices.shape != self.vertices.shape:
                raise ValueError(f"cloth '{name}': rest_vertices has shape {self.rest_vertices.shape} but vertices has "
                                 f"{self.vertices.shape}: pass one rest position per vertex, in the same order")
        self.triangles = _as_index_array("triangles", triangles, "of shape (m, 3)")
        if self.triangles.ndim != 2 or self.triangles.shape[1] != 3:
            raise ValueError(f"triangles must have shape (m, 3); got shape {self.triangles.shape}")
        if len(self.vertices) == 0 or len(self.triangles) == 0:
            raise ValueError(f"cloth '{name}' is empty ({len(self.vertices)} vertices, {len(self.triangles)} "
                             "triangles): pass at least one triangle")
        if isinstance(material, str):
            material = Material.preset(material)
        elif not isinstance(material, Material):
            raise TypeError(f"material must be a preset name {material_presets()} or a muslin.Material; "
                            f"got {type(material).__name__}")
        material.validate()
        self.material = material
        pins = _as_index_array("pinned", [] if pinned is None else pinned, "of vertex indices")
        if pins.ndim != 1:
            raise ValueError(f"pinned must be a 1-D array of vertex indices; got shape {pins.shape}")
        self.pinned = pins
        self.name = str(name)
        if friction is not None:
            if not isinstance(friction, (int, float, np.floating, np.integer)) or isinstance(friction, bool):
                raise TypeError(f"cloth '{self.name}': friction must be a number or None; got {type(friction).__name__}")
            if not (np.isfinite(friction) and 0.0 <= friction <= 10.0):
                raise ValueError(f"cloth '{self.name}': friction must be in [0, 10] (e.g. 0.3); got {friction}")
        self.friction = None if friction is None else float(friction)
        if pin_weights is None:
            self.pin_weights = None
        else:
            weights = np.asarray(pin_weights)
            if weights.ndim != 1 or len(weights) != len(self.pinned):
                raise ValueError(f"cloth '{self.name}': pin_weights must have one weight per pinned vertex, shape "
                                 f"({len(self.pinned)},); got shape {weights.shape}")
            self.pin_weights = _as_vertex_map(self.name, "pin_weights", weights, len(self.pinned))
        _check_number(f"cloth '{self.name}' pin_stiffness_n_m", pin_stiffness_n_m, float)
        self.pin_stiffness_n_m = float(pin_stiffness_n_m)
        n = len(self.vertices)
        self.membrane_scale = _as_vertex_map(self.name, "membrane_scale", membrane_scale, n)
        self.bending_scale = _as_vertex_map(self.name, "bending_scale", bending_scale, n)
        self.mass_scale = _as_vertex_map(self.name, "mass_scale", mass_scale, n)
        self.rest_length_scale = _as_vertex_map(self.name, "rest_length_scale", rest_length_scale, n)
        if collide_with is not None:
            if isinstance(collide_with, (str, Collider)):
                collide_with = [collide_with]
            collide_with = list(collide_with)
            for c in collide_with:
                if not isinstance(c, (str, Collider)):
                    raise TypeError(f"cloth '{self.name}': collide_with takes Collider objects or collider names; "
                                    f"got {type(c).__name__}")
        self.collide_with = collide_with
        _check_number(f"cloth '{self.name}' pressure_pa", pressure_pa, float)
        self.pressure_pa = float(pressure_pa)
        if not isinstance(self_collision, (bool, np.bool_)):
            raise TypeError(f"cloth '{self.name}': self_collision must be True or False; got {type(self_collision).__name__}")
        self.self_collision = bool(self_collision)
        self.self_contact_distance_m = None if self_contact_distance_m is None else _positive_up_to(
            self.name, "self_contact_distance_m", self_contact_distance_m, "1",
            "metres (e.g. 0.001) and at most the simulator's, or None")
        from .seams import check_seams

        self.seams = check_seams(self.name, seams, self.rest_vertices, self.triangles)
        self.seam_stiffness_n_m = _positive_up_to(self.name, "seam_stiffness_n_m", seam_stiffness_n_m, "1e9",
                                                  f"N/m (e.g. {DEFAULT_SEAM_STIFFNESS_N_M})")
        self.weld_distance_m = None if weld_distance_m is None else _positive_up_to(
            self.name, "weld_distance_m", weld_distance_m, "1",
            "metres (e.g. 0.006), or None (twice the cloth-cloth contact distance)")
        self.warp_direction, self.uv = _warp_frame(self.name, warp_direction, uv, self.triangles, n)

    @property
    def num_vertices(self) -> int:
        return len(self.vertices)

    def _collider_indices(self, colliders: Sequence["Collider"]) -> list[int] | None:
        """The collision collection as indices into ``colliders`` (None: all)."""
        if self.collide_with is None:
            return None
        indices = []
        for c in self.collide_with:
            if isinstance(c, str):
                matches = [i for i, k in enumerate(colliders) if k.name == c]
                if len(matches) != 1:
                    names = [k.name for k in colliders]
                    raise ValueError(f"cloth '{self.name}': collide_with names collider '{c}', which "
                                     f"{'is not' if not matches else 'is not unique'} among the simulator's "
                                     f"colliders {names}: pass the Collider object or a unique name")
                indices.append(matches[0])
            else:
                matches = [i for i, k in enumerate(colliders) if k is c]
                if not matches:
                    raise ValueError(f"cloth '{self.name}': collide_with holds collider '{c.name}', which is not "
                                     "one of the simulator's colliders: pass it in Simulator(colliders=...) too")
                indices.append(matches[0])
        if len(set(indices)) != len(indices):
            raise ValueError(f"cloth '{self.name}': collide_with lists a collider twice: list each once")
        return indices

    def _desc(self, colliders: Sequence["Collider"] = (), start=None) -> _engine.ClothDesc:
        """start: where the cloth starts instead of its vertices (the untangled positions)."""
        start = self.vertices if start is None else start
        starts_at_rest = start is self.rest_vertices
        return _engine.ClothDesc(self.rest_vertices, self.triangles, self.material, self.pinned.tolist(), self.name,
                                 -1.0 if self.friction is None else self.friction,
                                 None if starts_at_rest else start,
                                 pin_weights=[] if self.pin_weights is None else self.pin_weights.tolist(),
                                 pin_stiffness_n_m=self.pin_stiffness_n_m, membrane_scale=self.membrane_scale,
                                 bending_scale=self.bending_scale, mass_scale=self.mass_scale,
                                 rest_length_scale=self.rest_length_scale,
                                 colliders=self._collider_indices(colliders), pressure_pa=self.pressure_pa,
                                 self_collision=self.self_collision,
                                 self_contact_distance_m=-1.0 if self.self_contact_distance_m is None else self.self_contact_distance_m,
                                 seam_pairs=np.concatenate(self.seams).tolist() if self.seams else [],
                                 seam_stiffness_n_m=self.seam_stiffness_n_m,
                                 warp_direction=self.warp_direction, uv=self.uv)

    def _welded_desc(self, colliders: Sequence["Collider"], mesh, open_pairs: np.ndarray, start: np.ndarray,
                     pin_rows: np.ndarray) -> _engine.ClothDesc:
        """The engine cloth of this cloth with some seams welded (muslin.seams.WeldedMesh ``mesh``):
        merged vertices, ``open_pairs`` (merged indices) still sewn by springs, ``start`` where the
        merged vertices start, ``pin_rows`` the entries of ``pinned`` that stay pins."""
        first = mesh.merged_to_user

        def merged(map_):
            return None if map_ is None else map_[first]

        pins = mesh.user_to_merged[self.pinned[pin_rows]]
        return _engine.ClothDesc(mesh.rest, mesh.triangles, self.material, pins.tolist(), self.name,
                                 -1.0 if self.friction is None else self.friction, start,
                                 pin_weights=[] if self.pin_weights is None else self.pin_weights[pin_rows].tolist(),
                                 pin_stiffness_n_m=self.pin_stiffness_n_m, membrane_scale=merged(self.membrane_scale),
                                 bending_scale=merged(self.bending_scale), mass_scale=merged(self.mass_scale),
                                 rest_length_scale=merged(self.rest_length_scale),
                                 colliders=self._collider_indices(colliders), pressure_pa=self.pressure_pa,
                                 self_collision=self.self_collision,
                                 self_contact_distance_m=-1.0 if self.self_contact_distance_m is None else self.self_contact_distance_m,
                                 seam_pairs=open_pairs.tolist(), seam_stiffness_n_m=self.seam_stiffness_n_m,
                                 triangle_rest=mesh.triangle_rest, flat_bending_rest=mesh.flat_bending_rest,
                                 warp_direction=self.warp_direction, uv=self.uv)

    def __repr__(self) -> str:
        return (f"Cloth(name={self.name!r}, vertices={len(self.vertices)}, triangles={len(self.triangles)}, "
                f"pinned={len(self.pinned)})")


_COLLIDER_DEFAULTS = _engine.ColliderDesc()


def collider_default(field: str):
    """The engine's default for a :class:`Collider` keyword (``"contact_distance_m"``, ``"friction"``)."""
    return getattr(_COLLIDER_DEFAULTS, field)

_DEFAULTS = _engine.SimulatorParams()

# Public keyword -> (path in the engine's SimulatorParams, Python type).  The engine's field tables
# hold the defaults and docs; collision_strategy sets both responses' traversal strategy.
_SETTINGS = {
    "dt": (("dt",), float),
    "substeps": (("substeps",), int),
    "integrator": (("integrator",), str),
    "threads": (("threads",), int),
    "air_drag": (("air_drag",), float),
    "cg_tolerance": (("cg", "tolerance"), float),
    "cg_max_iterations": (("cg", "max_iterations"), int),
    "partitions": (("partitions",), int),
    "preconditioner": (("preconditioner",), str),
    "ssor_omega": (("ssor_omega",), float),
    "max_speed_m_s": (("max_speed_m_s",), float),
    "strain_limit": (("strain_limit",), float),
    "strain_limit_iterations": (("strain_limit_iterations",), int),
    "contact_stiffness": (("collision", "penalty_stiffness"), float),
    "impulse_iterations": (("collision", "impulse_iterations"), int),
    "self_collision": (("self_collision", "enabled"), bool),
    "self_contact_distance_m": (("self_collision", "contact_distance_m"), float),
    "self_contact_stiffness": (("self_collision", "penalty_stiffness"), float),
    "self_impulse_iterations": (("self_collision", "impulse_iterations"), int),
    "self_zone_iterations": (("self_collision", "zone_iterations"), int),
    "self_curvature_culling": (("self_collision", "curvature_culling"), bool),
    "self_proximity_by_approach": (("self_collision", "proximity_by_approach"), bool),
    "collider_ccd_from_proximity": (("collision", "ccd_from_proximity"), bool),
    "collision_strategy": (("collision", "traversal", "strategy"), str),
}
_ALSO_SETS = {"collision_strategy": ("self_collision", "traversal", "strategy")}
_PRECISIONS = {"float32": True, "float64": False}


def default_setting(keyword: str):
    """The engine's default for a :class:`Simulator` keyword (e.g. ``"self_contact_distance_m"``)."""
    value = _DEFAULTS
    for name in _SETTINGS[keyword][0]:
        value = getattr(value, name)
    return value


def _set(params, path, value) -> None:
    for name in path[:-1]:
        params = getattr(params, name)
    setattr(params, path[-1], value)


def _positive_up_to(cloth: str, field: str, value, upper: str, advice: str) -> float:
    """A cloth's number in (0, float(upper)] as a float, or TypeError / ValueError naming the field."""
    _check_number(f"cloth '{cloth}' {field}", value, float)
    if not (np.isfinite(value) and 0.0 < value <= float(upper)):
        raise ValueError(f"cloth '{cloth}': {field} must be in (0, {upper}] {advice}; got {value}")
    return float(value)


def _check_number(label: str, value, kind: type) -> None:
    """Numeric settings must be numbers (bools are not); strings and switches convert as given."""
    if kind not in (int, float):
        return
    allowed = (int, np.integer) if kind is int else (int, float, np.integer, np.floating)
    if not isinstance(value, allowed) or isinstance(value, bool):
        raise TypeError(f"{label} must be {'an integer' if kind is int else 'a number'}; got {type(value).__name__}")


class Collider:
    """A static (or scripted, see :meth:`Simulator.set_collider_positions`) obstacle for the cloth.

    vertices: (n, 3) positions in metres; triangles: (m, 3) vertex indices (any triangle soup);
    contact_distance_m: distance kept between cloth vertices and the surface (> 0);
    friction: Coulomb coefficient between cloth and this collider (>= 0).  The simulator checks
    ranges, indices and emptiness when it is built, naming the collider's index.
    one_sided: only the front of each triangle (the side its winding's normal (b - a) x (c - a)
    points to) repels cloth: cloth within contact_distance_m behind a face is pushed out to its
    front, and cloth crossing from behind passes (an open avatar mesh: cloth that got inside comes
    out).  False (the default): both sides repel.
    """

    def __init__(self, vertices, triangles, contact_distance_m: float = _COLLIDER_DEFAULTS.contact_distance_m,
                 friction: float = _COLLIDER_DEFAULTS.friction, name: str = _COLLIDER_DEFAULTS.name,
                 one_sided: bool = _COLLIDER_DEFAULTS.one_sided):
        self.name = str(name)
        self.vertices = _as_float_array(f"collider '{self.name}' vertices", vertices, 3)
        self.triangles = _as_index_array(f"collider '{self.name}' triangles", triangles, "of shape (m, 3)")
        if self.triangles.ndim != 2 or self.triangles.shape[1] != 3:
            raise ValueError(f"collider '{self.name}' triangles must have shape (m, 3); got shape {self.triangles.shape}")
        for label, value in (("contact_distance_m", contact_distance_m), ("friction", friction)):
            _check_number(f"collider '{self.name}' {label}", value, float)
        self.contact_distance_m = float(contact_distance_m)
        self.friction = float(friction)
        if not isinstance(one_sided, (bool, np.bool_)):
            raise TypeError(f"collider '{self.name}' one_sided must be True or False; got {type(one_sided).__name__}")
        self.one_sided = bool(one_sided)

    def _desc(self) -> _engine.ColliderDesc:
        return _engine.ColliderDesc(self.vertices, self.triangles, self.contact_distance_m, self.friction, self.name,
                                    self.one_sided)

    def __repr__(self) -> str:
        return (f"Collider(name={self.name!r}, vertices={len(self.vertices)}, triangles={len(self.triangles)}, "
                f"contact_distance_m={self.contact_distance_m}, friction={self.friction})")


class Simulator:
    """Implicit cloth simulation (one linear solve per step) of one or more :class:`Cloth` objects.

    quality: "draft", "default" or "high" (``muslin.quality.QUALITY_LEVELS``): the time step, CG
    tolerance and collision passes that dt, substeps, cg_tolerance, impulse_iterations and
    self_impulse_iterations take when not given ("default": dt 1/72 s, 3 substeps per 1/24 s
    frame, tolerance 1e-4, 4 passes; "draft": 1/48 s, 1e-3, 2; "high": 1/240 s, 1e-6, 8).
    dt: seconds per substep; substeps: substeps per frame (frame duration = dt * substeps); given
    one of them, the other is chosen so that a frame lasts 1/24 s;
    integrator: "implicit_euler" (default, first order: its numerical damping grows with the step)
    or "bdf2" (second order, the same one solve per step: swinging and falling cloth keeps more of
    its motion at large steps; docs/benchmarks.md, "BDF2");
    gravity: m/s^2; threads: engine threads (results are identical for any count);
    air_drag: linear isotropic drag in N*s/m^3.  None (the default): each material's own drag
    (``Material.drag_normal_n_s_m3`` / ``drag_tangential_n_s_m3``), and the engine's 0.5 for
    materials without; a number: that drag for every cloth, overriding the materials'.
    cg_tolerance / cg_max_iterations: linear solver controls.
    partitions: domains of the parallel solver (0: automatic, one per ~1,024 vertices, at most 16);
    results are bit-identical for any thread count at a given partition count.
    preconditioner: "amg" (default: smoothed-aggregation multigrid on the solver's domains,
    iterations nearly independent of resolution and step; the whole hierarchy is refreshed at each
    frame's first substep, its fine level at the others), "ssor" (per-domain block SSOR, paper
    sec. 4.3), "block_jacobi" or "global_ssor" (serial, for comparison);
    ssor_omega: SSOR relaxation in (0, 2);
    precision: matrix storage, "float32" (default) or "float64" (vectors are always float64).
    max_speed_m_s: a free (unpinned) vertex faster than this (default 1000 m/s, far beyond any
    cloth motion; a diverging step passes it within a few steps) stops the simulation with
    :class:`SimulationError`, as does a non-finite state or a linear solve that does not reach
    cg_tolerance (true residual) even after a retry with four times cg_max_iterations.
    strain_limit: after each step's solve, edges stretched beyond (1 + limit) times their rest
    length are shortened to it by constraint projection (Provot 1995), before collisions and, where
    the collision response stretched edges beyond it again, in turn with the response (the response
    last, while each round finds at most half as many such edges as the one before, up to 8
    rounds; the round that stops is kept only if the response finds nothing to change in it); stats "strain_limited_edges", "strain_limit_rounds" and
    "max_strain" (largest strain of the step's final positions).  None (the default): each edge its cloth material's
    ``Material.strain_limit`` (the presets: 10% wovens, 20% jersey), 0.1 for materials without one; a
    number: that limit for every edge, overriding the materials' (0 turns it off).
    strain_limit_iterations: its Gauss-Seidel passes per step, at most.
    colliders: :class:`Collider` obstacles (cloth-vs-collider response: penalty contacts in the
    implicit step, then CCD stopping impulses with friction and a fail-safe; see docs).
    contact_stiffness: contact spring per cloth vertex in units of its mass / dt^2 (a resting
    vertex under its own weight sinks g dt^2 / contact_stiffness into the collider's contact distance);
    impulse_iterations: CCD passes of stopping impulses before the fail-safe.
    self_collision: cloth-cloth response (self contact and contact between the scene's cloths):
    contact springs, dampers and friction in the implicit step for the pairs within
    ``self_contact_distance_m`` (metres) at the step's start, or about to come within it,
    repulsion impulses after the solve, CCD stopping impulses, then rigid impact zones and a
    freeze to the step's start as the fail-safe, so no cloth-cloth crossing survives a step.
    On by default; turn it off for cloth that cannot touch itself, to save its time.
    self_contact_stiffness: the cloth-cloth contact spring per pair, in units of the pair's
    effective mass / dt^2 (a layer resting on another sinks g dt^2 / self_contact_stiffness into
    the distance); 0 leaves cloth-cloth contact to the impulses alone.
    self_impulse_iterations / self_zone_iterations: CCD passes of stopping impulses, then of rigid
    impact zones, before the final freeze (0 skips a stage; the freeze always runs).
    self_curvature_culling: skip the cloth-cloth tests inside regions that cannot touch themselves
    (flat disks, by normal cones and contours: docs/ARCHITECTURE.md); on by default, off to compare.
    self_proximity_by_approach: test a cloth-cloth pair beyond the contact distance only as far as
    its vertices can approach it over the step (the landing band's springs take no other); on by
    default, off to compare.
    collider_ccd_from_proximity: a step whose motion cannot carry any pair from beyond the contact
    distance into the CCD thickness tests only its proximity pairs for collider impacts (the same
    impacts as a full traversal); on by default, off to compare.
    collision_strategy: how the BVH traversals split into parallel tasks (paper sec. 5):
    "work_estimate" (default: guided by each node pair's work in the previous step),
    "randomized" or "leftmost".  Results are identical for all three; only the time differs.
    untangle: a cloth that starts intersecting a collider or a cloth (itself or another) is first
    moved clean by :func:`muslin.untangle_scene` (docs/untangle.md), keeping its rest shape and its
    pins, so the collision handling starts from a clean state (default True; ``untangle_result``
    tells what it did, None when there was nothing to check).  It raises
    :class:`muslin.UntangleError` naming the pairs left if it cannot finish.  Cloths are
    untangled together when every cloth sees every collider and takes part in cloth-cloth contact;
    otherwise each cloth on its own against the colliders it sees (and itself if it self-collides).
    Defaults are the engine's (``muslin._engine.SimulatorParams()``).
    """

    def __init__(self, cloths: Union[Cloth, Sequence[Cloth]], dt: float | None = None,
                 substeps: int | None = None, gravity=tuple(_DEFAULTS.gravity),
                 integrator: str = default_setting("integrator"),
                 threads: int = default_setting("threads"), air_drag: float | None = None,
                 cg_tolerance: float | None = None, cg_max_iterations: int = default_setting("cg_max_iterations"),
                 partitions: int = default_setting("partitions"), preconditioner: str = default_setting("preconditioner"),
                 ssor_omega: float = default_setting("ssor_omega"),
                 max_speed_m_s: float = default_setting("max_speed_m_s"),
                 strain_limit: float | None = None,
                 strain_limit_iterations: int = default_setting("strain_limit_iterations"),
                 precision: str = "float32" if _DEFAULTS.single_precision else "float64",
                 colliders: Sequence[Collider] = (), contact_stiffness: float = default_setting("contact_stiffness"),
                 impulse_iterations: int | None = None,
                 self_collision: bool = default_setting("self_collision"),
                 self_contact_distance_m: float = default_setting("self_contact_distance_m"),
                 self_contact_stiffness: float = default_setting("self_contact_stiffness"),
                 self_impulse_iterations: int | None = None,
                 self_zone_iterations: int = default_setting("self_zone_iterations"),
                 self_curvature_culling: bool = default_setting("self_curvature_culling"),
                 self_proximity_by_approach: bool = default_setting("self_proximity_by_approach"),
                 collider_ccd_from_proximity: bool = default_setting("collider_ccd_from_proximity"),
                 collision_strategy: str = default_setting("collision_strategy"), quality: str = DEFAULT_QUALITY,
                 untangle: bool = True):
        self.cloths = [cloths] if isinstance(cloths, Cloth) else list(cloths)
        if not self.cloths:
            raise ValueError("Simulator needs at least one Cloth")
        for c in self.cloths:
            if not isinstance(c, Cloth):
                raise TypeError(f"Simulator takes muslin.Cloth objects; got {type(c).__name__}")
        if integrator == "bdf2" and any(c.seams for c in self.cloths):
            raise ValueError("integrator='bdf2' does not sew: its light damping keeps a seam's springs swinging "
                             "and bouncing off the other panel, so the seam may not weld; bake sewn cloth with "
                             "integrator='implicit_euler' (the default)")
        self.colliders = [colliders] if isinstance(colliders, Collider) else list(colliders)
        for c in self.colliders:
            if not isinstance(c, Collider):
                raise TypeError(f"colliders must be muslin.Collider objects; got {type(c).__name__}")
        gravity = np.asarray(gravity, dtype=np.float64)
        if gravity.shape != (3,):
            raise ValueError(f"gravity must be 3 numbers (m/s^2); got shape {gravity.shape}")
        if precision not in _PRECISIONS:
            raise ValueError(f"precision must be 'float32' or 'float64'; got '{precision}'")
        level = quality_level(quality)
        dt, substeps = resolve_step(level, dt, substeps)
        cg_tolerance = level.cg_tolerance if cg_tolerance is None else cg_tolerance
        impulse_iterations = level.impulse_iterations if impulse_iterations is None else impulse_iterations
        self_impulse_iterations = level.impulse_iterations if self_impulse_iterations is None else self_impulse_iterations
        self.quality = quality
        values = dict(dt=dt, substeps=substeps, integrator=integrator, threads=threads, air_drag=air_drag, cg_tolerance=cg_tolerance,
                      cg_max_iterations=cg_max_iterations, partitions=partitions, preconditioner=preconditioner,
                      ssor_omega=ssor_omega, max_speed_m_s=max_speed_m_s, strain_limit=strain_limit,
                      strain_limit_iterations=strain_limit_iterations,
                      contact_stiffness=contact_stiffness,
                      impulse_iterations=impulse_iterations, self_collision=self_collision,
                      self_contact_distance_m=self_contact_distance_m, self_contact_stiffness=self_contact_stiffness,
                      self_impulse_iterations=self_impulse_iterations, self_zone_iterations=self_zone_iterations,
                      self_curvature_culling=self_curvature_culling,
                      self_proximity_by_approach=self_proximity_by_approach,
                      collider_ccd_from_proximity=collider_ccd_from_proximity,
                      collision_strategy=collision_strategy)
        params = _engine.SimulatorParams()
        params.gravity = gravity
        # Given, air_drag and strain_limit override every material's own; None: each material's,
        # the engine's default where a material has none (issue 12).
        params.air_drag_overrides_materials = air_drag is not None
        params.strain_limit_overrides_materials = strain_limit is not None
        values["air_drag"] = default_setting("air_drag") if air_drag is None else air_drag
        values["strain_limit"] = default_setting("strain_limit") if strain_limit is None else strain_limit
        params.single_precision = _PRECISIONS[precision]
        for keyword, value in values.items():
            path, kind = _SETTINGS[keyword]
            _check_number(keyword, value, kind)
            _set(params, path, kind(value))
            if keyword in _ALSO_SETS:
                _set(params, _ALSO_SETS[keyword], kind(value))
        if not isinstance(untangle, (bool, np.bool_)):
            raise TypeError(f"untangle must be True or False; got {type(untangle).__name__}")
        self.untangle_result = None
        collider_descs = [c._desc() for c in self.colliders]
        # Built (and so validated, with the engine's messages) before untangling, and built again
        # at the untangled start only when untangling moved a cloth.
        self._engine = _engine.Simulator([c._desc(self.colliders) for c in self.cloths], params, collider_descs)
        starts = self._untangled_starts(threads, bool(self_collision)) if untangle else None
        if starts is not None and any(start is not c.vertices for c, start in zip(self.cloths, starts)):
            self._engine = _engine.Simulator([c._desc(self.colliders, start) for c, start in zip(self.cloths, starts)],
                                             params, collider_descs)
        from .seams import SeamWelder

        self._seams = SeamWelder(self, params, collider_descs,
                                 lambda descs: _engine.Simulator(descs, params, collider_descs))

    def _untangled_starts(self, threads: int, self_collision: bool) -> list | None:
        """Per cloth start positions with no intersection (untangle_result says what moved)."""
        from .untangle import untangle, untangle_scene

        indices = [c._collider_indices(self.colliders) for c in self.cloths]
        seen = [list(self.colliders) if k is None else [self.colliders[i] for i in k] for k in indices]
        self_contact = [self_collision and c.self_collision for c in self.cloths]
        if not any(self_contact) and not any(seen):
            return None
        if all(self_contact) and all(len(s) == len(self.colliders) for s in seen):
            starts, self.untangle_result = untangle_scene(self.cloths, self.colliders, threads=threads)
            return starts
        starts, results = [], []
        for cloth, colliders, self_contact_on in zip(self.cloths, seen, self_contact):
            result = untangle(cloth.vertices, cloth.triangles, colliders, self_collision=self_contact_on,
                              pinned=cloth.pinned, rest_vertices=cloth.rest_vertices, threads=threads)
            starts.append(result.vertices)
            results.append(result)
        self.untangle_result = results
        return starts

    # --- stepping -----------------------------------------------------------------------------
    def _pin_targets(self, pin_targets) -> np.ndarray | None:
        if pin_targets is None:
            return None
        if not isinstance(pin_targets, Mapping):
            if len(self.cloths) != 1:
                raise ValueError("with several cloths pass pin_targets as {cloth_index: (k, 3) array}")
            pin_targets = {0: pin_targets}
        if self._seams.any_welded:  # the user's pin order, mapped to the welded engine's below
            targets = np.concatenate([self.pin_targets(i) for i in range(len(self.cloths))])
        else:
            targets = np.array(self._engine.pin_targets(), dtype=np.float64).reshape(-1, 3)
        for index, value in pin_targets.items():
            if not 0 <= int(index) < len(self.cloths):
                raise ValueError(f"pin_targets names cloth {index}, but there are {len(self.cloths)} cloths")
            k = len(self.cloths[int(index)].pinned)
            array = _as_float_array(f"pin_targets[{index}]", value, 3)
            if len(array) != k:
                raise ValueError(f"pin_targets[{index}] has {len(array)} rows but cloth "
                                 f"'{self.cloths[int(index)].name}' has {k} pinned vertices: one target per pin")
            start = sum(len(c.pinned) for c in self.cloths[:int(index)])
            targets[start:start + k] = array
        if self._seams.any_welded:
            offsets = np.cumsum([0] + [len(c.pinned) for c in self.cloths])
            targets = np.concatenate([self._seams.engine_pins(i, targets[offsets[i]:offsets[i + 1]])
                                      for i in range(len(self.cloths))])
        return targets

    def step(self, pin_targets=None) -> None:
        """Advance one substep; ``pin_targets`` are the pinned positions at the end of the step."""
        self._engine.step(self._pin_targets(pin_targets))
        self._seams.after_steps()

    def advance_frame(self, pin_targets=None) -> None:
        """Advance one frame (``substeps`` steps), pin targets interpolated linearly within it."""
        self._engine.advance_frame(self._pin_targets(pin_targets))
        self._seams.after_steps()

    def set_wind(self, wind) -> None:
        """The air's velocity (m/s) the drag acts against, until set again: None (still air), one
        (3,) velocity for every vertex, a (n, 3) array for a single cloth, or {cloth_index: (n_i, 3)
        or (3,)} (cloths not named: still air).  Drag is then f = -air_drag A (v - wind) per vertex
        area A, so a free sheet comes to move with the wind; with air_drag 0 wind does nothing."""
        total = sum(c.num_vertices for c in self.cloths)
        self._seams.wind = wind
        if wind is None:
            self._engine.set_wind(np.zeros((0, 3)))
            return
        if not isinstance(wind, Mapping):
            array = np.asarray(wind, dtype=np.float64)
            if array.shape == (3,):
                wind = {i: array for i in range(len(self.cloths))}
            elif len(self.cloths) == 1:
                wind = {0: array}
            else:
                raise ValueError("with several cloths pass wind as one (3,) velocity or {cloth_index: (n_i, 3) array}")
        field = np.zeros((total, 3))
        offsets = np.cumsum([0] + [c.num_vertices for c in self.cloths])
        for index, value in wind.items():
            i = self._check_index(index)
            array = np.asarray(value, dtype=np.float64)
            if array.shape == (3,):
                array = np.broadcast_to(array, (self.cloths[i].num_vertices, 3))
            array = _as_float_array(f"wind[{i}]", array, 3)
            if len(array) != self.cloths[i].num_vertices:
                raise ValueError(f"wind for cloth '{self.cloths[i].name}' has {len(array)} rows but the cloth has "
                                 f"{self.cloths[i].num_vertices} vertices: one air velocity per vertex, or one (3,)")
            field[offsets[i]:offsets[i + 1]] = array
        if self._seams.any_welded:
            field = np.concatenate([self._seams.engine_rows(i, field[offsets[i]:offsets[i + 1]])
                                    for i in range(len(self.cloths))])
        self._engine.set_wind(field)

    def set_collider_positions(self, index: int, positions) -> None:
        """Collider ``index``'s positions at the end of the next frame; its substeps interpolate linearly."""
        if not 0 <= int(index) < len(self.colliders):
            raise IndexError(f"collider index {index} out of range: the simulator has {len(self.colliders)} colliders")
        c = self.colliders[int(index)]
        array = _as_float_array(f"collider '{c.name}' positions", positions, 3)
        if len(array) != len(c.vertices):
            raise ValueError(f"collider '{c.name}' positions have {len(array)} rows but it has {len(c.vertices)} vertices")
        self._engine.set_collider_positions(int(index), array)

    # --- state ----------------------------------------------------------------------------------
    def _check_index(self, i: int) -> int:
        if not 0 <= int(i) < len(self.cloths):
            raise IndexError(f"cloth index {i} out of range: the simulator has {len(self.cloths)} cloths")
        return int(i)

    def positions(self, i: int = 0) -> np.ndarray:
        """(n_i, 3) read-only view of cloth i's positions; it updates as the simulation steps."""
        i = self._check_index(i)
        return self._seams.user_rows(i, self._engine.positions(i))

    def vertex_masses(self, i: int = 0) -> np.ndarray:
        """Lumped masses (kg) of cloth ``i``'s vertices, in its vertex order: a third of each
        adjacent rest triangle's area times the material's density_kg_m2, times the cloth's
        mass_scale where it has one."""
        i = self._check_index(i)
        return self._seams.user_rows(i, self._engine.vertex_masses(i))

    def pin_targets(self, i: int = 0) -> np.ndarray:
        """(k_i, 3) where cloth ``i``'s pins aim now, in its ``pinned`` order: an exact pin's position,
        a soft pin's last target (its start position before any was given)."""
        i = self._check_index(i)
        start = self._engine.pin_offset(i)
        targets = np.array(self._engine.pin_targets(), dtype=np.float64).reshape(-1, 3)[start:start + self._engine.num_pins(i)]
        return self._seams.user_pins(i, targets)

    def velocities(self, i: int = 0) -> np.ndarray:
        i = self._check_index(i)
        return self._seams.user_rows(i, self._engine.velocities(i))

    def state(self) -> dict:
        """Everything the simulation carries between frames (positions, velocities, the solver's warm
        start, step and frame counts, collider positions) as numpy arrays and ints.  Taken at a frame
        boundary and given to :meth:`restore_state` of a Simulator built with the same cloths,
        colliders and settings, the run continues bit-identically (see ``muslin.checkpoint``)."""
        return self._seams.user_state() if self._seams.active else self._engine.state()

    def restore_state(self, state: Mapping) -> None:
        """Restores a :meth:`state` (raises ValueError if it does not fit this scene)."""
        if not isinstance(state, Mapping):
            raise TypeError(f"restore_state takes the dict from Simulator.state(); got {type(state).__name__}")
        if self._seams.active:
            self._seams.restore(dict(state))
        else:
            self._engine.restore_state(dict(state))

    def kinetic_energy(self) -> float:
        return self._engine.kinetic_energy()

    def set_threads(self, threads: int) -> None:
        self._engine.set_threads(int(threads))
        self._seams.params.threads = int(threads)

    @property
    def seam_weld_frames(self) -> list[list[int | None]]:
        """Per cloth, per seam: the frame count at which the seam welded (None while it is open)."""
        return [list(f) for f in self._seams.weld_frames]

    def welded_mesh(self, i: int = 0):
        """Cloth ``i``'s merged mesh once a seam has welded (:class:`muslin.seams.WeldedMesh`:
        ``user_to_merged``, merged ``triangles``, the rest shape), None while every seam is open."""
        return self._seams.meshes[self._check_index(i)]

    def seam_gaps(self, i: int = 0) -> list[float]:
        """Per seam of cloth ``i``: the largest distance between a pair's two vertices now, metres
        (0 once welded)."""
        return self._seams.seam_gaps(self._check_index(i))

    @property
    def num_partitions(self) -> int:
        return self._engine.num_partitions

    @property
    def num_cloths(self) -> int:
        return len(self.cloths)

    @property
    def dt(self) -> float:
        return self._engine.params.dt

    @property
    def substeps(self) -> int:
        return self._engine.params.substeps

    @property
    def cg_tolerance(self) -> float:
        """CG's relative true-residual tolerance of every step's solve."""
        return self._engine.params.cg.tolerance

    @property
    def frame_duration(self) -> float:
        return self.dt * self.substeps

    @property
    def frame(self) -> int:
        return self._engine.frame_count

    @property
    def step_count(self) -> int:
        return self._engine.step_count

    @property
    def time(self) -> float:
        return self._engine.time

    def stats(self) -> dict:
        """Last step's phase seconds and CG outcome, plus running totals (``total_*``)."""
        stats = self._engine.last_stats()
        totals = self._engine.total_stats()
        stats["total_seconds"] = totals["step"]
        for key, combine in _engine.step_stats_fields():
            if combine == "sum":
                stats[f"total_{key}"] = totals[key]
        stats["total_work_estimate_error"] = totals["work_estimate_error"]
        return stats
