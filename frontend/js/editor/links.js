// Where the lab page meets the model editor (issue 23): the link to the editor and a model task's
// place on the Evaluate tab (a model is built and submitted in the editor, not typed in a field).
import { h } from "../dom.js";
import { renderInline } from "../markdown.js";

export const BUILDER_LAB = "driveline-builder";

/** The editor's address for this lab page, or null when the lab has nothing to model. */
export function modelEditorHref(ctx) {
  const tasks = (ctx.me && ctx.me.tasks) || ctx.lab.tasks || [];
  const modelling = ctx.lab.id === BUILDER_LAB || tasks.some((t) => t.kind === "model");
  if (!modelling) return null;
  return ctx.assignment ? `#/model/assignment/${ctx.assignment.id}` : "#/model/sandbox";
}

export function modelEditorLink(ctx) {
  const href = modelEditorHref(ctx);
  return href ? h("p", h("a.btn", { href, dataset: { testid: "open-model-editor" } }, "Open the model editor")) : null;
}

/** The body of a model task on the Evaluate tab: its prompt and the way to the editor. */
export function modelTaskBody(task, n, ctx) {
  const href = ctx.assignment ? `#/model/assignment/${ctx.assignment.id}` : "#/model/sandbox";
  return [h("p", h("strong", `${n + 1}. `), renderInline(h("span.prompt"), task.prompt || task.id)),
    task.hint ? renderInline(h("p.hint.task-hint"), `Hint: ${task.hint}`) : null,
    h("p.hint", "Model task: build the model in the editor and submit it there; the result shows here too. "),
    h("a.btn.small", { href, dataset: { testid: `model-task-link-${task.id}` } }, "Build and submit in the model editor")];
}
