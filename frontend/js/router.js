// Hash routing: "#/assignments/7/execute" -> the matching view. Back/forward and deep links work
// because the hash is the only state of where you are.

const routes = [];
let notFound = null;
let cleanup = null;
let renderToken = 0;

/** route("/assignments/:id/:tab?", view): view(params, query) returns a Node or Promise<Node>. */
export function route(pattern, view) {
  const keys = [];
  const rx = new RegExp(
    "^" +
      pattern.replace(/\/:(\w+)(\?)?/g, (_m, key, opt) => {
        keys.push(key);
        return opt ? "(?:/([^/]+))?" : "/([^/]+)";
      }) +
      "/?$",
  );
  routes.push({ rx, keys, view });
}

export function setNotFound(view) { notFound = view; }

export function currentPath() {
  const raw = location.hash.replace(/^#/, "") || "/";
  const [path, q = ""] = raw.split("?");
  return { path, query: Object.fromEntries(new URLSearchParams(q)) };
}

export function navigate(hash, { replace = false } = {}) {
  const target = hash.startsWith("#") ? hash : `#${hash}`;
  if (replace) {
    history.replaceState(null, "", target);
    render();
  } else if (location.hash === target) {
    render();
  } else {
    location.hash = target;
  }
}

/** Views register a function to stop timers, animations and polls when the page changes. */
export function onLeave(fn) {
  const prev = cleanup;
  cleanup = () => { try { fn(); } finally { if (prev) prev(); } };
}

let outlet = null;
let guard = null;
let subroute = null;

/** The current view handles some hash changes itself (e.g. switching a tab): fn(path, query) -> true. */
export function handleSubroutes(fn) { subroute = fn; }
export function start(el, beforeEach) {
  outlet = el;
  guard = beforeEach;
  window.addEventListener("hashchange", () => {
    const { path, query } = currentPath();
    if (subroute && subroute(path, query)) return;
    render();
  });
  return render();
}

export async function render() {
  const token = ++renderToken;
  subroute = null;
  if (cleanup) { const c = cleanup; cleanup = null; c(); }
  const { path, query } = currentPath();
  let match = null;
  for (const r of routes) {
    const m = path.match(r.rx);
    if (m) {
      const params = {};
      r.keys.forEach((k, i) => { params[k] = m[i + 1] === undefined ? undefined : decodeURIComponent(m[i + 1]); });
      match = { view: r.view, params };
      break;
    }
  }
  if (guard) {
    const redirect = await guard(path, query);
    if (token !== renderToken) return;
    if (redirect) { navigate(redirect, { replace: true }); return; }
  }
  const view = match ? match.view : notFound;
  outlet.setAttribute("aria-busy", "true");
  let node;
  try {
    node = await view(match ? match.params : {}, query);
  } catch (err) {
    node = errorView(err);
  }
  if (token !== renderToken) return; // a newer navigation won
  outlet.replaceChildren(node);
  outlet.removeAttribute("aria-busy");
  const heading = outlet.querySelector("h1");
  if (heading) { heading.setAttribute("tabindex", "-1"); heading.focus({ preventScroll: true }); }
  window.scrollTo(0, 0);
  document.dispatchEvent(new CustomEvent("vdlab:rendered", { detail: { path } }));
}

function errorView(err) {
  const el = document.createElement("section");
  el.className = "card";
  const h1 = document.createElement("h1");
  h1.textContent = err && err.status === 404 ? "Not found" : "Something went wrong";
  const p = document.createElement("p");
  p.className = "error";
  p.textContent = (err && err.message) || String(err);
  el.append(h1, p);
  if (err && err.status !== 401) console.warn("view failed:", err);
  return el;
}
