"""Sample 2: paper planes through two cloud layers (paper Figs. 14-15), one cloud volume, two files.

paper_planes_ortho: an orthographic side view of three planes crossing the layers (Fig. 14).
paper_planes_chase: a perspective camera following one plane that dives into the thin upper layer,
leaves it, then enters the dense lower one (Fig. 15).
"""
import math

import numpy as np

from . import fields, materials, objects, render_settings
from .vdb_io import write_vdb

VDB = "clouds.vdb"
SHAPE = (64, 64, 32)
VOXEL = 0.5                  # m: 32 x 32 x 16 m
ORIGIN = (-16.0, -16.0, 0.0)
FRAMES = 48

COMMON = """
The clouds are one Volume object (clouds.vdb, 64 x 64 x 32 voxels of 0.5 m, grid 'density'):
a thin, pale layer at 10-12 m and a dense one at 3-7 m, emission-absorption material (Volume
Absorption black + white Emission scaled by density). The planes are self-lit surfaces.
"""


def cloud_density():
    x, y, z = fields.coords(SHAPE)
    h = z * SHAPE[2] * VOXEL
    n = fields.fractal_noise(SHAPE, 16.0, seed=21)
    tops = 7.0 + 1.5 * (n - 0.5) * 2.0            # lumpy top of the dense layer
    dense = fields.smoothstep(2.5, 3.5, h) * (1.0 - fields.smoothstep(tops - 1.0, tops, h))
    thin = fields.smoothstep(9.5, 10.5, h) * (1.0 - fields.smoothstep(11.5, 12.5, h))
    d = 1.2 * dense * (0.4 + 0.6 * n) + 0.12 * thin * (0.5 + 0.5 * n)
    return (d * fields.edge_fade(SHAPE, 0.08)).astype(np.float32)


def _clouds(folder):
    vdb = write_vdb(folder / VDB, {"density": cloud_density()}, VOXEL)  # both files share it
    mat = materials.volume_material("Cloud", absorption=1.0, emission_color=(0.95, 0.95, 0.97), emission=1.0)
    objects.volume_object("Clouds", vdb, mat, location=ORIGIN)
    objects.world((0.30, 0.50, 0.80))


def _diving_plane(name, material, x0, x1, z_path, y=0.0, span=0.8):
    """A plane flying along +X through the heights z_path (one per key), nose following the path."""
    plane = objects.paper_plane(name, material, span=span)
    keys = np.linspace(1, FRAMES, len(z_path))
    xs = np.linspace(x0, x1, len(z_path))
    rots = []
    for i in range(len(z_path)):
        j = min(i + 1, len(z_path) - 1)
        k = max(j - 1, 0)
        pitch = math.atan2(z_path[j] - z_path[k], xs[j] - xs[k])
        rots.append((pitch, 0.0, -math.pi / 2))  # the dart points along +Y; turn it to +X, then pitch
    objects.keyframes(plane, [int(f) for f in keys], [(float(x), y, float(z)) for x, z in zip(xs, z_path)],
                      rotations=rots)
    return plane


def build_ortho(folder):
    _clouds(folder)
    papers = [materials.surface_material(f"Paper{i}", c) for i, c in
              enumerate([(0.9, 0.9, 0.85), (0.9, 0.5, 0.3), (0.4, 0.6, 0.9)])]
    _diving_plane("PlaneA", papers[0], -14, 14, [14, 11, 8, 5, 3.5], y=-2.0, span=2.0)
    _diving_plane("PlaneB", papers[1], -12, 12, [11, 11, 9, 9], y=0.0, span=2.0)
    _diving_plane("PlaneC", papers[2], 13, -13, [6, 7, 9, 12], y=2.0, span=2.0)
    objects.camera("OrthoCam", (0.0, -40.0, 8.0), target=(0.0, 0.0, 8.0), ortho_scale=30.0, clip=(0.1, 100.0))
    objects.readme("Paper planes through cloud layers, orthographic side view (after Fig. 14).\n"
                   "Three planes cross the two layers; the ray-volume wavefront is a plane (slices swept\n"
                   "along the view), built once per frame while the planes move.\n" + COMMON)
    render_settings.apply(objects.bpy.context.scene, frame_end=FRAMES)


def build_chase(folder):
    _clouds(folder)
    paper = materials.surface_material("Paper", (0.92, 0.9, 0.85))
    # Above the thin layer, into it, out into the clear gap, then into the dense layer.
    plane = _diving_plane("Plane", paper, -12, 12, [15.0, 11.0, 8.5, 6.5, 5.0])
    cam = objects.camera("ChaseCam", (-2.5, 0.0, 0.8), lens=30.0, clip=(0.05, 100.0))
    cam.parent = plane  # follows the plane: behind and above it, in the plane's own frame
    cam.location = (0.0, -2.6, 0.5)
    cam.rotation_euler = (math.radians(84), 0.0, 0.0)  # along the plane's +Y, a little down at it
    objects.readme("Paper planes through cloud layers, chase view (after Fig. 15).\n"
                   "A perspective camera parented to a paper plane that dives into the thin upper cloud,\n"
                   "leaves it, then enters the dense one: the eye is inside the volume (octahedral\n"
                   "wavefront) for most frames.\n" + COMMON)
    render_settings.apply(objects.bpy.context.scene, frame_end=FRAMES)
