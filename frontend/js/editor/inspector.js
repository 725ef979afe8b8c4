// The selected component's form (name, parameters with units, the variables to record) and, beside it,
// the component's equations from the palette (the Explore step: open a component, see its equations).
// A parameter is a number or "$name", a parameter of the student's own set (offered in a list); left
// empty, the palette's default applies. Each change is one undo step.
import { h, append, clear, uniqueId } from "../dom.js";
import { fmt, humanize, unitLabel, unitText } from "../format.js";
import { parseNumber, boundsText } from "../forms.js";
import { renderMarkdown } from "../markdown.js";

// the fields of each signal kind when the palette does not list them (models.rotational's signals)
const SIGNAL_FIELDS = {
  constant: [{ name: "value", default: 1 }],
  step: [{ name: "height", default: 1 }, { name: "start_time", unit: "s", default: 0 }, { name: "offset", default: 0 }],
  ramp: [{ name: "height", default: 1 }, { name: "duration", unit: "s", default: 1 }, { name: "start_time", unit: "s", default: 0 }, { name: "offset", default: 0 }],
  table: [{ name: "table", kind: "table", columns: ["t", "y"] }],
};

const REF_RX = /^\$[A-Za-z_][A-Za-z0-9_]*$/;

/** "12,5" -> 12.5, "$clutch_torque" -> itself, "" -> undefined (the default); {error} when neither. */
export function readValue(text, spec = {}) {
  const s = String(text).trim();
  if (s === "") return { value: undefined };
  if (s.startsWith("$")) return REF_RX.test(s) ? { value: s } : { error: "a parameter name after $, e.g. $clutch_torque" };
  const v = parseNumber(s);
  if (Number.isNaN(v)) return { error: "a number (e.g. 12.5) or $name of one of your parameters" };
  if (spec.min !== null && spec.min !== undefined && (spec.min_exclusive ? v <= spec.min : v < spec.min)) return { error: `must be ${spec.min_exclusive ? ">" : "≥"} ${fmt(spec.min, 6)}` };
  if (spec.min_abs && Math.abs(v) < spec.min_abs) return { error: `|value| must be ≥ ${fmt(spec.min_abs, 6)}` };
  if (spec.nonzero && v === 0) return { error: "must not be 0" };
  if (spec.max !== null && spec.max !== undefined && v > spec.max) return { error: `must be ≤ ${fmt(spec.max, 6)}` };
  return { value: v };
}

/** [[0, 0.5], [10, 0.4]] <-> "0, 0.5\n10, 0.4" (a row per line; ";" or spaces also separate). */
export function tableText(rows) {
  return Array.isArray(rows) ? rows.map((r) => (Array.isArray(r) ? r.map((x) => (typeof x === "number" ? fmt(x, 10) : String(x))).join(", ") : String(r))).join("\n") : "";
}
export function readTable(text, width = 2) {
  const lines = String(text).split(/\n+/).map((l) => l.trim()).filter(Boolean);
  if (!lines.length) return { value: undefined };
  const rows = [];
  for (const [i, l] of lines.entries()) {
    const cells = (l.includes(";") ? l.split(/\s*;\s*/) : l.split(/\s*,\s*|\s+/)).filter(Boolean).map(parseNumber);
    if (cells.length !== width || cells.some(Number.isNaN)) return { error: `row ${i + 1}: ${width} numbers, e.g. 0, 0.5` };
    rows.push(cells);
  }
  return { value: rows };
}

const valueText = (v) => (v === undefined || v === null ? "" : typeof v === "number" ? fmt(v, 10) : String(v));

/**
 * createInspector(host, {model, palette, params: [{name, value, unit, description}], readonly, errorsOf(name)})
 * -> {show(name|null), focusFirst()}
 */
