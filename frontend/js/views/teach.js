// Teacher pages: create / edit an assignment, parameter sets, gradebook, view as a student.
import { h, append, clear, uniqueId } from "../dom.js";
import { api, getLab, items } from "../api.js";
import { dueText, fmt, fmtDate, fmtScore, humanize, unitLabel, unitText } from "../format.js";
import { navigate } from "../router.js";
import { parseNumber, symbolNode, boundsText, paramForm } from "../forms.js";
import { renderInline } from "../markdown.js";
import { teacherNotes } from "./lab.js";
import { gradeCell, plainPrompt, taskHeader, taskLegend } from "./gradecells.js";
import { analyticsView } from "./analytics.js";
import { downloadLink } from "../download.js";

const courseCodes = new Map();

function crumbs(course, assignment, here) {
  // The course link reads as the course's code, as on the course page (filled in when known).
  let courseLink = null;
  if (course) {
    courseLink = h("a", { href: `#/courses/${course}` }, "Course");
    if (!courseCodes.has(course)) courseCodes.set(course, api.get(`/courses/${course}`).then((c) => c.code || c.title, () => null));
    courseCodes.get(course).then((code) => { if (code) courseLink.textContent = code; });
  }
  return h("nav.breadcrumb", { "aria-label": "Breadcrumb" },
    h("a", { href: "#/courses" }, "Courses"), " / ",
    courseLink ? [courseLink, " / "] : null,
    assignment ? [h("span", assignment.title), " / "] : null, here);
}

function teacherTabs(id, current) {
  const links = [["edit", "Settings"], ["parameters", "Parameter sets"], ["gradebook", "Gradebook"], ["analytics", "Class analytics"], ["audit", "Audit log"]];
  return h("nav.subnav", { "aria-label": "Assignment" }, links.map(([k, t]) =>
    h("a", { href: `#/teach/assignments/${id}/${k}`, "aria-current": k === current ? "page" : null }, t)));
}

function toLocalInput(iso) {
  if (!iso) return "";
  const d = new Date(iso);
  const pad = (n) => String(n).padStart(2, "0");
  return `${d.getFullYear()}-${pad(d.getMonth() + 1)}-${pad(d.getDate())}T${pad(d.getHours())}:${pad(d.getMinutes())}`;
}

// ------------------------------------------------------------------------ assignment form

// the assignment's feedback and scoring policies (backend/grading.py FEEDBACK_POLICIES, SCORING_POLICIES)
const FEEDBACK_CHOICES = [["correct", "Correct or not"], ["direction", "Correct or not, and too high / too low"], ["distance", "Also how far off (in %)"]];
const SCORING_CHOICES = [["best_per_task", "Best result per task"], ["best_attempt", "Best single attempt"]];
const SCORING_LABEL = Object.fromEntries(SCORING_CHOICES);

function policySelect(id, choices, current) {
  return h("select", { id }, choices.map(([v, t]) => h("option", { value: v, selected: v === current }, t)));
}

