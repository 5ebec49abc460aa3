"""Fixtures for the add-on tests (bpy wheel = background Blender).

Each test starts from a factory-empty file with the add-on registered, and must leave the
handler lists exactly as it found them.
"""
import os
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
HERE = os.path.dirname(os.path.abspath(__file__))
for p in (ROOT, HERE):
    if p not in sys.path:
        sys.path.insert(0, p)

import bpy  # noqa: E402

HANDLER_LISTS = ("frame_change_pre", "frame_change_post", "render_pre", "render_post", "render_init",
                 "render_complete", "render_cancel",
                 "depsgraph_update_pre", "depsgraph_update_post", "load_post", "save_pre", "save_post")


def ours(fn):
    mod = getattr(fn, "__module__", "") or ""
    return mod.startswith("addon") or "rayvolume" in mod


def handler_snapshot():
    """Our handlers in every list (Blender itself re-adds some of its own on factory reset)."""
    return {n: [f for f in getattr(bpy.app.handlers, n) if ours(f)] for n in HANDLER_LISTS}


@pytest.fixture
def empty_blend():
    """Factory-empty file, no add-on registered; checks no handler leaks."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    before = handler_snapshot()
    assert before == {n: [] for n in HANDLER_LISTS}, "a previous test left handlers behind"
    yield bpy.context.scene
    bpy.ops.wm.read_factory_settings(use_empty=True)
    assert handler_snapshot() == before, "handlers leaked"


@pytest.fixture
def addon_on(empty_blend):
    """Factory-empty file with the add-on registered for the test's duration."""
    import addon
    addon.register()
    try:
        yield bpy.context.scene
    finally:
        addon.unregister()


def pytest_configure(config):
    # Blender 5 warns that Material.use_nodes goes away in 6.0; 4.2 still needs it set.
    config.addinivalue_line("filterwarnings", "ignore:'Material.use_nodes':DeprecationWarning")


_exit_status = [0]


def pytest_sessionfinish(session, exitstatus):
    _exit_status[0] = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    # The bpy 4.x wheels segfault while Python shuts down after Eevee has rendered (exit status 139
    # once every test has passed and the summary is printed): leave before that teardown.
    if bpy.app.version < (5, 0, 0):
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_exit_status[0])
