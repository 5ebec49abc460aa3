"""Sample 1, the main demo: a camera flies into ground fog and on between simple trees (paper Fig. 13)."""
import math

import numpy as np

from . import fields, materials, objects, render_settings
from .vdb_io import write_vdb

STEM = "fog_trees"
SHAPE = (64, 64, 16)       # voxels
VOXEL = 0.375              # m: the grid covers 24 x 24 x 6 m
ORIGIN = (-12.0, -12.0, -0.5)  # the ground (z = 0) lies inside the grid, not on its boundary
FRAMES = 50  # 1 + 7 * 7: the demo's default 8 frames, evenly stepped, end on the last one

README = """
Fog among trees: a fly-through (after Kajihara 2002, Fig. 13).

The camera starts outside a bank of ground fog, flies into it and on between simple trees
(cylinder trunks, icosphere crowns), with the eye inside the volume for most of the shot.
All surfaces share one self-lit material coloured by Object > Color (one shader for Eevee to compile).
The fog is one Volume object (fog_trees.vdb, 64 x 64 x 16 voxels of 0.375 m, grid 'density')
with an emission-absorption material: Volume Absorption (black) + Emission, both scaled by the
density grid. Surfaces are self-lit (Emission shaders), so no lights are needed and Eevee and Cycles
shade them alike. The ray-volume must be rebuilt every frame because the eye moves.
Render: Eevee with the rayvolume add-on (bpy.ops.rayvolume.setup()), or Cycles as the reference.
"""


def fog_density():
    x, y, z = fields.coords(SHAPE)
    height_m = z * SHAPE[2] * VOXEL + ORIGIN[2]
    layer = np.exp(-np.clip(height_m, 0.0, None) / 1.3)          # thins out with height
    lumps = 0.35 + 0.65 * fields.fractal_noise(SHAPE, 14.0, seed=11)
    return (0.14 * layer * lumps * fields.edge_fade(SHAPE, 0.06, keep_bottom=True)).astype(np.float32)


def tree_positions(rng, count=26):
    """Random trees in the grid's area, kept 1.3 m clear of the camera's path (the line y = 0.3 x / 8)."""
    spots = []
    while len(spots) < count:
        x, y = rng.uniform(-9.0, 9.0, size=2)
        if abs(y - 0.3 * x / 8.0) > 1.3 and all(math.dist((x, y), s) > 1.6 for s in spots):
            spots.append((float(x), float(y)))
    return spots


def build(folder):
    vdb = write_vdb(folder / f"{STEM}.vdb", {"density": fog_density()}, VOXEL)
    fog = materials.volume_material("Fog", absorption=1.0, emission_color=(0.85, 0.87, 0.9), emission=1.0)
    objects.volume_object("Fog", vdb, fog, location=ORIGIN)

    # One self-lit material coloured per object: every material inside the fog becomes an Eevee shader
    # carrying the ray-volume sampler, and each costs tens of seconds to compile with software OpenGL.
    selflit = materials.surface_material("SelfLit", (0.5, 0.5, 0.5), object_color=True)
    greens = [(0.05, 0.22, 0.06), (0.10, 0.28, 0.05), (0.04, 0.17, 0.09)]
    ground = objects.primitive("plane", "Ground", selflit, location=(0, 0, 0), scale=(60.0, 60.0, 1))  # to the horizon
    ground.color = (0.06, 0.09, 0.04, 1.0)
    rng = np.random.default_rng(5)
    for i, (x, y) in enumerate(tree_positions(rng)):
        h = float(rng.uniform(2.2, 3.4))
        trunk = objects.primitive("cylinder", f"Trunk{i}", selflit, location=(x, y, h / 2),
                                  scale=(0.16, 0.16, h / 2), vertices=12)
        trunk.color = (0.16, 0.09, 0.05, 1.0)
        r = float(rng.uniform(0.8, 1.3))
        crown = objects.primitive("ico", f"Crown{i}", selflit, location=(x, y, h + 0.5 * r),
                                  scale=(r, r, 1.2 * r), subdivisions=2)
        crown.color = (*greens[i % 3], 1.0)

    cam = objects.camera("FlyCam", (-14.0, -0.5, 1.7), lens=24.0, clip=(0.1, 100.0))
    xs = np.linspace(-14.0, 0.0, 4)  # ends mid-forest
    objects.keyframes(cam, [1, 17, 33, FRAMES], [(x, 0.3 * x / 8.0, 1.7 - 0.1 * k) for k, x in enumerate(xs)],
                      targets=[(x + 6.0, 0.3 * (x + 6.0) / 8.0 + 0.4 * math.sin(k) + (1.5 if k == 3 else 0.0), 1.3)
                               for k, x in enumerate(xs)])  # the last key turns left, to end among trees
    objects.world((0.32, 0.42, 0.58))
    objects.readme(README)
    render_settings.apply(objects.bpy.context.scene, frame_end=FRAMES)
