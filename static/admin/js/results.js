// The paper's results: bar charts (mean ± SE, n on every bar); per robot Kruskal-Wallis across
// conditions and post-hoc Mann-Whitney U (Holm); over all robots a linear mixed model with a
// random intercept per participant; Pearson r between IoU and reward.
import { loadData, h, fill, renderNav, query, condBadge, num, pval, powerProvenance, HYPOTHESES } from "./common.js";

function summary(s) {
  if (!s || s.n === 0) return h("td", { class: "num muted" }, "– (n=0)");
  return h("td", { class: "num" }, `${num(s.mean)}${s.se !== null ? ` ± ${num(s.se)}` : ""} `, h("span", { class: "muted small" }, `(n=${s.n})`));
}

function scopeSection(r, scope) {
  const label = (key) => r.measures.find((m) => m.key === key);
  const pairs = scope.measures.flatMap((m) => m.pairs.map((p) => ({ m, p })));
  const c = scope.correlation;
  const mixed = scope.method === "mixedlm";
  // A degenerate fit (app/results/mixed.py) has no p-value; say so where it cannot be missed.
  const degenerate = scope.measures.filter((m) => m.omnibus.note.startsWith("degenerate fit"));
  return h("section", { class: "card scope", "data-scope": scope.scope, "data-method": scope.method },
    h("h2", {}, scope.label, " ", h("span", { class: "muted small" }, Object.entries(scope.n_by_condition).map(([k, n]) => `${k} n=${n}`).join(" · "))),
    mixed ? h("p", { class: "small muted method" }, "Each participant answers for every robot, so these tests are a linear mixed model: value ~ condition + robot with a random intercept per participant, fitted by maximum likelihood; the condition by a likelihood-ratio test, pairs by Wald z (Holm). The means ± SE are over the participant × robot observations.") : null,
    degenerate.length ? h("div", { class: "notice warn fit-warning", role: "note" },
      h("strong", {}, "The mixed model's fit is degenerate, so no p-value is reported"), " for ",
      degenerate.map((m) => `${label(m.key).label} (${m.omnibus.note.replace(/^degenerate fit: /, "").replace(/; no test$/, "")})`).join("; "), ".") : null,
    h("table", { class: "results-table" },
      h("thead", {}, h("tr", {}, h("th", {}, "measure"), ...r.conditions.map((cond) => h("th", { class: "num" }, condBadge(cond))),
        h("th", { class: "num" }, mixed ? "mixed model LR χ²" : "Kruskal-Wallis H"), h("th", { class: "num" }, "p"), h("th", { class: "num" }, "n"))),
      h("tbody", {}, ...scope.measures.map((m) => h("tr", {},
        h("td", { title: label(m.key).description }, label(m.key).label, m.key.startsWith("s") ? h("div", { class: "small muted" }, label(m.key).description) : null),
        ...r.conditions.map((cond) => summary(m.by_condition[cond])),
        h("td", { class: "num" }, m.omnibus.statistic === null ? h("span", { class: m.omnibus.note.startsWith("degenerate fit") ? "small error-text" : "muted small" }, m.omnibus.note) : `${num(m.omnibus.statistic)} (df ${m.omnibus.df})`),
        h("td", { class: "num" }, pval(m.omnibus.p)),
        h("td", { class: "num" }, String(Object.values(m.omnibus.n).reduce((a, b) => a + b, 0)), mixed && m.omnibus.n_participants !== null ? h("div", { class: "small muted" }, `${m.omnibus.n_participants} people`) : null))))),
    h("details", {}, h("summary", {}, mixed ? "Pairs: the mixed model's Wald z, Holm-corrected" : "Post-hoc Mann-Whitney U, Holm-corrected"),
      h("table", { class: "small" },
        h("thead", {}, h("tr", {}, h("th", {}, "measure"), h("th", {}, "pair"), h("th", { class: "num" }, "n"), h("th", { class: "num" }, mixed ? "z" : "U"), h("th", { class: "num" }, "p"), h("th", { class: "num" }, "p (Holm)"))),
        h("tbody", {}, ...pairs.map(({ m, p }) => h("tr", {}, h("td", {}, label(m.key).label), h("td", {}, `${p.a} vs ${p.b}`),
          h("td", { class: "num" }, `${p.n_a} / ${p.n_b}`), h("td", { class: "num" }, p.statistic === null ? h("span", { class: "muted" }, p.note) : num(p.statistic, mixed ? 2 : 1)),
          h("td", { class: "num" }, pval(p.p)), h("td", { class: "num" }, p.p_holm !== null && p.p_holm < 0.05 ? h("strong", {}, pval(p.p_holm)) : pval(p.p_holm))))))),
    h("p", { class: "correlation" }, h("strong", {}, "Pearson r (IoU, reward)"), ` = ${num(c.r)}, p = ${pval(c.p)}, n = ${c.n}`, c.note ? h("span", { class: "muted" }, ` (${c.note})`) : ""));
}

