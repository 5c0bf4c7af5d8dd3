"""Production use of the add-on in real Blender (the bpy module): a rigged body with a sleeve, two
garments on one body, cancel and resume, Drape, exports, `muslin bake`, and bad scene input."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from muslin import blender_mapping as bm  # noqa: E402
from muslin.cache import read_pc2  # noqa: E402
from muslin.intersections import first_crossing, winding_numbers  # noqa: E402

pytestmark = pytest.mark.usefixtures("addon")

ARM_RADIUS = 0.04


def baking():
    return sys.modules["muslin_blender_addon.baking"]


def tube(name, radius, x0, x1, rings, segments=16, caps=False):
    """A mesh tube along +x (quads; vertex (ring, segment) = ring * segments + segment)."""
    verts, faces = [], []
    for r in range(rings):
        x = x0 + (x1 - x0) * r / (rings - 1)
        for s in range(segments):
            a = 2 * math.pi * s / segments
            verts.append((x, radius * math.cos(a), radius * math.sin(a)))
    for r in range(rings - 1):
        for s in range(segments):
            a, b = r * segments + s, r * segments + (s + 1) % segments
            faces.append((a, b, b + segments, a + segments))
    if caps:
        faces.append(tuple(reversed(range(segments))))
        faces.append(tuple(range((rings - 1) * segments, rings * segments)))
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata(verts, [], faces)
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def set_active(obj):
    bpy.context.view_layer.objects.active = obj


def run(op, obj, **kwargs):
    with bpy.context.temp_override(active_object=obj, object=obj):
        return op(**kwargs)


def report_of(op, obj, **kwargs):
    with pytest.raises(RuntimeError) as info:   # bpy.ops turns an ERROR report into RuntimeError
        run(op, obj, **kwargs)
    message = str(info.value)
    assert message.startswith("Error: Muslin:") and "Traceback" not in message, message
    return message


def evaluated_world(obj):
    depsgraph = bpy.context.evaluated_depsgraph_get()
    ev = obj.evaluated_get(depsgraph)
    mesh = ev.to_mesh()
    try:
        n = len(mesh.vertices)
        buf = np.empty(3 * n, dtype=np.float32)
        mesh.vertices.foreach_get("co", buf)
        mesh.calc_loop_triangles()
        tris = np.empty(3 * len(mesh.loop_triangles), dtype=np.int32)
        mesh.loop_triangles.foreach_get("vertices", tris)
        m = np.array(ev.matrix_world)
        return buf.reshape(n, 3).astype(np.float64) @ m[:3, :3].T + m[:3, 3], tris.reshape(-1, 3)
    finally:
        ev.to_mesh_clear()


def configure_scene(frame_end, substeps=6):
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, frame_end
    scene.render.fps, scene.render.fps_base = 24, 1.0
    return scene


def make_cloth(obj, pin_group="", substeps=6):
    assert run(bpy.ops.muslin.enable, obj) == {"FINISHED"}
    obj.muslin.pin_group = pin_group
    solver = bpy.context.scene.muslin
    solver.substeps, solver.threads, solver.quality = substeps, 1, "DRAFT"


def make_collider(obj, thickness=0.005, friction=0.3):
    assert run(bpy.ops.muslin.collider_enable, obj) == {"FINISHED"}
    obj.muslin.collider_contact_distance_m, obj.muslin.collider_friction = thickness, friction


def rigged_arm(frame_end):
    """An armature (upper arm, forearm) bending the elbow 70 degrees over the frames; a skinned arm."""
    armature = bpy.data.armatures.new("Rig")
    rig = bpy.data.objects.new("Rig", armature)
    bpy.context.scene.collection.objects.link(rig)
    set_active(rig)
    bpy.ops.object.mode_set(mode="EDIT")
    upper = armature.edit_bones.new("upper")
    upper.head, upper.tail = (0.0, 0.0, 0.0), (0.3, 0.0, 0.0)
    lower = armature.edit_bones.new("lower")
    lower.head, lower.tail = (0.3, 0.0, 0.0), (0.6, 0.0, 0.0)
    lower.parent, lower.use_connect = upper, True
    bpy.ops.object.mode_set(mode="OBJECT")

    arm = tube("Arm", ARM_RADIUS, -0.05, 0.6, rings=14, caps=True)
    xs = np.array([v.co.x for v in arm.data.vertices])
    w_lower = np.clip((xs - 0.25) / 0.1, 0.0, 1.0)  # a soft elbow
    g_up, g_low = arm.vertex_groups.new(name="upper"), arm.vertex_groups.new(name="lower")
    for i, w in enumerate(w_lower):
        if w < 1:
            g_up.add([i], float(1 - w), "REPLACE")
        if w > 0:
            g_low.add([i], float(w), "REPLACE")
    arm.modifiers.new("Armature", "ARMATURE").object = rig

    pose = rig.pose.bones["lower"]
    pose.rotation_mode = "XYZ"
    pose.rotation_euler = (0.0, 0.0, 0.0)
    pose.keyframe_insert("rotation_euler", frame=1)
    pose.rotation_euler = (0.0, 0.0, math.radians(70.0))
    pose.keyframe_insert("rotation_euler", frame=frame_end)
    return rig, arm


def bone_chain_distance(rig, points):
    """Distance from each point to the rig's bone segments (world)."""
    m = np.array(rig.matrix_world)
    best = np.full(len(points), np.inf)
    for bone in rig.pose.bones:
        a = m[:3, :3] @ np.array(bone.head) + m[:3, 3]
        b = m[:3, :3] @ np.array(bone.tail) + m[:3, 3]
        t = np.clip(((points - a) @ (b - a)) / ((b - a) @ (b - a)), 0, 1)
        best = np.minimum(best, np.linalg.norm(points - (a + t[:, None] * (b - a)), axis=1))
    return best


