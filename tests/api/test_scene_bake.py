"""The bpy-free scene bake (muslin.scene_bake): many cloths and colliders, pins with strength,
checkpoints, cancel and resume. Tested against direct Simulator runs, without Blender."""

from __future__ import annotations

import os

import numpy as np
import pytest

import muslin
from muslin import scene_bake as sb
from muslin.blender_mapping import ClothMesh, apply_matrix
from muslin.cache import read_pc2
from muslin.checkpoint import CheckpointError
from muslin.scene_bake import BakeSettings
from muslin.scenes import grid_sheet
from tests.helpers.simhelpers import flat_grid, transform

SETTINGS = BakeSettings(substeps=4, threads=1, quality="DRAFT")


def sheet(name="sheet", z=0.3, n=7, size=0.3):
    v, f = grid_sheet(size, size, n, n, origin=(-size / 2, -size / 2, z), plane="xy")
    return ClothMesh(name=name, vertices=np.asarray(v, float), triangles=np.asarray(f, np.int64))


def box_collider():
    v, f = grid_sheet(0.6, 0.6, 3, 3, origin=(-0.3, -0.3, 0.2), plane="xy")
    return sb.ColliderSpec("floor", np.asarray(v, float), np.asarray(f, np.int64), contact_distance_m=0.005, friction=0.3)


def corner_weights(mesh):
    w = np.zeros(mesh.num_vertices)
    w[[0, 6]] = 1.0  # two corners of the first row
    return w


def make_bake(tmp_path, frame_end=8, strength=lambda f: 1.0, cloth_names=("a",), self_collision=True, soft_pins=True):
    cloths = [sb.ClothSpec(sheet(n, z=0.3 + 0.05 * i), str(tmp_path / f"{n}.pc2"), "cotton",
                           pin_weights=corner_weights(sheet(n)), self_collision=self_collision, soft_pins=soft_pins)
              for i, n in enumerate(cloth_names)]
    floor = box_collider()

    def motion(frame):
        lift = np.array([0.0, 0.0, 0.002 * (frame - 1)])
        return sb.SceneFrame(
            cloths=[sb.ClothFrame(pin_source=c.mesh.vertices + lift, pin_strength=strength(frame)) for c in cloths],
            colliders=[floor.vertices + lift])

    return sb.SceneBake(cloths, [floor], 1, frame_end, motion, SETTINGS)


def direct_run(frame_end=8):
    """The same scene through muslin.Simulator directly."""
    mesh, floor = sheet("a"), box_collider()
    cloth = muslin.Cloth(mesh.vertices, mesh.triangles, "cotton", pinned=[0, 6], name="a")
    sim = muslin.Simulator([cloth], colliders=[muslin.Collider(floor.vertices, floor.triangles, 0.005, 0.3)],
                           self_collision=True, self_contact_distance_m=sb.DEFAULT_SELF_CONTACT_DISTANCE_M,
                           **SETTINGS.simulator_kwargs())
    frames = [np.array(sim.positions(0))]
    for frame in range(2, frame_end + 1):
        lift = np.array([0.0, 0.0, 0.002 * (frame - 1)])
        sim.set_collider_positions(0, floor.vertices + lift)
        sim.advance_frame(pin_targets={0: mesh.vertices[[0, 6]] + lift})
        frames.append(np.array(sim.positions(0)))
    return np.array(frames)


def test_scene_bake_equals_a_direct_simulator_run(tmp_path):
    result = make_bake(tmp_path).run()
    assert (result.frame_start, result.frame_end, result.samples, result.cancelled) == (1, 8, 8, False)
    cached, header = read_pc2(tmp_path / "a.pc2")
    assert cached.shape == (8, 49, 3) and header["start_frame"] == 1
    np.testing.assert_array_equal(cached, direct_run().astype(np.float32))
    # the pinned corners rode the lift
    np.testing.assert_allclose(cached[-1, [0, 6], 2], 0.3 + 0.014, atol=1e-6)


def test_cancel_keeps_finished_frames_and_resume_is_bit_identical(tmp_path):
    reference = make_bake(tmp_path / "ref").run()
    assert not reference.cancelled
    expected, _ = read_pc2(tmp_path / "ref" / "a.pc2")

    result = make_bake(tmp_path / "cut").run(on_frame=lambda p: p.frame < 4)
    assert result.cancelled and result.frame_end == 4
    cut, header = read_pc2(tmp_path / "cut" / "a.pc2")
    assert cut.shape[0] == 4 and header["num_samples"] == 4
    np.testing.assert_array_equal(cut, expected[:4])

    # a fresh SceneBake (as after a crash) resumes from the checkpoint, not from the start
    resumed = make_bake(tmp_path / "cut")
    assert resumed.resume_frame() == 4
    result = resumed.run(resume=True)
    assert result.resumed_from == 4 and result.frame_end == 8
    np.testing.assert_array_equal(read_pc2(tmp_path / "cut" / "a.pc2")[0], expected)


