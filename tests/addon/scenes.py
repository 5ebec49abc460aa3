"""Tiny procedural test scenes: numpy -> openvdb grid -> .vdb -> Volume object."""
import math

import bpy
import numpy as np
from mathutils import Vector

from addon.logic import vdb_io


def openvdb():
    """Blender's bundled openvdb module, or None (the bpy 4.2 wheel has none: use vdb_io)."""
    if not hasattr(bpy.utils, "expose_bundled_modules"):
        return None
    bpy.utils.expose_bundled_modules()
    try:
        import openvdb as ov
    except ImportError:
        return None
    return ov


def write_vdb(path, grids, voxel_size=0.1, ijk=(0, 0, 0)):
    """grids: {name: float32 (nx,ny,nz) array}; voxel (i,j,k) centre at voxel_size*(ijk+(i,j,k))."""
    ov = openvdb()
    if ov is None:
        vdb_io.write(str(path), [vdb_io.Grid.from_dense(name, np.asarray(arr, np.float32), ijk=ijk,
                                                        voxel_size=voxel_size, allow_nonfinite=True)
                                 for name, arr in grids.items()])
        return str(path)
    out = []
    for name, arr in grids.items():
        g = ov.FloatGrid()
        g.copyFromArray(np.ascontiguousarray(arr, dtype=np.float32), ijk=ijk, tolerance=0.0)
        g.name = name
        g.transform = ov.createLinearTransform(voxelSize=voxel_size)
        out.append(g)
    ov.write(str(path), grids=out)
    return str(path)


def index_to_world(path, name, ijk):
    """The file's own index -> object transform of a grid (openvdb's, or vdb_io's without it)."""
    ov = openvdb()
    if ov is None:
        return tuple(vdb_io.read(path, [name])[name].index_to_world(ijk))
    return ov.read(path, name).transform.indexToWorld(tuple(float(x) for x in ijk))


def active_dim(path, name):
    ov = openvdb()
    if ov is None:
        lo, hi = vdb_io.read(path, [name])[name].active_bbox()
        return tuple(int(x) for x in hi - lo + 1)
    return tuple(ov.read(path, name).evalActiveVoxelDim())


def ball(n=24, radius=0.45, soft=0.15, value=1.0):
    x = (np.arange(n) + 0.5) / n - 0.5
    X, Y, Z = np.meshgrid(x, x, x, indexing="ij")
    r = np.sqrt(X * X + Y * Y + Z * Z)
    return (value * np.clip((radius - r) / soft, 0.0, 1.0)).astype(np.float32)


def slab(shape=(24, 24, 24), value=1.0):
    a = np.full(shape, value, dtype=np.float32)
    return a


def resolution_by_size(node):
    """Mesh / Points to Volume by voxel size: an input socket from Blender 4.3 on, a property in 4.2."""
    if "Resolution Mode" in node.inputs:
        node.inputs["Resolution Mode"].default_value = "Size"
    else:
        node.resolution_mode = "VOXEL_SIZE"


def volume_object(path, name="Fog", material=None, location=(0, 0, 0)):
    vol = bpy.data.volumes.new(name)
    vol.filepath = path
    ob = bpy.data.objects.new(name, vol)
    bpy.context.scene.collection.objects.link(ob)
    ob.location = location
    if material is not None:
        vol.materials.append(material)
    return ob


def new_material(name):
    """A material whose node tree holds only its Material Output. -> (material, tree, output)."""
    m = bpy.data.materials.new(name)
    if not m.use_nodes:  # deprecated in 5.x (always on), needed on 4.2
        m.use_nodes = True
    nt = m.node_tree
    nt.nodes.clear()
    return m, nt, nt.nodes.new("ShaderNodeOutputMaterial")


def fog_material(name="FogMat", density=1.0, emission=(0.6, 0.5, 0.4), strength=1.0,
                 attribute="density", absorption_color=(0.0, 0.0, 0.0)):
    """Volume Absorption (black) + Emission, both scaled by the density grid: emission-absorption."""
    m, nt, out = new_material(name)
    attr = nt.nodes.new("ShaderNodeAttribute")
    attr.attribute_name = attribute
    attr.attribute_type = "GEOMETRY"
    mul = nt.nodes.new("ShaderNodeMath")
    mul.operation = "MULTIPLY"
    nt.links.new(attr.outputs["Fac"], mul.inputs[0])
    mul.inputs[1].default_value = density
    ab = nt.nodes.new("ShaderNodeVolumeAbsorption")
    ab.inputs["Color"].default_value = (*absorption_color, 1)  # black: grey; else absorbs 1 - colour
    nt.links.new(mul.outputs[0], ab.inputs["Density"])
    em = nt.nodes.new("ShaderNodeEmission")
    em.inputs["Color"].default_value = (*emission, 1)
    mul2 = nt.nodes.new("ShaderNodeMath")
    mul2.operation = "MULTIPLY"
    nt.links.new(attr.outputs["Fac"], mul2.inputs[0])
    mul2.inputs[1].default_value = strength
    nt.links.new(mul2.outputs[0], em.inputs["Strength"])
    add = nt.nodes.new("ShaderNodeAddShader")
    nt.links.new(ab.outputs[0], add.inputs[0])
    nt.links.new(em.outputs[0], add.inputs[1])
    nt.links.new(add.outputs[0], out.inputs["Volume"])
    return m


