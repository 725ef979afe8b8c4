// The lab page: Explore / Execute / Evaluate, generated from the lab's declarations.
// Used for an assignment (my fixed parameters, graded tasks) and for the sandbox (all editable).
import { h, append, clear, uniqueId } from "../dom.js";
import { api, getLab, items } from "../api.js";
import { dueText, fmt, fmtDate, fmtScore, humanize, unitLabel, unitText, withUnit } from "../format.js";
import { renderMarkdown, renderInline } from "../markdown.js";
import { handleSubroutes, onLeave, navigate } from "../router.js";
import { onPhone, paramForm, paramTable, paramField } from "../forms.js";
import { drawPlot, setCursor, purge } from "../plots.js";
import { createPlayer } from "../anim/player.js";
import { createAnimation, resolve } from "../anim/index.js";
import { webglAvailable } from "../anim/webgl.js";
import { diagramView, flowView } from "./diagram.js";
import { matrixCards, dslinStem } from "./matrices.js";
import { menteeProgress } from "./mentees.js";
import { isStaff } from "../session.js";
import { modelEditorLink, modelTaskBody } from "../editor/links.js"; // the model editor (issue 23)
import { downloadLink } from "../download.js";

const VIEW_3D_KINDS = new Set(["car-route", "vehicle-roll"]); // a car on a road: also drawn in 3D
const PLOT_POINTS = 6000; // samples per dataset the page draws (GET /runs/{id}/data?max_points=)

const TABS = [
  { id: "explore", label: "Explore" },
  { id: "execute", label: "Execute" },
  { id: "evaluate", label: "Evaluate" },
];

export async function sandboxListView() {
  const labs = items(await api.get("/labs"));
  return h("section",
    h("h1", "Sandbox"),
    h("p.muted", "Run any lab with any parameters. Nothing here is graded."),
    labs.length ? h("ul.card-list", labs.map((l) => h("li.card",
      h("h2", h("a", { href: `#/sandbox/${encodeURIComponent(l.id)}/explore` }, l.title)),
      h("p", l.summary || ""),
      h("p.muted", `${(l.experiments || []).length} experiment(s) · ${l.tasks ?? 0} task(s) · model v${l.version}`))))
      : h("p.empty", "No labs are installed."));
}

export async function sandboxLabView({ lab: labId, tab }) {
  const lab = await getLab(labId);
  return labPage({ mode: "sandbox", lab, tab, base: `#/sandbox/${encodeURIComponent(labId)}` });
}

export async function assignmentLabView({ id, tab }) {
  const assignment = await api.get(`/assignments/${id}`);
  const labId = assignment.lab || assignment.lab_id;
  if (isStaff() && (assignment.my_role === "teacher" || assignment.my_role === "admin" || assignment.my_role === undefined)) {
    // Teachers have no parameter set of their own: show the student view of the lab read-only.
    let me = null;
    try { me = await api.get(`/assignments/${id}/me`); } catch { /* staff: 403/404 */ }
    if (!me) {
      const lab = await getLab(labId);
      const page = labPage({ mode: "sandbox", lab, tab, base: `#/assignments/${id}`, assignment });
      page.prepend(h("p.notice", "You teach this assignment. ", h("a", { href: `#/teach/assignments/${id}/gradebook` }, "Open the gradebook"), " or try the lab below with any parameters (ungraded)."));
      return page;
    }
    const lab = await getLab(labId);
    return labPage({ mode: "assignment", lab, tab, base: `#/assignments/${id}`, assignment, me });
  }
  const [lab, me] = await Promise.all([getLab(labId), api.get(`/assignments/${id}/me`)]);
  const page = labPage({ mode: "assignment", lab, tab, base: `#/assignments/${id}`, assignment: me.assignment || assignment, me });
  if (assignment.my_role === "observer") page.insertBefore(menteeProgress(assignment, lab), page.querySelector(".tabs"));
  return page;
}

/** The tabbed page. ctx: {mode, lab, tab, base, assignment?, me?, readonly?} */
export function labPage(ctx) {
  const { lab, assignment, me } = ctx;
  const tabId = TABS.some((t) => t.id === ctx.tab) ? ctx.tab : "explore";
  const head = h("header.lab-head",
    h("nav.breadcrumb", { "aria-label": "Breadcrumb" },
      ctx.mode === "sandbox" && !assignment ? [h("a", { href: "#/sandbox" }, "Sandbox"), " / "] : [h("a", { href: "#/courses" }, "Courses"), " / "],
      assignment ? (assignment.title || lab.title) : lab.title),
    h("h1", assignment ? assignment.title : lab.title),
    h("p.muted", assignment ? `${lab.title} · ${dueText(assignment.due_at)}` : lab.summary || ""),
    me && !isObserver(ctx) ? attemptsBadge(me) : ctx.mode === "sandbox" ? h("p.badge", "Sandbox: ungraded, every parameter editable") : null,
    teacherNotes(lab),
    modelEditorLink(ctx)); // the model editor (issue 23)
  const tablist = h("div.tabs", { role: "tablist", "aria-label": "Lab sections" });
  const panels = {};
  const buttons = {};
  const built = {};
  for (const t of TABS) {
    const b = h("button.tab", { type: "button", role: "tab", id: `tab-${t.id}`, "aria-controls": `panel-${t.id}`, dataset: { tab: t.id } }, t.label);
    b.addEventListener("click", () => navigate(`${ctx.base}/${t.id}`));
    b.addEventListener("keydown", (ev) => {
      const i = TABS.findIndex((x) => x.id === t.id);
      let j = null;
      if (ev.key === "ArrowRight") j = (i + 1) % TABS.length;
      else if (ev.key === "ArrowLeft") j = (i - 1 + TABS.length) % TABS.length;
      else if (ev.key === "Home") j = 0;
      else if (ev.key === "End") j = TABS.length - 1;
      if (j !== null) { ev.preventDefault(); buttons[TABS[j].id].focus(); navigate(`${ctx.base}/${TABS[j].id}`); }
    });
    buttons[t.id] = b;
    append(tablist, b);
    panels[t.id] = h("section.tab-panel", { role: "tabpanel", id: `panel-${t.id}`, "aria-labelledby": `tab-${t.id}`, tabindex: "0", hidden: true });
  }
  const state = { evaluateRefresh: null };
  const builders = {
    explore: () => buildExplore(panels.explore, lab),
    execute: () => buildExecute(panels.execute, ctx),
    evaluate: () => buildEvaluate(panels.evaluate, ctx, state),
  };
  function select(id) {
    for (const t of TABS) {
      const on = t.id === id;
      buttons[t.id].setAttribute("aria-selected", String(on));
      buttons[t.id].tabIndex = on ? 0 : -1;
      panels[t.id].hidden = !on;
    }
    if (!built[id]) { built[id] = true; builders[id](); }
    document.dispatchEvent(new CustomEvent("vdlab:tab", { detail: { tab: id } }));
    window.dispatchEvent(new Event("resize")); // plots drawn while hidden get their size (and equations their names)
  }
  select(tabId);
  // a display equation wider than its box scrolls sideways: the keyboard reaches it and it has a name
  const onResize = () => requestAnimationFrame(() => nameScrollingEquations(page));
  window.addEventListener("resize", onResize);
  onLeave(() => window.removeEventListener("resize", onResize));
  handleSubroutes((path) => {
    const prefix = ctx.base.slice(1);
    if (!path.startsWith(prefix + "/") && path !== prefix) return false;
    const rest = path.slice(prefix.length + 1);
    if (rest && !TABS.some((t) => t.id === rest)) return false;
    select(rest || "explore");
    return true;
  });
  const page = h("div.lab-page", { dataset: { lab: lab.id } }, head, tablist, ...TABS.map((t) => panels[t.id]));
  setTimeout(onResize, 0); // once the page is in the document and laid out
  return page;
}

