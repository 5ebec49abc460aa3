"""The generated node groups, one builder function each, get-or-create with a version stamp.

- sampler group (one per volume: it holds that volume's atlas image): array index -> C, t
  Closest fetches at texel centres, bilinear weights in the tree, two slices lerped (seam-free,
  see logic/atlas.py, whose `sample()` is this tree's numpy twin).
- composite group (one per volume): a surface shader -> formula (3) of docs/method.md:
  C (1 - t_p) + t * shader, with the surface's own transmittance t_p kept; it maps the
  shading point to array index through the volume's object space.
The per-frame values (grid size, atlas layout, object -> index map) are Value / socket defaults,
updated in place by `set_sampler_constants`, so Eevee never recompiles shaders for them.
"""
import bpy

from ...logic import atlas as atlas_logic
from . import composite_rgb
from .. import names, state
from .node_wiring import Wiring


def data_image(scene, obj, kind):
    """Get or create the scene's image of this kind for the volume (made as RV_<kind>_<obj>, found
    by its ids): data, not colour (float, no colour transform, alpha separate, full 32-bit on the GPU)."""
    vid = state.identity(obj, create=True)
    img = state.part(bpy.data.images, scene, vid, kind)
    if img is None:
        img = state.own(bpy.data.images.new(names.per_volume(kind, obj.name), 1, 1, alpha=True,
                                            float_buffer=True), scene, vid, kind)
    img.colorspace_settings.name = "Non-Color"
    img.alpha_mode = "CHANNEL_PACKED"
    img.use_half_precision = False
    return img


def eevee_only_outputs(w, shader):
    """Material outputs: the shader for Eevee, nothing (transparent) for Cycles, which renders the
    original volume."""
    out_e = w.node("ShaderNodeOutputMaterial", name="RV_output_eevee", target="EEVEE")
    w.feed(out_e.inputs["Surface"], shader)
    invisible = w.node("ShaderNodeBsdfTransparent")
    out_c = w.node("ShaderNodeOutputMaterial", name="RV_output_cycles", target="CYCLES")
    w.feed(out_c.inputs["Surface"], invisible.outputs[0])
    out_e.is_active_output = True
    out_c.is_active_output = True

CONSTANTS = ("nx", "ny", "nz", "cols", "width", "height")
RGB_OUTPUT = "Transmittance RGB"   # sampler output, only in the coloured-absorption variant
TRANSPARENCY_OUTPUT = names.COMPOSITE_TRANSPARENCY
HULL_INDEX_ATTRIBUTE = "rv_index"


VARIANT_KEY = "rayvolume_variant"   # '' grey, 'rgb': per-channel transmittance (second image)


def _stale(group, variant=""):
    return group.get(names.TAG) != names.NODE_VERSION or group.get(VARIANT_KEY, "") != variant


def get_or_create(scene, obj, kind, builder, *args, variant=""):
    """The scene's node group of this kind for the volume `obj` (found by ids; made as
    RV_<kind>_<obj>), built by builder(group, *args), rebuilt in place when stale."""
    vid = state.identity(obj, create=True)
    group = state.part(bpy.data.node_groups, scene, vid, kind)
    if group is None:
        group = state.own(bpy.data.node_groups.new(names.per_volume(kind, obj.name), "ShaderNodeTree"),
                          scene, vid, kind)
    elif not _stale(group, variant):
        return group
    # Rebuild in place: users of the group (materials) keep pointing at the same datablock.
    group.nodes.clear()
    group.interface.clear()
    builder(group, *args)
    names.tag(group)
    group[VARIANT_KEY] = variant
    return group


