// Decode MCAP files as Foxglove does: @mcap/core's indexed reader with CRC validation (chunks,
// data section), Foxglove's wasm zstd / lz4 decompressors, @foxglove/rosmsg to parse each schema
// (ros2msg) and @foxglove/rosmsg2-serialization to read each CDR message.
//
//   node decode.mjs FILE.mcap ...   ->  one JSON line per message, in log-time order:
//   {"topic": ..., "schema": ..., "log_time": "<ns>", "publish_time": "<ns>", "message": {...}}
//
// 64-bit integers are written as strings, typed arrays as arrays; any error exits 1 with its message.
import { open } from "node:fs/promises";
import { McapIndexedReader } from "@mcap/core";
import { parse } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";
import zstd from "@foxglove/wasm-zstd";
import lz4 from "@foxglove/wasm-lz4";

function plain(value) {
  if (typeof value === "bigint") return value.toString();
  if (ArrayBuffer.isView(value)) return Array.from(value, plain);
  if (Array.isArray(value)) return value.map(plain);
  if (value !== null && typeof value === "object") {
    return Object.fromEntries(Object.entries(value).map(([k, v]) => [k, plain(v)]));
  }
  return value;
}

async function decodeFile(path) {
  const handle = await open(path, "r");
  const size = BigInt((await handle.stat()).size);
  const readable = {
    size: async () => size,
    read: async (offset, length) => {
      const buffer = new Uint8Array(Number(length));
      const { bytesRead } = await handle.read(buffer, 0, Number(length), Number(offset));
      if (bytesRead !== Number(length)) throw new Error(`${path}: short read at ${offset}`);
      return buffer;
    },
  };
  const reader = await McapIndexedReader.Initialize({
    readable,
    decompressHandlers: {
      zstd: (data, decompressedSize) => zstd.decompress(data, Number(decompressedSize)),
      lz4: (data, decompressedSize) => lz4(data, Number(decompressedSize)),
    },
  });
  const readers = new Map();
  for (const [id, channel] of reader.channelsById) {
    const schema = reader.schemasById.get(channel.schemaId);
    if (schema.encoding !== "ros2msg" || channel.messageEncoding !== "cdr") {
      throw new Error(`${path}: ${channel.topic}: ${schema.encoding}/${channel.messageEncoding} is not ros2msg/cdr`);
    }
    const definitions = parse(new TextDecoder().decode(schema.data), { ros2: true });
    readers.set(id, { topic: channel.topic, schema: schema.name, reader: new MessageReader(definitions) });
  }
  const lines = [];
  for await (const record of reader.readMessages({ validateCrcs: true })) {
    const channel = readers.get(record.channelId);
    lines.push(JSON.stringify({
      topic: channel.topic, schema: channel.schema,
      log_time: record.logTime.toString(), publish_time: record.publishTime.toString(),
      message: plain(channel.reader.readMessage(record.data)),
    }));
  }
  await handle.close();
  return lines;
}

try {
  await zstd.isLoaded;
  await lz4.isLoaded;
  for (const path of process.argv.slice(2)) {
    for (const line of await decodeFile(path)) process.stdout.write(line + "\n");
  }
} catch (error) {
  process.stderr.write(`decode.mjs: ${error.message}\n`);
  process.exit(1);
}
