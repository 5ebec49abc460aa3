"""The paper's scheme for a volume inside another's ray-volume: view-aligned translucent slices.

A "guest" volume is drawn as planes perpendicular to the camera's view axis, spaced `spacing` in
view depth and clipped to the guest's box (its outer voxel centres, as the hull is); the "host"
keeps its own ray-volume. Each slice fragment is a translucent surface of formula (3)
(docs/method.md, section 3): over the slab it stands for, of thickness d = spacing / cos(angle between
its ray and the view axis) along the ray, the guest's local medium (phi, psi) gives

    t_p = exp(-phi d)        C_p = psi (1 - t_p) / phi   (psi d when phi -> 0)

and with the host's ray-volume C(z), t(z) at the fragment it is drawn as emission
C(z) (1 - t_p) + t(z) C_p and transmittance t_p. Blending the slices far to near over the host's
hull composites the two media. This module is the geometry (fixed topology: a fan of
VERTS_PER_SLICE vertices per slice, at most MAX_SLICES slices, far slice first so the index order
is the drawing order) and numpy twins of the slice shader, used by the tests.
"""
import numpy as np

MAX_SLICES = 512
VERTS_PER_SLICE = 12        # a plane meets at most 6 box edges; corners on the plane repeat
SMALL_TAU = 1e-3            # below this optical depth (1 - e^-x) / x uses its series

# The box's 12 edges, corners numbered x fastest, then y, then z (camera_math.hull_corners).
BOX_EDGES = ((0, 1), (2, 3), (4, 5), (6, 7), (0, 2), (1, 3), (4, 6), (5, 7), (0, 4), (1, 5), (2, 6), (3, 7))


def choose_host(group, sizes):
    """-> the group reordered host first: the largest box in world volume (ties: the first)."""
    i = int(np.argmax(np.asarray(sizes, dtype=np.float64) * (1.0 - 1e-12 * np.arange(len(sizes)))))
    return [group[i]] + [g for j, g in enumerate(group) if j != i]


def fan_faces(max_slices=MAX_SLICES, verts=VERTS_PER_SLICE):
    """Triangles of the fixed slice mesh: per slice a fan around its first vertex."""
    base = np.arange(max_slices)[:, None] * verts
    k = np.arange(1, verts - 1)[None, :]
    tri = np.stack([np.broadcast_to(base, (max_slices, verts - 2)), base + k, base + k + 1], axis=-1)
    return tri.reshape(-1, 3)


def box_corners(shape, array_to_world):
    """The 8 corners of the box through the outer voxel centres, in world space."""
    nx, ny, nz = (int(n) for n in shape)
    pts = np.array([[x, y, z, 1.0] for z in (0, nz - 1) for y in (0, ny - 1) for x in (0, nx - 1)])
    return (np.asarray(array_to_world, dtype=np.float64) @ pts.T).T[:, :3]


def world_spacing(array_to_world, voxels):
    """`voxels` times the grid's smallest world voxel edge."""
    m = np.asarray(array_to_world, dtype=np.float64)[:3, :3]
    return float(voxels) * float(np.linalg.norm(m, axis=0).min())


def depths(corners, eye, forward, spacing, clip_start=0.0, clip_end=np.inf, max_slices=MAX_SLICES):
    """View depths of the slice planes, far first, and the spacing used. Planes sit at the
    centres (k + 1/2) spacing of a lattice fixed to the camera, inside the box's depth range and
    the clip range; the spacing grows when more than max_slices planes would be needed."""
    z = (np.asarray(corners, dtype=np.float64) - eye) @ forward
    lo, hi = max(z.min(), clip_start), min(z.max(), clip_end)
    if not hi > lo:
        return np.zeros(0), spacing
    spacing = max(float(spacing), (hi - lo) / max_slices * (1.0 + 1e-9))
    k0, k1 = int(np.ceil(lo / spacing - 0.5)), int(np.floor(hi / spacing - 0.5))
    ks = np.arange(k1, k0 - 1, -1)[:max_slices]
    return (ks + 0.5) * spacing, spacing


