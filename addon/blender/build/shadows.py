"""The dominant sun's volume shadow on meshes: its transmittance T_sun through the volume.

Eevee's own volumetrics cast no shadow on surfaces; here the sun's transmittance volume (already
built for the in-scattering, VolumeState.dominant) is stored as a second atlas and read by the
wrapped materials. A shading point is moved along the direction towards the sun to where that
ray enters the grid (itself when it is inside; the grid's far side from the sun when it is
under the volume), and T_sun there scales the surface's shading. Approximation, forced by
Eevee's shading model (a node tree cannot reach one light's contribution): the factor scales
the whole surface shading - its response to the other lights and the world, and its emission,
too - so it is exact only for a surface lit by that sun alone. One sun per volume (the strongest),
grey (luminance) transmittance.

setup() creates the image and node groups (operators only); write() updates them in place.
"""
import bpy
import numpy as np
from mathutils import Vector

from ...logic import atlas, camera_math
from .. import names, state
from ..shading import node_groups, wrap_materials
from ..shading.node_wiring import Wiring

SHADOW_REACH = 1.0e3     # how far below a volume (world units) meshes are wrapped to receive its shadow


def _image(scene, obj):
    return node_groups.data_image(scene, obj, "shadow")


def _build_shadow(group, obj, sampler):
    """Shading point -> T_sun at its entry point into the grid along the way to the sun."""
    group.interface.new_socket("Factor", in_out="OUTPUT", socket_type="NodeSocketFloat")
    w = Wiring(group)
    gout = w.node("NodeGroupOutput")
    q = node_groups.index_from_object_space(w, obj)
    d = w.node("ShaderNodeCombineXYZ", name="RV_dir")       # towards the sun, index space
    inv = w.node("ShaderNodeCombineXYZ", name="RV_inv")     # 1 / d per component
    hi = w.node("ShaderNodeCombineXYZ", name="RV_hi")       # grid size - 1
    t1 = w.vmath("MULTIPLY", w.vmath("SUBTRACT", (0.0, 0.0, 0.0), q), inv.outputs[0])
    t2 = w.vmath("MULTIPLY", w.vmath("SUBTRACT", hi.outputs[0], q), inv.outputs[0])
    ax, ay, az = w.separate(w.vmath("MINIMUM", t1, t2))
    bx, by, bz = w.separate(w.vmath("MAXIMUM", t1, t2))
    near = w.math("MAXIMUM", w.math("MAXIMUM", ax, ay), w.math("MAXIMUM", az, 0.0))
    far = w.math("MINIMUM", w.math("MINIMUM", bx, by), bz)
    hit = w.math("LESS_THAN", near, w.math("ADD", far, 1e-4))
    p = w.vmath("MULTIPLY_ADD", d.outputs[0], w.combine(near, near, near), q)
    samp = w.node("ShaderNodeGroup", name="RV_shadow_sampler")
    samp.node_tree = sampler
    w.feed(samp.inputs["Index"], p)
    on = w.value("RV_shadow_on", 0.0)
    dark = w.math("MULTIPLY", w.math("MULTIPLY", hit, on), w.math("SUBTRACT", 1.0, samp.outputs["Transmittance"]))
    w.feed(gout.inputs["Factor"], w.math("SUBTRACT", 1.0, dark))


def _groups(scene, obj):
    image = _image(scene, obj)
    sampler = node_groups.get_or_create(scene, obj, "shadow_sampler", node_groups.build_sampler, image)
    for n in sampler.nodes:
        if n.bl_idname == "ShaderNodeTexImage" and n.image != image:
            n.image = image
    group = node_groups.get_or_create(scene, obj, "shadow_factor", _build_shadow, obj, sampler)
    group.nodes["RV_shadow_sampler"].node_tree = sampler
    group.nodes["RV_coords"].object = obj
    return image, sampler, group


