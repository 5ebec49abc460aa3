"""Resolution scale: resample a voxel grid to fewer (or more) voxels before the ray-volume build.

The new lattice keeps the first and last voxel centres of every axis (so the hull, which sits on
the outer voxel centres, does not move) and spaces m = round(n x scale) samples evenly between
them. Each new sample is the average of the trilinear medium over its own cell (a box of one new
voxel, clipped to the grid), so optical depth is kept on average and thin features fade instead
of aliasing. Above 1 the lattice is refined by a whole factor k, the old centres staying nodes, and
the new samples are the trilinear medium at the new nodes, so the medium is the same function and
only the ray-volume (C and t, interpolated across the hull and meshes) is sampled more finely: where
a voxel covers several pixels that interpolation is what limits the picture (docs/method.md,
"Resolution"). Pure numpy, separable: one small (m x n) weight matrix per axis.
"""
import numpy as np

MIN_SCALE, MAX_SCALE = 0.1, 4.0
MAX_REFINED_VOXELS = 1 << 25    # a refined grid larger than this is refused (about 1.5 GB of buffers)
_TAPS = 16          # box-filter quadrature points per new voxel


def new_shape(shape, scale):
    """Voxels per axis at this scale: below 1, at least 2 where the axis had 2 or more; above 1,
    k (n - 1) + 1 for the whole factor k = round(scale), so the old voxel centres stay nodes."""
    if not MIN_SCALE <= float(scale) <= MAX_SCALE:
        raise ValueError(f"scale must be within {MIN_SCALE}..{MAX_SCALE}, not {scale}")
    if scale > 1.0:
        k = int(float(scale) + 0.5)
        return tuple(n if n < 2 else k * (n - 1) + 1 for n in shape)
    return tuple(n if n < 2 else int(min(n, max(2, round(n * float(scale))))) for n in shape)


def axis_weights(n, m):
    """(m, n) weights: new sample j = the mean of the linear interpolant over its cell."""
    if m == n:
        return np.eye(n)
    step = (n - 1) / (m - 1)
    if m > n:
        # Refinement: the trilinear medium at the new nodes; with old nodes among the new ones
        # the new trilinear interpolant is the old one exactly.
        x = np.arange(m) * step
        lo = np.minimum(np.floor(x).astype(int), n - 2)
        f = x - lo
        w = np.zeros((m, n))
        w[np.arange(m), lo] = 1.0 - f
        w[np.arange(m), lo + 1] += f
        return w
    u = (np.arange(_TAPS) + 0.5) / _TAPS - 0.5            # cell-relative quadrature points
    x = np.clip(np.arange(m)[:, None] * step + u[None, :] * step, 0.0, n - 1)   # (m, taps)
    lo = np.minimum(np.floor(x).astype(int), max(n - 2, 0))
    f = x - lo
    w = np.zeros((m, n))
    rows = np.repeat(np.arange(m), _TAPS)
    np.add.at(w, (rows, lo.ravel()), (1.0 - f).ravel())
    np.add.at(w, (rows, np.minimum(lo + 1, n - 1).ravel()), f.ravel())
    return w / w.sum(axis=1, keepdims=True)


def index_map(shape, shape_new):
    """4x4: new array index -> old array index (a diagonal scale; index 0 stays index 0)."""
    s = np.eye(4)
    for a, (n, m) in enumerate(zip(shape, shape_new)):
        s[a, a] = 1.0 if m == n or m < 2 else (n - 1) / (m - 1)
    return s


def resample(grid, shape_new):
    """grid (nx, ny, nz) or (nx, ny, nz, c) -> float32 (shape_new [+ (c,)])."""
    g = np.asarray(grid, dtype=np.float32)
    for axis, m in enumerate(shape_new):
        n = g.shape[axis]
        if m == n:
            continue
        w = axis_weights(n, m).astype(np.float32)
        g = np.moveaxis(np.tensordot(w, g, axes=([1], [axis])), 0, axis)
    return np.ascontiguousarray(g, dtype=np.float32)