# -- sampler -------------------------------------------------------------------------------------
def build_sampler(group, image, image_rgb=None):
    iface = group.interface
    iface.new_socket("Index", in_out="INPUT", socket_type="NodeSocketVector")
    iface.new_socket("Color", in_out="OUTPUT", socket_type="NodeSocketColor")
    iface.new_socket("Transmittance", in_out="OUTPUT", socket_type="NodeSocketFloat")
    if image_rgb is not None:
        iface.new_socket(RGB_OUTPUT, in_out="OUTPUT", socket_type="NodeSocketColor")
    w = Wiring(group)
    gin = w.node("NodeGroupInput")
    out = w.node("NodeGroupOutput")
    p = gin.outputs["Index"]
    k = {c: w.value("RV_" + c, 1.0) for c in CONSTANTS}
    n = w.combine(k["nx"], k["ny"], k["nz"])
    n1 = w.vmath("SUBTRACT", n, (1.0, 1.0, 1.0))
    eps = atlas_logic.INSIDE_EPSILON
    px, py, pz = w.separate(p)
    n1x, n1y, n1z = w.separate(n1)
    inside = None
    for comp, lim in ((px, n1x), (py, n1y), (pz, n1z)):
        above = w.math("GREATER_THAN", comp, -eps)
        below = w.math("LESS_THAN", comp, w.math("ADD", lim, eps))
        both = w.math("MULTIPLY", above, below)
        inside = both if inside is None else w.math("MULTIPLY", inside, both)
    q = w.vmath("MINIMUM", w.vmath("MAXIMUM", p, (0.0, 0.0, 0.0)), n1)
    # lo = min(floor(q), max(n - 2, 0)) so that hi = lo + 1 stays inside; f = q - lo in [0, 1].
    n2 = w.vmath("MAXIMUM", w.vmath("SUBTRACT", n, (2.0, 2.0, 2.0)), (0.0, 0.0, 0.0))
    lo = w.vmath("MINIMUM", w.vmath("FLOOR", q), n2)
    hi = w.vmath("MINIMUM", w.vmath("ADD", lo, (1.0, 1.0, 1.0)), n1)
    f = w.vmath("SUBTRACT", q, lo)
    lox, loy, loz = w.separate(lo)
    hix, hiy, hiz = w.separate(hi)
    fx, fy, fz = w.separate(f)

    def fetch(ox, oy, kz, jy):
        u = w.math("DIVIDE", w.math("ADD", w.math("ADD", ox, kz), 0.5), k["width"])
        v = w.math("DIVIDE", w.math("ADD", w.math("ADD", oy, jy), 0.5), k["height"])
        uv = w.combine(u, v, 0.0)
        tex = w.node("ShaderNodeTexImage", interpolation="Closest", extension="EXTEND")
        tex.image = image
        w.feed(tex.inputs["Vector"], uv)
        if image_rgb is None:
            return tex.outputs["Color"], tex.outputs["Alpha"], None
        # The RGB transmittance image has the same layout: same texel, same weights.
        trgb = w.node("ShaderNodeTexImage", name=f"RV_rgb_fetch{len(rgb_fetches)}",
                      interpolation="Closest", extension="EXTEND")
        rgb_fetches.append(trgb)
        trgb.image = image_rgb
        w.feed(trgb.inputs["Vector"], uv)
        return tex.outputs["Color"], tex.outputs["Alpha"], trgb.outputs["Color"]

    rgb_fetches = []

    slices = []
    for kx in (lox, hix):   # the atlas is sliced along x (see logic/atlas.py)
        row = w.math("FLOOR", w.math("DIVIDE", w.math("ADD", kx, 0.5), k["cols"]))
        col = w.math("SUBTRACT", kx, w.math("MULTIPLY", row, k["cols"]))
        ox = w.math("MULTIPLY", col, k["nz"])
        oy = w.math("MULTIPLY", row, k["ny"])
        c00, a00, t00 = fetch(ox, oy, loz, loy)
        c10, a10, t10 = fetch(ox, oy, hiz, loy)
        c01, a01, t01 = fetch(ox, oy, loz, hiy)
        c11, a11, t11 = fetch(ox, oy, hiz, hiy)
        c = w.vlerp(w.vlerp(c00, c10, fz), w.vlerp(c01, c11, fz), fy)
        a = w.lerp(w.lerp(a00, a10, fz), w.lerp(a01, a11, fz), fy)
        trgb = None if image_rgb is None else w.vlerp(w.vlerp(t00, t10, fz), w.vlerp(t01, t11, fz), fy)
        slices.append((c, a, trgb))
    c = w.vlerp(slices[0][0], slices[1][0], fx)
    a = w.lerp(slices[0][1], slices[1][1], fx)
    if image_rgb is not None:
        trgb = w.vlerp(slices[0][2], slices[1][2], fx)
        # Outside the grid: t = (1, 1, 1).
        w.feed(out.inputs[RGB_OUTPUT], w.vmath("MULTIPLY_ADD", w.combine(inside, inside, inside),
                                               w.vmath("SUBTRACT", trgb, (1.0, 1.0, 1.0)), (1.0, 1.0, 1.0)))
    # Outside the grid: C = 0, t = 1 (the hull in front composites instead).
    w.feed(out.inputs["Color"], w.vmath("SCALE", c, inside))
    w.feed(out.inputs["Transmittance"], w.math("MULTIPLY_ADD", inside, w.math("SUBTRACT", a, 1.0), 1.0))


