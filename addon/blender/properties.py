"""Per-object Muslin settings: ``Object.muslin``."""

from __future__ import annotations

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty, StringProperty

# Presets listed in docs/API.md; used only when the engine cannot be imported, so that the panel
# still draws and Bake can report what is wrong.
_FALLBACK_PRESETS = ("cotton", "silk", "denim", "jersey", "leather")
DEFAULT_PRESET = "cotton"

QUALITY_ITEMS = (
    ("DRAFT", "Draft", "Loose solver tolerance (1e-3): fastest, for blocking out"),
    ("STANDARD", "Standard", "Solver tolerance 1e-5"),
    ("HIGH", "High", "Tight solver tolerance (1e-7): slowest, for final bakes"),
)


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


class MuslinObjectSettings(bpy.types.PropertyGroup):
    enabled: BoolProperty(name="Muslin Cloth", description="Simulate this mesh as Muslin cloth", default=False)
    material: EnumProperty(name="Material", description="Fabric preset (physical units)",
                           items=_MATERIAL_ITEMS, default=_MATERIAL_DEFAULT)
    pin_group: StringProperty(
        name="Pin Group",
        description="Vertex group whose vertices are pinned: they follow the mesh's animation instead of "
        "being simulated (empty: nothing pinned)",
        default="",
    )
    pin_threshold: FloatProperty(
        name="Pin Weight",
        description="Minimum weight in the pin group for a vertex to be pinned",
        default=0.5, min=0.001, max=1.0, subtype="FACTOR",
    )
    use_scene_frame_rate: BoolProperty(
        name="Scene Frame Rate", description="Simulate at the scene's frame rate", default=True)
    frame_rate: FloatProperty(
        name="Frame Rate", description="Simulated frames per second when not using the scene's frame rate",
        default=24.0, min=1.0, max=1000.0, unit="NONE",
    )
    substeps: IntProperty(
        name="Substeps", description="Simulation steps per frame (more: stabler, slower)",
        default=10, min=1, max=1000,
    )
    quality: EnumProperty(name="Quality", description="Linear solver accuracy", items=QUALITY_ITEMS,
                          default="STANDARD")
    threads: IntProperty(name="Threads", description="Engine threads (0: all cores)", default=0, min=0, max=1024)
    cache_path: StringProperty(
        name="Cache Path",
        description="PC2 file to bake to (empty: //muslin/<blend name>/<object>.pc2 next to the saved "
        ".blend, or the system temp folder for unsaved files)",
        default="", subtype="FILE_PATH", options=_PATH_OPTIONS,
    )
    is_baked: BoolProperty(name="Baked", description="A bake is loaded on this object", default=False)
    baked_filepath: StringProperty(name="Baked File", description="The PC2 file of the current bake",
                                   default="", subtype="FILE_PATH", options=_PATH_OPTIONS)
    baked_frame_start: IntProperty(name="Baked Start", default=0)
    baked_frame_end: IntProperty(name="Baked End", default=0)


classes = (MuslinObjectSettings,)


def register() -> None:
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.Object.muslin = PointerProperty(type=MuslinObjectSettings, name="Muslin")


def unregister() -> None:
    del bpy.types.Object.muslin
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