export async function assignmentEditView({ course, id }) {
  const existing = id ? await api.get(`/assignments/${id}`) : null;
  const courseId = course || (existing && existing.course_id);
  const labs = items(await api.get("/labs"));
  const page = h("section",
    crumbs(courseId, existing, existing ? "Settings" : "New assignment"),
    h("h1", existing ? `Edit: ${existing.title}` : "New assignment"));
  if (existing) append(page, teacherTabs(id, "edit"));
  if (!labs.length) { append(page, h("p.empty", "No labs are installed.")); return page; }
  const f = {
    lab: h("select", { id: "as-lab", disabled: !!existing }, labs.map((l) => h("option", { value: l.id, selected: existing && (existing.lab || existing.lab_id) === l.id }, l.title))),
    title: h("input", { id: "as-title", value: existing ? existing.title : "" }),
    description: h("textarea", { id: "as-description", rows: 3 }, existing ? existing.description || "" : ""),
    due: h("input", { id: "as-due", type: "datetime-local", value: existing ? toLocalInput(existing.due_at) : "" }),
    attempts: h("input", { id: "as-attempts", type: "number", min: 1, step: 1, inputmode: "numeric", value: existing && existing.max_attempts != null ? existing.max_attempts : "" }),
    feedback: policySelect("as-feedback", FEEDBACK_CHOICES, existing ? existing.feedback : "direction"),
    scoring: policySelect("as-scoring", SCORING_CHOICES, existing ? existing.scoring : "best_per_task"),
  };
  const errs = Object.fromEntries(Object.keys(f).map((k) => [k, h("span.field-error", { role: "alert" })]));
  const paramsHost = h("div");
  const tolHost = h("div");
  const err = h("p.error", { role: "alert" });
  const field = (k, label, hint, cls) => h("div.field", { class: cls || null }, h("label", { for: f[k].id }, label), f[k], hint ? h("span.hint", hint) : null, errs[k]);
  const form = h("form.card", { novalidate: true, dataset: { testid: "assignment-form" } },
    h("div.form-grid",
      field("lab", "Lab", existing ? "The lab of an assignment cannot change." : null, "wide"),
      field("title", "Title", null, "wide"),
      field("due", "Due (your local time)", "Empty: no due date."),
      field("attempts", "Maximum attempts", "Empty: unlimited."),
      field("feedback", "Feedback on a wrong answer", "“How far off” lets a student work the answer out in two attempts."),
      field("scoring", "Score from several attempts", "Best per task: each task counts with its best result over all attempts.")),
    field("description", "Description for the students"),
    h("h2", "Parameters"),
    h("p.hint", "Per parameter: the lab's own range, one fixed value for everyone, or your own range (low, high, step) to draw each student's value from."),
    paramsHost,
    h("h2", "Tolerances"),
    h("p.hint", "A numeric answer is correct when |answer − reference| ≤ max(atol, rtol·|reference|). Empty: the lab's default."),
    tolHost,
    err,
    h("div.actions", h("button.btn.primary", { type: "submit" }, existing ? "Save changes" : "Create assignment")));
  append(page, form);
  let rows = [];
  let tols = [];
  async function buildForLab(labId) {
    const lab = await getLab(labId);
    if (!f.title.value) f.title.value = lab.title;
    const overrides = (existing && existing.parameter_overrides) || {};
    rows = (lab.parameters || []).map((p) => paramOverrideRow(p, overrides[p.name]));
    const notes = page.querySelector(".teacher-notes"); // the notes of the lab chosen before
    if (notes) notes.remove();
    const note = teacherNotes(lab);
    if (note) form.before(note);
    append(clear(paramsHost), h("div.table-wrap", h("table.data.overrides",
      h("thead", h("tr", ["Parameter", "Mode", "Value / low", "High", "Step", "Unit"].map((t) => h("th", { scope: "col" }, t)))),
      h("tbody", rows.map((r) => r.el)))));
    const tolerances = (existing && existing.tolerances) || {};
    tols = (lab.tasks || []).map((t) => toleranceRow(t, tolerances[t.id]));
    append(clear(tolHost), tols.length ? h("div.table-wrap", h("table.data",
      h("thead", h("tr", ["Task", "rtol (relative)", "atol (absolute)"].map((t) => h("th", { scope: "col" }, t)))),
      h("tbody", tols.map((r) => r.el)))) : h("p.empty", "This lab has no tasks."));
  }
  f.lab.addEventListener("change", () => buildForLab(f.lab.value));
  await buildForLab(f.lab.value);
  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    err.textContent = "";
    Object.values(errs).forEach((e) => { e.textContent = ""; });
    const overrides = {};
    let bad = false;
    for (const r of rows) { const v = r.read(); if (v.error) bad = true; else if (v.value !== undefined) overrides[r.name] = v.value; }
    const tolerances = {};
    for (const t of tols) { const v = t.read(); if (v.error) bad = true; else if (v.value) tolerances[t.id] = v.value; }
    if (!f.title.value.trim()) { errs.title.textContent = "required"; bad = true; }
    const attempts = f.attempts.value.trim() === "" ? null : Number(f.attempts.value);
    if (attempts !== null && (!Number.isInteger(attempts) || attempts < 1)) { errs.attempts.textContent = "a whole number ≥ 1, or empty"; bad = true; }
    if (bad) { err.textContent = "Fix the fields marked in red."; return; }
    const body = {
      title: f.title.value.trim(), description: f.description.value,
      due_at: f.due.value ? new Date(f.due.value).toISOString() : null,
      max_attempts: attempts, feedback: f.feedback.value, scoring: f.scoring.value, tolerances, parameter_overrides: overrides,
    };
    try {
      let a;
      if (existing) a = await api.patch(`/assignments/${id}`, body);
      else a = await api.post(`/courses/${courseId}/assignments`, { lab: f.lab.value, ...body });
      navigate(existing ? `#/teach/assignments/${a.id || id}/edit` : `#/teach/assignments/${a.id}/parameters`);
      if (existing) err.textContent = "";
    } catch (e) {
      const rest = [];
      for (const fe of e.fields || []) {
        const [head, name] = fe.field.split(".");
        const r = rows.find((x) => x.name === name) || tols.find((x) => x.id === name);
        if ((head === "parameter_overrides" || head === "tolerances") && r) r.setError(fe.message);
        else if (errs[{ due_at: "due", max_attempts: "attempts" }[head] || head]) errs[{ due_at: "due", max_attempts: "attempts" }[head] || head].textContent = fe.message;
        else rest.push(`${fe.field}: ${fe.message}`);
      }
      err.textContent = rest.length || !e.fields.length ? [e.message, ...rest].join(" ") : "Fix the fields marked in red.";
    }
  });
  return page;
}

function numInput(id, value, label) {
  return h("input", { id, type: "text", inputmode: "decimal", value: value ?? "", "aria-label": label, size: 8 });
}

