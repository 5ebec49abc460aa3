"""Ray-volume fog for Eevee: volumes + camera -> ray-volume images -> generated node trees.

Works as a Blender extension (bl_ext.<repo>.rayvolume) and as a plain package (`import addon`).
The Blender layer is imported by register(), not here, so that `import addon.logic` needs no bpy.
"""


def _modules():
    from .blender import handlers, lights_props, props
    from .blender.ui import compare_cycles, lights_panel, operators, panel
    return (props, lights_props, operators, compare_cycles, panel, lights_panel, handlers)


def register():
    for m in _modules():
        m.register()


def unregister():
    for m in reversed(_modules()):
        m.unregister()
