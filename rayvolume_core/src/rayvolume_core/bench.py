"""Speed/accuracy study of the ray-volume methods against the exact reference.

    python -m rayvolume_core.bench            # full study: three sizes, three scenes, three views, plots
    python -m rayvolume_core.bench --quick    # one scene at 64^3, one row per method, under 40 s
    python -m rayvolume_core.bench --floors   # the core issue's speed floors alone, about a minute
    python -m rayvolume_core.bench --sizes 128x128x110   # the full study at chosen sizes only

Times are the minimum of repeated runs with every core; errors are against the long-characteristics
reference (on a random sample of voxels for the large grids).  A baseline pass (np.exp of the
extinction plus a copy of the emission) is timed in the same run, so ratios survive noisy machines.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np

from . import build, build_exact, cpu_count

METHODS = [("linear", "linear", 1), ("cubic", "cubic", 1), ("subgrid-linear", "linear", 3),
           ("subgrid-cubic", "cubic", 3)]
# subgrid="adaptive" at the default tolerance (docs/method.md, section 5, "Adaptive refinement")
ADAPTIVE = [("adaptive-linear", "linear", "adaptive"), ("adaptive-cubic", "cubic", "adaptive")]
PAPER_SECONDS = {"linear": 7.5, "cubic": 200.0, "subgrid-linear": 96.1, "subgrid-cubic": 284.7}
PAPER_SIZE = (128, 128, 110)


# ---- scenes ---------------------------------------------------------------------------------

def smooth_cloud(shape, seed=0):
    """Soft blobs with coloured emission: what fog and clouds look like."""
    rng = np.random.default_rng(seed)
    idx = np.indices(shape).transpose(1, 2, 3, 0).astype(np.float32) / np.array(shape, np.float32)
    ext = np.zeros(shape, np.float32)
    emi = np.zeros(shape + (3,), np.float32)
    for _ in range(6):
        c = rng.uniform(0.25, 0.75, 3).astype(np.float32)
        r = rng.uniform(0.08, 0.2)
        blob = np.exp(-((idx - c) ** 2).sum(-1) / r**2)
        ext += blob * rng.uniform(1.0, 4.0) / max(shape)
        emi += blob[..., None] * (rng.uniform(0.2, 1.0, 3) / max(shape)).astype(np.float32)
    return ext * 8.0, np.ascontiguousarray(emi * 8.0)


def sharp_box(shape):
    """A hard-edged absorbing box with a thin emitting slab through it."""
    ext = np.zeros(shape, np.float32)
    emi = np.zeros(shape + (3,), np.float32)
    nx, ny, nz = shape
    ext[nx // 4: 3 * nx // 4, ny // 4: 3 * ny // 4, nz // 4: 3 * nz // 4] = 4.0 / max(shape)
    emi[nx // 2 - 1: nx // 2 + 2, 2: ny - 2, 3: nz - 3] = np.array((1.0, 0.6, 0.2)) * 16.0 / max(shape)
    return ext, emi


def bright_voxel(shape):
    """The paper's diffusion experiment: one bright voxel in empty space."""
    ext = np.zeros(shape, np.float32)
    emi = np.zeros(shape + (3,), np.float32)
    src = tuple(int(s * 0.35) for s in shape)
    emi[src] = 1.0
    return ext, emi, src


def views(shape):
    n = np.array(shape, float)
    return {
        "eye inside": dict(eye=tuple(n * [0.53, 0.47, 0.51] + [0.3, 0.2, 0.1])),
        "eye outside, oblique": dict(eye=tuple(-n * [0.6, 0.45, 0.7])),
        "orthographic": dict(direction=(0.45, -0.8, 0.4)),
    }


# ---- measuring ------------------------------------------------------------------------------

def best_time(fn, repeat):
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def sample_points(shape, k, seed=1):
    total = int(np.prod(shape))
    if total <= k:
        return None
    flat = np.random.default_rng(seed).choice(total, size=k, replace=False)
    return np.stack(np.unravel_index(flat, shape), -1).astype(np.int64)


def errors(c, t, ce, te, pts):
    if pts is not None:
        c = c[pts[:, 0], pts[:, 1], pts[:, 2]]
        t = t[pts[:, 0], pts[:, 1], pts[:, 2]]
    crel = float(np.sqrt(((c - ce) ** 2).mean()) / max(np.sqrt((ce**2).mean()), 1e-30))
    return crel, float(np.sqrt(((t - te) ** 2).mean())), float(np.abs(t - te).max())


