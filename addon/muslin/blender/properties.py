"""Muslin settings: per object (``Object.muslin``: cloth or collider, material, pins, cache) and per
scene (``Scene.muslin``: the solver settings of the scene's one simulator)."""

from __future__ import annotations

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty, StringProperty

# Presets listed in docs/API.md; used only when the engine cannot be imported, so that the panel
# still draws and Bake can report what is wrong.
_FALLBACK_PRESETS = ("cotton", "silk", "denim", "jersey", "leather")
DEFAULT_PRESET = "cotton"

QUALITY_ITEMS = (
    ("DRAFT", "Draft", "1/48 s steps, solver tolerance 1e-3, 2 collision passes: fastest, for blocking out"),
    ("STANDARD", "Standard", "1/72 s steps, solver tolerance 1e-4, 4 collision passes"),
    ("HIGH", "High", "1/240 s steps, solver tolerance 1e-6, 8 collision passes: slowest, for final bakes"),
)


def _engine_default(read):
    """A setting's default from the engine (muslin.simulation), so it is stated once; 0 when the
    engine cannot be imported, where Bake reports that and never reads the value."""
    try:
        from muslin import simulation  # the engine's wheel (the extension ships it under ./wheels)
    except ImportError:
        return 0.0
    return read(simulation)


def material_preset_names() -> tuple[str, ...]:
    try:
        import muslin

        names = tuple(muslin.material_presets())
    except ImportError:
        names = ()
    return names or _FALLBACK_PRESETS


def _material_items() -> list[tuple[str, str, str]]:
    return [(name, name.replace("_", " ").title(), f"Muslin's '{name}' material preset")
            for name in material_preset_names()]


# Built once, when the add-on loads: a static enum stores the preset's name in the .blend, where
# an items callback would store its position in a list that may change between versions.
_MATERIAL_ITEMS = _material_items()
_MATERIAL_DEFAULT = DEFAULT_PRESET if any(i[0] == DEFAULT_PRESET for i in _MATERIAL_ITEMS) else _MATERIAL_ITEMS[0][0]

# Paths may be "//"-relative to the .blend; Blender 4.5+ wants string properties to say so (else it
# warns on every assignment), and older versions do not know the option.
_PATH_OPTIONS = ({"PATH_SUPPORTS_BLEND_RELATIVE"}
                 if "is_path_supports_blend_relative" in bpy.types.Property.bl_rna.properties else set())


# Custom-material defaults: the engine's cotton (docs/API.md), repeated here so the panel draws
# without the engine.
_CUSTOM_DEFAULTS = {"density_kg_m2": 0.15, "sheet_thickness_m": 3.2e-4, "youngs_modulus_pa": 6.25e6,
                    "poisson_ratio": 0.24, "bending_stiffness_n_m": 1.2e-5, "damping_s": 1e-3}


