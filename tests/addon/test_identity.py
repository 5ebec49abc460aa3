"""Volumes and scenes are known by an id stored on them (addon/blender/state.py), not by name:
renames, swapped names, deleted and duplicated volumes, two scenes in one file, a reopened file.
No renders: the checks read the datablocks, the atlases' pixels and the runtime state (the state
checks come after the behavioural ones, which also fail on the code before state.py)."""
import bpy
import numpy as np

import scenes as S
from addon.blender import names, scene_setup
from test_multi_volume import two_interpenetrating
from test_setup_remove import fog_scene


def _state():
    from addon.blender import state
    return state


def _errors(scene):
    if hasattr(scene_setup, "errors"):
        return scene_setup.errors(scene)
    return scene_setup.last_errors          # (the code before state.py)


def _hull_of(obj, scene=None):
    scene = scene or bpy.context.scene
    found = [h for h in scene_setup.hulls(scene) if h.parent == obj]
    assert len(found) == 1, [h.name for h in found]
    return found[0]


def _atlas_of_hull(hull):
    """The image the hull's material really samples (through its sampler group)."""
    sampler = hull.data.materials[0].node_tree.nodes["RV_sampler"].node_tree
    return next(n.image for n in sampler.nodes if n.bl_idname == "ShaderNodeTexImage")


def _pixels(img):
    px = np.empty(img.size[0] * img.size[1] * 4, np.float32)
    img.pixels.foreach_get(px)
    return px.reshape(-1, 4)


def _animate_camera(cam, second=(1.0, -1.0, 1.0)):
    cam.keyframe_insert("location", frame=1)
    cam.location = second
    cam.keyframe_insert("location", frame=2)
    bpy.context.scene.frame_set(1)


def test_renamed_volume_keeps_its_per_frame_updates(addon_on, tmp_path):
    fog, cam = fog_scene(tmp_path, with_mesh=False)
    _animate_camera(cam)
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    img = _atlas_of_hull(_hull_of(fog))
    a = _pixels(img).copy()
    fog.name = "Mist"
    scene = bpy.context.scene
    scene.frame_set(2)
    assert not np.array_equal(a, _pixels(img)), "the atlas froze after the rename"
    n = _state().of_scene(scene).build_count
    scene.frame_set(1)
    assert _state().of_scene(scene).build_count == n + 1
    assert np.array_equal(a, _pixels(img))
    assert _hull_of(fog)[names.SOURCE_KEY] == "Mist"


def test_swapped_names_each_hull_shows_its_own_volume(addon_on, tmp_path):
    path = S.write_vdb(tmp_path / "fog.vdb", {"density": S.ball(12)}, voxel_size=0.1)
    red = S.volume_object(path, name="Fog", material=S.fog_material("RedFog", emission=(0.9, 0.05, 0.05)))
    blue = S.volume_object(path, name="Smoke", material=S.fog_material("BlueFog", emission=(0.05, 0.05, 0.9)),
                           location=(4.0, 0.0, 0.0))
    cam = S.camera((2.6, -9.0, 1.5), (2.6, 0.6, 0.6))
    _animate_camera(cam, second=(2.4, -9.0, 1.7))
    bpy.context.scene.rayvolume.overlap_method = "SEPARATE"
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    red.name, blue.name = "tmp", "Fog"
    red.name = "Smoke"
    bpy.context.scene.frame_set(2)
    for obj, reddish in ((red, True), (blue, False)):
        hull = _hull_of(obj)
        px = _pixels(_atlas_of_hull(hull))
        r, b = float(px[:, 0].sum()), float(px[:, 2].sum())
        assert (r > 3 * b) if reddish else (b > 3 * r), (obj.name, hull.name, r, b)
        # the hull stands on its own volume's box (its vertices are relative to its parent)
        assert hull.parent == obj


def test_renamed_guest_keeps_its_slices_following_the_camera(addon_on, tmp_path):
    scene = bpy.context.scene
    two_interpenetrating(tmp_path)
    cam = scene.camera
    _animate_camera(cam, second=(5.5, -4.0, 4.2))
    scene.rayvolume.overlap_method = "SLICES"
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    sl = next(o for o in scene.objects if names.tagged(o) and "rayvolume_guest" in o)
    co1 = np.empty(len(sl.data.vertices) * 3, np.float32)
    sl.data.vertices.foreach_get("co", co1)
    bpy.data.objects["CloudB"].name = "Puff"
    scene.frame_set(2)
    co2 = np.empty_like(co1)
    sl.data.vertices.foreach_get("co", co2)
    assert not np.allclose(co1, co2), "the renamed guest's slices stopped following the camera"
    st = _state().of_volume(scene, bpy.data.objects["Puff"]).slice_stats
    assert st is not None and st["slices"] > 0


