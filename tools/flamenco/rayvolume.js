// SPDX-License-Identifier: GPL-3.0-or-later
//
// Flamenco custom job type for rayvolume scenes (docs/farms.md): bake the ray-volume in chunks on
// workers that have the rayvolume add-on, switch the job's .blend to the baked sequences, render
// in chunks on any worker, and make a preview video.
//
// Install: copy this file into the Manager's `scripts/` folder (next to the flamenco-manager
// executable) and restart the Manager. Workers that have the add-on enabled list the task type
// `rayvolume-bake` in their flamenco-worker.yaml (task_types: [blender, ffmpeg, file-management,
// misc, rayvolume-bake]); the others render only.
//
// Task graph:  bake-<chunk> (rayvolume-bake)  ->  bake-switch (rayvolume-bake)
//              ->  render-<chunk> (blender)  ->  preview-video (ffmpeg)

const JOB_TYPE = {
    label: "Rayvolume Bake and Render",
    description: "Bake the ray-volume in chunks on workers with the rayvolume add-on, then render on any worker",
    settings: [
        // Settings for artists to determine:
        { key: "frames", type: "string", required: true,
          eval: "f'{C.scene.frame_start}-{C.scene.frame_end}'",
          evalInfo: { showLinkButton: true, description: "Scene frame range" },
          description: "Frame range to bake and render. Examples: '47', '1-30', '3, 5-10, 47-327'" },
        { key: "bake", type: "bool", default: true,
          description: "Bake the ray-volume on the farm first; off when the .blend was baked before submitting" },
        { key: "bake_chunk_size", type: "int32", default: 10, propargs: { min: 1 },
          description: "Number of frames to bake in one task (a task loads the grids once)" },
        { key: "chunk_size", type: "int32", default: 1, propargs: { min: 1 },
          description: "Number of frames to render in one Blender render task" },
        { key: "bake_folder", type: "string", default: "//rayvolume_bake/", visible: "submission",
          description: "Bake folder, relative to the job's .blend file (the scene's Bake Folder by default)",
          eval: "C.scene.rayvolume.cache_directory" },

        // render_output_root + add_path_components determine the render output path.
        { key: "render_output_root", type: "string", subtype: "dir_path", required: true, visible: "submission",
          description: "Base directory of where render output is stored. Will have some job-specific parts appended to it" },
        { key: "add_path_components", type: "int32", required: true, default: 0, propargs: { min: 0, max: 32 },
          visible: "submission",
          description: "Number of path components of the current blend file to use in the render output path" },
        { key: "render_output_path", type: "string", subtype: "file_path", editable: false,
          eval: "str(Path(abspath(settings.render_output_root), last_n_dir_parts(settings.add_path_components), jobname, '{timestamp}', '######'))",
          description: "Final file path of where render output will be saved" },

        // Automatically evaluated settings:
        { key: "blendfile", type: "string", required: true, visible: "web",
          description: "Path of the Blend file to bake and render" },
        { key: "fps", type: "float", eval: "C.scene.render.fps / C.scene.render.fps_base", visible: "hidden" },
        { key: "format", type: "string", required: true, eval: "C.scene.render.image_settings.file_format", visible: "web" },
        { key: "image_file_extension", type: "string", required: true, eval: "C.scene.render.file_extension",
          visible: "hidden", description: "File extension used when rendering images" },
    ]
};

// scene.render.image_settings.file_format values whose files FFmpeg cannot read.
const ffmpegIncompatibleImageFormats = new Set(["EXR", "MULTILAYER", "OPEN_EXR", "OPEN_EXR_MULTILAYER"]);

function compileJob(job) {
    print("Rayvolume job submitted");
    const settings = job.settings;
    const renderOutput = renderOutputPath(job);
    settings.render_output_path = renderOutput;   // shown in the web interface
    const renderDir = path.dirname(renderOutput);

    let renderDeps = [];
    if (settings.bake) {
        const bakeTasks = authorBakeTasks(settings);
        const switchTask = authorSwitchTask(settings, bakeTasks);
        for (const t of bakeTasks) {
            job.addTask(t);
        }
        job.addTask(switchTask);
        renderDeps = [switchTask];
    }
    const renderTasks = authorRenderTasks(settings, renderDir, renderOutput, renderDeps);
    for (const t of renderTasks) {
        job.addTask(t);
    }
    const videoTask = authorCreateVideoTask(settings, renderDir);
    if (videoTask) {
        for (const rt of renderTasks) {
            videoTask.addDependency(rt);
        }
        job.addTask(videoTask);
    }
}

