#!/usr/bin/env node
// Checks usvdash's Foxglove output with Foxglove's own code and prints one JSON report on stdout.
//
//   node check.js files A.mcap [B.mcap ...] [--layout docs/foxglove/usvdash-layout.json]
//   node check.js live ws://127.0.0.1:8765 [--subprotocol foxglove.websocket.v1] [--seconds 20]
//
// For every channel (from the file, via @mcap/core; or from the server's advertisements, via
// @foxglove/ws-protocol's client): Foxglove Studio's `parseChannel` (foxglove-parser.js) must accept
// it, and must deserialise each of its messages. Every message is validated with ajv: a
// `foxglove.*` message against @foxglove/schemas' official JSON schema, any other against the
// channel's own schema. The report counts rejected channels, messages and ajv errors per topic.
"use strict";

const fs = require("fs");
const Ajv = require("ajv");
const foxgloveSchemas = require("@foxglove/schemas/jsonschema");
const { loadFoxgloveParser } = require("./foxglove-parser");

const MAX_ERRORS = 5; // per topic, in the report

/** Every field path of a schema (`entities[].cubes[].pose.position.x`), for comparing two schemas. */
function paths(schema, prefix = "", out = new Set()) {
  const props = schema && schema.type === "object" ? schema.properties ?? {} : {};
  for (const [name, sub] of Object.entries(props)) {
    const here = prefix ? `${prefix}.${name}` : name;
    out.add(here);
    if (sub.type === "array" && sub.items) paths(sub.items, `${here}[]`, out);
    else paths(sub, here, out);
  }
  return out;
}

const diff = (a, b) => [...a].filter((x) => !b.has(x)).sort();

class Checker {
  constructor() {
    this.parser = loadFoxgloveParser();
    this.ajv = new Ajv({ allErrors: true, strict: false });
    this.validators = new Map();
    this.topics = {};
  }

  /** Register a channel: Foxglove's parser must accept it. */
  channel(topic, messageEncoding, schemaName, schemaEncoding, schemaText) {
    const entry = { schema: schemaName, accepted: false, error: null, messages: 0, parse_errors: 0,
      ajv_errors: 0, ajv_against: null, errors: [] };
    this.topics[topic] = entry;
    try {
      entry.parsed = this.parser.parseChannel({
        messageEncoding,
        schema: { name: schemaName, encoding: schemaEncoding, data: new TextEncoder().encode(schemaText) },
      });
      entry.accepted = true;
    } catch (err) {
      entry.error = String(err && err.message ? err.message : err);
    }
    const official = schemaName.startsWith("foxglove.") ? foxgloveSchemas[schemaName.slice(9)] : undefined;
    if (official) {
      try {
        entry.fields_not_official = diff(paths(JSON.parse(schemaText)), paths(official));
        entry.official_fields_missing = diff(paths(official), paths(JSON.parse(schemaText)));
      } catch (err) {
        entry.fields_not_official = [`cannot read the schema: ${err.message}`];
      }
    }
    try {
      entry.validate = official ? this.ajv.compile(official) : this.ajv.compile(JSON.parse(schemaText));
      entry.ajv_against = official ? "@foxglove/schemas" : "channel";
    } catch (err) {
      entry.error = entry.error ?? `ajv cannot compile the schema: ${err.message}`;
      entry.accepted = false;
    }
    return entry;
  }

  /** One message: Foxglove's deserialiser and ajv. */
  message(topic, data) {
    const entry = this.topics[topic];
    if (!entry) return;
    entry.messages += 1;
    if (entry.parsed) {
      try {
        entry.parsed.deserialize(data);
      } catch (err) {
        entry.parse_errors += 1;
        this.note(entry, `deserialize: ${err.message}`);
      }
    }
    if (entry.validate) {
      let value;
      try {
        value = JSON.parse(new TextDecoder().decode(data));
      } catch (err) {
        entry.ajv_errors += 1;
        this.note(entry, `JSON: ${err.message}`);
        return;
      }
      if (!entry.validate(value)) {
        entry.ajv_errors += 1;
        for (const e of entry.validate.errors ?? []) this.note(entry, `${e.instancePath || "/"} ${e.message}`);
      }
    }
  }

