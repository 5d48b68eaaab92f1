// Seven-point agreement with each statement about the robot just met.
import { h, paragraphs, actions, errorLine, busy } from "../lib/dom.js";
import { send } from "../ui.js";

export const wide = true;

export function render(page, ctx) {
  const c = page.content;
  const rows = c.items.map((item) => h(
    "tr",
    { "data-item": item.key },
    h("th", { class: "statement", scope: "row" }, item.text),
    c.labels.map((label, i) => h("td", {}, h("input", { type: "radio", name: item.key, value: i + 1, "aria-label": `${item.text}: ${label}` }))),
  ));
  const table = h(
    "table",
    { class: "likert" },
    h("thead", {}, h("tr", {}, h("th", {}), c.labels.map((label) => h("th", { scope: "col" }, label)))),
    h("tbody", {}, rows),
  );
  // The answers given so far, kept as the page's draft until the server has them.
  const draft = ctx.draft();
  const saved = draft.read();
  if (saved && typeof saved === "object") {
    for (const row of rows) {
      const input = row.querySelector(`input[value="${Number(saved[row.dataset.item])}"]`);
      if (input) input.checked = true;
    }
  }
  table.addEventListener("change", () => {
    const given = {};
    for (const row of rows) {
      const picked = row.querySelector("input:checked");
      if (picked) given[row.dataset.item] = Number(picked.value);
    }
    draft.save(given);
  });
  const error = errorLine();
  let tried = false; // statements are marked missing only after a first Continue
  const check = () => {
    const answers = {};
    let missing = 0;
    for (const row of rows) {
      const picked = row.querySelector("input:checked");
      row.classList.toggle("missing", !picked);
      if (picked) answers[row.dataset.item] = Number(picked.value); else missing += 1;
    }
    if (missing) error.show(`Please answer every statement (${missing} left).`); else error.hide();
    return missing ? null : answers;
  };
  // Each answer given after the message updates it, so it never counts rows already answered.
  table.addEventListener("change", () => { if (tried) check(); });
  const go = h("button", { class: "primary", type: "button" }, "Continue");
  go.addEventListener("click", busy(go, async () => {
    tried = true;
    const answers = check();
    if (answers) await send(ctx, { ratings: answers }, error);
  }));
  return h("div", { class: "card" }, h("h1", {}, `Your view of ${page.robot.name}`), ...paragraphs(c.paragraphs), table, error.el, actions(go));
}
