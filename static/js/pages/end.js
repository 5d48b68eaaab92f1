// The last pages: debrief (with optional comments), the completion code, and terminal texts.
import { h, paragraphs, actions, errorLine, busy } from "../ui.js";
import { send } from "./common.js";

export function debrief(page, ctx) {
  const comments = h("textarea", { id: "comments", maxlength: 5000 });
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

export function complete(page) {
  const c = page.content;
  const parts = [h("h1", {}, "Study complete"), ...paragraphs(c.paragraphs)];
  parts.push(h("p", {}, "Your completion code:"), h("div", { class: "code-box", id: "completion-code" }, c.completion_code));
  const copy = h("button", { type: "button" }, "Copy code");
  copy.addEventListener("click", async () => {
    try { await navigator.clipboard.writeText(c.completion_code); copy.textContent = "Copied"; } catch (err) { copy.textContent = "Select the code to copy it"; }
  });
  const buttons = [copy];
  if (c.redirect_url) buttons.push(h("a", { class: "button primary", href: c.redirect_url, id: "return-link" }, "Return to the recruitment platform"));
  if (c.mturk_submit_url) {
    buttons.push(h(
      "form",
      { method: "POST", action: c.mturk_submit_url },
      h("input", { type: "hidden", name: "assignmentId", value: c.mturk_assignment_id || "" }),
      h("input", { type: "hidden", name: "completionCode", value: c.completion_code }),
      h("button", { class: "primary", type: "submit" }, "Submit the HIT"),
    ));
  }
  return h("div", { class: "card" }, ...parts, actions(...buttons));
}

export function terminal(title) {
  return (page) => h("div", { class: "card" }, h("h1", {}, title), ...paragraphs(page.content.paragraphs));
}
