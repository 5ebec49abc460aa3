"""Set up, refresh and remove the ray-volume of every visible Volume object of a scene."""
import traceback

import bpy
import numpy as np

from ..logic import camera_math
from ..logic import compositing as logic_compositing
from . import names, state
from .build import compositing, joint_volumes, overlap_methods, shadows, volume_slices, volume_update
from .shading import mesh_index, node_groups, wrap_materials, wrap_world

def errors(scene):
    """Problems from handler runs (no operator to report them to), shown in the panel."""
    return state.of_scene(scene, create=False).errors


def _collection(scene):
    """The scene's own collection of hulls and slices (each set-up scene has one)."""
    sid = state.identity(scene, create=True)
    for coll in scene.collection.children:
        if names.is_part(coll, sid, None, "collection"):
            return coll
    coll = state.own(bpy.data.collections.new(names.COLLECTION), scene, None, "collection")
    scene.collection.children.link(coll)
    return coll


def _image(scene, obj, kind="atlas"):
    return node_groups.data_image(scene, obj, kind)


def _rgb_image(scene, depsgraph, obj):
    """The transmittance image if the volume's absorption is coloured (created here, in setup,
    never in a handler); removes a stale one when it is grey now."""
    if volume_update.is_coloured(scene, depsgraph, obj):
        return _image(scene, obj, volume_update.RGB_IMAGE)
    old = state.part(bpy.data.images, scene, state.identity(obj), volume_update.RGB_IMAGE)
    if old is not None:
        bpy.data.images.remove(old)
    return None


def _hull(scene, obj, sampler):
    vid = state.identity(obj, create=True)
    name = names.per_volume("hull", obj.name)
    mesh = state.part(bpy.data.meshes, scene, vid, "hull")
    if mesh is None:
        mesh = state.own(bpy.data.meshes.new(name), scene, vid, "hull")
        mesh.from_pydata([(0.0, 0.0, 0.0)] * 8, [], camera_math.HULL_FACES)
        mesh.attributes.new(node_groups.HULL_INDEX_ATTRIBUTE, "FLOAT_VECTOR", "POINT")
    mat = state.part(bpy.data.materials, scene, vid, "hull")
    if mat is None:
        mat = state.own(bpy.data.materials.new(name), scene, vid, "hull")
    if not mat.use_nodes:  # always on in Blender 5, needed on 4.2
        mat.use_nodes = True
    variant = "rgb" if node_groups.RGB_OUTPUT in sampler.interface.items_tree else ""
    if mat.get(names.TAG) != names.NODE_VERSION or len(mat.node_tree.nodes) < 4 \
            or mat.get(node_groups.VARIANT_KEY, "") != variant:
        node_groups.build_hull_tree(mat, sampler)
    # BLENDED with back faces: the far side of the hull carries C(z_e) and t(z_e) (docs/method.md 3-4).
    mat.surface_render_method = "BLENDED"
    mat.use_backface_culling = False
    mat.show_transparent_back = True
    if not mesh.materials:
        mesh.materials.append(mat)
    hull = state.part(bpy.data.objects, scene, vid, "hull")
    if hull is None:
        hull = state.own(bpy.data.objects.new(name, mesh), scene, vid, "hull")
    hull[names.SOURCE_KEY] = obj.name
    if hull.parent != obj:
        hull.parent = obj
    hull.matrix_parent_inverse.identity()
    hull.hide_select = True
    coll = _collection(scene)
    if hull.name not in coll.objects:
        coll.objects.link(hull)
    return hull


def _world_box(obj):
    pts = compositing.world_corners(obj)
    return pts.min(axis=0), pts.max(axis=0)


def _wrap_meshes(scene, obj, composite, corners_object, reports):
    """The meshes in the volume's box, and those behind it from the camera (direct compositing,
    build/compositing.py, composites the fog on them instead of the hull)."""
    m = camera_math.as_matrix(obj.matrix_world)
    cw = (m @ np.c_[corners_object, np.ones(len(corners_object))].T).T[:, :3]
    vmin, vmax = cw.min(axis=0), cw.max(axis=0)
    cam = volume_update.active_camera(scene)
    cmw = camera_math.as_matrix(cam.matrix_world)
    ortho = cam.data.type == "ORTHO"
    for o in scene.objects:
        if o.type != "MESH" or names.tagged(o) or not o.visible_get():
            continue
        bmin, bmax = _world_box(o)
        if not camera_math.boxes_overlap(vmin, vmax, bmin, bmax) and not logic_compositing.is_behind(
                compositing.world_corners(o), cw, cmw, ortho, cam.data.clip_start):
            continue
        for slot in o.material_slots:
            mat = slot.material
            if mat is None or names.tagged(mat):
                continue
            if wrap_materials.is_stale(mat):    # wrapped by an older version: wrap it anew
                wrap_materials.unwrap(mat)
            ok, warn = wrap_materials.wrap_surface(mat, composite)
            if warn:
                reports.append(("WARNING", f"{o.name}: {warn}"))


