"""Compare with Cycles: both renders at the requested size, a PSNR, a difference image, and the
scene's render settings put back; the difference image goes with remove()."""
import math

import bpy
import numpy as np
import pytest

import scenes as S
from addon.logic import compare
from test_setup_remove import fog_scene


def test_psnr_and_difference_are_plain_maths():
    a = np.zeros((2, 3, 3), np.float32)
    b = a.copy()
    assert compare.psnr(a, b) == math.inf
    b[0, 0, 0] = 0.1
    assert compare.psnr(a, b) == pytest.approx(10 * math.log10(1 / (0.01 / 18)))
    d = compare.difference_rgba(a, b)
    assert d.shape == (2, 3, 4) and d[0, 0, 0] == pytest.approx(1.0) and np.all(d[..., 3] == 1.0)
    with pytest.raises(ValueError, match="shape"):
        compare.psnr(a, b[:1])


def test_compare_needs_setup(addon_on, tmp_path):
    fog_scene(tmp_path)
    with pytest.raises(RuntimeError, match="Set Up first"):
        bpy.ops.rayvolume.compare_cycles()


def test_compare_with_cycles_reports_psnr_and_restores_settings(addon_on, tmp_path):
    fog_scene(tmp_path)
    scene = bpy.context.scene
    S.render_settings(scene, "BLENDER_EEVEE")
    if hasattr(scene.eevee, "use_shadows"):
        scene.eevee.use_shadows = False     # software OpenGL: the shadow pass alone takes minutes
    scene.render.resolution_x, scene.render.resolution_y = 320, 180
    scene.render.filepath = "//keep_me_"
    before = (scene.render.engine, scene.render.resolution_x, scene.render.resolution_y, scene.render.filepath,
              scene.cycles.samples)
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    assert bpy.ops.rayvolume.compare_cycles(width=48, samples=16) == {"FINISHED"}
    after = (scene.render.engine, scene.render.resolution_x, scene.render.resolution_y, scene.render.filepath,
             scene.cycles.samples)
    assert after == before
    value = scene.rayvolume.compare_psnr
    print(f"[compare] Eevee + rayvolume vs Cycles at 48x27: {value:.1f} dB")
    assert 25.0 < value < 999.0
    img = bpy.data.images["RV_compare_difference"]
    assert tuple(img.size) == (48, 27)
    assert bpy.ops.rayvolume.remove() == {"FINISHED"}
    assert "RV_compare_difference" not in bpy.data.images
