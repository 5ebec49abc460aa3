"""Properties editor panel (Render tab): settings, Setup / Bake / Remove, last build times."""
import bpy

from . import scene_setup


class RAYVOLUME_PT_main(bpy.types.Panel):
    bl_label = "Ray-Volume Fog"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "render"

    def draw(self, context):
        s = context.scene.rayvolume
        col = self.layout.column()
        col.prop(s, "interpolation")
        col.prop(s, "subgrid")
        col.prop(s, "resolution_scale")
        col.prop(s, "threads")
        col.prop(s, "use_culling")
        col.prop(s, "overlap_method")
        if s.overlap_method == "SLICES":
            col.prop(s, "slice_spacing")
        col.prop(s, "enabled")
        col.prop(s, "cache_directory")
        row = col.row(align=True)
        row.operator("rayvolume.setup", text="Set Up")
        row.operator("rayvolume.bake", text="Bake")
        row.operator("rayvolume.remove", text="Remove")
        if s.is_setup:
            box = col.box()
            box.label(text=f"Last build: reading {s.time_read * 1e3:.1f} ms, core {s.time_core * 1e3:.1f} ms, "
                           f"upload {s.time_upload * 1e3:.1f} ms")
            box.label(text=f"Voxels built: {s.voxels_built} of {s.voxels_total}")
            row = box.row()
            row.operator("rayvolume.compare_cycles")
            if s.compare_psnr > 0.0:
                row.label(text=f"{s.compare_psnr:.1f} dB vs Cycles")
        for e in scene_setup.last_errors:
            col.label(text=e, icon="ERROR")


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
        col = self.layout.column()
        col.prop(o, "enabled")
        col.prop(o, "use_override")
        sub = col.column()
        sub.active = o.use_override
        sub.prop(o, "interpolation")
        sub.prop(o, "subgrid")
        sub.prop(o, "resolution_scale")
        col.prop(o, "use_lighting")


CLASSES = (RAYVOLUME_PT_main, RAYVOLUME_PT_object)


# classes registered in order, unregistered in reverse
register, unregister = bpy.utils.register_classes_factory(CLASSES)
