// Teacher page: the class analytics of one assignment (GET /assignments/{id}/analytics).
// Per task: success rate and attempts to success, the relative error histogram with the typical
// slips counted, failing design checks, and each student's last answer over a parameter that
// differs between students (plotly scatter, reference drawn beside it).
import { h, append } from "../dom.js";
import { api } from "../api.js";
import { fmt } from "../format.js";
import { PLOT_CONFIG } from "../plots.js";
import { renderInline } from "../markdown.js";
import { scoreLogCard } from "./lti.js";
import { downloadLink } from "../download.js";

function pct(x) { return x === null || x === undefined ? "–" : `${Math.round(x * 100)} %`; }

function binLabel(edges, i) {
  const lo = edges[i], hi = edges[i + 1];
  const p = (x) => `${x > 0 ? "+" : ""}${+(x * 100).toPrecision(3)}%`;
  if (i === 0) return `< ${p(hi)}`;
  if (i === edges.length - 2) return `≥ ${p(lo)}`;
  return `${p(lo)} … ${p(hi)}`;
}

function plot(div, traces, layout) {
  if (!window.Plotly) { div.textContent = "plotly.js did not load"; return; }
  div.setAttribute("role", "figure"); // not img: it holds plotly's tool-bar buttons
  window.Plotly.newPlot(div, traces, { height: 280, margin: { t: 30, r: 10, b: 60, l: 50 }, ...layout }, PLOT_CONFIG);
}

function histogramPlot(task) {
  const div = h("div.plot", { dataset: { testid: `hist-${task.id}` }, "aria-label": `Relative error of the answers to ${task.id}` });
  const { edges, counts } = task.relative_error;
  requestAnimationFrame(() => plot(div, [{ type: "bar", x: counts.map((_c, i) => binLabel(edges, i)), y: counts, name: "answers" }],
    { title: { text: "Relative error against each student's own reference", font: { size: 13 } }, yaxis: { title: "answers" } }));
  return div;
}

function parameterPlot(task, name, points) {
  const div = h("div.plot", { dataset: { testid: `over-${task.id}-${name}` }, "aria-label": `${task.id} against ${name}` });
  const ok = points.filter((p) => p.correct === true), bad = points.filter((p) => p.correct === false);
  const refs = points.filter((p) => typeof p.reference === "number").sort((a, b) => a.x - b.x);
  const trace = (pts, label, color, symbol) => ({ type: "scatter", mode: "markers", name: label, x: pts.map((p) => p.x),
    y: pts.map((p) => p.submitted), text: pts.map((p) => p.student), marker: { color, symbol, size: 9 } });
  requestAnimationFrame(() => plot(div, [
    { type: "scatter", mode: "markers", name: "reference", x: refs.map((p) => p.x), y: refs.map((p) => p.reference),
      text: refs.map((p) => p.student), marker: { color: "#6c757d", symbol: "line-ew-open", size: 14 } },
    trace(ok, "correct", "#1b7f3b", "circle"), trace(bad, "wrong", "#b3261e", "x"),
  ], { title: { text: `Last answer against ${name}`, font: { size: 13 } }, xaxis: { title: name }, yaxis: { title: task.unit } }));
  return div;
}

function taskCard(task, i, data) {
  const card = h("article.card", { dataset: { task: task.id } },
    h("h2", `Task ${i + 1}`), renderInline(h("p.muted"), task.prompt || task.id),
    h("p", { dataset: { testid: `success-${task.id}` } },
      `Solved by ${task.solved} of ${task.attempted} who answered (${pct(task.success_rate)}); `,
      `${task.students - task.attempted} of ${task.students} students have not answered. `,
      task.attempts_to_success.median !== null ? `Attempts to success: median ${fmt(task.attempts_to_success.median)}, mean ${fmt(task.attempts_to_success.mean)}.` : ""));
  if (task.relative_error && task.attempted === 0) {
    append(card, h("p.muted", "No answers yet."));
  } else if (task.relative_error) {
    const slips = Object.entries(task.slips || {}).filter(([, n]) => n > 0);
    append(card, histogramPlot(task),
      h("table.data.slips", { dataset: { testid: `slips-${task.id}` } },
        h("caption", "Wrong answers explained by a typical slip"),
        h("thead", h("tr", h("th", { scope: "col" }, "Slip"), h("th", { scope: "col" }, "Answers"))),
        h("tbody", slips.length ? slips.map(([k, n]) => h("tr", h("th", { scope: "row" }, data.slip_labels[k] || k), h("td.num", n)))
          : h("tr", h("td", { colspan: 2 }, "No wrong answers yet.")))));
    // one plot at a time, over the parameter chosen (a lab has many per-student parameters)
    const over = Object.entries(task.over_parameters || {});
    if (over.length) {
      const host = h("div");
      const selectId = `over-${task.id}`;
      const select = h("select", { id: selectId, dataset: { testid: `over-select-${task.id}` } },
        over.map(([name]) => h("option", { value: name }, name)));
      const draw = () => { const [name, points] = over.find(([n]) => n === select.value); host.replaceChildren(parameterPlot(task, name, points)); };
      select.addEventListener("change", draw);
      append(card, h("div.field", h("label", { for: selectId }, "Answers over the parameter"), select), host);
      draw();
    }
  }
  if (task.failing_checks) {
    append(card, h("table.data.checks", { dataset: { testid: `checks-${task.id}` } },
      h("caption", "Design checks failed in the students' latest answers"),
      h("thead", h("tr", h("th", { scope: "col" }, "Check"), h("th", { scope: "col" }, "Failed"), h("th", { scope: "col" }, "Answered"))),
      h("tbody", task.failing_checks.length ? task.failing_checks.map((c) => h("tr", h("th", { scope: "row" }, c.check), h("td.num", c.failed), h("td.num", c.answered)))
        : h("tr", h("td", { colspan: 3 }, "No design answers yet.")))));
  }
  return card;
}

/** #/teach/assignments/:id/analytics; `header(assignment)` gives the breadcrumb, title and tabs. */
export async function analyticsView({ id }, header) {
  const [assignment, data] = await Promise.all([api.get(`/assignments/${id}`), api.get(`/assignments/${id}/analytics`)]);
  const page = h("section", header(assignment),
    h("p.muted", `${data.students} students · ${data.with_parameter_set} with a parameter set · ${data.submitting} have submitted`),
    h("div.actions", downloadLink(`/assignments/${id}/analytics.csv`, "Export analytics CSV", { name: `analytics-${id}.csv`, testid: "analytics-csv", tag: "a.btn" })));
  data.tasks.forEach((t, i) => append(page, taskCard(t, i, data)));
  append(page, await scoreLogCard(id));
  return page;
}
