"""What our surfaces ask of Eevee (issue 24, docs/render-cost.md), checked without timing anything.

A Transparent BSDF anywhere in a material's Eevee shader makes Eevee treat it as transparent: its own
prepass and shadow shaders (the whole node tree, ray-volume sampler included) and, with the default
Transparent Shadows, its shadow pages tagged for re-rendering every sample (jittered transparent
casters). A wrapped opaque surface must therefore carry none; a translucent one keeps its own.
"""
import bpy

import scenes as S
from addon.blender import names, state
from addon.blender.shading import wrap_materials


def _reaches(node, bl_idname, ours_only=False, tree_ours=False, seen=None):
    """Whether a node of type bl_idname feeds `node` (through links and into node groups);
    ours_only: only one the add-on made (tagged, or in one of its node groups)."""
    seen = set() if seen is None else seen
    if node.as_pointer() in seen:
        return False
    seen.add(node.as_pointer())
    ours = tree_ours or node.get(names.TAG) is not None
    if node.bl_idname == bl_idname and (ours or not ours_only):
        return True
    if node.bl_idname == "ShaderNodeGroup" and node.node_tree is not None:
        out = next((n for n in node.node_tree.nodes if n.bl_idname == "NodeGroupOutput"), None)
        if out is not None and _reaches(out, bl_idname, ours_only, names.tagged(node.node_tree), seen):
            return True
    return any(_reaches(link.from_node, bl_idname, ours_only, tree_ours, seen)
               for s in node.inputs for link in s.links)


def _eevee_surface_has_transparency(material, ours_only=False):
    out = material.node_tree.get_output_node("EEVEE")
    return _reaches(out, "ShaderNodeBsdfTransparent", ours_only)


def _scene(tmp_path):
    path = S.write_vdb(tmp_path / "cloud.vdb", {"density": S.ball(16, radius=0.45, soft=0.25)}, voxel_size=0.1)
    S.volume_object(path, material=S.fog_material(density=1.2, emission=(0.9, 0.8, 0.7), strength=0.8))
    opaque = S.emissive_material("Opaque", (0.1, 0.6, 0.2))
    glass = S.emissive_material("Glass", (0.2, 0.3, 0.9), alpha=0.5)
    S.mesh_object("cube", "OpaqueCube", opaque, location=(0.8, 0.8, 0.8), scale=(0.4, 0.4, 0.4))
    S.mesh_object("plane", "GlassPlane", glass, location=(0.8, 0.6, 0.8), rotation=(1.2, 0, 0))
    # A large ground plane crossing the volume, the case of the issue.
    S.mesh_object("plane", "Ground", S.emissive_material("Ground", (0.2, 0.2, 0.2)),
                  location=(0.8, 0.8, 0.3), scale=(60, 60, 1))
    S.camera((4.0, -2.0, 2.0), (0.8, 0.8, 0.8))
    S.render_settings(bpy.context.scene, "BLENDER_EEVEE", samples=1, shadows=True)   # the cost is theirs
    return opaque, glass, bpy.data.materials["Ground"]


def test_opaque_wrapped_surfaces_ask_for_no_transparency(addon_on, tmp_path):
    opaque, glass, ground = _scene(tmp_path)
    assert not _eevee_surface_has_transparency(opaque)      # the user's own tree: opaque
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    for m in (opaque, glass, ground):
        assert wrap_materials.is_wrapped(m), m.name
    # Opaque before, opaque after: no Transparent BSDF, in our nodes or in the composite group.
    assert not _eevee_surface_has_transparency(opaque)
    assert not _eevee_surface_has_transparency(ground)
    # The translucent one keeps a transparency (formula (3)'s (1 - t) t_p term).
    assert _eevee_surface_has_transparency(glass, ours_only=True)
    # Cycles still renders the user's own trees, untouched.
    assert not _reaches(opaque.node_tree.get_output_node("CYCLES"), "ShaderNodeGroup")


def test_the_hull_is_the_only_blended_surface_we_add(addon_on, tmp_path):
    """The hull must blend (C + t x behind, back faces on); it casts no shadow and no other
    surface of ours is blended, so the user's opaque materials stay on Eevee's deferred path."""
    opaque, glass, ground = _scene(tmp_path)
    methods = {m.name: m.surface_render_method for m in bpy.data.materials}
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    for m in (opaque, glass, ground):
        assert m.surface_render_method == methods[m.name], m.name      # the user's choice kept
    ours = [m for m in bpy.data.materials if names.tagged(m)]
    assert [m.name for m in ours if m.surface_render_method == "BLENDED"] == ["RV_hull_Fog"]
    hull = bpy.data.objects["RV_hull_Fog"]
    assert hull.visible_shadow is False


def test_a_wrap_from_an_older_version_is_renewed(addon_on, tmp_path):
    """A material wrapped before the composite group changed shape is wrapped anew at Set Up, so it
    neither keeps an old Transparent BSDF nor loses its translucency."""
    opaque, glass, ground = _scene(tmp_path)
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    for m in (opaque, glass):
        grp = m.node_tree.nodes[names.PREFIX + "composite"]
        grp[names.TAG] = names.NODE_VERSION - 1
        assert wrap_materials.is_stale(m)
    extra = glass.node_tree.nodes[names.PREFIX + "transparent"]
    glass.node_tree.nodes.remove(extra)          # as the old layout had it: no such node
    assert not _eevee_surface_has_transparency(glass, ours_only=True)
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    for m in (opaque, glass):
        assert not wrap_materials.is_stale(m)
    assert _eevee_surface_has_transparency(glass, ours_only=True) and not _eevee_surface_has_transparency(opaque)
    bpy.ops.rayvolume.remove()
    for m in (opaque, glass):
        assert not wrap_materials.is_wrapped(m)
        assert not any(n.get(names.TAG) is not None for n in m.node_tree.nodes)



def test_the_panel_names_the_users_settings_that_cost(addon_on, tmp_path):
    """The world's sun shadow (a second shadow update per sample with the blended hull) and a
    translucent surface's Transparent Shadows are the user's to change: the panel says so."""
    from addon.blender.ui import panel
    opaque, glass, ground = _scene(tmp_path)
    scene = bpy.context.scene
    scene.world = bpy.data.worlds.new("World")
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    ss = state.of_scene(scene)
    ss.compositing = (True, "")                                # a render without the hull: no second update
    assert not any("sun shadow" in n for n in panel.render_cost_notes(scene))
    ss.compositing = (False, "the film is transparent (the world is not drawn)")
    notes = panel.render_cost_notes(scene)
    assert any("sun shadow" in n for n in notes)
    assert [n for n in notes if "Transparent Shadows" in n] == [n for n in notes if "'Glass'" in n]
    assert len([n for n in notes if "'Glass'" in n]) == 1      # not the opaque ones
    scene.world.use_sun_shadow = False
    glass.use_transparent_shadow = False
    assert panel.render_cost_notes(scene) == []
    glass.use_transparent_shadow = True
    scene.eevee.use_shadows = False                            # no shadows at all: nothing to say
    assert panel.render_cost_notes(scene) == []
