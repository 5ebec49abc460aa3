"""Bad inputs a user can make (issue 18): nothing escapes an operator or a handler, each problem is
reported naming the object, nothing half-made is left, and the other volumes carry on.

Cases: the scene camera set to a mesh, a volume scaled to 0, infinite and NaN voxels, grids far
too large for the memory budget (a sparse VDB with two voxels far apart, Mesh to Volume of two
cubes far apart), a density driven by a texture or a node group.
"""
import resource

import bpy
import numpy as np
import pytest

import scenes as S
from addon.blender import handlers, names, scene_setup, state


def _setup():
    return scene_setup.setup(bpy.context.scene, bpy.context.evaluated_depsgraph_get())


def _errors(reports):
    return [m for level, m in reports if level in ("ERROR", "WARNING")]


def _tagged():
    return {(coll, d.name) for coll in ("objects", "meshes", "materials", "node_groups", "images", "collections")
            for d in getattr(bpy.data, coll) if names.tagged(d)}


def _parts_of(name):
    return {(c, n) for c, n in _tagged() if n.endswith("_" + name)}


def _good(tmp_path, name="Good", location=(0, 0, 0), mat=None):
    path = S.write_vdb(tmp_path / f"{name}.vdb", {"density": S.ball(12, radius=0.45, soft=0.3)}, voxel_size=0.1)
    return S.volume_object(path, name=name, location=location,
                           material=mat or S.fog_material(f"{name}Mat", density=2.0))


def test_camera_set_to_a_mesh_is_reported_in_the_handler(addon_on, tmp_path):
    _good(tmp_path)
    S.camera((3.0, -3.0, 2.0), (0.6, 0.6, 0.6))
    _setup()
    assert scene_setup.hulls(bpy.context.scene)
    scene = bpy.context.scene
    bpy.ops.mesh.primitive_cube_add(size=0.2, location=(5, 5, 5))
    scene.camera = bpy.context.object          # Blender allows any object as the scene camera
    before = state.of_scene(bpy.context.scene).build_count
    for f in (2, 3):
        scene.frame_current = f
        handlers.on_frame_change(scene, bpy.context.evaluated_depsgraph_get())   # must not raise
    assert state.of_scene(bpy.context.scene).build_count == before
    errs = [e for e in scene_setup.errors(bpy.context.scene) if "Cube" in e and "camera" in e]
    assert len(errs) == 1, scene_setup.errors(bpy.context.scene)
    # Set Up refuses too, with the same reason, and changes nothing; so does Compare with Cycles.
    reports = _setup()
    assert any("Cube" in m and "not a camera" in m for m in _errors(reports)), reports
    with pytest.raises(RuntimeError, match="'Cube' is not a camera"):     # the operator's ERROR report
        bpy.ops.rayvolume.compare_cycles()


def test_volume_scaled_to_zero(addon_on, tmp_path):
    good = _good(tmp_path)
    flat = _good(tmp_path, "Flat", location=(3, 0, 0))
    flat.scale = (0.0, 0.0, 0.0)
    S.camera((3.0, -6.0, 2.0), (1.5, 0.6, 0.6))
    reports = _setup()                                # no LinAlgError
    assert any("Flat" in m and "scale" in m for m in _errors(reports)), reports
    assert not _parts_of("Flat"), _parts_of("Flat")   # nothing half-made for it
    assert _parts_of(good.name)
    assert bpy.context.scene.rayvolume.is_setup
    # Scaled to 0 after Set Up: the handler reports it and carries on.
    flat.scale = (1, 1, 1)
    assert not _errors(_setup())
    assert _parts_of("Flat")
    flat.scale = (0.0, 1.0, 1.0)
    scene = bpy.context.scene
    scene_setup.errors(bpy.context.scene).clear()
    scene.frame_current = 2
    handlers.on_frame_change(scene, bpy.context.evaluated_depsgraph_get())
    assert any("Flat" in e and "scale" in e for e in scene_setup.errors(bpy.context.scene)), scene_setup.errors(bpy.context.scene)


