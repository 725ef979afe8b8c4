// The model editor page (#/model/...): palette, diagram, the selected component's form and
// equations, the experiment, Check / Save / Run / Submit, and the run's plots and animation.
//   #/model/assignment/:id                 a student's own model (staff: the starting model)
//   #/model/assignment/:id/starting|reference   the teacher edits the assignment's models
//   #/model/assignment/:id/student/:user   the teacher reads a student's saved model
//   #/model/sandbox                        anyone, kept in this browser, ungraded
import { h, append, clear, saveFile } from "../dom.js";
import { api, getLab, items } from "../api.js";
import { fmt, fmtScore, humanize } from "../format.js";
import { parseNumber } from "../forms.js";
import { renderInline } from "../markdown.js";
import { onLeave, navigate } from "../router.js";
import { isStaff, session } from "../session.js";
import { createEditorModel, errorTarget, emptyDocument, normalise } from "./model.js";
import { createCanvas, freeSpot, BOX } from "./canvas.js";
import { createInspector } from "./inspector.js";
import { glyphIcon } from "./icons.js";
import { showRun } from "./results.js";
import { BUILDER_LAB } from "./links.js";

const SANDBOX_KEY = "vdlab:model:sandbox";
const VALIDATE_AFTER_MS = 700; // a pause in editing this long checks the model on the server

let palettePromise = null;
/** The palette (GET /model-documents/components), read once per page life: Map type -> entry. */
function loadPalette() {
  if (!palettePromise) {
    palettePromise = api.get("/model-documents/components").then((res) => {
      const list = Array.isArray(res) ? res : items(res).length ? items(res) : res.components || [];
      return new Map(list.map((c) => [c.type, c]));
    });
    palettePromise.catch(() => { palettePromise = null; });
  }
  return palettePromise;
}

/**
 * A saved model: {doc, names}. The answer is {document, names?, ...} (names: every "$name" the document may
 * use, with this user's values) or the bare document; doc is null when none is saved (null or 404).
 */
async function getSaved(path) {
  try {
    const res = await api.get(path);
    if (!res) return { doc: null, names: null };
    const doc = res.document !== undefined ? res.document : res.components ? res : null;
    return { doc, names: Array.isArray(res.names) ? res.names : null };
  } catch (e) {
    if (e.status === 404) return { doc: null, names: null };
    throw e;
  }
}

// ------------------------------------------------------------------------------------ routes

export async function modelSandboxView() {
  const palette = await loadPalette();
  let lab = null;
  try { lab = await getLab(BUILDER_LAB); } catch { /* the builder lab may be absent: plain numbers only */ }
  let doc = null;
  try { doc = JSON.parse(localStorage.getItem(SANDBOX_KEY) || "null"); } catch { doc = null; }
  return editorPage({
    title: "Model editor (sandbox)", crumbs: [h("a", { href: "#/sandbox" }, "Sandbox"), " / Model editor"],
    note: "Build any driveline from the library and run it with the lab's default parameters. Kept in this browser only; nothing here is graded.",
    palette, params: (lab && lab.parameters) || [], doc: doc || emptyDocument("My driveline"),
    save: async (d) => { localStorage.setItem(SANDBOX_KEY, JSON.stringify(d)); return "Saved in this browser."; },
    run: { assignment: null },
  });
}

export async function modelAssignmentView({ id, which, user }) {
  const assignment = await api.get(`/assignments/${id}`);
  const palette = await loadPalette();
  const base = `#/model/assignment/${id}`;
  const crumbs = [h("a", { href: "#/courses" }, "Courses"), " / ", h("a", { href: `#/assignments/${id}` }, assignment.title), " / Model"];
  // the course's teachers get the starting / reference models and the students' models (as the lab page)
  const teaches = isStaff() && ["teacher", "admin", undefined].includes(assignment.my_role);
  if (teaches) return teacherPage({ id, which: which === "reference" ? "reference" : "starting", user, assignment, palette, base, crumbs });
  // a student has one model here (any further part of the address is ignored)
  const me = await api.get(`/assignments/${id}/me`);
  const saved = await getSaved(`/assignments/${id}/model`); // the starting model until the student saves one
  const doc = saved.doc;
  const tasks = (me.tasks || []).filter((t) => t.kind === "model");
  return editorPage({
    title: `${assignment.title}: my model`, crumbs,
    note: doc ? null : "Start by dragging components from the library onto the diagram (or press a library button to add one).",
    palette, params: saved.names || me.parameters || [], doc: doc || emptyDocument(assignment.title),
    save: async (d) => { await api.put(`/assignments/${id}/model`, { document: d }); return "Saved."; },
    draftKey: `vdlab:model-draft:${id}:${session.user ? session.user.id : "me"}`,
    run: { assignment: Number(id) }, assignmentId: Number(id), tasks, me,
  });
}

