"""The composite group for coloured absorption: formula (3) with per-channel transmittance.

A Mix Shader only scales a closure by one number, so t_rgb x shader cannot be built from closures.
Eevee's Shader to RGB gives the surface's own shaded colour (its opaque part, already weighted by
its opacity); the result is then one emission C (1 - t_p) + t_rgb x colour, plus the surface's own
transparency t_p (a Transparent BSDF that wrap_materials adds where t_p is not 0). Shader to RGB
exists in Eevee only, which is the only engine that uses this output (the wrapped material's Eevee
output; Cycles keeps the original).
"""
from .. import names


def build(w, gin, gout, C, t_rgb):
    """Into a composite frame (node_groups.composite_frame): C and t_rgb are the sampler's outputs."""
    tp = gin.outputs["Surface Transmittance"]
    own = w.node("ShaderNodeShaderToRGB")
    w.feed(own.inputs["Shader"], gin.outputs["Shader"])
    fogged = w.vmath("MULTIPLY", t_rgb, own.outputs["Color"])
    em = w.node("ShaderNodeEmission")
    w.feed(em.inputs["Color"], w.vmath("MULTIPLY_ADD", C, w.combine(*(w.math("SUBTRACT", 1.0, tp),) * 3),
                                       fogged))
    em.inputs["Strength"].default_value = 1.0
    w.feed(gout.inputs["Shader"], em.outputs[0])
    # The surface's own transparency t_p: added back by wrap_materials, on translucent surfaces only.
    w.feed(gout.inputs[names.COMPOSITE_TRANSPARENCY], tp)
