// Reads an MCAP file with @mcap/core's indexed reader, the one Foxglove opens files with, and
// prints its profile and the messages per topic with their schemas as JSON
// (python/tests/test_formats.py compares them with the recording's CSV).
import { open } from "node:fs/promises";

import { McapIndexedReader } from "@mcap/core";
import { decompress } from "fzstd";

const file = await open(process.argv[2], "r");
const readable = {
  size: async () => BigInt((await file.stat()).size),
  read: async (offset, length) => {
    const bytes = new Uint8Array(Number(length));
    await file.read(bytes, 0, Number(length), Number(offset));
    return bytes;
  },
};
const reader = await McapIndexedReader.Initialize({
  readable,
  decompressHandlers: { zstd: (data, size) => decompress(data, new Uint8Array(Number(size))) },
});
const topics = {};
let last = -1n;
let ordered = true;
for await (const message of reader.readMessages()) {
  const channel = reader.channelsById.get(message.channelId);
  const schema = reader.schemasById.get(channel.schemaId);
  const t = (topics[channel.topic] ??= { messages: 0, schema: schema.name, encoding: schema.encoding });
  t.messages += 1;
  ordered &&= message.logTime >= last;
  last = message.logTime;
}
console.log(JSON.stringify({ profile: reader.header.profile, ordered, topics }));
await file.close();
