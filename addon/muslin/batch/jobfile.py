"""Batch job files: named jobs and sweeps, read from TOML (or YAML) and checked before anything runs.

A job file (a complete one is ``examples/batch/jobs.toml``; every field is in README "Batch bakes")::

    output = "out"                      # each job writes <output>/<job name>/ (relative to this file)

    [defaults]                          # any job field, under every job and sweep
    frames = [1, 24]                    # first and last frame (the first holds the start shape)
    substeps = 10

    [[job]]
    name = "sheet_on_floor"
    [[job.cloth]]
    mesh = "meshes/sheet.obj"           # OBJ/PLY, or { builtin = "grid_sheet", ... } (muslin.scenes)
    material = "cotton"                 # preset, or a table of muslin.Material's fields
    pins = [0, 8]                       # vertex indices pinned where they start (and/or pin_box)
    [[job.collider]]
    mesh = "meshes/floor.obj"           # static; animated: motion = "body.pc2" or
                                        # sequence = "body_{frame:04d}.obj" (one mesh per frame)

    [[sweep]]                           # the cartesian product of its axes, one job each
    name = "sheet_{size}_{fabric}"      # derived names ("sheet" alone: sheet_<size>_<fabric>)
    axes = { size = ["s", "m"], fabric = ["cotton", "silk"] }
    [sweep.job]                         # a job whose strings may use {axis}
    [[sweep.job.cloth]]
    mesh = "meshes/sheet_{size}.obj"
    material = "{fabric}"

A job from Blender instead names ``blend = "shot.blend"`` (and optionally ``objects`` and
``frames``); it bakes with the add-on's settings stored in the file (see :mod:`.job`).

:func:`load_jobs` reads the file, expands sweeps, loads every mesh and motion once and returns
:class:`Job` objects; every problem found is reported at once in one :class:`JobFileError`
whose lines name the job and the field.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import os
import re
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..blender_mapping import safe_filename
from ..scene_bake import DEFAULT_SELF_CONTACT_DISTANCE_M, QUALITY_LEVELS
from ..simulation import collider_default
from .meshes import load_mesh, read_positions

__all__ = ["JobFileError", "Job", "ClothInput", "ColliderInput", "load_jobs", "parse_jobs", "DEFAULT_OUTPUT"]

#: Where jobs write when the file names no ``output``: this folder beside the job file.
DEFAULT_OUTPUT = "batch_out"
#: A custom material's required fields (muslin.Material's isotropic base)...
MATERIAL_FIELDS = ("density_kg_m2", "thickness_m", "youngs_modulus_pa", "poisson_ratio", "bending_stiffness_n_m",
                   "damping_s")
#: ... and its optional ones, as muslin.Material takes them: an orthotropic membrane (all three
#: stiffnesses, E*h and G*h in N/m; youngs_modulus_pa may then be left out), a strain limit (0: off;
#: left out: the simulator's) and air drag along the normal and in the plane (both or neither).
ORTHOTROPIC_FIELDS = ("warp_stiffness_n_m", "weft_stiffness_n_m", "shear_stiffness_n_m")
DRAG_FIELDS = ("drag_normal_n_s_m3", "drag_tangential_n_s_m3")
OPTIONAL_MATERIAL_FIELDS = ORTHOTROPIC_FIELDS + ("strain_limit",) + DRAG_FIELDS
#: The former name of bending_stiffness_n_m (it read as nanometres): still read, same value in N*m.
_RENAMED_MATERIAL_FIELDS = {"bending_stiffness_nm": "bending_stiffness_n_m"}

_JOB_FIELDS = {"name", "frames", "frame_rate", "substeps", "quality", "gravity", "air_drag", "self_contact_stiffness",
               "output", "cloth", "collider", "blend", "objects"}
_CLOTH_FIELDS = {"name", "mesh", "material", "pins", "pin_box", "self_collision", "self_contact_distance_m",
                 "friction"}
_COLLIDER_FIELDS = {"name", "mesh", "motion", "sequence", "contact_distance_m", "friction"}
_TOP_FIELDS = {"output", "defaults", "job", "sweep"}
_SWEEP_FIELDS = {"name", "axes", "job"}


class JobFileError(ValueError):
    """A job file that cannot run; ``problems`` lists each one ("job 'x': field: what is wrong")."""

    def __init__(self, path: str, problems: Sequence[str]):
        self.path, self.problems = path, list(problems)
        super().__init__(f"{path}: {len(self.problems)} problem{'s' if len(self.problems) != 1 else ''}, "
                         "nothing was run:\n  " + "\n  ".join(self.problems))


@dataclasses.dataclass(frozen=True)
class ClothInput:
    name: str
    mesh: Any                      # absolute path, or a builtin table (muslin.batch.meshes)
    material: Any = "cotton"       # preset name or a dict of muslin.Material fields
    pins: tuple[int, ...] = ()
    pin_box: tuple[tuple[float, float, float], tuple[float, float, float]] | None = None
    self_collision: bool = True
    self_contact_distance_m: float = DEFAULT_SELF_CONTACT_DISTANCE_M
    friction: float | None = None


@dataclasses.dataclass(frozen=True)
class ColliderInput:
    name: str
    mesh: Any                      # absolute path or builtin table: topology (and the shape if static)
    motion: str | None = None      # absolute path of a PC2: one sample per frame
    sequence: str | None = None    # absolute path pattern with {frame}: one OBJ/PLY per frame
    contact_distance_m: float = collider_default("contact_distance_m")
    friction: float = collider_default("friction")


@dataclasses.dataclass(frozen=True)
class Job:
    """One bake of a batch, checked: every path absolute, every value of the right kind.

    ``digest`` covers the job's settings and the contents of its input files, so a finished job
    whose inputs changed is not taken as done by ``--resume``.
    """

    name: str
    output_dir: str
    frame_start: int | None
    frame_end: int | None
    frame_rate: float = 24.0
    substeps: int = 10
    quality: str = "STANDARD"
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    air_drag: float | None = None
    self_contact_stiffness: float | None = None
    cloths: tuple[ClothInput, ...] = ()
    colliders: tuple[ColliderInput, ...] = ()
    blend: str | None = None
    objects: tuple[str, ...] | None = None
    digest: str = ""
    origin: str = ""               # "job 'x'" or "job 'x' (sweep 'y': a=1, b=2)", for messages

    @property
    def needs_blender(self) -> bool:
        return self.blend is not None

    @property
    def frames_total(self) -> int | None:
        """Frames in the finished cache (None for a .blend job using the file's range)."""
        if self.frame_start is None or self.frame_end is None:
            return None
        return self.frame_end - self.frame_start + 1


def load_jobs(path: str | os.PathLike) -> list[Job]:
    """Read and check a job file (``.toml``, or ``.yaml``/``.yml`` with PyYAML); raises JobFileError."""
    path = Path(path).resolve()
    if not path.is_file():
        raise JobFileError(str(path), [f"no job file at {path}"])
    try:
        if path.suffix.lower() in (".yaml", ".yml"):
            import yaml

            with open(path, encoding="utf-8") as f:
                document = yaml.safe_load(f) or {}
        else:
            try:
                import tomllib
            except ImportError:  # Python 3.10: the same parser, as a package (muslin[batch])
                import tomli as tomllib

            with open(path, "rb") as f:
                document = tomllib.load(f)
    except ImportError as exc:
        raise JobFileError(str(path), [f"cannot read {path.suffix} files here ({exc}); install PyYAML or use TOML"])
    except Exception as exc:  # tomllib.TOMLDecodeError, yaml.YAMLError: say where
        raise JobFileError(str(path), [f"not valid {path.suffix.lstrip('.').upper()}: {exc}"]) from None
    return parse_jobs(document, base_dir=path.parent, source=str(path))


def parse_jobs(document: dict, base_dir: str | os.PathLike = ".", source: str = "<jobs>") -> list[Job]:
    """Jobs from an already parsed document (the dict a TOML/YAML file reads as); raises JobFileError."""
    base_dir = Path(base_dir).resolve()
    problems: list[str] = []
    if not isinstance(document, dict):
        raise JobFileError(source, ["the file must be a table of output, defaults, job and sweep"])
    for key in document:
        if key not in _TOP_FIELDS:
            problems.append(f"unknown top-level field '{key}' (known: {', '.join(sorted(_TOP_FIELDS))})")
    output_root = base_dir / str(document.get("output", DEFAULT_OUTPUT))
    defaults = document.get("defaults", {})
    if not isinstance(defaults, dict):
        problems.append("defaults: must be a table of job fields")
        defaults = {}

    raw_jobs: list[tuple[dict, str]] = []  # (job table, where it came from)
    jobs_list = document.get("job", [])
    if not isinstance(jobs_list, list):
        problems.append("job: must be an array of tables ([[job]])")
        jobs_list = []
    for i, table in enumerate(jobs_list):
        if not isinstance(table, dict):
            problems.append(f"job #{i + 1}: must be a table")
            continue
        raw_jobs.append((_merged(defaults, table), f"job #{i + 1}"))
    sweeps = document.get("sweep", [])
    if not isinstance(sweeps, list):
        problems.append("sweep: must be an array of tables ([[sweep]])")
        sweeps = []
    for i, sweep in enumerate(sweeps):
        raw_jobs.extend(_expand_sweep(sweep, i, defaults, problems))
    if not raw_jobs and not problems:
        problems.append("no jobs: add a [[job]] or a [[sweep]]")

    jobs: list[Job] = []
    seen: dict[str, str] = {}
    for table, where in raw_jobs:
        job = _check_job(table, where, base_dir, output_root, problems)
        if job is None:
            continue
        if job.name in seen:
            problems.append(f"{job.origin}: name: '{job.name}' is also the name of {seen[job.name]}; "
                            "job names must be unique (they name the output folders)")
            continue
        seen[job.name] = job.origin
        jobs.append(job)
    outputs: dict[str, str] = {}
    for job in jobs:
        if job.output_dir in outputs:
            problems.append(f"{job.origin}: output: {job.output_dir} is also the output of job "
                            f"'{outputs[job.output_dir]}'; give each job its own folder")
        outputs[job.output_dir] = job.name
    if problems:
        raise JobFileError(source, problems)
    return jobs


# --- sweeps -----------------------------------------------------------------------------------------

_PLACEHOLDER = re.compile(r"\{(\w+)\}")


def _expand_sweep(sweep: Any, index: int, defaults: dict, problems: list[str]) -> list[tuple[dict, str]]:
    label = f"sweep #{index + 1}"
    if not isinstance(sweep, dict):
        problems.append(f"{label}: must be a table with name, axes and job")
        return []
    for key in sweep:
        if key not in _SWEEP_FIELDS:
            problems.append(f"{label}: unknown field '{key}' (known: {', '.join(sorted(_SWEEP_FIELDS))})")
    name = sweep.get("name")
    if isinstance(name, str):
        label = f"sweep '{name}'"
    else:
        problems.append(f"{label}: name: missing; give a job name template such as \"dress_{{size}}_{{fabric}}\"")
        return []
    axes = sweep.get("axes")
    if not isinstance(axes, dict) or not axes:
        problems.append(f"{label}: axes: missing; give a table of lists, e.g. axes = {{ fabric = [\"cotton\", \"silk\"] }}")
        return []
    for axis, values in axes.items():
        if not isinstance(values, list) or not values:
            problems.append(f"{label}: axes.{axis}: must be a non-empty list of values")
            return []
        bad = [v for v in values if not isinstance(v, (str, int, float, bool))]
        if bad:
            problems.append(f"{label}: axes.{axis}: values must be strings or numbers, got {bad[0]!r}")
            return []
    template = sweep.get("job", {})
    if not isinstance(template, dict):
        problems.append(f"{label}: job: must be a table of job fields")
        return []
    unknown = sorted({p for p in _PLACEHOLDER.findall(json.dumps(template) + name)} - set(axes) - {"frame"})
    if unknown:
        problems.append(f"{label}: uses {{{unknown[0]}}}, which is not one of its axes ({', '.join(axes)})")
        return []
    expanded = []
    for values in itertools.product(*axes.values()):
        binding = dict(zip(axes, values))
        job_name = _substitute(name, binding) if "{" in name else "_".join([name, *(str(v) for v in values)])
        table = _merged(defaults, _substitute(template, binding))
        table["name"] = job_name
        where = f"{label} with " + ", ".join(f"{k}={v!r}" for k, v in binding.items())
        expanded.append((table, where))
    return expanded


def _substitute(value: Any, binding: dict) -> Any:
    """``value`` with {axis} replaced in every string; a string that is exactly "{axis}" takes the
    axis value itself (so numbers stay numbers). {frame} is left for collider sequences."""
    if isinstance(value, dict):
        return {k: _substitute(v, binding) for k, v in value.items()}
    if isinstance(value, list):
        return [_substitute(v, binding) for v in value]
    if isinstance(value, str):
        whole = _PLACEHOLDER.fullmatch(value)
        if whole and whole.group(1) in binding:
            return binding[whole.group(1)]
        return _PLACEHOLDER.sub(lambda m: str(binding[m.group(1)]) if m.group(1) in binding else m.group(0), value)
    return value


def _merged(base: dict, over: dict) -> dict:
    out = dict(base)
    for key, value in over.items():
        out[key] = _merged(out[key], value) if isinstance(value, dict) and isinstance(out.get(key), dict) else value
    return out


# --- one job ----------------------------------------------------------------------------------------

class _Problems:
    """Collects problems of one job, each prefixed with the job and the field."""

    def __init__(self, origin: str, sink: list[str]):
        self.origin, self.sink, self.count = origin, sink, 0

    def add(self, field: str, message: str) -> None:
        self.sink.append(f"{self.origin}: {field}: {message}")
        self.count += 1


def _check_job(table: dict, where: str, base_dir: Path, output_root: Path, sink: list[str]) -> Job | None:
    name = table.get("name")
    if not isinstance(name, str) or not name.strip():
        sink.append(f"{where}: name: missing; every job needs a name (it names its output folder)")
        return None
    origin = f"job '{name}'" + (f" ({where})" if where.startswith("sweep") else "")
    p = _Problems(origin, sink)
    if safe_filename(name) != name:
        p.add("name", f"'{name}' has characters a folder name cannot hold; use letters, digits, '-', '_' and '.'")
    for key in table:
        if key not in _JOB_FIELDS:
            p.add(key, f"unknown field (known: {', '.join(sorted(_JOB_FIELDS))})")
    blend = table.get("blend")
    output = Path(base_dir, str(table["output"])) if "output" in table else output_root / name
    frame_start, frame_end = _frames(table, p, required=blend is None)
    fields: dict[str, Any] = {}
    fields["frame_rate"] = _number(table, "frame_rate", p, 24.0, lambda v: v > 0, "a positive number of frames per second")
    substeps = _number(table, "substeps", p, 10, lambda v: v >= 1 and float(v).is_integer(), "a whole number >= 1")
    fields["substeps"] = int(substeps) if substeps is not None else 10
    quality = table.get("quality", "STANDARD")
    if quality not in QUALITY_LEVELS:
        p.add("quality", f"{quality!r} is not one of {', '.join(QUALITY_LEVELS)}")
    fields["quality"] = quality
    gravity = table.get("gravity", [0.0, 0.0, -9.81])
    if not _is_vector(gravity):
        p.add("gravity", f"must be three numbers (m/s^2), got {gravity!r}")
        gravity = [0.0, 0.0, -9.81]
    fields["gravity"] = tuple(float(g) for g in gravity)
    fields["air_drag"] = _number(table, "air_drag", p, None, lambda v: v >= 0, "a number >= 0 (N s/m^3)")
    fields["self_contact_stiffness"] = _number(table, "self_contact_stiffness", p, None, lambda v: 0 <= v <= 1e4,
                                               "a number from 0 to 1e4 (the cloth-cloth springs; 0: impulses alone)")

    digest = hashlib.sha256()
    cloths: list[ClothInput] = []
    colliders: list[ColliderInput] = []
    objects = None
    if blend is not None:
        if not isinstance(blend, str):
            p.add("blend", f"must be a path to a .blend file, got {blend!r}")
        else:
            blend = str(Path(base_dir, os.path.expanduser(blend)).resolve())
            if not os.path.isfile(blend):
                p.add("blend", f"no file at {blend}")
            elif not blend.endswith(".blend"):
                p.add("blend", f"{blend} is not a .blend file")
            else:
                _hash_file(digest, blend)
        for key in ("cloth", "collider"):
            if key in table:
                p.add(key, "a .blend job takes its cloths and colliders from the file; remove this field or 'blend'")
        raw_objects = table.get("objects")
        if raw_objects is not None:
            if not isinstance(raw_objects, list) or not raw_objects or not all(isinstance(o, str) for o in raw_objects):
                p.add("objects", f"must be a list of object names, got {raw_objects!r}")
            else:
                objects = tuple(raw_objects)
    else:
        if "objects" in table:
            p.add("objects", "only a .blend job names objects; add 'blend' or remove 'objects'")
        cloth_tables = table.get("cloth")
        if not isinstance(cloth_tables, list) or not cloth_tables:
            p.add("cloth", "missing; give at least one [[job.cloth]] with a mesh (or 'blend' for a .blend job)")
            cloth_tables = []
        for i, cloth in enumerate(cloth_tables):
            checked = _check_cloth(cloth, i, base_dir, p, digest)
            if checked is not None:
                cloths.append(checked)
        collider_tables = table.get("collider", [])
        if not isinstance(collider_tables, list):
            p.add("collider", "must be an array of tables ([[job.collider]])")
            collider_tables = []
        for i, collider in enumerate(collider_tables):
            checked = _check_collider(collider, i, base_dir, p, digest, frame_start, frame_end)
            if checked is not None:
                colliders.append(checked)
        names = [c.name for c in cloths]
        for n in names:
            if names.count(n) > 1:
                p.add("cloth", f"two cloths are named '{n}'; their caches would collide: give each its own name")
                break
    if p.count:
        return None
    job = Job(name=name, output_dir=str(output.resolve()), frame_start=frame_start, frame_end=frame_end,
              cloths=tuple(cloths), colliders=tuple(colliders), blend=blend, objects=objects, origin=origin,
              **fields)
    settings = dataclasses.asdict(dataclasses.replace(job, name="", output_dir="", origin=""))
    digest.update(json.dumps(settings, sort_keys=True, default=repr).encode())
    return dataclasses.replace(job, digest=digest.hexdigest())


def _frames(table: dict, p: _Problems, required: bool) -> tuple[int | None, int | None]:
    frames = table.get("frames")
    if frames is None:
        if required:
            p.add("frames", "missing; give the first and last frame, e.g. frames = [1, 48]")
        return None, None
    if (not isinstance(frames, list) or len(frames) != 2
            or not all(isinstance(f, int) and not isinstance(f, bool) for f in frames)):
        p.add("frames", f"must be [first, last] whole frame numbers, got {frames!r}")
        return None, None
    if frames[1] < frames[0]:
        p.add("frames", f"{frames} is reversed: the last frame must be at or after the first")
        return None, None
    if frames[1] == frames[0]:
        p.add("frames", f"{frames} holds only the start frame; the last frame must be after the first")
        return None, None
    return int(frames[0]), int(frames[1])


def _number(table: dict, key: str, p: _Problems, default, ok, what: str):
    if key not in table:
        return default
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or not ok(value):
        p.add(key, f"must be {what}, got {value!r}")
        return default
    return value


def _is_vector(value: Any) -> bool:
    return (isinstance(value, list) and len(value) == 3
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value))


