// A Foxglove WebSocket client run by the tests and the bench: Foxglove's own protocol client
// (@foxglove/ws-protocol) over `ws`, offering foxglove.websocket.v1 (and the SDK's
// foxglove.sdk.v1). It follows a plan (JSON, argv[3]) and prints one JSON line per event:
//   {"ev": "advertise", "channels": [...]}, {"ev": "message", "topic", "log_time", "data" (base64 CDR)
//   or "decoded" (protobuf channels, decoded with protobufjs from the advertised descriptor)},
//   {"ev": "service_response", "service", "data" (base64)}, {"ev": "service_failure", ...},
//   {"ev": "parameters", "id", "parameters"}, {"ev": "status", "level", "message"}, {"ev": "done"}.
// Plan steps: {"op": "subscribe", "topics": [...]}, {"op": "wait_messages", "topic", "count" | "more"},
// {"op": "call", "service", "request" (base64 CDR)}, {"op": "get_params", "names"},
// {"op": "set_params", "params": [{"name", "value", "type"?}]}, {"op": "sleep", "s"},
// {"op": "mark", "name"}, {"op": "wait_file", "path"}, {"op": "wait_unadvertise", "topic"}. Usage: node client.js ws://HOST:PORT PLAN.json [connect_timeout_s [quiet]]
'use strict';
const { FoxgloveClient } = require('@foxglove/ws-protocol');
const WebSocket = require('ws');
const protobuf = require('protobufjs');
const descriptor = require('protobufjs/ext/descriptor');
const fs = require('fs');

const url = process.argv[2];
const plan = JSON.parse(fs.readFileSync(process.argv[3], 'utf8'));
const connectTimeout = 1000 * Number(process.argv[4] || 60);
const quiet = process.argv[5] === 'quiet';     // count messages only (the bench: no printing per message)
const out = (o) => process.stdout.write(JSON.stringify(o) + '\n');
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

const channels = new Map();        // topic -> channel
const byId = new Map();            // channel id -> {channel, decode}
const subs = new Map();            // subscription id -> channel id
const counts = new Map();          // topic -> messages received
const services = new Map();        // name -> service
const waiters = [];
let callId = 1;
const pendingCalls = new Map();

function notify() {
  for (const w of waiters.splice(0)) w();
}
async function until(cond, timeoutMs, what) {
  const end = Date.now() + timeoutMs;
  while (!cond()) {
    if (Date.now() > end) throw new Error(`timed out waiting for ${what}`);
    await new Promise((r) => { waiters.push(r); setTimeout(r, 50); });
  }
}

function decoderFor(ch) {
  if (ch.encoding !== 'protobuf') return null;
  const fds = descriptor.FileDescriptorSet.decode(Buffer.from(ch.schema, 'base64'));
  const root = protobuf.Root.fromDescriptor(fds);
  const type = root.lookupType(ch.schemaName);
  return (bytes) => type.toObject(type.decode(bytes), { longs: Number, defaults: true });
}

let closed = false;

function attach(client, isOpen) {
  client.on('close', () => { if (isOpen()) { closed = true; out({ ev: 'close' }); notify(); } });
  client.on('serverInfo', (i) => out({ ev: 'server_info', name: i.name, capabilities: i.capabilities,
                                       encodings: i.supportedEncodings }));
  client.on('advertise', (chs) => {
    for (const ch of chs) { channels.set(ch.topic, ch); byId.set(ch.id, { channel: ch, decode: decoderFor(ch) }); }
    out({ ev: 'advertise', channels: chs.map((c) => ({ id: c.id, topic: c.topic, encoding: c.encoding,
                                                        schemaName: c.schemaName, schemaEncoding: c.schemaEncoding,
                                                        schema: c.schemaEncoding === 'ros2msg' ? c.schema : undefined })) });
    notify();
  });
  client.on('unadvertise', (ids) => {
    const topics = [];
    for (const id of ids) { const c = byId.get(id); if (c) { topics.push(c.channel.topic); channels.delete(c.channel.topic); } }
    out({ ev: 'unadvertise', topics });
    notify();
  });
  client.on('advertiseServices', (ss) => {
    for (const s of ss) services.set(s.name, s);
    out({ ev: 'services', services: ss });
    notify();
  });
  client.on('message', ({ subscriptionId, timestamp, data }) => {
    const c = byId.get(subs.get(subscriptionId));
    if (!c) return;
    const topic = c.channel.topic;
    counts.set(topic, (counts.get(topic) || 0) + 1);
    if (quiet) { notify(); return; }
    const bytes = new Uint8Array(data.buffer, data.byteOffset, data.byteLength);
    const ev = { ev: 'message', topic, log_time: Number(timestamp) };
    if (c.decode) ev.decoded = c.decode(bytes); else ev.data = Buffer.from(bytes).toString('base64');
    out(ev);
    notify();
  });
  client.on('serviceCallResponse', (r) => {
    const name = pendingCalls.get(r.callId);
    out({ ev: 'service_response', service: name, encoding: r.encoding,
          data: Buffer.from(r.data.buffer, r.data.byteOffset, r.data.byteLength).toString('base64') });
    pendingCalls.delete(r.callId);
    notify();
  });
  client.on('serviceCallFailure', (r) => {
    out({ ev: 'service_failure', service: pendingCalls.get(r.callId), message: r.message });
    pendingCalls.delete(r.callId);
    notify();
  });
  client.on('parameterValues', (p) => { out({ ev: 'parameters', id: p.id, parameters: p.parameters }); notify(); });
  client.on('status', (s) => { out({ ev: 'status', level: s.level, message: s.message }); notify(); });
}

