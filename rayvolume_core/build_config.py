"""How the core's C sources become objects, shared by setup.py (native builds) and
tools/build_wheels.py (cross builds), so that every wheel is compiled alike.

On x86-64 the hot loops (KERNELS) are compiled three times, for the baseline, x86-64-v3 (AVX2,
FMA) and x86-64-v4 (AVX-512), each with its level's suffix on the kernels' names
(RV_ISA_LEVEL, rv_platform.h); the core picks one when it loads.  Elsewhere once.
"""
import glob
import os

KERNELS = ("rv_batch.c", "rv_cubic.c", "rv_row.c", "rv_subrow.c")
LEVEL_FLAGS = {3: ["-march=x86-64-v3"], 4: ["-march=x86-64-v4"]}
# Kernels built on stencil_group (rv_group.h) work in eight-float registers; where the compiler
# widens their other loops to 16 floats, those loads of what the groups stored stall on store
# forwarding (cubic 7%, the sub-grid 2-6% slower).  The linear row kernel gains from 16.
NARROW_VECTORS = ("rv_cubic.c", "rv_subrow.c")
NARROW_FLAGS = ["-mprefer-vector-width=256"]
LIMITED_API = ("Py_LIMITED_API", "0x030B0000")

# -std=c11 turns off GCC's fusing of a * b + c into one FMA instruction (fp_contract, which clang
# does by default): asked for, it is 3-10% faster, and rounds once instead of twice.
COMMON_FLAGS = ["-std=c11", "-O3", "-ffp-contract=fast", "-fno-math-errno", "-fno-trapping-math",
                "-Wall", "-Wextra", "-Wno-unused-parameter"]
POSIX_FLAGS = ["-pthread", "-D_GNU_SOURCE"]


def sources(src_dir):
    return sorted(glob.glob(os.path.join(src_dir, "*.c")))


def headers(src_dir):
    return sorted(glob.glob(os.path.join(src_dir, "*.h")))


def units(src_dir, x86_64, windows=False):
    """The module's objects as groups: (tag, sources, macros, flags); tag names the build folder."""
    common = COMMON_FLAGS + ([] if windows else POSIX_FLAGS)
    groups = []
    for level in ((0, 3, 4) if x86_64 else (0,)):
        srcs = sources(src_dir) if level == 0 else [os.path.join(src_dir, k) for k in KERNELS]
        macros = [] if level == 0 else [("RV_ISA_LEVEL", str(level))]
        extra = LEVEL_FLAGS.get(level, [])
        wide = [s for s in srcs if os.path.basename(s) not in NARROW_VECTORS]
        narrow = [s for s in srcs if os.path.basename(s) in NARROW_VECTORS]
        groups.append((f"v{level}", wide, macros, common + extra))
        if x86_64:
            groups.append((f"v{level}-narrow", narrow, macros, common + extra + NARROW_FLAGS))
        else:
            groups[-1] = (f"v{level}", wide + narrow, macros, common + extra)
    return [g for g in groups if g[1]]
