"""Per-frame updates. Each handler: @persistent, a cheap guard, then a plain function."""
import bpy
from bpy.app.handlers import persistent

from . import names, scene_setup, state
from .build import compositing, volume_slices
from .shading import wrap_materials

_busy = False   # our own image/mesh writes trigger depsgraph updates; do not recurse into them
_render_job = False     # between render_init and render_complete / render_cancel (compositing.py)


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
        built = scene_setup.refresh(scene, depsgraph, tidy=tidy)
    except Exception as e:  # noqa: BLE001 (a handler never raises into Blender)
        scene_setup.errors(scene)[:] = [scene_setup.failure(scene.name, e, setup=False)]
        compositing.switch(scene, False)    # the last builds stay: drawn as they were, by their hulls
        return 0
    finally:
        _busy = False
    # After every rebuild, also each frame of an animation render: the constants follow the build.
    _composite_directly(scene, depsgraph, _render_job)
    return built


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
def on_render_pre(scene, depsgraph=None):
    s = getattr(scene, "rayvolume", None)
    if s is not None and s.is_setup:
        # Cycles renders the volumes themselves: the slices (dozens of transparent layers, past
        # Cycles' transparent bounce limit) are for Eevee only.
        try:
            volume_slices.show_for_engine(scene)
        except Exception as e:  # noqa: BLE001 (a handler never raises into Blender)
            scene_setup.errors(scene)[:] = [scene_setup.failure(scene.name, e, setup=False)]
    if not _active(scene):
        return
    global _render_job
    _render_job = True
    update_scene(scene, depsgraph)


def _composite_directly(scene, depsgraph, rendering):
    global _busy
    _busy = True            # our node values and the hulls' visibility are depsgraph updates too
    try:
        if depsgraph is None:
            depsgraph = bpy.context.evaluated_depsgraph_get()
        compositing.update(scene, depsgraph, rendering)
    except Exception as e:  # noqa: BLE001 (a handler never raises into Blender; the hull stays)
        compositing.switch(scene, False)
        scene_setup.errors(scene)[:] = [scene_setup.failure(scene.name, e, setup=False)]
    finally:
        _busy = False


@persistent
def on_render_init(*_args):
    global _render_job
    _render_job = True


@persistent
def on_render_end(*_args):
    # The viewport draws the hull again (direct compositing is for renders: build/compositing.py).
    global _render_job
    _render_job = False
    for scene in bpy.data.scenes:
        s = getattr(scene, "rayvolume", None)
        if s is not None and s.is_setup:
            try:
                compositing.switch(scene, False)
            except Exception as e:  # noqa: BLE001
                print(f"rayvolume: scene '{scene.name}' after rendering: {e}")


def _follow_surface(material):
    global _busy
    _busy = True            # our relink is a depsgraph update of its own
    try:
        return wrap_materials.follow_surface(material)
    except (RuntimeError, KeyError, IndexError) as e:
        print(f"rayvolume: material '{material.name}': {e}")
        return False
    finally:
        _busy = False


@persistent
def on_depsgraph_update(scene, depsgraph=None):
    # The viewport case: the camera or a volume moved. Ignore our own writes (images, hull).
    if not _active(scene) or _busy or depsgraph is None:
        return
    ids = [(u.id.original, u.is_updated_transform) for u in depsgraph.updates if u.id is not None]
    ids = [(idb, moved) for idb, moved in ids if not names.tagged(idb)]
    for idb, _ in ids:
        if isinstance(idb, bpy.types.Material) and wrap_materials.is_wrapped(idb):
            _follow_surface(idb)    # the user rewired it: Eevee must shade what they wired now
    for idb, moved in ids:
        if (moved and isinstance(idb, bpy.types.Object)) or isinstance(
                idb, (bpy.types.Material, bpy.types.Volume, bpy.types.Camera, bpy.types.Light, bpy.types.World)):
            # The inputs hash decides whether anything is rebuilt.
            update_scene(scene, depsgraph)
            return


def _live_setup():
    """Some scene is set up and updated per frame: its images are generated, not saved with the
    file (a baked scene's are files, and render without the add-on as they are)."""
    return any(getattr(s, "rayvolume", None) is not None and s.rayvolume.is_setup and s.rayvolume.enabled
               for s in bpy.data.scenes)


def _hidden_volumes():
    return [m for m in bpy.data.materials if wrap_materials.is_hidden_volume(m)]


@persistent
def on_save_pre(*_args):
    # On disk the volumes stay visible to Eevee: a file opened without the add-on shows Eevee's
    # own fog, not none (docs/method.md, "Files and the add-on").
    if not _live_setup():
        return
    for m in _hidden_volumes():
        wrap_materials.show_to_eevee(m)


@persistent
def on_save_post(*_args):
    if not _live_setup():
        return
    for m in _hidden_volumes():
        wrap_materials.hide_again(m)


@persistent
def on_load_post(*_args):
    # Another file: nothing remembered holds for it (the same ids come back when a file is reopened).
    state.forget()
    if not _live_setup():
        return
    for m in _hidden_volumes():
        wrap_materials.hide_again(m)
    global _busy
    for scene in bpy.data.scenes:
        if not _active(scene) or not scene.view_layers:
            continue
        # The atlas images are generated, so blank after loading: build them now, whatever the
        # caches of a file loaded before remember.
        _busy = True
        try:
            view_layer = bpy.context.view_layer if bpy.context.scene == scene else scene.view_layers[0]
            view_layer.update()
            scene_setup.refresh(scene, view_layer.depsgraph, force=True)
        except Exception as e:      # a handler never raises into Blender
            print(f"rayvolume: scene '{scene.name}' after loading: {e}")
        finally:
            _busy = False


HANDLERS = (("frame_change_post", on_frame_change), ("render_pre", on_render_pre),
            ("render_init", on_render_init), ("render_complete", on_render_end), ("render_cancel", on_render_end),
            ("depsgraph_update_post", on_depsgraph_update), ("save_pre", on_save_pre),
            ("save_post", on_save_post), ("load_post", on_load_post))


def register():
    for attr, fn in HANDLERS:
        getattr(bpy.app.handlers, attr).append(fn)


def unregister():
    for attr, fn in reversed(HANDLERS):
        lst = getattr(bpy.app.handlers, attr)
        while fn in lst:
            lst.remove(fn)
