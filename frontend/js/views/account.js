// My account: change my password. Accounts made with a one-time password are nudged here.
import { h, append, clear } from "../dom.js";
import { api } from "../api.js";
import { navigate } from "../router.js";
import { session } from "../session.js";

const MIN = 8;

/** Whether to nudge the user to change the password: the server says so for one-time passwords. */
export function mustChangePassword(user = session.user) {
  return Boolean(user && user.must_change_password);
}

/** A new sign-in shows the nudge again even if "Later" was clicked in an earlier one. */
export function rememberSignIn() {
  sessionStorage.removeItem("vdlab:nudge-later");
}

function markChanged(user) {
  if (!user) return;
  user.must_change_password = false;
  document.dispatchEvent(new CustomEvent("vdlab:session"));
}

/** The banner shown above every page while the password should be changed. */
export function passwordNudge() {
  const host = h("div.nudge-host");
  const update = () => {
    clear(host);
    if (!mustChangePassword() || location.hash.startsWith("#/account") || sessionStorage.getItem("vdlab:nudge-later")) return;
    append(host, h("div.notice.warning.nudge", { role: "status", dataset: { testid: "password-nudge" } },
      h("strong", "You signed in with a one-time password. "),
      "Choose your own password now: the one-time password was shown to your teacher. ",
      h("a", { href: "#/account/password", dataset: { testid: "nudge-change" } }, "Change my password"), " ",
      h("button.btn.small.ghost", { type: "button", onclick: () => { sessionStorage.setItem("vdlab:nudge-later", "1"); update(); } }, "Later")));
  };
  document.addEventListener("vdlab:session", update);
  document.addEventListener("vdlab:rendered", update);
  return host;
}

export function passwordView(_params, query) {
  const ids = { cur: "pw-current", neu: "pw-new", rep: "pw-repeat" };
  const mk = (id, auto) => h("input", { id, type: "password", autocomplete: auto, required: true, "aria-describedby": `${id}-hint ${id}-err` });
  const cur = mk(ids.cur, "current-password");
  const neu = mk(ids.neu, "new-password");
  const rep = mk(ids.rep, "new-password");
  const err = {
    cur: h("span.field-error", { id: `${ids.cur}-err`, role: "alert" }),
    neu: h("span.field-error", { id: `${ids.neu}-err`, role: "alert" }),
    rep: h("span.field-error", { id: `${ids.rep}-err`, role: "alert" }),
  };
  const status = h("p.status", { role: "status", "aria-live": "polite", dataset: { testid: "password-status" } });
  const formErr = h("p.error", { role: "alert" });
  const submit = h("button.btn.primary", { type: "submit" }, "Change password");
  const nudge = mustChangePassword()
    ? h("p.notice.warning", "You are using a one-time password. Choose your own: at least 8 characters, and not one you use elsewhere.")
    : null;
  const field = (key, label, hint) => h("div.field", { class: "" },
    h("label", { for: ids[key] }, label), key === "cur" ? cur : key === "neu" ? neu : rep,
    h("span.hint", { id: `${ids[key]}-hint` }, hint || ""), err[key]);
  const form = h("form.card.password-card", { novalidate: true, dataset: { testid: "password-form" } },
    h("h1", "Change my password"),
    nudge,
    h("p.muted", `Signed in as ${session.user ? session.user.username : ""}. Changing the password signs you out everywhere else.`),
    field("cur", "Current password", "The one you signed in with (a one-time password works here)."),
    field("neu", "New password", `At least ${MIN} characters.`),
    field("rep", "Repeat the new password"),
    formErr, h("div.actions", submit, h("a.btn.ghost", { href: "#/courses" }, "Cancel")), status);
  const setErr = (key, msg) => {
    err[key].textContent = msg || "";
    const input = { cur, neu, rep }[key];
    if (msg) input.setAttribute("aria-invalid", "true"); else input.removeAttribute("aria-invalid");
  };
  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    ["cur", "neu", "rep"].forEach((k) => setErr(k, ""));
    formErr.textContent = "";
    status.textContent = "";
    let first = null;
    const bad = (k, m) => { setErr(k, m); first = first || { cur, neu, rep }[k]; };
    if (!cur.value) bad("cur", "enter your current password");
    if (neu.value.length < MIN) bad("neu", `at least ${MIN} characters`);
    else if (neu.value === cur.value) bad("neu", "choose a password different from the current one");
    if (rep.value !== neu.value) bad("rep", "the two new passwords differ");
    if (first) { first.focus(); return; }
    submit.disabled = true;
    try {
      await api.post("/auth/password", { current_password: cur.value, new_password: neu.value });
      markChanged(session.user);
      form.reset();
      status.textContent = "Your password was changed. Use the new one next time you sign in.";
      if (query && query.next && query.next.startsWith("/")) navigate(`#${query.next}`);
    } catch (e) {
      const map = e.fieldMap ? e.fieldMap() : {};
      let shown = false;
      for (const [k, m] of Object.entries(map)) {
        const key = /current/.test(k) ? "cur" : /new/.test(k) ? "neu" : null;
        if (key) { setErr(key, m); shown = true; }
      }
      if (shown) (map.current_password ? cur : neu).focus();
      else formErr.textContent = e.status === 429 ? `${e.message.charAt(0).toUpperCase()}${e.message.slice(1)}.` : e.message; // 429: the server says it once, with the wait in seconds
    } finally {
      submit.disabled = false;
    }
  });
  return h("div.center", form);
}