def test_sleeve_on_an_armature_bent_arm_stays_outside_and_its_pinned_cuff_rides_the_rig():
    frames = 10
    scene = configure_scene(frames)
    rig, arm = rigged_arm(frames)
    sleeve = tube("Sleeve", 0.065, 0.0, 0.5, rings=12)
    # the shoulder ring is pinned; the whole sleeve is skinned to the upper bone, which the rig
    # raises, so the pins must follow the sleeve's own evaluated deformation
    xs = np.array([v.co.x for v in sleeve.data.vertices])
    shoulder = np.flatnonzero(np.isclose(xs, 0.0))
    sleeve.vertex_groups.new(name="pin").add(shoulder.tolist(), 1.0, "REPLACE")
    sleeve.vertex_groups.new(name="upper").add(list(range(len(xs))), 1.0, "REPLACE")
    sleeve.modifiers.new("Armature", "ARMATURE").object = rig
    up = rig.pose.bones["upper"]
    up.rotation_mode = "XYZ"
    up.keyframe_insert("rotation_euler", frame=1)
    up.rotation_euler = (math.radians(15.0), 0.0, 0.0)
    up.keyframe_insert("rotation_euler", frame=frames)
    make_collider(arm, thickness=0.004)
    make_cloth(sleeve, pin_group="pin", substeps=8)

    assert run(bpy.ops.muslin.bake, sleeve) == {"FINISHED"}
    cached, _ = read_pc2(bm.resolve_cache_path(sleeve.muslin.baked_filepath))
    assert cached.shape == (frames, len(xs), 3)
    expected_cuff = []
    for frame in range(1, frames + 1):
        scene.frame_set(frame)
        with bpy.context.temp_override():
            sleeve.modifiers["Muslin Cache"].show_viewport = False
            expected_cuff.append(evaluated_world(sleeve)[0][shoulder])
            sleeve.modifiers["Muslin Cache"].show_viewport = True
        cloth, cloth_tris = evaluated_world(sleeve)
        body, body_tris = evaluated_world(arm)
        inside = winding_numbers(cloth, body, body_tris)
        assert inside.max() < 0.5, f"sleeve vertex {inside.argmax()} is inside the arm at frame {frame}"
        # and clear of the bones (the skin is at ARM_RADIUS from them, less at the inside of the
        # bend, where linear blend skinning pinches it)
        assert bone_chain_distance(rig, cloth).min() > 0.6 * ARM_RADIUS, frame
        np.testing.assert_allclose(cloth[shoulder], expected_cuff[-1], atol=1e-5)
    assert np.ptp(np.array(expected_cuff)[:, :, 2]) > 0.005  # the cuff did move with the rig
    # the forearm bent: the sleeve's far end followed it sideways
    assert cached[-1, -16:, 1].mean() - cached[0, -16:, 1].mean() > 0.02


def sphere_body(radius=0.2):
    bpy.ops.mesh.primitive_uv_sphere_add(segments=16, ring_count=8, radius=radius, location=(0, 0, 0))
    body = bpy.context.active_object
    body.name = "Body"
    return body


def sheet(name, z, size=0.5, subdivisions=8):
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=subdivisions, y_subdivisions=subdivisions, size=size,
                                    location=(0.0, 0.0, z))
    obj = bpy.context.active_object
    obj.name = name
    return obj


def test_two_garments_on_one_body_collide_with_it_and_each_other():
    scene = configure_scene(12)
    body = sphere_body()
    make_collider(body)
    low, high = sheet("Shawl", 0.22), sheet("Cape", 0.24)
    for g in (low, high):
        make_cloth(g)
    assert run(bpy.ops.muslin.bake, low) == {"FINISHED"}
    for g in (low, high):
        assert g.muslin.is_baked and read_pc2(bm.resolve_cache_path(g.muslin.baked_filepath))[0].shape[0] == 12
    scene.frame_set(12)
    b, bt = evaluated_world(body)
    (lv, lt), (hv, ht) = evaluated_world(low), evaluated_world(high)
    assert lv[:, 2].min() < 0.1 and hv[:, 2].min() < 0.1            # both draped down around the body
    # no garment vertex inside the body (cloth-collider contact is per cloth vertex), and the two
    # garments do not pass through each other (cloth-cloth contact catches edges too)
    assert winding_numbers(lv, b, bt).max() < 0.5 and winding_numbers(hv, b, bt).max() < 0.5
    assert first_crossing(lv, lt, hv, ht) is None
    facet = 0.2 * math.cos(math.pi / 16) * math.cos(math.pi / 8)  # nearest point of the UV sphere's faces
    assert np.linalg.norm(lv, axis=1).min() > facet and np.linalg.norm(hv, axis=1).min() > facet


def small_scene(frames=8):
    configure_scene(frames)
    body = sphere_body(0.15)
    make_collider(body)
    cloth = sheet("Cloth", 0.2, size=0.4, subdivisions=6)
    make_cloth(cloth)
    return cloth


def test_cancel_at_frame_k_keeps_k_frames_and_resume_equals_an_uninterrupted_bake(tmp_path):
    cloth = small_scene(8)
    cloth.muslin.cache_path = str(tmp_path / "full.pc2")
    assert run(bpy.ops.muslin.bake, cloth) == {"FINISHED"}
    full, _ = read_pc2(tmp_path / "full.pc2")

    cloth.muslin.cache_path = str(tmp_path / "cut.pc2")
    with bpy.context.temp_override(active_object=cloth, object=cloth):
        job = baking().prepare_bake(bpy.context)
        baking().run_blocking(job, on_frame=lambda p: p.frame < 4)   # what Esc does between frames
    cut, header = read_pc2(tmp_path / "cut.pc2")
    assert cut.shape[0] == 4 and header["num_samples"] == 4
    np.testing.assert_array_equal(cut, full[:4])
    assert cloth.muslin.is_baked and cloth.muslin.baked_frame_end == 4
    assert cloth.modifiers["Muslin Cache"].filepath == str(tmp_path / "cut.pc2")
    assert bpy.context.scene.frame_current == 1

    assert run(bpy.ops.muslin.bake, cloth, resume=True) == {"FINISHED"}
    np.testing.assert_array_equal(read_pc2(tmp_path / "cut.pc2")[0], full)
    assert cloth.muslin.baked_frame_end == 8


def test_resume_without_a_checkpoint_or_with_a_changed_mesh_is_reported(tmp_path):
    cloth = small_scene(4)
    cloth.muslin.cache_path = str(tmp_path / "c.pc2")
    message = report_of(bpy.ops.muslin.bake, cloth, resume=True)
    assert "the cache of 'Cloth' is missing" in message and "bake from the start" in message
    assert run(bpy.ops.muslin.bake, cloth) == {"FINISHED"}
    with bpy.context.temp_override(active_object=cloth, object=cloth):
        bpy.ops.object.mode_set(mode="EDIT")
        bpy.ops.mesh.subdivide()
        bpy.ops.object.mode_set(mode="OBJECT")
    message = report_of(bpy.ops.muslin.bake, cloth, resume=True)
    assert "'Cloth' is from another mesh" in message and "bake from the start" in message
    assert read_pc2(tmp_path / "c.pc2")[0].shape[0] == 4            # nothing written so far is lost


