"""Per-frame inputs: VDB frame sequences, cameras switched by markers, moving volumes."""
import bpy
import numpy as np
from mathutils import Vector

import scenes as S
from addon.blender.build import grids_read
from addon.blender import state


def _pixels():
    img = bpy.data.images["RV_atlas_Fog"]
    return np.array(img.pixels[:])


def test_vdb_frame_sequence_is_read_per_frame(addon_on, tmp_path):
    for f, r in ((1, 0.3), (2, 0.45)):
        S.write_vdb(tmp_path / f"fog_{f:04d}.vdb", {"density": S.ball(12, radius=r)}, voxel_size=0.1)
    fog = S.volume_object(str(tmp_path / "fog_0001.vdb"), material=S.fog_material())
    fog.data.is_sequence = True
    fog.data.frame_start = 1
    fog.data.frame_duration = 2
    S.camera((3, -3, 2), (0.6, 0.6, 0.6))
    scene = bpy.context.scene
    scene.frame_set(1)
    bpy.ops.rayvolume.setup()
    a = _pixels()
    n = state.of_scene(bpy.context.scene).build_count
    scene.frame_set(2)
    assert state.of_scene(bpy.context.scene).build_count == n + 1
    assert fog.evaluated_get(bpy.context.evaluated_depsgraph_get()).data.grids.frame_filepath.endswith("fog_0002.vdb")
    assert not np.array_equal(a, _pixels())
    scene.frame_set(2)   # same frame again: nothing changed, nothing rebuilt
    assert state.of_scene(bpy.context.scene).build_count == n + 1


def test_active_camera_switched_by_markers(addon_on, tmp_path):
    path = S.write_vdb(tmp_path / "fog.vdb", {"density": S.ball(12)}, voxel_size=0.1)
    S.volume_object(path, material=S.fog_material())
    cam_a = S.camera((3, -3, 2), (0.6, 0.6, 0.6), name="A")
    cam_b = S.camera((-3, 2, 1), (0.6, 0.6, 0.6), name="B")
    scene = bpy.context.scene
    for f, cam in ((1, cam_a), (2, cam_b)):
        m = scene.timeline_markers.new(f"m{f}", frame=f)
        m.camera = cam
    scene.frame_set(1)
    assert scene.camera == cam_a
    bpy.ops.rayvolume.setup()
    a = _pixels()
    scene.frame_set(2)
    assert scene.camera == cam_b
    assert not np.array_equal(a, _pixels())


def test_moving_volume_keeps_hull_attached(addon_on, tmp_path):
    path = S.write_vdb(tmp_path / "fog.vdb", {"density": S.ball(12)}, voxel_size=0.1)
    fog = S.volume_object(path, material=S.fog_material())
    S.camera((3, -3, 2), (0.6, 0.6, 0.6))
    fog.keyframe_insert("location", frame=1)
    fog.location = (0.5, 0, 0)
    fog.keyframe_insert("location", frame=2)
    scene = bpy.context.scene
    scene.frame_set(1)
    bpy.ops.rayvolume.setup()
    a = _pixels()
    scene.frame_set(2)
    hull = bpy.data.objects["RV_hull_Fog"]
    assert hull.parent == fog
    # It moves with the volume; its origin sits at the centre of the box through the outer voxel
    # centres (0 .. 1.1), as Eevee sorts blended objects by their origins (issue 6).
    # (Blender 4.x renders voxel centres half a voxel further along each axis: grids_read follows it)
    half = grids_read.RENDER_INDEX_OFFSET * 0.1
    centre = fog.matrix_world @ Vector((0.55 + half, 0.55 + half, 0.55 + half))
    assert (hull.matrix_world.translation - centre).length < 1e-6
    assert not np.array_equal(a, _pixels())
