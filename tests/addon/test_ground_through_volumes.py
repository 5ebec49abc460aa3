"""One mesh through several separate volumes (a ground under fog patches, smoke columns over one
street), against Cycles: the mesh composites every volume in front of it and receives the sun
shadow of every volume between it and the sun (docs/method.md, section 6 "Surfaces"); and a volume
behind another along the view.

The volumes share one material and one grid; their boxes do not overlap, so they stay separate
volumes (not one overlap group). 160x90, Cycles as in test_renders.py.
"""
import bpy
import numpy as np
import pytest
from bpy_extras.object_utils import world_to_camera_view

import scenes as S
from addon.blender import scene_setup
from addon.blender.shading import wrap_materials
from test_lighting import cloud_material, diffuse_material, light, single_scattering

W, H = 160, 90


def _volumes(tmp_path, n, material, scale=(1.0, 1.0, 1.0)):
    path = S.write_vdb(tmp_path / "blob.vdb", {"density": S.ball(24, radius=0.45, soft=0.3)}, voxel_size=0.1,
                       ijk=(-12, -12, -12))
    xs = np.linspace(-1.4 * (n - 1), 1.4 * (n - 1), n)
    out = []
    for i, x in enumerate(xs):
        v = S.volume_object(path, name=f"Fog{i}", material=material, location=(x, 0.3 * i, 0.9))
        v.scale = scale
        out.append(v)
    return out


def _render(scene, tmp_path, lit=False):
    S.render_settings(scene, "CYCLES", W, H, samples=64)
    if lit:
        single_scattering(scene)
    ref = S.render_exr(scene, tmp_path / "cycles.exr")
    S.render_settings(scene, "BLENDER_EEVEE", W, H)
    own = S.render_exr(scene, tmp_path / "own.exr")
    scene.rayvolume.interpolation, scene.rayvolume.subgrid = "CUBIC", 3
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    rv = S.render_exr(scene, tmp_path / "rv.exr")
    return ref, own, rv


# Five composites on one ground: Mesa's llvmpipe optimises that shader for 11 minutes (three: 23 s
# for the whole render), 20 s without LLVM's optimisation passes, so `make test` runs these cases in
# its heavy_shaders process (GALLIVM_PERF=nopt; docs/method.md, section 9).
HEAVY_SHADERS = pytest.mark.heavy_shaders


@pytest.mark.parametrize("n, cam", [(2, ((0.0, -7.2, 2.6), (0, 0.3, 0.8))),
                                    pytest.param(5, ((0.0, -13.5, 4.2), (0, 0.6, 0.8)), marks=HEAVY_SHADERS)])
def test_ground_through_separate_volumes(addon_on, tmp_path, n, cam):
    scene = bpy.context.scene
    vols = _volumes(tmp_path, n, S.fog_material(density=1.5, emission=(0.8, 0.7, 0.6), strength=0.8))
    ground = S.mesh_object("plane", "Ground", S.emissive_material("Ground", (0.3, 0.35, 0.25)),
                           location=(0, 0, 0.7), scale=(80, 80, 1))
    S.camera(*cam, lens=35)
    ref, own, rv = _render(scene, tmp_path)
    p, p_own = S.psnr(rv, ref), S.psnr(own, ref)
    print(f"\n[ground through {n} volumes] Eevee + rayvolume {p:.2f} dB, Eevee volumetrics {p_own:.2f} dB, "
          f"mean / Cycles' {rv.mean() / ref.mean():.4f}")
    assert len(scene_setup.hulls(scene)) == n                   # separate volumes, no group
    # every volume stands in the picture, in front of the ground
    for v in vols:
        u = world_to_camera_view(scene, scene.camera, v.matrix_world.translation)
        assert 0.05 < u.x < 0.95 and 0.05 < u.y < 0.95 and u.z > 0, v.name
    mat = ground.material_slots[0].material
    assert {node.node_tree.name for node in wrap_materials.composite_nodes(mat)} == \
        {f"RV_composite_{v.name}" for v in vols}
    assert p >= 48.0
    assert abs(rv.mean() / ref.mean() - 1.0) <= 0.005
    # Remove takes every composite out and restores the material.
    bpy.ops.rayvolume.remove()
    assert not wrap_materials.is_wrapped(mat)
    assert not any(n.get("rayvolume") is not None or n.name.startswith("RV_") for n in mat.node_tree.nodes)


