"""A `blender`-compatible command on the bpy module, for what a render-farm worker runs:

    fake_blender.py [-b] [-y] FILE [--python-exit-code N] [--python-expr EXPR | --python SCRIPT]
                    [--render-output PATH] [--render-format FORMAT] [--render-frame RANGE | -a] [-- ARGS]

Arguments are handled in order, as Blender does. With RV_ADDON=1 in the environment this
repository's add-on is registered first (a worker with the add-on installed); without it, none
is (a plain worker). Exit status: Blender's (a Python error exits with --python-exit-code's value).
"""
import os
import runpy
import sys
import traceback

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _frames(spec):
    out = []
    for part in spec.split(","):
        a, _, b = part.partition("..")
        out.extend(range(int(a), int(b or a) + 1))
    return out


def main(argv):
    import bpy
    if os.environ.get("RV_ADDON") == "1":
        sys.path.insert(0, REPO)
        import addon
        addon.register()
    exit_code = 0
    rest = argv[argv.index("--") + 1:] if "--" in argv else []
    args = argv[:argv.index("--")] if "--" in argv else list(argv)
    i = 0
    while i < len(args):
        a = args[i]
        if a in ("-b", "--background", "-y", "--enable-autoexec", "--disable-autoexec"):
            pass
        elif a == "--python-exit-code":
            i += 1
            exit_code = int(args[i])
        elif a in ("--python-expr", "--python"):
            i += 1
            sys.argv = ["blender"] + args + (["--"] + rest if rest else [])
            try:
                if a == "--python":
                    runpy.run_path(args[i], run_name="__main__")
                else:
                    exec(compile(args[i], "<string>", "exec"), {"__name__": "__main__"})
            except SystemExit as e:
                return int(e.code or 0)
            except Exception:       # noqa: BLE001 (Blender prints the traceback and goes on)
                traceback.print_exc()
                if exit_code:
                    return exit_code
        elif a in ("-o", "--render-output"):
            i += 1
            bpy.context.scene.render.filepath = args[i]
        elif a in ("-F", "--render-format"):
            i += 1
            bpy.context.scene.render.image_settings.file_format = args[i]
        elif a in ("-f", "--render-frame"):
            i += 1
            scene = bpy.context.scene
            pattern = scene.render.filepath
            for f in _frames(args[i]):
                scene.frame_set(f)
                scene.render.filepath = pattern
                scene.render.filepath = scene.render.frame_path(frame=f)   # write_still fills in no '#'
                bpy.ops.render.render(write_still=True)
            scene.render.filepath = pattern
        elif a in ("-a", "--render-anim"):
            bpy.ops.render.render(animation=True)
        elif a.startswith("-"):
            print(f"fake_blender: unsupported argument {a}", file=sys.stderr)
            return 2
        else:
            bpy.ops.wm.open_mainfile(filepath=os.path.abspath(a))
        i += 1
    return 0


if __name__ == "__main__":
    code = main(sys.argv[1:])
    # Ends at once, flushed: the bpy 4.2 module can crash in its interpreter teardown (-11).
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
