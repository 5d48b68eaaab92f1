// The study at a glance, refreshed every few seconds without a reload.
import { loadData, h, fill, renderNav, withQuery, query, stateBadge, poolBadges, condBadge, ruleFlags, duration, pct, ago, shortId, powerProvenance, HYPOTHESES, STATE_LABELS, RULE_LABELS, DECISION_LABELS } from "./common.js";

const REFRESH_MS = 5000;
let timer = null;

function statCards(o) {
  const order = ["started", "completed", "dropped", "excluded", "declined", "refused_browser"];
  return h("div", { class: "stats", id: "state-counts" },
    ...order.map((s) => h("div", { class: `stat ${s}`, "data-state": s },
      h("div", { class: "value" }, String(o.states[s] ?? 0)),
      h("div", { class: "label" }, STATE_LABELS[s]),
      o.include_pilots ? h("div", { class: "sub" }, `live ${o.by_pool.live[s] ?? 0} · pilot ${o.by_pool.pilot[s] ?? 0}`) : null)),
    h("div", { class: "stat" },
      h("div", { class: "value", id: "completion-rate" }, pct(o.completion_rate)),
      h("div", { class: "label" }, "completion rate"),
      h("div", { class: "sub" }, `${o.completed} of ${o.consented} who consented finished (excluded too)`)),
    // The median is over the participants of the "completed" card (excluded ones left out),
    // so it names their number, not all who finished.
    h("div", { class: "stat", id: "median-total" },
      h("div", { class: "value" }, duration(o.median_total_seconds)),
      h("div", { class: "label" }, "median total time"),
      h("div", { class: "sub" }, `over ${o.states.completed ?? 0} completed`)),
    o.advertised ? h("div", { class: "stat", id: "advertised" },
      h("div", { class: "value" }, `${o.advertised.minutes} min`),
      h("div", { class: "label" }, "advertised duration"),
      h("div", { class: "sub" }, o.advertised.source === "completed"
        ? `median of ${o.advertised.completed} completed live participants`
        : `planned: demonstrations and pages (${o.advertised.completed} completed so far)`)) : null);
}

function cellTable(o) {
  const robots = [...new Map(o.cells.map((c) => [c.robot_id, c.robot_name])).entries()];
  const conds = [...new Set(o.cells.map((c) => c.condition))];
  const most = Math.max(1, ...o.cells.map((c) => c.target || c.completed + c.in_progress));
  const cell = (c) => {
    const full = c.target || most;
    const done = Math.min(100, (100 * c.completed) / full);
    const going = Math.min(100 - done, (100 * c.in_progress) / full);
    return h("td", { "data-cell": `${c.robot_id}:${c.condition}` },
      h("div", {}, h("strong", {}, String(c.completed)), c.target ? ` / ${c.target}` : "", " completed",
        c.in_progress ? h("span", { class: "muted" }, ` · ${c.in_progress} in progress`) : null,
        c.excluded ? h("span", { class: "muted" }, ` · ${c.excluded} excluded`) : null),
      h("div", { class: "cellbar", title: `${c.completed} completed, ${c.in_progress} in progress` },
        h("div", { class: "done", style: `width:${done}%` }), h("div", { class: "going", style: `width:${going}%` })));
  };
  return h("table", { id: "cells" },
    h("thead", {}, h("tr", {}, h("th", {}, "robot"), ...conds.map((c) => h("th", {}, condBadge(c))))),
    h("tbody", {}, ...robots.map(([rid, name]) => h("tr", {}, h("th", {}, name),
      ...conds.map((cond) => cell(o.cells.find((c) => c.robot_id === rid && c.condition === cond)))))));
}

function pageTimes(o) {
  if (!o.page_times.length) return h("p", { class: "muted" }, "No page submitted yet.");
  return h("table", { id: "page-times" },
    h("thead", {}, h("tr", {}, h("th", {}, "page"), h("th", { class: "num" }, "median"), h("th", { class: "num" }, "n"))),
    h("tbody", {}, ...o.page_times.map((t) => h("tr", {}, h("td", { class: "mono" }, t.page_key),
      h("td", { class: "num" }, duration(t.median_seconds)), h("td", { class: "num" }, String(t.n))))));
}