function connect() {
  return new Promise((resolve, reject) => {
    const ws = new WebSocket(url, [FoxgloveClient.SUPPORTED_SUBPROTOCOL, 'foxglove.sdk.v1']);
    const client = new FoxgloveClient({ ws });
    let open = false;
    client.on('open', () => { open = true; resolve(client); });
    client.on('error', (e) => { if (!open) reject(e); });
    attach(client, () => open);        // before any server message can arrive
  });
}

async function main() {
  const end = Date.now() + connectTimeout;
  let client;
  for (;;) {
    try { client = await connect(); break; } catch (e) {
      if (Date.now() > end) throw new Error(`no server at ${url}: ${e.message}`);
      await sleep(200);
    }
  }
  await run(client);
}

async function run(client) {
  for (const step of plan) {
    if (closed) break;
    if (step.op === 'subscribe') {
      await until(() => step.topics.every((t) => channels.has(t)), 60000, `channels ${step.topics}`);
      for (const t of step.topics) subs.set(client.subscribe(channels.get(t).id), channels.get(t).id);
    } else if (step.op === 'wait_messages') {      // count: in all; more: from now on
      const want = step.more ? (counts.get(step.topic) || 0) + step.more : step.count;
      await until(() => (counts.get(step.topic) || 0) >= want || closed, 1000 * (step.timeout || 60),
                  `${want} messages on ${step.topic}`);
    } else if (step.op === 'call') {
      await until(() => services.has(step.service), 30000, `service ${step.service}`);
      const id = callId++;
      pendingCalls.set(id, step.service);
      client.sendServiceCallRequest({ serviceId: services.get(step.service).id, callId: id, encoding: 'cdr',
                                      data: new DataView(Uint8Array.from(Buffer.from(step.request, 'base64')).buffer) });
      await until(() => !pendingCalls.has(id), 30000, `the answer of ${step.service}`);
    } else if (step.op === 'get_params') {
      const id = `get${callId++}`;
      let got = false;
      const on = (p) => { if (p.id === id) got = true; };
      client.on('parameterValues', on);
      client.getParameters(step.names, id);
      await until(() => got, 30000, 'parameter values');
      client.off('parameterValues', on);
    } else if (step.op === 'set_params') {
      const id = `set${callId++}`;
      let got = false;
      const on = (p) => { if (p.id === id) got = true; };
      client.on('parameterValues', on);
      client.setParameters(step.params, id);
      await until(() => got, 30000, 'the parameter set answer');
      client.off('parameterValues', on);
      await sleep(200);             // an error status follows the values
    } else if (step.op === 'sleep') {
      await sleep(1000 * step.s);
    } else if (step.op === 'mark') {
      out({ ev: 'mark', name: step.name });
    } else if (step.op === 'wait_file') {        // the test does something meanwhile (e.g. ros2 param set)
      await until(() => fs.existsSync(step.path), 1000 * (step.timeout || 60), `the file ${step.path}`);
    } else if (step.op === 'wait_unadvertise') {  // the server removes the channel (or closes)
      await until(() => !channels.has(step.topic) || closed, 1000 * (step.timeout || 60),
                  `${step.topic} to be removed`);
    } else if (step.op === 'wait_close') {
      await until(() => closed, 1000 * (step.timeout || 120), 'the server to close');
    }
  }
  out({ ev: 'done', counts: Object.fromEntries(counts) });
  client.close();
  process.exit(0);
}

main().catch((e) => { out({ ev: 'error', message: String(e.message || e) }); process.exit(1); });