def emissive_material(name, color, alpha=1.0):
    """Self-lit surface (no lights needed, so Eevee and Cycles shade it identically)."""
    m, nt, out = new_material(name)
    em = nt.nodes.new("ShaderNodeEmission")
    em.inputs["Color"].default_value = (*color, 1)
    if alpha >= 1.0:
        nt.links.new(em.outputs[0], out.inputs["Surface"])
    else:
        tr = nt.nodes.new("ShaderNodeBsdfTransparent")
        mix = nt.nodes.new("ShaderNodeMixShader")
        mix.inputs["Fac"].default_value = alpha
        nt.links.new(tr.outputs[0], mix.inputs[1])
        nt.links.new(em.outputs[0], mix.inputs[2])
        nt.links.new(mix.outputs[0], out.inputs["Surface"])
        m.surface_render_method = "BLENDED"
    return m


def mesh_object(kind, name, material, location=(0, 0, 0), rotation=(0, 0, 0), scale=(1, 1, 1)):
    if kind == "plane":
        bpy.ops.mesh.primitive_plane_add(size=1.0)
    elif kind == "cube":
        bpy.ops.mesh.primitive_cube_add(size=1.0)
    elif kind == "cylinder":
        bpy.ops.mesh.primitive_cylinder_add(radius=0.5, depth=1.0, vertices=16)
    ob = bpy.context.object
    ob.name = name
    ob.location, ob.rotation_euler, ob.scale = location, rotation, scale
    ob.data.materials.append(material)
    return ob


def camera(location, target, name="Cam", ortho_scale=None, lens=35.0):
    cd = bpy.data.cameras.new(name)
    cd.lens = lens
    if ortho_scale:
        cd.type = "ORTHO"
        cd.ortho_scale = ortho_scale
    ob = bpy.data.objects.new(name, cd)
    bpy.context.scene.collection.objects.link(ob)
    ob.location = location
    look_at(ob, target)
    bpy.context.scene.camera = ob
    return ob


def look_at(ob, target):
    d = Vector(target) - Vector(ob.location)
    ob.rotation_euler = d.to_track_quat("-Z", "Y").to_euler()


def render_settings(scene, engine, width=160, height=90, samples=None, shadows=None):
    """The render tests' settings. shadows: Eevee's shadows (scene.eevee.use_shadows); by default on
    only where the scene holds a light. Without one they change nothing in the picture (the world
    is one colour: no sun to extract) but cost every render after a process's first 4-8x
    (docs/render-cost.md); scenes that measure that cost pass True. The world is left as it is
    (the tests' files start with none: black in both engines; Set Up then adds a black one)."""
    items = bpy.types.RenderSettings.bl_rna.properties["engine"].enum_items.keys()
    if engine == "BLENDER_EEVEE" and "BLENDER_EEVEE_NEXT" in items:
        engine = "BLENDER_EEVEE_NEXT"       # Blender 4.2-4.5 name of Eevee
    scene.render.engine = engine
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    scene.render.film_transparent = False
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    scene.view_settings.exposure = 0.0
    scene.view_settings.gamma = 1.0
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    if engine == "CYCLES":
        c = scene.cycles
        c.device = "CPU"
        c.samples = samples or 64
        c.use_denoising = False
        c.volume_biased = True
        c.volume_step_rate = 0.25
        c.max_bounces = 2
        c.transparent_max_bounces = 16
        c.use_adaptive_sampling = False
        c.pixel_filter_type = "BOX"
        c.filter_width = 1.0
    else:
        e = scene.eevee
        e.taa_render_samples = samples or 16
        e.use_shadows = any(o.type == "LIGHT" for o in scene.objects) if shadows is None else shadows
    scene.render.filter_size = 1.0


def render_exr(scene, path, channels=3):
    """Render the current frame and return the linear float image (height, width, channels):
    RGB, or RGBA with channels=4 (the scene set to write RGBA)."""
    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    return read_exr(str(path), channels)


def read_exr(path, channels=3):
    """Linear RGB (height, width, 3), or RGBA with channels=4 (an RGBA file), top row first;
    Blender's own loader without OpenImageIO."""
    if hasattr(bpy.utils, "expose_bundled_modules"):
        bpy.utils.expose_bundled_modules()
    try:
        import OpenImageIO as oiio
    except ImportError:         # the bpy 4.2 wheel
        img = bpy.data.images.load(path, check_existing=False)
        try:
            img.colorspace_settings.name = "Non-Color"
            w, h = img.size
            px = np.empty(w * h * img.channels, np.float32)
            img.pixels.foreach_get(px)
            return px.reshape(h, w, img.channels)[::-1, :, :channels].copy()
        finally:
            bpy.data.images.remove(img)
    inp = oiio.ImageInput.open(path)
    px = inp.read_image("float")
    inp.close()
    return np.asarray(px)[..., :channels]


def psnr(a, b, peak=1.0):
    mse = float(np.mean((np.asarray(a, np.float64) - np.asarray(b, np.float64)) ** 2))
    return float("inf") if mse == 0 else 10.0 * math.log10(peak * peak / mse)