def sampler_group(scene, volume_object, image, image_rgb=None):
    """image_rgb: the per-channel transmittance atlas (coloured absorption only), or None."""
    g = get_or_create(scene, volume_object, "sampler", build_sampler, image, image_rgb,
                       variant="" if image_rgb is None else "rgb")
    # Keep the images current even if the group was not rebuilt.
    for n in g.nodes:
        if n.bl_idname == "ShaderNodeTexImage":
            want = image_rgb if n.name.startswith("RV_rgb_fetch") else image
            if n.image != want:
                n.image = want
    return g


def index_from_object_space(w, volume_object):
    """Shading point -> array index: the volume's object space, then an affine map whose rows
    (RV_row0..2, RV_off0..2) set_constants keeps current."""
    tc = w.node("ShaderNodeTexCoord", name="RV_coords")
    tc.object = volume_object
    rows = []
    for r in range(3):
        d = w.node("ShaderNodeVectorMath", name=f"RV_row{r}", operation="DOT_PRODUCT")
        w.feed(d.inputs[0], tc.outputs["Object"])
        rows.append(w.math("ADD", d.outputs["Value"], w.value(f"RV_off{r}", 0.0)))
    fallback = w.combine(*rows)
    # Precise path (mesh_index.py): the mesh's own object-space position and its own float64-made
    # map, read from Object attributes; used wherever the object carries the map.
    pos = w.node("ShaderNodeAttribute", attribute_type="GEOMETRY", attribute_name="position")
    attrs = [w.node("ShaderNodeAttribute", name=f"RV_mesh_{s}", attribute_type="OBJECT", attribute_name=k)
             for s, k in zip(("r0", "r1", "r2", "off"), names.mesh_map_keys(state.identity(volume_object, create=True)))]
    precise = w.vmath("ADD", w.combine(*(w.vmath("DOT_PRODUCT", a.outputs["Vector"], pos.outputs["Vector"])
                                         for a in attrs[:3])), attrs[3].outputs["Vector"])
    has_map = w.math("GREATER_THAN", w.vmath("LENGTH", attrs[0].outputs["Vector"]), 0.0)
    return w.vlerp(fallback, precise, has_map)


def medium_sampler_group(scene, volume_object, image):
    """The same seam-free sampler over a guest's medium atlas (volume_slices.py): Color = psi,
    Transmittance = 1 - phi / S inside the grid, 0 and 1 (no medium) outside."""
    g = get_or_create(scene, volume_object, "medium_sampler", build_sampler, image)
    for n in g.nodes:
        if n.bl_idname == "ShaderNodeTexImage" and n.image != image:
            n.image = image
    return g


def set_sampler_constants(sampler, layout):
    """A sampler's grid size and atlas layout, in place (no shader recompilation)."""
    vals = {"nx": layout.nx, "ny": layout.ny, "nz": layout.nz, "cols": layout.cols,
            "width": layout.width, "height": layout.height}
    for c, v in vals.items():
        s = sampler.nodes["RV_" + c].outputs[0]
        if s.default_value != float(v):
            s.default_value = float(v)


def set_constants(sampler, composite, layout, object_to_array):
    """Update the per-frame values in place. object_to_array: 4x4 (object space -> array index)."""
    set_sampler_constants(sampler, layout)
    nodes = composite.nodes
    for r in range(3):
        row = tuple(float(x) for x in object_to_array[r][:3])
        sock = nodes[f"RV_row{r}"].inputs[1]
        if tuple(sock.default_value) != row:
            sock.default_value = row
        off = nodes[f"RV_off{r}"].outputs[0]
        if off.default_value != float(object_to_array[r][3]):
            off.default_value = float(object_to_array[r][3])


def write_image(image, pixels):
    """pixels (height, width, 4) float32 C-contiguous -> the image, resized first if needed.
    A generated image (all the add-on's are) is re-made at the new size: scale() would also
    resample the old pixels, about ten times slower, only for them to be overwritten."""
    height, width = pixels.shape[:2]
    if tuple(image.size) != (width, height):
        if image.source == "GENERATED":
            image.generated_width, image.generated_height = width, height
        if tuple(image.size) != (width, height):
            image.scale(width, height)
    image.pixels.foreach_set(pixels.reshape(-1))    # float32, contiguous: foreach_set's fast path
    image.update()


