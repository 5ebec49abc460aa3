"""Scene objects: Volume objects on .vdb files, simple meshes, cameras, keyframes, world, scene text."""
import bpy
from mathutils import Vector


def link(ob, scene=None):
    (scene or bpy.context.scene).collection.objects.link(ob)
    return ob


def volume_object(name, vdb_path, material, location=(0.0, 0.0, 0.0)):
    vol = bpy.data.volumes.new(name)
    vol.filepath = str(vdb_path)  # made relative ('//name.vdb') when the .blend is saved
    vol.materials.append(material)
    ob = link(bpy.data.objects.new(name, vol))
    ob.location = location
    return ob


def primitive(kind, name, material, location=(0, 0, 0), rotation=(0, 0, 0), scale=(1, 1, 1), **kw):
    """kind: 'cylinder' | 'cone' | 'ico' | 'plane' | 'cube' (bpy.ops primitives, unit-sized)."""
    ops = {"cylinder": bpy.ops.mesh.primitive_cylinder_add, "cone": bpy.ops.mesh.primitive_cone_add,
           "ico": bpy.ops.mesh.primitive_ico_sphere_add, "plane": bpy.ops.mesh.primitive_plane_add,
           "cube": bpy.ops.mesh.primitive_cube_add}
    if kind not in ops:
        raise ValueError(f"unknown primitive {kind!r}; expected one of {sorted(ops)}")
    ops[kind](location=location, rotation=rotation, **kw)
    ob = bpy.context.object
    ob.scale = scale  # an object scale, not baked into the mesh (the ops' own 'scale' is unreliable)
    ob.name = name
    ob.data.name = name
    ob.data.materials.append(material)
    return ob


def paper_plane(name, material, span=1.0):
    """A folded paper dart pointing along +Y: two wings and a keel, from explicit vertices."""
    s = span / 2.0
    verts = [(0, 1.2 * span, 0), (0, -0.8 * span, 0), (-s, -0.8 * span, 0.05 * span),
             (s, -0.8 * span, 0.05 * span), (0, -0.8 * span, -0.25 * span)]
    faces = [(0, 1, 2), (0, 3, 1), (0, 1, 4)]
    me = bpy.data.meshes.new(name)
    me.from_pydata(verts, [], faces)
    me.materials.append(material)
    return link(bpy.data.objects.new(name, me))


def camera(name, location, target=None, lens=35.0, ortho_scale=None, clip=(0.1, 200.0)):
    cd = bpy.data.cameras.new(name)
    cd.lens = lens
    cd.clip_start, cd.clip_end = clip
    if ortho_scale:
        cd.type = "ORTHO"
        cd.ortho_scale = ortho_scale
    ob = link(bpy.data.objects.new(name, cd))
    ob.location = location
    if target is not None:
        look_at(ob, target)
    bpy.context.scene.camera = ob
    return ob


def look_at(ob, target):
    d = Vector(target) - Vector(ob.location)
    ob.rotation_euler = d.to_track_quat("-Z", "Y").to_euler()


def keyframes(ob, frames, locations, targets=None, rotations=None):
    """Keys location (and rotation: aimed at targets, or given Euler angles) at each frame.

    Interpolation is linear, so the speed is steady and every frame of a short demo differs."""
    prev = None
    for i, (f, loc) in enumerate(zip(frames, locations)):
        ob.location = loc
        ob.keyframe_insert("location", frame=f)
        if targets is None and rotations is None:
            continue
        if targets is not None:
            look_at(ob, targets[i])
        else:
            ob.rotation_euler = rotations[i]
        if prev is not None:  # nearest angles to the previous key: a turn never spins the long way
            e = ob.rotation_euler.copy()
            e.make_compatible(prev)
            ob.rotation_euler = e
        prev = ob.rotation_euler.copy()
        ob.keyframe_insert("rotation_euler", frame=f)
    for fc in _fcurves(ob):
        for kp in fc.keyframe_points:
            kp.interpolation = "LINEAR"


def _fcurves(ob):
    """F-curves of the object's action; Blender 5.0 keeps them in layered-action channel bags."""
    ad = ob.animation_data
    if ad is None or ad.action is None:
        return []
    act = ad.action
    if hasattr(act, "fcurves") and len(getattr(act, "fcurves", [])):
        return list(act.fcurves)
    curves = []
    for layer in getattr(act, "layers", []):
        for strip in layer.strips:
            for bag in strip.channelbags:
                curves.extend(bag.fcurves)
    return curves


def world(color, name="Sky"):
    """Constant background colour: seen through the fog, it is what the fog attenuates."""
    w = bpy.data.worlds.new(name)
    if bpy.app.version < (5, 0, 0) and not w.use_nodes:  # always on (deprecated) from 5.0
        w.use_nodes = True
    bg = w.node_tree.nodes.get("Background")
    bg.inputs["Color"].default_value = (*color, 1.0)
    bg.inputs["Strength"].default_value = 1.0
    w.color = color
    bpy.context.scene.world = w
    return w


def readme(text):
    """The scene's description, in the Text editor as 'README'."""
    t = bpy.data.texts.new("README")
    t.write(text.strip() + "\n")
    return t
