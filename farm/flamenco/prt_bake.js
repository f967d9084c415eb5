// SPDX-License-Identifier: GPL-3.0-or-later
// PRT Bake as a Flamenco job type: one task per shard, then a merge task that depends on all.
//
// Install: copy this file into the Flamenco Manager's `scripts/` folder and restart the Manager;
// "PRT Bake" then appears among the job types. Workers need Blender with PRT Bake enabled and
// the batch script reachable at `batch_script` (shared storage, as the .blend is). Each shard
// task runs
//   {blender} {blenderArgs} <blendfile> --python <batch_script> -- --shard i/n --output <parts>/part_i.npz <settings>
// and the merge task
//   {blender} {blenderArgs} <blendfile> --python <batch_script> -- --merge <parts>/part_0.npz … --output <output>
// (the parts carry their settings; see the README, "Sharded bakes"). Several .blend files
// (`blendfile` = "a.blend;b.blend;…", e.g. a folder of assets) are each baked whole by their own
// shard tasks and merge (tasks "prt-<name>-shard-i", "prt-<name>-merge"); `output` is then the
// folder the baked files are saved in, under their own names.

const JOB_TYPE = {
  label: "PRT Bake",
  description: "Bake precomputed radiance transfer in shards, then merge them into one .blend",
  settings: [
    { key: "blendfile", type: "string", required: true,
      description: "The .blend to bake, or several separated by ';' (on storage every worker can read)" },
    { key: "batch_script", type: "string", subtype: "file_path", required: true,
      description: "operators/batch.py of the PRT Bake copy the workers use" },
    { key: "objects", type: "string", default: "",
      description: "Comma-separated objects to bake (empty: the file's selected meshes)" },
    { key: "mode", type: "string", choices: ["SHADOWED", "UNSHADOWED", "INTERREFLECTED", "GLOSSY"], default: "SHADOWED",
      description: "What light the bake captures (interreflected: the merge task runs the bounces)" },
    { key: "degree", type: "int32", default: 2, propargs: { min: 0, max: 8 },
      description: "Lighting detail" },
    { key: "samples", type: "int32", default: 256, propargs: { min: 1, max: 1048576 },
      description: "Rays per vertex" },
    { key: "shards", type: "int32", default: 4, propargs: { min: 1, max: 10000 },
      description: "How many tasks share the bake" },
    { key: "parts_dir", type: "string", subtype: "dir_path", required: true,
      description: "Folder for the part files (shared storage)" },
    { key: "output", type: "string", required: true,
      description: "Where the merged .blend is saved (several files: the folder they are saved in)" },
  ],
};

function partFile(settings, tag, i) {
  return settings.parts_dir.replace(/\/+$/, "") + "/part_" + tag + i + ".npz";
}

function blendFiles(settings) {
  return String(settings.blendfile || "").split(";").map((s) => s.trim()).filter((s) => s.length > 0);
}

function fileName(path) {
  return path.replace(/\\/g, "/").split("/").pop();
}

function bakeSettings(settings) {
  const args = ["--mode", settings.mode, "--degree", String(settings.degree), "--samples", String(settings.samples)];
  if (settings.objects) {
    args.push("--objects", settings.objects);
  }
  return args;
}

function blenderCommand(settings, blendfile, batchArgs) {
  return author.Command("blender-render", {
    exe: "{blender}",
    exeArgs: "{blenderArgs}",
    argsBefore: [],
    blendfile: blendfile,
    args: ["--python", settings.batch_script, "--"].concat(batchArgs),
  });
}

// One file's shard tasks and its merge task (names start with `prefix`, parts with `tag`).
function compileFile(job, settings, blendfile, prefix, tag, output) {
  const shardTasks = [];
  for (let i = 0; i < settings.shards; i++) {
    const task = author.Task(prefix + "shard-" + i, "blender");
    const args = ["--shard", i + "/" + settings.shards, "--output", partFile(settings, tag, i)];
    task.addCommand(blenderCommand(settings, blendfile, args.concat(bakeSettings(settings))));
    job.addTask(task);
    shardTasks.push(task);
  }
  const parts = shardTasks.map((_, i) => partFile(settings, tag, i));
  const merge = author.Task(prefix + "merge", "blender");
  merge.addCommand(blenderCommand(settings, blendfile, ["--merge"].concat(parts, ["--output", output])));
  for (const task of shardTasks) {
    merge.addDependency(task);
  }
  job.addTask(merge);
}

function compileJob(job) {
  const settings = job.settings;
  if (!(settings.shards >= 1)) {
    throw "PRT Bake: shards must be at least 1";
  }
  const files = blendFiles(settings);
  if (files.length === 0) {
    throw "PRT Bake: give the .blend file(s) to bake";
  }
  if (files.length === 1) {
    compileFile(job, settings, files[0], "prt-", "", settings.output);
    return;
  }
  const names = files.map(fileName);
  if (new Set(names).size !== names.length) {
    throw "PRT Bake: two of the files have the same name; their outputs would overwrite each other";
  }
  const folder = settings.output.replace(/\/+$/, "");
  files.forEach((file, f) => {
    const name = names[f].replace(/\.blend$/i, "");
    compileFile(job, settings, file, "prt-" + name + "-", name + "_", folder + "/" + names[f]);
  });
}
