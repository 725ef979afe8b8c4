// My courses; one course (students: assignments with due dates and scores; teachers: also the roster).
import { h, append, clear, saveFile } from "../dom.js";
import { api, getLab, items } from "../api.js";
import { fmtDate, fmtScore } from "../format.js";
import { navigate } from "../router.js";
import { session, isStaff } from "../session.js";
import { rosterSyncControl } from "./lti.js";

export async function coursesView() {
  const courses = items(await api.get("/courses"));
  const list = courses.length
    ? h("ul.card-list", courses.map((c) => h("li.card.course-card",
        h("h2", h("a", { href: `#/courses/${c.id}` }, c.title || c.code)),
        h("p.muted", c.code, " · ", c.my_role === "teacher" || c.my_role === "admin" ? "you teach this course" : "you are enrolled"))))
    : h("p.empty", isStaff() ? "No courses yet: create the first one below." : "You are not enrolled in a course yet. Ask your teacher, or try the labs in the sandbox.");
  const page = h("section", h("h1", isStaff() ? "Courses" : "My courses"), list);
  if (isStaff()) append(page, createCourseForm());
  append(page, h("p", h("a", { href: "#/sandbox" }, "Open the sandbox"), " to run any lab with any parameters (ungraded)."));
  return page;
}

function createCourseForm() {
  const code = h("input", { id: "course-code", name: "code", required: true, placeholder: "e.g. SD2231-2025" });
  const title = h("input", { id: "course-title", name: "title", required: true, placeholder: "e.g. Vehicle dynamics" });
  const codeErr = h("span.field-error", { role: "alert" });
  const titleErr = h("span.field-error", { role: "alert" });
  const err = h("p.error", { role: "alert" });
  const form = h("form.card", { dataset: { testid: "create-course" } },
    h("h2", "Create a course"),
    h("div.form-grid",
      h("div.field", h("label", { for: "course-code" }, "Course code"), code, codeErr),
      h("div.field", h("label", { for: "course-title" }, "Title"), title, titleErr)),
    err, h("button.btn.primary", { type: "submit" }, "Create course"));
  form.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    err.textContent = codeErr.textContent = titleErr.textContent = "";
    if (!code.value.trim()) { codeErr.textContent = "required"; code.focus(); return; }
    if (!title.value.trim()) { titleErr.textContent = "required"; title.focus(); return; }
    try {
      const c = await api.post("/courses", { code: code.value.trim(), title: title.value.trim() });
      navigate(`#/courses/${c.id}`);
    } catch (e) {
      const f = e.fieldMap();
      codeErr.textContent = f.code || "";
      titleErr.textContent = f.title || "";
      if (!f.code && !f.title) err.textContent = e.message;
    }
  });
  return form;
}

export async function courseView({ id }) {
  const course = await api.get(`/courses/${id}`);
  let assignments = [];
  let listError = null;
  try { assignments = items(await api.get(`/courses/${id}/assignments`)); } catch (e) { listError = e; }
  const role = course.my_role || (isStaff() ? "teacher" : "student");
  const teacher = role === "teacher" || role === "admin";
  const page = h("section",
    h("nav.breadcrumb", { "aria-label": "Breadcrumb" }, h("a", { href: "#/courses" }, "Courses"), " / ", course.code),
    h("h1", course.title || course.code));
  // the labs' titles, as the lab page shows them (an id is no name for a student)
  const labTitles = Object.fromEntries(await Promise.all([...new Set(assignments.map((a) => a.lab || a.lab_id))]
    .map((labId) => getLab(labId).then((l) => [labId, l.title], () => [labId, labId]))));
  const table = assignmentsTable(assignments, teacher, id, labTitles);
  if (listError) append(table, h("p.error", `The assignments could not be loaded: ${listError.message}`));
  append(page, table);
  if (teacher) append(page, rosterSection(id));
  return page;
}

