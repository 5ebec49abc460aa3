"""Overlapping volumes share one ray-volume (issue 6): grouping at setup, joint builds per frame.

Volumes whose boxes really overlap (logic/overlap.py) form a group; the group's media are
resampled into one joint grid (logic/joint_grid.py), the core builds it once, and the group gets
one atlas, hull and composite, named after its anchor (the first member). Meshes inside any
member get the joint composite. Groups are decided at Set Up (the datablocks are made there);
per frame only the joint grid's extent and contents follow the members.
"""
import json
import time

import numpy as np

from ...logic import camera_math, joint_grid, overlap, slices
from . import volume_update
from .. import names

_joint_cache = {}   # anchor name -> (media key, JointFrame, extinction, emission) (runtime only)


def _member_inputs(scene, depsgraph, obj, camera):
    """-> (inputs key, desc, warnings, data key) of one member; VolumeError names it."""
    desc, warn0 = volume_update.material_description(obj, depsgraph)
    data_key = volume_update._data_key(obj, depsgraph)
    key = volume_update.inputs_key(scene, depsgraph, obj, camera, desc, data_key)
    return key, desc, warn0, data_key


def _medium(depsgraph, obj, desc, data_key):
    """-> (extinction, emission, shape, array->world, warnings, read seconds)."""
    (data, ext, emi, warn), t_read = volume_update._read_and_evaluate(obj, depsgraph, desc, data_key)
    a2o = camera_math.as_matrix(data["matrix_object"]) @ camera_math.translation(data["origin"])
    a2w = camera_math.as_matrix(obj.evaluated_get(depsgraph).matrix_world) @ a2o
    return ext, emi, tuple(data["shape"]), a2w, list(warn), t_read


def plan(scene, depsgraph, volumes):
    """-> list of groups (lists of Volume objects), anchor first (SLICES: the host, the largest box).
    A volume that cannot be read stays alone, so the single-volume path reports its error."""
    if scene.rayvolume.overlap_method == "SEPARATE" or len(volumes) < 2:
        return [[v] for v in volumes]
    camera = volume_update.active_camera(scene)
    boxes, ok, alone = [], [], []
    for v in volumes:
        try:
            volume_update.check_transform(v, depsgraph)
            _, desc, _, data_key = _member_inputs(scene, depsgraph, v, camera)
            _, _, shape, a2w, _, _ = _medium(depsgraph, v, desc, data_key)
        except Exception:   # noqa: BLE001 (reported by the single-volume path, which runs it again)
            alone.append([v])
            continue
        boxes.append((shape, a2w))
        ok.append(v)
    groups = overlap.groups(boxes) if ok else []
    if scene.rayvolume.overlap_method == "SLICES":
        size = [float(np.prod(s)) * abs(float(np.linalg.det(m[:3, :3]))) for s, m in boxes]
        groups = [slices.choose_host(g, [size[i] for i in g]) for g in groups]
    return [[ok[i] for i in g] for g in groups] + alone


def mark_hull(hull, group):
    """Record the group's members on its hull (refresh() finds them there)."""
    if len(group) > 1:
        hull[names.MEMBERS_KEY] = json.dumps([o.name for o in group])
    elif names.MEMBERS_KEY in hull:
        del hull[names.MEMBERS_KEY]


def members_of(scene, hull):
    """-> the member objects recorded on a hull, or None when it is a single volume's / one is gone."""
    if names.MEMBERS_KEY not in hull:
        return None
    objs = [scene.objects.get(n) for n in json.loads(hull[names.MEMBERS_KEY])]
    return objs if all(o is not None for o in objs) else []


def update(scene, depsgraph, members, hull, image, sampler, force=False):
    """Rebuild a group's joint ray-volume if any member's inputs changed. -> stats or None."""
    anchor = members[0]
    camera = volume_update.active_camera(scene)
    why = volume_update.camera_problem(scene)
    if why:
        raise volume_update.VolumeError(f"{anchor.name}: {why}")
    for o in members:
        volume_update.check_transform(o, depsgraph)
    inputs = [_member_inputs(scene, depsgraph, o, camera) for o in members]
    key = ("joint",) + tuple(k for k, _, _, _ in inputs)
    if not force and volume_update._last_key.get(anchor.name) == key:
        return None
    t0 = time.perf_counter()
    media, warn, t_read = [], [], 0.0
    for o, (_, desc, warn0, data_key) in zip(members, inputs):
        ext, emi, shape, a2w, w, t = _medium(depsgraph, o, desc, data_key)
        media.append((ext, emi, shape, a2w))
        warn += [f"{o.name}: {x}" for x in warn0] + w
        t_read += t
    # The joint media depend on the members' data and transforms, not on the camera.
    media_key = tuple((k[4], k[5], k[6]) for k, _, _, _ in inputs)
    cached = _joint_cache.get(anchor.name)
    t1 = time.perf_counter()
    if cached is not None and cached[0] == media_key:
        jf, ext_j, emi_j = cached[1:]
    else:
        jf = joint_grid.frame([(s, m) for _, _, s, m in media])
        volume_update.check_budget(scene, anchor, jf.shape)
        ext_j, emi_j = joint_grid.combine(jf, [(e, s, m) for e, s, _, m in media])
        _joint_cache[anchor.name] = (media_key, jf, ext_j, emi_j)
    t_resample = time.perf_counter() - t1
    t_core0 = time.perf_counter()
    color, trans, built = volume_update._build(scene, anchor, camera.evaluated_get(depsgraph),
                                               ext_j, emi_j, jf.shape, jf.array_to_world)
    t_core = time.perf_counter() - t_core0
    a2o = np.linalg.inv(camera_math.as_matrix(anchor.evaluated_get(depsgraph).matrix_world)) @ jf.array_to_world
    stats = volume_update.finish(anchor, hull, image, sampler, color, trans, jf.shape, a2o, key)
    if jf.coarsened > 1.0:
        warn.append(f"{anchor.name}: the joint grid of {', '.join(o.name for o in members)} was coarsened "
                    f"{jf.coarsened:.2f}x to stay within {joint_grid.MAX_JOINT_VOXELS} voxels")
    stats.update(read=t_read + t_resample, resample=t_resample, core=t_core, built=built,
                 warnings=warn, members=[o.name for o in members],
                 joint_bytes=int(ext_j.nbytes + emi_j.nbytes), total_time=time.perf_counter() - t0)
    return stats


def forget(name=None):
    if name is None:
        _joint_cache.clear()
    else:
        _joint_cache.pop(name, None)
