"""The `muslin` command line.

    muslin demo [--out DIR] [--threads N] [--frames F] [--resolution R] [--substeps S] [--quality Q]
                [--material NAME]

`demo` bakes the built-in pinned sheet (`muslin.scenes.pinned_sheet`) at 24 frames per second with
the frame loop every bake uses (`muslin.scene_bake.SceneBake`: a static scene, no checkpoint) and
writes, into DIR:

    rest.obj    the rest mesh, in the cache's vertex order
    cloth.pc2   one sample per frame: the rest positions at frame 1, then one per simulated frame
                (load it on rest.obj with Blender's Mesh Cache modifier, format PC2)
    final.obj   the mesh at the last frame

The cache is flushed after every frame, so a run that fails or is interrupted keeps every finished
frame. Exit status: 0 on success, 1 when the simulation fails, 2 for bad arguments, 130 when
interrupted (Ctrl-C).

    muslin bench TARGET ...

Benchmarks, one TARGET each:

    muslin bench solver [--quick] [--json PATH] [--threads N [N ...]]

        per-phase solver times and thread speedups, CG iterations per preconditioner, float32 vs
        float64 and SpMV bandwidth beside a STREAM triad, on the ribbon, a garment-sized sheet and
        a large sheet (see `muslin.bench.solver`). Tables on stdout; every number as JSON with
        --json. Exit status: 0 on success, 2 for bad arguments, 130 when interrupted.

    muslin bench collisions [--quick] [--json PATH] [--threads N [N ...]] [--frames F]

        collision-handling time (coll_handling = refit + traversal + response) and thread speedups
        on the paper's two scenes (dress on a mannequin, ribbon onto inclined planes), the
        traversal split strategies measured on the detection layer, and contacts and the
        work-estimate error over time (see `muslin.bench.collisions`).

    muslin bench blender [--quick] [--json PATH] [--scenes SCENE ...] [--frames F] [--threads N]

        Blender's built-in cloth (defaults and a quality setting, self-collision on) against Muslin
        on the same two scenes: seconds per frame, ratios, and intersecting triangle pairs at the
        last frame from one exact checker (see `muslin.bench.blender`). Needs bpy; exit status 2
        without it.

    muslin bench fidelity [--quick] [--json PATH] [--kinds KIND ...] [--no-cantilever]

        the heavy cantilever (a clamped strip sagging under its own weight) solved statically at
        Gamma = 0.1, 1, 10, 100 on checker, one-way, equilateral and 45-degree-cut meshes at two
        resolutions: H/W against the elastica with the relative error; the Cusick drape per preset
        (DC against its published band, folds, the largest yarn strain against the limit) and the
        orthotropic warp/weft/bias stiffness, set vs measured (see `muslin.bench.fidelity`).

    muslin bake FILE.blend [--frames A:B] [--objects NAME ...] [--scene NAME | --all-scenes]
                [--resume] [--no-save]
    muslin drape FILE.blend [--objects NAME ...] [--scene NAME] [--frame F] [--rest-speed M_S]
                 [--max-frames N] [--no-save]

`bake` runs the Blender add-on's bake through the bpy module, without the UI (see
`muslin.blender.cli`): caches where the file's settings say, the file saved with its Mesh Cache
modifiers. Exit status: 0 baked, 1 the bake failed (the message says how to fix it), 2 bad
arguments or no bpy, 130 interrupted (Ctrl-C) and 143 terminated (SIGTERM, as farm managers send):
finished frames are kept and saved (unless --no-save); --resume continues. `drape` settles the
cloths into the 'Muslin Drape' shape key with a progress bar (see `muslin drape --help`).

    muslin batch JOBS.toml [--scheduler ADDRESS] [--workers N] [--threads-per-job T] [--resume]
                           [--only NAME ...]

`batch` bakes the jobs of a job file on Dask distributed (see `muslin.batch` and README "Batch
bakes"). Exit status: 0 every job finished, 1 a job failed, 2 bad arguments, a bad job file or no
Dask, 130 interrupted.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from . import obj_io, scenes
from .bench import blender as bench_blender, collisions as bench_collisions, fidelity as bench_fidelity, solver as bench_solver
from .progress import ProgressBar

__all__ = ["main", "build_parser"]

FRAMES_PER_SECOND = 24
# sim.stats() phases as (name, nesting depth): "step" holds the others, "solve" holds the CG parts.
STEP_PHASES = (
    ("step", 0),
    ("forces", 1),
    ("assembly", 1),
    ("pc_setup", 1),
    ("solve", 1),
    ("pc_apply", 2),
    ("spmv", 2),
    ("vector_ops", 2),
)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line with `argv` (default sys.argv[1:]); returns the exit status."""
    args = build_parser().parse_args(argv)
    return args.run(args)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="muslin",
        description="Muslin cloth engine: simulate cloth and write Blender-ready caches.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    _add_demo_command(commands)
    _add_bench_command(commands)
    _add_bake_command(commands)
    _add_drape_command(commands)
    _add_batch_command(commands)
    return parser