function assignmentsTable(assignments, teacher, courseId, labTitles = {}) {
  const card = h("section.card", h("div.card-head", h("h2", "Assignments"),
    teacher ? h("a.btn.primary", { href: `#/teach/courses/${courseId}/assignments/new`, dataset: { testid: "new-assignment" } }, "New assignment") : null));
  if (!assignments.length) {
    append(card, h("p.empty", teacher ? "No assignments yet." : "No assignments yet in this course."));
    return card;
  }
  const head = teacher
    ? ["Assignment", "Lab", "Due", "Attempts", ""]
    : ["Assignment", "Lab", "Due", "Attempts used", "Best score"];
  const now = Date.now();
  append(card, h("div.table-wrap", h("table.data",
    h("thead", h("tr", head.map((t) => h("th", { scope: "col" }, t)))),
    h("tbody", assignments.map((a) => {
      const overdue = a.due_at && new Date(a.due_at).getTime() < now;
      const due = h("td", { class: overdue ? "overdue" : "" }, fmtDate(a.due_at), overdue ? " (past)" : "");
      const name = teacher
        ? h("td", h("a", { href: `#/teach/assignments/${a.id}/gradebook` }, a.title))
        : h("td", h("a", { href: `#/assignments/${a.id}/explore` }, a.title));
      if (teacher) {
        return h("tr", name, h("td", labTitles[a.lab || a.lab_id] || a.lab || a.lab_id), due, h("td", a.max_attempts ?? "unlimited"),
          h("td.actions",
            h("a", { href: `#/teach/assignments/${a.id}/edit` }, "Edit"), " ",
            h("a", { href: `#/teach/assignments/${a.id}/parameters` }, "Parameters"), " ",
            h("a", { href: `#/teach/assignments/${a.id}/gradebook` }, "Gradebook")));
      }
      const used = a.attempts_used ?? 0;
      return h("tr", name, h("td", labTitles[a.lab || a.lab_id] || a.lab || a.lab_id), due,
        h("td", a.max_attempts ? `${used} of ${a.max_attempts}` : String(used)),
        h("td.num", fmtScore(a.my_best_score)));
    })))));
  return card;
}

