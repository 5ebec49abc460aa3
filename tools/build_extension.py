"""Build the installable extension zip: dist/rayvolume-<version>.zip with the core's abi3 wheel inside.

    .venv/bin/python tools/build_extension.py [--dist DIR]

Steps: build the rayvolume_core wheel (cp311-abi3, one wheel for Blender 4.2 through 5.x on this
platform); copy addon/ into a staging folder with the wheel under wheels/; list it in the staged
manifest (`wheels = [...]`, `platforms = [...]`); zip with Blender's own extension tool, which ships in
the bpy wheel, so no Blender binary is needed. addon/ itself is never modified.
"""
import argparse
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
PLATFORMS = {"linux_x86_64": "linux-x64", "manylinux_2_17_x86_64": "linux-x64",
             "macosx_11_0_arm64": "macos-arm64", "win_amd64": "windows-x64"}


def blender_ext_tool():
    """blender_ext.py inside the installed bpy wheel (path differs per Blender version)."""
    import site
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


def staged_manifest(text, wheel_name, platform):
    """The manifest with wheels/platforms set. Top-level TOML keys must precede the first [table]."""
    lines = [ln for ln in text.splitlines() if not re.match(r"\s*(wheels|platforms)\s*=", ln)]
    first_table = next((i for i, ln in enumerate(lines) if ln.lstrip().startswith("[")), len(lines))
    extra = [f'wheels = ["./wheels/{wheel_name}"]', f'platforms = ["{platform}"]', ""]
    out = "\n".join(lines[:first_table] + extra + lines[first_table:]) + "\n"
    tomllib.loads(out)  # fail here, with the parser's message, rather than inside Blender
    return out


def build(dist):
    manifest = tomllib.loads((ADDON / "blender_manifest.toml").read_text())
    version = manifest["version"]
    dist.mkdir(parents=True, exist_ok=True)
    target = dist / f"{manifest['id']}-{version}.zip"
    with tempfile.TemporaryDirectory(prefix="rayvolume-ext-") as tmp:
        tmp = Path(tmp)
        wheel = build_core_wheel(tmp / "wheel")
        stage = tmp / "stage"
        shutil.copytree(ADDON, stage, ignore=shutil.ignore_patterns("__pycache__", "*.pyc", ".*"))
        (stage / "wheels").mkdir()
        shutil.copy2(wheel, stage / "wheels" / wheel.name)
        text = (stage / "blender_manifest.toml").read_text()
        (stage / "blender_manifest.toml").write_text(staged_manifest(text, wheel.name, wheel_platform(wheel)))
        if target.exists():
            target.unlink()
        subprocess.run([sys.executable, str(blender_ext_tool()), "build", "--source-dir", str(stage),
                        "--output-filepath", str(target)], check=True)
    if not target.is_file():
        raise RuntimeError(f"the extension tool reported success but wrote no {target}")
    return target


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dist", type=Path, default=REPO / "dist", help="output folder (default dist/)")
    args = ap.parse_args(argv)
    print(f"built {build(args.dist.resolve())}")


if __name__ == "__main__":
    main()
