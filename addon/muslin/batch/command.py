"""``muslin batch JOBS.toml``: the command line of :func:`muslin.batch.run`.

    muslin batch JOBS.toml [--scheduler ADDRESS] [--workers N] [--threads-per-job T] [--resume]
                           [--only NAME ...]

Checks the whole file first (exit 2 naming each bad job and field, nothing run), then runs the jobs
on a LocalCluster sized from the cores (or on the cluster at ADDRESS) with a progress line of the
frames baked and Dask's dashboard link, and prints a table per job at the end. Exit status: 0 all
jobs finished, 1 a job failed (its error is printed), 2 bad arguments, a bad job file or no Dask,
130 interrupted (finished frames are kept: --resume continues).
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

__all__ = ["add_arguments", "run", "format_table"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("jobs", metavar="JOBS.toml", help="the job file (TOML, or YAML with PyYAML)")
    parser.add_argument("--scheduler", metavar="ADDRESS", default=None,
                        help="run on the Dask cluster whose scheduler is at ADDRESS (e.g. tcp://host:8786) instead "
                             "of a local cluster; inputs and outputs must be on storage every worker sees")
    parser.add_argument("--workers", type=_positive, metavar="N", default=None,
                        help="local cluster: worker processes (default: cores / threads per job, at most one per job)")
    parser.add_argument("--threads-per-job", type=_positive, metavar="T", default=None,
                        help="engine threads of each job (default: 1, or cores / --workers); the caches are the same "
                             "for any T")
    parser.add_argument("--resume", action="store_true",
                        help="skip jobs already finished with the same inputs and continue unfinished ones from "
                             "their last finished frame")
    parser.add_argument("--only", metavar="NAME", nargs="+", default=None, help="run only these jobs")


def run(args: argparse.Namespace) -> int:
    from .jobfile import JobFileError, load_jobs, select
    from .runner import DASK_HINT, local_cluster_size, run as run_batch

    try:
        jobs = select(load_jobs(args.jobs), args.only)
    except JobFileError as exc:
        print(f"muslin batch: {exc}", file=sys.stderr)
        return 2
    except ValueError as exc:  # --only names an unknown job
        print(f"muslin batch: {exc}", file=sys.stderr)
        return 2
    try:
        import distributed
    except ImportError as exc:
        print(f"muslin batch: Dask's distributed scheduler is not installed ({exc}); {DASK_HINT}", file=sys.stderr)
        return 2
    client = None
    if args.scheduler is not None:
        if args.workers is not None:
            print("muslin batch: --workers sizes the local cluster; with --scheduler, start as many workers as you "
                  "want with `dask worker ADDRESS --nthreads 1`", file=sys.stderr)
            return 2
        try:
            client = distributed.Client(args.scheduler, timeout=30)
        except (OSError, TimeoutError) as exc:
            print(f"muslin batch: cannot reach the scheduler at {args.scheduler} ({exc})", file=sys.stderr)
            return 2
    else:
        try:
            local_cluster_size(args.workers, args.threads_per_job, os.cpu_count() or 1, len(jobs))
        except ValueError as exc:
            print(f"muslin batch: {exc}", file=sys.stderr)
            return 2
    display = _Display(jobs)
    try:
        results = run_batch(jobs, client, workers=args.workers, threads_per_job=args.threads_per_job,
                            resume=args.resume, on_start=display.start, on_progress=display.progress,
                            on_result=display.result)
    except KeyboardInterrupt:
        display.finish("interrupted")
        print("muslin batch: interrupted; finished frames are kept (run again with --resume to continue)",
              file=sys.stderr)
        return 130
    finally:
        if client is not None:
            client.close()
    display.finish()
    print(format_table(results), flush=True)
    failed = [r for r in results if not r.ok]
    for r in failed:
        print(f"muslin batch: job '{r.name}' failed: {r.error}", file=sys.stderr)
    return 1 if failed else 0


class _Display:
    """Frames baked over all jobs as one progress bar (stderr), a line per finished job (stdout),
    and a note when a job's worker died and another picked it up."""

    def __init__(self, jobs):
        self._totals = {j.name: j.frames_total or 0 for j in jobs}
        self._done: dict[str, int] = {}
        self._pids: dict[str, int] = {}
        self._bar = None

    def start(self, info: dict) -> None:
        from ..progress import ProgressBar

        where = f"{info['workers']} {'local ' if info['local'] else ''}worker{'s' if info['workers'] != 1 else ''}"
        print(f"muslin batch: {len(info['jobs'])} job{'s' if len(info['jobs']) != 1 else ''} to bake ({len(info['skipped'])} finished earlier), "
              f"{where} x {info['threads_per_job']} engine thread{'s' if info['threads_per_job'] != 1 else ''} per job",
              flush=True)
        if info["dashboard"]:
            print(f"muslin batch: Dask dashboard {info['dashboard']}", flush=True)
        self._bar = ProgressBar(sum(self._totals[n] for n in info["jobs"]), label="frames")

    def progress(self, message: dict) -> None:
        name, pid = message["job"], message["pid"]
        if name in self._pids and self._pids[name] != pid:
            # A retried job's first message is the frame it resumed after (its checkpoint's).
            what = (f"continues on {message['worker']} after frame {message['frame']}" if message["done"] > 1
                    else f"starts again on {message['worker']}")
            self._print(f"muslin batch: job '{name}' {what} (its worker was lost)")
        self._pids[name] = pid
        self._done[name] = message["done"]
        if self._bar is not None:
            self._bar.update(sum(self._done.values()))

    def result(self, result) -> None:
        if result.status == "skipped":
            return
        self._done[result.name] = self._totals.get(result.name, 0) if result.ok else self._done.get(result.name, 0)
        if self._bar is not None:
            self._bar.update(sum(self._done.values()))
        self._print(f"muslin batch: {result.status} {result.name}"
                    + (f" ({result.error.splitlines()[0] if result.error else ''})" if not result.ok else ""))

    def _print(self, text: str) -> None:
        if self._bar is not None and self._bar._interactive:
            sys.stderr.write("\r\033[K")
        print(text, flush=True)

    def finish(self, note: str = "") -> None:
        if self._bar is not None:
            self._bar.finish(note)


def format_table(results: Sequence) -> str:
    """One row per job: status, frames, s/frame, worker, intersections, max strain, outputs."""
    header = ("job", "status", "frames", "s/frame", "worker", "intersections", "max strain", "outputs")
    rows = [header]
    for r in results:
        rows.append((
            r.name, r.status, str(r.frames) if r.frames else "-",
            f"{r.s_per_frame:.3g}" if r.s_per_frame is not None else "-",
            r.worker or "-",
            str(r.intersections) if r.intersections is not None else "-",
            f"{100 * r.max_strain:.2f}%" if r.max_strain is not None else "-",
            " ".join(r.outputs) if r.outputs else "-",
        ))
    widths = [max(len(row[i]) for row in rows) for i in range(len(header) - 1)]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(row[:-1], widths)) + "  " + row[-1] for row in rows]
    return "\n".join(lines)


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value
