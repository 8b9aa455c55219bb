// Reads a drivesim recording with the MCAP project's own TypeScript reader (@mcap/core), which
// shares no code with drivesim's C++ reader, and checks it: profile, schemas (JSON Schema that
// parses), channels, statistics against what was read, CRCs (chunks by the reader, data section
// and summary here), the run metadata, and that every telemetry topic carries the same tick
// sequence, strictly increasing, with every jump matched by a gap record of exactly its size.
//
//   node check_recording.mjs FILE            a closed recording (through the summary)
//   node check_recording.mjs FILE --stream   a truncated one (streaming; stops where it ends)
//   --total N    recorded ticks + ticks in gap records must be N (the core's tick count)
//   --no-gaps    there must be no gap record
//   --lapped     there must be a gap record with reason "lapped"
//
// Prints one JSON line with what it found; exit 0 when every check passed, 1 when one failed.

import { open } from "node:fs/promises";
import { McapIndexedReader, McapStreamReader } from "@mcap/core";
import { crc32 } from "@foxglove/crc";
import { decompress as zstdDecompress } from "fzstd";

const TELEMETRY = [
  "/drivesim/vehicle_state",
  "/drivesim/motion_state",
  "/drivesim/driver_input",
  "/drivesim/timing",
];
const GAP = "/drivesim/gap";
const SCHEMA_TITLES = {
  "/drivesim/vehicle_state": "drivesim.VehicleState",
  "/drivesim/motion_state": "drivesim.MotionState",
  "/drivesim/driver_input": "drivesim.DriverInput",
  "/drivesim/timing": "drivesim.TickTiming",
  "/drivesim/gap": "drivesim.Gap",
};
const RUN_KEYS = [
  "software_version",
  "source",
  "participant",
  "notes",
  "start_time_utc",
  "start_time_unix_ns",
];

const failures = [];
const check = (ok, what) => {
  if (!ok) failures.push(what);
  return ok;
};

const decompressHandlers = {
  zstd: (buffer, size) => {
    const out = zstdDecompress(buffer, new Uint8Array(Number(size)));
    if (BigInt(out.length) !== size) throw new Error(`zstd: ${out.length} bytes, want ${size}`);
    return out;
  },
};
const text = new TextDecoder();

// The JSON Schema subset Foxglove's reader turns into a message definition (its
// parseJsonSchema in packages/mcap-support): an object whose every property has one type name
// (boolean, string, number, integer, object, array of one of those), or a oneOf of numeric
// constants. Anything else (a list of types, "null") makes Foxglove refuse the channel.
function foxgloveProblem(schema, path) {
  if (schema.type !== "object") return `${path}: type ${JSON.stringify(schema.type)}, not "object"`;
  for (const [name, prop] of Object.entries(schema.properties ?? {})) {
    const at = `${path}.${name}`;
    if (Array.isArray(prop.oneOf)) {
      if (!prop.oneOf.every((alt) => typeof alt.const === "number")) return `${at}: oneOf`;
      continue;
    }
    if (prop.type === "object") {
      const p = foxgloveProblem(prop, at);
      if (p) return p;
    } else if (prop.type === "array") {
      const it = prop.items ?? {};
      if (!["boolean", "string", "number", "integer", "object"].includes(it.type)) {
        return `${at}: array items of type ${JSON.stringify(it.type)}`;
      }
      if (it.type === "object") {
        const p = foxgloveProblem(it, at);
        if (p) return p;
      }
    } else if (!["boolean", "string", "number", "integer"].includes(prop.type)) {
      return `${at}: type ${JSON.stringify(prop.type)}`;
    } else if (prop.type === "string" && ![undefined, "base64"].includes(prop.contentEncoding)) {
      return `${at}: contentEncoding ${prop.contentEncoding}`;
    }
  }
  return null;
}

function checkSchemasAndChannels(schemas, channels) {
  const byTopic = new Map();
  for (const ch of channels.values()) byTopic.set(ch.topic, ch);
  for (const topic of [...TELEMETRY, GAP]) {
    const ch = byTopic.get(topic);
    if (!check(ch !== undefined, `no channel ${topic}`)) continue;
    check(ch.messageEncoding === "json", `${topic}: message encoding ${ch.messageEncoding}`);
    const schema = schemas.get(ch.schemaId);
    if (!check(schema !== undefined, `${topic}: schema ${ch.schemaId} missing`)) continue;
    check(schema.encoding === "jsonschema", `${topic}: schema encoding ${schema.encoding}`);
    check(schema.name === SCHEMA_TITLES[topic], `${topic}: schema name ${schema.name}`);
    try {
      const js = JSON.parse(text.decode(schema.data));
      check(js.type === "object" && js.title === SCHEMA_TITLES[topic], `${topic}: schema body`);
      if (topic !== GAP) check("tick" in js.properties, `${topic}: schema has no tick`);
      const problem = foxgloveProblem(js, topic);
      check(problem === null, `Foxglove would refuse the schema: ${problem}`);
    } catch (e) {
      check(false, `${topic}: schema is not JSON: ${e.message}`);
    }
  }
  return byTopic;
}

