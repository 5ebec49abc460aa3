"""Eevee's render time with the add-on against Eevee's own volumetrics (issue 24; a benchmark, not a test).

    .venv/bin/python benchmarks/bench_render_cost.py [--all] [--scenes a,b] [--samples N] [--size WxH] [--repeat N] [--rounds R]

For each scene, two fresh Blender processes (bpy wheel), one per mode, each rendering the same frame
1 + N times: 'own' (Eevee's volumetrics, the add-on not set up) and 'addon' (bpy.ops.rayvolume.setup()
with the add-on's defaults). The first render includes Eevee's shader compilation, the others do not
(same scene, same frame: no rebuild, no new shader); 'next' is the fastest of them (a render of one
TAA sample takes seconds, and one stall on a shared machine would decide a single timing);
compile = first - next of the add-on's run.
Mesa's on-disk shader cache is switched off (MESA_SHADER_CACHE_DISABLE) so that every run compiles
what it needs. Floors (docs/render-cost.md): next frame <= 1.5x Eevee's own, first frame <= 3x.
Timings on a shared machine are noisy: compare the ratios of one run. The default set takes about
15 minutes on the 2-core software-GL machine; --all adds the remaining render-test and sample scenes.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(HERE)
FLOOR_NEXT, FLOOR_FIRST = 1.5, 3.0

DEFAULT = ["lit_cloud", "inside_hull", "wide_unlit", "eye_inside_fog", "opaque_translucent",
           "sample:fog_trees", "sample:smoke_through_fog"]
MORE = ["wide_unlit_sun_shadow_off", "wide_unlit_blended", "orthographic", "sample:paper_planes_ortho",
        "sample:paper_planes_chase", "sample:tissue_instrument", "sample:coloured_smoke"]


# -- scenes (built in the worker process) -----------------------------------------------------------
def _principled(S, name, color, roughness=0.6):
    m, nt, out = S.new_material(name)
    b = nt.nodes.new("ShaderNodeBsdfPrincipled")
    b.inputs["Base Color"].default_value = (*color, 1)
    b.inputs["Roughness"].default_value = roughness
    nt.links.new(b.outputs[0], out.inputs["Surface"])
    return m


def _scatter_material(S, name="Cloud", density=2.0):
    m, nt, out = S.new_material(name)
    pv = nt.nodes.new("ShaderNodeVolumePrincipled")
    pv.inputs["Density"].default_value = density
    pv.inputs["Density Attribute"].default_value = "density"
    nt.links.new(pv.outputs[0], out.inputs["Volume"])
    return m


def _world(bpy, color=(0.3, 0.35, 0.45)):
    """A plain world colour, Blender's defaults otherwise (its sun extraction and sun shadow on)."""
    w = bpy.data.worlds.new("World")
    w.node_tree.nodes["Background"].inputs["Color"].default_value = (*color, 1)
    bpy.context.scene.world = w


def _lit(bpy, S, tmp, inside):
    """A scattering cloud lit by a sun and a point light in it, over a 60 m Principled ground plane
    crossing the volume; the camera outside (35 mm) or inside the hull (24 mm)."""
    path = S.write_vdb(os.path.join(tmp, "cloud.vdb"), {"density": S.ball(40, radius=0.45, soft=0.3)},
                       voxel_size=0.1)
    S.volume_object(path, material=_scatter_material(S))
    S.mesh_object("plane", "Ground", _principled(S, "Ground", (0.4, 0.4, 0.35)), location=(2, 2, 1.2),
                  scale=(60, 60, 1))
    scene = bpy.context.scene
    for kind, energy, loc, rot in (("SUN", 3.0, (0, 0, 5), (0.6, 0.2, 0.4)), ("POINT", 200.0, (2.2, 1.8, 2.2), (0, 0, 0))):
        data = bpy.data.lights.new(kind.title(), kind)
        data.energy = energy
        ob = bpy.data.objects.new(kind.title(), data)
        scene.collection.objects.link(ob)
        ob.location, ob.rotation_euler = loc, rot
    if inside:
        S.camera((2.6, 1.0, 2.0), (2.0, 3.0, 1.8), lens=24)
    else:
        S.camera((8.0, -5.0, 3.5), (2.0, 2.0, 1.8))
    _world(bpy)


