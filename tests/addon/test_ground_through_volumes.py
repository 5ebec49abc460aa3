"""One mesh through several separate volumes (a ground under fog patches, smoke columns over one
street), against Cycles: the mesh composites every volume in front of it and receives the sun
shadow of every volume between it and the sun (docs/method.md, section 6 "Surfaces").

The volumes share one material and one grid; their boxes do not overlap, so they stay separate
volumes (not one overlap group). 160x90, Cycles as in test_renders.py.
"""
import bpy
import numpy as np

import scenes as S
from addon.blender import scene_setup
from addon.blender.shading import wrap_materials
from test_lighting import cloud_material, diffuse_material, light, single_scattering

W, H = 160, 90
N_LIT = 2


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


def test_ground_through_two_separate_volumes(addon_on, tmp_path):
    scene = bpy.context.scene
    vols = _volumes(tmp_path, 2, S.fog_material(density=1.5, emission=(0.8, 0.7, 0.6), strength=0.8))
    ground = S.mesh_object("plane", "Ground", S.emissive_material("Ground", (0.3, 0.35, 0.25)),
                           location=(0, 0, 0.7), scale=(80, 80, 1))
    S.camera((0.0, -7.2, 2.6), (0, 0.3, 0.8), lens=35)
    ref, own, rv = _render(scene, tmp_path)
    p, p_own = S.psnr(rv, ref), S.psnr(own, ref)
    print(f"\n[ground through 2 volumes] Eevee + rayvolume {p:.2f} dB, Eevee volumetrics {p_own:.2f} dB, "
          f"mean / Cycles' {rv.mean() / ref.mean():.4f}")
    assert len(scene_setup.hulls(scene)) == 2                   # two separate volumes, no group
    mat = ground.material_slots[0].material
    assert {n.node_tree.name for n in wrap_materials.composite_nodes(mat)} == \
        {f"RV_composite_{v.name}" for v in vols}
    assert p >= 48.0
    assert abs(rv.mean() / ref.mean() - 1.0) <= 0.005
    # Remove takes every composite out and restores the material.
    bpy.ops.rayvolume.remove()
    assert not wrap_materials.is_wrapped(mat)
    assert not any(n.get("rayvolume") is not None or n.name.startswith("RV_") for n in mat.node_tree.nodes)


def test_ground_through_two_squashed_volumes_lit_by_a_sun(addon_on, tmp_path):
    """Two squashed clouds over one diffuse ground under a sun: each casts its shadow on it.
    (Two, not five: each composite on the ground adds its samplers to one shader, and Mesa's
    software OpenGL takes minutes to compile three or more lit ones; docs/method.md, section 9.)"""
    scene = bpy.context.scene
    _volumes(tmp_path, N_LIT, cloud_material(density=3.0), scale=(1.0, 1.0, 0.7))
    S.mesh_object("plane", "Ground", diffuse_material("Ground", (0.8, 0.8, 0.8)),
                  location=(0, 0, 0.7), scale=(80, 80, 1))
    light("SUN", "Sun", (0.6, -2.0, 9.0), target=(0.3, 0.5, 0.0), energy=2.5)
    S.camera((0.0, -9.0, 3.6), (0, 0.6, 0.6), lens=35)
    ref, own, rv = _render(scene, tmp_path, lit=True)
    p, p_own = S.psnr(rv, ref), S.psnr(own, ref)
    print(f"\n[ground through {N_LIT} lit volumes] Eevee + rayvolume {p:.2f} dB, Eevee volumetrics {p_own:.2f} dB, "
          f"mean / Cycles' {rv.mean() / ref.mean():.4f}")
    assert p >= 40.0
    assert p > p_own + 3.0
    # The shadows: ground that Eevee's own volumetrics leave sunlit but Cycles darkens. The two
    # clouds stand left and right of the view's centre, so each half of the picture holds one
    # cloud's shadow, and the add-on must match Cycles in both.
    lit = own.mean(-1) > 0.5
    shade = lit & (ref.mean(-1) < 0.75 * own.mean(-1))
    halves = [int(shade[:, :W // 2].sum()), int(shade[:, W // 2:].sum())]
    err = np.abs(rv.mean(-1)[shade] - ref.mean(-1)[shade])
    print(f"[ground through {N_LIT} lit volumes] shadowed ground pixels {halves} (left, right half), "
          f"largest error {err.max() if err.size else 0:.3f}")
    assert min(halves) >= 10
    assert err.max() < 0.05
