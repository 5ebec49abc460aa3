"""Sample 4: a translucent instrument inserted into a tissue-like volume (surgical-simulator shot)."""
import math

import numpy as np

from . import fields, materials, objects, render_settings
from .vdb_io import write_vdb

SHAPE, VOXEL, ORIGIN = (48, 48, 48), 0.05, (-1.2, -1.2, -1.2)   # a 2.4 m block (units are arbitrary)
FRAMES = 24

README = """
A translucent instrument inserted into tissue (a surgical-simulator shot).

The tissue is one Volume object (tissue.vdb, 48^3 voxels): a dense skin layer on top, softer tissue
below with lumpy structure ('density' grid), reddish emission-absorption material. A translucent
needle (shaft and tip, alpha 0.6, Eevee blend mode 'Blended') is pushed in over 24 frames towards an
opaque yellow lesion inside the block: opaque and translucent surfaces inside the volume, composited
with the paper's formula (3).
"""


def tissue_density():
    x, y, z = fields.coords(SHAPE)
    n = fields.fractal_noise(SHAPE, 10.0, seed=41)
    skin = fields.smoothstep(0.86, 0.9, z) * (1.0 - fields.smoothstep(0.94, 0.98, z))
    body = 1.0 - fields.smoothstep(0.88, 0.92, z)
    d = 4.0 * skin + 0.8 * body * (0.3 + 0.7 * n ** 2)
    return (d * fields.edge_fade(SHAPE, 0.05)).astype(np.float32)


def build(folder):
    vdb = write_vdb(folder / "tissue.vdb", {"density": tissue_density()}, VOXEL)
    tissue = materials.volume_material("Tissue", absorption=1.0, emission_color=(0.85, 0.35, 0.3), emission=0.9)
    objects.volume_object("Tissue", vdb, tissue, location=ORIGIN)
    lesion = materials.surface_material("Lesion", (0.9, 0.75, 0.2))
    objects.primitive("ico", "Lesion", lesion, location=(0.15, 0.0, -0.2), scale=(0.22, 0.22, 0.18), subdivisions=3)
    steel = materials.surface_material("Steel", (0.75, 0.85, 1.0), alpha=0.6)
    tilt = math.radians(30.0)
    needle = objects.primitive("cylinder", "NeedleShaft", steel, scale=(0.05, 0.05, 0.8), vertices=16)
    tip = objects.primitive("cone", "NeedleTip", steel, rotation=(math.pi, 0.0, 0.0), scale=(0.05, 0.05, 0.12),
                            location=(0.0, 0.0, -1.0), vertices=16)
    tip.parent = needle
    # Along the needle's own axis: from above the skin to just short of the lesion.
    axis = np.array([math.sin(tilt), 0.0, math.cos(tilt)])
    start, end = np.array([0.15, 0.0, -0.2]) + 2.1 * axis, np.array([0.15, 0.0, -0.2]) + 1.25 * axis
    objects.keyframes(needle, [1, FRAMES], [tuple(start), tuple(end)], rotations=[(0.0, tilt, 0.0)] * 2)
    objects.camera("ScopeCam", (0.4, -3.2, 1.5), target=(0.1, 0.0, 0.1), lens=40.0)
    objects.world((0.08, 0.08, 0.1))
    objects.readme(README)
    render_settings.apply(objects.bpy.context.scene, frame_end=FRAMES)