def _wide_unlit(bpy, S, tmp, variant=""):
    """No lights, a world colour only; a 12 mm lens 0.8 m from an emitting cloud, a ground plane.
    variant 'sun_shadow_off': the world's sun shadow off (the user's setting the panel names);
    'blended': a small blended (alpha 0.5) cube in view in both modes, Eevee's own render included."""
    path = S.write_vdb(os.path.join(tmp, "cloud.vdb"), {"density": S.ball(32, radius=0.45, soft=0.25)},
                       voxel_size=0.1)
    S.volume_object(path, material=S.fog_material(density=1.2, emission=(0.9, 0.8, 0.7), strength=0.8))
    S.mesh_object("plane", "Ground", S.emissive_material("Ground", (0.15, 0.2, 0.1)), location=(1.6, 1.6, 0.6),
                  scale=(60, 60, 1))
    S.camera((1.6, -0.6, 1.6), (1.6, 1.6, 1.6), lens=12)
    _world(bpy)
    if variant == "sun_shadow_off":
        bpy.context.scene.world.use_sun_shadow = False
    elif variant == "blended":
        S.mesh_object("cube", "Tiny", S.emissive_material("Tiny", (0.9, 0.2, 0.1), alpha=0.5),
                      location=(1.6, 1.0, 1.6), scale=(0.05, 0.05, 0.05))


def _eye_inside_fog(bpy, S, tmp):
    """tests/addon/test_renders.py::test_eye_inside_fog_with_meshes_through_it."""
    import numpy as np
    n = (40, 40, 12)
    z = (np.arange(n[2]) + 0.5) / n[2]
    dens = np.broadcast_to(np.clip(1.2 - z, 0, 1)[None, None, :] * 0.8, n).copy()
    x = (np.arange(n[0]) + 0.5) / n[0]
    dens *= (0.6 + 0.4 * np.sin(7 * x))[:, None, None]
    path = S.write_vdb(os.path.join(tmp, "fog.vdb"), {"density": dens}, voxel_size=0.25)
    S.volume_object(path, material=S.fog_material(density=0.6, emission=(0.5, 0.55, 0.6), strength=0.25))
    trunk = S.emissive_material("Trunk", (0.5, 0.3, 0.1))
    for i, (px, py) in enumerate([(3, 6), (6, 4), (5, 8), (7.5, 7), (2.5, 8.5)]):
        S.mesh_object("cylinder", f"Tree{i}", trunk, location=(px, py, 1.5), scale=(0.4, 0.4, 3))
    S.mesh_object("plane", "Floor", S.emissive_material("Floor", (0.15, 0.2, 0.1)),
                  location=(5, 5, 0.05), scale=(10, 10, 1))
    S.camera((4.5, 1.0, 1.0), (5.0, 6.0, 1.2), lens=24)


def _opaque_translucent(bpy, S, tmp):
    """tests/addon/test_renders.py::test_opaque_and_translucent_meshes_in_a_cloud."""
    path = S.write_vdb(os.path.join(tmp, "cloud.vdb"), {"density": S.ball(32, radius=0.45, soft=0.25)},
                       voxel_size=0.1)
    S.volume_object(path, material=S.fog_material(density=1.2, emission=(0.9, 0.8, 0.7), strength=0.8))
    S.mesh_object("cube", "Opaque", S.emissive_material("Opaque", (0.1, 0.6, 0.2)),
                  location=(1.2, 1.6, 1.6), rotation=(0.4, 0.2, 0.7), scale=(0.8, 0.8, 0.8))
    S.mesh_object("plane", "Glass", S.emissive_material("Glass", (0.2, 0.3, 0.9), alpha=0.5),
                  location=(1.8, 1.4, 1.6), rotation=(1.2, 0.1, 0.4), scale=(1.6, 1.6, 1))
    S.camera((5.5, -2.5, 3.0), (1.6, 1.6, 1.6))


def _orthographic(bpy, S, tmp):
    """tests/addon/test_renders.py::test_orthographic_view."""
    path = S.write_vdb(os.path.join(tmp, "cloud.vdb"), {"density": S.ball(24, radius=0.45, soft=0.3)},
                       voxel_size=0.1)
    S.volume_object(path, material=S.fog_material(density=3.0, emission=(0.7, 0.7, 0.9), strength=1.0))
    S.mesh_object("plane", "Card", S.emissive_material("Card", (0.8, 0.2, 0.1)),
                  location=(1.2, 1.2, 1.2), rotation=(0.7, 0.0, 0.3), scale=(1.5, 1.5, 1))
    S.camera((6.0, -4.0, 5.0), (1.2, 1.2, 1.2), ortho_scale=3.5)


BUILT = {"lit_cloud": lambda b, S, t: _lit(b, S, t, False), "inside_hull": lambda b, S, t: _lit(b, S, t, True),
         "wide_unlit": _wide_unlit, "eye_inside_fog": _eye_inside_fog,
         "opaque_translucent": _opaque_translucent, "orthographic": _orthographic,
         "wide_unlit_sun_shadow_off": lambda b, S, t: _wide_unlit(b, S, t, "sun_shadow_off"),
         "wide_unlit_blended": lambda b, S, t: _wide_unlit(b, S, t, "blended")}