function paramOverrideRow(p, current) {
  const base = uniqueId(`ov-${p.name}`);
  const mode = h("select", { id: `${base}-mode`, "aria-label": `${humanize(p.name)}: mode` },
    h("option", { value: "default" }, p.gen ? `lab range (${fmt(p.gen.low)}–${fmt(p.gen.high)})` : `lab default (${p.default === undefined || p.default === null ? "hidden" : fmt(p.default)})`),
    h("option", { value: "fixed" }, "fixed value"),
    h("option", { value: "range" }, "range"));
  const isRange = current && typeof current === "object";
  mode.value = current === undefined || current === null ? "default" : isRange ? "range" : "fixed";
  const lowOrValue = numInput(`${base}-v`, isRange ? current.low : current ?? "", `${humanize(p.name)}: value or low`);
  const high = numInput(`${base}-hi`, isRange ? current.high : "", `${humanize(p.name)}: high`);
  const step = numInput(`${base}-st`, isRange ? current.step : "", `${humanize(p.name)}: step`);
  const err = h("span.field-error", { role: "alert" });
  // Only the fields the mode uses are shown: none for the lab's range, one value when fixed, low,
  // high and step for an own range (the step then starts from the lab's step).
  const sync = () => {
    const m = mode.value;
    lowOrValue.disabled = lowOrValue.hidden = m === "default";
    high.disabled = step.disabled = high.hidden = step.hidden = m !== "range";
    if (m === "range" && step.value === "" && p.gen) step.value = fmt(p.gen.step, 6);
    lowOrValue.placeholder = m === "range" ? "low" : m === "fixed" ? "value" : "";
  };
  mode.addEventListener("change", sync);
  sync();
  const bool = p.type === "boolean";
  const el = h("tr", { dataset: { param: p.name } },
    h("th", { scope: "row" }, humanize(p.name), p.symbol ? [" ", symbolNode(p.symbol)] : null, p.hidden ? h("span.tag", "hidden") : null, p.teacher_set ? h("span.tag", "exercise") : null,
      h("div.hint", boundsText(p))),
    h("td", { dataset: { label: "Mode" } }, mode), h("td", { dataset: { label: "Value / low" } }, lowOrValue, err),
    h("td", { dataset: { label: "High" } }, high), h("td", { dataset: { label: "Step" } }, step),
    h("td.unit", { dataset: { label: "Unit" } }, unitLabel(p.unit)));
  if (bool || p.enum) { high.remove(); step.remove(); mode.options[2].disabled = true; }
  function setError(m) { err.textContent = m || ""; }
  function read() {
    setError("");
    const m = mode.value;
    if (m === "default") return { value: undefined };
    const parse = (inp, what) => {
      const v = parseNumber(inp.value);
      if (Number.isNaN(v)) { setError(`${what}: enter a number`); return null; }
      return v;
    };
    if (m === "fixed") {
      if (bool) return { value: /^(1|true|yes|on)$/i.test(lowOrValue.value.trim()) };
      if (p.enum) return { value: lowOrValue.value.trim() };
      const v = parse(lowOrValue, "value");
      return v === null ? { error: true } : { value: v };
    }
    const lo = parse(lowOrValue, "low"); if (lo === null) return { error: true };
    const hi = parse(high, "high"); if (hi === null) return { error: true };
    const st = parse(step, "step"); if (st === null) return { error: true };
    if (hi < lo) { setError("high must be ≥ low"); return { error: true }; }
    if (st <= 0) { setError("step must be > 0"); return { error: true }; }
    return { value: { low: lo, high: hi, step: st } };
  }
  return { el, name: p.name, read, setError };
}

function toleranceRow(t, current) {
  const base = uniqueId(`tol-${t.id}`);
  const rtol = numInput(`${base}-r`, current && current.rtol != null ? current.rtol : "", `${t.id}: rtol`);
  const atol = numInput(`${base}-a`, current && current.atol != null ? current.atol : "", `${t.id}: atol`);
  rtol.placeholder = t.rtol != null ? `default ${fmt(t.rtol)}` : "";
  atol.placeholder = t.atol != null ? `default ${fmt(t.atol)}` : "";
  const err = h("span.field-error", { role: "alert" });
  const label = h("span");
  renderInline(label, t.prompt || t.id);
  const el = h("tr", h("th", { scope: "row" }, h("code", t.id), " ", label), h("td", rtol, " –"), h("td", atol, ` ${unitLabel(t.unit)}`, err));
  return {
    el, id: t.id,
    setError(m) { err.textContent = m || ""; },
    read() {
      err.textContent = "";
      const out = {};
      for (const [k, inp] of [["rtol", rtol], ["atol", atol]]) {
        if (inp.value.trim() === "") continue;
        const v = parseNumber(inp.value);
        if (Number.isNaN(v) || v < 0) { err.textContent = `${k}: a number ≥ 0`; return { error: true }; }
        out[k] = v;
      }
      return { value: Object.keys(out).length ? out : null };
    },
  };
}

// ------------------------------------------------------------------------ parameter sets

