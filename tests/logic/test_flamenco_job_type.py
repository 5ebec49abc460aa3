"""tools/flamenco/rayvolume.js, Flamenco's custom job-type form, compiled under node with stand-ins
for the Manager's globals (tests/logic/flamenco_harness.js). No Flamenco Manager is run here (it
could not be built on this machine: docs/farms.md); tests/addon/test_farm.py runs the compiled
tasks' commands on a scene."""
import json
import os
import shutil
import subprocess

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
JOB_TYPE = os.path.join(REPO, "tools", "flamenco", "rayvolume.js")
NODE = shutil.which("node") or shutil.which("nodejs")

SETTINGS = {"frames": "1-25", "bake": True, "bake_chunk_size": 10, "chunk_size": 5,
            "bake_folder": "//rayvolume_bake/", "render_output_path": "/render/job/{timestamp}/######",
            "blendfile": "/shared/job/scene.blend", "fps": 24.0, "format": "PNG", "image_file_extension": ".png"}


def compile_job(tmp_path, **over):
    """-> the compiled job as {label, settings, tasks}; raises CalledProcessError where compileJob throws."""
    if NODE is None:
        pytest.skip("node is not installed: the job type cannot be compiled here")
    s = tmp_path / "settings.json"
    s.write_text(json.dumps(dict(SETTINGS, **over)))
    r = subprocess.run([NODE, os.path.join(HERE, "flamenco_harness.js"), JOB_TYPE, str(s)],
                       capture_output=True, text=True, timeout=60, check=True)
    return json.loads(r.stdout)


def _by_name(job):
    return {t["name"]: t for t in job["tasks"]}


def test_bake_chunks_then_switch_then_renders_then_video(tmp_path):
    job = compile_job(tmp_path)
    t = _by_name(job)
    bakes = [n for n in t if n.startswith("bake-") and n != "bake-switch"]
    renders = [n for n in t if n.startswith("render-")]
    assert bakes == ["bake-1-10", "bake-11-20", "bake-21-25"]
    assert renders == ["render-1-5", "render-6-10", "render-11-15", "render-16-20", "render-21-25"]
    # Bake tasks have their own task type (only workers with the add-on take them), renders not.
    assert {t[n]["type"] for n in bakes + ["bake-switch"]} == {"rayvolume-bake"}
    assert {t[n]["type"] for n in renders} == {"blender"} and t["preview-video"]["type"] == "ffmpeg"
    assert t["bake-switch"]["deps"] == bakes
    assert all(t[n]["deps"] == ["bake-switch"] for n in renders)
    assert t["preview-video"]["deps"] == renders
    # Dependencies come before their users in the job's task list.
    order = [x["name"] for x in job["tasks"]]
    assert all(order.index(d) < order.index(x["name"]) for x in job["tasks"] for d in x["deps"])
    (cmd,) = t["bake-11-20"]["commands"]
    assert cmd["name"] == "blender-render" and cmd["parameters"]["blendfile"] == "/shared/job/scene.blend"
    assert cmd["parameters"]["args"] == [
        "--python-exit-code", "1", "--python-expr",
        "import bpy; bpy.ops.rayvolume.bake(frame_start=11, frame_end=20, directory='//rayvolume_bake/', "
        "step='WRITE')"]
    (sw,) = t["bake-switch"]["commands"]
    assert sw["parameters"]["args"][-1] == (
        "import bpy; bpy.ops.rayvolume.bake(frame_start=1, frame_end=25, directory='//rayvolume_bake/', "
        "step='SWITCH'); bpy.ops.wm.save_mainfile()")
    (r,) = t["render-6-10"]["commands"]
    assert r["parameters"]["args"] == ["--render-output", "/render/job/2026-01-02_030405/######",
                                       "--render-format", "PNG", "--render-frame", "6..10"]
    (v,) = t["preview-video"]["commands"]
    assert v["name"] == "frames-to-video" and v["parameters"]["inputGlob"] == "/render/job/2026-01-02_030405/*.png"


def test_without_bake_and_for_exr_output(tmp_path):
    job = compile_job(tmp_path, bake=False, format="OPEN_EXR", image_file_extension=".exr", chunk_size=30)
    assert [(x["name"], x["deps"]) for x in job["tasks"]] == [("render-1-25", [])]   # no video from EXR


def test_a_quote_in_the_bake_folder_stays_one_python_string(tmp_path):
    job = compile_job(tmp_path, bake_folder="//it's here/")
    expr = _by_name(job)["bake-1-10"]["commands"][0]["parameters"]["args"][-1]
    assert "directory='//it\\'s here/'" in expr
    compile(expr, "<expr>", "exec")


def test_split_frame_ranges_are_refused_for_a_bake(tmp_path):
    with pytest.raises(subprocess.CalledProcessError) as e:
        compile_job(tmp_path, frames="1-10,20-30")
    assert "not one range" in e.value.stderr
