// Foxglove's own JavaScript client (@foxglove/ws-protocol) against losavoid's live view.
//
// Connects to ws://HOST:PORT offering only the "foxglove.websocket.v1" subprotocol, subscribes
// to every advertised channel, decodes every message with the channel's schema (JSON channels
// with JSON.parse, checked against their JSON schema's properties; protobuf channels with
// protobufjs from the advertised FileDescriptorSet), and prints one JSON report on stdout.
// Exit code 0 only if every channel has a real schema and decoded at least one message.
//
// Usage: node foxglove_client.mjs URL SECONDS
import wsProtocol from "@foxglove/ws-protocol";
import protobuf from "protobufjs";
import descriptor from "protobufjs/ext/descriptor/index.js";
import WebSocket from "ws";

const { FoxgloveClient } = wsProtocol; // a CommonJS package: its default export
const [url, secondsArg] = process.argv.slice(2);
const seconds = Number(secondsArg ?? "20");
const ws = new WebSocket(url, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
const client = new FoxgloveClient({ ws });
const channels = new Map(); // channel id -> {topic, decode, problems, count}
const bySub = new Map();
const report = { subprotocol: null, server: null, channels: {}, errors: [] };

function decoderFor(ch) {
  if (ch.encoding === "json") {
    if (ch.schemaEncoding !== "jsonschema" || !ch.schema) return null;
    const schema = JSON.parse(ch.schema);
    const props = Object.keys(schema.properties ?? {});
    if (props.length === 0) return null;
    return (bytes) => {
      const msg = JSON.parse(new TextDecoder().decode(bytes));
      const unknown = Object.keys(msg).filter((k) => !props.includes(k));
      if (unknown.length) throw new Error(`keys not in the schema: ${unknown}`);
      return msg;
    };
  }
  if (ch.encoding === "protobuf") {
    if (ch.schemaEncoding !== "protobuf" || !ch.schema) return null;
    const bin = Buffer.from(ch.schema, "base64");
    const set = descriptor.FileDescriptorSet.decode(bin);
    const root = protobuf.Root.fromDescriptor(set);
    const type = root.lookupType(ch.schemaName);
    return (bytes) => type.toObject(type.decode(bytes), { defaults: false });
  }
  return null;
}

client.on("open", () => {
  report.subprotocol = ws.protocol;
});
client.on("serverInfo", (info) => {
  report.server = info.name;
});
client.on("error", (err) => report.errors.push(String(err)));
client.on("advertise", (newChannels) => {
  for (const ch of newChannels) {
    let decode = null;
    let problem = null;
    try {
      decode = decoderFor(ch);
      if (!decode) problem = `no usable schema (${ch.encoding}, ${ch.schemaEncoding})`;
    } catch (err) {
      problem = `schema does not load: ${err}`;
    }
    const entry = {
      topic: ch.topic,
      encoding: ch.encoding,
      schemaName: ch.schemaName,
      decode,
      problems: problem ? [problem] : [],
      count: 0,
      sample: null,
    };
    channels.set(ch.id, entry);
    if (decode) bySub.set(client.subscribe(ch.id), entry);
  }
});
client.on("message", ({ subscriptionId, data }) => {
  const entry = bySub.get(subscriptionId);
  if (!entry) return;
  const bytes = new Uint8Array(data.buffer, data.byteOffset, data.byteLength);
  try {
    const msg = entry.decode(bytes);
    entry.count += 1;
    if (entry.sample === null) entry.sample = Object.keys(msg).slice(0, 6);
  } catch (err) {
    if (entry.problems.length < 3) entry.problems.push(`decode: ${err}`);
  }
});

setTimeout(() => {
  for (const e of channels.values()) {
    report.channels[e.topic] = {
      encoding: e.encoding,
      schema: e.schemaName,
      decoded: e.count,
      fields: e.sample,
      problems: e.problems,
    };
  }
  const all = [...channels.values()];
  report.ok =
    report.subprotocol === "foxglove.websocket.v1" &&
    all.length > 0 &&
    all.every((e) => e.count > 0 && e.problems.length === 0);
  console.log(JSON.stringify(report));
  client.close();
  process.exit(report.ok ? 0 : 1);
}, seconds * 1000);
