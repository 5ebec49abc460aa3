"""Translucency of user meshes read from their shader trees (addon/blender/shading/surface_alpha.py)."""
import bpy

import scenes as S
from addon.blender import names


def _material(name, build):
    m, nt, out = S.new_material(name)
    nt.links.new(build(nt), out.inputs["Surface"])
    m.surface_render_method = "BLENDED"
    return m


def _transparent(nt, colour):
    tr = nt.nodes.new("ShaderNodeBsdfTransparent")
    tr.inputs["Color"].default_value = (*colour, 1)
    return tr.outputs[0]


def _emission(nt, colour=(0.8, 0.3, 0.1)):
    em = nt.nodes.new("ShaderNodeEmission")
    em.inputs["Color"].default_value = (*colour, 1)
    return em.outputs[0]


def _checker_mix(nt):
    """Mix Shader: Transparent where a checker texture is white, emission where it is dark."""
    chk = nt.nodes.new("ShaderNodeTexChecker")
    chk.inputs["Scale"].default_value = 3.0
    chk.inputs["Color1"].default_value = (0.9, 0.9, 0.9, 1)
    chk.inputs["Color2"].default_value = (0.1, 0.1, 0.1, 1)
    mix = nt.nodes.new("ShaderNodeMixShader")
    nt.links.new(chk.outputs["Fac"], mix.inputs["Fac"])
    nt.links.new(_emission(nt, (0.2, 0.7, 0.3)), mix.inputs[1])
    nt.links.new(_transparent(nt, (1, 1, 1)), mix.inputs[2])
    return mix.outputs[0]


def _principled_texture_alpha(nt):
    p = nt.nodes.new("ShaderNodeBsdfPrincipled")
    grad = nt.nodes.new("ShaderNodeTexGradient")
    nt.links.new(grad.outputs["Fac"], p.inputs["Alpha"])
    return p.outputs[0]


def _add_transparent(nt):
    add = nt.nodes.new("ShaderNodeAddShader")
    nt.links.new(_transparent(nt, (0.3, 0.3, 0.3)), add.inputs[0])
    nt.links.new(_emission(nt), add.inputs[1])
    return add.outputs[0]


def _mix_coloured(nt):
    mix = nt.nodes.new("ShaderNodeMixShader")
    mix.inputs["Fac"].default_value = 0.25
    nt.links.new(_transparent(nt, (1, 0, 0)), mix.inputs[1])
    nt.links.new(_emission(nt), mix.inputs[2])
    return mix.outputs[0]


def _tree_state(m):
    nt = m.node_tree
    return (sorted(n.name for n in nt.nodes),
            sorted((l.from_node.name, l.from_socket.identifier, l.to_node.name, l.to_socket.identifier)
                   for l in nt.links))


def test_transmittance_read_from_the_shader_tree(addon_on, tmp_path):
    path = S.write_vdb(tmp_path / "c.vdb", {"density": S.ball(12)}, voxel_size=0.1)
    S.volume_object(path, material=S.fog_material())
    mats = {"Transparent": _material("Transparent", lambda nt: _transparent(nt, (0.5, 0.5, 0.5))),
            "Add": _material("Add", _add_transparent),
            "MixColoured": _material("MixColoured", _mix_coloured),
            "Checker": _material("Checker", _checker_mix),
            "PrincipledTex": _material("PrincipledTex", _principled_texture_alpha)}
    for i, m in enumerate(mats.values()):
        S.mesh_object("plane", f"P{i}", m, location=(0.6, 0.6, 0.3 + 0.1 * i))
    S.camera((3.0, -2.0, 1.5), (0.6, 0.6, 0.6))
    before = {k: _tree_state(m) for k, m in mats.items()}
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}

    def tp(k):
        return mats[k].node_tree.nodes[names.PREFIX + "composite"].inputs["Surface Transmittance"]
    assert abs(tp("Transparent").default_value - 0.5) < 1e-6 and not tp("Transparent").is_linked
    assert abs(tp("Add").default_value - 0.3) < 1e-6
    assert abs(tp("MixColoured").default_value - 0.75 * 0.2126) < 1e-6
    for k in ("Checker", "PrincipledTex"):      # varies over the surface: linked, through our nodes
        s = tp(k)
        assert s.is_linked and names.tagged(s.links[0].from_node), k
    bpy.ops.rayvolume.remove()
    assert {k: _tree_state(m) for k, m in mats.items()} == before


def test_texture_masked_translucency_against_cycles(addon_on, tmp_path):
    """A plane half transparent by a checker mask inside a cloud: the fog behind shows through the
    transparent squares only. Cycles (biased, step rate 0.25) vs Eevee + add-on and Eevee's own."""
    scene = bpy.context.scene
    path = S.write_vdb(tmp_path / "cloud.vdb", {"density": S.ball(32, radius=0.45, soft=0.25)}, voxel_size=0.1)
    S.volume_object(path, material=S.fog_material(density=1.2, emission=(0.9, 0.8, 0.7), strength=0.8))
    S.mesh_object("plane", "Mask", _material("Checker", _checker_mix),
                  location=(1.6, 1.6, 1.6), rotation=(1.2, 0.1, 0.4), scale=(2.0, 2.0, 1))
    S.camera((5.5, -2.5, 3.0), (1.6, 1.6, 1.6))
    S.render_settings(scene, "CYCLES", samples=64)
    ref = S.render_exr(scene, tmp_path / "cycles.exr")
    S.render_settings(scene, "BLENDER_EEVEE")
    own = S.render_exr(scene, tmp_path / "eevee_own.exr")
    scene.rayvolume.interpolation, scene.rayvolume.subgrid = "CUBIC", 3
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    rv = S.render_exr(scene, tmp_path / "eevee_rayvolume.exr")
    p_rv, p_own = S.psnr(rv, ref), S.psnr(own, ref)
    print(f"\n[texture-masked translucency] PSNR vs Cycles: Eevee + rayvolume (cubic, subgrid 3) {p_rv:.2f} dB, "
          f"Eevee volumetrics (defaults) {p_own:.2f} dB")
    assert p_rv >= 38.0 and p_rv > p_own
