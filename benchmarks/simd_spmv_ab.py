"""Old build vs new build, alternately, on the same machine in one run (docs/benchmarks.md, "SIMD
3x3-block kernels").

    python benchmarks/simd_spmv_ab.py OLD_PACKAGE_DIR [--rounds R] [--demo-frames F] [--spmv-args ...]

OLD_PACKAGE_DIR holds a `muslin` package with the old build's `_engine` module. How the scalar
baseline of docs/benchmarks.md was made (main at 0506d24, plus only the timing hook):

    git archive 0506d24 | tar -x -C /tmp/old-src
    for f in cpp/muslin/linalg/kernel_timing.hpp cpp/muslin/linalg/kernel_timing.cpp cpp/bindings/bind_linalg.cpp; do
        git show 9934969:$f > /tmp/old-src/$f; done   # the timing hook and its binding, nothing else
    # in /tmp/old-src/cpp/muslin/linalg/block_kernels.hpp, inside namespace muslin::detail:
    #     inline constexpr const char* kBlockKernels = "scalar (main)";
    cmake -S /tmp/old-src/cpp -B /tmp/old-build -G Ninja -DCMAKE_BUILD_TYPE=Release \
        -DPython_EXECUTABLE=$(which python) -Dpybind11_DIR=$(python -m pybind11 --cmakedir)
    ninja -C /tmp/old-build -j2 _engine
    mkdir /tmp/old && cp -a /tmp/old-src/addon/muslin /tmp/old/ && cp /tmp/old-build/_engine*.so /tmp/old/muslin/
 Each round runs, in alternating order,
`benchmarks/simd_spmv.py` (SpMV and sweep bandwidth as a fraction of the triad measured in the
same process) and `muslin demo` at 1 and 2 threads for both builds, so that load from other
processes hits both alike; it prints every sample and the per-round new/old ratios.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def run(build: str, old_dir: str, argv: list[str]) -> str:
    env = dict(os.environ)
    env.pop("MUSLIN_ENGINE_DIR", None)
    if build == "old":
        env["MUSLIN_ENGINE_DIR"] = old_dir
    out = subprocess.run([sys.executable, *argv], env=env, capture_output=True, text=True, check=True)
    return out.stdout


DEMO_DRIVER = """
import os, sys
if os.environ.get('MUSLIN_ENGINE_DIR'):
    sys.meta_path[:] = [f for f in sys.meta_path if 'editable' not in type(f).__module__.lower()
                        and 'scikit_build' not in type(f).__module__.lower()]
    sys.path.insert(0, os.environ['MUSLIN_ENGINE_DIR'])
import muslin, muslin.cli
sys.exit(muslin.cli.main(sys.argv[1:]))
"""


def demo(build: str, old_dir: str, threads: int, frames: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        text = run(build, old_dir, ["-c", DEMO_DRIVER, "demo", "--frames", str(frames), "--threads", str(threads),
                                    "--out", tmp])
        final = [list(map(float, line.split()[1:4])) for line in open(Path(tmp) / "final.obj") if line.startswith("v ")]
    steps = int(re.search(r"engine time over (\d+) steps", text).group(1))
    total = float(re.search(r"total_seconds ([0-9.]+) s", text).group(1))
    solve = float(re.search(r"^\s+solve\s+([0-9.]+) s", text, re.M).group(1))
    iterations = float(re.search(r"mean CG iterations per step ([0-9.]+)", text).group(1))
    return {"s_per_frame": total / frames, "solve_ms_per_step": 1e3 * solve / steps, "cg_per_step": iterations,
            "final_positions": final}


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("old_dir")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--demo-frames", type=int, default=24)
    ap.add_argument("--skip-spmv", action="store_true")
    ap.add_argument("--skip-demo", action="store_true")
    ap.add_argument("--spmv-args", nargs=argparse.REMAINDER, default=[])
    args = ap.parse_args()
    samples = []
    for r in range(args.rounds):
        order = ["old", "new"] if r % 2 == 0 else ["new", "old"]
        for build in order:
            sample = {"round": r, "build": build, "load": os.getloadavg()[0]}
            if not args.skip_spmv:
                sample["spmv"] = json.loads(run(build, args.old_dir, [str(HERE / "simd_spmv.py"), *args.spmv_args]))
            if not args.skip_demo:
                sample["demo"] = {t: demo(build, args.old_dir, t, args.demo_frames) for t in (1, 2)}
            samples.append(sample)
        if not args.skip_demo:  # same scene, same frames: how far the two builds' results drift apart
            a, b = (np.asarray(s["demo"][t]["final_positions"]) for s in samples[-2:] for t in (2,))
            same_build = [np.array_equal(np.asarray(s["demo"][1]["final_positions"]), np.asarray(s["demo"][2]["final_positions"]))
                          for s in samples[-2:]]
            for s in samples[-2:]:
                for t in (1, 2):
                    s["demo"][t].pop("final_positions")
            print(json.dumps({"round": r, "demo_final_max_abs_difference_old_vs_new_m": float(np.abs(a - b).max()),
                              "demo_1_vs_2_threads_bit_identical": same_build}), flush=True)
        for s in samples[-2:]:
            print(json.dumps(s), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
