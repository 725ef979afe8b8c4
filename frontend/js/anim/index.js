// Animation registry keyed by a lab's animation.kind. A lab declares the kind, the dataset and
// which of its series play each role; adding a lab needs at most one new file here.
import { h, append } from "../dom.js";
import { fmt, humanize, unitText } from "../format.js";
import { driveline } from "./driveline.js";
import { vehicleTopview } from "./topview.js";
import { vehicleRoll } from "./roll.js";
import { carRoute } from "./carroute.js";

const registry = new Map();

/** register("kind", factory): factory(canvasHost, ctx) -> {draw(i, t), destroy?()}. */
export function register(kind, factory) { registry.set(kind, factory); }
export function hasAnimation(kind) { return registry.has(kind); }

register("driveline", driveline);
register("vehicle-topview", vehicleTopview);
register("vehicle-roll", vehicleRoll);
register("car-route", carRoute);

/**
 * Resolve an animation spec against one run's data:
 * {dataset, times, roles: {role: {values, unit, name}}, options}.
 */
export function resolve(spec, data) {
  const ds = (data.datasets || []).find((d) => d.name === spec.dataset);
  if (!ds) return null;
  const roles = {};
  for (const [role, name] of Object.entries(spec.signals || {})) {
    const s = name === ds.x.name ? ds.x : (ds.series || []).find((x) => x.name === name);
    if (s) roles[role] = { name: s.name, unit: s.unit, label: s.label, values: s.values.map((v) => (v === null ? NaN : v)) };
  }
  // every dataset of the run too: an animation may draw a second one (a route, a patch)
  return { dataset: ds, times: ds.x.values, roles, options: spec.options || {}, datasets: data.datasets || [] };
}

/** Fallback for a kind this frontend does not know: live values of every declared signal. */
function generic(host, ctx) {
  const rows = Object.entries(ctx.roles).map(([role, s]) => {
    const out = h("td.num");
    return { out, s, row: h("tr", h("th", { scope: "row" }, humanize(role)), out, h("td.unit", unitText(s.unit))) };
  });
  append(host, h("p.hint", `No drawing for animation kind "${ctx.kind}"; live values instead.`),
    h("table.metrics", h("tbody", rows.map((r) => r.row))));
  return { draw(i) { for (const r of rows) r.out.textContent = fmt(r.s.values[i]); } };
}

export function createAnimation(kind, host, ctx) {
  const factory = registry.get(kind) || generic;
  return factory(host, { ...ctx, kind });
}

/** A canvas that follows its box size and device pixel ratio; draw(ctx2d, w, h) on demand. */
export function autoCanvas(host, label) {
  const canvas = h("canvas.anim-canvas", { role: "img", "aria-label": label });
  append(host, canvas);
  let w = 0;
  let hgt = 0;
  let redraw = () => {};
  const fit = () => {
    const rect = canvas.getBoundingClientRect();
    const dpr = window.devicePixelRatio || 1;
    w = Math.max(200, rect.width);
    hgt = Math.max(150, rect.height);
    canvas.width = Math.round(w * dpr);
    canvas.height = Math.round(hgt * dpr);
    canvas.getContext("2d").setTransform(dpr, 0, 0, dpr, 0, 0);
    redraw();
  };
  const ro = new ResizeObserver(fit);
  ro.observe(canvas);
  return {
    canvas,
    get ctx() { return canvas.getContext("2d"); },
    get width() { return w || canvas.clientWidth || 600; },
    get height() { return hgt || canvas.clientHeight || 300; },
    onResize(fn) { redraw = fn; },
    destroy() { ro.disconnect(); },
  };
}

/** The first role present among names (labs may name roles slightly differently). */
export function pick(roles, ...names) {
  for (const n of names) if (roles[n]) return roles[n];
  return null;
}

/** Cumulative trapezoidal integral (angles from speeds when a lab declares only speeds). */
export function integrate(times, values) {
  const out = new Float64Array(values.length);
  for (let i = 1; i < values.length; i++) {
    const a = Number.isFinite(values[i - 1]) ? values[i - 1] : 0;
    const b = Number.isFinite(values[i]) ? values[i] : 0;
    out[i] = out[i - 1] + 0.5 * (a + b) * (times[i] - times[i - 1]);
  }
  return out;
}

export function maxAbs(values) {
  let m = 0;
  for (const v of values) if (Number.isFinite(v) && Math.abs(v) > m) m = Math.abs(v);
  return m;
}
