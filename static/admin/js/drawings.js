// Heatmaps of every participant's estimate per robot x condition, over the true workspace.
import { loadData, h, fill, renderNav, query, condBadge, num } from "./common.js";

function render(d) {
  fill(
    h("h1", {}, "Drawings"),
    h("p", { class: "muted" }, "Per robot and condition, the share of participants who marked each cell (drawing) or query point as reachable; the green line is the true workspace's boundary. Estimates after different numbers of demonstrations get one row each."),
    ...d.robots.map((r) => h("section", { class: "card", "data-robot": r.robot_id },
      h("h2", {}, `${r.robot_name} `, h("span", { class: "muted small" }, r.mode === "drawing" ? "drawn estimates" : "query points")),
      h("img", { class: "figure drawings-figure", src: r.figure_url, alt: `${r.robot_name}: estimates by condition` }),
      h("table", { class: "small", style: "margin-top:0.6rem" },
        h("thead", {}, h("tr", {}, h("th", {}, "condition"), h("th", { class: "num" }, "after demonstrations"), h("th", { class: "num" }, "n"), h("th", { class: "num" }, "mean IoU"))),
        h("tbody", {}, ...r.heatmaps.map((x) => h("tr", {}, h("td", {}, condBadge(x.condition)), h("td", { class: "num" }, String(x.step)),
          h("td", { class: "num" }, String(x.n)), h("td", { class: "num" }, num(x.mean_iou)))))))));
}

renderNav("drawings");
loadData(`/api/admin/drawings${query()}`).then((d) => d && render(d));