def test_pin_strength_keyframed_to_zero_releases_the_pins():
    configure_scene(10)
    cloth = sheet("Flag", 1.0, size=0.4, subdivisions=4)
    ys = np.array([v.co.y for v in cloth.data.vertices])
    top = np.flatnonzero(np.isclose(ys, ys.max()))
    cloth.vertex_groups.new(name="pin").add(top.tolist(), 1.0, "REPLACE")
    make_cloth(cloth, pin_group="pin")
    s = cloth.muslin
    s.pin_strength = 1.0
    cloth.keyframe_insert('muslin.pin_strength', frame=5)
    s.pin_strength = 0.0
    cloth.keyframe_insert('muslin.pin_strength', frame=6)
    assert run(bpy.ops.muslin.bake, cloth) == {"FINISHED"}
    cached, _ = read_pc2(bm.resolve_cache_path(s.baked_filepath))
    np.testing.assert_allclose(cached[:5, top], np.broadcast_to(cached[0, top], (5, len(top), 3)), atol=1e-6)
    assert cached[-1, top, 2].max() < cached[0, top, 2].min() - 0.01  # released at frame 6: they fell


def test_deleting_the_pin_group_is_a_report_not_a_traceback():
    cloth = small_scene(3)
    group = cloth.vertex_groups.new(name="waist")
    group.add([0, 1], 1.0, "REPLACE")
    cloth.muslin.pin_group = "waist"
    cloth.vertex_groups.remove(group)
    message = report_of(bpy.ops.muslin.bake, cloth)
    assert "'Cloth' has no vertex group 'waist'" in message and "Pin Group" in message
    assert "Muslin Cache" not in cloth.modifiers


def test_unsaved_file_bakes_into_the_temp_folder_and_says_where(capfd, tmp_path):
    cloth = small_scene(2)
    assert run(bpy.ops.muslin.bake, cloth) == {"FINISHED"}
    out = capfd.readouterr().out
    folder = os.path.join(str(tmp_path), "muslin", f"unsaved-{os.getpid()}", "Scene")
    assert f"caches in {folder}" in out and "temporary folder" in out
    assert os.path.isfile(os.path.join(folder, "Cloth.pc2"))


def test_drape_settles_the_cloth_into_a_shape_key():
    configure_scene(1)
    body = sphere_body(0.15)
    make_collider(body)
    cloth = sheet("Cloth", 0.17, size=0.4, subdivisions=6)
    make_cloth(cloth)
    before = np.array([v.co for v in cloth.data.vertices])
    assert run(bpy.ops.muslin.drape, cloth, max_frames=120, rest_speed_m_s=0.05) == {"FINISHED"}
    key = cloth.data.shape_keys.key_blocks["Muslin Drape"]
    assert key.value == 1.0
    draped = np.array([p.co for p in key.data])
    assert draped[:, 2].min() < before[:, 2].min() - 0.05          # the corners hang down
    world, tris = evaluated_world(cloth)
    b, bt = evaluated_world(body)
    assert winding_numbers(world, b, bt).max() < 0.5
    np.testing.assert_array_equal(np.array([v.co for v in cloth.data.vertices]), before)  # Basis kept


def test_a_cloth_started_through_the_body_is_untangled_and_bakes_clean(capfd):
    cloth = small_scene(3)
    body = bpy.data.objects["Body"]
    body.location = (0.0, 0.0, 0.1)                                  # now through the cloth
    world, tris = evaluated_world(cloth)
    b, bt = evaluated_world(body)
    assert first_crossing(world, tris, b, bt) is not None
    assert run(bpy.ops.muslin.bake, cloth) == {"FINISHED"}
    assert "untangled" in capfd.readouterr().out
    frames, _ = read_pc2(bm.resolve_cache_path(cloth.muslin.baked_filepath))
    to_world = np.array(cloth.matrix_world)
    for k, X in enumerate(frames):
        W = X @ to_world[:3, :3].T + to_world[:3, 3]
        assert first_crossing(W, tris, b, bt) is None, f"frame {k}"


def test_bad_collider_input_is_reported():
    cloth = small_scene(3)
    body = bpy.data.objects["Body"]
    body.location = (0.0, 0.0, 0.1)                                  # now through the cloth
    bpy.context.scene.muslin.untangle = False                        # refused rather than untangled
    message = report_of(bpy.ops.muslin.bake, cloth)
    assert "'Cloth' starts intersecting the collider 'Body'" in message and "move" in message
    bpy.context.scene.muslin.untangle = True
    body.location = (0.0, 0.0, 0.0)
    body.scale = (1.0, 0.0, 1.0)
    message = report_of(bpy.ops.muslin.bake, cloth)
    assert "'Body' has zero scale" in message
    body.scale = (1.0, 1.0, 1.0)
    bpy.ops.curve.primitive_bezier_curve_add()
    curve = bpy.context.active_object
    curve.name = "Rope"
    curve.muslin.is_collider = True                                   # e.g. set from a script
    message = report_of(bpy.ops.muslin.bake, cloth)
    assert "'Rope' is a Curve object, not a mesh" in message and "Convert > Mesh" in message
    assert "Muslin Cache" not in cloth.modifiers


def test_missing_or_foreign_cache_is_reported_in_the_panel_and_on_export(tmp_path):
    cloth = small_scene(2)
    cloth.muslin.cache_path = str(tmp_path / "c.pc2")
    assert run(bpy.ops.muslin.bake, cloth) == {"FINISHED"}
    assert baking().cache_problem(cloth) is None
    os.remove(tmp_path / "c.pc2")
    assert "the cache of 'Cloth' is missing" in baking().cache_problem(cloth)
    message = report_of(bpy.ops.muslin.export, cloth, filepath=str(tmp_path / "x.abc"))
    assert "the cache of 'Cloth' is missing" in message and "bake again" in message
    assert run(bpy.ops.muslin.bake, cloth) == {"FINISHED"}
    cloth.data.vertices.add(1)
    assert "from another mesh: it has 49 vertices, 'Cloth' has 50" in baking().cache_problem(cloth)


