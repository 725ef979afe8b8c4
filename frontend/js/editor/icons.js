// Component glyphs in the style of the Modelica Standard Library's Rotational icons, drawn in a
// 60 x 40 box: an inertia is a block on a shaft, a spring a zig-zag, a clutch two plates pressed
// together, a fixed flange hatching, a torque source a curved arrow. Ink #1d2530 on white (>= 3:1).

const NS = "http://www.w3.org/2000/svg";
export const INK = "#1d2530";
const GREY = "#8a939e";

/** svg("rect", {x: 1}, child...) -> SVGElement. */
export function svg(tag, attrs = {}, ...children) {
  const el = document.createElementNS(NS, tag);
  for (const [k, v] of Object.entries(attrs)) if (v !== null && v !== undefined && v !== false) el.setAttribute(k, String(v));
  for (const c of children.flat()) if (c) el.append(c);
  return el;
}

const line = (x1, y1, x2, y2, w = 2, color = INK) => svg("line", { x1, y1, x2, y2, stroke: color, "stroke-width": w, "stroke-linecap": "round" });
const path = (d, w = 2, fill = "none", color = INK) => svg("path", { d, stroke: color, "stroke-width": w, fill, "stroke-linejoin": "round", "stroke-linecap": "round" });
const shaft = (x1, x2, y = 20) => svg("rect", { x: x1, y: y - 2.5, width: x2 - x1, height: 5, fill: GREY, stroke: INK, "stroke-width": 1 });

function zigzag(x1, x2, y, amp = 7, n = 6) {
  const step = (x2 - x1) / n;
  let d = `M${x1},${y}`;
  for (let k = 0; k < n; k++) d += ` L${x1 + step * (k + 0.5)},${y + (k % 2 ? amp : -amp)}`;
  return `${d} L${x2},${y}`;
}

function hatch(x1, x2, y) {
  const g = [line(x1, y, x2, y, 2)];
  for (let x = x1 + 2; x <= x2; x += 6) g.push(line(x, y, x - 5, y + 6, 1.3));
  return g;
}

function arrow(cx, cy, r) {
  // a three-quarter circle with the head at its end: a torque acting on the flange
  return [path(`M${cx - r},${cy} A${r},${r} 0 1 1 ${cx},${cy + r}`, 2.2),
    path(`M${cx - 5},${cy + r - 5} L${cx + 1},${cy + r} L${cx - 5},${cy + r + 5}`, 2.2)];
}

