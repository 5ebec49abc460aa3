"""The scene's lights -> in-scattered light in one volume's emission (logic/lighting.py does the maths).

Per light that reaches the volume, the light's transmittance T_l is one core build (a sun: plane
wavefront; point / spot: octahedral wavefront from its position). T_l depends on the light and the
volume only, so it is cached per (volume, light) and a camera fly-through rebuilds none of them;
only the phase term, which depends on the eye, is recomputed (numpy) before each eye build.
Lights whose influence is negligible (weak, far, cone missing the volume, no scattering) build
nothing. Runs from handlers: it never creates datablocks.
"""
import json
import math
import time

import numpy as np

from ...logic import camera_math, core_call, lighting, material_eval
from . import grids_read
from .. import state

# What is remembered per volume (media, T_l per light, voxel centres, the per-light stats, the
# dominant sun, the last array -> world) lives in its state.VolumeState; the build counter in
# the scene's state.SceneState.light_build_count.


def _settings(light_data):
    return getattr(light_data, "rayvolume", None)


def scene_lights(scene, depsgraph):
    """-> ([(Light, casts volume shadows)], warnings) of the visible lights that scatter."""
    out, warn = [], []
    for ob in scene.objects:
        if ob.type != "LIGHT" or not ob.visible_get():
            continue
        d = ob.evaluated_get(depsgraph).data
        s = _settings(ob.data)
        if s is not None and not s.use_scattering:
            continue
        if d.type not in ("SUN", "POINT", "SPOT"):
            warn.append(f"light '{ob.name}': {d.type.lower()} lights do not scatter in ray-volumes")
            continue
        color = np.array(d.color[:3], np.float64)
        if getattr(d, "use_temperature", False):
            color = color * np.array(d.temperature_color[:3], np.float64)
        light = lighting.from_blender(
            ob.name, d.type, color, d.energy, camera_math.as_matrix(ob.evaluated_get(depsgraph).matrix_world),
            exposure=getattr(d, "exposure", 0.0), spot_size=getattr(d, "spot_size", math.pi),
            spot_blend=getattr(d, "spot_blend", 0.0), radius=getattr(d, "shadow_soft_size", 0.0),
            soft_falloff=getattr(d, "use_soft_falloff", True))
        out.append((light, d.type == "SUN" and (s is None or s.use_volume_shadow)))
    world = world_radiance(scene)
    if world is not None and max(world) > 0.0:
        out.append((lighting.world_light("World", world), False))
    return out, warn


