// Forms generated from a lab's ParamSpec list: label, unit, bounds, errors next to each field.
import { h, uniqueId } from "./dom.js";
import { fmt, humanize, unitLabel, unitText } from "./format.js";

export function symbolNode(symbol) {
  const span = h("span.symbol");
  if (!symbol) return null;
  if (window.katex) {
    try { window.katex.render(symbol, span, { throwOnError: false }); return span; } catch { /* fall back */ }
  }
  span.textContent = symbol;
  return span;
}

export function boundsText(spec) {
  const lo = spec.minimum ?? spec.exclusive_minimum;
  const hi = spec.maximum ?? spec.exclusive_maximum;
  const u = unitText(spec.unit);
  if (lo === null && hi === null) return "";
  if (lo === undefined && hi === undefined) return "";
  const l = lo === null || lo === undefined ? null : `${spec.exclusive_minimum != null ? ">" : "≥"} ${fmt(lo, 6)}`;
  const r = hi === null || hi === undefined ? null : `${spec.exclusive_maximum != null ? "<" : "≤"} ${fmt(hi, 6)}`;
  return [l, r].filter(Boolean).join(" and ") + (u ? ` ${u}` : "");
}

/** Parse "12,5" or "12.5" or "1e3" to a number; NaN when not a number. */
export function parseNumber(text) {
  const s = String(text).trim().replace(/\s+/g, "");
  if (s === "") return NaN;
  const norm = /^[-+]?\d+,\d+$/.test(s) ? s.replace(",", ".") : s;
  return /^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$/.test(norm) ? Number(norm) : NaN;
}

function kindOf(spec) {
  if (spec.enum && spec.enum.length) return "enum";
  if (spec.type === "boolean") return "boolean";
  if (spec.type === "array") return "list";
  if (spec.type === "integer") return "integer";
  if (spec.type === "number") return "number";
  if (typeof spec.default === "boolean") return "boolean";
  if (typeof spec.default === "number") return "number";
  if (Array.isArray(spec.default)) return "list";
  return "string";
}

function checkBounds(spec, v) {
  if (spec.minimum != null && v < spec.minimum) return `must be ≥ ${fmt(spec.minimum, 6)}`;
  if (spec.maximum != null && v > spec.maximum) return `must be ≤ ${fmt(spec.maximum, 6)}`;
  if (spec.exclusive_minimum != null && v <= spec.exclusive_minimum) return `must be > ${fmt(spec.exclusive_minimum, 6)}`;
  if (spec.exclusive_maximum != null && v >= spec.exclusive_maximum) return `must be < ${fmt(spec.exclusive_maximum, 6)}`;
  return null;
}

/** A default the server could not serialise (e.g. the text "PydanticUndefined") means "required, no default". */
export function cleanDefault(v) {
  if (typeof v === "string" && /^(PydanticUndefined|PydanticUndefinedType|Ellipsis)$/.test(v)) return null;
  return v;
}

function valueText(v) {
  if (v === null || v === undefined) return "";
  if (Array.isArray(v)) return v.map((x) => (typeof x === "number" ? fmt(x, 8) : String(x))).join(", ");
  if (typeof v === "number") return fmt(v, 10);
  return String(v);
}

/**
 * One field from a spec. Returns {el, name, read(): {value, error, empty}, setError(msg), setValue(v)}.
 * opts: prefix (for error keys, e.g. "inputs"), value, readonly, compact.
 */
export function paramField(spec, opts = {}) {
  const id = uniqueId(`f-${spec.name}`);
  const kind = kindOf(spec);
  const errId = `${id}-err`;
  const hintId = `${id}-hint`;
  const err = h("span.field-error", { id: errId, role: "alert" });
  const label = h("label", { for: id }, humanize(spec.name), spec.symbol ? [" ", symbolNode(spec.symbol)] : null);
  const value = opts.value !== undefined ? opts.value : cleanDefault(spec.default);
  let input;
  if (kind === "boolean") {
    input = h("input", { type: "checkbox", id, name: spec.name, checked: !!value, disabled: opts.readonly });
  } else if (kind === "enum") {
    input = h("select", { id, name: spec.name, disabled: opts.readonly },
      // a choice reads like the field labels ("clutch_ramp_time" -> "Clutch ramp time"); the value stays
      spec.enum.map((v) => h("option", { value: String(v), selected: String(v) === String(value) }, typeof v === "string" ? humanize(v) : String(v))));
  } else {
    input = h("input", {
      type: "text", id, name: spec.name, value: valueText(value), readonly: opts.readonly,
      inputmode: kind === "number" || kind === "integer" ? "decimal" : null,
      autocomplete: "off", spellcheck: "false",
      placeholder: kind === "list" ? "e.g. 0, 0.5, 1 (or 0; 0,5; 1)" : opts.placeholder || null,
    });
  }
  input.setAttribute("aria-describedby", `${hintId} ${errId}`);
  const bounds = boundsText(spec);
  const hintParts = [spec.description, bounds ? `(${bounds})` : "", kind === "list" ? "a list: 0, 0.5, 1 — or with decimal commas 0; 0,5; 1" : ""];
  const hint = h("span.hint", { id: hintId }, hintParts.filter(Boolean).join(" "));
  const unit = h("span.unit", { "aria-label": `unit ${unitText(spec.unit) || "none"}` }, unitLabel(spec.unit));
  const row = kind === "boolean"
    ? h("div.field.field-check", { dataset: { name: spec.name } }, h("div.check", input, label), hint, err)
    : (kind === "enum" || kind === "string") && !unitText(spec.unit)
      ? h("div.field", { dataset: { name: spec.name } }, label, input, hint, err) // no unit slot for a choice
      : h("div.field", { dataset: { name: spec.name } }, label, h("div.input-unit", input, unit), hint, err);

  function setError(msg) {
    err.textContent = msg || "";
    row.classList.toggle("invalid", !!msg);
    if (msg) input.setAttribute("aria-invalid", "true");
    else input.removeAttribute("aria-invalid");
  }
  function read() {
    if (kind === "boolean") return { value: input.checked };
    if (kind === "enum") {
      const raw = input.value;
      const orig = spec.enum.find((v) => String(v) === raw);
      return { value: orig === undefined ? raw : orig };
    }
    const text = input.value.trim();
    if (text === "") return { empty: true, value: null };
    if (kind === "list") {
      // "0, 0.3, 0.6" or, with decimal commas, "0; 0,3; 0,6" (a ";" separates, so "," is decimal)
      const parts = (text.includes(";") ? text.split(/\s*;\s*/) : text.split(/,\s*|\s+/)).filter(Boolean).map((p) => p.trim());
      const nums = parts.map(parseNumber);
      if (nums.every((x) => !Number.isNaN(x))) {
        const bad = nums.map((x) => checkBounds(spec, x)).find(Boolean);
        return { value: nums, error: bad || null };
      }
      return { value: parts };
    }
    if (kind === "number" || kind === "integer") {
      const v = parseNumber(text);
      if (Number.isNaN(v)) return { error: "enter a number (e.g. 12.5)" };
      if (kind === "integer" && !Number.isInteger(v)) return { error: "enter a whole number" };
      return { value: v, error: checkBounds(spec, v) };
    }
    return { value: text };
  }
  function setValue(v) {
    if (kind === "boolean") input.checked = !!v;
    else input.value = valueText(v);
  }
  return { el: row, name: spec.name, spec, input, unitEl: unit, hintEl: hint, read, setError, setValue };
}