const GLYPHS = {
  inertia: () => [shaft(0, 60), svg("rect", { x: 16, y: 4, width: 28, height: 32, rx: 2, fill: "#dfe5ec", stroke: INK, "stroke-width": 2 })],
  fixed: () => [line(30, 4, 30, 20, 2), ...hatch(12, 48, 20)],
  spring: () => [path(zigzag(0, 60, 20, 8, 8))],
  springdamper: () => [line(0, 20, 8, 20), line(52, 20, 60, 20), line(8, 9, 8, 31), line(52, 9, 52, 31),
    path(zigzag(8, 52, 10, 5, 6), 1.8),
    line(8, 30, 26, 30, 1.8), path("M22,24 L34,24 L34,36 L22,36", 1.8), line(28, 30, 52, 30, 1.8), line(28, 26, 28, 34, 2.4)],
  elastobacklash: () => [line(0, 20, 6, 20), line(6, 12, 6, 28), path(zigzag(6, 36, 20, 6, 5), 1.8),
    path("M36,12 L42,12 L42,28 L36,28", 1.8), line(48, 14, 48, 26, 2), line(48, 20, 60, 20)],
  clutch: () => [shaft(0, 22), shaft(38, 60), svg("rect", { x: 22, y: 4, width: 6, height: 32, fill: "#dfe5ec", stroke: INK, "stroke-width": 2 }),
    svg("rect", { x: 32, y: 4, width: 6, height: 32, fill: "#dfe5ec", stroke: INK, "stroke-width": 2 }),
    path("M30,0 L30,3", 1.6), path("M27,0 L30,3 L33,0", 1.6)],
  brake: () => [shaft(0, 60), svg("rect", { x: 24, y: 2, width: 12, height: 10, fill: "#dfe5ec", stroke: INK, "stroke-width": 2 }),
    svg("rect", { x: 24, y: 28, width: 12, height: 10, fill: "#dfe5ec", stroke: INK, "stroke-width": 2 })],
  gear: () => [shaft(0, 14, 26), shaft(46, 60, 14),
    svg("circle", { cx: 22, cy: 26, r: 10, fill: "#dfe5ec", stroke: INK, "stroke-width": 2 }),
    svg("circle", { cx: 40, cy: 14, r: 7, fill: "#dfe5ec", stroke: INK, "stroke-width": 2 })],
  torque: () => [...arrow(24, 18, 12), line(38, 20, 60, 20, 2)],
  quadratictorque: () => [...arrow(22, 18, 12), path("M38,34 Q46,34 54,12", 1.8), line(38, 20, 60, 20, 1.4)],
  speedsensor: () => [svg("circle", { cx: 30, cy: 20, r: 15, fill: "#fff", stroke: INK, "stroke-width": 2 }),
    line(30, 20, 39, 11, 2), svg("text", { x: 30, y: 33, "text-anchor": "middle", "font-size": 9, fill: INK }, document.createTextNode("w")), line(0, 20, 15, 20)],
  torquesensor: () => [line(0, 20, 15, 20), line(45, 20, 60, 20), svg("circle", { cx: 30, cy: 20, r: 15, fill: "#fff", stroke: INK, "stroke-width": 2 }),
    line(30, 20, 21, 11, 2), svg("text", { x: 30, y: 33, "text-anchor": "middle", "font-size": 9, fill: INK }, document.createTextNode("τ"))],
  differential: () => [shaft(0, 60), shaft(28, 32, 30), svg("circle", { cx: 30, cy: 18, r: 11, fill: "#dfe5ec", stroke: INK, "stroke-width": 2 }),
    line(30, 29, 30, 40, 4, GREY)],
};

// the palette's icon name or the component type -> glyph (any spelling: "SpringDamper", "spring_damper")
const ALIASES = { idealgear: "gear", constanttorque: "torque", quadraticspeeddependenttorque: "quadratictorque", backlash: "elastobacklash", drag: "quadratictorque" };

export function glyphKey(iconOrType) {
  const k = String(iconOrType || "").toLowerCase().replace(/[^a-z]/g, "");
  return GLYPHS[k] ? k : ALIASES[k] || null;
}

/** The glyph of a palette entry as an SVG <g> in a 60 x 40 box (a labelled box when unknown). */
export function glyph(spec) {
  const key = glyphKey(spec.type) || glyphKey(spec.icon); // the type first: "sensor" or "spring" name several
  if (key) return svg("g", { class: "glyph", "aria-hidden": "true" }, GLYPHS[key]());
  const initials = String(spec.type || "?").replace(/[a-z]/g, "").slice(0, 3) || "?";
  return svg("g", { class: "glyph", "aria-hidden": "true" }, svg("rect", { x: 6, y: 4, width: 48, height: 32, rx: 4, fill: "#fff", stroke: INK, "stroke-width": 2 }),
    svg("text", { x: 30, y: 25, "text-anchor": "middle", "font-size": 12, fill: INK }, document.createTextNode(initials)));
}

/** A small stand-alone <svg> of the glyph (the palette's buttons). */
export function glyphIcon(spec, width = 48) {
  return svg("svg", { viewBox: "-2 -2 64 44", width, height: Math.round(width * 44 / 64), class: "palette-glyph", "aria-hidden": "true", focusable: "false" }, glyph(spec));
}
