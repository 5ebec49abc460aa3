"""Write tools/cross/python3.def: the exports of Windows' python3.dll (the stable ABI), from which
tools/build_wheels.py makes the import library the Windows module links against.

    python3.11 tools/gen_python3_def.py [--python-lib PATH]

The names come from CPython's own list of the stable ABI (test/test_stable_abi_ctypes.py, generated
from Misc/stable_abi.toml), with the Windows-only names and the two functions it leaves out; which are data (marked DATA) from the symbol
types of this machine's libpython3.11.so (the Windows-only one, PyExc_WindowsError, is data too).
The output is committed, so a build needs neither.
"""
import argparse
import ast
import subprocess
import sys
import sysconfig
from pathlib import Path

OUT = Path(__file__).resolve().parent / "cross" / "python3.def"


def stable_abi_names():
    src = Path(sysconfig.get_paths()["stdlib"]) / "test" / "test_stable_abi_ctypes.py"
    tree = ast.parse(src.read_text())
    names = []
    for node in ast.walk(tree):
        # SYMBOL_NAMES = (...) and the `SYMBOL_NAMES += (...)` under feature macros
        if isinstance(node, ast.Assign) and any(getattr(t, "id", "") == "SYMBOL_NAMES" for t in node.targets):
            names += ast.literal_eval(node.value)
        elif isinstance(node, ast.If) and isinstance(node.test, ast.Subscript):
            macro = ast.literal_eval(node.test.slice)
            on_windows = {"MS_WINDOWS": True, "HAVE_FORK": False, "USE_STACKCHECK": False,
                          "PY_HAVE_THREAD_NATIVE_ID": True, "Py_REF_DEBUG": False}[macro]
            if on_windows:
                for stmt in node.body:
                    names += ast.literal_eval(stmt.value)
    # the two functions the ctypes test leaves out, as not exported on every platform (bpo-44133);
    # python3.dll exports both
    names += ["PyModule_Create2", "PyModule_FromDefAndSpec2"]
    return sorted(set(names))


def data_names(lib):
    out = subprocess.run(["nm", "-D", "--defined-only", str(lib)], capture_output=True, text=True, check=True).stdout
    return {parts[2] for parts in (ln.split() for ln in out.splitlines()) if len(parts) == 3 and parts[1] in "DBRdbr"}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--python-lib", type=Path, default=Path(sysconfig.get_config_var("LIBDIR")) / "libpython3.11.so")
    args = ap.parse_args()
    if sys.version_info[:2] != (3, 11):
        sys.exit("run with Python 3.11: the module's limited API is 3.11's")
    data = data_names(args.python_lib) | {"PyExc_WindowsError"}
    names = stable_abi_names()
    lines = ["; python3.dll's exports: the stable ABI of Python 3.11 (tools/gen_python3_def.py)",
             "LIBRARY python3.dll", "EXPORTS"]
    lines += [f"    {n} DATA" if n in data else f"    {n}" for n in names]
    OUT.write_text("\n".join(lines) + "\n")
    print(f"wrote {OUT}: {len(names)} names, {sum(n in data for n in names)} data")


if __name__ == "__main__":
    main()
