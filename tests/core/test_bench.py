"""The benchmark's quick mode prints one row per method with the documented columns."""
import io
from contextlib import redirect_stdout

from rayvolume_core import bench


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
        name = next(p for p in parts if p in ("linear", "cubic", "subgrid-linear", "subgrid-cubic", "exact"))
        rows[name] = parts
    assert set(rows) == {"linear", "cubic", "subgrid-linear", "subgrid-cubic", "exact"}
    err = {k: float(v[-5]) for k, v in rows.items()}
    ms = {k: float(v[-8]) for k, v in rows.items()}
    assert err["subgrid-cubic"] < err["subgrid-linear"] < err["linear"]
    assert err["exact"] == 0.0
    assert all(ms[k] < ms["exact"] for k in ms if k != "exact")
