"""Direct compositing (docs/render-cost.md): a render draws no hull; the meshes behind a volume and
the world composite the fog themselves, at the point where their view ray leaves the volume's box.
Against Cycles and against the hull's own picture of the same frame; the cases that keep the hull
(a surface behind the volume that Set Up did not composite, a transparent film) and say why; the
viewport's hull back after the render; Remove restoring the user's world exactly. One scene, two
surface materials; 128x72, 16 samples.
"""
import bpy
import pytest

import scenes as S
from addon.blender import state
from addon.blender.build import compositing
from addon.blender.shading import wrap_world

W, H = 128, 72
MIN_PSNR = 50.0             # measured 2026-12-24: see the printed figures


def _hull(scene):
    return next(o for o in scene.objects if o.get("rayvolume_kind") == "hull")


def _groups_direct(scene):
    return [bool(g.nodes["RV_direct"].outputs[0].default_value) for g in bpy.data.node_groups
            if g.get("rayvolume_kind") in ("composite", "world_composite")]


def _render(scene, engine, path):
    world = scene.world
    S.render_settings(scene, engine, W, H)
    scene.world = world
    return S.render_exr(scene, path)


def _scene(tmp_path):
    scene = bpy.context.scene
    path = S.write_vdb(tmp_path / "blob.vdb", {"density": S.ball(33, radius=0.45, soft=0.3)}, voxel_size=0.1,
                       ijk=(-16, -16, -16))
    S.volume_object(path, material=S.fog_material(density=2.0, emission=(0.8, 0.6, 0.4), strength=0.6))
    wall = S.emissive_material("Wall", (0.15, 0.35, 0.6))
    # Wholly behind the volume's box from the camera (Set Up composites it because of that) and,
    # to one side, the sky of a world with a colour of its own.
    S.mesh_object("plane", "Wall", wall, location=(0.6, 4.0, 0.0), rotation=(1.5708, 0, 0.2), scale=(3, 2, 1))
    world = bpy.data.worlds.new("Sky")
    if world.node_tree is None or bpy.app.version < (5, 0, 0):
        world.use_nodes = True      # (always on in Blender 5, needed on 4.2)
    world.node_tree.nodes["Background"].inputs["Color"].default_value = (0.5, 0.45, 0.3, 1)
    scene.world = world
    S.camera((1.5, -6.0, 1.0), (0.3, 0.0, 0.1), lens=40)
    return scene, wall, world


