"""Layout of a 3D ray-volume as a 2D atlas of x-slices, and a reference of how it is sampled.

Tile i (slice x = i) sits at column i % cols, row i // cols; inside a tile, texel (k, j) is voxel
(i, j, k). Slicing along the first (slowest) array axis makes every texel row of a tile a
contiguous run of the C-ordered arrays, so packing is a block copy (it runs every frame).
Row 0 of the image is its bottom row (Blender's pixel order). The node tree fetches with
`Closest` interpolation at exact texel centres and blends in the tree itself (4 fetches per slice,
2 slices), so mipmaps and neighbouring tiles never leak in. `sample()` below is the numpy twin of
that node tree, used by the tests.
"""
from dataclasses import dataclass

import numpy as np

MAX_IMAGE_SIDE = 16384


@dataclass(frozen=True)
class AtlasLayout:
    nx: int
    ny: int
    nz: int
    cols: int

    @property
    def rows(self):
        return -(-self.nx // self.cols)

    @property
    def width(self):
        return self.cols * self.nz

    @property
    def height(self):
        return self.rows * self.ny


def layout_for(shape):
    """Column count giving the squarest image that fits Blender's texture size limit."""
    nx, ny, nz = (int(n) for n in shape)
    best = None
    for cols in range(1, nx + 1):
        lay = AtlasLayout(nx, ny, nz, cols)
        if lay.width > MAX_IMAGE_SIDE or lay.height > MAX_IMAGE_SIDE:
            continue
        key = (max(lay.width, lay.height), lay.width * lay.height)
        if best is None or key < best[0]:
            best = (key, lay)
    if best is None:
        raise ValueError(f"grid {nx}x{ny}x{nz} does not fit a {MAX_IMAGE_SIDE}^2 atlas")
    return best[1]


def pack(color, transmittance, layout, out=None):
    """(nx,ny,nz,3) colour + (nx,ny,nz) transmittance -> (height, width, 4) float32 RGBA atlas.

    transmittance may be a number (the same everywhere). out: a (height, width, 4) float32
    C-contiguous array to pack into (reused from frame to frame: no new buffer to fault in).
    Channel by channel: numpy's copies into a length-4 last axis run several times slower."""
    nx, ny, nz, cols = layout.nx, layout.ny, layout.nz, layout.cols
    shape = (layout.height, layout.width, 4)
    if out is None or out.shape != shape or out.dtype != np.float32 or not out.flags.c_contiguous:
        out = np.empty(shape, dtype=np.float32)
    view = out.reshape(layout.rows, ny, cols, nz, 4).transpose(0, 2, 1, 3, 4)   # (row, col, j, k, c)
    color = np.asarray(color)
    t = np.asarray(transmittance, dtype=np.float32)
    full = nx // cols
    n = full * cols
    if full:
        src = color[:n].reshape(full, cols, ny, nz, 3)
        for ch in range(3):
            view[:full, :, :, :, ch] = src[..., ch]
        view[:full, :, :, :, 3] = t if t.ndim == 0 else t[:n].reshape(full, cols, ny, nz)
    rem = nx - n
    if rem:
        for ch in range(3):
            view[full, :rem, :, :, ch] = color[n:, ..., ch]
        view[full, :rem, :, :, 3] = t if t.ndim == 0 else t[n:]
        view[full, rem:, :, :, :3] = 0.0    # unused tiles: empty, fully transparent medium
        view[full, rem:, :, :, 3] = 1.0
    return out


def tile_origin(i, layout):
    """Texel offset of slice i. Row from floor((i + 0.5) / cols) so float rounding in a shader
    can never select the neighbouring row."""
    row = np.floor((np.asarray(i, dtype=np.float64) + 0.5) / layout.cols)
    col = i - row * layout.cols
    return col * layout.nz, row * layout.ny


INSIDE_EPSILON = 1e-3   # in voxels: surface points on the hull still count as inside


def sample(atlas, layout, p):
    """Reference of the node-tree sampler: p (..., 3) in array index space -> (C (...,3), t (...)).

    Outside the grid (beyond INSIDE_EPSILON) the result is C = 0, t = 1.
    """
    p = np.asarray(p, dtype=np.float64)
    n = np.array([layout.nx, layout.ny, layout.nz], dtype=np.float64)
    inside = np.all((p >= -INSIDE_EPSILON) & (p <= n - 1 + INSIDE_EPSILON), axis=-1)
    q = np.clip(p, 0.0, n - 1)
    lo = np.minimum(np.floor(q), np.maximum(n - 2, 0))
    hi = np.minimum(lo + 1, n - 1)
    f = q - lo
    out = np.zeros(p.shape[:-1] + (4,))
    for ix, wx in ((lo[..., 0], 1 - f[..., 0]), (hi[..., 0], f[..., 0])):
        ox, oy = tile_origin(ix, layout)
        for jy, wy in ((lo[..., 1], 1 - f[..., 1]), (hi[..., 1], f[..., 1])):
            for kz, wz in ((lo[..., 2], 1 - f[..., 2]), (hi[..., 2], f[..., 2])):
                # Texel-centre uv, then the nearest-texel lookup Closest does.
                u = (ox + kz + 0.5) / layout.width
                v = (oy + jy + 0.5) / layout.height
                x = np.clip(np.floor(u * layout.width), 0, layout.width - 1).astype(int)
                y = np.clip(np.floor(v * layout.height), 0, layout.height - 1).astype(int)
                out += (wx * wy * wz)[..., None] * atlas[y, x]
    c = out[..., :3] * inside[..., None]
    t = np.where(inside, out[..., 3], 1.0)
    return c, t


def unpack(rgba, layout):
    """Inverse of pack: (height, width, 4) atlas -> (color (nx,ny,nz,3), transmittance (nx,ny,nz))."""
    nx, ny, nz = layout.nx, layout.ny, layout.nz
    a = np.asarray(rgba).reshape(layout.rows, ny, layout.cols, nz, 4).transpose(0, 2, 1, 3, 4)
    a = a.reshape(layout.rows * layout.cols, ny, nz, 4)[:nx]
    return a[..., :3], a[..., 3]