function rosterSection(courseId) {
  const card = h("section.card", { dataset: { testid: "roster" } }, h("h2", "Roster"));
  const tableHost = h("div.table-wrap");
  const passwords = h("div");
  async function refresh() {
    const members = items(await api.get(`/courses/${courseId}/members`));
    append(clear(tableHost), members.length
      ? h("table.data", h("thead", h("tr", ["Username", "Name", "E-mail", "Role", ""].map((t) => h("th", { scope: "col" }, t)))),
          h("tbody", members.map((m) => h("tr", h("td", m.user.username), h("td", m.user.name || ""), h("td", m.user.email || ""), h("td", m.role),
            h("td", m.user.id === session.user.id ? "" : h("button.btn.small.ghost", {
              type: "button", "aria-label": `Remove ${m.user.username}`,
              onclick: async () => { if (confirm(`Remove ${m.user.username} from the course?`)) { await api.del(`/courses/${courseId}/members/${m.user.id}`); refresh(); } },
            }, "Remove"))))))
      : h("p.empty", "No members yet."));
  }
  // CSV import
  const fileInput = h("input", { type: "file", id: "roster-file", accept: ".csv,text/csv" });
  const text = h("textarea", { id: "roster-csv", rows: 5, placeholder: "username,name,email\nanna,Anna Andersson,anna@example.org", spellcheck: "false" });
  const err = h("p.error", { role: "alert" });
  const upload = h("form.roster-upload", { dataset: { testid: "roster-upload" } },
    h("h3", "Import students from CSV"),
    h("p.hint", "Header line: username,name,email. New accounts get a one-time password, shown once after the import."),
    h("div.field", h("label", { for: "roster-file" }, "CSV file"), fileInput),
    h("div.field", h("label", { for: "roster-csv" }, "or paste CSV"), text),
    err, h("button.btn.primary", { type: "submit" }, "Import roster"));
  fileInput.addEventListener("change", async () => { if (fileInput.files[0]) text.value = await fileInput.files[0].text(); });
  upload.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    err.textContent = "";
    const csv = text.value.trim();
    if (!csv) { err.textContent = "Choose a CSV file or paste its text."; return; }
    const fd = new FormData();
    fd.append("file", new Blob([csv + "\n"], { type: "text/csv" }), "roster.csv");
    try {
      const res = await api.post(`/courses/${courseId}/members.csv`, undefined, { body: fd });
      showPasswords(passwords, res);
      text.value = "";
      fileInput.value = "";
      refresh();
    } catch (e) {
      err.textContent = e.message + (e.fields.length ? `: ${e.fields.map((f) => `${f.field} ${f.message}`).join("; ")}` : "");
    }
  });
  // one member
  const uname = h("input", { id: "member-username", required: true });
  const mname = h("input", { id: "member-name" });
  const mrole = h("select", { id: "member-role" }, h("option", { value: "student" }, "student"), h("option", { value: "teacher" }, "teacher"));
  const err2 = h("p.error", { role: "alert" });
  const one = h("form.add-member",
    h("h3", "Add one person"),
    h("div.form-grid",
      h("div.field", h("label", { for: "member-username" }, "Username"), uname),
      h("div.field", h("label", { for: "member-name" }, "Name"), mname),
      h("div.field", h("label", { for: "member-role" }, "Role"), mrole)),
    err2, h("button.btn", { type: "submit" }, "Add"));
  one.addEventListener("submit", async (ev) => {
    ev.preventDefault();
    err2.textContent = "";
    try {
      const res = await api.post(`/courses/${courseId}/members`, { username: uname.value.trim(), name: mname.value.trim() || undefined, role: mrole.value });
      if (res.password) showPasswords(passwords, { created: [{ username: res.user.username, password: res.password }], added: [], errors: [] });
      uname.value = mname.value = "";
      refresh();
    } catch (e) { err2.textContent = e.message; }
  });
  append(card, passwords, tableHost, rosterSyncControl(courseId, refresh), h("div.two-col", upload, one));
  refresh().catch((e) => append(tableHost, h("p.error", e.message)));
  return card;
}

function showPasswords(host, res) {
  const created = res.created || [];
  const errors = res.errors || [];
  const added = res.added || [];
  const box = h("div.notice.warning", { role: "alert", dataset: { testid: "one-time-passwords" } },
    h("h3", created.length ? "One-time passwords — copy them now" : "Import finished"),
    created.length ? h("p", "These passwords are shown only this once. Copy or download them and hand them to the students; they cannot be shown again.") : null,
    created.length ? h("table.data.passwords", h("thead", h("tr", h("th", { scope: "col" }, "Username"), h("th", { scope: "col" }, "One-time password"))),
      h("tbody", created.map((c) => h("tr", h("td", c.username), h("td", h("code.password", c.password)))))) : null,
    added.length ? h("p", `Added existing accounts: ${added.map((a) => (typeof a === "string" ? a : a.username)).join(", ")}`) : null,
    errors.length ? h("ul.error", errors.map((e) => h("li", `line ${e.line}: ${e.message}`))) : null,
    created.length ? h("div.actions",
      h("button.btn", { type: "button", onclick: () => navigator.clipboard && navigator.clipboard.writeText(created.map((c) => `${c.username},${c.password}`).join("\n")).catch(() => {}) }, "Copy to clipboard"),
      h("button.btn", { type: "button", onclick: () => saveFile("passwords.csv", "username,password\n" + created.map((c) => `${c.username},${c.password}`).join("\n") + "\n", "text/csv") }, "Download as CSV"),
      h("button.btn.ghost", { type: "button", onclick: () => clear(host) }, "I have copied them")) : null);
  append(clear(host), box);
}
