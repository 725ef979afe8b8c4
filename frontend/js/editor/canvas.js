// The diagram: components as SVG glyphs with their flanges, connections as orthogonal lines.
// Mouse/touch: drag a component to move it, drag from a flange to another flange to connect (or tap
// one flange, then the other). Keyboard: Tab reaches every component, flange and connection; on a
// component Enter opens its parameters, the arrow keys move it, Delete removes it; on a flange Enter
// starts a connection and Enter on a second flange makes it (Escape cancels); Delete on a connection
// removes it. The diagram never holds state of its own beyond the selection: it redraws from the model.
import { svg, glyph, INK } from "./icons.js";

export const BOX = { w: 100, h: 66 };   // a component's frame; its layout (x, y) is the frame's top-left corner
const GLYPH_AT = { x: 20, y: 4 };         // the 60 x 40 glyph inside the frame
const STEP = 10;                          // arrow keys move by this (Shift: 1)
const SNAP = 16;                          // a connection dropped this close to a flange lands on it
const MIN_VIEW = { w: 600, h: 300 };

/** Where a flange sits on its component's frame (relative to the frame's corner). */
export function flangeOffset(type, flange, index = 0) {
  const mid = GLYPH_AT.y + 20;
  if (flange === "flange_a" || flange === "left") return { x: 6, y: mid, side: "left" };
  if (flange === "flange_b" || flange === "right") return { x: BOX.w - 6, y: mid, side: "right" };
  if (flange === "support" || flange === "carrier") return { x: BOX.w / 2, y: BOX.h, side: "bottom" }; // on the frame, under the name
  if (flange === "flange") {
    if (/^Fixed$/.test(type)) return { x: BOX.w / 2, y: 2, side: "top" };
    if (/Sensor$/.test(type)) return { x: 6, y: mid, side: "left" };
    return { x: BOX.w - 6, y: mid, side: "right" };
  }
  return { x: 20 + 20 * index, y: BOX.h, side: "bottom" }; // any further flange (flange_c of a differential...)
}

/** A position for a new component that overlaps none: the first free cell of a grid, row by row. */
export function freeSpot(doc) {
  const taken = (x, y) => doc.components.some((c) => Math.abs(c.layout.x - x) < BOX.w + 10 && Math.abs(c.layout.y - y) < BOX.h + 10);
  for (let row = 0; row < 50; row++) {
    for (let col = 0; col < 6; col++) {
      const x = 30 + col * (BOX.w + 40);
      const y = 40 + row * (BOX.h + 50);
      if (!taken(x, y)) return { x, y };
    }
  }
  return { x: 30, y: 40 };
}

function connectionPath(p, q) {
  // out of the flange's side, across, into the other: the orthogonal lines of a Modelica diagram
  const out = (pt, d) => ({ left: [pt.x - d, pt.y], right: [pt.x + d, pt.y], top: [pt.x, pt.y - d], bottom: [pt.x, pt.y + d] })[pt.side];
  const [ax, ay] = out(p, 12);
  const [bx, by] = out(q, 12);
  const mx = (ax + bx) / 2;
  return `M${p.x},${p.y} L${ax},${ay} L${mx},${ay} L${mx},${by} L${bx},${by} L${q.x},${q.y}`;
}

/**
 * createCanvas(host, {model, palette, readonly, onSelect(name|null), onOpen(name), announce(text)})
 * -> {el, render(), select(name), focusComponent(name), clientToModel(x, y), setErrors(errors), selected}
 */