function setsOf(result) {
  // GET /assignments/{id}/parameters: a list (or {items}) of {student, values, reference_answers}.
  const list = items(result).length ? items(result) : (result && (result.sets || result.parameter_sets)) || [];
  return list.map((s) => ({
    student: s.student || { id: s.student_id, username: s.username || String(s.student_id), name: s.name || "" },
    values: s.values || s.parameters || {},
    answers: s.reference_answers || s.answers || {},
    source: s.source || "",
    raw: s,
  }));
}

/**
 * Edit one student's parameter values by hand (PUT /assignments/{id}/parameters/{student}).
 * Errors of the server (422, fields "values.<name>") are shown next to their field. onSaved(set)
 * gets the stored set with its new reference answers.
 */
export function parameterEditor(assignmentId, lab, set, { onSaved, onCancel } = {}) {
  const who = set.student.name || set.student.username;
  const form = paramForm(lab.parameters || [], { values: set.values, prefix: "values" });
  const err = h("p.error", { role: "alert" });
  const status = h("p.status", { role: "status", "aria-live": "polite" });
  const save = h("button.btn.primary", { type: "submit", dataset: { testid: "save-parameters" } }, "Save values");
  const headingId = uniqueId("edit-h");
  const el = h("form.card.param-editor", { novalidate: true, "aria-labelledby": headingId, dataset: { testid: "parameter-editor", student: set.student.username } },
    h("h2", { id: headingId, tabindex: "-1" }, `Edit parameters: ${who}`),
    h("p.hint", "Values set by hand replace this student's drawn set (recorded in the audit log). Reference answers are recomputed. Hidden parameters are marked."),
    form.el, err,
    h("div.actions", save, h("button.btn.ghost", { type: "button", onclick: () => onCancel && onCancel() }, "Cancel")), status);
  for (const f of form.fields) if (f.spec.hidden) f.el.classList.add("hidden-param-field");
  el.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    err.textContent = "";
    status.textContent = "";
    form.clearErrors();
    const { values, errors } = form.read();
    if (Object.keys(errors).length) { form.showErrors(errors); err.textContent = "Fix the values marked in red."; return; }
    save.disabled = true;
    try {
      const saved = await api.put(`/assignments/${assignmentId}/parameters/${set.student.id}`, { values });
      status.textContent = `Saved. Reference answers of ${who} were recomputed.`;
      if (onSaved) onSaved(setsOf([saved])[0]);
    } catch (e) {
      if (e.status === 422 && e.fields.length) {
        const rest = form.showErrors(e.fieldMap());
        err.textContent = rest.length ? rest.join("; ") : "The server refused the values marked in red.";
      } else err.textContent = e.message;
    } finally {
      save.disabled = false;
    }
  });
  return el;
}

function csvImportForm(assignmentId, lab, onDone) {
  const params = (lab.parameters || []).map((p) => p.name);
  const fileInput = h("input", { type: "file", id: "params-file", accept: ".csv,.tsv,.txt,text/csv" });
  const text = h("textarea", { id: "params-csv", rows: 4, spellcheck: "false", placeholder: `username,${params.slice(0, 3).join(",")}\nanna,${params.slice(0, 3).map(() => "…").join(",")}` });
  const result = h("div.import-result", { role: "status", "aria-live": "polite", dataset: { testid: "import-result" } });
  const err = h("p.error", { role: "alert" });
  const form = h("form.card.params-import", { novalidate: true, dataset: { testid: "params-import" } },
    h("h2", "Import parameter sets from CSV"),
    h("p.hint", `Header: username, then any of ${params.join(", ")}. Separated by , ; or tab; decimal comma works. An exported file can be edited and imported again (its roll, seed and answer columns are ignored).`),
    h("div.import-fields",
      h("div.field", h("label", { for: "params-file" }, "CSV file"), fileInput),
      h("div.field", h("label", { for: "params-csv" }, "or paste CSV"), text)),
    err, h("div.actions", h("button.btn.primary", { type: "submit" }, "Import values")), result);
  fileInput.addEventListener("change", async () => { if (fileInput.files[0]) text.value = await fileInput.files[0].text(); });
  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    err.textContent = "";
    clear(result);
    const csv = text.value.trim();
    if (!csv) { err.textContent = "Choose a CSV file or paste its text."; text.focus(); return; }
    try {
      const res = await api.post(`/assignments/${assignmentId}/parameters.csv`, undefined, { body: csv + "\n", headers: { "Content-Type": "text/csv" } });
      const updated = res.updated || [];
      const errors = res.errors || [];
      append(result,
        h("p", { class: updated.length ? "ok-text" : "" }, updated.length ? `Updated ${updated.length} set(s): ${updated.map((u) => (typeof u === "string" ? u : u.username)).join(", ")}.` : "No set was updated."),
        errors.length ? h("div", h("p.error", `${errors.length} line(s) were not imported:`),
          h("ul.error.line-errors", errors.map((e) => h("li", { dataset: { line: e.line } }, h("strong", `line ${e.line}: `), e.message)))) : null);
      if (updated.length) onDone();
    } catch (e) {
      err.textContent = e.message + (e.fields && e.fields.length ? `: ${e.fields.map((f) => `${f.field} ${f.message}`).join("; ")}` : "");
    }
  });
  return form;
}

