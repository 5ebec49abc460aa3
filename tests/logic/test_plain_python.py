"""addon/logic is plain CPython: importing it (and every module in it) with bpy and mathutils
blocked works, although the package above it is the Blender add-on."""
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
BLOCK = "import sys; sys.modules['bpy'] = None; sys.modules['mathutils'] = None; sys.modules['bpy_extras'] = None; "


def _run(code):
    return subprocess.run([sys.executable, "-c", BLOCK + code], cwd=REPO, capture_output=True, text=True)


def test_blocking_bpy_is_seen():
    """The check below could fail: with bpy blocked the Blender layer does not import."""
    proc = _run("import addon.blender.props")
    assert proc.returncode != 0 and "bpy" in proc.stderr


def test_addon_logic_imports_without_bpy():
    mods = sorted(p.stem for p in (REPO / "addon" / "logic").glob("*.py") if p.stem != "__init__")
    assert "atlas" in mods and "vdb_io" in mods
    proc = _run("import importlib, addon.logic; "
                + "; ".join(f"importlib.import_module('addon.logic.{m}')" for m in mods)
                + "; print('bpy' in sys.modules and sys.modules['bpy'] is not None)")
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "False"
