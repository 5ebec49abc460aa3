"""Image comparison for "Compare with Cycles": PSNR and a difference image (no bpy)."""
import math

import numpy as np


def psnr(a, b, peak=1.0):
    """Peak signal-to-noise ratio in dB of two linear RGB images; inf when identical."""
    a = np.asarray(a, np.float64)
    b = np.asarray(b, np.float64)
    if a.shape != b.shape:
        raise ValueError(f"images differ in shape: {a.shape} vs {b.shape}")
    mse = float(np.mean((a - b) ** 2))
    return math.inf if mse == 0.0 else 10.0 * math.log10(peak * peak / mse)


def difference_rgba(a, b, gain=10.0):
    """|a - b| x gain as an opaque RGBA float image, for an Image datablock's pixels."""
    d = np.abs(np.asarray(a, np.float32) - np.asarray(b, np.float32)) * np.float32(gain)
    out = np.ones(d.shape[:2] + (4,), np.float32)
    out[..., :3] = d[..., :3]
    return out
