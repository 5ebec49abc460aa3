"""Overlapping volumes by the paper's scheme (overlap_method SLICES): the group's host keeps its
own ray-volume, every other member (a guest) is drawn as view-aligned translucent slices inside it
(logic/slices.py, formula (3) of docs/method.md).

Per guest, made at Set Up (tagged, named RV_<kind>_<guest>, found by the guest's id): a "medium" atlas (the guest's
emission psi in RGB, its extinction as 1 - phi / S in alpha, same layout and seam-free sampler as
the ray-volume atlases), its sampler group, one material for all the guest's slices, and a mesh
of fixed topology (MAX_SLICES fans) with its object. Per frame only the mesh's vertices and
attributes change (and the atlas when the guest's data does): the handlers never create
datablocks. Everything per frame the shader needs rides on vertex attributes, each affine in the
position so it interpolates exactly over a plane: the guest's array index, the host's array index,
the ray's origin in the host's index space, the host's grid size, (spacing, S).

Drawing order: Eevee sorts blended objects by the depth of their origins (far first) and draws
one mesh's triangles in index order. The slices object's origin sits a hair in front of the host
hull's origin, so the hull (whose back faces carry C(z_e)) is drawn first and the slices over it,
far slice first. A slice behind the host's box samples the host at the ray's exit from the box
(C(z_e), t(z_e)) instead of "outside" (C = 0, t = 1), so it needs no hull face drawn over it.
"""
import json
import time

import bpy
import numpy as np

from ...logic import atlas, camera_math, material_eval, slices
from . import joint_volumes, volume_update
from .. import names, state
from ..shading import node_groups
from ..shading.node_wiring import Wiring

GUESTS_KEY = "rayvolume_guests"     # on a host's hull: JSON list of the ids of the guests drawn as slices
GUEST_KEY = "rayvolume_guest"       # on a slices object: the guest volume's name (shown; found by id)
HOST_KEY = "rayvolume_host"         # on a slices object / material: the host volume's name (shown)
ATTRS = {"index": "rv_index", "host": "rv_host", "eye": "rv_eye", "hmax": "rv_hmax", "par": "rv_par"}
ORDER_OFFSET = 1e-3                 # world units the slices origin sits in front of the hull's

# Per guest (its state.VolumeState): the slices' last inputs key, the medium atlas's key and scale S,
# the last update's stats; the update counter in the scene's state.SceneState.slice_updates.


def mark_guests(hull, guests):
    if guests:
        hull[GUESTS_KEY] = json.dumps([state.identity(g, create=True) for g in guests])
    elif GUESTS_KEY in hull:
        del hull[GUESTS_KEY]


def guest_ids(hull):
    return json.loads(hull[GUESTS_KEY]) if GUESTS_KEY in hull else []


def guests_of(scene, hull, by_id=None):
    if GUESTS_KEY not in hull:
        return []
    by_id = state.volumes_by_id(scene) if by_id is None else by_id
    return [o for o in (by_id.get(v) for v in json.loads(hull[GUESTS_KEY])) if o is not None]


# -- datablocks, at Set Up ----------------------------------------------------------------------
def _medium_image(scene, guest):
    return node_groups.data_image(scene, guest, "medium")


