"""Materials the samples use: emission-absorption volumes and self-lit surfaces.

Surfaces are pure emission (optionally mixed with transparency): no lights are needed, so Eevee and
Cycles shade them identically and any difference between the two renders comes from the volume.
"""
import bpy


def _new_tree(name):
    m = bpy.data.materials.new(name)
    if bpy.app.version < (5, 0, 0) and not m.use_nodes:  # always on (deprecated) from 5.0
        m.use_nodes = True
    nt = m.node_tree
    nt.nodes.clear()
    return m, nt


def _attr_times(nt, grid, factor):
    """Attribute node reading `grid`, multiplied by a constant: the density the shader nodes see."""
    attr = nt.nodes.new("ShaderNodeAttribute")
    attr.attribute_name = grid
    attr.attribute_type = "GEOMETRY"
    mul = nt.nodes.new("ShaderNodeMath")
    mul.operation = "MULTIPLY"
    mul.inputs[1].default_value = factor
    nt.links.new(attr.outputs["Fac"], mul.inputs[0])
    return mul.outputs[0]


def volume_material(name, absorption=1.0, absorption_color=(0.0, 0.0, 0.0),
                    emission_color=(1.0, 1.0, 1.0), emission=1.0,
                    density_grid="density", emission_grid=None):
    """Volume Absorption + Emission read through Attribute nodes.

    absorption_color black absorbs every channel with coefficient absorption * density; a coloured
    one absorbs channel c with (1 - colour_c) * absorption * density (Cycles' convention).
    Emission strength is emission * grid (emission_grid, default the density grid)."""
    m, nt = _new_tree(name)
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    ab = nt.nodes.new("ShaderNodeVolumeAbsorption")
    ab.inputs["Color"].default_value = (*absorption_color, 1.0)
    nt.links.new(_attr_times(nt, density_grid, absorption), ab.inputs["Density"])
    em = nt.nodes.new("ShaderNodeEmission")
    em.inputs["Color"].default_value = (*emission_color, 1.0)
    nt.links.new(_attr_times(nt, emission_grid or density_grid, emission), em.inputs["Strength"])
    add = nt.nodes.new("ShaderNodeAddShader")
    nt.links.new(ab.outputs[0], add.inputs[0])
    nt.links.new(em.outputs[0], add.inputs[1])
    nt.links.new(add.outputs[0], out.inputs["Volume"])
    return m


def surface_material(name, color, alpha=1.0, strength=1.0, object_color=False):
    """Self-lit surface; alpha < 1 mixes in a Transparent BSDF and uses Eevee's blended mode.

    object_color takes the colour from each object's Object > Color instead: one material (one Eevee
    shader to compile, tens of seconds each with software OpenGL) for many differently coloured objects."""
    if not 0.0 < alpha <= 1.0:
        raise ValueError(f"material {name!r}: alpha must be in (0, 1], got {alpha}")
    m, nt = _new_tree(name)
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    em = nt.nodes.new("ShaderNodeEmission")
    em.inputs["Color"].default_value = (*color, 1.0)
    em.inputs["Strength"].default_value = strength
    if object_color:
        info = nt.nodes.new("ShaderNodeObjectInfo")
        nt.links.new(info.outputs["Color"], em.inputs["Color"])
    m.diffuse_color = (*color, alpha)  # the viewport's solid-mode colour
    if alpha >= 1.0:
        nt.links.new(em.outputs[0], out.inputs["Surface"])
        return m
    tr = nt.nodes.new("ShaderNodeBsdfTransparent")
    mix = nt.nodes.new("ShaderNodeMixShader")
    mix.inputs["Fac"].default_value = alpha
    nt.links.new(tr.outputs[0], mix.inputs[1])
    nt.links.new(em.outputs[0], mix.inputs[2])
    nt.links.new(mix.outputs[0], out.inputs["Surface"])
    m.surface_render_method = "BLENDED"  # dithered transparency leaves TAA noise (docs/method.md section 4)
    return m
