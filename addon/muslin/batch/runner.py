"""Running a batch on Dask's distributed scheduler: an embedded LocalCluster, or any cluster's client.

Each job is one Dask task (:func:`muslin.batch.job.run_job`), so Dask does the placing, the
dashboard and the fault tolerance: when the worker running a job dies, the scheduler runs the task
again on another worker (up to ``distributed.scheduler.allowed-failures`` times, 3 by default), and
the job resumes from its checkpoint. Progress comes back as Dask events (one per finished frame).

A worker runs one job at a time (``nthreads=1``, so jobs never share a process) with
``threads_per_job`` engine threads; on the local cluster, workers x threads per job <= cores.
Workers are separate processes started by Dask's nannies, which spawn rather than fork (an OpenMP
runtime does not survive a fork; docs/reliability.md).
"""

from __future__ import annotations

import logging
import os
import queue
import time
import uuid
from collections.abc import Callable, Sequence

from .job import BPY_HINT, PROGRESS_TOPIC, JobResult, clear_staging, finished_result, result_of, run_job
from .jobfile import Job, load_jobs, select

__all__ = ["run", "local_cluster_size", "start_local_cluster", "DASK_HINT"]

DASK_HINT = 'pip install "muslin[batch]" (or: pip install "dask[distributed]")'
POLL_S = 0.05


