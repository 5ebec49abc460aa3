"""The panels follow Blender's conventions and show every setting: each property has a tooltip,
the sub-panels hang under the main one, and every user-facing scene and volume setting is drawn
by some panel (drawn here into a recording layout: background Blender has no UI)."""
import bpy

from addon.blender import lights_props, props
from addon.blender.ui import lights_panel, panel

INTERNAL = {"rna_type", "name", "is_setup", "time_read", "time_core", "time_upload", "voxels_built",
            "voxels_total", "compare_psnr"}     # shown as text in Statistics, or not the user's


class Recorder:
    """Stands in for a UILayout: records prop() calls, returns itself for rows/columns/boxes."""

    def __init__(self, log):
        self.log = log
        self.use_property_split = False
        self.use_property_decorate = True
        self.active = True
        self.enabled = True

    def prop(self, data, name, **_):
        assert hasattr(data, name), name
        self.log.append((type(data).__name__, name))

    def operator(self, idname, **_):
        self.log.append(("operator", idname))

    def label(self, **_):
        pass

    def column(self, **_):
        return self

    row = box = split = column


class FakePanel:
    def __init__(self, log):
        self.layout = Recorder(log)


class FakeContext:
    def __init__(self, scene, obj):
        self.scene = scene
        self.object = obj


def _draw_all(scene, obj):
    log = []
    for cls in panel.CLASSES + lights_panel.CLASSES:
        if hasattr(cls, "poll") and not cls.poll(FakeContext(scene, obj)):
            continue
        fake = FakePanel(log)
        cls.draw(fake, FakeContext(scene, obj))
        if cls.bl_context != "data" or obj.type == "VOLUME":
            assert fake.layout.use_property_split or cls is panel.RAYVOLUME_PT_statistics \
                or cls is lights_panel.RAYVOLUME_PT_lighting, cls.__name__
    return log


def test_every_setting_has_a_tooltip(addon_on):
    groups = (props.RV_PG_scene_settings, props.RV_PG_volume_settings, lights_props.RV_PG_light_settings)
    ops = [getattr(bpy.ops.rayvolume, n).get_rna_type() for n in dir(bpy.ops.rayvolume)]
    assert len(ops) >= 4
    for rna in ops:
        assert rna.description, f"{rna.identifier} has no tooltip"
    for rna in [g.bl_rna for g in groups] + ops:
        for p in rna.properties:
            if p.identifier != "rna_type":
                assert p.description, f"{rna.identifier}.{p.identifier} has no tooltip"


def test_sub_panels_hang_under_the_main_panel(addon_on):
    subs = [c for c in panel.CLASSES + lights_panel.CLASSES if getattr(c, "bl_parent_id", None)]
    assert {c.bl_label for c in subs} >= {"Quality", "Several Volumes", "Lighting", "Bake", "Statistics"}
    assert all(c.bl_parent_id == "RAYVOLUME_PT_main" for c in subs)


def test_every_user_setting_is_drawn(addon_on):
    scene = bpy.context.scene
    scene.rayvolume.is_setup = True          # Statistics shows only after Set Up
    vol = bpy.data.objects.new("V", bpy.data.volumes.new("V"))
    scene.collection.objects.link(vol)
    drawn = {name for _, name in _draw_all(scene, vol)}
    light = bpy.data.objects.new("L", bpy.data.lights.new("L", "SUN"))
    scene.collection.objects.link(light)
    drawn |= {name for _, name in _draw_all(scene, light)}
    for cls in (props.RV_PG_scene_settings, props.RV_PG_volume_settings, lights_props.RV_PG_light_settings):
        for p in cls.bl_rna.properties:
            if p.identifier not in INTERNAL:
                assert p.identifier in drawn, f"{cls.__name__}.{p.identifier} is in no panel"
    ops = {name for kind, name in _draw_all(scene, vol) if kind == "operator"}
    assert {"rayvolume.setup", "rayvolume.remove", "rayvolume.bake", "rayvolume.compare_cycles"} <= ops