def build_slices_tree(material, host_sampler, medium_sampler):
    """Eevee: formula (3) per fragment (see the module docstring); Cycles: invisible."""
    tree = material.node_tree
    tree.nodes.clear()
    w = Wiring(tree)

    def attr(key):
        return w.node("ShaderNodeAttribute", attribute_type="GEOMETRY", attribute_name=ATTRS[key]).outputs["Vector"]

    # The guest's local medium.
    med = w.node("ShaderNodeGroup", name="RV_medium")
    med.node_tree = medium_sampler
    w.feed(med.inputs["Index"], attr("index"))
    spacing, scale, _ = w.separate(attr("par"))
    phi = w.math("MULTIPLY", scale, w.math("SUBTRACT", 1.0, med.outputs["Transmittance"]))
    psi = med.outputs["Color"]
    # Slab thickness along the ray: spacing / cos(ray, view axis); the plane's normal is the axis.
    geo = w.node("ShaderNodeNewGeometry")
    cos = w.math("MAXIMUM", w.math("ABSOLUTE", w.vmath("DOT_PRODUCT", geo.outputs["True Normal"],
                                                         geo.outputs["Incoming"])), 1e-3)
    d = w.math("DIVIDE", spacing, cos)
    x = w.math("MULTIPLY", phi, d)
    tp = w.math("EXPONENT", w.math("MULTIPLY", x, -1.0))
    f_big = w.math("DIVIDE", w.math("SUBTRACT", 1.0, tp), w.math("MAXIMUM", x, slices.SMALL_TAU))
    f_small = w.math("MULTIPLY_ADD", x, -0.5, 1.0)
    f = w.lerp(f_small, f_big, w.math("GREATER_THAN", x, slices.SMALL_TAU))
    cp = w.vmath("SCALE", psi, w.math("MULTIPLY", d, f))
    # The host's ray-volume at the fragment, or at the ray's exit from the host's box behind it.
    p, e, n1 = attr("host"), attr("eye"), attr("hmax")
    dirv = w.vmath("ADD", w.vmath("SUBTRACT", p, e), (1e-7, 1e-7, 1e-7))
    lo = w.vmath("DIVIDE", w.vmath("SUBTRACT", (0.0, 0.0, 0.0), e), dirv)
    hi = w.vmath("DIVIDE", w.vmath("SUBTRACT", n1, e), dirv)
    fx, fy, fz = w.separate(w.vmath("MAXIMUM", lo, hi))
    s = w.math("MINIMUM", w.math("MINIMUM", fx, fy), fz)
    s = w.math("MINIMUM", w.math("MAXIMUM", s, 0.0), 1.0)
    host = w.node("ShaderNodeGroup", name="RV_sampler")
    host.node_tree = host_sampler
    w.feed(host.inputs["Index"], w.vmath("MULTIPLY_ADD", dirv, w.combine(s, s, s), e))
    c_h, t_h = host.outputs["Color"], host.outputs["Transmittance"]
    # Emission C (1 - t_p) + t C_p, transmittance t_p.
    em_col = w.vmath("ADD", w.vmath("SCALE", c_h, w.math("SUBTRACT", 1.0, tp)), w.vmath("SCALE", cp, t_h))
    em = w.node("ShaderNodeEmission")
    w.feed(em.inputs["Color"], em_col)
    em.inputs["Strength"].default_value = 1.0
    tr = w.node("ShaderNodeBsdfTransparent")
    w.feed(tr.inputs["Color"], w.combine(tp, tp, tp))
    add = w.node("ShaderNodeAddShader")
    w.feed(add.inputs[0], em.outputs[0])
    w.feed(add.inputs[1], tr.outputs[0])
    node_groups.eevee_only_outputs(w, add.outputs[0])


