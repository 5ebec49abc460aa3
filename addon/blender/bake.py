"""Bake: write each frame's atlases as EXR (OpenImageIO) and switch the images to the sequence.

After a bake the .blend renders without Python: the images are sequences, the sampler constants
are keyframed, and per-frame updates are turned off for the scene.
"""
import os

import bpy
import numpy as np

from . import handlers, names, scene_setup, state
from .build import volume_slices
from .build.volume_update import RGB_IMAGE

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


# (image, node groups whose per-frame constants go with it): the ray-volume atlas, its RGB
# transmittance companion where absorption is coloured, and the dominant sun's transmittance atlas
# of lit volumes (shadows.py), where there is one.
_BAKED = (("atlas", ("sampler",)), (RGB_IMAGE, ("sampler",)), ("shadow", ("shadow_sampler", "shadow_factor")))


def _keyframe_constants(grp, f):
    for n in grp.nodes:
        if n.name.startswith("RV_") and n.bl_idname == "ShaderNodeValue":
            n.outputs[0].keyframe_insert("default_value", frame=f)
        elif n.name.startswith("RV_row"):
            n.inputs[1].keyframe_insert("default_value", frame=f)
        elif n.name.startswith("RV_") and n.bl_idname == "ShaderNodeCombineXYZ":
            for s in n.inputs:
                s.keyframe_insert("default_value", frame=f)
    if grp.animation_data and grp.animation_data.action:
        names.tag(grp.animation_data.action)


def _switch_to_sequence(scene, vid, image_kind, sampler_kind, folder, start, end):
    img = state.part(bpy.data.images, scene, vid, image_kind)
    if img is None:
        return
    img.source = "SEQUENCE"
    img.filepath = os.path.join(folder, f"{img.name}_{start:04d}.exr")
    img.colorspace_settings.name = "Non-Color"
    img.alpha_mode = "CHANNEL_PACKED"
    grp = state.part(bpy.data.node_groups, scene, vid, sampler_kind)
    for n in grp.nodes:
        if n.bl_idname == "ShaderNodeTexImage":
            n.image_user.frame_start = start
            n.image_user.frame_duration = end - start + 1
            n.image_user.frame_offset = start - 1
            n.image_user.use_auto_refresh = True


def sliced_volumes(scene):
    """Names of the volumes drawn as translucent slices (Overlapping Volumes: SLICES)."""
    return sorted(o[volume_slices.GUEST_KEY] for o in scene.objects
                  if names.tagged(o) and volume_slices.GUEST_KEY in o)


def bake(context, start, end, folder):
    scene = context.scene
    folder = bpy.path.abspath(folder)
    os.makedirs(folder, exist_ok=True)
    hulls = scene_setup.hulls(scene)
    sliced = sliced_volumes(scene)
    if sliced:
        # The slices are regenerated from the camera every frame: a baked file (no Python) would
        # keep one frame's slices. The joint ray-volume bakes like any other.
        raise RuntimeError(f"{', '.join(sliced)}: drawn as translucent slices, which follow the camera every "
                           "frame and cannot be baked; set Overlapping Volumes to Joint Ray-Volume and Set Up "
                           "again before baking")
    wm = context.window_manager
    wm.progress_begin(start, end)
    written = 0
    keep = scene.frame_current
    try:
        for f in range(start, end + 1):
            scene.frame_set(f)
            handlers.update_scene(scene, context.evaluated_depsgraph_get())
            for hull in hulls:
                vid = hull.get(names.VOLUME_KEY)
                for image_kind, group_kinds in _BAKED:
                    img = state.part(bpy.data.images, scene, vid, image_kind)
                    if img is None:     # e.g. no volume shadow here
                        continue
                    w, h = img.size
                    px = np.empty(w * h * 4, dtype=np.float32)
                    img.pixels.foreach_get(px)
                    write_exr(os.path.join(folder, f"{img.name}_{f:04d}.exr"), px.reshape(h, w, 4))
                    for kind in group_kinds:
                        grp = state.part(bpy.data.node_groups, scene, vid, kind)
                        if grp is not None:
                            _keyframe_constants(grp, f)
                written += 1
            wm.progress_update(f)
            if bpy.app.background:
                print(f"rayvolume bake: frame {f} ({f - start + 1}/{end - start + 1})", flush=True)
    finally:
        wm.progress_end()
    for hull in hulls:
        for image_kind, group_kinds in _BAKED:
            _switch_to_sequence(scene, hull.get(names.VOLUME_KEY), image_kind, group_kinds[0], folder, start, end)
    scene.rayvolume.enabled = False   # baked: the handlers must not overwrite the sequence
    scene.frame_set(keep)
    return written