def _resolve_mesh(source: Any, base_dir: Path):
    if isinstance(source, str):
        return str(Path(base_dir, os.path.expanduser(source)).resolve())
    return source


def _load(source: Any, field: str, p: _Problems, digest) -> tuple[np.ndarray, np.ndarray] | None:
    if not isinstance(source, (str, dict)):
        p.add(field, f"must be a mesh file path or a builtin table, got {source!r}")
        return None
    try:
        vertices, triangles = load_mesh(source)
    except (ValueError, OSError) as exc:
        p.add(field, str(exc))
        return None
    if isinstance(source, str):
        _hash_file(digest, source)
    return vertices, triangles


def _check_cloth(cloth: Any, i: int, base_dir: Path, p: _Problems, digest) -> ClothInput | None:
    at = f"cloth[{i}]"
    if not isinstance(cloth, dict):
        p.add(at, "must be a table with a mesh")
        return None
    before = p.count
    for key in cloth:
        if key not in _CLOTH_FIELDS:
            p.add(f"{at}.{key}", f"unknown field (known: {', '.join(sorted(_CLOTH_FIELDS))})")
    name = cloth.get("name", "cloth" if i == 0 else f"cloth_{i}")
    if not isinstance(name, str) or safe_filename(name) != name:
        p.add(f"{at}.name", f"{name!r} must be a plain name (letters, digits, '-', '_', '.'): it names the cache file")
    if "mesh" not in cloth:
        p.add(f"{at}.mesh", "missing; give an OBJ/PLY path or a builtin table")
        return None
    mesh = _resolve_mesh(cloth["mesh"], base_dir)
    loaded = _load(mesh, f"{at}.mesh", p, digest)
    material = cloth.get("material", "cotton")
    _check_material(material, f"{at}.material", p)
    pins = cloth.get("pins", [])
    if not isinstance(pins, list) or not all(isinstance(v, int) and not isinstance(v, bool) for v in pins):
        p.add(f"{at}.pins", f"must be a list of vertex indices, got {pins!r}")
        pins = []
    elif loaded is not None and pins and not (0 <= min(pins) and max(pins) < len(loaded[0])):
        p.add(f"{at}.pins", f"index {max(pins) if max(pins) >= len(loaded[0]) else min(pins)} is outside the mesh's "
                            f"vertices 0..{len(loaded[0]) - 1}")
    pin_box = cloth.get("pin_box")
    if pin_box is not None:
        if not isinstance(pin_box, dict) or not _is_vector(pin_box.get("min")) or not _is_vector(pin_box.get("max")):
            p.add(f"{at}.pin_box", f"must be {{ min = [x, y, z], max = [x, y, z] }} in metres, got {pin_box!r}")
            pin_box = None
        else:
            pin_box = (tuple(map(float, pin_box["min"])), tuple(map(float, pin_box["max"])))
            if loaded is not None and not _in_box(loaded[0], pin_box).any():
                p.add(f"{at}.pin_box", f"holds no vertex of the mesh (box {pin_box[0]}..{pin_box[1]} m)")
    self_collision = cloth.get("self_collision", True)
    if not isinstance(self_collision, bool):
        p.add(f"{at}.self_collision", f"must be true or false, got {self_collision!r}")
    distance = _number(cloth, "self_contact_distance_m", _Field(p, at), DEFAULT_SELF_CONTACT_DISTANCE_M,
                       lambda v: v > 0, "a positive distance in metres")
    friction = _number(cloth, "friction", _Field(p, at), None, lambda v: v >= 0, "a number >= 0")
    if p.count > before:
        return None
    return ClothInput(name, mesh, material if isinstance(material, str) else custom_material_fields(material),
                      tuple(pins), pin_box, self_collision, float(distance), None if friction is None else float(friction))