def test_infinite_and_nan_voxels(addon_on, tmp_path):
    good = _good(tmp_path)
    d = S.ball(12, radius=0.45, soft=0.3)
    d[6, 6, 6] = np.inf
    d[5, 6, 6] = np.nan
    path = S.write_vdb(tmp_path / "hot.vdb", {"density": d}, voxel_size=0.1)
    S.volume_object(path, name="Hot", location=(3, 0, 0), material=S.fog_material("HotMat", density=2.0))
    S.camera((3.0, -6.0, 2.0), (1.5, 0.6, 0.6))
    reports = _setup()
    scene = bpy.context.scene
    # Clamped, not refused: both volumes set up, the bad voxels named in a warning.
    assert scene.rayvolume.is_setup
    assert _parts_of("Hot") and _parts_of(good.name)
    assert any("Hot" in m and "not finite" in m for m in _errors(reports)), reports
    img = bpy.data.images[names.per_volume("atlas", "Hot")]
    px = np.empty(len(img.pixels), np.float32)
    img.pixels.foreach_get(px)
    assert np.isfinite(px).all()
    assert px.reshape(-1, 4)[:, 3].min() < 0.01       # the infinite voxel is opaque


def test_nothing_set_up_leaves_no_collection(addon_on, tmp_path):
    flat = _good(tmp_path, "Flat")
    flat.scale = (0.0, 0.0, 0.0)
    S.camera((3.0, -6.0, 2.0), (0.0, 0.0, 0.0))
    reports = _setup()
    assert not bpy.context.scene.rayvolume.is_setup
    assert any("Flat" in m for m in _errors(reports))
    assert not _tagged(), _tagged()


def _rss_mib():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _sparse_vdb(path):
    ov = S.openvdb()
    if ov is None:
        return None
    g = ov.FloatGrid()
    g.name = "density"
    g.transform = ov.createLinearTransform(voxelSize=0.01)
    acc = g.getAccessor()
    acc.setValueOn((0, 0, 0), 1.0)
    acc.setValueOn((2000, 2000, 2000), 1.0)
    ov.write(str(path), grids=[g])
    return str(path)


def test_sparse_vdb_with_two_voxels_far_apart_is_refused_before_allocating(addon_on, tmp_path):
    """A file of a few KB whose two active voxels span 2001 voxels per axis: refused by the budget, naming the
    size and Resolution Scale, and nothing of that size allocated."""
    path = _sparse_vdb(tmp_path / "sparse.vdb")
    if path is None:
        pytest.skip("needs the openvdb module (Blender 4.5+) to write a sparse grid")
    S.volume_object(path, name="Sparse", material=S.fog_material("SparseMat"))
    _good(tmp_path, location=(-3, 0, 0))
    S.camera((0.0, -30.0, 10.0), (0.0, 0.0, 0.0))
    rss0 = _rss_mib()
    reports = _setup()
    grown = _rss_mib() - rss0
    msgs = [m for m in _errors(reports) if "Sparse" in m]
    assert msgs and "Resolution Scale" in msgs[0] and "2003x2003x2003" in msgs[0], reports
    assert "memory budget" in msgs[0]
    assert grown < 500, f"peak memory grew by {grown:.0f} MiB"
    assert not _parts_of("Sparse")
    assert bpy.context.scene.rayvolume.is_setup      # the good volume is


def test_mesh_to_volume_of_two_cubes_far_apart_is_refused(addon_on, tmp_path):
    ng = bpy.data.node_groups.new("TwoCubes", "GeometryNodeTree")
    ng.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    ng.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    gout = ng.nodes.new("NodeGroupOutput")
    a, b = ng.nodes.new("GeometryNodeMeshCube"), ng.nodes.new("GeometryNodeMeshCube")
    tr = ng.nodes.new("GeometryNodeTransform")
    tr.inputs["Translation"].default_value = (20.0, 0.0, 0.0)
    ng.links.new(b.outputs[0], tr.inputs[0])
    join = ng.nodes.new("GeometryNodeJoinGeometry")
    ng.links.new(a.outputs[0], join.inputs[0])
    ng.links.new(tr.outputs[0], join.inputs[0])
    mv = ng.nodes.new("GeometryNodeMeshToVolume")
    S.resolution_by_size(mv)
    mv.inputs["Voxel Size"].default_value = 0.02
    ng.links.new(join.outputs[0], mv.inputs["Mesh"])
    sm = ng.nodes.new("GeometryNodeSetMaterial")
    sm.inputs["Material"].default_value = S.fog_material("TwoMat")
    ng.links.new(mv.outputs[0], sm.inputs["Geometry"])
    ng.links.new(sm.outputs[0], gout.inputs[0])
    ob = bpy.data.objects.new("Cubes", bpy.data.volumes.new("Cubes"))
    bpy.context.scene.collection.objects.link(ob)
    ob.modifiers.new("GN", "NODES").node_group = ng
    S.camera((10.0, -40.0, 5.0), (10.0, 0.0, 0.0))
    scene = bpy.context.scene
    scene.rayvolume.memory_budget = 256          # MiB; the box is about 1050x52x52 voxels
    reports = _setup()
    msgs = [m for m in _errors(reports) if "Cubes" in m]
    assert msgs and "Resolution Scale" in msgs[0] and "memory budget" in msgs[0], reports
    assert not _tagged()
    assert not scene.rayvolume.is_setup
    print("\n[budget]", msgs[0])
    # At the coarser Resolution Scale the report suggests, it fits and is set up.
    scene.rayvolume.resolution_scale = float(msgs[0].split("(about ")[1].split(" fits")[0])
    assert not [m for m in _errors(_setup()) if "memory" in m]
    assert scene.rayvolume.is_setup and _parts_of("Cubes")