@pytest.mark.parametrize("with_drape_key", [False, True], ids=["no_shape_keys", "drape_key"])
@pytest.mark.parametrize("file_format,suffix", [("ABC", "abc"), ("USD", "usdc")])
def test_export_reads_back_equal_to_the_pc2_every_frame(tmp_path, file_format, suffix, with_drape_key):
    """Re-imported Alembic and USD equal the PC2 at every baked frame, also when the cloth carries
    the 'Muslin Drape' shape key (USD once wrote it as a blend shape and no per-frame points)."""
    cloth = small_scene(4)
    if with_drape_key:
        draped = np.array([v.co for v in cloth.data.vertices]) + (0.0, 0.0, -0.01)
        baking().bpy_io.write_shape_key(cloth, "Muslin Drape", draped)
    cloth.muslin.cache_path = str(tmp_path / "c.pc2")
    assert run(bpy.ops.muslin.bake, cloth) == {"FINISHED"}
    cached, _ = read_pc2(tmp_path / "c.pc2")
    target = tmp_path / f"bake.{suffix}"
    assert run(bpy.ops.muslin.export, cloth, filepath=str(target), file_format=file_format) == {"FINISHED"}
    assert target.stat().st_size > 0
    matrix = np.array(cloth.matrix_world)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    if file_format == "ABC":
        bpy.ops.wm.alembic_import(filepath=str(target))
    else:
        bpy.ops.wm.usd_import(filepath=str(target))
    (imported,) = [o for o in bpy.context.scene.objects if o.type == "MESH"]
    for frame in range(1, len(cached) + 1):
        bpy.context.scene.frame_set(frame)
        world, _ = evaluated_world(imported)
        expected = cached[frame - 1].astype(np.float64) @ matrix[:3, :3].T + matrix[:3, 3]
        np.testing.assert_allclose(world, expected, atol=1e-5, err_msg=f"frame {frame}")


def test_muslin_bake_cli_bakes_a_saved_file_and_saves_the_modifiers(tmp_path):
    cloth = small_scene(3)
    blend = tmp_path / "shot.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "user"))
    proc = subprocess.run([sys.executable, "-m", "muslin", "bake", str(blend), "--frames", "1:4"],
                          env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    assert "'Cloth', frames 1-4" in proc.stdout and f"saved {blend}" in proc.stdout
    cache = tmp_path / "muslin" / "shot" / "Scene" / "Cloth.pc2"
    assert read_pc2(cache)[0].shape == (4, 49, 3)
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    cloth = bpy.data.objects["Cloth"]
    assert cloth.modifiers["Muslin Cache"].filepath == "//muslin/shot/Scene/Cloth.pc2"
    assert (cloth.muslin.baked_frame_start, cloth.muslin.baked_frame_end) == (1, 4)

    # resume: the progress counts the frames still to bake (was "frames 4-6, 3/3" for 2 frames)
    proc = subprocess.run([sys.executable, "-m", "muslin", "bake", str(blend), "--frames", "1:6", "--resume"],
                          env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    assert "frames 5-6" in proc.stdout and "frames 2/2 " in proc.stderr, proc.stdout + proc.stderr
    assert read_pc2(cache)[0].shape == (6, 49, 3)

    proc = subprocess.run([sys.executable, "-m", "muslin", "bake", str(blend), "--objects", "Nope"],
                          env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 1 and "no object named 'Nope'" in proc.stderr


def test_muslin_bake_without_bpy_says_how_to_install_it(tmp_path):
    script = textwrap.dedent("""
        import sys
        sys.modules["bpy"] = None  # as in a Python without Blender's module
        from muslin.cli import main
        sys.exit(main(["bake", "x.blend"]))
    """)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "pip install bpy==5.0.1 (Python 3.11)" in proc.stderr


def test_background_bake_of_a_file_without_an_active_object(tmp_path):
    """blender -b shot.blend --python-expr 'bpy.ops.muslin.bake()': marked cloths, no active object."""
    cloth = small_scene(3)
    unrelated = sheet("Floor", -0.5, size=2.0, subdivisions=2)     # an unmarked mesh: not baked
    bpy.context.view_layer.objects.active = None
    assert bpy.ops.muslin.bake() == {"FINISHED"}
    assert cloth.muslin.is_baked and not unrelated.muslin.is_baked and "Muslin Cache" not in unrelated.modifiers


def test_the_modal_bake_driver_streams_frames_and_cancel_keeps_them(tmp_path):
    """What the UI's modal Bake does per timer event (StepwiseBake.step) and on Esc (finish)."""
    cloth = small_scene(6)
    cloth.muslin.cache_path = str(tmp_path / "m.pc2")
    with bpy.context.temp_override(active_object=cloth, object=cloth):
        driver = baking().StepwiseBake(baking().prepare_bake(bpy.context))
    for expected_frame in (1, 2, 3):
        progress = driver.step()
        assert progress.frame == expected_frame
        # streamed: the modifier already plays the frames so far, from the growing file
        assert cloth.muslin.baked_frame_end == expected_frame and "Muslin Cache" in cloth.modifiers
        assert read_pc2(tmp_path / "m.pc2")[0].shape[0] == expected_frame
    assert driver.finish()                                            # Esc
    assert read_pc2(tmp_path / "m.pc2")[0].shape[0] == 3 and bpy.context.scene.frame_current == 1
    with bpy.context.temp_override(active_object=cloth, object=cloth):
        driver = baking().StepwiseBake(baking().prepare_bake(bpy.context, resume=True))
    frames = []
    while (progress := driver.step()) is not None:
        frames.append(progress.frame)
    assert frames == [3, 4, 5, 6] and driver.finish() and cloth.muslin.baked_frame_end == 6


def test_pc2_reads_back_with_an_independent_houdini_style_reader(tmp_path):
    """The PC2 layout other DCCs read: header <12siiffi, then float32 xyz per point per sample."""
    import struct

    cloth = small_scene(3)
    cloth.muslin.cache_path = str(tmp_path / "c.pc2")
    assert run(bpy.ops.muslin.bake, cloth) == {"FINISHED"}
    raw = (tmp_path / "c.pc2").read_bytes()
    magic, version, points, start, rate, samples = struct.unpack_from("<12siiffi", raw)
    assert (magic, version, points, start, rate, samples) == (b"POINTCACHE2\0", 1, 49, 1.0, 1.0, 3)
    data = np.frombuffer(raw, dtype="<f4", offset=32).reshape(samples, points, 3)
    assert len(raw) == 32 + samples * points * 12
    bpy.context.scene.frame_set(3)
    world, _ = evaluated_world(cloth)
    m = np.array(cloth.matrix_world)
    np.testing.assert_allclose(data[2].astype(np.float64) @ m[:3, :3].T + m[:3, 3], world, atol=1e-6)


# --- caches per .blend and scene (issue 14, item 2) ----------------------------------------------

def test_two_shots_in_one_folder_bake_apart_and_a_foreign_cache_is_refused_by_name(tmp_path):
    cloth = small_scene(3)
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "shot010.blend"))
    assert run(bpy.ops.muslin.bake, bpy.data.objects["Cloth"]) == {"FINISHED"}
    bpy.ops.wm.save_mainfile()
    shot010 = tmp_path / "muslin" / "shot010" / "Scene" / "Cloth.pc2"
    first, _ = read_pc2(shot010)

    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "shot020.blend"))     # the next shot, same names
    cloth = bpy.data.objects["Cloth"]
    cloth.muslin.material = "silk"
    assert run(bpy.ops.muslin.bake, cloth) == {"FINISHED"}
    assert cloth.modifiers["Muslin Cache"].filepath == "//muslin/shot020/Scene/Cloth.pc2"
    np.testing.assert_array_equal(read_pc2(shot010)[0], first)                  # shot010's bake untouched
    assert not np.array_equal(read_pc2(tmp_path / "muslin" / "shot020" / "Scene" / "Cloth.pc2")[0], first)

    # shot020 pointed at shot010's cache by hand: shot010 refuses it by who wrote it (the vertex
    # count matches, so that check alone would play shot020's silk on shot010's cloth)
    cloth.muslin.cache_path = "//muslin/shot010/Scene/Cloth.pc2"
    assert run(bpy.ops.muslin.bake, cloth) == {"FINISHED"}
    bpy.ops.wm.open_mainfile(filepath=str(tmp_path / "shot010.blend"))
    problem = baking().cache_problem(bpy.data.objects["Cloth"])
    assert problem is not None and "holds another bake: 'Cloth' of scene 'Scene' in shot020.blend" in problem
    message = report_of(bpy.ops.muslin.export, bpy.data.objects["Cloth"], filepath=str(tmp_path / "x.abc"))
    assert "shot020.blend" in message


