"""The table and the floors of benchmarks/bench_quality.py (issue 21, Quality = Auto); plain Python.

A row (one scene, one frame) is a dict as bench_quality.py's worker writes it:
    {"scene": str, "kind": "sample" | "test",
     "auto": {"label": str, "psnr": float, "ms": float},
     "fixed": {"linear": {"psnr", "ms"}, "linear+sub3": ..., "cubic": ..., "cubic+sub3": ...},
     "own_default": float, "own_high": float}          # PSNR in dB against Cycles, build ms
The floors (docs/quality.md), at the add-on's defaults (Quality = Auto):
  best-1   Auto's PSNR >= the best fixed method's - 1 dB                       (every scene)
  own+2    Auto's PSNR >= Eevee's own volumetrics at their defaults + 2 dB      (every scene)
  high     Auto's PSNR > Eevee's own at high settings, where the best fixed method is (every scene)
  cost     Auto's build <= 0.5x cubic + sub-grid 3's build                      (the samples)
"""
import math

METHODS = ("linear", "linear+sub3", "cubic", "cubic+sub3")      # Quality = Custom: interpolation, sub-grid
SETTINGS = {"linear": ("LINEAR", 1), "linear+sub3": ("LINEAR", 3), "cubic": ("CUBIC", 1), "cubic+sub3": ("CUBIC", 3)}
MARGIN_BEST, MARGIN_OWN, MAX_COST = 1.0, 2.0, 0.5
FLOORS = ("best-1", "own+2", "high", "cost")


def best_fixed(row):
    """-> (method, its PSNR, its build ms) of the fixed method nearest Cycles."""
    name = max(METHODS, key=lambda m: row["fixed"][m]["psnr"])
    return name, row["fixed"][name]["psnr"], row["fixed"][name]["ms"]


def cost_ratio(row):
    ms = row["fixed"]["cubic+sub3"]["ms"]
    return row["auto"]["ms"] / ms if ms > 0 else math.inf


def floors(row):
    """-> {floor: (met: True | False | None where it does not apply, text)}."""
    auto = row["auto"]["psnr"]
    _, best, _ = best_fixed(row)
    out = {"best-1": (auto >= best - MARGIN_BEST, f"{auto - best:+.2f} dB vs best fixed"),
           "own+2": (auto >= row["own_default"] + MARGIN_OWN, f"{auto - row['own_default']:+.2f} dB vs Eevee own")}
    if best > row["own_high"]:
        out["high"] = (auto > row["own_high"], f"{auto - row['own_high']:+.2f} dB vs Eevee own high")
    else:
        out["high"] = (None, f"n/a: best fixed {best - row['own_high']:+.2f} dB vs Eevee own high")
    r = cost_ratio(row)
    out["cost"] = ((r <= MAX_COST) if row["kind"] == "sample" else None, f"{r:.2f}x cubic+sub3's build")
    return out


def _f(x, digits=2):
    return "inf" if math.isinf(x) else f"{x:.{digits}f}"


def _ms(x):
    return f"{x:.1f}" if x < 100 else f"{x:.0f}"


def table(rows):
    """The issue's table, markdown."""
    out = ["| scene | what Auto chose | Auto dB | Auto build ms | best fixed: dB, build ms | Eevee own, defaults dB "
           "| Eevee own, high dB | floors missed |",
           "|---|---|---:|---:|---|---:|---:|---|"]
    for row in rows:
        name, best, ms = best_fixed(row)
        missed = [k for k, (ok, _) in floors(row).items() if ok is False]
        out.append(f"| {row['scene']} | {row['auto']['label']} | {_f(row['auto']['psnr'])} | {_ms(row['auto']['ms'])} "
                   f"| {name}: {_f(best)}, {_ms(ms)} | {_f(row['own_default'])} | {_f(row['own_high'])} "
                   f"| {', '.join(missed) or 'none'} |")
    return "\n".join(out)


def methods_table(rows):
    """Every fixed method's PSNR and build time beside Auto's, markdown."""
    out = ["| scene | Auto dB / ms | " + " | ".join(f"{m} dB / ms" for m in METHODS) + " | Auto / cubic+sub3 build |",
           "|---|---:|" + "---:|" * len(METHODS) + "---:|"]
    for row in rows:
        cells = [f"{_f(row['fixed'][m]['psnr'])} / {_ms(row['fixed'][m]['ms'])}" for m in METHODS]
        out.append(f"| {row['scene']} | {_f(row['auto']['psnr'])} / {_ms(row['auto']['ms'])} | " + " | ".join(cells)
                   + f" | {cost_ratio(row):.2f} |")
    return "\n".join(out)


def summary(rows):
    """Per floor: the scenes that meet it and those that miss it, plain text."""
    lines = []
    for key, what in (("best-1", f"Auto >= best fixed - {MARGIN_BEST:g} dB"),
                      ("own+2", f"Auto >= Eevee own (defaults) + {MARGIN_OWN:g} dB"),
                      ("high", "Auto > Eevee own (high) where the best fixed method is"),
                      ("cost", f"Auto's build <= {MAX_COST:g}x cubic+sub3's (samples)")):
        met, missed, na = [], [], []
        for row in rows:
            ok, text = floors(row)[key]
            (na if ok is None else met if ok else missed).append(f"{row['scene']} ({text})")
        lines.append(f"{what}: met on {len(met)}, missed on {len(missed)}"
                     + (f", n/a on {len(na)}" if na else "")
                     + (": MISSED " + "; ".join(missed) if missed else ""))
    return "\n".join(lines)