def polygons(corners, eye, forward, right, up, plane_depths):
    """-> (P, VERTS_PER_SLICE, 3) world vertices: each plane's section of the box as a convex
    polygon ordered by angle (a fan), padded by repeating its last vertex; and (P,) vertex counts."""
    c = np.asarray(corners, dtype=np.float64)
    z = (c - eye) @ forward
    a = np.array([e[0] for e in BOX_EDGES])
    b = np.array([e[1] for e in BOX_EDGES])
    za, zb = z[a], z[b]
    zp = np.asarray(plane_depths, dtype=np.float64)[:, None]
    lo, hi = np.minimum(za, zb), np.maximum(za, zb)
    hit = (lo <= zp) & (zp < hi)                               # (P, 12), half-open: each crossing once
    t = np.where(hit, (zp - za) / np.where(zb != za, zb - za, 1.0), 0.0)
    pts = c[a][None] + t[..., None] * (c[b] - c[a])[None]      # (P, 12, 3)
    n = hit.sum(axis=1)
    centre = np.where(n[:, None] > 0, (pts * hit[..., None]).sum(axis=1) / np.maximum(n, 1)[:, None], 0.0)
    rel = pts - centre[:, None]
    ang = np.where(hit, np.arctan2(rel @ up, rel @ right), np.inf)
    order = np.argsort(ang, axis=1, kind="stable")
    pts = np.take_along_axis(pts, order[..., None], axis=1)
    idx = np.minimum(np.arange(VERTS_PER_SLICE)[None, :], np.maximum(n - 1, 0)[:, None])
    return np.take_along_axis(pts, idx[..., None], axis=1), n


def ray_origins(points, eye, forward, orthographic):
    """Where each point's camera ray starts: the eye, or (orthographic) the point's foot on the
    camera plane. Both are affine in the point, so they interpolate exactly across a polygon."""
    p = np.asarray(points, dtype=np.float64)
    if not orthographic:
        return np.broadcast_to(np.asarray(eye, dtype=np.float64), p.shape).copy()
    return p - ((p - eye) @ forward)[..., None] * forward


# -- numpy twins of the slice shader --------------------------------------------------------------
def medium_encoding(extinction):
    """Extinction stored as an atlas alpha the ray-volume sampler can fetch: a = 1 - phi / S,
    linear (so trilinear fetches interpolate phi itself), 1 (phi = 0) outside the grid.
    -> (S, alpha)."""
    ext = np.asarray(extinction, dtype=np.float32)
    s = float(ext.max()) if ext.size else 0.0
    s = s if s > 0.0 else 1.0
    return s, (1.0 - ext / np.float32(s)).astype(np.float32)


def slab(phi, psi, d):
    """-> (t_p, C_p) of a slab of thickness d of a homogeneous medium (phi (...), psi (..., 3))."""
    x = np.asarray(phi, dtype=np.float64) * d
    tp = np.exp(-x)
    f = np.where(x > SMALL_TAU, -np.expm1(-x) / np.maximum(x, SMALL_TAU), 1.0 - 0.5 * x)
    return tp, np.asarray(psi, dtype=np.float64) * (np.asarray(d) * f)[..., None]


def fragment(c_host, t_host, tp, cp):
    """Formula (3) for one slice fragment: -> (emission, transmittance)."""
    return np.asarray(c_host) * (1.0 - tp)[..., None] + np.asarray(t_host)[..., None] * cp, tp


def host_point(p, e, n1):
    """Where the slice shader samples the host's ray-volume (index space): the fragment p itself,
    or, behind the host's box along the ray from e, the ray's exit point (the ray-volume is
    constant beyond the box: C(z_e), t(z_e))."""
    p, e = np.asarray(p, dtype=np.float64), np.asarray(e, dtype=np.float64)
    d = p - e + 1e-7
    far = np.maximum((0.0 - e) / d, (np.asarray(n1) - e) / d)
    s = np.clip(far.min(axis=-1), 0.0, 1.0)
    return e + s[..., None] * d
