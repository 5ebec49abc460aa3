"""Set up, refresh and remove the ray-volume of every visible Volume object of a scene."""
import traceback

import bpy
import numpy as np
from mathutils import Vector

from ..logic import camera_math
from . import names
from .build import joint_volumes, shadows, volume_slices, volume_update
from .shading import mesh_index, node_groups, wrap_materials

last_errors = []     # from handler runs (no operator to report to); shown in the panel


def _collection(scene):
    coll = bpy.data.collections.get(names.COLLECTION)
    if coll is None:
        coll = names.tag(bpy.data.collections.new(names.COLLECTION))
    if coll.name not in scene.collection.children:
        scene.collection.children.link(coll)
    return coll


def _image(obj, kind="atlas"):
    return node_groups.data_image(obj, kind)


def _rgb_image(scene, depsgraph, obj):
    """The transmittance image if the volume's absorption is coloured (created here, in setup,
    never in a handler); removes a stale one when it is grey now."""
    if volume_update.is_coloured(scene, depsgraph, obj):
        return _image(obj, volume_update.RGB_IMAGE)
    old = bpy.data.images.get(names.per_volume(volume_update.RGB_IMAGE, obj.name))
    if old is not None and names.tagged(old):
        bpy.data.images.remove(old)
    return None


def _hull(scene, obj, sampler):
    name = names.per_volume("hull", obj.name)
    mesh = bpy.data.meshes.get(name)
    if mesh is None:
        mesh = names.tag(bpy.data.meshes.new(name))
        mesh.from_pydata([(0.0, 0.0, 0.0)] * 8, [], camera_math.HULL_FACES)
        mesh.attributes.new(node_groups.HULL_INDEX_ATTRIBUTE, "FLOAT_VECTOR", "POINT")
    mat = bpy.data.materials.get(name)
    if mat is None:
        mat = names.tag(bpy.data.materials.new(name))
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
    hull = bpy.data.objects.get(name)
    if hull is None:
        hull = names.tag(bpy.data.objects.new(name, mesh))
    hull[names.SOURCE_KEY] = obj.name
    hull.parent = obj
    hull.matrix_parent_inverse.identity()
    hull.hide_select = True
    coll = _collection(scene)
    if hull.name not in coll.objects:
        coll.objects.link(hull)
    return hull


def _world_box(obj):
    pts = np.array([(obj.matrix_world @ Vector(c))[:] for c in obj.bound_box])
    return pts.min(axis=0), pts.max(axis=0)


def _wrap_meshes(scene, obj, composite, corners_object, reports):
    m = camera_math.as_matrix(obj.matrix_world)
    cw = (m @ np.c_[corners_object, np.ones(len(corners_object))].T).T[:, :3]
    vmin, vmax = cw.min(axis=0), cw.max(axis=0)
    for o in scene.objects:
        if o.type != "MESH" or names.tagged(o) or not o.visible_get():
            continue
        bmin, bmax = _world_box(o)
        if not camera_math.boxes_overlap(vmin, vmax, bmin, bmax):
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
    return msg if setup else msg + " [per-frame update skipped; run Set Up again once fixed]"


def _abandon(scene, depsgraph, group, hidden):
    """A group failed during Set Up: nothing of it is left half-made. Its composite comes off the
    meshes, its datablocks go, and its volumes' materials are shown to Eevee again (Eevee's own
    volumetrics draw them) unless another volume still renders with the same material."""
    composite = bpy.data.node_groups.get(names.per_volume("composite", group[0].name))
    if composite is not None:
        for mat in bpy.data.materials:
            wrap_materials.detach(mat, composite)
    for member in group:
        _remove_volume(member.name)
        _remove_slices(member.name)
    others = {volume_update.volume_material(o, depsgraph) for o in candidate_volumes(scene) if o not in group}
    for member in group:
        mat = volume_update.volume_material(member, depsgraph)
        if mat is not None and mat not in others and wrap_materials.is_wrapped(mat) \
                and not wrap_materials.composite_nodes(mat):
            wrap_materials.unwrap(mat)
    for mat in hidden:
        if mat not in others and wrap_materials.is_wrapped(mat):
            wrap_materials.unwrap(mat)


