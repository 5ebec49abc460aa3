"""Lit volumes: single scattering from the scene's lights, and the sun's volume shadow on meshes.

Against Cycles with single scattering only (volume_bounces = 0, no diffuse/glossy bounces, biased
volume ray marching at step rate 0.25, linear EXR), next to Eevee's own volumetrics at default
settings on the same frame. The renders share one Principled Volume material (Eevee compiles it
once) and are 160x90.
"""
import math

import bpy
import numpy as np

import scenes as S
from addon.blender import state

MIN_PSNR = 35.0


def cloud_material(name="Cloud", density=2.0, anisotropy=0.3, color=(0.8, 0.8, 0.8)):
    """Principled Volume: the artist's default cloud shader (scattering colour x density grid).

    The grid comes in through an Attribute node: with bpy 5.0.1 Cycles rendered nothing from a
    Principled Volume whose grid was named only in its Density Attribute field (checked)."""
    m, nt, out = S.new_material(name)
    pv = nt.nodes.new("ShaderNodeVolumePrincipled")
    pv.inputs["Color"].default_value = (*color, 1)
    pv.inputs["Density Attribute"].default_value = ""
    pv.inputs["Anisotropy"].default_value = anisotropy
    attr = nt.nodes.new("ShaderNodeAttribute")
    attr.attribute_name = "density"
    mul = nt.nodes.new("ShaderNodeMath")
    mul.operation = "MULTIPLY"
    mul.inputs[1].default_value = density
    nt.links.new(attr.outputs["Fac"], mul.inputs[0])
    nt.links.new(mul.outputs[0], pv.inputs["Density"])
    nt.links.new(pv.outputs[0], out.inputs["Volume"])
    return m


def diffuse_material(name, color):
    m, nt, out = S.new_material(name)
    d = nt.nodes.new("ShaderNodeBsdfDiffuse")
    d.inputs["Color"].default_value = (*color, 1)
    nt.links.new(d.outputs[0], out.inputs["Surface"])
    return m


def light(kind, name, location, target=None, energy=1.0, color=(1, 1, 1), radius=0.0):
    d = bpy.data.lights.new(name, kind)
    d.energy = energy
    d.color = color
    if kind == "SUN":
        d.angle = 0.0               # a delta sun in both engines
    else:
        d.shadow_soft_size = radius     # 0: a point light
    ob = bpy.data.objects.new(name, d)
    bpy.context.scene.collection.objects.link(ob)
    ob.location = location
    ob.visible_camera = False       # Cycles would show a light with a radius; Eevee never does
    if target is not None:
        S.look_at(ob, target)       # lights shine along their -Z, like cameras look
    return ob


def single_scattering(scene):
    """volume_bounces = 0: light sampled at the first scattering vertex only (checked: 1 adds a
    second scattering vertex, which fills the cloud's shadowed side)."""
    c = scene.cycles
    c.volume_bounces = 0
    c.diffuse_bounces = c.glossy_bounces = c.transmission_bounces = 0


def _compare(scene, tmp_path, label, samples=64):
    S.render_settings(scene, "CYCLES", samples=samples)
    single_scattering(scene)
    ref = S.render_exr(scene, tmp_path / "cycles.exr")
    S.render_settings(scene, "BLENDER_EEVEE")
    own = S.render_exr(scene, tmp_path / "eevee_own.exr")
    scene.rayvolume.interpolation, scene.rayvolume.subgrid = "CUBIC", 3
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    rv = S.render_exr(scene, tmp_path / "eevee_rayvolume.exr")
    p_own, p_rv = S.psnr(own, ref), S.psnr(rv, ref)
    print(f"\n[{label}] PSNR vs Cycles (single scattering): Eevee + rayvolume {p_rv:.2f} dB, "
          f"Eevee volumetrics (defaults) {p_own:.2f} dB; mean Cycles {ref.mean():.3f}, "
          f"rayvolume {rv.mean():.3f}, Eevee {own.mean():.3f}")
    assert p_rv >= MIN_PSNR
    assert p_rv > p_own
    return ref, rv, own


def test_cloud_lit_by_a_sun_from_the_side(addon_on, tmp_path):
    path = S.write_vdb(tmp_path / "cloud.vdb", {"density": S.ball(32, radius=0.45, soft=0.3)}, voxel_size=0.1)
    S.volume_object(path, material=cloud_material())
    light("SUN", "Sun", (6.0, 1.6, 2.2), target=(1.6, 1.6, 1.6), energy=12.0)
    S.camera((1.6, -4.5, 2.2), (1.6, 1.6, 1.6))
    scene = bpy.context.scene
    _compare(scene, tmp_path, "cloud lit by a sun from the side")
    assert state.of_volume(bpy.context.scene, bpy.data.objects["Fog"]).light_stats[0]["status"] in ("built", "cached")
    # A camera move rebuilds the eye pass only: the sun's transmittance is reused.
    n_light, n_eye = state.of_scene(bpy.context.scene).light_build_count, state.of_scene(bpy.context.scene).build_count
    scene.camera.location = (0.5, -4.0, 3.0)
    S.look_at(scene.camera, (1.6, 1.6, 1.6))
    bpy.context.view_layer.update()
    assert state.of_scene(bpy.context.scene).build_count == n_eye + 1
    assert state.of_scene(bpy.context.scene).light_build_count == n_light


