// The model's components (lab.diagram: [{id, kind, label}]) as a chain of labelled blocks.
// Labels may hold $maths$ ("engine $J_1$"): they are HTML in a foreignObject, rendered like the text.
import { renderInline } from "../markdown.js";

const SVGNS = "http://www.w3.org/2000/svg";
const XHTMLNS = "http://www.w3.org/1999/xhtml";

function el(name, attrs = {}, text) {
  const e = document.createElementNS(SVGNS, name);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, String(v));
  if (text !== undefined) e.textContent = text;
  return e;
}

// A small symbol per component kind (unknown kinds get a plain block).
function symbol(kind, g, x, y) {
  const k = String(kind || "").toLowerCase();
  const s = { stroke: "#1d2530", "stroke-width": 2, fill: "none" };
  if (k.includes("inertia") || k.includes("mass") || k.includes("vehicle")) {
    g.append(el("rect", { x: x - 14, y: y - 18, width: 28, height: 36, rx: 3, fill: "#d0ebff", stroke: "#1f5fa8", "stroke-width": 2 }));
  } else if (k.includes("differential")) {
    g.append(el("circle", { cx: x, cy: y, r: 13, ...s }), el("circle", { cx: x - 13, cy: y, r: 4, fill: "#1d2530" }),
      el("circle", { cx: x + 13, cy: y, r: 4, fill: "#1d2530" }), el("line", { x1: x, y1: y - 13, x2: x, y2: y + 13, ...s }));
  } else if (k.includes("clutch") || k.includes("coupling")) {
    g.append(el("rect", { x: x - 10, y: y - 20, width: 6, height: 40, fill: "#1f5fa8" }), el("rect", { x: x + 4, y: y - 20, width: 6, height: 40, fill: "#2b8a3e" }));
  } else if (k.includes("spring") || k.includes("elastic") || k.includes("shaft") || k.includes("backlash")) {
    let d = `M ${x - 18} ${y}`;
    for (let i = 0; i < 6; i++) d += ` L ${x - 15 + i * 6} ${y + (i % 2 ? 8 : -8)}`;
    d += ` L ${x + 18} ${y}`;
    g.append(el("path", { d, ...s }));
    if (k.includes("backlash")) g.append(el("rect", { x: x - 4, y: y + 12, width: 8, height: 6, fill: "#d9480f" }));
  } else if (k.includes("gear")) {
    g.append(el("circle", { cx: x - 6, cy: y, r: 10, ...s }), el("circle", { cx: x + 10, cy: y, r: 6, ...s }));
  } else if (k.includes("source") || k.includes("torque") || k.includes("engine") || k.includes("driver")) {
    g.append(el("circle", { cx: x, cy: y, r: 14, ...s }), el("path", { d: `M ${x - 6} ${y + 6} A 8 8 0 1 1 ${x + 6} ${y + 6}`, ...s }));
  } else if (k === "body") {
    g.append(el("path", { d: `M ${x - 16} ${y + 8} L ${x - 16} ${y - 2} L ${x - 8} ${y - 12} L ${x + 10} ${y - 12} L ${x + 16} ${y - 2} L ${x + 16} ${y + 8} Z`, fill: "#d0ebff", stroke: "#1f5fa8", "stroke-width": 2 }));
  } else if (k.includes("fixed") || k.includes("ground") || k.includes("road")) {
    g.append(el("line", { x1: x - 16, y1: y + 10, x2: x + 16, y2: y + 10, ...s }));
    for (let i = 0; i < 5; i++) g.append(el("line", { x1: x - 14 + i * 7, y1: y + 10, x2: x - 20 + i * 7, y2: y + 18, ...s, "stroke-width": 1 }));
  } else if (k.includes("tyre") || k.includes("tire") || k.includes("wheel")) {
    g.append(el("circle", { cx: x, cy: y, r: 15, fill: "#343a40" }), el("circle", { cx: x, cy: y, r: 6, fill: "#adb5bd" }));
  } else {
    g.append(el("rect", { x: x - 16, y: y - 14, width: 32, height: 28, rx: 4, ...s }));
  }
}

/** A label without its maths markers, for aria-label and title ("engine $J_1$" -> "engine J_1"). */
function plain(s) { return String(s).replace(/\$/g, ""); }

function shorten(s, n) { return s.length > n ? `${s.slice(0, n - 1)}…` : s; }

function labelBox(c, x, y, w, h) {
  const box = el("foreignObject", { x, y, width: w, height: h });
  const label = document.createElementNS(XHTMLNS, "div");
  label.setAttribute("class", "diagram-label");
  const inner = document.createElementNS(XHTMLNS, "span"); // one flex item: the text wraps inside it
  renderInline(inner, c.label || c.id);
  label.append(inner);
  box.append(label);
  return box;
}

