"""Setup / remove: idempotent node trees, stale rebuild in place, exact restore, no leaks."""
import time

import bpy

import scenes as S
from addon.blender import handlers, names, scene_setup
from addon.blender import state

COLLECTIONS = ("objects", "meshes", "materials", "node_groups", "images", "collections", "actions",
               "volumes", "cameras", "textures", "worlds")


def datablocks():
    return {c: sorted(d.name for d in getattr(bpy.data, c)) for c in COLLECTIONS}


def _value(s):
    v = getattr(s, "default_value", None)
    try:
        return tuple(round(x, 6) for x in v)
    except TypeError:
        return v if not isinstance(v, float) else round(v, 6)


def tree_snapshot(tree):
    if tree is None:
        return None
    nodes = sorted((n.name, n.bl_idname, getattr(n, "target", None), n.mute,
                    getattr(n, "is_active_output", None), tuple(n.location),
                    tuple((s.identifier, _value(s)) for s in n.inputs)) for n in tree.nodes)
    links = sorted((l.from_node.name, l.from_socket.identifier, l.to_node.name, l.to_socket.identifier)
                   for l in tree.links)
    return nodes, links


def scene_snapshot():
    mats = {m.name: (tree_snapshot(m.node_tree), sorted(m.keys()), m.surface_render_method)
            for m in bpy.data.materials}
    objs = {o.name: (o.hide_render, o.hide_viewport, o.parent.name if o.parent else None,
                     [s.material.name if s.material else None for s in o.material_slots])
            for o in bpy.data.objects}
    return datablocks(), mats, objs


def fog_scene(tmp_path, with_mesh=True):
    path = S.write_vdb(tmp_path / "fog.vdb", {"density": S.ball(12)}, voxel_size=0.1)
    fog = S.volume_object(path, material=S.fog_material())
    if with_mesh:
        S.mesh_object("plane", "Inside", S.emissive_material("Red", (0.8, 0.1, 0.1)), location=(0.6, 0.6, 0.6))
        S.mesh_object("cube", "Far", S.emissive_material("Blue", (0.1, 0.1, 0.8)), location=(20, 0, 0))
    cam = S.camera((3, -3, 2), (0.6, 0.6, 0.6))
    return fog, cam


def test_register_unregister_leaves_no_trace(empty_blend):
    import addon
    from conftest import handler_snapshot
    before = handler_snapshot()
    addon.register()
    assert hasattr(bpy.types.Scene, "rayvolume") and hasattr(bpy.ops.rayvolume, "setup")
    assert handler_snapshot() != before
    addon.unregister()
    assert not hasattr(bpy.types.Scene, "rayvolume")
    assert not hasattr(bpy.types.Object, "rayvolume")
    assert handler_snapshot() == before
    for cls in ("RAYVOLUME_OT_setup", "RAYVOLUME_PT_main", "RV_PG_scene_settings"):
        assert not hasattr(bpy.types, cls)


def test_setup_twice_changes_nothing_more(addon_on, tmp_path):
    fog_scene(tmp_path)
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    first = scene_snapshot()
    ours = {c: [n for n in v if n.startswith(names.PREFIX)] for c, v in first[0].items()}
    assert ours["objects"] == ["RV_hull_Fog"] and ours["images"] == ["RV_atlas_Fog"]
    assert ours["node_groups"] == ["RV_composite_Fog", "RV_sampler_Fog", "RV_world_composite_Fog"]
    assert ours["worlds"] == ["RV_world"]       # the scene had none (Eevee draws that black too)
    assert bpy.data.materials["Red"].get(names.WRAP_KEY)           # intersects the fog
    assert not bpy.data.materials["Blue"].get(names.WRAP_KEY)      # far away: left alone
    assert bpy.data.materials["FogMat"].get(names.WRAP_KEY)        # hidden from Eevee
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    assert scene_snapshot() == first


def test_atlas_image_settings(addon_on, tmp_path):
    fog_scene(tmp_path, with_mesh=False)
    bpy.ops.rayvolume.setup()
    img = bpy.data.images["RV_atlas_Fog"]
    assert img.is_float and not img.use_half_precision
    assert img.colorspace_settings.name == "Non-Color" and img.alpha_mode == "CHANNEL_PACKED"
    texs = [n for n in bpy.data.node_groups["RV_sampler_Fog"].nodes if n.bl_idname == "ShaderNodeTexImage"]
    assert len(texs) == 8 and all(n.interpolation == "Closest" for n in texs)
    hull = bpy.data.materials["RV_hull_Fog"]
    assert hull.surface_render_method == "BLENDED"


