// LTI platform storage (1EdTech "LTI Client Side postMessages"): the OIDC state and nonce kept in the
// LMS's storage frame instead of a third-party cookie. Loaded by the two pages the server renders
// (backend/lti/platform_storage.py): the login page puts state and nonce there and goes on to the
// LMS's auth URL; the launch page gets them back, compares, and posts the launch again with the
// header that says it checked (no other site can send that header), swaps the launch's one-time code
// for a bearer token kept for the tab, and opens the app.
import { api, setBearer, tabStorageWorks } from "./api.js";

const data = JSON.parse(document.getElementById("lti-storage-data").textContent);
const errorBox = document.getElementById("lti-storage-error");
const TIMEOUT_MS = 3000;

function storageFrame() {
  const parent = window.parent !== window ? window.parent : window.opener;
  if (!parent) return null;
  if (data.target === "_parent") return parent;
  try { return parent.frames[data.target] || null; } catch { return null; }
}

let counter = 0;
/** One request to the platform's storage frame; resolves with its answer (from the platform's origin only). */
function ask(subject, payload) {
  return new Promise((resolve, reject) => {
    const frame = storageFrame();
    if (!frame) { reject(new Error("the LMS frame has no storage (open the link from the LMS)")); return; }
    const id = `vdlab-${Date.now()}-${++counter}-${Math.random().toString(36).slice(2)}`;
    const timer = setTimeout(() => { window.removeEventListener("message", onMessage); reject(new Error("the LMS did not answer")); }, TIMEOUT_MS);
    function onMessage(ev) {
      const msg = ev.data;
      if (ev.origin !== data.origin || !msg || typeof msg !== "object" || msg.message_id !== id || msg.subject !== `${subject}.response`) return;
      clearTimeout(timer);
      window.removeEventListener("message", onMessage);
      if (msg.error) reject(new Error(msg.error.message || msg.error.code || "refused by the LMS"));
      else resolve(msg);
    }
    window.addEventListener("message", onMessage);
    frame.postMessage({ subject, message_id: id, ...payload }, data.origin);
  });
}

async function login() {
  try {
    await Promise.all([
      ask("lti.put_data", { key: `state_${data.state}`, value: data.state }),
      ask("lti.put_data", { key: `nonce_${data.nonce}`, value: data.nonce }),
    ]);
  } catch { /* no platform storage after all: the state cookie set with this page is the fallback */ }
  location.replace(data.auth_url);
}

async function launch() {
  const [state, nonce] = await Promise.all([
    ask("lti.get_data", { key: `state_${data.state}` }),
    ask("lti.get_data", { key: `nonce_${data.nonce}` }),
  ]);
  if (state.value !== data.state || nonce.value !== data.nonce) throw new Error("this launch was not started in this browser");
  const resp = await fetch("/api/v1/lti/launch", {
    method: "POST", credentials: "omit",
    headers: { Accept: "application/json", [data.header]: "checked" },
    body: new URLSearchParams({ id_token: data.id_token, state: data.state }),
  });
  const out = await resp.json().catch(() => null);
  if (!resp.ok || !out || !out.location || !out.session_code) throw new Error((out && out.error && out.error.message) || `${resp.status} ${resp.statusText}`);
  // The one-time code is swapped here, by the page that did the launch, where the tab can keep the
  // token: a code in an address could be handed to someone else, whose tab would then be signed in as
  // the launcher (session.js takes a code from the address only where the tab keeps nothing).
  if (!tabStorageWorks()) { location.replace(`/?lti_session=${encodeURIComponent(out.session_code)}${out.location.slice(1)}`); return; }
  const session = await api.post("/lti/session", { code: out.session_code }, { quiet401: true });
  setBearer(session.access_token); // kept for the tab: the app's page reads it (api.js)
  location.replace(out.location);
}

(data.step === "login" ? login() : launch()).catch((err) => {
  errorBox.textContent = `vdlab could not sign you in through the LMS: ${err.message}. Open the activity again from your course.`;
});
