"""Quality = Auto against the fixed methods, Eevee's own volumetrics and Cycles (issue 21; a benchmark).

    .venv/bin/python benchmarks/bench_quality.py [--scenes a,b] [--out DIR] [--rounds R] [--report]

Per scene one fresh Blender process (bpy wheel), one frame (a sample: the middle frame, as
tools/demo.py picks its compare frame; a render-test scene: its only frame), 160x90, linear EXR:
  1. the add-on set up at its defaults (Quality = Auto), rendered twice (the first compiles the
     shaders, the second is a plain render: the yardstick for the ones below);
  2. Quality = Custom with linear / cubic and sub-grid 1 / 3, each rebuilt and rendered in the same
     process: switching the method writes only the atlas and node values, so those renders must
     not compile again (their times are printed beside the yardstick; 'recompiled' flags one that
     took over twice as long plus 2 s);
  3. build times: R rounds over Auto and the four methods in turn (each switch rebuilds every
     volume); a method's build ms is the minimum of its rounds of the Statistics panel's 'core'
     time (scene.rayvolume.time_core, the eye pass of all volumes, the lights' passes not included);
  4. bpy.ops.rayvolume.remove(), then Eevee's own volumetrics at their defaults (tile size 8, 64
     steps) and at high settings (tile 2, 256 steps), then the Cycles reference of the untouched
     scene as in the render tests (CPU, biased, step rate 0.25; tools/demo.configure_cycles_reference;
     the render-test scenes at 64 samples as tests/addon, the samples at 128 as make demo; the lit
     scenes single scattering as tests/addon/test_lighting.py).
PSNR of each Eevee image against Cycles (tools/imaging.psnr, peak 1.0). Prints the markdown table,
every method's figures and the floors (benchmarks/quality_table.py, docs/quality.md). Writes
<out>/<scene>/*.exr, <out>/<scene>/result.json and <out>/results.json; --report only prints the
table again from <out>. 17 minutes for the default ten scenes on the 2-core software-GL machine
(0.5-3 minutes a scene; the render-test scenes keep Eevee's shadows on, and there every Eevee
render after a process's first takes 4-8x as long, Eevee's own too: 2.3 s, then 9.3 s on eye_inside_fog).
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
sys.path.insert(0, HERE)
import quality_table as QT  # noqa: E402

SAMPLES = ["fog_trees", "smoke_through_fog", "paper_planes_ortho", "paper_planes_chase", "tissue_instrument",
           "coloured_smoke"]
# bench_render_cost.py's builders: the three render tests against Cycles (tests/addon/test_renders.py),
# then its unlit wide-lens scene. Its two lit scenes only with --scenes: Cycles is no reference there
# (measured 2026-12-22: every image, Eevee's own included, 9-16 dB on lit_cloud and -7 to -12 dB on
# inside_hull, where the camera sees the point light's 272x-white disc that Eevee does not draw).
TESTS = ["eye_inside_fog", "opaque_translucent", "orthographic", "wide_unlit", "lit_cloud", "inside_hull"]
LIT = ("lit_cloud", "inside_hull")
ALL = TESTS[:3] + SAMPLES + TESTS[3:4]
KNOWN = ALL + list(LIT)


# -- the worker: one scene in one Blender process --------------------------------------------------
def worker(name, out, rounds, cycles_samples):
    sys.path[:0] = [REPO, os.path.join(REPO, "tools"), os.path.join(REPO, "tests", "addon"),
                    os.path.join(REPO, "blend_samples")]
    import bpy
    import demo                     # tools/demo.py: render_still, configure_cycles_reference, ...
    import imaging
    os.makedirs(out, exist_ok=True)
    t_start = time.perf_counter()
    kind = "sample" if name in SAMPLES else "test"
    if kind == "sample":
        bpy.ops.wm.open_mainfile(filepath=os.path.join(REPO, "blend_samples", name + ".blend"))
        scene = bpy.context.scene
        frames, _ = demo.pick_frames(scene.frame_start, scene.frame_end, 8)
        frame = frames[len(frames) // 2]
        demo.enable_addon()
    else:
        import bench_render_cost
        import scenes as S
        bpy.ops.wm.read_factory_settings(use_empty=True)
        demo.enable_addon()
        scene = bpy.context.scene
        bench_render_cost.BUILT[name](bpy, S, tempfile.mkdtemp(prefix="rv_quality_"))
        frame = scene.frame_current
    from addon.blender import handlers, scene_setup, state
    size = (160, 90)
    world = scene.world

    def settings(engine):
        if kind == "test":          # as the render tests: tests/addon/scenes.render_settings
            S.render_settings(scene, "CYCLES" if engine == "CYCLES" else "BLENDER_EEVEE",
                              samples=(cycles_samples or 64) if engine == "CYCLES" else None,
                              shadows=True)   # as measured in docs/quality.md
            scene.world = world     # render_settings clears it; the wide and lit scenes have one
            if engine == "CYCLES" and name in LIT:
                import test_lighting
                test_lighting.single_scattering(scene)
        elif engine == "CYCLES":    # as make demo
            demo.configure_cycles_reference(scene, cycles_samples or 128)

    def render(engine, label):
        t = time.perf_counter()
        img = demo.render_still(scene, engine, frame, size, os.path.join(out, label + ".exr"))
        return img, time.perf_counter() - t

    def rebuild():
        """After a change of method: rebuild, -> the Statistics panel's times (ms)."""
        ss = state.of_scene(scene)
        before = ss.build_count
        bpy.context.view_layer.update()     # its depsgraph handler may rebuild already (a material tagged)
        handlers.update_scene(scene, bpy.context.evaluated_depsgraph_get())
        errs = list(scene_setup.errors(scene))
        if ss.build_count == before or errs:
            raise RuntimeError(f"{name}: the switch rebuilt {ss.build_count - before} volume(s); errors {errs}")
        s = scene.rayvolume
        return {"core": s.time_core * 1e3, "read": s.time_read * 1e3, "upload": s.time_upload * 1e3}

    def use(method):
        if method == "auto":
            scene.rayvolume.quality = "AUTO"
        else:
            scene.rayvolume.quality = "CUSTOM"
            scene.rayvolume.interpolation, scene.rayvolume.subgrid = QT.SETTINGS[method]
            scene.rayvolume.resolution_scale = 1.0

    def auto_choices():
        out_ = {}
        for vs in state.of_scene(scene, create=False).volumes.values():
            c = vs.choice
            if c is not None:
                out_[vs.name] = {"interpolation": c.interpolation, "subgrid": c.subgrid,
                                 "resolution_scale": c.resolution_scale, "reason": c.reason}
        return out_

    def trees():
        """The node trees Eevee compiles from: what a switch of method must leave alone."""
        mats = [m for m in bpy.data.materials if m.node_tree is not None]
        return sorted((t.name, len(t.nodes), len(t.links)) for t in
                      list(bpy.data.node_groups) + [m.node_tree for m in mats])

    settings("EEVEE")
    scene.frame_set(frame)
    assert scene.rayvolume.quality == "AUTO", scene.rayvolume.quality
    t = time.perf_counter()
    assert bpy.ops.rayvolume.setup() == {"FINISHED"} and scene.rayvolume.is_setup
    t_setup = time.perf_counter() - t
    images, renders, builds = {}, {}, {m: [] for m in ("auto",) + QT.METHODS}
    images["auto"], renders["auto first"] = render("EEVEE", "auto")
    choices = auto_choices()
    before = trees()
    _, renders["auto"] = render("EEVEE", "auto_again")
    for m in QT.METHODS:            # each fixed method: rebuilt, rendered after the one compile
        use(m)
        builds[m].append(rebuild())
        images[m], renders[m] = render("EEVEE", m.replace("+", "_"))
    trees_kept = trees() == before
    for _ in range(rounds):         # build times, the methods in turn
        for m in ("auto",) + QT.METHODS:
            use(m)
            builds[m].append(rebuild())
            if m == "auto" and auto_choices() != choices:    # Auto decides the same each time
                raise RuntimeError(f"{name}: Auto chose {auto_choices()}, before {choices}")
    bpy.ops.rayvolume.remove()
    scene.eevee.volumetric_tile_size, scene.eevee.volumetric_samples = "8", 64
    images["own_default"], renders["own default"] = render("EEVEE", "eevee_own_default")
    scene.eevee.volumetric_tile_size, scene.eevee.volumetric_samples = "2", 256
    images["own_high"], renders["own high"] = render("EEVEE", "eevee_own_high")
    settings("CYCLES")
    ref, renders["cycles"] = render("CYCLES", "cycles")
    psnr = {k: imaging.psnr(v, ref) for k, v in images.items()}
    ms = {m: min(b["core"] for b in bs) for m, bs in builds.items()}
    yardstick = renders["auto"]
    row = {"scene": name, "kind": kind, "frame": frame,
           "auto": {"label": label(choices), "psnr": psnr["auto"], "ms": ms["auto"], "choices": choices},
           "fixed": {m: {"psnr": psnr[m], "ms": ms[m]} for m in QT.METHODS},
           "own_default": psnr["own_default"], "own_high": psnr["own_high"],
           "render_s": renders, "recompiled": [m for m in QT.METHODS if renders[m] > 2 * yardstick + 2.0],
           "node_trees_kept": trees_kept,
           "builds_ms": builds, "setup_s": t_setup, "rounds": rounds,
           "cycles_samples": scene.cycles.samples, "seconds": time.perf_counter() - t_start}
    with open(os.path.join(out, "result.json"), "w") as f:
        json.dump(row, f, indent=1)
    print("RESULT " + json.dumps(row), flush=True)


