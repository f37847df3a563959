// A Foxglove WebSocket viewer we did not write: Foxglove's own `@foxglove/ws-protocol` client
// (over the `ws` package, with the `foxglove.sdk.v1` subprotocol), as the project's test of
// `monitor run --live` uses it.
//
//   node live-client.mjs ws://127.0.0.1:8765 OUT.json [--set NAME=VALUE]...
//
// It subscribes to every channel the server advertises, keeps every message it receives
// (channel topic, log time, payload in base64), asks for the parameters, sets those given with
// --set once the first message arrived, and when the server closes the connection writes
// { serverInfo, channels, messages, parameters, statuses } to OUT.json and exits 0. It exits 1
// on an error, or after 120 s without a close.

import wsProtocol from "@foxglove/ws-protocol";
import { writeFileSync } from "node:fs";
import WebSocket from "ws";

const { FoxgloveClient } = wsProtocol;

const [url, out, ...rest] = process.argv.slice(2);
if (!url || !out) {
  console.error("usage: node live-client.mjs URL OUT.json [--set NAME=VALUE]...");
  process.exit(2);
}
const sets = [];
for (let i = 0; i < rest.length; i++) {
  if (rest[i] === "--set" && rest[i + 1]) {
    const [name, value] = rest[++i].split("=");
    sets.push({ name, value: Number(value), type: "float64" });
  }
}

const client = new FoxgloveClient({ ws: new WebSocket(url, ["foxglove.sdk.v1"]) });
const result = { serverInfo: null, channels: [], messages: [], parameters: [], statuses: [] };
const bySub = new Map();
let setSent = false;

client.on("serverInfo", (info) => {
  result.serverInfo = info;
});
client.on("advertise", (channels) => {
  for (const ch of channels) {
    result.channels.push(ch);
    bySub.set(client.subscribe(ch.id), ch);
  }
  client.getParameters([], "all");
});
client.on("message", ({ subscriptionId, timestamp, data }) => {
  const ch = bySub.get(subscriptionId);
  const bytes = Buffer.from(data.buffer, data.byteOffset, data.byteLength);
  result.messages.push({
    topic: ch ? ch.topic : `?${subscriptionId}`,
    logTime: timestamp.toString(),
    data: bytes.toString("base64"),
  });
  if (!setSent && sets.length > 0) {
    setSent = true;
    client.setParameters(sets, "set");
  }
});
client.on("parameterValues", (msg) => {
  result.parameters.push(msg);
});
client.on("status", (msg) => {
  result.statuses.push(msg);
});
client.on("error", (e) => {
  console.error(`live-client: ${e?.message ?? e}`);
  process.exit(1);
});
client.on("close", () => {
  writeFileSync(out, JSON.stringify(result));
  process.exit(0);
});
setTimeout(() => {
  console.error("live-client: no close within 120 s");
  process.exit(1);
}, 120_000).unref();
