"""Batch bakes on Dask's distributed scheduler: many ordinary scene bakes, on one machine or many.

    jobs = muslin.batch.load_jobs("jobs.toml")       # checked: JobFileError names job and field
    results = muslin.batch.run(jobs, client=None)    # LocalCluster by default; or a distributed.Client
    for r in results: print(r.name, r.status, r.frames, r.s_per_frame, r.outputs)

The job file format is in :mod:`muslin.batch.jobfile`, running a job in :mod:`muslin.batch.job`,
the Dask side in :mod:`muslin.batch.runner`; ``muslin batch JOBS.toml`` is the command line.
Importing this package needs only muslin; running a batch needs ``distributed`` (muslin[batch]).
"""

from .job import JobResult, max_principal_strain, run_job
from .jobfile import ClothInput, ColliderInput, Job, JobFileError, load_jobs, parse_jobs, select
from .runner import local_cluster_size, run

__all__ = ["ClothInput", "ColliderInput", "Job", "JobFileError", "JobResult", "load_jobs", "local_cluster_size",
           "max_principal_strain", "parse_jobs", "run", "run_job", "select"]