def test_resume_discards_samples_written_after_the_last_checkpoint(tmp_path):
    expected = None
    make_bake(tmp_path / "ref").run()
    expected = read_pc2(tmp_path / "ref" / "a.pc2")[0]
    bake = make_bake(tmp_path / "crash")
    bake.run(on_frame=lambda p: p.frame < 5)
    from muslin.cache import PC2Writer  # a crash after writing frame 6 but before its checkpoint
    with PC2Writer.append(tmp_path / "crash" / "a.pc2") as w:
        w.write_frame(np.full((49, 3), 9.0))
    assert read_pc2(tmp_path / "crash" / "a.pc2")[0].shape[0] == 6
    make_bake(tmp_path / "crash").run(resume=True)
    np.testing.assert_array_equal(read_pc2(tmp_path / "crash" / "a.pc2")[0], expected)


def test_resume_without_or_with_a_foreign_checkpoint_is_refused(tmp_path):
    with pytest.raises(CheckpointError, match="no checkpoint"):
        make_bake(tmp_path).run(resume=True)
    make_bake(tmp_path, cloth_names=("a",)).run(on_frame=lambda p: p.frame < 3)
    other = make_bake(tmp_path, cloth_names=("a", "b"))  # same first cache, another scene
    with pytest.raises(CheckpointError, match="another scene"):
        other.run(resume=True)


def test_pin_strength_releases_pins_and_resume_across_the_release_is_bit_identical(tmp_path):
    release = lambda f: 1.0 if f < 5 else 0.2  # noqa: E731  weight 1 x 0.2 < threshold 0.5
    held = make_bake(tmp_path / "held", frame_end=10)
    held.run()
    # (soft pins off: below the threshold a vertex is free; with them, test_scene_bake_maps.py)
    released = make_bake(tmp_path / "rel", frame_end=10, strength=release, soft_pins=False)
    released.run()
    a, b = read_pc2(tmp_path / "held" / "a.pc2")[0], read_pc2(tmp_path / "rel" / "a.pc2")[0]
    np.testing.assert_array_equal(a[:4], b[:4])
    # held corners follow the lift; released ones fall from frame 5 on
    assert b[-1, 0, 2] < a[-1, 0, 2] - 0.005
    assert released.simulator._engine.num_pins(0) == 0

    cut = make_bake(tmp_path / "cut", frame_end=10, strength=release, soft_pins=False)
    cut.run(on_frame=lambda p: p.frame < 4)  # checkpoint just before the release
    make_bake(tmp_path / "cut", frame_end=10, strength=release, soft_pins=False).run(resume=True)
    np.testing.assert_array_equal(read_pc2(tmp_path / "cut" / "a.pc2")[0], b)


def test_two_cloths_share_one_simulator_and_write_output_coordinates(tmp_path):
    cloths = [sb.ClothSpec(sheet("top", z=0.5), str(tmp_path / "top.pc2")),
              sb.ClothSpec(sheet("low", z=0.4), str(tmp_path / "low.pc2"))]
    to_local = np.eye(4)
    to_local[:3, 3] = (1.0, 2.0, 3.0)
    motion = lambda f: sb.SceneFrame([sb.ClothFrame(output_from_world=to_local), sb.ClothFrame()])  # noqa: E731
    bake = sb.SceneBake(cloths, [], 1, 4, motion, SETTINGS)
    bake.run()
    assert bake.simulator.num_cloths == 2
    top, low = read_pc2(tmp_path / "top.pc2")[0], read_pc2(tmp_path / "low.pc2")[0]
    np.testing.assert_allclose(top[0], cloths[0].mesh.vertices + (1.0, 2.0, 3.0), atol=1e-6)
    np.testing.assert_allclose(low[0], cloths[1].mesh.vertices, atol=1e-6)
    t = 3 * SETTINGS.frame_duration  # free fall, both, with the engine's air drag a little under 1/2 g t^2
    drop = cloths[1].mesh.vertices[:, 2].mean() - low[-1, :, 2].mean()
    assert 0.8 * 0.5 * 9.81 * t * t < drop <= 0.5 * 9.81 * t * t + 1e-6


