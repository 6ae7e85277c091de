#!/usr/bin/env node
// A live client as Foxglove is one: @foxglove/ws-protocol's FoxgloveClient over the `ws`
// package connects to our Foxglove WebSocket server (foxglove_bridge_node, `run_graph.py
// drive|attack|replay --foxglove`), subscribes to every channel it advertises, and decodes
// each message with @foxglove/rosmsg2-serialization from the channel's advertised ros2msg
// schema.
//
//   node tests/js/live_client.mjs ws://127.0.0.1:8765 [--episodes N] [--settle S]
//        [--timeout S] [--connect-timeout S] [--stdin] [--messages]
//
// stdout: one JSON line {"event": "subscribed", "topics": [...]} each time it subscribed to
// newly advertised channels, one {"event": "summary", ...} per /ego/episode_summary, and
// last one JSON object, the report: why it ended ("episodes": N summaries came in and S
// seconds more passed (default 1); "timeout" (default 120 s); "stdin"; "signal"; "closed":
// the server went away), the server's name, capabilities and subprotocol, per topic the
// advertised channel (with its schema's sha256), the message count, the messages that did
// not decode, the most bytes a decode left unread (CDR end padding is under 4), the stamps
// received in order and the first decoded message (typed arrays as length and sha256), the
// first image's width/height/encoding, the first control's fields, and the Time messages.
// --messages adds every decoded message. --stdin reads commands, one a line: "mark" starts
// the counts afresh (answered {"event": "marked"}; the report covers what came after the
// last mark), and the end of stdin ends the run. Exit status 0 once the report is printed;
// 1 when no connection could be made (an {"error": ...} object is printed then).
import { createInterface } from "node:readline";

import WebSocket from "ws";
import wsProtocol from "@foxglove/ws-protocol";

import { decode, plain, readerFor, sha256, stampNs, toJson } from "./ros2.mjs";

const { FoxgloveClient } = wsProtocol;
// What foxglove-sdk's server speaks, then the subprotocol this library names.
const SUBPROTOCOLS = ["foxglove.sdk.v1", FoxgloveClient.SUPPORTED_SUBPROTOCOL];
const SUMMARY = "/ego/episode_summary";
const IMAGE = "/ego/camera/image_raw";
const CONTROL = "/ego/control";

