"""Ray-volume fog for Eevee: volumes + camera -> ray-volume images -> generated node trees.

Works as a Blender extension (bl_ext.<repo>.rayvolume) and as a plain package (`import addon`).
"""
from .blender import compare_cycles, handlers, operators, panel, props

_MODULES = (props, operators, compare_cycles, panel, handlers)


def register():
    for m in _MODULES:
        m.register()


def unregister():
    for m in reversed(_MODULES):
        m.unregister()
