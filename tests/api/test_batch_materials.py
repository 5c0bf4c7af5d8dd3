"""Custom materials in a batch job file: orthotropic membranes, strain limits and per-material air
drag, exactly as muslin.Material(...) takes them, and bad values named before anything runs.

The reference for a job's cache is an in-process SceneBake of the same sheet with
``muslin.Material(**fields)`` built here from the same numbers: the caches must be equal byte for
byte, and a job whose material differs only in its drag must give a different cache (the drag
reaches the engine rather than being dropped on the way).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import muslin
from muslin import batch
from muslin.blender_mapping import ClothMesh
from muslin.obj_io import write_obj
from muslin.scene_bake import BakeSettings, ClothFrame, ClothSpec, SceneBake, SceneFrame
from muslin.scenes import grid_sheet

FRAMES = 5
DENIM_LIKE = {"density_kg_m2": 0.324, "thickness_m": 5e-4, "poisson_ratio": 0.03, "bending_stiffness_n_m": 2e-5,
              "damping_s": 1e-3, "warp_stiffness_n_m": 205.0, "weft_stiffness_n_m": 1010.0,
              "shear_stiffness_n_m": 53.0, "strain_limit": 0.1, "drag_normal_n_s_m3": 4.0,
              "drag_tangential_n_s_m3": 0.2}


def toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    return f'"{value}"' if isinstance(value, str) else repr(value)


def toml_table(fields: dict) -> str:
    return "{ " + ", ".join(f"{k} = {toml_value(v)}" for k, v in fields.items()) + " }"


def write_job(folder: Path, name: str, material: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    if not (folder / "sheet.obj").exists():
        write_obj(folder / "sheet.obj", *grid_sheet(0.3, 0.3, 6, 6, origin=(-0.15, -0.15, 0.3), plane="xy"),
                  significant_digits=17)
    path = folder / f"{name}.toml"
    path.write_text(f'output = "out"\n[[job]]\nname = "{name}"\nframes = [1, {FRAMES}]\nsubsteps = 4\n'
                    f'[[job.cloth]]\nname = "sheet"\nmesh = "sheet.obj"\npins = [0]\nmaterial = {material}\n')
    return path


def reference_cache(folder: Path, material: muslin.Material, cache: Path) -> bytes:
    from muslin.obj_io import read_obj

    vertices, triangles = read_obj(folder / "sheet.obj")
    weights = np.zeros(len(vertices))
    weights[0] = 1.0
    cloth = ClothSpec(ClothMesh("sheet", vertices, triangles), str(cache), material, pin_weights=weights)
    still = SceneFrame([ClothFrame()])
    SceneBake([cloth], [], 1, FRAMES, lambda _f: still, BakeSettings(material=material, substeps=4, threads=1)).run()
    return cache.read_bytes()


def test_an_orthotropic_material_with_drag_and_a_strain_limit_reads_as_muslin_material_takes_it(tmp_path):
    (job,) = batch.load_jobs(write_job(tmp_path, "denim_like", toml_table(DENIM_LIKE)))
    read = muslin.Material(**job.cloths[0].material)
    direct = muslin.Material(**DENIM_LIKE, youngs_modulus_pa=205.0 / 5e-4)
    assert read.orthotropic
    for field in (*DENIM_LIKE, "youngs_modulus_pa"):
        assert getattr(read, field) == getattr(direct, field), field
    assert read.plane_stress_n_m == direct.plane_stress_n_m


def test_a_job_with_a_custom_orthotropic_material_bakes_as_muslin_material_does_and_its_drag_matters(tmp_path):
    results = {}
    for name, drag in (("heavy_drag", 4.0), ("light_drag", 0.05)):
        fields = dict(DENIM_LIKE, drag_normal_n_s_m3=drag)
        (job,) = batch.load_jobs(write_job(tmp_path, name, toml_table(fields)))
        result = batch.JobResult(**batch.run_job(job))
        assert result.status == "done", result.error
        cache = (tmp_path / "out" / name / "sheet.pc2").read_bytes()
        expected = reference_cache(tmp_path, muslin.Material(**fields, youngs_modulus_pa=205.0 / 5e-4),
                                   tmp_path / f"ref_{name}.pc2")
        assert cache == expected, name
        results[name] = cache
    assert results["heavy_drag"] != results["light_drag"]


def test_the_former_bending_field_name_still_reads_as_the_same_material(tmp_path):
    fields = {"density_kg_m2": 0.2, "thickness_m": 4e-4, "youngs_modulus_pa": 1e6, "poisson_ratio": 0.3,
              "damping_s": 1e-3}
    (old,) = batch.load_jobs(write_job(tmp_path, "old", toml_table({**fields, "bending_stiffness_nm": 3e-5})))
    (new,) = batch.load_jobs(write_job(tmp_path, "new", toml_table({**fields, "bending_stiffness_n_m": 3e-5})))
    assert old.cloths[0].material == new.cloths[0].material
    assert muslin.Material(**new.cloths[0].material).bending_stiffness_n_m == 3e-5


ISOTROPIC = {"density_kg_m2": 0.2, "thickness_m": 4e-4, "youngs_modulus_pa": 1e6, "poisson_ratio": 0.3,
             "bending_stiffness_n_m": 1e-5, "damping_s": 1e-3}


@pytest.mark.parametrize("change, message", [
    ({"drag_normal": 1.0}, r"cloth\[0\]\.material: unknown fields \['drag_normal'\].*optional: warp_stiffness_n_m"),
    ({"strain_limit": "0.1"}, r"cloth\[0\]\.material\.strain_limit: must be a finite number, got '0\.1'"),
    ({"drag_normal_n_s_m3": True, "drag_tangential_n_s_m3": 0.1},
     r"cloth\[0\]\.material\.drag_normal_n_s_m3: must be a finite number, got True"),
    ({"warp_stiffness_n_m": 200.0, "weft_stiffness_n_m": 900.0},
     r"cloth\[0\]\.material: gives warp_stiffness_n_m, weft_stiffness_n_m but not shear_stiffness_n_m"),
    ({"warp_stiffness_n_m": 200.0, "weft_stiffness_n_m": 900.0, "shear_stiffness_n_m": 0.0},
     r"cloth\[0\]\.material\.shear_stiffness_n_m: must be > 0"),
    ({"drag_normal_n_s_m3": 0.5}, r"cloth\[0\]\.material: gives drag_normal_n_s_m3 but not drag_tangential_n_s_m3"),
    ({"drag_normal_n_s_m3": -0.5, "drag_tangential_n_s_m3": 0.05},
     r"cloth\[0\]\.material\.drag_normal_n_s_m3: must be >= 0"),
    ({"strain_limit": -0.1}, r"cloth\[0\]\.material\.strain_limit: must be >= 0"),
    ({"strain_limit": 50.0}, r"cloth\[0\]\.material: material strain_limit = 50\.0+ is outside \[0, 10\]"),
    ({"drag_normal_n_s_m3": 1e6, "drag_tangential_n_s_m3": 0.05},
     r"cloth\[0\]\.material: material drag_normal_n_s_m3 = 1e\+06 N\*s/m\^3 is outside \[0, 10000\]"),
    ({"warp_stiffness_n_m": 1e12, "weft_stiffness_n_m": 900.0, "shear_stiffness_n_m": 50.0},
     r"cloth\[0\]\.material: material warp_stiffness_n_m = 1e\+12 N/m is outside"),
    ({"thickness_m": 0.0, "youngs_modulus_pa": None, "warp_stiffness_n_m": 200.0, "weft_stiffness_n_m": 900.0,
      "shear_stiffness_n_m": 50.0}, r"cloth\[0\]\.material: material thickness_m = 0 m is outside \(0, 0\.1\]"),
    ({"bending_stiffness_nm": 1e-5}, r"cloth\[0\]\.material: gives both bending_stiffness_nm and bending_stiffness_n_m"),
])
def test_bad_custom_material_values_are_named_before_anything_runs(tmp_path, change, message):
    fields = {k: v for k, v in {**ISOTROPIC, **change}.items() if v is not None}  # None: left out
    path = write_job(tmp_path, "bad", toml_table(fields))
    with pytest.raises(batch.JobFileError, match="job 'bad': " + message):
        batch.load_jobs(path)
    assert not (tmp_path / "out").exists()


def test_an_isotropic_material_still_needs_youngs_modulus_and_an_orthotropic_one_does_not(tmp_path):
    isotropic = {k: v for k, v in ISOTROPIC.items() if k != "youngs_modulus_pa"}
    with pytest.raises(batch.JobFileError, match=r"missing fields \['youngs_modulus_pa'\]"):
        batch.load_jobs(write_job(tmp_path, "iso", toml_table(isotropic)))
    ortho = {**isotropic, "warp_stiffness_n_m": 300.0, "weft_stiffness_n_m": 300.0, "shear_stiffness_n_m": 40.0}
    (job,) = batch.load_jobs(write_job(tmp_path, "ortho", toml_table(ortho)))
    assert muslin.Material(**job.cloths[0].material).orthotropic