# -- composite -------------------------------------------------------------------------------------
def composite_frame(group, sampler, volume_object):
    """The part every composite group shares: the interface (shader and surface transmittance in,
    shader out) and the sampler fed with the shading point's array index.
    -> (wiring, group input, group output, sampler node)."""
    iface = group.interface
    iface.new_socket("Shader", in_out="INPUT", socket_type="NodeSocketShader")
    s = iface.new_socket("Surface Transmittance", in_out="INPUT", socket_type="NodeSocketFloat")
    s.default_value, s.min_value, s.max_value = 0.0, 0.0, 1.0
    iface.new_socket("Shader", in_out="OUTPUT", socket_type="NodeSocketShader")
    iface.new_socket(TRANSPARENCY_OUTPUT, in_out="OUTPUT", socket_type="NodeSocketFloat")
    w = Wiring(group)
    gin = w.node("NodeGroupInput")
    gout = w.node("NodeGroupOutput")
    samp = w.node("ShaderNodeGroup", name="RV_sampler")
    samp.node_tree = sampler
    w.feed(samp.inputs["Index"], clamp_to_exit(w, index_from_object_space(w, volume_object)))
    return w, gin, gout, samp


def _safe(w, d):
    """A direction with no component exactly 0 (Blender's divide gives 0 for x / 0, not inf)."""
    return w.combine(*(w.math("ADD", c, w.math("MULTIPLY", w.math("COMPARE", c, 0.0, 0.0), 1e-12))
                       for c in w.separate(d)))


def _ray_nodes(w):
    """The per-frame ray constants (set_ray_constants): RV_direct on / off, RV_ray_k and RV_ray_e
    (the ray direction at p is p k - e) and the box's far corner RV_box (n - 1)."""
    direct = w.value("RV_direct", 0.0)
    k = w.value("RV_ray_k", 1.0)
    e = w.node("ShaderNodeCombineXYZ", name="RV_ray_e").outputs[0]
    hi = w.node("ShaderNodeCombineXYZ", name="RV_box").outputs[0]
    return direct, k, e, hi


def clamp_to_exit(w, p):
    """Direct compositing (logic/compositing.py, exit_point is its numpy twin): a point behind the
    box along its view ray is moved back to where the ray leaves the box, so a surface behind the
    volume composites the fog in front of it, C(z_e) and t(z_e), as the hull's back face did.
    RV_direct 0 (the hull is drawn): p as it is."""
    direct, k, e, hi = _ray_nodes(w)
    d = _safe(w, w.vmath("SUBTRACT", w.vmath("SCALE", p, k), e))
    far = w.vmath("MAXIMUM", w.vmath("DIVIDE", w.vmath("SCALE", p, -1.0), d),
                  w.vmath("DIVIDE", w.vmath("SUBTRACT", hi, p), d))
    fx, fy, fz = w.separate(far)
    s_exit = w.math("MINIMUM", w.math("MINIMUM", fx, fy), fz)
    u = w.math("MULTIPLY", w.math("MINIMUM", s_exit, 0.0), direct)
    return w.vmath("ADD", p, w.vmath("SCALE", d, u))


def _build_composite(group, sampler, volume_object):
    w, gin, gout, samp = composite_frame(group, sampler, volume_object)
    C, t = samp.outputs["Color"], samp.outputs["Transmittance"]
    # The surface's own shading is also scaled by the dominant light's volume shadow: shadows.py
    # links its factor into this node's second input (1 when nothing is linked).
    lf = w.node("ShaderNodeMath", name="RV_light_factor", operation="MULTIPLY")
    w.feed(lf.inputs[0], t)
    lf.inputs[1].default_value = 1.0
    t = lf.outputs[0]
    tp = gin.outputs["Surface Transmittance"]
    # C (1 - t_p): the fog in front of the surface, where the surface itself is opaque.
    em = w.node("ShaderNodeEmission")
    w.feed(em.inputs["Color"], w.vmath("SCALE", C, w.math("SUBTRACT", 1.0, tp)))
    em.inputs["Strength"].default_value = 1.0
    # t * shader: mix with a black, opaque nothing (emission of strength 0).
    black = w.node("ShaderNodeEmission")
    black.inputs["Strength"].default_value = 0.0
    mix = w.node("ShaderNodeMixShader")
    w.feed(mix.inputs["Fac"], t)
    w.feed(mix.inputs[1], black.outputs[0])
    w.feed(mix.inputs[2], gin.outputs["Shader"])
    add1 = w.node("ShaderNodeAddShader")
    w.feed(add1.inputs[0], em.outputs[0])
    w.feed(add1.inputs[1], mix.outputs[0])
    w.feed(gout.inputs["Shader"], add1.outputs[0])
    # The mix scaled the surface's transparency by t as well; (1 - t) t_p of it is given back by
    # a Transparent BSDF that wrap_materials adds only to translucent surfaces (see there).
    w.feed(gout.inputs[TRANSPARENCY_OUTPUT], w.math("MULTIPLY", w.math("SUBTRACT", 1.0, t), tp))