function recent(o) {
  if (!o.recent.length) return h("p", { class: "muted" }, "Nobody has entered the study yet.");
  return h("table", { id: "recent" },
    h("thead", {}, h("tr", {}, h("th", {}, "participant"), h("th", {}, "state"), h("th", {}, "page"), h("th", {}, "last seen"))),
    h("tbody", {}, ...o.recent.map((p) => h("tr", {},
      h("td", {}, h("a", { href: withQuery(`/admin/participants/${p.public_id}`) }, shortId(p.public_id)), " ", ...poolBadges(p)),
      h("td", {}, stateBadge(p.state), " ", ...ruleFlags(p)),
      h("td", { class: "mono" }, `${p.current_page} (${p.page_number}/${p.pages})`),
      h("td", {}, ago(p.last_seen_at))))));
}

// What each rule of the study file's [exclusion] asks, in words ("" when it is off).
function ruleText(rule, x) {
  switch (rule) {
    case "attention": return x.attention_failures ? `at least ${x.attention_failures} failed attention check${x.attention_failures === 1 ? "" : "s"}` : "";
    case "comprehension": return x.max_comprehension_attempts ? `more than ${x.max_comprehension_attempts} answers to the comprehension question` : "";
    case "too_fast": return x.min_completion_minutes ? `completed in under ${x.min_completion_minutes} min` : "";
    case "straightlining": return x.straightlining ? "the same answer to every rating statement" : "";
    case "refused_browser": return x.refused_browser ? "refused by the browser check" : "";
    default: return "";
  }
}

function exclusionRules(o) {
  const x = o.exclusion;
  const reject = x.reject_attention_failures ? `Platform decision: reject from ${x.reject_attention_failures} failed attention checks; every other completion is approved.` : "Platform decision: nobody is rejected; every completion is approved.";
  return h("section", { class: "card", id: "exclusion-rules" }, h("h2", {}, "Exclusion rules"),
    o.rules_changed ? h("div", { class: "notice warn", id: "rules-changed" }, `The study file's exclusion rules changed after ${o.rules_changed} participant${o.rules_changed === 1 ? "'s" : "s'"} answers were judged: the results follow the current rules; their pages show what was recorded.`) : null,
    h("table", { id: "rules-fired" },
      h("thead", {}, h("tr", {}, h("th", {}, "rule"), h("th", {}, "excludes"), h("th", { class: "num" }, "fired"))),
      h("tbody", {}, ...Object.entries(o.rules_fired).map(([rule, n]) => {
        const text = ruleText(rule, x);
        return h("tr", { "data-rule": rule, class: text ? null : "muted" }, h("th", {}, RULE_LABELS[rule] || rule),
          h("td", { class: "small" }, text || "off"), h("td", { class: "num" }, String(n)));
      }))),
    h("p", { class: "small muted" }, reject, " ",
      ...Object.entries(o.decisions).filter(([, n]) => n).map(([d, n]) => `${DECISION_LABELS[d] || d} ${n}`).join(" · "), " ",
      h("a", { href: withQuery("/admin/decisions") }, "Platform decisions")));
}

function plannerParams(o) {
  if (!o.planner_params.length) return null;
  return h("section", { class: "card", id: "planner-params" }, h("h2", {}, "Planned with"),
    h("table", {},
      h("thead", {}, h("tr", {}, h("th", {}, "robot"), h("th", {}, "planner parameters"), h("th", {}, "SHA-256"))),
      h("tbody", {}, ...o.planner_params.map((p) => h("tr", { "data-robot": p.robot_id },
        h("th", {}, p.robot_name), h("td", { class: "mono" }, p.file),
        h("td", { class: "mono", title: p.sha256 }, p.sha256.slice(0, 12)))))),
    h("p", { class: "muted small" }, "The planner file each robot's demonstrations were planned with (the study's design.planner_params or the robot file's); every demonstration shown records its SHA-256."));
}

// The random seeds the planner could not plan, per robot, in words ("" when none): they are
// left out of the pool (a notice, not an error: participants are assigned the other seeds).
function skippedText(p) {
  const robots = [...new Map(p.skipped.map((k) => [k.robot_id, k.robot_name])).entries()];
  return robots.map(([rid, name]) => {
    const seeds = p.skipped.filter((k) => k.robot_id === rid);
    const n = seeds.length;
    return `${n} random seed${n === 1 ? "" : "s"} of ${name === rid ? rid : `${name} (${rid})`} could not be planned and ${n === 1 ? "is" : "are"} left out (${seeds.map((k) => `seed ${k.seed}: ${k.reason}`).join("; ")})`;
  }).join("; ");
}

