"""addon/logic/vdb_io against Blender (it loads our files; its grids.save() output, blosc-compressed,
is read back) and, where the openvdb module exists (Blender 4.5+), against OpenVDB itself."""
import itertools

import bpy
import numpy as np
import pytest

import scenes as S
from addon.blender.build import grids_read
from addon.logic import vdb_io
from tests.helpers import active_box, sparse_grid


def test_blender_loads_ours_and_ours_reads_blenders(empty_blend, tmp_path):
    """Our file -> Volume object (grids, transform, bounds as Blender sees them) -> Blender's own
    grids.save() (blosc + active mask) -> our reader: the same voxels come back."""
    a, keep = sparse_grid((12, 9, 10), 3)
    ijk = (5, -7, 2)
    m = np.array([[0.2, 0.0, 0.05, 0.3], [0.0, 0.25, 0.0, 0.0], [0.0, 0.0, 0.3, -1.0], [0, 0, 0, 1]])
    path = vdb_io.write(tmp_path / "ours.vdb", [vdb_io.Grid.from_dense("density", a, ijk=ijk, matrix=m)])
    vol = bpy.data.volumes.new("V")
    vol.filepath = path
    ob = bpy.data.objects.new("V", vol)
    bpy.context.scene.collection.objects.link(ob)
    assert vol.grids.load(), vol.grids.error_message
    assert [g.name for g in vol.grids] == ["density"]
    g = vol.grids["density"]
    g.load()
    assert np.allclose(np.array([list(r) for r in g.matrix_object]), m, atol=1e-6)
    # Blender's bounds: the corners of the leaf nodes (8^3 voxels) holding active voxels, widened by
    # half a voxel, mapped to object space (Blender 4.x, which renders voxels half a voxel off:
    # the leaf index box itself, not widened).
    lo, hi = (np.array(x) for x in active_box(keep, ijk))
    lo, hi = (lo // 8) * 8, (hi // 8) * 8 + 7
    widen = (-0.5, 0.5) if grids_read.RENDER_INDEX_OFFSET == 0 else (0.0, 0.0)
    corners = np.array([[(lo, hi)[c][i] + widen[c] for i, c in enumerate(cs)]
                        for cs in itertools.product((0, 1), repeat=3)])
    world = corners @ m[:3, :3].T + m[:3, 3]
    bb = np.array([list(v) for v in ob.bound_box])
    assert np.allclose(bb.min(axis=0), world.min(axis=0), atol=1e-4)
    assert np.allclose(bb.max(axis=0), world.max(axis=0), atol=1e-4)
    saved = str(tmp_path / "blender.vdb")
    assert vol.grids.save(saved)
    back = vdb_io.read(saved)["density"]
    assert "blosc" in back.metadata.get("file_compression", "") or "zip" in back.metadata.get(
        "file_compression", "")
    assert np.allclose(back.matrix, m, atol=1e-6)
    assert back.active_voxel_count() == int(keep.sum())
    assert np.array_equal(back.to_dense(ijk, a.shape), a)


def test_procedural_volume_blosc_read(empty_blend, tmp_path):
    """Blender's Mesh to Volume grid, saved by Blender: a solid cube of density 2 (tiles and leaves)."""
    bpy.ops.mesh.primitive_cube_add(size=2.0)
    cube = bpy.context.object
    vol = bpy.data.volumes.new("P")
    ob = bpy.data.objects.new("P", vol)
    bpy.context.scene.collection.objects.link(ob)
    mod = ob.modifiers.new("M", "MESH_TO_VOLUME")
    mod.object = cube
    mod.resolution_mode = "VOXEL_SIZE"
    mod.voxel_size = 0.05
    mod.density = 2.0
    ev = ob.evaluated_get(bpy.context.evaluated_depsgraph_get()).data
    ev.grids.load()
    saved = str(tmp_path / "p.vdb")
    assert ev.grids.save(saved)
    g = vdb_io.read(saved, ["density"])["density"]
    lo, hi = g.active_bbox()
    assert np.all(np.abs(lo + 20) <= 1) and np.all(np.abs(hi - 19) <= 1)    # 2 / 0.05 voxels across
    d = g.to_dense(lo, hi - lo + 1)
    assert d.max() == pytest.approx(2.0) and d.min() >= 0.0
    assert d[tuple((hi - lo) // 2)] == pytest.approx(2.0)                   # inside: full density
    assert np.count_nonzero(np.isclose(d, 2.0)) > 0.4 * d.size                # (a fall-off band)


def _openvdb_or_skip():
    ov = S.openvdb()
    if ov is None:
        pytest.skip("no openvdb module in this bpy (4.2): checked against Blender itself above")
    return ov


def test_openvdb_reads_ours(tmp_path):
    ov = _openvdb_or_skip()
    a, keep = sparse_grid((20, 30, 17), 11)
    v, vkeep = sparse_grid((9, 9, 9), 12, vec=True)
    m = np.array([[0.2, 0.05, 0, 1.0], [0, 0.3, 0, -2.0], [0.01, 0, 0.25, 0.5], [0, 0, 0, 1]])
    for compression in ("zip", "none"):
        path = vdb_io.write(tmp_path / f"{compression}.vdb", [
            vdb_io.Grid.from_dense("d", a, ijk=(4090, -13, 7), voxel_size=0.3),
            vdb_io.Grid.from_dense("vel", v, ijk=(-4, -4, -4), matrix=m)])
        for name, arr, k, ijk in (("d", a, keep, (4090, -13, 7)), ("vel", v, vkeep, (-4, -4, -4))):
            og = ov.read(path, name)
            assert og.activeVoxelCount() == int(k.sum())
            assert tuple(map(tuple, og.evalActiveVoxelBoundingBox())) == active_box(k, ijk)
            ref = np.zeros(arr.shape, np.float32)
            og.copyToArray(ref, ijk=ijk)
            assert np.array_equal(ref, arr)
        p = ov.read(path, "vel").transform.indexToWorld((1.0, 2.0, 3.0))
        assert np.allclose(p, m[:3, :3] @ [1, 2, 3] + m[:3, 3])


@pytest.mark.parametrize("half", [False, True])
def test_ours_reads_openvdb(tmp_path, half):
    """OpenVDB's own files: blosc, active tiles (fill), several root children, vec3s, half floats."""
    ov = _openvdb_or_skip()
    a, _ = sparse_grid((20, 30, 17), 5)
    g = ov.FloatGrid()
    g.copyFromArray(a, ijk=(4090, -13, 7))
    g.fill((-300, -300, -300), (-45, -200, -100), 2.5, True)
    g.name = "d"
    g.transform = ov.createLinearTransform(voxelSize=0.3)
    g.saveFloatAsHalf = half
    v = ov.Vec3SGrid()
    v.copyFromArray(sparse_grid((9, 9, 9), 6, vec=True)[0], ijk=(-4, -4, -4))
    v.name = "vel"
    m = np.array([[0.2, 0.05, 0, 0], [0, 0.3, 0, 0], [0.01, 0, 0.25, 0], [1, 2, 3, 1]])  # row vectors
    v.transform = ov.createLinearTransform(m)
    path = str(tmp_path / "ov.vdb")
    ov.write(path, grids=[g, v])
    ours = vdb_io.read(path)
    for name in ("d", "vel"):
        og = ov.read(path, name)
        lo, hi = og.evalActiveVoxelBoundingBox()
        assert tuple(map(tuple, ours[name].active_bbox())) == (tuple(lo), tuple(hi))
        assert ours[name].active_voxel_count() == og.activeVoxelCount()
        # Compare over the sparse part (the filled block is 15 million voxels of one tile value).
        lo = (4085, -20, 0) if name == "d" else lo
        shape = (30, 40, 30) if name == "d" else tuple(h - l + 1 for l, h in zip(lo, hi))
        ref = np.zeros(shape + ((3,) if name == "vel" else ()), np.float32)
        og.copyToArray(ref, ijk=tuple(lo))
        assert np.array_equal(ours[name].to_dense(lo, shape), ref)
        assert np.allclose(ours[name].index_to_world((1, 2, 3)), og.transform.indexToWorld((1, 2, 3)))
    tile = ours["d"].to_dense((-300, -300, -300), (4, 4, 4))
    assert np.all(tile == 2.5)
