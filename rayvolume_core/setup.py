# The extension is declared here because pyproject.toml cannot say py_limited_api.
import glob
import os

from setuptools import Extension, setup

src = os.path.join("src", "rayvolume_core")
setup(
    ext_modules=[
        Extension(
            "rayvolume_core._core",
            sources=sorted(glob.glob(os.path.join(src, "*.c"))),
            depends=sorted(glob.glob(os.path.join(src, "*.h"))),
            define_macros=[("Py_LIMITED_API", "0x030B0000")],
            py_limited_api=True,
            extra_compile_args=["-std=c11", "-O3", "-fno-math-errno", "-fno-trapping-math", "-Wall", "-Wextra",
                                "-Wno-unused-parameter", "-pthread", "-D_GNU_SOURCE"],
            extra_link_args=["-pthread"],
        )
    ],
    options={"bdist_wheel": {"py_limited_api": "cp311"}},
)
