"""One batch job, run where it lands (a Dask worker, or this process): an ordinary scene bake.

A mesh job becomes a :class:`muslin.scene_bake.SceneBake` (the frame loop of ``muslin bake`` and
the add-on, with its per-frame PC2 flush and checkpoint); a ``.blend`` job runs the add-on's own
bake (:mod:`muslin.blender.cli`, the code behind ``muslin bake FILE.blend``) on a copy of the file.

Outputs are atomic per job. Everything is written into a staging folder beside the job's output
folder, ``<output>/../.<name>.partial/``; when the bake has finished, the result summary is written,
the checkpoint removed, and the staging folder renamed to the output folder. A reader therefore
sees either no output folder (or the previous finished one) or a finished job, never half of one.
If the worker dies, the staging folder keeps every finished frame and the checkpoint, so running
the job again (Dask retries it on another worker) resumes from the last finished frame and writes
the same bytes as an uninterrupted bake (the engine's resume is bit-identical).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import importlib.util
import io
import json
import os
import shutil
import sys
import threading
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .jobfile import Job
from .meshes import load_mesh, read_positions

__all__ = ["JobResult", "run_job", "staging_dir", "finished_result", "clear_staging", "max_principal_strain",
           "PROGRESS_TOPIC", "RESULT_FILE"]

RESULT_FILE = "result.json"
#: Dask event topic of per-frame progress messages (see muslin.batch.run).
PROGRESS_TOPIC = "muslin-batch"
BPY_HINT = "pip install bpy==5.0.1 (Python 3.11) on the workers that run .blend jobs"

# bpy holds one open file per process: .blend jobs on one worker process take turns.
_BLENDER_LOCK = threading.Lock()


@dataclasses.dataclass
class JobResult:
    """What a job did, as shown in the end table and stored in ``<output>/result.json``."""

    name: str
    status: str                       # "done", "skipped" (finished earlier; --resume) or "failed"
    frames: int = 0                   # samples in each finished cache
    frames_baked: int = 0             # frames simulated by the attempt that finished it
    seconds: float = 0.0              # wall time of that attempt
    worker: str = ""                  # where it finished
    resumed_from: int | None = None   # the checkpoint frame that attempt resumed after
    intersections: int | None = None  # intersecting triangle pairs on the last frame (muslin.intersections)
    max_strain: float | None = None   # largest principal stretch - 1 over the cloths' triangles, last frame
    outputs: list[str] = dataclasses.field(default_factory=list)
    error: str = ""
    digest: str = ""

    @property
    def s_per_frame(self) -> float | None:
        return self.seconds / self.frames_baked if self.frames_baked else None

    @property
    def ok(self) -> bool:
        return self.status in ("done", "skipped")

    @classmethod
    def from_dict(cls, data: dict) -> JobResult:
        known = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in data.items() if k in known})


def staging_dir(job: Job) -> Path:
    output = Path(job.output_dir)
    return output.with_name(f".{output.name}.partial")


def finished_result(job: Job) -> JobResult | None:
    """The stored result of ``job`` when its output folder holds a finished bake of these very inputs."""
    try:
        with open(Path(job.output_dir, RESULT_FILE), encoding="utf-8") as f:
            data = json.load(f)
    except (OSError, ValueError):
        return None
    if data.get("digest") != job.digest or data.get("status") != "done":
        return None
    if not all(os.path.isfile(p) for p in data.get("outputs", [])):
        return None
    return JobResult.from_dict(data)


def clear_staging(job: Job) -> None:
    """Forget an unfinished attempt (a bake from the start follows)."""
    shutil.rmtree(staging_dir(job), ignore_errors=True)


def _where() -> tuple[str, Callable[[dict], None] | None]:
    """This worker's address and a function sending progress events to the client (None outside Dask)."""
    try:
        from distributed import get_worker

        worker = get_worker()
    except (ImportError, ValueError):
        return f"local (pid {os.getpid()})", None
    return worker.address, lambda message: worker.log_event(PROGRESS_TOPIC, message)


