"""Per volume: inputs -> ray-volume -> atlas pixels, sampler constants, hull vertices.

Runs from the operators and from frame/render handlers, so it never creates datablocks; it only
writes into the image, node group and mesh that setup created. A hash of its inputs (camera,
volume transform, frame's data, material description, settings) skips unchanged frames.
"""
import json
import os
import time

import bpy
import numpy as np
from mathutils import Matrix

from ...logic import atlas, camera_math, core_call, frustum, material_eval, memory, resample
from . import grids_read, lights_update, shadows
from .. import names, props
from ..shading import material_read, mesh_index, node_groups

_last_key = {}      # volume object name -> inputs key of the last build (runtime only)
_grid_cache = {}    # volume object name -> (data key, read result, extinction, emission, warnings)
_scaled_cache = {}  # volume object name -> (full-resolution extinction, new shape, resampled result)
_pixels = {}        # image name -> flat float32 buffer the atlas is packed into (kept: a new 25 MB
                    # array each frame costs its page faults, at times 100 ms on a busy machine)
build_count = 0     # number of ray-volume builds so far (tests and diagnostics)
core_calls = 0      # of which reached the core (a volume wholly out of view does not)
RGB_IMAGE = "transmittance"   # names.per_volume kind of the per-channel transmittance atlas


class VolumeError(Exception):
    """A problem with one volume object; the message names it."""


def forget(name=None):
    lights_update.forget(name)
    for d in (_last_key, _grid_cache, _scaled_cache):
        if name is None:
            d.clear()
        else:
            d.pop(name, None)
    if name is None:
        _pixels.clear()
    else:
        for kind in ("atlas", RGB_IMAGE):
            _pixels.pop(names.per_volume(kind, name), None)


def _pixel_buffer(image_name, layout):
    """A (height, width, 4) float32 view of the image's reused buffer, grown when too small."""
    n = layout.height * layout.width * 4
    buf = _pixels.get(image_name)
    if buf is None or buf.size < n:
        buf = _pixels[image_name] = np.empty(n, np.float32)
    return buf[:n].reshape(layout.height, layout.width, 4)


def volume_material(obj, depsgraph=None):
    """The material Blender renders the volume with: with a depsgraph, the evaluated object's, since
    geometry nodes make a volume of their own that has only the materials they set (Set Material)."""
    src = obj if depsgraph is None else obj.evaluated_get(depsgraph)
    mats = [s.material for s in src.material_slots if s.material is not None]
    if not mats and src.data.materials:
        mats = [m for m in src.data.materials if m is not None]
    return mats[0].original if mats else None


def _matrix_key(m):
    return tuple(round(float(m[r][c]), 9) for r in range(4) for c in range(4))


def _data_key(obj, depsgraph):
    grids = obj.evaluated_get(depsgraph).data.grids
    if any(m.show_render or m.show_viewport for m in obj.modifiers) or not obj.data.filepath:
        # Procedural: anything in the depsgraph may change it; key on the frame and modifiers.
        return ("procedural", depsgraph.scene.frame_current,
                tuple((m.name, m.type) for m in obj.modifiers))
    if obj.data.is_sequence and not grids.frame_filepath:
        # This frame's file is missing (Blender then names no file): a key of its own, so that the
        # read reports it instead of the last frame's build standing in for it.
        return ("missing", depsgraph.scene.frame_current, obj.data.filepath)
    path = grids.frame_filepath or obj.data.filepath
    path = bpy.path.abspath(path, library=obj.data.library)
    try:
        mtime = os.path.getmtime(path)
    except OSError:
        mtime = None
    return ("file", path, mtime)


def inputs_key(scene, depsgraph, obj, camera, desc, data_key):
    cam = camera.evaluated_get(depsgraph)
    interp, sub, _ = props.effective(scene, obj)
    return (
        _matrix_key(cam.matrix_world), cam.data.type, round(cam.data.clip_start, 9), round(cam.data.clip_end, 6),
        _matrix_key(obj.evaluated_get(depsgraph).matrix_world),
        data_key,
        json.dumps(desc, sort_keys=True),
        interp, sub, scene.rayvolume.threads, scene.rayvolume.use_culling, props.effective_scale(scene, obj),
        tuple(round(float(x), 6) for v in cam.data.view_frame(scene=scene) for x in v),
    )


