// Reads an MCAP with Foxglove's own libraries (tools/mcap_check/run.sh): the indexed reader (CRCs,
// summary, chunk indexes) and the omgidl parser + CDR deserializer, as Foxglove Studio does.
import { McapIndexedReader } from "@mcap/core";
import omgidlParser from "@foxglove/omgidl-parser";
import omgidlSerialization from "@foxglove/omgidl-serialization";

const parseIdl = omgidlParser.parseIDL;  // CommonJS packages: no named ESM exports
const { MessageReader } = omgidlSerialization;
import { open } from "node:fs/promises";

const file = await open(process.argv[2], "r");
const readable = {
  size: async () => BigInt((await file.stat()).size),
  read: async (offset, length) => {
    const buf = new Uint8Array(Number(length));
    await file.read(buf, 0, Number(length), Number(offset));
    return buf;
  },
};
const reader = await McapIndexedReader.Initialize({ readable });
console.log("chunks", reader.chunkIndexes.length, "channels", reader.channelsById.size,
            "messages", reader.statistics?.messageCount);
const readers = new Map();
for (const [id, ch] of reader.channelsById) {
  const schema = reader.schemasById.get(ch.schemaId);
  if (schema?.encoding === "omgidl") {
    const defs = parseIdl(new TextDecoder().decode(schema.data));
    readers.set(id, new MessageReader(schema.name, defs));
  }
}
const seen = new Map();
for await (const m of reader.readMessages({ validateCrcs: true })) {
  const r = readers.get(m.channelId);
  if (!r) continue;
  const topic = reader.channelsById.get(m.channelId).topic;
  const msg = r.readMessage(m.data);
  if (!seen.has(topic)) {
    console.log(topic, JSON.stringify(msg, (k, v) => typeof v === "bigint" ? v.toString() : v).slice(0, 400));
  }
  seen.set(topic, (seen.get(topic) ?? 0) + 1);
}
console.log(Object.fromEntries(seen));
