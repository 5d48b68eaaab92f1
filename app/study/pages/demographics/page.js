// Age, gender and prior experience with robots.
import { h, actions, errorLine, busy } from "../lib/dom.js";
import { send } from "../ui.js";

const GENDERS = [
  ["woman", "Woman"],
  ["man", "Man"],
  ["non_binary", "Non-binary"],
  ["self_describe", "Prefer to self-describe"],
  ["prefer_not_to_say", "Prefer not to say"],
];
const EXPERIENCE = [
  ["none", "None"],
  ["a_little", "A little (I have seen or read about robots)"],
  ["some", "Some (I have used or programmed a robot a few times)"],
  ["a_lot", "A lot (I regularly work with robots)"],
  ["professional", "Professional (robotics is my job or field of study)"],
];

// A named group of answers: a fieldset whose legend is the question.
function radios(name, legend, options, columns) {
  return h("fieldset", { class: "choice-group", id: `${name}-group` },
    h("legend", {}, legend),
    h("div", { class: `choices${columns ? " columns" : ""}` }, options.map(([value, label]) =>
      h("label", { class: "choice" }, h("input", { type: "radio", name, value }), h("span", {}, label)))));
}

export function render(page, ctx) {
  const age = h("input", { type: "number", id: "age", name: "age", min: page.content.min_age, max: 120, inputmode: "numeric", required: true });
  const genders = radios("gender", "Your gender", GENDERS, true);
  const selfText = h("input", { type: "text", id: "gender-self", maxlength: 100, "aria-label": "Your gender, in your words", placeholder: "Your gender, in your words" });
  selfText.hidden = true;
  // In the free cell after the answers, so showing it moves nothing down.
  genders.querySelector(".choices").append(selfText);
  genders.addEventListener("change", () => {
    const v = genders.querySelector("input:checked")?.value;
    selfText.hidden = v !== "self_describe";
  });
  const experience = radios("robotics_experience", "Your experience with robots", EXPERIENCE, false);
  // What is typed and chosen is kept as the page's draft until the server has it.
  const draft = ctx.draft();
  const saved = draft.read();
  const choose = (group, value) => {
    const input = [...group.querySelectorAll("input")].find((x) => x.value === value);
    if (input) input.checked = true;
  };
  if (saved && typeof saved === "object") {
    if (typeof saved.age === "string") age.value = saved.age;
    if (typeof saved.self === "string") selfText.value = saved.self;
    choose(genders, saved.gender);
    choose(experience, saved.experience);
    selfText.hidden = saved.gender !== "self_describe";
  }
  const saveDraft = () => draft.save({
    age: age.value,
    gender: genders.querySelector("input:checked")?.value || null,
    self: selfText.value,
    experience: experience.querySelector("input:checked")?.value || null,
  });
  const error = errorLine();
  const go = h("button", { class: "primary", type: "submit" }, "Continue");
  const form = h(
    "form",
    { class: "card", novalidate: true },
    h("h1", {}, "About you"),
    h("div", { class: "inline-field" }, h("label", { for: "age" }, "Your age ", h("span", { class: "field-note" }, "(in years)")), age),
    genders,
    experience,
    error.el,
    actions(go),
  );
  form.addEventListener("submit", (e) => e.preventDefault());
  form.addEventListener("input", () => { error.hide(); saveDraft(); });
  form.addEventListener("change", saveDraft);
  go.addEventListener("click", busy(go, async () => {
    const a = Number(age.value);
    const g = genders.querySelector("input:checked")?.value;
    const x = experience.querySelector("input:checked")?.value;
    if (!Number.isInteger(a) || a < page.content.min_age || a > 120) return error.show(`Please enter your age in years (${page.content.min_age} or older).`);
    if (!g) return error.show("Please choose an answer about your gender.");
    if (g === "self_describe" && !selfText.value.trim()) return error.show("Please describe your gender, or choose another answer.");
    if (!x) return error.show("Please choose how much experience you have with robots.");
    await send(ctx, {
      age: a,
      gender: g,
      gender_self_described: g === "self_describe" ? selfText.value.trim() : null,
      robotics_experience: x,
    }, error);
  }));
  return form;
}
