"""Blackbody emission from a temperature grid (Principled Volume) against a Cycles render.

Bands of constant temperature (1000 K to 15000 K) side by side in a thin, grey-absorbing slab,
seen through orthographically: each band's pixel colour in Cycles is compared with the colour the
add-on computes for it (material evaluation + the core's exact reference along the same ray)."""
import bpy
import numpy as np
from bpy_extras.object_utils import world_to_camera_view
from mathutils import Vector

import scenes as S
from addon.blender.build import grids_read
from addon.blender.shading import material_read
from addon.logic import blackbody, material_eval

TEMPS = (1000.0, 1500.0, 2500.0, 4000.0, 6500.0, 10000.0, 15000.0)
BAND, VOXEL = 8, 0.1


def _material():
    m, nt, out = S.new_material("Fire")
    pv = nt.nodes.new("ShaderNodeVolumePrincipled")
    pv.inputs["Color"].default_value = (0, 0, 0, 1)
    pv.inputs["Density"].default_value = 0.05
    pv.inputs["Blackbody Intensity"].default_value = 1.0
    pv.inputs["Temperature"].default_value = 1.0      # kelvin straight from the grid
    pv.inputs["Temperature Attribute"].default_value = "temperature"
    nt.links.new(pv.outputs[0], out.inputs["Volume"])
    return m


def test_blackbody_colour_matches_cycles(addon_on, tmp_path):
    import rayvolume_core
    scene = bpy.context.scene
    shape = (BAND * len(TEMPS), 40, 12)
    temp = np.repeat(np.array(TEMPS, np.float32), BAND)[:, None, None] * np.ones(shape, np.float32)
    path = S.write_vdb(tmp_path / "fire.vdb", {"density": np.ones(shape, np.float32), "temperature": temp},
                       voxel_size=VOXEL)
    obj = S.volume_object(path, material=_material())
    mid = np.array(shape) * VOXEL / 2
    S.camera((mid[0], -3.0, mid[2]), (mid[0], mid[1], mid[2]), ortho_scale=shape[0] * VOXEL * 1.05)
    S.render_settings(scene, "CYCLES", samples=32)
    ref = S.render_exr(scene, tmp_path / "cycles.exr")

    desc, _ = material_read.describe(obj.data.materials[0])
    data = grids_read.read(obj, bpy.context.evaluated_depsgraph_get(), material_eval.required_grids(desc))
    ext, emi, _, warn = material_eval.evaluate(desc, data["grids"], data["shape"])
    c, _ = rayvolume_core.build_exact(ext, emi, direction=(0.0, 1.0, 0.0), index_to_world=np.eye(3) * VOXEL)
    h, w, _ = ref.shape
    lo = np.array(data["origin"])
    ny = data["shape"][1]
    rows = []
    for b, t in enumerate(TEMPS):
        i = b * BAND + BAND // 2
        k = shape[2] // 2
        p = world_to_camera_view(scene, scene.camera, Vector(((i + 0.5) * VOXEL, 0.0, (k + 0.5) * VOXEL)))
        px = ref[int(p.y * h), int(p.x * w)]
        ours = c[i - lo[0], ny - 1, k - lo[2]]
        rows.append((t, px, ours))
    print("\n[blackbody] T (K): Cycles RGB | add-on RGB | largest channel error / brightest channel")
    worst = 0.0
    for t, px, ours in rows:
        # Below ~2000 K Cycles' blue is slightly negative (out of gamut); emission stays >= 0 here.
        err = float(np.abs(ours - np.maximum(px, 0.0)).max() / px.max())
        worst = max(worst, err)
        print(f"  {t:7.0f}: {np.round(px, 4)} | {np.round(ours, 4)} | {err:.4f}  "
              f"(luminance ratio {float(ours @ blackbody.LUMINANCE / (px @ blackbody.LUMINANCE)):.3f})")
    for t, px, ours in rows:
        assert abs(float(ours @ blackbody.LUMINANCE / (px @ blackbody.LUMINANCE)) - 1.0) < 0.05, t
    # Cycles 4.x draws these bands 1.5-2.2% brighter than Cycles 5.0 at the same colour (measured
    # on 4.2.23: every channel of every band by the same factor); 5.0 is the reference here.
    assert worst < (0.003 if bpy.app.version >= (5, 0, 0) else 0.025)
