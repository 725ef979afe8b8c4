// Tiny DOM helpers. Everything user-supplied goes in as text nodes (never innerHTML).

/**
 * h("button.primary", {onclick, type: "button"}, "Run") -> element.
 * Children: strings (text nodes), nodes, arrays, null/false (skipped).
 * Attributes: on* -> listeners, class/className, dataset {}, style {}, boolean attrs, others via setAttribute.
 */
export function h(tag, attrs, ...children) {
  const [nameId, ...classes] = tag.split(".");
  const [name, id] = nameId.split("#");
  const el = document.createElement(name || "div");
  if (id) el.id = id;
  if (classes.length) el.className = classes.join(" ");
  if (attrs && (typeof attrs !== "object" || attrs instanceof Node || Array.isArray(attrs))) {
    children.unshift(attrs);
    attrs = null;
  }
  for (const [k, v] of Object.entries(attrs || {})) {
    if (v === undefined || v === null || v === false) continue;
    if (k.startsWith("on") && typeof v === "function") el.addEventListener(k.slice(2), v);
    else if (k === "class" || k === "className") el.className = [el.className, v].filter(Boolean).join(" ");
    else if (k === "dataset") Object.assign(el.dataset, v);
    else if (k === "style" && typeof v === "object") Object.assign(el.style, v);
    else if (k === "value") el.value = v;
    else if (k === "checked") el.checked = !!v;
    else if (v === true) el.setAttribute(k, "");
    else el.setAttribute(k, String(v));
  }
  append(el, children);
  return el;
}

/** Like Element.append, but null / undefined / false children are skipped (not "null" text). */
export function append(el, ...children) {
  for (const c of children.flat(Infinity)) {
    if (c === null || c === undefined || c === false) continue;
    el.append(c instanceof Node ? c : document.createTextNode(String(c)));
  }
  return el;
}

export function clear(el) {
  while (el.firstChild) el.removeChild(el.firstChild);
  return el;
}

let uid = 0;
export function uniqueId(prefix = "id") {
  uid += 1;
  return `${prefix}-${uid}`;
}

/** A status line that announces changes to screen readers. */
export function statusLine(cls = "status") {
  return h(`p.${cls}`, { role: "status", "aria-live": "polite" });
}

export function errorBox(message) {
  return h("p.error", { role: "alert" }, message);
}

/** Download a Blob or string as a file. */
export function saveFile(name, content, type = "text/plain") {
  const blob = content instanceof Blob ? content : new Blob([content], { type });
  const url = URL.createObjectURL(blob);
  const a = h("a", { href: url, download: name, style: { display: "none" } });
  document.body.append(a);
  a.click();
  setTimeout(() => { URL.revokeObjectURL(url); a.remove(); }, 1000);
}
