"""Resolution scale: the grid resampled before the build (logic/resample.py), constants kept right."""
import bpy
import numpy as np
import pytest

import scenes as S
from addon.blender import names
from addon.logic import atlas, resample


def test_resample_logic():
    rng = np.random.default_rng(3)
    g = rng.random((20, 17, 9, 3)).astype(np.float32)
    np.testing.assert_array_equal(resample.resample(g, g.shape[:3]), g)     # 1.0: unchanged
    shape = resample.new_shape(g.shape[:3], 0.5)
    assert shape == (10, 8, 4)   # round(8.5) = 8 (banker's), round(4.5) = 4
    h = resample.resample(g, shape)
    assert h.shape == shape + (3,)
    assert abs(h.mean() - g.mean()) < 0.02          # box-filtered: the mean medium is kept
    const = np.full((12, 12, 12), 0.7, np.float32)
    np.testing.assert_allclose(resample.resample(const, resample.new_shape(const.shape, 0.3)), 0.7, rtol=1e-6)
    # The first and last voxel centres stay where they were (hull on the outer centres).
    m = resample.index_map((20, 17, 9), shape)
    assert np.allclose(m @ [0, 0, 0, 1], [0, 0, 0, 1]) and np.allclose(m @ [9, 7, 3, 1], [19, 16, 8, 1])
    # A linear ramp is reproduced exactly inside (the trilinear medium averaged over each cell).
    ramp = np.broadcast_to(np.arange(40, dtype=np.float32)[:, None, None], (40, 4, 4))
    r = resample.resample(ramp, (20, 4, 4))[1:-1, 0, 0]
    np.testing.assert_allclose(r, (np.arange(1, 19) * 39 / 19), rtol=1e-5)
    assert resample.new_shape((1, 5, 2), 0.25) == (1, 2, 2)
    with pytest.raises(ValueError, match="scale"):
        resample.new_shape((8, 8, 8), 0.0)


def _atlas(name):
    img = bpy.data.images[names.per_volume("atlas", name)]
    w, h = img.size
    px = np.empty(w * h * 4, np.float32)
    img.pixels.foreach_get(px)
    return px.reshape(h, w, 4)


def _state(name):
    """(atlas, layout, object -> index 4x4, hull vertices) as the shaders see them."""
    smp = bpy.data.node_groups[names.per_volume("sampler", name)]
    comp = bpy.data.node_groups[names.per_volume("composite", name)]
    k = {c: int(smp.nodes["RV_" + c].outputs[0].default_value) for c in ("nx", "ny", "nz", "cols")}
    lay = atlas.AtlasLayout(k["nx"], k["ny"], k["nz"], k["cols"])
    m = np.eye(4)
    for r in range(3):
        m[r, :3] = comp.nodes[f"RV_row{r}"].inputs[1].default_value
        m[r, 3] = comp.nodes[f"RV_off{r}"].outputs[0].default_value
    mesh = bpy.data.meshes[names.per_volume("hull", name)]
    co = np.empty(len(mesh.vertices) * 3, np.float32)
    mesh.vertices.foreach_get("co", co)
    return _atlas(name), lay, m, co.reshape(-1, 3)


