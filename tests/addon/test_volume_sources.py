"""Every volume source the add-on accepts, against Cycles: geometry-nodes volumes (Volume Cube with
a field, Mesh to Volume, Points to Volume, a VDB modified by nodes) and a VDB whose own transform
rotates and stretches its voxels. Four separate volumes side by side in one scene (one render per
engine). A geometry-nodes volume without a Set Material node renders nothing in Blender: Set Up
must say so rather than draw it.
"""
import math

import bpy
import numpy as np

import scenes as S

W, H = 160, 90


def _nodes_modifier(ob, name, build, material):
    """A geometry-nodes modifier: build(tree, group input) -> geometry socket; Set Material last."""
    ng = bpy.data.node_groups.new(name, "GeometryNodeTree")
    ng.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    ng.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    gin, gout = ng.nodes.new("NodeGroupInput"), ng.nodes.new("NodeGroupOutput")
    geo = build(ng, gin)
    if material is not None:
        sm = ng.nodes.new("GeometryNodeSetMaterial")
        sm.inputs["Material"].default_value = material
        ng.links.new(geo, sm.inputs["Geometry"])
        geo = sm.outputs[0]
    ng.links.new(geo, gout.inputs[0])
    ob.modifiers.new("GN", "NODES").node_group = ng
    return ob


def _empty_volume(name, location):
    ob = bpy.data.objects.new(name, bpy.data.volumes.new(name))
    bpy.context.scene.collection.objects.link(ob)
    ob.location = location
    return ob


def volume_cube(ng, gin):
    """40^3 over 4 m, density from a Noise Texture through Map Range 0.45-0.7 -> 0-1."""
    vc = ng.nodes.new("GeometryNodeVolumeCube")
    vc.inputs["Min"].default_value, vc.inputs["Max"].default_value = (-2, -2, -2), (2, 2, 2)
    for k in ("Resolution X", "Resolution Y", "Resolution Z"):
        vc.inputs[k].default_value = 40
    noise, mr = ng.nodes.new("ShaderNodeTexNoise"), ng.nodes.new("ShaderNodeMapRange")
    mr.inputs["From Min"].default_value, mr.inputs["From Max"].default_value = 0.45, 0.7
    ng.links.new(noise.outputs["Fac"], mr.inputs["Value"])
    ng.links.new(mr.outputs["Result"], vc.inputs["Density"])
    return vc.outputs[0]


def mesh_to_volume(ng, gin):
    sph = ng.nodes.new("GeometryNodeMeshUVSphere")
    sph.inputs["Radius"].default_value = 1.6
    mv = ng.nodes.new("GeometryNodeMeshToVolume")
    S.resolution_by_size(mv)
    mv.inputs["Voxel Size"].default_value = 0.1
    mv.inputs["Density"].default_value = 0.8
    ng.links.new(sph.outputs["Mesh"], mv.inputs["Mesh"])
    return mv.outputs[0]


def points_to_volume(ng, gin):
    pts = ng.nodes.new("GeometryNodePoints")
    pts.inputs["Count"].default_value = 6
    rnd = ng.nodes.new("FunctionNodeRandomValue")
    rnd.data_type = "FLOAT_VECTOR"
    rnd.inputs[0].default_value, rnd.inputs[1].default_value = (-1.3,) * 3, (1.3,) * 3
    ng.links.new(rnd.outputs[0], pts.inputs["Position"])
    pv = ng.nodes.new("GeometryNodePointsToVolume")
    S.resolution_by_size(pv)
    pv.inputs["Voxel Size"].default_value = 0.1
    pv.inputs["Density"].default_value, pv.inputs["Radius"].default_value = 1.0, 0.7
    ng.links.new(pts.outputs[0], pv.inputs["Points"])
    return pv.outputs[0]


def transformed(ng, gin):
    tr = ng.nodes.new("GeometryNodeTransform")
    tr.inputs["Rotation"].default_value = (0.3, 0.0, 0.5)
    tr.inputs["Scale"].default_value = (1.2, 0.8, 1.0)
    ng.links.new(gin.outputs[0], tr.inputs["Geometry"])
    return tr.outputs[0]


def test_geometry_nodes_and_vdb_sources_render_like_cycles(addon_on, tmp_path):
    scene = bpy.context.scene
    mat = S.fog_material(density=1.0, emission=(0.8, 0.7, 0.6), strength=1.0)
    cube = _nodes_modifier(_empty_volume("Cube", (-2.5, 0, 2.5)), "CubeNodes", volume_cube, mat)
    _nodes_modifier(_empty_volume("MeshVol", (2.5, 0, 2.5)), "MeshNodes", mesh_to_volume, mat)
    _nodes_modifier(_empty_volume("Points", (-2.5, 0, -2.5)), "PointNodes", points_to_volume, mat)
    path = S.write_vdb(tmp_path / "blob.vdb", {"density": S.ball(30, radius=0.45, soft=0.3)}, voxel_size=0.1,
                       ijk=(-15, -15, -15))
    vdb = S.volume_object(path, name="VDB", material=mat, location=(2.5, 0, -2.5))
    _nodes_modifier(vdb, "VDBNodes", transformed, mat)
    S.camera((0.0, -22.0, 0.0), (0, 0, 0), lens=40)
    S.render_settings(scene, "CYCLES", W, H, samples=128)
    ref = S.render_exr(scene, tmp_path / "cycles.exr")
    S.render_settings(scene, "BLENDER_EEVEE", W, H)
    own = S.render_exr(scene, tmp_path / "own.exr")
    # At the add-on's defaults (Quality = Auto): the Volume Cube's field is sharp for its grid, so
    # Auto builds it with the sub-grid on a lattice twice as fine (docs/quality.md).
    assert scene.rayvolume.quality == "AUTO"
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    from addon.blender import state
    assert state.of_volume(scene, cube).choice.resolution_scale == 2.0
    rv = S.render_exr(scene, tmp_path / "rv.exr")
    p, p_own = S.psnr(rv, ref), S.psnr(own, ref)
    print(f"\n[volume sources] Eevee + rayvolume {p:.2f} dB, Eevee volumetrics {p_own:.2f} dB, "
          f"mean / Cycles' {rv.mean() / ref.mean():.4f}")
    for name, (ys, xs) in {"Cube": (slice(0, H // 2), slice(0, W // 2)), "MeshVol": (slice(0, H // 2), slice(W // 2, W)),
                           "Points": (slice(H // 2, H), slice(0, W // 2)), "VDB": (slice(H // 2, H), slice(W // 2, W))}.items():
        q = S.psnr(rv[ys, xs], ref[ys, xs])
        print(f"[volume sources] {name}: {q:.2f} dB")
        assert q >= 48.0, name
    assert abs(rv.mean() / ref.mean() - 1.0) <= 0.005


def test_geometry_nodes_volume_without_a_material_is_reported(addon_on):
    """Blender renders nothing for a nodes volume that sets no material, even if the Volume data
    has one: the add-on must not draw fog there."""
    mat = S.fog_material(density=1.0)
    ob = _nodes_modifier(_empty_volume("Bare", (0, 0, 0)), "BareNodes", volume_cube, None)
    ob.data.materials.append(mat)
    S.camera((7.0, -9.0, 5.0), (0, 0, 0))
    reports = []
    from addon.blender import scene_setup
    reports = scene_setup.setup(bpy.context.scene, bpy.context.evaluated_depsgraph_get())
    msgs = [m for level, m in reports if level == "ERROR"]
    assert any("Bare" in m and "Set Material" in m for m in msgs), reports
    assert not scene_setup.hulls(bpy.context.scene)
