"""Ray-volume fog for Eevee: volumes + camera -> ray-volume images -> generated node trees.

Works as a Blender extension (bl_ext.<repo>.rayvolume) and as a plain package (`import addon`).
"""
from .blender import compare_cycles, handlers, lights_panel, lights_props, operators, panel, props

_MODULES = (props, lights_props, operators, compare_cycles, panel, lights_panel, handlers)


def register():
    for m in _MODULES:
        m.register()


def unregister():
    for m in reversed(_MODULES):
        m.unregister()
