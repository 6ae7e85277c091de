#!/usr/bin/env node
// Read one MCAP bag as Foxglove does: @mcap/core's McapIndexedReader (zstd chunks through
// @foxglove/wasm-zstd, chunk CRCs checked), every message decoded with
// @foxglove/rosmsg2-serialization from the schema stored in the bag.
//
//   node tests/js/read_bag.mjs BAG [--messages]
//
// Prints one JSON object: the header's profile and library; per topic the message count,
// schema name, schema and message encoding, the schema text's sha256, first and last stamp,
// the messages that did not decode, the most bytes a decode left unread (CDR end padding is
// under 4) and the first decoded message (typed arrays as their length and sha256); the
// summary's own per-topic counts; chunk compressions; metadata. --messages adds every
// decoded message of every topic, in log-time order.
import { open } from "node:fs/promises";

import { McapIndexedReader } from "@mcap/core";
import zstd from "@foxglove/wasm-zstd";

import { decode, plain, readerFor, sha256, stampNs, toJson } from "./ros2.mjs";

function usage(msg) {
  process.stderr.write(`${msg}\nusage: node read_bag.mjs BAG [--messages]\n`);
  process.exit(2);
}

const args = process.argv.slice(2);
const withMessages = args.includes("--messages");
const paths = args.filter((a) => !a.startsWith("--"));
if (paths.length !== 1 || args.some((a) => a.startsWith("--") && a !== "--messages")) {
  usage("one BAG expected");
}

async function main(path) {
  await zstd.isLoaded;
  const handle = await open(path, "r");
  try {
    const readable = {
      size: async () => BigInt((await handle.stat()).size),
      read: async (offset, size) => {
        const buf = new Uint8Array(Number(size));
        const { bytesRead } = await handle.read(buf, 0, buf.length, Number(offset));
        if (bytesRead !== buf.length) throw new Error(`short read at ${offset}`);
        return buf;
      },
    };
    const reader = await McapIndexedReader.Initialize({
      readable,
      decompressHandlers: { zstd: (buf, size) => zstd.decompress(buf, Number(size)) },
    });

    const topics = {};
    const decoders = new Map();   // channel id -> MessageReader (or the Error it threw)
    for (const [id, ch] of reader.channelsById) {
      const schema = reader.schemasById.get(ch.schemaId);
      topics[ch.topic] = {
        count: 0, schemaName: schema?.name ?? "", schemaEncoding: schema?.encoding ?? "",
        schemaSha256: schema ? sha256(schema.data) : null,
        messageEncoding: ch.messageEncoding, decodeErrors: 0, maxTrailingBytes: 0,
        firstStamp: null, lastStamp: null, first: null,
      };
      try {
        if (!schema || schema.encoding !== "ros2msg" || ch.messageEncoding !== "cdr") {
          throw new Error(`not ROS 2: ${ch.messageEncoding} with ${schema?.encoding}`);
        }
        decoders.set(id, readerFor(new TextDecoder().decode(schema.data)));
      } catch (err) {
        decoders.set(id, err);
        topics[ch.topic].schemaError = String(err.message ?? err);
      }
    }

    const messages = withMessages
      ? Object.fromEntries(Object.keys(topics).map((t) => [t, []])) : null;
    for await (const m of reader.readMessages({ validateCrcs: true })) {
      const ch = reader.channelsById.get(m.channelId);
      const t = topics[ch.topic];
      t.count += 1;
      const dec = decoders.get(m.channelId);
      if (dec instanceof Error) { t.decodeErrors += 1; continue; }
      let out;
      try {
        out = decode(dec, m.data);
      } catch (err) {
        t.decodeErrors += 1;
        t.lastError = String(err.message ?? err);
        continue;
      }
      t.maxTrailingBytes = Math.max(t.maxTrailingBytes, out.trailing);
      const stamp = stampNs(out.msg);
      t.firstStamp ??= stamp;
      t.lastStamp = stamp ?? t.lastStamp;
      const p = plain(out.msg);
      t.first ??= p;
      if (messages) messages[ch.topic].push({ logTime: m.logTime.toString(), stamp, msg: p });
    }

    const statisticsCounts = {};
    for (const [id, n] of reader.statistics?.channelMessageCounts ?? []) {
      const topic = reader.channelsById.get(id)?.topic ?? `#${id}`;
      statisticsCounts[topic] = (statisticsCounts[topic] ?? 0) + Number(n);
    }
    const chunks = {};
    for (const c of reader.chunkIndexes) {
      const kind = c.compression || "none";
      chunks[kind] = (chunks[kind] ?? 0) + 1;
    }
    const metadata = {};
    for await (const md of reader.readMetadata()) {
      metadata[md.name] = Object.fromEntries(md.metadata);
    }

    const result = {
      path, profile: reader.header.profile, library: reader.header.library,
      messageCount: Object.values(topics).reduce((s, t) => s + t.count, 0),
      topics, statisticsCounts, chunks, metadata,
    };
    if (messages) result.messages = messages;
    process.stdout.write(toJson(result) + "\n");
  } finally {
    await handle.close();
  }
}

main(paths[0]).catch((err) => {
  process.stderr.write(`read_bag: ${err.stack ?? err}\n`);
  process.exit(1);
});