def _wrap_world(scene, obj, sampler, reports):
    group = node_groups.world_composite_group(scene, obj, sampler)
    if group is None:
        return
    world = scene.world
    if world is None:
        # Eevee draws no world as black; a black world of ours (Remove deletes it) draws the same
        # and carries the fog over it.
        world = bpy.data.worlds.new(names.PREFIX + "world")
        names.tag(world)
        names.mark_part(world, state.identity(scene, create=True), None, "world")
        if world.node_tree is None or bpy.app.version < (5, 0, 0):
            world.use_nodes = True      # (always on in Blender 5, needed on 4.2)
        bg = next((n for n in world.node_tree.nodes if n.bl_idname == "ShaderNodeBackground"), None)
        if bg is not None:
            bg.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
        world.color = (0.0, 0.0, 0.0)
        scene.world = world
    if wrap_world.is_stale(world):      # wrapped by an older version: wrap it anew
        wrap_world.unwrap(world)
    note = wrap_world.wrap(world, group)
    if note:
        reports.append(("INFO", note))


def candidate_volumes(scene):
    return [o for o in scene.objects if o.type == "VOLUME" and o.visible_get()
            and o.rayvolume.enabled and not names.tagged(o)]


def _record_stats(scene, stats):
    s = scene.rayvolume
    s.time_read = sum(x["read"] for x in stats)
    s.time_core = sum(x["core"] for x in stats)
    s.time_upload = sum(x["upload"] for x in stats)
    s.voxels_built = sum(x["built"] for x in stats)
    s.voxels_total = sum(x["total"] for x in stats)


def _name(hull):
    return hull.get(names.SOURCE_KEY, hull.name)


SKIPPED = " [per-frame update skipped; run Set Up again once fixed]"   # a handler's failure() ends so


def failure(name, e, setup=True):
    """The report for an exception out of one volume's build: ours name the object already; any
    other is a defect, named with its type, its traceback on the console. Set Up leaves a failed
    volume to Eevee's own volumetrics; a handler only skips it (its last build stays)."""
    if isinstance(e, volume_update.VolumeError):
        msg = str(e)
    else:
        traceback.print_exception(e)
        msg = f"{name}: could not be built ({type(e).__name__}: {e})"
        if setup:
            msg += "; it is left to Eevee's own volumetrics"
    return msg if setup else msg + SKIPPED


def _abandon(scene, depsgraph, group, hidden):
    """A group failed during Set Up: nothing of it is left half-made. Its composite comes off the
    meshes, its datablocks go, and its volumes' materials are shown to Eevee again (Eevee's own
    volumetrics draw them) unless another volume still renders with the same material."""
    for member in group:        # (the composite comes off the meshes there)
        _remove_volume(scene, state.identity(member))
    others = {volume_update.volume_material(o, depsgraph) for o in candidate_volumes(scene) if o not in group}
    for member in group:
        mat = volume_update.volume_material(member, depsgraph)
        if mat is not None and mat not in others and wrap_materials.is_wrapped(mat) \
                and not wrap_materials.composite_nodes(mat):
            wrap_materials.unwrap(mat)
    for mat in hidden:
        if mat not in others and wrap_materials.is_wrapped(mat):
            wrap_materials.unwrap(mat)


def _drop_empty_collection(scene):
    sid = state.identity(scene)
    for coll in [c for c in scene.collection.children if names.is_part(c, sid, None, "collection")]:
        if not coll.objects and not coll.children:
            bpy.data.collections.remove(coll)


