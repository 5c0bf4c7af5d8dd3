"""Batch jobs run here, in this process (muslin.batch.run_job, no cluster): animated colliders from a
PC2 or an OBJ sequence, PLY meshes, YAML job files, the shipped example, and .blend jobs (bpy)."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from muslin import batch
from muslin.blender_mapping import ClothMesh
from muslin.cache import PC2Writer, read_pc2
from muslin.obj_io import write_obj
from muslin.scene_bake import BakeSettings, ClothFrame, ClothSpec, ColliderSpec, SceneBake, SceneFrame
from muslin.scenes import grid_sheet, rectangle

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "batch" / "jobs.toml"
FRAMES = 6


def rising_floor(frame: int, vertices: np.ndarray) -> np.ndarray:
    """The floor at the end of ``frame``: lifted 2 cm per frame (float32-exact, as a PC2 stores it)."""
    return (vertices + np.array([0.0, 0.0, 0.02 * (frame - 1)])).astype(np.float32).astype(np.float64)


@pytest.fixture
def scene(tmp_path):
    """A sheet pinned at one corner over a floor that rises each frame, given as a PC2 and as OBJs."""
    sheet_v, sheet_t = grid_sheet(0.3, 0.3, 6, 6, origin=(-0.15, -0.15, 0.2), plane="xy")
    floor_v, floor_t = rectangle((0.0, 0.0, 0.1), (1.0, 1.0), subdivisions=2)
    floor_v = floor_v.astype(np.float32).astype(np.float64)
    write_obj(tmp_path / "sheet.obj", sheet_v, sheet_t, significant_digits=17)
    write_ply(tmp_path / "sheet.ply", sheet_v, sheet_t)
    write_obj(tmp_path / "floor.obj", floor_v, floor_t, significant_digits=17)
    with PC2Writer(tmp_path / "floor.pc2", len(floor_v), start_frame=1) as writer:
        for frame in range(1, FRAMES + 1):
            writer.write_frame(rising_floor(frame, floor_v))
    (tmp_path / "seq").mkdir()
    for frame in range(1, FRAMES + 1):
        write_obj(tmp_path / "seq" / f"floor_{frame:03d}.obj", rising_floor(frame, floor_v), floor_t,
                  significant_digits=17)
    return {"sheet": (sheet_v, sheet_t), "floor": (floor_v, floor_t), "dir": tmp_path}


def write_ply(path: Path, vertices: np.ndarray, triangles: np.ndarray) -> None:
    """A binary little-endian PLY, written here independently of muslin's reader."""
    header = (f"ply\nformat binary_little_endian 1.0\ncomment test\nelement vertex {len(vertices)}\n"
              "property double x\nproperty double y\nproperty double z\n"
              f"element face {len(triangles)}\nproperty list uchar int vertex_indices\nend_header\n")
    faces = np.zeros(len(triangles), dtype=[("n", "u1"), ("v", "<i4", 3)])
    faces["n"], faces["v"] = 3, triangles
    with open(path, "wb") as f:
        f.write(header.encode("ascii"))
        f.write(np.asarray(vertices, "<f8").tobytes())
        f.write(faces.tobytes())


JOBS = """
output = "out"
[defaults]
frames = [1, 6]
substeps = 4
[[job]]
name = "{name}"
[[job.cloth]]
name = "sheet"
mesh = "{mesh}"
pins = [0]
[[job.collider]]
name = "floor"
mesh = "floor.obj"
{motion}
"""


def job_from(folder: Path, name: str, mesh: str = "sheet.obj", motion: str = "") -> batch.Job:
    path = folder / f"{name}.toml"
    path.write_text(JOBS.format(name=name, mesh=mesh, motion=motion))
    (job,) = batch.load_jobs(path)
    return job


