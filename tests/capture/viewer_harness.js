// Runs the viewer page's script under node with a recording stand-in for the DOM and canvas.
// Usage: node viewer_harness.js PAGE.html  -> prints JSON {first, afterDrag, afterWheel, items}
"use strict";
const fs = require("fs");
const page = fs.readFileSync(process.argv[2], "utf8");
const dataMatch = page.match(/<script type="application\/json" id="scene-data">([\s\S]*?)<\/script>/);
const codeMatch = page.match(/<script>\n([\s\S]*?)<\/script>/);
if (!dataMatch || !codeMatch) { console.log(JSON.stringify({ error: "no scripts" })); process.exit(1); }

let log = [];
const ctx = {
  setTransform() {}, beginPath() {}, moveTo(x, y) { log.push(["m", x, y]); },
  lineTo(x, y) { log.push(["l", x, y]); }, closePath() {}, stroke() {},
  fill() { log.push(["fill", this.fillStyle]); },
  fillRect(x, y, w, h) { log.push(["rect", x, y, w, h, this.fillStyle]); },
};
const listeners = {};
const el = (id) => ({
  id, textContent: id === "scene-data" ? dataMatch[1] : "", style: {}, children: [],
  clientWidth: 800, clientHeight: 600, width: 0, height: 0,
  getContext: () => ctx, append(...c) { this.children.push(...c); },
  addEventListener(type, fn) { listeners[type] = fn; },
});
const elements = {};
global.document = {
  getElementById: (id) => (elements[id] = elements[id] || el(id)),
  createElement: (tag) => el(tag), createTextNode: (t) => ({ text: t }),
};
global.window = { devicePixelRatio: 1, addEventListener(type, fn) { listeners["win:" + type] = fn; } };
global.requestAnimationFrame = (fn) => fn();
eval(codeMatch[1]);

const summary = (entries) => ({
  fills: entries.filter((e) => e[0] === "fill").length,
  rects: entries.filter((e) => e[0] === "rect").length,
  finite: entries.every((e) => e.slice(1).every((v) => typeof v !== "number" || Number.isFinite(v))),
  pointRects: entries.filter((e) => e[0] === "rect").slice(1).map((e) => e.slice(1, 5)),
  colors: [...new Set(entries.filter((e) => e[0] === "fill").map((e) => e[1]))].length,
});
const first = summary(log);
log = [];
listeners["mousedown"]({ clientX: 100, clientY: 100, button: 0, shiftKey: false });
listeners["win:mousemove"]({ clientX: 160, clientY: 130 });
listeners["win:mouseup"]({});
const afterDrag = summary(log);
log = [];
listeners["wheel"]({ deltaY: 300, preventDefault() {} });
const afterWheel = summary(log);
log = [];
listeners["dblclick"]({});
const afterReset = summary(log);
console.log(JSON.stringify({ first, afterDrag, afterWheel, afterReset,
  items: elements["items"].children.length }));
