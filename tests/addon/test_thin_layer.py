"""A thin fog layer seen edge-on, the camera moving slowly past it: no flicker.

Each frame is compared with its own Cycles frame, and the frame-to-frame change of the add-on's
images with the frame-to-frame change of Cycles' images (a flickering layer changes much more
between frames than the scene does). Measured (cubic, sub-grid 1, 160x90): 36.7-37.2 dB per
frame; mean frame change 0.0063-0.0073 against Cycles' 0.0068-0.0070; the changes match Cycles'
to 40.8-41.2 dB, so the remaining error is a steady bias, not flicker."""
import bpy
import numpy as np

import scenes as S

FRAMES = (1, 2, 3, 4)


def test_thin_layer_edge_on_does_not_flicker(addon_on, tmp_path):
    scene = bpy.context.scene
    dens = np.zeros((40, 40, 2), np.float32)       # two voxels thick (0.2 m), 4 m wide
    x = (np.arange(40) + 0.5) / 40
    dens[:] = (0.7 + 0.3 * np.sin(9 * x))[:, None, None]
    path = S.write_vdb(tmp_path / "layer.vdb", {"density": dens}, voxel_size=0.1)
    S.volume_object(path, material=S.fog_material(density=4.0, emission=(0.9, 0.85, 0.8), strength=2.0))
    S.mesh_object("plane", "Backdrop", S.emissive_material("Backdrop", (0.1, 0.15, 0.3)),
                  location=(2.0, 6.0, 0.1), rotation=(1.5708, 0, 0), scale=(12, 4, 1))
    cam = S.camera((2.0, -2.5, 0.1), (2.0, 4.0, 0.1))
    # Slowly up through the layer's plane (0.2 voxel a frame) and sideways: edge-on all along.
    for f in FRAMES:
        cam.location = (2.0 + 0.03 * f, -2.5, 0.07 + 0.02 * f)
        S.look_at(cam, (2.0 + 0.03 * f, 4.0, 0.07 + 0.02 * f))
        cam.keyframe_insert("location", frame=f)
        cam.keyframe_insert("rotation_euler", frame=f)
    scene.frame_start, scene.frame_end = FRAMES[0], FRAMES[-1]
    S.render_settings(scene, "CYCLES", samples=64)
    refs = []
    for f in FRAMES:
        scene.frame_set(f)
        refs.append(S.render_exr(scene, tmp_path / f"cycles_{f}.exr"))
    scene.frame_set(FRAMES[0])
    # Quality = Auto keeps one method over these frames (a switch would be a flicker of its own) ...
    from addon.blender import state
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    chosen = set()
    for f in FRAMES:
        scene.frame_set(f)
        ch = state.of_volume(scene, bpy.data.objects["Fog"]).choice
        chosen.add((ch.interpolation, ch.subgrid, ch.resolution_scale))
    assert len(chosen) == 1, chosen
    # ... and the render check below is the one this test was written for: cubic, no sub-grid,
    # whose error is a steady bias (the sub-grid's is too small to show that).
    scene.rayvolume.quality = "CUSTOM"
    scene.frame_set(FRAMES[0])
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    S.render_settings(scene, "BLENDER_EEVEE")
    scene.render.filepath = str(tmp_path / "rv_")
    bpy.ops.render.render(animation=True)
    imgs = [S.read_exr(str(tmp_path / f"rv_{f:04d}.exr")) for f in FRAMES]
    p = [S.psnr(a, r) for a, r in zip(imgs, refs)]
    d_rv = [float(np.abs(b - a).mean()) for a, b in zip(imgs, imgs[1:])]
    d_cy = [float(np.abs(b - a).mean()) for a, b in zip(refs, refs[1:])]
    # How well the add-on's frame-to-frame change tracks Cycles' (PSNR of the differences).
    p_d = [S.psnr(b - a, d - c) for a, b, c, d in zip(imgs, imgs[1:], refs, refs[1:])]
    print("\n[thin layer edge-on] PSNR vs Cycles per frame: " + ", ".join(f"{v:.2f}" for v in p) + " dB")
    print("[thin layer edge-on] mean |frame change|: add-on " + ", ".join(f"{v:.5f}" for v in d_rv)
          + "; Cycles " + ", ".join(f"{v:.5f}" for v in d_cy))
    print("[thin layer edge-on] frame changes vs Cycles' changes: " + ", ".join(f"{v:.2f}" for v in p_d) + " dB")
    assert min(p) >= 35.0
    # No flicker: the add-on changes between frames about as much as Cycles does ...
    assert all(r < 1.5 * c + 1e-4 for r, c in zip(d_rv, d_cy))
    # ... and its error against Cycles is a steady bias (the wavefront's light diffusion across the
    # thin layer), not noise: its change between frames is smaller than the error itself.
    assert min(p_d) > max(p) + 1.0
