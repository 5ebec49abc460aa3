"""A small helper to build shader node trees from code: sockets or constants in, sockets out."""


class Wiring:
    def __init__(self, tree):
        self.tree = tree
        self.count = 0

    def node(self, bl_idname, name=None, **props):
        n = self.tree.nodes.new(bl_idname)
        if name:
            n.name = n.label = name
        for k, v in props.items():
            setattr(n, k, v)
        # Lay nodes out on a grid so the tree stays readable when a user opens it.
        n.location = (200 * (self.count // 12), -120 * (self.count % 12))
        self.count += 1
        return n

    def feed(self, socket, value):
        if hasattr(value, "is_linked") or hasattr(value, "links"):
            self.tree.links.new(value, socket)
        elif value is not None:
            socket.default_value = value

    def math(self, op, a, b=None, c=None):
        n = self.node("ShaderNodeMath", operation=op)
        for s, v in zip(n.inputs, (a, b, c)):
            self.feed(s, v)
        return n.outputs[0]

    def vmath(self, op, a, b=None, c=None):
        n = self.node("ShaderNodeVectorMath", operation=op)
        if op == "SCALE":
            self.feed(n.inputs[0], a)
            self.feed(n.inputs["Scale"], b)
        else:
            for s, v in zip(n.inputs[:3], (a, b, c)):
                self.feed(s, v)
        return n.outputs["Value"] if op in ("DOT_PRODUCT", "LENGTH", "DISTANCE") else n.outputs["Vector"]

    def combine(self, x, y, z):
        n = self.node("ShaderNodeCombineXYZ")
        for s, v in zip(n.inputs, (x, y, z)):
            self.feed(s, v)
        return n.outputs[0]

    def separate(self, v):
        n = self.node("ShaderNodeSeparateXYZ")
        self.feed(n.inputs[0], v)
        return n.outputs[0], n.outputs[1], n.outputs[2]

    def value(self, name, v=0.0):
        n = self.node("ShaderNodeValue", name=name)
        n.outputs[0].default_value = v
        return n.outputs[0]

    def lerp(self, a, b, f):
        return self.math("MULTIPLY_ADD", self.math("SUBTRACT", b, a), f, a)

    def vlerp(self, a, b, f):
        return self.vmath("MULTIPLY_ADD", self.vmath("SUBTRACT", b, a), f, a)
