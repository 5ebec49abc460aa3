"""The one place that calls rayvolume_core (imported lazily: the add-on registers without it)."""


def core():
    import rayvolume_core
    return rayvolume_core


def build(extinction, emission, view, *, interpolation, subgrid, threads, clip_start, clip_end):
    """Rays start at the camera's clip_start and end at clip_end, as Blender's do (METHOD.md 4)."""
    kw = dict(view, interpolation=interpolation, subgrid=subgrid, threads=threads)
    if "eye" in view:
        kw.update(clip_start=float(clip_start), clip_end=float(clip_end))
    return core().build(extinction, emission, **kw)
