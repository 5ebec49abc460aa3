"""Build the core's abi3 wheel (cp311-abi3) for every platform Blender ships on, on this machine.

    .venv/bin/python tools/build_wheels.py [--out dist/wheels] [--target NAME ...] [--jobs N]

Targets (Blender's platform names): linux-x64, linux-arm64, windows-x64, macos-arm64, macos-x64.
The compiler is zig's clang (pip package `ziglang`, through tools/zig-cc), which carries the C
libraries and linkers of all five; linux-x64 is compiled by GCC (the compiler `make core` uses, so
that the shipped kernels are the benchmarked ones) and linked by zig against glibc 2.28's symbols.
Objects and flags are build_config.units', as in setup.py.  Python's headers are this Python's
(the limited API's are the same everywhere) with tools/cross/windows/pyconfig.h for Windows;
Windows links python3.dll through an import library made by zig's dlltool from
tools/cross/python3.def (the stable ABI's names); macOS leaves Python's symbols to the loader
(-undefined dynamic_lookup), Linux too (as every extension module does).

Every wheel is checked by tools/check_binaries.py (format, architecture, exported PyInit__core,
what it imports) before it is written.
"""
import argparse
import base64
import hashlib
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import tomllib
import zipfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
CORE = REPO / "rayvolume_core"
SRC = CORE / "src" / "rayvolume_core"
CROSS = REPO / "tools" / "cross"
sys.path.insert(0, str(CORE))
sys.path.insert(0, str(REPO / "tools"))
import build_config  # noqa: E402
import check_binaries  # noqa: E402

# zig target, wheel platform tag, module file name; x86: kernels per CPU level
TARGETS = {
    "linux-x64": dict(zig="x86_64-linux-gnu.2.28", tag="manylinux_2_28_x86_64", module="_core.abi3.so",
                      x86=True, cc="gcc"),
    "linux-arm64": dict(zig="aarch64-linux-gnu.2.28", tag="manylinux_2_28_aarch64", module="_core.abi3.so", x86=False),
    "windows-x64": dict(zig="x86_64-windows-gnu", tag="win_amd64", module="_core.pyd", x86=True),
    "macos-arm64": dict(zig="aarch64-macos.11.0", tag="macosx_11_0_arm64", module="_core.abi3.so", x86=False),
    "macos-x64": dict(zig="x86_64-macos.11.0", tag="macosx_11_0_x86_64", module="_core.abi3.so", x86=True),
}
# Python's own build flags that matter for code (distutils passes them to every extension)
PY_FLAGS = ["-fwrapv", "-DNDEBUG"]


def zig_cc():
    return [str(REPO / "tools" / "zig-cc")]


def zig_env():
    return dict(os.environ, ZIG_PYTHON=sys.executable)


def run(cmd, **kw):
    r = subprocess.run(cmd, capture_output=True, text=True, env=zig_env(), **kw)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(map(str, cmd))}\n{r.stdout}{r.stderr}")
    return r


def compile_objects(name, t, work, jobs, skip=(), extra=()):
    """The module's objects for target name (build_config.units), less the sources named in skip,
    plus extra sources (compiled as the baseline ones are); returns their paths."""
    windows = name.startswith("windows")
    py_inc = Path(sysconfig.get_paths()["include"])
    if windows:
        # Python.h includes "pyconfig.h" from its own folder first: a copy with Windows' in it
        py_inc = shutil.copytree(py_inc, work / "include", ignore=shutil.ignore_patterns("pyconfig.h"),
                                 dirs_exist_ok=True)
        shutil.copy2(CROSS / "windows" / "pyconfig.h", py_inc / "pyconfig.h")
    incs = [f"-I{py_inc}", f"-I{SRC}"]
    macro = build_config.LIMITED_API
    jobs_list = []
    units = build_config.units(str(SRC), t["x86"], windows=windows)
    units[0] = (units[0][0], list(units[0][1]) + [str(e) for e in extra], units[0][2], units[0][3])
    for tag, srcs, macros, flags in units:
        out = work / tag
        out.mkdir(parents=True, exist_ok=True)
        defs = [f"-D{macro[0]}={macro[1]}"] + [f"-D{k}={v}" for k, v in macros]
        for s in srcs:
            if Path(s).name in skip:
                continue
            obj = out / (Path(s).stem + ".o")
            if t.get("cc") == "gcc":
                cmd = ["gcc", "-fPIC"]
            else:
                cmd = zig_cc() + ["-target", t["zig"]] + ([] if windows else ["-fPIC"])
            jobs_list.append((cmd + PY_FLAGS + flags + defs + incs + ["-c", s, "-o", str(obj)], obj))
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        list(pool.map(lambda j: run(j[0]), jobs_list))
    return [str(o) for _, o in jobs_list]


