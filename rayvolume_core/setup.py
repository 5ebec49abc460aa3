# The extension is declared here because pyproject.toml cannot say py_limited_api.  Its objects
# are compiled by build_config.units (per-file flags, the kernels once per x86-64 level) through
# the compiler's public compile(); the link is setuptools' own.
import os
import platform
import sys

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import build_config  # noqa: E402

SRC = os.path.join("src", "rayvolume_core")


class BuildExt(build_ext):
    def build_extension(self, ext):
        x86 = platform.machine().lower() in ("x86_64", "amd64")
        objects = []
        for tag, srcs, macros, flags in build_config.units(SRC, x86, windows=sys.platform == "win32"):
            objects += self.compiler.compile(srcs, output_dir=os.path.join(self.build_temp, tag),
                                             macros=ext.define_macros + macros, include_dirs=ext.include_dirs,
                                             extra_postargs=flags, depends=ext.depends)
        ext.sources = []
        ext.extra_objects = objects
        super().build_extension(ext)


setup(
    ext_modules=[
        Extension(
            "rayvolume_core._core",
            sources=build_config.sources(SRC),
            depends=build_config.sources(SRC) + build_config.headers(SRC),
            define_macros=[build_config.LIMITED_API],
            py_limited_api=True,
            extra_link_args=[] if sys.platform == "win32" else ["-pthread"],
        )
    ],
    cmdclass={"build_ext": BuildExt},
    options={"bdist_wheel": {"py_limited_api": "cp311"}},
)
