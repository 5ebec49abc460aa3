# The extension is declared here because pyproject.toml cannot say py_limited_api.
import glob
import os
import platform

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

# Kernels built on stencil_group (rv_group.h) work in eight-float registers; where the compiler
# widens their other loops to 16 floats, those loads of what the groups stored stall on store
# forwarding (cubic 7%, the sub-grid 2-6% slower).  The linear row kernel gains from 16.
NARROW_VECTORS = {"rv_cubic.c", "rv_subrow.c"}


class BuildExt(build_ext):
    def build_extensions(self):
        compile_one = getattr(self.compiler, "_compile", None)
        x86 = platform.machine().lower() in ("x86_64", "amd64")
        if self.compiler.compiler_type == "unix" and x86 and compile_one is not None:
            def _compile(obj, src, ext, cc_args, extra_postargs, pp_opts):
                if os.path.basename(src) in NARROW_VECTORS:
                    extra_postargs = list(extra_postargs) + ["-mprefer-vector-width=256"]
                return compile_one(obj, src, ext, cc_args, extra_postargs, pp_opts)

            self.compiler._compile = _compile
        super().build_extensions()


src = os.path.join("src", "rayvolume_core")
setup(
    ext_modules=[
        Extension(
            "rayvolume_core._core",
            sources=sorted(glob.glob(os.path.join(src, "*.c"))),
            depends=sorted(glob.glob(os.path.join(src, "*.h"))),
            define_macros=[("Py_LIMITED_API", "0x030B0000")],
            py_limited_api=True,
            # -std=c11 turns off GCC's fusing of a * b + c into one FMA instruction (fp_contract, which
            # clang does by default): asked for, it is 3-10% faster, and rounds once instead of twice
            extra_compile_args=["-std=c11", "-O3", "-ffp-contract=fast", "-fno-math-errno", "-fno-trapping-math",
                                "-Wall", "-Wextra",
                                "-Wno-unused-parameter", "-pthread", "-D_GNU_SOURCE"],
            extra_link_args=["-pthread"],
        )
    ],
    cmdclass={"build_ext": BuildExt},
    options={"bdist_wheel": {"py_limited_api": "cp311"}},
)
