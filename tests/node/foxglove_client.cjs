// What Foxglove's open-source app (Lichtblick) makes of a run.mcap, with its own code: the channel
// parsers of packages/mcap-support and the message-path grammar of packages/message-path, vendored
// unchanged in tests/node/lichtblick/ (MPL-2.0 / Apache-2.0, see the README there), transpiled here
// with TypeScript's transpileModule and nearley's compiler.
//
// For every channel: parseChannel's json/protobuf branch (transcribed below from
// packages/mcap-support/src/parseChannel.ts) gives the datatypes the panels use and a
// deserializer; every message is deserialized. For every Plot path of the layout: Lichtblick's
// grammar parses it, and the path is walked through the datatypes of its topic (field names,
// array slices) to the primitive the Plot panel would draw.
//
// Usage: node foxglove_client.cjs RUN.mcap LAYOUT.json (Foxglove's or Lichtblick's format)   (NODE_PATH: typescript, nearley,
// protobufjs, @protobufjs/base64, @mcap/core, fzstd). Prints a JSON summary on stdout.
"use strict";
const fs = require("fs");
const os = require("os");
const path = require("path");

const vendored = path.join(__dirname, "lichtblick");
const build = fs.mkdtempSync(path.join(os.tmpdir(), "lichtblick-"));

function transpile(dir, names) {
  const ts = require("typescript");
  fs.mkdirSync(path.join(build, dir), { recursive: true });
  for (const name of names) {
    const src = fs.readFileSync(path.join(vendored, dir, `${name}.ts`), "utf8");
    const out = ts.transpileModule(src, {
      compilerOptions: { module: ts.ModuleKind.CommonJS, target: ts.ScriptTarget.ES2020, esModuleInterop: true },
    });
    fs.writeFileSync(path.join(build, dir, `${name}.js`), out.outputText);
  }
}

function compileGrammar(dir) {
  const nearley = require("nearley");
  const compile = require("nearley/lib/compile");
  const generate = require("nearley/lib/generate");
  const bootstrapped = require("nearley/lib/nearley-language-bootstrapped");
  const file = path.join(vendored, dir, "grammar.ne");
  const parser = new nearley.Parser(nearley.Grammar.fromCompiled(bootstrapped));
  parser.feed(fs.readFileSync(file, "utf8"));
  const compiled = compile(parser.results[0], { args: [file] });
  fs.writeFileSync(path.join(build, dir, "grammar.ne.js"), generate(compiled, "grammar"));
}

transpile("mcap-support", ["types", "protobufDefinitionsToDatatypes", "parseJsonSchema", "parseProtobufSchema"]);
transpile("message-path", ["types", "parseMessagePath"]);
compileGrammar("message-path");
const { parseJsonSchema } = require(path.join(build, "mcap-support", "parseJsonSchema.js"));
const { parseProtobufSchema } = require(path.join(build, "mcap-support", "parseProtobufSchema.js"));
const { parseMessagePath } = require(path.join(build, "message-path", "parseMessagePath.js"));

// parseChannel (packages/mcap-support/src/parseChannel.ts), its json and protobuf branches.
function parseChannel(channel) {
  if (channel.messageEncoding === "json") {
    if (channel.schema != undefined && channel.schema.encoding !== "jsonschema") {
      throw new Error(`Message encoding json with schema encoding '${channel.schema.encoding}' is not supported`);
    }
    const textDecoder = new TextDecoder();
    let datatypes = new Map();
    let deserialize = (data) => JSON.parse(textDecoder.decode(data));
    if (channel.schema != undefined) {
      const schema = channel.schema.data.length > 0 ? JSON.parse(textDecoder.decode(channel.schema.data)) : undefined;
      if (schema != undefined) {
        if (typeof schema !== "object") throw new Error(`Invalid schema, expected JSON object, got ${typeof schema}`);
        const parsed = parseJsonSchema(schema, channel.schema.name);
        datatypes = parsed.datatypes;
        deserialize = (data) => parsed.postprocessValue(JSON.parse(textDecoder.decode(data)));
      }
    }
    return { deserialize, datatypes };
  }
  if (channel.messageEncoding === "protobuf") {
    if (channel.schema?.encoding !== "protobuf") throw new Error("protobuf message encoding needs a protobuf schema");
    return parseProtobufSchema(channel.schema.name, channel.schema.data);
  }
  throw new Error(`message encoding ${channel.messageEncoding} is not handled by this client`);
}

