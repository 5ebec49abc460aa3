"""View-frustum culling: only the visible part is built, and it matches the full build there."""
import bpy
import numpy as np
import pytest

import scenes as S
from addon.blender import scene_setup
from addon.logic import atlas, camera_math, frustum


def test_visible_box_pure():
    # Camera at the origin looking down -Z at a 40^3 grid whose centre is 30 units away.
    a2cam = camera_math.translation((-20, -20, -50))
    corners = [(0.2, 0.1, -2), (0.2, -0.1, -2), (-0.2, -0.1, -2), (-0.2, 0.1, -2)]   # narrow view
    lo, hi = frustum.visible_box((40, 40, 40), a2cam, corners, False, 0.1, 1000)
    mask = frustum.inside_mask((40, 40, 40), a2cam, corners, False)
    idx = np.argwhere(mask)
    assert np.all(idx.min(axis=0) >= lo) and np.all(idx.max(axis=0) <= hi)
    assert np.prod(np.array(hi) - lo + 1) < 0.4 * 40 ** 3
    assert frustum.visible_box((40, 40, 40), camera_math.translation((-20, -20, 50)), corners,
                               False, 0.1, 1000) is None      # grid behind the camera


def _atlas(scene):
    img = bpy.data.images["RV_atlas_Fog"]
    w, h = img.size
    px = np.empty(w * h * 4, dtype=np.float32)
    img.pixels.foreach_get(px)
    sampler = bpy.data.node_groups["RV_sampler_Fog"]
    lay = atlas.AtlasLayout(*(int(sampler.nodes["RV_" + c].outputs[0].default_value)
                              for c in ("nx", "ny", "nz", "cols")))
    return atlas.unpack(px.reshape(h, w, 4), lay)


@pytest.mark.parametrize("ortho", [False, True])
def test_culled_build_matches_full_build_inside_the_view(addon_on, tmp_path, ortho):
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = 160, 90
    dens = S.ball(40, radius=0.5, soft=0.5)
    path = S.write_vdb(tmp_path / "fog.vdb", {"density": dens}, voxel_size=0.1)
    fog = S.volume_object(path, material=S.fog_material(density=2.0))
    # Looking along +y at one edge region of the grid: most voxels are out of view.
    cam = S.camera((0.9, -4.0, 1.0), (0.9, 2.0, 1.0), ortho_scale=1.2 if ortho else None, lens=150)
    scene.rayvolume.interpolation, scene.rayvolume.subgrid = "CUBIC", 3
    scene.rayvolume.use_culling = False
    bpy.ops.rayvolume.setup()
    c_full, t_full = (x.copy() for x in _atlas(scene))
    total = scene.rayvolume.voxels_total
    assert scene.rayvolume.voxels_built == total
    scene.rayvolume.use_culling = True
    scene_setup.refresh(scene, bpy.context.evaluated_depsgraph_get())
    c_cul, t_cul = _atlas(scene)
    built = scene.rayvolume.voxels_built
    print(f"\n[culling, {'ortho' if ortho else 'perspective'}] built {built} of {total} voxels")
    assert built < 0.6 * total
    dg = bpy.context.evaluated_depsgraph_get()
    from addon.blender.build import grids_read
    data = grids_read.read(fog, dg, {"density"})
    a2w = camera_math.array_to_world(fog.matrix_world, data["matrix_object"], data["origin"])
    a2cam = np.linalg.inv(camera_math.as_matrix(cam.matrix_world)) @ a2w
    mask = frustum.inside_mask(data["shape"], a2cam, [tuple(v) for v in cam.data.view_frame(scene=scene)], ortho)
    assert mask.sum() > 100
    assert np.abs(c_cul[mask] - c_full[mask]).max() <= 1e-3
    assert np.abs(t_cul[mask] - t_full[mask]).max() <= 1e-3
