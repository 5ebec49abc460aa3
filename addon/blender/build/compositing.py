"""Direct compositing per render (logic/compositing.py): its per-frame constants, whether this
frame can have it, and the switch (the groups' RV_direct and the hulls' hide_render together, so
the fog is never composited twice nor left out).

Renders only: the viewport (whose world is often the look-dev one, and whose view is not the
camera's) keeps the hull. A frame that cannot have it (a transparent film, an uncomposited surface
behind a volume, ...) renders with the hull, as before; the panel says why.
"""
import bpy
import numpy as np

from ...logic import camera_math, compositing
from .. import names, state
from ..shading import node_groups, wrap_materials, wrap_world
from . import volume_slices, volume_update

GEOMETRY = {"MESH", "CURVE", "SURFACE", "META", "FONT", "CURVES", "POINTCLOUD", "GREASEPENCIL", "GPENCIL"}
EEVEE = {"BLENDER_EEVEE", "BLENDER_EEVEE_NEXT"}


def world_corners(obj, matrix_world=None):
    m = camera_math.as_matrix(obj.matrix_world if matrix_world is None else matrix_world)
    pts = np.array([tuple(c) for c in obj.bound_box], dtype=np.float64)
    return (m[:3, :3] @ pts.T).T + m[:3, 3]


def _volumes(scene, depsgraph):
    """-> ([(hull, volume object, composite, world composite, array -> world, box corners (world),
    box far corner)] of the volumes built so far, names of the hulls whose volume is not built)."""
    out, unbuilt = [], []
    by_id = state.volumes_by_id(scene)
    ss = state.of_scene(scene)
    for hull in state.hulls(scene):
        vid = hull.get(names.VOLUME_KEY)
        obj, vs = by_id.get(vid), ss.volumes.get(vid)
        if obj is None or vs is None or vs.a2o is None or vs.shape is None:
            unbuilt.append(hull.get(names.SOURCE_KEY, hull.name))
            continue
        composite = state.part(bpy.data.node_groups, scene, vid, "composite")
        world_group = state.part(bpy.data.node_groups, scene, vid, "world_composite")
        a2w = camera_math.as_matrix(obj.evaluated_get(depsgraph).matrix_world) @ vs.a2o
        if abs(np.linalg.det(a2w[:3, :3])) < 1e-30:    # scaled to 0 since (its build reports it)
            unbuilt.append(hull.get(names.SOURCE_KEY, hull.name))
            continue
        box = (a2w[:3, :3] @ camera_math.hull_corners(vs.shape, np.eye(4)).T).T + a2w[:3, 3]
        out.append((hull, obj, composite, world_group, a2w, box, np.asarray(vs.shape, dtype=np.float64) - 1.0))
    return out, unbuilt


def _has_nodes(group):
    return group is not None and "RV_direct" in group.nodes    # (made by an older version: no)


def _surfaces(scene, depsgraph):
    """-> (object, world-space bound-box corners, its materials) of everything the camera can see
    that has a surface: the scene's objects (also those hidden in the viewport but rendered) and
    the depsgraph's instances (collections, particles, geometry nodes)."""
    for o in scene.objects:
        if o.type in GEOMETRY and not names.tagged(o) and not o.hide_render and o.visible_camera:
            # The evaluated object's materials: geometry nodes may set others than its slots hold.
            ev = o.evaluated_get(depsgraph)
            yield o, world_corners(o), [s.material.original if s.material is not None else None
                                        for s in ev.material_slots]
    for inst in depsgraph.object_instances:
        ob = inst.object
        if inst.is_instance and ob.type in GEOMETRY and not names.tagged(ob.original) \
                and ob.original.visible_camera:
            yield ob.original, world_corners(ob, inst.matrix_world), \
                [s.material.original if s.material is not None else None for s in ob.material_slots]


def facts(scene, depsgraph, cam, vols, unbuilt, rendering):
    """What decides direct compositing for this frame (logic/compositing.choose)."""
    f = {"rendering": rendering, "other_engine": scene.render.engine not in EEVEE,
         "baked": any(getattr(state.part(bpy.data.images, scene, h.get(names.VOLUME_KEY), "atlas"), "source",
                              "GENERATED") == "SEQUENCE" for h, *_ in vols),
         "film_transparent": scene.render.film_transparent,
         "panoramic": cam.data.type == "PANO",
         "no_world": scene.world is None}
    if not f["rendering"] or f["other_engine"] or f["baked"] or f["film_transparent"] or f["panoramic"]:
        return f
    if unbuilt:
        f["unbuilt"] = f"'{unbuilt[0]}'"
        return f
    ortho = cam.data.type == "ORTHO"
    cmw = camera_math.as_matrix(cam.matrix_world)
    rects = []
    for hull, obj, composite, world_group, _, box, _ in vols:
        if volume_slices.guest_ids(hull):
            f["slices"] = True
        if world_group is None:
            f["coloured"] = True
        elif not (_has_nodes(world_group) and _has_nodes(composite) and wrap_world.uses(scene.world, world_group)):
            f["unwrapped"] = f"the world '{scene.world.name}'" if scene.world is not None else "the world"
        rects.append((obj.name, compositing.screen_rect(box, cmw, ortho, cam.data.clip_start)))
    for i, (na, ra) in enumerate(rects):
        for nb, rb in rects[i + 1:]:
            if compositing.rects_overlap(ra, rb):
                f["overlap"] = f"'{na}' and '{nb}'"
    if any(f.get(k) for k in ("slices", "coloured", "unwrapped", "overlap")):
        return f
    for ob, pts, mats in _surfaces(scene, depsgraph):
        for _, _, composite, _, _, box, _ in vols:
            if not compositing.is_behind(pts, box, cmw, ortho, cam.data.clip_start):
                continue
            if not mats or any(m is None or not wrap_materials.uses(m, composite) for m in mats):
                f["unwrapped"] = f"'{ob.name}'"
                return f
    return f


def update(scene, depsgraph, rendering):
    """Constants, the choice and the switch for this frame. rendering: a final render is starting."""
    if not rendering:       # the viewport: the hull; the constants are only read while direct
        switch(scene, False)
        return
    cam = volume_update.active_camera(scene)
    if cam is None or cam.type != "CAMERA":     # (refresh reports the camera problem)
        switch(scene, False)
        return
    cam = cam.evaluated_get(depsgraph)
    vols, unbuilt = _volumes(scene, depsgraph)
    f = facts(scene, depsgraph, cam, vols, unbuilt, rendering)
    direct, why = compositing.choose(f)
    if not f["panoramic"]:
        frame = [tuple(v) for v in cam.data.view_frame(scene=scene)]
        cmw = camera_math.as_matrix(cam.matrix_world)
        for hull, obj, composite, world_group, a2w, box, hi in vols:
            ray = compositing.ray_constants(a2w, cmw, cam.data.type == "ORTHO", frame)
            for g in (composite, world_group):
                if _has_nodes(g):
                    node_groups.set_ray_constants(g, ray, hi)
    switch(scene, direct)
    state.of_scene(scene).compositing = (direct, why)


def switch(scene, direct):
    """The hulls drawn or not, and the groups' RV_direct, together."""
    for hull in state.hulls(scene):
        if hull.hide_render != direct:
            hull.hide_render = direct
        vid = hull.get(names.VOLUME_KEY)
        for kind in ("composite", "world_composite"):
            g = state.part(bpy.data.node_groups, scene, vid, kind)
            if _has_nodes(g) and node_groups.is_direct(g) != direct:
                g.nodes["RV_direct"].outputs[0].default_value = 1.0 if direct else 0.0