export function createInspector(host, opts) {
  const { model, readonly = false } = opts;
  const listId = uniqueId("my-params");
  const datalist = h("datalist", { id: listId }, (opts.params || []).map((p) =>
    h("option", { value: `$${p.name}`, label: [p.value !== undefined && p.value !== null && !Array.isArray(p.value) ? `${fmt(p.value)} ${unitText(p.unit)}` : "", p.description || humanize(p.name)].filter(Boolean).join(" · ") })));
  const form = h("div.inspector-form");
  const eqs = h("aside.equations", { "aria-label": "Equations" });
  append(host, datalist, form, eqs);
  let current = null;
  let firstField = null;

  function numberField(c, p, value, onValue, labelText) {
    const id = uniqueId(`p-${p.name}`);
    const err = h("span.field-error", { id: `${id}-err`, role: "alert" });
    // a bound only where it says something (not the size guard of every number, |x| <= 1e12)
    const real = (v) => (v === null || v === undefined || Math.abs(v) >= 1e5 ? null : v);
    const bounds = boundsText({ minimum: p.min_exclusive ? null : real(p.min), exclusive_minimum: p.min_exclusive ? real(p.min) : null, maximum: real(p.max), exclusive_maximum: null, unit: p.unit });
    const def = p.default !== undefined && p.default !== null && typeof p.default !== "object" ? `default ${fmt(p.default, 6)}` : "";
    const hint = h("span.hint", { id: `${id}-hint` }, [p.description, bounds ? `(${bounds})` : "", def ? `— empty: ${def}` : ""].filter(Boolean).join(" "));
    const input = h("input", { id, type: "text", list: listId, value: valueText(value), autocomplete: "off", spellcheck: "false", inputmode: "text",
      readonly, placeholder: def ? fmt(p.default, 6) : "number or $name", "aria-describedby": `${id}-hint ${id}-err`,
      dataset: { testid: `param-${c.name}-${labelText || p.name}`, param: p.name } });
    const setError = (m) => { err.textContent = m || ""; input.toggleAttribute("aria-invalid", !!m); if (m) input.setAttribute("aria-invalid", "true"); };
    input.addEventListener("change", () => {
      const r = readValue(input.value, p);
      if (r.error) { setError(r.error); return; }
      setError("");
      onValue(r.value);
    });
    firstField = firstField || input;
    return { el: h("div.field", { dataset: { name: p.name } }, h("label", { for: id }, labelText || p.name),
      h("div.input-unit", input, h("span.unit", { "aria-label": `unit ${unitText(p.unit) || "none"}` }, unitLabel(p.unit))), hint, err), setError };
  }

  function tableField(c, p, value, onValue, columns) {
    const id = uniqueId(`t-${p.name}`);
    const err = h("span.field-error", { id: `${id}-err`, role: "alert" });
    const cols = columns || p.columns || ["w", "μ"];
    const text = Array.isArray(value) ? tableText(value) : valueText(value);
    const area = h("textarea", { id, rows: 3, readonly, value: text, "aria-describedby": `${id}-hint ${id}-err`, dataset: { testid: `param-${c.name}-${p.name}` } });
    area.value = text;
    area.addEventListener("change", () => {
      const one = p.kind === "table" && !area.value.trim().includes("\n") ? readValue(area.value, p) : null;
      const r = one && !one.error ? one : readTable(area.value, cols.length);
      if (r.error) { err.textContent = r.error; area.setAttribute("aria-invalid", "true"); return; }
      err.textContent = "";
      area.removeAttribute("aria-invalid");
      onValue(r.value);
    });
    firstField = firstField || area;
    return { el: h("div.field", { dataset: { name: p.name } }, h("label", { for: id }, p.name), area,
      h("span.hint", { id: `${id}-hint` }, `${p.description ? `${p.description}. ` : ""}${p.kind === "table" ? "A number, or one" : "One"} row per line: ${cols.join(", ")}.`), err),
    setError: (m) => { err.textContent = m || ""; } };
  }

  function booleanField(c, p, value, onValue) {
    const id = uniqueId(`b-${p.name}`);
    const on = value === undefined ? !!p.default : !!value;
    const cb = h("input", { id, type: "checkbox", checked: on, disabled: readonly, dataset: { testid: `param-${c.name}-${p.name}` } });
    cb.addEventListener("change", () => onValue(cb.checked === !!p.default ? undefined : cb.checked));
    firstField = firstField || cb;
    return { el: h("div.field.field-check", h("div.check", cb, h("label", { for: id }, p.name)), p.description ? h("span.hint", p.description) : null), setError: () => {} };
  }

  function signalField(c, p, value) {
    // the palette lists [{signal, fields: [...]}, ...]; an older shape {kind: fields} is read as well
  const kinds = Array.isArray(p.signals) ? Object.fromEntries(p.signals.map((x) => [x.signal, x.fields || []])) : p.signals || SIGNAL_FIELDS;
    const sig = value && typeof value === "object" && !Array.isArray(value) ? value : null;
    const kind = sig ? sig.signal : null;
    const id = uniqueId(`s-${p.name}`);
    const sel = h("select", { id, disabled: readonly, dataset: { testid: `signal-${c.name}-${p.name}` } },
      h("option", { value: "", selected: !kind }, typeof value === "number" || typeof value === "string" ? `number: ${valueText(value)}` : "default"),
      Object.keys(kinds).map((k) => h("option", { value: k, selected: k === kind }, humanize(k))));
    sel.addEventListener("change", () => {
      if (!sel.value) { model.setParameter(c.name, p.name, undefined); return; }
      const fields = kinds[sel.value] || [];
      const next = { signal: sel.value };
      for (const f of fields) if (f.default !== undefined && f.default !== null) next[f.name] = f.default;
      model.setParameter(c.name, p.name, next);
    });
    firstField = firstField || sel;
    const box = h("fieldset.signal", { dataset: { name: p.name } }, h("legend", p.name, p.unit ? h("span.unit", ` [${unitLabel(p.unit)}]`) : null),
      h("div.field", h("label", { for: id }, "Signal"), sel), p.description ? h("span.hint", p.description) : null);
    const setters = {};
    for (const f of kind ? kinds[kind] || [] : []) {
      const put = (v) => {
        const next = { ...sig };
        if (v === undefined) delete next[f.name]; else next[f.name] = v;
        model.setParameter(c.name, p.name, next);
      };
      const field = f.kind === "table" || f.kind === "rows" ? tableField(c, { ...f, name: `${p.name}.${f.name}` }, sig[f.name], put, f.columns)
        : numberField(c, { unit: p.unit, ...f }, sig[f.name], put, `${p.name}.${f.name}`);
      setters[f.name] = field.setError;
      append(box, field.el);
    }
    return { el: box, setError: (m) => { if (m) append(box, h("p.field-error", { role: "alert" }, m)); } };
  }

  function show(name) {
    current = name;
    firstField = null;
    clear(form);
    clear(eqs);
    const c = name ? model.component(name) : null;
    if (!c) {
      append(form, h("p.empty", readonly ? "Select a component to see its parameters and equations." : "Select a component (click it, or Tab to it and press Enter) to set its parameters."));
      return;
    }
    const spec = opts.palette.get(c.type) || { type: c.type, parameters: [], outputs: [] };
    const errs = opts.errorsOf ? opts.errorsOf(c.name) : [];
    const nameId = uniqueId("comp-name");
    const nameErr = h("span.field-error", { role: "alert" });
    const nameInput = h("input", { id: nameId, type: "text", value: c.name, readonly, autocomplete: "off", spellcheck: "false", dataset: { testid: "component-name" } });
    nameInput.addEventListener("change", () => {
      const next = nameInput.value.trim();
      if (!model.rename(c.name, next)) { nameErr.textContent = "letters, digits and _ (not first a digit), and not the name of another component"; return; }
      nameErr.textContent = "";
      opts.onRename && opts.onRename(next);
    });
    append(form, h("h2", { tabindex: "-1" }, `${spec.title || c.type} `, h("span.muted", c.name)),
      spec.doc ? h("p.hint", spec.doc) : null,
      errs.length ? h("ul.comp-errors", { role: "alert", dataset: { testid: "component-errors" } }, errs.map((m) => h("li", m))) : null,
      h("div.field", h("label", { for: nameId }, "Name"), nameInput, nameErr));
    firstField = nameInput;
    const paramErrors = {};
    for (const e of opts.paramErrorsOf ? opts.paramErrorsOf(c.name) : []) paramErrors[e.parameter] = [...(paramErrors[e.parameter] || []), e.message];
    const fields = h("div.param-fields");
    for (const p of spec.parameters || []) {
      const value = c.parameters[p.name];
      const set = (v) => model.setParameter(c.name, p.name, v);
      const field = p.kind === "boolean" ? booleanField(c, p, value, set) : p.kind === "signal" ? signalField(c, p, value) : p.kind === "table" ? tableField(c, p, value, set) : numberField(c, p, value, set);
      if (paramErrors[p.name]) field.setError(paramErrors[p.name].join("; "));
      append(fields, field.el);
    }
    append(form, fields);
    if ((spec.outputs || []).length) {
      append(form, h("fieldset.outputs", h("legend", "Record"), (spec.outputs || []).map((o) => {
        const id = uniqueId("out");
        const ref = `${c.name}.${o.name}`;
        const cb = h("input", { id, type: "checkbox", checked: model.doc.outputs.includes(ref), disabled: readonly, dataset: { testid: `output-${ref}` } });
        cb.addEventListener("change", () => model.setOutput(ref, cb.checked));
        return h("div.check", cb, h("label", { for: id }, `${o.name}`, h("span.muted", ` ${o.description || ""} [${unitLabel(o.unit)}]`)));
      })));
    }
    append(eqs, h("h3", "Equations"), spec.equations ? renderMarkdown(h("div.eq-text", { dataset: { testid: "equations" } }), spec.equations)
      : h("p.empty", "No equations given for this component."));
  }

  return {
    show,
    get current() { return current; },
    focusFirst() { const head = form.querySelector("h2"); (firstField || head)?.focus(); },
  };
}
