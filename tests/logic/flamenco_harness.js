// Runs a Flamenco job-type script under node with stand-ins for the globals that Flamenco's
// Manager gives it (author, path, frameChunker, formatTimestampLocal, print), compiles one job
// and prints it as JSON: {label, settings keys, tasks: [{name, type, commands, deps}]}.
// Usage: node flamenco_harness.js JOB_TYPE.js SETTINGS.json
"use strict";
const fs = require("fs");
const vm = require("vm");
const nodePath = require("path").posix;

function frameChunker(frames, chunkSize) {      // Flamenco's JSFrameChunker, same output
    const set = new Set();
    for (const part of frames.replace(/\.\./g, "-").split(",")) {
        const ends = part.split("-").map((s) => parseInt(s.trim(), 10));
        if (ends.length > 2 || ends.some(isNaN)) throw new Error(`invalid range "${frames}"`);
        for (let f = ends[0]; f <= ends[ends.length - 1]; f++) set.add(f);
    }
    const list = [...set].sort((a, b) => a - b);
    const merge = (fr) => {
        const out = [];
        let a = fr[0], p = fr[0];
        const push = (x, y) => { if (x === y) out.push(`${x}`); else if (x + 1 === y) out.push(`${x}`, `${y}`); else out.push(`${x}-${y}`); };
        for (const f of fr.slice(1)) { if (f > p + 1) { push(a, p); a = f; } p = f; }
        push(a, p);
        return out.join(",");
    };
    const chunks = [];
    for (let i = 0; i < list.length; i += chunkSize) chunks.push(merge(list.slice(i, i + chunkSize)));
    return chunks;
}

class Task {
    constructor(name, type) { this.name = name; this.type = type; this.commands = []; this.deps = []; }
    addCommand(c) { this.commands.push(c); }
    addDependency(t) {
        if (!(t instanceof Task)) throw new Error("addDependency: not a task");
        this.deps.push(t.name);
    }
}
const tasks = [];
const sandbox = {
    print: () => {},
    alert: () => {},
    frameChunker,
    formatTimestampLocal: () => "2026-01-02_030405",
    path: {
        join: (...a) => nodePath.join(...a), dirname: nodePath.dirname, basename: (p) => nodePath.basename(p),
        stem: (p) => nodePath.basename(p, nodePath.extname(p)),
    },
    author: {
        Task: (name, type) => new Task(name, type),
        Command: (name, params) => ({ name, parameters: params }),
    },
};
vm.createContext(sandbox);
vm.runInContext(fs.readFileSync(process.argv[2], "utf8") + "\n;this.JOB_TYPE = JOB_TYPE;", sandbox,
                { filename: process.argv[2] });
const settings = JSON.parse(fs.readFileSync(process.argv[3], "utf8"));
const job = { settings, created: new Date(0), addTask: (t) => tasks.push(t) };
sandbox.compileJob(job);
console.log(JSON.stringify({ label: sandbox.JOB_TYPE.label, settings: sandbox.JOB_TYPE.settings.map((s) => s.key),
                             tasks: tasks.map((t) => ({ name: t.name, type: t.type, commands: t.commands, deps: t.deps })) }));