def setup(scene, depsgraph):
    """-> list of (level, message). Idempotent: a second run changes nothing more. A volume that
    fails is reported naming it and leaves nothing behind; the others are still set up."""
    reports = []
    why = volume_update.camera_problem(scene)
    if why:
        return [("ERROR", f"{why}: nothing set up")]
    state.identity(scene, create=True)
    reports.extend(("WARNING", m) for m in _replace_legacy())
    reports.extend(("WARNING", m) for m in _tidy(scene))
    volumes = candidate_volumes(scene)
    state.dedupe(scene, [o for o in scene.objects if o.type == "VOLUME"])
    copies = state.of_scene(scene).copies
    for v in volumes:
        orig = copies.pop(state.identity(v, create=True), None)
        if orig is not None:
            reports.append(("WARNING", f"{v.name}: a copy of the set-up volume '{orig}': given a ray-volume "
                                       "of its own"))
    if not volumes:
        if not hulls(scene):
            scene.rayvolume.is_setup = False
        return reports + [("WARNING", "no visible Volume object in the scene")]
    stats = []
    method = overlap_methods.chosen(scene)
    # Overlapping volumes: a group per overlap_methods' method, its anchor first (JOINT: one joint
    # ray-volume named after it; SLICES: the anchor, the host, keeps its own, the others are slices).
    plan = overlap_methods.plan(scene, depsgraph, volumes)
    _drop_stale(scene, {state.identity(g[0]) for g in plan},
                {state.identity(v) for g in plan for v in g[1:]} if method.key == "SLICES" else set())
    for group in plan:
        obj = group[0]
        hidden = []
        try:
            image = _image(scene, obj)
            # Coloured absorption: a second atlas, same layout, with RGB transmittance.
            image_rgb = _rgb_image(scene, depsgraph, obj)
            sampler = node_groups.sampler_group(scene, obj, image, image_rgb)
            composite = node_groups.composite_group(scene, obj, sampler)
            hull = _hull(scene, obj, sampler)
            method.mark(hull, group)
            method.make(scene, group, sampler, _collection(scene))
            st, *guest_stats = method.build(scene, depsgraph, group, hull, image, sampler, force=True)
            for member in group:
                mat = volume_update.volume_material(member, depsgraph)
                if wrap_materials.hide_from_eevee(mat) is not None:
                    hidden.append(mat)
            _wrap_meshes(scene, obj, composite, st["corners"], reports)
            _wrap_world(scene, obj, sampler, reports)
            mesh_index.update(scene, depsgraph, obj, composite)
            shadows.setup(scene, obj, composite, st["corners"], hull, reports)
        except Exception as e:  # noqa: BLE001 (one volume's problem: report it, carry on)
            reports.append(("ERROR", failure(obj.name, e)))
            _abandon(scene, depsgraph, group, hidden)
            continue
        stats.append(st)
        stats.extend(x for x in guest_stats if x is not None)
        reports.extend(("WARNING", w) for w in st["warnings"])
        for x in guest_stats:
            reports.extend(("WARNING", w) for w in (x or {}).get("warnings", []))
    if stats:
        scene.rayvolume.is_setup = True
        _record_stats(scene, stats)
    elif not hulls(scene):
        scene.rayvolume.is_setup = False
        _drop_empty_collection(scene)
    return reports


PART_COLLECTIONS = ("objects", "meshes", "materials", "node_groups", "images")


def _parts(scene, volume_id):
    """Every datablock the add-on made for this scene's volume (hull, slices, groups, images)."""
    sid = state.identity(scene)
    for attr in PART_COLLECTIONS:
        coll = getattr(bpy.data, attr)
        for db in coll:
            if names.tagged(db) and db.get(names.SCENE_KEY) == sid and db.get(names.VOLUME_KEY) == volume_id:
                yield coll, db


SLICE_KINDS = ("slices", "medium_sampler", "medium")


def _remove_slices(scene, volume_id):
    for coll, db in [(c, d) for c, d in _parts(scene, volume_id) if d.get(names.KIND_KEY) in SLICE_KINDS]:
        coll.remove(db)
    vs = state.of_scene(scene).volumes.get(volume_id)
    if vs is not None:
        vs.slice_key = vs.medium_key = None


def _drop_stale(scene, anchors, guests):
    """Set Up again after the groups or the overlap method changed: remove the hulls of volumes
    that are no longer a group's anchor (their meshes unwrapped first, so that they are wrapped
    again with the right composite) and the slices of volumes that are no longer guests (ids)."""
    for hull in hulls(scene):
        if hull.get(names.VOLUME_KEY) not in anchors:
            _remove_volume(scene, hull.get(names.VOLUME_KEY))
    for o in [o for o in scene.objects if names.tagged(o) and o.get(names.KIND_KEY) == "slices"]:
        if o.get(names.VOLUME_KEY) not in guests:
            _remove_slices(scene, o.get(names.VOLUME_KEY))


