// The pieces of a grade table, shared by the teacher's gradebook and an observer's mentee progress:
// task columns numbered as on the student's Evaluate tab, what "Task n" means, one task's result.

import { h } from "../dom.js";
import { renderInline } from "../markdown.js";

export function plainPrompt(t) {
  return String(t.prompt || t.id).replace(/\$/g, "").replace(/\\[a-zA-Z]+/g, (m) => m.slice(1));
}

/** Column headers for tasks: "Task 1", numbered as on the student's Evaluate tab, prompt as title. */
export function taskHeader(t, i, extra = null) {
  return h("th", { scope: "col", title: plainPrompt(t), dataset: { task: t.id } }, `Task\u00a0${i + 1}`, extra);
}

/** What "Task n" means, with the prompts rendered like on the Evaluate tab. */
export function taskLegend(tasks) {
  return tasks.length ? h("ol.task-legend.hint", { "aria-label": "Tasks" }, tasks.map((t) => h("li", renderInline(h("span"), t.prompt || t.id)))) : null;
}

/** One task's credited result {correct, score, answer?, attempt?}: ✔, ✘ (with partial credit), or · (none). */
export function gradeCell(c) {
  if (!c || c.correct === null || c.correct === undefined) return h("td.cell.none", "·");
  const from = c.attempt ? ` (attempt ${c.attempt})` : ""; // which attempt the credit comes from
  const title = c.answer !== undefined && c.answer !== null ? `answer${from}: ${typeof c.answer === "object" ? JSON.stringify(c.answer) : c.answer}` : "";
  return h("td.cell", { class: c.correct ? "ok" : "bad", title },
    c.correct ? "✔" : "✘", c.score !== undefined && !c.correct && c.score > 0 ? ` ${Math.round(c.score * 100)}%` : "");
}