export async function parametersView({ id }) {
  const assignment = await api.get(`/assignments/${id}`);
  const lab = await getLab(assignment.lab || assignment.lab_id);
  const page = h("section", crumbs(assignment.course_id, assignment, "Parameter sets"), h("h1", `Parameter sets: ${assignment.title}`), teacherTabs(id, "parameters"));
  const status = h("p.status", { role: "status", "aria-live": "polite", dataset: { testid: "sets-status" } });
  const host = h("div.card");
  const editorHost = h("div");
  const gen = h("button.btn.primary", { type: "button", dataset: { testid: "generate" } }, "Generate missing sets");
  const rerollAll = h("button.btn.ghost", { type: "button", dataset: { testid: "reroll-all" } }, "Re-roll everyone…");
  append(page, h("div.actions", gen,
    downloadLink(`/assignments/${id}/parameters.csv`, "Download CSV", { name: `parameters-${id}.csv`, tag: "a.btn" }),
    rerollAll, h("a.btn.ghost", { href: `#/teach/assignments/${id}/audit` }, "Audit log")), status, host, editorHost);
  append(page, csvImportForm(id, lab, () => load()));
  rerollAll.addEventListener("click", async () => {
    if (!confirm("Draw new parameters for every student? They get fresh attempts; earlier answers stay graded against the old sets.")) return;
    await whileBusy(rerollAll, status, "Drawing new sets… (a lab with a simulation per reference takes a while)", async () => {
      const r = await api.post(`/assignments/${id}/reroll`, { student_id: null });
      status.textContent = `New sets drawn for ${r.rerolled ?? "every"} student(s).`;
      load();
    });
  });
  gen.addEventListener("click", () => whileBusy(gen, status, "Generating the missing sets… (each student's reference answers are computed: this can take a while)", async () => {
    const r = await api.post(`/assignments/${id}/parameters/generate`, {});
    status.textContent = `Created ${r.created ?? 0} set(s); ${r.existing ?? 0} existed already.`;
    load();
  }));
  const params = lab.parameters || [];
  const tasks = (lab.tasks || []).filter((t) => t.kind !== "design");
  let sets = [];
  function rowFor(s) {
    const who = s.student.name || s.student.username;
    const edit = h("button.btn.small", { type: "button", "aria-label": `Edit parameters of ${who}`, dataset: { testid: "edit-set" } }, "Edit");
    const reroll = h("button.btn.small.ghost", { type: "button", "aria-label": `Re-roll parameters of ${who}`, dataset: { testid: "reroll-one" } }, "Re-roll…");
    edit.addEventListener("click", () => openEditor(s, edit));
    reroll.addEventListener("click", async () => {
      if (!confirm(`Draw new parameters for ${who}? They get fresh attempts; earlier answers stay graded against the old set.`)) return;
      try {
        const r = await api.post(`/assignments/${id}/reroll`, { student_id: s.student.id });
        for (const n of setsOf(r && r.items ? r.items : [])) {
          const i = sets.findIndex((x) => x.student.id === n.student.id);
          if (i >= 0) sets[i] = n;
        }
        draw();
        status.textContent = `New set drawn for ${who}.`;
      } catch (e) { status.textContent = e.message; }
    });
    return h("tr", { dataset: { student: s.student.username } },
      h("th", { scope: "row" }, who, h("div.muted", s.student.username), s.source === "manual" || s.source === "import" ? h("span.tag", s.source === "manual" ? "set by hand" : "imported") : null),
      params.map((p) => h("td.num", { class: p.hidden ? "hidden-param" : "", dataset: { param: p.name } }, fmtAny(s.values[p.name]))),
      tasks.map((t) => h("td.num", { dataset: { answer: t.id } }, fmtAny(s.answers[t.id]))),
      h("td.actions", edit, " ", reroll));
  }
  function openEditor(s, opener) {
    const ed = parameterEditor(id, lab, s, {
      onSaved: (saved) => {
        const i = sets.findIndex((x) => x.student.id === saved.student.id);
        if (i >= 0) sets[i] = saved;
        draw();
        status.textContent = `Saved the values of ${saved.student.name || saved.student.username}; reference answers updated.`;
      },
      onCancel: () => { clear(editorHost); if (opener && opener.isConnected) opener.focus(); },
    });
    append(clear(editorHost), ed);
    ed.querySelector("h2").focus();
    ed.scrollIntoView({ block: "nearest" });
  }
  function draw() {
    clear(host);
    if (!sets.length) { append(host, h("p.empty", "No parameter sets yet. Generate them, or they are made when each student opens the assignment.")); return; }
    append(host, h("div.table-wrap", { tabindex: "0", role: "region", "aria-label": "Parameter sets (scrolls sideways)" }, h("table.data.sets", { dataset: { testid: "parameter-sets" } },
      h("caption.visually-hidden", "Each student's parameter values and reference answers"),
      h("thead",
        h("tr", h("th", { scope: "col", rowspan: 2 }, "Student"),
          h("th.group", { scope: "colgroup", colspan: params.length }, "Parameters"),
          tasks.length ? h("th.group", { scope: "colgroup", colspan: tasks.length }, "Reference answers") : null,
          h("th", { scope: "col", rowspan: 2 }, h("span.visually-hidden", "Actions"))),
        h("tr", params.map((p) => h("th", { scope: "col", title: p.description }, humanize(p.name), p.hidden ? " (hidden)" : "", h("div.unit", unitLabel(p.unit)))),
          tasks.map((t, i) => taskHeader(t, i, h("div.unit", unitLabel(t.unit)))))),
      h("tbody", sets.map(rowFor)))), taskLegend(tasks));
  }
  async function load() {
    sets = setsOf(await api.get(`/assignments/${id}/parameters`));
    draw();
  }
  await load();
  return page;
}

