// Shared by every dashboard page: API calls, the navigation bar, formatting. The DOM helpers
// and ApiError are the participant pages' own (static/js/lib/), so both sides build and fail
// the same way.
import { h } from "../../js/lib/dom.js";
import { ApiError, apiError, jsonInit } from "../../js/lib/http.js";

export { ApiError, h };

export function toLogin() {
  const next = location.pathname + location.search;
  location.assign(`/admin/login?next=${encodeURIComponent(next)}`);
}

export async function api(path, { method = "GET", body } = {}) {
  const r = await fetch(path, { ...jsonInit(method, body), credentials: "same-origin" });
  if (r.status === 401) {
    toLogin();
    throw new ApiError(401, "logged out");
  }
  if (!r.ok) throw await apiError(r);
  // An answer with no body (a DELETE's 204) is null.
  try { return await r.json(); } catch (err) { return null; }
}

// The view's query (study and the inclusion switches) travels with every link and call.
export const params = new URLSearchParams(location.search);
const KEPT = ["study", "include_pilots", "include_excluded", "include_rule_excluded"];

export function query(extra = {}) {
  const q = new URLSearchParams();
  for (const k of KEPT) if (params.get(k)) q.set(k, params.get(k));
  for (const [k, v] of Object.entries(extra)) {
    if (v === null || v === undefined || v === false) q.delete(k);
    else q.set(k, String(v));
  }
  const s = q.toString();
  return s ? `?${s}` : "";
}

export function withQuery(path, extra = {}) {
  const q = query(extra);
  if (!q) return path;
  return path + (path.includes("?") ? `&${q.slice(1)}` : q);
}

const PAGES = [
  ["overview", "/admin", "Overview"],
  ["participants", "/admin/participants", "Participants"],
  ["decisions", "/admin/decisions", "Decisions"],
  ["drawings", "/admin/drawings", "Drawings"],
  ["results", "/admin/results", "Results"],
  ["control", "/admin/control", "Study control"],
  ["exports", "/admin/exports", "Exports"],
];

function toggle(name, label, title) {
  const box = h("input", { type: "checkbox", id: `toggle-${name}`, checked: params.get(name) === "true" });
  box.addEventListener("change", () => {
    location.assign(location.pathname + query({ [name]: box.checked ? "true" : null }));
  });
  return h("label", { title }, box, label);
}

export async function renderNav(active) {
  const nav = document.getElementById("nav");
  const logout = h("button", { type: "button", id: "logout" }, "Log out");
  logout.addEventListener("click", async () => {
    try { await api("/api/admin/session", { method: "DELETE" }); } catch (err) { /* logged out either way */ }
    location.assign("/admin/login");
  });
  const study = h("span", { id: "study-picker" });
  nav.replaceChildren(h("div", { class: "nav-inner" },
    h("span", { class: "brand" }, "Calibrate"),
    ...PAGES.map(([key, href, label]) => h("a", { href: href + query(), class: key === active ? "active" : null }, label)),
    h("span", { class: "spacer" }),
    study,
    toggle("include_pilots", "pilots & bots", "Count pilot and bot participants too (left out by default)"),
    toggle("include_excluded", "excluded", "Count participants an experimenter excluded (left out by default)"),
    toggle("include_rule_excluded", "rule-excluded", "Count participants the study's exclusion rules exclude (left out by default)"),
    logout,
  ));
  try {
    const control = await api("/api/admin/control");
    if (control.studies.length > 1) {
      const current = params.get("study") || String(control.study.id);
      const select = h("select", { id: "study-select", "aria-label": "Study" },
        ...control.studies.map((s) => h("option", { value: s.id, selected: String(s.id) === current }, `${s.key}${s.served ? " (live)" : ""}`)));
      select.addEventListener("change", () => location.assign(location.pathname + query({ study: select.value })));
      study.replaceChildren(select);
    }
  } catch (err) { /* the page shows its own errors */ }
}

export function main() { return document.getElementById("main"); }

// Replace the page's content; null and false children (a section not shown) are skipped.
export function fill(...children) {
  main().replaceChildren(...children.flat().filter((c) => c !== null && c !== undefined && c !== false));
}

// A failed load: the page says why. A 401 has already gone to the login page.
export function showError(err) {
  if (err && err.status === 401) return;
  main().replaceChildren(h("div", { class: "notice bad", role: "alert" }, `Could not load this page: ${err.message}`));
}

