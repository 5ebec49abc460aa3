"""The core's kernels on Windows x64 under Wine, against this machine's (Linux x86-64) results.

    .venv/bin/python tools/platform_test.py [--keep DIR]
    .venv/bin/python tools/platform_test.py --arm64 ROOT SITE     (make test-arm64)

Builds tests/platform/driver.c with the core's sources (all but the Python glue) twice: for Linux
x86-64 with GCC, as the module is, and for Windows x64 with zig's clang, as the Windows wheel is
(tools/build_wheels.py's compile step).  The Linux driver must reproduce the Python module's results
bit for bit (so the driver builds the same volumes and jobs); the Windows one, run by wine64 at
every CPU level this machine has, must agree with them within rounding (linear: 1e-5 relative RMS;
cubic: CUBIC_TOL, the spread of Linux x86-64's own CPU levels),
and each run must be bitwise the same for 1, 2 and 4 threads (the driver checks that itself).

--arm64: the same cases through the linux-arm64 module (unpacked in SITE) by the arm64 Debian root's
Python under qemu-user, against this machine's results, with the same tolerances and thread check.
"""
import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "tools"))
sys.path.insert(0, str(REPO / "tests" / "platform"))
import build_wheels  # noqa: E402
import cases  # noqa: E402

DRIVER = REPO / "tests" / "platform" / "driver.c"
PYTHON_GLUE = ("_core.c", "rv_atlas.c")
# Linear: rounding alone.  Cubic's limiter can tip one way or the other at a voxel where FMA rounds
# differently, and the wavefront carries that on: on these volumes (kinks at the blobs' rims, hard
# edges) Linux x86-64's own baseline and AVX2 levels differ by up to 8.4e-3 RMS, as much as
# clang's build (any OS) differs from GCC's.
CUBIC_TOL = 1.5e-2


def build_driver(name, work):
    t = build_wheels.TARGETS[name]
    objs = build_wheels.compile_objects(name, t, work, os.cpu_count() or 1, skip=PYTHON_GLUE, extra=[DRIVER])
    exe = work / ("driver.exe" if name.startswith("windows") else "driver")
    if name.startswith("windows"):
        cmd = build_wheels.zig_cc() + ["-target", t["zig"], "-o", str(exe)] + objs
    else:
        cmd = ["gcc", "-o", str(exe)] + objs + ["-pthread", "-lm"]
    build_wheels.run(cmd, cwd=work)
    return exe


def wine():
    for w in ("wine64", "/usr/lib/wine/wine64", "wine"):
        if shutil.which(w) or Path(w).is_file():
            return w
    raise SystemExit("wine64 not found: run tools/ensure_wine.sh (make test-windows does)")


def run_driver(cmd, out, env_extra, work):
    env = dict(os.environ, **env_extra)
    env.setdefault("WINEPREFIX", str(work / "wineprefix"))
    env.setdefault("WINEDEBUG", "-all")
    r = subprocess.run(cmd + [str(out)], capture_output=True, text=True, env=env, timeout=1800)
    print(r.stdout.strip().splitlines()[0] if r.stdout.strip() else "(no output)",
          "|", r.stdout.strip().splitlines()[-1] if r.stdout.strip() else "")
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({r.returncode}):\n{r.stdout[-3000:]}{r.stderr[-3000:]}")
    return cases.read_driver_output(out), r.stdout


ARM64_CHILD = r"""
import sys
import numpy as np
sys.path.insert(0, sys.argv[2])
import cases
import rayvolume_core as rc
out, same = {}, []
for name, ext, emi, kw in cases.cases():
    runs = [rc.build(ext, emi, threads=th, **kw) for th in (1, 2, 4)]
    same.append(all(r[0].tobytes() == runs[0][0].tobytes() and r[1].tobytes() == runs[0][1].tobytes() for r in runs))
    out[name + "|c"], out[name + "|t"] = runs[0]
np.savez(sys.argv[1], **out)
print("isa", rc._core.isa()[0], "| thread counts differ in", len(same) - sum(same), "cases")
sys.exit(0 if all(same) else 1)
"""