def world_radiance(scene):
    """A uniform world's radiance (Background colour x strength), or None if it is not uniform."""
    w = scene.world
    if w is None:
        return None
    tree = getattr(w, "node_tree", None)
    if tree is None:
        return tuple(w.color[:3])
    outs = [n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputWorld" and n.is_active_output]
    if not outs or not outs[0].inputs["Surface"].links:
        return None
    bg = outs[0].inputs["Surface"].links[0].from_node
    if bg.bl_idname != "ShaderNodeBackground" or bg.inputs["Color"].is_linked or bg.inputs["Strength"].is_linked:
        return None
    s = float(bg.inputs["Strength"].default_value)
    return tuple(float(c) * s for c in bg.inputs["Color"].default_value[:3])


def _light_key(light):
    return (light.name, light.kind, light.isotropic, light.soft,
            tuple(round(float(x), 7) for x in (*light.power, *light.position, *light.direction,
                                                light.cos_half, light.blend, light.radius)))


_SCATTERING_NODES = ("ShaderNodeVolumePrincipled", "ShaderNodeVolumeScatter")


def _may_scatter(desc):
    """From the material's graph alone (the key must not depend on what is cached)."""
    return any(desc["nodes"][n]["type"] in _SCATTERING_NODES for n in material_eval.reachable(desc))


def key(scene, depsgraph, obj, desc):
    """What the volume's inputs key must add so that a light change rebuilds it."""
    if not obj.rayvolume.use_lighting:
        return ("unlit",)
    if not _may_scatter(desc):
        # No scattering node feeds the output: light moves must not rebuild its eye pass.
        return ("no scattering",)
    lights, _ = scene_lights(scene, depsgraph)
    return tuple((_light_key(li), sh) for li, sh in lights)


def remember_media(vs, k, media):
    vs.media = (k, media)


def _media_for(vs, desc, data, data_key, density):
    k = (data_key, json.dumps(desc, sort_keys=True), density)
    hit = vs.media
    if hit is None or hit[0] != k:
        hit = vs.media = (k, material_eval.evaluate_media(desc, data["grids"], data["shape"],
                                                          density_scale=density))
    return hit[1], k


def _positions(vs, shape, a2w):
    k = (tuple(shape), tuple(np.round(a2w.ravel(), 12)))
    hit = vs.centres
    if hit is None or hit[0] != k:
        hit = vs.centres = (k, lighting.voxel_centres(shape, a2w))
    return hit[1]


def _transmittance(ss, vs, light, ext, a2w, mkey, interp, sub, threads):
    """T_l, from the cache when neither the light nor the volume changed. -> (T, serial, built?)."""
    k = (_light_key(light), mkey, tuple(np.round(a2w.ravel(), 9)), interp, sub)
    hit = vs.trans.get(light.name)
    if hit is not None and hit[0] == k:
        return hit[1], hit[2], False
    view = lighting.transmittance_request(light, a2w)
    zeros = np.zeros(ext.shape + (3,), np.float32)
    _, t = core_call.core().build(ext, zeros, interpolation=interp, subgrid=sub, threads=threads, **view)
    ss.light_build_count += 1
    vs.trans[light.name] = (k, t, ss.light_build_count)
    return t, ss.light_build_count, True


def in_scatter(scene, depsgraph, obj, cam, desc, data, data_key, ext, emi, a2w, interp, sub, threads):
    """-> (emission with single scattering folded in, lit?). `cam` is the evaluated camera."""
    ss = state.of_scene(scene)
    vs = state.of_volume(scene, obj)
    vs.dominant = None
    vs.light_stats = []
    vs.last_a2w = a2w
    if not obj.rayvolume.use_lighting:
        return emi, False
    lights, warn = scene_lights(scene, depsgraph)
    media, mkey = _media_for(vs, desc, data, data_key, grids_read.density_scale(obj, depsgraph))
    sca = media["scattering"]
    smax = media.get("scattering_max")
    if smax is None:
        smax = float(np.max(sca)) if sca.size else 0.0
    stats = vs.light_stats
    if smax <= 0.0 or not lights:
        for li, _ in lights:
            stats.append({"light": li.name, "status": "skipped: no scattering", "time": 0.0})
        return emi, False
    shape = tuple(data["shape"])
    h = lighting.voxel_size(a2w)
    corners = camera_math.hull_corners(shape, a2w)
    lo, hi = corners.min(axis=0) - 0.5 * h, corners.max(axis=0) + 0.5 * h
    terms = []
    best = None
    for li, shadows in lights:
        t0 = time.perf_counter()
        if lighting.influence_bound(li, lo, hi, smax, media["anisotropy"], h) < lighting.NEGLIGIBLE:
            stats.append({"light": li.name, "status": "skipped: negligible", "time": 0.0})
            continue
        t, serial, built = _transmittance(ss, vs, li, ext, a2w, mkey, interp, sub, threads)
        terms.append((li, t))
        stats.append({"light": li.name, "status": "built" if built else "cached",
                      "time": time.perf_counter() - t0})
        if shadows and (best is None or float(np.mean(li.power)) > float(np.mean(best[0].power))):
            best = (li, t, serial)
    if not terms:
        return emi, True
    if best is not None:
        vs.dominant = best
    m = camera_math.as_matrix(cam.matrix_world)
    if cam.data.type == "ORTHO":
        eye, view_dir = None, -m[:3, 2]
    else:
        eye, view_dir = m[:3, 3], None
    pos = _positions(vs, shape, a2w)
    add = lighting.in_scattered(sca, media["anisotropy"], terms, pos, h, eye=eye, view_direction=view_dir)
    return np.ascontiguousarray(emi + add, dtype=np.float32), True