/** Display equations that scroll (wider than the screen): focusable, a region named "Equation". */
export function nameScrollingEquations(root) {
  for (const eq of root.querySelectorAll(".katex-display")) {
    const scrolls = eq.scrollWidth > eq.clientWidth + 1;
    if (scrolls && !eq.hasAttribute("tabindex")) {
      eq.tabIndex = 0;
      eq.setAttribute("role", "region");
      eq.setAttribute("aria-label", "Equation (scrolls sideways)");
    } else if (!scrolls && eq.getAttribute("role") === "region") {
      eq.removeAttribute("tabindex");
      eq.removeAttribute("role");
      eq.removeAttribute("aria-label");
    }
  }
}

/** The lab text's "Teachers" section (the server sends it to staff only), folded. */
export function teacherNotes(lab) {
  const text = lab && lab.texts && lab.texts.teachers;
  if (!text) return null;
  return h("details.notice.teacher-notes", { dataset: { testid: "teacher-notes" } },
    h("summary", "Notes for teachers"), renderMarkdown(h("div"), text));
}

/** An LMS Mentor looking at an assignment: sees it (and their mentees' progress), never submits. */
function isObserver(ctx) {
  return (ctx.assignment || {}).my_role === "observer";
}

function attemptsBadge(me) {
  const left = me.attempts_left;
  return h("p.badge", { dataset: { testid: "attempts" } },
    `Best score ${fmtScore(me.best_score)} · attempts used ${me.attempts_used ?? 0}`,
    left === null || left === undefined ? " · unlimited attempts" : ` · ${left} left`);
}

// ----------------------------------------------------------------------------------- Explore

function buildExplore(panel, lab) {
  const texts = lab.texts || {};
  const text = h("div.prose");
  renderMarkdown(text, [texts.intro, texts.explore].filter(Boolean).join("\n\n") || lab.summary || "");
  // a ```diagram block in the text is where the lab's diagram is drawn (its words are the caption);
  // otherwise the diagram stands beside the text
  const spots = [...text.querySelectorAll("pre > code.language-diagram")];
  const hasDiagram = lab.diagram && lab.diagram.length;
  for (const code of spots) {
    const caption = code.textContent.trim();
    code.parentElement.replaceWith(hasDiagram
      ? h("figure.diagram-figure", { dataset: { testid: "text-diagram" } }, flowView(lab.diagram, caption), caption ? h("figcaption.hint", caption) : null)
      : h("p", caption));
  }
  append(panel, h(spots.length || !hasDiagram ? "div.explore-grid.single" : "div.explore-grid",
    h("article.card", text),
    hasDiagram && !spots.length ? h("aside.card", h("h2", "The model"), diagramView(lab.diagram),
      h("p.hint", "The components of the model and how they connect.")) : null));
}

// ----------------------------------------------------------------------------------- Execute

function buildExecute(panel, ctx) {
  const { lab } = ctx;
  const texts = lab.texts || {};
  if (texts.execute) {
    const t = h("details.card.text-card", h("summary", "How to run the experiments"), renderMarkdown(h("div"), texts.execute));
    t.open = !onPhone(); // on a phone 3,900 px of text before the first experiment (handling): one tap away
    append(panel, t);
  }
  const exps = lab.experiments || [];
  if (!exps.length) { append(panel, h("p.empty", "This lab has no experiments.")); return; }
  const host = h("div");
  if (exps.length > 1) {
    const selId = uniqueId("exp");
    const sel = h("select", { id: selId, dataset: { testid: "experiment-select" } }, exps.map((e) => h("option", { value: e.id }, e.title || e.id)));
    const views = {};
    const show = () => {
      for (const [id, v] of Object.entries(views)) v.hidden = id !== sel.value;
      if (!views[sel.value]) { views[sel.value] = experimentView(ctx, exps.find((e) => e.id === sel.value)); append(host, views[sel.value]); }
      window.dispatchEvent(new Event("resize"));
    };
    sel.addEventListener("change", show);
    append(panel, h("div.field.inline", h("label", { for: selId }, "Experiment"), sel), host);
    show();
  } else {
    append(panel, host);
    append(host, experimentView(ctx, exps[0]));
  }
}

