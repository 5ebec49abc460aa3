"""Sets Quality = Auto's thresholds (docs/quality.md): for media of graded sharpness and
thickness, seen from inside and outside, each fixed method's error against the exact reference
and its time, beside the medium statistics Auto reads. Prints a table; takes a few minutes.

    .venv/bin/python benchmarks/quality_calibration.py [--size 64]
"""
import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import rayvolume_core as rc  # noqa: E402
from rayvolume_core import bench  # noqa: E402

from addon.logic import quality  # noqa: E402

METHODS = (("linear", "linear", 1), ("cubic", "cubic", 1), ("sub-linear", "linear", 3), ("sub-cubic", "cubic", 3))


def ball(shape, soft, depth):
    """A ball whose edge ramps over `soft` of the radius; `depth` its optical depth across."""
    n = np.array(shape, np.float32)
    idx = np.indices(shape).transpose(1, 2, 3, 0).astype(np.float32)
    r = np.linalg.norm((idx - (n - 1) / 2) / (n / 2), axis=-1)
    dens = np.clip((0.8 - r) / max(soft, 1e-3), 0.0, 1.0)
    ext = (dens * depth / (0.8 * max(shape))).astype(np.float32)
    emi = np.ascontiguousarray((dens[..., None] * np.array((0.6, 0.5, 0.4)) * 2.0 / max(shape)).astype(np.float32))
    return ext, emi


def noise(shape, low, high, depth, seed=3):
    """A smooth random field through a map range low..high -> 0..1 (Blender's Noise + Map Range)."""
    rng = np.random.default_rng(seed)
    idx = np.indices(shape).astype(np.float32) / np.array(shape, np.float32)[:, None, None, None]
    f = np.zeros(shape, np.float32)
    for _ in range(8):
        k = rng.normal(0, 6.0, 3)
        f += np.sin(np.tensordot(k, idx, axes=1) * 2 * np.pi / 3 + rng.uniform(0, 6.3))
    f = 0.5 + f / (2 * np.abs(f).max())
    dens = np.clip((f - low) / (high - low), 0.0, 1.0)
    ext = (dens * depth / max(shape)).astype(np.float32)
    emi = np.ascontiguousarray((dens[..., None] * np.array((0.8, 0.7, 0.6)) / max(shape)).astype(np.float32))
    return ext, emi


def thin_layer(shape, depth):
    ext = np.zeros(shape, np.float32)
    emi = np.zeros(shape + (3,), np.float32)
    nz = shape[2]
    ext[:, :, nz // 2 - 1: nz // 2 + 1] = depth / 2.0
    emi[:, :, nz // 2 - 1: nz // 2 + 1] = 0.2
    return ext, emi


def media(n):
    s = (n, n, n)
    yield "cloud (bench)", bench.smooth_cloud(s)
    for soft in (0.6, 0.3, 0.1, 0.02):
        yield f"ball soft {soft}", ball(s, soft, 3.0)
    yield "ball soft 0.3, depth 40", ball(s, 0.3, 40.0)
    yield "noise 0.45-0.7", noise(s, 0.45, 0.7, 4.0)
    yield "noise 0.3-0.9", noise(s, 0.3, 0.9, 4.0)
    yield "sharp box (bench)", bench.sharp_box(s)
    yield "thin dense layer", thin_layer(s, 3.0)


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=int, default=64)
    a = ap.parse_args(argv)
    n = a.size
    views = bench.views((n, n, n))
    views = {k: views[k] for k in ("eye inside", "eye outside, oblique")}
    print("| medium | view | jump | voxel depth | Auto | " + " | ".join(f"{m} err / ms" for m, _, _ in METHODS) + " |")
    print("|---|---|---:|---:|---|" + "---:|" * len(METHODS))
    for name, (ext, emi) in media(n):
        t0 = time.perf_counter()
        med = quality.medium_stats(ext, 1.0)
        t_stats = (time.perf_counter() - t0) * 1e3
        for vname, view in views.items():
            pts = bench.sample_points(ext.shape, 3000)
            ce, te = rc.build_exact(ext, emi, points=pts, **view)
            cells = []
            for _, interp, sub in METHODS:
                out = {}
                sec = bench.best_time(lambda: out.setdefault("r", rc.build(ext, emi, interpolation=interp,
                                                                             subgrid=sub, **view)), 2)
                crel, trms, _ = bench.errors(*out["r"], ce, te, pts)
                cells.append(f"{crel:.2e} / {sec * 1e3:.0f}")
            ch = quality.choose(med, 2.0, vname == "eye inside")
            auto = f"{ch.interpolation}{'+sub' if ch.subgrid == 3 else ''}"
            print(f"| {name} | {vname} | {med.jump:.3f} | {med.voxel_depth:.3f} | {auto} | " + " | ".join(cells)
                  + f" |  stats {t_stats:.1f} ms", flush=True)


if __name__ == "__main__":
    main()