def _read_and_evaluate(obj, depsgraph, desc, data_key, rgb=False):
    cached = _grid_cache.get(obj.name)
    desc_key = json.dumps(desc, sort_keys=True)
    density = grids_read.density_scale(obj, depsgraph)
    # A grey result serves both requests; a coloured one only the kind (RGB or grey) asked for.
    if cached is not None and cached[0][:3] == (data_key, desc_key, density) \
            and (cached[0][3] == rgb or not cached[0][4]):
        return cached[1:], 0.0
    t0 = time.perf_counter()
    needed = material_eval.required_grids(desc)
    if cached is not None and cached[0][:2] == (data_key, desc_key):
        data = cached[1]        # only the object's scale changed: the grids as read still hold
    else:
        try:
            data = grids_read.read(obj, depsgraph, needed, budget=props.memory_budget(depsgraph.scene))
        except grids_read.GridReadError as e:
            raise VolumeError(str(e)) from None
    media = material_eval.evaluate_media(desc, data["grids"], data["shape"], rgb=rgb, density_scale=density)
    if media["unsupported"]:
        raise VolumeError(unsupported_message(obj, media["unsupported"]))
    lights_update.remember_media(obj.name, (data_key, desc_key, density), media)   # evaluated once for both
    ext, emi, coloured, warn = media["extinction"], media["emission"], media["coloured"], media["warnings"]
    warn = warn + ([material_eval.SCATTER_NOTE] if media["scatter_seen"] else [])
    warn = [f"{obj.name}: {w}" for w in warn] + data["warnings"]
    _grid_cache[obj.name] = ((data_key, desc_key, density, rgb, coloured), data, ext, emi, warn)
    return (data, ext, emi, warn), time.perf_counter() - t0


def unsupported_message(obj, nodes):
    return (f"{obj.name}: its material's volume depends on {', '.join(nodes)}, which the ray-volume cannot "
            "evaluate; this volume is left to Eevee's own volumetrics")


def check_budget(scene, obj, shape, rgb=False, scale=1.0):
    """Refuse a build of `shape` voxels over the memory budget (logic/memory.py) before it is made."""
    try:
        layout = atlas.layout_for(shape)
    except ValueError as e:
        raise VolumeError(f"{obj.name}: {e}; lower its Resolution Scale") from None
    why = memory.check_build(shape, layout.width * layout.height, props.memory_budget(scene), rgb=rgb,
                             scale=scale)
    if why:
        raise VolumeError(f"{obj.name}: {why}")


def check_transform(obj, depsgraph):
    """A volume scaled to 0 along some axis has no inverse transform and no medium to build."""
    m = camera_math.as_matrix(obj.evaluated_get(depsgraph).matrix_world)[:3, :3]
    if not np.all(np.isfinite(m)) or abs(float(np.linalg.det(m))) <= 1e-12 * max(float(np.abs(m).max()), 1e-30) ** 3:
        raise VolumeError(f"{obj.name}: its object is scaled to 0 (scale {tuple(round(x, 6) for x in obj.scale)}) "
                          "or its transform is otherwise singular: nothing to build")


def camera_problem(scene):
    """-> None, or why the scene's camera cannot be used (Blender allows any object as scene.camera)."""
    cam = active_camera(scene)
    if cam is None:
        return f"scene '{scene.name}' has no camera"
    if cam.type != "CAMERA":
        return f"the scene camera '{cam.name}' is not a camera (a {cam.type.lower()} object): nothing is built"
    return None


def _scaled(obj, shape, ext, emi, scale):
    """Resolution scale: -> (shape, extinction, emission, new index -> old index 4x4). Resampled
    once per grid and scale (cached against the evaluated grid it came from)."""
    shape = tuple(shape)
    shape_new = resample.new_shape(shape, scale)
    if shape_new == shape:
        return shape, ext, emi, np.eye(4)
    voxels = int(np.prod(shape_new))
    if voxels > max(resample.MAX_REFINED_VOXELS, int(np.prod(shape))):
        raise VolumeError(f"{obj.name}: Resolution Scale {scale:g} would build {shape_new[0]}x{shape_new[1]}x"
                          f"{shape_new[2]} voxels, over the {resample.MAX_REFINED_VOXELS} allowed; lower it")
    c = _scaled_cache.get(obj.name)
    if c is not None and c[0] is ext and c[1] is emi and c[2] == shape_new:
        return c[3]
    r = (shape_new, resample.resample(ext, shape_new), resample.resample(emi, shape_new),
         resample.index_map(shape, shape_new))
    # keyed on both arrays: lit volumes get a new emission whenever the eye moves
    _scaled_cache[obj.name] = (ext, emi, shape_new, r)
    return r


def active_camera(scene):
    """The camera for the current frame. Markers bound to cameras decide it (Blender switches
    scene.camera from them only after the frame-change handlers have run)."""
    bound = sorted((m.frame, m.camera.name) for m in scene.timeline_markers if m.camera is not None)
    if not bound:
        return scene.camera
    frame = scene.frame_current
    name = bound[0][1]
    for f, n in bound:
        if f <= frame:
            name = n
    return scene.objects.get(name, scene.camera)


