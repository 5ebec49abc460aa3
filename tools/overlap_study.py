"""Joint ray-volume vs the paper's translucent slices, on the medium alone (no Eevee, no core).

    .venv/bin/python tools/overlap_study.py

Two interpenetrating clouds (the scene of tests/addon/test_multi_volume.py: A 32^3 of 0.1,
B 20^3 of 0.13 rotated and scaled). Per pixel of a 64x36 view the truth is the emission-absorption
integral of A + B marched in 1600 steps. The slice scheme composites, by formula (3), view-aligned
slices of B spaced d apart (each slice: t_p = exp(-phi_B d), C_p = psi_B (1 - t_p) / phi_B at its
centre) with A's ray-volume taken exactly at each slice (the best case for slices); the joint
scheme marches the joint grid (B resampled trilinearly into A's lattice). Both leave out the core's
own wavefront error and Eevee's, which apply to either alike. Prints PSNR vs the truth.
"""
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from addon.logic import joint_grid  # noqa: E402


def ball(n, radius=0.45, soft=0.25):
    x = (np.arange(n) + 0.5) / n - 0.5
    X, Y, Z = np.meshgrid(x, x, x, indexing="ij")
    return np.clip((radius - np.sqrt(X * X + Y * Y + Z * Z)) / soft, 0.0, 1.0).astype(np.float32)


def euler_xyz(ax, ay, az):
    rx = np.array([[1, 0, 0], [0, np.cos(ax), -np.sin(ax)], [0, np.sin(ax), np.cos(ax)]])
    ry = np.array([[np.cos(ay), 0, np.sin(ay)], [0, 1, 0], [-np.sin(ay), 0, np.cos(ay)]])
    rz = np.array([[np.cos(az), -np.sin(az), 0], [np.sin(az), np.cos(az), 0], [0, 0, 1]])
    return rz @ ry @ rx


def sample(field, a2w, pts):
    """Trilinear, zero outside (fading to zero one voxel beyond the outer centres)."""
    n = np.asarray(field.shape[:3])
    q = (pts - a2w[:3, 3]) @ np.linalg.inv(a2w[:3, :3]).T + 1.0
    pad = np.zeros(tuple(n + 2) + field.shape[3:], np.float32)
    pad[1:-1, 1:-1, 1:-1] = field
    ok = np.all((q > 0) & (q < n + 1), axis=-1)
    i0 = np.clip(np.floor(q).astype(int), 0, n)
    f = np.clip(q - i0, 0, 1)
    out = 0.0
    for dx in (0, 1):
        for dy in (0, 1):
            for dz in (0, 1):
                w = (f[..., 0] if dx else 1 - f[..., 0]) * (f[..., 1] if dy else 1 - f[..., 1]) \
                    * (f[..., 2] if dz else 1 - f[..., 2]) * ok
                v = pad[i0[..., 0] + dx, i0[..., 1] + dy, i0[..., 2] + dz]
                out = out + (w[..., None] * v if v.ndim > w.ndim else w * v)
    return out


def march(phi, psi, ds):
    """phi (R, S), psi (R, S, 3) at the midpoints of S steps of length ds -> C (R, 3), t (R, S+1)."""
    tau = np.concatenate([np.zeros((phi.shape[0], 1)), np.cumsum(phi * ds, axis=1)], axis=1)
    t = np.exp(-tau)
    x = np.maximum(phi * ds, 1e-12)
    c = np.sum(t[:, :-1, None] * psi * (-np.expm1(-x) / x)[..., None] * ds, axis=1)
    return c, t


