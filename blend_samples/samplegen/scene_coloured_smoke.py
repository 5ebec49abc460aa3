"""Sample 5: coloured smoke with RGB absorption, lit only by its own emission."""
import numpy as np

from . import fields, materials, objects, render_settings
from .vdb_io import write_vdb

SHAPE, VOXEL, ORIGIN = (48, 48, 64), 0.0625, (-1.5, -1.5, 0.0)   # 3 x 3 x 4 m
FRAMES = 48

README = """
Coloured smoke with RGB absorption, lit only by its own emission.

coloured_smoke.vdb holds two grids: 'density' (the smoke) and 'heat' (a faint glow everywhere, a hot core low in the plume).
Material: Volume Absorption with colour (0.9, 0.55, 0.25) - the smoke absorbs blue most, red least, so
transmittance differs per channel and the ray-volume keeps an RGB transmittance - plus Emission of a
pale yellow colour scaled by the heat grid. There are no lights and the world is black: everything seen
is the smoke's own emission, reddened by the smoke in front of it. The camera circles the plume.
"""


def smoke_fields():
    x, y, z = fields.coords(SHAPE)
    n = fields.fractal_noise(SHAPE, 9.0, seed=51)
    twist = 0.12 * np.sin(5.0 * z + 1.0)
    radius = 0.12 + 0.28 * z
    r = np.sqrt((x - 0.5 - twist) ** 2 + (y - 0.5 + 0.5 * twist) ** 2)
    column = 1.0 - fields.smoothstep(0.5 * radius, radius, r)
    fade = fields.edge_fade(SHAPE, 0.06, keep_bottom=True)
    density = 3.0 * column * (0.25 + 0.75 * n) * fade
    core = np.exp(-((z - 0.2) / 0.15) ** 2) * np.exp(-(r / (0.6 * radius)) ** 2)
    heat = density * (0.25 + 3.0 * core)  # the whole plume glows faintly, its hot core brightly
    return density.astype(np.float32), heat.astype(np.float32)


def build(folder):
    density, heat = smoke_fields()
    vdb = write_vdb(folder / "coloured_smoke.vdb", {"density": density, "heat": heat}, VOXEL)
    mat = materials.volume_material("ColouredSmoke", absorption=1.0, absorption_color=(0.9, 0.55, 0.25),
                                    emission_color=(1.0, 0.9, 0.6), emission=1.0, emission_grid="heat")
    objects.volume_object("ColouredSmoke", vdb, mat, location=ORIGIN)
    cam = objects.camera("OrbitCam", (6.0, 0.0, 2.0), target=(0.0, 0.0, 1.8), lens=35.0)
    angles = np.radians(np.linspace(0.0, 90.0, 4))
    objects.keyframes(cam, [1, 17, 33, FRAMES], [(6.0 * np.cos(a), 6.0 * np.sin(a), 2.0) for a in angles],
                      targets=[(0.0, 0.0, 1.8)] * 4)
    objects.world((0.0, 0.0, 0.0))
    objects.readme(README)
    render_settings.apply(objects.bpy.context.scene, frame_end=FRAMES)