def run_job(job: Job, threads: int = 1, on_progress: Callable[[dict], None] | None = None) -> dict:
    """Bake ``job`` with ``threads`` engine threads; resumes an unfinished attempt found in its staging
    folder. Returns :class:`JobResult` fields as a dict (status "failed" with the error on failure);
    raises only when the process is going down (KeyboardInterrupt, SystemExit).

    ``on_progress(message)`` gets {job, frame, done, total, worker, pid} after every finished frame;
    inside a Dask worker without it, the same messages go to the client as events (PROGRESS_TOPIC).
    """
    worker, send = _where()
    report = on_progress or send

    def progress(frame: int, done: int, total: int) -> None:
        if report is not None:
            report({"job": job.name, "frame": frame, "done": done, "total": total, "worker": worker,
                    "pid": os.getpid()})

    staging = staging_dir(job)
    t0 = time.perf_counter()
    try:
        staging.mkdir(parents=True, exist_ok=True)
        if job.needs_blender:
            result = _run_blend_job(job, staging, progress)
        else:
            result = _run_mesh_job(job, threads, staging, progress)
        result.worker, result.digest = worker, job.digest
        _publish(job, staging, result)
        return dataclasses.asdict(result)
    except Exception as exc:  # the job failed; the batch goes on and reports it
        return dataclasses.asdict(JobResult(job.name, "failed", seconds=time.perf_counter() - t0, worker=worker,
                                            error=f"{type(exc).__name__}: {exc}", digest=job.digest))


# --- mesh jobs --------------------------------------------------------------------------------------

@dataclasses.dataclass
class _ColliderTrack:
    """A collider's triangles and its world positions per frame (None: static)."""

    name: str
    vertices: np.ndarray
    triangles: np.ndarray
    at_frame: Callable[[int], np.ndarray] | None

    def positions(self, frame: int) -> np.ndarray:
        return self.vertices if self.at_frame is None else self.at_frame(frame)


def _collider_track(collider, frame_start: int) -> _ColliderTrack:
    vertices, triangles = load_mesh(collider.mesh)
    at_frame = None
    if collider.motion is not None:
        from ..cache import read_pc2

        samples, header = read_pc2(collider.motion)
        first = round(header["start_frame"])
        at_frame = lambda frame: np.asarray(samples[frame - first], dtype=np.float64)  # noqa: E731
    elif collider.sequence is not None:
        pattern, count = collider.sequence, len(vertices)
        at_frame = lambda frame: read_positions(pattern.format(frame=frame), count)  # noqa: E731
    if at_frame is not None:
        vertices = at_frame(frame_start)
    return _ColliderTrack(collider.name, vertices, triangles, at_frame)


def build_scene_bake(job: Job, threads: int, staging: str | os.PathLike):
    """The :class:`SceneBake` of a mesh job with its caches in ``staging``, and its collider tracks."""
    from .. import Material
    from ..blender_mapping import ClothMesh
    from ..scene_bake import BakeSettings, ClothFrame, ClothSpec, ColliderSpec, SceneBake, SceneFrame

    cloths = []
    for c in job.cloths:
        vertices, triangles = load_mesh(c.mesh)
        pinned = np.zeros(len(vertices), dtype=bool)
        pinned[list(c.pins)] = True
        if c.pin_box is not None:
            lo, hi = np.asarray(c.pin_box[0]), np.asarray(c.pin_box[1])
            pinned |= np.all((vertices >= lo) & (vertices <= hi), axis=1)
        material = c.material if isinstance(c.material, str) else Material(**c.material)
        cloths.append(ClothSpec(ClothMesh(c.name, vertices, triangles), os.path.join(staging, f"{c.name}.pc2"),
                                material, pin_weights=pinned.astype(np.float64) if pinned.any() else None,
                                self_collision=c.self_collision, self_contact_distance_m=c.self_contact_distance_m,
                                friction=c.friction))
    tracks = [_collider_track(c, job.frame_start) for c in job.colliders]
    colliders = [ColliderSpec(t.name, t.vertices, t.triangles, contact_distance_m=c.contact_distance_m,
                              friction=c.friction) for t, c in zip(tracks, job.colliders)]
    animated = any(t.at_frame is not None for t in tracks)
    still = [ClothFrame() for _ in cloths]  # pins stay where they start; caches in world metres

    def motion(frame: int) -> SceneFrame:
        return SceneFrame(still, [t.positions(frame) for t in tracks] if animated else ())

    settings = BakeSettings(material=cloths[0].material, frame_rate=job.frame_rate, substeps=job.substeps,
                            quality=job.quality, gravity=job.gravity, threads=threads, air_drag=job.air_drag,
                            self_contact_stiffness=job.self_contact_stiffness)
    bake = SceneBake(cloths, colliders, job.frame_start, job.frame_end, motion, settings)
    return bake, tracks