/** Each component's layer: 0 for the sources, else one below its deepest predecessor. */
function layers(components, edges) {
  const depth = Object.fromEntries(components.map((c) => [c.id, 0]));
  for (let pass = 0; pass < components.length; pass++) {
    let moved = false;
    for (const [a, b] of edges) if (depth[b] < depth[a] + 1) { depth[b] = depth[a] + 1; moved = true; }
    if (!moved) break;
  }
  return depth;
}

/**
 * A flow with branches (components that say where their torque goes: {to: "a,b"}), top to bottom:
 * one row per layer, the components of a row side by side, an arrow per connection. Drawn in
 * ~340 units across, so a phone shows it at about its own size and a desktop never blows it up.
 */
export function flowView(components, caption) {
  const ids = new Set(components.map((c) => c.id));
  const edges = components.flatMap((c) => String(c.to || "").split(",").map((t) => t.trim()).filter((t) => ids.has(t)).map((t) => [c.id, t]));
  const depth = layers(components, edges);
  const rows = [];
  for (const c of components) (rows[depth[c.id]] = rows[depth[c.id]] || []).push(c);
  const W = 340;
  const rowH = 78;
  const H = rows.length * rowH + 8;
  const svg = el("svg", { viewBox: `0 0 ${W} ${H}`, class: "diagram flow", role: "img",
    "aria-label": caption || `Model components: ${components.map((c) => plain(c.label || c.id)).join(", ")}` });
  const defs = el("defs");
  const marker = el("marker", { id: "flow-arrow", viewBox: "0 0 10 10", refX: 9, refY: 5, markerWidth: 7, markerHeight: 7, orient: "auto-start-reverse" });
  marker.append(el("path", { d: "M 0 0 L 10 5 L 0 10 z", fill: "#5f6b78" }));
  defs.append(marker);
  svg.append(defs);
  const place = {};
  rows.forEach((row, r) => row.forEach((c, k) => {
    const w = W / row.length;
    place[c.id] = { x: k * w, w, y: 4 + r * rowH };
  }));
  for (const [a, b] of edges) {
    const p = place[a];
    const q = place[b];
    const x1 = p.x + 30;
    const x2 = q.x + 30;
    const y1 = p.y + 50;
    const y2 = q.y + 4;
    const mid = y2 - 10;
    // to the next row: straight down (with an elbow across); further: round the right edge, never
    // through the components between
    const d = depth[b] - depth[a] === 1 ? `M ${x1} ${y1} L ${x1} ${mid} L ${x2} ${mid} L ${x2} ${y2}`
      : `M ${x1} ${y1} L ${x1} ${p.y + 61} L ${W - 3} ${p.y + 61} L ${W - 3} ${mid} L ${x2} ${mid} L ${x2} ${y2}`;
    svg.append(el("path", { d, fill: "none", stroke: "#5f6b78", "stroke-width": 2, "marker-end": "url(#flow-arrow)" }));
  }
  for (const c of components) {
    const { x, w, y } = place[c.id];
    const g = el("g", { class: "component", "data-kind": c.kind || "", "data-id": c.id });
    g.append(el("rect", { x: x + 6, y: y + 4, width: 48, height: 46, rx: 8, fill: "#fff", stroke: "#8a96a3" }));
    symbol(c.kind, g, x + 30, y + 27);
    g.append(labelBox(c, x + 60, y, w - 64, 56));
    g.append(el("title", {}, `${plain(c.label || c.id)} (${c.kind || "component"})`));
    svg.append(g);
  }
  return svg;
}

export function diagramView(components) {
  if (components.some((c) => c.to)) return flowView(components);
  // A vertical chain: symbol on the left, label and kind on the right (fits a side column).
  const rowH = 70;
  const W = 300;
  const H = components.length * rowH + 10;
  const svg = el("svg", { viewBox: `0 0 ${W} ${H}`, class: "diagram", role: "img", "aria-label": "Model components: " + components.map((c) => plain(c.label || c.id)).join(", ") });
  const x = 36;
  for (let i = 0; i + 1 < components.length; i++) {
    svg.append(el("line", { x1: x, y1: 36 + i * rowH, x2: x, y2: 36 + (i + 1) * rowH, stroke: "#868e96", "stroke-width": 3 }));
  }
  components.forEach((c, i) => {
    const y = 36 + i * rowH;
    const g = el("g", { class: "component", "data-kind": c.kind || "" });
    g.append(el("rect", { x: x - 26, y: y - 26, width: 52, height: 52, rx: 8, fill: "#fff", stroke: "#ced4da" }));
    symbol(c.kind, g, x, y);
    g.append(labelBox(c, 72, y - 30, W - 74, 46));
    g.append(el("text", { x: 76, y: y + 28, "font-size": 10.5, fill: "#6b7480" }, shorten(c.kind || "", 40)));
    g.append(el("title", {}, `${plain(c.label || c.id)} (${c.kind || "component"})`));
    svg.append(g);
  });
  return svg;
}
