"""The add-on's import graph, read with ast (nothing is imported): no cycles, counting the imports
inside functions too, and the pure-logic layer never reaching bpy or the Blender layer."""
import ast
from pathlib import Path

from tests.helpers import cycles

ADDON = Path(__file__).resolve().parents[2] / "addon"
BLENDER_ONLY = {"bpy", "bpy_extras", "mathutils", "gpu", "bmesh"}


def module_name(path):
    parts = ["addon", *path.relative_to(ADDON).with_suffix("").parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules():
    return {module_name(p): p for p in sorted(ADDON.rglob("*.py"))}


def imports(name, path, known):
    """-> (add-on modules imported anywhere in the file, top-level names of outside imports)."""
    is_pkg = path.name == "__init__.py"
    inside, outside = set(), set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for a in node.names:
                (inside if a.name in known else outside).add(a.name if a.name in known else a.name.split(".")[0])
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                pkg = name.split(".") if is_pkg else name.split(".")[:-1]
                base = ".".join(pkg[:len(pkg) - node.level + 1] + ([node.module] if node.module else []))
            else:
                base = node.module
            if base not in known and not base.startswith("addon"):
                outside.add(base.split(".")[0])
                continue
            subs = [f"{base}.{a.name}" for a in node.names if f"{base}.{a.name}" in known]
            inside.update(subs if subs else [base])
            if len(subs) < len(node.names):    # names taken from the module itself
                inside.add(base)
    inside.discard(name)
    return inside, outside


def graph():
    known = modules()
    return {n: imports(n, p, known) for n, p in known.items()}


def test_the_graph_sees_imports_inside_functions():
    g = graph()
    assert "addon.logic.atlas" in g["addon.blender.shading.node_groups"][0]
    assert "bpy" in g["addon.blender.shading.node_groups"][1]
    # grids_read imports openvdb only inside a function
    assert "openvdb" in g["addon.blender.build.grids_read"][1]
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_import_cycle_in_the_addon():
    g = graph()
    found = cycles({n: inside & g.keys() for n, (inside, _) in g.items()})
    assert found == [], f"import cycles: {found}"


def test_logic_imports_neither_bpy_nor_the_blender_layer():
    for name, (inside, outside) in graph().items():
        if name.startswith("addon.logic"):
            assert not outside & BLENDER_ONLY, (name, outside & BLENDER_ONLY)
            assert not {m for m in inside if m.startswith("addon.blender")}, name


# The Blender layer's folders are layers: each may import only the ones below it.
LAYERS = [("addon.blender.ui",), ("addon.blender.scene_setup", "addon.blender.handlers", "addon.blender.bake"),
          ("addon.blender.build",), ("addon.blender.shading",)]


def layer_of(name):
    for depth, prefixes in enumerate(LAYERS):
        if any(name == p or name.startswith(p + ".") for p in prefixes):
            return depth
    return None


def test_blender_layers_import_only_downwards():
    for name, (inside, _) in graph().items():
        mine = layer_of(name)
        if mine is None:
            continue
        upward = {m for m in inside if layer_of(m) is not None and layer_of(m) < mine}
        assert not upward, f"{name} imports a layer above it: {sorted(upward)}"