// What the study has ready and what is still being prepared (the random pool is planned and
// recorded behind the running server; participants are assigned only ready sequences).
function preparation(o) {
  const p = o.preparation;
  if (!p) return null;
  const ready = p.robots.reduce((n, r) => n + r.ready, 0);
  const expected = p.robots.reduce((n, r) => n + r.expected, 0);
  const skipped = skippedText(p);
  let status;
  if (p.error) status = h("div", { class: "notice bad", id: "preparation-status" }, `Preparing stopped: ${p.error}. ${ready} of ${expected} sequences are ready and are being served; restart the server to prepare the rest.${skipped ? ` Before it stopped, ${skipped}.` : ""}`);
  else if (p.done && ready >= expected) {
    const took = p.seconds != null ? ` (the background part took ${duration(p.seconds)})` : "";
    status = skipped
      ? h("div", { class: "notice warn", id: "preparation-status" }, `All ${expected} sequences are ready${took}; ${skipped}.`)
      : h("p", { id: "preparation-status" }, `All ${expected} sequences are ready${took}.`);
  } else status = h("div", { class: "notice warn", id: "preparation-status" }, `Still preparing: ${ready} of ${expected} sequences ready. New participants are assigned only ready sequences.${skipped ? ` So far ${skipped}.` : ""}`);
  const bar = (r) => {
    const done = r.expected ? Math.min(100, (100 * r.ready) / r.expected) : 100;
    return h("div", { class: "cellbar", title: `${r.ready} of ${r.expected} ready` }, h("div", { class: "done", style: `width:${done}%` }));
  };
  return h("section", { class: "card", id: "preparation" }, h("h2", {}, "Demonstrations"), status,
    h("table", {},
      h("thead", {}, h("tr", {}, h("th", {}, "robot"), h("th", { class: "num" }, "sequences ready"), h("th", { class: "num" }, "random pool"), h("th", {}, "progress"))),
      h("tbody", {}, ...p.robots.map((r) => h("tr", { "data-robot": r.robot_id, "data-ready": `${r.ready}/${r.expected}` },
        h("th", {}, r.robot_name),
        h("td", { class: "num" }, `${r.ready} / ${r.expected}`),
        h("td", { class: "num" }, r.random_expected ? `${r.random_ready} / ${r.random_expected}${r.random_skipped ? ` (${r.random_skipped} left out)` : ""}` : "—"),
        h("td", {}, bar(r)))))));
}

// Before launch: can the study detect what it tests, and with how many participants?
function power(o) {
  const p = o.power;
  if (o.power === undefined) return null;
  const card = (...body) => h("section", { class: "card", id: "power" }, h("h2", {}, "Predicted power"), ...body);
  if (!p) return card(h("p", { class: "muted", id: "power-none" }, "No power analysis of this study yet: python -m analysis.power --study FILE predicts the power of each hypothesis and the N it needs."));
  if (p.error) return card(h("div", { class: "notice bad", id: "power-error" }, p.error));
  const robots = [...new Map(o.cells.map((c) => [c.robot_id, c.robot_name])).entries()];
  const scopes = [["all", "All robots"], ...robots];
  const effect = (scope, m, other) => p.effects.find((e) => e.scope === scope && e.measure === m && e.other === other);
  const others = [...new Set(p.effects.map((e) => e.other))];
  const rows = Object.keys(HYPOTHESES).flatMap((m) => others.map((other) => [m, other]));
  const cell = (e) => (e ? h("td", { class: "num" }, h("strong", { class: e.power >= 0.8 ? "ok-text" : "error-text" }, `${Math.round(100 * e.power)} %`),
    h("div", { class: "small muted" }, e.needed_n ? `80 % at N = ${e.needed_n}` : "80 % not reached")) : h("td", { class: "num muted" }, "–"));
  return card(...powerProvenance(p),
    h("table", { id: "power-table" },
      h("thead", {}, h("tr", {}, h("th", {}, "hypothesis"), h("th", {}, "belief vs"), ...scopes.map(([, name]) => h("th", { class: "num" }, name)))),
      h("tbody", {}, ...rows.map(([m, other]) => h("tr", { "data-measure": m, "data-other": other },
        h("th", {}, HYPOTHESES[m]), h("td", {}, condBadge(other)),
        ...scopes.map(([scope]) => cell(effect(scope, m, other))))))),
    h("p", { class: "small muted" }, `Power at the planned N = ${p.planned_n}: the share of simulated studies whose test (the Results page's) finds belief higher; below it, the smallest N searched that reaches 80 %.`));
}

