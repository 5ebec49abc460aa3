"""Per-mesh double-precision object -> index maps (addon/blender/shading/mesh_index.py)."""
import bpy
import numpy as np

import scenes as S
from addon.blender import names
from addon.blender.shading import mesh_index
from addon.logic import camera_math
from addon.blender import state


def _map(o, keys):
    m = np.eye(4)
    for r in range(3):
        m[r, :3] = o[keys[r]]
    m[:3, 3] = o[keys[3]]
    return m


def test_mesh_maps_follow_the_mesh_and_are_removed(addon_on, tmp_path):
    path = S.write_vdb(tmp_path / "fog.vdb", {"density": S.ball(12)}, voxel_size=0.1)
    fog = S.volume_object(path, material=S.fog_material(), location=(1e5, -2e5, 3e5))
    inside = S.mesh_object("plane", "Inside", S.emissive_material("Red", (0.8, 0.1, 0.1)),
                           location=(1e5 + 0.6, -2e5 + 0.6, 3e5 + 0.6), rotation=(0.3, 0.2, 0.1))
    far = S.mesh_object("cube", "Far", S.emissive_material("Blue", (0.1, 0.1, 0.8)), location=(0, 0, 0))
    S.camera((1e5 + 3, -2e5 - 3, 3e5 + 2), (1e5 + 0.6, -2e5 + 0.6, 3e5 + 0.6))
    assert bpy.ops.rayvolume.setup() == {"FINISHED"}
    keys = mesh_index.keys(state.identity(fog))
    assert all(k in inside for k in keys) and not any(k in far for k in keys)
    # The map takes the mesh's object space to array index: the composite's own constants (volume
    # object space -> index) after the mesh's object -> volume object transform, in float64.
    comp = bpy.data.node_groups[names.per_volume("composite", fog.name)]
    o2i = np.eye(4)
    for r in range(3):
        o2i[r, :3] = comp.nodes[f"RV_row{r}"].inputs[1].default_value
        o2i[r, 3] = comp.nodes[f"RV_off{r}"].outputs[0].default_value
    want = o2i @ np.linalg.inv(camera_math.as_matrix(fog.matrix_world)) @ camera_math.as_matrix(inside.matrix_world)
    np.testing.assert_allclose(_map(inside, keys), want, atol=1e-4)
    # The mesh's origin lands on an index inside the grid, with full precision at 3e5 units.
    assert np.all(_map(inside, keys)[:3, 3] > 0) and np.all(_map(inside, keys)[:3, 3] < 14)
    # Moving the mesh (no ray-volume rebuild needed) updates its map through the handlers.
    before, x0 = _map(inside, keys), inside.matrix_world.translation.x
    inside.location.x += 0.1
    bpy.context.view_layer.update()
    moved = _map(inside, keys)
    dx = inside.matrix_world.translation.x - x0     # 0.1 as single precision keeps it at 1e5
    step = moved[:3, 3] - before[:3, 3]
    assert abs(dx - 0.1) < 0.01
    np.testing.assert_allclose(step, o2i[:3, :3] @ [dx, 0, 0], atol=1e-6)
    bpy.ops.rayvolume.remove()
    assert not any(k.startswith(mesh_index.PREFIX) for o in bpy.data.objects for k in o.keys())