def reference(scene, cache: Path) -> bytes:
    """The same bake in this process: the floor at the end of frame f is rising_floor(f)."""
    (sheet_v, sheet_t), (floor_v, floor_t) = scene["sheet"], scene["floor"]
    weights = np.zeros(len(sheet_v))
    weights[0] = 1.0
    cloth = ClothSpec(ClothMesh("sheet", sheet_v, sheet_t), str(cache), pin_weights=weights)
    bake = SceneBake([cloth], [ColliderSpec("floor", rising_floor(1, floor_v), floor_t)], 1, FRAMES,
                     lambda f: SceneFrame([ClothFrame()], [rising_floor(f, floor_v)]),
                     BakeSettings(substeps=4, threads=1))
    bake.run()
    return cache.read_bytes()


@pytest.mark.parametrize("motion", ['motion = "floor.pc2"', 'sequence = "seq/floor_{frame:03d}.obj"'])
def test_an_animated_collider_from_a_pc2_or_an_obj_sequence_bakes_as_scene_bake_does(scene, motion):
    folder = scene["dir"]
    job = job_from(folder, "rising", motion=motion)
    result = batch.JobResult(**batch.run_job(job, threads=2))
    assert result.status == "done", result.error
    expected = reference(scene, folder / "ref.pc2")
    assert (folder / "out" / "rising" / "sheet.pc2").read_bytes() == expected
    frames, _ = read_pc2(folder / "out" / "rising" / "sheet.pc2")
    assert frames[-1][:, 2].min() > 0.1 + 0.02 * (FRAMES - 1)  # carried up by the floor, above it


def test_a_ply_mesh_bakes_like_the_same_obj(scene):
    folder = scene["dir"]
    results = [batch.JobResult(**batch.run_job(job_from(folder, name, mesh=mesh)))
               for name, mesh in (("obj", "sheet.obj"), ("ply", "sheet.ply"))]
    assert [r.status for r in results] == ["done", "done"], [r.error for r in results]
    assert (folder / "out" / "obj" / "sheet.pc2").read_bytes() == (folder / "out" / "ply" / "sheet.pc2").read_bytes()


def test_a_motion_that_does_not_cover_the_frames_is_refused(scene):
    path = scene["dir"] / "short.toml"
    path.write_text(JOBS.format(name="short", mesh="sheet.obj", motion='motion = "floor.pc2"').replace(
        "frames = [1, 6]", "frames = [1, 9]"))
    with pytest.raises(batch.JobFileError, match=r"job 'short': collider\[0\]\.motion: .* covers frames 1-6 but the "
                                                 r"job bakes frames 1-9"):
        batch.load_jobs(path)


def test_a_job_that_fails_reports_its_error_and_publishes_nothing(scene):
    folder = scene["dir"]
    job = job_from(folder, "doomed")
    (folder / "sheet.obj").unlink()  # gone between the check and the run (storage a worker cannot see)
    result = batch.JobResult(**batch.run_job(job))
    assert result.status == "failed" and "sheet.obj" in result.error
    assert not Path(job.output_dir).exists()


def test_yaml_job_files_read_as_the_same_jobs(tmp_path):
    yaml = pytest.importorskip("yaml")
    tomllib = pytest.importorskip("tomllib")  # Python 3.11+

    document = tomllib.loads(EXAMPLE.read_text())
    (tmp_path / "jobs.yaml").write_text(yaml.safe_dump(document, sort_keys=False))
    (tmp_path / "jobs.toml").write_text(EXAMPLE.read_text())
    from_yaml, from_toml = batch.load_jobs(tmp_path / "jobs.yaml"), batch.load_jobs(tmp_path / "jobs.toml")
    assert [j.name for j in from_yaml] == [j.name for j in from_toml]
    assert [j.digest for j in from_yaml] == [j.digest for j in from_toml]


