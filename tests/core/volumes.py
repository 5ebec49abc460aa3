"""Test volumes and helpers shared by the core tests."""
import numpy as np

METHODS = [("linear", 1), ("cubic", 1), ("linear", 3), ("cubic", 3)]


def smooth_volume(n=(24, 22, 20), seed=0):
    """A soft cloud of two Gaussian blobs with coloured emission."""
    idx = np.indices(n).transpose(1, 2, 3, 0).astype(np.float64)
    c1 = np.array(n) * [0.45, 0.5, 0.5]
    c2 = np.array(n) * [0.65, 0.4, 0.6]
    r = min(n) / 4.0
    b1 = np.exp(-((idx - c1) ** 2).sum(-1) / r**2)
    b2 = np.exp(-((idx - c2) ** 2).sum(-1) / (0.6 * r) ** 2)
    ext = (0.25 * b1 + 0.4 * b2).astype(np.float32)
    emi = np.stack([0.5 * b1 + 0.1, 0.3 * b2, 0.2 * b1 * b2 + 0.05], -1).astype(np.float32)
    return ext, np.ascontiguousarray(emi)


def sharp_volume(n=(24, 22, 20)):
    """A hard-edged absorbing box with an emitting slab through it."""
    ext = np.zeros(n, np.float32)
    emi = np.zeros(n + (3,), np.float32)
    nx, ny, nz = n
    ext[nx // 4: 3 * nx // 4, ny // 4: 3 * ny // 4, nz // 4: 3 * nz // 4] = 0.3
    emi[nx // 2 - 1: nx // 2 + 2, 2: ny - 2, 3: nz - 3] = (1.0, 0.6, 0.2)
    return ext, emi


def rel_rmse(a, b):
    return float(np.sqrt(((a - b) ** 2).mean()) / max(np.sqrt((b**2).mean()), 1e-30))

