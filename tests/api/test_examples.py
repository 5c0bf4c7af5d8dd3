"""Every example runs as written and produces a cache whose frames read back.

Examples read MUSLIN_EXAMPLE_QUICK=1 to run a tiny, fast version of their scene (seconds); a plain
run does the full scene.
"""
import os
import subprocess
import sys
from pathlib import Path

import pytest

from muslin.cache import read_pc2
from muslin.obj_io import read_obj

EXAMPLES = sorted((Path(__file__).parents[2] / "examples").glob("[0-9][0-9]_*.py"))


@pytest.mark.parametrize("script", EXAMPLES, ids=lambda p: p.name)
def test_example_runs(script, tmp_path):
    env = dict(os.environ, MUSLIN_EXAMPLE_QUICK="1")
    subprocess.run([sys.executable, str(script), str(tmp_path)], check=True, capture_output=True, timeout=300,
                   env=env)
    caches = list(tmp_path.glob("*.pc2"))
    assert len(caches) == 1
    frames, header = read_pc2(caches[0])
    rest, _ = read_obj(tmp_path / "rest.obj")
    assert frames.shape[1:] == rest.shape and len(frames) > 10
    assert abs(frames[-1] - frames[0]).max() > 0.05  # the cloth moved