/** A phone's width (the CSS's one-column breakpoint). */
export const onPhone = () => typeof window !== "undefined" && window.matchMedia("(max-width: 640px)").matches;

const SWITCH_GROUP = 3; // this many on/off fields in a row are one group

/**
 * The fields' elements, with every run of SWITCH_GROUP or more consecutive on/off fields (the handling
 * lab's model-variant effects) in one compact group: a disclosure whose summary says which are off,
 * open on a wide screen and closed on a phone (four switches with their explanations were 520 px of
 * a phone's page, before the Run button).
 */
function groupSwitches(fields) {
  const out = [];
  for (let i = 0; i < fields.length;) {
    let j = i;
    while (j < fields.length && kindOf(fields[j].spec) === "boolean") j++;
    if (j - i < SWITCH_GROUP) { out.push(...fields.slice(i, Math.max(j, i + 1)).map((f) => f.el)); i = Math.max(j, i + 1); continue; }
    const group = fields.slice(i, j);
    const summary = h("summary");
    const say = () => {
      const off = group.filter((f) => !f.read().value).map((f) => humanize(f.name).toLowerCase());
      summary.textContent = `${group.length} switches: ${off.length ? `${off.join(", ")} off` : "all on"}`;
    };
    group.forEach((f) => f.input.addEventListener("change", say));
    say();
    out.push(h("details.switch-group", { open: !onPhone(), dataset: { testid: "switch-group" } }, summary,
      h("div.switch-list", group.map((f) => f.el))));
    i = j;
  }
  return out;
}

/**
 * A group of fields. read() -> {values, errors}; empty optional fields are left out so the
 * server's default applies. showErrors(apiError, prefix) puts each message next to its field.
 */
export function paramForm(specs, opts = {}) {
  const fields = specs.map((s) => paramField(s, { value: opts.values ? opts.values[s.name] : undefined, readonly: opts.readonly }));
  const el = h("div.form-grid", groupSwitches(fields));
  const byName = Object.fromEntries(fields.map((f) => [f.name, f]));
  return {
    el, fields, byName,
    read() {
      const values = {};
      const errors = {};
      for (const f of fields) {
        const r = f.read();
        if (r.error) errors[f.name] = r.error;
        else if (!r.empty) values[f.name] = r.value;
      }
      return { values, errors };
    },
    clearErrors() { fields.forEach((f) => f.setError("")); },
    /** Show {name: msg}; returns the messages that matched no field. */
    showErrors(map) {
      const rest = [];
      for (const [k, msg] of Object.entries(map)) {
        const name = opts.prefix && k.startsWith(`${opts.prefix}.`) ? k.slice(opts.prefix.length + 1).split(".")[0] : k.split(".").pop();
        const field = byName[name] || byName[k];
        if (field) field.setError(msg);
        else rest.push(`${k}: ${msg}`);
      }
      const first = fields.find((f) => f.el.classList.contains("invalid"));
      if (first) first.input.focus();
      return rest;
    },
  };
}

/** A read-only list of parameter values (a student's fixed parameters). */
export function paramTable(specsWithValues) {
  return h("table.params",
    h("caption.visually-hidden", "Parameters"),
    h("thead", h("tr", h("th", { scope: "col" }, "Parameter"), h("th", { scope: "col" }, "Value"), h("th", { scope: "col" }, "Unit"))),
    h("tbody", specsWithValues.map((p) => h("tr",
      h("th", { scope: "row", title: p.description || "" }, humanize(p.name), p.symbol ? [" ", symbolNode(p.symbol)] : null),
      h("td.num", p.hidden && (p.value === undefined || p.value === null) ? "hidden" : fmtValue(p.value)),
      h("td.unit", unitLabel(p.unit))))));
}

function fmtValue(v) {
  if (Array.isArray(v)) return v.map((x) => fmt(x)).join(", ");
  return fmt(v, 6);
}
