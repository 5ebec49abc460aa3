"""Wrap / unwrap user materials, keeping their node trees' contents.

Wrapping adds our nodes (named RV_..., tagged) and retargets the user's Material Output from ALL
to CYCLES, so Cycles renders the original and Eevee our output. What was changed is recorded on
the material (custom property WRAP_KEY) so unwrap() restores it exactly, also after save/reload.
"""
import json

from . import names
from . import surface_alpha
from .material_read import active_output


def is_wrapped(material):
    return names.WRAP_KEY in material


def _record(material, out_node):
    material[names.WRAP_KEY] = json.dumps({"output": out_node.name, "target": out_node.target,
                                           "active": bool(out_node.is_active_output),
                                           "mute": bool(out_node.mute)})


def hide_from_eevee(material):
    """Volume materials: Cycles keeps rendering the volume, Eevee's volumetrics skip it."""
    if is_wrapped(material) or material.node_tree is None:
        return None
    out = active_output(material.node_tree, "EEVEE")
    if out is None:
        return None
    _record(material, out)
    if out.target == "ALL":
        out.target = "CYCLES"
    else:  # an Eevee-only output: keep it, but it must stop being used (recorded above)
        out.mute = True
    return out


def wrap_surface(material, composite):
    """-> (wrapped?, warning or None)."""
    if is_wrapped(material):
        return True, None
    if material.node_tree is None:
        return False, f"material '{material.name}' has no node tree; left as it is"
    tree = material.node_tree
    out = active_output(tree, "EEVEE")
    if out is None or not out.inputs["Surface"].links:
        return False, f"material '{material.name}' has no surface output; left as it is"
    surf = out.inputs["Surface"].links[0].from_socket
    tp = surface_alpha.transmittance(tree, out)   # nodes it adds are tagged: unwrap removes them
    _record(material, out)
    if out.target == "ALL":
        out.target = "CYCLES"
    else:
        out.mute = True
    grp = tree.nodes.new("ShaderNodeGroup")
    grp.name = grp.label = names.PREFIX + "composite"
    grp.node_tree = composite
    grp[names.TAG] = names.NODE_VERSION
    grp.location = (out.location.x, out.location.y - 250)
    if hasattr(tp, "links"):        # varies over the surface (texture, attribute, mask)
        tree.links.new(tp, grp.inputs["Surface Transmittance"])
    else:
        grp.inputs["Surface Transmittance"].default_value = tp
    new_out = tree.nodes.new("ShaderNodeOutputMaterial")
    new_out.name = new_out.label = names.PREFIX + "output"
    new_out.target = "EEVEE"
    new_out[names.TAG] = names.NODE_VERSION
    new_out.location = (out.location.x + 250, out.location.y - 250)
    tree.links.new(surf, grp.inputs["Shader"])
    tree.links.new(grp.outputs["Shader"], new_out.inputs["Surface"])
    new_out.is_active_output = True
    return True, None


def unwrap(material):
    if not is_wrapped(material):
        return
    rec = json.loads(material[names.WRAP_KEY])
    tree = material.node_tree
    if tree is not None:
        for n in [n for n in tree.nodes if n.get(names.TAG) is not None]:
            tree.nodes.remove(n)
        out = tree.nodes.get(rec["output"])
        if out is not None:
            out.target = rec["target"]
            out.mute = rec.get("mute", False)
            if rec["active"]:
                out.is_active_output = True
    del material[names.WRAP_KEY]