def column(shape=(24, 24, 40), radius=0.3):
    """A smoke column along z: soft disc profile in x, y, thinning towards the top."""
    x = (np.arange(shape[0]) + 0.5) / shape[0] - 0.5
    y = (np.arange(shape[1]) + 0.5) / shape[1] - 0.5
    z = (np.arange(shape[2]) + 0.5) / shape[2]
    r = np.sqrt(x[:, None] ** 2 + y[None, :] ** 2)
    disc = np.clip((0.45 - r) / 0.2, 0.0, 1.0)
    prof = np.clip(1.1 - 0.7 * z, 0.0, 1.0) * np.clip(z / 0.08, 0.0, 1.0)
    return (disc[:, :, None] * prof[None, None, :]).astype(np.float32)


def test_smoke_column_lit_by_a_point_light_inside_it(addon_on, tmp_path):
    path = S.write_vdb(tmp_path / "smoke.vdb", {"density": column()}, voxel_size=0.1)
    # Forward scattering (g = 0.5) on a light inside the medium: every eye-to-light angle occurs,
    # so the phase function's sign convention is tested too.
    S.volume_object(path, material=cloud_material("Smoke", density=3.0, anisotropy=0.5))
    # A bulb of radius 0.2 (two voxels) with Blender's default soft falloff: a radius-0 point
    # light's 1 / b peak along rays passing within a pixel of it has no voxel-scale form.
    light("POINT", "Bulb", (1.2, 1.3, 1.6), energy=40.0, radius=0.2)
    S.camera((1.2, -3.2, 2.0), (1.2, 1.2, 1.9))
    _compare(bpy.context.scene, tmp_path, "smoke column lit by a point light inside it")


def test_smoke_column_lit_by_a_spot_from_below(addon_on, tmp_path):
    """A spot's cone (size 50 deg, blend 0.3) cutting across the column: cone edge, blend and the
    spot's intensity convention against Cycles."""
    path = S.write_vdb(tmp_path / "smoke.vdb", {"density": column()}, voxel_size=0.1)
    S.volume_object(path, material=cloud_material("Smoke", density=3.0, anisotropy=0.5))
    spot = light("SPOT", "Spot", (2.6, 0.2, 0.2), target=(1.2, 1.2, 2.2), energy=600.0)
    spot.data.spot_size = math.radians(50.0)
    spot.data.spot_blend = 0.3
    S.camera((1.2, -3.2, 2.0), (1.2, 1.2, 1.9))
    _compare(bpy.context.scene, tmp_path, "smoke column lit by a spot from below")


def test_mesh_under_a_cloud_in_its_shadow(addon_on, tmp_path):
    scene = bpy.context.scene
    path = S.write_vdb(tmp_path / "cloud.vdb", {"density": S.ball(32, radius=0.45, soft=0.3)}, voxel_size=0.1)
    S.volume_object(path, material=cloud_material(density=3.0), location=(0.0, 0.0, 1.6))
    S.mesh_object("plane", "Ground", diffuse_material("Ground", (0.8, 0.8, 0.8)),
                  location=(1.6, 1.6, 0.0), scale=(9.0, 9.0, 1.0))
    light("SUN", "Sun", (0.6, 0.0, 9.0), target=(1.6, 1.8, 0.0), energy=2.5)
    S.camera((1.6, -5.5, 4.5), (1.6, 1.8, 1.0))
    ref, rv, own = _compare(scene, tmp_path, "mesh under a cloud, in its shadow")
    # The shadow itself: ground that Eevee's own volumetrics leave sunlit (no volume shadow on
    # surfaces) is dark in Cycles, and the add-on matches it there.
    lit = own.mean(-1) > 0.5
    r, a = ref.mean(-1)[lit], rv.mean(-1)[lit]
    shade = r < 0.1
    print(f"[mesh under a cloud] shadowed ground pixels: {int(shade.sum())}, Cycles mean {r[shade].mean():.3f}, "
          f"rayvolume {a[shade].mean():.3f}, Eevee volumetrics {own.mean(-1)[lit][shade].mean():.3f}")
    assert shade.sum() >= 20
    assert np.abs(a[shade] - r[shade]).max() < 0.05
