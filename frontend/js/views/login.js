import { h } from "../dom.js";
import { api } from "../api.js";
import { navigate } from "../router.js";
import { session, loadSession } from "../session.js";
import { rememberSignIn } from "./account.js";

export async function loginView(_params, query) {
  if (!session.checked) await loadSession().catch(() => null);
  const next = query.next && query.next.startsWith("/") ? query.next : "/courses";
  if (session.user) { setTimeout(() => navigate(`#${next}`, { replace: true })); return h("div"); }
  const user = h("input", { id: "login-username", name: "username", autocomplete: "username", required: true, autocapitalize: "none", spellcheck: "false" });
  const pass = h("input", { id: "login-password", name: "password", type: "password", autocomplete: "current-password", required: true });
  const err = h("p.error", { role: "alert", id: "login-error" });
  const submit = h("button.btn.primary", { type: "submit" }, "Sign in");
  const form = h("form.card.login-card", { novalidate: true },
    h("h1", "Sign in to vdlab"),
    h("p.muted", "Virtual vehicle-dynamics labs: your own parameters, simulations, plots and graded answers."),
    h("div.field", h("label", { for: "login-username" }, "Username"), user),
    h("div.field", h("label", { for: "login-password" }, "Password"), pass),
    err, submit);
  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    err.textContent = "";
    if (!user.value.trim() || !pass.value) { err.textContent = "Enter your username and password."; (user.value.trim() ? pass : user).focus(); return; }
    submit.disabled = true;
    submit.textContent = "Signing in…";
    try {
      const res = await api.post("/auth/login", { username: user.value.trim(), password: pass.value }, { quiet401: true });
      if (res && res.csrf_token) sessionStorage.setItem("vdlab_csrf", res.csrf_token);
      session.user = res.user || (await loadSession());
      rememberSignIn();
      document.dispatchEvent(new CustomEvent("vdlab:session"));
      navigate(`#${next}`, { replace: true });
    } catch (e) {
      err.textContent = e.status === 401 ? "Wrong username or password." : e.status === 429 ? `${e.message.charAt(0).toUpperCase()}${e.message.slice(1)}.` : e.message; // 429: the server says it once, with the wait in seconds
      pass.select();
    } finally {
      submit.disabled = false;
      submit.textContent = "Sign in";
    }
  });
  return h("div.center", form);
}
