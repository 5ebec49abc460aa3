"""The C core's files depend on each other without a loop: read from the sources (no build), a .c
file depends on another when it calls a function defined there (headers only declare them). The
Python glue (_core.c) may call every kernel; no kernel calls back into the glue."""
import re
from pathlib import Path

from tests.helpers import cycles

SRC = Path(__file__).resolve().parents[2] / "rayvolume_core" / "src" / "rayvolume_core"
GLUE = "_core.c"


def _strip(text):
    text = re.sub(r"/\*.*?\*/", " ", text, flags=re.S)
    return re.sub(r"//[^\n]*", " ", text)


def definitions(files):
    """Function name -> the .c file defining it (external linkage: a top-level definition that is
    not static)."""
    found = {}
    for f, text in files.items():
        if not f.endswith(".c"):
            continue
        for m in re.finditer(r"^(?!static\b)(?:[A-Za-z_][\w\s\*]*?)\b([a-z_]\w*)\s*\(([^;{]*)\)\s*\{",
                             text, flags=re.M):
            if m.group(1) not in ("if", "for", "while", "switch", "return", "sizeof"):
                found.setdefault(m.group(1), f)
    return found


def graph():
    files = {p.name: _strip(p.read_text()) for p in sorted(SRC.glob("*.c"))}
    defs = definitions(files)
    edges = {f: set() for f in files}
    for f, text in files.items():
        for name, where in defs.items():
            if where != f and re.search(r"\b" + re.escape(name) + r"\s*\(", text):
                edges[f].add(where)
    return edges, defs


def test_the_reader_sees_definitions_calls_and_loops():
    edges, defs = graph()
    assert defs.get("rv_fill") == "rv_cells.c" and defs.get("rv_run_persp") == "rv_persp.c"
    assert "rv_job.c" in edges[GLUE] and "rv_persp.c" in edges["rv_job.c"]
    assert cycles({"a.c": {"b.c"}, "b.c": {"c.c"}, "c.c": {"a.c"}}) == [["a.c", "b.c", "c.c"]]


def test_no_loop_between_the_core_files():
    edges, _ = graph()
    assert cycles(edges) == [], f"files that depend on each other in a loop: {cycles(edges)}"


def test_no_kernel_calls_into_the_python_glue():
    edges, _ = graph()
    callers = sorted(f for f, deps in edges.items() if GLUE in deps)
    assert callers == [], f"{callers} depend on {GLUE}"
