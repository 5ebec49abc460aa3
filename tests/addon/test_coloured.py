"""Coloured absorption: per-channel transmittance, carried to the shaders in a second atlas image.

The grey case keeps one image (no extra texture fetches); the coloured case is compared with
Cycles (biased volume mode, step rate 0.25, linear EXR) next to Eevee's own volumetrics.
"""
import bpy
import numpy as np

import scenes as S
from addon.blender import names
from addon.blender.build import volume_update
from addon.blender.shading import node_groups
from addon.logic import material_eval

MIN_PSNR = 38.0


def _rgb_images():
    return [i for i in bpy.data.images if i.name.startswith(names.per_volume(volume_update.RGB_IMAGE, ""))]


def test_evaluate_rgb_keeps_channels_only_when_coloured():
    desc = {"output": "Out", "nodes": {
        "Out": {"type": "ShaderNodeOutputMaterial", "props": {}, "inputs": {"Volume": {"link": ["A", "Volume"]}}},
        "A": {"type": "ShaderNodeVolumeAbsorption", "props": {},
              "inputs": {"Color": {"value": [0.9, 0.5, 0.2, 1]}, "Density": {"value": 2.0}}}}}
    ext, _, col, warn = material_eval.evaluate(desc, {}, (2, 2, 2), rgb=True)
    assert col and ext.shape == (2, 2, 2, 3) and not warn
    assert np.allclose(ext[0, 0, 0], [0.2, 1.0, 1.6])
    desc["nodes"]["A"]["inputs"]["Color"]["value"] = [0.5, 0.5, 0.5, 1]
    ext, _, col, warn = material_eval.evaluate(desc, {}, (2, 2, 2), rgb=True)
    assert not col and ext.shape == (2, 2, 2) and np.allclose(ext, 1.0)


def test_grey_absorption_makes_no_second_image(addon_on, tmp_path):
    path = S.write_vdb(tmp_path / "c.vdb", {"density": S.ball(12)}, voxel_size=0.1)
    S.volume_object(path, material=S.fog_material())
    S.camera((3.0, -2.0, 1.5), (0.6, 0.6, 0.6))
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    assert _rgb_images() == []
    sampler = bpy.data.node_groups[names.per_volume("sampler", "Fog")]
    assert node_groups.RGB_OUTPUT not in sampler.interface.items_tree
    assert sum(n.bl_idname == "ShaderNodeTexImage" for n in sampler.nodes) == 8


def test_coloured_absorption_per_channel_against_cycles(addon_on, tmp_path):
    """Smoke absorbing blue most: a white card and a translucent pane inside turn orange behind it."""
    scene = bpy.context.scene
    path = S.write_vdb(tmp_path / "smoke.vdb", {"density": S.ball(32, radius=0.45, soft=0.25)}, voxel_size=0.1)
    fog = S.volume_object(path, material=S.fog_material(density=3.0, emission=(0.6, 0.6, 0.7), strength=0.3,
                                                        absorption_color=(0.9, 0.55, 0.25)))
    S.mesh_object("plane", "Card", S.emissive_material("Card", (0.9, 0.9, 0.9)),
                  location=(1.6, 1.6, 1.6), rotation=(1.1, 0.2, 0.5), scale=(2.0, 2.0, 1))
    S.mesh_object("plane", "Pane", S.emissive_material("Pane", (0.2, 0.5, 0.9), alpha=0.5),
                  location=(2.2, 1.2, 1.9), rotation=(0.3, 1.2, 0.2), scale=(1.2, 1.2, 1))
    S.camera((5.5, -2.5, 3.0), (1.6, 1.6, 1.6))
    S.render_settings(scene, "CYCLES", samples=64)
    ref = S.render_exr(scene, tmp_path / "cycles.exr")
    S.render_settings(scene, "BLENDER_EEVEE")
    own = S.render_exr(scene, tmp_path / "eevee_own.exr")
    scene.rayvolume.interpolation, scene.rayvolume.subgrid = "CUBIC", 3
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    assert [i.name for i in _rgb_images()] == [names.per_volume(volume_update.RGB_IMAGE, fog.name)]
    rv = S.render_exr(scene, tmp_path / "eevee_rayvolume.exr")
    p_own, p_rv = S.psnr(own, ref), S.psnr(rv, ref)
    bpy.ops.rayvolume.remove()
    assert _rgb_images() == []
    print(f"\n[coloured absorption] PSNR vs Cycles: Eevee + rayvolume RGB transmittance (cubic, subgrid 3) "
          f"{p_rv:.2f} dB, Eevee volumetrics (defaults) {p_own:.2f} dB")
    assert p_rv >= MIN_PSNR
    assert p_rv > p_own


def test_bake_writes_the_transmittance_sequence_too(addon_on, tmp_path):
    path = S.write_vdb(tmp_path / "c.vdb", {"density": S.ball(12)}, voxel_size=0.1)
    fog = S.volume_object(path, material=S.fog_material(absorption_color=(0.9, 0.5, 0.2)))
    S.camera((3.0, -2.0, 1.5), (0.6, 0.6, 0.6))
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    img = bpy.data.images[names.per_volume(volume_update.RGB_IMAGE, fog.name)]
    w, h = img.size
    px = np.empty(w * h * 4, np.float32)
    img.pixels.foreach_get(px)
    t = px.reshape(h, w, 4)[..., :3]
    assert t.min() < 0.9 and np.all(t[..., 0] >= t[..., 2] - 1e-6)    # blue absorbed most
    assert bpy.ops.rayvolume.bake(frame_start=1, frame_end=1, directory=str(tmp_path / "bake")) == {"FINISHED"}
    assert (tmp_path / "bake" / f"{img.name}_0001.exr").is_file()
    assert img.source == "SEQUENCE"
