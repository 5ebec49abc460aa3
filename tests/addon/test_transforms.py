"""Volume objects under every kind of object transform, and every volume source, against Cycles.

Blender's renderers scale a volume's density and emission by 1 / |M (1,1,1)/sqrt 3| for the
object's linear part M (docs/method.md, "Object transforms"); the add-on must follow for any
affine transform: uniform and non-uniform scale, mirroring, rotation, a scaled parent (shear),
animated scale. One scene, one material, the transforms switched in turn, so Eevee compiles once.
Cycles as in test_renders.py (biased, step rate 0.25, linear EXR); 96x54.
"""
import math
import os

import bpy
import numpy as np
from mathutils import Matrix

import scenes as S
from addon.blender.build import grids_read, volume_update

W, H = 96, 54
MIN_PSNR = 48.0
MEAN_TOLERANCE = 0.005      # image mean within 0.5% of Cycles'


def _cycles(scene, path, samples=64):
    S.render_settings(scene, "CYCLES", W, H, samples=samples)
    return S.render_exr(scene, path)


def _eevee(scene, path):
    S.render_settings(scene, "BLENDER_EEVEE", W, H)
    return S.render_exr(scene, path)


def _volume_psnr(rv, ref):
    """PSNR over the pixels the volume covers (Cycles' picture not black): the accuracy per pixel,
    whatever the volume's size on screen. The whole image's PSNR also falls with the number of
    pixels covered: a volume twice as wide on screen with the same error per pixel scores 3 dB less."""
    covered = ref.max(-1) > 1e-3
    return 10.0 * np.log10(1.0 / float(((rv - ref) ** 2)[covered].mean()))


def _check(label, rv, ref, rows):
    p, ratio, pv = S.psnr(rv, ref), float(rv.mean() / ref.mean()), _volume_psnr(rv, ref)
    rows.append((label, p, ratio, pv))
    print(f"[transforms] {label:28s} {p:6.2f} dB vs Cycles ({pv:6.2f} dB on the volume's pixels, "
          f"{(ref.max(-1) > 1e-3).mean():.2f} of the image), image mean / Cycles' {ratio:.4f}")
    return p, ratio


