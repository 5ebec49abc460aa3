"""Wrap / unwrap user materials, keeping their node trees' contents.

Wrapping adds our nodes (named RV_..., tagged) and retargets the user's Material Output from ALL
to CYCLES, so Cycles renders the original and Eevee our output. What was changed is recorded on
the material (custom property WRAP_KEY) so unwrap() restores it exactly, also after save/reload.
"""
import json

from . import node_groups, output_record, surface_alpha
from .. import names
from .material_read import active_output


def is_wrapped(material):
    return names.WRAP_KEY in material


user_output = output_record.user_output
unwrap = output_record.unwrap


def hide_from_eevee(material):
    """Volume materials: Cycles keeps rendering the volume, Eevee's volumetrics skip it."""
    if is_wrapped(material) or material.node_tree is None:
        return None
    out = active_output(material.node_tree, "EEVEE")
    if out is None:
        return None
    output_record.record(material, out)
    output_record.retarget(out)     # (an Eevee-only output is kept, muted: recorded above)
    return out


def is_hidden_volume(material):
    """A volume material hide_from_eevee() retargeted (wrapped, with no composite of ours)."""
    return is_wrapped(material) and material.node_tree is not None and not composite_nodes(material)


def show_to_eevee(material):
    """Undo hide_from_eevee's retargeting but keep its record: what a file is saved with, so that
    opened where the add-on is not installed Eevee still renders the fog with its own volumetrics."""
    out = user_output(material)
    if out is None:
        return
    rec = json.loads(material[names.WRAP_KEY])
    out.target = rec["target"]
    out.mute = rec.get("mute", False)


def hide_again(material):
    """hide_from_eevee's retargeting once more, after show_to_eevee (saved, or opened again)."""
    out = user_output(material)
    if out is None:
        return
    if json.loads(material[names.WRAP_KEY])["target"] == "ALL":
        out.target = "CYCLES"
    else:
        out.mute = True


COMPOSITE_NODE = names.PREFIX + "composite"
TRANSPARENCY_SUM = "transparency_sum"


def composite_nodes(material):
    """The material's composite group nodes, one per volume it is composited with, in chain order
    (surface first). Volumes that are not one group never share a box, so at any shading point at
    most one of them holds medium in front of it (the others give C = 0, t = 1): the chain's order
    does not change the result."""
    tree = material.node_tree
    if tree is None or not is_wrapped(material):
        return []
    found = [n for n in tree.nodes if n.bl_idname == "ShaderNodeGroup" and n.get(names.TAG) is not None
             and n.name.startswith(COMPOSITE_NODE)]
    return sorted(found, key=lambda n: (len(n.name), n.name))


def uses(material, composite):
    return any(n.node_tree is composite for n in composite_nodes(material))


def _composite_node(tree, composite, name, location):
    grp = tree.nodes.new("ShaderNodeGroup")
    grp.name = grp.label = name
    grp.node_tree = composite
    grp[names.TAG] = names.NODE_VERSION
    grp.location = location
    return grp


def _feed_transmittance(tree, grp, tp):
    if hasattr(tp, "links"):        # varies over the surface (texture, attribute, mask)
        tree.links.new(tp, grp.inputs["Surface Transmittance"])
    else:
        grp.inputs["Surface Transmittance"].default_value = tp


def _chain_another(material, composite):
    """A material already wrapped for other volumes: one more composite, between the last one and
    our output (a mesh through several separate volumes shows each one's medium)."""
    tree = material.node_tree
    chain = composite_nodes(material)
    last = chain[-1]
    out = next((n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial"
                and n.get(names.TAG) is not None), None)
    if out is None:
        return False, f"material '{material.name}' lost the add-on's output node; Remove and Set Up again"
    grp = _composite_node(tree, composite, f"{COMPOSITE_NODE} {len(chain) + 1}",
                          (last.location.x, last.location.y - 200 * len(chain)))
    tp_in = chain[0].inputs["Surface Transmittance"]
    if tp_in.links:
        tp = tp_in.links[0].from_socket
    else:       # the surface's constant transmittance, as recorded when it was wrapped
        tp = json.loads(material[names.WRAP_KEY]).get("transmittance")
        tp = tp_in.default_value if tp is None else tp      # (wrapped by an older version)
    _feed_transmittance(tree, grp, tp)
    targets = [link.to_socket for link in last.outputs["Shader"].links]
    tree.links.new(last.outputs["Shader"], grp.inputs["Shader"])
    for t in targets:
        tree.links.new(grp.outputs["Shader"], t)
    # A translucent surface's given-back transparency: the composites' terms summed (exact for
    # separate volumes, where all but one of them are 0 at any point).
    tr = tree.nodes.get(names.PREFIX + "transparent")
    if tr is not None and tr.inputs["Color"].links:
        total = _tagged(tree.nodes.new("ShaderNodeMath"), f"{TRANSPARENCY_SUM} {len(chain) + 1}", grp.location, 1)
        total.operation = "ADD"
        tree.links.new(tr.inputs["Color"].links[0].from_socket, total.inputs[0])
        tree.links.new(grp.outputs[node_groups.TRANSPARENCY_OUTPUT], total.inputs[1])
        tree.links.new(total.outputs[0], tr.inputs["Color"])
    return True, None