def main():
    a2w_a = np.eye(4)
    a2w_a[:3, :3] = np.eye(3) * 0.1
    m = np.eye(4)
    m[:3, :3] = euler_xyz(0.4, 0.6, 0.9) @ np.diag((1.3, 0.8, 1.0))
    m[:3, 3] = (1.7, 0.9, 0.8)
    a2w_b = m @ np.diag((0.13, 0.13, 0.13, 1.0))
    da, db = ball(32), ball(20, soft=0.3)
    media = [(1.2 * da, (0.8 * da)[..., None] * np.array([0.9, 0.8, 0.7], np.float32), a2w_a),
             (2.0 * db, (1.0 * db)[..., None] * np.array([0.3, 0.5, 0.9], np.float32), a2w_b)]
    eye = np.array([6.5, -3.0, 3.6])
    fwd = np.array([2.2, 1.8, 1.7]) - eye
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, (0, 0, 1.0))
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    w, h, half = 64, 36, np.tan(np.radians(54.4 / 2))      # 35 mm lens, 36 mm sensor
    u, v = np.meshgrid((np.arange(w) + 0.5) / w * 2 - 1, ((np.arange(h) + 0.5) / h * 2 - 1) * h / w)
    dirs = fwd + half * (u[..., None] * right + v[..., None] * up)
    cos = np.linalg.norm(dirs, axis=-1).ravel()
    dirs = (dirs / np.linalg.norm(dirs, axis=-1, keepdims=True)).reshape(-1, 3)
    near, far, steps = 3.0, 11.0, 1600
    ds = (far - near) / steps
    s = near + (np.arange(steps) + 0.5) * ds
    pts = eye + dirs[:, None, :] * s[None, :, None]
    fa, ea = (sample(x, a2w_a, pts) for x in media[0][:2])
    fb, eb = (sample(x, a2w_b, pts) for x in media[1][:2])
    truth, _ = march(fa + fb, ea + eb, ds)
    jf = joint_grid.frame([(x[0].shape, x[2]) for x in media])
    ext_j, emi_j = joint_grid.combine(jf, media)
    joint, _ = march(sample(ext_j, jf.array_to_world, pts), sample(emi_j, jf.array_to_world, pts), ds)

    def psnr(x):
        return 10 * np.log10(1.0 / np.mean((x - truth) ** 2))

    print(f"joint grid {jf.shape}: {psnr(joint):.1f} dB vs the truth")
    # A's ray-volume along each ray (exact), at every step boundary.
    ca_steps = np.cumsum(np.concatenate([np.zeros((len(dirs), 1, 3)),
                                         (np.exp(-np.concatenate([np.zeros((len(dirs), 1)),
                                                                  np.cumsum(fa * ds, 1)], 1))[:, :-1, None]
                                          * ea * ds)], 1), axis=1)
    ta_steps = np.exp(-np.concatenate([np.zeros((len(dirs), 1)), np.cumsum(fa * ds, 1)], 1))
    for spacing in (0.4, 0.2, 0.1, 0.05, 0.025):
        # View-aligned planes spaced `spacing` in depth: along each ray spacing / cos(angle).
        d_ray = spacing * cos
        pix = np.zeros((len(dirs), 3))
        tp_acc = np.ones(len(dirs))
        for k in range(int((far - near) / spacing)):
            z = near + (k + 0.5) * spacing * 1.0
            dist = z * cos                                   # along the ray to the plane at depth z
            idx = np.clip(((dist - near) / ds).astype(int), 0, steps - 1)
            r = np.arange(len(dirs))
            phi_b, psi_b = fb[r, idx], eb[r, idx]
            x = np.maximum(phi_b * d_ray, 1e-12)
            tp = np.exp(-x)
            cp = psi_b * (-np.expm1(-x) / x * d_ray)[:, None]
            pix += tp_acc[:, None] * (ca_steps[r, idx] * (1 - tp)[:, None] + ta_steps[r, idx][:, None] * cp)
            tp_acc *= tp
        pix += tp_acc[:, None] * ca_steps[:, -1]
        print(f"slices every {spacing:5.3f} (B's voxel 0.13): {psnr(pix):.1f} dB vs the truth, "
              f"{int((far - near) / spacing)} slice planes")


if __name__ == "__main__":
    main()