def test_a_render_composites_the_fog_without_the_hull(addon_on, tmp_path, monkeypatch):
    scene, wall, world = _scene(tmp_path)
    links_before = sorted((l.from_node.name, l.to_node.name) for l in world.node_tree.links)
    ref = _render(scene, "CYCLES", tmp_path / "cycles.exr")
    S.render_settings(scene, "BLENDER_EEVEE", W, H)
    scene.world = world
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    assert wrap_world.is_wrapped(world)
    assert any(n.get("rayvolume_owned") is not None for n in wall.node_tree.nodes), "the wall behind is composited"

    seen = []
    real_switch = compositing.switch
    monkeypatch.setattr(compositing, "switch",
                        lambda sc, direct: (seen.append((direct, _hull(sc).hide_render)), real_switch(sc, direct)))
    direct = _render(scene, "BLENDER_EEVEE", tmp_path / "direct.exr")
    assert state.of_scene(scene).compositing == (True, "")
    assert seen[0] == (True, False) and seen[-1][0] is False, seen       # on for the render, off after
    assert _hull(scene).hide_render is False and not any(_groups_direct(scene)), "the viewport draws the hull"

    real_update = compositing.update
    monkeypatch.setattr(compositing, "update", lambda sc, dg, rendering: real_update(sc, dg, False))
    hull = _render(scene, "BLENDER_EEVEE", tmp_path / "hull.exr")
    monkeypatch.setattr(compositing, "update", real_update)
    p_direct, p_hull, p_same = S.psnr(direct, ref), S.psnr(hull, ref), S.psnr(direct, hull)
    print(f"[direct] vs Cycles: direct {p_direct:.2f} dB, hull {p_hull:.2f} dB; direct vs hull {p_same:.2f} dB; "
          f"means {direct.mean():.4f} / {hull.mean():.4f} / Cycles {ref.mean():.4f}")
    assert p_direct >= MIN_PSNR and p_direct >= p_hull - 0.3
    assert abs(direct.mean() / ref.mean() - 1.0) < 0.005

    # A mesh put behind the volume after Set Up is not composited: that render keeps the hull
    # (and says why), and is still right.
    S.mesh_object("plane", "Late wall", wall, location=(-1.2, 3.0, 0.2), rotation=(1.5708, 0, -0.3),
                  scale=(1.5, 1.5, 1))
    late_ref = _render(scene, "CYCLES", tmp_path / "late_cycles.exr")
    late = _render(scene, "BLENDER_EEVEE", tmp_path / "late.exr")
    direct_now, why = state.of_scene(scene).compositing
    # (the late wall shares the composited material: it needs nothing more and goes direct)
    assert direct_now and why == ""
    p_late = S.psnr(late, late_ref)
    print(f"[direct] a second mesh with the same (composited) material: {p_late:.2f} dB")
    assert p_late >= MIN_PSNR

    other = S.emissive_material("Other", (0.6, 0.2, 0.2))
    bpy.data.objects["Late wall"].data.materials[0] = other
    other_ref = _render(scene, "CYCLES", tmp_path / "other_cycles.exr")
    fallback = _render(scene, "BLENDER_EEVEE", tmp_path / "fallback.exr")
    direct_now, why = state.of_scene(scene).compositing
    assert not direct_now and "'Late wall'" in why and "Set Up" in why
    p_fallback = S.psnr(fallback, other_ref)
    print(f"[direct] a mesh behind with a material Set Up did not see: hull ({why}), {p_fallback:.2f} dB")
    assert p_fallback >= MIN_PSNR

    # Film transparent: the world is not drawn, so the hull carries the fog (alpha 1 - t).
    S.render_settings(scene, "BLENDER_EEVEE", W, H)
    scene.world = world
    scene.render.film_transparent = True
    bpy.ops.render.render(write_still=False)
    direct_now, why = state.of_scene(scene).compositing
    assert not direct_now and "transparent" in why

    # Remove: the world exactly as it was.
    assert bpy.ops.rayvolume.remove() == {"FINISHED"}
    assert not wrap_world.is_wrapped(world)
    assert sorted((l.from_node.name, l.to_node.name) for l in world.node_tree.links) == links_before
    assert [n.target for n in world.node_tree.nodes if n.bl_idname == "ShaderNodeOutputWorld"] == ["ALL"]
    assert scene.world == world


def test_a_scene_without_a_world_gets_a_black_one_until_remove(addon_on, tmp_path):
    scene = bpy.context.scene
    path = S.write_vdb(tmp_path / "blob.vdb", {"density": S.ball(17)}, voxel_size=0.1)
    S.volume_object(path, material=S.fog_material())
    S.camera((1.0, -5.0, 1.0), (0.8, 0.8, 0.8))
    S.render_settings(scene, "BLENDER_EEVEE", 32, 18)
    worlds = len(bpy.data.worlds)
    assert scene.world is None
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    assert scene.world is not None and wrap_world.is_wrapped(scene.world)
    bg = next(n for n in scene.world.node_tree.nodes if n.bl_idname == "ShaderNodeBackground")
    assert tuple(bg.inputs["Color"].default_value)[:3] == (0.0, 0.0, 0.0)
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}            # a second Set Up: still one world
    assert len(bpy.data.worlds) == worlds + 1
    assert bpy.ops.rayvolume.remove() == {"FINISHED"}
    assert scene.world is None and len(bpy.data.worlds) == worlds


@pytest.mark.parametrize("kind", ["composite", "world_composite"])
def test_groups_pass_everything_through_until_a_render_turns_them_on(addon_on, tmp_path, kind):
    """A file saved with the add-on set up shows the same picture wherever it is opened: the hull
    draws the fog, the composites behind it are off."""
    scene = bpy.context.scene
    path = S.write_vdb(tmp_path / "blob.vdb", {"density": S.ball(17)}, voxel_size=0.1)
    S.volume_object(path, material=S.fog_material())
    S.camera((1.0, -5.0, 1.0), (0.8, 0.8, 0.8))
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    g = next(g for g in bpy.data.node_groups if g.get("rayvolume_kind") == kind)
    assert g.nodes["RV_direct"].outputs[0].default_value == 0.0
    assert _hull(scene).hide_render is False