def two_scene_file(tmp_path):
    """A saved file with a cloth in each of two scenes: 'Scene' (Cloth) and 'Alt' (AltCloth)."""
    small_scene(2)
    alt = bpy.data.scenes.new("Alt")
    alt.frame_start, alt.frame_end = 1, 3
    mesh = bpy.data.objects["Cloth"].data.copy()
    other = bpy.data.objects.new("AltCloth", mesh)
    alt.collection.objects.link(other)
    other.location = (0.0, 0.0, 1.0)
    other.muslin.enabled = True
    alt.muslin.threads, alt.muslin.substeps, alt.muslin.quality = 1, 4, "DRAFT"
    blend = tmp_path / "shot.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    return blend


def test_bake_all_scenes_or_the_current_one(tmp_path):
    two_scene_file(tmp_path)
    cloth, other = bpy.data.objects["Cloth"], bpy.data.objects["AltCloth"]
    assert run(bpy.ops.muslin.bake, cloth) == {"FINISHED"}                       # the current scene only
    assert cloth.muslin.is_baked and not other.muslin.is_baked
    assert run(bpy.ops.muslin.bake, cloth, all_scenes=True) == {"FINISHED"}
    assert other.muslin.is_baked and other.modifiers["Muslin Cache"].filepath == "//muslin/shot/Alt/AltCloth.pc2"
    cached, _ = read_pc2(tmp_path / "muslin" / "shot" / "Alt" / "AltCloth.pc2")
    assert cached.shape == (3, 49, 3)
    assert cached[-1, :, 2].mean() < cached[0, :, 2].mean() - 0.005            # it fell, in its own scene
    assert bpy.context.scene.name == "Scene"


def test_muslin_bake_scene_option_bakes_that_scene(tmp_path):
    blend = two_scene_file(tmp_path)
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "user"))
    proc = subprocess.run([sys.executable, "-m", "muslin", "bake", str(blend), "--scene", "Alt"],
                          env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    assert "AltCloth of scene 'Alt'" in proc.stdout
    assert read_pc2(tmp_path / "muslin" / "shot" / "Alt" / "AltCloth.pc2")[0].shape == (3, 49, 3)
    assert not (tmp_path / "muslin" / "shot" / "Scene").exists()
    proc = subprocess.run([sys.executable, "-m", "muslin", "bake", str(blend), "--scene", "Nope", "--no-save"],
                          env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 1 and "no scene named 'Nope'" in proc.stderr and "'Alt'" in proc.stderr


def test_saving_an_unsaved_file_moves_its_temporary_caches_next_to_it(tmp_path):
    cloth = small_scene(3)
    assert run(bpy.ops.muslin.bake, cloth) == {"FINISHED"}
    temporary = bm.resolve_cache_path(cloth.muslin.baked_filepath)
    assert temporary.startswith(bm.temporary_cache_root())
    expected, _ = read_pc2(temporary)
    (tmp_path / "proj").mkdir()
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "proj" / "shot.blend"))
    cloth = bpy.data.objects["Cloth"]
    assert cloth.modifiers["Muslin Cache"].filepath == "//muslin/shot/Scene/Cloth.pc2"   # not //../../tmp/...
    assert cloth.muslin.baked_filepath == "//muslin/shot/Scene/Cloth.pc2" and not os.path.exists(temporary)
    moved = tmp_path / "proj" / "muslin" / "shot" / "Scene" / "Cloth.pc2"
    np.testing.assert_array_equal(read_pc2(moved)[0], expected)
    assert baking().cache_problem(cloth) is None
    bpy.context.scene.frame_set(3)
    world, _ = evaluated_world(cloth)
    m = np.array(cloth.matrix_world)
    np.testing.assert_allclose(world, expected[2].astype(np.float64) @ m[:3, :3].T + m[:3, 3], atol=1e-6)


# --- no lost motion after a crash (issue 14, item 3) ---------------------------------------------

def test_reopening_a_file_after_a_crashed_bake_offers_resume(tmp_path):
    from tests.helpers.blender_panel import draw_panel

    small_scene(6)
    blend = tmp_path / "shot.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    cloth = bpy.data.objects["Cloth"]
    cloth.muslin.cache_path = "//full.pc2"
    assert run(bpy.ops.muslin.bake, cloth) == {"FINISHED"}
    full, _ = read_pc2(tmp_path / "full.pc2")
    cloth.muslin.cache_path = ""
    with bpy.context.temp_override(active_object=cloth, object=cloth):
        bpy.ops.muslin.free_bake()
        bpy.ops.wm.save_mainfile()
        job = baking().prepare_bake(bpy.context)
        baking().run_blocking(job, on_frame=lambda p: p.frame < 3)     # the process dies after frame 3...
    bpy.ops.wm.open_mainfile(filepath=str(blend))                       # ...so the file never knew
    cloth = bpy.data.objects["Cloth"]
    s = cloth.muslin
    assert s.is_baked and (s.baked_frame_start, s.baked_frame_end) == (1, 3)
    assert cloth.modifiers["Muslin Cache"].filepath == "//muslin/shot/Scene/Cloth.pc2"
    assert draw_panel(cloth).count(("operator", "muslin.bake")) == 2    # Bake and Resume
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "shot_v2.blend"))   # a new name: the bake stays put
    cloth = bpy.data.objects["Cloth"]
    assert run(bpy.ops.muslin.bake, cloth, resume=True) == {"FINISHED"}
    np.testing.assert_array_equal(read_pc2(tmp_path / "muslin" / "shot" / "Scene" / "Cloth.pc2")[0], full)


