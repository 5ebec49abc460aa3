"""Properties editor panel (Render tab): settings, Setup / Bake / Remove, last build times."""
import bpy

from .. import names, scene_setup, state


class _RenderTab:
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "render"


def _split(layout):
    # Blender's convention for properties editors: labels left, values right, no keyframe dots.
    layout.use_property_split = True
    layout.use_property_decorate = False
    return layout.column()


class RAYVOLUME_PT_main(_RenderTab, bpy.types.Panel):
    bl_label = "Ray-Volume Fog"

    def draw(self, context):
        s = context.scene.rayvolume
        col = _split(self.layout)
        row = col.row(align=True)
        row.operator("rayvolume.setup", text="Set Up")
        row.operator("rayvolume.remove", text="Remove")
        col.prop(s, "enabled")
        for e in scene_setup.errors(context.scene):
            col.label(text=e, icon="ERROR")


class RAYVOLUME_PT_quality(_RenderTab, bpy.types.Panel):
    bl_label = "Quality"
    bl_parent_id = "RAYVOLUME_PT_main"

    def draw(self, context):
        s = context.scene.rayvolume
        col = _split(self.layout)
        col.prop(s, "quality")
        sub = col.column()
        sub.active = s.quality == "AUTO"
        sub.prop(s, "target_error")
        sub = col.column()
        sub.active = s.quality == "CUSTOM"     # shown greyed otherwise: what Custom would use
        sub.prop(s, "interpolation")
        sub.prop(s, "subgrid")
        sub.prop(s, "resolution_scale")
        col.prop(s, "use_culling")
        col.prop(s, "threads")
        col.prop(s, "memory_budget")


class RAYVOLUME_PT_several(_RenderTab, bpy.types.Panel):
    bl_label = "Several Volumes"
    bl_parent_id = "RAYVOLUME_PT_main"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        s = context.scene.rayvolume
        col = _split(self.layout)
        col.prop(s, "overlap_method")
        sub = col.column()
        sub.active = s.overlap_method == "SLICES"
        sub.prop(s, "slice_spacing")


class RAYVOLUME_PT_bake(_RenderTab, bpy.types.Panel):
    bl_label = "Bake"
    bl_parent_id = "RAYVOLUME_PT_main"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        col = _split(self.layout)
        col.prop(context.scene.rayvolume, "cache_directory")
        col.operator("rayvolume.bake", text="Bake")


class RAYVOLUME_PT_statistics(_RenderTab, bpy.types.Panel):
    bl_label = "Statistics"
    bl_parent_id = "RAYVOLUME_PT_main"
    bl_options = {"DEFAULT_CLOSED"}

    @classmethod
    def poll(cls, context):
        return context.scene.rayvolume.is_setup

    def draw(self, context):
        s = context.scene.rayvolume
        col = self.layout.column()
        col.label(text=f"Last build: reading {s.time_read * 1e3:.1f} ms, core {s.time_core * 1e3:.1f} ms, "
                       f"upload {s.time_upload * 1e3:.1f} ms")
        col.label(text=f"Voxels built: {s.voxels_built} of {s.voxels_total}")
        # What each volume's last build used and why (Quality = Auto decides per volume and frame).
        for vs in sorted(state.of_scene(context.scene, create=False).volumes.values(), key=lambda v: v.name):
            if vs.choice is not None:
                st = vs.last_stats or {}
                ms = 1e3 * float(st.get("core", 0.0))
                col.label(text=f"{vs.name}: {vs.choice.reason} ({ms:.0f} ms)", icon="VOLUME_DATA")
        row = col.row()
        row.operator("rayvolume.compare_cycles")
        if s.compare_psnr > 0.0:
            row.label(text=f"{s.compare_psnr:.1f} dB vs Cycles")
        last = state.of_scene(context.scene, create=False).compositing
        if last is not None:
            col.label(text="Last render: the fog composited without the hull" if last[0]
                      else f"Last render drew the hull: {last[1]}", icon="RENDER_STILL")
        for note in render_cost_notes(context.scene):
            col.label(text=note, icon="INFO")


def render_cost_notes(scene):
    """The user's own settings that make Eevee slow with the ray-volume set up (docs/render-cost.md).
    Where a render has to draw the hull (a blended surface), Eevee updates its shadow maps once more
    per sample; a transparent surface with Transparent Shadows has its shadow re-rendered every
    sample, through the fog compositing once wrapped (opaque ones are wrapped opaque)."""
    if not scene.eevee.use_shadows:
        return []
    notes = []
    world = scene.world
    last = state.of_scene(scene, create=False).compositing
    hull_drawn = last is not None and not last[0]
    if hull_drawn and world is not None and world.use_sun_shadow and world.sun_threshold > 0.0:
        notes.append("Slow: the world's sun shadow (World > Settings > Sun) is updated twice per sample "
                     "with the hull; turn it off if the world has no sun")
    for mat in bpy.data.materials:
        if mat.use_transparent_shadow and mat.node_tree is not None \
                and mat.node_tree.nodes.get(names.PREFIX + "transparent") is not None:
            notes.append(f"Slow: '{mat.name}' has Transparent Shadows (Material > Settings): its shadow "
                         "is re-rendered every sample")
    return notes


class RAYVOLUME_PT_object(bpy.types.Panel):
    bl_label = "Ray-Volume"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "data"

    @classmethod
    def poll(cls, context):
        return context.object is not None and context.object.type == "VOLUME"

    def draw(self, context):
        o = context.object.rayvolume
        col = _split(self.layout)
        col.prop(o, "enabled")
        col.prop(o, "use_override")
        sub = col.column()
        sub.active = o.use_override
        sub.prop(o, "interpolation")
        sub.prop(o, "subgrid")
        sub.prop(o, "resolution_scale")
        col.prop(o, "use_lighting")


CLASSES = (RAYVOLUME_PT_main, RAYVOLUME_PT_quality, RAYVOLUME_PT_several, RAYVOLUME_PT_bake, RAYVOLUME_PT_statistics,
           RAYVOLUME_PT_object)


# classes registered in order, unregistered in reverse
register, unregister = bpy.utils.register_classes_factory(CLASSES)
