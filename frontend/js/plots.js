// Plots drawn from a lab's declared plots (plotly.js, served locally at /vendor/plotly.min.js).
import { fmt, humanize, unitText } from "./format.js";

// 12 colours told apart on white and by most colour-vision deficiencies in pairs of neighbours (a
// part of a lab keeps its colour in every plot, so 11 loss parts need 11 different ones)
export const PALETTE = ["#1f5fa8", "#d9480f", "#2b8a3e", "#862e9c", "#f59f00", "#0b7285", "#c2255c", "#8c564b",
  "#74b816", "#495057", "#4dabf7", "#f783ac"];
const RUN_PATTERNS = ["", "/", "x", ".", "\\", "+"];

/**
 * The part a series belongs to, for a lab that names its parts (lab.parts: "gearbox", "coupling"):
 * "P_gearbox", "E_gearbox", "loss_gearbox" -> "gearbox". Null when it names no part.
 */
export function partOf(name, parts) {
  if (!parts || !parts.length) return null;
  const n = String(name);
  return parts.find((p) => n === p || n.endsWith(`_${p}`)) ?? null;
}

/** The colour of a lab's part: the same in every plot of the lab (the part's place in lab.parts). */
export function partColour(part, parts) {
  const i = (parts || []).indexOf(part);
  return i < 0 ? null : PALETTE[i % PALETTE.length];
}

function lastFinite(values) {
  for (let i = (values || []).length - 1; i >= 0; i--) if (typeof values[i] === "number" && Number.isFinite(values[i])) return values[i];
  return null;
}
const DASHES = ["solid", "dash", "dot", "dashdot", "longdash", "longdashdot"];

function findSeries(ds, name) {
  if (!ds) return null;
  if (ds.x && ds.x.name === name) return ds.x;
  return (ds.series || []).find((s) => s.name === name) || null;
}

function seriesLabel(s) {
  return s.label ? s.label : humanize(s.name);
}

/** An axis title for the x series: "Time [s]", "z [–]" (a dimensionless symbol keeps its case). */
function xTitle(x) {
  const name = x.label || (String(x.name).length <= 2 ? x.name : humanize(x.name));
  return `${name} [${unitText(x.unit) || "–"}]`;
}

