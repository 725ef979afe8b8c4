// A model's run: plots of any recorded variable (picked by the student, one figure per unit) and, when the
// model is a driveline of two or three bodies, the lab's driveline animation driven by the model's results.
import { h, append, clear, uniqueId } from "../dom.js";
import { fmt, unitLabel, unitText } from "../format.js";
import { drawPlot, setCursor, purge } from "../plots.js";
import { createPlayer } from "../anim/player.js";
import { createAnimation } from "../anim/index.js";

const DEFAULT_PICK = 4; // variables plotted at first: the speeds if there are any, else the first few

/** Every recorded series of a run's data: [{dataset, name, unit, label}] (time, the x, left out). */
export function recordedSeries(data) {
  const out = [];
  for (const ds of data.datasets || []) for (const s of ds.series || []) out.push({ dataset: ds.name, name: s.name, unit: s.unit, label: s.label });
  return out;
}

/** The figures for the picked series: one per (dataset, unit), so every axis has one unit. */
export function figuresFor(picked) {
  const groups = new Map();
  for (const s of picked) {
    const key = `${s.dataset}|${unitText(s.unit) || "–"}`;
    if (!groups.has(key)) groups.set(key, { id: `model-${groups.size}`, dataset: s.dataset, unit: s.unit, y: [], y2: [] });
    groups.get(key).y.push(s.name);
  }
  return [...groups.values()].map((g) => ({ ...g, title: g.y.length === 1 ? g.y[0] : `${g.y.join(", ")}` }));
}

function findSeries(data, name) {
  for (const ds of data.datasets || []) {
    const s = (ds.series || []).find((x) => x.name === name);
    if (s) return { ds, s };
  }
  return null;
}

/**
 * The animation's roles from the model (two or three bodies with mass): the engine and the vehicle
 * (see below), the first Clutch gives the clutch torque, the first ElastoBacklash or SpringDamper the
 * shaft torque and twist. null when the model is not such a driveline.
 */
export function drivelineRoles(doc, data) {
  // bodies with mass (J = 0 is a massless flange, e.g. a gear's input): two or three of them
  const bodies = doc.components.filter((c) => c.type === "Inertia" && c.parameters.J !== 0);
  if (bodies.length < 2 || bodies.length > 3) return null;
  const first = (type) => doc.components.find((c) => c.type === type);
  const clutch = first("Clutch");
  // the engine is the body on the clutch's input side; the vehicle the body farthest from it
  const near = new Map(doc.components.map((c) => [c.name, new Set()]));
  for (const [a, b] of doc.connections) {
    const [p, q] = [a.split(".")[0], b.split(".")[0]];
    if (near.has(p) && near.has(q)) { near.get(p).add(q); near.get(q).add(p); }
  }
  const inRef = clutch && `${clutch.name}.flange_a`;
  const conn = inRef && doc.connections.find(([a, b]) => a === inRef || b === inRef);
  const inputName = conn ? (conn[0] === inRef ? conn[1] : conn[0]).split(".")[0] : null;
  const engine = bodies.find((c) => c.name === inputName) || bodies[0];
  const dist = new Map([[engine.name, 0]]);
  for (const queue = [engine.name]; queue.length;) {
    const n = queue.shift();
    for (const m of near.get(n) || []) if (!dist.has(m)) { dist.set(m, dist.get(n) + 1); queue.push(m); }
  }
  const others = bodies.filter((c) => c !== engine);
  const vehicle = others.reduce((best, c) => ((dist.get(c.name) ?? -1) > (dist.get(best.name) ?? -1) ? c : best), others[0]);
  const ends = [engine, vehicle];
  const shaft = first("ElastoBacklash") || first("SpringDamper");
  const backlash = first("ElastoBacklash");
  const wanted = {
    omega_engine: `${ends[0].name}.w`, omega_vehicle: `${ends[1].name}.w`,
    angle_engine: `${ends[0].name}.phi`, angle_vehicle: `${ends[1].name}.phi`,
    clutch_torque: clutch && `${clutch.name}.tau`, shaft_torque: shaft && `${shaft.name}.tau`, shaft_twist: shaft && `${shaft.name}.phi_rel`,
  };
  const roles = {};
  let times = null;
  for (const [role, name] of Object.entries(wanted)) {
    const f = name && findSeries(data, name);
    if (!f) continue;
    times = times || f.ds.x.values;
    if (f.ds.x.values.length !== times.length) continue; // another time grid: not drawn together
    roles[role] = { name, unit: f.s.unit, values: f.s.values.map((v) => (v === null ? NaN : v)) };
  }
  if (!roles.omega_engine || !roles.omega_vehicle) return null;
  const options = {};
  if (backlash && typeof backlash.parameters.b === "number") options.backlash = backlash.parameters.b;
  if (shaft && typeof shaft.parameters.c === "number") options.shaft_stiffness = shaft.parameters.c;
  return { times, roles, options, datasets: data.datasets || [] };
}