const NUMERIC = new Set(["float64", "float32", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64", "bool"]);

// Walk a parsed message path through the datatypes: the primitive type it ends at, or an error.
function resolve(parsed, topics) {
  const topic = topics.get(parsed.topicName);
  if (topic === undefined) return { error: `no topic ${parsed.topicName}` };
  if (topic.error) return { error: `topic ${parsed.topicName} did not parse: ${topic.error}` };
  let type = topic.schemaName;
  let field = undefined;
  for (const part of parsed.messagePath) {
    if (part.type === "name") {
      if (field && field.isArray) return { error: `${part.name}: an array must be indexed first` };
      const def = topic.datatypes.get(type);
      if (def === undefined) return { error: `no datatype ${type}` };
      field = def.definitions.find((f) => f.name === part.name && !f.isConstant);
      if (field === undefined) return { error: `${type} has no field ${part.name}` };
      type = field.type;
    } else if (part.type === "slice") {
      if (!field || !field.isArray) return { error: `[${part.start}] on a field that is not an array` };
      field = { ...field, isArray: false };
    } else if (part.type === "filter") {  // {field==value}: the field must exist on the message it filters
      const def = topic.datatypes.get(type);
      const target = def?.definitions.find((f) => f.name === part.path[0] && !f.isConstant);
      if (target === undefined || part.path.length !== 1) return { error: `filter on a missing field ${part.path.join(".")}` };
      if (!NUMERIC.has(target.type) && target.type !== "string") return { error: `filter on ${target.type}` };
    } else {
      return { error: `unsupported path part ${part.type}` };
    }
  }
  if (field === undefined) return { error: "the path names no field" };
  if (field.isArray || field.isComplex || !NUMERIC.has(type)) return { error: `ends at ${type}${field.isArray ? "[]" : ""}, not a number` };
  return { type };
}

// What the 3D panel builds its frame tree from (FrameTransform parent → child) and where it
// places scene entities (SceneEntity.frame_id).
function frameFacts(msg, edges, entityFrames) {
  const transforms = Array.isArray(msg?.transforms) ? msg.transforms : msg?.child_frame_id ? [msg] : [];
  for (const tf of transforms) edges.add(`${tf.parent_frame_id} -> ${tf.child_frame_id}`);
  for (const entity of Array.isArray(msg?.entities) ? msg.entities : []) entityFrames.add(entity.frame_id);
}

function plotPaths(node, out) {
  if (Array.isArray(node)) node.forEach((v) => plotPaths(v, out));
  else if (node !== null && typeof node === "object") {
    if (node.panelType === "Plot") for (const p of node.config?.paths ?? []) out.push(p.value);
    for (const [key, v] of Object.entries(node)) {
      // Lichtblick's layout format: configById maps a panel id "Plot!<name>" to the panel's config
      if (key.split("!")[0] === "Plot" && v !== null && typeof v === "object") {
        for (const p of v.paths ?? []) out.push(p.value);
      }
      plotPaths(v, out);
    }
  }
  return out;
}

function main() {
  const { McapStreamReader } = require("@mcap/core");
  const fzstd = require("fzstd");
  const reader = new McapStreamReader({
    decompressHandlers: { zstd: (buffer, size) => fzstd.decompress(buffer, new Uint8Array(Number(size))) },
  });
  reader.append(fs.readFileSync(process.argv[2]));
  const schemas = new Map(), topics = new Map(), byChannel = new Map(), edges = new Set(), entityFrames = new Set();
  let record;
  while ((record = reader.nextRecord()) !== undefined) {
    if (record.type === "Schema") schemas.set(record.id, record);
    else if (record.type === "Channel" && !byChannel.has(record.id)) {  // again in the summary: same channel
      const schema = schemas.get(record.schemaId);
      const entry = { schemaName: schema.name, encoding: record.messageEncoding, messages: 0, decodeErrors: [] };
      try {
        const parsed = parseChannel({ messageEncoding: record.messageEncoding, schema });
        entry.datatypes = parsed.datatypes;
        entry.deserialize = parsed.deserialize;
      } catch (err) {
        entry.error = String(err.message ?? err);
      }
      topics.set(record.topic, entry);
      byChannel.set(record.id, entry);
    } else if (record.type === "Message") {
      const entry = byChannel.get(record.channelId);
      entry.messages += 1;
      if (entry.deserialize) {
        try {
          entry.last = entry.deserialize(record.data);
          frameFacts(entry.last, edges, entityFrames);
        } catch (err) {
          if (entry.decodeErrors.length < 3) entry.decodeErrors.push(String(err.message ?? err));
        }
      }
    }
  }
  const layout = JSON.parse(fs.readFileSync(process.argv[3], "utf8"));
  const paths = {};
  for (const value of plotPaths(layout, [])) {
    const parsed = parseMessagePath(value);
    paths[value] = parsed === undefined ? { error: "Lichtblick's grammar rejects it" } : resolve(parsed, topics);
  }
  const summary = { topics: {}, paths, frameEdges: [...edges].sort(), entityFrames: [...entityFrames].sort() };
  for (const [topic, e] of topics) {
    const root = e.datatypes?.get(e.schemaName);
    summary.topics[topic] = {
      schemaName: e.schemaName,
      encoding: e.encoding,
      error: e.error ?? null,
      messages: e.messages,
      decodeErrors: e.decodeErrors,
      fields: root ? root.definitions.filter((f) => !f.isConstant).map((f) => [f.name, f.type, !!f.isArray]) : [],
      last: e.last === undefined ? null : e.last,
    };
  }
  fs.rmSync(build, { recursive: true, force: true });
  process.stdout.write(JSON.stringify(summary, (k, v) => (typeof v === "bigint" ? Number(v) : v)));
}

main();
