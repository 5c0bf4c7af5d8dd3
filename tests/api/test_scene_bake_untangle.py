"""Scene bakes and drapes untangle a start that runs through a collider (BakeSettings.untangle,
on by default): every cached frame, the first included, is clean by the exact checker and outside
the body, and the summary says what was untangled; off, the start is baked as it is."""
import dataclasses

import numpy as np

from muslin import scene_bake as sb
from muslin.blender_mapping import ClothMesh
from muslin.cache import read_pc2
from muslin.intersections import count_intersections, winding_numbers
from muslin.scene_bake import BakeSettings
from tests.helpers.tangled_meshes import sheet_in_sphere

SETTINGS = BakeSettings(threads=1, quality="DRAFT")


def _bake(tmp_path, settings, frames=5):
    V, F, SV, SF = sheet_in_sphere(depth_m=0.005)
    mesh = ClothMesh(name="sheet", vertices=np.asarray(V, float), triangles=np.asarray(F, np.int64))
    cloth = sb.ClothSpec(mesh, str(tmp_path / "sheet.pc2"), "cotton")
    sphere = sb.ColliderSpec("sphere", SV, SF, contact_distance_m=0.005, friction=0.3)
    motion = lambda frame: sb.SceneFrame(cloths=[sb.ClothFrame()], colliders=[SV])
    bake = sb.SceneBake([cloth], [sphere], 1, frames, motion, settings)
    bake.run()
    return bake, read_pc2(cloth.cache_path)[0], F, SV, SF


def test_a_bake_started_through_a_collider_is_clean_at_every_frame(tmp_path):
    bake, frames, F, SV, SF = _bake(tmp_path, SETTINGS)
    assert "untangled" in bake.untangle_summary()
    for k, X in enumerate(frames):
        assert count_intersections(X, F, [(SV, SF)])["colliders"] == 0, f"frame {k + 1}"
        assert (winding_numbers(X, SV, SF) < 0.5).all(), f"frame {k + 1}"


def test_untangle_off_bakes_the_start_as_it_is(tmp_path):
    bake, frames, F, SV, SF = _bake(tmp_path, dataclasses.replace(SETTINGS, untangle=False), frames=1)
    assert bake.untangle_summary() is None
    assert count_intersections(frames[0], F, [(SV, SF)])["colliders"] > 0