def local_cluster_size(workers: int | None, threads_per_job: int | None, cores: int, jobs: int) -> tuple[int, int]:
    """(workers, engine threads per job) for a LocalCluster on ``cores`` cores running ``jobs`` jobs.

    Unset values are filled so that workers x threads <= cores: one thread per job and one worker
    per core (at most one per job) by default. Raises ValueError when the two given exceed the cores.
    """
    cores, jobs = max(1, cores), max(1, jobs)
    for value, what in ((workers, "workers"), (threads_per_job, "threads per job")):
        if value is not None and value < 1:
            raise ValueError(f"{what} must be >= 1, got {value}")
    if workers is None and threads_per_job is None:
        threads_per_job = 1
    if threads_per_job is None:
        threads_per_job = max(1, cores // workers)
    if workers is None:
        workers = max(1, min(jobs, cores // threads_per_job))
    if workers * threads_per_job > cores:
        raise ValueError(f"{workers} workers x {threads_per_job} threads per job is more than this machine's {cores} "
                         "cores; lower --workers or --threads-per-job (the results are the same for any thread count)")
    return workers, threads_per_job


def start_local_cluster(workers: int, dashboard: bool = True):
    """A LocalCluster of ``workers`` spawned worker processes, one job at a time each, and its Client."""
    from distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address=":0" if dashboard else None, silence_logs=logging.ERROR)
    return Client(cluster), cluster


def run(jobs: str | os.PathLike | Sequence[Job], client=None, *, workers: int | None = None,
        threads_per_job: int | None = None, resume: bool = False, only: Sequence[str] | None = None,
        on_progress: Callable[[dict], None] | None = None, on_start: Callable[[dict], None] | None = None,
        on_result: Callable[[JobResult], None] | None = None, timeout_s: float | None = None,
        dashboard: bool = True) -> list[JobResult]:
    """Run a batch; returns one :class:`JobResult` per job, in file order.

    jobs            a job file path, or Jobs from :func:`muslin.batch.load_jobs` (checked before
                    anything runs: a JobFileError names each bad job and field)
    client          a ``distributed.Client``; None starts a LocalCluster (closed at the end) of
                    ``workers`` processes with ``threads_per_job`` engine threads each (see
                    :func:`local_cluster_size`)
    resume          skip jobs whose output folder holds a finished bake of the same inputs, and
                    continue unfinished ones from their checkpoints; without it every job bakes
                    from the start
    only            names of the jobs to run (the rest are left alone)
    on_progress     called here with {job, frame, done, total, worker, pid} after each finished frame
    on_start        called once with {client, local, workers, threads_per_job, dashboard, jobs, skipped}
    on_result       called with each JobResult as it arrives
    timeout_s       give up (TimeoutError, running jobs cancelled) after this long

    A job that fails (bad simulation, unreadable input, a worker that died too often) comes back
    with status "failed" and its error; the others still run.
    """
    if isinstance(jobs, (str, os.PathLike)):
        jobs = load_jobs(jobs)
    jobs = select(jobs, only)
    try:
        import distributed  # noqa: F401
    except ImportError as exc:
        raise ImportError(f"muslin.batch needs Dask's distributed scheduler ({exc}); {DASK_HINT}") from exc

    results: dict[str, JobResult] = {}
    to_run: list[Job] = []
    for job in jobs:
        done = finished_result(job) if resume else None
        if done is not None:
            done.status = "skipped"
            results[job.name] = done
        else:
            if not resume:
                clear_staging(job)
            to_run.append(job)

    cluster = None
    if client is None and to_run:
        n_workers, threads = local_cluster_size(workers, threads_per_job, os.cpu_count() or 1, len(to_run))
        client, cluster = start_local_cluster(n_workers, dashboard)
    else:
        threads = threads_per_job or 1
        n_workers = len(client.nthreads()) if client is not None else 0
    try:
        if on_start is not None:
            on_start({"client": client, "local": cluster is not None, "workers": n_workers, "threads_per_job": threads,
                      "dashboard": getattr(client, "dashboard_link", None) if dashboard else None,
                      "jobs": [j.name for j in to_run], "skipped": [n for n in results]})
        for name, result in results.items():
            if on_result is not None:
                on_result(result)
        if to_run:
            _run_on(client, to_run, threads, results, on_progress, on_result, timeout_s)
    finally:
        if cluster is not None:
            client.close()
            cluster.close()
    return [results[j.name] for j in jobs]


def _run_on(client, jobs: list[Job], threads: int, results: dict, on_progress, on_result, timeout_s) -> None:
    events: queue.Queue = queue.Queue()
    client.subscribe_topic(PROGRESS_TOPIC, lambda event: events.put(event[1]))
    batch = uuid.uuid4().hex[:8]
    blender_workers = _workers_with_bpy(client) if any(j.needs_blender for j in jobs) else []
    futures = {}
    for job in jobs:
        placement = {}
        if job.needs_blender:
            if not blender_workers:
                results[job.name] = JobResult(job.name, "failed", digest=job.digest, error=(
                    f"job '{job.name}' bakes {job.blend}, which needs Blender's Python module (bpy), and no worker of "
                    f"this cluster has it; {BPY_HINT}"))
                if on_result is not None:
                    on_result(results[job.name])
                continue
            placement = {"workers": blender_workers, "allow_other_workers": False}
        futures[client.submit(run_job, job, threads, key=f"muslin-batch-{job.name}-{batch}", pure=False,
                              **placement)] = job
    deadline = None if timeout_s is None else time.monotonic() + timeout_s
    try:
        while futures:
            _drain(events, on_progress)
            for future in [f for f in futures if f.done()]:
                job = futures.pop(future)
                result = _collect(future, job)
                results[job.name] = result
                _drain(events, on_progress)
                if on_result is not None:
                    on_result(result)
            if futures and deadline is not None and time.monotonic() > deadline:
                raise TimeoutError(f"the batch did not finish within {timeout_s} s; "
                                   f"unfinished: {', '.join(j.name for j in futures.values())}")
            time.sleep(POLL_S)
    finally:
        for future in futures:
            future.cancel()
        try:
            client.unsubscribe_topic(PROGRESS_TOPIC)
        except Exception:  # the client may already be closing
            pass


def _has_bpy() -> bool:
    import importlib.util

    return importlib.util.find_spec("bpy") is not None


def _workers_with_bpy(client) -> list[str]:
    """Addresses of the workers that can import bpy (where .blend jobs may run)."""
    return sorted(address for address, has in client.run(_has_bpy).items() if has)


def _drain(events: queue.Queue, on_progress) -> None:
    while True:
        try:
            message = events.get_nowait()
        except queue.Empty:
            return
        if on_progress is not None:
            on_progress(message)


def _collect(future, job: Job) -> JobResult:
    try:
        return result_of(future.result())
    except Exception as exc:  # KilledWorker (the worker died too often), CancelledError, lost scheduler
        from distributed import KilledWorker

        if isinstance(exc, KilledWorker):
            why = (f"the workers running it died too often ({exc}); the staging folder keeps its finished frames: "
                   "run again with --resume to continue")
        else:
            why = f"{type(exc).__name__}: {exc}"
        return JobResult(job.name, "failed", error=why, digest=job.digest)
