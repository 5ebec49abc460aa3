"""Build the installable extension: one zip per platform, dist/rayvolume-<version>-<platform>.zip, each
with that platform's abi3 core wheel inside (Blender's `--split-platforms` convention).

    .venv/bin/python tools/build_extension.py [--dist DIR] [--wheels DIR]

--wheels DIR: package the wheels found there (tools/build_wheels.py writes all five to dist/wheels;
`make extension` does both).  Without it: build this machine's wheel with pip and package that one.

Steps: copy addon/ into a staging folder with the wheels under wheels/; list them in the staged
manifest (`wheels = [...]`, `platforms = [...]` of those wheels); zip with Blender's own extension
tool (`build --split-platforms`), which ships in the bpy wheel, so no Blender binary is needed.
addon/ itself is never modified.
"""
import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
ADDON = REPO / "addon"
CORE = REPO / "rayvolume_core"
# Blender's platform name for each wheel platform tag this script can package.
PLATFORMS = {"linux_x86_64": "linux-x64", "manylinux_2_17_x86_64": "linux-x64", "manylinux_2_28_x86_64": "linux-x64",
             "manylinux_2_17_aarch64": "linux-arm64", "manylinux_2_28_aarch64": "linux-arm64",
             "macosx_11_0_arm64": "macos-arm64", "macosx_11_0_x86_64": "macos-x64", "win_amd64": "windows-x64"}


def blender_ext_tool():
    """blender_ext.py inside the installed bpy wheel (path differs per Blender version), or $BLENDER_EXT_TOOL."""
    import site
    if os.environ.get("BLENDER_EXT_TOOL"):
        return Path(os.environ["BLENDER_EXT_TOOL"])
    roots = [Path(p) for p in site.getsitepackages() + [site.getusersitepackages()]]
    found = sorted(f for r in roots for f in r.glob("bpy/*/scripts/addons_core/bl_pkg/cli/blender_ext.py"))
    if not found:
        raise FileNotFoundError(f"blender_ext.py not found in {[str(r) for r in roots]}; run `make venv`")
    return found[-1]


def build_core_wheel(into):
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
                    str(CORE), "-w", str(into)], check=True)
    wheels = sorted(Path(into).glob("rayvolume_core-*.whl"))
    if len(wheels) != 1:
        raise RuntimeError(f"expected one rayvolume_core wheel in {into}, found {[w.name for w in wheels]}")
    wheel = wheels[0]
    if "-abi3-" not in wheel.name:
        raise RuntimeError(f"{wheel.name} is not an abi3 wheel; Blender 5.1+ (Python 3.13) would refuse it")
    return wheel


def wheel_platform(wheel):
    tag = wheel.stem.split("-")[-1]
    if tag not in PLATFORMS:
        raise RuntimeError(f"wheel platform {tag!r} has no Blender platform name; known: {sorted(PLATFORMS)}")
    return PLATFORMS[tag]


def staged_manifest(text, wheel_names, platforms):
    """The manifest with wheels/platforms set. Top-level TOML keys must precede the first [table]."""
    if isinstance(wheel_names, str):
        wheel_names = [wheel_names]
    if isinstance(platforms, str):
        platforms = [platforms]
    lines = [ln for ln in text.splitlines() if not re.match(r"\s*(wheels|platforms)\s*=", ln)]
    first_table = next((i for i, ln in enumerate(lines) if ln.lstrip().startswith("[")), len(lines))
    quoted = lambda items: ", ".join(f'"{x}"' for x in items)  # noqa: E731
    extra = [f"wheels = [{quoted('./wheels/' + w for w in wheel_names)}]", f"platforms = [{quoted(platforms)}]", ""]
    out = "\n".join(lines[:first_table] + extra + lines[first_table:]) + "\n"
    tomllib.loads(out)  # fail here, with the parser's message, rather than inside Blender
    return out


def build(dist, wheels=None):
    """The zips, one per platform of the wheels (default: this machine's, built here)."""
    manifest = tomllib.loads((ADDON / "blender_manifest.toml").read_text())
    version = manifest["version"]
    dist.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="rayvolume-ext-") as tmp:
        tmp = Path(tmp)
        wheels = [Path(w) for w in wheels] if wheels else [build_core_wheel(tmp / "wheel")]
        by_platform = {}
        for w in wheels:
            if "-abi3-" not in w.name:
                raise RuntimeError(f"{w.name} is not an abi3 wheel; Blender 5.1+ (Python 3.13) would refuse it")
            by_platform.setdefault(wheel_platform(w), []).append(w)
        dupes = {p: [w.name for w in ws] for p, ws in by_platform.items() if len(ws) > 1}
        if dupes:
            raise RuntimeError(f"more than one wheel for a platform: {dupes}")
        platforms = sorted(by_platform)
        stage = tmp / "stage"
        shutil.copytree(ADDON, stage, ignore=shutil.ignore_patterns("__pycache__", "*.pyc", ".*"))
        (stage / "wheels").mkdir()
        for w in wheels:
            shutil.copy2(w, stage / "wheels" / w.name)
        text = (stage / "blender_manifest.toml").read_text()
        (stage / "blender_manifest.toml").write_text(staged_manifest(text, [w.name for w in wheels], platforms))
        targets = [dist / f"{manifest['id']}-{version}-{p.replace('-', '_')}.zip" for p in platforms]
        for t in targets:
            if t.exists():
                t.unlink()
        subprocess.run([sys.executable, str(blender_ext_tool()), "build", "--source-dir", str(stage),
                        "--output-filepath", str(dist / f"{manifest['id']}-{version}.zip"), "--split-platforms"],
                       check=True)
    missing = [t.name for t in targets if not t.is_file()]
    if missing:
        raise RuntimeError(f"the extension tool reported success but wrote no {missing}")
    return targets


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dist", type=Path, default=REPO / "dist", help="output folder (default dist/)")
    ap.add_argument("--wheels", type=Path, help="package every rayvolume_core wheel in this folder")
    args = ap.parse_args(argv)
    wheels = sorted(args.wheels.glob("rayvolume_core-*.whl")) if args.wheels else None
    if args.wheels and not wheels:
        raise SystemExit(f"no rayvolume_core wheels in {args.wheels}: run tools/build_wheels.py (make wheels)")
    for z in build(args.dist.resolve(), wheels):
        print(f"built {z}")


if __name__ == "__main__":
    main()
