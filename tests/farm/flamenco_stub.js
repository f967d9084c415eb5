// Runs a Flamenco job compiler script against a stub of Flamenco's documented `author` API and
// prints the authored tasks as JSON: node flamenco_stub.js <script.js> '<settings JSON>'
const fs = require("fs");
const vm = require("vm");

const [scriptPath, settingsJson] = process.argv.slice(2);
const tasks = [];
const author = {
  Task(name, type) {
    const task = { name, type, commands: [], dependsOn: [] };
    return {
      _task: task,
      addCommand(command) { task.commands.push(command); },
      addDependency(other) { task.dependsOn.push(other._task.name); },
    };
  },
  Command(type, parameters) { return { type, parameters }; },
};
const job = {
  settings: JSON.parse(settingsJson),
  addTask(t) { tasks.push(t._task); },
};
const context = vm.createContext({ author, console });
vm.runInContext(fs.readFileSync(scriptPath, "utf8"), context, { filename: scriptPath });
const jobType = vm.runInContext("JOB_TYPE", context);
for (const s of jobType.settings) {  // Flamenco fills defaults before compiling
  if (!(s.key in job.settings) && "default" in s) job.settings[s.key] = s.default;
}
context.job = job;
vm.runInContext("compileJob(job)", context);
process.stdout.write(JSON.stringify({ label: jobType.label, settings: jobType.settings.map((s) => s.key), tasks }));
