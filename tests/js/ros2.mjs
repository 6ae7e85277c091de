// ROS 2 decoding shared by live_client.mjs and read_bag.mjs: a ros2msg schema (the text our
// server advertises and our bags store) parsed by @foxglove/rosmsg, CDR decoded by
// @foxglove/rosmsg2-serialization, as Foxglove decodes both.
import { createHash } from "node:crypto";

import { parse } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";

/** A MessageReader for a ros2msg schema; throws on a schema it cannot parse. */
export function readerFor(schemaText) {
  return new MessageReader(parse(schemaText, { ros2: true }));
}

/** Decode one CDR payload: { msg, trailing }, trailing the bytes the decode left unread: the
 * serializer's final alignment padding (under 4 bytes), or more when the schema does not fit. */
export function decode(reader, bytes) {
  const view = bytes instanceof Uint8Array
    ? bytes : new Uint8Array(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  const msg = reader.readMessage(view);
  const trailing = reader.lastReadHadTrailingBytes()
    ? view.byteLength - reader.lastReadByteLength() : 0;
  return { msg, trailing };
}

function timeNs(t) {
  return BigInt(t.sec) * 1000000000n + BigInt(t.nanosec ?? t.nsec ?? 0);
}

/** The message's stamp [ns] as a decimal string (its header's, a Clock's time, a TFMessage's
 * first transform's), or null for a type without one. */
export function stampNs(msg) {
  const t = msg?.header?.stamp ?? msg?.clock ?? msg?.transforms?.[0]?.header?.stamp;
  return t && typeof t.sec === "number" ? timeNs(t).toString() : null;
}

/** sha256 (hex) of bytes or a string (its UTF-8). */
export const sha256 = (bytes) => createHash("sha256").update(bytes).digest("hex");

/** A JSON-safe form of a decoded message: typed arrays as {len, sha256} of their
 * little-endian bytes, BigInts as numbers (as strings beyond 2^53), nested messages as objects. */
export function plain(value) {
  if (ArrayBuffer.isView(value)) {
    const bytes = new Uint8Array(value.buffer, value.byteOffset, value.byteLength);
    return { len: value.length, sha256: sha256(bytes) };
  }
  if (typeof value === "bigint") {
    const n = Number(value);
    return Number.isSafeInteger(n) ? n : value.toString();
  }
  if (Array.isArray(value)) return value.map(plain);
  if (value && typeof value === "object") {
    return Object.fromEntries(Object.entries(value).map(([k, v]) => [k, plain(v)]));
  }
  return value;
}

/** JSON with BigInts written as decimal strings. */
export function toJson(value) {
  return JSON.stringify(value, (_k, v) => (typeof v === "bigint" ? v.toString() : v));
}