def compile_module(name, t, work, jobs):
    windows = name.startswith("windows")
    objs = compile_objects(name, t, work, jobs)
    module = work / t["module"]
    link = zig_cc() + ["-target", t["zig"], "-shared", "-o", str(module)] + objs
    if windows:
        implib = work / "libpython3.a"
        run([sys.executable, "-m", "ziglang", "dlltool", "-d", str(CROSS / "python3.def"), "-l", str(implib),
             "-m", "i386:x86-64"])
        link += [str(implib)]
    elif name.startswith("macos"):
        link += ["-Wl,-undefined,dynamic_lookup"]
    else:
        link += ["-pthread"]
    run(link, cwd=work)
    return module


def record_line(arc, data):
    digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
    return f"{arc},sha256={digest},{len(data)}"


def write_wheel(module, tag, out_dir):
    project = tomllib.loads((CORE / "pyproject.toml").read_text())["project"]
    name, version = project["name"], project["version"]
    dist = name.replace("-", "_")
    files = {}
    for f in sorted(SRC.iterdir()):
        if f.suffix in (".py", ".pyi") or f.name == "py.typed":
            files[f"rayvolume_core/{f.name}"] = f.read_bytes()
    files[f"rayvolume_core/{module.name}"] = module.read_bytes()
    info = f"{dist}-{version}.dist-info"
    meta = ["Metadata-Version: 2.1", f"Name: {name}", f"Version: {version}", f"Summary: {project['description']}",
            f"License: {project['license']['text']}", f"Requires-Python: {project['requires-python']}"]
    meta += [f"Requires-Dist: {d}" for d in project.get("dependencies", [])]
    files[f"{info}/METADATA"] = ("\n".join(meta) + "\n").encode()
    files[f"{info}/WHEEL"] = ("Wheel-Version: 1.0\nGenerator: rayvolume tools/build_wheels.py\n"
                              f"Root-Is-Purelib: false\nTag: cp311-abi3-{tag}\n").encode()
    files[f"{info}/top_level.txt"] = b"rayvolume_core\n"
    record = [record_line(a, d) for a, d in files.items()] + [f"{info}/RECORD,,"]
    files[f"{info}/RECORD"] = ("\n".join(record) + "\n").encode()
    wheel = out_dir / f"{dist}-{version}-cp311-abi3-{tag}.whl"
    with zipfile.ZipFile(wheel, "w", zipfile.ZIP_DEFLATED) as z:
        for arc, data in files.items():
            zi = zipfile.ZipInfo(arc, date_time=(2024, 1, 1, 0, 0, 0))
            zi.external_attr = (0o755 if arc.endswith((".so", ".pyd")) else 0o644) << 16
            zi.compress_type = zipfile.ZIP_DEFLATED
            z.writestr(zi, data)
    return wheel


def build(names, out_dir, jobs):
    out_dir.mkdir(parents=True, exist_ok=True)
    built = []
    for name in names:
        t = TARGETS[name]
        for old in out_dir.glob(f"*-{t['tag']}.whl"):
            old.unlink()
        with tempfile.TemporaryDirectory(prefix=f"rv-{name}-") as work:
            module = compile_module(name, t, Path(work), jobs)
            check_binaries.check_module(module, name)
            wheel = write_wheel(module, t["tag"], out_dir)
        check_binaries.check_wheel(wheel, name)
        print(f"{name:12s} {wheel.name}")
        built.append(wheel)
    return built


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=REPO / "dist" / "wheels")
    ap.add_argument("--target", action="append", choices=sorted(TARGETS), help="default: all five")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    args = ap.parse_args(argv)
    if shutil.which("gcc") is None and any(TARGETS[n].get("cc") == "gcc" for n in (args.target or TARGETS)):
        sys.exit("gcc not found (linux-x64 is compiled by it): run `make venv`")
    build(args.target or list(TARGETS), args.out.resolve(), args.jobs)


if __name__ == "__main__":
    main()
