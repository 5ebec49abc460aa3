"""tools/check_binaries.py, which vets every cross-built wheel (make wheels): it must accept this
machine's own module and refuse it as any other platform's, or as a binary without its init."""
import sys
from pathlib import Path

import pytest

import rayvolume_core._core as core

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "tools"))
import check_binaries  # noqa: E402

MODULE = Path(core.__file__)


def test_this_machines_module_passes_as_linux_x64():
    # (`make core` links against this machine's glibc; the wheels, against 2.28's symbols)
    info = check_binaries.check_module(MODULE, "linux-x64", glibc_max=(99, 0))
    assert info["format"] == "elf" and "PyInit__core" in info["exports"]
    assert "libc.so.6" in info["imports"]


@pytest.mark.parametrize("platform", ["linux-arm64", "windows-x64", "macos-arm64", "macos-x64"])
def test_it_is_refused_as_another_platforms(platform):
    with pytest.raises(check_binaries.BadBinary):
        check_binaries.check_module(MODULE, platform)


def test_a_binary_without_pyinit_is_refused(tmp_path):
    data = bytearray(MODULE.read_bytes())
    at = data.find(b"PyInit__core\0")
    assert at > 0
    data[at:at + 6] = b"PyXnit"
    broken = tmp_path / "_core.abi3.so"
    broken.write_bytes(bytes(data))
    with pytest.raises(check_binaries.BadBinary, match="PyInit__core"):
        check_binaries.check_module(broken, "linux-x64", glibc_max=(99, 0))
