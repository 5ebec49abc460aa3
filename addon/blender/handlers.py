"""Per-frame updates. Each handler: @persistent, a cheap guard, then a plain function."""
import bpy
from bpy.app.handlers import persistent

from . import names, scene_setup, state
from .build import volume_slices

_busy = False   # our own image/mesh writes trigger depsgraph updates; do not recurse into them


def _active(scene):
    s = getattr(scene, "rayvolume", None)
    return s is not None and s.is_setup and s.enabled


def update_scene(scene, depsgraph, tidy=False):
    """tidy: also remove the parts of volumes that left the scene (frame changes, not renders)."""
    global _busy
    if _busy:
        return 0
    _busy = True
    try:
        if depsgraph is None:
            depsgraph = bpy.context.evaluated_depsgraph_get()
        return scene_setup.refresh(scene, depsgraph, tidy=tidy)
    finally:
        _busy = False


def _rendering():
    is_job_running = getattr(bpy.app, "is_job_running", None)
    return bool(is_job_running and is_job_running("RENDER"))


@persistent
def on_frame_change(scene, depsgraph=None):
    if not _active(scene):
        return
    # Removing a deleted volume's datablocks is left out while a render job runs.
    update_scene(scene, depsgraph, tidy=not _rendering())


@persistent
def on_load_post(*_args):
    # Another file: nothing remembered holds for it (the same ids come back when a file is reopened).
    # Its atlases come back blank (generated images): rebuild the active scene's now.
    state.forget()
    scene = bpy.context.scene
    if scene is None or not _active(scene):
        return
    update_scene(scene, None)


@persistent
def on_render_pre(scene, depsgraph=None):
    s = getattr(scene, "rayvolume", None)
    if s is not None and s.is_setup:
        # Cycles renders the volumes themselves: the slices (dozens of transparent layers, past
        # Cycles' transparent bounce limit) are for Eevee only.
        volume_slices.show_for_engine(scene)
    if not _active(scene):
        return
    update_scene(scene, depsgraph)


@persistent
def on_depsgraph_update(scene, depsgraph=None):
    # The viewport case: the camera or a volume moved. Ignore our own writes (images, hull).
    if not _active(scene) or _busy or depsgraph is None:
        return
    for u in depsgraph.updates:
        idb = u.id
        if names.tagged(idb):
            continue
        moved = isinstance(idb, bpy.types.Object) and u.is_updated_transform
        if moved or isinstance(idb, (bpy.types.Material, bpy.types.Volume, bpy.types.Camera,
                                     bpy.types.Light, bpy.types.World)):
            # The inputs hash decides whether anything is rebuilt.
            update_scene(scene, depsgraph)
            return


HANDLERS = (("frame_change_post", on_frame_change), ("render_pre", on_render_pre),
            ("depsgraph_update_post", on_depsgraph_update), ("load_post", on_load_post))


def register():
    for attr, fn in HANDLERS:
        getattr(bpy.app.handlers, attr).append(fn)


def unregister():
    for attr, fn in reversed(HANDLERS):
        lst = getattr(bpy.app.handlers, attr)
        while fn in lst:
            lst.remove(fn)