// The IoU after each demonstration: per robot a row per condition and a column per k; the
// conditions that estimate only at the end have a value at T alone.
function curveSection(r) {
  const cv = r.curves;
  if (!cv.curves.some((c) => c.collects)) return null;
  const ks = Array.from({ length: cv.demonstrations }, (_, i) => i + 1);
  const robots = [...new Set(cv.curves.map((c) => c.robot_id))];
  const cell = (p) => (!p ? h("td", { class: "num muted" }, "–")
    : h("td", { class: "num" }, `${num(p.mean)}${p.se !== null ? ` ± ${num(p.se)}` : ""} `, h("span", { class: "muted small" }, `(n=${p.n})`)));
  return h("section", { class: "card", id: "iou-curve" },
    h("h2", {}, "IoU after each demonstration"),
    h("p", { class: "small muted" }, `Mean ± SE (n) of the estimate's IoU after k demonstrations, for the participants counted above. Conditions that ask for an estimate between demonstrations (adaptive; a pre-study's trials) have one at every k; the others estimate once, after all T = ${cv.demonstrations}. `,
      h("a", { href: r.figures.iou_curve_csv, id: "iou-curve-csv" }, "iou_curve.csv"), " · ",
      h("a", { href: r.figures.iou_curve_png, download: "iou_curve.png" }, "figure as PNG")),
    h("img", { class: "figure", id: "iou-curve-figure", src: r.figures.iou_curve, alt: "IoU of the estimate after each demonstration, per robot and condition" }),
    ...robots.map((rid) => {
      const mine = cv.curves.filter((c) => c.robot_id === rid);
      return h("div", { class: "curve-robot", "data-robot": rid },
        h("h3", {}, mine[0].robot_label),
        h("table", { class: "results-table curve-table" },
          h("thead", {}, h("tr", {}, h("th", {}, "condition"), ...ks.map((k) => h("th", { class: "num" }, `after ${k}`)))),
          h("tbody", {}, ...mine.map((c) => h("tr", { "data-condition": c.condition },
            h("td", {}, condBadge(c.condition)),
            ...ks.map((k) => cell(c.points.find((p) => p.k === k))))))));
    }));
}

// The adaptive condition's plans per robot: how many were shown as planned, fell back to
// belief's demonstration or failed, and how long planning took.
function plansSection(r) {
  const rows = r.plans.robots;
  if (!rows.length) return null;
  const secs = (a, b) => `${num(a, 2)} / ${num(b, 2)}`;
  return h("section", { class: "card", id: "adaptive-plans" },
    h("h2", {}, "Adaptive plans"),
    h("p", { class: "small muted" }, "Each adaptive demonstration after the first is planned during the study from the participant's estimate. Ready: planned before its deadline and shown. Fallback: not ready by the deadline, so the belief condition's demonstration was shown. Failed: the planner raised; belief's was shown. Planning: the worker's seconds to plan and record; latency: from the estimate's arrival to the plan finished, queueing included (p50 / p95 over the finished plans). ",
      `Every participant of the ${r.plans.include_pilots ? "live and pilot pools (bots included)" : "live pool"}, whatever their state. `,
      h("a", { href: r.figures.adaptive_plans_csv, id: "adaptive-plans-csv" }, "adaptive_plans.csv"), " (one row per plan)"),
    h("table", { class: "results-table plans-table" },
      h("thead", {}, h("tr", {}, h("th", {}, "robot"), h("th", { class: "num" }, "plans"), h("th", { class: "num" }, "ready"), h("th", { class: "num" }, "fallback"), h("th", { class: "num" }, "failed"),
        h("th", { class: "num" }, "waiting"), h("th", { class: "num" }, "planning s p50 / p95"), h("th", { class: "num" }, "latency s p50 / p95"), h("th", { class: "num" }, "deadline s"))),
      h("tbody", {}, ...rows.map((x) => h("tr", { "data-robot": x.robot_id, class: x.robot_id === "all" ? "total" : null },
        h("td", {}, x.robot_label, h("div", { class: "small muted" }, `${x.participants} participant${x.participants === 1 ? "" : "s"}`)),
        h("td", { class: "num" }, String(x.n)),
        h("td", { class: "num ready" }, String(x.statuses.ready)),
        h("td", { class: "num fallback" }, x.statuses.fallback ? h("strong", {}, String(x.statuses.fallback)) : "0"),
        h("td", { class: "num failed" }, x.statuses.failed ? h("strong", {}, String(x.statuses.failed)) : "0"),
        h("td", { class: "num" }, String(x.statuses.pending + x.statuses.running)),
        h("td", { class: "num" }, secs(x.plan_seconds_p50, x.plan_seconds_p95)),
        h("td", { class: "num" }, secs(x.latency_p50, x.latency_p95), " ", h("span", { class: "muted small" }, `(n=${x.n_timed})`)),
        h("td", { class: "num" }, num(x.deadline_seconds, 1)))))));
}

