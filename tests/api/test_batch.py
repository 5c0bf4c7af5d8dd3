"""`muslin batch` / muslin.batch.run on a Dask LocalCluster of worker processes.

Every job of a batch is an ordinary scene bake, so the reference for each cache is an independent
in-process SceneBake of the same meshes and settings: the batch's caches must equal it byte for
byte, also when the worker running a job is SIGKILLed mid-job and when an interrupted batch is
resumed. Scenes are tiny (a 6x6 or 7x7 sheet, a few frames) so the whole file runs in seconds.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

distributed = pytest.importorskip("distributed")

from muslin import batch  # noqa: E402
from muslin.blender_mapping import ClothMesh  # noqa: E402
from muslin.cache import read_pc2_header  # noqa: E402
from muslin.cli import main  # noqa: E402
from muslin.obj_io import read_obj, write_obj  # noqa: E402
from muslin.scene_bake import BakeSettings, ClothFrame, ClothSpec, ColliderSpec, SceneBake, SceneFrame  # noqa: E402
from muslin.scenes import grid_sheet, rectangle  # noqa: E402

CLUSTER_TIMEOUT_S = 120  # no batch here takes more than a few seconds; this only keeps CI from hanging
SUBSTEPS = 4


@pytest.fixture(scope="module")
def client():
    """Two spawned worker processes, one job at a time each (as `muslin batch --workers 2`)."""
    client, cluster = batch.runner.start_local_cluster(2, dashboard=False)
    try:
        client.wait_for_workers(2, timeout=CLUSTER_TIMEOUT_S)
        yield client
    finally:
        client.close(timeout=30)
        cluster.close(timeout=30)


def write_meshes(folder: Path) -> None:
    """Two sheets held at one corner above a tilted floor (OBJ files, as a user's job would name)."""
    folder.mkdir(parents=True, exist_ok=True)
    for name, n in (("small", 6), ("large", 7)):
        write_obj(folder / f"sheet_{name}.obj", *grid_sheet(0.3, 0.3, n, n, origin=(-0.15, -0.15, 0.3), plane="xy"),
                  significant_digits=17)
    write_obj(folder / "floor.obj", *rectangle((0.0, 0.0, 0.1), (1.0, 1.0), tilt_deg=20.0, subdivisions=2),
              significant_digits=17)


SWEEP = """
output = "out"
[defaults]
frames = [1, {frames}]
substeps = {substeps}
[[sweep]]
name = "sheet_{{mesh}}_{{fabric}}"
axes = {{ mesh = ["small", "large"], fabric = ["cotton", "silk"] }}
[[sweep.job.cloth]]
name = "sheet"
mesh = "meshes/sheet_{{mesh}}.obj"
material = "{{fabric}}"
pins = [0]
[[sweep.job.collider]]
name = "floor"
mesh = "meshes/floor.obj"
"""


def write_sweep(folder: Path, frames: int = 5, extra: str = "") -> Path:
    write_meshes(folder / "meshes")
    path = folder / "jobs.toml"
    path.write_text(SWEEP.format(frames=frames, substeps=SUBSTEPS) + textwrap.dedent(extra))
    return path


def reference_bake(folder: Path, mesh: str, material: str, frames: int, cache: Path, pins=(0,)) -> bytes:
    """The same scene baked here, in this process, with the frame loop every bake uses."""
    vertices, triangles = read_obj(folder / "meshes" / f"sheet_{mesh}.obj")
    floor_v, floor_t = read_obj(folder / "meshes" / "floor.obj")
    weights = np.zeros(len(vertices))
    weights[list(pins)] = 1.0
    cloth = ClothSpec(ClothMesh("sheet", vertices, triangles), str(cache), material, pin_weights=weights)
    still = SceneFrame([ClothFrame()])
    bake = SceneBake([cloth], [ColliderSpec("floor", floor_v, floor_t)], 1, frames, lambda _f: still,
                     BakeSettings(material=material, substeps=SUBSTEPS, threads=1))
    bake.run()
    return cache.read_bytes()


def test_a_sweep_on_two_worker_processes_equals_in_process_bakes_byte_for_byte(client, tmp_path):
    path = write_sweep(tmp_path)
    jobs = batch.load_jobs(path)
    assert [j.name for j in jobs] == ["sheet_small_cotton", "sheet_small_silk", "sheet_large_cotton",
                                      "sheet_large_silk"]
    results = batch.run(jobs, client, timeout_s=CLUSTER_TIMEOUT_S)
    assert [r.status for r in results] == ["done"] * 4, [r.error for r in results]
    for r in results:
        mesh, fabric = r.name.split("_")[1:]
        out = tmp_path / "out" / r.name
        expected = reference_bake(tmp_path, mesh, fabric, 5, tmp_path / f"ref_{r.name}.pc2")
        assert (out / "sheet.pc2").read_bytes() == expected, r.name
        assert r.frames == 5 and r.frames_baked == 4 and r.worker.startswith("tcp://")
        assert sorted(p.name for p in out.iterdir()) == ["result.json", "sheet.obj", "sheet.pc2"]  # no checkpoint
        assert json.loads((out / "result.json").read_text())["status"] == "done"
        assert r.intersections == 0 and 0 <= r.max_strain < 0.2
    assert not list((tmp_path / "out").glob(".*"))  # no staging folder left
    silk, cotton = results[1], results[0]
    assert silk.max_strain > cotton.max_strain  # silk is far less stiff than cotton (muslin.Material presets)


def test_a_worker_killed_mid_job_is_retried_and_its_cache_equals_an_uninterrupted_bake(client, tmp_path):
    frames = 200
    path = write_sweep(tmp_path, frames=frames)
    (job,) = batch.load_jobs(path)[:1]
    killed = []

    def kill_the_worker(message):
        if not killed and message["done"] >= 5:
            os.kill(message["pid"], signal.SIGKILL)
            killed.append(message)

    (result,) = batch.run([job], client, on_progress=kill_the_worker, timeout_s=CLUSTER_TIMEOUT_S)
    assert killed, "the job finished before its worker could be killed"
    assert result.status == "done", result.error
    assert result.resumed_from is not None and result.resumed_from >= killed[0]["frame"]
    assert result.frames == frames and result.frames_baked == frames - result.resumed_from
    expected = reference_bake(tmp_path, "small", "cotton", frames, tmp_path / "ref.pc2")
    assert (tmp_path / "out" / job.name / "sheet.pc2").read_bytes() == expected


def test_a_bad_job_file_fails_before_any_job_starts_naming_job_and_field(tmp_path, capsys):
    write_meshes(tmp_path / "meshes")
    path = tmp_path / "bad.toml"
    path.write_text(SWEEP.format(frames=5, substeps=SUBSTEPS).replace('"silk"', '"silky"') + textwrap.dedent("""
        [[job]]
        name = "reversed"
        frames = [10, 2]
        [[job.cloth]]
        mesh = "meshes/sheet_small.obj"
        [[job]]
        name = "lost"
        [[job.cloth]]
        mesh = "meshes/no_such.obj"
        """))
    with pytest.raises(batch.JobFileError) as caught:
        batch.load_jobs(path)
    problems = "\n".join(caught.value.problems)
    assert "job 'reversed': frames: [10, 2] is reversed" in problems
    assert "job 'lost': cloth[0].mesh: no mesh file at" in problems and "no_such.obj" in problems
    assert ("job 'sheet_small_silky' (sweep 'sheet_{mesh}_{fabric}' with mesh='small', fabric='silky'): "
            "cloth[0].material: unknown material 'silky'") in problems
    assert len(caught.value.problems) == 4  # silky: small and large; nothing else is wrong

    assert main(["batch", str(path)]) == 2  # the command line: the same report, and nothing started
    err = capsys.readouterr().err
    assert "nothing was run" in err and "job 'lost': cloth[0].mesh" in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("field, value, message", [
    ("pins", "[99]", "cloth[0].pins: index 99 is outside the mesh's vertices 0..35"),
    ("pin_box", "{ min = [5, 5, 5], max = [6, 6, 6] }", "cloth[0].pin_box: holds no vertex"),
    ("material", '{ density_kg_m2 = 0.1 }', "cloth[0].material: missing fields"),
    ("materal", '"cotton"', "cloth[0].materal: unknown field"),
])
def test_bad_cloth_fields_are_named(tmp_path, field, value, message):
    write_meshes(tmp_path / "meshes")
    path = tmp_path / "jobs.toml"
    path.write_text(f'[[job]]\nname = "j"\nframes = [1, 3]\n[[job.cloth]]\nmesh = "meshes/sheet_small.obj"\n'
                    f"{field} = {value}\n")
    with pytest.raises(batch.JobFileError, match="job 'j': " + message.replace("[", r"\[").replace(".", r"\.")):
        batch.load_jobs(path)


def test_a_jobs_cloth_contact_stiffness_reaches_its_bake(tmp_path):
    from muslin.batch.job import build_scene_bake

    write_meshes(tmp_path / "meshes")
    path = tmp_path / "jobs.toml"
    body = '[[job]]\nname = "j"\nframes = [1, 3]\n{}\n[[job.cloth]]\nmesh = "meshes/sheet_small.obj"\n'
    path.write_text(body.format("self_contact_stiffness = 2.5"))
    (job,) = batch.load_jobs(path)
    bake, _ = build_scene_bake(job, 1, tmp_path / "staging")
    assert job.self_contact_stiffness == 2.5 and bake.settings.simulator_kwargs()["self_contact_stiffness"] == 2.5
    path.write_text(body.format(""))  # not given: the engine's default
    assert "self_contact_stiffness" not in build_scene_bake(batch.load_jobs(path)[0], 1, tmp_path / "s")[0] \
        .settings.simulator_kwargs()
    path.write_text(body.format("self_contact_stiffness = -1"))
    with pytest.raises(batch.JobFileError, match="job 'j': self_contact_stiffness: must be a number from 0 to 1e4"):
        batch.load_jobs(path)


def test_resume_after_an_interrupted_batch_skips_finished_jobs_and_resumes_the_unfinished(client, tmp_path):
    frames = 150
    path = write_sweep(tmp_path, frames=frames)
    # A short job first, a long one second, on one worker: the batch is killed (driver and cluster, as
    # a Ctrl-C'd or crashed machine would be) once the first is done and the second part-baked.
    with open(path, "a") as f:  # explicit jobs come before a file's sweeps
        f.write('[[job]]\nname = "short"\nframes = [1, 3]\n[[job.cloth]]\nname = "sheet"\n'
                'mesh = "meshes/sheet_small.obj"\nmaterial = "cotton"\npins = [0]\n')
    short, long_job = "short", "sheet_small_cotton"
    proc = subprocess.Popen([sys.executable, "-m", "muslin", "batch", str(path), "--workers", "1",
                             "--only", short, long_job], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            start_new_session=True)
    staging = tmp_path / "out" / f".{long_job}.partial"

    def part_baked() -> bool:  # at least 10 frames in the staging cache and a checkpoint beside it
        try:
            return read_pc2_header(staging / "sheet.pc2")["num_samples"] >= 10 and (
                staging / "sheet.pc2.state.npz").exists()
        except (OSError, ValueError):
            return False
    try:
        deadline = time.monotonic() + CLUSTER_TIMEOUT_S
        while not ((tmp_path / "out" / short / "result.json").exists() and part_baked()):
            assert proc.poll() is None, proc.stdout.read().decode()[-3000:]
            assert time.monotonic() < deadline, "the first batch never got going"
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    assert not (tmp_path / "out" / long_job).exists()  # half a job is never in its output folder

    started = []
    results = batch.run(path, client, resume=True, only=[short, long_job], on_start=started.append,
                        timeout_s=CLUSTER_TIMEOUT_S)
    assert started[0]["skipped"] == [short] and started[0]["jobs"] == [long_job]
    by_name = {r.name: r for r in results}
    assert by_name[short].status == "skipped"
    resumed = by_name[long_job]
    assert resumed.status == "done", resumed.error
    assert resumed.resumed_from is not None and 9 <= resumed.resumed_from < frames
    expected = reference_bake(tmp_path, "small", "cotton", frames, tmp_path / "ref.pc2")
    assert (tmp_path / "out" / long_job / "sheet.pc2").read_bytes() == expected


def test_muslin_batch_command_prints_the_table(tmp_path, capsys):
    path = write_sweep(tmp_path, frames=3)
    status = main(["batch", str(path), "--workers", "1", "--threads-per-job", "1", "--only", "sheet_small_cotton"])
    out = capsys.readouterr().out
    assert status == 0, out
    header, row = out.strip().splitlines()[-2:]
    assert header.split()[:7] == ["job", "status", "frames", "s/frame", "worker", "intersections", "max"]
    assert row.split()[:3] == ["sheet_small_cotton", "done", "3"]
    assert str(tmp_path / "out" / "sheet_small_cotton" / "sheet.pc2") in row
    # More local workers x threads than cores: refused before anything runs.
    assert main(["batch", str(path), "--workers", str(os.cpu_count()), "--threads-per-job", "2"]) == 2
    assert "more than this machine's" in capsys.readouterr().err


def test_local_cluster_size_keeps_workers_times_threads_within_the_cores():
    assert batch.local_cluster_size(None, None, cores=8, jobs=3) == (3, 1)
    assert batch.local_cluster_size(None, None, cores=8, jobs=20) == (8, 1)
    assert batch.local_cluster_size(2, None, cores=8, jobs=20) == (2, 4)
    assert batch.local_cluster_size(None, 3, cores=8, jobs=20) == (2, 3)
    with pytest.raises(ValueError, match="more than this machine's 8 cores"):
        batch.local_cluster_size(3, 3, cores=8, jobs=20)


def test_max_principal_strain_of_a_uniform_stretch():
    vertices, triangles = grid_sheet(1.0, 1.0, 4, 4, plane="xy")
    stretched = vertices * np.array([1.25, 0.9, 1.0])
    assert batch.max_principal_strain(vertices, vertices, triangles) == pytest.approx(0.0, abs=1e-12)
    assert batch.max_principal_strain(vertices, stretched, triangles) == pytest.approx(0.25, rel=1e-12)
    rotated = vertices @ np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    assert batch.max_principal_strain(vertices, rotated, triangles) == pytest.approx(0.0, abs=1e-12)


def test_muslin_batch_on_a_running_scheduler(client, tmp_path, capsys):
    """--scheduler ADDRESS: the same command on an existing cluster (here the fixture's scheduler)."""
    path = write_sweep(tmp_path, frames=3)
    status = main(["batch", str(path), "--scheduler", client.scheduler.address, "--only", "sheet_large_silk"])
    captured = capsys.readouterr()
    assert status == 0, captured.err
    assert "1 job to bake (0 finished earlier), 2 workers x 1 engine thread per job" in captured.out
    expected = reference_bake(tmp_path, "large", "silk", 3, tmp_path / "ref.pc2")
    assert (tmp_path / "out" / "sheet_large_silk" / "sheet.pc2").read_bytes() == expected
    assert main(["batch", str(path), "--scheduler", client.scheduler.address, "--workers", "2"]) == 2
    assert "--workers sizes the local cluster" in capsys.readouterr().err


def test_a_failed_job_makes_the_command_fail_with_its_error_and_the_others_finish(client, tmp_path, capsys):
    pytest.importorskip("bpy")  # the failing job is a .blend that is not one: it fails on the worker, in bpy
    path = write_sweep(tmp_path, frames=3, extra="""
        [[job]]
        name = "broken"
        blend = "broken.blend"
        """)
    (tmp_path / "broken.blend").write_bytes(b"not a blend file")
    status = main(["batch", str(path), "--scheduler", client.scheduler.address,
                   "--only", "broken", "sheet_small_silk"])
    captured = capsys.readouterr()
    assert status == 1
    assert "job 'broken' failed: " in captured.err and "broken.blend" in captured.err
    assert (tmp_path / "out" / "sheet_small_silk" / "sheet.pc2").is_file() and not (tmp_path / "out" / "broken").exists()