def _run_mesh_job(job: Job, threads: int, staging: Path, progress) -> JobResult:
    from ..cache import read_pc2
    from ..checkpoint import CheckpointError
    from ..obj_io import write_obj

    bake, tracks = build_scene_bake(job, threads, staging)
    resume = False
    if os.path.exists(bake.checkpoint_path):
        try:
            bake.resume_frame()
            resume = True
        except CheckpointError:  # another scene's, or unreadable: start again
            pass
    if not resume:
        for entry in staging.iterdir():  # an attempt that died before its first checkpoint
            if entry.is_file():
                entry.unlink()
    total = job.frames_total
    result = bake.run(on_frame=lambda p: progress(p.frame, p.frames_done, total), resume=resume)
    outputs = []
    for cloth in bake.cloths:
        rest = os.path.join(staging, f"{cloth.name}.obj")
        write_obj(rest, cloth.mesh.vertices, cloth.mesh.triangles)
        outputs += [cloth.cache_path, rest]
    last = [np.asarray(read_pc2(c.cache_path)[0][-1], dtype=np.float64) for c in bake.cloths]
    colliders_last = [(t.positions(job.frame_end), t.triangles, t.name) for t in tracks]
    first_baked = job.frame_start if result.resumed_from is None else result.resumed_from
    return JobResult(job.name, "done", frames=result.samples, frames_baked=result.frame_end - first_baked,
                     seconds=result.seconds, resumed_from=result.resumed_from,
                     intersections=_intersections(bake.cloths, last, colliders_last),
                     max_strain=max(max_principal_strain(c.mesh.vertices, x, c.mesh.triangles)
                                    for c, x in zip(bake.cloths, last)),
                     outputs=outputs)


def _intersections(cloths, positions, colliders) -> int:
    """Intersecting triangle pairs at the last frame: each cloth with itself, with each collider, and
    every pair of cloths (muslin.intersections, exact)."""
    from ..intersections import count_intersections, intersecting_pairs_between

    total = 0
    for i, (cloth, x) in enumerate(zip(cloths, positions)):
        counts = count_intersections(x, cloth.mesh.triangles, colliders)
        total += counts["self"] + counts["colliders"]
        for other, y in zip(cloths[i + 1:], positions[i + 1:]):
            total += len(intersecting_pairs_between(x, cloth.mesh.triangles, y, other.mesh.triangles))
    return int(total)


def max_principal_strain(rest: np.ndarray, deformed: np.ndarray, triangles: np.ndarray) -> float:
    """Largest principal stretch minus one over the triangles (0: no triangle longer than at rest in
    any direction; 0.1: some triangle stretched by 10 % along its principal direction).

    Per triangle, F = [x1-x0, x2-x0] Dm^-1 with Dm the rest edges in the rest triangle's own 2-D frame;
    the principal stretches are the singular values of F (the square roots of the eigenvalues of
    C = F^T F, the right Cauchy-Green tensor).
    """
    X = np.asarray(rest, np.float64)[triangles]
    x = np.asarray(deformed, np.float64)[triangles]
    e1, e2 = X[:, 1] - X[:, 0], X[:, 2] - X[:, 0]
    u = e1 / np.linalg.norm(e1, axis=1)[:, None]
    n = np.cross(e1, e2)
    v = np.cross(n / np.linalg.norm(n, axis=1)[:, None], u)
    Dm = np.stack([np.stack([np.einsum("ij,ij->i", e1, u), np.einsum("ij,ij->i", e2, u)], axis=1),
                   np.stack([np.einsum("ij,ij->i", e1, v), np.einsum("ij,ij->i", e2, v)], axis=1)], axis=1)
    Ds = np.stack([x[:, 1] - x[:, 0], x[:, 2] - x[:, 0]], axis=2)  # #F x 3 x 2
    F = Ds @ np.linalg.inv(Dm)
    stretch = np.linalg.svd(F, compute_uv=False)[:, 0]
    return float(stretch.max() - 1.0)