def _textured_fog(name, group=False):
    """Density from a Noise Texture (or a node group passing the grid through)."""
    m, nt, out = S.new_material(name)
    pv = nt.nodes.new("ShaderNodeVolumePrincipled")
    if group:
        ng = bpy.data.node_groups.new(name + "Group", "ShaderNodeTree")
        ng.interface.new_socket("Value", in_out="OUTPUT", socket_type="NodeSocketFloat")
        o = ng.nodes.new("NodeGroupOutput")
        v = ng.nodes.new("ShaderNodeValue")
        v.outputs[0].default_value = 2.0
        ng.links.new(v.outputs[0], o.inputs[0])
        src = nt.nodes.new("ShaderNodeGroup")
        src.node_tree = ng
        nt.links.new(src.outputs[0], pv.inputs["Density"])
    else:
        tex = nt.nodes.new("ShaderNodeTexNoise")
        nt.links.new(tex.outputs["Fac"], pv.inputs["Density"])
    nt.links.new(pv.outputs[0], out.inputs["Volume"])
    return m


def test_unsupported_density_falls_back_to_eevee_volumetrics(addon_on, tmp_path):
    good = _good(tmp_path)
    tex = _good(tmp_path, "Tex", location=(3, 0, 0), mat=_textured_fog("TexMat"))
    grp = _good(tmp_path, "Grp", location=(-3, 0, 0), mat=_textured_fog("GrpMat", group=True))
    S.camera((0.0, -8.0, 2.0), (0.0, 0.6, 0.6))
    reports = _setup()
    for ob in (tex, grp):
        msg = [m for m in _errors(reports) if ob.name in m]
        assert msg and "Eevee's own volumetrics" in msg[0], reports
        assert not _parts_of(ob.name)
        # Eevee keeps rendering it: the material's output still targets every engine.
        out = ob.data.materials[0].node_tree.nodes["Material Output"]
        assert out.target == "ALL" and not out.mute
        assert not ob.data.materials[0].get(names.WRAP_KEY)
    assert _parts_of(good.name)


def test_principled_volume_warns_about_temperature_only_when_used(addon_on, tmp_path):
    m, nt, out = S.new_material("Plain")
    pv = nt.nodes.new("ShaderNodeVolumePrincipled")
    nt.links.new(pv.outputs[0], out.inputs["Volume"])
    ob = _good(tmp_path, mat=m)
    S.camera((3.0, -3.0, 2.0), (0.6, 0.6, 0.6))
    reports = _setup()
    assert not [r for r in reports if "temperature" in r[1]], reports
    pv.inputs["Blackbody Intensity"].default_value = 1.0
    reports = _setup()
    assert [r for r in reports if "temperature" in r[1] and ob.name in r[1]], reports