def run_arm64(root, site, out):
    root, site = Path(root).resolve(), Path(site).resolve()
    env = dict(os.environ, PYTHONPATH=str(site))
    cmd = ["qemu-aarch64-static", "-L", str(root), str(root / "usr/bin/python3.11"), "-c", ARM64_CHILD, str(out),
           str(REPO / "tests" / "platform")]
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=3600)
    print(r.stdout.strip())
    if r.returncode != 0:
        raise SystemExit(f"arm64 run failed ({r.returncode}):\n{r.stdout[-3000:]}{r.stderr[-3000:]}")
    d = np.load(out)
    return {name: (d[name + "|c"], d[name + "|t"]) for name in (c[0] for c in cases.cases())}


def rel_rmse(a, b):
    return float(np.sqrt(((a - b) ** 2).mean()) / max(np.sqrt((b ** 2).mean()), 1e-30))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--keep", type=Path, help="build here and keep it (default: a temporary folder)")
    ap.add_argument("--arm64", nargs=2, metavar=("ROOT", "SITE"), help="compare the linux-arm64 module instead")
    args = ap.parse_args(argv)
    import rayvolume_core as rc
    from rayvolume_core import _core

    ref = {name: rc.build(ext, emi, threads=1, **kw) for name, ext, emi, kw in cases.cases()}
    if args.arm64:
        with tempfile.TemporaryDirectory() as tmp:
            got = run_arm64(*args.arm64, Path(tmp) / "arm64.npz")
        problems = []
        worst = {}
        for name, (c, t) in ref.items():
            tol = 1e-5 if "linear" in name else CUBIC_TOL
            worst[name] = max(rel_rmse(got[name][0], c), rel_rmse(got[name][1], t))
            if not worst[name] < tol:
                problems.append(f"arm64 {name}: relative RMS difference {worst[name]:.2e} > {tol:g}")
        top = max(worst, key=worst.get)
        print(f"linux-arm64 under qemu: {len(ref)} cases x 1/2/4 threads; largest difference from linux-x64: "
              f"{worst[top]:.2e} ({top}); linear at most {max(v for k, v in worst.items() if 'linear' in k):.2e}")
        if problems:
            raise SystemExit("\n".join(problems))
        print("arm64 comparison passed")
        return
    work = Path(tempfile.mkdtemp(prefix="rv-platform-")) if args.keep is None else args.keep.resolve()
    work.mkdir(parents=True, exist_ok=True)
    problems = []
    try:
        linux = build_driver("linux-x64", work / "linux")
        got, _ = run_driver([str(linux)], work / "linux.bin", {}, work)
        for name, (c, t) in ref.items():
            if got[name][0].tobytes() != c.tobytes() or got[name][1].tobytes() != t.tobytes():
                problems.append(f"linux driver {name}: not bitwise the module's result")
        print(f"linux-x64 driver: {len(ref)} cases, bitwise the module's: {not problems}")

        win = build_driver("windows-x64", work / "windows")
        levels = {"x86-64": ["v0"], "x86-64-v3": ["v0", "v3"], "x86-64-v4": ["v0", "v3", "v4"]}[_core.isa()[1]]
        for lv in levels:
            got, text = run_driver([wine(), str(win)], work / f"windows-{lv}.bin", {"RAYVOLUME_ISA": lv}, work)
            worst = {}
            for name, (c, t) in ref.items():
                if f"ok   {name}" not in text:
                    problems.append(f"windows {lv} {name}: thread counts differ")
                tol = 1e-5 if "linear" in name else CUBIC_TOL
                err = max(rel_rmse(got[name][0], c), rel_rmse(got[name][1], t))
                worst[name] = err
                if not err < tol:
                    problems.append(f"windows {lv} {name}: relative RMS difference {err:.2e} > {tol:g}")
            top = max(worst, key=worst.get)
            print(f"windows-x64 under wine, RAYVOLUME_ISA={lv}: {len(ref)} cases x 1/2/4 threads; largest "
                  f"difference from linux-x64: {worst[top]:.2e} ({top}); linear at most "
                  f"{max(v for k, v in worst.items() if 'linear' in k):.2e}")
    finally:
        if args.keep is None:
            shutil.rmtree(work, ignore_errors=True)
    if problems:
        raise SystemExit("\n".join(problems))
    print("platform test passed")


if __name__ == "__main__":
    main()
