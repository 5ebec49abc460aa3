"""One grid for an overlap group: the members' media resampled into it, extinction and emission
adding up (emission-absorption media superpose: phi = phi_1 + phi_2, psi = psi_1 + psi_2).

The joint grid is the finest member's own lattice (smallest voxel volume), extended to cover every
member: that member is copied exactly (integer offsets, no resampling blur), the coarser ones are
sampled trilinearly as Blender does (OpenVDB box sampler, zero outside the grid, so each fades to
zero one voxel beyond its last voxel centre). If the union would exceed `max_voxels`, the lattice
is coarsened by one factor on all axes and every member is resampled.
"""
from dataclasses import dataclass

import numpy as np

MAX_JOINT_VOXELS = 1 << 23      # 8 M voxels: 128 MB of float32 extinction + emission per build


@dataclass(frozen=True)
class JointFrame:
    shape: tuple                # (nx, ny, nz) of the joint grid
    array_to_world: np.ndarray  # 4x4, joint array index -> world
    finest: int                 # index of the member whose lattice it is
    coarsened: float            # 1.0, or the factor the lattice was coarsened by


def _corners(shape):
    n = np.asarray(shape, dtype=np.float64) - 1.0
    return np.array([[x, y, z, 1.0] for x in (0.0, n[0]) for y in (0.0, n[1]) for z in (0.0, n[2])])


def frame(members, max_voxels=MAX_JOINT_VOXELS):
    """members: list of (shape, array_to_world 4x4). -> JointFrame covering every member's box
    through its outer voxel centres (the hull convention of a single volume)."""
    if not members:
        raise ValueError("members must name at least one volume")
    if max_voxels < 8:
        raise ValueError(f"max_voxels must be >= 8, got {max_voxels}")
    mats = [np.asarray(m, dtype=np.float64) for _, m in members]
    finest = int(np.argmin([abs(np.linalg.det(m[:3, :3])) for m in mats]))
    f = mats[finest]
    f_inv = np.linalg.inv(f)
    pts = np.concatenate([(f_inv @ m @ _corners(s).T).T[:, :3] for (s, _), m in zip(members, mats)])
    lo = np.floor(pts.min(axis=0) + 1e-6)
    hi = np.ceil(pts.max(axis=0) - 1e-6)
    ext = hi - lo
    shape = ext + 1
    scale = 1.0
    if np.prod(shape) > max_voxels:
        # Smallest factor s with prod(ceil(ext / s) + 1) <= max_voxels (bisection on s).
        a, b = 1.0, float(max(ext.max(), 1.0))
        for _ in range(60):
            s = 0.5 * (a + b)
            if np.prod(np.ceil(ext / s - 1e-9) + 1) <= max_voxels:
                b = s
            else:
                a = s
        scale = b
        shape = np.ceil(ext / scale - 1e-9) + 1
    a2w = f @ np.array([[scale, 0, 0, lo[0]], [0, scale, 0, lo[1]], [0, 0, scale, lo[2]], [0, 0, 0, 1.0]])
    return JointFrame(tuple(int(x) for x in shape), a2w, finest, scale)


def resample_add(dst, src, dst_to_src):
    """dst += src sampled trilinearly at every dst voxel centre (zero outside src, fading to zero
    one voxel beyond its outer centres). dst, src: (nx, ny, nz, *channels) with equal channels.
    dst_to_src: 4x4 affine map from dst array index to src array index."""
    _resample_many([(dst, src)], dst_to_src)