export function createCanvas(host, opts) {
  const { model, readonly = false } = opts;
  const specs = opts.palette;
  const announce = opts.announce || (() => {});
  const root = svg("svg", { class: "model-canvas", role: "group", "aria-roledescription": "model diagram", "aria-label": "Model diagram", "data-testid": "model-canvas" });
  const grid = svg("rect", { class: "canvas-bg", x: 0, y: 0, width: "100%", height: "100%", fill: "url(#editor-grid)" });
  const defs = svg("defs", {}, svg("pattern", { id: "editor-grid", width: 20, height: 20, patternUnits: "userSpaceOnUse" },
    svg("path", { d: "M20,0 L0,0 0,20", fill: "none", stroke: "#e3e8ee", "stroke-width": 1 })));
  const wires = svg("g", { class: "wires" });
  const parts = svg("g", { class: "parts" });
  const rubber = svg("path", { class: "rubber", d: "", fill: "none", stroke: INK, "stroke-width": 2, "stroke-dasharray": "5 4" });
  root.append(defs, grid, wires, parts, rubber);
  host.append(root);

  let selected = null;          // component name shown in the parameter form
  let pending = null;           // flange ref "name.flange_b" waiting for its partner (keyboard or tap)
  let drag = null;              // {kind: "move"|"wire", ...}
  let preview = null;           // {name, x, y} while a component is dragged
  let errors = { components: new Map(), connections: new Map() };
  let view = { w: MIN_VIEW.w, h: MIN_VIEW.h };

  const specOf = (type) => specs.get(type) || { type, flanges: ["flange_a", "flange_b"], parameters: [], outputs: [] };
  const posOf = (c) => (preview && preview.name === c.name ? preview : c.layout);

  function flangePoint(ref) {
    const [name, flange] = ref.split(".");
    const c = model.component(name);
    if (!c) return null;
    const list = specOf(c.type).flanges || [];
    const off = flangeOffset(c.type, flange, Math.max(0, list.indexOf(flange)));
    const p = posOf(c);
    return { x: p.x + off.x, y: p.y + off.y, side: off.side };
  }

  function toModel(clientX, clientY) {
    const m = root.getScreenCTM();
    if (!m) return { x: clientX, y: clientY };
    const pt = new DOMPoint(clientX, clientY).matrixTransform(m.inverse());
    return { x: pt.x, y: pt.y };
  }

  function fitView() {
    // the drawing scales to the box's width; it grows (never shrinks while dragging) to hold every part
    if (drag) return;
    // a phone's narrow box: a smaller least drawing, so the parts are not drawn tiny
    const narrow = (host.clientWidth || 800) < 500;
    let w = narrow ? MIN_VIEW.w * 0.7 : MIN_VIEW.w;
    let hgt = narrow ? MIN_VIEW.h * 0.6 : MIN_VIEW.h;
    for (const c of model.doc.components) { w = Math.max(w, c.layout.x + BOX.w + 40); hgt = Math.max(hgt, c.layout.y + BOX.h + 40); }
    view = { w, h: hgt };
    root.setAttribute("viewBox", `0 0 ${w} ${hgt}`);
  }

  function label(c) {
    const spec = specOf(c.type);
    const err = errors.components.get(c.name);
    return `${spec.title || c.type} ${c.name}${err ? `. Error: ${err.join("; ")}` : ""}`;
  }

  function render() {
    const focusKey = root.contains(document.activeElement) ? document.activeElement.dataset.key : null;
    fitView();
    wires.replaceChildren();
    parts.replaceChildren();
    const doc = model.doc;
    doc.connections.forEach(([a, b], i) => {
      const p = flangePoint(a);
      const q = flangePoint(b);
      if (!p || !q) return;
      const d = connectionPath(p, q);
      const err = errors.connections.get(i);
      const g = svg("g", { class: `wire${err ? " has-error" : ""}`, tabindex: 0, role: "button", "aria-roledescription": "connection",
        "aria-label": `Connection ${a} to ${b}${err ? `. Error: ${err.join("; ")}` : ""}${readonly ? "" : ". Delete removes it"}`,
        "data-key": `wire:${a}:${b}`, "data-testid": `wire-${a}-${b}`, "data-index": i },
      svg("path", { class: "wire-hit", d, fill: "none", stroke: "transparent", "stroke-width": 12 }),
      svg("path", { class: "wire-line", d, fill: "none", stroke: err ? "#c92a2a" : INK, "stroke-width": 2 }),
      err ? svg("title", {}, document.createTextNode(err.join("; "))) : null);
      g.addEventListener("keydown", (ev) => {
        if (!readonly && (ev.key === "Delete" || ev.key === "Backspace")) {
          ev.preventDefault();
          model.disconnect(i);
          announce(`Connection ${a} to ${b} removed.`);
        }
      });
      wires.append(g);
    });
    for (const c of doc.components) {
      const spec = specOf(c.type);
      const p = posOf(c);
      const err = errors.components.get(c.name);
      const g = svg("g", { class: `comp${selected === c.name ? " selected" : ""}${err ? " has-error" : ""}`, transform: `translate(${p.x},${p.y})`,
        tabindex: 0, role: "button", "aria-roledescription": "component", "aria-label": label(c), "aria-pressed": String(selected === c.name),
        "data-key": `comp:${c.name}`, "data-name": c.name, "data-type": c.type, "data-testid": `comp-${c.name}` },
      svg("rect", { class: "halo", x: -4, y: -4, width: BOX.w + 8, height: BOX.h + 8, rx: 9, fill: "none" }),
      svg("rect", { class: "frame", x: 0, y: 0, width: BOX.w, height: BOX.h, rx: 6 }),
      // a short shaft from each side flange to the glyph, as the flanges of an MSL icon sit on its border
      (spec.flanges || []).map((f, k) => flangeOffset(c.type, f, k)).filter((o) => o.side === "left" || o.side === "right")
        .map((o) => svg("line", { x1: o.x, y1: o.y, x2: o.side === "left" ? GLYPH_AT.x : GLYPH_AT.x + 60, y2: o.y, stroke: INK, "stroke-width": 2 })),
      svg("g", { transform: `translate(${GLYPH_AT.x},${GLYPH_AT.y})` }, glyph(spec)),
      svg("text", { class: "comp-name", x: BOX.w / 2, y: BOX.h - 6, "text-anchor": "middle" }, document.createTextNode(c.name)),
      err ? svg("g", { class: "err-mark" }, svg("circle", { cx: BOX.w - 4, cy: 4, r: 8, fill: "#c92a2a" }),
        svg("text", { x: BOX.w - 4, y: 8.5, "text-anchor": "middle", fill: "#fff", "font-size": 12, "font-weight": 700 }, document.createTextNode("!")),
        svg("title", {}, document.createTextNode(err.join("; ")))) : null);
      g.addEventListener("keydown", (ev) => componentKey(ev, c.name));
      g.addEventListener("pointerdown", (ev) => startMove(ev, c.name));
      g.addEventListener("focus", () => { if (selected !== c.name) select(c.name); });
      parts.append(g);
      (spec.flanges || []).forEach((f, k) => {
        const off = flangeOffset(c.type, f, k);
        const ref = `${c.name}.${f}`;
        const connected = doc.connections.some(([a, b]) => a === ref || b === ref);
        const fg = svg("g", { class: `flange${pending === ref ? " pending" : ""}${connected ? " connected" : ""}`, transform: `translate(${p.x + off.x},${p.y + off.y})`,
          tabindex: 0, role: "button", "aria-roledescription": "flange", "aria-pressed": String(pending === ref),
          "aria-label": `Flange ${ref}${connected ? ", connected" : ""}${readonly ? "" : pending && pending !== ref ? `. Enter connects it to ${pending}` : ". Enter starts a connection"}`,
          "data-key": `flange:${ref}`, "data-flange": ref, "data-testid": `flange-${ref}` },
        svg("circle", { class: "flange-hit", r: 11, fill: "transparent" }),
        svg("rect", { class: "flange-mark", x: -5, y: -5, width: 10, height: 10, fill: f === "flange_a" || f === "flange" ? "#5c6670" : "#fff", stroke: INK, "stroke-width": 1.5 }));
        fg.addEventListener("keydown", (ev) => flangeKey(ev, ref));
        fg.addEventListener("pointerdown", (ev) => startWire(ev, ref));
        parts.append(fg);
      });
    }
    root.setAttribute("aria-label", `Model diagram: ${doc.components.length} component(s), ${doc.connections.length} connection(s)`);
    if (focusKey) {
      const again = [...root.querySelectorAll("[data-key]")].find((el) => el.dataset.key === focusKey);
      if (again) again.focus({ preventScroll: true });
    }
  }

  function select(name, { quiet = false } = {}) {
    selected = name;
    for (const el of parts.querySelectorAll(".comp")) {
      const on = el.dataset.name === name;
      el.classList.toggle("selected", on);
      el.setAttribute("aria-pressed", String(on));
    }
    if (!quiet && opts.onSelect) opts.onSelect(name);
  }

  function componentKey(ev, name) {
    const c = model.component(name);
    if (!c) return;
    if (ev.key === "Enter" || ev.key === " ") { ev.preventDefault(); select(name); if (opts.onOpen) opts.onOpen(name); return; }
    if (ev.key === "Escape" && pending) { ev.preventDefault(); cancelPending(); return; }
    if (readonly) return;
    const d = ev.shiftKey ? 1 : STEP;
    const moves = { ArrowLeft: [-d, 0], ArrowRight: [d, 0], ArrowUp: [0, -d], ArrowDown: [0, d] };
    if (moves[ev.key]) {
      ev.preventDefault();
      const [dx, dy] = moves[ev.key];
      model.move(name, Math.max(0, c.layout.x + dx), Math.max(0, c.layout.y + dy));
      return;
    }
    if (ev.key === "Delete" || ev.key === "Backspace") {
      ev.preventDefault();
      const next = neighbour(name);
      if (selected === name) select(null);
      model.remove(name);
      announce(`${name} removed.`);
      if (next) focusComponent(next); else root.focus();
    }
  }

  function neighbour(name) {
    const names = model.doc.components.map((c) => c.name);
    const i = names.indexOf(name);
    return names[i + 1] || names[i - 1] || null;
  }

  function cancelPending() {
    if (!pending) return;
    announce(`Connection from ${pending} cancelled.`);
    pending = null;
    render();
  }

  /** Tap or Enter on a flange: the first one waits, the second one connects. */
  function pickFlange(ref) {
    if (readonly) return;
    if (!pending) { pending = ref; announce(`Connecting from ${ref}: choose the other flange (Enter or tap); Escape cancels.`); render(); return; }
    if (pending === ref) { cancelPending(); return; }
    const from = pending;
    pending = null;
    if (from.split(".")[0] === ref.split(".")[0]) { announce("A component's flanges cannot be connected to each other."); render(); return; }
    if (model.connect(from, ref)) announce(`Connected ${from} to ${ref}.`);
    else { announce(`${from} and ${ref} are already connected.`); render(); }
  }

  function flangeKey(ev, ref) {
    if (ev.key === "Enter" || ev.key === " ") { ev.preventDefault(); pickFlange(ref); }
    else if (ev.key === "Escape" && pending) { ev.preventDefault(); cancelPending(); }
  }

  function startMove(ev, name) {
    if (ev.button !== 0) return;
    const c = model.component(name);
    select(name);
    if (readonly || !c) return;
    ev.preventDefault();
    const start = toModel(ev.clientX, ev.clientY);
    drag = { kind: "move", name, start, origin: { ...c.layout }, moved: false, id: ev.pointerId };
    root.setPointerCapture(ev.pointerId);
    ev.currentTarget.focus({ preventScroll: true });
  }

  function startWire(ev, ref) {
    if (ev.button !== 0 || readonly) return;
    ev.preventDefault();
    ev.stopPropagation();
    drag = { kind: "wire", ref, start: flangePoint(ref), moved: false, id: ev.pointerId, startClient: [ev.clientX, ev.clientY] };
    root.setPointerCapture(ev.pointerId);
  }

  function nearestFlange(pt, except) {
    let best = null;
    for (const el of parts.querySelectorAll("[data-flange]")) {
      const ref = el.dataset.flange;
      if (ref === except) continue;
      const p = flangePoint(ref);
      const dist = Math.hypot(p.x - pt.x, p.y - pt.y);
      if (dist <= SNAP && (!best || dist < best.dist)) best = { ref, dist };
    }
    return best && best.ref;
  }

  root.addEventListener("pointermove", (ev) => {
    if (!drag || ev.pointerId !== drag.id) return;
    const pt = toModel(ev.clientX, ev.clientY);
    if (drag.kind === "move") {
      const dx = pt.x - drag.start.x;
      const dy = pt.y - drag.start.y;
      if (!drag.moved && Math.hypot(dx, dy) < 3) return;
      drag.moved = true;
      preview = { name: drag.name, x: Math.max(0, drag.origin.x + dx), y: Math.max(0, drag.origin.y + dy) };
      render();
    } else {
      if (!drag.moved && Math.hypot(ev.clientX - drag.startClient[0], ev.clientY - drag.startClient[1]) < 4) return;
      drag.moved = true;
      const p = drag.start;
      rubber.setAttribute("d", `M${p.x},${p.y} L${pt.x},${pt.y}`);
    }
  });

  function endDrag(ev, cancelled) {
    if (!drag || ev.pointerId !== drag.id) return;
    const d = drag;
    drag = null;
    rubber.setAttribute("d", "");
    if (d.kind === "move") {
      const p = preview;
      preview = null;
      if (!cancelled && d.moved && p) model.move(d.name, p.x, p.y); else render();
      return;
    }
    if (cancelled) return;
    if (!d.moved) { pickFlange(d.ref); return; } // a tap: as Enter
    const target = nearestFlange(toModel(ev.clientX, ev.clientY), d.ref);
    if (!target) { announce("Drop the connection on another flange."); return; }
    pending = d.ref;
    pickFlange(target);
  }
  root.addEventListener("pointerup", (ev) => endDrag(ev, false));
  root.addEventListener("pointercancel", (ev) => endDrag(ev, true));
  root.addEventListener("pointerdown", (ev) => {
    if (ev.target === root || ev.target === grid) { select(null); if (pending) cancelPending(); }
  });

  function focusComponent(name) {
    const el = parts.querySelector(`.comp[data-name="${CSS.escape(name)}"]`);
    if (el) el.focus({ preventScroll: false });
  }

  /** errors: [{target: {component: i} | {connection: i}, message}] */
  let errorsKey = "[]";
  function setErrors(list) {
    const key = JSON.stringify(list.map((e) => [e.target, e.message]));
    if (key === errorsKey) return; // the same problems again (a check after each edit): nothing to redraw
    errorsKey = key;
    errors = { components: new Map(), connections: new Map() };
    const comps = model.doc.components;
    for (const e of list) {
      if (e.target.component !== undefined && comps[e.target.component]) {
        const n = comps[e.target.component].name;
        errors.components.set(n, [...(errors.components.get(n) || []), e.message]);
      } else if (e.target.connection !== undefined) {
        errors.connections.set(e.target.connection, [...(errors.connections.get(e.target.connection) || []), e.message]);
      }
    }
    render();
  }

  // the box's width decides the least drawing size (fitView): redraw when it crosses the phone width
  let wasNarrow = null;
  const ro = new ResizeObserver(() => {
    const narrow = host.clientWidth < 500;
    if (narrow !== wasNarrow) { wasNarrow = narrow; render(); }
  });
  ro.observe(host);
  render();
  return {
    el: root, render, select, focusComponent, setErrors, destroy: () => ro.disconnect(),
    clientToModel: toModel,
    get selected() { return selected; },
    get pending() { return pending; },
    componentErrors: (name) => errors.components.get(name) || [],
  };
}
