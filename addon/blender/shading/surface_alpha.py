"""A wrapped surface's own transmittance t_p, from its shader tree (formula (3) needs it).

Walks the shader feeding the Eevee output: Transparent BSDF -> luminance of its colour; Principled
BSDF -> 1 - Alpha; Mix Shader -> the factor-weighted mix of both sides; Add Shader -> the sum
(clamped to 1); any other shader -> 0 (opaque). Constant inputs fold to one number (no node added);
linked ones (alpha from a texture or attribute, a mix factor from a mask, a transparent colour from
a texture) are rebuilt as a few Math nodes in the user's tree, tagged as ours so unwrap() removes
them. Transparent colour is reduced to its luminance: the composite takes one t_p.
"""
from .. import names

_LUM = (0.2126, 0.7152, 0.0722)
MAX_DEPTH = 16


class _Builder:
    def __init__(self, tree, anchor):
        self.tree, self.anchor, self.count = tree, anchor, 0

    def node(self, bl_idname, **props):
        n = self.tree.nodes.new(bl_idname)
        n.name = n.label = f"{names.PREFIX}tp_{self.count}"
        n[names.TAG] = names.NODE_VERSION
        for k, v in props.items():
            setattr(n, k, v)
        n.location = (self.anchor.x - 200 * (1 + self.count // 6), self.anchor.y - 350 - 120 * (self.count % 6))
        self.count += 1
        return n

    def math(self, op, a, b):
        """a op b for floats or sockets; folds constants."""
        if not hasattr(a, "links") and not hasattr(b, "links"):
            return {"ADD": a + b, "SUBTRACT": a - b, "MULTIPLY": a * b}[op]
        n = self.node("ShaderNodeMath", operation=op, use_clamp=(op == "ADD"))
        for sock, v in zip(n.inputs, (a, b)):
            if hasattr(v, "links"):
                self.tree.links.new(v, sock)
            else:
                sock.default_value = v
        return n.outputs[0]


def _value(b, sock, kind):
    """A float input: its default, or the socket feeding it (colours -> luminance)."""
    if sock.is_linked:
        src = sock.links[0].from_socket
        if kind == "color":
            bw = b.node("ShaderNodeRGBToBW")
            b.tree.links.new(src, bw.inputs[0])
            return bw.outputs[0]
        return src
    v = sock.default_value
    return sum(w * float(c) for w, c in zip(_LUM, v)) if kind == "color" else float(v)


def _tp(b, sock, depth):
    if not sock.is_linked or depth > MAX_DEPTH:
        return 0.0
    node = sock.links[0].from_node
    t = node.bl_idname
    if node.mute:
        return 0.0
    if t == "ShaderNodeBsdfTransparent":
        return _value(b, node.inputs["Color"], "color")
    if t == "ShaderNodeBsdfPrincipled":
        return b.math("SUBTRACT", 1.0, _value(b, node.inputs["Alpha"], "float"))
    if t == "ShaderNodeMixShader":
        f = _value(b, node.inputs["Fac"], "float")
        a, c = _tp(b, node.inputs[1], depth + 1), _tp(b, node.inputs[2], depth + 1)
        if a == 0.0 and c == 0.0:
            return 0.0
        # (1 - f) a + f c, keeping the constant cases node-free.
        if not hasattr(f, "links"):
            f = min(max(f, 0.0), 1.0)
        return b.math("ADD", b.math("MULTIPLY", b.math("SUBTRACT", 1.0, f), a), b.math("MULTIPLY", f, c))
    if t == "ShaderNodeAddShader":
        s = b.math("ADD", _tp(b, node.inputs[0], depth + 1), _tp(b, node.inputs[1], depth + 1))
        return min(s, 1.0) if not hasattr(s, "links") else s
    if t == "NodeReroute":
        return _tp(b, node.inputs[0], depth + 1)
    return 0.0


def transmittance(tree, out_node):
    """-> float in [0, 1], or an output socket (nodes added to `tree`, tagged) giving t_p."""
    b = _Builder(tree, out_node.location)
    v = _tp(b, out_node.inputs["Surface"], 0)
    return min(max(v, 0.0), 1.0) if not hasattr(v, "links") else v
