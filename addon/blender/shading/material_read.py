"""bpy material node tree -> the plain description that logic/material_eval.py evaluates."""


def active_output(tree, engine, idname="ShaderNodeOutputMaterial"):
    """The output node (a Material Output; a World Output with that idname) a given engine
    ('CYCLES' or 'EEVEE') uses, or None."""
    outs = [n for n in tree.nodes if n.bl_idname == idname and n.target in ("ALL", engine)]
    for n in outs:
        if n.is_active_output:
            return n
    return outs[0] if outs else None


def _plain(v):
    if isinstance(v, (int, float, str, bool)):
        return v
    try:
        return [float(x) for x in v]
    except TypeError:
        return None


_PROPS = ("attribute_name", "attribute_type", "operation", "use_clamp", "phase")


def describe(material, engine="CYCLES"):
    """-> (description or None, warnings). Muted nodes pass through nothing (read as 0)."""
    warnings = []
    if material is None or material.node_tree is None:
        return None, ["no node tree"]
    tree = material.node_tree
    out = active_output(tree, engine)
    if out is None:
        return None, [f"material '{material.name}' has no Material Output for {engine}"]
    nodes = {}
    for node in tree.nodes:
        props = {p: _plain(getattr(node, p)) for p in _PROPS if hasattr(node, p)}
        if node.bl_idname == "ShaderNodeValue":
            props["value"] = float(node.outputs[0].default_value)
        elif node.bl_idname == "ShaderNodeRGB":
            props["color"] = _plain(node.outputs[0].default_value)
        inputs = {}
        for s in node.inputs:
            if not s.enabled:
                continue
            links = [link for link in s.links if not link.is_muted and not link.from_node.mute]
            if links:
                inputs[s.identifier] = {"link": [links[0].from_node.name, links[0].from_socket.identifier]}
            elif hasattr(s, "default_value"):
                inputs[s.identifier] = {"value": _plain(s.default_value)}
        ntype = node.bl_idname
        if ntype == "ShaderNodeGroup":
            warnings.append(f"node group '{node.name}' inside a volume material is not supported")
        nodes[node.name] = {"type": ntype, "props": props, "inputs": inputs}
    return {"output": out.name, "nodes": nodes}, warnings