def test_every_bad_case_at_once_good_volume_still_renders(addon_on, tmp_path, capfd):
    """The floor of issue 18: frame changes over a scene holding every bad case at once never
    raise, and the good volume renders as well against Cycles as when it is alone (0.5 dB)."""
    scene = bpy.context.scene
    fog = S.fog_material("Fog", density=2.5, emission=(0.8, 0.6, 0.4), strength=0.8)
    path = S.write_vdb(tmp_path / "good.vdb", {"density": S.ball(24, radius=0.45, soft=0.3)}, voxel_size=0.1)
    S.volume_object(path, name="Good", material=fog)
    S.mesh_object("plane", "Card", S.emissive_material("Card", (0.2, 0.5, 0.8)),
                  location=(1.2, 1.2, 1.2), rotation=(1.1, 0.0, 0.4), scale=(1.6, 1.6, 1))
    cam = S.camera((5.0, -3.5, 3.0), (1.2, 1.2, 1.2))
    S.render_settings(scene, "CYCLES", samples=64)
    ref = S.render_exr(scene, tmp_path / "cycles.exr")
    S.render_settings(scene, "BLENDER_EEVEE")
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    alone = S.psnr(S.render_exr(scene, tmp_path / "alone.exr"), ref)

    # Every bad case, out of the camera's view (behind it) so that Cycles' picture is the same;
    # they are still visible objects, so Set Up and the handlers process them.
    behind = lambda i: (9.0 + 3 * i, -8.0, 4.0)   # noqa: E731
    bad = []
    flat = S.volume_object(path, name="Flat", material=fog, location=(1.0, 1.0, 1.0))
    flat.scale = (0.0, 0.0, 0.0)
    d = S.ball(12, radius=0.45, soft=0.3)
    d[6, 6, 6], d[5, 6, 6] = np.inf, np.nan
    bad.append(S.volume_object(S.write_vdb(tmp_path / "hot.vdb", {"density": d}, voxel_size=0.1), name="Hot",
                               material=fog, location=behind(0)))
    sparse = _sparse_vdb(tmp_path / "sparse.vdb")
    if sparse is not None:
        bad.append(S.volume_object(sparse, name="Sparse", material=fog, location=behind(1)))
    bad.append(S.volume_object(path, name="Tex", material=_textured_fog("TexMat"), location=behind(2)))
    later = S.volume_object(path, name="Later", material=fog, location=behind(3))
    bad.append(later)
    for ob in bad:
        ob.hide_render = True
    bpy.ops.mesh.primitive_cube_add(size=0.2, location=behind(4))
    not_a_camera = bpy.context.object
    not_a_camera.hide_render = True
    capfd.readouterr()
    reports = _setup()
    named = " ".join(m for _, m in reports)
    for n in ["Flat", "Tex", "Hot"] + (["Sparse"] if sparse else []):
        assert n in named, reports
    assert _parts_of("Later") and _parts_of("Good")
    # Frame changes: the camera becomes a mesh, a set-up volume is scaled to 0, the camera returns.
    for f in range(2, 7):
        if f == 3:
            scene.camera = not_a_camera
        if f == 4:
            later.scale = (0.0, 0.0, 0.0)
        if f == 5:
            scene.camera = cam
        scene.frame_set(f)
        handlers.on_frame_change(scene, bpy.context.evaluated_depsgraph_get())   # must not raise either
    err = capfd.readouterr().err
    assert "Traceback" not in err, err
    assert any("Later" in e for e in scene_setup.errors(bpy.context.scene)), scene_setup.errors(bpy.context.scene)
    together = S.psnr(S.render_exr(scene, tmp_path / "together.exr"), ref)
    print(f"\n[every bad case] PSNR vs Cycles: good volume alone {alone:.2f} dB, with every bad case {together:.2f} dB")
    assert alone >= 38.0
    assert abs(together - alone) <= 0.5


def test_orthographic_camera_inside_a_fog_slab_matches_cycles(addon_on, tmp_path):
    """Rays of an orthographic camera start at its plane moved by clip_start (issue 18: the centre
    pixel was 0.060 against Cycles' 0.337, as if the camera stood outside the slab)."""
    scene = bpy.context.scene
    n = (40, 40, 20)
    path = S.write_vdb(tmp_path / "slab.vdb", {"density": np.ones(n, np.float32)}, voxel_size=0.1)
    S.volume_object(path, name="Slab", material=S.fog_material("SlabMat", density=0.6, emission=(0.5, 0.55, 0.6),
                                                                strength=0.4))
    cam = S.camera((2.0, 1.0, 1.0), (2.0, 4.0, 1.0), ortho_scale=1.6)
    cam.data.clip_start = 0.3
    w, h = 96, 54
    S.render_settings(scene, "CYCLES", width=w, height=h, samples=32)
    ref = S.render_exr(scene, tmp_path / "cycles.exr")
    S.render_settings(scene, "BLENDER_EEVEE", width=w, height=h)
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    rv = S.render_exr(scene, tmp_path / "eevee_rayvolume.exr")
    c_ref, c_rv = ref[h // 2, w // 2].mean(), rv[h // 2, w // 2].mean()
    p = S.psnr(rv, ref)
    print(f"\n[ortho inside slab] centre pixel: Cycles {c_ref:.4f}, Eevee + rayvolume {c_rv:.4f}; PSNR {p:.2f} dB")
    assert abs(c_rv / c_ref - 1.0) < 0.02
    assert p >= 38.0