// Per topic: ticks in order; gaps; log times never going back.
function makeTally(topicOf) {
  const t = {
    ticks: Object.fromEntries(TELEMETRY.map((k) => [k, []])),
    gaps: [],
    lastLogTime: 0n,
    logTimeBackwards: 0,
    messages: 0,
    perChannel: new Map(),
    badJson: 0,
  };
  t.add = (m) => {
    const topic = topicOf(m.channelId);
    t.messages++;
    t.perChannel.set(m.channelId, (t.perChannel.get(m.channelId) ?? 0) + 1);
    if (m.logTime < t.lastLogTime) t.logTimeBackwards++;
    t.lastLogTime = m.logTime > t.lastLogTime ? m.logTime : t.lastLogTime;
    let v;
    try {
      v = JSON.parse(text.decode(m.data));
    } catch {
      t.badJson++;
      return;
    }
    if (topic === GAP) t.gaps.push(v);
    else if (topic in t.ticks) {
      t.ticks[topic].push(v.tick);
      if (m.sequence !== (v.tick >>> 0)) t.badJson++;  // sequence is the tick (mod 2^32)
    }
  };
  return t;
}

function checkTicks(t, { allowShortTail }) {
  const ref = t.ticks[TELEMETRY[0]];
  for (const topic of TELEMETRY.slice(1)) {
    const s = t.ticks[topic];
    // A streamed truncated file may end inside a tick (after some of its four messages).
    const n = allowShortTail ? Math.min(s.length, ref.length) : Math.max(s.length, ref.length);
    check(Math.abs(s.length - ref.length) <= (allowShortTail ? 1 : 0),
          `${topic}: ${s.length} messages, vehicle_state has ${ref.length}`);
    for (let i = 0; i < n; i++) {
      if (s[i] !== ref[i]) {
        check(false, `${topic}: message ${i} is tick ${s[i]}, vehicle_state's is ${ref[i]}`);
        break;
      }
    }
  }
  const expected = new Map();  // first missing tick → count
  for (let i = 1; i < ref.length; i++) {
    if (ref[i] <= ref[i - 1]) {
      check(false, `tick ${ref[i]} after ${ref[i - 1]}: not strictly increasing`);
      break;
    }
    if (ref[i] !== ref[i - 1] + 1) expected.set(ref[i - 1] + 1, ref[i] - ref[i - 1] - 1);
  }
  if (ref.length > 0 && ref[0] > 0) expected.set(0, ref[0]);
  const recorded = new Map(t.gaps.filter((g) => g.count > 0).map((g) => [g.first_missing_tick, g.count]));
  for (const [first, count] of expected) {
    check(recorded.get(first) === count,
          `ticks ${first}..${first + count - 1} missing but the gap record says ${recorded.get(first)}`);
  }
  for (const [first, count] of recorded) {
    check(expected.get(first) === count, `gap record (${first}, ${count}) matches no jump`);
  }
  check(t.logTimeBackwards === 0, `${t.logTimeBackwards} messages went back in log time`);
  check(t.badJson === 0, `${t.badJson} messages are not JSON or have a wrong sequence`);
  return { first: ref[0] ?? null, last: ref[ref.length - 1] ?? null, count: ref.length };
}

