"""Procedural density fields as float32 numpy arrays, axes (x, y, z) = OpenVDB's (i, j, k).

Seeded so that re-running make_samples.py gives the same volumes (the files are committed).
"""
import numpy as np


def smooth_noise(shape, feature_voxels, seed):
    """Band-limited noise in [0, 1]: white noise low-passed by a Gaussian in Fourier space.

    feature_voxels is the typical blob size; periodic wrap-around is hidden by the edge fades."""
    rng = np.random.default_rng(seed)
    white = rng.standard_normal(shape)
    freqs = np.meshgrid(*[np.fft.fftfreq(n) for n in shape], indexing="ij")
    k2 = sum(f * f for f in freqs)
    sigma = feature_voxels / 3.0  # Gaussian std-dev in voxels; exp(-2 pi^2 sigma^2 k^2) is its spectrum
    smooth = np.real(np.fft.ifftn(np.fft.fftn(white) * np.exp(-2.0 * np.pi ** 2 * sigma ** 2 * k2)))
    smooth -= smooth.min()
    return (smooth / max(smooth.max(), 1e-12)).astype(np.float32)


def fractal_noise(shape, base_voxels, seed, octaves=3):
    """Sum of smooth_noise octaves (each half the size, half the weight), in [0, 1]."""
    total = np.zeros(shape, np.float32)
    weight_sum = 0.0
    for o in range(octaves):
        w = 0.5 ** o
        total += w * smooth_noise(shape, max(base_voxels * 0.5 ** o, 1.0), seed + o)
        weight_sum += w
    return total / weight_sum


def coords(shape):
    """Voxel-centre coordinates normalised to [0, 1] along each axis, as three (x, y, z) arrays."""
    axes = [(np.arange(n, dtype=np.float32) + 0.5) / n for n in shape]
    return np.meshgrid(*axes, indexing="ij")


def edge_fade(shape, width=0.12, keep_bottom=False):
    """1 inside, falling smoothly to 0 at the grid faces: no hard density cliff at the bounding box.

    keep_bottom leaves the z = 0 face dense (ground fog lying on a floor)."""
    fade = np.ones(shape, np.float32)
    for axis, c in enumerate(coords(shape)):
        d = (1.0 - c if (axis == 2 and keep_bottom) else np.minimum(c, 1.0 - c)) / width
        fade *= np.clip(d, 0.0, 1.0) ** 2 * (3.0 - 2.0 * np.clip(d, 0.0, 1.0))
    return fade


def smoothstep(e0, e1, x):
    t = np.clip((x - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)