function experimentView(ctx, exp) {
  const { lab, me, assignment } = ctx;
  const graded = ctx.mode === "assignment";
  const root = h("div.experiment", { dataset: { experiment: exp.id } });
  // parameters: fixed (assignment, visible only) or editable (sandbox)
  let paramsForm = null;
  let paramsBox;
  if (graded) {
    const visible = (me.parameters || []).filter((p) => !p.hidden || (p.value !== undefined && p.value !== null));
    paramsBox = h("section.card.params-card", h("h2", "My parameters"),
      h("p.hint", "Your own values, fixed for this assignment."), paramTable(visible),
      (lab.parameters || []).some((p) => p.hidden) ? h("p.hint", "Some parameters are hidden: find them by experiment.") : null);
  } else {
    paramsForm = paramForm(lab.parameters || [], { prefix: "parameters" });
    paramsBox = h("section.card.params-card", h("h2", "Parameters"),
      h("p.hint", "Every parameter is editable here; empty fields use the lab's defaults."), paramsForm.el);
  }
  // An object input (the driveline builder's model document) has no form field: it is built in the
  // model editor (issue 23); a run from here sends its default, untouched.
  const objectInputs = (exp.inputs || []).filter((s) => s.type === "object");
  const formInputs = (exp.inputs || []).filter((s) => s.type !== "object");
  // a student's experiment starts at the assignment's task settings where a task names one (the
  // teacher's task speed for "speed"), so the first run answers the task's question, not another
  const fromTasks = graded ? taskSettingDefaults(formInputs, me.parameters || []) : {};
  const inputsForm = paramForm(formInputs, { prefix: "inputs",
    values: Object.keys(fromTasks).length ? Object.fromEntries(Object.entries(fromTasks).map(([k, v]) => [k, v.value])) : undefined });
  linkSweepUnit(inputsForm, exp, lab);
  noteSweepTotal(inputsForm, exp, lab);
  const runBtn = h("button.btn.primary.run", { type: "submit", dataset: { testid: "run" } }, "Run");
  const progress = h("progress", { max: 1, value: 0, hidden: true, "aria-label": "Run progress" });
  const status = h("p.status", { role: "status", "aria-live": "polite" });
  // From Run the keyboard reaches the animation in one step, not through every plot's tool bar.
  const toAnimation = h("a.btn.small.ghost", { href: "#", hidden: true, dataset: { testid: "to-animation" } }, "Go to the animation");
  toAnimation.addEventListener("click", (ev) => {
    ev.preventDefault();
    const play = root.querySelector("[data-testid=anim-play]");
    if (play) { play.scrollIntoView({ block: "center" }); play.focus(); }
  });
  const err = h("div.error", { role: "alert" });
  const form = h("form.card.inputs-card", { novalidate: true },
    h("h2", exp.title || humanize(exp.id)),
    exp.description ? renderMarkdown(h("div.hint"), exp.description) : null,
    Object.keys(fromTasks).length ? h("p.notice.task-defaults", { dataset: { testid: "task-defaults" } },
      "Set to your assignment's task settings: ",
      Object.entries(fromTasks).map(([k, v], i) => `${i ? ", " : ""}${humanize(k).toLowerCase()} ${withUnit(v.value, v.unit)} (${humanize(v.param).toLowerCase()})`).join(""),
      ". Change them to explore; the tasks ask about these.") : null,
    inputsForm.el,
    objectInputs.length ? h("p.hint", { dataset: { testid: "example-model-note" } }, "Run simulates the lab's example model; build your own in the model editor (the button above).") : null,
    h("div.run-row", runBtn, progress, status, toAnimation), err);
  const runsList = h("div.runs-list");
  const runsCard = h("section.card.runs-card", h("h2", "My runs"), h("p.hint", "Tick runs to overlay them in the plots."), runsList);
  const results = h("div.results");
  append(root, h("div.exec-grid", h("div.exec-side", paramsBox, runsCard), h("div.exec-main", form, results)));

  const runs = [];         // Run objects, newest first
  const selected = new Set();
  const dataCache = new Map();
  let plotDivs = [];       // the declared plots, in order
  let heatDivs = [];       // the matrices' heatmaps
  let anim = null;
  let player = null;
  let left = false;        // the page changed: stop following runs
  let running = false;     // a run started here is being followed (Run is inert meanwhile)
  onLeave(() => { left = true; if (player) player.destroy(); if (anim && anim.destroy) anim.destroy(); plotDivs.forEach(purge); heatDivs.forEach(purge); });

  function runLabel(r) {
    return `#${r.id}`;
  }
  function runTitle(r) {
    // A switch reads as its name when on and is left out when off ("Flexible shaft", never
    // "Flexible shaft false").
    const parts = Object.entries(r.inputs || {}).filter(([, v]) => v !== false && v !== null && v !== undefined
      && !(typeof v === "object" && !Array.isArray(v))).map(([k, v]) => {
      const spec = (exp.inputs || []).find((s) => s.name === k);
      if (v === true) return humanize(k);
      const val = typeof v === "number" ? fmt(v) : Array.isArray(v) ? v.map((x) => fmt(x)).join(", ") : String(v);
      return `${humanize(k)} ${val}${spec && unitText(spec.unit) ? " " + unitText(spec.unit) : ""}`;
    });
    return parts.join(" · ");
  }
  function renderRunsList() {
    clear(runsList);
    if (!runs.length) { append(runsList, h("p.empty", "No runs yet: set the inputs and press Run.")); return; }
    append(runsList, h("ul.runs", runs.map((r) => {
      const id = uniqueId("run");
      const cb = h("input", { type: "checkbox", id, checked: selected.has(r.id), disabled: r.status !== "done", dataset: { run: r.id } });
      cb.addEventListener("change", () => { if (cb.checked) selected.add(r.id); else selected.delete(r.id); showResults(); });
      return h("li", cb, h("label", { for: id }, h("strong", runLabel(r)), " ", h("span.muted", r.status === "done" ? runTitle(r) : r.status)));
    })));
  }
  async function loadData(run) {
    // a decimated view (at most PLOT_POINTS samples per dataset) keeps the page responsive with a whole
    // driving cycle; the download links still give every sample
    if (!dataCache.has(run.id)) dataCache.set(run.id, api.get(`/runs/${run.id}/data?max_points=${PLOT_POINTS}`));
    return dataCache.get(run.id);
  }
  async function showResults() {
    const chosen = runs.filter((r) => selected.has(r.id) && r.status === "done");
    if (player) { player.destroy(); player = null; }
    if (anim && anim.destroy) anim.destroy();
    anim = null;
    toAnimation.hidden = true;
    plotDivs.forEach(purge);
    heatDivs.forEach(purge);
    plotDivs = [];
    heatDivs = [];
    clear(results);
    if (!chosen.length) return;
    const datas = await Promise.all(chosen.map(loadData));
    const overlay = chosen.map((r, i) => ({ label: runLabel(r), run: r, data: datas[i] }));
    const primary = overlay[0];
    const plotsHost = h("div.plots");
    const metricsCard = metricsTable(exp, overlay);
    const dl = downloads(exp, primary);
    const animCard = h("section.card.anim-card", { dataset: { testid: "animation" } });
    append(results, plotsHost);
    if (exp.animation) append(results, animCard);
    const tables = primary.run.tables || [];
    const metricCount = metricsCard.querySelectorAll("tbody tr").length;
    if (!metricCount && tables.length) append(results, dl); // a sweep: its table is the metrics
    else if (metricCount > 6) append(results, metricsCard, dl);
    else append(results, h("div.two-col", metricsCard, dl));
    for (const t of tables) append(results, tableCard(t, exp, lab));
    const mats = matrixCards(primary.run, primary.data.matrices || []);
    append(results, mats.cards);
    heatDivs = mats.plots;
    if ((primary.run.messages || []).length) append(results, h("div.notice", primary.run.messages.map((m) => renderInline(h("p"), m))));
    const plots = exp.plots && exp.plots.length ? exp.plots : defaultPlots(primary.data);
    for (const p of plots) {
      const div = h("div.plot", { dataset: { testid: `plot-${p.id}`, dataset: p.dataset } });
      append(plotsHost, h("figure.card.plot-card", div));
      plotDivs.push(div);
    }
    // draw once every card is in place, so each plot gets its final width
    await Promise.all([...plots.map((p, k) => drawPlot(plotDivs[k], p, overlay, { parts: lab.parts })), ...mats.cards.map((c) => c.draw())]);
    if (exp.animation) buildAnimation(animCard, exp.animation, primary, plots);
  }
  function buildAnimation(card, spec, primary, plots) {
    const r = resolve(spec, primary.data);
    append(card, h("h2", "Animation"), h("p.hint", `Run ${primary.label}. Play, pause or drag the slider; the dotted line on the plots follows.`));
    if (!r) { append(card, h("p.empty", "This run has no data for the animation.")); return; }
    const stage = h("div.anim-stage");
    append(card, stage);
    anim = createAnimation(spec.kind, stage, r);
    let view3d = null;
    const synced = plotDivs.filter((d, i) => plots[i].dataset === spec.dataset && !plots[i].x);
    let pending = false;
    let lastT = null;
    player = createPlayer(r.times, (i, t) => {
      anim.draw(i, t);
      if (view3d) view3d.draw(i);
      lastT = t;
      if (!pending) {
        pending = true;
        requestAnimationFrame(() => { pending = false; synced.forEach((d) => setCursor(d, lastT)); });
      }
    }, { speed: Number(spec.options && spec.options.playback_speed), events: [...animationEvents(spec, primary), ...((anim && anim.events) || [])] });
    append(card, player.el);
    if (VIEW_3D_KINDS.has(spec.kind)) {
      // the same run in 3D, built only when asked for (three.js is loaded then); without WebGL the
      // 2D drawing above stands alone and the page says so
      const host3d = h("div.anim-3d-host", { dataset: { testid: "anim-3d" } });
      const open3d = h("button.btn.small", { type: "button", "aria-expanded": "false", dataset: { testid: "anim-3d-toggle" } }, "Show the 3D view");
      open3d.addEventListener("click", async () => {
        if (view3d || host3d.dataset.state) { host3d.hidden = !host3d.hidden; open3d.setAttribute("aria-expanded", String(!host3d.hidden)); return; }
        open3d.setAttribute("aria-expanded", "true");
        if (!webglAvailable()) {
          host3d.dataset.state = "no-webgl";
          append(host3d, h("p.notice", { dataset: { testid: "anim-3d-fallback" } }, "This browser cannot draw 3D (WebGL is off or missing): the drawing above shows the same run."));
          return;
        }
        host3d.dataset.state = "loading";
        try {
          const { createCar3d } = await import("../anim/car3d.js");
          const v = await createCar3d(host3d, r);
          if (!anim) { v.destroy(); return; } // the results changed meanwhile
          view3d = v;
          view3d.draw(Number(player.el.dataset.index) || 0);
          host3d.dataset.state = "ready";
          append(host3d, h("p.anim-legend", { dataset: { testid: "anim-3d-legend" } }, view3d.caption));
        } catch (e) {
          host3d.dataset.state = "failed";
          append(host3d, h("p.error", `The 3D view could not start: ${e.message}`));
        }
      });
      append(card, h("div.anim-3d-row", open3d), host3d);
      const prevDestroy = anim.destroy;
      anim.destroy = () => { if (prevDestroy) prevDestroy(); if (view3d) view3d.destroy(); view3d = null; };
    }
    toAnimation.hidden = false;
  }

  const unfinished = (r) => r.status === "queued" || r.status === "running";
  /** Poll one run until it ends (or the page changes), showing its state in the run row. */
  async function pollUntilDone(run) {
    let r = run;
    progress.hidden = false;
    while (unfinished(r)) {
      progress.value = r.progress || 0;
      status.textContent = `Run #${r.id}: ` + (r.status === "queued" ? "waiting for a worker…" : `running… ${Math.round((r.progress || 0) * 100)} %`);
      await new Promise((res) => setTimeout(res, 250));
      if (left) return r;
      r = await api.get(`/runs/${r.id}`);
      const k = runs.findIndex((x) => x.id === r.id);
      if (k >= 0 && runs[k].status !== r.status) { runs[k] = r; renderRunsList(); }
    }
    progress.value = 1;
    progress.hidden = true;
    return r;
  }
  /** A run has ended: report it and show it (alone) in the plots. */
  async function finished(run) {
    runs[runs.findIndex((x) => x.id === run.id)] = run;
    if (run.status === "failed") {
      status.textContent = "";
      append(err, h("p", `Run #${run.id} failed: ${run.error || "unknown error"}`));
    } else if (run.status === "done") {
      status.textContent = `Run #${run.id} done${run.cached ? " (from cache)" : ""}${run.wall_time_s != null ? ` in ${fmt(run.wall_time_s, 2)} s` : ""}.`;
      selected.clear();
      selected.add(run.id);
    } else status.textContent = `Run #${run.id} ${run.status}.`;
    renderRunsList();
    await showResults();
  }

  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    if (running) return;
    clear(err);
    inputsForm.clearErrors();
    if (paramsForm) paramsForm.clearErrors();
    const inp = inputsForm.read();
    const par = paramsForm ? paramsForm.read() : { values: {}, errors: {} };
    if (Object.keys(inp.errors).length || Object.keys(par.errors).length) {
      inputsForm.showErrors(inp.errors);
      if (paramsForm) paramsForm.showErrors(par.errors);
      status.textContent = "Fix the fields marked in red.";
      return;
    }
    const inputs = { ...Object.fromEntries(objectInputs.map((o) => [o.name, o.default])), ...inp.values };
    const body = { lab: lab.id, experiment: exp.id, inputs, parameters: par.values, assignment: graded ? Number(assignment.id) : null };
    if (graded) delete body.parameters;
    // Run stays focusable while the run is followed (a disabled button drops the keyboard focus to
    // the page body): it is marked aria-disabled and a second press is ignored.
    running = true;
    runBtn.setAttribute("aria-disabled", "true");
    progress.hidden = false;
    progress.value = 0;
    status.textContent = "Starting…";
    try {
      let run = await api.post("/runs?wait=0", body);
      runs.unshift(run);
      renderRunsList();
      run = await pollUntilDone(run);
      if (!left) await finished(run);
    } catch (e) {
      status.textContent = "";
      if (e.status === 422 && e.fields.length) {
        const map = e.fieldMap();
        const restI = inputsForm.showErrors(Object.fromEntries(Object.entries(map).filter(([k]) => !k.startsWith("parameters"))));
        const restP = paramsForm ? paramsForm.showErrors(Object.fromEntries(Object.entries(map).filter(([k]) => k.startsWith("parameters")))) : Object.entries(map).filter(([k]) => k.startsWith("parameters")).map(([k, v]) => `${k}: ${v}`);
        const rest = [...restI, ...restP];
        append(err, h("p", rest.length ? `Check the inputs: ${rest.join("; ")}` : "Check the fields marked in red."));
      } else {
        append(err, h("p", e.message));
      }
    } finally {
      running = false;
      runBtn.removeAttribute("aria-disabled");
      progress.hidden = true;
    }
  });

  // earlier runs of this experiment: the newest finished one is shown; unfinished ones (a reload
  // while a run waited for a worker) are followed until they end, then shown.
  (async () => {
    try {
      const q = graded ? `?assignment=${assignment.id}&limit=50` : `?lab=${encodeURIComponent(lab.id)}&limit=50`;
      const mine = items(await api.get(`/runs${q}`)).filter((r) => (r.experiment === exp.id) && (graded || r.assignment == null));
      mine.sort((a, b) => b.id - a.id);
      for (const r of mine) if (!runs.some((x) => x.id === r.id)) runs.push(r);
      runs.sort((a, b) => b.id - a.id);
      const lastDone = runs.find((r) => r.status === "done");
      if (!selected.size && lastDone) { selected.add(lastDone.id); renderRunsList(); await showResults(); }
      else renderRunsList();
      for (const r of runs.filter(unfinished).reverse()) {
        if (left) return;
        const end = await pollUntilDone(r);
        if (!left && !unfinished(end)) await finished(end);
      }
    } catch (e) {
      renderRunsList();
      if (!left) append(err, h("p", `Earlier runs could not be loaded: ${e.message}`));
    }
  })();
  renderRunsList();
  return root;
}

