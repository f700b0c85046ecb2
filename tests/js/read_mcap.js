// Independent MCAP reader for calwatch's pick-log tests (@mcap/core, not calwatch's Python code).
//
// usage: node read_mcap.js indexed|stream FILE
//
// Opens FILE with McapIndexedReader (needs a valid summary) or McapStreamReader (reads records
// front to back, for unfinished or repaired files), decodes every message with the file's own
// schemas (protobuf via protobufjs from the FileDescriptorSet in the schema record; JSON for
// jsonschema channels) and prints one JSON object: counts per topic, the statistics record, the
// pick ids seen and, per pick sequence number, the topics present and those its record announces,
// and the log times (ns, as strings) of every topic in reading order. Exit 1 with {"error": ...}
// on any read or decode failure.
"use strict";

const fs = require("fs");
const { open } = require("fs/promises");
const { McapIndexedReader, McapStreamReader } = require("@mcap/core");
const { FileHandleReadable } = require("@mcap/nodejs");
const { loadDecompressHandlers, protobufFromBinaryDescriptor } = require("@mcap/support");

function makeDecoder(schema, channel) {
  if (channel.messageEncoding === "protobuf") {
    if (!schema || schema.encoding !== "protobuf") {
      throw new Error(`channel ${channel.topic}: protobuf message without a protobuf schema`);
    }
    const root = protobufFromBinaryDescriptor(schema.data);
    const type = root.lookupType(schema.name);
    return (data) => type.toObject(type.decode(data), { longs: String, defaults: true });
  }
  if (channel.messageEncoding === "json") {
    const text = new TextDecoder("utf-8", { fatal: true });
    return (data) => JSON.parse(text.decode(data));
  }
  throw new Error(`channel ${channel.topic}: unsupported message encoding ${channel.messageEncoding}`);
}

function bigToNum(v) {
  return v === undefined ? null : Number(v);
}

class Tally {
  constructor() {
    this.counts = {};
    this.picks = {}; // sequence -> {pick_id, topics: []}
    this.decoders = new Map();
    this.messages = 0;
    this.imageBytes = 0;
    this.logTimes = {}; // topic -> [log time ns as a string]
  }

  add(msg, channel, schema) {
    let decode = this.decoders.get(channel.id);
    if (!decode) {
      decode = makeDecoder(schema, channel);
      this.decoders.set(channel.id, decode);
    }
    const obj = decode(msg.data);
    this.messages += 1;
    this.counts[channel.topic] = (this.counts[channel.topic] || 0) + 1;
    (this.logTimes[channel.topic] || (this.logTimes[channel.topic] = [])).push(String(msg.logTime));
    if (schema && schema.name === "foxglove.CompressedImage") {
      const data = obj.data;
      if (!data || data.length === 0) throw new Error(`empty image on ${channel.topic}`);
      this.imageBytes += data.length;
    }
    if (msg.sequence > 0) {
      const key = String(msg.sequence);
      const entry =
        this.picks[key] || (this.picks[key] = { pick_id: null, topics: [], expected_topics: null });
      entry.topics.push(channel.topic);
      if (channel.messageEncoding === "json" && obj && typeof obj.pick_id === "string") {
        entry.pick_id = obj.pick_id;
        entry.expected_topics = obj.topics;
      }
    }
  }

  result(mode, statistics, extra) {
    const stats = statistics
      ? {
          message_count: bigToNum(statistics.messageCount),
          chunk_count: statistics.chunkCount,
          attachment_count: statistics.attachmentCount,
          metadata_count: statistics.metadataCount,
          channel_message_counts: {},
        }
      : null;
    return { mode, messages: this.messages, counts: this.counts, statistics: stats,
      picks: this.picks, image_bytes: this.imageBytes, log_times: this.logTimes, ...extra };
  }
}

async function readIndexed(path) {
  const handle = await open(path, "r");
  try {
    const reader = await McapIndexedReader.Initialize({
      readable: new FileHandleReadable(handle),
      decompressHandlers: await loadDecompressHandlers(),
    });
    const tally = new Tally();
    for await (const msg of reader.readMessages({ validateCrcs: true })) {
      const channel = reader.channelsById.get(msg.channelId);
      tally.add(msg, channel, reader.schemasById.get(channel.schemaId));
    }
    let attachments = 0;
    for await (const _a of reader.readAttachments({ validateCrcs: true })) attachments += 1;
    let metadata = 0;
    for await (const _m of reader.readMetadata()) metadata += 1;
    const out = tally.result("indexed", reader.statistics, { attachments, metadata });
    if (out.statistics) {
      for (const [id, n] of reader.statistics.channelMessageCounts) {
        out.statistics.channel_message_counts[reader.channelsById.get(id).topic] = Number(n);
      }
    }
    return out;
  } finally {
    await handle.close();
  }
}

async function readStream(path) {
  const reader = new McapStreamReader({
    decompressHandlers: await loadDecompressHandlers(),
    validateCrcs: true,
  });
  reader.append(fs.readFileSync(path));
  const schemas = new Map();
  const channels = new Map();
  const tally = new Tally();
  let statistics;
  let attachments = 0;
  let metadata = 0;
  for (let rec; (rec = reader.nextRecord()); ) {
    switch (rec.type) {
      case "Schema": schemas.set(rec.id, rec); break;
      case "Channel": channels.set(rec.id, rec); break;
      case "Message": {
        const channel = channels.get(rec.channelId);
        if (!channel) throw new Error(`message on unknown channel ${rec.channelId}`);
        tally.add(rec, channel, schemas.get(channel.schemaId));
        break;
      }
      case "Statistics": statistics = rec; break;
      case "Attachment": attachments += 1; break;
      case "Metadata": metadata += 1; break;
      default: break;
    }
  }
  const out = tally.result("stream", statistics, {
    attachments, metadata, done: reader.done(), bytes_remaining: reader.bytesRemaining(),
  });
  if (statistics) {
    for (const [id, n] of statistics.channelMessageCounts) {
      out.statistics.channel_message_counts[channels.get(id).topic] = Number(n);
    }
  }
  return out;
}

async function main() {
  const [mode, path] = process.argv.slice(2);
  if (!["indexed", "stream"].includes(mode) || !path) {
    process.stderr.write("usage: node read_mcap.js indexed|stream FILE\n");
    process.exit(2);
  }
  try {
    const out = mode === "indexed" ? await readIndexed(path) : await readStream(path);
    process.stdout.write(JSON.stringify(out) + "\n");
  } catch (err) {
    process.stdout.write(JSON.stringify({ error: String(err && err.message ? err.message : err) }) + "\n");
    process.exit(1);
  }
}

main();