class MuslinObjectSettings(bpy.types.PropertyGroup):
    enabled: BoolProperty(name="Muslin Cloth", description="Simulate this mesh as Muslin cloth", default=False)
    material_source: EnumProperty(
        name="Material Source", description="Use a fabric preset or your own values",
        items=(("PRESET", "Preset", "A named fabric preset"), ("CUSTOM", "Custom", "Your own physical values")),
        default="PRESET")
    material: EnumProperty(name="Material", description="Fabric preset (physical units)",
                           items=_MATERIAL_ITEMS, default=_MATERIAL_DEFAULT)
    density_kg_m2: FloatProperty(name="Density (kg/m²)", description="Mass per area",
                                 default=_CUSTOM_DEFAULTS["density_kg_m2"], min=1e-4, max=100.0, precision=4)
    sheet_thickness_m: FloatProperty(name="Sheet Thickness (m)", description="Fabric thickness (membrane model)",
                                     default=_CUSTOM_DEFAULTS["sheet_thickness_m"], min=1e-6, max=0.1, precision=5)
    youngs_modulus_pa: FloatProperty(name="Young's Modulus (Pa)", description="In-plane stiffness",
                                     default=_CUSTOM_DEFAULTS["youngs_modulus_pa"], min=1.0, max=1e12)
    poisson_ratio: FloatProperty(name="Poisson Ratio", default=_CUSTOM_DEFAULTS["poisson_ratio"], min=0.0, max=0.49)
    bending_stiffness_n_m: FloatProperty(name="Bending (N·m)", description="Bending stiffness",
                                        default=_CUSTOM_DEFAULTS["bending_stiffness_n_m"], min=0.0, max=10.0,
                                        precision=7)
    damping_s: FloatProperty(name="Damping (s)", description="Stiffness-proportional damping",
                             default=_CUSTOM_DEFAULTS["damping_s"], min=0.0, max=1.0, precision=5)
    orthotropic: BoolProperty(
        name="Orthotropic", description="Set warp, weft and shear stiffness apart (woven fabrics); off: isotropic "
        "from Young's modulus and Poisson ratio", default=False)
    warp_stiffness_n_m: FloatProperty(name="Warp (N/m)", description="E*h along the warp (the UV map's U axis)",
                                      default=2.0e3, min=1e-3, max=1e7)
    weft_stiffness_n_m: FloatProperty(name="Weft (N/m)", description="E*h along the weft (the UV map's V axis)",
                                      default=2.0e3, min=1e-3, max=1e7)
    shear_stiffness_n_m: FloatProperty(name="Shear (N/m)", description="In-plane shear stiffness G*h",
                                       default=1.0e2, min=1e-3, max=1e7)
    use_strain_limit: BoolProperty(
        name="Strain Limit", description="Give this material a strain limit of its own (off: the engine's 10%)",
        default=False)
    strain_limit: FloatProperty(name="Limit", description="Largest edge stretch kept after each step "
                                "(0.1: 10%; the presets: wovens 0.1, jersey 0.2)", default=0.1, min=0.0, max=10.0,
                                subtype="FACTOR", precision=3)
    use_air_drag: BoolProperty(
        name="Air Drag", description="Give this material air drag of its own, along the surface normal and in "
        "its plane (off: the engine's isotropic default; the presets carry none). The scene's Override Air Drag, "
        "when on, replaces it", default=False)
    drag_normal_n_s_m3: FloatProperty(
        name="Normal (N·s/m³)", description="Air drag against motion along the surface normal: force per cloth "
        "area per speed through the air", default=0.5, min=0.0, max=1e4, precision=3)
    drag_tangential_n_s_m3: FloatProperty(
        name="Tangential (N·s/m³)", description="Air drag against motion in the surface's plane (sliding "
        "edgewise through the air; usually far below the normal drag)", default=0.05, min=0.0, max=1e4,
        precision=3)
    warp_from_uv: BoolProperty(
        name="Warp from UV Map", description="The fabric's warp runs along the active UV map's U axis, as a "
        "sewing pattern's grain line (off, or without a UV map: along world X projected onto each face); "
        "used by orthotropic materials (the presets are)", default=True)
    self_collision: BoolProperty(
        name="Self Collision", description="Keep this cloth from passing through itself and the other cloths "
        "(off: it takes part in no cloth-cloth contact; the contact distance is the largest of the cloths')",
        default=True)
    self_contact_distance_m: FloatProperty(
        name="Self Contact Distance (m)", description="Distance cloth-cloth contacts keep, in metres",
        default=_engine_default(lambda s: s.default_setting("self_contact_distance_m")),
        min=1e-4, max=0.1, precision=4)
    use_cloth_friction: BoolProperty(
        name="Cloth Friction", description="Give this cloth a friction of its own: a collider contact then uses "
        "the geometric mean of the cloth's and the collider's friction, a contact with another cloth (or itself) "
        "the geometric mean of the two cloths' (off: the collider's alone, and no friction against cloth)",
        default=False)
    cloth_friction: FloatProperty(name="Friction", description="Coulomb friction of this cloth against colliders "
                                  "and other cloths (with each, the geometric mean of the two coefficients; "
                                  "a cloth without Cloth Friction counts as 0, so cloth on it slides freely)",
                                  default=_engine_default(lambda s: s.collider_default("friction")), min=0.0,
                                  max=10.0)
    pin_strength: FloatProperty(
        name="Pin Strength", description="Multiplies the pin group's weights; a vertex stays pinned while "
        "weight x strength >= Pin Weight. Keyframe it down to release pins during a bake",
        default=1.0, min=0.0, max=1.0, subtype="FACTOR", options={"ANIMATABLE"})
    pressure_pa: FloatProperty(
        name="Pressure (Pa)", description="Gauge pressure inside a closed cloth (pillows, balloons): pushes each "
        "face along its normal (outward when the normals point out); 0: none", default=0.0, min=-1e5, max=1e5)
    sewing: BoolProperty(
        name="Sewing", description="Loose edges (edges in no face) between this mesh's panels are seams, as "
        "Blender's sewing springs: they pull the panels together and weld them into one mesh once closed",
        default=True)
    seam_stiffness_n_m: FloatProperty(
        name="Seam Strength (N/m)", description="Spring pulling each sewn vertex pair together while a seam is "
        "open, N/m", default=_engine_default(lambda s: s.DEFAULT_SEAM_STIFFNESS_N_M), min=1e-3, max=1e6)
    collision_collection: PointerProperty(
        type=bpy.types.Collection, name="Collision Collection",
        description="Only the Muslin colliders in this collection (or its child collections) collide with "
        "this cloth; it passes through the others (empty: all the scene's colliders)")
    is_collider: BoolProperty(name="Muslin Collider", description="Cloth collides with this mesh, read from "
                              "the evaluated (animated, deformed) mesh every frame", default=False)
    collider_contact_distance_m: FloatProperty(
        name="Contact Distance (m)", description="Distance cloth keeps from this surface, in metres",
        default=_engine_default(lambda s: s.collider_default("contact_distance_m")), min=1e-4, max=0.1, precision=4)
    collider_friction: FloatProperty(name="Friction", description="Coulomb friction between cloth and this "
                                     "collider", default=_engine_default(lambda s: s.collider_default("friction")),
                                     min=0.0, max=10.0)
    collider_one_sided: BoolProperty(
        name="One-Sided", description="Only the front of the faces (the side their normals point to) pushes "
        "cloth: cloth just behind a face is pushed out to its front, cloth coming from behind passes through "
        "(open avatar meshes)", default=False)
    pin_group: StringProperty(
        name="Pin Group",
        description="Vertex group whose vertices are pinned: they follow the mesh's animation instead of "
        "being simulated (empty: nothing pinned)",
        default="",
    )
    rest_shape_key: StringProperty(
        name="Rest Shape Key",
        description="Shape key whose shape is the cloth's rest shape (unstretched and unbent), e.g. Basis "
        "under a Drape; the bake starts from the evaluated mesh (empty: the first frame's shape is the rest)",
        default="",
    )
    pin_threshold: FloatProperty(
        name="Pin Weight",
        description="Minimum weight (times Pin Strength) in the pin group for a vertex to be pinned exactly; "
        "lower weights are soft pins (see Soft Pins)",
        default=0.5, min=0.001, max=1.0, subtype="FACTOR",
    )
    soft_pins: BoolProperty(
        name="Soft Pins",
        description="Vertices of the pin group below Pin Weight (weight x strength above 0) are held by a goal "
        "spring toward their pinned position, of stiffness weight x strength x Pin Stiffness, inside the "
        "solver (off: they are free)",
        default=True,
    )
    pin_stiffness_n_m: FloatProperty(
        name="Pin Stiffness (N/m)",
        description="Spring of a soft pin at weight 1, per vertex: a vertex of weight w is held by w x this "
        "(a vertex of mass m hangs m g / (w x this) below its pinned position)",
        default=_engine_default(lambda s: s.DEFAULT_PIN_STIFFNESS_N_M), min=1e-3, max=1e6, precision=3,
    )
    membrane_group: StringProperty(
        name="Stiffness Group", description="Vertex group scaling the stretch (membrane) stiffness: "
        "factor 1 + weight x (Stiffness at 1 - 1) per triangle, from its corners' mean (empty: none)", default="")
    membrane_factor: FloatProperty(
        name="Stiffness at Weight 1", description="Membrane stiffness factor where the Stiffness Group's "
        "weight is 1 (vertices outside the group keep the material's)", default=5.0, min=0.0, max=1000.0)
    bending_group: StringProperty(
        name="Bending Group", description="Vertex group scaling the bending stiffness: factor "
        "1 + weight x (Bending at 1 - 1) per vertex (empty: none)", default="")
    bending_factor: FloatProperty(
        name="Bending at Weight 1", description="Bending stiffness factor where the Bending Group's weight "
        "is 1, e.g. 10 for a stiff collar or 0.1 for a soft fold line", default=10.0, min=0.0, max=1000.0)
    mass_group: StringProperty(
        name="Mass Group", description="Vertex group scaling the vertex masses: factor "
        "1 + weight x (Mass at 1 - 1) per vertex, e.g. a weighted hem (empty: none)", default="")
    mass_factor: FloatProperty(
        name="Mass at Weight 1", description="Mass factor where the Mass Group's weight is 1",
        default=2.0, min=0.001, max=1000.0)
    shrink_group: StringProperty(
        name="Shrink Group", description="Vertex group scaling the rest lengths (shrink below 1, extend "
        "above): factor 1 + weight x (Rest Length at 1 - 1) per triangle, e.g. a waistband (empty: none)",
        default="")
    shrink_factor: FloatProperty(
        name="Rest Length at Weight 1", description="Rest length factor where the Shrink Group's weight is 1: "
        "0.9 makes it rest 10% shorter, 1.1 10% longer", default=0.9, min=0.25, max=4.0)
    cache_path: StringProperty(
        name="Cache Path",
        description="PC2 file to bake to (empty: //muslin/<blend>/<scene>/<object>.pc2 next to the saved "
        ".blend, or the system temp folder for unsaved files, moved next to the file when it is saved)",
        default="", subtype="FILE_PATH", options=_PATH_OPTIONS,
    )
    is_baked: BoolProperty(name="Baked", description="A bake is loaded on this object", default=False)
    baked_filepath: StringProperty(name="Baked File", description="The PC2 file of the current bake",
                                   default="", subtype="FILE_PATH", options=_PATH_OPTIONS)
    baked_id: StringProperty(name="Bake Id", description="Identity of the current bake, also written beside "
                             "its cache (<cache>.json): a cache holding another bake is refused", default="")
    baked_frame_start: IntProperty(name="Baked Start", default=0)
    baked_frame_end: IntProperty(name="Baked End", default=0)


