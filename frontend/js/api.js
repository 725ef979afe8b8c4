// The API client: JSON in/out, the CSRF header on every state-changing request, one error shape.

const BASE = "/api/v1";
const SAFE = new Set(["GET", "HEAD", "OPTIONS"]);

export class ApiError extends Error {
  constructor(status, code, message, fields = []) {
    super(message);
    this.status = status;
    this.code = code;
    this.fields = fields || [];
  }
  /** {"parameters.vehicle_mass": "msg"} for showing messages next to fields. */
  fieldMap() {
    const out = {};
    for (const f of this.fields) out[f.field] = out[f.field] ? `${out[f.field]}; ${f.message}` : f.message;
    return out;
  }
}

let onUnauthorized = () => {};
export function setUnauthorizedHandler(fn) { onUnauthorized = fn; }

// A bearer token instead of the session cookie: the sign-in of an LMS launch inside a frame where
// third-party cookies are blocked (see session.js). Kept for the tab (sessionStorage) when it can be.
const BEARER_KEY = "vdlab_bearer";
let bearer = null;
try { bearer = sessionStorage.getItem(BEARER_KEY); } catch { /* storage blocked: memory only */ }
/** Whether this tab can keep the bearer across a page load (sessionStorage; blocked in some LMS frames). */
export function tabStorageWorks() {
  try { sessionStorage.setItem("vdlab_probe", "1"); sessionStorage.removeItem("vdlab_probe"); return true; } catch { return false; }
}

export function setBearer(token) {
  bearer = token || null;
  try {
    if (bearer) sessionStorage.setItem(BEARER_KEY, bearer);
    else sessionStorage.removeItem(BEARER_KEY);
  } catch { /* storage blocked: memory only */ }
}

/** Whether requests sign in with a bearer token (links to the API then carry no credentials). */
export function hasBearer() { return Boolean(bearer); }

export function csrfToken() {
  const m = document.cookie.split(";").map((c) => c.trim()).find((c) => c.startsWith("vdlab_csrf="));
  if (m) return decodeURIComponent(m.slice("vdlab_csrf=".length));
  try { return sessionStorage.getItem("vdlab_csrf") || ""; } catch { return ""; } // storage blocked in an LMS frame
}

async function errorFrom(resp) {
  let body = null;
  try { body = await resp.json(); } catch { /* not JSON */ }
  const e = body && body.error;
  if (e) return new ApiError(resp.status, e.code || "error", e.message || resp.statusText, e.fields || []);
  if (body && body.detail) {
    const fields = Array.isArray(body.detail)
      ? body.detail.map((d) => ({ field: (d.loc || []).filter((p) => p !== "body").join("."), message: d.msg }))
      : [];
    return new ApiError(resp.status, "error", typeof body.detail === "string" ? body.detail : "invalid request", fields);
  }
  return new ApiError(resp.status, "error", `${resp.status} ${resp.statusText}`);
}

/**
 * request("POST", "/runs", {json}) -> parsed JSON (or null for 204).
 * opts: json (object body), body (raw body), headers, raw (return the Response), quiet401 (no redirect).
 */
export async function request(method, path, opts = {}) {
  const headers = { Accept: "application/json", ...(opts.headers || {}) };
  let body = opts.body;
  if (opts.json !== undefined) {
    headers["Content-Type"] = "application/json";
    body = JSON.stringify(opts.json);
  }
  if (bearer) headers.Authorization = `Bearer ${bearer}`;
  else if (!SAFE.has(method)) headers["X-CSRF-Token"] = csrfToken();
  let resp;
  try {
    resp = await fetch(BASE + path, { method, headers, body, credentials: "same-origin" });
  } catch (err) {
    throw new ApiError(0, "network", "the server cannot be reached; check the connection and try again");
  }
  if (!resp.ok) {
    const err = await errorFrom(resp);
    if (resp.status === 401 && bearer) setBearer(null); // expired: a password sign-in's cookie must not lose to it
    if (resp.status === 401 && !opts.quiet401) onUnauthorized(err);
    throw err;
  }
  if (opts.raw) return resp;
  if (resp.status === 204) return null;
  const type = resp.headers.get("content-type") || "";
  return type.includes("json") ? resp.json() : resp.text();
}

export const api = {
  get: (path, opts) => request("GET", path, opts),
  post: (path, json, opts = {}) => request("POST", path, { ...opts, json }),
  put: (path, json, opts = {}) => request("PUT", path, { ...opts, json }),
  patch: (path, json, opts = {}) => request("PATCH", path, { ...opts, json }),
  del: (path, opts) => request("DELETE", path, opts),
  url: (path) => BASE + path,
};

/** Lists may be paged ({items, total}) or plain arrays: always give an array. */
export function items(result) {
  if (Array.isArray(result)) return result;
  if (result && Array.isArray(result.items)) return result.items;
  return [];
}

// Lab details rarely change: cache them for the page's life (per signed-in user: what a lab
// detail holds depends on the role, so signing out empties the cache).
const labCache = new Map();
export function clearLabCache() { labCache.clear(); }
export function getLab(id) {
  if (!labCache.has(id)) {
    const p = api.get(`/labs/${encodeURIComponent(id)}`);
    p.catch(() => labCache.delete(id));
    labCache.set(id, p);
  }
  return labCache.get(id);
}