# --- .blend jobs ------------------------------------------------------------------------------------

def _run_blend_job(job: Job, staging: Path, progress) -> JobResult:
    if importlib.util.find_spec("bpy") is None:
        raise RuntimeError(f"job '{job.name}' bakes {job.blend} and needs Blender's Python module (bpy), which this "
                           f"worker does not have; {BPY_HINT}")
    _unshadow_bpy()
    from ..blender import cli as blender_cli  # imports bpy
    from ..cache import read_pc2_header

    copy = staging / Path(job.blend).name
    # The add-on's default caches are muslin/<blend>/<scene>/<object>.pc2 beside the file.
    resume = copy.is_file() and any(staging.glob("muslin/**/*.state.npz"))
    if not resume:
        for entry in staging.iterdir():
            shutil.rmtree(entry) if entry.is_dir() else entry.unlink()
        shutil.copy2(job.blend, copy)
    args = argparse.Namespace(blend=str(copy), frames=(job.frame_start, job.frame_end) if job.frame_start is not None else None,
                              objects=list(job.objects) if job.objects else None, resume=resume, no_save=False)
    messages = io.StringIO()
    t0 = time.perf_counter()
    with _BLENDER_LOCK, contextlib.redirect_stdout(messages), contextlib.redirect_stderr(messages):
        status = blender_cli.run(args)
    seconds = time.perf_counter() - t0
    if status != 0:
        raise RuntimeError(f"muslin bake {Path(job.blend).name} failed (exit {status}): "
                           + " ".join(line for line in messages.getvalue().splitlines() if "muslin bake:" in line))
    caches = sorted(staging.glob("muslin/**/*.pc2"))
    if not caches:
        raise RuntimeError(f"{job.blend}: the bake wrote no cache beside the copied file; its Muslin cloths have "
                           "their own Cache Path: clear it (the default //muslin/<blend>/<scene>/<object>.pc2 "
                           "follows the .blend) "
                           "to bake the file in a batch")
    samples = read_pc2_header(caches[0])["num_samples_readable"]
    progress(job.frame_end or samples, samples, samples)
    return JobResult(job.name, "done", frames=samples, frames_baked=samples - 1, seconds=seconds,
                     outputs=[str(copy), *map(str, caches)])


def _unshadow_bpy() -> None:
    """Drop inherited sys.path entries holding Blender's Python-side ``bpy`` package (its
    ``scripts/modules``), which a worker spawned by a process that had imported bpy inherits: found
    first, that package hides the compiled module (``No module named '_bpy'``). Importing the
    module adds those folders back."""
    if "bpy" in sys.modules:
        return
    sys.path[:] = [p for p in sys.path if not os.path.isfile(os.path.join(p or ".", "bpy", "__init__.py"))]


# --- publishing -------------------------------------------------------------------------------------

def _publish(job: Job, staging: Path, result: JobResult) -> None:
    """Swap the finished staging folder in as the job's output folder (see the module docstring)."""
    output = Path(job.output_dir)
    for checkpoint in [*staging.glob("*.state.npz"), *staging.glob("muslin/**/*.state.npz")]:
        checkpoint.unlink()
    result.outputs = [str(output / Path(p).relative_to(staging)) for p in result.outputs]
    summary = staging / RESULT_FILE
    with open(summary, "w", encoding="utf-8") as f:
        json.dump(dataclasses.asdict(result), f, indent=2)
        f.write("\n")
    previous = output.with_name(f".{output.name}.previous")
    shutil.rmtree(previous, ignore_errors=True)
    if output.exists():
        os.replace(output, previous)
    os.replace(staging, output)
    shutil.rmtree(previous, ignore_errors=True)


def result_of(data: Any) -> JobResult:
    return data if isinstance(data, JobResult) else JobResult.from_dict(data)
