#!/usr/bin/env node
// Opens an MCAP file with Foxglove's reader and decodes every message, as Foxglove does.
//
//     node scripts/readers/check-mcap.mjs FILE
//
// Uses @mcap/core's indexed reader (with @mcap/support's decompression and CRC validation on),
// parses each channel's ros2msg schema with @foxglove/rosmsg and decodes every message with
// @foxglove/rosmsg2-serialization. Checks that every field of every message is a number (or an
// array of numbers), except the events' `text`, which must be a string: that is what Foxglove
// plots by message path. Prints one JSON object on stdout (the same shape as check_mcap.py);
// exits non-zero, with the reason on stderr, if anything fails. Needs the packages of
// scripts/readers/package.json (`npm ci --prefix scripts/readers`).

import { open } from "node:fs/promises";
import { McapIndexedReader } from "@mcap/core";
import { FileHandleReadable } from "@mcap/nodejs";
import { loadDecompressHandlers } from "@mcap/support";
import { parse } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";

function* paths(value, prefix = "") {
  if (Array.isArray(value) || ArrayBuffer.isView(value)) {
    for (let i = 0; i < value.length; i++) yield* paths(value[i], `${prefix}[${i}]`);
  } else if (value !== null && typeof value === "object") {
    for (const [k, v] of Object.entries(value)) yield* paths(v, `${prefix}.${k}`);
  } else {
    yield [prefix, value];
  }
}

function plain(value) {
  if (typeof value === "bigint") return Number.isSafeInteger(Number(value)) ? Number(value) : value.toString();
  if (Array.isArray(value) || ArrayBuffer.isView(value)) return Array.from(value, plain);
  if (value !== null && typeof value === "object") {
    return Object.fromEntries(Object.entries(value).map(([k, v]) => [k, plain(v)]));
  }
  return value;
}

function fail(message) {
  process.stderr.write(`${message}\n`);
  process.exit(1);
}

const file = process.argv[2];
if (!file) fail("usage: check-mcap.mjs FILE");
const handle = await open(file, "r");
try {
  const reader = await McapIndexedReader.Initialize({
    readable: new FileHandleReadable(handle),
    decompressHandlers: await loadDecompressHandlers(),
  });
  const decoders = new Map();
  for (const [id, channel] of reader.channelsById) {
    const schema = reader.schemasById.get(channel.schemaId);
    if (!schema || schema.encoding !== "ros2msg" || channel.messageEncoding !== "cdr") {
      fail(`channel ${channel.topic}: not ros2msg/cdr`);
    }
    const text = new TextDecoder().decode(schema.data);
    decoders.set(id, new MessageReader(parse(text, { ros2: true })));
  }
  const counts = {};
  const fields = {};
  const first = {};
  for await (const message of reader.readMessages({ validateCrcs: true })) {
    const channel = reader.channelsById.get(message.channelId);
    const topic = channel.topic;
    const decoded = decoders.get(message.channelId).readMessage(message.data);
    counts[topic] = (counts[topic] ?? 0) + 1;
    if (!(topic in first)) {
      first[topic] = plain(decoded);
      const checked = [];
      for (const [path, v] of paths(decoded)) {
        if (path === ".text") {
          if (typeof v !== "string") fail(`${topic}${path} is ${typeof v}, not a string`);
        } else if (typeof v !== "number" && typeof v !== "bigint") {
          fail(`${topic}${path} is ${typeof v}, not a number`);
        }
        checked.push(path);
      }
      fields[topic] = checked;
    }
  }
  const metadata = [];
  for await (const m of reader.readMetadata()) metadata.push(m.name);
  const attachments = [];
  for await (const a of reader.readAttachments({ validateCrcs: true })) attachments.push(a.name);
  process.stdout.write(
    `${JSON.stringify({
      reader: "@mcap/core McapIndexedReader (validateCrcs) + @foxglove/rosmsg2-serialization",
      counts,
      fields,
      first,
      metadata: metadata.sort(),
      attachments: attachments.sort(),
    })}\n`,
  );
} catch (e) {
  fail(`${file}: ${e?.stack ?? e}`);
} finally {
  await handle.close();
}