  note(entry, text) {
    if (entry.errors.length < MAX_ERRORS && !entry.errors.includes(text)) entry.errors.push(text);
  }

  report(extra) {
    const topics = {};
    for (const [topic, e] of Object.entries(this.topics)) {
      const { parsed, validate, ...rest } = e; // eslint-disable-line no-unused-vars
      topics[topic] = rest;
    }
    const all = Object.values(topics);
    return {
      parser: `@foxglove/studio-base ${require("@foxglove/studio-base/package.json").version}: ${this.parser.source}`,
      schemas: `@foxglove/schemas ${require("@foxglove/schemas/package.json").version}`,
      channels: all.length,
      rejected: all.filter((e) => !e.accepted).map((e) => e.schema),
      not_official: all.filter((e) => (e.fields_not_official ?? []).length > 0).map((e) => e.schema),
      messages: all.reduce((n, e) => n + e.messages, 0),
      parse_errors: all.reduce((n, e) => n + e.parse_errors, 0),
      ajv_errors: all.reduce((n, e) => n + e.ajv_errors, 0),
      ...extra,
      topics,
    };
  }
}

/** The topics a panel config names: `*Topic`/`topicPath` strings, the keys of `topics`,
 * `annotations` and `topicColors`, and the topic of each plot path. */
function panelTopics(config) {
  const found = new Set();
  const walk = (node) => {
    if (!node || typeof node !== "object") return;
    for (const [key, value] of Object.entries(node)) {
      if (key === "publish") continue; // the topics a panel would publish to, not read
      if (typeof value === "string" && value.startsWith("/") && (/Topic$/.test(key) || key === "topicPath")) {
        found.add(value.split(".")[0]);
      } else if (["topics", "annotations", "topicColors"].includes(key) && value && typeof value === "object") {
        for (const t of Object.keys(value)) found.add(t);
      } else walk(value);
    }
  };
  walk(config);
  return found;
}

/** A plot path (`/topic.a.b`) resolved against Foxglove's datatypes of the topic's channel. */
function resolvePath(datatypes, rootName, fields) {
  let type = rootName;
  for (const name of fields) {
    const def = datatypes.get(type);
    const field = def && def.definitions.find((f) => f.name === name && !f.isConstant);
    if (!field) return `no field '${name}' in ${type}`;
    type = field.type;
  }
  return null;
}

/** The layout against one checked file: every panel's topic present with messages, every plot path
 * a field of Foxglove's own datatypes, the 3D panel's frame on /tf. */
function checkLayout(layoutPath, checker, frames) {
  const layout = JSON.parse(fs.readFileSync(layoutPath, "utf8"));
  const problems = [];
  const panels = Object.entries(layout.configById ?? {});
  for (const [id, config] of panels) {
    for (const topic of panelTopics(config)) {
      const entry = checker.topics[topic];
      if (!entry) problems.push(`${id}: topic ${topic} not in the recording`);
      else if (entry.messages === 0) problems.push(`${id}: topic ${topic} has no message`);
    }
    for (const p of config.paths ?? []) {
      const [topic, ...fields] = String(p.value).split(".");
      const entry = checker.topics[topic];
      if (entry && entry.parsed) {
        const why = resolvePath(entry.parsed.datatypes, entry.schema, fields);
        if (why) problems.push(`${id}: ${p.value}: ${why}`);
      }
    }
    if (config.followTf && !frames.has(config.followTf)) problems.push(`${id}: frame ${config.followTf} not on /tf`);
  }
  return { path: layoutPath, panels: panels.length, problems };
}

