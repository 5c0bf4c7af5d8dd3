"""`muslin bench blender`: a smoke test at a tiny scale (no timing assertions), and the message
when Blender's Python module is missing."""
import importlib.util
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

import muslin
from muslin.bench import blender as bench_blender
from tests.helpers.commands import run_muslin

RUNS = {"blender_defaults", "blender_quality", "blender_matched", "muslin", "muslin_1_thread"}


def count(value):
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


@pytest.mark.skipif(importlib.util.find_spec("bpy") is None, reason="bpy (Blender as a module) not installed")
def test_bench_blender_tiny_json(tmp_path, monkeypatch):
    monkeypatch.setenv("BLENDER_USER_RESOURCES", str(tmp_path / "blender_user"))
    out = tmp_path / "bench.json"
    result = run_muslin("bench", "blender", "--scale", "0.05", "--frames", "2", "--threads", "2", "--json", str(out))
    assert result.returncode == 0, result.stderr
    assert "self pairs" in result.stdout and "blender_quality" in result.stdout
    data = json.loads(out.read_text())
    assert data["meta"]["blender_version"].startswith("5.0")
    assert set(data["meta"]["blender_configs"]) == set(bench_blender.BLENDER_CONFIGS)
    assert set(data["scenes"]) == {"dress", "ribbon"}
    for name, scene in data["scenes"].items():
        assert scene["frames"] == 2 and scene["cloth_vertices"] > 0 and scene["collider_vertices"] > 0
        assert set(scene["runs"]) == RUNS, name
        for run_name, row in scene["runs"].items():
            assert row["error"] is None, (name, run_name, row["error"])
            assert row["frames"] == 2 and len(row["frame_seconds"]) == 2
            assert row["sec_per_frame"] > 0 and all(s > 0 for s in row["frame_seconds"])
            assert count(row["self_intersections"]) and count(row["collider_intersections"])
            assert row["collider_intersections"] == sum(row["per_collider"].values())
            assert count(row["checker_tested_edge_triangle_pairs"])
            assert math.isfinite(row["max_edge_stretch"])
        assert scene["runs"]["blender_quality"]["settings"]["quality"] == bench_blender.BLENDER_QUALITY["quality"]
        assert scene["runs"]["blender_defaults"]["settings"]["use_self_collision"] is True
        assert scene["runs"]["muslin"]["settings"]["threads"] == 2
        for ratio in scene["time_ratios"].values():
            assert ratio > 0
    assert set(data["scenes"]["ribbon"]["runs"]["muslin"]["per_collider"]) == {"plane_1", "plane_2", "floor"}


def test_bench_blender_without_bpy_says_so(tmp_path):
    fake = tmp_path / "nobpy" / "bpy"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text("raise ImportError('no Blender here (test stand-in)')\n")
    package_root = str(Path(list(muslin.__path__)[0]).parent)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(fake.parent), package_root]))
    result = subprocess.run([sys.executable, "-m", "muslin", "bench", "blender", "--quick"],
                            capture_output=True, text=True, env=env)
    assert result.returncode == 2
    assert "needs Blender as a Python module" in result.stderr and "pip install bpy==5.0.1" in result.stderr
