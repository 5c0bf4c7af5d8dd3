"""A sewn garment through the bpy-free scene bake (issue 15): the cache holds the user's vertices
(a welded pair writes one position), a resume from a checkpoint taken after the weld and a pin
release (which rebuilds the simulator from the state) both continue bit for bit."""
from __future__ import annotations

import numpy as np

from muslin import scene_bake as sb
from muslin.blender_mapping import ClothMesh
from muslin.cache import read_pc2
from muslin.scene_bake import BakeSettings
from muslin.scenes import mannequin, skirt_panels

SETTINGS = BakeSettings(substeps=4, threads=1, quality="DRAFT")


def make_bake(path, frame_end=8, strength=lambda f: 1.0):
    panels = skirt_panels(spacing_m=0.05, gap_m=0.06)
    body = mannequin(600)
    weights = np.zeros(len(panels["vertices"]))
    weights[panels["pinned"]] = 1.0
    mesh = ClothMesh("skirt", panels["vertices"], panels["triangles"].astype(np.int64))
    cloth = sb.ClothSpec(mesh, str(path / "skirt.pc2"), "cotton", pin_weights=weights,
                         rest_vertices=panels["rest_vertices"], seams=tuple(panels["seams"]))
    collider = sb.ColliderSpec("body", body["vertices"], body["triangles"].astype(np.int64),
                               contact_distance_m=0.005, friction=0.5)
    sources = mesh.vertices.copy()
    sources[panels["pinned"]] = panels["waistband_targets"]  # pins ride to where the band is once sewn

    def motion(frame):
        return sb.SceneFrame(cloths=[sb.ClothFrame(pin_source=sources, pin_strength=strength(frame))],
                             colliders=[collider.vertices])

    return sb.SceneBake([cloth], [collider], 1, frame_end, motion, SETTINGS), panels


def test_sewn_bake_resumes_after_the_weld_bit_identically(tmp_path):
    bake, panels = make_bake(tmp_path / "ref")
    bake.run()
    expected, _ = read_pc2(tmp_path / "ref" / "skirt.pc2")
    assert expected.shape == (8, len(panels["vertices"]), 3)
    for side_a, side_b in panels["seams"]:
        np.testing.assert_array_equal(expected[-1][side_a], expected[-1][side_b])
    cut, _ = make_bake(tmp_path / "cut")
    cut.run(on_frame=lambda p: p.frame < 5)
    assert cut._sim.welded_mesh(0) is not None  # the checkpoint is taken after the weld
    resumed, _ = make_bake(tmp_path / "cut")
    resumed.run(resume=True)
    np.testing.assert_array_equal(read_pc2(tmp_path / "cut" / "skirt.pc2")[0], expected)


def test_releasing_pins_after_the_weld_keeps_the_garment_sewn(tmp_path):
    bake, panels = make_bake(tmp_path, frame_end=8, strength=lambda f: 1.0 if f < 5 else 0.0)
    bake.run()
    frames, _ = read_pc2(tmp_path / "skirt.pc2")
    for side_a, side_b in panels["seams"]:
        np.testing.assert_array_equal(frames[-1][side_a], frames[-1][side_b])
    assert frames[-1][panels["pinned"], 2].min() < frames[4][panels["pinned"], 2].min() - 0.005  # it dropped