/**
 * The moments a lab's animation can jump to (Animation.options.events): {label, metric} is a time a
 * metric of the run holds (the lock-up); {label, signal} every change of a signal of the animation's
 * dataset (a gear shift; at most the first 6).
 */
export function animationEvents(spec, primary) {
  const out = [];
  const ds = (primary.data.datasets || []).find((d) => d.name === spec.dataset);
  for (const e of (spec.options && spec.options.events) || []) {
    if (e.metric) {
      const m = (primary.run.metrics || {})[e.metric];
      if (m && typeof m.value === "number") out.push({ label: e.label, t: m.value });
    } else if (e.signal && ds) {
      const s = (ds.series || []).find((x) => x.name === e.signal);
      if (!s) continue;
      let n = 0;
      for (let i = 1; i < s.values.length && n < 6; i++) {
        if (s.values[i] !== s.values[i - 1] && s.values[i] !== null && s.values[i - 1] !== null) {
          out.push({ label: `${e.label} ${fmt(s.values[i - 1])}→${fmt(s.values[i])}`, t: ds.x.values[i] });
          n += 1;
        }
      }
    }
  }
  return out;
}

/**
 * {input name: {value, unit, param}} for the inputs a task setting of the student's parameters fixes:
 * parameter "task_speed" sets input "speed", "task_steering_angle" sets "steering_wheel_angle" (the
 * parameter's words after "task", in order, among the input's), "task_driver_lag" sets "driver_lag";
 * only where both are numbers in the same unit.
 */
