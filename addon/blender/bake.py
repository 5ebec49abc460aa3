"""Bake: write each frame's atlases as EXR (OpenImageIO) and switch the images to the sequence.

After a bake the .blend renders without Python: the images are sequences, the sampler constants
are keyframed, and per-frame updates are turned off for the scene.
"""
import os

import bpy
import numpy as np

from . import handlers, names, scene_setup
from .volume_update import RGB_IMAGE

KINDS = ("atlas", RGB_IMAGE)   # the atlas, and the RGB transmittance one where absorption is coloured


def _oiio():
    if hasattr(bpy.utils, "expose_bundled_modules"):
        bpy.utils.expose_bundled_modules()
    try:
        import OpenImageIO
    except ImportError:     # the bpy 4.2 wheel bundles no OpenImageIO module
        return None
    return OpenImageIO


def _write_exr_blender(path, rgba):
    """Without OpenImageIO: a scratch float image saved as 32-bit EXR, then removed."""
    h, w, _ = rgba.shape
    img = bpy.data.images.new("RV_bake_scratch", w, h, alpha=True, float_buffer=True)
    try:
        img.colorspace_settings.name = "Non-Color"      # the values go out as they are
        img.pixels.foreach_set(np.ascontiguousarray(rgba, np.float32).reshape(-1))
        img.filepath_raw = path
        img.file_format = "OPEN_EXR"
        img.save()
    finally:
        bpy.data.images.remove(img)
    if not os.path.isfile(path):
        raise OSError(f"cannot write {path}")


def write_exr(path, rgba):
    """rgba (height, width, 4) float32, row 0 = bottom (Blender) -> EXR, row 0 = top."""
    oiio = _oiio()
    if oiio is None:
        return _write_exr_blender(path, rgba)
    h, w, _ = rgba.shape
    out = oiio.ImageOutput.create(path)
    if out is None:
        raise OSError(f"cannot create {path}: {oiio.geterror()}")
    spec = oiio.ImageSpec(w, h, 4, "float")
    spec.attribute("compression", "zip")
    if not out.open(path, spec):
        raise OSError(f"cannot open {path}: {out.geterror()}")
    ok = out.write_image(np.ascontiguousarray(rgba[::-1]))
    out.close()
    if not ok:
        raise OSError(f"cannot write {path}")


def _images(src):
    imgs = (bpy.data.images.get(names.per_volume(k, src)) for k in KINDS)
    return [i for i in imgs if i is not None and names.tagged(i)]


def bake(context, start, end, folder):
    scene = context.scene
    folder = bpy.path.abspath(folder)
    os.makedirs(folder, exist_ok=True)
    hulls = scene_setup.hulls(scene)
    wm = context.window_manager
    wm.progress_begin(start, end)
    written = 0
    keep = scene.frame_current
    try:
        for f in range(start, end + 1):
            scene.frame_set(f)
            handlers.update_scene(scene, context.evaluated_depsgraph_get())
            for hull in hulls:
                src = hull[names.SOURCE_KEY]
                for img in _images(src):
                    w, h = img.size
                    px = np.empty(w * h * 4, dtype=np.float32)
                    img.pixels.foreach_get(px)
                    write_exr(os.path.join(folder, f"{img.name}_{f:04d}.exr"), px.reshape(h, w, 4))
                grp = bpy.data.node_groups[names.per_volume("sampler", src)]
                for n in grp.nodes:
                    if n.name.startswith("RV_") and n.bl_idname == "ShaderNodeValue":
                        n.outputs[0].keyframe_insert("default_value", frame=f)
                    elif n.name.startswith("RV_row"):
                        n.inputs[1].keyframe_insert("default_value", frame=f)
                if grp.animation_data and grp.animation_data.action:
                    names.tag(grp.animation_data.action)
                written += 1
            wm.progress_update(f)
            if bpy.app.background:
                print(f"rayvolume bake: frame {f} ({f - start + 1}/{end - start + 1})", flush=True)
    finally:
        wm.progress_end()
    for hull in hulls:
        src = hull[names.SOURCE_KEY]
        for img in _images(src):
            img.source = "SEQUENCE"
            img.filepath = os.path.join(folder, f"{img.name}_{start:04d}.exr")
            img.colorspace_settings.name = "Non-Color"
            img.alpha_mode = "CHANNEL_PACKED"
        grp = bpy.data.node_groups[names.per_volume("sampler", src)]
        for n in grp.nodes:
            if n.bl_idname == "ShaderNodeTexImage":
                n.image_user.frame_start = start
                n.image_user.frame_duration = end - start + 1
                n.image_user.frame_offset = start - 1
                n.image_user.use_auto_refresh = True
    scene.rayvolume.enabled = False   # baked: the handlers must not overwrite the sequence
    scene.frame_set(keep)
    return written
