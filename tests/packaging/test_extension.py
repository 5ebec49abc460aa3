"""The packaged add-on works: the zip from tools/build_extension.py installs into a bpy session,
enables itself, runs its bundled abi3 core and renders a sample in Eevee close to Cycles."""
import json
import os
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "tools"))
import build_extension  # noqa: E402

# The main demo scene: fog with meshes in it, so the packaged add-on must build the ray-volume, the hull
# and the wrapped surface material. Tiny, because the first Eevee frame compiles its shaders.
SAMPLE = REPO / "blend_samples" / "fog_trees.blend"
SIZE = "64x36"
MIN_PSNR_DB = 38.0  # the add-on's own bar against Cycles (issue 3)


@pytest.fixture(scope="module")
def extension_zip(tmp_path_factory):
    zips = build_extension.build(tmp_path_factory.mktemp("dist"))   # this machine's platform only
    assert len(zips) == 1
    return zips[0]


def test_zip_holds_addon_manifest_and_abi3_wheel(extension_zip):
    version = tomllib.loads((REPO / "addon" / "blender_manifest.toml").read_text())["version"]
    assert extension_zip.name == f"rayvolume-{version}-linux_x64.zip"   # Blender's --split-platforms name
    with zipfile.ZipFile(extension_zip) as z:
        names = z.namelist()
        manifest = z.read("blender_manifest.toml").decode()
    wheels = [n for n in names if n.startswith("wheels/") and n.endswith(".whl")]
    assert len(wheels) == 1 and "-abi3-" in wheels[0], names
    assert f'"./{wheels[0]}"' in manifest and 'platforms = ["linux-x64"]' in manifest
    assert "__init__.py" in names
    assert not [n for n in names if "__pycache__" in n]


def test_manifest_rewrite_replaces_old_lists_before_the_first_table():
    text = 'id = "x"\nwheels = ["./wheels/old.whl"]\n\n[permissions]\nfiles = "y"\n'
    out = build_extension.staged_manifest(text, ["new.whl", "b.whl"], ["linux-x64", "windows-x64"])
    assert "old.whl" not in out and out.index("new.whl") < out.index("[permissions]")
    assert tomllib.loads(out)["platforms"] == ["linux-x64", "windows-x64"]


def test_unknown_wheel_platform_is_a_clear_error(tmp_path):
    with pytest.raises(RuntimeError, match="platform"):
        build_extension.wheel_platform(tmp_path / "rayvolume_core-0.1.0-cp311-abi3-plan9_mips.whl")


def test_installed_zip_enables_and_renders(extension_zip, tmp_path):
    home = tmp_path / "home"
    home.mkdir()
    env = dict(os.environ, HOME=str(home))  # Blender's user config and extensions go here, not to ~
    env.pop("BLENDER_USER_RESOURCES", None)
    proc = subprocess.run([sys.executable, str(Path(__file__).with_name("install_and_render.py")),
                           str(extension_zip), str(SAMPLE), str(tmp_path), SIZE],
                          env=env, capture_output=True, text=True, timeout=1200)
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")]
    assert proc.returncode == 0 and lines, proc.stdout[-3000:] + proc.stderr[-3000:]
    res = json.loads(lines[-1][len("RESULT "):])
    print(res)
    assert res["install"] == ["FINISHED"] and res["enabled"] and res["has_setup"]
    assert res["enabled_after_open"]
    assert str(home) in res["core_file"], f"core loaded from {res['core_file']}, not from the zip's wheel"
    assert res["setup"] == ["FINISHED"] and res["is_setup"]
    assert res["cycles_mean"] > 0.01  # the sample is not blank, so the PSNR below means something
    assert res["psnr_db"] >= MIN_PSNR_DB, res


def test_one_zip_per_platform_each_with_its_own_wheel(tmp_path):
    """make extension's packaging step (the wheels themselves: tools/build_wheels.py, make wheels)."""
    tags = {"linux-x64": "manylinux_2_28_x86_64", "linux-arm64": "manylinux_2_28_aarch64", "windows-x64": "win_amd64",
            "macos-arm64": "macosx_11_0_arm64", "macos-x64": "macosx_11_0_x86_64"}
    wheels = []
    for tag in tags.values():
        w = tmp_path / f"rayvolume_core-0.1.0-cp311-abi3-{tag}.whl"
        with zipfile.ZipFile(w, "w") as z:
            z.writestr("rayvolume_core/__init__.py", tag)
        wheels.append(w)
    zips = build_extension.build(tmp_path / "dist", wheels)
    version = tomllib.loads((REPO / "addon" / "blender_manifest.toml").read_text())["version"]
    assert sorted(z.name for z in zips) == sorted(f"rayvolume-{version}-{p.replace('-', '_')}.zip" for p in tags)
    for z in zips:
        platform = next(p for p in tags if z.name.endswith(p.replace("-", "_") + ".zip"))
        with zipfile.ZipFile(z) as zf:
            inside = [n for n in zf.namelist() if n.endswith(".whl")]
            manifest = tomllib.loads(zf.read("blender_manifest.toml").decode())
        assert inside == [f"wheels/rayvolume_core-0.1.0-cp311-abi3-{tags[platform]}.whl"], (z.name, inside)
        generated = manifest.get("build", {}).get("generated", {})
        assert generated.get("platforms", manifest["platforms"]) == [platform], manifest


def test_manifest_lists_the_five_platforms():
    manifest = tomllib.loads((REPO / "addon" / "blender_manifest.toml").read_text())
    assert sorted(manifest["platforms"]) == ["linux-arm64", "linux-x64", "macos-arm64", "macos-x64", "windows-x64"]
