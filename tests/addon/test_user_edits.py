"""Users edit their materials after Set Up: renamed outputs, relinked surfaces. Remove must still
restore exactly, and Eevee must show what the user wired, not what was there at Set Up."""
import bpy

from addon.blender import handlers
from addon.blender.shading import wrap_materials
from test_setup_remove import fog_scene, scene_snapshot


def _rename_outputs(names_by_material):
    for mat_name, new in names_by_material.items():
        tree = bpy.data.materials[mat_name].node_tree
        out = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial" and not n.name.startswith("RV_"))
        out.name = new


def test_remove_restores_materials_whose_output_was_renamed(addon_on, tmp_path):
    fog_scene(tmp_path)
    bpy.ops.rayvolume.setup()
    assert wrap_materials.is_wrapped(bpy.data.materials["Red"])
    assert wrap_materials.is_wrapped(bpy.data.materials["FogMat"])
    renames = {"Red": "My Output", "FogMat": "Fog Out"}
    _rename_outputs(renames)
    assert bpy.ops.rayvolume.remove() == {"FINISHED"}
    after = scene_snapshot()[1]
    # The materials of a scene that was never set up, with the same renames.
    for m in list(bpy.data.materials):
        bpy.data.materials.remove(m)
    fog_scene(tmp_path)
    _rename_outputs(renames)
    assert after == scene_snapshot()[1]
    for name in renames:
        out = bpy.data.materials[name].node_tree.nodes[renames[name]]
        assert out.target == "ALL" and out.is_active_output


def _composite_shader_source(material):
    grp = wrap_materials.composite_nodes(material)[0]
    links = grp.inputs["Shader"].links
    return links[0].from_node.name if links else None


def _relink_to_new_emission(material):
    tree = material.node_tree
    em = tree.nodes.new("ShaderNodeEmission")
    em.name = "Green"
    em.inputs["Color"].default_value = (0.1, 0.8, 0.1, 1)
    user_out = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial" and not n.name.startswith("RV_"))
    tree.links.new(em.outputs[0], user_out.inputs["Surface"])


def test_relinked_surface_is_picked_up_by_the_handler(addon_on, tmp_path):
    fog_scene(tmp_path)
    bpy.ops.rayvolume.setup()
    red = bpy.data.materials["Red"]
    assert _composite_shader_source(red) == "Emission"
    _relink_to_new_emission(red)
    bpy.context.view_layer.update()        # the depsgraph handler sees the material change
    handlers.on_depsgraph_update(bpy.context.scene, bpy.context.evaluated_depsgraph_get())
    assert _composite_shader_source(red) == "Green"


def test_set_up_again_rewires_a_relinked_surface(addon_on, tmp_path):
    fog_scene(tmp_path)
    bpy.ops.rayvolume.setup()
    red = bpy.data.materials["Red"]
    _relink_to_new_emission(red)
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    assert _composite_shader_source(red) == "Green"
    # ... and Remove still gives the user's (edited) material back, with no node of ours.
    bpy.ops.rayvolume.remove()
    tree = red.node_tree
    assert not [n for n in tree.nodes if n.name.startswith("RV_")]
    out = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputMaterial")
    assert out.target == "ALL" and out.inputs["Surface"].links[0].from_node.name == "Green"


def _eevee_volume_output(material):
    from addon.blender.shading.material_read import active_output
    out = active_output(material.node_tree, "EEVEE")
    return out if out is not None and not out.mute and out.inputs["Volume"].links else None


def test_saved_file_shows_fog_in_eevee_without_the_addon(addon_on, tmp_path):
    import addon
    fog_scene(tmp_path)
    bpy.ops.rayvolume.setup()
    fog_mat = bpy.data.materials["FogMat"]
    assert _eevee_volume_output(fog_mat) is None          # live: our hull draws the fog, not Eevee
    path = str(tmp_path / "set_up.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    assert _eevee_volume_output(bpy.data.materials["FogMat"]) is None   # still hidden after saving
    addon.unregister()
    try:
        bpy.ops.wm.open_mainfile(filepath=path)
        # Without the add-on Eevee renders the volume itself (its own volumetrics), not nothing.
        out = _eevee_volume_output(bpy.data.materials["FogMat"])
        assert out is not None and out.target == "ALL"
        # ... and ours draws nothing over it: the blank atlas reads C = 0, t = 1 (transparent hull,
        # wrapped surfaces as their own shading).
        blank = bpy.data.images["RV_atlas_Fog"]
        px = [round(blank.pixels[i], 6) for i in range(4)]
        assert px == [0.0, 0.0, 0.0, 1.0], px
    finally:
        addon.register()
    # Opened again with the add-on: hidden from Eevee once more, and the atlas is built at once.
    bpy.ops.wm.open_mainfile(filepath=path)
    assert _eevee_volume_output(bpy.data.materials["FogMat"]) is None
    atlas = bpy.data.images["RV_atlas_Fog"]
    assert atlas.has_data and atlas.size[0] > 1
    import numpy as np
    px = np.empty(atlas.size[0] * atlas.size[1] * 4, np.float32)
    atlas.pixels.foreach_get(px)
    assert px[3::4].min() < 0.9, "the atlas after loading holds no fog"
    # Remove restores the user's material exactly as before Set Up.
    bpy.ops.rayvolume.remove()
    out = bpy.data.materials["FogMat"].node_tree.nodes["Material Output"]
    assert out.target == "ALL" and not out.mute and names_clean(bpy.data.materials["FogMat"])


def names_clean(material):
    from addon.blender import names
    return names.WRAP_KEY not in material and not any(
        names.USER_OUTPUT_KEY in n for n in material.node_tree.nodes)
