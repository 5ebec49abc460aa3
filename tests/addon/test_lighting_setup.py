"""The light builds' cache and skipping, and the volume shadow's set-up, remove and bake (no renders;
the lighting maths: tests/logic/test_lighting_logic.py)."""
import bpy
import numpy as np

import scenes as S
from addon.blender import state
from test_lighting import cloud_material, light


def _lit_scene(tmp_path, material=None):
    path = S.write_vdb(tmp_path / "c.vdb", {"density": S.ball(16, radius=0.45, soft=0.3)}, voxel_size=0.1)
    S.volume_object(path, material=material or cloud_material(density=2.0))
    sun = light("SUN", "Sun", (5.0, 0.8, 1.5), target=(0.8, 0.8, 0.8), energy=3.0)
    cam = S.camera((0.8, -4.0, 1.2), (0.8, 0.8, 0.8))
    S.render_settings(bpy.context.scene, "BLENDER_EEVEE")
    return sun, cam


def test_light_builds_are_cached_and_skipped(addon_on, tmp_path):
    scene = bpy.context.scene
    sun, cam = _lit_scene(tmp_path)
    spot = light("SPOT", "AwaySpot", (0.8, 0.8, 4.0), target=(0.8, 0.8, 9.0), energy=500.0)
    n0 = state.of_scene(bpy.context.scene).light_build_count
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    assert state.of_scene(bpy.context.scene).light_build_count == n0 + 1                    # the sun; the spot faces away
    stats = {r["light"]: r["status"] for r in state.of_volume(bpy.context.scene, bpy.data.objects["Fog"]).light_stats}
    assert stats == {"Sun": "built", "AwaySpot": "skipped: negligible"}
    n_eye, n_light = state.of_scene(bpy.context.scene).build_count, state.of_scene(bpy.context.scene).light_build_count
    for x in (0.0, 1.5):                    # a camera fly-by: eye passes only
        cam.location.x = x
        bpy.context.view_layer.update()
    assert state.of_scene(bpy.context.scene).build_count == n_eye + 2
    assert state.of_scene(bpy.context.scene).light_build_count == n_light
    sun.rotation_euler.z += 0.3            # the sun moves: one light build
    bpy.context.view_layer.update()
    assert state.of_scene(bpy.context.scene).light_build_count == n_light + 1
    sun.data.rayvolume.use_scattering = False       # switched off: rebuilt without it, no build
    bpy.context.view_layer.update()
    assert state.of_scene(bpy.context.scene).light_build_count == n_light + 1
    assert state.of_volume(bpy.context.scene, bpy.data.objects["Fog"]).light_stats == [{"light": "AwaySpot", "status": "skipped: negligible",
                                                "time": 0.0}]
    del spot


def test_unlit_materials_build_no_light(addon_on, tmp_path):
    _lit_scene(tmp_path, material=S.fog_material())        # absorption + emission: nothing scatters
    n0 = state.of_scene(bpy.context.scene).light_build_count
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    assert state.of_scene(bpy.context.scene).light_build_count == n0
    assert state.of_volume(bpy.context.scene, bpy.data.objects["Fog"]).light_stats[0]["status"] == "skipped: no scattering"
    n_eye = state.of_scene(bpy.context.scene).build_count
    bpy.data.objects["Sun"].location.x += 1.0       # a light move cannot change a non-scattering volume
    bpy.context.view_layer.update()
    assert state.of_scene(bpy.context.scene).build_count == n_eye
    bpy.ops.rayvolume.remove()
    bpy.data.objects["Fog"].rayvolume.use_lighting = False   # per-volume switch
    bpy.data.objects["Fog"].data.materials[0] = cloud_material("C2")
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    assert state.of_scene(bpy.context.scene).light_build_count == n0


def test_volume_shadow_setup_and_exact_remove(addon_on, tmp_path):
    """A sun over a cloud: the ground below (outside the volume's box) is wrapped for the shadow,
    the shadow atlas holds T_sun; remove() restores every datablock and material exactly."""
    from test_lighting import diffuse_material
    from test_setup_remove import scene_snapshot
    scene = bpy.context.scene
    _lit_scene(tmp_path)
    ground = S.mesh_object("plane", "Ground", diffuse_material("Ground", (0.8, 0.8, 0.8)),
                           location=(0.8, 0.8, -2.0), scale=(6.0, 6.0, 1.0))
    far = S.mesh_object("cube", "FarAway", diffuse_material("Far", (0.8, 0.2, 0.2)), location=(40.0, 0.0, 0.0))
    before = scene_snapshot()
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    assert "rayvolume_wrap" in ground.material_slots[0].material
    assert "rayvolume_wrap" not in far.material_slots[0].material
    img = bpy.data.images["RV_shadow_Fog"]
    px = np.empty(img.size[0] * img.size[1] * 4, np.float32)
    img.pixels.foreach_get(px)
    t = px[3::4]
    assert t.min() < 0.5 and t.max() <= 1.0 + 1e-6          # the cloud's own transmittance from the sun
    group = bpy.data.node_groups["RV_shadow_factor_Fog"]
    assert group.nodes["RV_shadow_on"].outputs[0].default_value == 1.0
    assert bpy.data.objects["RV_hull_Fog"].visible_shadow is False
    bpy.ops.rayvolume.remove()
    assert scene_snapshot() == before
    del scene


def test_bake_writes_the_shadow_atlas_too(addon_on, tmp_path):
    from test_lighting import diffuse_material
    _lit_scene(tmp_path)
    S.mesh_object("plane", "Ground", diffuse_material("Ground", (0.8, 0.8, 0.8)),
                  location=(0.8, 0.8, -2.0), scale=(6.0, 6.0, 1.0))
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    folder = tmp_path / "bake"
    assert bpy.ops.rayvolume.bake(frame_start=1, frame_end=2, directory=str(folder)) == {"FINISHED"}
    assert (folder / "RV_shadow_Fog_0001.exr").exists() and (folder / "RV_shadow_Fog_0002.exr").exists()
    img = bpy.data.images["RV_shadow_Fog"]
    assert img.source == "SEQUENCE"
    baked = S.read_exr(str(folder / "RV_shadow_Fog_0001.exr"))
    assert baked.min() < 0.5            # the cloud's shadow is in the baked transmittance
