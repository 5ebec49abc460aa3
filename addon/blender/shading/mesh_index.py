"""Per-mesh object space -> volume array index, in double precision (scenes far from the origin).

A mesh composited with a volume samples the ray-volume at its shading points. Through the world
position (single precision on the GPU) that is a tenth of a voxel off 10^5 units from the origin.
Instead, each mesh object carries its own map as custom properties (three rows and an offset,
computed here in float64 from the evaluated matrices), and the composite group reads them with
Object attributes and applies them to the mesh's object-space `position` attribute, whose values
stay small. Objects without the properties (a mesh that got the material after setup) fall back
to the world-position path in the same group. remove() deletes every property added here.
"""
import numpy as np

from ...logic import camera_math
from . import wrap_materials
from .. import names, state

PREFIX = names.MESH_MAP_PREFIX
keys = names.mesh_map_keys      # of the volume's id (state.identity): a rename keeps them


def _users(scene, composite):
    for o in scene.objects:
        if o.type != "MESH" or names.tagged(o):
            continue
        if any(slot.material is not None and wrap_materials.uses(slot.material, composite)
               for slot in o.material_slots):
            yield o


def update(scene, depsgraph, volume_obj, composite, a2o=None):
    """Write the maps that changed. a2o: the latest build's array -> object (else the last one)."""
    vs = state.of_volume(scene, volume_obj)
    if a2o is not None:
        vs.a2o = np.asarray(a2o, dtype=np.float64)
    a2o = vs.a2o
    if a2o is None or composite is None:
        return 0
    ks = keys(vs.id)
    w2a = np.linalg.inv(camera_math.as_matrix(volume_obj.evaluated_get(depsgraph).matrix_world) @ a2o)
    changed = 0
    for o in _users(scene, composite):
        m = w2a @ camera_math.as_matrix(o.evaluated_get(depsgraph).matrix_world)
        vals = [tuple(float(x) for x in m[r, :3]) for r in range(3)] + [tuple(float(x) for x in m[:3, 3])]
        old = [tuple(o[k]) if k in o else None for k in ks]
        if all(v is not None and np.allclose(v, n, rtol=1e-7, atol=1e-9) for v, n in zip(old, vals)):
            continue
        for k, v in zip(ks, vals):
            o[k] = v
        o.update_tag()      # the evaluated copy (what Eevee reads) must see the new values
        changed += 1
    return changed


def clear(objects, volume_ids=None):
    """Delete the maps of these volumes (ids) from the objects; None: every map."""
    mine = None if volume_ids is None else {k for v in volume_ids for k in keys(v)}
    for o in objects:
        for k in [k for k in o.keys() if k.startswith(PREFIX) and (mine is None or k in mine)]:
            del o[k]