def _shadow_box(obj, corners_object, direction):
    """World AABB of the volume's box swept SHADOW_REACH along the sun's propagation."""
    m = camera_math.as_matrix(obj.matrix_world)
    cw = (m @ np.c_[corners_object, np.ones(len(corners_object))].T).T[:, :3]
    swept = np.vstack([cw, cw + SHADOW_REACH * np.asarray(direction)])
    return swept.min(axis=0), swept.max(axis=0)


def setup(scene, obj, composite, corners_object, hull, reports):
    """At Set Up: if a sun shadows this volume, add the shadow atlas and groups, link the factor
    into the volume's composite group, and wrap the meshes in the shadow's reach."""
    vs = state.of_volume(scene, obj)
    best = vs.dominant
    if hull is not None:
        hull.visible_shadow = False     # the hull is a compositing surface, not an occluder
    if best is None:
        return
    image, sampler, group = _groups(scene, obj)
    node = composite.nodes.get("RV_shadow")
    if node is None:
        node = composite.nodes.new("ShaderNodeGroup")
        node.name = node.label = "RV_shadow"
    node.node_tree = group
    lf = composite.nodes.get("RV_light_factor")
    if lf is not None and not lf.inputs[1].is_linked:
        composite.links.new(node.outputs["Factor"], lf.inputs[1])
    lo, hi = _shadow_box(obj, corners_object, best[0].direction)
    for o in scene.objects:
        if o.type != "MESH" or names.tagged(o) or not o.visible_get():
            continue
        pts = np.array([(o.matrix_world @ Vector(c))[:] for c in o.bound_box])
        if not camera_math.boxes_overlap(lo, hi, pts.min(axis=0), pts.max(axis=0)):
            continue
        for slot in o.material_slots:
            mat = slot.material
            if mat is not None and wrap_materials.is_stale(mat):
                wrap_materials.unwrap(mat)
            if mat is None or names.tagged(mat):
                continue
            ok, warn = wrap_materials.wrap_surface(mat, composite)
            if warn:
                reports.append(("WARNING", f"{o.name}: {warn}"))
    vs.shadow_written = None
    write(scene, obj, obj.matrix_world)


def write(scene, obj, obj_matrix_world, a2w=None):
    """Handler-safe: T_sun into the shadow atlas and the per-frame constants, only if changed."""
    vs = state.of_volume(scene, obj)
    group = state.part(bpy.data.node_groups, scene, vs.id, "shadow_factor")
    if group is None:
        return
    nodes = group.nodes
    best = vs.dominant
    on = nodes["RV_shadow_on"].outputs[0]
    if best is None:
        if on.default_value != 0.0:
            on.default_value = 0.0
        return
    light, trans, serial = best
    a2w = vs.last_a2w if a2w is None else a2w
    if a2w is None:
        return
    t = trans if trans.ndim == 3 else trans @ np.array([0.2126, 0.7152, 0.0722], np.float32)
    key = serial
    image = state.part(bpy.data.images, scene, vs.id, "shadow")
    sampler = state.part(bpy.data.node_groups, scene, vs.id, "shadow_sampler")
    if image is None or sampler is None:
        return
    layout = atlas.layout_for(t.shape)
    if vs.shadow_written != key:
        node_groups.write_image(image, atlas.pack(np.broadcast_to(t[..., None], t.shape + (3,)), t, layout))
        vs.shadow_written = key
    o2a = np.linalg.inv(np.linalg.inv(camera_math.as_matrix(obj_matrix_world)) @ a2w)
    node_groups.set_constants(sampler, group, layout, o2a)
    d = np.linalg.solve(a2w[:3, :3], -np.asarray(light.direction, np.float64))
    d = d / np.linalg.norm(d)
    d = np.where(np.abs(d) < 1e-7, np.where(d < 0, -1e-7, 1e-7), d)    # no division by zero
    for name, vec in (("RV_dir", d), ("RV_inv", 1.0 / d), ("RV_hi", np.asarray(t.shape, np.float64) - 1.0)):
        for i, x in enumerate(vec):
            sock = nodes[name].inputs[i]
            if sock.default_value != float(x):
                sock.default_value = float(x)
    if on.default_value != 1.0:
        on.default_value = 1.0