/** showRun(host, {run, data, doc}) -> {destroy()}: the variable picker, the plots, the animation. */
export function showRun(host, { run, data, doc }) {
  clear(host);
  const series = recordedSeries(data);
  const plotsHost = h("div.plots");
  const animCard = h("section.card.anim-card", { dataset: { testid: "animation" } });
  const picked = new Set();
  const speeds = series.filter((s) => /rad\/s$/.test(String(s.unit)) || /\.w$/.test(s.name));
  for (const s of (speeds.length ? speeds : series).slice(0, DEFAULT_PICK)) picked.add(`${s.dataset}|${s.name}`);
  let divs = [];
  let anim = null;
  let player = null;
  let cursorT = null;
  const picker = h("fieldset.variable-picker", { dataset: { testid: "variable-picker" } }, h("legend", "Plot"),
    series.length ? series.map((s) => {
      const id = uniqueId("var");
      const key = `${s.dataset}|${s.name}`;
      const cb = h("input", { id, type: "checkbox", checked: picked.has(key), dataset: { series: s.name } });
      cb.addEventListener("change", () => { if (cb.checked) picked.add(key); else picked.delete(key); draw(); });
      return h("div.check", cb, h("label", { for: id }, s.name, h("span.muted", ` [${unitLabel(s.unit)}]`)));
    }) : h("p.empty", "This run recorded no variables: tick some under Record in a component's form."));
  const metrics = Object.entries(run.metrics || {});
  append(host, h("p.hint", `Run #${run.id}${run.cached ? " (from cache)" : ""}.`), picker, plotsHost,
    metrics.length ? h("section.card", h("h2", "Metrics"), h("table.metrics", { dataset: { testid: "metrics" } }, h("tbody", metrics.map(([k, m]) =>
      h("tr", h("th", { scope: "row" }, m.label || k), h("td.num", fmt(m.value)), h("td.unit", unitLabel(m.unit))))))) : null,
    animCard);

  async function draw() {
    divs.forEach(purge);
    divs = [];
    clear(plotsHost);
    const chosen = series.filter((s) => picked.has(`${s.dataset}|${s.name}`));
    const figs = figuresFor(chosen);
    for (const f of figs) {
      const div = h("div.plot", { dataset: { testid: `plot-${f.id}`, dataset: f.dataset } });
      append(plotsHost, h("figure.card.plot-card", div));
      divs.push(div);
    }
    await Promise.all(figs.map((f, k) => drawPlot(divs[k], f, [{ label: `#${run.id}`, run, data }])));
    if (cursorT !== null) divs.forEach((d) => setCursor(d, cursorT));
  }

  function animate() {
    const ctx = drivelineRoles(doc, data);
    if (!ctx) { animCard.hidden = true; return; }
    const stage = h("div.anim-stage");
    append(animCard, h("h2", "Animation"), h("p.hint", "The inertia at the clutch's input as the engine, the one farthest from it as the vehicle; play or drag the slider."), stage);
    anim = createAnimation("driveline", stage, ctx);
    let pending = false;
    player = createPlayer(ctx.times, (i, t) => {
      anim.draw(i, t);
      cursorT = t;
      if (!pending) { pending = true; requestAnimationFrame(() => { pending = false; divs.forEach((d) => setCursor(d, cursorT)); }); }
    });
    append(animCard, player.el);
  }

  const ready = draw();
  animate();
  return {
    ready,
    destroy() { divs.forEach(purge); if (player) player.destroy(); if (anim && anim.destroy) anim.destroy(); },
  };
}