class _Field:
    """_Problems seen through one sub-table (cloth[0], collider[1]): prefixes the field."""

    def __init__(self, problems: _Problems, prefix: str):
        self.problems, self.prefix = problems, prefix

    def add(self, field: str, message: str) -> None:
        self.problems.add(f"{self.prefix}.{field}", message)


def _in_box(vertices: np.ndarray, box) -> np.ndarray:
    lo, hi = np.asarray(box[0]), np.asarray(box[1])
    return np.all((vertices >= lo) & (vertices <= hi), axis=1)


def custom_material_fields(material: dict) -> dict:
    """A checked custom material table as muslin.Material's keywords (floats; the renamed bending
    field under its current name; an orthotropic material without youngs_modulus_pa gets the warp's,
    E1 = E1*h / h, as the presets do: the orthotropic membrane does not use it)."""
    fields = {_RENAMED_MATERIAL_FIELDS.get(k, k): float(v) for k, v in material.items()}
    if "youngs_modulus_pa" not in fields and "warp_stiffness_n_m" in fields and fields.get("thickness_m", 0) > 0:
        fields["youngs_modulus_pa"] = fields["warp_stiffness_n_m"] / fields["thickness_m"]
    return fields


def _check_material(material: Any, field: str, p: _Problems) -> None:
    from .. import Material, material_presets

    known = MATERIAL_FIELDS + OPTIONAL_MATERIAL_FIELDS
    if isinstance(material, str):
        if material not in material_presets():
            p.add(field, f"unknown material {material!r}; choose one of {', '.join(material_presets())} "
                         "or give a table of " + ", ".join(MATERIAL_FIELDS) + " (optional: "
                         + ", ".join(OPTIONAL_MATERIAL_FIELDS) + ")")
        return
    if not isinstance(material, dict):
        p.add(field, f"must be a preset name or a table of {', '.join(MATERIAL_FIELDS)}, got {material!r}")
        return
    problems_before = p.count
    given = set(material)
    for old, new in _RENAMED_MATERIAL_FIELDS.items():
        if old in given:
            if new in given:
                p.add(field, f"gives both {old} and {new}; {old} is the former name of {new}: keep {new} only")
            given.discard(old)
            given.add(new)
    unknown = sorted(given - set(known))
    required = [f for f in MATERIAL_FIELDS
                if not (f == "youngs_modulus_pa" and any(o in given for o in ORTHOTROPIC_FIELDS))]
    missing = [f for f in required if f not in given]
    if unknown or missing:
        p.add(field, (f"unknown fields {unknown}; " if unknown else "") + (f"missing fields {missing}; " if missing else "")
              + f"a custom material gives all of {', '.join(MATERIAL_FIELDS)}; optional: "
              + ", ".join(OPTIONAL_MATERIAL_FIELDS) + " (youngs_modulus_pa may be left out of an orthotropic one)")
        return
    for key, value in material.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            p.add(f"{field}.{key}", f"must be a finite number, got {value!r}")
    if p.count > problems_before:
        return
    ortho = [f for f in ORTHOTROPIC_FIELDS if f in given]
    if ortho and len(ortho) != len(ORTHOTROPIC_FIELDS):
        p.add(field, f"gives {', '.join(ortho)} but not {', '.join(f for f in ORTHOTROPIC_FIELDS if f not in ortho)}: "
                     "an orthotropic membrane needs all three (warp and weft E*h, shear G*h, in N/m); "
                     "give none for an isotropic one (youngs_modulus_pa, poisson_ratio)")
    for key in ortho:
        if material[key] <= 0:
            p.add(f"{field}.{key}", f"must be > 0 (N/m), got {material[key]!r}; leave all three out for an "
                                    "isotropic membrane")
    drag = [f for f in DRAG_FIELDS if f in given]
    if drag and len(drag) != len(DRAG_FIELDS):
        p.add(field, f"gives {drag[0]} but not {next(f for f in DRAG_FIELDS if f not in drag)}: give both "
                     "(N*s/m^3, e.g. 0.5 and 0.05) or neither (the job's air_drag, or the engine's default)")
    for key in drag:
        if material[key] < 0:
            p.add(f"{field}.{key}", f"must be >= 0 (N*s/m^3), got {material[key]!r}")
    if "strain_limit" in given and material["strain_limit"] < 0:
        p.add(f"{field}.strain_limit", f"must be >= 0 (a stretch fraction: 0.1 keeps yarns within 110%; 0: off), got "
                                       f"{material['strain_limit']!r}; leave it out for the simulator's")
    if p.count > problems_before:
        return
    try:
        Material(**custom_material_fields(material)).validate()
    except (TypeError, ValueError) as exc:
        p.add(field, str(exc))


