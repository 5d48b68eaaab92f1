// The debrief, with optional comments; finishing it shows the completion code.
import { h, paragraphs, actions, errorLine, busy } from "../lib/dom.js";
import { send } from "../ui.js";

export function render(page, ctx) {
  const comments = h("textarea", { id: "comments", maxlength: 5000 });
  // What is typed is kept as the page's draft until the server has it.
  const draft = ctx.draft();
  const saved = draft.read();
  if (saved && typeof saved.comments === "string") comments.value = saved.comments;
  comments.addEventListener("input", () => draft.save({ comments: comments.value }));
  const error = errorLine();
  const go = h("button", { class: "primary", type: "button" }, "Finish");
  go.addEventListener("click", busy(go, () => send(ctx, { comments: comments.value.trim() || null }, error)));
  return h(
    "div",
    { class: "card" },
    h("h1", {}, "Thank you"),
    ...paragraphs(page.content.paragraphs),
    h("label", { for: "comments" }, "Comments ", h("span", { class: "field-note" }, "(optional: anything you would like to tell us)")),
    comments,
    error.el,
    actions(go),
  );
}