def _update_hull(hull, corners_object, corners_index):
    """Hull vertices and their array-index attribute, only if changed. The hull's origin sits at
    the box centre (vertices relative to it): Eevee sorts blended objects by the depth of their
    origin, so separate volumes along one line of sight composite far to near (issue 6)."""
    mesh = hull.data
    centre = corners_object.mean(axis=0)
    offset = camera_math.translation(centre)
    if not np.allclose(camera_math.as_matrix(hull.matrix_parent_inverse), offset, rtol=0, atol=1e-9):
        hull.matrix_parent_inverse = Matrix(offset.tolist())   # (a nested list would be read as columns)
    new = (corners_object - centre).astype(np.float32).ravel()
    old = np.empty(len(mesh.vertices) * 3, dtype=np.float32)
    mesh.vertices.foreach_get("co", old)
    attr = mesh.attributes.get(node_groups.HULL_INDEX_ATTRIBUTE)
    idx = corners_index.astype(np.float32).ravel()
    old_idx = np.empty(len(idx), dtype=np.float32)
    if attr is not None:
        attr.data.foreach_get("vector", old_idx)
    if old.shape == new.shape and np.array_equal(old, new) and attr is not None \
            and np.array_equal(old_idx, idx):
        return
    mesh.vertices.foreach_set("co", new)
    if attr is not None:
        attr.data.foreach_set("vector", idx)
    mesh.update()


def _build(scene, obj, cam, ext, emi, shape, a2w):
    """The core call on the part of the grid the camera sees. -> (color, trans, voxels built)."""
    ortho = cam.data.type == "ORTHO"
    view = camera_math.view_in_index_space(a2w, cam.matrix_world, ortho)
    interp, sub, _ = props.effective(scene, obj)
    box = ((0, 0, 0), tuple(n - 1 for n in shape))
    if scene.rayvolume.use_culling:
        a2cam = np.linalg.inv(camera_math.as_matrix(cam.matrix_world)) @ a2w
        frame = [tuple(v) for v in cam.data.view_frame(scene=scene)]
        box = frustum.visible_box(shape, a2cam, frame, ortho, cam.data.clip_start, cam.data.clip_end)
    empty_c = lambda: np.zeros(shape + (3,), dtype=np.float32)  # noqa: E731
    empty_t = lambda: np.ones(shape + ext.shape[3:], dtype=np.float32)  # noqa: E731 (RGB t: 4D)
    if box is None:     # nothing of the volume is in view
        return empty_c(), empty_t(), 0
    lo, hi = box
    sl = tuple(slice(a, b + 1) for a, b in zip(lo, hi))
    full = tuple(b - a + 1 for a, b in zip(lo, hi)) == tuple(shape)
    for k in ("eye", "origin"):
        if k in view:
            view[k] = view[k] - np.asarray(lo, dtype=np.float64)
    global core_calls
    core_calls += 1
    try:
        c, t = core_call.build(ext if full else np.ascontiguousarray(ext[sl]),
                               emi if full else np.ascontiguousarray(emi[sl]), view,
                               interpolation=interp, subgrid=sub, threads=scene.rayvolume.threads,
                               clip_start=cam.data.clip_start, clip_end=cam.data.clip_end)
    except (ValueError, TypeError) as e:
        raise VolumeError(f"{obj.name}: the ray-volume build failed: {e}") from None
    if full:
        return c, t, int(np.prod(shape))
    color, trans = empty_c(), empty_t()     # outside the view: never seen, stored as empty
    color[sl] = c
    trans[sl] = t
    return color, trans, int(np.prod(c.shape[:3]))


def material_description(obj, depsgraph):
    """-> (material description, warnings) of the volume's rendered material; VolumeError names it."""
    mat = volume_material(obj, depsgraph)
    if mat is None and volume_material(obj) is not None:
        raise VolumeError(f"{obj.name}: the volume its geometry nodes make has no material, so Blender renders "
                          "nothing for it (add a Set Material node)")
    if mat is None:
        raise VolumeError(f"{obj.name}: the volume has no material")
    desc, warn0 = material_read.describe(mat, "CYCLES")
    if desc is None:
        raise VolumeError(f"{obj.name}: " + "; ".join(warn0))
    return desc, warn0


def is_coloured(scene, depsgraph, obj):
    """Whether the volume's extinction differs between channels (setup then adds the RGB
    transmittance image). Reads and evaluates once; update() reuses the cached result."""
    desc, _ = material_description(obj, depsgraph)
    data_key = _data_key(obj, depsgraph)
    (_, ext, _, _), _ = _read_and_evaluate(obj, depsgraph, desc, data_key, rgb=True)
    return ext.ndim == 4