export function taskSettingDefaults(inputs, parameters) {
  const out = {};
  const tasks = parameters.filter((p) => /^task_/.test(p.name) && typeof p.value === "number");
  for (const spec of inputs) {
    if (spec.type !== "number" && spec.type !== "integer") continue;
    const words = spec.name.split("_");
    const match = tasks.find((p) => {
      const want = p.name.slice(5).split("_");
      let k = 0;
      for (const w of words) if (w === want[k]) k += 1;
      return k === want.length && words.includes(want[want.length - 1]) && (p.unit || "-") === (spec.unit || "-");
    });
    if (match) out[spec.name] = { value: match.value, unit: spec.unit, param: match.name };
  }
  return out;
}

function defaultPlots(data) {
  // A lab that declares no plots still gets one figure per dataset.
  return (data.datasets || []).filter((d, i, all) => all.findIndex((x) => x.name === d.name) === i)
    .map((d) => ({ id: d.name, title: d.label || humanize(d.name), dataset: d.name, y: d.series.map((s) => s.name), y2: [] }));
}

function metricsTable(exp, overlay) {
  const names = (exp.metrics || []).map((m) => m.name);
  for (const o of overlay) for (const k of Object.keys(o.run.metrics || {})) if (!names.includes(k)) names.push(k);
  const card = h("section.card.metrics-card", h("h2", "Metrics"));
  if (!names.length) { append(card, h("p.empty", "No metrics.")); return card; }
  const spec = Object.fromEntries((exp.metrics || []).map((m) => [m.name, m]));
  const table = h("div.table-wrap", h("table.metrics", { dataset: { testid: "metrics" } },
    h("thead", h("tr", h("th", { scope: "col" }, "Metric"), overlay.map((o) => h("th.num", { scope: "col" }, overlay.length > 1 ? o.label : "Value")), h("th", { scope: "col" }, "Unit"))),
    h("tbody", names.map((n) => {
      const first = overlay.map((o) => (o.run.metrics || {})[n]).find(Boolean) || {};
      const unit = first.unit || (spec[n] && spec[n].unit) || "-";
      const label = (spec[n] && spec[n].label) || first.label || humanize(n);
      return h("tr", { dataset: { metric: n } }, h("th", { scope: "row" }, label),
        overlay.map((o) => {
          const m = (o.run.metrics || {})[n];
          if (!m) return h("td.num", "—");
          // notes carry maths like the text ("$|\\alpha_2|$ is largest at $t = 0.3$ s"): rendered the same way
          const note = m.note ? renderInline(h("span.note"), m.note) : null;
          if (m.value === null || m.value === undefined) return h("td.num.null", h("span", "—"), note);
          return h("td.num", { title: note ? note.textContent : null }, fmt(m.value), note);
        }),
        h("td.unit", unitLabel(unit)));
    }))));
  // a long list (18 for a driver loop of three preview times, ~70 px a row on a phone): behind its
  // count on a phone, open on a wide screen
  if (names.length > LONG_METRICS) {
    append(card, h("details.metrics-all", { open: !onPhone(), dataset: { testid: "metrics-all" } },
      h("summary", `All ${names.length} metrics`), table));
  } else append(card, table);
  return card;
}