function parseArgs(argv) {
  const opts = { episodes: 0, settle: 1, timeout: 120, connectTimeout: 60, stdin: false,
                 messages: false };
  const rest = [];
  for (let i = 0; i < argv.length; i++) {
    const a = argv[i];
    const num = () => {
      const v = Number(argv[++i]);
      if (!Number.isFinite(v) || v < 0) usage(`${a} wants a number >= 0`);
      return v;
    };
    if (a === "--episodes") opts.episodes = num();
    else if (a === "--settle") opts.settle = num();
    else if (a === "--timeout") opts.timeout = num();
    else if (a === "--connect-timeout") opts.connectTimeout = num();
    else if (a === "--stdin") opts.stdin = true;
    else if (a === "--messages") opts.messages = true;
    else if (a.startsWith("--")) usage(`unknown option ${a}`);
    else rest.push(a);
  }
  if (rest.length !== 1 || !/^wss?:\/\//.test(rest[0])) usage("one ws://HOST:PORT URL expected");
  return { url: rest[0], ...opts };
}

function usage(msg) {
  process.stderr.write(`live_client: ${msg}\nusage: node live_client.mjs ws://HOST:PORT ` +
    "[--episodes N] [--settle S] [--timeout S] [--connect-timeout S] [--stdin] [--messages]\n");
  process.exit(2);
}

const opts = parseArgs(process.argv.slice(2));
const emit = (obj) => process.stdout.write(toJson(obj) + "\n");

const state = {
  server: null, subprotocol: null, channels: {}, topics: {}, time: null, summaries: [],
  statuses: [], errors: [], messages: undefined, marks: 0,
};

/** Start the counts afresh (at start, and on "mark"). */
function mark() {
  state.topics = Object.fromEntries(Object.keys(state.channels).map((t) => [t, newTopic()]));
  state.time = { count: 0, monotonic: true, first: null, last: null };
  state.summaries = [];
  state.messages = opts.messages ? {} : undefined;
}
mark();
const byChannel = new Map();       // channel id -> { topic, reader | error }
const bySubscription = new Map();  // subscription id -> channel id
let client = null;
let finished = false;

function newTopic() {
  return { count: 0, decodeErrors: 0, maxTrailingBytes: 0, stamps: [], first: null };
}

function topicState(topic) {
  return (state.topics[topic] ??= newTopic());
}

function finish(ended) {
  if (finished) return;
  finished = true;
  const counts = Object.fromEntries(Object.entries(state.topics).map(([t, s]) => [t, s.count]));
  const img = state.topics[IMAGE]?.first;
  const ctl = state.topics[CONTROL]?.first;
  emit({
    ended, ...state, counts,
    image: img && { width: img.width, height: img.height, encoding: img.encoding, step: img.step },
    control: ctl ?? null,
  });
  try { client?.close(); } catch { /* already closed */ }
  // Let stdout drain before leaving.
  process.stdout.write("", () => process.exit(0));
}

function onAdvertise(channels) {
  const fresh = [];
  for (const ch of channels) {
    state.channels[ch.topic] = {
      id: ch.id, encoding: ch.encoding, schemaName: ch.schemaName,
      schemaEncoding: ch.schemaEncoding ?? null, schemaSha256: sha256(ch.schema),
    };
    topicState(ch.topic);
    let entry;
    try {
      if (ch.encoding !== "cdr" || ch.schemaEncoding !== "ros2msg") {
        throw new Error(`not ROS 2: ${ch.encoding} with ${ch.schemaEncoding}`);
      }
      entry = { topic: ch.topic, reader: readerFor(ch.schema) };
    } catch (err) {
      entry = { topic: ch.topic, error: String(err.message ?? err) };
      state.channels[ch.topic].schemaError = entry.error;
    }
    byChannel.set(ch.id, entry);
    bySubscription.set(client.subscribe(ch.id), ch.id);
    fresh.push(ch.topic);
  }
  if (fresh.length) emit({ event: "subscribed", topics: Object.keys(state.channels).sort() });
}

function onMessage({ subscriptionId, data }) {
  const entry = byChannel.get(bySubscription.get(subscriptionId));
  if (!entry) return;
  const t = topicState(entry.topic);
  t.count += 1;
  if (entry.error) { t.decodeErrors += 1; return; }
  let out;
  try {
    out = decode(entry.reader, data);
  } catch (err) {
    t.decodeErrors += 1;
    t.lastError = String(err.message ?? err);
    return;
  }
  t.maxTrailingBytes = Math.max(t.maxTrailingBytes, out.trailing);
  const stamp = stampNs(out.msg);
  t.stamps.push(stamp);
  const keep = t.first === null || state.messages || entry.topic === SUMMARY;
  const p = keep ? plain(out.msg) : null;
  t.first ??= p;
  if (state.messages) (state.messages[entry.topic] ??= []).push({ stamp, msg: p });
  if (entry.topic === SUMMARY) {
    state.summaries.push(p);
    const counts = Object.fromEntries(Object.entries(state.topics).map(([k, s]) => [k, s.count]));
    emit({ event: "summary", frames: p.frames, termination: p.termination, stamp, counts });
    if (opts.episodes && state.summaries.length >= opts.episodes) {
      setTimeout(() => finish("episodes"), opts.settle * 1000);
    }
  }
}

function onTime({ timestamp }) {
  const tm = state.time;
  if (tm.last !== null && timestamp < BigInt(tm.last)) tm.monotonic = false;
  tm.count += 1;
  tm.first ??= timestamp.toString();
  tm.last = timestamp.toString();
}

function connect(deadline) {
  const ws = new WebSocket(opts.url, SUBPROTOCOLS);
  let opened = false;
  ws.on("open", () => {
    opened = true;
    state.subprotocol = ws.protocol;
  });
  ws.on("error", (err) => {
    if (opened) { state.errors.push(String(err.message ?? err)); return; }
    if (Date.now() < deadline) {       // the server is not up yet: retry (bounded)
      setTimeout(() => connect(deadline), 300);
    } else {
      emit({ error: `cannot connect to ${opts.url}: ${err.message ?? err}` });
      process.exit(1);
    }
  });
  ws.on("close", () => { if (opened) finish("closed"); });
  // FoxgloveClient sets ws.onopen/onmessage/...; the handlers above are extra listeners.
  client = new FoxgloveClient({ ws });
  client.on("serverInfo", (info) => {
    state.server = { name: info.name, capabilities: info.capabilities,
                     sessionId: info.sessionId ?? null };
  });
  client.on("status", (s) => state.statuses.push({ level: s.level, message: s.message }));
  client.on("advertise", onAdvertise);
  client.on("unadvertise", (ids) => { for (const id of ids) byChannel.delete(id); });
  client.on("message", onMessage);
  client.on("time", onTime);
  client.on("error", (err) => { if (opened) state.errors.push(String(err.message ?? err)); });
}

setTimeout(() => finish("timeout"), opts.timeout * 1000);
for (const sig of ["SIGTERM", "SIGINT"]) process.on(sig, () => finish("signal"));
if (opts.stdin) {
  const lines = createInterface({ input: process.stdin });
  lines.on("line", (line) => {
    if (line.trim() === "mark") {
      mark();
      state.marks += 1;
      emit({ event: "marked", marks: state.marks });
    } else if (line.trim()) {
      emit({ event: "unknown-command", line });
    }
  });
  lines.on("close", () => finish("stdin"));
}
connect(Date.now() + opts.connectTimeout * 1000);