async function readIndexed(file) {
  const fh = await open(file, "r");
  const size = BigInt((await fh.stat()).size);
  const readable = {
    size: async () => size,
    read: async (offset, length) => {
      const buf = new Uint8Array(Number(length));
      await fh.read(buf, 0, Number(length), Number(offset));
      return buf;
    },
  };
  const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers });
  check(reader.header.profile === "x-drivesim", `header profile ${reader.header.profile}`);
  const byTopic = checkSchemasAndChannels(reader.schemasById, reader.channelsById);
  const t = makeTally((id) => reader.channelsById.get(id)?.topic);
  for await (const m of reader.readMessages({ validateCrcs: true })) t.add(m);

  // Statistics against what was read.
  const st = reader.statistics;
  if (check(st !== undefined, "no statistics record")) {
    check(st.messageCount === BigInt(t.messages), `statistics: ${st.messageCount} messages, read ${t.messages}`);
    check(st.chunkCount === reader.chunkIndexes.length, "statistics chunk count vs chunk indexes");
    for (const [id, n] of t.perChannel) {
      check(st.channelMessageCounts.get(id) === BigInt(n), `statistics: channel ${id} count`);
    }
  }
  // The data section's CRC (the file's first byte up to the data end record), computed here.
  const whole = new Uint8Array(Number(size));
  await fh.read(whole, 0, Number(size), 0);
  if (reader.dataSectionCrc !== undefined) {
    check(crc32(whole.subarray(0, Number(reader.dataEndOffset))) === reader.dataSectionCrc,
          "data section CRC does not match");
  }
  if (reader.footer.summaryCrc !== 0) {
    const start = Number(reader.footer.summaryStart);
    const footerEnd = whole.length - 8 - 4;  // up to, not including, the CRC field
    check(crc32(whole.subarray(start, footerEnd)) === reader.footer.summaryCrc, "summary CRC");
  }
  const meta = {};
  for await (const m of reader.readMetadata()) meta[m.name] = Object.fromEntries(m.metadata);
  await fh.close();
  return { t, meta, chunks: reader.chunkIndexes.length, byTopic };
}

async function readStreaming(file) {
  const fh = await open(file, "r");
  const whole = await fh.readFile();
  await fh.close();
  const reader = new McapStreamReader({ decompressHandlers, validateCrcs: true });
  reader.append(whole);
  const schemas = new Map(), channels = new Map(), meta = {};
  let t, chunks = 0, error = null, header = null;
  const pending = [];
  try {
    for (let r; (r = reader.nextRecord()); ) {
      if (r.type === "Header") header = r;
      else if (r.type === "Schema") schemas.set(r.id, r);
      else if (r.type === "Channel") channels.set(r.id, r);
      else if (r.type === "Metadata") meta[r.name] = Object.fromEntries(r.metadata);
      else if (r.type === "Message") pending.push(r);
      else if (r.type === "MessageIndex") chunks++;  // one per channel per chunk
    }
  } catch (e) {
    error = e.message;  // the damaged tail: everything before it was delivered
  }
  check(header?.profile === "x-drivesim", `header profile ${header?.profile}`);
  const byTopic = checkSchemasAndChannels(schemas, channels);
  t = makeTally((id) => channels.get(id)?.topic);
  for (const m of pending) t.add(m);
  return { t, meta, chunks, byTopic, done: reader.done(), error, unread: reader.bytesRemaining() };
}

const args = process.argv.slice(2);
const file = args.find((a, i) => !a.startsWith("--") && args[i - 1] !== "--total");
const stream = args.includes("--stream");
const totalAt = args.indexOf("--total");
const total = totalAt >= 0 ? Number(args[totalAt + 1]) : undefined;
if (!file) {
  console.error("usage: node check_recording.mjs FILE [--stream]");
  process.exit(2);
}
let out;
try {
  const r = stream ? await readStreaming(file) : await readIndexed(file);
  const ticks = checkTicks(r.t, { allowShortTail: stream });
  const run = r.meta["drivesim.run"];
  if (check(run !== undefined, "no drivesim.run metadata")) {
    for (const k of RUN_KEYS) check(k in run, `drivesim.run has no ${k}`);
  }
  if (!stream) check("drivesim.recording_end" in r.meta, "no drivesim.recording_end metadata");
  check(ticks.count > 0, "no ticks at all");
  const missing = r.t.gaps.reduce((n, g) => n + g.count, 0);
  if (total !== undefined) {
    check(ticks.count + missing === total,
          `${ticks.count} ticks recorded + ${missing} in gap records, the core ran ${total}`);
  }
  if (args.includes("--no-gaps")) check(r.t.gaps.length === 0, `${r.t.gaps.length} gap records`);
  if (args.includes("--lapped")) {
    check(r.t.gaps.some((g) => g.reason === "lapped" && g.count > 0 && g.lost_reported === g.count),
          "no gap record with reason lapped");
  }
  out = {
    ok: failures.length === 0,
    mode: stream ? "stream" : "indexed",
    ticks: ticks.count,
    first_tick: ticks.first,
    last_tick: ticks.last,
    gaps: r.t.gaps,
    chunks: r.chunks,
    messages: r.t.messages,
    last_log_time_ns: r.t.lastLogTime.toString(),
    participant: run?.participant,
    software_version: run?.software_version,
    done: r.done,
    stream_error: r.error,
    failures,
  };
} catch (e) {
  out = { ok: false, failures: [...failures, `reader threw: ${e.message}`] };
}
console.log(JSON.stringify(out));
process.exit(out.ok ? 0 : 1);
