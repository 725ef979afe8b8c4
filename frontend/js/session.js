// Who is signed in (null until known / when signed out).
import { api, clearLabCache } from "./api.js";

export const session = { user: null, checked: false };

export async function loadSession() {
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
  clearLabCache();
  sessionStorage.removeItem("vdlab_csrf");
  document.dispatchEvent(new CustomEvent("vdlab:session"));
}
