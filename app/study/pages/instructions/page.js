// Instructions and one comprehension question, to be answered correctly before going on.
import { h, paragraphs, actions, errorLine, busy, scrollText } from "../lib/dom.js";
import { send } from "../ui.js";

export function render(page, ctx) {
  const c = page.content;
  const options = h("div", { class: "choices", role: "radiogroup", "aria-labelledby": "question" }, c.options.map((text, i) =>
    h("label", { class: "choice" }, h("input", { type: "radio", name: "choice", value: i }), h("span", {}, text))));
  // The answer chosen is kept as the page's draft until the server has it.
  const draft = ctx.draft();
  const saved = draft.read();
  const restored = saved ? options.querySelector(`input[value="${Number(saved.choice)}"]`) : null;
  if (restored) restored.checked = true;
  options.addEventListener("change", () => {
    const picked = options.querySelector("input:checked");
    if (picked) draft.save({ choice: Number(picked.value) });
  });
  const error = errorLine();
  const hint = h("p", { class: "notice", role: "alert", tabindex: -1, id: "check-hint" });
  hint.hidden = true;
  const go = h("button", { class: "primary", type: "button" }, "Continue");
  go.addEventListener("click", busy(go, async () => {
    const picked = options.querySelector("input:checked");
    if (!picked) return error.show("Please choose an answer.");
    const answer = await send(ctx, { choice: Number(picked.value) }, error);
    if (answer && !answer.advanced) {
      hint.textContent = answer.message;
      hint.hidden = false;
      picked.checked = false;
      // The button was disabled while sending, which dropped the focus to the body.
      hint.focus();
    }
  }));
  return h(
    "div",
    { class: "card" },
    h("h1", {}, "How the study works"),
    scrollText("How the study works", ...paragraphs(c.paragraphs)),
    h("h2", {}, "A quick check"),
    h("p", { id: "question" }, c.question),
    options,
    hint,
    error.el,
    actions(go),
  );
}