def test_deleted_volume_is_removed_at_the_next_frame_and_set_up_says_so(addon_on, tmp_path):
    from test_setup_remove import datablocks, scene_snapshot
    scene = bpy.context.scene
    fog, cam = fog_scene(tmp_path)
    before = scene_snapshot()
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    assert names.WRAP_KEY in bpy.data.materials["Red"]
    bpy.data.objects.remove(fog)
    scene.frame_set(2)
    ours = {c: [n for n in v if n.startswith(names.PREFIX)] for c, v in datablocks().items()}
    assert ours["objects"] == [] and ours["images"] == [] and ours["node_groups"] == [], ours
    red = bpy.data.materials["Red"]
    assert names.WRAP_KEY not in red
    assert not any(n.name.startswith(names.PREFIX) for n in red.node_tree.nodes)
    assert names.WRAP_KEY not in bpy.data.materials["FogMat"]       # shown by Eevee again
    assert any("Fog" in e and "removed" in e for e in _errors(scene))
    # Set Up with no volume left does not claim success.
    assert bpy.ops.rayvolume.setup() == {"CANCELLED"}
    assert not scene.rayvolume.is_setup
    # The user's materials are as before Set Up.
    after = scene_snapshot()
    assert after[1]["Red"] == before[1]["Red"] and after[1]["FogMat"] == before[1]["FogMat"]
    del cam


def test_deleted_volume_parts_are_removed_by_set_up_with_a_report(addon_on, tmp_path):
    fog, cam = fog_scene(tmp_path)
    path = S.write_vdb(tmp_path / "b.vdb", {"density": S.ball(12)}, voxel_size=0.1)
    other = S.volume_object(path, name="Other", material=S.fog_material("M2"), location=(0, 5, 0))
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    bpy.data.objects.remove(fog)
    reports = scene_setup.setup(bpy.context.scene, bpy.context.evaluated_depsgraph_get())
    assert any("'Fog'" in m and "removed" in m for _, m in reports), reports
    assert [h.parent for h in scene_setup.hulls(bpy.context.scene)] == [other]
    assert "RV_atlas_Fog" not in bpy.data.images


def test_two_scenes_are_independent(addon_on, tmp_path):
    from test_setup_remove import scene_snapshot
    a = bpy.context.scene
    fog_scene(tmp_path)
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    snap_a = scene_snapshot()
    b = bpy.data.scenes.new("B")
    bpy.context.window.scene = b
    path = S.write_vdb(tmp_path / "b.vdb", {"density": S.ball(12)}, voxel_size=0.1)
    fog_b = S.volume_object(path, name="FogB", material=S.fog_material("MatB"))
    S.mesh_object("plane", "InsideB", S.emissive_material("Green", (0.1, 0.8, 0.1)), location=(0.6, 0.6, 0.6))
    S.camera((3, -3, 2), (0.6, 0.6, 0.6), name="CamB")
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    hull_b = _hull_of(fog_b, b)
    assert hull_b.name not in a.objects, "scene B's hull is in scene A"
    assert [h.parent.name for h in scene_setup.hulls(a)] == ["Fog"]
    coll_a = [c for c in a.collection.children if names.tagged(c)]
    coll_b = [c for c in b.collection.children if names.tagged(c)]
    assert len(coll_a) == len(coll_b) == 1 and coll_a[0] != coll_b[0]
    b_parts = sorted(d.name for attr in ("objects", "images", "node_groups", "materials")
                     for d in getattr(bpy.data, attr) if names.tagged(d) and "FogB" in d.name)
    assert b_parts
    # Remove in A: only A's datablocks and materials; B stays set up.
    bpy.context.window.scene = a
    assert bpy.ops.rayvolume.remove() == {"FINISHED"}
    assert not a.rayvolume.is_setup and b.rayvolume.is_setup
    assert sorted(d.name for attr in ("objects", "images", "node_groups", "materials")
                  for d in getattr(bpy.data, attr) if names.tagged(d) and "FogB" in d.name) == b_parts
    assert not any(d.name.endswith("_Fog") for attr in ("objects", "images", "node_groups")
                   for d in getattr(bpy.data, attr))
    assert names.WRAP_KEY in bpy.data.materials["Green"] and names.WRAP_KEY in bpy.data.materials["MatB"]
    assert names.WRAP_KEY not in bpy.data.materials["Red"] and names.WRAP_KEY not in bpy.data.materials["FogMat"]
    # B still updates per frame.
    bpy.context.window.scene = b
    img = _atlas_of_hull(hull_b)
    px = _pixels(img).copy()
    b.camera.location.x += 0.5
    b.frame_set(2)
    assert not np.array_equal(px, _pixels(img))
    bpy.ops.rayvolume.remove()
    bpy.context.window.scene = a
    assert not any(names.tagged(d) for attr in ("objects", "images", "node_groups", "materials", "collections")
                   for d in getattr(bpy.data, attr))
    del snap_a


