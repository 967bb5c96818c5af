// Read a run.mcap with Foxglove's TypeScript reader (@mcap/core), as a JavaScript client would:
// every JSON message through JSON.parse (strict JSON), every jsonschema schema checked for one
// type per field. Prints a JSON summary on stdout. Usage: node read_mcap.cjs RUN.mcap
const fs = require("fs");
const { McapStreamReader } = require("@mcap/core");
const fzstd = require("fzstd");

function singleTypes(schema, where, bad) {
  if (Array.isArray(schema)) { schema.forEach((v, j) => singleTypes(v, `${where}[${j}]`, bad)); return; }
  if (schema === null || typeof schema !== "object") return;
  if ("type" in schema && typeof schema.type !== "string") bad.push(where);
  for (const [k, v] of Object.entries(schema)) singleTypes(v, `${where}.${k}`, bad);
}

const reader = new McapStreamReader({
  decompressHandlers: { zstd: (buffer, size) => fzstd.decompress(buffer, new Uint8Array(Number(size))) },
});
reader.append(fs.readFileSync(process.argv[2]));
const schemas = new Map(), channels = new Map(), counts = {}, badTypes = [], lastJson = {};
let record, metadata = [], footer = false;
const dec = new TextDecoder();
while ((record = reader.nextRecord()) !== undefined) {
  if (record.type === "Schema") {
    schemas.set(record.id, record);
    if (record.encoding === "jsonschema") singleTypes(JSON.parse(dec.decode(record.data)), record.name, badTypes);
  } else if (record.type === "Channel") {
    channels.set(record.id, record);
  } else if (record.type === "Message") {
    const ch = channels.get(record.channelId);
    counts[ch.topic] = (counts[ch.topic] || 0) + 1;
    if (ch.messageEncoding === "json") lastJson[ch.topic] = JSON.parse(dec.decode(record.data));
  } else if (record.type === "Metadata") {
    metadata.push(record.name);
  } else if (record.type === "Footer") {
    footer = true;
  }
}
const encodings = {};
for (const ch of channels.values()) encodings[ch.topic] = [ch.messageEncoding, schemas.get(ch.schemaId).encoding];
process.stdout.write(JSON.stringify({ counts, encodings, badTypes, metadata, footer, lastJson }));