def test_remove_restores_exactly(addon_on, tmp_path):
    fog_scene(tmp_path)
    before = scene_snapshot()
    bpy.ops.rayvolume.setup()
    assert scene_snapshot() != before
    assert bpy.ops.rayvolume.remove() == {"FINISHED"}
    assert scene_snapshot() == before
    assert not bpy.context.scene.rayvolume.is_setup


def test_stale_group_rebuilt_in_place(addon_on, tmp_path):
    fog_scene(tmp_path)
    bpy.ops.rayvolume.setup()
    grp = bpy.data.node_groups["RV_sampler_Fog"]
    ptr = grp.as_pointer()
    grp[names.TAG] = names.NODE_VERSION - 1          # an older add-on version built it
    grp.nodes.remove(grp.nodes["RV_nx"])              # ... with another shape
    bpy.ops.rayvolume.setup()
    grp = bpy.data.node_groups["RV_sampler_Fog"]
    assert grp.as_pointer() == ptr and grp[names.TAG] == names.NODE_VERSION
    assert "RV_nx" in grp.nodes
    assert len([g for g in bpy.data.node_groups if g.name.startswith("RV_sampler")]) == 1


def test_unchanged_frame_is_skipped_and_cheap(addon_on, tmp_path):
    fog, cam = fog_scene(tmp_path)
    bpy.ops.rayvolume.setup()
    scene = bpy.context.scene
    dg = bpy.context.evaluated_depsgraph_get()
    t0 = time.perf_counter()
    n = handlers.update_scene(scene, dg)
    dt = time.perf_counter() - t0
    assert n == 0
    assert dt < 0.005, f"unchanged frame took {dt * 1e3:.2f} ms"
    # Each change triggers exactly one rebuild (through the depsgraph handler, as in the viewport,
    # or through an explicit update); a repeated update afterwards rebuilds nothing.
    def changed(edit):
        before = state.of_scene(bpy.context.scene).build_count
        edit()
        bpy.context.view_layer.update()
        handlers.update_scene(scene, bpy.context.evaluated_depsgraph_get())
        return state.of_scene(bpy.context.scene).build_count - before

    assert changed(lambda: setattr(cam.location, "x", cam.location.x + 0.5)) == 1
    assert changed(lambda: setattr(fog.data.materials[0].node_tree.nodes["Math"].inputs[1],
                                   "default_value", 3.0)) == 1
    assert changed(lambda: setattr(scene.rayvolume, "interpolation", "LINEAR")) == 1
    assert changed(lambda: setattr(scene.rayvolume, "subgrid", 3)) == 1
    assert changed(lambda: None) == 0


def test_frame_change_handler_follows_camera(addon_on, tmp_path):
    fog, cam = fog_scene(tmp_path, with_mesh=False)
    cam.keyframe_insert("location", frame=1)
    cam.location = (1.0, -1.0, 1.0)
    cam.keyframe_insert("location", frame=2)
    bpy.context.scene.frame_set(1)
    bpy.ops.rayvolume.setup()
    img = bpy.data.images["RV_atlas_Fog"]
    a = list(img.pixels[:])
    bpy.context.scene.frame_set(2)
    b = list(img.pixels[:])
    assert a != b


def test_errors_name_the_object_and_keep_the_rest(addon_on, tmp_path):
    fog_scene(tmp_path, with_mesh=False)
    bare = S.volume_object(str(tmp_path / "fog.vdb"), name="NoMaterial")
    missing = S.volume_object(str(tmp_path / "nope.vdb"), name="Missing", material=S.fog_material("M2"))
    wrong = S.volume_object(str(tmp_path / "fog.vdb"), name="WrongGrid",
                            material=S.fog_material("M3", attribute="smoke"))
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    hulls = sorted(o.name for o in bpy.data.objects if o.name.startswith("RV_hull"))
    assert hulls == ["RV_hull_Fog"]
    errs = scene_setup.setup(bpy.context.scene, bpy.context.evaluated_depsgraph_get())
    text = " ".join(m for _, m in errs)
    for name in ("NoMaterial", "Missing", "WrongGrid"):
        assert name in text
    assert "smoke" in text and "material" in text


def test_no_camera_is_reported(addon_on, tmp_path):
    fog_scene(tmp_path, with_mesh=False)
    bpy.context.scene.camera = None
    errs = scene_setup.setup(bpy.context.scene, bpy.context.evaluated_depsgraph_get())
    assert errs[0][0] == "ERROR" and "camera" in errs[0][1]
    assert not any(o.name.startswith("RV_") for o in bpy.data.objects)