def test_bad_scene_input_names_the_object(tmp_path):
    a = sb.ClothSpec(sheet("a"), str(tmp_path / "x.pc2"))
    b = sb.ClothSpec(sheet("b"), str(tmp_path / "x.pc2"))
    with pytest.raises(sb.BakeInputError, match="'a' and 'b' would bake to the same cache"):
        sb.SceneBake([a, b], [], 1, 3, lambda f: None)
    with pytest.raises(sb.BakeInputError, match="mark at least one mesh"):
        sb.SceneBake([], [], 1, 3, lambda f: None)
    floor = box_collider()
    motion = lambda f: sb.SceneFrame([sb.ClothFrame()], [floor.vertices[:-1]])  # noqa: E731
    with pytest.raises(sb.BakeInputError, match="collider 'floor' has 8 vertices at frame 2"):
        sb.SceneBake([a], [floor], 1, 3, motion, SETTINGS).run()
    assert read_pc2(tmp_path / "x.pc2")[0].shape[0] == 1  # the first frame is kept


def test_drape_settles_a_sheet_on_the_floor():
    cloth = sb.ClothSpec(sheet("a", z=0.22), "")
    floor = box_collider()
    scene = sb.SceneFrame([sb.ClothFrame()], [floor.vertices])
    job = sb.Drape([cloth], [floor], scene, SETTINGS, rest_speed_m_s=0.005, max_frames=200)
    progress = list(job.frames())
    result = job.result()
    assert result.settled and result.max_speed_m_s < 0.005 and result.frames == len(progress) < 200
    assert all(not p.at_rest for p in progress[:-1]) and progress[-1].at_rest  # stopped at the first rest frame
    z = result.positions[0][:, 2]
    assert np.all(z > 0.2) and np.all(z < 0.2 + 0.02)  # resting on the floor, above it
    # the criterion is the fastest vertex's speed, read independently from the state's velocities
    speeds = np.linalg.norm(np.asarray(job._sim.state()["velocities"]), axis=1)
    assert speeds.max() == pytest.approx(result.max_speed_m_s, rel=1e-12)
    before = np.array(job._sim.positions(0))
    job._sim.advance_frame()                            # at rest: one more frame moves it by < ~speed * dt
    assert np.linalg.norm(np.array(job._sim.positions(0)) - before, axis=1).max() < 2 * 0.005 / 24

    two = sb.drape([cloth, sb.ClothSpec(sheet("b", z=0.25), "")], [floor], sb.SceneFrame([sb.ClothFrame()] * 2,
                   [floor.vertices]), SETTINGS, max_frames=5)  # drapes have no caches: no path clash
    assert len(two.positions) == 2 and (two.frames == 5 or two.settled)  # the stack may rest by frame 4

    capped = sb.drape([cloth], [floor], scene, SETTINGS, rest_speed_m_s=1e-12, max_frames=3)
    assert capped.frames == 3 and not capped.settled
    stopped = sb.drape([cloth], [floor], scene, SETTINGS, on_frame=lambda p: p.frame < 2)  # cancelled after 2
    assert stopped.frames == 2 and not stopped.settled
    with pytest.raises(ValueError, match="rest speed must be a positive speed in m/s"):
        sb.Drape([cloth], [floor], scene, SETTINGS, rest_speed_m_s=0.0)


def test_cloth_mass_from_area_and_density():
    spec = sb.ClothSpec(sheet("a", size=0.3), "x.pc2", "cotton")
    assert sb.cloth_mass_kg(spec) == pytest.approx(0.09 * muslin.Material.preset("cotton").density_kg_m2)


def test_cloth_friction_reaches_the_engine(tmp_path):
    # A sheet resting on a sticky (mu = 1) 30-degree incline: held by the collider's friction
    # alone, and sliding when the cloth's own friction is 0 (frictionless contact).
    a = np.radians(30.0)
    R = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    plane_v = np.array([[-2.0, -1.0, 0.0], [2.0, -1.0, 0.0], [2.0, 1.0, 0.0], [-2.0, 1.0, 0.0]]) @ R.T
    plane = sb.ColliderSpec("incline", plane_v, np.array([[0, 1, 2], [0, 2, 3]]), contact_distance_m=0.005, friction=1.0)
    slid = {}
    for friction in (None, 0.0):
        mesh = sheet(z=0.005 - 2e-5, n=5, size=0.1)
        mesh = ClothMesh(name="s", vertices=mesh.vertices @ R.T, triangles=mesh.triangles)
        spec = sb.ClothSpec(mesh, str(tmp_path / f"s{friction}.pc2"), "cotton", friction=friction)
        motion = lambda frame: sb.SceneFrame(cloths=[sb.ClothFrame()], colliders=[plane_v])  # noqa: E731
        sb.SceneBake([spec], [plane], 1, 12, motion, SETTINGS).run()
        cached, _ = read_pc2(spec.cache_path)
        slid[friction] = float((cached[-1].mean(axis=0) - cached[0].mean(axis=0)) @ (R @ [1.0, 0.0, 0.0]))
    assert abs(slid[None]) < 2e-3
    assert slid[0.0] > 0.05  # about g sin(30) t^2 / 2 = 0.1 m after 0.46 s