BPY_HINT = "pip install bpy==5.0.1 (Python 3.11)"


def _add_bake_command(commands) -> None:
    bake = commands.add_parser(
        "bake", help="bake a .blend's Muslin cloths without the UI (needs the bpy module)",
        description=(
            "Runs in any Python that has Blender's module (pip install bpy==5.0.1, Python 3.11). It "
            "registers the add-on shipped in the muslin wheel (package muslin.blender, the same code as "
            "the extension), opens the file, bakes its Muslin cloth objects (or --objects) against its "
            "Muslin colliders over the scene's frame range (or --frames A:B) with a progress bar, writes "
            "the caches where the file's settings say, and saves the file with the Mesh Cache modifiers "
            "(unless --no-save). The frame loop is muslin.scene_bake.SceneBake, as in Blender."
        ),
    )
    bake.add_argument("blend", metavar="FILE.blend", help="the .blend to bake")
    bake.add_argument("--frames", metavar="A:B", type=_frame_range, default=None,
                      help="first and last frame (default: the scene's frame range)")
    bake.add_argument("--objects", metavar="NAME", nargs="+", default=None,
                      help="cloth objects to bake (default: every Muslin cloth in the scene)")
    bake.add_argument("--resume", action="store_true",
                      help="continue an interrupted bake from its last finished frame")
    bake.add_argument("--no-save", action="store_true", help="do not save the .blend after baking")
    where = bake.add_mutually_exclusive_group()
    where.add_argument("--scene", metavar="NAME", default=None,
                       help="the scene to bake (default: the scene the file was saved on)")
    where.add_argument("--all-scenes", action="store_true", help="bake every scene that has Muslin cloth")
    bake.set_defaults(run=_run_bake)


def _add_drape_command(commands) -> None:
    drape = commands.add_parser(
        "drape", help="drape a .blend's Muslin cloths into the 'Muslin Drape' shape key (needs the bpy module)",
        description=(
            "Runs the add-on's Drape through Blender's module (pip install bpy==5.0.1, Python 3.11), with a "
            "progress bar: the Muslin cloths settle on the Muslin colliders at the scene's current frame (or "
            "--frame) until at rest, i.e. no vertex moves faster than --rest-speed, or --max-frames have run; "
            "the result becomes each cloth's 'Muslin Drape' shape key and the file is saved (unless --no-save). "
            "Exit status: 0 draped (a warning when stopped at --max-frames before rest), 1 failed, 2 bad "
            "arguments or no bpy, 130/143 interrupted or terminated (nothing is changed)."
        ),
    )
    drape.add_argument("blend", metavar="FILE.blend", help="the .blend to drape")
    drape.add_argument("--objects", metavar="NAME", nargs="+", default=None,
                       help="cloth objects to drape (default: every Muslin cloth in the scene)")
    drape.add_argument("--scene", metavar="NAME", default=None, help="the scene (default: the one the file was saved on)")
    drape.add_argument("--frame", type=int, default=None, help="the frame to drape at (default: the scene's current)")
    drape.add_argument("--rest-speed", metavar="M_S", type=float, default=None,
                       help="at rest below this vertex speed, m/s (default: muslin.scene_bake.DRAPE_REST_SPEED_M_S, 0.01)")
    drape.add_argument("--max-frames", metavar="N", type=int, default=None, help="stop after N frames (default: 240)")
    drape.add_argument("--no-save", action="store_true", help="do not save the .blend after draping")
    drape.set_defaults(run=_run_drape)