def test_half_scale_builds_an_eighth_and_keeps_constants(addon_on, tmp_path):
    scene = bpy.context.scene
    path = S.write_vdb(tmp_path / "c.vdb", {"density": S.ball(32, radius=0.45, soft=0.25)}, voxel_size=0.1)
    fog = S.volume_object(path, material=S.fog_material(density=1.5))
    S.camera((5.5, -2.5, 3.0), (1.6, 1.6, 1.6))
    scene.rayvolume.use_culling = False
    scene.rayvolume.quality = "CUSTOM"      # one method at both scales: only the resolution differs
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    full_built = scene.rayvolume.voxels_built
    a1, lay1, m1, hull1 = _state(fog.name)
    scene.rayvolume.resolution_scale = 0.5
    bpy.context.view_layer.update()
    bpy.ops.rayvolume.setup()       # idempotent set-up; the settings change rebuilds
    half_built = scene.rayvolume.voxels_built
    a5, lay5, m5, hull5 = _state(fog.name)
    print(f"\n[resolution scale] 1.0: {full_built} voxels, 0.5: {half_built} "
          f"({half_built / full_built:.3f} of them); total stays {scene.rayvolume.voxels_total}")
    n1 = (lay1.nx, lay1.ny, lay1.nz)       # the grid's active box
    n5 = resample.new_shape(n1, 0.5)
    assert (lay5.nx, lay5.ny, lay5.nz) == n5 and all(abs(b - a / 2) <= 0.5 for a, b in zip(n1, n5))
    assert full_built == np.prod(n1) and half_built == np.prod(n5)
    assert 0.11 < half_built / full_built < 0.14
    assert scene.rayvolume.voxels_total == full_built
    np.testing.assert_allclose(hull5, hull1, atol=1e-5)        # the hull does not move
    # The same object-space points, through each scale's constants, see about the same fog.
    rng = np.random.default_rng(1)
    pts_idx1 = rng.uniform(0, np.array(n1) - 1, (500, 3))
    obj_pts = np.linalg.solve(m1, np.c_[pts_idx1, np.ones(500)].T).T
    pts_idx5 = (m5 @ obj_pts.T).T[:, :3]
    assert np.allclose(pts_idx5, pts_idx1 * (np.array(n5) - 1) / (np.array(n1) - 1), atol=1e-4)
    c1, t1 = atlas.sample(a1, lay1, pts_idx1)
    c5, t5 = atlas.sample(a5, lay5, pts_idx5)
    err = np.abs(t5 - t1).mean()
    # Constants off by half a coarse voxel would show: the right ones must do clearly better.
    err_shifted = np.abs(atlas.sample(a5, lay5, pts_idx5 + 0.5)[1] - t1).mean()
    print(f"[resolution scale] mean |t(0.5) - t(1.0)| at the same points {err:.4f} "
          f"(constants half a voxel off: {err_shifted:.4f})")
    assert np.abs(t5 - t1).max() < 0.1 and err < 0.025 and err_shifted > 3 * err
    # Back to 1.0: exactly the full-resolution ray-volume again.
    scene.rayvolume.resolution_scale = 1.0
    bpy.ops.rayvolume.setup()
    np.testing.assert_array_equal(_atlas(fog.name), a1)
    # The per-volume override wins over the scene's setting.
    fog.rayvolume.use_override, fog.rayvolume.resolution_scale = True, 0.25
    bpy.ops.rayvolume.setup()
    assert scene.rayvolume.voxels_built == np.prod(resample.new_shape(n1, 0.25))
    bpy.ops.rayvolume.remove()


def test_half_scale_against_cycles(addon_on, tmp_path):
    scene = bpy.context.scene
    path = S.write_vdb(tmp_path / "c.vdb", {"density": S.ball(32, radius=0.45, soft=0.25)}, voxel_size=0.1)
    S.volume_object(path, material=S.fog_material(density=1.2, emission=(0.9, 0.8, 0.7), strength=0.8))
    S.camera((5.5, -2.5, 3.0), (1.6, 1.6, 1.6))
    S.render_settings(scene, "CYCLES", samples=64)
    ref = S.render_exr(scene, tmp_path / "cycles.exr")
    S.render_settings(scene, "BLENDER_EEVEE")
    own = S.render_exr(scene, tmp_path / "eevee_own.exr")
    scene.rayvolume.interpolation, scene.rayvolume.subgrid = "CUBIC", 3
    scene.rayvolume.resolution_scale = 0.5
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    half = S.render_exr(scene, tmp_path / "eevee_half.exr")
    scene.rayvolume.resolution_scale = 1.0
    bpy.context.view_layer.update()
    full = S.render_exr(scene, tmp_path / "eevee_full.exr")
    p_half, p_full, p_own = S.psnr(half, ref), S.psnr(full, ref), S.psnr(own, ref)
    print(f"\n[resolution scale] PSNR vs Cycles: Eevee + rayvolume at 0.5 {p_half:.2f} dB, at 1.0 {p_full:.2f} dB "
          f"(cubic, subgrid 3); Eevee volumetrics (defaults) {p_own:.2f} dB")
    assert p_half >= 35.0
    assert p_full > p_half - 1.0
