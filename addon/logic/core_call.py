"""The one place that calls rayvolume_core (imported lazily: the add-on registers without it)."""


def core():
    import rayvolume_core
    return rayvolume_core


def build(extinction, emission, view, *, interpolation, subgrid, threads, clip_start, clip_end):
    """Rays start at the camera's clip_start and end at clip_end, as Blender's do (docs/method.md 4):
    from the eye (perspective) or the camera plane through view['origin'] (orthographic); an
    orthographic view without an origin (a sun's) crosses the whole grid."""
    kw = dict(view, interpolation=interpolation, subgrid=subgrid, threads=threads)
    if "eye" in view or "origin" in view:
        kw.update(clip_start=float(clip_start), clip_end=float(clip_end))
    return core().build(extinction, emission, **kw)


def pack_atlas(color, transmittance, layout, out=None):
    """atlas.pack in one pass in C where the core has it (float32 C-contiguous inputs), else
    numpy. transmittance: an array or a number (the same everywhere)."""
    import numpy as np

    from . import atlas
    try:
        fast = getattr(core()._core, "_pack_atlas", None)
    except ImportError:
        fast = None
    if fast is None or not all(isinstance(a, np.ndarray) and a.dtype == np.float32 and a.flags.c_contiguous
                               for a in ((color,) if np.ndim(transmittance) == 0 else (color, transmittance))):
        return atlas.pack(color, transmittance, layout, out=out)
    shape = (layout.height, layout.width, 4)
    if out is None or out.shape != shape or out.dtype != np.float32 or not out.flags.c_contiguous:
        out = np.empty(shape, dtype=np.float32)
    t = None if np.ndim(transmittance) == 0 else transmittance
    fast(color, t, out, layout.cols, float(transmittance) if t is None else 1.0)
    return out
