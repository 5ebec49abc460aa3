"""Scene reading: eye in index space from evaluated matrices; only the used grids are read."""

import bpy
import numpy as np
import pytest
from mathutils import Vector

import scenes as S
from addon.blender.build import grids_read
from addon.logic import camera_math, material_eval
from addon.blender.shading.material_read import describe


def _eye_world_check(obj, cam, vdb_path):
    dg = bpy.context.evaluated_depsgraph_get()
    data = grids_read.read(obj, dg, {"density"})
    a2w = camera_math.array_to_world(obj.evaluated_get(dg).matrix_world, data["matrix_object"], data["origin"])
    view = camera_math.view_in_index_space(a2w, cam.evaluated_get(dg).matrix_world, False)
    # Independent route: OpenVDB's own index -> object transform, then Blender's object matrix.
    # (Blender 4.x renders voxel (i, j, k) at index (i, j, k) + 1/2: the add-on follows it.)
    ijk = np.asarray(data["origin"], float) + view["eye"] + grids_read.RENDER_INDEX_OFFSET
    p_obj = Vector(S.index_to_world(vdb_path, "density", ijk))
    p_world = obj.matrix_world @ p_obj
    assert (p_world - cam.matrix_world.translation).length < 1e-4
    return view, data


@pytest.mark.parametrize("case", ["plain", "moved_rotated_scaled", "parented"])
def test_eye_in_index_space(addon_on, tmp_path, case):
    path = S.write_vdb(tmp_path / "v.vdb", {"density": S.ball(8)}, voxel_size=0.25, ijk=(3, -2, 5))
    obj = S.volume_object(path, material=S.fog_material())
    cam = S.camera((4.0, -3.0, 2.0), (0, 0, 0))
    if case == "moved_rotated_scaled":
        obj.location, obj.rotation_euler, obj.scale = (1.5, -2, 0.5), (0.3, -0.7, 1.1), (2.0, 0.5, 1.5)
        cam.location = (-3, 5, 4)
    elif case == "parented":
        e1 = bpy.data.objects.new("P1", None)
        e2 = bpy.data.objects.new("P2", None)
        for e in (e1, e2):
            bpy.context.scene.collection.objects.link(e)
        e1.location, e1.rotation_euler, e1.scale = (2, 1, -1), (0, 0.5, 0.2), (1.5, 1.5, 1.5)
        e2.location, e2.rotation_euler = (-1, 3, 2), (0.9, 0, 0)
        obj.parent, cam.parent = e1, e2
    bpy.context.view_layer.update()
    view, data = _eye_world_check(obj, cam, path)
    if case == "plain":
        # Hand computation: voxel size 0.25, array index 0 = grid index origin.
        expect = np.array([4.0, -3.0, 2.0]) / 0.25 - np.array(data["origin"]) - grids_read.RENDER_INDEX_OFFSET
        assert np.allclose(view["eye"], expect, atol=1e-5)


def test_animated_camera_uses_evaluated_matrix(addon_on, tmp_path):
    path = S.write_vdb(tmp_path / "v.vdb", {"density": S.ball(8)}, voxel_size=0.25)
    obj = S.volume_object(path, material=S.fog_material())
    cam = S.camera((4.0, 0, 0), (0, 0, 0))
    cam.keyframe_insert("location", frame=1)
    cam.location = (8.0, 0, 0)
    cam.keyframe_insert("location", frame=3)
    bpy.context.scene.frame_set(3)
    _eye_world_check(obj, cam, path)


def test_only_used_grids_are_read(addon_on, tmp_path):
    grids = {"density": S.ball(8), "temperature": S.ball(8) * 900, "flame": S.ball(8)}
    path = S.write_vdb(tmp_path / "v.vdb", grids, voxel_size=0.25)
    obj = S.volume_object(path, material=S.fog_material())
    desc, _ = describe(obj.data.materials[0])
    needed = material_eval.required_grids(desc)
    assert needed == {"density"}
    data = grids_read.read(obj, bpy.context.evaluated_depsgraph_get(), needed)
    assert set(data["grids"]) == {"density"}
    # The array covers the active box plus one voxel of background on each side.
    assert data["shape"] == tuple(int(x) + 2 for x in S.active_dim(path, "density"))
    # Every voxel written (the array is not zeroed first): the border is background, the sum is the grid's.
    d = data["grids"]["density"]
    inner = np.zeros(d.shape, bool)
    inner[1:-1, 1:-1, 1:-1] = True
    assert np.all(d[~inner] == 0) and np.isclose(d.sum(dtype=np.float64), grids["density"].sum(dtype=np.float64))


def test_procedural_volume_through_evaluated_grids(addon_on, tmp_path):
    """A Mesh to Volume modifier: no file, the grids come from Volume.grids.save()."""
    bpy.ops.mesh.primitive_cube_add(size=1.0)
    cube = bpy.context.object
    cube.hide_render = True
    vol = bpy.data.volumes.new("Proc")
    obj = bpy.data.objects.new("Proc", vol)
    bpy.context.scene.collection.objects.link(obj)
    mod = obj.modifiers.new("M2V", "MESH_TO_VOLUME")
    mod.object = cube
    mod.resolution_mode = "VOXEL_SIZE"
    mod.voxel_size = 0.1
    mod.density = 2.0
    dg = bpy.context.evaluated_depsgraph_get()
    data = grids_read.read(obj, dg, {"density"})
    d = data["grids"]["density"]
    assert d.max() == pytest.approx(2.0)
    assert 10 <= data["shape"][0] <= 14


def test_material_read_from_bpy_tree(addon_on):
    m = S.fog_material(density=3.0, emission=(0.2, 0.4, 0.6), strength=2.0)
    desc, warn = describe(m)
    dens = np.linspace(0, 1, 8, dtype=np.float32).reshape(2, 2, 2)
    ext, emi, col, w = material_eval.evaluate(desc, {"density": dens}, dens.shape)
    assert np.allclose(ext, 3 * dens, rtol=1e-5)
    assert np.allclose(emi, 2 * dens[..., None] * [0.2, 0.4, 0.6], rtol=1e-5, atol=1e-7)
    assert warn == [] and w == []


def test_principled_volume_from_bpy_tree(addon_on):
    m, nt, out = S.new_material("P")
    pv = nt.nodes.new("ShaderNodeVolumePrincipled")
    pv.inputs["Color"].default_value = (0, 0, 0, 1)
    pv.inputs["Density"].default_value = 5.0
    pv.inputs["Emission Strength"].default_value = 1.5
    nt.links.new(pv.outputs[0], out.inputs["Volume"])
    desc, warn = describe(m)
    assert material_eval.required_grids(desc) >= {"density"}
    dens = np.full((2, 2, 2), 0.5, np.float32)
    ext, emi, col, w = material_eval.evaluate(desc, {"density": dens}, dens.shape)
    assert np.allclose(ext, 2.5) and np.allclose(emi, 1.5)
