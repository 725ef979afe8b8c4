// Plots drawn from a lab's declared plots (plotly.js, served locally at /vendor/plotly.min.js).
import { humanize, unitText } from "./format.js";

const PALETTE = ["#1f5fa8", "#d9480f", "#2b8a3e", "#862e9c", "#c2255c", "#0b7285", "#e67700", "#495057"];
const DASHES = ["solid", "dash", "dot", "dashdot", "longdash", "longdashdot"];

function findSeries(ds, name) {
  if (!ds) return null;
  if (ds.x && ds.x.name === name) return ds.x;
  return (ds.series || []).find((s) => s.name === name) || null;
}

function seriesLabel(s) {
  return s.label ? s.label : humanize(s.name);
}

function axisTitle(seriesList) {
  // One series: "engine speed [rad/s]"; several: the legend names them, the axis gives the unit.
  const units = [...new Set(seriesList.map((s) => unitText(s.unit)))].filter(Boolean).join(", ");
  if (seriesList.length === 1) {
    const name = seriesLabel(seriesList[0]);
    const short = name.length > 38 ? `${name.slice(0, 36)}…` : name;
    return units ? `${short} [${units}]` : short;
  }
  return units ? `[${units}]` : "";
}

/**
 * Traces and layout for one declared plot over several runs.
 * runs: [{label, data: RunData}] (first = primary). Returns {traces, layout, xName}.
 */
export function buildFigure(plot, runs) {
  const traces = [];
  const yUsed = [];
  const y2Used = [];
  let xSeries = null;
  runs.forEach((run, ri) => {
    const datasets = (run.data.datasets || []).filter((d) => d.name === plot.dataset);
    datasets.forEach((ds, di) => {
      const x = plot.x ? findSeries(ds, plot.x) : ds.x;
      if (!x) return;
      xSeries = xSeries || x;
      const sweep = datasets.length > 1;
      const addTrace = (name, axis, si) => {
        const s = findSeries(ds, name);
        if (!s) return;
        (axis === "y2" ? y2Used : yUsed).push(s);
        const colorIndex = sweep ? di : si;
        const parts = [seriesLabel(s)];
        if (sweep) parts.push(ds.label || `#${di + 1}`);
        if (runs.length > 1) parts.push(run.label);
        traces.push({
          type: "scatter",
          mode: "lines",
          x: x.values,
          y: s.values,
          name: parts.join(" · "),
          yaxis: axis,
          line: { color: PALETTE[colorIndex % PALETTE.length], dash: DASHES[ri % DASHES.length], width: 2 },
          hovertemplate: `%{y:.4~g} ${unitText(s.unit)}<extra>${parts.join(" · ").replace(/</g, "&lt;")}</extra>`,
          meta: { series: s.name, run: run.label, dataset: ds.name },
        });
      };
      (plot.y || []).forEach((n, i) => addTrace(n, "y", i));
      (plot.y2 || []).forEach((n, i) => addTrace(n, "y2", (plot.y || []).length + i));
    });
  });
  const uniq = (list) => [...new Map(list.map((s) => [s.name, s])).values()];
  const layout = {
    title: { text: plot.title || "", font: { size: 15 }, x: 0, xref: "paper", xanchor: "left", y: 0.98, yref: "container" },
    margin: { l: 70, r: plot.y2 && plot.y2.length ? 70 : 24, t: 48, b: 96 },
    xaxis: { title: { text: xSeries ? axisTitle([xSeries]) : "" }, type: plot.log_x ? "log" : "linear", zeroline: false },
    yaxis: { title: { text: axisTitle(uniq(yUsed)) }, type: plot.log_y ? "log" : "linear", zeroline: false },
    legend: { orientation: "h", x: 0, y: -0.2, yanchor: "top" },
    hovermode: "x unified",
    paper_bgcolor: "rgba(0,0,0,0)",
    plot_bgcolor: "#ffffff",
    font: { family: "system-ui, -apple-system, Segoe UI, Roboto, sans-serif", size: 12, color: "#1d2530" },
    shapes: [],
  };
  if (plot.y2 && plot.y2.length) {
    layout.yaxis2 = { title: { text: axisTitle(uniq(y2Used)) }, overlaying: "y", side: "right", type: plot.log_y ? "log" : "linear", zeroline: false, showgrid: false };
  }
  return { traces, layout, xName: xSeries ? xSeries.name : null };
}

export const PLOT_CONFIG = { responsive: true, displaylogo: false, modeBarButtonsToRemove: ["lasso2d", "select2d"] };

export function drawPlot(div, plot, runs) {
  const { traces, layout } = buildFigure(plot, runs);
  if (!window.Plotly) {
    div.textContent = "plotly.js did not load";
    return Promise.resolve(div);
  }
  div.dataset.plotId = plot.id;
  return window.Plotly.newPlot(div, traces, layout, PLOT_CONFIG);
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