def measure(ext, emi, view, repeat, samples):
    """Rows (name, seconds, C rel. RMSE, t RMSE, t max, refined fraction): every method timed in
    turn, repeat rounds, the minimum of each (a noisy host slows all of them alike)."""
    pts = sample_points(ext.shape, samples)
    t_exact = best_time(lambda: build_exact(ext, emi, points=pts, **view), 1)
    ce, te = build_exact(ext, emi, points=pts, **view)
    scale = 1.0 if pts is None else np.prod(ext.shape) / len(pts)
    methods = METHODS + ADAPTIVE
    secs = {m[0]: math.inf for m in methods}
    out, frac = {}, {}
    for _ in range(repeat):
        for name, interp, sub in methods:
            st = {}
            t0 = time.perf_counter()
            out[name] = build(ext, emi, interpolation=interp, subgrid=sub, stats=st, **view)
            secs[name] = min(secs[name], time.perf_counter() - t0)
            frac[name] = st["refined_fraction"]
    rows = [(name, secs[name]) + errors(*out[name], ce, te, pts) + (frac[name],) for name, _, _ in methods]
    rows.append(("exact" if pts is None else "exact (est.)", t_exact * scale, 0.0, 0.0, 0.0, 0.0))
    return rows


def baseline(ext, emi):
    return best_time(lambda: (np.exp(-ext), emi.copy()), 7)


# ---- diffusion ------------------------------------------------------------------------------

def diffusion(shape=(48, 48, 48)):
    """Spread of one bright voxel's light, k shells past it: RMS distance of C from the ray
    through the voxel, per method and for the exact reference."""
    ext, emi, src = bright_voxel(shape)
    eye = np.array(src, float) - np.array([14.0, 9.0, 6.0]) + 0.31
    res = {"exact": build_exact(ext, emi, eye=tuple(eye))}
    for name, interp, sub in METHODS:
        res[name] = build(ext, emi, eye=tuple(eye), interpolation=interp, subgrid=sub)
    idx = np.indices(shape).transpose(1, 2, 3, 0).astype(float)
    axis = (np.array(src) - eye) / np.linalg.norm(np.array(src) - eye)
    rel = idx - eye
    along = rel @ axis
    perp = np.linalg.norm(rel - along[..., None] * axis, axis=-1)
    l1 = np.abs(idx - np.round(eye)).sum(-1) - np.abs(np.array(src) - np.round(eye)).sum()
    spread = {}
    for name, (c, _) in res.items():
        lum = c.sum(-1)
        row = []
        for k in (2, 5, 10, 20):
            sel = (l1 == k)
            w = lum[sel]
            row.append(float(np.sqrt((w * perp[sel] ** 2).sum() / max(w.sum(), 1e-30))))
        spread[name] = row
    return spread, res, src, eye


# ---- report ---------------------------------------------------------------------------------

HEADER = (f"{'scene':<13} {'view':<21} {'size':<12} {'method':<15} {'refined':>7} {'ms':>10} {'x_base':>8} "
          f"{'x_exact':>9} {'C_rel_rmse':>11} {'t_rmse':>9} {'t_max':>9} {'paper_s':>8} {'x_paper':>8}")


def print_rows(scene, view, shape, rows, base):
    exact_t = rows[-1][1]
    size = "x".join(map(str, shape))
    for name, sec, crel, trmse, tmax, frac in rows:
        paper = PAPER_SECONDS.get(name) if tuple(shape) == PAPER_SIZE else None
        print(f"{scene:<13} {view:<21} {size:<12} {name:<15} {frac:>7.2f} {sec * 1e3:>10.1f} {sec / base:>8.1f} "
              f"{exact_t / sec:>9.1f} {crel:>11.2e} {trmse:>9.2e} {tmax:>9.2e} "
              f"{(f'{paper:.1f}' if paper else '-'):>8} {(f'{paper / sec:.0f}' if paper else '-'):>8}")
    sys.stdout.flush()


def adaptive_checks(scene, view, rows):
    """Issue 20's floors for one bench row: adaptive-cubic against sub-grid + cubic and cubic.
    -> list of (what, value, floor, met)."""
    r = {row[0]: row for row in rows}
    a, s, c = r["adaptive-cubic"], r["subgrid-cubic"], r["cubic"]
    checks = []
    for k, what in ((2, "C"), (3, "t")):
        checks.append((f"{what} error / subgrid-cubic's", a[k] / max(s[k], 1e-30), 1.5))
        if s[k] < 0.5 * c[k]:
            checks.append((f"{what} error / cubic's", a[k] / max(c[k], 1e-30), 0.5))
    floor = 0.4 if scene == "smooth cloud" else 0.7
    checks.append(("time / subgrid-cubic's", a[1] / s[1], floor))
    return [(w, v, f, v <= f) for w, v, f in checks]