def test_the_example_job_file_is_valid_and_its_jobs_bake(tmp_path):
    jobs = batch.load_jobs(EXAMPLE)
    assert sorted(j.name for j in jobs) == ["heavy_sheet", "sheet_0.5_cotton", "sheet_0.5_silk", "sheet_0.7_cotton",
                                            "sheet_0.7_silk"]
    job = next(j for j in jobs if j.name == "sheet_0.5_silk")
    assert job.cloths[0].material == "silk" and job.cloths[0].mesh["size_m"] == 0.5
    job = dataclasses.replace(job, output_dir=str(tmp_path / job.name), frame_end=4)
    result = batch.JobResult(**batch.run_job(job))
    assert result.status == "done", result.error
    assert result.frames == 4 and result.intersections == 0
    stored = json.loads((tmp_path / job.name / "result.json").read_text())
    assert stored["outputs"] == [str(tmp_path / job.name / "sheet.pc2"), str(tmp_path / job.name / "sheet.obj")]


BLEND_SCRIPT = textwrap.dedent("""
    import argparse, json, shutil, sys
    from pathlib import Path
    import bpy
    from muslin import batch
    from muslin.blender import cli as blender_cli

    folder = Path(sys.argv[1])
    blender_cli.load_addon()
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, 4
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=5, y_subdivisions=5, size=0.4, location=(0, 0, 0.3))
    cloth = bpy.context.active_object
    cloth.name = "Cloth"
    with bpy.context.temp_override(active_object=cloth, object=cloth):
        bpy.ops.muslin.enable()
    scene.muslin.substeps, scene.muslin.threads, scene.muslin.quality = 4, 1, "DRAFT"
    bpy.ops.wm.save_as_mainfile(filepath=str(folder / "shot.blend"))

    (folder / "jobs.toml").write_text('[[job]]\\nname = "shot"\\nblend = "shot.blend"\\nframes = [1, 4]\\n')
    (job,) = batch.load_jobs(folder / "jobs.toml")
    result = batch.run_job(job)
    # The reference: `muslin bake` on a copy of the same file.
    (folder / "ref").mkdir()
    shutil.copy(folder / "shot.blend", folder / "ref" / "shot.blend")
    status = blender_cli.run(argparse.Namespace(blend=str(folder / "ref" / "shot.blend"), frames=(1, 4),
                                                objects=None, resume=False, no_save=True))
    print("RESULT", json.dumps({"result": result, "reference_status": status}))
""")


def test_a_blend_job_runs_the_add_on_bake_on_a_copy_of_the_file(tmp_path):
    pytest.importorskip("bpy")
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "user"))
    proc = subprocess.run([sys.executable, "-c", BLEND_SCRIPT, str(tmp_path)], capture_output=True, text=True,
                          timeout=300, env=env)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    line = next(line for line in proc.stdout.splitlines() if line.startswith("RESULT "))
    report = json.loads(line[len("RESULT "):])
    result = batch.JobResult(**report["result"])
    assert result.status == "done", result.error
    assert report["reference_status"] == 0
    out = tmp_path / "out" if (tmp_path / "out").exists() else tmp_path / "batch_out"
    cache = out / "shot" / "muslin" / "shot" / "Scene" / "Cloth.pc2"
    assert result.frames == 4 and str(cache) in result.outputs and str(out / "shot" / "shot.blend") in result.outputs
    assert cache.read_bytes() == (tmp_path / "ref" / "muslin" / "shot" / "Scene" / "Cloth.pc2").read_bytes()
    assert not list(out.glob(".*")) and not list((out / "shot" / "muslin").rglob("*.state.npz"))


def test_a_blend_job_where_bpy_is_missing_fails_with_how_to_install_it(tmp_path, monkeypatch):
    (tmp_path / "shot.blend").write_bytes(b"BLENDER")  # never opened: the worker has no bpy
    (tmp_path / "jobs.toml").write_text('[[job]]\nname = "shot"\nblend = "shot.blend"\n')
    (job,) = batch.load_jobs(tmp_path / "jobs.toml")
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "bpy" else real(name, *a))
    result = batch.JobResult(**batch.run_job(job))
    assert result.status == "failed"
    assert "needs Blender's Python module (bpy)" in result.error and "pip install bpy==5.0.1" in result.error
