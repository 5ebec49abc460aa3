"""Which part of the grid the camera can see: the box to build, with the margin it needs.

Values flow outward from the eye along straight rays, and the segment from the eye to any point
of the (convex) view frustum stays inside it, so voxels inside the frustum depend only on voxels
inside it. The box of the visible voxels, widened by the interpolation stencil, is therefore
enough; everything outside it is never seen and is stored as empty (C = 0, t = 1).
"""
import numpy as np

STENCIL_MARGIN = 3   # voxels: the cubic stencil (and its sub-grid) reaches two voxels back


def _side_planes(corners):
    """Inward-negative unit normals of the 4 side planes of a perspective frustum (apex at 0)."""
    c = np.asarray(corners, dtype=np.float64)
    centre = c.mean(axis=0)
    normals = []
    for i in range(4):
        n = np.cross(c[i], c[(i + 1) % 4])
        n /= np.linalg.norm(n)
        if n @ centre > 0:
            n = -n
        normals.append(n)
    return np.array(normals)


def visible_box(shape, array_to_camera, frame_corners, orthographic, clip_start, clip_end, step=4):
    """-> (lo, hi) inclusive array-index box of what must be built, or None if nothing is seen.

    array_to_camera: 4x4 from array index to camera space (camera looks down -Z).
    frame_corners: the 4 corners of the camera frame in camera space (Camera.view_frame()).
    The test runs on a coarse lattice (every `step` voxels) with a tolerance that covers the
    lattice gaps, so it is conservative and costs ~1/step^3 of a pass over the grid."""
    shape = np.asarray(shape)
    m = np.asarray(array_to_camera, dtype=np.float64)
    axes = [np.unique(np.r_[np.arange(0, n, step), n - 1]) for n in shape]
    g = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3).astype(np.float64)
    p = g @ m[:3, :3].T + m[:3, 3]
    # Tolerance: half a coarse cell's diagonal in camera-space length, plus one voxel.
    voxel = np.linalg.norm(m[:3, :3], axis=0)
    tol = float(np.linalg.norm(voxel * (step / 2.0 + 1.0)))
    depth = -p[:, 2]
    if orthographic:
        c = np.asarray(frame_corners, dtype=np.float64)
        hx, hy = np.abs(c[:, 0]).max(), np.abs(c[:, 1]).max()
        inside = ((np.abs(p[:, 0]) <= hx + tol) & (np.abs(p[:, 1]) <= hy + tol)
                  & (depth >= clip_start - tol) & (depth <= clip_end + tol))
    else:
        planes = _side_planes(frame_corners)
        inside = np.all(p @ planes.T <= tol, axis=1) & (depth >= -tol)
        inside &= (np.linalg.norm(p, axis=1) >= clip_start - tol) & (depth <= clip_end + tol)
    if not inside.any():
        return None
    sel = g[inside]
    # A visible voxel lies within step/2 (per axis) of a coarse point that passed the test.
    pad = step // 2 + 1 + STENCIL_MARGIN
    lo = np.maximum(sel.min(axis=0).astype(int) - pad, 0)
    hi = np.minimum(sel.max(axis=0).astype(int) + pad, shape - 1)
    return tuple(int(x) for x in lo), tuple(int(x) for x in hi)


def inside_mask(shape, array_to_camera, frame_corners, orthographic):
    """Exact per-voxel 'in the view' mask (for tests)."""
    m = np.asarray(array_to_camera, dtype=np.float64)
    g = np.stack(np.meshgrid(*[np.arange(n) for n in shape], indexing="ij"), axis=-1).reshape(-1, 3)
    p = g @ m[:3, :3].T + m[:3, 3]
    if orthographic:
        c = np.asarray(frame_corners, dtype=np.float64)
        ok = (np.abs(p[:, 0]) <= np.abs(c[:, 0]).max()) & (np.abs(p[:, 1]) <= np.abs(c[:, 1]).max())
    else:
        ok = np.all(p @ _side_planes(frame_corners).T <= 0, axis=1) & (p[:, 2] < 0)
    return ok.reshape(tuple(shape))