def _remove_volume(scene, volume_id):
    """Everything of one volume in this scene: its composite out of the meshes' materials, its
    datablocks, its meshes' maps, its state (the one place a volume is forgotten)."""
    composite = state.part(bpy.data.node_groups, scene, volume_id, "composite")
    if composite is not None:
        for mat in bpy.data.materials:
            wrap_materials.detach(mat, composite)
    world_group = state.part(bpy.data.node_groups, scene, volume_id, "world_composite")
    if world_group is not None:
        for world in bpy.data.worlds:
            wrap_world.detach(world, world_group)
    for coll, db in list(_parts(scene, volume_id)):
        coll.remove(db)
    if volume_id is not None:
        mesh_index.clear(scene.objects, [volume_id])
    state.forget(scene, volume_id)


def _volume_materials_in_use():
    """The volume materials of the volumes that still have a ray-volume, in any scene."""
    used = set()
    for sc in bpy.data.scenes:
        by_id = state.volumes_by_id(sc)
        for hull in hulls(sc):
            ids = [hull.get(names.VOLUME_KEY)]
            ids += joint_volumes.member_ids(hull) + volume_slices.guest_ids(hull)
            for v in ids:
                o = by_id.get(v)
                if o is None:
                    continue
                used.update(s.material for s in o.material_slots if s.material is not None)
                used.update(m for m in getattr(o.data, "materials", ()) if m is not None)
    return used


def _restore_volume_materials():
    """Volume materials hidden from Eevee whose volumes have no ray-volume any more: restored."""
    used = _volume_materials_in_use()
    for mat in bpy.data.materials:
        if wrap_materials.is_hidden_volume(mat) and mat not in used:
            wrap_materials.unwrap(mat)


def _tidy(scene):
    """The parts of volumes that left the scene (deleted, unlinked) are removed. -> messages."""
    by_id = state.volumes_by_id(scene)
    out = []
    for hull in hulls(scene):
        vid = hull.get(names.VOLUME_KEY)
        if vid not in by_id:
            out.append(f"'{_name(hull)}' is no longer in scene '{scene.name}': its ray-volume (hull, images, "
                       "composites in the meshes' materials) was removed")
            _remove_volume(scene, vid)
    for o in [o for o in scene.objects if names.tagged(o) and o.get(names.KIND_KEY) == "slices"]:
        if o.get(names.VOLUME_KEY) not in by_id:
            out.append(f"'{o.get(volume_slices.GUEST_KEY, o.name)}' is no longer in scene '{scene.name}': "
                       "its slices were removed")
            _remove_volume(scene, o.get(names.VOLUME_KEY))
    if out:
        _restore_volume_materials()
    return out


def _replace_legacy():
    """Datablocks made by a version before state.py (tagged, with no scene id: found by name, one
    collection for the whole file) are removed, their composites taken out of the materials, so
    that Set Up makes this version's. -> messages."""
    old = [(coll, db) for coll in (bpy.data.objects, bpy.data.meshes, bpy.data.materials, bpy.data.node_groups,
                                   bpy.data.images, bpy.data.collections)
           for db in coll if names.tagged(db) and names.SCENE_KEY not in db and db.name.startswith(names.PREFIX)
           and not db.name.startswith(names.PREFIX + "compare")]
    if not old:
        return []
    for _, g in old:
        if isinstance(g, bpy.types.NodeTree):
            for mat in bpy.data.materials:
                wrap_materials.detach(mat, g)
    for coll, db in old:
        coll.remove(db)
    return [f"{len(old)} datablocks made by an older version of the add-on were replaced"]


hulls = state.hulls


def _note_errors(ss, errors):
    """Handler errors: shown in the panel (errors(scene)); printed once, not again every frame."""
    if errors != ss.errors:
        for e in errors:
            if e not in ss.errors:
                print("rayvolume:", e)
    ss.errors[:] = errors