def print_adaptive_checks(results):
    print("\nAdaptive refinement (issue 20's floors; adaptive-cubic at the default tolerance):")
    allmet = True
    for (scene, view, shape), rows in results.items():
        checks = adaptive_checks(scene, view, rows)
        allmet &= all(m for *_, m in checks)
        frac = next(row[5] for row in rows if row[0] == "adaptive-cubic")
        print(f"  {scene:<13} {view:<21} {'x'.join(map(str, shape)):<12} refined {frac:.2f}: "
              + ", ".join(f"{w} {v:.2f} (<= {f:g}{'' if m else ' MISSED'})" for w, v, f, m in checks))
    sys.stdout.flush()
    return allmet


def plot(results, spread, diff, out):
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib missing: no plots")
        return
    os.makedirs(out, exist_ok=True)
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    markers = {"linear": "o", "cubic": "s", "subgrid-linear": "^", "subgrid-cubic": "D", "adaptive-linear": "v",
               "adaptive-cubic": "P"}
    plotted = [k[2] for k in results if k[0] == "smooth cloud" and k[1] == "eye outside, oblique"]
    for (scene, view, shape), rows in results.items():
        if scene != "smooth cloud" or view != "eye outside, oblique":
            continue
        named = [r for r in rows if r[0] in markers]
        pts = [(r[1] * 1e3, r[2]) for r in named]
        for (name, *_), (ms, err) in zip(named, pts):
            ax.loglog(ms, err, markers[name], color=f"C{list(markers).index(name)}",
                      label=name if shape == plotted[0] else None)
        ax.plot([p[0] for p in pts], [p[1] for p in pts], "-", color="0.8", lw=0.8, zorder=0)
        ax.annotate("x".join(map(str, shape)), pts[0], textcoords="offset points", xytext=(4, 4), fontsize=7)
    ax.set_xlabel("build time (ms, %d threads)" % cpu_count())
    ax.set_ylabel("relative RMSE of C vs exact")
    ax.set_title("Smooth cloud, eye outside (oblique): error vs time")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "bench_pareto.png"), dpi=90)
    plt.close(fig)

    res, src, eye = diff
    names = ["exact"] + [m[0] for m in METHODS]
    fig, axes = plt.subplots(1, len(names), figsize=(2.2 * len(names), 2.6))
    zsl = src[2]
    for axi, name in zip(axes, names):
        img = res[name][0][:, :, zsl].sum(-1).T
        axi.imshow(np.sqrt(np.clip(img / max(img.max(), 1e-30), 0, 1)), origin="lower", cmap="magma")
        axi.set_title(f"{name}\nspread@10: {spread[name][2]:.2f}", fontsize=8)
        axi.set_xticks([])
        axi.set_yticks([])
    fig.suptitle("One bright voxel, seen from the eye: light diffusion per method (cf. paper Figs. 3-4)", fontsize=9)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "bench_diffusion.png"), dpi=80)
    plt.close(fig)
    print(f"plots written to {out}/bench_pareto.png and {out}/bench_diffusion.png")


# ---- the speed floors ------------------------------------------------------------------------

# time ratios that must stay at or below their floor; then every method must be at least 100x faster
# than the paper
FLOORS = [("linear / baseline pass", 8.0), ("cubic / linear", 4.0), ("subgrid-linear / linear", 12.0),
          ("subgrid-cubic / linear", 25.0), ("adaptive-cubic / subgrid-cubic", 0.4),
          ("adaptive-cubic (constant) / cubic (constant)", 1.2)]


def floors(rounds=5):
    """The core issue's speed floors on the paper's model (smooth cloud, eye inside): rounds of the
    baseline pass and each method in turn, so that a noisy machine slows all of them alike, then
    the minimum of each.  -> (times in seconds by name, rows of (what, ratio, floor, met))."""
    ext, emi = smooth_cloud(PAPER_SIZE)
    # a medium that needs no refinement: constant, seen from inside
    const_ext = np.full(PAPER_SIZE, float(ext.mean()), np.float32)
    const_emi = np.ascontiguousarray(np.broadcast_to(emi.mean(axis=(0, 1, 2)), PAPER_SIZE + (3,)).astype(np.float32))
    view = views(PAPER_SIZE)["eye inside"]
    runs = [(name, ext, emi, interp, sub) for name, interp, sub in METHODS + ADAPTIVE[1:]]
    runs += [("cubic (constant)", const_ext, const_emi, "cubic", 1),
             ("adaptive-cubic (constant)", const_ext, const_emi, "cubic", "adaptive")]
    times = {"baseline pass": [], **{r[0]: [] for r in runs}}
    for _ in range(rounds):
        times["baseline pass"].append(baseline(ext, emi))
        for name, e, m, interp, sub in runs:
            times[name].append(best_time(lambda: build(e, m, interpolation=interp, subgrid=sub, **view), 1))
    best = {k: min(v) for k, v in times.items()}
    ratio = {"linear / baseline pass": best["linear"] / best["baseline pass"]}
    for name in ("cubic", "subgrid-linear", "subgrid-cubic"):
        ratio[f"{name} / linear"] = best[name] / best["linear"]
    for what, _ in FLOORS[4:]:
        num, den = what.split(" / ")
        ratio[what] = best[num] / best[den]
    rows = [(what, ratio[what], floor, ratio[what] <= floor) for what, floor in FLOORS]
    rows += [(f"paper / {name}", PAPER_SECONDS[name] / best[name], 100.0, PAPER_SECONDS[name] / best[name] >= 100.0)
             for name, _, _ in METHODS]
    return best, rows