class MuslinSceneSettings(bpy.types.PropertyGroup):
    """The scene's solver settings: every cloth of a scene bakes in one simulator, so timing and
    accuracy belong to the scene (Properties > Scene > Muslin), not to whichever cloth is active."""

    use_scene_frame_rate: BoolProperty(
        name="Scene Frame Rate", description="Simulate at the scene's frame rate", default=True)
    frame_rate: FloatProperty(
        name="Frame Rate", description="Simulated frames per second when not using the scene's frame rate",
        default=24.0, min=1.0, max=1000.0, unit="NONE",
    )
    substeps: IntProperty(
        name="Substeps",
        description="Simulation steps per frame (more: stabler, slower); 0: the Quality's step (Standard: 1/72 s)",
        default=0, min=0, max=1000,
    )
    quality: EnumProperty(name="Quality", description="Time step, solver accuracy and collision passes", items=QUALITY_ITEMS,
                          default="STANDARD")
    threads: IntProperty(name="Threads", description="Engine threads (0: all cores)", default=0, min=0, max=1024)
    override_air_drag: BoolProperty(
        name="Override Air Drag", description="One isotropic air drag for every cloth of the scene, replacing "
        "each material's (off: per material, each cloth's own Air Drag, else the engine's default)",
        default=False)
    air_drag: FloatProperty(
        name="Air Drag (N·s/m³)", description="With Override Air Drag: linear air drag of every cloth, force per "
        "cloth area per speed through still air, the same along the normal and in the plane",
        default=_engine_default(lambda s: s.default_setting("air_drag")), min=0.0, max=1000.0, precision=3)
    self_contact_stiffness: FloatProperty(
        name="Cloth Contact Stiffness",
        description="Cloth-cloth contact springs inside the step, per pair's effective mass over the step squared "
                    "(softer: a layer sinks deeper into the contact distance; 0: stopping impulses alone, and a layer "
                    "lying on a layer never comes to rest)",
        default=_engine_default(lambda s: s.default_setting("self_contact_stiffness")), min=0.0, max=1000.0,
        precision=1)
    untangle: BoolProperty(
        name="Untangle",
        description="Cloth that starts through a collider or through cloth is moved clean before the first frame "
                    "(its rest shape and pins kept); off: such a start is refused",
        default=True)


classes = (MuslinObjectSettings, MuslinSceneSettings)


def register() -> None:
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.Object.muslin = PointerProperty(type=MuslinObjectSettings, name="Muslin")
    bpy.types.Scene.muslin = PointerProperty(type=MuslinSceneSettings, name="Muslin")


def unregister() -> None:
    del bpy.types.Scene.muslin
    del bpy.types.Object.muslin
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
