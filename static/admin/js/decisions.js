// What to tell the crowd platform about each participant: lists of ids to paste per decision,
// and the table with each one's reason (decisions.csv is the same).
import { loadData, h, fill, renderNav, withQuery, query, shortId } from "./common.js";

const SHOWN = [
  ["approve", "Approve", "Completed: pay them (an exclusion from the data is not a reason to reject)."],
  ["reject", "Reject", "Failed the attention checks the study's rules reject for. Give each one's reason below."],
  ["return", "Ask to return", "Declined, screened out by the browser check, or dropped out: they should return the study (a timed-out place frees itself)."],
  ["pending", "Still in progress", "Decide once they finish or time out."],
];

function how(d) {
  if (d.platform === "mturk") {
    return "MTurk decides per assignment: the lists hold assignment ids (the table also has each worker id). Approve and reject in the requester page, or with the batch's results CSV.";
  }
  return "On Prolific: Submissions → “Bulk approve” takes the approve list as it is (one id per line). Reject each listed submission with its reason; ask the return list to return the study.";
}

function copyButton(area, label) {
  const button = h("button", { type: "button", class: "copy" }, `Copy ${label}`);
  button.addEventListener("click", async () => {
    area.select();
    try { await navigator.clipboard.writeText(area.value); } catch (err) { document.execCommand("copy"); /* no clipboard API (plain http): the selection is copied */ }
    button.textContent = "Copied";
  });
  return button;
}

function list(d, [key, title, text]) {
  const rows = d.rows.filter((r) => r.decision === key);
  const ids = rows.map((r) => (d.platform === "mturk" ? r.assignment_id || r.external_id : r.external_id));
  const area = h("textarea", { class: "paste", readonly: true, id: `paste-${key}`, "aria-label": `${title}: platform ids, one per line` });
  area.value = ids.join("\n");
  return h("section", { class: "card", "data-decision": key },
    h("h2", {}, `${title} `, h("span", { class: "muted small" }, `(${rows.length})`)),
    h("p", { class: "small muted" }, text),
    rows.length ? [area, copyButton(area, title.toLowerCase())] : h("p", { class: "muted" }, "Nobody."));
}

function table(d) {
  if (!d.rows.length) return h("p", { class: "muted", id: "no-platform" }, "No participant came from the crowd platform yet (pilots, bots and anonymous entries have no platform id).");
  return h("div", { class: "table-wrap" }, h("table", { id: "decisions" },
    h("thead", {}, h("tr", {}, h("th", {}, "platform id"), d.platform === "mturk" ? h("th", {}, "assignment") : null, h("th", {}, "decision"), h("th", {}, "reason"), h("th", {}, "participant"))),
    h("tbody", {}, ...d.rows.map((r) => h("tr", { "data-participant": r.participant_id },
      h("td", { class: "mono" }, r.external_id),
      d.platform === "mturk" ? h("td", { class: "mono" }, r.assignment_id || "–") : null,
      h("td", {}, h("span", { class: `badge decision ${r.decision}` }, r.decision)),
      h("td", { class: "small" }, r.reason),
      h("td", {}, h("a", { href: withQuery(`/admin/participants/${r.participant_id}`), class: "mono" }, shortId(r.participant_id))))))));
}

function render(d) {
  const reject = d.reject_attention_failures
    ? `The study's rules reject a completed participant who failed at least ${d.reject_attention_failures} attention checks (study file: exclusion.reject_attention_failures).`
    : "The study's rules reject nobody (exclusion.reject_attention_failures = 0).";
  fill(
    h("h1", {}, "Platform decisions"),
    h("p", { class: "muted" }, how(d), " ", reject, " ", h("a", { href: d.csv_url, download: "decisions.csv", id: "decisions-csv" }, "decisions.csv")),
    h("div", { class: "grid cols-2" }, ...SHOWN.map((s) => list(d, s))),
    h("section", { class: "card" }, h("h2", {}, "Every platform participant"), table(d)));
}

renderNav("decisions");
loadData(`/api/admin/decisions${query()}`).then((d) => d && render(d));
