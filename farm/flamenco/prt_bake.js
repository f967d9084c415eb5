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
// (the parts carry their settings; see the README, "Sharded bakes").

const JOB_TYPE = {
  label: "PRT Bake",
  description: "Bake precomputed radiance transfer in shards, then merge them into one .blend",
  settings: [
    { key: "blendfile", type: "string", subtype: "file_path", required: true,
      description: "The .blend to bake (on storage every worker can read)" },
    { key: "batch_script", type: "string", subtype: "file_path", required: true,
      description: "operators/batch.py of the PRT Bake copy the workers use" },
    { key: "objects", type: "string", default: "",
      description: "Comma-separated objects to bake (empty: the file's selected meshes)" },
    { key: "mode", type: "string", choices: ["SHADOWED", "UNSHADOWED"], default: "SHADOWED",
      description: "What light the bake captures (interreflection is not sharded yet)" },
    { key: "degree", type: "int32", default: 2, propargs: { min: 0, max: 8 },
      description: "Lighting detail" },
    { key: "samples", type: "int32", default: 256, propargs: { min: 1, max: 1048576 },
      description: "Rays per vertex" },
    { key: "shards", type: "int32", default: 4, propargs: { min: 1, max: 10000 },
      description: "How many tasks share the bake" },
    { key: "parts_dir", type: "string", subtype: "dir_path", required: true,
      description: "Folder for the part files (shared storage)" },
    { key: "output", type: "string", subtype: "file_path", required: true,
      description: "Where the merged .blend is saved" },
  ],
};

function partFile(settings, i) {
  return settings.parts_dir.replace(/\/+$/, "") + "/part_" + i + ".npz";
}

function bakeSettings(settings) {
  const args = ["--mode", settings.mode, "--degree", String(settings.degree), "--samples", String(settings.samples)];
  if (settings.objects) {
    args.push("--objects", settings.objects);
  }
  return args;
}

function blenderCommand(settings, batchArgs) {
  return author.Command("blender-render", {
    exe: "{blender}",
    exeArgs: "{blenderArgs}",
    argsBefore: [],
    blendfile: settings.blendfile,
    args: ["--python", settings.batch_script, "--"].concat(batchArgs),
  });
}

function compileJob(job) {
  const settings = job.settings;
  if (!(settings.shards >= 1)) {
    throw "PRT Bake: shards must be at least 1";
  }
  const shardTasks = [];
  for (let i = 0; i < settings.shards; i++) {
    const task = author.Task("prt-shard-" + i, "blender");
    const args = ["--shard", i + "/" + settings.shards, "--output", partFile(settings, i)];
    task.addCommand(blenderCommand(settings, args.concat(bakeSettings(settings))));
    job.addTask(task);
    shardTasks.push(task);
  }
  const parts = shardTasks.map((_, i) => partFile(settings, i));
  const merge = author.Task("prt-merge", "blender");
  merge.addCommand(blenderCommand(settings, ["--merge"].concat(parts, ["--output", settings.output])));
  for (const task of shardTasks) {
    merge.addDependency(task);
  }
  job.addTask(merge);
}