def test_muslin_bake_on_sigterm_keeps_the_frames_saves_and_exits_non_zero(tmp_path):
    import signal
    import time

    cloth = small_scene(400)
    bpy.context.scene.muslin.substeps = 20
    blend = tmp_path / "farm.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    cache = tmp_path / "muslin" / "farm" / "Scene" / "Cloth.pc2"
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "user"))
    proc = subprocess.Popen([sys.executable, "-m", "muslin", "bake", str(blend)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            if cache.exists() and cache.stat().st_size >= 32 + 3 * 49 * 12:   # 3 frames written
                break
            time.sleep(0.02)
        assert proc.poll() is None, "the bake ended before it could be terminated: " + proc.communicate()[1][-2000:]
        proc.send_signal(signal.SIGTERM)                                # what a farm manager sends
        out, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 128 + signal.SIGTERM, out[-2000:] + err[-2000:]
    assert "terminated (SIGTERM); frames 1-" in err and "--resume" in err and f"saved {blend}" in out
    kept = int(err.split("terminated (SIGTERM); frames 1-")[1].split()[0])
    assert 2 <= kept < 400 and read_pc2(cache)[0].shape[0] >= kept     # frame 3 was being written
    bpy.ops.wm.open_mainfile(filepath=str(blend))                       # saved with what was kept
    cloth = bpy.data.objects["Cloth"]
    assert cloth.muslin.is_baked and cloth.muslin.baked_frame_end == kept
    assert cloth.modifiers["Muslin Cache"].filepath == "//muslin/farm/Scene/Cloth.pc2"


# --- the small things (issue 14, item 10) --------------------------------------------------------

def test_a_pin_group_that_pins_nothing_is_a_warning_report(capfd):
    cloth = small_scene(2)
    cloth.vertex_groups.new(name="waist").add([0, 1, 2], 0.3, "REPLACE")   # below Pin Weight 0.5
    cloth.muslin.pin_group = "waist"
    cloth.muslin.soft_pins = False   # (with soft pins these hold with springs: test_blender_maps.py)
    assert run(bpy.ops.muslin.bake, cloth) == {"FINISHED"}
    out = capfd.readouterr().out
    # bpy prints operator reports as "<Type>: message" (in the UI they are the status-bar report)
    assert "Warning: Muslin: no vertex of 'Cloth' has weight >= 0.5 (Pin Weight) in 'waist'" in out, out


def test_a_checkpoint_from_another_frame_range_is_called_that(tmp_path):
    cloth = small_scene(6)
    cloth.muslin.cache_path = str(tmp_path / "c.pc2")
    with bpy.context.temp_override(active_object=cloth, object=cloth):
        baking().run_blocking(baking().prepare_bake(bpy.context), on_frame=lambda p: p.frame < 3)
    bpy.context.scene.frame_start = 2
    message = report_of(bpy.ops.muslin.bake, cloth, resume=True)
    assert "from a bake of another frame range (it started at frame 1, this bake starts at frame 2)" in message
    assert "another scene" not in message


def _help_texts():
    import argparse

    from muslin.cli import build_parser

    def walk(parser, name):
        yield name, parser.format_help()
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for sub_name, sub in action.choices.items():
                    yield from walk(sub, f"{name} {sub_name}")

    yield from walk(build_parser(), "muslin")
    tool = subprocess.run([sys.executable, os.path.join(os.path.dirname(__file__), "..", "..", "tools",
                                                        "build_extension.py"), "--help"],
                          capture_output=True, text=True, timeout=60)
    yield "build_extension.py", tool.stdout


def test_help_and_tooltips_show_no_docstring_markup():
    import re

    markup = re.compile(r"``|:(class|func|meth|mod|attr|data|exc):`")
    for name, text in _help_texts():
        assert text and not markup.search(text), f"{name} --help shows markup: {markup.search(text)}"
    for idname in dir(bpy.ops.muslin):
        rna = getattr(bpy.ops.muslin, idname).get_rna_type()
        assert not markup.search(rna.description), idname
        for prop in rna.properties:
            assert not markup.search(prop.description), (idname, prop.identifier)
    for prop in bpy.types.Object.bl_rna.properties["muslin"].fixed_type.properties:
        assert not markup.search(prop.description), prop.identifier


# --- Drape with progress, cancel and a rest criterion (issue 14, item 8) -------------------------

def drape_scene():
    configure_scene(1)
    body = sphere_body(0.15)
    make_collider(body)
    cloth = sheet("Cloth", 0.17, size=0.4, subdivisions=6)
    make_cloth(cloth)
    return cloth


def test_drape_steps_frame_by_frame_stops_at_rest_and_cancel_changes_nothing():
    """What the modal Drape does per timer event (DrapeJob.step) and on Esc (cancel)."""
    cloth = drape_scene()
    with bpy.context.temp_override(active_object=cloth, object=cloth):
        job = baking().prepare_drape(bpy.context, rest_speed_m_s=0.05, max_frames=120)
    assert [job.step().frame for _ in range(3)] == [1, 2, 3]
    job.cancel()                                                        # Esc
    assert cloth.data.shape_keys is None                                # nothing changed

    with bpy.context.temp_override(active_object=cloth, object=cloth):
        job = baking().prepare_drape(bpy.context, rest_speed_m_s=0.05, max_frames=120)
    progress = []
    while (p := job.step()) is not None:
        progress.append(p)
    assert [p.frame for p in progress] == list(range(1, len(progress) + 1)) and len(progress) < 120
    assert progress[-1].at_rest and not any(p.at_rest for p in progress[:-1])
    result = job.finish()
    assert result.settled and result.max_speed_m_s < 0.05 and result.frames == len(progress)
    key = cloth.data.shape_keys.key_blocks["Muslin Drape"]
    np.testing.assert_allclose(np.array([p.co for p in key.data]),
                               result.positions[0], atol=1e-6)          # the rest state, in object space


def test_muslin_drape_cli_drapes_with_a_progress_bar_and_saves(tmp_path):
    drape_scene()
    blend = tmp_path / "drape.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "user"))
    proc = subprocess.run([sys.executable, "-m", "muslin", "drape", str(blend), "--rest-speed", "0.05",
                           "--max-frames", "120"], env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
    assert "Cloth at rest after" in proc.stdout and f"saved {blend}" in proc.stdout
    frames = int(proc.stdout.split("at rest after ")[1].split()[0])
    assert f"frames {frames}/120 " in proc.stderr and "at rest" in proc.stderr  # the bar's last line
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    cloth = bpy.data.objects["Cloth"]
    draped = np.array([p.co for p in cloth.data.shape_keys.key_blocks["Muslin Drape"].data])
    basis = np.array([v.co for v in cloth.data.vertices])
    assert draped[:, 2].min() < basis[:, 2].min() - 0.05                # the corners hang down


# --- scene-level solver settings (issue 14, item 5's last part) ----------------------------------

def test_solver_settings_are_the_scenes_whichever_cloth_is_active():
    from tests.helpers.blender_panel import draw_panel

    configure_scene(2)
    a, b = sheet("A", 0.2, size=0.3, subdivisions=3), sheet("B", 0.5, size=0.3, subdivisions=3)
    for cloth in (a, b):
        make_cloth(cloth)
    solver = bpy.context.scene.muslin
    solver.substeps, solver.quality = 3, "HIGH"
    for active in (a, b, None):
        with bpy.context.temp_override(active_object=active, object=active):
            job = baking().prepare_bake(bpy.context)
        settings = job.bake.settings
        assert (settings.substeps, settings.quality, settings.threads) == (3, "HIGH", 1), active
        job.bake.frames().close()
    drawn = draw_panel(a, "MUSLIN_PT_scene")
    assert {("prop", n) for n in ("substeps", "quality", "threads", "frame_rate")} <= set(drawn)
    assert drawn.count(("operator", "muslin.bake")) == 2                      # Bake Scene, Bake All Scenes
    assert ("prop", "substeps") not in draw_panel(a)                          # not in the cloth's panel


def bake_drop(cloth, label):
    """Bake ``cloth`` to its own cache; its mean drop in world z over the bake, metres (the cache
    holds object-local positions)."""
    cloth.muslin.cache_path = str(bpy.path.abspath(f"//{label}.pc2") if bpy.data.filepath else
                                  os.path.join(bm.temporary_cache_root(), f"{label}.pc2"))
    assert run(bpy.ops.muslin.bake, cloth) == {"FINISHED"}
    cached, _ = read_pc2(cloth.muslin.cache_path)
    world_z = np.array(cloth.matrix_world)[2, :3]
    return float((cached[0] @ world_z).mean() - (cached[-1] @ world_z).mean())


def dragged_fall(drag_n_s_m3, density_kg_m2, steps, dt, g=9.81):
    """Implicit Euler's fall of a free, unstretched sheet under linear drag c along the fall:
    v <- (v + g dt) / (1 + dt c / rho), x <- x + dt v (every vertex's drag per mass is c / rho)."""
    v = drop = 0.0
    for _ in range(steps):
        v = (v + g * dt) / (1.0 + dt * drag_n_s_m3 / density_kg_m2)
        drop += dt * v
    return drop


def test_scene_air_drag_reaches_the_bake():
    """Without drag a free, unstretched sheet falls as implicit Euler's exact free fall,
    g dt^2 n (n + 1) / 2 after n steps; the drag from Scene > Muslin (Override Air Drag) slows it."""
    frames, substeps = 6, 4
    configure_scene(frames)
    cloth = sheet("Sheet", 1.0, size=0.3, subdivisions=3)
    make_cloth(cloth, substeps=substeps)
    bpy.context.scene.muslin.quality = "HIGH"
    bpy.context.scene.muslin.override_air_drag = True
    drops = {}
    for drag in (0.0, 5.0):
        bpy.context.scene.muslin.air_drag = drag
        drops[drag] = bake_drop(cloth, f"d{drag}")
    n, dt = (frames - 1) * substeps, 1.0 / (24 * substeps)
    assert drops[0.0] == pytest.approx(9.81 * dt * dt * n * (n + 1) / 2, rel=1e-4)
    assert drops[5.0] == pytest.approx(dragged_fall(5.0, 0.150, n, dt), rel=1e-4)
    assert drops[5.0] < 0.97 * drops[0.0]


def test_each_material_s_own_normal_and_tangential_drag_reaches_the_bake_unless_the_scene_overrides():
    """A free sheet falling flat moves along its normal, one falling edgewise in its own plane:
    each falls as implicit Euler under the material's normal or tangential drag (per material, the
    scene's default), and the scene's Override Air Drag replaces both."""
    frames, substeps = 6, 4
    n, dt = (frames - 1) * substeps, 1.0 / (24 * substeps)
    configure_scene(frames)
    flat = sheet("Flat", 1.0, size=0.3, subdivisions=3)
    make_cloth(flat, substeps=substeps)
    bpy.context.scene.muslin.quality = "HIGH"
    assert not bpy.context.scene.muslin.override_air_drag              # per material by default
    s = flat.muslin
    s.material, s.use_air_drag = "denim", True
    from tests.helpers.blender_panel import draw_panel

    drawn = draw_panel(flat)
    assert {("prop", "use_air_drag"), ("prop", "drag_normal_n_s_m3"), ("prop", "drag_tangential_n_s_m3")} <= set(drawn)
    assert {("prop", "override_air_drag"), ("prop", "air_drag")} <= set(draw_panel(flat, "MUSLIN_PT_scene"))
    drops = {}
    for normal, tangential in ((8.0, 0.2), (2.0, 0.2), (2.0, 6.0)):
        s.drag_normal_n_s_m3, s.drag_tangential_n_s_m3 = normal, tangential
        drops[normal, tangential] = bake_drop(flat, f"flat_{normal}_{tangential}")
    for normal, tangential in drops:
        assert drops[normal, tangential] == pytest.approx(dragged_fall(normal, 0.324, n, dt), rel=1e-4)
    assert drops[8.0, 0.2] < 0.95 * drops[2.0, 0.2]                    # two materials, two falls
    assert drops[2.0, 6.0] == pytest.approx(drops[2.0, 0.2], rel=1e-5)  # the plane's drag: not along the normal

    assert run(bpy.ops.muslin.disable, flat) == {"FINISHED"}           # one cloth at a time
    edgewise = sheet("Edgewise", 1.0, size=0.3, subdivisions=3)
    edgewise.rotation_euler = (math.pi / 2, 0.0, 0.0)                   # its plane holds the fall
    bpy.context.view_layer.update()
    make_cloth(edgewise, substeps=substeps)
    e = edgewise.muslin
    e.material, e.use_air_drag, e.drag_normal_n_s_m3, e.drag_tangential_n_s_m3 = "denim", True, 8.0, 3.0
    assert bake_drop(edgewise, "edgewise") == pytest.approx(dragged_fall(3.0, 0.324, n, dt), rel=1e-4)

    bpy.context.scene.muslin.override_air_drag, bpy.context.scene.muslin.air_drag = True, 0.0
    assert bake_drop(edgewise, "override") == pytest.approx(9.81 * dt * dt * n * (n + 1) / 2, rel=1e-4)


# --- the UI's modal operators, driven by hand (background mode has no event loop) ----------------

class FakeUI:
    """Stands in for the window manager, workspace and screen a modal operator talks to."""

    def __init__(self):
        self.status, self.progress, self.timers = [], [], 0
        self.window_manager, self.workspace, self.screen = self, self, self
        self.areas = []
        self.scene = bpy.context.scene

    def progress_update(self, value):
        self.progress.append(value)

    def progress_begin(self, low, high):
        self.progress.append((low, high))

    def progress_end(self):
        pass

    def event_timer_remove(self, timer):
        self.timers -= 1

    def status_text_set(self, text):
        self.status.append(text)


def modal_operator(cls_name, **props):
    """An object that behaves like the operator instance for its modal() and helpers."""
    cls = getattr(sys.modules["muslin_blender_addon.operators"], cls_name)
    reports = []
    fake = type("Op", (), {name: getattr(cls, name) for name in dir(cls)
                           if callable(getattr(cls, name, None)) and not name.startswith("__")})()
    for name, value in props.items():
        setattr(fake, name, value)
    fake.report = lambda kind, message: reports.append((set(kind).pop(), message))
    fake._timer = object()
    return fake, reports


def event(kind):
    return type("Event", (), {"type": kind})()


def test_modal_drape_shows_progress_and_esc_changes_nothing():
    cloth = drape_scene()
    ui = FakeUI()
    op, reports = modal_operator("MUSLIN_OT_drape", rest_speed_m_s=0.05, max_frames=120)
    with bpy.context.temp_override(active_object=cloth, object=cloth):
        op._job = op._prepare(bpy.context)
    assert op.modal(ui, event("TIMER")) == {"RUNNING_MODAL"}
    assert op.modal(ui, event("MOUSEMOVE")) == {"PASS_THROUGH"}
    assert "frame 1 of at most 120, fastest vertex" in ui.status[-1] and "Esc cancels" in ui.status[-1]
    assert op.modal(ui, event("ESC")) == {"CANCELLED"}
    assert cloth.data.shape_keys is None and ui.status[-1] is None
    assert reports == [("INFO", "Muslin: drape cancelled; nothing was changed")]

    op, reports = modal_operator("MUSLIN_OT_drape", rest_speed_m_s=0.05, max_frames=120)
    with bpy.context.temp_override(active_object=cloth, object=cloth):
        op._job = op._prepare(bpy.context)
    while (result := op.modal(ui, event("TIMER"))) == {"RUNNING_MODAL"}:
        pass
    assert result == {"FINISHED"} and "Muslin Drape" in cloth.data.shape_keys.key_blocks
    assert reports[0][0] == "INFO" and "at rest; shape key 'Muslin Drape'" in reports[0][1]


def test_modal_bake_of_all_scenes_goes_scene_after_scene(tmp_path):
    two_scene_file(tmp_path)
    cloth, other = bpy.data.objects["Cloth"], bpy.data.objects["AltCloth"]
    ui = FakeUI()
    op, reports = modal_operator("MUSLIN_OT_bake", resume=False, all_scenes=True)
    op._baked_any = False
    with bpy.context.temp_override(active_object=cloth, object=cloth):
        scenes = op._scenes(bpy.context)
        assert [s.name for s in scenes] == ["Alt", "Scene"]
        op._driver = baking().StepwiseBake(op._prepare(bpy.context, scenes[0]))
        op._pending_scenes = list(scenes[1:])
        while (result := op.modal(ui, event("TIMER"))) == {"RUNNING_MODAL"}:
            pass
    assert result == {"FINISHED"} and cloth.muslin.is_baked and other.muslin.is_baked
    assert [kind for kind, _ in reports] == ["INFO", "INFO"]          # one "baked" report per scene, in order
    assert "baked 'AltCloth' of scene 'Alt', frames 1-3" in reports[0][1]
    assert "baked 'Cloth' of scene 'Scene', frames 1-2" in reports[1][1]
    assert any(text and "Esc to cancel" in text for text in ui.status) and ui.status[-1] is None
    assert (0, 2) in ui.progress                                        # the second scene's own range
    assert read_pc2(tmp_path / "muslin" / "shot" / "Alt" / "AltCloth.pc2")[0].shape[0] == 3


# --- Rest Shape Key (issue 14, item 7's Blender side, with the engine as it is) ------------------

def strip(name="Strip", length=0.4, cells=8):
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=cells, y_subdivisions=2, size=1.0)
    obj = bpy.context.active_object
    obj.name = name
    obj.scale = (length, 0.05, 1.0)
    bpy.ops.object.transform_apply(scale=True)
    return obj


def test_the_rest_shape_key_is_the_rest_and_the_bake_starts_from_the_mesh():
    """No gravity, no pins: a strip whose rest key is 10% shorter contracts to it; without the key
    (start = rest) nothing moves. The first cached frame is the start, not the rest."""
    configure_scene(30)
    bpy.context.scene.use_gravity = False
    cloth = strip()
    make_cloth(cloth, substeps=4)
    bpy.context.scene.muslin.quality = "STANDARD"
    basis = np.array([v.co for v in cloth.data.vertices])
    baking().bpy_io.write_shape_key(cloth, "Rest", basis * (0.9, 1.0, 1.0))
    cloth.data.shape_keys.key_blocks["Rest"].value = 0.0                # the mesh itself stays long
    length = lambda p: np.ptp(p[:, 0])                                   # noqa: E731

    assert run(bpy.ops.muslin.bake, cloth) == {"FINISHED"}
    still, _ = read_pc2(bm.resolve_cache_path(cloth.muslin.baked_filepath))
    np.testing.assert_allclose(still[-1], still[0], atol=1e-6)          # at rest: nothing moves

    cloth.muslin.rest_shape_key = "Rest"
    assert run(bpy.ops.muslin.bake, cloth) == {"FINISHED"}
    cached, _ = read_pc2(bm.resolve_cache_path(cloth.muslin.baked_filepath))
    np.testing.assert_allclose(cached[0], basis, atol=1e-6)             # starts from the mesh
    assert length(cached[-1]) / length(basis) == pytest.approx(0.9, abs=0.01)   # rests at the key's length

    cloth.muslin.rest_shape_key = "Nope"
    message = report_of(bpy.ops.muslin.bake, cloth)
    assert "'Strip' has no shape key 'Nope' to rest in" in message
