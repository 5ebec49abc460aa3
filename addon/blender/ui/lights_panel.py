"""Panels for lit volumes: the light's switches (Light data tab) and per-light build stats."""
import bpy

from ..build import lights_update


class RAYVOLUME_PT_lighting(bpy.types.Panel):
    bl_label = "Lighting"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "render"
    bl_parent_id = "RAYVOLUME_PT_main"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        col = self.layout.column()
        col.label(text=f"Light transmittance builds so far: {lights_update.light_build_count}")
        for vol, rows in sorted(lights_update.last_stats.items()):
            box = col.box()
            box.label(text=vol, icon="VOLUME_DATA")
            if not rows:
                box.label(text="unlit (no scattering light)")
            for r in rows:
                box.label(text=f"{r['light']}: {r['status']}, {r['time'] * 1e3:.1f} ms", icon="LIGHT")


class RAYVOLUME_PT_light(bpy.types.Panel):
    bl_label = "Ray-Volume"
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "data"

    @classmethod
    def poll(cls, context):
        return context.object is not None and context.object.type == "LIGHT"

    def draw(self, context):
        s = context.object.data.rayvolume
        self.layout.use_property_split = True
        self.layout.use_property_decorate = False
        col = self.layout.column()
        col.prop(s, "use_scattering")
        sub = col.column()
        sub.active = context.object.data.type == "SUN"
        sub.prop(s, "use_volume_shadow")


CLASSES = (RAYVOLUME_PT_lighting, RAYVOLUME_PT_light)


# classes registered in order, unregistered in reverse
register, unregister = bpy.utils.register_classes_factory(CLASSES)
