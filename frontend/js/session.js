// Who is signed in (null until known / when signed out).
import { api, clearLabCache, setBearer, tabStorageWorks } from "./api.js";

export const session = { user: null, checked: false };

/**
 * An LMS launch without cookies in a frame that keeps no storage lands on /?lti_session=<one-time
 * code>#/...: swap it for a bearer token (kept in memory). Where the tab keeps storage the launch page
 * swapped its code itself, so a code in the address came from somewhere else (a link someone passed
 * on, to sign this tab in as them): it is dropped unused.
 */
async function takeLtiSession() {
  const params = new URLSearchParams(location.search);
  const code = params.get("lti_session");
  if (!code) return;
  params.delete("lti_session");
  const rest = params.toString();
  history.replaceState(null, "", `${location.pathname}${rest ? `?${rest}` : ""}${location.hash}`);
  if (tabStorageWorks()) return;
  const out = await api.post("/lti/session", { code }, { quiet401: true });
  setBearer(out.access_token);
}

export async function loadSession() {
  try {
    await takeLtiSession();
  } catch { /* an old or used code: signed out, the LMS link signs in again */ }

  try {
    session.user = await api.get("/auth/me", { quiet401: true });
  } catch (err) {
    session.user = null;
    if (err.status !== 401) throw err;
  }
  session.checked = true;
  document.dispatchEvent(new CustomEvent("vdlab:session"));
  return session.user;
}

export function isStaff(user = session.user) {
  return !!user && (user.role === "teacher" || user.role === "admin");
}

export async function logout() {
  try { await api.post("/auth/logout", {}, { quiet401: true }); } catch { /* already signed out */ }
  session.user = null;
  setBearer(null);
  clearLabCache();
  try { sessionStorage.removeItem("vdlab_csrf"); } catch { /* storage blocked in an LMS frame */ }
  document.dispatchEvent(new CustomEvent("vdlab:session"));
}