# --- settings ------------------------------------------------------------------------------------

def test_bake_settings_map_to_simulator_arguments():
    s = sb.BakeSettings(material="silk", frame_rate=25.0, substeps=8, quality="HIGH", threads=3, air_drag=0.0)
    kwargs = s.simulator_kwargs()
    assert kwargs["dt"] == pytest.approx(1.0 / 200.0) and kwargs["substeps"] == 8
    assert kwargs["dt"] * kwargs["substeps"] == pytest.approx(s.frame_duration)
    assert kwargs["quality"] == sb.QUALITY_LEVELS["HIGH"] == "high"
    sim = muslin.Simulator(muslin.Cloth(*grid_sheet(0.1, 0.1, 3, 3), "cotton"), **{
        k: v for k, v in kwargs.items() if k != "threads"})
    assert sim._engine.params.cg.tolerance == 1e-6 and (sim.dt, sim.substeps) == (pytest.approx(1 / 200), 8)
    # Without substeps, the quality level's step: 1/72 s at STANDARD (25 fps: 3), 1/48 s at DRAFT (24 fps: 2).
    assert sb.BakeSettings(frame_rate=25.0).substeps == 3 and sb.BakeSettings(quality="DRAFT").substeps == 2
    assert kwargs["threads"] == 3 and kwargs["air_drag"] == 0.0
    assert sb.BakeSettings(threads=0).simulator_kwargs()["threads"] == (os.cpu_count() or 1)
    assert "air_drag" not in sb.BakeSettings().simulator_kwargs()
    assert "self_contact_stiffness" not in sb.BakeSettings().simulator_kwargs()  # None: the engine's default
    springs = sb.BakeSettings(self_contact_stiffness=2.5).simulator_kwargs()
    sim = muslin.Simulator(muslin.Cloth(*grid_sheet(0.1, 0.1, 3, 3), "cotton"), **{
        k: v for k, v in springs.items() if k != "threads"})
    assert sim._engine.params.self_collision.penalty_stiffness == 2.5
    for bad in ({"frame_rate": 0}, {"substeps": 0}, {"quality": "ULTRA"}, {"threads": -1}, {"gravity": (0, 0)}):
        with pytest.raises(ValueError):
            sb.BakeSettings(**bad)


# --- one cloth, no colliders (as `muslin demo` bakes) --------------------------------------------

ONE_CLOTH = BakeSettings(material="cotton", frame_rate=24.0, substeps=5, threads=1)


def one_cloth_bake(tmp_path, vertices, tris, frame_start, frame_end, pinned=(), motion=None, settings=ONE_CLOTH,
                   name="sheet"):
    """A checkpoint-free bake of one grid to tmp_path/c.pc2; ``motion`` defaults to a static scene."""
    weights = None
    if len(pinned):
        weights = np.zeros(len(vertices))
        weights[list(pinned)] = 1.0
    spec = sb.ClothSpec(ClothMesh(name, vertices, tris.astype(np.int64)), str(tmp_path / "c.pc2"), "cotton",
                        pin_weights=weights)
    static = sb.SceneFrame([sb.ClothFrame()])
    return sb.SceneBake([spec], [], frame_start, frame_end, motion or (lambda frame: static), settings,
                        checkpoint=False)