// ------------------------------------------------------------------------ audit log

const ACTIONS = {
  "parameters.set": "values set by hand",
  "parameters.import": "values imported (CSV)",
  "parameters.reroll": "re-rolled",
  "parameters.generate": "sets generated",
  "assignment.update": "settings changed",
};

function changesText(d) {
  if (!d) return "";
  if (d.changed && !Array.isArray(d.changed) && typeof d.changed === "object") {
    return Object.entries(d.changed).map(([k, v]) => `${humanize(k)}: ${fmtAny(v && v.from)} → ${fmtAny(v && v.to)}`).join("; ");
  }
  if (Array.isArray(d.changed)) return `changed: ${d.changed.join(", ")}`;
  if (d.from_roll !== undefined) return `roll ${d.from_roll} → ${d.to_roll}${d.scope === "all" ? " (everyone)" : ""}`;
  return "";
}

export async function auditView({ id }) {
  const assignment = await api.get(`/assignments/${id}`);
  const [res, setsRaw] = await Promise.all([
    api.get(`/assignments/${id}/audit?limit=200`),
    api.get(`/assignments/${id}/parameters`).catch(() => []),
  ]);
  const who = Object.fromEntries(setsOf(setsRaw).map((s) => [s.student.id, s.student]));
  const entries = items(res);
  const page = h("section", crumbs(assignment.course_id, assignment, "Audit log"), h("h1", `Audit log: ${assignment.title}`), teacherTabs(id, "audit"),
    h("p.muted", "Every change of parameter sets and settings, newest first."));
  if (!entries.length) { append(page, h("p.empty.card", "Nothing recorded yet.")); return page; }
  append(page, h("div.card.table-wrap", { tabindex: "0", role: "region", "aria-label": "Audit log" }, h("table.data.audit", { dataset: { testid: "audit" } },
    h("thead", h("tr", ["When", "Who", "What", "Student", "Change"].map((x) => h("th", { scope: "col" }, x)))),
    h("tbody", entries.map((e) => {
      const st = e.student_id != null ? who[e.student_id] : null;
      const d = e.details || {};
      return h("tr", { dataset: { action: e.action } },
        h("td", fmtDate(e.at)),
        h("td", e.actor ? e.actor.name || e.actor.username : "system"),
        h("td", ACTIONS[e.action] || e.action, d.line ? h("span.muted", ` (line ${d.line})`) : null),
        h("td", st ? st.name || st.username : e.student_id != null ? `#${e.student_id}` : d.scope === "all" ? "everyone" : "—"),
        h("td", changesText(d)));
    })))));
  if ((res.total || 0) > entries.length) append(page, h("p.hint", `Showing the newest ${entries.length} of ${res.total}.`));
  return page;
}

function fmtAny(v, sig = 6) {
  // Parameter values as stored (6 significant figures: 1234.5 stays 1234.5).
  if (v === undefined) return "";
  if (v === null) return "—";
  if (Array.isArray(v)) return v.map((x) => fmt(x, sig)).join(", ");
  if (typeof v === "object") return JSON.stringify(v);
  return fmt(v, sig);
}

// ------------------------------------------------------------------------ class analytics (views/analytics.js)

export function classAnalyticsView({ id }) {
  return analyticsView({ id }, (assignment) => [crumbs(assignment.course_id, assignment, "Class analytics"),
    h("h1", `Class analytics: ${assignment.title}`), teacherTabs(id, "analytics")]);
}

// ------------------------------------------------------------------------ gradebook