def print_floors(rounds=5):
    best, rows = floors(rounds)
    size = "x".join(map(str, PAPER_SIZE))
    print(f"\nSpeed floors ({size} smooth cloud, eye inside; {rounds} rounds of every pass in turn, minima):")
    print("  " + ", ".join(f"{k} {v * 1e3:.1f} ms" for k, v in best.items()))
    for what, r, floor, met in rows:
        sign = ">=" if what.startswith("paper") else "<="
        print(f"  {what:<46} {r:>8.2f}x   floor {sign} {floor:g}x   {'met' if met else 'NOT MET'}")
    sys.stdout.flush()
    return all(met for *_, met in rows)


def fit_exponent(sizes, times):
    n = np.array([np.prod(s) for s in sizes], float)
    return float(np.polyfit(np.log(n), np.log(times), 1)[0])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one scene at 64^3, one row per method")
    ap.add_argument("--floors", action="store_true", help="the speed floors alone (paper's model, eye inside)")
    ap.add_argument("--out", default="out/bench", help="folder for the plots")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--sizes", default=None, help="full study at these sizes only, e.g. 64x64x64,128x128x110")
    args = ap.parse_args(argv)
    print(f"rayvolume_core bench: {cpu_count()} threads; times are the minimum of repeated runs")
    if args.floors:
        print_floors()
        return 0
    if args.quick:
        shape = (64, 64, 64)
        ext, emi = smooth_cloud(shape)
        view = views(shape)["eye outside, oblique"]
        base = baseline(ext, emi)
        print(f"baseline pass (np.exp of extinction + copy of emission): {base * 1e3:.2f} ms")
        print(HEADER)
        # the whole grid for the reference (a few seconds at 64^3), so its row is the exact one
        rows = measure(ext, emi, view, 2, 10**9)
        print_rows("smooth cloud", "eye outside, oblique", shape, rows, base)
        print_adaptive_checks({("smooth cloud", "eye outside, oblique", shape): rows})
        return 0

    sizes = [(64, 64, 64), PAPER_SIZE, (256, 256, 256)]
    if args.sizes:
        sizes = [tuple(int(v) for v in s.split("x")) for s in args.sizes.split(",")]
    results = {}
    print(HEADER)
    growth = {m[0]: [] for m in METHODS}
    for shape in sizes:
        scenes = {"smooth cloud": smooth_cloud(shape), "sharp box": sharp_box(shape)}
        base = baseline(*scenes["smooth cloud"])
        print(f"# {'x'.join(map(str, shape))}: baseline pass {base * 1e3:.2f} ms")
        for scene, (ext, emi) in scenes.items():
            for vname, view in views(shape).items():
                if shape == (256, 256, 256) and scene != "smooth cloud":
                    continue
                rows = measure(ext, emi, view, 1 if shape == (256, 256, 256) else args.repeat, 20000)
                results[(scene, vname, shape)] = rows
                print_rows(scene, vname, shape, rows, base)
                if scene == "smooth cloud" and vname == "eye inside":
                    for r in rows[:4]:
                        growth[r[0]].append(r[1])
    if len(sizes) > 1:
        print("\nTime growth with voxel count N (fitted exponent of N, smooth cloud, eye inside):")
        for name, times in growth.items():
            print(f"  {name:<15} N^{fit_exponent(sizes, times):.2f}")
    print_adaptive_checks(results)
    spread, res, src, eye = diffusion()
    print("\nDiffusion of one bright voxel: RMS spread (voxels) perpendicular to its ray, k shells past it")
    print(f"  {'method':<15} " + " ".join(f"k={k:<5}" for k in (2, 5, 10, 20)))
    for name, row in spread.items():
        print(f"  {name:<15} " + " ".join(f"{v:<7.2f}" for v in row))
    plot(results, spread, (res, src, eye), args.out)
    print_floors()
    return 0


if __name__ == "__main__":
    sys.exit(main())
