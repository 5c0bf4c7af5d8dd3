"""Vertex-group maps and soft pins in the add-on (issue 14, items 4 and 7), in real Blender (bpy):
a pin group below Pin Weight holds with the spring it should, each map group reaches the engine as
1 + weight (factor - 1) and changes what it should, and a curved rest shape key keeps its curvature."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

import muslin  # noqa: E402
from muslin import blender_mapping as bm  # noqa: E402
from muslin.cache import read_pc2  # noqa: E402

pytestmark = pytest.mark.usefixtures("addon")
G = 9.81


def baking():
    return sys.modules["muslin_blender_addon.baking"]


def run(op, obj, **kwargs):
    with bpy.context.temp_override(active_object=obj, object=obj):
        return op(**kwargs)


def mesh_object(name, verts, faces):
    mesh = bpy.data.meshes.new(name)
    mesh.from_pydata([tuple(v) for v in verts], [], [tuple(f) for f in faces])
    obj = bpy.data.objects.new(name, mesh)
    bpy.context.scene.collection.objects.link(obj)
    return obj


def grid(name, nx, ny, width, height, z=0.0):
    """A flat nx x ny vertex grid in z = ``z``; vertex (i, j) = j * nx + i."""
    verts = [(width * i / (nx - 1), height * j / (ny - 1), z) for j in range(ny) for i in range(nx)]
    faces = [(j * nx + i, j * nx + i + 1, (j + 1) * nx + i + 1, (j + 1) * nx + i)
             for j in range(ny - 1) for i in range(nx - 1)]
    return mesh_object(name, verts, faces)


def ring(name, radius=0.05, height=0.03, around=32, rows=4):
    """An open cylinder around z (a waistband)."""
    verts = [(radius * math.cos(2 * math.pi * i / around), radius * math.sin(2 * math.pi * i / around),
              height * j / (rows - 1)) for j in range(rows) for i in range(around)]
    faces = [(j * around + i, j * around + (i + 1) % around, (j + 1) * around + (i + 1) % around,
              (j + 1) * around + i) for j in range(rows - 1) for i in range(around)]
    return mesh_object(name, verts, faces)


def make_cloth(obj, frames, substeps=6, air_drag=None):
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 1, frames
    scene.render.fps, scene.render.fps_base = 24, 1.0
    assert run(bpy.ops.muslin.enable, obj) == {"FINISHED"}
    solver = scene.muslin
    solver.substeps, solver.threads, solver.quality = substeps, 1, "DRAFT"
    if air_drag is not None:
        solver.override_air_drag, solver.air_drag = True, air_drag
    obj.muslin.self_collision = False


def bake(obj):
    assert run(bpy.ops.muslin.bake, obj) == {"FINISHED"}
    return read_pc2(bm.resolve_cache_path(obj.muslin.baked_filepath))[0]


def add_group(obj, name, indices, weight):
    obj.vertex_groups.new(name=name).add([int(i) for i in indices], float(weight), "REPLACE")


def hanging_sheet(weight, pin_stiffness, **mass_group):
    """A 10 x 10 cm sheet hung by its top row (pin group at ``weight``), settled for 2 s."""
    sheet = grid("Sheet", 5, 5, 0.1, 0.1)
    top = np.arange(20, 25)
    add_group(sheet, "pin", top, weight)
    make_cloth(sheet, 48, air_drag=5.0)
    sheet.muslin.pin_group = "pin"
    sheet.muslin.pin_stiffness_n_m = pin_stiffness
    if mass_group:
        add_group(sheet, "heavy", range(25), 1.0)
        sheet.muslin.mass_group, sheet.muslin.mass_factor = "heavy", mass_group["factor"]
    return sheet, top, bake(sheet)


def test_a_pin_group_at_weight_0_3_holds_with_its_spring():
    """Weight 0.3 < Pin Weight 0.5: five soft pins of k = 0.3 x 4 N/m carry the sheet's weight, so
    at rest their mean sag is M g / (5 k) (static balance); with Soft Pins off the sheet falls."""
    sheet, top, cached = hanging_sheet(0.3, 4.0)
    mass = muslin.Material.preset("cotton").density_kg_m2 * 0.1 * 0.1
    expected = mass * G / (5 * 0.3 * 4.0)
    sag = cached[0, top, 2] - cached[-1, top, 2]
    assert sag.mean() == pytest.approx(expected, rel=0.03)
    assert np.abs(cached[-1] - cached[-2]).max() < 1e-4                 # settled
    sheet.muslin.soft_pins = False
    fallen = bake(sheet)
    assert (fallen[0, top, 2] - fallen[-1, top, 2]).min() > 0.3   # falls at its drag terminal speed, 0.29 m/s


def test_a_mass_group_doubles_the_soft_pins_sag():
    _, top, plain = hanging_sheet(0.3, 4.0)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    _, _, heavy = hanging_sheet(0.3, 4.0, factor=2.0)
    sag = [(c[0, top, 2] - c[-1, top, 2]).mean() for c in (plain, heavy)]
    assert sag[1] / sag[0] == pytest.approx(2.0, rel=0.02)


def test_each_map_group_reaches_the_engine_as_one_plus_weight_times_factor_minus_one():
    sheet = grid("Sheet", 4, 4, 0.1, 0.1)
    make_cloth(sheet, 2)
    weights = np.linspace(0.0, 1.0, 16)
    for prefix, factor in (("membrane", 3.0), ("bending", 0.1), ("mass", 2.0), ("shrink", 0.9)):
        group = sheet.vertex_groups.new(name=prefix)
        for i, w in enumerate(weights):
            if w > 0:
                group.add([i], float(w), "REPLACE")
        setattr(sheet.muslin, f"{prefix}_group", prefix)
        setattr(sheet.muslin, f"{prefix}_factor", factor)
    with bpy.context.temp_override(active_object=sheet, object=sheet):
        spec = baking().prepare_bake(bpy.context).bake.cloths[0]
    np.testing.assert_allclose(spec.membrane_scale, 1 + weights * 2.0, rtol=1e-6)
    np.testing.assert_allclose(spec.bending_scale, 1 - weights * 0.9, rtol=1e-6)
    np.testing.assert_allclose(spec.mass_scale, 1 + weights, rtol=1e-6)
    np.testing.assert_allclose(spec.rest_length_scale, 1 - weights * 0.1, rtol=1e-6)
    sheet.muslin.bending_group = "missing"
    with pytest.raises(RuntimeError, match="no vertex group 'missing' \\(Bending Group\\)"):
        run(bpy.ops.muslin.bake, sheet)


@pytest.mark.parametrize("weight, expected", [(1.0, 0.9), (0.5, 0.95)])
def test_a_shrink_group_tightens_a_waistband(weight, expected):
    band = ring("Waistband")
    make_cloth(band, 36, air_drag=3.0)
    bpy.context.scene.use_gravity = False
    add_group(band, "waist", range(len(band.data.vertices)), weight)
    band.muslin.shrink_group, band.muslin.shrink_factor = "waist", 0.9
    cached = bake(band)
    radius = [np.linalg.norm(c[:, :2] - c[:, :2].mean(axis=0), axis=1).mean() for c in (cached[0], cached[-1])]
    assert radius[1] / radius[0] == pytest.approx(expected, abs=0.01)


def cantilever_sag(bending_factor):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    strip = grid("Strip", 13, 5, 0.06, 0.02)
    make_cloth(strip, 36, air_drag=3.0)
    s = strip.muslin
    s.material_source, s.bending_stiffness_n_m = "CUSTOM", 2e-4
    add_group(strip, "clamp", [j * 13 + i for j in range(5) for i in range(2)], 1.0)
    add_group(strip, "soft", range(65), 1.0)
    s.pin_group = "clamp"
    s.bending_group, s.bending_factor = "soft", bending_factor
    cached = bake(strip)
    return cached[0, :, 2].max() - cached[-1, :, 2].min()


def test_a_bending_group_of_a_tenth_sags_a_strip_more():
    stiff, soft = cantilever_sag(1.0), cantilever_sag(0.1)
    assert stiff > 0.0 and 4.0 < soft / stiff <= 10.5


def test_a_curved_rest_shape_key_keeps_its_curvature():
    """A half-cylinder rest key (radius 2 cm) on a mesh that starts flat: without gravity the bake
    curls back to the half cylinder (its bending rest angles are the key's), where a flat rest would
    leave it flat."""
    radius, n_around, n_along = 0.02, 13, 4
    arc = math.pi * radius
    flat = [(arc * i / (n_around - 1), 0.05 * j / (n_along - 1), 0.0) for j in range(n_along) for i in range(n_around)]
    faces = [(j * n_around + i, j * n_around + i + 1, (j + 1) * n_around + i + 1, (j + 1) * n_around + i)
             for j in range(n_along - 1) for i in range(n_around - 1)]
    cloth = mesh_object("Collar", flat, faces)
    make_cloth(cloth, 36, air_drag=1.0)
    bpy.context.scene.use_gravity = False
    s = cloth.muslin
    s.material_source, s.bending_stiffness_n_m, s.damping_s = "CUSTOM", 5e-5, 0.02
    curved = np.array([(radius * math.cos(math.pi * x / arc), y, radius * math.sin(math.pi * x / arc))
                       for x, y, _ in flat])
    baking().bpy_io.write_shape_key(cloth, "Curved", curved)
    cloth.data.shape_keys.key_blocks["Curved"].value = 0.0   # the mesh itself stays flat
    s.rest_shape_key = "Curved"
    cached = bake(cloth)
    np.testing.assert_allclose(cached[0], np.array(flat), atol=1e-6)   # the bake starts flat

    def fit_error(x, reference):
        a, b = x - x.mean(axis=0), reference - reference.mean(axis=0)
        u, _, vt = np.linalg.svd(b.T @ a)
        d = np.sign(np.linalg.det(u @ vt))
        rotation = u @ np.diag([1.0, 1.0, d]) @ vt
        return float(np.linalg.norm(a - b @ rotation, axis=1).max())

    assert fit_error(cached[-1], curved) < 0.1 * radius
    assert fit_error(cached[0], curved) > 0.5 * radius                 # it did have to curl


# --- collision control (issue 14, item 5) ---------------------------------------------------------

def floor_object(name, z, collection=None):
    obj = grid(name, 2, 2, 1.0, 1.0, z=z)
    obj.location = (-0.5, -0.5, 0.0)
    if collection is not None:
        collection.objects.link(obj)
    assert run(bpy.ops.muslin.collider_enable, obj) == {"FINISHED"}
    return obj


def test_a_collider_outside_the_cloths_collision_collection_is_passed_through():
    body = bpy.data.collections.new("Body")
    bpy.context.scene.collection.children.link(body)
    floor_object("High", 0.0)
    floor_object("Low", -0.3, collection=body)
    cloth = grid("Cloth", 5, 5, 0.2, 0.2, z=0.05)
    cloth.location = (-0.1, -0.1, 0.0)
    make_cloth(cloth, 24)
    cloth.muslin.collision_collection = body
    z = bake(cloth)[-1][:, 2]
    assert -0.3 < z.min() and z.max() < -0.28          # through High, resting on Low
    cloth.muslin.collision_collection = None
    z = bake(cloth)[-1][:, 2]
    assert 0.0 < z.min() and z.max() < 0.02            # all colliders: resting on High


def test_cloth_rising_from_behind_passes_a_one_sided_collider():
    bpy.context.scene.gravity = (0.0, 0.0, 9.81)
    ground = floor_object("Floor", 0.0)                # faces +z (counter-clockwise seen from above)
    cloth = grid("Cloth", 5, 5, 0.2, 0.2, z=-0.05)
    cloth.location = (-0.1, -0.1, 0.0)
    make_cloth(cloth, 12)
    assert bake(cloth)[-1][:, 2].max() < 0.0           # two-sided: held below
    ground.muslin.collider_one_sided = True
    assert bake(cloth)[-1][:, 2].min() > 0.05          # one-sided: it came from behind and passed


# --- force fields (issue 14, item 6) --------------------------------------------------------------

def test_a_wind_field_object_blows_the_cloth_along_its_axis():
    cloth = grid("Cloth", 5, 5, 0.2, 0.2, z=0.5)
    add_group(cloth, "pin", [20, 21, 22, 23, 24], 1.0)
    make_cloth(cloth, 16)
    cloth.muslin.pin_group = "pin"
    still = bake(cloth)
    bpy.ops.object.effector_add(type="WIND", rotation=(-math.pi / 2, 0.0, 0.0))   # local +Z -> world +Y
    wind = bpy.context.active_object
    wind.field.strength = 3.0
    blown = bake(cloth)
    assert (blown[-1, :, 1] - still[-1, :, 1]).mean() > 0.01
    wind.rotation_euler = (math.pi / 2, 0.0, 0.0)                               # now towards -Y
    against = bake(cloth)
    assert (against[-1, :, 1] - still[-1, :, 1]).mean() < -0.01


def test_pressure_inflates_a_closed_cloth():
    bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=2, radius=0.1)
    ball = bpy.context.active_object
    make_cloth(ball, 24, air_drag=5.0)
    bpy.context.scene.use_gravity = False
    ball.muslin.pressure_pa = 1000.0
    cached = bake(ball)
    radius = [np.linalg.norm(c - c.mean(axis=0), axis=1).mean() for c in (cached[0], cached[-1])]
    cotton = muslin.Material.preset("cotton")
    a = 1000.0 * 0.1 * (1 - cotton.poisson_ratio) / (2 * cotton.youngs_modulus_pa * cotton.thickness_m)
    assert radius[1] / radius[0] - 1 == pytest.approx(a / (1 - a), rel=0.1)   # membrane theory (tests/sim)