def _run_drape(args: argparse.Namespace) -> int:
    try:
        from .blender import cli as blender_cli  # the Blender side: imports bpy
    except ImportError as exc:
        print(f"muslin drape: Blender's Python module is not installed here ({exc}); {BPY_HINT}", file=sys.stderr)
        return 2
    return blender_cli.run_drape(args)


def _add_batch_command(commands) -> None:
    from .batch import command as batch_command

    batch = commands.add_parser(
        "batch", help="bake many jobs (a TOML job file) on Dask: a local cluster, or --scheduler ADDRESS",
        description=(
            "Checks every job of the file (naming the job and field of each problem, before anything "
            "runs), then bakes each as an ordinary scene bake (checkpointed every frame) on a Dask "
            "LocalCluster sized from the cores, or on the cluster at --scheduler. A worker that dies "
            "has its job retried elsewhere, resuming from the last finished frame; each job's folder "
            "appears only when the job has finished. Prints progress, the dashboard link and a table "
            "per job. Needs muslin[batch] (Dask distributed); .blend jobs need bpy on the workers."
        ),
    )
    batch_command.add_arguments(batch)
    batch.set_defaults(run=batch_command.run)


def _frame_range(text: str) -> tuple[int, int]:
    try:
        a, b = (int(part) for part in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected A:B with whole frame numbers, e.g. 1:100; got {text!r}") from None
    if b < a:
        raise argparse.ArgumentTypeError(f"frame range {text} is empty: the end must be at or after the start")
    return a, b


def _run_bake(args: argparse.Namespace) -> int:
    try:
        from .blender import cli as blender_cli  # the Blender side: imports bpy
    except ImportError as exc:
        print(f"muslin bake: Blender's Python module is not installed here ({exc}); {BPY_HINT}", file=sys.stderr)
        return 2
    return blender_cli.run(args)


def _add_demo_command(commands) -> None:
    demo = commands.add_parser(
        "demo",
        help="simulate a sheet pinned at two corners; write rest.obj, cloth.pc2 and final.obj",
        description=(
            "Simulate a 1 m square sheet that starts flat at 1 m height, pinned at two corners, "
            f"and swings down under gravity ({FRAMES_PER_SECOND} frames per second). Writes "
            "DIR/rest.obj, DIR/cloth.pc2 (one sample per frame, for Blender's Mesh Cache "
            "modifier) and DIR/final.obj."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    demo.add_argument(
        "--out", type=Path, default=Path("muslin_demo"), metavar="DIR", help="output folder"
    )
    demo.add_argument(
        "--threads",
        type=_positive_int,
        default=max(1, os.cpu_count() or 1),
        metavar="N",
        help="worker threads, all cores by default; the cache is identical for any N",
    )
    demo.add_argument(
        "--frames", type=_positive_int, default=48, metavar="F", help="frames to simulate"
    )
    demo.add_argument(
        "--resolution",
        type=_at_least(2),
        default=67,
        metavar="R",
        help="vertices per side of the sheet",
    )
    demo.add_argument(
        "--substeps", type=_positive_int, default=None, metavar="S",
        help="time steps per frame (default: the quality level's, 5 at default)"
    )
    demo.add_argument(
        "--quality", choices=("draft", "default", "high"), default="default",
        help="time step, solver tolerance and collision passes (muslin.quality)"
    )
    demo.add_argument(
        "--material",
        default="cotton",
        metavar="NAME",
        help="material preset (see muslin.material_presets())",
    )
    demo.set_defaults(run=_run_demo)


def _add_bench_command(commands) -> None:
    bench = commands.add_parser(
        "bench",
        help="benchmarks (targets: solver, collisions, blender, fidelity)",
        description="Run one of Muslin's benchmarks; `muslin bench TARGET --help` for its options.",
    )
    targets = bench.add_subparsers(dest="target", metavar="TARGET", required=True)
    _add_bench_solver(targets)
    _add_bench_collisions(targets)
    _add_bench_blender(targets)
    _add_bench_fidelity(targets)


def _add_bench_fidelity(targets) -> None:
    fidelity = targets.add_parser(
        "fidelity",
        help="does the bending stiffness mean what it says: the heavy-cantilever, Cusick and orthotropic tables",
        description=(
            "Solve the heavy cantilever (a 0.10 m x 0.02 m strip clamped horizontally under its own "
            "weight) statically at Gamma = rho g L^3 / B = 0.1, 1, 10, 100 on checker, one-way, "
            "equilateral and 45-degree-cut meshes at 5 and 2.5 mm, and print H/W against the "
            "elastica with the relative error; then the Cusick drape of every preset and two test materials "
            "against the published bands, with the strain during the drape, and each preset's warp / weft / "
            "bias stiffness set vs measured. Table on stdout, JSON with --json."
        ),
    )
    bench_fidelity.add_arguments(fidelity)
    fidelity.set_defaults(run=bench_fidelity.run)


def _add_bench_solver(targets) -> None:
    solver = targets.add_parser(
        "solver",
        help="linear-solver phases, thread scaling, preconditioners, precision, SpMV bandwidth",
        description=(
            "Time the implicit solver's phases for 1..N threads on the ribbon (0.05 m x 2.00 m), "
            "the ~4,500-vertex garment sheet and a large sheet (251,001 vertices); compare "
            "preconditioners (block_jacobi, ssor, global_ssor) and float32 vs float64 matrices; "
            "report SpMV bandwidth beside a STREAM triad measured in the same run. Tables on "
            "stdout, JSON with --json."
        ),
    )
    bench_solver.add_arguments(solver)
    solver.set_defaults(run=bench_solver.run)


def _add_bench_collisions(targets) -> None:
    collisions = targets.add_parser(
        "collisions",
        help="collision handling time and thread scaling on the paper's dress and ribbon scenes",
        description=(
            "Time coll_handling (refit, traversal, response) for 1..N threads on the dress draping "
            "on the mannequin (1 s) and the ribbon falling onto two inclined planes (5.5 s); "
            "compare the traversal split strategies (leftmost, randomized, work_estimate) on the "
            "detection layer and report the work-estimate error over time (paper Fig. 2). "
            "Tables on stdout, JSON with --json."
        ),
    )
    bench_collisions.add_arguments(collisions)
    collisions.set_defaults(run=bench_collisions.run)


def _add_bench_blender(targets) -> None:
    blender = targets.add_parser(
        "blender",
        help="Blender's built-in cloth vs Muslin on the dress and ribbon scenes (needs bpy)",
        description=(
            "Bake the dress on the mannequin (1 s) and the ribbon onto two inclined planes (5.5 s) "
            "with Blender's Cloth modifier (self-collision on; its defaults, and a higher-quality "
            "setting) and with Muslin; report seconds per frame, the ratios, and intersecting "
            "triangle pairs (cloth-cloth and cloth-collider) at the last frame from one exact "
            "checker. Needs Blender as a Python module (pip install bpy==5.0.1, Python 3.11). "
            "Tables on stdout, JSON with --json."
        ),
    )
    bench_blender.add_arguments(blender)
    blender.set_defaults(run=bench_blender.run)


def _run_demo(args: argparse.Namespace) -> int:
    import muslin  # engine names looked up on the package at run time
    from .blender_mapping import ClothMesh
    from .scene_bake import QUALITY_LEVELS, BakeSettings, ClothFrame, ClothSpec, SceneBake, SceneFrame

    presets = muslin.material_presets()
    if args.material not in presets:
        print(
            f"muslin demo: unknown material {args.material!r}; choose one of: {', '.join(presets)}",
            file=sys.stderr,
        )
        return 2

    setup_start = time.perf_counter()
    scene = scenes.pinned_sheet(resolution=args.resolution)
    vertices, triangles = scene["vertices"], scene["triangles"]
    args.out.mkdir(parents=True, exist_ok=True)
    rest_path, cache_path, final_path = (
        args.out / name for name in ("rest.obj", "cloth.pc2", "final.obj")
    )
    pin_weights = np.zeros(len(vertices))
    pin_weights[scene["pinned"]] = 1.0
    cloth = ClothSpec(
        ClothMesh(scene["name"], vertices, triangles),
        str(cache_path),
        material=args.material,
        pin_weights=pin_weights,
    )
    bake_quality = {name: key for key, name in QUALITY_LEVELS.items()}[args.quality]
    settings = BakeSettings(
        frame_rate=FRAMES_PER_SECOND, substeps=args.substeps, quality=bake_quality, threads=args.threads
    )
    # Nothing moves but the cloth: pins stay where they start, and there are no colliders.
    static = SceneFrame(cloths=[ClothFrame()])
    # Sample 1 is the rest state (frame 1), then one sample per simulated frame.
    bake = SceneBake(
        [cloth], [], 1, 1 + args.frames, lambda _frame: static, settings, checkpoint=False
    )
    print(
        f"muslin demo: {len(vertices)} vertices, {len(triangles)} triangles, {args.material}, "
        f"{args.frames} frames x {settings.substeps} substeps ({args.quality} quality) "
        f"(dt {settings.simulator_kwargs()['dt'] * 1e3:.3g} ms), "
        f"{args.threads} thread{'s' if args.threads > 1 else ''}"
    )
    obj_io.write_obj(rest_path, vertices, triangles)

    progress = ProgressBar(args.frames, label="frames")
    samples_written, setup_seconds, bake_start = 0, 0.0, time.perf_counter()
    frames = bake.frames()
    try:
        for done in frames:
            samples_written = done.frames_done
            if done.frame == bake.frame_start:  # the simulator is built and the rest state written
                bake_start = time.perf_counter()
                setup_seconds = bake_start - setup_start
            else:
                progress.advance()
    except (muslin.SimulationError, KeyboardInterrupt) as error:
        failed = isinstance(error, muslin.SimulationError)
        progress.finish("failed" if failed else "interrupted")
        if failed:
            print(f"muslin demo: simulation failed: {error}", file=sys.stderr)
        print(
            f"muslin demo: {cache_path} keeps the {samples_written} samples (frames "
            f"1-{samples_written}) written before the "
            + ("failure; try more --substeps or another --material" if failed else "interrupt"),
            file=sys.stderr,
        )
        return 1 if failed else 130
    finally:
        frames.close()
    progress.finish()
    bake_seconds = time.perf_counter() - bake_start

    sim = bake.simulator
    obj_io.write_obj(final_path, sim.positions(0), triangles)
    print(f"wrote {rest_path}  (rest mesh, {len(vertices)} vertices)")
    print(
        f"wrote {cache_path}  ({samples_written} samples, frames 1-{samples_written}; "
        "Blender: Mesh Cache modifier, PC2)"
    )
    print(f"wrote {final_path}  (mesh at frame {samples_written})")
    _print_timings(sim.stats(), setup_seconds, bake_seconds)
    return 0


def _print_timings(stats: dict, setup_seconds: float, bake_seconds: float) -> None:
    """Print the engine's per-phase running totals (`sim.stats()["total_<phase>"]`) as a tree."""
    steps, step_seconds = stats["total_steps"], stats["total_seconds"]
    print(f"engine time over {steps} steps, by phase (seconds, share of step time):")
    for phase, depth in STEP_PHASES:
        seconds = stats[f"total_{phase}"]
        share = f"{seconds / step_seconds:6.1%}" if step_seconds > 0 else ""
        print(f"  {'  ' * depth + phase:<14} {seconds:9.4f} s {share}")
    per_step_ms = 1e3 * step_seconds / steps if steps else 0.0
    print(
        f"total_seconds {step_seconds:.3f} s ({per_step_ms:.3g} ms/step); "
        f"bake wall time {bake_seconds:.3f} s (with cache writes), setup {setup_seconds:.3f} s"
    )
    mean_iterations = stats["total_cg_iterations"] / steps if steps else 0.0
    print(f"mean CG iterations per step {mean_iterations:.1f}")


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("muslin")
    except PackageNotFoundError:  # running from a source tree
        return getattr(sys.modules[__package__], "__version__", "(version unknown: not installed)")


def _at_least(minimum: int):
    """An argparse `type` accepting integers >= minimum."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {value}")
        return value

    parse.__name__ = f"integer >= {minimum}"
    return parse


_positive_int = _at_least(1)