/** The plot title without its trailing remark: "Adhesion utilisation, laden" -> "Adhesion utilisation". */
function titleStem(title) {
  return String(title || "").split(/[,:(]/)[0].trim();
}

function axisTitle(seriesList, plotTitle, maxChars = 34) {
  // One series: "engine speed [rad/s]"; several: the quantity from the plot title, with the unit.
  const units = [...new Set(seriesList.map((s) => unitText(s.unit) || "–"))].join(", ");
  if (!seriesList.length) return "";
  let name;
  if (seriesList.length === 1) name = seriesLabel(seriesList[0]);
  else name = titleStem(plotTitle) || "";
  // Never cut: a long name is set on two lines (plotly breaks at <br>), the unit on the second.
  const text = name ? `${name} [${units}]` : `[${units}]`;
  return text.length > maxChars ? twoLines(text) : text;
}

/** "vehicle acceleration at the clutch [rad/s²]" -> "vehicle acceleration<br>at the clutch [rad/s²]". */
export function twoLines(text) {
  const words = text.split(" ");
  let best = null;
  for (let k = 1; k < words.length; k++) {
    const a = words.slice(0, k).join(" ");
    const b = words.slice(k).join(" ");
    const worst = Math.max(a.length, b.length);
    if (!best || worst < best.worst) best = { worst, a, b };
  }
  return best ? `${best.a}<br>${best.b}` : text;
}

/** Reference lines (limits, corridors, ideal curves, analytic solutions) are drawn thin and dashed. */
function isReference(name) {
  return /^(limit|band|ideal|corridor|bound|requirement)|_(analytic|limit|upper|lower|ideal|reference)$/.test(name);
}

/** Series of one corridor share a colour: band_upper / band_lower -> "band". */
function colourKey(name) {
  return name.replace(/_(upper|lower|min|max|hi|lo)$/, "").replace(/^(upper|lower)_/, "");
}

/** Rows a horizontal legend needs at this width (plotly wraps entries like words). */
function legendRows(names, width) {
  let rows = 1;
  let x = 0;
  for (const n of names) {
    const w = Math.min(width, 48 + n.length * 6.6);
    if (x + w > width && x > 0) { rows += 1; x = 0; }
    x += w;
  }
  return names.length ? rows : 0;
}

/**
 * Traces and layout for one declared plot over several runs.
 * runs: [{label, data: RunData}] (first = primary). Returns {traces, layout, xName}.
 * A run whose dataset comes several times (a sweep) gets one colour per swept value, and each
 * series its own dash, so "speed · ramp 0.3 s" is told apart from "speed · ramp 0.6 s".
 */
export function buildFigure(plot, runs, opts = {}) {
  const traces = [];
  const yUsed = [];
  const y2Used = [];
  let xSeries = null;
  const allNames = [...(plot.y || []), ...(plot.y2 || [])];
  const colourKeys = [...new Set(allNames.map(colourKey))];
  if (plot.mode === "bars") return buildBars(plot, runs, opts);
  // many parts over several runs: one panel per run (one colour per part), never 20 tangled lines
  const smallMultiples = runs.length > 1 && (plot.mode === "stacked" || allNames.length > 6);
  runs.forEach((run, ri) => {
    const datasets = (run.data.datasets || []).filter((d) => d.name === plot.dataset);
    const sweep = datasets.length > 1;
    // a dataset may ask for its overlay style: meta.overlay = {group, dash} -- one colour per group
    // (e.g. a speed), its own dash (e.g. solid for one model, dashed for the other)
    const overlayOf = (d) => (d.meta && d.meta.overlay) || {};
    const groups = [...new Set(datasets.map((d) => overlayOf(d).group).filter((g) => g !== undefined && g !== null))];
    datasets.forEach((ds, di) => {
      const x = plot.x ? findSeries(ds, plot.x) : ds.x;
      if (!x) return;
      xSeries = xSeries || x;
      const addTrace = (name, axis, si) => {
        const s = findSeries(ds, name);
        if (!s) return;
        (axis === "y2" ? y2Used : yUsed).push(s);
        const ref = isReference(name);
        const ov = overlayOf(ds);
        const gi = groups.indexOf(ov.group);
        const part = partOf(name, opts.parts);
        const colour = part !== null && !sweep ? partColour(part, opts.parts)
          : !sweep && /^ideal/.test(name) && ri === 0 ? "#343a40"
          : sweep && gi >= 0 ? PALETTE[(gi + ri * groups.length) % PALETTE.length]
          : sweep ? PALETTE[(di + ri * datasets.length) % PALETTE.length]
          : PALETTE[(colourKeys.indexOf(colourKey(name)) + ri * 3) % PALETTE.length];
        const refDash = /^ideal/.test(name) ? "dot" : /^(band|corridor)/.test(name) ? "dash" : "dashdot";
        const dash = sweep && ov.dash ? ov.dash : sweep ? DASHES[si % DASHES.length] : ref ? refDash : DASHES[ri % DASHES.length];
        const parts = [(plot.labels && plot.labels[s.name]) || seriesLabel(s)];
        if (sweep) parts.push(ds.label || `#${di + 1}`);
        if (runs.length > 1) parts.push(`run ${run.label}`);
        const stacked = plot.mode === "stacked";
        const multiple = smallMultiples ? ri : 0;  // this run's panel
        traces.push({
          ...(stacked ? { stackgroup: `run${ri}`, fillcolor: colour + "cc", line: { color: colour, width: 0.6 } } : {}),
          ...(smallMultiples ? { legendgroup: s.name, showlegend: ri === 0 } : {}),
          type: "scatter",
          mode: plot.mode === "markers" ? "markers" : "lines",
          ...(plot.mode === "markers" ? { marker: { color: colour, size: 8, symbol: ["x", "circle-open", "diamond-open", "square-open"][(di + ri) % 4] } } : {}),
          x: x.values,
          y: s.values,
          name: smallMultiples ? seriesLabel(s) : parts.join(" · "),
          yaxis: multiple ? `y${multiple + 1}` : axis,
          ...(stacked ? {} : { line: { color: colour, dash: smallMultiples ? "solid" : dash, width: ref && !sweep ? 1.5 : 2 } }),
          hovertemplate: `%{y:.4~g} ${unitText(s.unit)}<extra>${parts.join(" · ").replace(/</g, "&lt;")}</extra>`,
          meta: { series: s.name, run: run.label, dataset: ds.name, sweep_index: sweep ? di : null },
        });
      };
      (plot.y || []).forEach((n, i) => addTrace(n, "y", i));
      (plot.y2 || []).forEach((n, i) => addTrace(n, "y2", (plot.y || []).length + i));
    });
  });
  const uniq = (list) => [...new Map(list.map((s) => [s.name, s])).values()];
  const width = opts.width || 800;
  const narrow = width < 560;
  const rows = legendRows(traces.filter((t) => t.showlegend !== false).map((t) => t.name), width - 20);
  const legendPx = rows * 19 + 6;
  const panels = smallMultiples ? runs.length : 1;
  const plotPx = (narrow ? 240 : 280) + (panels - 1) * (narrow ? 170 : 190);
  const top = 44;
  const axisPx = 52; // tick labels + x-axis title under the plot
  const height = top + plotPx + axisPx + legendPx + 8;
  // y-axis titles wrap at what the plot's height holds (never longer than the axis, so never up
  // into the plot title); a second line takes a little more margin
  const maxChars = narrow ? 30 : 40;
  const yText = axisTitle(uniq(yUsed), plot.title, maxChars);
  const y2Text = plot.y2 && plot.y2.length ? axisTitle(uniq(y2Used), plot.title, maxChars) : "";
  const extra = (t) => (t.includes("<br>") ? 15 : 0);
  const layout = {
    height,
    title: { text: plot.title || "", font: { size: narrow ? 13 : 15 }, x: 0, xref: "container", xanchor: "left", y: 1, yref: "container", yanchor: "top", pad: { t: 10, l: 12 } },
    margin: { l: (narrow ? 56 : 70) + extra(yText), r: plot.y2 && plot.y2.length ? (narrow ? 56 : 70) + extra(y2Text) : 20, t: top, b: axisPx + legendPx + 8 },
    xaxis: { title: { text: xSeries ? xTitle(xSeries) : "", standoff: 6 }, type: plot.log_x ? "log" : "linear", zeroline: false, automargin: false },
    yaxis: { title: { text: yText }, type: plot.log_y ? "log" : "linear", zeroline: false },
    // the legend in pixels below the x-axis title: never on top of it, however many entries
    legend: { orientation: "h", x: 0, xanchor: "left", y: -(axisPx + 2) / plotPx, yanchor: "top", font: { size: narrow ? 10.5 : 11.5 }, traceorder: "normal" },
    showlegend: traces.length > 0,
    hovermode: plot.mode === "markers" ? "closest" : "x unified",
    paper_bgcolor: "rgba(0,0,0,0)",
    plot_bgcolor: "#ffffff",
    font: { family: "system-ui, -apple-system, Segoe UI, Roboto, sans-serif", size: 12, color: "#1d2530" },
    shapes: [],
  };
  // an x-y plot of positions (a route, a path): one metre is as long across as up, so a 90-degree
  // corner looks like one (not a hockey stick); the y axis says it is y
  const lengthUnit = (u) => ["m", "km", "mm"].includes(u);
  if (plot.x && xSeries && lengthUnit(xSeries.unit) && yUsed.length && yUsed.every((s) => s.unit === xSeries.unit) && !(plot.y2 || []).length) {
    layout.yaxis.scaleanchor = "x";
    layout.yaxis.scaleratio = 1;
    layout.yaxis.title = { text: `y [${unitText(xSeries.unit)}]` };
    layout.xaxis.constrain = "domain";
    layout.yaxis.constrain = "domain";
    layout.hovermode = "closest";
    layout.height += 120; // a map needs room both ways
    layout.legend.y = -(axisPx + 2) / (plotPx + 120);
  }
  if (smallMultiples) {
    // one panel per run, top to bottom, sharing the x axis; each y axis says which run it shows
    const gap = 0.06;
    const h = (1 - gap * (panels - 1)) / panels;
    runs.forEach((run, ri) => {
      const key = ri ? `yaxis${ri + 1}` : "yaxis";
      const top = 1 - ri * (h + gap);
      layout[key] = { ...layout.yaxis, domain: [top - h, top], title: { text: `run ${run.label}<br>[${[...new Set(yUsed.map((s) => unitText(s.unit) || "–"))].join(", ")}]` } };
      if (ri) layout[key].matches = undefined;
    });
    layout.hovermode = "x";
  }
  if (plot.y2 && plot.y2.length && !smallMultiples) {
    layout.yaxis2 = { title: { text: y2Text }, overlaying: "y", side: "right", tickmode: "auto", type: plot.log_y ? "log" : "linear", zeroline: false, showgrid: false };
  }
  return { traces, layout, xName: xSeries ? xSeries.name : null };
}

/**
 * "bars": each series' last value (the energy of each part over the whole cycle) as a bar in its
 * part's colour; several runs side by side (grouped), each run with its own fill pattern.
 */
function buildBars(plot, runs, opts) {
  const width = opts.width || 800;
  const narrow = width < 560;
  const names = plot.y || [];
  let unit = "";
  const traces = runs.map((run, ri) => {
    const ds = (run.data.datasets || []).find((d) => d.name === plot.dataset);
    const found = names.map((n) => findSeries(ds, n));
    const s0 = found.find(Boolean);
    unit = unit || (s0 ? unitText(s0.unit) : "");
    const labels = names.map((n, i) => (found[i] ? seriesLabel(found[i]) : humanize(n)).replace(/^(energy|power|loss): /i, ""));
    return {
      type: "bar", x: labels, y: found.map((s) => (s ? lastFinite(s.values) : null)), name: `run ${run.label}`,
      marker: { color: names.map((n, i) => partColour(partOf(n, opts.parts), opts.parts) || PALETTE[i % PALETTE.length]),
        pattern: { shape: RUN_PATTERNS[ri % RUN_PATTERNS.length], fgcolor: "#ffffff", size: 7 }, line: { color: "#1d2530", width: 0.6 } },
      hovertemplate: `%{x}: %{y:.4~g} ${unit}<extra>run ${String(run.label).replace(/</g, "&lt;")}</extra>`,
      meta: { run: run.label, dataset: plot.dataset },
    };
  });
  const bottom = narrow ? 120 : 110;
  return {
    traces,
    xName: null,
    layout: {
      height: 44 + (narrow ? 240 : 280) + bottom + 30,
      title: { text: plot.title || "", font: { size: narrow ? 13 : 15 }, x: 0, xref: "container", xanchor: "left", y: 1, yref: "container", yanchor: "top", pad: { t: 10, l: 12 } },
      barmode: "group",
      margin: { l: narrow ? 56 : 70, r: 20, t: 44, b: bottom },
      xaxis: { tickangle: -35, automargin: false },
      yaxis: { title: { text: `${titleStem(plot.title)} [${unit || "–"}]` }, zeroline: true },
      legend: { orientation: "h", x: 0, y: 1, yanchor: "bottom", font: { size: 11 } },
      showlegend: runs.length > 1,
      hovermode: "closest",
      paper_bgcolor: "rgba(0,0,0,0)", plot_bgcolor: "#ffffff",
      font: { family: "system-ui, -apple-system, Segoe UI, Roboto, sans-serif", size: 12, color: "#1d2530" },
    },
  };
}

export const PLOT_CONFIG = { responsive: true, displaylogo: false, modeBarButtonsToRemove: ["lasso2d", "select2d"] };

export function drawPlot(div, plot, runs, opts = {}) {
  const { traces, layout } = buildFigure(plot, runs, { ...opts, width: div.clientWidth || 800 });
  if (!window.Plotly) {
    div.textContent = "plotly.js did not load";
    return Promise.resolve(div);
  }
  div.dataset.plotId = plot.id;
  div.style.height = `${layout.height}px`;
  labelFigure(div, `${plot.title || plot.id}: ${traces.map((t) => t.name).join("; ")}`);
  const narrow = (div.clientWidth || 800) < 560;
  return window.Plotly.newPlot(div, traces, layout, narrow ? { ...PLOT_CONFIG, displayModeBar: false } : PLOT_CONFIG);
}

/**
 * A plot's name for assistive technology. role=figure, not img: a figure may hold plotly's tool-bar
 * buttons (an img's content is presentational, and buttons inside one are "nested-interactive").
 */
export function labelFigure(div, label) {
  div.setAttribute("role", "figure");
  div.setAttribute("aria-label", label);
}

/**
 * A matrix as a heatmap: colour = sign(a) · log10 |a| (decades above the smallest non-zero entry),
 * so a 1e-3 coupling and a 1e4 stiffness are both seen; the exact value on hover; row and column
 * names on the axes. m: {name, rows, cols, values}.
 */
export function buildHeatmap(m, opts = {}) {
  // entries below 1e-12 of the largest are a difference quotient's rounding: zero, not a colour
  const raw = m.values || [];
  const biggest = Math.max(0, ...raw.flat().filter((v) => typeof v === "number").map(Math.abs));
  const values = raw.map((row) => row.map((v) => (typeof v === "number" && Math.abs(v) < biggest * 1e-12 ? 0 : v)));
  const abs = values.flat().filter((v) => typeof v === "number" && v !== 0).map(Math.abs);
  const lo = abs.length ? Math.floor(Math.log10(Math.min(...abs))) : 0;
  const hi = abs.length ? Math.ceil(Math.log10(Math.max(...abs))) : 1;
  const span = Math.max(1, hi - lo + 1);
  const z = values.map((row) => row.map((v) => (typeof v !== "number" ? null : v === 0 ? 0 : Math.sign(v) * (Math.log10(Math.abs(v)) - lo + 1))));
  const text = raw.map((row) => row.map((v) => fmt(v, 6)));
  const step = Math.max(1, Math.ceil(span / 4));
  const ticks = [];
  for (let k = span; k >= 1; k -= step) ticks.push(k);
  const tickvals = [...ticks.map((k) => -k), 0, ...ticks.slice().reverse()];
  const ticktext = tickvals.map((k) => (k === 0 ? "0" : `${k < 0 ? "−" : ""}1e${lo + Math.abs(k) - 1}`));
  const width = opts.width || 800;
  const narrow = width < 560;
  const cell = narrow ? 11 : 16;
  const rows = m.rows || [];
  const cols = m.cols || [];
  const longest = (names) => Math.max(3, ...names.map((n) => String(n).length));
  const left = Math.min(narrow ? 90 : 140, 12 + longest(rows) * 6.5);
  const bottom = Math.min(narrow ? 90 : 140, 12 + longest(cols) * 6.5);
  const height = Math.max(220, 40 + bottom + rows.length * cell);
  const trace = {
    type: "heatmap", z, text, x: cols.map(String), y: rows.map(String), zmin: -span, zmax: span, xgap: 1, ygap: 1,
    colorscale: [[0, "#08306b"], [0.3, "#6baed6"], [0.5, "#ffffff"], [0.7, "#fc9272"], [1, "#67000d"]],
    colorbar: { tickvals, ticktext, thickness: 12, len: 0.9, title: { text: "sign · |a|", side: "right" } },
    hovertemplate: `${m.name}[%{y}, %{x}] = %{text}<extra></extra>`,
    hoverongaps: false,
  };
  const layout = {
    height,
    margin: { l: left, r: 10, t: 10, b: bottom },
    xaxis: { tickangle: -60, tickfont: { size: narrow ? 8 : 10 }, automargin: false, side: "bottom", type: "category" },
    yaxis: { autorange: "reversed", tickfont: { size: narrow ? 8 : 10 }, automargin: false, type: "category" },
    paper_bgcolor: "rgba(0,0,0,0)", plot_bgcolor: "#f1f3f5",
    font: { family: "system-ui, -apple-system, Segoe UI, Roboto, sans-serif", size: 11, color: "#1d2530" },
  };
  return { traces: [trace], layout };
}

export function drawHeatmap(div, m, label) {
  const { traces, layout } = buildHeatmap(m, { width: div.clientWidth || 800 });
  if (!window.Plotly) {
    div.textContent = "plotly.js did not load";
    return Promise.resolve(div);
  }
  div.style.height = `${layout.height}px`;
  labelFigure(div, label);
  const narrow = (div.clientWidth || 800) < 560;
  return window.Plotly.react(div, traces, layout, narrow ? { ...PLOT_CONFIG, displayModeBar: false } : PLOT_CONFIG);
}

/** The vertical time cursor (a layout shape) at x = t. */
export function setCursor(div, t) {
  if (!window.Plotly || !div || !div.layout) return;
  const shape = { type: "line", xref: "x", yref: "paper", x0: t, x1: t, y0: 0, y1: 1, line: { color: "#d9480f", width: 1.5, dash: "dot" } };
  window.Plotly.relayout(div, { shapes: [shape] });
}

export function purge(div) {
  if (window.Plotly && div) window.Plotly.purge(div);
}