def detach(material, composite):
    """Take one volume's composite out of the chain; the last one out unwraps the material."""
    chain = composite_nodes(material)
    mine = [n for n in chain if n.node_tree is composite]
    if not mine:
        return
    if len(chain) == len(mine):
        unwrap(material)
        return
    tree = material.node_tree
    for grp in mine:
        _bypass(tree, grp, grp.inputs["Shader"], grp.outputs["Shader"])
        for link in list(grp.outputs[node_groups.TRANSPARENCY_OUTPUT].links):
            total = link.to_node
            if total.name.startswith(names.PREFIX + TRANSPARENCY_SUM):
                other = total.inputs[1 if link.to_socket == total.inputs[0] else 0]
                _bypass(tree, total, other, total.outputs[0])
        tree.nodes.remove(grp)


def _bypass(tree, node, keep_input, output):
    """Feed what `output` fed from what fed `keep_input`, and drop `node` if it is not a group."""
    output_record.bypass(tree, keep_input, output)
    if node.bl_idname != "ShaderNodeGroup":
        tree.nodes.remove(node)


def surface_changed(material):
    """The user rewired their output's Surface after wrapping: our composites still shade the old one."""
    chain = composite_nodes(material)
    out = user_output(material)
    if not chain or out is None:
        return False
    wired = out.inputs["Surface"].links[0].from_socket if out.inputs["Surface"].links else None
    ours = chain[0].inputs["Shader"].links[0].from_socket if chain[0].inputs["Shader"].links else None
    return wired != ours


def follow_surface(material):
    """Cheap (no new nodes, so fine in a depsgraph handler): feed the first composite from what
    the user's output is wired to now. -> True if it changed anything."""
    if not surface_changed(material):
        return False
    tree = material.node_tree
    shader_in = composite_nodes(material)[0].inputs["Shader"]
    links = user_output(material).inputs["Surface"].links
    for link in list(shader_in.links):
        tree.links.remove(link)
    if links:
        tree.links.new(links[0].from_socket, shader_in)
    return True


def _rewrap(material):
    """Wrap anew for the same volumes: picks up the new surface's translucency as well."""
    composites = [n.node_tree for n in composite_nodes(material)]
    unwrap(material)
    result = (False, None)
    for composite in composites:
        result = wrap_surface(material, composite)
    return result


def wrap_surface(material, composite):
    """-> (wrapped?, warning or None)."""
    if is_wrapped(material):
        if surface_changed(material):
            _rewrap(material)
        return (True, None) if uses(material, composite) else _chain_another(material, composite)
    if material.node_tree is None:
        return False, f"material '{material.name}' has no node tree; left as it is"
    tree = material.node_tree
    out = active_output(tree, "EEVEE")
    if out is None or not out.inputs["Surface"].links:
        return False, f"material '{material.name}' has no surface output; left as it is"
    surf = out.inputs["Surface"].links[0].from_socket
    tp = surface_alpha.transmittance(tree, out)   # nodes it adds are tagged: unwrap removes them
    output_record.record(material, out)
    if not hasattr(tp, "links"):
        rec = json.loads(material[names.WRAP_KEY])
        rec["transmittance"] = float(tp)
        material[names.WRAP_KEY] = json.dumps(rec)
    output_record.retarget(out)
    grp = _composite_node(tree, composite, COMPOSITE_NODE, (out.location.x, out.location.y - 250))
    _feed_transmittance(tree, grp, tp)
    new_out = tree.nodes.new("ShaderNodeOutputMaterial")
    new_out.name = new_out.label = names.PREFIX + "output"
    new_out.target = "EEVEE"
    new_out[names.TAG] = names.NODE_VERSION
    new_out.location = (out.location.x + 250, out.location.y - 250)
    tree.links.new(surf, grp.inputs["Shader"])
    shader = grp.outputs["Shader"]
    if hasattr(tp, "links") or tp > 0.0:
        # Translucent surfaces only: a Transparent BSDF makes Eevee treat a material as transparent
        # (its own prepass and shadow shaders, re-rendered shadows each sample), so an opaque one
        # must not get one (docs/render-cost.md).
        tr = _tagged(tree.nodes.new("ShaderNodeBsdfTransparent"), "transparent", grp.location, 1)
        tree.links.new(grp.outputs[node_groups.TRANSPARENCY_OUTPUT], tr.inputs["Color"])
        add = _tagged(tree.nodes.new("ShaderNodeAddShader"), "add_transparent", grp.location, 2)
        tree.links.new(shader, add.inputs[0])
        tree.links.new(tr.outputs[0], add.inputs[1])
        shader = add.outputs[0]
    tree.links.new(shader, new_out.inputs["Surface"])
    new_out.is_active_output = True
    return True, None


def _tagged(node, name, anchor, row):
    node.name = node.label = names.PREFIX + name
    node[names.TAG] = names.NODE_VERSION
    node.location = (anchor.x + 125 * row, anchor.y - 150)
    return node


def is_stale(material):
    """Wrapped by an older version of the add-on, whose composite group had another shape."""
    if not is_wrapped(material) or material.node_tree is None:
        return False
    grp = material.node_tree.nodes.get(names.PREFIX + "composite")
    return grp is None or grp.get(names.TAG) != names.NODE_VERSION
