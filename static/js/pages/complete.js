// The completion code, and the way back to the recruitment platform (a link or the HIT form).
import { h, paragraphs, actions } from "../lib/dom.js";

export function render(page) {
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
