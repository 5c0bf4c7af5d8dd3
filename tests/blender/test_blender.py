"""The add-on in real Blender (the bpy module): registration, the panel, baking, bad input."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import muslin  # noqa: E402
from muslin import blender_mapping as bm  # noqa: E402
from muslin.cache import read_pc2  # noqa: E402
from muslin.scene_bake import QUALITY_LEVELS  # noqa: E402
from tests.helpers.blender_panel import draw_panel  # noqa: E402

pytestmark = pytest.mark.usefixtures("addon")

REPO_ROOT = Path(__file__).resolve().parents[2]
SUBSTEPS = 5


def make_grid(name="Sheet", subdivisions=8, size=1.0, location=(0.4, -0.2, 1.5), rotation=(0.3, 0.0, 0.5),
              scale=(1.5, 1.0, 1.0), pin_row=True):
    """A grid object with a 'pin' group: weight 1 on the row y = max, 0.3 (below the threshold) on the next."""
    bpy.ops.mesh.primitive_grid_add(x_subdivisions=subdivisions, y_subdivisions=subdivisions, size=size,
                                    location=location, rotation=rotation, scale=scale)
    obj = bpy.context.active_object
    obj.name = name
    ys = np.array([v.co.y for v in obj.data.vertices])
    top = np.flatnonzero(np.isclose(ys, ys.max()))
    second = np.flatnonzero(np.isclose(ys, np.unique(ys)[-2]))
    if pin_row:
        group = obj.vertex_groups.new(name="pin")
        group.add(top.tolist(), 1.0, "REPLACE")
        group.add(second.tolist(), 0.3, "REPLACE")
    return obj, top


def configure(obj, frame_start=1, frame_end=10, pin_group="pin"):
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = frame_start, frame_end
    scene.render.fps, scene.render.fps_base = 24, 1.0
    with bpy.context.temp_override(active_object=obj, object=obj):
        assert bpy.ops.muslin.enable() == {"FINISHED"}
    s = obj.muslin
    s.material, s.pin_group = "cotton", pin_group
    scene.muslin.substeps, scene.muslin.threads = SUBSTEPS, 1


def run(op, obj, **kwargs):
    with bpy.context.temp_override(active_object=obj, object=obj):
        return op(**kwargs)


def world_mesh(obj):
    """(world positions #V x 3, loop-triangle vertex indices #F x 3) of the evaluated mesh."""
    depsgraph = bpy.context.evaluated_depsgraph_get()
    evaluated = obj.evaluated_get(depsgraph)
    mesh = evaluated.to_mesh()
    try:
        local = np.array([v.co for v in mesh.vertices], dtype=np.float64)
        mesh.calc_loop_triangles()
        tris = np.array([t.vertices[:] for t in mesh.loop_triangles], dtype=np.int64)
        m = np.array(evaluated.matrix_world)
        return local @ m[:3, :3].T + m[:3, 3], tris
    finally:
        evaluated.to_mesh_clear()


def loop_uvs(obj):
    """(u, v) of each loop triangle's corners in the active UV map (#F x 3 x 2), read one by one:
    the bake's warp direction (Warp from UV Map, on by default)."""
    depsgraph = bpy.context.evaluated_depsgraph_get()
    evaluated = obj.evaluated_get(depsgraph)
    mesh = evaluated.to_mesh()
    try:
        mesh.calc_loop_triangles()
        layer = mesh.uv_layers.active
        return np.array([[layer.data[i].uv[:] for i in t.loops] for t in mesh.loop_triangles], dtype=np.float64)
    finally:
        evaluated.to_mesh_clear()


def soft_row(obj):
    """make_grid's second row: weight 0.3, below Pin Weight 0.5, so soft pins (k = 0.3 x Pin Stiffness)."""
    ys = np.array([v.co.y for v in obj.data.vertices])
    return np.flatnonzero(np.isclose(ys, np.unique(ys)[-2]))


def reference_run(vertices, tris, pinned, frames, gravity=(0.0, 0.0, -9.81), targets=None, soft=(), uv=None):
    """The engine on its own: positions after each of `frames` frames (index 0: initial); `soft`:
    vertices soft-pinned at weight 0.3 (the add-on's pin group below Pin Weight)."""
    soft = np.asarray(soft, dtype=np.int64)
    weights = np.r_[np.ones(len(pinned)), np.full(len(soft), 0.3)] if len(soft) else None
    sim = muslin.Simulator(muslin.Cloth(vertices, tris, material="cotton", pinned=np.r_[pinned, soft].astype(np.int64),
                                        pin_weights=weights, uv=uv),
                           dt=1.0 / (24 * SUBSTEPS), substeps=SUBSTEPS, gravity=gravity, threads=1,
                           quality=QUALITY_LEVELS["STANDARD"])
    out = [sim.positions(0).copy()]
    for k in range(1, frames):
        sim.advance_frame(pin_targets=None if targets is None else targets(k))
        out.append(sim.positions(0).copy())
    return out


# --- registration and UI -------------------------------------------------------------------------

def test_register_adds_operators_panel_and_properties():
    for op in ("enable", "disable", "bake", "free_bake"):
        assert hasattr(bpy.ops.muslin, op), op
    assert bpy.types.MUSLIN_PT_cloth.bl_context == "physics"
    props = bpy.types.Object.bl_rna.properties["muslin"].fixed_type.properties
    presets = [item.identifier for item in props["material"].enum_items]
    assert presets == muslin.material_presets() and props["material"].default == "cotton"
    for name in ("enabled", "pin_group", "cache_path", "is_baked"):
        assert name in props, name
    scene_props = bpy.types.Scene.bl_rna.properties["muslin"].fixed_type.properties
    for name in ("use_scene_frame_rate", "frame_rate", "substeps", "quality", "threads"):
        assert name in scene_props and name not in props, name        # one simulator per scene
    assert bpy.types.MUSLIN_PT_scene.bl_context == "scene"


def test_the_cloth_contact_stiffness_reaches_the_engine():
    import importlib

    from muslin import scene_bake

    from tests.blender.conftest import ADDON_MODULE
    baking = importlib.import_module(ADDON_MODULE + ".baking")
    obj, _ = make_grid()
    configure(obj)
    scene = bpy.context.scene
    default = muslin.simulation.default_setting("self_contact_stiffness")
    assert scene.muslin.self_contact_stiffness == pytest.approx(default)
    assert ("prop", "self_contact_stiffness") in draw_panel(obj, "MUSLIN_PT_scene")
    scene.muslin.self_contact_stiffness = 2.5
    kwargs = baking.bake_settings(scene, obj, scene_bake).simulator_kwargs()
    sim = muslin.Simulator(muslin.Cloth(*muslin.scenes.grid_sheet(0.1, 0.1, 3, 3), "cotton"),
                           **{k: v for k, v in kwargs.items() if k != "threads"})
    assert sim._engine.params.self_collision.penalty_stiffness == pytest.approx(2.5)


def test_unregister_then_register_again(addon):
    addon.unregister()
    assert not hasattr(bpy.types, "MUSLIN_PT_cloth") and "muslin" not in bpy.types.Object.bl_rna.properties
    addon.register()
    assert hasattr(bpy.types, "MUSLIN_PT_cloth") and "muslin" in bpy.types.Object.bl_rna.properties


def test_panel_draws_enable_then_the_settings():
    obj, _ = make_grid()
    assert draw_panel(obj) == [("operator", "muslin.enable"), ("operator", "muslin.collider_enable")]
    configure(obj)
    calls = draw_panel(obj)
    assert ("operator", "muslin.bake") in calls and ("operator", "muslin.free_bake") in calls
    assert ("prop", "material") in calls and ("prop_search", "pin_group") in calls


# --- baking --------------------------------------------------------------------------------------

def test_bake_10_frames_matches_the_engine_and_keeps_pins_fixed():
    obj, pinned = make_grid()
    configure(obj, 1, 10)
    start_world, tris = world_mesh(obj)
    assert run(bpy.ops.muslin.bake, obj) == {"FINISHED"}
    scene = bpy.context.scene
    assert scene.frame_current == 1                                     # the frame is restored

    modifier = obj.modifiers[-1]
    assert (modifier.type, modifier.cache_format, modifier.frame_start) == ("MESH_CACHE", "PC2", 1.0)
    path = bm.resolve_cache_path(modifier.filepath)
    assert path == bm.default_cache_path("Sheet", "", scene_name="Scene", session=str(os.getpid()))  # unsaved: temp
    frames, header = read_pc2(path)
    assert frames.shape == (10, len(obj.data.vertices), 3) and header["start_frame"] == 1

    expected = reference_run(start_world, tris, pinned, 10, soft=soft_row(obj), uv=loop_uvs(obj))
    for frame in (1, 5, 10):
        scene.frame_set(frame)
        world, _ = world_mesh(obj)
        np.testing.assert_allclose(world, expected[frame - 1], rtol=0, atol=2e-6)
    np.testing.assert_allclose(world[pinned], start_world[pinned], rtol=0, atol=2e-6)  # pins did not move
    free = np.setdiff1d(np.arange(len(world)), pinned)
    assert (world[free, 2] - start_world[free, 2]).min() < -0.02         # the rest of the cloth fell
    assert obj.muslin.is_baked and (obj.muslin.baked_frame_start, obj.muslin.baked_frame_end) == (1, 10)


def test_bake_of_a_saved_file_goes_next_to_it_and_free_bake_removes_both(tmp_path):
    obj, _ = make_grid(subdivisions=4)
    configure(obj, 1, 3)
    blend = tmp_path / "shot.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    obj = bpy.data.objects["Sheet"]
    assert run(bpy.ops.muslin.bake, obj) == {"FINISHED"}
    assert obj.modifiers["Muslin Cache"].filepath == "//muslin/shot/Scene/Sheet.pc2"
    cache = tmp_path / "muslin" / "shot" / "Scene" / "Sheet.pc2"
    assert read_pc2(cache)[0].shape[0] == 3

    assert run(bpy.ops.muslin.bake, obj) == {"FINISHED"}                # a re-bake replaces, not stacks
    assert [m.type for m in obj.modifiers].count("MESH_CACHE") == 1

    assert run(bpy.ops.muslin.free_bake, obj) == {"FINISHED"}
    assert "Muslin Cache" not in obj.modifiers and not cache.exists() and not obj.muslin.is_baked
    assert not list(cache.parent.iterdir())                             # checkpoint and identity too


def test_panel_offers_resume_only_for_an_unfinished_bake():
    obj, _ = make_grid(subdivisions=2)
    configure(obj, 1, 3)
    assert run(bpy.ops.muslin.bake, obj) == {"FINISHED"}
    assert draw_panel(obj).count(("operator", "muslin.bake")) == 1     # finished: Bake, no Resume
    bpy.context.scene.frame_end = 5
    assert draw_panel(obj).count(("operator", "muslin.bake")) == 2     # Bake and Resume
    assert run(bpy.ops.muslin.bake, obj, resume=True) == {"FINISHED"}
    assert obj.muslin.baked_frame_end == 5 and read_pc2(bm.resolve_cache_path(obj.muslin.baked_filepath))[0].shape[0] == 5


def test_disable_frees_the_bake():
    obj, _ = make_grid(subdivisions=2)
    configure(obj, 1, 2)
    assert run(bpy.ops.muslin.bake, obj) == {"FINISHED"}
    assert ("label", "Baked frames 1-2") in draw_panel(obj)
    path = bm.resolve_cache_path(obj.muslin.baked_filepath)
    assert run(bpy.ops.muslin.disable, obj) == {"FINISHED"}
    assert not obj.muslin.enabled and not obj.muslin.is_baked
    assert "Muslin Cache" not in obj.modifiers and not os.path.exists(path)


def test_pins_follow_the_object_animation():
    obj, pinned = make_grid(subdivisions=6, rotation=(0, 0, 0), scale=(1, 1, 1), location=(0, 0, 1))
    configure(obj, 1, 6)
    obj.keyframe_insert("location", frame=1)
    obj.location = (0.5, 0.0, 1.2)
    obj.keyframe_insert("location", frame=6)
    bpy.context.scene.frame_set(1)
    local = np.array([v.co for v in obj.data.vertices])
    assert run(bpy.ops.muslin.bake, obj) == {"FINISHED"}
    scene = bpy.context.scene
    for frame in (3, 6):
        scene.frame_set(frame)
        world, _ = world_mesh(obj)
        np.testing.assert_allclose(world[pinned], local[pinned] + np.array(obj.location), atol=2e-6)


def test_blender_unit_scale_converts_to_metres():
    obj, pinned = make_grid(subdivisions=4, rotation=(0, 0, 0), scale=(1, 1, 1), location=(0, 0, 0))
    configure(obj, 1, 4)
    bpy.context.scene.unit_settings.scale_length = 0.5                  # 1 Blender unit = 0.5 m
    start_world, tris = world_mesh(obj)
    assert run(bpy.ops.muslin.bake, obj) == {"FINISHED"}
    bpy.context.scene.frame_set(4)
    world, _ = world_mesh(obj)
    expected = reference_run(0.5 * start_world, tris, pinned, 4, soft=soft_row(obj), uv=loop_uvs(obj))[-1]
    np.testing.assert_allclose(0.5 * world, expected, rtol=0, atol=2e-6)


# --- bad input: reports naming the object and the fix, never tracebacks ----------------------------

def report_of(op, obj):
    with pytest.raises(RuntimeError) as info:   # bpy.ops turns an ERROR report into RuntimeError
        run(op, obj)
    message = str(info.value)
    assert message.startswith("Error: Muslin:") and "Traceback" not in message, message
    return message


def test_non_mesh_object_is_reported():
    bpy.ops.curve.primitive_bezier_curve_add()
    curve = bpy.context.active_object
    curve.name = "Rope"
    for op in (bpy.ops.muslin.enable, bpy.ops.muslin.bake):
        message = report_of(op, curve)
        assert "'Rope' is a Curve object, not a mesh" in message and "Convert > Mesh" in message


def test_mesh_without_faces_is_reported():
    mesh = bpy.data.meshes.new("Points")
    mesh.from_pydata([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [(0, 1)], [])
    obj = bpy.data.objects.new("Points", mesh)
    bpy.context.scene.collection.objects.link(obj)
    message = report_of(bpy.ops.muslin.bake, obj)
    assert "'Points' has no faces" in message and "Add faces" in message
    assert "Muslin Cache" not in obj.modifiers


def test_missing_pin_group_is_reported():
    obj, _ = make_grid(subdivisions=2, pin_row=False)
    configure(obj, 1, 3, pin_group="pins")
    message = report_of(bpy.ops.muslin.bake, obj)
    assert "'Sheet' has no vertex group 'pins'" in message and "Pin Group" in message
    assert not obj.muslin.is_baked and "Muslin Cache" not in obj.modifiers


def test_loose_vertices_are_reported():
    obj, _ = make_grid(subdivisions=2, pin_row=False)
    configure(obj, 1, 3, pin_group="")
    obj.data.vertices.add(1)
    obj.data.update()
    message = report_of(bpy.ops.muslin.bake, obj)
    assert "'Sheet' has 1 loose vertices" in message and "Delete Loose" in message


def test_a_failed_rebake_keeps_the_previous_bake():
    obj, _ = make_grid(subdivisions=3)
    configure(obj, 1, 3)
    scene = bpy.context.scene
    scene.frame_current = 2
    assert run(bpy.ops.muslin.bake, obj) == {"FINISHED"}
    path = bm.resolve_cache_path(obj.muslin.baked_filepath)
    obj.muslin.pin_group = "gone"
    report_of(bpy.ops.muslin.bake, obj)
    obj.muslin.pin_group = "pin"
    obj.data.vertices.add(1)                                          # fails after reading the mesh
    obj.data.update()
    report_of(bpy.ops.muslin.bake, obj)
    modifier = obj.modifiers["Muslin Cache"]
    assert modifier.show_viewport and modifier.show_render and os.path.isfile(path) and obj.muslin.is_baked
    assert scene.frame_current == 2


def test_poll_without_an_active_object():
    assert not bpy.ops.muslin.bake.poll()


# --- the packaged extension ----------------------------------------------------------------------

@pytest.mark.parametrize("builder", [[], ["--no-blender"]], ids=["blender_builder", "direct_zip"])
def test_extension_package_installs_and_bakes(tmp_path, builder):
    """build_extension.py's zip (Blender's builder, or written directly where there is no Blender)
    installs with Blender's extension installer and its bake runs."""
    out = tmp_path / "dist"
    subprocess.run([sys.executable, str(REPO_ROOT / "tools" / "build_extension.py"), "--no-wheels", "--output-dir", str(out),
                    *builder], check=True, capture_output=True, text=True)
    (package,) = out.glob("muslin-*.zip")
    script = textwrap.dedent(f"""
        import json, bpy
        bpy.ops.extensions.package_install_files(filepath={str(package)!r}, repo="user_default",
                                                 enable_on_install=True)
        bpy.ops.mesh.primitive_grid_add(x_subdivisions=3, y_subdivisions=3)
        ob = bpy.context.active_object
        bpy.context.scene.frame_end = 3
        ob.muslin.cache_path = {str(tmp_path / "c.pc2")!r}
        bpy.context.scene.muslin.threads = 1
        with bpy.context.temp_override(active_object=ob, object=ob):
            result = bpy.ops.muslin.bake()
        print(json.dumps({{"addons": list(bpy.context.preferences.addons.keys()), "result": list(result)}}))
    """)
    env = dict(os.environ, BLENDER_USER_RESOURCES=str(tmp_path / "user"))
    proc = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-3000:]
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    assert "bl_ext.user_default.muslin" in report["addons"] and report["result"] == ["FINISHED"]
    assert read_pc2(tmp_path / "c.pc2")[0].shape == (3, 16, 3)


def _build_extension_module():
    import importlib.util

    spec = importlib.util.spec_from_file_location("build_extension", REPO_ROOT / "tools" / "build_extension.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_extension_build_without_its_build_requirements_says_what_to_install(tmp_path):
    """A Python without scikit-build-core (a fresh venv) and --no-build-isolation: a message naming
    the missing packages and the pip command, not pip's raw ModuleNotFoundError."""
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(tmp_path / "venv")], check=True)
    fresh = tmp_path / "venv" / "bin" / "python"
    proc = subprocess.run([sys.executable, str(REPO_ROOT / "tools" / "build_extension.py"), "--python", str(fresh),
                           "--no-build-isolation", "--output-dir", str(tmp_path / "dist")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode != 0 and "Traceback" not in proc.stderr and "ModuleNotFoundError" not in proc.stderr
    assert "lacks the build requirements scikit-build-core, pybind11, cmeel-eigen cmeel-metis" in proc.stderr
    assert f"{fresh} -m pip install scikit-build-core pybind11 cmeel-eigen cmeel-metis" in proc.stderr
    assert "drop --no-build-isolation" in proc.stderr


def test_a_manylinux_wheel_makes_a_linux_x64_extension():
    tool = _build_extension_module()
    assert tool.blender_platforms("muslin-0.1.0-cp311-cp311-manylinux_2_34_x86_64.whl") == {"linux-x64"}
    manifest = tool.staged_manifest('id = "muslin"\n\n[permissions]\nfiles = "x"\n',
                                    ["muslin-0.1.0-cp311-cp311-manylinux_2_34_x86_64.whl"])
    assert 'platforms = ["linux-x64"]' in manifest.split("[permissions]")[0]