def worker(name, mode, samples, size, repeat):
    sys.path[:0] = [REPO, os.path.join(REPO, "tests", "addon")]
    import bpy
    import addon
    import scenes as S
    tmp = tempfile.mkdtemp(prefix="rv_cost_")
    if name.startswith("sample:"):
        bpy.ops.wm.open_mainfile(filepath=os.path.join(REPO, "blend_samples", name[7:] + ".blend"))
        scene = bpy.context.scene
        scene.frame_set((scene.frame_start + scene.frame_end) // 2)
        addon.register()
    else:
        bpy.ops.wm.read_factory_settings(use_empty=True)
        addon.register()
        scene = bpy.context.scene
        BUILT[name](bpy, S, tmp)
        world = scene.world
        S.render_settings(scene, "BLENDER_EEVEE", samples=samples, shadows=True)
        scene.world = world            # render_settings clears it; the lit scenes have one
    scene.render.engine = "BLENDER_EEVEE_NEXT" if "BLENDER_EEVEE_NEXT" in \
        bpy.types.RenderSettings.bl_rna.properties["engine"].enum_items.keys() else "BLENDER_EEVEE"
    scene.render.resolution_x, scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    scene.eevee.taa_render_samples = samples
    if mode == "addon":
        t = time.perf_counter()
        assert bpy.ops.rayvolume.setup() == {"FINISHED"}
        setup = time.perf_counter() - t
    else:
        setup = 0.0
    times = []
    for _ in range(1 + repeat):
        t = time.perf_counter()
        bpy.ops.render.render(write_still=False)
        times.append(time.perf_counter() - t)
    print("RESULT " + json.dumps({"scene": name, "mode": mode, "first": times[0], "next": min(times[1:]),
                                  "setup": setup}), flush=True)


def run(name, mode, samples, size, repeat):
    env = dict(os.environ, MESA_SHADER_CACHE_DISABLE="true")
    cmd = [sys.executable, os.path.abspath(__file__), "--worker", name, mode,
           "--samples", str(samples), "--size", f"{size[0]}x{size[1]}", "--repeat", str(repeat)]
    p = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=REPO)
    for line in p.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[7:])
    raise RuntimeError(f"{name} ({mode}) failed:\n{p.stdout[-2000:]}\n{p.stderr[-2000:]}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--all", action="store_true", help="also the remaining render-test and sample scenes")
    ap.add_argument("--scenes", help="comma-separated scene names (default: the default set)")
    ap.add_argument("--samples", type=int, default=1, help="Eevee TAA render samples, both modes (default 1)")
    ap.add_argument("--size", default="160x90", help="render size (default 160x90)")
    ap.add_argument("--repeat", type=int, default=3,
                    help="renders of the same frame after the first; 'next' is their minimum (default 3)")
    ap.add_argument("--rounds", type=int, default=1,
                    help="runs of both modes in turn per scene; each time is the minimum over them (default 1)")
    ap.add_argument("--worker", nargs=2, metavar=("SCENE", "MODE"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    size = tuple(int(v) for v in args.size.lower().split("x"))
    if args.worker:
        return worker(args.worker[0], args.worker[1], args.samples, size, max(1, args.repeat))
    names = args.scenes.split(",") if args.scenes else DEFAULT + (MORE if args.all else [])
    unknown = [n for n in names if n not in BUILT and not n.startswith("sample:")]
    if unknown:
        ap.error(f"unknown scene(s) {unknown}; choose from {DEFAULT + MORE}")
    print(f"{size[0]}x{size[1]}, {args.samples} TAA sample(s), software GL, the add-on's defaults; seconds; "
          f"next = the fastest of {args.repeat} renders of the same frame after the first; "
          f"minima over {args.rounds} round(s) of both modes in turn\n")
    head = ("| scene | Eevee own, first / next (s) | with the add-on, first frame (s) | next frame (s) "
            "| compile (s) | ratio next (<= 1.5) | ratio first (<= 3) |")
    print(head)
    print("|" + " --- |" * 7)
    missed = []
    for name in names:
        runs = {"own": [], "addon": []}
        for _ in range(max(1, args.rounds)):       # the two modes in turn; minima over the rounds
            for mode in runs:
                runs[mode].append(run(name, mode, args.samples, size, args.repeat))
        own, rv = ({k: min(r[k] for r in rs) for k in ("first", "next")} for rs in runs.values())
        r_next, r_first = rv["next"] / own["next"], rv["first"] / own["first"]
        if r_next > FLOOR_NEXT or r_first > FLOOR_FIRST:
            missed.append(name)
        print(f"| {name} | {own['first']:.1f} / {own['next']:.1f} | {rv['first']:.1f} | {rv['next']:.1f} "
              f"| {rv['first'] - rv['next']:.1f} | {r_next:.2f} | {r_first:.2f} |", flush=True)
    print("\nfloors missed: " + (", ".join(missed) if missed else "none"))


if __name__ == "__main__":
    main()