def refresh(scene, depsgraph, force=False, tidy=False):
    """Handler work: rebuild the volumes whose inputs changed. -> number rebuilt. Never raises for
    one volume's problem: it is reported (errors(scene)) and the other volumes carry on. tidy
    (frame changes outside renders): also remove the parts of volumes that left the scene."""
    stats = []
    errors = []
    ss = state.of_scene(scene)
    found = hulls(scene)
    why = volume_update.camera_problem(scene) if found else None
    if why:        # one report for the scene, not one per volume
        _note_errors(ss, [why])
        return 0
    for copy, orig in state.dedupe(scene, [o for o in scene.objects if o.type == "VOLUME"]):
        errors.append(f"{copy.name}: a copy of the set-up volume '{orig.name}', given an identity of its own; "
                      "run Set Up to give it its ray-volume (until then Eevee does not show it)")
    if tidy:
        errors.extend(_tidy(scene))
        found = hulls(scene)
    by_id = state.volumes_by_id(scene)
    for hull in found:
        src = _name(hull)
        more = []
        try:
            built = _refresh_one(scene, depsgraph, hull, by_id, force, errors, more)
        except Exception as e:  # noqa: BLE001
            errors.append(failure(src, e, setup=False))
            continue
        stats.extend(st for st in built if st is not None)
        errors.extend(failure(src, e, setup=False) for e in more)
    if errors or stats:
        _note_errors(ss, errors)
    if stats:
        _record_stats(scene, stats)
    return len(stats)


def _refresh_one(scene, depsgraph, hull, by_id, force, errors, more):
    """-> [the volume's or group's stats, each guest's] (None where unchanged); a guest's exception
    goes into `more`, a report into `errors`."""
    vid = hull.get(names.VOLUME_KEY)
    obj = by_id.get(vid)
    if obj is None:
        errors.append(f"'{_name(hull)}' is no longer in the scene: its ray-volume is removed at the next "
                      "frame change or Set Up")
        return []
    if hull.get(names.SOURCE_KEY) != obj.name:
        hull[names.SOURCE_KEY] = obj.name      # renamed: shown by that name
    image = state.part(bpy.data.images, scene, vid, "atlas")
    sampler = state.part(bpy.data.node_groups, scene, vid, "sampler")
    if image is None or sampler is None:
        return []
    method, group, gone = overlap_methods.group_of(scene, hull, obj, by_id)
    if gone:            # members that left the scene: the group goes on without them
        method.mark(hull, group)
        errors.append(f"{obj.name}: {gone} volume(s) of its overlap group left the scene; drawn without "
                      "them (run Set Up to regroup)")
    built = method.build(scene, depsgraph, group, hull, image, sampler, force=force, errors=more)
    # Meshes that moved relative to the volume (no rebuild needed): their own maps only.
    mesh_index.update(scene, depsgraph, obj, state.part(bpy.data.node_groups, scene, vid, "composite"))
    return built


def _mine(db, sid, alone):
    """Whether Remove in the scene `sid` deletes this tagged datablock: its own, or an untagged-
    by-scene one (made by an older version, or bake's actions) when no other scene is set up."""
    if not names.tagged(db):
        return False
    owner = db.get(names.SCENE_KEY)
    return owner == sid or (owner is None and alone)


def remove(scene):
    """Restore the scene exactly: unwrap materials, delete everything tagged as this scene's.
    Other set-up scenes of the file keep their datablocks and wrapped materials."""
    sid = state.identity(scene)
    others = state.scenes_setup_besides(scene)
    alone = not others
    for items, wrapping, kind in ((bpy.data.materials, wrap_materials, "composite"),
                                  (bpy.data.worlds, wrap_world, "world_composite")):
        groups = [g for g in bpy.data.node_groups if _mine(g, sid, alone) and g.get(names.KIND_KEY) == kind]
        for idb in items:
            if alone and wrapping.is_wrapped(idb):
                wrapping.unwrap(idb)
                continue
            for g in groups:
                wrapping.detach(idb, g)
    ids = {db.get(names.VOLUME_KEY) for attr in PART_COLLECTIONS for db in getattr(bpy.data, attr)
           if _mine(db, sid, alone)} - {None}
    mesh_index.clear(bpy.data.objects, None if alone else ids)
    for coll in (bpy.data.objects, bpy.data.meshes, bpy.data.materials, bpy.data.node_groups,
                 bpy.data.images, bpy.data.collections, bpy.data.worlds):
        for db in [d for d in coll if _mine(d, sid, alone)]:
            coll.remove(db)
    for act in [a for a in bpy.data.actions if names.tagged(a) and (a.users == 0 or _mine(a, sid, alone))]:
        bpy.data.actions.remove(act)
    if scene.rayvolume.is_setup:
        scene.rayvolume.is_setup = False
    if not alone:
        _restore_volume_materials()
    state.forget(scene)
    in_use = {state.identity(o) for s in others for o in s.objects}
    for o in scene.objects:
        if o.type == "VOLUME" and names.ID_KEY in o and state.identity(o) not in in_use:
            del o[names.ID_KEY]
    if names.ID_KEY in scene:
        del scene[names.ID_KEY]