export async function gradebookView({ id }) {
  const assignment = await api.get(`/assignments/${id}`);
  const [lab, book, setsRaw] = await Promise.all([
    getLab(assignment.lab || assignment.lab_id),
    api.get(`/assignments/${id}/gradebook`),
    api.get(`/assignments/${id}/parameters`).catch(() => []),
  ]);
  const sets = Object.fromEntries(setsOf(setsRaw).map((s) => [s.student.id, s]));
  const tasks = book.tasks && book.tasks.length ? book.tasks.map((t) => (typeof t === "string" ? (lab.tasks || []).find((x) => x.id === t) || { id: t } : t)) : lab.tasks || [];
  const page = h("section", crumbs(assignment.course_id, assignment, "Gradebook"), h("h1", `Gradebook: ${assignment.title}`), teacherTabs(id, "gradebook"),
    h("p.muted", `${lab.title} · ${dueText(assignment.due_at)} · ${assignment.max_attempts ?? "unlimited"} attempts · score: ${(SCORING_LABEL[book.scoring || assignment.scoring] || "best result per task").toLowerCase()}`),
    h("div.actions",
      downloadLink(`/assignments/${id}/gradebook.csv`, "Export gradebook CSV", { name: `gradebook-${id}.csv`, testid: "gradebook-csv", tag: "a.btn" }),
      downloadLink(`/assignments/${id}/parameters.csv`, "Export parameter sets CSV", { name: `parameters-${id}.csv`, tag: "a.btn.ghost" })));
  append(page, teacherNotes(lab));
  const rows = book.rows || [];
  if (!rows.length) { append(page, h("p.empty.card", "No students in this course yet.")); return page; }
  const detailHost = h("div");
  const table = h("table.data.gradebook", { dataset: { testid: "gradebook" } },
    h("thead", h("tr", h("th", { scope: "col" }, "Student"), h("th", { scope: "col" }, "Attempts"), h("th", { scope: "col" }, "Best score"),
      tasks.map((t, i) => taskHeader(t, i)), h("th", { scope: "col" }, "Runs"), h("th", { scope: "col" }, h("span.visually-hidden", "Actions")))),
    h("tbody", rows.map((r) => {
      const st = r.student || {};
      const runsN = Array.isArray(r.runs) ? r.runs.length : r.runs ?? 0;
      return h("tr", { dataset: { student: st.username } },
        h("th", { scope: "row" }, st.name || st.username, h("div.muted", st.username)),
        h("td.num", r.attempts ?? 0),
        h("td.num.score", fmtScore(r.best_score)),
        tasks.map((t) => gradeCell((r.tasks || {})[t.id])),
        h("td.num", runsN),
        h("td.actions",
          h("button.btn.small", { type: "button", "aria-label": `Details of ${st.name || st.username}`, onclick: () => showDetail(r) }, "Details"), " ",
          st.id !== undefined ? h("a.btn.small.ghost", { href: `#/teach/assignments/${id}/students/${st.id}` }, "View as student") : null));
    })));
  append(page, h("div.card.table-wrap", { tabindex: "0", role: "region", "aria-label": "Gradebook (scrolls sideways)" }, table, taskLegend(tasks)), detailHost);
  function showDetail(r) {
    const st = r.student || {};
    const set = sets[st.id];
    append(clear(detailHost), h("section.card", { dataset: { testid: "student-detail" } },
      h("h2", `${st.name || st.username}`),
      h("div.two-col",
        h("div", h("h3", "Parameters"), set ? h("table.params", h("tbody", (lab.parameters || []).map((p) => h("tr",
          h("th", { scope: "row" }, humanize(p.name), p.hidden ? h("span.tag", "hidden") : null), h("td.num", fmtAny(set.values[p.name])), h("td.unit", unitLabel(p.unit)))))) : h("p.empty", "No parameter set yet."),
          set ? h("button.btn.small", { type: "button", dataset: { testid: "detail-edit-parameters" }, onclick: (ev) => {
            const opener = ev.currentTarget;
            const ed = parameterEditor(id, lab, set, {
              onSaved: (saved) => { sets[st.id] = saved; showDetail(r); const s2 = detailHost.querySelector("[data-testid=detail-saved]"); if (s2) s2.textContent = "Values saved; reference answers updated."; },
              onCancel: () => { ed.remove(); opener.focus(); },
            });
            opener.after(ed);
            ed.querySelector("h2").focus();
          } }, "Edit parameters") : null,
          h("p.status", { role: "status", "aria-live": "polite", dataset: { testid: "detail-saved" } })),
        h("div", h("h3", "Answers"), h("div.table-wrap", { tabindex: "0", role: "region", "aria-label": "Answers" }, h("table.data", h("thead", h("tr", ["Task", "Answer", "Reference", ""].map((x) => h("th", { scope: "col" }, x)))),
          h("tbody", tasks.map((t, i) => {
            const c = (r.tasks || {})[t.id] || {};
            return h("tr", h("th", { scope: "row", title: plainPrompt(t) }, `Task\u00a0${i + 1}`), h("td", c.answer === undefined || c.answer === null ? "—" : typeof c.answer === "object" ? JSON.stringify(c.answer) : String(c.answer)),
              h("td.num", { dataset: { reference: t.id } }, set ? `${fmtAny(set.answers[t.id])} ${unitText(t.unit)}` : ""), h("td", c.correct === undefined ? "" : c.correct ? "✔" : "✘"));
          })))),
          h("h3", "Runs"), Array.isArray(r.runs) && r.runs.length
            ? h("ul.plain", r.runs.map((run) => h("li", `#${run.id} ${run.experiment || ""} ${run.status || ""} ${fmtDate(run.created_at)}`)))
            : h("p.muted", `${Array.isArray(r.runs) ? 0 : r.runs ?? 0} run(s).`)))));
    detailHost.querySelector("h2").focus();
  }
  return page;
}