def test_one_cloth_bake_equals_a_direct_simulator_run(tmp_path):
    vertices, tris = flat_grid(6, 6, 0.5)
    bake = one_cloth_bake(tmp_path, vertices, tris, 3, 10, pinned=[0, 6])
    result = bake.run()
    assert (result.frame_start, result.frame_end, result.samples, result.cancelled) == (3, 10, 8, False)
    cached, header = read_pc2(tmp_path / "c.pc2")
    assert cached.shape == (8, len(vertices), 3) and header["start_frame"] == 3
    np.testing.assert_array_equal(cached[0], vertices.astype(np.float32))  # first sample: initial positions
    assert not os.path.exists(bake.checkpoint_path)

    sim = muslin.Simulator(muslin.Cloth(vertices, tris, material="cotton", pinned=[0, 6]),
                           **ONE_CLOTH.simulator_kwargs())
    for k in range(1, 8):
        sim.advance_frame()
        np.testing.assert_array_equal(cached[k], sim.positions(0).astype(np.float32))
    np.testing.assert_array_equal(bake.simulator.positions(0), sim.positions(0))
    np.testing.assert_allclose(cached[-1][[0, 6]], vertices[[0, 6]], atol=1e-7)  # pins fixed
    assert cached[-1][:, 2].min() < -0.05                                       # the rest fell


def test_free_fall_follows_half_g_t_squared(tmp_path):
    vertices, tris = flat_grid(3, 3, 0.3)
    s = BakeSettings(material="cotton", frame_rate=24.0, substeps=10, threads=1, air_drag=0.0)
    bake = one_cloth_bake(tmp_path, vertices, tris, 1, 13, settings=s)
    world = []
    bake.run(on_frame=lambda progress: world.append(np.array(bake.simulator.positions(0))))
    assert len(world) == 13
    g, h = 9.81, s.frame_duration / s.substeps
    for k, frame in enumerate(world):
        t = k * s.frame_duration
        dz = frame[:, 2] - vertices[:, 2]
        np.testing.assert_allclose(dz, dz.mean(), atol=1e-9)              # rigid drop: no strain
        # A first-order integrator is within h*g*t of the exact fall.
        assert abs(dz.mean() + 0.5 * g * t * t) <= h * g * t + 1e-12
    np.testing.assert_allclose(world[-1][:, :2], vertices[:, :2], atol=1e-9)


def test_pins_follow_their_targets_progress_counts_frames_and_caches_store_output_coordinates(tmp_path):
    vertices, tris = flat_grid(4, 4, 0.4)
    out_matrix = np.linalg.inv(transform())
    velocity = np.array([0.3, 0.0, 0.1])     # m/s, pins carried along
    seen = []

    def motion(frame):
        seen.append(frame)
        shift = (frame - 1) / 24.0 * velocity
        return sb.SceneFrame([sb.ClothFrame(pin_source=vertices + shift, output_from_world=out_matrix)])

    bake = one_cloth_bake(tmp_path, vertices, tris, 1, 6, pinned=[0, 4], motion=motion)
    world, progress = [], []

    def on_frame(p):
        world.append(np.array(bake.simulator.positions(0)))
        progress.append((p.frame, p.frames_done, p.frames_total))

    bake.run(on_frame=on_frame)
    assert seen == [1, 2, 3, 4, 5, 6]                                   # once per frame, in order
    assert progress == [(f, f, 6) for f in range(1, 7)]
    written = read_pc2(tmp_path / "c.pc2")[0]
    assert len(written) == len(world) == 6
    for k, (cached, positions) in enumerate(zip(written, world)):
        np.testing.assert_array_equal(cached, apply_matrix(out_matrix, positions).astype(np.float32))
        np.testing.assert_allclose(positions[[0, 4]], vertices[[0, 4]] + k / 24.0 * velocity, atol=1e-9)


def test_bad_frame_ranges_and_pin_source_shapes_are_refused(tmp_path):
    vertices, tris = flat_grid(2, 2)
    with pytest.raises(sb.BakeInputError, match="frame range 5..4 is empty"):
        one_cloth_bake(tmp_path, vertices, tris, 5, 4, pinned=[0])
    bad = lambda frame: sb.SceneFrame([sb.ClothFrame(pin_source=np.zeros((2, 3)))])  # noqa: E731
    with pytest.raises(sb.BakeInputError, match="'s' has 2 vertices at frame 2 but 9 at the first frame"):
        one_cloth_bake(tmp_path, vertices, tris, 1, 3, pinned=[0], motion=bad, name="s").run()


def test_one_cloth_bake_into_a_pc2_file_from_frame_7(tmp_path):
    vertices, tris = flat_grid(3, 3)
    bake = one_cloth_bake(tmp_path, vertices, tris, 7, 11, pinned=[0, 3])
    world = []
    bake.run(on_frame=lambda p: world.append(np.array(bake.simulator.positions(0))))
    frames, header = read_pc2(tmp_path / "c.pc2")
    assert frames.shape == (5, len(vertices), 3) and header["start_frame"] == 7
    np.testing.assert_array_equal(frames, np.array(world).astype(np.float32))   # float32 storage
