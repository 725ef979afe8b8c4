// LTI 1.3 pages: choose what a deep link from the LMS places (teachers), register platforms (admins),
// and the AGS score log (a card on the class analytics page).
import { h, append, clear } from "../dom.js";
import { api, items } from "../api.js";
import { fmtDate, fmtScore } from "../format.js";

/** #/lti/deep-link/:launch: the teacher picks an assignment of the course (or a lab for a new one). */
export async function deepLinkView({ launch }) {
  const { course_id: courseId } = await api.get(`/lti/deep-link/${encodeURIComponent(launch)}`);
  const [assignments, labs] = await Promise.all([api.get(`/courses/${courseId}/assignments`), api.get("/labs")]);
  const status = h("p.status", { role: "status" });
  const choices = [
    ...items(assignments).map((a) => ({ value: `a:${a.id}`, label: a.title, hint: a.lab })),
    ...items(labs).map((l) => ({ value: `l:${l.id}`, label: `New assignment: ${l.title}`, hint: l.id })),
  ];
  const radios = choices.map((c, i) => h("div.choice", h("label",
    h("input", { type: "radio", name: "dl-choice", value: c.value, checked: i === 0 ? true : null }), ` ${c.label} `, h("span.muted", c.hint))));
  const form = h("form.card", { dataset: { testid: "deep-link" } }, h("fieldset", h("legend", "Place in the LMS course"), radios),
    status, h("button.btn.primary", { type: "submit" }, "Add to the LMS"));
  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const picked = form.querySelector("input[name=dl-choice]:checked");
    if (!picked) { status.textContent = "Choose an assignment or a lab."; return; }
    const [kind, id] = picked.value.split(/:(.*)/);
    status.textContent = "Sending to the LMS…";
    try {
      const out = await api.post(`/lti/deep-link/${encodeURIComponent(launch)}`, kind === "a" ? { assignment_id: Number(id) } : { lab: id });
      // the signed response goes to the LMS as a form post (the LMS's deep_link_return_url); the server
      // checked it is http(s), and so does the page: a javascript: URL would run in vdlab's origin
      if (!["http:", "https:"].includes(new URL(out.return_url, location.href).protocol)) {
        status.textContent = "The LMS's return address is not an http(s) URL: nothing was sent.";
        return;
      }
      const post = h("form", { method: "POST", action: out.return_url }, h("input", { type: "hidden", name: "JWT", value: out.jwt }));
      document.body.append(post);
      post.submit();
    } catch (err) {
      status.textContent = err.message || String(err);
    }
  });
  return h("section", h("h1", "Add vdlab to your LMS course"), choices.length ? form : h("p.empty", "No labs installed."));
}

