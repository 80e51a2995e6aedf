// Reads a run.mcap the way the Foxglove app does: @mcap/core's indexed reader, the chunks
// decompressed by @mcap/support's handlers, every protobuf channel decoded by protobufjs from
// the FileDescriptorSet in the file (@mcap/support's protobufFromBinaryDescriptor).
// Prints {topic: [[log time ns, message as JSON], ...]} on standard output.
// Usage: node read_mcap.mjs FILE.mcap
import { open } from "node:fs/promises";
import { McapIndexedReader } from "@mcap/core";
import { FileHandleReadable } from "@mcap/nodejs";
import { loadDecompressHandlers, protobufFromBinaryDescriptor } from "@mcap/support";

const handle = await open(process.argv[2], "r");
const reader = await McapIndexedReader.Initialize({
  readable: new FileHandleReadable(handle),
  decompressHandlers: await loadDecompressHandlers(),
});
const types = new Map();
for (const [id, channel] of reader.channelsById) {
  const schema = reader.schemasById.get(channel.schemaId);
  if (channel.messageEncoding !== "protobuf" || schema.encoding !== "protobuf") {
    throw new Error(`${channel.topic}: not protobuf`);
  }
  types.set(id, protobufFromBinaryDescriptor(schema.data).lookupType(schema.name));
}
const out = {};
for await (const m of reader.readMessages()) {
  const channel = reader.channelsById.get(m.channelId);
  const type = types.get(m.channelId);
  const decoded = type.toObject(type.decode(m.data), { longs: String, enums: String, defaults: true });
  (out[channel.topic] ??= []).push([m.logTime.toString(), decoded]);
}
await handle.close();
process.stdout.write(JSON.stringify(out));