// ------------------------------------------------------------------------ view as student

export async function studentAsView({ id, student }) {
  const assignment = await api.get(`/assignments/${id}`);
  const [lab, setsRaw, subsRaw, book] = await Promise.all([
    getLab(assignment.lab || assignment.lab_id),
    api.get(`/assignments/${id}/parameters`).catch(() => []),
    api.get(`/assignments/${id}/submissions?student=${encodeURIComponent(student)}`).catch(() => []),
    api.get(`/assignments/${id}/gradebook`).catch(() => ({ rows: [] })),
  ]);
  const set = setsOf(setsRaw).find((s) => String(s.student.id) === String(student));
  const row = (book.rows || []).find((r) => r.student && String(r.student.id) === String(student));
  const who = (row && row.student) || (set && set.student) || { username: `#${student}` };
  const subs = items(subsRaw).slice().sort((a, b) => (b.attempt || 0) - (a.attempt || 0));
  const visible = (lab.parameters || []).filter((p) => !p.hidden);
  const page = h("section.as-student",
    crumbs(assignment.course_id, assignment, "View as student"),
    h("p.notice", { role: "note" }, `Read-only: what ${who.name || who.username} sees. Hidden parameters are not shown to the student.`),
    h("h1", `${assignment.title} — ${who.name || who.username}`),
    h("p.badge", `Best score ${fmtScore(row ? row.best_score : subs.length ? Math.max(...subs.map((s) => s.score || 0)) : null)} · attempts used ${row ? row.attempts ?? subs.length : subs.length}${assignment.max_attempts ? ` of ${assignment.max_attempts}` : ""}`),
    h("div.two-col",
      h("section.card", h("h2", "Their parameters"), set ? h("table.params", h("tbody", visible.map((p) => h("tr",
        h("th", { scope: "row" }, humanize(p.name), p.symbol ? [" ", symbolNode(p.symbol)] : null), h("td.num", fmtAny(set.values[p.name])), h("td.unit", unitLabel(p.unit)))))) : h("p.empty", "No parameter set yet (made when the student first opens the assignment).")),
      h("section.card", h("h2", "Their runs"), row && Array.isArray(row.runs) && row.runs.length
        ? h("ul.plain", row.runs.map((r) => h("li", `#${r.id} ${r.experiment || ""} · ${r.status || ""} · ${fmtDate(r.created_at)}`)))
        : h("p.muted", `${row && !Array.isArray(row.runs) ? row.runs ?? 0 : 0} run(s).`))));
  const tasksCard = h("section.card", h("h2", "Tasks and their last answers"));
  const last = subs[0];
  append(tasksCard, h("ol.task-list", (lab.tasks || []).map((t) => {
    const res = last && last.results ? last.results[t.id] : null;
    const prompt = renderInline(h("span"), t.prompt || t.id);
    return h("li.task", { class: res ? (res.correct ? "correct" : "wrong") : "" },
      h("p", prompt, ` [${unitLabel(t.unit)}]`),
      res ? h("p", h("strong", "Answer: "), res.submitted === undefined || res.submitted === null || res.submitted === "" ? "—" : String(typeof res.submitted === "object" ? JSON.stringify(res.submitted) : res.submitted),
        " — ", res.correct ? "✔ correct" : "✘ not correct", res.feedback && res.feedback !== "correct" ? ` (${res.feedback})` : "") : h("p.muted", "No answer yet."));
  })));
  append(page, tasksCard);
  append(page, h("section.card", h("h2", "Submissions"), subs.length ? h("table.data",
    h("thead", h("tr", ["Attempt", "Submitted", "Score"].map((x) => h("th", { scope: "col" }, x)))),
    h("tbody", subs.map((s) => h("tr", h("td", s.attempt), h("td", fmtDate(s.created_at)), h("td.num", fmtScore(s.score))))))
    : h("p.empty", "No submissions yet.")));
  return page;
}

/**
 * A teacher action that may take seconds (generating every student's set runs the lab's reference
 * simulations): the button says busy and ignores a second press (aria-disabled keeps its focus), the
 * status line says what is happening, an error lands there too.
 */
async function whileBusy(button, status, text, fn) {
  if (button.getAttribute("aria-disabled") === "true") return;
  button.setAttribute("aria-disabled", "true");
  button.setAttribute("aria-busy", "true");
  status.textContent = text;
  try { await fn(); } catch (e) { status.textContent = e.message; } finally {
    button.removeAttribute("aria-disabled");
    button.removeAttribute("aria-busy");
  }
}