// The power analysis's predicted effects beside what the participants so far show.
function predictedSection(r) {
  const p = r.power;
  if (!p) return null;
  const card = (...body) => h("section", { class: "card", id: "predicted-effects" }, h("h2", {}, "Predicted and observed effects"), ...body);
  if (p.error) return card(h("div", { class: "notice bad", id: "power-error" }, p.error));
  const label = Object.fromEntries(r.scopes.map((s) => [s.scope, s.label]));
  const interval = (e) => (e.difference === null ? "–" : `${num(e.difference)} [${num(e.low)}, ${num(e.high)}]`);
  return card(...powerProvenance(p),
    h("table", { class: "results-table", id: "predicted-table" },
      h("thead", {}, h("tr", {}, h("th", {}, "scope"), h("th", {}, "hypothesis"), h("th", {}, "belief minus"),
        h("th", { class: "num" }, "predicted [95 %]"), h("th", { class: "num" }, "observed"), h("th", { class: "num" }, `power at N = ${p.planned_n}`))),
      h("tbody", {}, ...p.effects.map((e) => h("tr", { "data-scope": e.scope, "data-measure": e.measure, "data-other": e.other },
        h("td", {}, label[e.scope] || e.scope), h("td", {}, HYPOTHESES[e.measure] || e.measure), h("td", {}, condBadge(e.other)),
        h("td", { class: "num" }, interval(e)),
        h("td", { class: "num observed" }, e.observed === null ? h("span", { class: "muted" }, "–") : num(e.observed)),
        h("td", { class: "num" }, `${Math.round(100 * e.power)} %`))))),
    h("p", { class: "small muted" }, "Predicted: the belief condition's mean minus the other's, over the power analysis's simulated studies of the planned N. Observed: the same difference of the means above, for the participants counted."));
}

async function load() {
  const r = await loadData(`/api/admin/results${query()}`);
  if (!r) return;
  const who = [r.include_pilots ? "pilots and bots included" : "live participants only", r.include_excluded ? "excluded included" : "excluded left out", r.include_rule_excluded ? "rule-excluded included" : "rule-excluded left out"];
  fill(
    h("h1", {}, "Results"),
    h("p", { class: "muted" }, `${r.n_participants} completed participants (${who.join(", ")}). Mean ± SE with n per condition. Per robot: Kruskal-Wallis and Mann-Whitney; "All robots": a mixed model with a random intercept per participant (each answers for every robot). `,
      h("a", { href: r.figures.statistics_csv, id: "statistics-csv" }, "statistics.csv"), " · ",
      h("a", { href: r.figures.results_png, download: "results.png" }, "figure as PNG")),
    r.n_participants === 0 ? h("div", { class: "notice warn", id: "no-data" }, "No participant counts yet. Pilots and bots are left out by default: tick “pilots & bots” above to see theirs.") : null,
    h("section", { class: "card" }, h("img", { class: "figure", id: "results-figure", src: r.figures.results, alt: "bar charts of every measure by condition" })),
    ...r.scopes.map((s) => scopeSection(r, s)),
    predictedSection(r),
    curveSection(r),
    plansSection(r),
    h("section", { class: "card" }, h("h2", {}, "Estimate IoU against team reward"),
      h("img", { class: "figure", id: "correlation-figure", src: r.figures.iou_vs_reward, alt: "IoU against reward" })));
}

renderNav("results");
load();
