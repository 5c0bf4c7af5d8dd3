"""`muslin bench blender`: Blender's built-in cloth against Muslin on the paper's two scenes.

    muslin bench blender [--quick] [--json PATH] [--scenes dress ribbon] [--frames F] [--threads N]

This module is the command's bpy-free side: its arguments, the scenes and the Blender settings
compared. The measurement needs Blender as a Python module (`pip install bpy==5.0.1`, Python 3.11
only) and lives in :mod:`muslin.blender.bench`, imported when the command runs; without bpy the
command says so and exits with status 2.
"""

from __future__ import annotations

import argparse
import atexit
import os
import shutil
import sys
import tempfile
from pathlib import Path

from .common import make_logger, positive_int, run_and_report

__all__ = ["add_arguments", "run", "use_temporary_blender_profile", "BLENDER_CONFIGS", "BLENDER_QUALITY", "BLENDER_MATCHED",
           "SCENES", "SCENE_FRAMES", "QUICK_FRAMES"]

SCENES = ("dress", "ribbon")
SCENE_FRAMES = {"dress": 24, "ribbon": 132}  # 1 s and 5.5 s
QUICK_FRAMES = 6
# Chosen by benchmarks/blender_quality_sweep.py (results in docs/benchmarks.md): the only setting
# tried that left no intersecting pairs on either scene.
BLENDER_QUALITY = {"quality": 20, "collision_quality": 8, "distance_min": 0.0025, "self_distance_min": 0.0025}
# Blender ClothSettings / ClothCollisionSettings overrides per configuration (on top of Blender's defaults).
# Blender's cloth at Muslin's physics: the vertex mass of the fabric's areal density (cotton's, spread
# over the cloth's vertices: MATCHED_MASS), and Muslin's contact distances (cloth-collider 5 mm,
# cloth-cloth 3 mm); Blender's default quality and collision passes.  The comparison README quotes.
MATCHED_MASS = "areal_density"
BLENDER_MATCHED = {"use_self_collision": True, "mass": MATCHED_MASS, "distance_min": 0.005, "self_distance_min": 0.003}
BLENDER_CONFIGS = {
    "blender_defaults": {"use_self_collision": True},
    "blender_quality": {"use_self_collision": True, **BLENDER_QUALITY},
    "blender_matched": BLENDER_MATCHED,
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--quick", action="store_true",
                        help=f"{QUICK_FRAMES} frames of each scene instead of the paper's 1 s and 5.5 s")
    parser.add_argument("--json", type=Path, default=None, metavar="PATH", help="also write every number to PATH")
    parser.add_argument("--scenes", nargs="+", choices=SCENES, default=list(SCENES), metavar="SCENE",
                        help="scenes to run: dress, ribbon (default: both)")
    parser.add_argument("--frames", type=positive_int, default=None, metavar="F",
                        help=f"frames per scene (default: 24 for the dress, 132 for the ribbon; {QUICK_FRAMES} with --quick)")
    parser.add_argument("--threads", type=positive_int, default=None, metavar="N",
                        help="Muslin's threads (default: all cores; a 1-thread run is added when N > 1)")
    # Hidden: scales vertex counts so a smoke test runs in seconds. Not the benchmark's numbers below 1.
    parser.add_argument("--scale", type=float, default=1.0, help=argparse.SUPPRESS)


def use_temporary_blender_profile() -> None:
    """Point BLENDER_USER_RESOURCES at a temporary folder (removed at exit) unless it is set or bpy
    is already loaded, so the benchmark never writes into the user's Blender profile. Call it before
    importing :mod:`muslin.blender`."""
    if "bpy" not in sys.modules and not os.environ.get("BLENDER_USER_RESOURCES"):
        folder = tempfile.mkdtemp(prefix="muslin-bench-blender-")
        atexit.register(shutil.rmtree, folder, ignore_errors=True)
        os.environ["BLENDER_USER_RESOURCES"] = folder


def run(args: argparse.Namespace) -> int:
    use_temporary_blender_profile()
    try:
        from ..blender import bench  # imports bpy
    except ImportError as error:
        print("muslin bench blender: needs Blender as a Python module (bpy), which is not importable "
              f"here ({error}). Install it with `pip install bpy==5.0.1` (Python 3.11 only).", file=sys.stderr)
        return 2
    from .. import _engine

    threads = args.threads or _engine.hardware_threads()
    frames = args.frames or (QUICK_FRAMES if args.quick else None)
    log = make_logger("blender")
    return run_and_report("blender", args, format_report=bench.format_report, measure=lambda: bench.measure(
        args.scenes, threads=threads, frames=frames, quick=args.quick, scale=args.scale, log=log))