def _check_collider(collider: Any, i: int, base_dir: Path, p: _Problems, digest, frame_start, frame_end):
    at = f"collider[{i}]"
    if not isinstance(collider, dict):
        p.add(at, "must be a table with a mesh")
        return None
    before = p.count
    for key in collider:
        if key not in _COLLIDER_FIELDS:
            p.add(f"{at}.{key}", f"unknown field (known: {', '.join(sorted(_COLLIDER_FIELDS))})")
    name = collider.get("name", f"collider_{i}")
    if not isinstance(name, str) or not name:
        p.add(f"{at}.name", f"must be a name, got {name!r}")
    if "mesh" not in collider:
        p.add(f"{at}.mesh", "missing; give an OBJ/PLY path or a builtin table (the topology of an animated collider)")
        return None
    mesh = _resolve_mesh(collider["mesh"], base_dir)
    loaded = _load(mesh, f"{at}.mesh", p, digest)
    motion, sequence = collider.get("motion"), collider.get("sequence")
    if motion is not None and sequence is not None:
        p.add(f"{at}.motion", "give motion (a PC2) or sequence (one mesh per frame), not both")
    elif motion is not None:
        if not isinstance(motion, str):
            p.add(f"{at}.motion", f"must be a path to a PC2 file, got {motion!r}")
        else:
            motion = str(Path(base_dir, os.path.expanduser(motion)).resolve())
            if loaded is not None and frame_start is not None:
                _check_motion(motion, len(loaded[0]), frame_start, frame_end, f"{at}.motion", p, digest)
    elif sequence is not None:
        if not isinstance(sequence, str) or "{frame" not in sequence:
            p.add(f"{at}.sequence", f"must be a path pattern with {{frame}} (e.g. body_{{frame:04d}}.obj), got {sequence!r}")
        else:
            sequence = str(Path(base_dir, os.path.expanduser(sequence)))
            if loaded is not None and frame_start is not None:
                _check_sequence(sequence, len(loaded[0]), frame_start, frame_end, f"{at}.sequence", p, digest)
    fp = _Field(p, at)
    distance = _number(collider, "contact_distance_m", fp, collider_default("contact_distance_m"), lambda v: v > 0,
                       "a positive distance in metres")
    friction = _number(collider, "friction", fp, collider_default("friction"), lambda v: v >= 0, "a number >= 0")
    if p.count > before:
        return None
    return ColliderInput(name, mesh, motion, sequence, float(distance), float(friction))