def label(choices):
    """'cubic+sub3', 'cubic x0.5'; several volumes: 'Fog: cubic; Smoke: cubic+sub3'."""
    def one(c):
        s = c["interpolation"] + ("+sub3" if c["subgrid"] == 3 else "")
        return s + (f" x{c['resolution_scale']:g}" if c["resolution_scale"] != 1.0 else "")
    if len(choices) == 1:
        return one(next(iter(choices.values())))
    return "; ".join(f"{n}: {one(c)}" for n, c in sorted(choices.items()))


# -- the driver ------------------------------------------------------------------------------------
def run(name, out, rounds, cycles_samples):
    cmd = [sys.executable, os.path.abspath(__file__), "--worker", name, "--out", out, "--rounds", str(rounds)]
    if cycles_samples:
        cmd += ["--cycles-samples", str(cycles_samples)]
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO, timeout=1800)
    except subprocess.TimeoutExpired:
        raise RuntimeError(f"{name}: no result in 30 minutes") from None
    for line in p.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[7:])
    raise RuntimeError(f"{name} failed:\n{p.stdout[-3000:]}\n{p.stderr[-3000:]}")


def report(rows):
    print("\n" + QT.table(rows) + "\n\nEvery method (PSNR against Cycles dB / build ms):\n\n"
          + QT.methods_table(rows) + "\n\nFloors:\n" + QT.summary(rows))
    flagged = [f"{r['scene']}: {', '.join(r['recompiled'])}" for r in rows if r.get("recompiled")]
    print("renders after a switch of method that took over 2x the second Auto render + 2 s: "
          + ("; ".join(flagged) if flagged else "none") + "; node trees changed by a switch: "
          + (", ".join(r["scene"] for r in rows if not r.get("node_trees_kept", True)) or "none"))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenes", help=f"comma-separated, from {','.join(KNOWN)} (default all but the lit two, "
                                     "in that order)")
    ap.add_argument("--out", default=os.path.join(REPO, "out", "bench_quality"), help="EXRs and JSON")
    ap.add_argument("--rounds", type=int, default=3, help="build-time rounds over the five settings (default 3)")
    ap.add_argument("--cycles-samples", type=int, default=0,
                    help="Cycles samples (default 64 on the render-test scenes, 128 on the samples)")
    ap.add_argument("--report", action="store_true", help="print the table from <out>'s results, run nothing")
    ap.add_argument("--worker", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        return worker(args.worker, os.path.join(args.out, args.worker), max(0, args.rounds), args.cycles_samples)
    names = args.scenes.split(",") if args.scenes else ALL
    unknown = [n for n in names if n not in KNOWN]
    if unknown:
        ap.error(f"unknown scene(s) {unknown}; choose from {KNOWN}")
    if args.report:
        rows = []
        for n in names:
            p = os.path.join(args.out, n, "result.json")
            if os.path.exists(p):
                with open(p) as f:
                    rows.append(json.load(f))
        return report(rows)
    os.makedirs(args.out, exist_ok=True)
    t0 = time.time()
    rows, failed = [], []
    for n in names:
        try:
            row = run(n, args.out, args.rounds, args.cycles_samples)
        except RuntimeError as e:
            print(e, flush=True)
            failed.append(n)
            continue
        rows.append(row)
        r = row["render_s"]
        print(f"[{n}] {row['seconds']:.0f} s: Auto {row['auto']['label']} {row['auto']['psnr']:.2f} dB "
              f"{row['auto']['ms']:.1f} ms; " + ", ".join(f"{m} {row['fixed'][m]['psnr']:.2f}" for m in QT.METHODS)
              + f"; own {row['own_default']:.2f} / high {row['own_high']:.2f} dB; renders (s): first "
              f"{r['auto first']:.1f}, Auto {r['auto']:.1f}, " + ", ".join(f"{m} {r[m]:.1f}" for m in QT.METHODS)
              + f", own {r['own default']:.1f} / {r['own high']:.1f}, Cycles {r['cycles']:.1f}", flush=True)
    with open(os.path.join(args.out, "results.json"), "w") as f:
        json.dump(rows, f, indent=1)
    report(rows)
    print(f"\n{len(rows)} scenes in {time.time() - t0:.0f} s" + (f"; FAILED: {', '.join(failed)}" if failed else ""))


if __name__ == "__main__":
    main()