def setup(scene, host, guest, host_sampler, collection):
    """Create (or reuse) a guest's medium atlas, sampler, material, mesh and object."""
    image = _medium_image(scene, guest)
    med = node_groups.medium_sampler_group(scene, guest, image)
    gid = state.identity(guest, create=True)
    name = names.per_volume("slices", guest.name)
    mat = state.part(bpy.data.materials, scene, gid, "slices")
    if mat is None:
        mat = state.own(bpy.data.materials.new(name), scene, gid, "slices")
    if not mat.use_nodes:
        mat.use_nodes = True
    n = mat.node_tree.nodes
    if mat.get(names.TAG) != names.NODE_VERSION \
            or n.get("RV_sampler") is None or n["RV_sampler"].node_tree is not host_sampler \
            or n.get("RV_medium") is None or n["RV_medium"].node_tree is not med:
        build_slices_tree(mat, host_sampler, med)
        names.tag(mat)
        mat[HOST_KEY] = host.name
    mat.surface_render_method = "BLENDED"
    mat.use_backface_culling = False
    mat.show_transparent_back = True        # no depth pre-pass: every slice blends
    mesh = state.part(bpy.data.meshes, scene, gid, "slices")
    nv = slices.MAX_SLICES * slices.VERTS_PER_SLICE
    if mesh is None or len(mesh.vertices) != nv:
        if mesh is None:
            mesh = state.own(bpy.data.meshes.new(name), scene, gid, "slices")
        mesh.clear_geometry()
        mesh.from_pydata([(0.0, 0.0, 0.0)] * nv, [], slices.fan_faces().tolist())
        for a in ATTRS.values():
            mesh.attributes.new(a, "FLOAT_VECTOR", "POINT")
    if not mesh.materials:
        mesh.materials.append(mat)
    ob = state.part(bpy.data.objects, scene, gid, "slices")
    if ob is None:
        ob = state.own(bpy.data.objects.new(name, mesh), scene, gid, "slices")
    mat[HOST_KEY] = host.name
    ob[GUEST_KEY] = guest.name
    ob[HOST_KEY] = host.name
    ob.hide_select = True
    if hasattr(ob, "visible_shadow"):
        ob.visible_shadow = False
    if ob.name not in collection.objects:
        collection.objects.link(ob)
    return ob


def show_for_engine(scene):
    """Slices render in Eevee only (Cycles renders the guest volume itself)."""
    hide = scene.render.engine == "CYCLES"
    for o in scene.objects:
        if GUEST_KEY in o and names.tagged(o) and o.hide_render != hide:
            o.hide_render = hide


# -- per frame ---------------------------------------------------------------------------------------
def _upload_medium(vs, image, sampler, ext, emi, key):
    if vs.medium_key == key:
        return 0.0
    t0 = time.perf_counter()
    if ext.ndim == 4:
        ext = ext @ material_eval.LUMINANCE.astype(np.float32)
    s, alpha = slices.medium_encoding(ext)
    shape = ext.shape[:3]
    layout = atlas.layout_for(shape)
    px = atlas.pack(np.broadcast_to(emi, shape + (3,)), alpha, layout)
    if tuple(image.size) != (layout.width, layout.height):
        image.scale(layout.width, layout.height)
    image.pixels.foreach_set(px.ravel())
    image.update()
    node_groups.set_sampler_constants(sampler, layout)
    vs.medium_scale = s
    vs.medium_key = key
    return time.perf_counter() - t0


def geometry(host_a2w, host_shape, guest_a2w, guest_shape, cam_matrix, orthographic, spacing_voxels,
             medium_scale, clip_start=0.0, clip_end=np.inf):
    """-> (world vertices (N, 3), attributes {name: (N, 3)}, planes, spacing): the whole slices
    mesh of one frame (pure numpy; unused slices collapse onto a point)."""
    cam = np.asarray(cam_matrix, dtype=np.float64)
    eye, right, up, fwd = cam[:3, 3], cam[:3, 0], cam[:3, 1], -cam[:3, 2]
    right, up, fwd = (v / np.linalg.norm(v) for v in (right, up, fwd))
    corners = slices.box_corners(guest_shape, guest_a2w)
    z, spacing = slices.depths(corners, eye, fwd, slices.world_spacing(guest_a2w, spacing_voxels),
                               clip_start, clip_end)
    poly, _ = slices.polygons(corners, eye, fwd, right, up, z)
    nv = slices.MAX_SLICES * slices.VERTS_PER_SLICE
    pts = np.empty((nv, 3))
    pts[:] = corners.mean(axis=0)
    pts[:poly.shape[0] * slices.VERTS_PER_SLICE] = poly.reshape(-1, 3)
    g_inv = np.linalg.inv(np.asarray(guest_a2w, dtype=np.float64))
    h_inv = np.linalg.inv(np.asarray(host_a2w, dtype=np.float64))

    def to(m, p):
        return p @ m[:3, :3].T + m[:3, 3]

    attrs = {"index": to(g_inv, pts), "host": to(h_inv, pts),
             "eye": to(h_inv, slices.ray_origins(pts, eye, fwd, orthographic)),
             "hmax": np.broadcast_to(np.asarray(host_shape, dtype=np.float64) - 1.0, (nv, 3)),
             "par": np.broadcast_to(np.array([spacing, medium_scale, 0.0]), (nv, 3))}
    return pts, attrs, len(z), spacing