def test_duplicated_volume_gets_its_own_state_and_hull(addon_on, tmp_path):
    fog, cam = fog_scene(tmp_path, with_mesh=False)
    scene = bpy.context.scene
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    copy = fog.copy()                               # what Shift+D does: the custom properties too
    scene.collection.objects.link(copy)
    copy.location = (0.0, 3.0, 0.0)
    scene.frame_set(2)
    assert any(copy.name in e and "copy" in e for e in _errors(scene)), _errors(scene)
    assert _hull_of(fog).parent == fog
    reports = scene_setup.setup(scene, bpy.context.evaluated_depsgraph_get())
    hc, hf = _hull_of(copy), _hull_of(fog)
    assert hc != hf and _atlas_of_hull(hc) != _atlas_of_hull(hf)
    state = _state()
    assert state.identity(copy) != state.identity(fog)
    assert state.of_volume(scene, copy) is not state.of_volume(scene, fog)
    del reports


def test_duplicate_found_at_set_up_is_reported(addon_on, tmp_path):
    fog, cam = fog_scene(tmp_path, with_mesh=False)
    scene = bpy.context.scene
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    copy = fog.copy()
    scene.collection.objects.link(copy)
    copy.location = (0.0, 3.0, 0.0)
    reports = scene_setup.setup(scene, bpy.context.evaluated_depsgraph_get())
    assert any(copy.name in m and "copy" in m for _, m in reports), reports
    assert _hull_of(copy) != _hull_of(fog)


def test_reopened_file_refreshes_the_atlas(addon_on, tmp_path):
    fog, cam = fog_scene(tmp_path, with_mesh=False)
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    built = _pixels(bpy.data.images["RV_atlas_Fog"]).copy()
    assert built[:, :3].max() > 0.01
    path = str(tmp_path / "saved.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    # In Blender's UI no depsgraph update follows a file load until something changes, so the
    # atlas must be rebuilt by load_post: the depsgraph handler (which bpy does run after a load)
    # is kept out of the way here.
    from addon.blender import handlers
    lst = bpy.app.handlers.depsgraph_update_post
    lst.remove(handlers.on_depsgraph_update)
    try:
        bpy.ops.wm.open_mainfile(filepath=path)
    finally:
        lst.append(handlers.on_depsgraph_update)
    img = bpy.data.images["RV_atlas_Fog"]
    px = _pixels(img)
    assert px.shape == built.shape, "the atlas came back blank"
    np.testing.assert_allclose(px, built, atol=1e-6)


def test_set_up_replaces_the_datablocks_of_an_older_version(addon_on, tmp_path):
    """A file set up before the ids existed: its parts (tagged, no ids, one shared collection)
    are replaced at Set Up, not doubled."""
    fog, cam = fog_scene(tmp_path)
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    for attr in ("objects", "meshes", "materials", "node_groups", "images", "collections"):
        for db in getattr(bpy.data, attr):
            for k in (names.SCENE_KEY, names.VOLUME_KEY, names.KIND_KEY, names.ID_KEY):
                if k in db:
                    del db[k]
    for o in (fog, bpy.context.scene):
        if names.ID_KEY in o:
            del o[names.ID_KEY]
    _state().forget()
    reports = scene_setup.setup(bpy.context.scene, bpy.context.evaluated_depsgraph_get())
    assert any("older version" in m for _, m in reports), reports
    assert sorted(o.name for o in bpy.data.objects if names.tagged(o)) == ["RV_hull_Fog"]
    assert len([c for c in bpy.data.collections if names.tagged(c)]) == 1
    red = bpy.data.materials["Red"]
    assert len([n for n in red.node_tree.nodes if n.name.startswith(names.PREFIX + "composite")]) == 1
    assert bpy.ops.rayvolume.remove() == {"FINISHED"}
    assert names.WRAP_KEY not in red and not any(names.tagged(d) for d in bpy.data.objects)


def test_joint_group_follows_a_renamed_member_and_goes_on_without_a_deleted_one(addon_on, tmp_path):
    scene = bpy.context.scene
    two_interpenetrating(tmp_path)
    _animate_camera(scene.camera, second=(5.5, -4.0, 4.2))
    scene.rayvolume.overlap_method = "JOINT"
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    a_obj = bpy.data.objects["CloudA"]
    img = _atlas_of_hull(_hull_of(a_obj))
    px1 = _pixels(img).copy()
    bpy.data.objects["CloudB"].name = "Puff"
    scene.frame_set(2)
    px2 = _pixels(img).copy()
    assert not np.array_equal(px1, px2), "the joint group stopped updating after a member's rename"
    bpy.data.objects.remove(bpy.data.objects["Puff"])
    scene.frame_set(1)
    assert any("left the scene" in e for e in _errors(scene)), _errors(scene)
    assert names.MEMBERS_KEY not in _hull_of(a_obj)          # CloudA alone now
    px3 = _pixels(img)
    assert px3.shape != px1.shape or not np.array_equal(px1, px3)   # built without the deleted volume
