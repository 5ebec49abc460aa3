"""Compare with Cycles: the current frame rendered small by Eevee + the add-on and by Cycles
(biased volume mode), their PSNR, and a difference image, so an artist can judge the speed /
accuracy trade on their own scene.  Every render setting touched is put back."""
import os
import tempfile

import bpy
import numpy as np
from bpy.props import IntProperty

from .. import names
from ...logic import compare

DIFFERENCE_IMAGE = names.PREFIX + "compare_difference"


def _eevee_engine():
    items = bpy.types.RenderSettings.bl_rna.properties["engine"].enum_items.keys()
    return "BLENDER_EEVEE_NEXT" if "BLENDER_EEVEE_NEXT" in items else "BLENDER_EEVEE"


def _snapshot(scene):
    r, c = scene.render, scene.cycles
    keep = {
        (r, "engine"): r.engine, (r, "resolution_x"): r.resolution_x, (r, "resolution_y"): r.resolution_y,
        (r, "resolution_percentage"): r.resolution_percentage, (r, "filepath"): r.filepath,
        (r.image_settings, "file_format"): r.image_settings.file_format,
        (r.image_settings, "color_depth"): r.image_settings.color_depth,
        (c, "samples"): c.samples, (c, "device"): c.device,
    }
    for attr in ("volume_biased", "volume_step_rate"):
        if hasattr(c, attr):
            keep[(c, attr)] = getattr(c, attr)
    return keep


def _restore(keep):
    for (owner, attr), value in keep.items():
        setattr(owner, attr, value)


def _render(scene, path):
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    img = bpy.data.images.load(path, check_existing=False)
    try:
        w, h = img.size
        px = np.empty(w * h * 4, np.float32)
        img.pixels.foreach_get(px)
        return px.reshape(h, w, 4)[..., :3]
    finally:
        bpy.data.images.remove(img)


def compare_frame(scene, width, samples):
    """-> (psnr dB, difference image).  Renders Eevee + add-on, then Cycles, at `width` pixels."""
    keep = _snapshot(scene)
    r = scene.render
    aspect = (r.resolution_y * r.pixel_aspect_y) / max(r.resolution_x * r.pixel_aspect_x, 1)
    with tempfile.TemporaryDirectory(prefix="rayvolume_compare_") as tmp:
        try:
            r.resolution_x, r.resolution_y = width, max(1, round(width * aspect))
            r.resolution_percentage = 100
            r.image_settings.file_format = "OPEN_EXR"
            r.image_settings.color_depth = "32"
            r.engine = _eevee_engine()
            eevee = _render(scene, os.path.join(tmp, "eevee.exr"))
            r.engine = "CYCLES"
            c = scene.cycles
            c.device, c.samples = "CPU", samples
            if hasattr(c, "volume_biased"):
                c.volume_biased = True
            if hasattr(c, "volume_step_rate"):
                c.volume_step_rate = 0.25
            cycles = _render(scene, os.path.join(tmp, "cycles.exr"))
        finally:
            _restore(keep)
    value = compare.psnr(eevee, cycles)
    diff = compare.difference_rgba(eevee, cycles)
    img = bpy.data.images.get(DIFFERENCE_IMAGE)
    h, w = diff.shape[:2]
    if img is None or tuple(img.size) != (w, h):
        if img is not None:
            bpy.data.images.remove(img)
        img = bpy.data.images.new(DIFFERENCE_IMAGE, w, h, alpha=True, float_buffer=True)
        names.tag(img)
    img.pixels.foreach_set(diff.reshape(-1))
    img.update()
    return value, img


class RAYVOLUME_OT_compare_cycles(bpy.types.Operator):
    """Render the current frame small with Eevee + ray-volumes and with Cycles, report the PSNR and make a difference image"""
    bl_idname = "rayvolume.compare_cycles"
    bl_label = "Compare with Cycles"

    width: IntProperty(name="Width", default=160, min=16, max=1920, description="Width of both renders in pixels")
    samples: IntProperty(name="Cycles Samples", default=64, min=1, max=4096,
                         description="Samples of the Cycles reference render")

    def execute(self, context):
        scene = context.scene
        if not scene.rayvolume.is_setup:
            self.report({"ERROR"}, "compare: run Set Up first, there is no ray-volume to compare")
            return {"CANCELLED"}
        if scene.camera is None:
            self.report({"ERROR"}, f"compare: scene '{scene.name}' has no camera")
            return {"CANCELLED"}
        if scene.camera.type != "CAMERA":
            self.report({"ERROR"}, f"compare: the scene camera '{scene.camera.name}' is not a camera")
            return {"CANCELLED"}
        try:
            value, img = compare_frame(scene, self.width, self.samples)
        except (RuntimeError, OSError, ValueError) as e:     # a failed render or unreadable EXR
            self.report({"ERROR"}, f"compare failed: {e}")
            return {"CANCELLED"}
        scene.rayvolume.compare_psnr = value if value != float("inf") else 999.0
        self.report({"INFO"}, f"Eevee + ray-volumes vs Cycles at frame {scene.frame_current}: {value:.1f} dB "
                              f"(difference x10 in image '{img.name}')")
        return {"FINISHED"}


CLASSES = (RAYVOLUME_OT_compare_cycles,)


# classes registered in order, unregistered in reverse
register, unregister = bpy.utils.register_classes_factory(CLASSES)
