"""The Muslin panel in Properties > Physics."""

from __future__ import annotations

import os

import bpy
from bpy.types import Panel


# Text-field placeholders are recent; older Blenders just show an empty field.
_PLACEHOLDER = ({"placeholder": "Automatic"}
                if "placeholder" in bpy.types.UILayout.bl_rna.functions["prop"].parameters else {})


class MUSLIN_PT_cloth(Panel):
    bl_idname = "MUSLIN_PT_cloth"
    bl_label = "Muslin Cloth"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "physics"

    @classmethod
    def poll(cls, context):
        obj = context.object
        return obj is not None and obj.type == "MESH"

    def draw(self, context):
        layout = self.layout
        obj = context.object
        settings = obj.muslin
        if settings.is_collider:
            layout.use_property_split = True
            layout.use_property_decorate = False
            layout.operator("muslin.collider_disable", icon="X")
            col = layout.column()
            col.prop(settings, "collider_contact_distance_m")
            col.prop(settings, "collider_friction")
            col.prop(settings, "collider_one_sided")
            return
        if not settings.enabled:
            row = layout.row(align=True)
            row.operator("muslin.enable", icon="MOD_CLOTH")
            row.operator("muslin.collider_enable", icon="MOD_PHYSICS")
            return
        layout.use_property_split = True
        layout.use_property_decorate = False
        layout.operator("muslin.disable", icon="X")
        col = layout.column()
        col.prop(settings, "material_source")
        if settings.material_source == "CUSTOM":
            for name in ("density_kg_m2", "sheet_thickness_m", "youngs_modulus_pa", "poisson_ratio",
                         "bending_stiffness_n_m", "damping_s"):
                col.prop(settings, name)
            col.prop(settings, "orthotropic")
            if settings.orthotropic:
                for name in ("warp_stiffness_n_m", "weft_stiffness_n_m", "shear_stiffness_n_m"):
                    col.prop(settings, name)
            row = col.row(align=True)
            row.prop(settings, "use_strain_limit")
            sub = row.row()
            sub.active = settings.use_strain_limit
            sub.prop(settings, "strain_limit")
        else:
            col.prop(settings, "material")
        row = col.row(align=True)
        row.prop(settings, "use_air_drag")
        sub = row.column(align=True)
        sub.active = settings.use_air_drag and not context.scene.muslin.override_air_drag
        sub.prop(settings, "drag_normal_n_s_m3")
        sub.prop(settings, "drag_tangential_n_s_m3")
        col.prop(settings, "warp_from_uv")
        col.prop(settings, "pressure_pa")
        row = col.row(align=True)
        row.prop(settings, "sewing")
        sub = row.row()
        sub.active = settings.sewing
        sub.prop(settings, "seam_stiffness_n_m")
        col.operator("muslin.sew", icon="AUTOMERGE_OFF")
        col.prop(settings, "collision_collection")
        col.prop(settings, "self_collision")
        col.prop(settings, "self_contact_distance_m")
        row = col.row(align=True)
        row.prop(settings, "use_cloth_friction")
        sub = row.row()
        sub.active = settings.use_cloth_friction
        sub.prop(settings, "cloth_friction")
        if obj.data.shape_keys is not None:
            col.prop_search(settings, "rest_shape_key", obj.data.shape_keys, "key_blocks", text="Rest Shape Key")
        else:
            col.prop(settings, "rest_shape_key")
        col.prop_search(settings, "pin_group", obj, "vertex_groups", text="Pin Group")
        sub = col.column()
        sub.active = bool(settings.pin_group)
        sub.prop(settings, "pin_threshold")
        sub.prop(settings, "pin_strength")
        sub.prop(settings, "soft_pins")
        stiffness = sub.row()
        stiffness.active = settings.soft_pins
        stiffness.prop(settings, "pin_stiffness_n_m")
        # Vertex-group maps: each scales the material by 1 + weight x (factor - 1).
        for prefix in ("membrane", "bending", "mass", "shrink"):
            col.prop_search(settings, f"{prefix}_group", obj, "vertex_groups")
            factor = col.row()
            factor.active = bool(getattr(settings, f"{prefix}_group"))
            factor.prop(settings, f"{prefix}_factor")

        solver = context.scene.muslin
        substeps = f"{solver.substeps} substeps" if solver.substeps else "substeps from quality"
        layout.label(text=f"Solver: {substeps}, {solver.quality.title()} "
                          "(Scene Properties > Muslin)", icon="SCENE_DATA")
        col = layout.column()
        col.prop(settings, "cache_path", **_PLACEHOLDER)

        layout.operator("muslin.drape", icon="MOD_CLOTH")
        row = layout.row(align=True)
        row.operator("muslin.bake", icon="PHYSICS")
        # Resume: a bake that stopped before the end of the frame range and left its checkpoint.
        from muslin.checkpoint import checkpoint_path  # the engine package, loaded once the add-on is used

        if (settings.is_baked and settings.baked_frame_end < context.scene.frame_end
                and os.path.isfile(checkpoint_path(bpy.path.abspath(settings.baked_filepath)))):
            row.operator("muslin.bake", text="Resume", icon="PLAY").resume = True
        row.operator("muslin.free_bake", icon="TRASH")
        if settings.is_baked:
            from .baking import cache_problem

            problem = cache_problem(obj)
            if problem is not None:
                layout.label(text=problem.removeprefix("Muslin: "), icon="ERROR")
            else:
                layout.label(text=f"Baked frames {settings.baked_frame_start}-{settings.baked_frame_end}",
                             icon="CHECKMARK")
            layout.operator("muslin.export", icon="EXPORT")


class MUSLIN_PT_scene(Panel):
    """The scene's solver settings, shared by all its cloths (one simulator per scene)."""

    bl_idname = "MUSLIN_PT_scene"
    bl_label = "Muslin"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "scene"

    @classmethod
    def poll(cls, context):
        return context.scene is not None

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        settings = context.scene.muslin
        col = layout.column(heading="Timing")
        col.prop(settings, "use_scene_frame_rate")
        sub = col.column()
        sub.active = not settings.use_scene_frame_rate
        sub.prop(settings, "frame_rate")
        col.prop(settings, "substeps")
        col.prop(settings, "quality")
        col.prop(settings, "threads")
        forces = layout.column(heading="Forces")
        forces.prop(settings, "override_air_drag")
        sub = forces.column()
        sub.active = settings.override_air_drag
        sub.prop(settings, "air_drag")
        layout.column(heading="Collisions").prop(settings, "self_contact_stiffness")
        layout.prop(settings, "untangle")
        row = layout.row(align=True)
        row.operator("muslin.bake", text="Bake Scene", icon="PHYSICS")
        row.operator("muslin.bake", text="Bake All Scenes", icon="SCENE_DATA").all_scenes = True


classes = (MUSLIN_PT_cloth, MUSLIN_PT_scene)


def register() -> None:
    for cls in classes:
        bpy.utils.register_class(cls)


def unregister() -> None:
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
