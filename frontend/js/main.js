// The app shell: header with navigation and the user menu, routes, and the sign-in guard.
import { h, append, clear } from "./dom.js";
import { setUnauthorizedHandler } from "./api.js";
import { route, setNotFound, start, navigate, currentPath } from "./router.js";
import { session, loadSession, logout, isStaff } from "./session.js";
import { loginView } from "./views/login.js";
import { coursesView, courseView } from "./views/courses.js";
import { assignmentLabView, sandboxListView, sandboxLabView } from "./views/lab.js";
import { assignmentEditView, parametersView, gradebookView, studentAsView, auditView, classAnalyticsView } from "./views/teach.js";
import { passwordView, passwordNudge, mustChangePassword } from "./views/account.js";
import { deepLinkView, ltiAdminView } from "./views/lti.js";
import { modelAssignmentView, modelSandboxView } from "./editor/page.js"; // the model editor (issue 23)

const PUBLIC = new Set(["/login"]);

function header() {
  const nav = h("nav.main-nav", { "aria-label": "Main" });
  const menu = h("div.user-menu");
  const bar = h("header.topbar",
    h("a.brand", { href: "#/courses" }, h("span.logo", { "aria-hidden": "true" }, "◎"), "vdlab"),
    nav, menu);
  function update() {
    clear(nav);
    clear(menu);
    const u = session.user;
    if (!u) return;
    const here = currentPath().path;
    const link = (href, text) => h("a", { href, "aria-current": here.startsWith(href.slice(1)) ? "page" : null }, text);
    append(nav, link("#/courses", isStaff(u) ? "Courses" : "My courses"), link("#/sandbox", "Sandbox"));
    if (u.role === "admin") append(nav, link("#/admin/lti", "LMS platforms"));
    const btn = h("button.btn.ghost.user-button", { type: "button", "aria-haspopup": "true", "aria-expanded": "false", dataset: { testid: "user-menu" } },
      h("span.avatar", { "aria-hidden": "true" }, (u.name || u.username || "?").slice(0, 1).toUpperCase()),
      h("span", u.name || u.username));
    const out = h("button.menu-item", { type: "button", role: "menuitem", dataset: { testid: "logout" } }, "Sign out");
    const pw = h("a.menu-item", { href: "#/account/password", role: "menuitem", dataset: { testid: "change-password" } },
      "Change password", mustChangePassword(u) ? h("span.dot", { "aria-label": " (recommended)" }, " •") : null);
    const list = h("div.menu", { role: "menu", hidden: true },
      h("p.menu-info", `${u.username} · ${u.role}`), pw, out);
    const close = () => { list.hidden = true; btn.setAttribute("aria-expanded", "false"); };
    btn.addEventListener("click", () => {
      const open = list.hidden;
      list.hidden = !open;
      btn.setAttribute("aria-expanded", String(open));
      if (open) pw.focus();
    });
    const items = [pw, out];
    list.addEventListener("keydown", (ev) => {
      if (ev.key === "Escape") { close(); btn.focus(); return; }
      const i = items.indexOf(document.activeElement);
      if (ev.key === "ArrowDown" || ev.key === "ArrowUp") {
        ev.preventDefault();
        items[(i + (ev.key === "ArrowDown" ? 1 : items.length - 1)) % items.length].focus();
      }
    });
    pw.addEventListener("click", close);
    menu.addEventListener("focusout", (ev) => { if (!menu.contains(ev.relatedTarget)) close(); });
    closeMenu = close;
    out.addEventListener("click", async () => { await logout(); navigate("#/login"); });
    append(menu, btn, list);
  }
  let closeMenu = () => {};
  document.addEventListener("click", (ev) => { if (!menu.contains(ev.target)) closeMenu(); });
  document.addEventListener("vdlab:session", update);
  document.addEventListener("vdlab:rendered", update);
  return bar;
}

function notFound() {
  return h("section.card", h("h1", "Page not found"), h("p", "There is nothing at this address. "), h("a", { href: "#/courses" }, "Go to my courses"));
}

async function main() {
  const outlet = h("main#main", { tabindex: "-1" });
  const skip = h("a.skip-link", { href: "#main", onclick: (ev) => { ev.preventDefault(); outlet.focus(); } }, "Skip to content");
  const nudge = passwordNudge();
  document.body.replaceChildren(skip, header(), h("div.page-top", nudge), outlet, h("footer.footer", "vdlab · virtual vehicle-dynamics labs"));

  setUnauthorizedHandler(() => {
    session.user = null;
    const { path } = currentPath();
    if (!PUBLIC.has(path)) navigate(`#/login?next=${encodeURIComponent(location.hash.slice(1) || "/courses")}`, { replace: true });
  });

  route("/login", loginView);
  route("/courses", coursesView);
  route("/courses/:id", courseView);
  route("/assignments/:id/:tab?", assignmentLabView);
  route("/sandbox", sandboxListView);
  // the model editor (issue 23): a student's own model, the teacher's starting/reference models, a student's, the sandbox
  route("/model/sandbox", modelSandboxView);
  route("/model/assignment/:id/student/:user", modelAssignmentView);
  route("/model/assignment/:id/:which?", modelAssignmentView);
  route("/sandbox/:lab/:tab?", sandboxLabView);
  route("/teach/courses/:course/assignments/new", (p) => assignmentEditView({ course: p.course }));
  route("/teach/assignments/:id/edit", (p) => assignmentEditView({ id: p.id }));
  route("/teach/assignments/:id/parameters", parametersView);
  route("/teach/assignments/:id/gradebook", gradebookView);
  route("/teach/assignments/:id/students/:student", studentAsView);
  route("/account/password", passwordView);
  route("/teach/assignments/:id/audit", auditView);
  route("/teach/assignments/:id/analytics", classAnalyticsView);
  route("/lti/deep-link/:launch", deepLinkView);
  route("/admin/lti", ltiAdminView);
  route("/", () => { navigate("#/courses", { replace: true }); return h("div"); });
  setNotFound(notFound);

  await loadSession().catch(() => null);
  await start(outlet, async (path) => {
    if (PUBLIC.has(path)) return null;
    if (!session.user) return `#/login?next=${encodeURIComponent(location.hash.slice(1) || "/courses")}`;
    return null;
  });
}

main();
