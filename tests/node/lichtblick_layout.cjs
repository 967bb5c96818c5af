// What Lichtblick makes of a layout file, with its own code: validateLayoutData and
// getPanelTypeFromId of packages/suite-base/src/util/layout.ts, vendored unchanged in
// tests/node/lichtblick/suite-base/util/ (MPL-2.0, see the README there) and transpiled here with
// TypeScript's transpileModule. layout.ts imports more than these two functions use (react-mosaic,
// lodash, Lichtblick's logger and error reporter); those imports get stand-ins that throw if called,
// so nothing but Lichtblick's code decides.
//
// Usage: node lichtblick_layout.cjs LAYOUT.json   (NODE_PATH: typescript). Prints a JSON summary:
// {valid, error, panels: [{id, type}], missing: [panel ids without a config], plots: [{panel,
// value, enabled}], topics3d: [...]}.
"use strict";
const fs = require("fs");
const os = require("os");
const path = require("path");
const Module = require("module");

const vendored = path.join(__dirname, "lichtblick", "suite-base", "util");
const build = fs.mkdtempSync(path.join(os.tmpdir(), "lichtblick-layout-"));
const ts = require("typescript");
for (const name of ["layout", "constants"]) {
  const src = fs.readFileSync(path.join(vendored, `${name}.ts`), "utf8");
  const out = ts.transpileModule(src, {
    compilerOptions: { module: ts.ModuleKind.CommonJS, target: ts.ScriptTarget.ES2020, esModuleInterop: true },
  });
  fs.writeFileSync(path.join(build, `${name}.js`), out.outputText);
}

function unused(name) {  // a module validateLayoutData does not call into: any use throws
  return new Proxy({}, { get: (_, key) => (key === "__esModule" ? false : () => { throw new Error(`${name}.${String(key)} is not part of this harness`); }) });
}
const logger = { getLogger: () => ({ info() {}, debug() {}, warn() {}, error() {} }) };
const load = Module._load;
Module._load = function (request, parent, isMain) {
  if (request === "@lichtblick/log") return { __esModule: true, default: logger };
  if (request.startsWith("@lichtblick/") || request.startsWith("react-mosaic-component") || request === "lodash-es") {
    return unused(request);
  }
  return load.call(this, request, parent, isMain);
};
const { validateLayoutData, getPanelTypeFromId } = require(path.join(build, "layout.js"));

function leaves(node, out) {  // the panel ids of a react-mosaic tree
  if (typeof node === "string") { if (node) out.push(node); }
  else if (node && typeof node === "object") { leaves(node.first, out); leaves(node.second, out); }
  return out;
}

const data = JSON.parse(fs.readFileSync(process.argv[2], "utf8"));
const result = { valid: false, error: null, panels: [], missing: [], plots: [], topics3d: [] };
try {
  validateLayoutData(data);
  result.valid = true;
} catch (err) {
  result.error = String(err.message ?? err);
}
const configs = data.configById ?? {};
const queue = leaves(data.layout, []);
while (queue.length > 0) {
  const id = queue.shift();
  const type = getPanelTypeFromId(id);
  const config = configs[id];
  result.panels.push({ id, type });
  if (config === undefined) { result.missing.push(id); continue; }
  if (type === "Tab") for (const tab of config.tabs ?? []) queue.push(...leaves(tab.layout, []));
  if (type === "Plot") for (const p of config.paths ?? []) result.plots.push({ panel: id, value: p.value, enabled: p.enabled });
  if (type === "3D") result.topics3d.push(...Object.keys(config.topics ?? {}));
}
fs.rmSync(build, { recursive: true, force: true });
process.stdout.write(JSON.stringify(result) + "\n");
