"""Sample 3: smoke rising through a fog layer: two Volume objects that interpenetrate."""
import numpy as np

from . import fields, materials, objects, render_settings
from .vdb_io import write_vdb

FOG_SHAPE, FOG_VOXEL, FOG_ORIGIN = (64, 64, 12), 0.25, (-8.0, -8.0, -0.25)       # 16 x 16 x 3 m
SMOKE_SHAPE, SMOKE_VOXEL, SMOKE_ORIGIN = (32, 32, 64), 0.125, (-2.0, -2.0, 0.0)  # 4 x 4 x 8 m
FRAMES = 48

README = """
Smoke rising through a fog layer: two volumes that interpenetrate.

A plume of dark smoke (smoke.vdb, 32 x 32 x 64 voxels of 0.125 m) rises from the ground through a
1.5 m layer of pale ground fog (ground_fog.vdb, 64 x 64 x 12 voxels of 0.25 m). Both are
emission-absorption materials; the lower part of the plume is inside the fog. The camera circles slowly.
The paper composites one volume inside the other's ray-volume as layers of translucent polygons.
"""


def fog_density():
    x, y, z = fields.coords(FOG_SHAPE)
    h = z * FOG_SHAPE[2] * FOG_VOXEL + FOG_ORIGIN[2]
    n = fields.fractal_noise(FOG_SHAPE, 12.0, seed=31)
    layer = 1.0 - fields.smoothstep(0.8, 1.8, h)
    return (0.35 * layer * (0.5 + 0.5 * n) * fields.edge_fade(FOG_SHAPE, 0.1, keep_bottom=True)).astype(np.float32)


def smoke_density():
    x, y, z = fields.coords(SMOKE_SHAPE)
    n = fields.fractal_noise(SMOKE_SHAPE, 10.0, seed=32)
    sway = 0.08 * np.sin(6.0 * z)                      # the column leans and wavers as it rises
    radius = 0.08 + 0.25 * z
    r = np.sqrt((x - 0.5 - sway) ** 2 + (y - 0.5) ** 2)
    column = 1.0 - fields.smoothstep(0.6 * radius, radius, r)
    d = 2.5 * column * (0.3 + 0.7 * n) * (1.0 - 0.6 * z)
    return (d * fields.edge_fade(SMOKE_SHAPE, 0.06, keep_bottom=True)).astype(np.float32)


def build(folder):
    fog_vdb = write_vdb(folder / "ground_fog.vdb", {"density": fog_density()}, FOG_VOXEL)
    smoke_vdb = write_vdb(folder / "smoke.vdb", {"density": smoke_density()}, SMOKE_VOXEL)
    fog = materials.volume_material("GroundFog", absorption=1.0, emission_color=(0.8, 0.85, 0.9), emission=0.9)
    smoke = materials.volume_material("Smoke", absorption=1.0, emission_color=(0.25, 0.22, 0.2), emission=0.5)
    objects.volume_object("GroundFog", fog_vdb, fog, location=FOG_ORIGIN)
    objects.volume_object("Smoke", smoke_vdb, smoke, location=SMOKE_ORIGIN)
    ground = materials.surface_material("Ground", (0.12, 0.1, 0.08))
    objects.primitive("plane", "Ground", ground, scale=(40.0, 40.0, 1.0))
    post = materials.surface_material("Post", (0.6, 0.15, 0.1))
    for i, (x, y) in enumerate([(3.0, 1.5), (-2.5, 3.0), (1.0, -3.5)]):
        objects.primitive("cylinder", f"Post{i}", post, location=(x, y, 1.25), scale=(0.1, 0.1, 1.25))
    cam = objects.camera("OrbitCam", (10.0, 0.0, 2.0), target=(0.0, 0.0, 2.5), lens=30.0)
    angles = np.radians(np.linspace(-25.0, 25.0, 4))
    objects.keyframes(cam, [1, 17, 33, FRAMES],
                      [(10.0 * np.cos(a), 10.0 * np.sin(a), 2.0) for a in angles],
                      targets=[(0.0, 0.0, 2.5)] * 4)
    objects.world((0.45, 0.5, 0.58))
    objects.readme(README)
    render_settings.apply(objects.bpy.context.scene, frame_end=FRAMES)