// A page's data, or null once the page says why it could not be loaded.
export async function loadData(path) {
  try {
    return await api(path);
  } catch (err) {
    showError(err);
    return null;
  }
}

// -- formatting -------------------------------------------------------------------------

export function num(x, digits = 2) {
  return x === null || x === undefined || Number.isNaN(x) ? "–" : Number(x).toFixed(digits);
}

export function pval(p) {
  if (p === null || p === undefined) return "–";
  return p < 0.001 ? "<\u00a0.001" : p.toFixed(3);  // never broken over two lines
}

export function pct(x) {
  return x === null || x === undefined ? "–" : `${Math.round(100 * x)}%`;
}

export function duration(s) {
  if (s === null || s === undefined) return "–";
  if (s < 60) return `${s.toFixed(s < 10 ? 1 : 0)} s`;
  const m = Math.floor(s / 60);
  if (m < 60) return `${m} min ${Math.round(s - 60 * m)} s`;
  return `${Math.floor(m / 60)} h ${m % 60} min`;
}

export function when(iso) {
  if (!iso) return "–";
  const d = new Date(iso);
  const pad = (n) => String(n).padStart(2, "0");
  return `${d.getFullYear()}-${pad(d.getMonth() + 1)}-${pad(d.getDate())} ${pad(d.getHours())}:${pad(d.getMinutes())}:${pad(d.getSeconds())}`;
}

export function ago(iso) {
  if (!iso) return "–";
  const s = (Date.now() - new Date(iso).getTime()) / 1000;
  if (s < 60) return "just now";
  if (s < 3600) return `${Math.floor(s / 60)} min ago`;
  if (s < 86400) return `${Math.floor(s / 3600)} h ago`;
  return `${Math.floor(s / 86400)} d ago`;
}

export const STATE_LABELS = {
  started: "in progress",
  completed: "completed",
  dropped: "dropped",
  excluded: "excluded",
  declined: "declined",
  refused_browser: "browser refused",
};

export function stateBadge(state) {
  return h("span", { class: `badge ${state}` }, STATE_LABELS[state] || state);
}

export function poolBadges(p) {
  const out = [];
  if (p.is_bot) out.push(h("span", { class: "badge bot", title: "automated participant (analysis.bots)" }, "bot"));
  else if (p.pool === "pilot") out.push(h("span", { class: "badge pilot", title: "pilot: left out of balance and results" }, "pilot"));
  else out.push(h("span", { class: "badge live" }, p.platform));
  return out;
}

export const RULE_LABELS = {
  attention: "attention",
  comprehension: "comprehension",
  too_fast: "too fast",
  straightlining: "straightlining",
  refused_browser: "screened out",
};

// One flag per exclusion rule that fired for `p`, its reason as the tooltip.
export function ruleFlags(p) {
  return p.rules.fired.map((r) => h("span", { class: "rule-flag", "data-rule": r.rule, title: r.reason }, RULE_LABELS[r.rule] || r.rule));
}

export const DECISION_LABELS = { approve: "approve", reject: "reject", return: "return", pending: "pending", none: "no platform" };

export function decisionBadge(p) {
  return h("span", { class: `badge decision ${p.decision}`, title: p.decision_reason }, DECISION_LABELS[p.decision] || p.decision);
}

export function condBadge(cond) {
  return h("span", { class: `cond ${cond}` }, cond);
}

export function shortId(id) {
  return id.slice(0, 8);
}

// -- the study's latest power analysis (app/results/power.py) ----------------------------------

export const HYPOTHESES = { iou: "H1: estimate IoU", reward: "H2: team reward" };

// Where the predictions come from, and what to distrust about them.
export function powerProvenance(p) {
  const source = p.variance_source === "pilot" ? "the pilots' spread" : "the simulated human's spread";
  return [
    h("p", { class: "small muted", id: "power-provenance" },
      `From the power analysis of ${when(p.generated_at)}: ${p.replicates ?? "?"} simulated studies of N = ${p.planned_n} (${p.n_source}), with ${source}. `,
      h("span", { class: "mono" }, p.file)),
    p.study_changed ? h("div", { class: "notice warn", id: "power-stale" }, "The study file changed after this power analysis: run it again (python -m analysis.power --study FILE) before relying on it.") : null,
    p.near_deterministic.length ? h("div", { class: "notice warn", id: "power-deterministic" },
      `The simulated people hardly differ in ${p.near_deterministic.join(", ")}: power from a nearly deterministic model is not a prediction of people. Run it with a pilot's spread (--pilot-db).`) : null,
  ];
}