def update(scene, depsgraph, host, guest, force=False):
    """Regenerate one guest's slices from the camera (and its medium atlas if its data changed).
    -> stats dict, or None when nothing changed."""
    vs, hs = state.of_volume(scene, guest), state.of_volume(scene, host)
    ob = state.part(bpy.data.objects, scene, vs.id, "slices")
    image = state.part(bpy.data.images, scene, vs.id, "medium")
    sampler = state.part(bpy.data.node_groups, scene, vs.id, "medium_sampler")
    a2o_host = hs.a2o
    if ob is None or image is None or sampler is None or a2o_host is None or hs.shape is None:
        return None
    camera = volume_update.active_camera(scene)
    if camera is None:
        raise volume_update.VolumeError(f"{guest.name}: the scene has no camera")
    cam = camera.evaluated_get(depsgraph)
    key_in, desc, warn0, data_key = joint_volumes.member_inputs(scene, depsgraph, guest, camera)
    host_m = camera_math.as_matrix(host.evaluated_get(depsgraph).matrix_world)
    host_shape = hs.shape       # the host's last build (its sampler's grid size)
    key = (key_in, volume_update.matrix_key(host_m), tuple(np.round(a2o_host, 9).ravel()), host_shape,
           round(scene.rayvolume.slice_spacing, 6))
    if not force and vs.slice_key == key:
        return None
    t0 = time.perf_counter()
    ext, emi, shape, a2w_g, warn, t_read = joint_volumes.medium(scene, depsgraph, guest, desc, data_key)
    t_up = _upload_medium(vs, image, sampler, ext, emi, (data_key, key_in[6]))
    t1 = time.perf_counter()
    ortho = cam.data.type == "ORTHO"
    pts, attrs, n_planes, spacing = geometry(
        host_m @ a2o_host, host_shape, a2w_g, shape, camera_math.as_matrix(cam.matrix_world), ortho,
        scene.rayvolume.slice_spacing, vs.medium_scale,
        cam.data.clip_start, cam.data.clip_end)
    # Origin a hair in front of the host hull's (Eevee draws the farther origin first).
    cm = camera_math.as_matrix(cam.matrix_world)
    fwd = -cm[:3, 2] / np.linalg.norm(cm[:3, 2])
    # (the hull's origin is its box centre, volume_update._update_hull; computed here because the
    # hull's matrix_world is only re-evaluated after this handler)
    hull_origin = (host_m @ a2o_host @ np.r_[(np.asarray(host_shape) - 1.0) / 2.0, 1.0])[:3]
    origin = hull_origin - fwd * ORDER_OFFSET
    if not np.allclose(np.array(ob.location), origin, rtol=0, atol=1e-7):
        ob.location = origin.tolist()
    mesh = ob.data
    mesh.vertices.foreach_set("co", (pts - origin).astype(np.float32).ravel())
    for k, a in ATTRS.items():
        mesh.attributes[a].data.foreach_set("vector", np.ascontiguousarray(attrs[k], dtype=np.float32).ravel())
    mesh.update()
    t_geo = time.perf_counter() - t1
    vs.slice_key = key
    state.of_scene(scene).slice_updates += 1
    vs.slice_stats = {"read": t_read, "core": 0.0, "upload": t_up + t_geo, "built": 0, "total": 0,
            "warnings": [f"{guest.name}: {x}" for x in warn0] + list(warn), "slices": n_planes,
            "spacing": spacing, "slice_time": time.perf_counter() - t0,
            "medium_bytes": int(image.size[0] * image.size[1] * 16),
            "mesh_bytes": int(len(mesh.vertices) * 4 * 3 * (1 + len(ATTRS)))}
    return vs.slice_stats
