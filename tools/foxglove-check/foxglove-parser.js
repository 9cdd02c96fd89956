// Foxglove's own channel parser (`parseChannel`, `parseJsonSchema` of its `mcap-support` package),
// the code Foxglove Studio runs on every MCAP channel and every WebSocket advertisement before it
// shows a topic. Foxglove never published that package on its own; it ships inside the npm package
// `@foxglove/studio-base` (the last open-source Studio, 1.48.0), in a webpack chunk. This module takes
// the two functions' source out of that chunk, unchanged, and runs them in a sandbox with the one
// library they call on JSON channels (`@protobufjs/base64`). Lichtblick's
// packages/mcap-support/src/parseJsonSchema.ts applies the same rules.
"use strict";

const fs = require("fs");
const path = require("path");
const vm = require("vm");

const MARK = "// CONCATENATED MODULE: ../mcap-support/src/";

function studioBaseAssets() {
  const pkg = require.resolve("@foxglove/studio-base/package.json");
  return path.join(path.dirname(pkg), "assets");
}

/** The text of the webpack chunk that holds mcap-support (the smallest file that does). */
function findChunk() {
  const dir = studioBaseAssets();
  const files = fs.readdirSync(dir).filter((f) => f.endsWith(".js"))
    .map((f) => path.join(dir, f))
    .sort((a, b) => fs.statSync(a).size - fs.statSync(b).size);
  for (const file of files) {
    const text = fs.readFileSync(file, "utf8");
    if (text.includes(`${MARK}parseChannel.ts`) && text.includes(`${MARK}parseJsonSchema.ts`)) {
      return { file, text };
    }
  }
  throw new Error(`no file in ${dir} holds Foxglove's mcap-support/parseChannel.ts; ` +
    "is @foxglove/studio-base 1.48.0 installed (make foxglove-check)?");
}

/** The source of one concatenated module: from its marker to the next module's. */
function moduleSource(text, name, file) {
  const start = text.indexOf(`${MARK}${name}`);
  if (start < 0) throw new Error(`${file} has no module ${name}`);
  const end = text.indexOf(";// CONCATENATED MODULE:", start + MARK.length);
  return text.slice(start, end < 0 ? undefined : end);
}

let cached;

/** `{ parseChannel, parseJsonSchema, source }`: Foxglove Studio's functions and the file they came from. */
function loadFoxgloveParser() {
  if (cached) return cached;
  const { file, text } = findChunk();
  const code = moduleSource(text, "parseJsonSchema.ts", file) + "\n" +
    moduleSource(text, "parseChannel.ts", file) +
    "\n;({ parseChannel, parseJsonSchema });";
  // The chunk's other imports (protobuf, ROS, flatbuffers) serve non-JSON channels only: any use fails.
  const notLoaded = (id) => new Proxy({}, { get: (_t, key) => {
    throw new Error(`foxglove-check loads no webpack module ${id} (asked for ${String(key)})`);
  } });
  const webpackRequire = (id) => notLoaded(id);
  webpackRequire.n = (mod) => () => mod;
  const sandbox = { base64: require("@protobufjs/base64"), __webpack_require__: webpackRequire,
    TextDecoder, Map, Uint8Array, JSON, Error };
  const fns = vm.runInNewContext(code, sandbox, { filename: file });
  if (typeof fns.parseChannel !== "function" || typeof fns.parseJsonSchema !== "function") {
    throw new Error(`${file}: parseChannel/parseJsonSchema not found`);
  }
  cached = { ...fns, source: path.basename(file) };
  return cached;
}

module.exports = { loadFoxgloveParser };
