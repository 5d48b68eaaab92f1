// The way back to the crowd platform at the end of a visit: the end state's code (to copy, or
// submitted with the HIT on MTurk) and a link back, as the server's `end` says
// (app/study/ends.py). Every end page, and the entry's "already taken" and "closed" answers,
// show it.
import { h } from "./lib/dom.js";

function copyButton(code) {
  const copy = h("button", { type: "button", id: "copy-code" }, "Copy code");
  copy.addEventListener("click", async () => {
    try { await navigator.clipboard.writeText(code); copy.textContent = "Copied"; } catch (err) { copy.textContent = "Select the code to copy it"; }
  });
  return copy;
}

// Nodes to place in a card: what to tell the platform, then the buttons (one .actions row,
// after the page's own `before` buttons).
export function returnBlock(end, { completed = false, before = [] } = {}) {
  const nodes = [];
  const buttons = [...before];
  if (!end) return buttons.length ? [h("div", { class: "actions" }, ...buttons)] : [];
  const where = end.platform_label || "the recruitment platform";
  const box = h("div", { class: "return", "data-end-state": end.state, id: "platform-return" });
  if (end.code) {
    box.append(
      h("p", {}, completed ? "Your completion code:" : `Your code for ${where}:`),
      h("div", { class: "code-box", id: "completion-code" }, end.code),
    );
    buttons.push(copyButton(end.code));
  } else if (end.state === "already_taken") {
    // Their first visit may have completed: asking them to return the study would cost them it.
  } else if (end.platform === "prolific") {
    box.append(h("p", {}, "Please return this study on Prolific (the “Return” button on the study's page), so that the place goes to someone else."));
  } else if (end.platform === "mturk") {
    box.append(h("p", {}, "Please return this HIT on MTurk (the “Return” button), so that it goes to someone else."));
  }
  if (end.pilot && end.platform !== "none") {
    box.append(h("p", { class: "notice" }, `This is a pilot session: a ${where} participant would be given this here; nothing is sent to ${where}.`));
  }
  if (end.redirect_url) {
    buttons.push(h("a", { class: "button primary", href: end.redirect_url, id: "return-link" }, `Return to ${where}`));
  }
  if (end.mturk_submit_url && end.code) {
    buttons.push(h(
      "form",
      { method: "POST", action: end.mturk_submit_url, id: "mturk-submit" },
      h("input", { type: "hidden", name: "assignmentId", value: end.mturk_assignment_id || "" }),
      h("input", { type: "hidden", name: "completionCode", value: end.code }),
      h("input", { type: "hidden", name: "endState", value: end.state }),
      h("button", { class: "primary", type: "submit" }, "Submit the HIT"),
    ));
  }
  if (box.childNodes.length) nodes.push(box);
  if (buttons.length) nodes.push(h("div", { class: "actions" }, ...buttons));
  return nodes;
}
