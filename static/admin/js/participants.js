// The participants table, filtered in the browser.
import { loadData, h, fill, renderNav, withQuery, query, stateBadge, poolBadges, condBadge, ruleFlags, decisionBadge, num, duration, when, ago, shortId, STATE_LABELS, RULE_LABELS } from "./common.js";

let rows = [];
const filters = { text: "", state: "", pool: "", condition: "", rule: "" };

function matches(p) {
  const t = filters.text.trim().toLowerCase();
  if (t && !p.public_id.includes(t) && !(p.external_id || "").toLowerCase().includes(t)) return false;
  if (filters.state && p.state !== filters.state) return false;
  if (filters.pool === "live" && p.pool !== "live") return false;
  if (filters.pool === "pilot" && (p.pool !== "pilot" || p.is_bot)) return false;
  if (filters.pool === "bot" && !p.is_bot) return false;
  if (filters.condition && !p.robots.some((r) => r.condition === filters.condition)) return false;
  const fired = p.rules.fired.map((r) => r.rule);
  if (filters.rule === "any" && !fired.length) return false;
  if (filters.rule === "none" && fired.length) return false;
  if (filters.rule && !["any", "none"].includes(filters.rule) && !fired.includes(filters.rule)) return false;
  return true;
}

function robotCell(r) {
  if (!r) return h("td", {}, "–");
  return h("td", {}, h("span", { class: "small mono" }, r.robot_id), " ", condBadge(r.condition), h("div", { class: "small" }, `IoU ${num(r.iou)} · reward ${num(r.reward, 1)}`));
}

function table() {
  const shown = rows.filter(matches);
  const positions = Math.max(0, ...rows.map((p) => p.robots.length));
  const body = h("tbody", {}, ...shown.map((p) => h("tr", { class: p.state === "excluded" ? "excluded" : null, "data-participant": p.public_id },
    h("td", {}, h("a", { href: withQuery(`/admin/participants/${p.public_id}`), class: "mono" }, shortId(p.public_id))),
    h("td", {}, ...poolBadges(p), p.external_id ? h("div", { class: "small mono muted" }, p.external_id) : null),
    h("td", {}, stateBadge(p.state), p.exclusion ? h("div", { class: "small muted" }, p.exclusion.reason) : null),
    h("td", { class: "rules" }, ...ruleFlags(p), p.rules_changed ? h("span", { class: "small muted", title: "the study file's rules changed since this was recorded" }, " (rules changed)") : null),
    h("td", {}, decisionBadge(p)),
    h("td", { class: "mono small" }, `${p.current_page} (${p.page_number}/${p.pages})`),
    h("td", { class: "small" }, when(p.started_at)),
    h("td", { class: "small" }, ago(p.last_seen_at)),
    h("td", { class: "num" }, duration(p.seconds_total)),
    ...Array.from({ length: positions }, (_, k) => robotCell(p.robots.find((r) => r.position === k + 1))))));
  return [
    h("p", { class: "muted small", id: "shown-count" }, `${shown.length} of ${rows.length} participants shown.`),
    h("div", { class: "table-wrap" }, h("table", { id: "participants" },
      h("thead", {}, h("tr", {}, h("th", {}, "id"), h("th", {}, "who"), h("th", {}, "state"), h("th", {}, "rules"), h("th", {}, "platform"), h("th", {}, "page"),
        h("th", {}, "started"), h("th", {}, "last seen"), h("th", { class: "num" }, "total"),
        ...Array.from({ length: positions }, (_, k) => h("th", {}, `robot ${k + 1}`)))),
      body)),
  ];
}

function select(name, label, options) {
  const el = h("select", { id: `filter-${name}`, name }, h("option", { value: "" }, "all"), ...options.map(([v, t]) => h("option", { value: v }, t)));
  el.addEventListener("change", () => { filters[name] = el.value; redraw(); });
  return h("label", {}, label, el);
}

let holder;
function redraw() { holder.replaceChildren(...table()); }

async function load() {
  rows = await loadData(`/api/admin/participants${query()}`);
  if (!rows) return;
  const conds = [...new Set(rows.flatMap((p) => p.robots.map((r) => r.condition)))];
  const search = h("input", { type: "search", id: "filter-text", placeholder: "public or platform id" });
  search.addEventListener("input", () => { filters.text = search.value; redraw(); });
  holder = h("div");
  fill(
    h("h1", {}, "Participants"),
    h("div", { class: "filters" },
      h("label", {}, "search", search),
      select("state", "state", Object.entries(STATE_LABELS)),
      select("pool", "who", [["live", "crowd platform"], ["pilot", "pilots"], ["bot", "bots"]]),
      select("condition", "condition (any robot)", conds.map((c) => [c, c])),
      select("rule", "exclusion rules", [["any", "any rule fired"], ["none", "no rule fired"], ...Object.entries(RULE_LABELS)])),
    holder);
  redraw();
}

renderNav("participants");
load();