def _drop_empty_collection():
    coll = bpy.data.collections.get(names.COLLECTION)
    if coll is not None and names.tagged(coll) and not coll.objects and not coll.children:
        bpy.data.collections.remove(coll)


def setup(scene, depsgraph):
    """-> list of (level, message). Idempotent: a second run changes nothing more. A volume that
    fails is reported naming it and leaves nothing behind; the others are still set up."""
    reports = []
    why = volume_update.camera_problem(scene)
    if why:
        return [("ERROR", f"{why}: nothing set up")]
    volumes = candidate_volumes(scene)
    if not volumes:
        return [("WARNING", "no visible Volume object in the scene")]
    stats = []
    slices = scene.rayvolume.overlap_method == "SLICES"
    # Overlapping volumes share one joint ray-volume, named after the group's first member
    # (SLICES: the first member, the host, keeps its own; the others are drawn as slices in it).
    plan = joint_volumes.plan(scene, depsgraph, volumes)
    _drop_stale(scene, {g[0].name for g in plan}, {v.name for g in plan for v in g[1:]} if slices else set())
    for group in plan:
        obj = group[0]
        guests = group[1:] if slices else []
        hidden = []
        try:
            image = _image(obj)
            # Coloured absorption: a second atlas, same layout, with RGB transmittance.
            image_rgb = _rgb_image(scene, depsgraph, obj)
            sampler = node_groups.sampler_group(obj, image, image_rgb)
            composite = node_groups.composite_group(obj, sampler)
            hull = _hull(scene, obj, sampler)
            joint_volumes.mark_hull(hull, [obj] if slices else group)
            volume_slices.mark_guests(hull, guests)
            if len(group) > 1 and not slices:
                st = joint_volumes.update(scene, depsgraph, group, hull, image, sampler, force=True)
            else:
                st = volume_update.update(scene, depsgraph, obj, hull, image, sampler, force=True)
            guest_stats = []
            for g in guests:
                volume_slices.setup(scene, obj, g, sampler, _collection(scene))
                guest_stats.append(volume_slices.update(scene, depsgraph, obj, g, force=True))
            for member in group:
                mat = volume_update.volume_material(member, depsgraph)
                if wrap_materials.hide_from_eevee(mat) is not None:
                    hidden.append(mat)
            _wrap_meshes(scene, obj, composite, st["corners"], reports)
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
        _drop_empty_collection()
    return reports


def _parts(volume_name):
    for kind, coll in (("hull", bpy.data.objects), ("hull", bpy.data.meshes), ("hull", bpy.data.materials),
                       ("slices", bpy.data.objects), ("slices", bpy.data.meshes), ("slices", bpy.data.materials),
                       ("composite", bpy.data.node_groups), ("sampler", bpy.data.node_groups),
                       ("medium_sampler", bpy.data.node_groups), ("medium", bpy.data.images),
                       ("atlas", bpy.data.images), (volume_update.RGB_IMAGE, bpy.data.images)):
        db = coll.get(names.per_volume(kind, volume_name))
        if db is not None and names.tagged(db):
            yield coll, db


def _remove_slices(volume_name):
    for kind, coll in (("slices", bpy.data.objects), ("slices", bpy.data.meshes), ("slices", bpy.data.materials),
                       ("medium_sampler", bpy.data.node_groups), ("medium", bpy.data.images)):
        db = coll.get(names.per_volume(kind, volume_name))
        if db is not None and names.tagged(db):
            coll.remove(db)
    volume_slices.forget(volume_name)


