"""CPU levels: on x86-64 the core compiles its hot loops for the baseline, x86-64-v3 (AVX2 + FMA)
and x86-64-v4 (AVX-512) and picks the best this CPU has when it loads; RAYVOLUME_ISA (v0, v3, v4)
lowers it.  Every level must give the same pictures within rounding (FMA fuses a * b + c where the
baseline rounds twice), and each must be bitwise the same for any thread count."""
import json
import os
import platform
import subprocess
import sys

import numpy as np
import pytest

import rayvolume_core as rc
from rayvolume_core import _core
from volumes import rel_rmse, sharp_volume, smooth_volume

NAMES = ("baseline", "x86-64", "x86-64-v3", "x86-64-v4")
LEVEL = {"baseline": 0, "x86-64": 0, "x86-64-v3": 3, "x86-64-v4": 4}
X86 = platform.machine().lower() in ("x86_64", "amd64")


def levels_here():
    best = _core.isa()[1]
    return {"x86-64": [0], "x86-64-v3": [0, 3], "x86-64-v4": [0, 3, 4]}.get(best, [0])


def builds():
    out = {}
    for vn, (ext, emi) in {"smooth": smooth_volume(), "sharp": sharp_volume()}.items():
        for wn, view in {"inside": dict(eye=(10.3, 11.1, 9.7)), "outside": dict(eye=(-9.5, 30.2, 14.1)),
                         "ortho": dict(direction=(0.3, -0.8, 0.5))}.items():
            for interp, sub in [("linear", 1), ("cubic", 1), ("linear", 3), ("cubic", 3)]:
                for th in (1, 2, 4):
                    c, t = rc.build(ext, emi, interpolation=interp, subgrid=sub, threads=th, **view)
                    out[(vn, wn, interp, sub, th)] = np.concatenate([c.ravel(), t.ravel()])
    return out


def test_isa_reports_a_known_level():
    used, best = _core.isa()
    assert used in NAMES and best in NAMES
    assert NAMES.index(used) <= NAMES.index(best)
    if not X86:
        assert used == best == "baseline"   # arm64: NEON is always there, one level


def test_every_level_agrees_within_rounding_and_is_bitwise_stable_across_threads():
    start = _core.isa()[0]
    results = {}
    try:
        for lv in levels_here():
            used = _core._set_isa(lv)
            assert used == {0: "x86-64" if X86 else "baseline", 3: "x86-64-v3", 4: "x86-64-v4"}[lv]
            results[lv] = builds()
    finally:
        _core._set_isa(LEVEL[start])
    assert _core.isa()[0] == start
    for lv, res in results.items():
        for key, a in res.items():
            one = res[key[:-1] + (1,)]
            assert a.tobytes() == one.tobytes(), f"level {lv} {key}: {key[-1]} threads differ from 1"
    ref = results[0]
    for lv, res in results.items():
        for key, a in res.items():
            # smooth media: rounding alone; a hard edge can tip cubic's limiter one way or the other
            # at a few voxels, and the wavefront carries that on (still far below the method's
            # error against the exact reference, ~1e-2)
            tol = 1e-5 if key[0] == "smooth" or key[2] == "linear" else 3e-3
            err = rel_rmse(a, ref[key])
            assert err < tol, f"level {lv} vs baseline {key}: relative RMS difference {err:.2e}"


def test_set_isa_refuses_an_unknown_level():
    with pytest.raises(ValueError, match="level"):
        _core._set_isa(2)


@pytest.mark.skipif(not X86, reason="RAYVOLUME_ISA chooses among x86-64 levels; arm64 has one")
def test_environment_lowers_the_level_at_load():
    def isa_with(value):
        env = dict(os.environ, RAYVOLUME_ISA=value)
        code = "import json; from rayvolume_core import _core; print(json.dumps(_core.isa()))"
        r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
        return tuple(json.loads(r.stdout))

    best = _core.isa()[1]
    assert isa_with("v0") == ("x86-64", best)
    assert isa_with("v4")[0] == best                    # never above what the CPU has
    assert isa_with("no-such-level") == (best, best)    # unknown: ignored