// With each robot's own planner and simulated-human parameters: do the simulated people differ,
// and does belief beat the baselines? (app/preparation/science.py, computed in the background.)
function science(o) {
  const checks = o.science;
  if (!checks || !checks.length) return null;
  const fmt = (x) => x.toFixed(3);
  const robot = (c) => {
    const head = h("h3", {}, c.robot_name);
    if (c.state === "checking") return h("div", { "data-robot": c.robot_id }, head, h("p", { class: "muted", "data-science": "checking" }, "Checking in the background (under a minute per robot)…"));
    if (c.state === "error") return h("div", { "data-robot": c.robot_id }, head, h("div", { class: "notice bad", "data-science": "error" }, `The check failed: ${c.error}`));
    return h("div", { "data-robot": c.robot_id }, head,
      c.ok ? h("p", { "data-science": "ok" }, `Passed at T = ${c.T}: the simulated people differ, and belief beats static and random on IoU and reward.`)
        : h("div", { class: "notice warn", "data-science": "warn" }, ...c.warnings.map((w) => h("p", {}, w))),
      h("table", {},
        h("thead", {}, h("tr", {}, h("th", {}, "condition"), h("th", { class: "num" }, "people"), h("th", { class: "num" }, "IoU"), h("th", { class: "num" }, "IoU SD"), h("th", { class: "num" }, "same IoU"), h("th", { class: "num" }, "reward"))),
        h("tbody", {}, ...c.conditions.map((f) => h("tr", {},
          h("th", {}, condBadge(f.condition)), h("td", { class: "num" }, String(f.people)),
          h("td", { class: "num" }, `${fmt(f.iou_mean)} ± ${fmt(f.iou_se)}`), h("td", { class: "num" }, fmt(f.iou_sd)),
          h("td", { class: "num" }, pct(f.most_common_iou_share)), h("td", { class: "num" }, `${fmt(f.reward_mean)} ± ${fmt(f.reward_se)}`))))));
  };
  return h("section", { class: "card", id: "science" }, h("h2", {}, "Does the science carry over"), ...checks.map(robot),
    h("p", { class: "small muted" }, "Simulated people of each condition with the robot's planner and simulated-human parameters, at the study's T. A fix: run a pre-study and python -m analysis.fit_belief, or change the planner's candidate settings in params/remp.toml (docs/own-robot.md)."));
}

function render(o) {
  const notices = [];
  if (!o.recruitment_open) notices.push(h("div", { class: "notice bad" }, "Recruitment is closed: new participants are turned away. ", h("a", { href: "/admin/control" + query() }, "Study control")));
  if (o.pilot_mode) notices.push(h("div", { class: "notice warn" }, "Pilot mode is on: every new participant is recorded as a pilot."));
  const who = o.include_pilots ? "live and pilot participants" : "live participants (pilots and bots left out)";
  fill(
    h("h1", {}, `${o.study.title} `, h("span", { class: "muted small mono" }, o.study.key)),
    h("p", { class: "refresh", id: "refreshed" }, `Counting ${who}. Updated ${new Date(o.generated_at).toLocaleTimeString()}, refreshing every ${REFRESH_MS / 1000} s.`),
    ...notices,
    statCards(o),
    preparation(o),
    power(o),
    science(o),
    h("div", { class: "grid cols-2" },
      h("section", { class: "card" }, h("h2", {}, "Robot × condition cells"), cellTable(o),
        h("p", { class: "muted small" }, "Completed participants who count (not excluded), and those in progress who will likely fill the cell.")),
      h("section", { class: "card" }, h("h2", {}, "Recently active"), recent(o))),
    h("div", { class: "grid cols-2" },
      exclusionRules(o),
      h("section", { class: "card" }, h("h2", {}, "Median time per page"), pageTimes(o))),
    plannerParams(o));
}

async function refresh() {
  const o = await loadData(`/api/admin/overview${query()}`);
  if (o) render(o);
}

function schedule() {
  clearInterval(timer);
  // A hidden tab does not poll; it catches up as soon as it is shown again.
  if (!document.hidden) timer = setInterval(refresh, REFRESH_MS);
}

document.addEventListener("visibilitychange", () => { if (!document.hidden) refresh(); schedule(); });
renderNav("overview");
refresh().then(schedule);