def test_scaled_rotated_mirrored_parented_and_sheared_volumes(addon_on, tmp_path):
    scene = bpy.context.scene
    # 41 voxels about the origin: mirroring maps the grid onto itself, so its picture must equal
    # the unmirrored one (an even count would shift it by a voxel, another picture).
    path = S.write_vdb(tmp_path / "blob.vdb", {"density": S.ball(41, radius=0.45, soft=0.3)}, voxel_size=0.1,
                       ijk=(-20, -20, -20))
    fog = S.volume_object(path, material=S.fog_material(density=1.5, emission=(0.8, 0.7, 0.6), strength=0.8))
    S.camera((7.0, -9.0, 5.0), (0, 0, 0), lens=50)
    parent = bpy.data.objects.new("Parent", None)
    scene.collection.objects.link(parent)
    cases = [
        ("none", {}),
        ("mirrored (-1, 1, 1)", dict(scale=(-1, 1, 1))),
        ("uniform 0.6", dict(scale=(0.6, 0.6, 0.6))),
        ("(1, 1, 0.6)", dict(scale=(1, 1, 0.6))),
        ("rotated, (1.4, 0.7, 1)", dict(rotation=(0.4, 0.2, 0.9), scale=(1.4, 0.7, 1))),
        ("parent (2, 2, 0.5)", dict(parent_scale=(2, 2, 0.5))),
        ("own scale (2, 2, 0.5)", dict(scale=(2, 2, 0.5))),
        ("rotated in a scaled parent", dict(rotation=(0.3, 0.5, 0.0), parent_scale=(2, 1, 0.5),
                                            parent_rotation=(0, 0, 0.7))),
        # volume data in world space (render.space 'WORLD'): no density scale, in both engines
        ("world space, uniform 0.6", dict(scale=(0.6, 0.6, 0.6), space="WORLD")),
    ]
    scene.rayvolume.interpolation, scene.rayvolume.subgrid = "CUBIC", 3
    S.render_settings(scene, "BLENDER_EEVEE", W, H)
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    rows, images = [], {}
    for label, c in cases:
        fog.parent = None
        fog.matrix_world = Matrix.Identity(4)
        fog.rotation_euler, fog.scale = c.get("rotation", (0, 0, 0)), c.get("scale", (1, 1, 1))
        fog.data.render.space = c.get("space", "OBJECT")
        if "parent_scale" in c:
            parent.scale, parent.rotation_euler = c["parent_scale"], c.get("parent_rotation", (0, 0, 0))
            fog.parent = parent
        bpy.context.view_layer.update()
        ref = _cycles(scene, tmp_path / "cycles.exr")
        images[label] = rv = _eevee(scene, tmp_path / "rv.exr")
        _check(label, rv, ref, rows)
    psnr = {label: p for label, p, _, _ in rows}
    on_volume = {label: pv for label, _, _, pv in rows}
    for label, p, ratio, _ in rows:
        assert p >= MIN_PSNR, label
        assert abs(ratio - 1.0) <= MEAN_TOLERANCE, label
    # No transform costs accuracy (Cycles' own noise at 64 samples is 77 dB here, far below these
    # differences). At one resolution the error depends on the volume's size on screen, and each
    # PSNR leans one way: the whole image's counts the pixels that err (a volume twice as wide on
    # screen scores 3 dB less for the same error per pixel), the volume's own pixels' the voxels
    # per pixel (a smaller volume scores less). So the whole image for the transforms that keep or
    # shrink the volume on screen, its own pixels for those that grow it.
    for label in ("mirrored (-1, 1, 1)", "uniform 0.6", "(1, 1, 0.6)", "rotated, (1.4, 0.7, 1)",
                  "rotated in a scaled parent", "world space, uniform 0.6"):
        assert psnr[label] >= psnr["none"] - 1.0, label
    for label in ("parent (2, 2, 0.5)", "own scale (2, 2, 0.5)"):
        assert on_volume[label] >= on_volume["none"] - 1.0, label
    if grids_read.RENDER_INDEX_OFFSET == 0.0:
        # The blob is symmetric about the object's origin: mirrored, it is the same picture. Not on
        # Blender 4.x, whose renderers place voxels half a voxel along +index, so mirroring moves
        # the blob by a voxel there (Cycles too; the PSNRs above hold on both).
        assert S.psnr(images["mirrored (-1, 1, 1)"], images["none"]) >= 90.0
    # A scaled parent is its scale on the object itself.
    assert S.psnr(images["parent (2, 2, 0.5)"], images["own scale (2, 2, 0.5)"]) >= 90.0

    # Animated scale: the frame handler rebuilds with each frame's density scale.
    fog.parent = None
    fog.data.render.space = "OBJECT"
    fog.matrix_world = Matrix.Identity(4)
    for frame, s in ((1, (1.0, 1.0, 1.0)), (2, (0.5, 0.8, 0.6))):
        fog.scale = s
        fog.keyframe_insert("scale", frame=frame)
    refs = []
    for frame in (1, 2):
        scene.frame_set(frame)
        refs.append(_cycles(scene, tmp_path / f"cycles_{frame}.exr"))
    scene.frame_start, scene.frame_end = 1, 2
    S.render_settings(scene, "BLENDER_EEVEE", W, H)
    scene.render.filepath = str(tmp_path / "anim_")
    bpy.ops.render.render(animation=True)
    for frame, ref in zip((1, 2), refs):
        rv = S.read_exr(str(tmp_path / f"anim_{frame:04d}.exr"))
        p, ratio = _check(f"animated scale, frame {frame}", rv, ref, rows)
        assert p >= MIN_PSNR and abs(ratio - 1.0) <= MEAN_TOLERANCE
    assert S.psnr(refs[0], refs[1]) < 40.0        # the two frames really differ