def _build_composite_rgb(group, sampler, volume_object):
    w, gin, gout, samp = composite_frame(group, sampler, volume_object)
    composite_rgb.build(w, gin, gout, samp.outputs["Color"], samp.outputs[RGB_OUTPUT])


def composite_group(scene, volume_object, sampler):
    """The grey composite, or the per-channel one when the sampler carries RGB transmittance."""
    rgb = RGB_OUTPUT in sampler.interface.items_tree
    g = get_or_create(scene, volume_object, "composite",
                       _build_composite_rgb if rgb else _build_composite, sampler, volume_object,
                       variant="rgb" if rgb else "")
    g.nodes["RV_sampler"].node_tree = sampler
    g.nodes["RV_coords"].object = volume_object
    for s, k in zip(("r0", "r1", "r2", "off"), names.mesh_map_keys(state.identity(volume_object))):
        g.nodes[f"RV_mesh_{s}"].attribute_name = k      # made by an older version: keyed on the name
    return g


def set_ray_constants(group, ray, box_hi):
    """Direct compositing's per-frame values in a composite or world composite group, in place
    (only those that changed: each write is a depsgraph update). RV_direct is the switch's
    (build/compositing.switch)."""
    nodes = group.nodes

    def put(sock, v):
        v = tuple(float(x) for x in v) if hasattr(v, "__len__") else float(v)
        cur = tuple(sock.default_value) if hasattr(v, "__len__") else sock.default_value
        if cur != v:
            sock.default_value = v

    put(nodes["RV_ray_k"].outputs[0], ray["k"])
    for name, v in (("RV_ray_e", ray["eye"]), ("RV_box", box_hi), ("RV_ray_o", ray["origin"]),
                    ("RV_ray_ou", ray["origin_u"]), ("RV_ray_ov", ray["origin_v"]),
                    ("RV_ray_dir", ray["direction"])):
        n = nodes.get(name)
        if n is not None:
            for sock, x in zip(n.inputs, v):
                put(sock, x)
    for r in range(3):
        n = nodes.get(f"RV_world_row{r}")
        if n is not None:
            put(n.inputs[1], ray["world_rows"][r])


def is_direct(group):
    n = group.nodes.get("RV_direct") if group is not None else None
    return n is not None and n.outputs[0].default_value > 0.5


