"""Quality = Auto in the add-on: the default; per volume and frame a choice from the medium and the
view (addon/logic/quality.py), recorded and shown; Draft / Final / Custom fixed; setting a method
by hand means Custom; the choice is part of the inputs, so changing Target Error rebuilds."""
import bpy
import numpy as np

import scenes as S
from addon.blender import handlers, state


def _fog(tmp_path, grid, voxel_size=0.1, name="Fog"):
    path = S.write_vdb(tmp_path / f"{name}.vdb", {"density": grid}, voxel_size=voxel_size)
    return S.volume_object(path, name=name, material=S.fog_material())


def _layer(n=24):
    g = np.zeros((n, n, n), np.float32)
    g[:, :, n // 2 - 1:n // 2 + 1] = 30.0          # two voxels, optical depth 3 each at 10 cm
    return g


def _choice(scene, obj):
    return state.of_volume(scene, obj).choice


def test_auto_is_the_default_and_records_why(addon_on, tmp_path):
    scene = bpy.context.scene
    assert scene.rayvolume.quality == "AUTO"
    fog = _fog(tmp_path, S.ball(24))
    S.camera((1.2, -6, 1.2), (1.2, 1.2, 1.2))
    S.render_settings(scene, "BLENDER_EEVEE", 160, 90)
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    ch = _choice(scene, fog)
    assert ch is not None and ch.reason and ch.interpolation in ("linear", "cubic")


def test_a_thin_dense_layer_gets_the_sub_grid_and_a_distant_volume_a_coarser_grid(addon_on, tmp_path):
    scene = bpy.context.scene
    layer = _fog(tmp_path, _layer(), name="Layer")
    cam = S.camera((1.2, -8, 3.5), (1.2, 1.2, 1.2))
    S.render_settings(scene, "BLENDER_EEVEE", 160, 90)
    bpy.ops.rayvolume.setup()
    ch = _choice(scene, layer)
    assert (ch.interpolation, ch.subgrid) == ("cubic", 3), ch.reason
    # Far away the volume covers a few pixels: built coarser, never below one voxel per half pixel.
    cam.location = (1.2, -900.0, 1.2)
    bpy.context.view_layer.update()
    handlers.update_scene(scene, bpy.context.evaluated_depsgraph_get())
    far = _choice(scene, layer)
    assert far.resolution_scale < 1.0, far.reason
    assert state.of_volume(scene, layer).shape[0] < 24


def test_fixed_qualities_and_setting_a_method_by_hand(addon_on, tmp_path):
    scene = bpy.context.scene
    fog = _fog(tmp_path, S.ball(24))
    S.camera((1.2, -6, 1.2), (1.2, 1.2, 1.2))
    S.render_settings(scene, "BLENDER_EEVEE", 160, 90)
    bpy.ops.rayvolume.setup()
    ss = state.of_scene(scene)

    def rebuilt(edit):
        before = ss.build_count
        edit()
        bpy.context.view_layer.update()
        handlers.update_scene(scene, bpy.context.evaluated_depsgraph_get())
        return ss.build_count - before

    assert rebuilt(lambda: setattr(scene.rayvolume, "quality", "DRAFT")) == 1
    assert (_choice(scene, fog).interpolation, _choice(scene, fog).subgrid) == ("linear", 1)
    assert rebuilt(lambda: setattr(scene.rayvolume, "quality", "FINAL")) == 1
    assert (_choice(scene, fog).interpolation, _choice(scene, fog).subgrid) == ("cubic", 3)
    scene.rayvolume.quality = "AUTO"
    assert rebuilt(lambda: setattr(scene.rayvolume, "target_error", 0.2)) == 1
    assert rebuilt(lambda: setattr(scene.rayvolume, "target_error", 0.2)) == 0
    # A script (or the greyed fields) setting a method: Custom, and that method is built.
    assert rebuilt(lambda: setattr(scene.rayvolume, "interpolation", "LINEAR")) == 1
    assert scene.rayvolume.quality == "CUSTOM"
    assert _choice(scene, fog).interpolation == "linear"
    # A volume's own override wins over the scene's quality.
    fog.rayvolume.use_override = True
    fog.rayvolume.subgrid = 3
    scene.rayvolume.quality = "DRAFT"
    handlers.update_scene(scene, bpy.context.evaluated_depsgraph_get())
    assert _choice(scene, fog).subgrid == 3