def _resample_many(pairs, dst_to_src):
    """resample_add for several (dst, src) pairs on the same two lattices: one set of weights."""
    m = np.asarray(dst_to_src, dtype=np.float64)
    for dst, src in pairs:
        if not dst.flags.c_contiguous:
            raise ValueError("dst must be a C-contiguous array (it is updated in place)")
        if dst.shape[3:] != src.shape[3:]:
            raise ValueError(f"dst channels {dst.shape[3:]} and src channels {src.shape[3:]} differ")
    dst0, src0 = pairs[0]
    a, b = m[:3, :3], m[:3, 3]
    ns = np.asarray(src0.shape[:3])
    nd = np.asarray(dst0.shape[:3])
    off = np.rint(b)
    if np.allclose(a, np.eye(3), atol=1e-9) and np.allclose(b, off, atol=1e-6):
        # Same lattice, integer offset: a copy (the finest member, always).
        off = off.astype(int)
        d_lo = np.maximum(-off, 0)
        d_hi = np.minimum(ns - off, nd)
        if np.any(d_hi <= d_lo):
            return
        ds = tuple(slice(int(l), int(h)) for l, h in zip(d_lo, d_hi))
        ss = tuple(slice(int(l + o), int(h + o)) for l, h, o in zip(d_lo, d_hi, off))
        for dst, src in pairs:
            dst[ds] += src[ss]
        return
    # The dst box whose samples can be non-zero: the src box widened by one voxel, mapped back.
    inv = np.linalg.inv(m)
    c = np.array([[x, y, z, 1.0] for x in (-1.0, ns[0]) for y in (-1.0, ns[1]) for z in (-1.0, ns[2])])
    q = (inv @ c.T).T[:, :3]
    lo = np.maximum(np.floor(q.min(axis=0)).astype(int), 0)
    hi = np.minimum(np.ceil(q.max(axis=0)).astype(int), nd - 1)
    if np.any(hi < lo):
        return
    flats, outs = [], []
    for dst, src in pairs:
        chans = int(np.prod(src.shape[3:], dtype=np.int64))
        pad = np.zeros(tuple(ns + 2) + (chans,), dtype=np.float32)
        pad[1:-1, 1:-1, 1:-1] = src.reshape(tuple(ns) + (chans,))
        flats.append(pad.reshape(-1, chans))
        outs.append(dst.reshape(-1, chans))
    sy, sz = int(ns[1] + 2), int(ns[2] + 2)
    corner_off = [(dx * sy + dy) * sz + dz for dx in (0, 1) for dy in (0, 1) for dz in (0, 1)]
    ny_d, nz_d = int(nd[1]), int(nd[2])
    jy, jz = np.meshgrid(np.arange(lo[1], hi[1] + 1), np.arange(lo[2], hi[2] + 1), indexing="ij")
    jy, jz = jy.ravel(), jz.ravel()
    plane = np.outer(jy, a[:, 1]) + np.outer(jz, a[:, 2]) + (b + 1.0)   # index into the padded src
    plane_dst = jy * nz_d + jz
    for x in range(lo[0], hi[0] + 1):       # one dst plane at a time: bounded temporaries
        s = plane + x * a[:, 0]
        ok = np.all((s > 0.0) & (s < ns + 1.0), axis=1)      # where some corner is non-zero
        if not ok.any():
            continue
        s = s[ok]
        i0 = np.minimum(np.floor(s).astype(np.int64), ns)
        f = (s - i0).astype(np.float32)
        g = 1.0 - f
        base = (i0[:, 0] * sy + i0[:, 1]) * sz + i0[:, 2]
        w = []
        for wx in (g[:, 0], f[:, 0]):
            for wy in (g[:, 1], f[:, 1]):
                wxy = wx * wy
                w += [(wxy * g[:, 2])[:, None], (wxy * f[:, 2])[:, None]]
        where = x * ny_d * nz_d + plane_dst[ok]
        for flat, out in zip(flats, outs):
            acc = w[0] * flat[base + corner_off[0]]
            for k in range(1, 8):
                acc += w[k] * flat[base + corner_off[k]]
            out[where] += acc


def combine(jf, media):
    """media: list of (extinction (nx,ny,nz) or (nx,ny,nz,3), emission (nx,ny,nz,3), array_to_world),
    in member order. -> (extinction, emission) float32 on the joint grid; extinction is RGB when
    any member's is."""
    rgb = any(np.ndim(e) == 4 for e, _, _ in media)
    ext = np.zeros(jf.shape + ((3,) if rgb else ()), dtype=np.float32)
    emi = np.zeros(jf.shape + (3,), dtype=np.float32)
    for e, s, m in media:
        e = np.asarray(e, dtype=np.float32)
        if rgb and e.ndim == 3:
            e = np.repeat(e[..., None], 3, axis=-1)
        j2m = np.linalg.inv(np.asarray(m, dtype=np.float64)) @ jf.array_to_world
        _resample_many([(ext, e), (emi, np.asarray(s, dtype=np.float32))], j2m)
    return ext, emi