# -- world composite -------------------------------------------------------------------------------
def _build_world_composite(group, sampler):
    """The world's camera rays through the volume: C + t x background at the ray's exit from the
    box (direct compositing only; RV_direct 0, or any ray but a camera ray: the background as it is)."""
    iface = group.interface
    iface.new_socket("Shader", in_out="INPUT", socket_type="NodeSocketShader")
    iface.new_socket("Shader", in_out="OUTPUT", socket_type="NodeSocketShader")
    w = Wiring(group)
    gin = w.node("NodeGroupInput")
    gout = w.node("NodeGroupOutput")
    direct, k, _, hi = _ray_nodes(w)
    tc = w.node("ShaderNodeTexCoord")
    # Perspective: from the eye along the view direction (Generated, in world space), mapped into
    # index space by RV_world_row0..2; orthographic (k = 0): from the camera plane at the window
    # position, along one direction.
    rows = []
    for r in range(3):
        dn = w.node("ShaderNodeVectorMath", name=f"RV_world_row{r}", operation="DOT_PRODUCT")
        w.feed(dn.inputs[0], tc.outputs["Generated"])
        rows.append(dn.outputs["Value"])
    const = {n: w.node("ShaderNodeCombineXYZ", name=n).outputs[0]
             for n in ("RV_ray_dir", "RV_ray_o", "RV_ray_ou", "RV_ray_ov")}
    d = _safe(w, w.vmath("ADD", w.vmath("SCALE", w.combine(*rows), k), const["RV_ray_dir"]))
    wx, wy, _ = w.separate(tc.outputs["Window"])
    o = w.vmath("ADD", const["RV_ray_o"], w.vmath("ADD", w.vmath("SCALE", const["RV_ray_ou"], wx),
                                                  w.vmath("SCALE", const["RV_ray_ov"], wy)))
    a = w.vmath("DIVIDE", w.vmath("SCALE", o, -1.0), d)
    b = w.vmath("DIVIDE", w.vmath("SUBTRACT", hi, o), d)
    nx, ny, nz = w.separate(w.vmath("MINIMUM", a, b))
    fx, fy, fz = w.separate(w.vmath("MAXIMUM", a, b))
    near = w.math("MAXIMUM", w.math("MAXIMUM", w.math("MAXIMUM", nx, ny), nz), 0.0)
    far = w.math("MINIMUM", w.math("MINIMUM", fx, fy), fz)
    miss = w.math("LESS_THAN", far, near)
    # A ray that misses the box is sent far outside the grid: the sampler gives C = 0, t = 1 there.
    q = w.vmath("ADD", w.vmath("ADD", o, w.vmath("SCALE", d, far)), w.vmath("SCALE", (-1e6, -1e6, -1e6), miss))
    samp = w.node("ShaderNodeGroup", name="RV_sampler")
    samp.node_tree = sampler
    w.feed(samp.inputs["Index"], q)
    em = w.node("ShaderNodeBackground")
    w.feed(em.inputs["Color"], samp.outputs["Color"])
    em.inputs["Strength"].default_value = 1.0
    black = w.node("ShaderNodeBackground")
    black.inputs["Strength"].default_value = 0.0
    dim = w.node("ShaderNodeMixShader")
    w.feed(dim.inputs["Fac"], samp.outputs["Transmittance"])
    w.feed(dim.inputs[1], black.outputs[0])
    w.feed(dim.inputs[2], gin.outputs["Shader"])
    fogged = w.node("ShaderNodeAddShader")
    w.feed(fogged.inputs[0], em.outputs[0])
    w.feed(fogged.inputs[1], dim.outputs[0])
    # Camera rays only: the world's lighting (its probe, its sun) is the background as it is.
    lp = w.node("ShaderNodeLightPath")
    pick = w.node("ShaderNodeMixShader")
    w.feed(pick.inputs["Fac"], w.math("MULTIPLY", lp.outputs["Is Camera Ray"], direct))
    w.feed(pick.inputs[1], gin.outputs["Shader"])
    w.feed(pick.inputs[2], fogged.outputs[0])
    w.feed(gout.inputs["Shader"], pick.outputs[0])


def world_composite_group(scene, volume_object, sampler):
    """None for coloured absorption (a background closure cannot be scaled per channel)."""
    if RGB_OUTPUT in sampler.interface.items_tree:
        return None
    g = get_or_create(scene, volume_object, "world_composite", _build_world_composite, sampler)
    g.nodes["RV_sampler"].node_tree = sampler
    return g


# -- hull material ----------------------------------------------------------------------------------
def build_hull_tree(material, sampler):
    """Hull: emission C and transmittance t for Eevee; invisible (transparent) for Cycles."""
    tree = material.node_tree
    tree.nodes.clear()
    w = Wiring(tree)
    samp = w.node("ShaderNodeGroup", name="RV_sampler")
    samp.node_tree = sampler
    # The hull carries its array-index position as a vertex attribute: interpolated from small
    # exact values, it stays precise 10^5 units from the origin, where the world position
    # (single precision on the GPU) would be off by a tenth of a voxel.
    attr = w.node("ShaderNodeAttribute", attribute_type="GEOMETRY", attribute_name=HULL_INDEX_ATTRIBUTE)
    w.feed(samp.inputs["Index"], attr.outputs["Vector"])
    em = w.node("ShaderNodeEmission")
    w.feed(em.inputs["Color"], samp.outputs["Color"])
    em.inputs["Strength"].default_value = 1.0
    tr = w.node("ShaderNodeBsdfTransparent")
    t = samp.outputs["Transmittance"]
    t_rgb = samp.outputs.get(RGB_OUTPUT)    # coloured absorption: t per channel
    w.feed(tr.inputs["Color"], w.combine(t, t, t) if t_rgb is None else t_rgb)
    add = w.node("ShaderNodeAddShader")
    w.feed(add.inputs[0], em.outputs[0])
    w.feed(add.inputs[1], tr.outputs[0])
    eevee_only_outputs(w, add.outputs[0])
    names.tag(material)
    material[VARIANT_KEY] = "" if t_rgb is None else "rgb"
