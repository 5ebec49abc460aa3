"""Per-frame updates. Each handler: @persistent, a cheap guard, then a plain function."""
import bpy
from bpy.app.handlers import persistent

from . import names, scene_setup
from .build import volume_slices

_busy = False   # our own image/mesh writes trigger depsgraph updates; do not recurse into them


def _active(scene):
    s = getattr(scene, "rayvolume", None)
    return s is not None and s.is_setup and s.enabled


def update_scene(scene, depsgraph):
    global _busy
    if _busy:
        return 0
    _busy = True
    try:
        if depsgraph is None:
            depsgraph = bpy.context.evaluated_depsgraph_get()
        return scene_setup.refresh(scene, depsgraph)
    except Exception as e:  # noqa: BLE001 (a handler never raises into Blender)
        scene_setup.last_errors[:] = [scene_setup.failure(scene.name, e, setup=False)]
        return 0
    finally:
        _busy = False


@persistent
def on_frame_change(scene, depsgraph=None):
    if not _active(scene):
        return
    update_scene(scene, depsgraph)


@persistent
def on_render_pre(scene, depsgraph=None):
    s = getattr(scene, "rayvolume", None)
    if s is not None and s.is_setup:
        # Cycles renders the volumes themselves: the slices (dozens of transparent layers, past
        # Cycles' transparent bounce limit) are for Eevee only.
        try:
            volume_slices.show_for_engine(scene)
        except Exception as e:  # noqa: BLE001 (a handler never raises into Blender)
            scene_setup.last_errors[:] = [scene_setup.failure(scene.name, e, setup=False)]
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
            ("depsgraph_update_post", on_depsgraph_update))


def register():
    for attr, fn in HANDLERS:
        getattr(bpy.app.handlers, attr).append(fn)


def unregister():
    for attr, fn in reversed(HANDLERS):
        lst = getattr(bpy.app.handlers, attr)
        while fn in lst:
            lst.remove(fn)