def _check_motion(path: str, num_vertices: int, first: int, last: int, field: str, p: _Problems, digest) -> None:
    from ..cache import read_pc2_header

    try:
        header = read_pc2_header(path)
    except (OSError, ValueError) as exc:
        p.add(field, f"cannot read the PC2 ({exc})")
        return
    if header["num_points"] != num_vertices:
        p.add(field, f"{path} has {header['num_points']} points per frame but the collider mesh has {num_vertices} "
                     "vertices; the PC2 must be of that mesh")
        return
    if header["sample_rate"] != 1.0:
        p.add(field, f"{path} has one sample every {header['sample_rate']} frames; bake it with one sample per frame")
        return
    start, count = round(header["start_frame"]), header["num_samples_readable"]
    if start > first or start + count - 1 < last:
        p.add(field, f"{path} covers frames {start}-{start + count - 1} but the job bakes frames {first}-{last}")
        return
    _hash_file(digest, path)


def _check_sequence(pattern: str, num_vertices: int, first: int, last: int, field: str, p: _Problems, digest) -> None:
    for frame in range(first, last + 1):
        try:
            path = pattern.format(frame=frame)
        except (KeyError, IndexError, ValueError) as exc:
            p.add(field, f"bad pattern {pattern!r} ({exc}); use {{frame}} or {{frame:04d}}")
            return
        try:
            read_positions(path, num_vertices)
        except (ValueError, OSError) as exc:
            p.add(field, f"frame {frame}: {exc}")
            return
        _hash_file(digest, path)


def _hash_file(digest, path: str) -> None:
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)


def select(jobs: Iterable[Job], names: Sequence[str] | None) -> list[Job]:
    """The jobs named in ``names`` (all when None), in file order; ValueError for an unknown name."""
    jobs = list(jobs)
    if not names:
        return jobs
    known = {j.name for j in jobs}
    unknown = [n for n in names if n not in known]
    if unknown:
        raise ValueError(f"no job named {', '.join(map(repr, unknown))}; the file has {', '.join(sorted(known))}")
    wanted = set(names)
    return [j for j in jobs if j.name in wanted]
