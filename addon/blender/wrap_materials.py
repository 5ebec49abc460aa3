"""Wrap / unwrap user materials, keeping their node trees' contents.

Wrapping adds our nodes (named RV_..., tagged) and retargets the user's Material Output from ALL
to CYCLES, so Cycles renders the original and Eevee our output. What was changed is recorded on
the material (custom property WRAP_KEY) so unwrap() restores it exactly, also after save/reload.
"""
import json

from . import names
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


def surface_transmittance(out_node):
    """The surface's own transmittance t_p, if it is a recognised constant pattern, else 0.

    Principled BSDF: 1 - Alpha. Mix Shader with a Transparent BSDF on one side: the mix weight of
    that side (times the transparent colour's luminance)."""
    links = out_node.inputs["Surface"].links
    if not links:
        return 0.0, None
    node = links[0].from_node
    if node.bl_idname == "ShaderNodeBsdfPrincipled":
        a = node.inputs["Alpha"]
        return (0.0, "linked Alpha") if a.is_linked else (1.0 - float(a.default_value), None)
    if node.bl_idname == "ShaderNodeMixShader":
        fac = node.inputs["Fac"]
        if fac.is_linked:
            return 0.0, "linked Mix Shader factor"
        f = float(fac.default_value)
        for sock, weight in ((node.inputs[1], 1.0 - f), (node.inputs[2], f)):
            if sock.is_linked and sock.links[0].from_node.bl_idname == "ShaderNodeBsdfTransparent":
                col = sock.links[0].from_node.inputs["Color"]
                lum = 0.2126 * col.default_value[0] + 0.7152 * col.default_value[1] + 0.0722 * col.default_value[2]
                return weight * lum, None
    return 0.0, None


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
    tp, why = surface_transmittance(out)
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
    grp.inputs["Surface Transmittance"].default_value = tp
    new_out = tree.nodes.new("ShaderNodeOutputMaterial")
    new_out.name = new_out.label = names.PREFIX + "output"
    new_out.target = "EEVEE"
    new_out[names.TAG] = names.NODE_VERSION
    new_out.location = (out.location.x + 250, out.location.y - 250)
    tree.links.new(surf, grp.inputs["Shader"])
    tree.links.new(grp.outputs["Shader"], new_out.inputs["Surface"])
    new_out.is_active_output = True
    warning = (f"material '{material.name}': {why} not read, the surface is treated as opaque"
               if why else None)
    return True, warning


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
