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


def test_wind_velocity_follows_the_field_axis_and_turbulence_is_smooth_and_seeded():
    rotate_x = np.eye(4)
    rotate_x[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]   # local +Z -> world -Y
    points = np.random.default_rng(0).uniform(-1, 1, size=(500, 3))
    wind = bm.wind_velocity(points, [bm.ForceField("WIND", 2.0, rotate_x)])
    np.testing.assert_allclose(wind, np.broadcast_to([0.0, -2.0, 0.0], points.shape), atol=1e-15)
    turbulence = bm.ForceField("TURBULENCE", 3.0, np.eye(4), size=0.5, seed=7)
    a = bm.wind_velocity(points, [turbulence], time_s=0.25)
    np.testing.assert_array_equal(a, bm.wind_velocity(points, [turbulence], time_s=0.25))   # deterministic
    assert not np.allclose(a, bm.wind_velocity(points, [bm.ForceField("TURBULENCE", 3.0, np.eye(4), size=0.5,
                                                                      seed=8)], time_s=0.25))
    rms = np.sqrt((bm.wind_velocity(np.random.default_rng(1).uniform(-20, 20, (20000, 3)), [turbulence]) ** 2)
                  .sum(axis=1).mean())
    assert rms == pytest.approx(3.0, rel=0.1)                 # unit-RMS noise times the strength
    near = bm.wind_velocity(points + 1e-4, [turbulence], time_s=0.25)
    assert np.abs(near - a).max() < 3.0 * 2 * np.pi / 0.5 * 1e-4 * 3 * 3   # smooth: Lipschitz in space
    with pytest.raises(ValueError, match="WIND"):
        bm.wind_velocity(points, [bm.ForceField("VORTEX", 1.0, np.eye(4))])


def test_a_wind_field_in_the_scene_blows_the_cloth_its_way(tmp_path):
    blow = bm.ForceField("WIND", 3.0, np.diag([1.0, 1.0, 1.0, 1.0])[:, [0, 2, 1, 3]].T)  # axis +Y
    assert np.allclose(bm.wind_velocity(np.zeros((1, 3)), [blow]), [[0.0, 3.0, 0.0]])

    def bake(fields, name):
        cloth = sb.ClothSpec(sheet("a"), str(tmp_path / f"{name}.pc2"), "cotton", pin_weights=corner_weights(sheet("a")),
                             self_collision=False)
        motion = lambda f: sb.SceneFrame([sb.ClothFrame(pin_source=cloth.mesh.vertices)], wind_fields=fields,  # noqa: E731
                                         time_s=f / 24)
        sb.SceneBake([cloth], [], 1, 12, motion, SETTINGS).run()
        return read_pc2(tmp_path / f"{name}.pc2")[0]

    still, blown = bake((), "still"), bake((blow,), "blown")
    assert (blown[-1, :, 1] - still[-1, :, 1]).mean() > 0.01
