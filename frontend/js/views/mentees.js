// An observer's (LMS Mentor's) view of an assignment: the progress of the students the LMS named as
// theirs, the gradebook's columns without the answers (GET /assignments/{id}/mentees).

import { h, append } from "../dom.js";
import { api } from "../api.js";
import { fmtScore } from "../format.js";
import { gradeCell, taskHeader, taskLegend } from "./gradecells.js";

export function menteeProgress(assignment, lab) {
  const card = h("section.card.mentees", { dataset: { testid: "mentee-progress" }, "aria-labelledby": "mentees-title" },
    h("h2#mentees-title", "Progress of the students you mentor"),
    h("p.muted", "You observe this course (your LMS role is Mentor): you can try the lab, but not submit answers. "
      + "Below: the students your LMS names as yours, with their attempts and results so far."));
  api.get(`/assignments/${assignment.id}/mentees`).then((book) => {
    const tasks = (book.tasks || []).map((id) => (lab.tasks || []).find((t) => t.id === id) || { id });
    const rows = book.rows || [];
    const notHere = book.not_here
      ? h("p.hint", `${book.not_here} more student(s) your LMS names have not opened this vdlab course yet.`) : null;
    if (!rows.length) {
      append(card, h("p.empty", book.not_here ? "None of the students you mentor has opened vdlab yet." : "Your LMS names no students you mentor in this course."), notHere);
      return;
    }
    append(card, h("div.table-wrap", { tabindex: "0", role: "region", "aria-label": "Mentees' progress (scrolls sideways)" },
      h("table.data.gradebook", { dataset: { testid: "mentees" } },
        h("thead", h("tr", h("th", { scope: "col" }, "Student"), h("th", { scope: "col" }, "Attempts"), h("th", { scope: "col" }, "Best score"),
          tasks.map((t, i) => taskHeader(t, i)))),
        h("tbody", rows.map((r) => h("tr", { dataset: { student: (r.student || {}).username } },
          h("th", { scope: "row" }, (r.student || {}).name || (r.student || {}).username),
          h("td.num", r.attempts ?? 0), h("td.num.score", fmtScore(r.best_score)),
          tasks.map((t) => gradeCell((r.tasks || {})[t.id]))))))),
      taskLegend(tasks), notHere);
  }).catch((err) => append(card, h("p.error", { role: "alert" }, `The mentees' progress could not be loaded: ${err.message}`)));
  return card;
}
