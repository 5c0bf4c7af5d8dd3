"""Soft pins and material maps through a scene bake (bpy-free): the pin set and weights follow
the pin strength frame by frame, a resume across a change of soft weights is bit-identical, and
the maps reach the engine."""
import numpy as np
import pytest

from muslin import scene_bake as sb
from muslin import blender_mapping as bm
from muslin.cache import read_pc2
from tests.api.test_scene_bake import SETTINGS, box_collider, corner_weights, sheet


def test_pin_set_splits_exact_and_soft_pins_at_the_threshold():
    weights = np.array([0.0, 0.2, 0.5, 1.0, 0.49])
    idx, w = bm.pin_set(weights, 0.5)
    np.testing.assert_array_equal(idx, [1, 2, 3, 4])
    np.testing.assert_allclose(w, [0.2, 1.0, 1.0, 0.49])
    idx, w = bm.pin_set(weights, 0.5, strength=0.5)        # e = 0.1, 0.25, 0.5, 0.245
    np.testing.assert_array_equal(idx, [1, 2, 3, 4])
    np.testing.assert_allclose(w, [0.1, 0.25, 1.0, 0.245])
    idx, w = bm.pin_set(weights, 0.5, soft=False)
    np.testing.assert_array_equal(idx, [2, 3])
    np.testing.assert_array_equal(w, [1.0, 1.0])
    with pytest.raises(ValueError, match="threshold"):
        bm.pin_set(weights, 0.0)


def test_map_scale_is_one_plus_weight_times_factor_minus_one():
    np.testing.assert_allclose(bm.map_scale([0.0, 0.5, 1.0], 0.9), [1.0, 0.95, 0.9])
    np.testing.assert_allclose(bm.map_scale([0.0, 0.25, 1.0], 5.0), [1.0, 2.0, 5.0])
    with pytest.raises(ValueError, match="finite"):
        bm.map_scale([1.0], float("nan"))


def soft_bake(tmp_path, strength, frame_end=10, **spec):
    cloth = sb.ClothSpec(sheet("a"), str(tmp_path / "a.pc2"), "cotton", pin_weights=corner_weights(sheet("a")),
                         self_collision=False, pin_stiffness_n_m=50.0, **spec)
    mesh = cloth.mesh
    floor = box_collider()

    def motion(frame):
        return sb.SceneFrame(cloths=[sb.ClothFrame(pin_source=mesh.vertices, pin_strength=strength(frame))],
                             colliders=[floor.vertices])

    return sb.SceneBake([cloth], [floor], 1, frame_end, motion, SETTINGS)


def test_a_pin_strength_below_the_threshold_holds_with_springs_and_resumes_bit_identically(tmp_path):
    fade = lambda f: 1.0 if f < 4 else 0.4 if f < 7 else 0.2  # noqa: E731  exact, then two soft weights
    bake = soft_bake(tmp_path / "full", fade)
    bake.run()
    full = read_pc2(tmp_path / "full" / "a.pc2")[0]
    assert bake.simulator._engine.num_pins(0) == 2
    np.testing.assert_allclose(bake.simulator._engine.pin_weights(0), [0.2, 0.2])
    corners = full[:, [0, 6], 2]
    np.testing.assert_array_equal(corners[:3], np.full((3, 2), corners[0, 0]))   # exact while strength 1
    assert (corners[0] - corners[-1]).min() > 1e-4                                 # soft: they sag
    free = soft_bake(tmp_path / "free", fade, soft_pins=False)
    free.run()
    fell = read_pc2(tmp_path / "free" / "a.pc2")[0][:, [0, 6], 2]
    assert (fell[-1] < corners[-1] - 0.01).all()                                   # free ones fall further

    cut = soft_bake(tmp_path / "cut", fade)
    cut.run(on_frame=lambda p: p.frame < 5)      # a checkpoint between two soft weights
    soft_bake(tmp_path / "cut", fade).run(resume=True)
    np.testing.assert_array_equal(read_pc2(tmp_path / "cut" / "a.pc2")[0], full)


def test_maps_reach_the_engine_and_change_the_scene_digest(tmp_path):
    n = sheet("a").num_vertices
    plain = soft_bake(tmp_path / "p", lambda f: 1.0, frame_end=2)
    heavy = soft_bake(tmp_path / "h", lambda f: 1.0, frame_end=2, mass_scale=np.full(n, 2.0))
    plain.run()
    heavy.run()
    np.testing.assert_allclose(heavy.simulator.vertex_masses(), 2.0 * plain.simulator.vertex_masses(), rtol=1e-14)
    assert plain.fingerprint["scene_sha256"] != heavy.fingerprint["scene_sha256"]