/** #/admin/lti: the registered platforms and the values to paste into an LMS. */
export async function ltiAdminView() {
  const data = await api.get("/lti/platforms");
  const tool = data.tool;
  const list = h("div");
  const render = (rows) => {
    clear(list);
    append(list, rows.length
      ? h("table.data", { dataset: { testid: "lti-platforms" } },
          h("thead", h("tr", ["Name", "Issuer", "Client id", "Deployments", ""].map((t) => h("th", { scope: "col" }, t)))),
          h("tbody", rows.map((p) => h("tr", h("td", p.name), h("td", p.issuer), h("td", p.client_id), h("td", p.deployment_ids.join(", ")),
            h("td", h("button.btn.small.ghost", { type: "button", onclick: async () => {
              await api.del(`/lti/platforms/${p.id}`);
              render(items(await api.get("/lti/platforms")));
            } }, "Remove"))))))
      : h("p.empty", "No platform registered yet."));
  };
  render(data.items);
  const field = (name, label, hint = "") => h("div.field", h("label", { for: `lti-${name}` }, label),
    h("input", { id: `lti-${name}`, name, required: name !== "name" && name !== "auth_audience" ? true : null, placeholder: hint }));
  const err = h("p.error", { role: "alert" });
  const form = h("form.card", { dataset: { testid: "lti-register" } }, h("h2", "Register a platform"),
    h("div.form-grid", field("name", "Name", "Canvas (school)"), field("issuer", "Issuer", "https://canvas.instructure.com"),
      field("client_id", "Client id"), field("deployment_ids", "Deployment ids (comma separated)"),
      field("auth_login_url", "Authorisation (OIDC) URL"), field("auth_token_url", "Token URL"), field("jwks_url", "Platform JWKS URL"),
      field("auth_audience", "Token audience (optional)")),
    err, h("button.btn.primary", { type: "submit" }, "Register"));
  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    err.textContent = "";
    const body = Object.fromEntries(new FormData(form).entries());
    body.deployment_ids = String(body.deployment_ids || "").split(",").map((s) => s.trim()).filter(Boolean);
    if (!body.auth_audience) delete body.auth_audience;
    try {
      await api.post("/lti/platforms", body);
      form.reset();
      render(items(await api.get("/lti/platforms")));
    } catch (e) {
      err.textContent = e.message || String(e);
    }
  });
  const urls = h("dl.tool-urls", { dataset: { testid: "lti-tool-urls" } },
    [["OIDC login URL", tool.login_url], ["Redirect / launch URL", tool.launch_url], ["Deep linking URL", tool.deep_linking_url],
      ["Public JWKS URL", tool.jwks_url], ["Domain", tool.domain]].map(([k, v]) => [h("dt", k), h("dd", h("code", v))]));
  return h("section", h("h1", "LMS platforms (LTI 1.3)"),
    h("div.card", h("h2", "Values to paste into the LMS"), urls, h("p.muted", "See docs/LTI.md for Canvas and Moodle.")),
    list, form);
}

/** The AGS log of one assignment: what went to the LMS gradebook (nothing shown when it has no LMS link). */
export async function scoreLogCard(id) {
  const log = await api.get(`/assignments/${id}/lti/scores`).catch(() => null);
  if (!log || !log.total) return null;
  const status = h("p.status", { role: "status" });
  const resend = h("button.btn.small", { type: "button", onclick: async () => {
    const r = await api.post(`/assignments/${id}/lti/scores/resend`, {});
    status.textContent = `${r.requeued} failed send(s) queued again.`;
  } }, "Send failed scores again");
  return h("article.card", { dataset: { testid: "lti-score-log" } }, h("h2", "Scores sent to the LMS"),
    h("table.data", h("thead", h("tr", ["Student", "Status", "Score", "Tries", "Sent", "Last error"].map((t) => h("th", { scope: "col" }, t)))),
      h("tbody", log.items.map((i) => h("tr", { class: i.status === "failed" ? "bad" : null },
        h("td", i.student.name || i.student.username), h("td", i.status), h("td.num", fmtScore(i.score)), h("td.num", i.tries),
        h("td", i.sent_at ? fmtDate(i.sent_at) : "–"), h("td", i.last_error || ""))))),
    log.items.some((i) => i.status === "failed") ? resend : null, status);
}

/** "Sync roster from the LMS" for a course linked to an LMS course (nothing otherwise). */
export function rosterSyncControl(courseId, onDone) {
  const host = h("div.actions", { dataset: { testid: "lti-roster-sync" } });
  api.get(`/courses/${courseId}/lti`).then((info) => {
    if (!info.roster_service) return;
    const status = h("span.status", { role: "status" });
    const button = h("button.btn", { type: "button", onclick: async () => {
      button.disabled = true;
      status.textContent = "Asking the LMS…";
      try {
        const r = await api.post(`/courses/${courseId}/lti/roster-sync`, {});
        status.textContent = `${r.members} members in the LMS: ${r.new_memberships} added here (${r.new_accounts} new accounts), ${r.inactive} inactive left as they are.`;
        onDone();
      } catch (e) {
        status.textContent = e.message || String(e);
      } finally { button.disabled = false; }
    } }, "Sync roster from the LMS");
    append(host, button, " ", status);
  }, () => {});
  return host;
}