async function teacherPage({ id, which, user, assignment, palette, base, crumbs }) {
  let lab = null;
  try { lab = await getLab(assignment.lab || assignment.lab_id); } catch { /* parameters only offered by name */ }
  let students = [];
  try { students = ((await api.get(`/assignments/${id}/gradebook`)).rows || []).map((r) => r.student); } catch { /* no roster yet */ }
  const switcher = h("nav.subnav.model-switch", { "aria-label": "Which model" },
    h("a", { href: `${base}/starting`, "aria-current": which === "starting" && !user ? "page" : null }, "Starting model"),
    h("a", { href: `${base}/reference`, "aria-current": which === "reference" && !user ? "page" : null }, "Reference model"));
  const pick = h("select", { id: "model-student", dataset: { testid: "student-picker" } },
    h("option", { value: "" }, "A student's saved model…"),
    students.map((s) => h("option", { value: s.id, selected: String(s.id) === String(user) }, s.name || s.username)));
  pick.addEventListener("change", () => { if (pick.value) navigate(`${base}/student/${pick.value}`); });
  append(switcher, h("label.visually-hidden", { for: "model-student" }, "A student's saved model"), pick);
  const params = (lab && lab.parameters) || [];
  if (user) {
    const { doc } = await getSaved(`/assignments/${id}/models/${user}`);
    const who = students.find((s) => String(s.id) === String(user));
    return editorPage({
      title: `${assignment.title}: ${who ? who.name || who.username : `student ${user}`}'s model`, crumbs, switcher, readonly: true,
      note: doc ? "Read-only: the student's last saved model. Run uses the lab's default parameters." : "This student has not saved a model yet.",
      palette, params, doc: doc || emptyDocument(), run: { assignment: null },
    });
  }
  const path = which === "reference" ? "reference-model" : "starting-model";
  const { doc, names } = await getSaved(`/assignments/${id}/${path}`);
  return editorPage({
    title: `${assignment.title}: ${which === "reference" ? "reference" : "starting"} model`, crumbs, switcher,
    note: which === "reference" ? "Model answers are graded against what this model does, with each student's parameters. Use $names for the students' parameters."
      : "Students start from this model. Use $names for the students' own parameters.",
    palette, params: names || params, doc: doc || emptyDocument(assignment.title),
    save: async (d) => { await api.put(`/assignments/${id}/${path}`, { document: d }); return `${humanize(which)} model saved.`; },
    draftKey: `vdlab:model-draft:${id}:${path}:${session.user ? session.user.id : "me"}`,
    run: { assignment: null },
  });
}

// ------------------------------------------------------------------------------------ the page