def _drop_stale(scene, anchors, guests):
    """Set Up again after the groups or the overlap method changed: remove the hulls of volumes
    that are no longer a group's anchor (their meshes unwrapped first, so that they are wrapped
    again with the right composite) and the slices of volumes that are no longer guests."""
    for hull in hulls(scene):
        src = hull[names.SOURCE_KEY]
        if src in anchors:
            continue
        composite = bpy.data.node_groups.get(names.per_volume("composite", src))
        for mat in bpy.data.materials:
            if composite is not None:
                wrap_materials.detach(mat, composite)
        _remove_volume(src)
    for o in [o for o in bpy.data.objects if names.tagged(o) and volume_slices.GUEST_KEY in o]:
        if o[volume_slices.GUEST_KEY] not in guests:
            _remove_slices(o[volume_slices.GUEST_KEY])


def _remove_volume(volume_name):
    for coll, db in list(_parts(volume_name)):
        coll.remove(db)
    volume_update.forget(volume_name)
    joint_volumes.forget(volume_name)
    volume_slices.forget(volume_name)


def hulls(scene):
    return [o for o in scene.objects if names.tagged(o) and names.SOURCE_KEY in o]


def _note_errors(errors):
    """Handler errors: shown in the panel (last_errors); printed once, not again every frame."""
    if errors != last_errors:
        for e in errors:
            if e not in last_errors:
                print("rayvolume:", e)
    last_errors[:] = errors


def refresh(scene, depsgraph, force=False):
    """Handler work: rebuild the volumes whose inputs changed. -> number rebuilt. Never raises for
    one volume's problem: it is reported (last_errors) and the other volumes carry on."""
    stats = []
    errors = []
    found = hulls(scene)
    why = volume_update.camera_problem(scene) if found else None
    if why:        # one report for the scene, not one per volume
        _note_errors([why])
        return 0
    for hull in found:
        src = hull[names.SOURCE_KEY]
        try:
            st, more = _refresh_one(scene, depsgraph, hull, force)
        except Exception as e:  # noqa: BLE001
            errors.append(failure(src, e, setup=False))
            continue
        stats.extend(x for x in [st] if x is not None)
        for x in more:
            if isinstance(x, Exception):
                errors.append(failure(src, x, setup=False))
            elif x is not None:
                stats.append(x)
    if errors or stats:
        _note_errors(errors)
    if stats:
        _record_stats(scene, stats)
    return len(stats)


def _refresh_one(scene, depsgraph, hull, force):
    """-> (the volume's or group's stats or None, [each guest's stats, None or exception])."""
    src = hull[names.SOURCE_KEY]
    obj = scene.objects.get(src)
    image = bpy.data.images.get(names.per_volume("atlas", src))
    sampler = bpy.data.node_groups.get(names.per_volume("sampler", src))
    if obj is None or image is None or sampler is None:
        return None, []
    members = joint_volumes.members_of(scene, hull)
    if members == []:       # a member of the joint group is gone: Set Up again regroups
        return None, []
    if members:
        st = joint_volumes.update(scene, depsgraph, members, hull, image, sampler, force=force)
    else:
        st = volume_update.update(scene, depsgraph, obj, hull, image, sampler, force=force)
    more = []
    for g in volume_slices.guests_of(scene, hull):     # after the host: they read its last build
        try:
            more.append(volume_slices.update(scene, depsgraph, obj, g, force=force))
        except Exception as e:  # noqa: BLE001
            more.append(e)
    # Meshes that moved relative to the volume (no rebuild needed): their own maps only.
    mesh_index.update(scene, depsgraph, obj, bpy.data.node_groups.get(names.per_volume("composite", src)))
    return st, more


def remove(scene):
    """Restore the scene exactly: unwrap materials, delete everything tagged as ours."""
    for mat in bpy.data.materials:
        if wrap_materials.is_wrapped(mat):
            wrap_materials.unwrap(mat)
    mesh_index.clear(bpy.data.objects)
    for coll in (bpy.data.objects, bpy.data.meshes, bpy.data.materials, bpy.data.node_groups,
                 bpy.data.images, bpy.data.collections, bpy.data.actions):
        for db in [d for d in coll if names.tagged(d)]:
            coll.remove(db)
    if scene.rayvolume.is_setup:
        scene.rayvolume.is_setup = False
    volume_update.forget()
    joint_volumes.forget()
    volume_slices.forget()
    last_errors.clear()