async function checkFiles(paths, layoutPath) {
  const { McapStreamReader } = require("@mcap/core");
  const { loadDecompressHandlers } = require("@mcap/support");
  const decompressHandlers = await loadDecompressHandlers();
  const files = [];
  for (const path of paths) {
    const checker = new Checker();
    const reader = new McapStreamReader({ decompressHandlers, validateCrcs: true });
    reader.append(fs.readFileSync(path));
    const schemas = new Map();
    const channels = new Map();
    const frames = new Set();
    let footer = false;
    let error = null;
    for (;;) {
      let record;
      try {
        record = reader.nextRecord();
      } catch (err) {
        error = err.message;
        break;
      }
      if (record === undefined) break;
      if (record.type === "Schema") schemas.set(record.id, record);
      else if (record.type === "Channel") {
        if (channels.has(record.id)) continue; // repeated in the summary section
        const schema = schemas.get(record.schemaId);
        channels.set(record.id, record.topic);
        checker.channel(record.topic, record.messageEncoding, schema ? schema.name : "",
          schema ? schema.encoding : "", schema ? new TextDecoder().decode(schema.data) : "");
      } else if (record.type === "Message") {
        const topic = channels.get(record.channelId);
        checker.message(topic, record.data);
        if (topic === "/tf") {
          for (const t of JSON.parse(new TextDecoder().decode(record.data)).transforms ?? []) {
            frames.add(t.child_frame_id);
            frames.add(t.parent_frame_id);
          }
        }
      }
      else if (record.type === "Footer") footer = true;
    }
    const layout = layoutPath ? checkLayout(layoutPath, checker, frames) : undefined;
    files.push(checker.report({ path, footer, complete: reader.done(), read_error: error, frames: [...frames].sort(),
      layout }));
  }
  return { files };
}

async function checkLive(url, subprotocol, seconds) {
  const WebSocket = require("ws");
  const { FoxgloveClient } = require("@foxglove/ws-protocol");
  const checker = new Checker();
  const ws = new WebSocket(url, [subprotocol]);
  const client = new FoxgloveClient({ ws });
  const bySubscription = new Map();
  const errors = [];
  let advertised = 0;
  let serverInfo = null;
  await new Promise((resolve) => {
    const done = () => { clearTimeout(timer); resolve(); };
    const timer = setTimeout(done, seconds * 1000);
    const complete = () => advertised > 0 &&
      Object.values(checker.topics).every((e) => e.messages > 0);
    client.on("serverInfo", (info) => { serverInfo = info; });
    client.on("error", (err) => { errors.push(String(err && err.message ? err.message : err)); });
    client.on("close", done);
    client.on("advertise", (channels) => {
      for (const ch of channels) {
        advertised += 1;
        checker.channel(ch.topic, ch.encoding, ch.schemaName, ch.schemaEncoding ?? "jsonschema", ch.schema);
        bySubscription.set(client.subscribe(ch.id), ch.topic);
      }
    });
    client.on("message", ({ subscriptionId, data }) => {
      checker.message(bySubscription.get(subscriptionId), data);
      if (complete()) done();
    });
  });
  const protocol = ws.protocol;
  client.close();
  return checker.report({ url, subprotocol: protocol, server: serverInfo && serverInfo.name,
    client_errors: errors });
}

async function main(argv) {
  const [mode, ...rest] = argv;
  const opt = (name, fallback) => {
    const i = rest.indexOf(name);
    return i >= 0 ? rest.splice(i, 2)[1] : fallback;
  };
  if (mode === "files") {
    const layout = opt("--layout", undefined);
    if (rest.length > 0) return checkFiles(rest, layout);
  }
  if (mode === "live" && rest.length > 0) {
    const subprotocol = opt("--subprotocol", "foxglove.websocket.v1");
    const seconds = Number(opt("--seconds", "20"));
    return checkLive(rest[0], subprotocol, seconds);
  }
  throw new Error("usage: node check.js files FILE.mcap... [--layout L] | live ws://HOST:PORT [--subprotocol P] [--seconds S]");
}

main(process.argv.slice(2)).then(
  (report) => { process.stdout.write(JSON.stringify(report, null, 1) + "\n"); },
  (err) => { process.stderr.write(`foxglove-check: ${err.stack || err}\n`); process.exit(2); },
);
