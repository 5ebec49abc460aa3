"""Per volume and frame: the method its build uses, from the Quality setting (docs/quality.md).

AUTO reads the volume's medium (statistics cached per medium) and its view; DRAFT, FINAL and
CUSTOM are fixed; a volume's own override wins over the scene.
"""
import numpy as np

from ...logic import quality


def _fixed(src, what):
    interp = src.interpolation.lower()
    sub = 3 if src.subgrid >= 2 else 1
    scale = round(float(src.resolution_scale), 4)
    return quality.Choice(interp, sub, scale, f"{what}: {interp}, sub-grid {sub}, resolution {scale:g}")


def camera_pixels(cam_data, render):
    """-> (focal length in pixels, or None for orthographic; orthographic scale or None; the
    pixels its sensor or scale spans), Blender's sensor fit included."""
    w = render.resolution_x * render.resolution_percentage / 100.0 * render.pixel_aspect_x
    h = render.resolution_y * render.resolution_percentage / 100.0 * render.pixel_aspect_y
    fit = cam_data.sensor_fit
    if fit == "AUTO":
        span = max(w, h)
        sensor = cam_data.sensor_width
    elif fit == "HORIZONTAL":
        span, sensor = w, cam_data.sensor_width
    else:
        span, sensor = h, cam_data.sensor_height
    if cam_data.type == "ORTHO":
        return None, float(cam_data.ortho_scale), float(span)
    return float(cam_data.lens) / max(float(sensor), 1e-9) * span, None, float(span)


def is_auto(scene, obj):
    return not obj.rayvolume.use_override and scene.rayvolume.quality == "AUTO"


def choose(scene, obj, camera, a2w, shape, extinction, medium_key, cache):
    """-> quality.Choice. camera: the evaluated camera object; a2w: array index -> world of the
    grid as read; extinction: its extinction; medium_key: what the extinction was made from (the
    statistics are recomputed only when it changes); cache: a dict kept with the volume's state."""
    s, o = scene.rayvolume, obj.rayvolume
    if o.use_override:
        return _fixed(o, "volume override")
    if s.quality == "DRAFT":
        return quality.DRAFT
    if s.quality == "FINAL":
        return quality.FINAL
    if s.quality == "CUSTOM":
        return _fixed(s, "custom")
    m = np.asarray(a2w, dtype=np.float64)
    voxel = float(np.linalg.norm(m[:3, :3], axis=0).max())
    key = (medium_key, tuple(shape), round(voxel, 12))
    if cache.get("medium_key") != key:
        cache["medium"] = quality.medium_stats(extinction, voxel)
        cache["medium_key"] = key
    focal, ortho_scale, span = camera_pixels(camera.data, scene.render)
    cam_m = np.array([[float(camera.matrix_world[r][c]) for c in range(4)] for r in range(4)])
    ppv, inside = quality.view_footprint(m, shape, cam_m, camera.data.type == "ORTHO", focal_pixels=focal,
                                         ortho_scale=ortho_scale, width_pixels=span)
    # The camera looks along its local -Z.
    along = camera.data.type == "ORTHO" and quality.along_a_grid_axis(m, shape, -cam_m[:3, 2])
    return quality.choose(cache["medium"], ppv, inside, float(s.target_error), voxels=int(np.prod(shape)),
                          along_axis=along)