const LONG_METRICS = 10;

function downloads(exp, primary) {
  const run = primary.run;
  const plotted = {};
  for (const p of exp.plots || []) {
    plotted[p.dataset] = plotted[p.dataset] || new Set();
    for (const s of [...(p.y || []), ...(p.y2 || [])]) plotted[p.dataset].add(s);
    if (p.x) plotted[p.dataset].add(p.x);
  }
  const allPlotted = [...new Set(Object.values(plotted).flatMap((s) => [...s]))];
  const datasetNames = [...new Set((primary.data.datasets || []).map((d) => d.name))];
  const link = (href, text, testid) => downloadLink(href, text, { testid });
  const all = primary.data.datasets || [];
  const rows = datasetNames.flatMap((d) => {
    const sig = plotted[d] ? [...plotted[d]].join(",") : null;
    // a name several datasets share (a sweep, two models at several speeds): one row each, by index
    const picks = all.filter((x) => x.name === d).length > 1
      ? all.map((x, i) => [x, i]).filter(([x]) => x.name === d).map(([x, i]) => ({ key: String(i), text: `${humanize(d)}, ${x.label || `#${i}`}`, id: `${d}-${i}` }))
      : [{ key: d, text: humanize(d), id: d }];
    return picks.map((pk) => h("li", h("span.muted", `${pk.text}: `),
      sig ? link(`/runs/${run.id}/data?format=csv&dataset=${encodeURIComponent(pk.key)}&signals=${encodeURIComponent(sig)}`, "CSV, plotted signals", `csv-plotted-${pk.id}`) : null, " ",
      link(`/runs/${run.id}/data?format=csv&dataset=${encodeURIComponent(pk.key)}`, "CSV, all signals", `csv-all-${pk.id}`)));
  });
  // matrices (a linearisation): MATLAB files; a state space (A, B, C, D or A:<system>...) as dslin.mat
  const matrices = run.matrices || [];
  const systems = [...new Set(matrices.map((m) => String(m.name)).filter((n) => /^[ABCD](:|$)/.test(n)).map((n) => n.slice(2)))];
  const matRow = !matrices.length ? null : h("li", h("span.muted", "MATLAB: "),
    systems.length
      ? systems.map((sys, k) => [k ? " " : null, link(`/runs/${run.id}/data?format=mat${sys ? `&system=${encodeURIComponent(sys)}` : ""}`,
        `${dslinStem(sys)}.mat`, `mat-${k}`)])
      : link(`/runs/${run.id}/data?format=mat`, "matrices (.mat)", "mat-0"));
  return h("section.card.downloads", h("h2", "Download"), h("p.hint", `Run #${run.id}.`),
    h("ul.plain", rows,
      h("li", h("span.muted", "JSON: "),
        allPlotted.length ? link(`/runs/${run.id}/data?signals=${encodeURIComponent(allPlotted.join(","))}`, "plotted signals", "json-plotted") : null, " ",
        link(`/runs/${run.id}/data`, "all signals", "json-all")),
      matRow));
}

export function tableCard(t, exp, lab) {
  // The first column names the row (a swept value, a load state): a row header. Numbers right-aligned
  // under right-aligned headers, each header with its unit ("[–]" when dimensionless).
  const rows = t.rows || [];
  const numeric = (t.columns || []).map((_c, i) => rows.every((r) => r[i] === null || r[i] === undefined || typeof r[i] === "number"));
  const label = (c) => {
    const spec = [...((exp && exp.metrics) || []), ...((exp && exp.inputs) || []), ...((lab && lab.parameters) || [])].find((m) => m.name === c);
    return (spec && spec.label) || humanize(c);
  };
  const cell = (v, i) => {
    if (v === null || v === undefined) return h("td.num.null", { title: "no value" }, "—");
    if (typeof v === "boolean") return h("td", { class: v ? "pass" : "fail" }, v ? "yes" : "no");
    return h(numeric[i] ? "td.num" : "td", fmt(v));
  };
  const caption = t.name === "sweep" ? "One row per swept value; — means the value does not exist for that run (e.g. no lock-up)." : null;
  return h("section.card.table-card", { dataset: { testid: `table-${t.name}` } }, h("h2", humanize(t.name)),
    caption ? h("p.hint", caption) : null,
    h("div.table-wrap", { tabindex: "0", role: "region", "aria-label": `${humanize(t.name)} table` }, h("table.data",
      // a unit only where there is a number to have one ("[–]" on a column of words says nothing)
      h("thead", h("tr", (t.columns || []).map((c, i) => h(numeric[i] ? "th.num" : "th", { scope: "col" }, label(c),
        numeric[i] || unitText(t.units && t.units[i]) ? h("span.unit", ` [${unitText(t.units && t.units[i]) || "–"}]`) : null)))),
      h("tbody", rows.map((r) => h("tr", r.map((v, i) => (i === 0
        ? h("th.num", { scope: "row" }, v === null || v === undefined ? "—" : fmt(v))
        : cell(v, i)))))))));
}

/** Sweep experiments: the "values" field takes the unit and bounds of the chosen "variable". */
function linkSweepUnit(form, exp, lab) {
  const variable = form.byName.variable;
  const values = form.byName.values;
  if (!variable || !values || !values.unitEl) return;
  const specs = [...(exp.inputs || []), ...(lab.parameters || [])];
  const update = () => {
    const name = variable.read().value;
    const spec = specs.find((s) => s.name === name);
    const u = spec ? unitText(spec.unit) : "";
    values.unitEl.textContent = u || "–";
    values.unitEl.setAttribute("aria-label", `unit ${u || "none"}`);
    values.input.placeholder = "e.g. 0, 0.25, 0.5";
  };
  variable.input.addEventListener("change", update);
  update();
}

/** A sweep's values share one run's simulated-time budget: say the total next to the duration. */
function noteSweepTotal(form, exp, lab) {
  const duration = form.byName.duration;
  const max = exp.max_sim_duration_s || (lab.limits && lab.limits.max_sim_duration_s);
  if (!duration || !max || !form.fields.some((f) => f.spec.type === "array")) return;
  duration.hintEl.append(` A sweep simulates every value: number of values × duration ≤ ${fmt(max)} s in total.`);
  duration.hintEl.dataset.testid = "sweep-total";
}

// ----------------------------------------------------------------------------------- Evaluate

function storageKey(ctx) { return `vdlab:answers:${ctx.assignment ? ctx.assignment.id : `sandbox:${ctx.lab.id}`}`; }

/** This browser's draft: {attempt, answers}; attempt = the number of attempts it was typed after. */
function loadDraft(ctx) {
  try {
    const d = JSON.parse(localStorage.getItem(storageKey(ctx)) || "{}");
    return d && typeof d.answers === "object" && d.answers ? d : { attempt: null, answers: {} };
  } catch { return { attempt: null, answers: {} }; }
}

/**
 * The answers the fields start from. The server's last submission is the truth in every browser;
 * a draft of this browser wins only when it was typed after that submission (same attempt count),
 * so an unsent edit survives a reload but never hides what was submitted elsewhere.
 */
export function startingAnswers(lastSubmission, draft, attemptsUsed) {
  const submitted = {};
  for (const [id, r] of Object.entries((lastSubmission && lastSubmission.results) || {})) {
    if (r && r.submitted !== null && r.submitted !== undefined && r.submitted !== "") submitted[id] = r.submitted;
  }
  const fresh = draft && draft.attempt === (attemptsUsed ?? 0);
  return fresh ? { ...submitted, ...draft.answers } : submitted;
}

function designSpecs(schema) {
  // JSON Schema object -> ParamSpec-like list for the form builder.
  if (!schema) return [];
  const defs = schema.$defs || {};
  const props = schema.properties || {};
  return Object.entries(props).map(([name, p]) => {
    const ref = p.$ref || (p.allOf && p.allOf[0] && p.allOf[0].$ref);
    const target = ref ? defs[ref.split("/").pop()] || {} : p;
    return {
      name, description: p.description || target.description || "", unit: p.unit || "-", symbol: p.symbol || null,
      type: target.type || p.type || (target.enum ? "string" : "number"), enum: target.enum || p.enum || null,
      default: p.default ?? null, minimum: p.minimum ?? null, maximum: p.maximum ?? null,
      exclusive_minimum: p.exclusiveMinimum ?? null, exclusive_maximum: p.exclusiveMaximum ?? null,
    };
  });
}

function buildEvaluate(panel, ctx) {
  const { lab, me } = ctx;
  const graded = ctx.mode === "assignment";
  const texts = lab.texts || {};
  if (texts.evaluate) append(panel, h("article.card", renderMarkdown(h("div"), texts.evaluate)));
  const tasks = (me && me.tasks) || lab.tasks || [];
  if (!tasks.length) { append(panel, h("p.empty", "This lab has no tasks.")); return; }
  const subsSorted = graded ? (me.submissions || []).slice().sort((a, b) => b.attempt - a.attempt) : [];
  const draft = loadDraft(ctx);
  const saved = graded ? startingAnswers(subsSorted[0], draft, subsSorted.length ? subsSorted[0].attempt : 0)
    : draft.answers;
  const save = () => {
    const out = {};
    for (const t of taskViews) { const v = t.raw(); if (v !== null && v !== undefined && v !== "") out[t.task.id] = v; }
    const attempt = graded ? Math.max(0, ...(me.submissions || []).map((x) => x.attempt || 0)) : null;
    localStorage.setItem(storageKey(ctx), JSON.stringify({ attempt, answers: out }));
  };
  const taskViews = tasks.map((task, n) => taskView(task, n, saved[task.id], save, ctx));
  const summary = h("div.summary", { role: "status", "aria-live": "polite", dataset: { testid: "submission-summary" } });
  const err = h("p.error", { role: "alert" });
  const observer = isObserver(ctx);
  const submit = h("button.btn.primary", { type: "submit", disabled: !graded || observer || (me && me.attempts_left === 0), dataset: { testid: "submit-answers" } }, "Submit answers");
  const attemptsNote = h("p.hint", observer ? "You observe this course (LMS Mentor): only its students submit answers."
    : graded ? attemptsText(me) : "Sandbox: tasks are shown for practice; they are graded only in an assignment.");
  const form = h("form.tasks", { novalidate: true }, h("ol.task-list", taskViews.map((t) => t.el)), err, h("div.run-row", submit, attemptsNote), summary);
  append(panel, form);
  const history = h("section.card.history");
  if (graded) append(panel, history);
  function showHistory(subs) {
    append(clear(history), h("h2", "My submissions"));
    if (!subs.length) { append(history, h("p.empty", "Nothing submitted yet.")); return; }
    append(history, h("table.data", h("thead", h("tr", ["Attempt", "Submitted", "Score"].map((x) => h("th", { scope: "col" }, x)))),
      h("tbody", subs.map((s) => h("tr", h("td", s.attempt), h("td", fmtDate(s.created_at)), h("td.num", fmtScore(s.score)))))));
  }
  // What counts for the score under the assignment's scoring policy (as the gradebook shows it), where
  // it is not the last attempt's result: e.g. a task solved in attempt 1 still counts after attempt 2.
  const showCredit = (credited, latest) => taskViews.forEach((t) => t.showCredit((credited || {})[t.task.id], latest));
  if (graded) {
    showHistory(subsSorted);
    if (subsSorted[0] && subsSorted[0].results) taskViews.forEach((t) => t.showResult(subsSorted[0].results[t.task.id], true));
    if (subsSorted[0]) showCredit(me.credited, subsSorted[0].attempt);
  }
  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    err.textContent = "";
    taskViews.forEach((t) => t.setError(""));
    const answers = {};
    let bad = false;
    for (const t of taskViews) {
      const a = t.answer();
      if (a.error) { t.setError(a.error); bad = true; } else if (a.value !== undefined) answers[t.task.id] = a.value;
    }
    if (bad) { err.textContent = "Fix the answers marked in red."; return; }
    if (!Object.keys(answers).length) { err.textContent = "Type at least one answer."; return; }
    // as Run: the button keeps the keyboard focus while busy (aria-disabled, a second press ignored)
    if (submit.getAttribute("aria-disabled") === "true") return;
    submit.setAttribute("aria-disabled", "true");
    try {
      const sub = await api.post(`/assignments/${ctx.assignment.id}/submissions`, { answers });
      taskViews.forEach((t) => t.showResult((sub.results || {})[t.task.id], false));
      me.attempts_left = sub.attempts_left;
      me.attempts_used = sub.attempt;
      me.best_score = sub.best_score;
      append(clear(summary), h("p.score", `Attempt ${sub.attempt}: score ${fmtScore(sub.score)} · best ${fmtScore(sub.best_score)}`),
        h("p", sub.attempts_left === null || sub.attempts_left === undefined ? "Unlimited attempts." : `${sub.attempts_left} attempt(s) left.`));
      attemptsNote.textContent = attemptsText(me);
      const badge = document.querySelector('[data-testid="attempts"]');
      if (badge) badge.replaceWith(attemptsBadge(me));
      (me.submissions = me.submissions || []).push(sub);
      showHistory(me.submissions.slice().sort((a, b) => b.attempt - a.attempt));
      api.get(`/assignments/${ctx.assignment.id}/me`).then((fresh) => { me.credited = fresh.credited; showCredit(fresh.credited, sub.attempt); }).catch(() => {});
    } catch (e) {
      if (e.status === 422 && e.fields.length) {
        const rest = [];
        for (const f of e.fields) {
          const id = f.field.replace(/^answers\./, "").split(".")[0];
          const t = taskViews.find((x) => x.task.id === id);
          if (t) t.setError(f.message); else rest.push(`${f.field}: ${f.message}`);
        }
        err.textContent = rest.length ? rest.join("; ") : "Some answers could not be read (no attempt was used).";
      } else err.textContent = e.message;
    } finally {
      submit.removeAttribute("aria-disabled");
      if (me.attempts_left === 0) {
        // no attempt left: the button goes, so the focus moves to the result instead of the page body
        const hadFocus = document.activeElement === submit;
        submit.disabled = true;
        if (hadFocus) { summary.tabIndex = -1; summary.focus(); }
      }
    }
  });
}

function attemptsText(me) {
  if (!me) return "";
  const left = me.attempts_left;
  return left === null || left === undefined ? `Attempts used: ${me.attempts_used ?? 0} (unlimited).` : `Attempts left: ${left}.`;
}

function taskView(task, n, saved, save, ctx) {
  const id = uniqueId(`task-${task.id}`);
  const prompt = renderInline(h("span.prompt"), task.prompt || task.id);
  const err = h("span.field-error", { role: "alert" });
  const feedback = h("div.feedback", { "aria-live": "polite", dataset: { testid: `feedback-${task.id}` } });
  const el = h("li.card.task", { dataset: { task: task.id } });
  const hint = task.hint ? renderInline(h("p.hint.task-hint"), `Hint: ${task.hint}`) : null;
  let raw;
  let answer;
  let setError;
  if (task.kind === "model") {
    // a model answer is built and submitted in the model editor (issue 23); its result shows here
    append(el, modelTaskBody(task, n, ctx), err, feedback);
    raw = () => null;
    answer = () => ({ value: undefined });
    setError = (m) => { err.textContent = m || ""; };
  } else if (task.kind === "design") {
    const specs = designSpecs(task.design_schema);
    const values = saved && typeof saved === "object" ? saved : {};
    const f = paramForm(specs, { values, prefix: `answers.${task.id}` });
    // The form starts from the lab's defaults: a design is an answer only once the student has
    // touched it (or a saved draft exists), so an untouched design task is "not answered".
    let touched = !!(saved && typeof saved === "object" && Object.keys(saved).length);
    const edit = () => { touched = true; save(); };
    f.el.addEventListener("input", edit);
    f.el.addEventListener("change", edit);
    append(el, h("p", h("strong", `${n + 1}. `), prompt), hint, h("p.hint", "Design task: fill in your design; it is checked against the requirements."), f.el, err, feedback);
    raw = () => (touched ? f.read().values : null);
    answer = () => {
      if (!touched) return { value: undefined };
      const r = f.read();
      if (Object.keys(r.errors).length) { f.showErrors(r.errors); return { error: "check the design fields" }; }
      return { value: Object.keys(r.values).length ? r.values : undefined };
    };
    setError = (m) => { err.textContent = m || ""; };
  } else {
    const input = h("input", { id, type: "text", inputmode: "decimal", autocomplete: "off", value: typeof saved === "string" ? saved : "", "aria-describedby": `${id}-unit ${id}-hint ${id}-err`, dataset: { testid: `answer-${task.id}` } });
    err.id = `${id}-err`;
    input.addEventListener("input", save);
    const unit = unitText(task.unit);
    append(el, h("label.task-label", { for: id }, h("strong", `${n + 1}. `), prompt), hint,
      h("div.input-unit", input, h("span.unit", { id: `${id}-unit` }, unitLabel(task.unit))),
      h("span.hint", { id: `${id}-hint` }, unit ? `Answer in ${unit}; decimal comma or point. A value typed with another unit is converted.` : "Dimensionless number (no unit)."),
      err, feedback);
    raw = () => input.value;
    answer = () => ({ value: input.value.trim() === "" ? undefined : input.value.trim() });
    setError = (m) => { err.textContent = m || ""; input.toggleAttribute("aria-invalid", !!m); };
  }
  function showResult(r, old) {
    clear(feedback);
    el.classList.remove("correct", "wrong");
    if (!r) return;
    if (!r.correct && (r.submitted === null || r.submitted === undefined || r.submitted === "")) {
      append(feedback, h("p.verdict.muted", "— not answered", old ? " in the last attempt" : ""));
      return;
    }
    el.classList.add(r.correct ? "correct" : "wrong");
    append(feedback, h("p.verdict", r.correct ? "✔ correct" : "✘ not yet", r.score !== undefined && !r.correct && r.score > 0 ? ` (partial ${fmtScore(r.score)})` : "", old ? " — last attempt" : ""),
      r.feedback && r.feedback !== "correct" ? h("p", r.feedback) : null,
      typeof r.value === "number" ? h("p.muted", `read as ${withUnit(r.value, r.unit || task.unit)}`) : null,
      (r.hints || []).length ? h("ul.hints", r.hints.map((x) => h("li", x))) : null,
      (r.checks || []).length ? h("ul.checks", { dataset: { testid: `checks-${task.id}` }, "aria-label": "Requirement checks" },
        r.checks.map((c) => h("li", { class: c.passed ? "ok" : "bad", dataset: { check: c.name } },
          h("span.check-mark", { "aria-hidden": "true" }, c.passed ? "✔ " : "✘ "),
          h("span.visually-hidden", c.passed ? "passed: " : "failed: "),
          h("strong", c.name), c.detail ? h("span.check-detail", ` — ${c.detail}`) : null))) : null);
  }
  function showCredit(c, latest) {
    const old = feedback.querySelector(".credit");
    if (old) old.remove();
    if (!c || !c.attempt || c.attempt === latest || !(c.score > 0)) return; // only credit earned earlier
    append(feedback, h("p.muted.credit", { dataset: { testid: `credit-${task.id}` } },
      `Counted for your score: ${c.correct ? "✔ correct" : `${fmtScore(c.score || 0)}`} from attempt ${c.attempt}.`));
  }
  return { task, el, raw, answer, setError, showResult, showCredit };
}