@pytest.mark.parametrize("n, cam", [(2, ((0.0, -9.0, 3.6), (0, 0.6, 0.6))),
                                    pytest.param(5, ((0.0, -15.5, 5.6), (0, 0.9, 0.6)), marks=HEAVY_SHADERS)])
def test_ground_through_squashed_volumes_lit_by_a_sun(addon_on, tmp_path, n, cam):
    """Two, and five, squashed clouds over one diffuse ground under a sun: each casts its shadow
    on it. (Each composite on the ground adds two samplers, fog and sun shadow, to its shader; five
    run as heavy_shaders, above.)"""
    scene = bpy.context.scene
    _volumes(tmp_path, n, cloud_material(density=3.0), scale=(1.0, 1.0, 0.7))
    S.mesh_object("plane", "Ground", diffuse_material("Ground", (0.8, 0.8, 0.8)),
                  location=(0, 0, 0.7), scale=(80, 80, 1))
    light("SUN", "Sun", (0.6, -2.0, 9.0), target=(0.3, 0.5, 0.0), energy=2.5)
    S.camera(*cam, lens=35)
    ref, own, rv = _render(scene, tmp_path, lit=True)
    p, p_own = S.psnr(rv, ref), S.psnr(own, ref)
    print(f"\n[ground through {n} lit volumes] Eevee + rayvolume {p:.2f} dB, Eevee volumetrics {p_own:.2f} dB, "
          f"mean / Cycles' {rv.mean() / ref.mean():.4f}")
    assert p >= 40.0
    assert p > p_own + 3.0
    # The shadows: ground that Eevee's own volumetrics leave sunlit but Cycles darkens. The clouds
    # stand side by side across the view, so each of n vertical bands of the picture holds one
    # cloud's shadow, and the add-on must match Cycles in every one.
    lit = own.mean(-1) > 0.5
    shade = lit & (ref.mean(-1) < 0.75 * own.mean(-1))
    bands = [int(b.sum()) for b in np.array_split(shade, n, axis=1)]
    err = np.abs(rv.mean(-1)[shade] - ref.mean(-1)[shade])
    print(f"[ground through {n} lit volumes] shadowed ground pixels {bands} (bands left to right), "
          f"largest error {err.max() if err.size else 0:.3f}")
    assert min(bands) >= 10
    assert err.max() < 0.05


def test_separate_volume_behind_another_along_the_view(addon_on, tmp_path):
    """Two separate volumes one behind the other, the back one half hidden by the front one: its
    fog must show through the front one's, drawn in the right order (each hull blends over what is
    behind it)."""
    scene = bpy.context.scene
    path = S.write_vdb(tmp_path / "blob.vdb", {"density": S.ball(24, radius=0.45, soft=0.3)}, voxel_size=0.1,
                       ijk=(-12, -12, -12))
    S.volume_object(path, name="Front", material=S.fog_material(density=2.0, emission=(0.8, 0.5, 0.3), strength=1.0))
    S.volume_object(path, name="Back", material=S.fog_material(density=2.0, emission=(0.2, 0.5, 0.9), strength=1.0),
                    location=(0.9, 3.0, 0.3))
    S.camera((-0.5, -6.0, 0.2), (0.4, 1.5, 0.15), lens=50)
    ref, own, rv = _render(scene, tmp_path)
    p, p_own = S.psnr(rv, ref), S.psnr(own, ref)
    print(f"\n[volume behind a volume] Eevee + rayvolume {p:.2f} dB, Eevee volumetrics {p_own:.2f} dB, "
          f"mean / Cycles' {rv.mean() / ref.mean():.4f}")
    assert len(scene_setup.hulls(scene)) == 2                   # separate volumes, no group
    # The back one is partly behind the front one on screen: their centres 0.15 frame apart, the
    # front one's box over half the frame wide.
    front, back = (world_to_camera_view(scene, scene.camera, bpy.data.objects[n].matrix_world.translation)
                   for n in ("Front", "Back"))
    assert back.z > front.z and (back.xy - front.xy).length < 0.2
    assert p >= 55.0                                            # measured 63.04 dB (Eevee's own 40.38)
    assert abs(rv.mean() / ref.mean() - 1.0) <= 0.005