function editorPage(cfg) {
  const { palette, readonly = false } = cfg;
  const model = createEditorModel(cfg.doc);
  const status = h("p.status.editor-status", { role: "status", "aria-live": "polite", dataset: { testid: "editor-status" } });
  const announce = (text) => { status.textContent = text; };
  const saveState = h("span.save-state", { dataset: { testid: "save-state" } });
  const errorsBox = h("div.model-errors", { dataset: { testid: "model-errors" } });
  const runHost = h("div.model-results", { dataset: { testid: "model-results" } });
  const submitHost = h("div.model-submit");
  let errors = [];          // [{target, message, field}] from the last check
  let results = null;
  let left = false;
  onLeave(() => {
    left = true;
    if (results) results.destroy();
    clearTimeout(validateTimer);
    canvas.destroy();
    if (cfg.draftKey && model.dirty && !readonly) try { localStorage.setItem(cfg.draftKey, JSON.stringify(model.doc)); } catch { /* storage off */ }
  });

  // ---- diagram and form
  const canvasHost = h("div.canvas-box");
  const inspectorHost = h("section.card.inspector", { "aria-label": "Component" });
  const paramErrorsOf = (name) => {
    const i = model.doc.components.findIndex((c) => c.name === name);
    return errors.filter((e) => e.target.component === i && e.target.parameter).map((e) => ({ parameter: e.target.parameter, message: e.message }));
  };
  const canvas = createCanvas(canvasHost, {
    model, palette, readonly, announce,
    onSelect: (name) => inspector.show(name),
    onOpen: (name) => { inspector.show(name); inspector.focusFirst(); },
  });
  const inspector = createInspector(inspectorHost, {
    model, palette, readonly, params: cfg.params, errorsOf: (n) => canvas.componentErrors(n), paramErrorsOf,
    onRename: (next) => { canvas.select(next, { quiet: true }); },
  });
  inspector.show(null);
  // Escape in the form goes back to the component on the diagram (where Enter opened it)
  inspectorHost.addEventListener("keydown", (ev) => {
    if (ev.key === "Escape" && inspector.current) { ev.preventDefault(); canvas.focusComponent(inspector.current); }
  });

  // ---- the palette: press a button to add (keyboard), or drag it onto the diagram
  const paletteEl = h("section.card.palette", { "aria-label": "Component library" }, h("h2", "Library"),
    readonly ? h("p.hint", "Read-only.") : h("p.hint", "Drag onto the diagram, or press to add."),
    h("ul.palette-list", [...palette.values()].map((spec) => h("li", paletteButton(spec)))));
  function addComponent(spec, x, y) {
    const name = model.add(spec, x, y);
    canvas.select(name);
    canvas.focusComponent(name);
    announce(`${spec.title || spec.type} ${name} added. Enter: its parameters; arrow keys move it; Tab reaches its flanges.`);
  }
  function paletteButton(spec) {
    const b = h("button.palette-item", { type: "button", disabled: readonly, title: spec.doc || spec.type, "aria-label": `Add ${spec.title || spec.type}`, dataset: { type: spec.type, testid: `palette-${spec.type}` } },
      glyphIcon(spec), h("span", spec.title || spec.type));
    let drag = null;
    let draggedAt = 0;
    b.addEventListener("pointerdown", (ev) => {
      if (ev.button !== 0 || readonly) return;
      drag = { x: ev.clientX, y: ev.clientY, moved: false, ghost: null, id: ev.pointerId };
      b.setPointerCapture(ev.pointerId);
    });
    b.addEventListener("pointermove", (ev) => {
      if (!drag || ev.pointerId !== drag.id) return;
      if (!drag.moved && Math.hypot(ev.clientX - drag.x, ev.clientY - drag.y) < 5) return;
      if (!drag.moved) {
        drag.moved = true;
        drag.ghost = h("div.palette-ghost", { "aria-hidden": "true" }, glyphIcon(spec, 64));
        document.body.append(drag.ghost);
      }
      drag.ghost.style.left = `${ev.clientX - 32}px`;
      drag.ghost.style.top = `${ev.clientY - 22}px`;
    });
    const end = (ev, drop) => {
      if (!drag || ev.pointerId !== drag.id) return;
      const d = drag;
      drag = null;
      if (d.ghost) d.ghost.remove();
      if (!d.moved) return; // a press: the click handler adds it
      draggedAt = Date.now(); // the click that follows this drag is not a press
      const r = canvas.el.getBoundingClientRect();
      if (!drop || ev.clientX < r.left || ev.clientX > r.right || ev.clientY < r.top || ev.clientY > r.bottom) { announce("Drop the component on the diagram."); return; }
      const p = canvas.clientToModel(ev.clientX, ev.clientY);
      addComponent(spec, Math.max(0, p.x - BOX.w / 2), Math.max(0, p.y - BOX.h / 2));
    };
    b.addEventListener("pointerup", (ev) => end(ev, true));
    b.addEventListener("pointercancel", (ev) => end(ev, false));
    b.addEventListener("click", () => {
      if (Date.now() - draggedAt < 600) { draggedAt = 0; return; }
      const p = freeSpot(model.doc);
      addComponent(spec, p.x, p.y);
    });
    return b;
  }

  // ---- experiment and name
  const expFields = h("div.form-grid.experiment-fields");
  function experimentForm() {
    clear(expFields);
    const field = (key, label, unit, get, set) => {
      const id = `exp-${key}`;
      const err = h("span.field-error", { role: "alert" });
      const input = h("input", { id, type: "text", value: get(), readonly, autocomplete: "off", dataset: { testid: id } });
      input.addEventListener("change", () => {
        const r = set(input.value.trim());
        err.textContent = r || "";
        input.toggleAttribute("aria-invalid", !!r);
      });
      return h("div.field", h("label", { for: id }, label), unit ? h("div.input-unit", input, h("span.unit", unit)) : input, err);
    };
    const num = (key) => (text) => {
      const v = parseNumber(text);
      if (!(v > 0)) return "a positive number";
      model.setExperiment(key, v);
      return null;
    };
    const ex = model.doc.experiment;
    append(expFields,
      field("name", "Model name", null, () => model.doc.name || "", (t) => { model.setName(t); return null; }),
      field("stop_time", "Stop time", "s", () => fmt(ex.stop_time, 8), num("stop_time")),
      field("interval", "Output interval", "s", () => fmt(ex.interval, 8), num("interval")),
      field("tolerance", "Tolerance", "–", () => fmt(ex.tolerance, 8), num("tolerance")));
  }
  experimentForm();

  // ---- toolbar
  const btn = (text, testid, onclick, cls = "btn") => {
    const b = h(`button.${cls.split(" ").join(".")}`, { type: "button", dataset: { testid } }, text);
    b.addEventListener("click", onclick);
    return b;
  };
  const undoBtn = btn("↶ Undo", "undo", () => model.undo());
  const redoBtn = btn("↷ Redo", "redo", () => model.redo());
  const checkBtn = btn("Check", "check-model", () => validate(true));
  const saveBtn = cfg.save && !readonly ? btn("Save", "save-model", () => save()) : null;
  const runBtn = btn("Run", "run-model", () => run(), "btn primary");
  // Modelica source out (a .mo file of Modelica.Mechanics.Rotational classes) and the same subset back in
  const exportBtn = btn("Export .mo", "export-modelica", () => exportModelica(), "btn ghost");
  const fileInput = h("input", { type: "file", accept: ".mo,text/plain", hidden: true, "aria-label": "Modelica file to import", dataset: { testid: "import-file" } });
  const importBtn = readonly ? null : btn("Import .mo", "import-modelica", () => fileInput.click(), "btn ghost");
  fileInput.addEventListener("change", async () => {
    const file = fileInput.files && fileInput.files[0];
    fileInput.value = "";
    if (file) await importModelica(await file.text());
  });
  undoBtn.setAttribute("aria-keyshortcuts", "Control+Z");
  redoBtn.setAttribute("aria-keyshortcuts", "Control+Y");
  const toolbar = h("div.editor-toolbar", { role: "toolbar", "aria-label": "Model" },
    readonly ? null : [undoBtn, redoBtn], checkBtn, saveBtn, runBtn, exportBtn, importBtn, fileInput, saveState);
  function busy(b, on) { if (!b) return; if (on) b.setAttribute("aria-disabled", "true"); else b.removeAttribute("aria-disabled"); }
  const isBusy = (b) => b && b.getAttribute("aria-disabled") === "true";
  function updateToolbar() {
    undoBtn.disabled = !model.canUndo;
    redoBtn.disabled = !model.canRedo;
    saveState.textContent = readonly ? "" : model.dirty ? "Unsaved changes" : "";
  }

  // ---- check (validate) and errors shown where they point
  let validateTimer = 0;
  let validateSeq = 0;
  function showErrors(list, message) {
    errors = list;
    canvas.setErrors(errors);
    clear(errorsBox);
    if (inspector.current) refreshInspector();
    if (!list.length && !message) return;
    const comps = model.doc.components;
    append(errorsBox, h("div.notice.warning", { role: "alert" }, h("p", h("strong", message || "The model has problems:")),
      list.length ? h("ul", list.map((e) => {
        const c = e.target.component !== undefined ? comps[e.target.component] : null;
        const conn = e.target.connection !== undefined ? model.doc.connections[e.target.connection] : null;
        const where = c ? `${c.name}${e.target.parameter ? `.${e.target.parameter}` : ""}` : conn ? `connection ${conn.join(" – ")}` : e.field || "model";
        const li = h("li", { dataset: { testid: "model-error" } }, c ? h("a", { href: "#", onclick: (ev) => { ev.preventDefault(); canvas.select(c.name); canvas.focusComponent(c.name); } }, where) : h("strong", where), `: ${e.message}`);
        return li;
      })) : null));
  }
  function errorsFrom(e) {
    return (e.fields || []).map((f) => ({ field: f.field, target: errorTarget(f.field), message: f.message }));
  }
  async function validate(explicit) {
    clearTimeout(validateTimer);
    const seq = ++validateSeq;
    if (!model.doc.components.length) { showErrors([]); if (explicit) announce("The diagram is empty."); return false; }
    try {
      const res = await api.post("/model-documents/validate", { document: model.doc, assignment: cfg.assignmentId || null });
      if (seq !== validateSeq || left) return true;
      showErrors([]);
      if (explicit) announce(`The model is valid${res && res.outputs ? `: ${res.outputs.length} variable(s) recorded` : ""}.`);
      return true;
    } catch (e) {
      if (seq !== validateSeq || left) return false;
      if (e.status === 422) { showErrors(errorsFrom(e), e.fields.length ? null : e.message); if (explicit) announce("The model has problems: see the list under the diagram."); }
      else if (explicit) showErrors([], e.message);
      return false;
    }
  }
  function scheduleValidate() {
    clearTimeout(validateTimer);
    if (readonly) return;
    validateTimer = setTimeout(() => validate(false), VALIDATE_AFTER_MS);
  }

  async function save() {
    if (!cfg.save || readonly) return true;
    if (isBusy(saveBtn)) return false;
    busy(saveBtn, true);
    try {
      const doc = model.doc;
      const text = await cfg.save(doc);
      model.markSaved();
      dropDraft();
      announce(text);
      return true;
    } catch (e) {
      if (e.status === 422) showErrors(errorsFrom(e), e.fields.length ? "Not saved: the model has problems." : `Not saved: ${e.message}`);
      else announce(`Not saved: ${e.message}`);
      return false;
    } finally { busy(saveBtn, false); }
  }

  async function exportModelica() {
    try {
      const text = await api.post("/model-documents/modelica", { document: model.doc, ...(cfg.assignmentId ? { assignment: cfg.assignmentId } : {}) });
      const name = String(model.doc.name || "Model").replace(/[^A-Za-z0-9_]+/g, "_").replace(/^(?=\d)/, "M") || "Model";
      saveFile(`${name}.mo`, text, "text/x-modelica");
      announce(`${name}.mo downloaded.`);
    } catch (e) {
      if (e.status === 422) showErrors(errorsFrom(e), e.fields.length ? "Not exported: the model has problems." : `Not exported: ${e.message}`);
      else announce(`Not exported: ${e.message}`);
    }
  }
  async function importModelica(source) {
    try {
      const doc = await api.post("/model-documents/from-modelica", { source });
      const next = normalise(doc);
      model.commit((d) => { for (const k of Object.keys(d)) delete d[k]; Object.assign(d, next); }, "import"); // one undo step
      canvas.select(null);
      experimentForm();
      announce(`Imported ${next.components.length} component(s) from Modelica; Ctrl+Z undoes the import.`);
    } catch (e) {
      if (e.status === 422) showErrors([], `Not imported: ${(e.fields || []).map((f) => `${f.field.replace(/^source\./, "")}: ${f.message}`).join("; ") || e.message}`);
      else announce(`Not imported: ${e.message}`);
    }
  }

  // ---- run
  async function run() {
    if (isBusy(runBtn)) return;
    busy(runBtn, true);
    announce("Running…");
    try {
      if (cfg.save && !readonly && model.dirty && !(await save())) return;
      announce("Running…");
      const doc = JSON.parse(JSON.stringify(model.doc));
      const body = { lab: BUILDER_LAB, experiment: "simulate", inputs: { model: doc }, assignment: cfg.run.assignment };
      if (!cfg.run.assignment) body.parameters = {};
      let r = await api.post("/runs?wait=30", body);
      while (r.status === "queued" || r.status === "running") {
        announce(`Run #${r.id}: ${r.status === "queued" ? "waiting for a worker…" : "running…"}`);
        await new Promise((res) => setTimeout(res, 300));
        if (left) return;
        r = await api.get(`/runs/${r.id}`);
      }
      if (r.status !== "done") { announce(`Run #${r.id} ${r.status}: ${r.error || "no result"}`); return; }
      const data = await api.get(`/runs/${r.id}/data?max_points=6000`);
      if (left) return;
      showErrors([]);
      if (results) results.destroy();
      results = showRun(runHost, { run: r, data, doc });
      await results.ready;
      announce(`Run #${r.id} done${r.cached ? " (from cache)" : ""}.`);
    } catch (e) {
      if (e.status === 422) { showErrors(errorsFrom(e).map((x) => ({ ...x, target: errorTarget(String(x.field).replace(/^inputs\.model\./, "document.")) })), e.fields.length ? "The model cannot run:" : `The model cannot run: ${e.message}`); announce("The model cannot run: see the problems listed."); }
      else announce(`Run failed: ${e.message}`);
    } finally { busy(runBtn, false); }
  }

  // ---- model answers (tasks of kind "model")
  if (cfg.tasks && cfg.tasks.length) append(submitHost, ...cfg.tasks.map((task) => submitCard(task)));
  function submitCard(task) {
    const fb = h("div.feedback", { "aria-live": "polite", dataset: { testid: `model-feedback-${task.id}` } });
    const card = h("section.card.task.model-task", { dataset: { task: task.id } },
      h("h2", "Model answer"), renderInline(h("p"), task.prompt || task.id), task.hint ? renderInline(h("p.hint"), `Hint: ${task.hint}`) : null);
    const last = (cfg.me.submissions || []).slice().sort((a, b) => b.attempt - a.attempt)[0];
    const b = btn("Submit this model as my answer", `submit-model-${task.id}`, async () => {
      if (isBusy(b)) return;
      busy(b, true);
      try {
        if (!(await save())) return;
        const sub = await api.post(`/assignments/${cfg.assignmentId}/submissions`, { answers: { [task.id]: model.doc } });
        showResult((sub.results || {})[task.id], sub);
        cfg.me.attempts_left = sub.attempts_left;
        if (sub.attempts_left === 0) b.disabled = true;
      } catch (e) {
        if (e.status === 422 && e.fields.length) showErrors(errorsFrom(e).map((x) => ({ ...x, target: errorTarget(String(x.field).replace(new RegExp(`^answers\\.${task.id}\\.`), "document.")) })), "Not submitted (no attempt used):");
        else append(clear(fb), h("p.error", e.message));
      } finally { busy(b, false); }
    }, "btn primary");
    if (cfg.me.attempts_left === 0) b.disabled = true;
    function showResult(r, sub) {
      clear(fb);
      card.classList.remove("correct", "wrong");
      if (!r) return;
      card.classList.add(r.correct ? "correct" : "wrong");
      const lines = Array.isArray(r.feedback) ? r.feedback : r.feedback && r.feedback !== "correct" ? String(r.feedback).split("\n") : [];
      append(fb, h("p.verdict", r.correct ? "✔ correct" : "✘ not yet", !r.correct && r.score > 0 ? ` (partial ${fmtScore(r.score)})` : "", sub ? ` — attempt ${sub.attempt}` : " — last attempt"),
        lines.length ? h("ul.feedback-lines", { dataset: { testid: "feedback-lines" } }, lines.map((l) => h("li", typeof l === "string" ? l : l.message || JSON.stringify(l)))) : null,
        (r.hints || []).length ? h("ul.hints", r.hints.map((x) => h("li", x))) : null,
        (r.checks || []).length ? h("ul.checks", r.checks.map((c) => h("li", { class: c.passed ? "ok" : "bad" }, c.passed ? "✔ " : "✘ ", h("strong", c.name), c.detail ? ` — ${c.detail}` : ""))) : null,
        sub ? h("p.muted", `Score ${fmtScore(sub.score)} · best ${fmtScore(sub.best_score)}${sub.attempts_left === null || sub.attempts_left === undefined ? "" : ` · ${sub.attempts_left} attempt(s) left`}`) : null);
    }
    if (last && last.results && last.results[task.id]) showResult(last.results[task.id], null);
    append(card, h("div.run-row", b, h("span.hint", "Saves the model and uses one attempt.")), fb);
    return card;
  }

  // ---- keyboard: undo / redo anywhere in the editor except in a text field (which has its own)
  const root = h("div.model-editor", { dataset: { testid: "model-editor", readonly: readonly ? "true" : "false" } });
  root.addEventListener("keydown", (ev) => {
    if (readonly || !(ev.ctrlKey || ev.metaKey) || ev.altKey) return;
    const typing = /^(INPUT|TEXTAREA|SELECT)$/.test(ev.target.tagName);
    const k = ev.key.toLowerCase();
    if (typing) return;
    if (k === "z" && !ev.shiftKey) { ev.preventDefault(); if (model.undo()) announce("Undone."); }
    else if (k === "y" || (k === "z" && ev.shiftKey)) { ev.preventDefault(); if (model.redo()) announce("Redone."); }
  });

  function refreshInspector() {
    // after the field's change event the focus may have moved on (Tab): put it back where it went
    setTimeout(() => {
      if (left) return;
      const a = document.activeElement;
      const key = inspectorHost.contains(a) ? a.dataset.testid || (a.id ? `#${a.id}` : null) : null;
      inspector.show(inspector.current && model.component(inspector.current) ? inspector.current : null);
      if (key) {
        const again = key.startsWith("#") ? null : inspectorHost.querySelector(`[data-testid="${CSS.escape(key)}"]`);
        if (again) again.focus();
      }
    }, 0);
  }

  // The server keeps only a valid model (a PUT is checked): what is being built meanwhile is kept as a
  // draft in this browser, offered back on the next visit, dropped once saved.
  let draftTimer = 0;
  function keepDraft() {
    if (!cfg.draftKey) return;
    clearTimeout(draftTimer);
    draftTimer = setTimeout(() => {
      try { if (model.dirty) localStorage.setItem(cfg.draftKey, JSON.stringify(model.doc)); } catch { /* storage full or off */ }
    }, 300);
  }
  function dropDraft() {
    clearTimeout(draftTimer);
    try { if (cfg.draftKey) localStorage.removeItem(cfg.draftKey); } catch { /* storage blocked: no draft was kept */ }
  }
  function draftOffer() {
    if (!cfg.draftKey || readonly) return null;
    let draft = null;
    try { draft = JSON.parse(localStorage.getItem(cfg.draftKey) || "null"); } catch { draft = null; }
    if (!draft || JSON.stringify(draft) === JSON.stringify(model.doc)) return null;
    const box = h("div.notice.warning", { dataset: { testid: "draft-offer" } },
      h("p", "This browser has a newer, unsaved version of this model."));
    const restore = btn("Restore the unsaved version", "restore-draft", () => {
      model.commit((d) => { for (const k of Object.keys(d)) delete d[k]; Object.assign(d, normalise(draft)); }, "import");
      experimentForm();
      box.remove();
      announce("The unsaved version is back (Ctrl+Z returns to the saved one).");
    }, "btn small");
    const discard = btn("Discard it", "discard-draft", () => { dropDraft(); box.remove(); announce("Unsaved version discarded."); }, "btn small ghost");
    append(box, h("div.actions", restore, discard));
    return box;
  }

  model.listen((doc, reason) => {
    updateToolbar();
    if (reason === "saved") return;
    keepDraft();
    canvas.render();
    if (reason === "undo" || reason === "redo" || reason === "load") {
      if (canvas.selected && !model.component(canvas.selected)) canvas.select(null);
      experimentForm();
    }
    refreshInspector();
    scheduleValidate();
  });
  updateToolbar();

  const head = h("header.lab-head", h("nav.breadcrumb", { "aria-label": "Breadcrumb" }, cfg.crumbs), h("h1", cfg.title),
    cfg.switcher || null, cfg.note ? h("p.notice", cfg.note) : null, draftOffer());
  append(root, head, h("div.editor-grid",
    paletteEl,
    h("section.card.diagram-card", { "aria-label": "Diagram" },
      h("div.card-head", h("h2", "Diagram"), toolbar),
      canvasHost,
      h("p.hint.keys", readonly ? "Tab to a component and press Enter to see its parameters." :
        "Keyboard: Tab to a component; Enter opens its form (Escape comes back), arrow keys move it, Delete removes it. On a flange, Enter starts a connection and Enter on a second flange makes it. Ctrl+Z undoes, Ctrl+Y redoes."),
      status, errorsBox),
    inspectorHost),
  h("section.card.experiment-card", h("h2", "Experiment"), expFields), submitHost, runHost);
  if (model.doc.components.length && !readonly) scheduleValidate();
  return root;
}
