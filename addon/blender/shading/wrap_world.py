"""Wrap / unwrap the scene's world for direct compositing (logic/compositing.py).

As with materials (wrap_materials.py): the user's World Output is retargeted from ALL to CYCLES and
an Eevee output of ours (tagged) takes what it was wired to through one world composite group per
volume. The record on the world (WRAP_KEY) lets unwrap() restore it exactly, also after a reload.
Until a render turns direct compositing on (RV_direct), each group passes the background through.
"""
import bpy

from .. import names
from . import output_record
from .material_read import active_output

OUTPUT = names.PREFIX + "world_output"
COMPOSITE_NODE = names.PREFIX + "world_composite"


is_wrapped = output_record.is_wrapped
user_output = output_record.user_output
unwrap = output_record.unwrap


def composite_nodes(world):
    tree = world.node_tree if world is not None else None
    if tree is None or not is_wrapped(world):
        return []
    found = [n for n in tree.nodes if n.bl_idname == "ShaderNodeGroup" and n.get(names.TAG) is not None
             and n.name.startswith(COMPOSITE_NODE)]
    return sorted(found, key=lambda n: (len(n.name), n.name))


def uses(world, group):
    return any(n.node_tree is group for n in composite_nodes(world))


def _our_output(tree):
    return next((n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputWorld" and n.get(names.TAG) is not None),
                None)


def wrap(world, group):
    """One more volume's world composite in the world's Eevee output. -> warning or None."""
    if world is None or group is None:
        return None
    if uses(world, group):
        return None
    if world.node_tree is None or (bpy.app.version < (5, 0, 0) and not world.use_nodes):
        return f"world '{world.name}' does not use nodes; renders composite the fog over it with the hull"
    tree = world.node_tree
    if not is_wrapped(world):
        out = active_output(tree, "EEVEE", "ShaderNodeOutputWorld")
        if out is None or not out.inputs["Surface"].links:
            return f"world '{world.name}' has no surface output; renders composite the fog over it with the hull"
        output_record.record(world, out)
        ours = tree.nodes.new("ShaderNodeOutputWorld")
        ours.name = ours.label = OUTPUT
        ours[names.TAG] = names.NODE_VERSION
        ours.target = "EEVEE"
        ours.location = (out.location.x + 250, out.location.y - 250)
        tree.links.new(out.inputs["Surface"].links[0].from_socket, ours.inputs["Surface"])
        if out.inputs["Volume"].links:
            tree.links.new(out.inputs["Volume"].links[0].from_socket, ours.inputs["Volume"])
        output_record.retarget(out)
        ours.is_active_output = True
    ours = _our_output(tree)
    if ours is None or not ours.inputs["Surface"].links:
        return f"world '{world.name}' lost the add-on's output node; Remove and Set Up again"
    chain = composite_nodes(world)
    grp = tree.nodes.new("ShaderNodeGroup")
    grp.name = grp.label = COMPOSITE_NODE if not chain else f"{COMPOSITE_NODE} {len(chain) + 1}"
    grp.node_tree = group
    grp[names.TAG] = names.NODE_VERSION
    grp.location = (ours.location.x - 200, ours.location.y - 150 * (len(chain) + 1))
    tree.links.new(ours.inputs["Surface"].links[0].from_socket, grp.inputs["Shader"])
    tree.links.new(grp.outputs["Shader"], ours.inputs["Surface"])
    return None


def is_stale(world):
    return any(n.get(names.TAG) != names.NODE_VERSION for n in composite_nodes(world))


def detach(world, group):
    """Take one volume's world composite out; the last one out unwraps the world."""
    chain = composite_nodes(world)
    mine = [n for n in chain if n.node_tree is group]
    if not mine:
        return
    if len(chain) == len(mine):
        unwrap(world)
        return
    tree = world.node_tree
    for grp in mine:
        output_record.bypass(tree, grp.inputs["Shader"], grp.outputs["Shader"])
        tree.nodes.remove(grp)
