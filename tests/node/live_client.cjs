// A person joining a live run, with the official client: @foxglove/ws-protocol's FoxgloveClient
// over the `ws` package, offering its default subprotocol (FoxgloveClient.SUPPORTED_SUBPROTOCOL).
//
// Usage: node live_client.cjs URL DELAY_MS   (NODE_PATH: @foxglove/ws-protocol, ws). Connects at
// once, subscribes to every advertised channel DELAY_MS after it connected, and when the server
// closes the connection prints one JSON line: {protocol, subscribedAt (ms after connecting),
// topics: {topic: [log times in ns, as strings, in arrival order]}, errors, status}.
"use strict";
const { FoxgloveClient } = require("@foxglove/ws-protocol");
const WebSocket = require("ws");

const [url, delay] = [process.argv[2], Number(process.argv[3] ?? 0)];
const ws = new WebSocket(url, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
const client = new FoxgloveClient({ ws });
const channels = new Map(), bySubscription = new Map(), topics = {}, errors = [];
const started = Date.now();
let subscribedAt = null;
function done(extra) {
  process.stdout.write(JSON.stringify({ protocol: ws.protocol, subscribedAt, topics, errors, ...extra }) + "\n");
  process.exit(0);
}
client.on("error", (e) => errors.push(String(e?.message ?? e)));
client.on("advertise", (list) => {
  for (const c of list) {
    channels.set(c.id, c);
    if (subscribedAt !== null) bySubscription.set(client.subscribe(c.id), c.topic);  // advertised later
  }
});
client.on("open", () =>
  setTimeout(() => {
    subscribedAt = Date.now() - started;
    for (const [id, c] of channels) bySubscription.set(client.subscribe(id), c.topic);
  }, delay),
);
client.on("message", ({ subscriptionId, timestamp }) => {
  const topic = bySubscription.get(subscriptionId);
  (topics[topic] ??= []).push(String(timestamp));
});
client.on("close", () => done({}));
ws.on("unexpected-response", (_req, res) => done({ status: res.statusCode }));
