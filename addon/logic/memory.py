"""The memory budget: how many bytes a volume's grid, ray-volume build and atlas take, checked
before anything is allocated (docs/memory.md).

A volume's arrays cover the active bounding box of its grids, whatever their sparsity: two active
voxels 1000 voxels apart make a 10^9-voxel box. The estimate per voxel follows what the add-on
allocates; a volume over the budget is refused with a message naming the size.
"""
import os

DEFAULT_FRACTION = 0.25         # automatic budget: this fraction of the machine's physical memory
FALLBACK_PHYSICAL = 8 << 30     # where the system does not say (os.sysconf missing)
MIB = 1 << 20

# Bytes per voxel of the grid as read (docs/memory.md, "What is counted"): each grid channel as
# float32, the evaluated extinction (4, RGB 12), emission (12), scattering (4) and up to three
# temporaries of the material's evaluation (12 each).
READ_BYTES = 4 + 12 + 4 + 36
READ_BYTES_RGB = 8
# Per voxel built: the resampled copy (16), the core's padded cells (32) and outputs (16), the
# whole-grid outputs a culled build is written into (16).
BUILD_BYTES = 80
BUILD_BYTES_RGB = 24
# Per atlas pixel: the packed buffer, Blender's float image, the copy it is set from and the
# (software) GL texture, 16 bytes each; the RGB transmittance atlas as much again.
ATLAS_BYTES = 64


def physical_memory():
    """Bytes of physical memory, or FALLBACK_PHYSICAL where the system does not say."""
    try:
        n = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):
        return FALLBACK_PHYSICAL
    return int(n) if n > 0 else FALLBACK_PHYSICAL


def budget_bytes(setting_mib, physical=None):
    """The budget for a setting in MiB; 0 means automatic (DEFAULT_FRACTION of physical memory)."""
    s = int(setting_mib)
    if s < 0:
        raise ValueError(f"setting_mib must be >= 0, not {setting_mib}")
    if s > 0:
        return s * MIB
    return int(DEFAULT_FRACTION * (physical_memory() if physical is None else int(physical)))


def voxels(shape):
    n = 1
    for x in shape:
        n *= int(x)
    return n


def read_bytes(shape, channels, rgb=False):
    """Bytes to read and evaluate a grid box; channels: the float channels of the grids read."""
    return voxels(shape) * (4 * int(channels) + READ_BYTES + (READ_BYTES_RGB if rgb else 0))


def build_bytes(shape, atlas_pixels, rgb=False):
    """Bytes of one ray-volume build of `shape` voxels into an atlas of `atlas_pixels` pixels."""
    return voxels(shape) * (BUILD_BYTES + (BUILD_BYTES_RGB if rgb else 0)) \
        + int(atlas_pixels) * ATLAS_BYTES * (2 if rgb else 1)


def _dims(shape):
    return "x".join(str(int(x)) for x in shape)


def _size(n):
    return f"{n / (1 << 30):.1f} GiB" if n >= 1 << 30 else f"{n / MIB:.0f} MiB"


def check_read(shape, channels, budget, rgb=False):
    """-> None if reading this grid box fits the budget, else the reason (for a report)."""
    need = read_bytes(shape, channels, rgb)
    if need <= budget:
        return None
    return (f"its grids' active box is {_dims(shape)} voxels, about {_size(need)} to read, over the "
            f"memory budget of {_size(budget)} (Ray-Volume Fog panel: Memory Budget); the grid is read "
            "whole before Resolution Scale applies, so give the source a coarser voxel size or a smaller "
            "active region, or raise the budget")


def suggested_scale(shape, atlas_pixels, budget, rgb=False):
    """The largest Resolution Scale (a multiple of 0.05, at least 0.1) whose build of a grid of
    `shape` at scale 1 would fit the budget, assuming its cost scales with the voxel count."""
    need = build_bytes(shape, atlas_pixels, rgb)
    if need <= budget:
        return 1.0
    s = (budget / need) ** (1.0 / 3.0)
    return max(0.1, int(s * 20) / 20.0)


def check_build(shape, atlas_pixels, budget, rgb=False, scale=1.0):
    """-> None if building `shape` voxels into an atlas of `atlas_pixels` fits the budget, else the
    reason, with a Resolution Scale that would fit (scale: the one that gave `shape`)."""
    need = build_bytes(shape, atlas_pixels, rgb)
    if need <= budget:
        return None
    fit = suggested_scale(shape, atlas_pixels, budget, rgb) * float(scale)
    return (f"its ray-volume would be {_dims(shape)} voxels, about {_size(need)}, over the memory budget "
            f"of {_size(budget)} (Ray-Volume Fog panel: Memory Budget); lower its Resolution Scale "
            f"(about {max(0.1, round(fit, 2)):g} fits) or raise the budget")
