"""Set up, refresh and remove the ray-volume of every visible Volume object of a scene."""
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


def setup(scene, depsgraph):
    """-> list of (level, message). Idempotent: a second run changes nothing more."""
    reports = []
    if volume_update.active_camera(scene) is None:
        return [("ERROR", f"scene '{scene.name}' has no camera: nothing set up")]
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
        except volume_update.VolumeError as e:
            reports.append(("ERROR", str(e)))
            _remove_volume(obj.name)
            for g in guests:
                _remove_volume(g.name)
            continue
        stats.append(st)
        stats.extend(x for x in guest_stats if x is not None)
        reports.extend(("WARNING", w) for w in st["warnings"])
        for x in guest_stats:
            reports.extend(("WARNING", w) for w in (x or {}).get("warnings", []))
        for member in group:
            wrap_materials.hide_from_eevee(volume_update.volume_material(member, depsgraph))
        _wrap_meshes(scene, obj, composite, st["corners"], reports)
        mesh_index.update(scene, depsgraph, obj, composite)
        shadows.setup(scene, obj, composite, st["corners"], hull, reports)
    if stats:
        scene.rayvolume.is_setup = True
        _record_stats(scene, stats)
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


def refresh(scene, depsgraph, force=False):
    """Handler work: rebuild the volumes whose inputs changed. -> number rebuilt."""
    stats = []
    errors = []
    for hull in hulls(scene):
        obj = scene.objects.get(hull[names.SOURCE_KEY])
        image = bpy.data.images.get(names.per_volume("atlas", hull[names.SOURCE_KEY]))
        sampler = bpy.data.node_groups.get(names.per_volume("sampler", hull[names.SOURCE_KEY]))
        if obj is None or image is None or sampler is None:
            continue
        members = joint_volumes.members_of(scene, hull)
        if members == []:       # a member of the joint group is gone: Set Up again regroups
            continue
        try:
            if members:
                st = joint_volumes.update(scene, depsgraph, members, hull, image, sampler, force=force)
            else:
                st = volume_update.update(scene, depsgraph, obj, hull, image, sampler, force=force)
        except volume_update.VolumeError as e:
            errors.append(str(e))
            continue
        if st is not None:
            stats.append(st)
        for g in volume_slices.guests_of(scene, hull):     # after the host: they read its last build
            try:
                gst = volume_slices.update(scene, depsgraph, obj, g, force=force)
            except volume_update.VolumeError as e:
                errors.append(str(e))
                continue
            if gst is not None:
                stats.append(gst)
        # Meshes that moved relative to the volume (no rebuild needed): their own maps only.
        mesh_index.update(scene, depsgraph, obj,
                          bpy.data.node_groups.get(names.per_volume("composite", hull[names.SOURCE_KEY])))
    if errors:
        last_errors[:] = errors
        for e in errors:
            print("rayvolume:", e)
    if stats:
        _record_stats(scene, stats)
    return len(stats)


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
