"""Render-farm steps for a rayvolume scene, one command line each (docs/farms.md).

In Blender (the .blend opened by Blender itself):

    blender -b scene.blend --python-exit-code 1 --python tools/farm.py -- bake 1 10
    blender -b scene.blend --python-exit-code 1 --python tools/farm.py -- check 1 100
    blender -b scene.blend --python-exit-code 1 --python tools/farm.py -- switch 1 100
    blender -b scene.blend --python-exit-code 1 --python tools/farm.py -- render 1 50

With the bpy module instead of Blender (the file named with --blend):

    python tools/farm.py bake 1 10 --blend scene.blend

Steps:
- bake START END: build and write the frames' EXRs into the bake folder (needs the add-on; the
  .blend is not saved, so any number of machines can bake disjoint ranges at once).
- check START END: exit 0 when every frame of the range is baked, else 1 naming the first gap.
- switch START END: switch the scene to the baked sequences of the range and save the .blend
  (in place, or --save-as PATH). Writes no image (seconds). After it any Blender renders the file,
  without the add-on.
- render START END: render the range with the scene's output settings (--output to override
  render.filepath). Needs no add-on and registers none.

Every step exits non-zero with one line 'rayvolume farm: <step> failed: <reason>' on stderr.
--folder overrides the scene's Bake Folder (default '//rayvolume_bake/', next to the .blend).
"""
import argparse
import os
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


class FarmError(Exception):
    pass


def _arguments(argv):
    p = argparse.ArgumentParser(prog="farm.py", description="rayvolume render-farm steps")
    p.add_argument("step", choices=("bake", "check", "switch", "render"))
    p.add_argument("start", type=int)
    p.add_argument("end", type=int)
    p.add_argument("--blend", help="open this .blend first (with the bpy module; Blender opens it itself)")
    p.add_argument("--folder", default="", help="bake folder (default: the scene's Bake Folder)")
    p.add_argument("--save-as", default="", help="switch: save the switched .blend here, not in place")
    p.add_argument("--output", default="", help="render: render.filepath for the frames")
    return p.parse_args(argv)


def _ensure_addon():
    """The add-on as enabled in this Blender's preferences, else this repository's copy, registered here."""
    import bpy
    if hasattr(bpy.types, "RAYVOLUME_OT_bake"):
        return
    if REPO not in sys.path:
        sys.path.insert(0, REPO)
    try:
        import addon
        addon.register()
    except Exception as e:      # noqa: BLE001
        raise FarmError(f"the rayvolume add-on is not available here: {e}") from None


def _op_error(e):
    """bpy.ops' RuntimeError ('Error: bake failed: ...\\n') -> its first line, without the prefix."""
    msg = str(e).strip().splitlines()[0] if str(e).strip() else repr(e)
    return msg[len("Error: "):] if msg.startswith("Error: ") else msg


def run(args):
    import bpy
    if args.blend:
        bpy.ops.wm.open_mainfile(filepath=os.path.abspath(args.blend))
    if not bpy.data.filepath:
        raise FarmError("no .blend file is open (give it to Blender, or --blend PATH)")
    scene = bpy.context.scene
    if args.end < args.start:
        raise FarmError(f"end frame {args.end} is before start frame {args.start}")
    if args.step == "render":
        scene.frame_start, scene.frame_end = args.start, args.end
        if args.output:
            scene.render.filepath = args.output
        try:
            bpy.ops.render.render(animation=True)
        except RuntimeError as e:
            raise FarmError(_op_error(e)) from None
        return f"rendered frames {args.start}-{args.end} to {bpy.path.abspath(scene.render.filepath)}"
    _ensure_addon()
    bake = sys.modules[bpy.types.RAYVOLUME_OT_bake.__module__.rsplit(".", 2)[0] + ".bake"]
    if args.step == "check":
        try:
            folder = bake.resolve_folder(args.folder or scene.rayvolume.cache_directory)
        except bake.BakeError as e:
            raise FarmError(str(e)) from None
        problems = bake.check(scene, args.start, args.end, folder)
        if problems:
            more = f" (and {len(problems) - 1} more)" if len(problems) > 1 else ""
            raise FarmError(f"incomplete bake in {folder}: {problems[0]}{more}")
        return f"frames {args.start}-{args.end} are baked in {folder}"
    step = {"bake": "WRITE", "switch": "SWITCH"}[args.step]
    try:
        bpy.ops.rayvolume.bake(frame_start=args.start, frame_end=args.end, directory=args.folder, step=step)
    except RuntimeError as e:
        raise FarmError(_op_error(e)) from None
    if args.step == "switch":
        path = os.path.abspath(args.save_as) if args.save_as else bpy.data.filepath
        try:
            if args.save_as:
                bpy.ops.wm.save_as_mainfile(filepath=path, copy=False)
            else:
                bpy.ops.wm.save_mainfile()
        except RuntimeError as e:
            raise FarmError(f"cannot save {path}: {_op_error(e)}") from None
        return f"switched to the baked frames {args.start}-{args.end}, saved {path}"
    return f"baked frames {args.start}-{args.end}"


def main(argv=None):
    if argv is None:
        argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    try:
        args = _arguments(argv)
    except SystemExit as e:
        if e.code:
            print("rayvolume farm: bad arguments (see tools/farm.py --help)", file=sys.stderr)
        raise
    try:
        msg = run(args)
    except FarmError as e:
        print(f"rayvolume farm: {args.step} failed: {e}", file=sys.stderr, flush=True)
        sys.exit(1)
    print(f"rayvolume farm: {msg}", flush=True)


def exit_on_the_bpy_module(run_main):
    """Run run_main() and end the process with its status at once, flushed: the bpy 4.2 module can
    crash in its interpreter teardown (status -11 instead of 0 or 1; tests/addon/test_farm.py)."""
    try:
        run_main()
        code = 0
    except SystemExit as e:
        code = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


if __name__ == "__main__":
    import bpy
    if bpy.app.binary_path:     # Blender itself: its own exit
        main()
    else:
        exit_on_the_bpy_module(main)