def update(scene, depsgraph, obj, hull, image, sampler, force=False):
    """Rebuild one volume if its inputs changed. -> dict of stats, or None when unchanged."""
    camera = active_camera(scene)
    why = camera_problem(scene)
    if why:
        raise VolumeError(f"{obj.name}: {why}")
    check_transform(obj, depsgraph)
    desc, warn0 = material_description(obj, depsgraph)
    data_key = _data_key(obj, depsgraph)
    key = inputs_key(scene, depsgraph, obj, camera, desc, data_key) + lights_update.key(scene, depsgraph, obj, desc)
    if not force and _last_key.get(obj.name) == key:
        return None
    # RGB transmittance only where setup made its image (coloured absorption); else grey.
    image_rgb = bpy.data.images.get(names.per_volume(RGB_IMAGE, obj.name))
    (data, ext, emi, warn), t_read = _read_and_evaluate(obj, depsgraph, desc, data_key,
                                                        rgb=image_rgb is not None)
    warn = [f"{obj.name}: {w}" for w in warn0] + list(warn)

    t0 = time.perf_counter()
    # Lighting first, on the grid as read: its light builds and the shadow atlas follow the
    # volume's own voxels, whatever resolution the eye pass uses (RGB absorption: the lights see
    # its grey, luminance value).
    a2o_full = camera_math.as_matrix(data["matrix_object"]) @ camera_math.translation(data["origin"])
    a2w_full = camera_math.as_matrix(obj.evaluated_get(depsgraph).matrix_world) @ a2o_full
    interp, sub, _ = props.effective(scene, obj)
    ext_light = ext if ext.ndim == 3 else np.ascontiguousarray(ext @ material_eval.LUMINANCE.astype(np.float32))
    emi, lit = lights_update.in_scatter(scene, depsgraph, obj, camera.evaluated_get(depsgraph), desc, data,
                                        data_key, ext_light, emi, a2w_full, interp, sub, scene.rayvolume.threads)
    shadows.write(obj, obj.evaluated_get(depsgraph).matrix_world, a2w_full)
    if lit:     # scattering is lit now, no longer "approximated as absorption"
        warn = [w for w in warn if material_eval.SCATTER_NOTE not in w]
    scale = props.effective_scale(scene, obj)
    check_budget(scene, obj, resample.new_shape(tuple(data["shape"]), scale), rgb=image_rgb is not None,
                 scale=scale)
    shape, ext, emi, new_to_old = _scaled(obj, data["shape"], ext, emi, scale)
    t_read += time.perf_counter() - t0
    t0 = time.perf_counter()
    a2o = a2o_full @ new_to_old
    a2w = camera_math.as_matrix(obj.evaluated_get(depsgraph).matrix_world) @ a2o
    color, trans, built = _build(scene, obj, camera.evaluated_get(depsgraph), ext, emi, shape, a2w)
    t_core = time.perf_counter() - t0

    stats = finish(obj, hull, image, sampler, color, trans, shape, a2o, key,
                   scene=scene, depsgraph=depsgraph, image_rgb=image_rgb)
    stats.update(read=t_read, core=t_core, built=built, warnings=warn, total=int(np.prod(data["shape"])))
    return stats


def finish(obj, hull, image, sampler, color, trans, shape, a2o, key, scene=None, depsgraph=None,
           image_rgb=None):
    """Upload one built ray-volume (also a joint one: obj is then its group's anchor volume).
    a2o: array index -> obj's object space; image_rgb: the RGB transmittance atlas of coloured
    absorption, or None; scene/depsgraph: for the meshes' object -> index maps (mesh_index).
    -> stats dict (upload time, corners, sizes)."""
    t0 = time.perf_counter()
    layout = atlas.layout_for(shape)
    trans_rgb = trans if trans.ndim == 4 else trans[..., None]
    if trans.ndim == 4:
        trans = trans @ material_eval.LUMINANCE.astype(np.float32)
    for img, (c, t) in ((image, (color, trans)), (image_rgb, (trans_rgb, 1.0))):
        if img is None:
            continue
        node_groups.write_image(img, core_call.pack_atlas(np.broadcast_to(c, color.shape), t, layout,
                                                          out=_pixel_buffer(img.name, layout)))
    composite = bpy.data.node_groups.get(names.per_volume("composite", obj.name))
    if composite is not None:
        node_groups.set_constants(sampler, composite, layout, np.linalg.inv(a2o))
        if scene is not None:
            mesh_index.update(scene, depsgraph, obj, composite, a2o)
    else:   # no mesh uses the composite, so a saved and reopened file has none: the hull still needs these
        node_groups.set_sampler_constants(sampler, layout)
    corners = camera_math.hull_corners(shape, a2o)
    if hull is not None:
        _update_hull(hull, corners, camera_math.hull_corners(shape, np.eye(4)))
    t_upload = time.perf_counter() - t0
    _last_key[obj.name] = key
    global build_count
    build_count += 1
    return {"upload": t_upload, "total": int(np.prod(shape)), "shape": shape, "corners": corners}
