"""The benchmark's quick mode prints one row per method with the documented columns."""
import io
from contextlib import redirect_stdout

from rayvolume_core import bench

NAMES = ("linear", "cubic", "subgrid-linear", "subgrid-cubic", "adaptive-linear", "adaptive-cubic", "exact")


def test_quick_bench_prints_a_row_per_method():
    buf = io.StringIO()
    with redirect_stdout(buf):
        assert bench.main(["--quick"]) == 0
    lines = buf.getvalue().splitlines()
    header = next(line for line in lines if line.startswith("scene"))
    cols = header.split()
    assert "ms" in cols and "C_rel_rmse" in cols
    rows = {}
    for line in lines[lines.index(header) + 1:]:
        parts = line.split()
        name = next((p for p in parts if p in NAMES), None)
        if name is None:
            break           # (the adaptive floors' lines follow the table)
        rows[name] = parts
    assert set(rows) == set(NAMES)
    err = {k: float(v[-5]) for k, v in rows.items()}
    ms = {k: float(v[-8]) for k, v in rows.items()}
    assert err["subgrid-cubic"] < err["subgrid-linear"] < err["linear"]
    assert err["adaptive-cubic"] <= 1.5 * err["subgrid-cubic"] and err["adaptive-cubic"] < err["cubic"]
    assert err["exact"] == 0.0
    refined = {k: float(v[-9]) for k, v in rows.items()}
    assert refined["subgrid-cubic"] == 1.0 and refined["cubic"] == 0.0 and 0.0 <= refined["adaptive-cubic"] <= 1.0
    assert any(line.startswith("Adaptive refinement") for line in lines)
    assert all(ms[k] < ms["exact"] for k in ms if k != "exact")


def test_floors_compare_every_method_in_one_run():
    best, rows = bench.floors(rounds=1)
    assert set(best) == {"baseline pass", "linear", "cubic", "subgrid-linear", "subgrid-cubic", "adaptive-cubic",
                         "cubic (constant)", "adaptive-cubic (constant)"}
    assert all(v > 0.0 for v in best.values())
    names = [r[0] for r in rows]
    nf = len(bench.FLOORS)
    assert names[:nf] == [f for f, _ in bench.FLOORS]
    assert names[nf:] == [f"paper / {m[0]}" for m in bench.METHODS]
    for what, ratio, floor, met in rows:
        # each ratio is what its name says, and met is its comparison with the floor
        if what.startswith("paper / "):
            name = what.split(" / ")[1]
            assert ratio == bench.PAPER_SECONDS[name] / best[name] and met == (ratio >= floor)
        else:
            num, den = what.split(" / ")
            assert ratio == best[num] / best[den] and met == (ratio <= floor)