// The render output path, with the job's timestamp filled in.
function renderOutputPath(job) {
    let p = job.settings.render_output_path;
    if (!p) {
        throw "no render output path; is the 'render_output_root' setting set?";
    }
    return p.replace(/{timestamp}/g, formatTimestampLocal(job.created));
}

// "1-10,20" -> [[1, 10], [20, 20]]: the contiguous parts of one chunk from frameChunker().
function chunkParts(chunk) {
    return chunk.split(",").map(function (part) {
        const ends = part.trim().split("-").map(function (s) { return parseInt(s.trim(), 10); });
        if (ends.length > 2 || ends.some(isNaN)) {
            throw `cannot read the frame chunk '${chunk}'`;
        }
        return [ends[0], ends[ends.length - 1]];
    });
}

// One Blender command running a bpy expression on the job's .blend; --python-exit-code makes a
// failing bake (a missing VDB frame, an unwritable folder) fail the task.
function pythonCommand(settings, expr) {
    return author.Command("blender-render", {
        exe: "{blender}",
        exeArgs: "{blenderArgs}",
        argsBefore: [],
        blendfile: settings.blendfile,
        args: ["--python-exit-code", "1", "--python-expr", expr],
    });
}

function pyString(s) {
    return "'" + String(s).replace(/\\/g, "\\\\").replace(/'/g, "\\'") + "'";
}

function bakeExpr(settings, start, end, step) {
    return "import bpy; bpy.ops.rayvolume.bake(" +
        `frame_start=${start}, frame_end=${end}, directory=${pyString(settings.bake_folder || "")}, ` +
        `step=${pyString(step)})` + (step === "SWITCH" ? "; bpy.ops.wm.save_mainfile()" : "");
}

// Bake chunks: each writes only its frames' files into the shared bake folder (step WRITE, the
// .blend is not saved), so they run in parallel on any worker with the add-on.
function authorBakeTasks(settings) {
    let tasks = [];
    for (const chunk of frameChunker(settings.frames, settings.bake_chunk_size)) {
        const task = author.Task(`bake-${chunk}`, "rayvolume-bake");
        for (const [start, end] of chunkParts(chunk)) {
            task.addCommand(pythonCommand(settings, bakeExpr(settings, start, end, "WRITE")));
        }
        tasks.push(task);
    }
    return tasks;
}

// Once every chunk is there: keyframe the per-frame constants, switch the images to the baked
// sequences and save the job's .blend. It refuses (the task fails) when a frame is missing.
function authorSwitchTask(settings, bakeTasks) {
    const task = author.Task("bake-switch", "rayvolume-bake");
    const parts = chunkParts(frameChunker(settings.frames, 1 << 30)[0]);
    if (parts.length > 1) {
        throw `bake: the frames '${settings.frames}' are not one range; bake and render each range as its own job`;
    }
    const start = parts[0][0];
    const end = parts[parts.length - 1][1];
    task.addCommand(pythonCommand(settings, bakeExpr(settings, start, end, "SWITCH")));
    for (const t of bakeTasks) {
        task.addDependency(t);
    }
    return task;
}

// Render chunks: plain Blender, no add-on needed (the file renders from the baked sequences).
function authorRenderTasks(settings, renderDir, renderOutput, deps) {
    let tasks = [];
    for (const chunk of frameChunker(settings.frames, settings.chunk_size)) {
        const task = author.Task(`render-${chunk}`, "blender");
        task.addCommand(author.Command("blender-render", {
            exe: "{blender}",
            exeArgs: "{blenderArgs}",
            argsBefore: [],
            blendfile: settings.blendfile,
            args: [
                "--render-output", path.join(renderDir, path.basename(renderOutput)),
                "--render-format", settings.format,
                "--render-frame", chunk.replace(/-/g, ".."),   // Blender's frame range notation
            ],
        }));
        for (const d of deps) {
            task.addDependency(d);
        }
        tasks.push(task);
    }
    return tasks;
}

function authorCreateVideoTask(settings, renderDir) {
    if (ffmpegIncompatibleImageFormats.has(settings.format) || !settings.fps) {
        return;
    }
    const stem = path.stem(settings.blendfile).replace(".flamenco", "");
    const outfile = path.join(renderDir, `${stem}-${settings.frames}.mp4`);
    const task = author.Task("preview-video", "ffmpeg");
    task.addCommand(author.Command("frames-to-video", {
        exe: "ffmpeg",
        fps: settings.fps,
        inputGlob: path.join(renderDir, `*${settings.image_file_extension}`),
        outputFile: outfile,
        args: [
            "-c:v", "h264",
            "-crf", "20",
            "-g", "18",
            "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2",
            "-pix_fmt", "yuv420p",
            "-r", settings.fps,
            "-y",
        ],
    }));
    return task;
}
