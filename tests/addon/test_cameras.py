"""Camera and output settings users bring, against Cycles (../shared/SCENE-VARIETY.md, "Cameras and
output"): lens shift, a vertical sensor fit on a portrait frame, non-square pixels, very wide and
very long lenses, a render border, and film transparent (the alpha channel). The add-on's lattice
follows the camera's own view frame (camera_math), so each of these must draw the same picture as
Cycles. One scene, one material: Eevee compiles once. 96x54 (54x96 for the portrait frame).
"""
import bpy

import scenes as S

W, H = 96, 54
MIN_PSNR = 55.0             # measured 63.1-69.3 dB (2026-12-23)
MEAN_TOLERANCE = 0.005


def _reset(scene, cam):
    cam.data.shift_x = cam.data.shift_y = 0.0
    cam.data.sensor_fit, cam.data.lens = "AUTO", 50.0
    scene.render.pixel_aspect_x = 1.0
    scene.render.use_border, scene.render.use_crop_to_border = False, False


def _render(scene, engine, path, size, alpha=False):
    S.render_settings(scene, engine, *size)
    if alpha:
        scene.render.film_transparent = True
        scene.render.image_settings.color_mode = "RGBA"
    return S.render_exr(scene, path, channels=4 if alpha else 3)


def test_camera_and_output_settings_render_like_cycles(addon_on, tmp_path):
    scene = bpy.context.scene
    path = S.write_vdb(tmp_path / "blob.vdb", {"density": S.ball(41, radius=0.45, soft=0.3)}, voxel_size=0.1,
                       ijk=(-20, -20, -20))
    S.volume_object(path, material=S.fog_material(density=1.5, emission=(0.8, 0.7, 0.6), strength=0.8))
    S.mesh_object("cube", "Box", S.emissive_material("Box", (0.2, 0.5, 0.3)), location=(0.5, 0.3, 0.2),
                  scale=(0.3, 0.3, 0.3))
    cam = S.camera((7.0, -9.0, 5.0), (0, 0, 0), lens=50)
    S.render_settings(scene, "BLENDER_EEVEE", W, H)
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}

    def border():
        r = scene.render
        r.use_border, r.use_crop_to_border = True, False
        r.border_min_x, r.border_max_x, r.border_min_y, r.border_max_y = 0.3, 0.8, 0.2, 0.7

    cases = [
        ("lens shift (0.2, -0.1)", lambda: (setattr(cam.data, "shift_x", 0.2), setattr(cam.data, "shift_y", -0.1)),
         (W, H)),
        ("vertical sensor fit, portrait", lambda: setattr(cam.data, "sensor_fit", "VERTICAL"), (H, W)),
        ("pixel aspect 2:1", lambda: setattr(scene.render, "pixel_aspect_x", 2.0), (W, H)),
        ("14 mm lens", lambda: setattr(cam.data, "lens", 14.0), (W, H)),
        ("300 mm lens", lambda: setattr(cam.data, "lens", 300.0), (W, H)),
        ("render border", border, (W, H)),
    ]
    for label, apply, size in cases:
        _reset(scene, cam)
        apply()
        ref = _render(scene, "CYCLES", tmp_path / "cycles.exr", size)
        rv = _render(scene, "BLENDER_EEVEE", tmp_path / "rv.exr", size)
        p, ratio = S.psnr(rv, ref), float(rv.mean() / ref.mean())
        print(f"[cameras] {label:30s} {p:6.2f} dB vs Cycles, image mean / Cycles' {ratio:.4f}")
        assert p >= MIN_PSNR, label
        assert abs(ratio - 1.0) <= MEAN_TOLERANCE, label
        if label == "render border":    # only the border is rendered: the rest stays black in both
            assert rv[:int(0.25 * H)].max() == 0.0 and ref[:int(0.25 * H)].max() == 0.0

    # Film transparent: the alpha is 1 - t of the fog (and 1 on the box), as Cycles has it.
    _reset(scene, cam)
    ref = _render(scene, "CYCLES", tmp_path / "cycles_a.exr", (W, H), alpha=True)
    rv = _render(scene, "BLENDER_EEVEE", tmp_path / "rv_a.exr", (W, H), alpha=True)
    p_alpha, p_rgb = S.psnr(rv[..., 3:], ref[..., 3:]), S.psnr(rv[..., :3], ref[..., :3])
    print(f"[cameras] film transparent: alpha {p_alpha:.2f} dB, colour {p_rgb:.2f} dB vs Cycles, "
          f"alpha mean {rv[..., 3].mean():.4f} / Cycles' {ref[..., 3].mean():.4f}")
    assert 0.05 < ref[..., 3].mean() < 0.5                    # some of the picture really is see-through
    assert p_alpha >= 40.0 and p_rgb >= MIN_PSNR             # measured 45.6 and 65.3 dB
    assert abs(rv[..., 3].mean() / ref[..., 3].mean() - 1.0) <= MEAN_TOLERANCE
